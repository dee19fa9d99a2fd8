"""Issue 26's "What CGPANN needs" section (analysis/report_ablation.py) and its sensitivity cells (analysis/cells.py).

The expected figures are worked by hand from the issue's Targets (canonical: mean <= 2,400 with >= 49/50 solved,
generalization >= 194; paper task from the canonical start: <= 5,400, 50/50, >= 325) and from the rule
"tuning seeds choose, held-out seeds report", on hand-made run summaries, not on the code's earlier output.
"""

from __future__ import annotations

import dataclasses

import pytest

from analysis import report_ablation as ra
from analysis import sweep
from analysis.cells import NO_DAMPING_FORM, RANGE_COMBOS, ablation_cells, range_cells, sensitivity_cells
from cgpann.methods.cgpann import CGPANNConfig
from cgpann.task import make_task

CELLS = {c.id: c for c in ablation_cells() + sensitivity_cells() + range_cells()}


def run_doc(evals: int, ok: bool, gen: int) -> dict:
    """A hand-made run document: what group_stats reads."""
    return {
        "config": {"task": {"fitness": "steps"}},
        "result": {"evaluations": evals, "success": ok, "best_fitness": 0.0 if ok else 10.0, "wall_time": 1.0},
        "generalization": {"successes": gen},
    }


def row(cid: str, evals: list[int], budget: int = 100_000, gen: int = 200) -> dict:
    """A hand-made complete row: a run below the budget succeeded."""
    docs = [run_doc(e, e < budget, gen) for e in evals]
    ctx = sweep.CellGroup(CELLS[cid], tuple(range(len(evals)))).context
    return {
        "cell": CELLS[cid],
        "context": ctx,
        "seeds": tuple(range(len(evals))),
        "stats": sweep.group_stats(docs),
        "evals": evals,
        "done": len(evals),
    }


def fifty(mean_ok: int, solved: int) -> list[int]:
    """50 runs: `solved` of them at mean_ok evaluations, the rest failed at the budget."""
    return [mean_ok] * solved + [100_000] * (50 - solved)


def stats(mean: float, successes: int, gen: float | None, runs: int = 50) -> dict:
    """Just the figures a targets check reads."""
    return {"mean": mean, "successes": successes, "runs": runs, "generalization_mean": gen}


# --- the targets check -------------------------------------------------------------------


def test_the_canonical_target_is_met_exactly_at_its_bounds_and_missed_just_past_each():
    t = ra.TARGETS["canonical"]
    assert ra.check_target(t, stats(2_400, 49, 194))["met"]  # every bound is inclusive
    over = ra.check_target(t, stats(2_401, 50, 300))
    assert not over["met"] and over["parts"]["mean"]["over"] == 1 and over["parts"]["successes"]["met"]
    assert not ra.check_target(t, stats(1_000, 48, 300))["met"]  # 48/50 < 49/50
    assert not ra.check_target(t, stats(1_000, 50, 193.9))["met"]
    assert not ra.check_target(t, stats(1_000, 50, None))["met"]  # no generalization measured: not met
    paper = ra.check_target(ra.TARGETS["paper-t4"], stats(5_400, 49, 400))
    assert not paper["met"] and not paper["parts"]["successes"]["met"]  # the paper task wants 50/50
    assert ra.check_target(ra.TARGETS["paper-t4"], stats(5_400, 50, 325))["met"]
    assert ra.check_target(t, stats(10_800, 20, 300))["parts"]["mean"]["ratio"] == pytest.approx(4.5)


def test_tuning_seeds_choose_and_held_out_seeds_report():
    # tuning: sigma0.3 is best (mean 20,000 + 2 failures); on held-out seeds cma300 would look better, but it
    # was not the row tuning chose: the check must report sigma0.3's held-out mean, not pick anew on held-out seeds.
    tuning = [
        row("AB-canonical-tuned", fifty(30_000, 40)),
        row("AB-canonical-sigma0.3", fifty(10_000, 48)),
        row("AB-canonical-cma300", fifty(20_000, 45)),
    ]
    held = [row("AB-canonical-sigma0.3", fifty(20_000, 45)), row("AB-canonical-cma300", fifty(1_000, 50))]
    (c,) = ra.targets_check({"tuning": {"canonical": tuning}, "heldout": {"canonical": held}})
    assert c["chosen"] == "AB-canonical-sigma0.3" and c["seed_set"] == "heldout" and not c["provisional"]
    assert c["stats"]["mean"] == pytest.approx((45 * 20_000 + 5 * 100_000) / 50)  # 28,000: the held-out figure
    assert c["closest"]["cell"].id == "AB-canonical-cma300"  # closest on the held-out seeds
    # without the chosen row's held-out runs the check is provisional, on its tuning runs
    (p,) = ra.targets_check({"tuning": {"canonical": tuning}, "heldout": {"canonical": held[1:]}})
    assert p["provisional"] and p["seed_set"] == "tuning"
    assert p["stats"]["mean"] == pytest.approx((48 * 10_000 + 2 * 100_000) / 50)  # 13,600
    assert p["closest"]["cell"].id == "AB-canonical-sigma0.3"


def test_the_paper_zero_context_has_no_target_but_is_still_checked_for_its_row():
    (c,) = ra.targets_check({"tuning": {"paper-zero": [row("AB-paper-zero-tuned", fifty(5_000, 50))]}})
    assert c["target"] is None and c["check"] is None and c["closest"] is None
    assert "no target" in ra.check_text(c)


def test_the_closest_operator_is_the_lowest_mean_operator_row_ties_to_more_successes():
    rows = [
        row("AB-canonical-tuned", [500] * 50),  # lowest of all, but no operator
        row("AB-canonical-paper", [400] * 50),
        row("AB-canonical-single", [90_000] * 50),
        # equal means, 21,000: 40 solved at 1,250 and 10 failures, vs 45 solved (44 at 12,222, one at 12,232) and 5
        row("AB-canonical-sigma0.3", [1_250] * 40 + [100_000] * 10),
        row("AB-canonical-cma300", [12_222] * 44 + [12_232] + [100_000] * 5),
    ]
    a, b = rows[3]["stats"], rows[4]["stats"]
    assert a["mean"] == b["mean"] == 21_000 and (a["successes"], b["successes"]) == (40, 45)
    assert ra.closest_operator(rows)["cell"].id == "AB-canonical-cma300"
    assert ra.closest_operator(rows[:2]) is None  # no operator row


# --- the sensitivity figure ----------------------------------------------------------------


def test_the_figure_is_written_and_names_the_missing_cells(tmp_path):
    rows = [
        row("AB-canonical-tuned", fifty(30_000, 40)),
        row("AB-canonical-sigma0.3", fifty(20_000, 45)),
        row("SENS-canonical-sigma0.1", fifty(25_000, 42)),
    ]
    series = ra.sensitivity_series({"tuning": {"canonical": rows}}, "sigma")
    assert [s["context"] for s in series] == ["canonical"]
    assert [p["value"] for p in series[0]["points"]] == [0.1, 0.3, 1.0]
    assert [p["cell"] for p in series[0]["points"]] == [
        "SENS-canonical-sigma0.1",
        "AB-canonical-sigma0.3",  # the ablation's own cell: no duplicate run
        "SENS-canonical-sigma1.0",
    ]
    path = tmp_path / "fig.png"
    missing = ra.write_sensitivity_figure(path, "sigma", series)
    assert missing == ["SENS-canonical-sigma1.0 (tuning)"]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fig, _ = ra.sensitivity_plot("sigma", series)
    texts = " ".join(t.get_text() for t in fig.texts)
    assert "SENS-canonical-sigma1.0 (tuning)" in texts
    labels = " ".join(t.get_text() for t in fig.axes[0].texts)
    assert "45/50" in labels and "42/50" in labels  # the success counts annotated
    with pytest.raises(ValueError, match="no cell has complete runs"):
        ra.write_sensitivity_figure(tmp_path / "none.png", "grow", ra.sensitivity_series({}, "grow"))


def test_two_contexts_at_one_value_are_drawn_apart_and_the_legend_stays_off_the_data():
    rows = {
        "canonical": [row("AB-canonical-tuned", fifty(30_000, 40)), row("AB-canonical-sigma0.3", fifty(20_000, 45))],
        "paper-zero": [row("AB-paper-zero-tuned", fifty(9_000, 48)), row("AB-paper-zero-sigma0.3", fifty(8_000, 48))],
    }
    series = ra.sensitivity_series({"tuning": rows}, "sigma")
    fig, _ = ra.sensitivity_plot("sigma", series)
    ax = fig.axes[0]
    xs = sorted({float(line.get_xdata()[0]) for line in ax.lines if len(line.get_xdata()) == 1})  # marks and caps
    assert len(xs) == 2 and xs[0] < 0.3 < xs[1]  # one point each at sigma 0.3, moved symmetrically apart
    assert xs[0] * xs[1] == pytest.approx(0.3**2)
    assert 1.02 < xs[1] / 0.3 < 1.2  # apart, and still read at 0.3 on the log axis
    assert [float(t) for t in ax.get_xticks()] == [0.1, 0.3, 1.0]  # ticks at the values themselves
    assert ra.dodge(0, 1) == 1.0
    legend = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    assert legend.x0 >= ax.get_window_extent(fig.canvas.get_renderer()).x1  # beside the axes, not over them


# --- the section ---------------------------------------------------------------------------


def canonical_tuning() -> list[dict]:
    return [
        row("AB-canonical-tuned", fifty(30_000, 40)),
        row("AB-canonical-single", [100_000] * 50),
        row("AB-canonical-sigma0.3", fifty(29_000, 40)),
    ]


def test_the_section_without_held_out_runs_says_tuning_seeds_only_and_provisional():
    text = "\n".join(ra.needs_section({"tuning": {"canonical": canonical_tuning()}}, {}))
    assert "No held-out runs yet" in text and "Held-out runs exist" not in text
    assert "tuning seeds 0-49, complete cells only" in text
    assert "| canonical | mean <= 2,400 with >= 49/50 solved" in text and "provisional (tuning seeds)" in text
    assert "| AB-canonical-single |" in text  # the table is the ablation's, every complete row
    # the answer: single's mean is far above tuned's; sigma0.3's 1,000 fewer is no detectable difference
    assert "no operator lowers the mean detectably; the lowest is sigma0.3" in text
    assert "higher mean with single" in text
    assert "No complete cells yet" in text  # the paper contexts, unrun
    assert "no cell has complete runs; no figure" in text


def test_the_section_with_held_out_runs_reports_them_and_says_what_chose():
    held = [
        row("AB-canonical-tuned", fifty(30_000, 40)),
        row("AB-canonical-sigma0.3", [2_000] * 50),  # mean 2,000, 50/50: the target's mean and successes
    ]
    text = "\n".join(
        ra.needs_section({"tuning": {"canonical": canonical_tuning()}, "heldout": {"canonical": held}}, {})
    )
    assert "Held-out runs exist" in text and "report-tuning.md" in text and "No held-out runs yet" not in text
    assert "held-out seeds 1000-1049, complete cells only" in text
    line = next(x for x in text.splitlines() if x.startswith("| canonical | mean <="))
    assert "AB-canonical-sigma0.3 (tuning: 43,200, 40/50) | held-out seeds 1000-1049 | 50/50 | 2,000" in line
    assert "provisional" not in line
    assert "| met |" in line  # generalization 200 >= 194
    assert "lower mean with sigma0.3 (2,000, p = " in text
    assert "| AB-canonical-single |" not in text  # held-out table: only the held-out rows
    # two complete held-out cells of two defined: nothing to add; one more defined but not run: it says so
    assert "complete so far" not in text
    pending = {**held[1], "cell": CELLS["AB-canonical-single"], "stats": None}
    text = "\n".join(
        ra.needs_section({"tuning": {"canonical": canonical_tuning()}, "heldout": {"canonical": [*held, pending]}}, {})
    )
    assert (
        "On canonical (held-out seeds 1000-1049, 2 of its 3 ablation cells complete so far; 1 operator row against"
        in text
    )
    assert "not corrected for the 1 comparison)" in text


def test_the_report_file_from_an_empty_folder_and_the_sensitivity_cells_only_by_name(tmp_path):
    out = tmp_path / "ab"
    assert sweep.main(["--ablation", "--report-only", "--runs", "2", "--out", str(out)]) == 0
    plain = (out / "report-tuning.md").read_text()
    assert "| SENS-" not in plain and "| WR-" not in plain  # a plain --ablation lists no sensitivity or range cell
    text = (out / "report.md").read_text()
    assert "No held-out runs yet" in text and "(no context has complete tuning runs)" in text
    gruau = text[text.index("### canonical task without velocities, Gruau's") :]
    assert gruau.split("\n\n")[1] == f"Not run on this task: cma300, cma200-every25 ({NO_DAMPING_FORM})."
    assert not list(out.glob("fig-*.png"))
    assert sweep.main(["--ablation", "--report-only", "--cells", "AB-canonical-*", "--out", str(out)]) == 0
    assert "| SENS-" not in (out / "report-tuning.md").read_text()
    assert sweep.main(["--ablation", "--report-only", "--cells", "WR-paper-t4-*", "--out", str(out)]) == 0
    ranged = (out / "report-tuning.md").read_text()
    assert "| WR-paper-t4-range4 | tuned + weights in [-4, 4] | 0/50 runs done" in ranged and "| AB-" not in ranged
    assert "Round 2: the network's weight range" in (out / "report.md").read_text()
    assert sweep.main(["--ablation", "--report-only", "--cells", "SENS-canonical-cma*", "--out", str(out)]) == 0
    listed = (out / "report-tuning.md").read_text()
    assert "| SENS-canonical-cma100 | tuned + CMA-ES weight tuning (improve, 100 evals, sigma 0.3) | 0/50" in listed
    assert "SENS-canonical-cma1000" in listed and "AB-canonical" not in listed
    assert sweep.main(["--ablation", "--report-only", "--no-figures", "--out", str(out)]) == 0
    assert "figures not drawn (--no-figures)" in (out / "report.md").read_text()


# --- the sensitivity cells -------------------------------------------------------------------


def test_a_sensitivity_cell_is_the_tuned_setting_plus_its_operator_at_the_value_by_hand():
    cfg = CELLS["SENS-canonical-one-fifth-w20"].config
    hand = CGPANNConfig(
        task=make_task("canonical", init="canonical"),
        max_evals=100_000,
        rows=5,
        cols=5,
        arity=6,
        outputs=1,
        functions=("tanh",),
        mutation_mode="probability",
        mutation_rate=0.1,
        rate_adaptation="one-fifth",
        rate_window=20,
    )
    assert cfg == hand
    assert CELLS["SENS-paper-t4-grow1-200"].config.grow_after == 200
    assert CELLS["SENS-paper-t4-grow1-200"].config.cols_start == 1


def test_no_sensitivity_cell_repeats_an_ablation_cell_and_each_context_has_ten():
    ab = [c for c in ablation_cells()]
    sens = sensitivity_cells()
    assert not {c.config for c in sens} & {c.config for c in ab}  # no duplicate runs
    assert len({c.config for c in sens}) == len(sens) == 48
    for ctx in ("canonical", "paper-zero", "paper-t4", "nv"):
        assert len([c for c in sens if c.id.startswith(f"SENS-{ctx}-")]) == 10
    assert len([c for c in sens if c.id.startswith("SENS-gruau-")]) == 8  # no CMA-ES tuning under damping


# --- the preset rule ---------------------------------------------------------------------


def verdicts(tuning: list[dict], held: list[dict]) -> dict:
    """The canonical context's preset verdict on hand-made rows."""
    (v,) = ra.preset_verdicts({"tuning": {"canonical": tuning}, "heldout": {"canonical": held}})
    return v


TUNING_CHOOSES_CMA = [row("AB-canonical-tuned", fifty(30_000, 40)), row("AB-canonical-cma300", fifty(5_000, 48))]


def test_the_preset_changes_only_for_a_held_out_win_of_the_row_tuning_chose():
    # held-out: cma300 solves 50/50 at 1,000 against tuned's 25/50 at 50,000 (mean 75,000): it wins
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("AB-canonical-cma300", [1_000] * 50)]
    v = verdicts(TUNING_CHOOSES_CMA, held)
    assert v["verdict"] == "changes" and v["chosen"] == "AB-canonical-cma300" and v["p"] < ra.ALPHA
    # the same means but only one run apart: not detectable (permutation p far above 0.05): stays
    close = [row("AB-canonical-tuned", fifty(50_000, 30)), row("AB-canonical-cma300", fifty(48_000, 30))]
    assert verdicts(TUNING_CHOOSES_CMA, close)["verdict"] == "stays"
    # a much lower mean (40 at 1,000: 10,800) but fewer solved than tuned's 45 at 60,000 (64,000): stays
    fewer = [row("AB-canonical-tuned", fifty(60_000, 45)), row("AB-canonical-cma300", fifty(1_000, 40))]
    v = verdicts(TUNING_CHOOSES_CMA, fewer)
    assert v["p"] < ra.ALPHA and v["verdict"] == "stays"


def test_the_preset_is_not_chosen_anew_on_held_out_seeds_and_waits_for_its_runs():
    # on held-out seeds sigma0.3 wins by far, but tuning chose cma300, whose held-out runs are worse: stays
    held = [
        row("AB-canonical-tuned", fifty(50_000, 25)),
        row("AB-canonical-cma300", fifty(50_000, 25)),
        row("AB-canonical-sigma0.3", [1_000] * 50),
    ]
    tuning = [*TUNING_CHOOSES_CMA, row("AB-canonical-sigma0.3", fifty(30_000, 40))]
    assert verdicts(tuning, held)["verdict"] == "stays"
    assert verdicts(tuning, held[:1] + held[2:])["verdict"] == "waiting"  # cma300's held-out runs not complete
    # tuning chose tuned itself: the preset stays without any held-out run
    v = verdicts([row("AB-canonical-tuned", fifty(1_000, 50)), row("AB-canonical-cma300", fifty(5_000, 48))], [])
    assert v["verdict"] == "stays" and "tuned itself" in v["why"]


def test_the_section_states_the_rule_and_each_verdict():
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("AB-canonical-cma300", [1_000] * 50)]
    text = "\n".join(
        ra.needs_section({"tuning": {"canonical": TUNING_CHOOSES_CMA}, "heldout": {"canonical": held}}, {})
    )
    assert "### The tuned preset" in text
    assert "`--preset tuned` now adds cma300." in text  # the answer paragraph says it too
    assert "| canonical | AB-canonical-cma300 | changes | held-out mean 1,000 against tuned's 75,000" in text
    stays = [row("AB-canonical-tuned", fifty(50_000, 25)), row("AB-canonical-cma300", fifty(50_000, 25))]
    text = "\n".join(
        ra.needs_section({"tuning": {"canonical": TUNING_CHOOSES_CMA}, "heldout": {"canonical": stays}}, {})
    )
    assert "`--preset tuned` stays (held-out mean 75,000 against tuned's 75,000" in text


def test_the_presets_ablation_wins_are_the_committed_reports_changes():
    import json
    from pathlib import Path

    from analysis.cells import ABLATION_CONTEXTS, OPERATOR_COMBOS
    from cgpann import presets

    doc = json.loads((Path(__file__).parent.parent / "results/ablation/report.json").read_text())
    want = {}
    for v in doc["preset"]:
        name, init = ABLATION_CONTEXTS[v["context"]]
        if v["verdict"] == "changes":
            want[(name, init, "run")] = OPERATOR_COMBOS[v["chosen"].removeprefix(f"AB-{v['context']}-")]
    for v in doc["range"]:  # round 2 compares with round 1's result, so its win replaces round 1's
        name, init = ABLATION_CONTEXTS[v["context"]]
        if v["verdict"] == "changes":
            want[(name, init, "run")] = RANGE_COMBOS[v["chosen"].removeprefix(f"WR-{v['context']}-")]
    assert presets.ABLATION_WINS == want
    assert set(want) <= set(presets.CONTEXT_OF)  # every win is a task and start --preset tuned serves


def test_preset_tuned_adds_an_ablation_win_to_the_sweeps_setting_for_that_task_and_start_only(monkeypatch):
    from cgpann import presets

    win = {"tune_weights": "cma", "tune_evals": 300, "tune_sigma": 0.3}
    monkeypatch.setitem(presets.ABLATION_WINS, ("paper", "canonical", "run"), win)
    canon = presets.preset_options("tuned", make_task("paper", init="canonical"))
    assert canon == {**presets.TUNED["paper-zero"], **win}  # the zero start shares the setting, not the win
    assert presets.preset_options("tuned", make_task("paper", init="zero")) == presets.TUNED["paper-zero"]
    assert presets.preset_options("tuned", make_task("canonical")) == {
        **presets.TUNED["canonical"],
        **presets.ABLATION_WINS.get(("canonical", "canonical", "run"), {}),
    }
    assert presets.preset_options("tuned", make_task("gruau")) == presets.TUNED["gruau"]  # no win there


def test_held_out_rows_stand_beside_the_other_methods_once_the_tuned_row_is_complete():
    other = {"method": "CMA-ES (pycma)", "seeds": "0-49", "stats": sweep.group_stats([run_doc(800, True, 350)] * 50)}
    held = [
        row("AB-canonical-tuned", fifty(50_000, 25)),
        row("AB-canonical-cma300", [1_000] * 50),
        row("AB-canonical-sigma0.3", [500] * 50),  # lower mean than cma300 here: the closest operator
    ]
    rows = {"tuning": {"canonical": TUNING_CHOOSES_CMA}, "heldout": {"canonical": held}}
    text = "\n".join(ra.beside_lines(rows, {"canonical": [other]}, ra.preset_verdicts(rows)))
    assert "| canonical | CGPANN tuned (the sweep's setting) | held-out seeds 1000-1049 | 25/50 | 75,000" in text
    assert (
        "| canonical | CGPANN cma300 (chosen on tuning seeds, the preset) | held-out seeds 1000-1049 | 50/50 | 1,000"
        in text
    )
    assert "| canonical | CGPANN sigma0.3 (closest operator on these seeds) |" in text
    assert "| canonical | CMA-ES (pycma) | 0-49 | 50/50 | 800" in text
    # without a complete held-out tuned row the context is left out
    pending = {"tuning": {"canonical": TUNING_CHOOSES_CMA}, "heldout": {"canonical": held[1:]}}
    assert "CMA-ES" not in "\n".join(ra.beside_lines(pending, {"canonical": [other]}, ra.preset_verdicts(pending)))


def test_the_sensitivity_is_drawn_on_the_tuning_seeds_only():
    tuning = [row("AB-canonical-tuned", fifty(30_000, 40)), row("AB-canonical-sigma0.3", fifty(20_000, 45))]
    held = [row("AB-canonical-tuned", fifty(30_000, 40)), row("AB-canonical-sigma0.3", fifty(20_000, 45))]
    series = ra.sensitivity_series({"tuning": {"canonical": tuning}, "heldout": {"canonical": held}}, "sigma")
    assert [(s["context"], s["seed_set"]) for s in series] == [("canonical", "tuning")]
    assert ra.missing_cells(series) == ["SENS-canonical-sigma0.1 (tuning)", "SENS-canonical-sigma1.0 (tuning)"]


def test_the_hybrid_split_counts_solved_and_failed_runs_apart():
    runs = [
        {"success": True, "tuning": {"tunings": 1, "evaluations": 300, "improved": 1}},
        {"success": True, "tuning": {"tunings": 2, "evaluations": 600, "improved": 0}},
        {"success": False, "tuning": {"tunings": 10, "evaluations": 2_000, "improved": 3}},
    ]
    hyb = {**row("AB-canonical-cma300", [1_000, 3_000, 100_000]), "runs": runs}
    h = ra.hybrid_split(hyb)
    assert h["solved"] == {"runs": 2, "median_evaluations": 2_000, "tuning_share": pytest.approx(0.25), "tunings": 1.5}
    assert h["failed"] == {"runs": 1, "median_evaluations": 100_000, "tuning_share": pytest.approx(0.02), "tunings": 10}
    plain = [{"success": e < 100_000, "tuning": None} for e in fifty(30_000, 40)]
    tuned = {**row("AB-canonical-tuned", fifty(30_000, 40)), "runs": plain}
    text = "\n".join(ra.hybrid_lines({"tuning": {"canonical": [tuned, hyb]}}))
    assert "| tuning seeds 0-49 | AB-canonical-tuned | 40, 30,000 | no tuning | 10 | no tuning |" in text
    assert "| tuning seeds 0-49 | AB-canonical-cma300 | 2, 2,000 | 25%, 1.5 | 1 | 2%, 10.0 |" in text
    # without a hybrid row the context has no lines, the tuned row included
    assert "AB-canonical-tuned" not in "\n".join(ra.hybrid_lines({"tuning": {"canonical": [tuned]}}))


def test_a_sensitivity_row_describes_and_is_never_the_chosen_row():
    # SENS-canonical-sigma1.0 has the lowest tuning mean of all, but only the ablation's AB-* rows are candidates
    tuning = [*TUNING_CHOOSES_CMA, row("SENS-canonical-sigma1.0", [500] * 50)]
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("AB-canonical-cma300", [1_000] * 50)]
    rows = {"tuning": {"canonical": tuning}, "heldout": {"canonical": held}}
    (c,) = ra.targets_check(rows)
    assert c["chosen"] == "AB-canonical-cma300"
    assert verdicts(tuning, held)["chosen"] == "AB-canonical-cma300"
    (p,) = ra.targets_check({"tuning": {"canonical": tuning}})  # provisional: the closest operator is an AB row too
    assert p["closest"]["cell"].id == "AB-canonical-cma300"
    assert "| SENS-canonical-sigma1.0 |" not in "\n".join(ra.needs_section({"tuning": {"canonical": tuning}}, None))


# --- round 2: the weight range -----------------------------------------------------------


def test_a_range_cell_is_the_tuned_setting_plus_its_fields_on_its_three_contexts_only():
    cells = range_cells()
    assert sorted({sweep.CellGroup(c, (0,)).context for c in cells}) == ["canonical", "nv", "paper-t4"]
    assert len(cells) == 3 * len(RANGE_COMBOS) and not {c.id for c in cells} & {c.id for c in ablation_cells()}
    tuned = CELLS["AB-paper-t4-tuned"].config
    c = CELLS["WR-paper-t4-range4+cma300"].config
    assert c == dataclasses.replace(tuned, weight_range=4.0, tune_weights="cma", tune_evals=300, tune_sigma=0.3)
    assert CELLS["WR-canonical-range8"].config == dataclasses.replace(
        CELLS["AB-canonical-tuned"].config, weight_range=8.0
    )


def range_rows(means: dict[str, tuple[int, int]]) -> list[dict]:
    """The canonical WR rows from {name: (mean of the solved, solved)}."""
    return [row(f"WR-canonical-{n}", fifty(m, k)) for n, (m, k) in means.items()]


ALL_RANGES = {
    "range2": (30_000, 40),
    "range4": (4_000, 48),
    "range8": (20_000, 45),
    "range4+sigma0.3": (9_000, 46),
    "range4+cma300": (8_000, 47),
}


def range_verdict(tuning: list[dict], held: list[dict], round1: list[dict] | None = None) -> dict:
    rows = {"tuning": {"canonical": tuning}, "heldout": {"canonical": held}}
    return next(v for v in ra.range_verdicts(rows, round1 or []) if v["context"] == "canonical")


def test_round_two_waits_for_every_cell_then_holds_out_its_choice_at_half_the_alpha():
    tuned_t = row("AB-canonical-tuned", fifty(30_000, 40))
    partial = range_rows({k: v for k, v in ALL_RANGES.items() if k != "range8"})
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("WR-canonical-range4", [1_000] * 50)]
    early = range_verdict([tuned_t, *partial], held)  # 4 of 5: no choice yet, whatever the held-out runs say
    assert (early["chosen"], early["verdict"]) == (None, "waiting") and "4 of 5" in early["why"]
    tuning = [tuned_t, *range_rows(ALL_RANGES)]
    v = range_verdict(tuning, [])
    assert (v["chosen"], v["verdict"]) == ("WR-canonical-range4", "waiting")
    # held out: range4 50/50 at 1,000 against tuned 25/50: changes; the rule's p is below ALPHA / 2
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("WR-canonical-range4", [1_000] * 50)]
    v = range_verdict(tuning, held)
    assert v["verdict"] == "changes" and v["p"] < ra.RANGE_ALPHA == ra.ALPHA / 2
    # a held-out win of another WR row does not count: the tuning seeds chose range4
    other = [
        row("AB-canonical-tuned", fifty(50_000, 25)),
        row("WR-canonical-range4", fifty(50_000, 25)),
        row("WR-canonical-range8", [1_000] * 50),
    ]
    assert range_verdict(tuning, other)["verdict"] == "stays"
    # fewer solved than the preset row: stays, however low the mean
    fewer = [row("AB-canonical-tuned", fifty(60_000, 45)), row("WR-canonical-range4", fifty(1_000, 40))]
    assert range_verdict(tuning, fewer)["verdict"] == "stays"


def test_round_two_compares_with_round_ones_result_and_a_p_between_the_alphas_stays():
    tuning = [row("AB-canonical-tuned", fifty(30_000, 40)), *range_rows(ALL_RANGES)]
    round1 = [{"context": "canonical", "chosen": "AB-canonical-cma300", "verdict": "changes"}]
    assert ra.preset_row_id("canonical", round1) == "AB-canonical-cma300"
    assert ra.preset_row_id("canonical", [{**round1[0], "verdict": "stays"}]) == "AB-canonical-tuned"
    held = [
        row("AB-canonical-tuned", fifty(50_000, 25)),
        row("WR-canonical-range4", [1_000] * 50),
        row("AB-canonical-cma300", [900] * 50),
    ]
    v = range_verdict(tuning, held, round1)
    assert v["reference"] == "AB-canonical-cma300" and v["verdict"] == "stays"  # above round 1's winner
    # a p in [ALPHA / 2, ALPHA): round 1's rule would change the preset, round 2's does not
    ref = fifty(50_000, 30)
    for k in range(30, 50):
        cand = fifty(40_000, k)
        p = ra.permutation_test_means(cand, ref)
        if ra.RANGE_ALPHA <= p < ra.ALPHA:
            break
    else:
        pytest.fail("no candidate with p between the alphas")
    held = [row("AB-canonical-tuned", ref), row("WR-canonical-range4", cand)]
    assert range_verdict(tuning, held)["verdict"] == "stays"


def test_a_range_row_is_never_a_round_one_candidate():
    tuning = [*TUNING_CHOOSES_CMA, row("WR-canonical-range4", [500] * 50)]
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("AB-canonical-cma300", [1_000] * 50)]
    assert verdicts(tuning, held)["chosen"] == "AB-canonical-cma300"
    (c,) = ra.targets_check({"tuning": {"canonical": tuning}, "heldout": {"canonical": held}})
    assert c["chosen"] == "AB-canonical-cma300"


def test_round_twos_choice_stands_beside_the_other_methods_and_is_named_the_preset_when_it_wins():
    other = {"method": "CMA-ES (pycma)", "seeds": "0-49", "stats": row("AB-canonical-tuned", [800] * 50)["stats"]}
    tuning = [row("AB-canonical-tuned", fifty(30_000, 40)), *range_rows(ALL_RANGES)]
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("WR-canonical-range4", [1_000] * 50)]
    rows = {"tuning": {"canonical": tuning}, "heldout": {"canonical": held}}
    ranges = ra.range_verdicts(rows, ra.preset_verdicts(rows))
    text = "\n".join(ra.beside_lines(rows, {"canonical": [other]}, ra.preset_verdicts(rows), ranges))
    assert (
        "| canonical | CGPANN range4 (round 2's choice, the preset) | held-out seeds 1000-1049 | 50/50 | 1,000" in text
    )
    assert "| canonical | CGPANN tuned (the sweep's setting) |" in text
    lost = [row("AB-canonical-tuned", fifty(50_000, 25)), row("WR-canonical-range4", fifty(50_000, 25))]
    rows = {"tuning": {"canonical": tuning}, "heldout": {"canonical": lost}}
    ranges = ra.range_verdicts(rows, ra.preset_verdicts(rows))
    text = "\n".join(ra.beside_lines(rows, {"canonical": [other]}, ra.preset_verdicts(rows), ranges))
    assert "CGPANN range4 (round 2's choice) |" in text and "CGPANN tuned (the sweep's setting, the preset) |" in text


def test_round_twos_choice_is_checked_against_the_target_held_out_when_it_can_be():
    tuning = [row("AB-canonical-tuned", fifty(30_000, 40)), *range_rows(ALL_RANGES)]
    rows = {"tuning": {"canonical": tuning}, "heldout": {"canonical": []}}
    v = ra.range_verdicts(rows, [])[0]
    t = ra.range_target(rows, v)  # range4 on the tuning seeds: 48 at 4,000 and 2 failed, mean 7,840: provisional
    assert t["seeds"] == "provisional, tuning seeds" and not t["check"]["met"]
    assert ra.check_text(t).startswith("not met: mean 3.3x the target")
    held = [row("AB-canonical-tuned", fifty(50_000, 25)), row("WR-canonical-range4", [2_400] * 49 + [2_400])]
    rows["heldout"]["canonical"] = held
    v = ra.range_verdicts(rows, [])[0]
    t = ra.range_target(rows, v)  # exactly at the bounds: mean 2,400, 50/50, generalization 200 >= 194
    assert t["seeds"] == "held-out seeds 1000-1049" and t["check"]["met"]
    text = ra.range_answer(rows, [v])
    assert "the tuning seeds chose WR-canonical-range4" in text and "target: met" in text
    assert "`--preset tuned` now adds its fields" in text
