"""The settings sweep of the tasks without velocities (analysis.sweep --contexts canonical-nv gruau; issue 22).

Grid counts are worked out by hand from the grid's definition; the stage choice is checked on
hand-made run files whose winner follows from the documented ranking; the preset of these tasks
is missing until their sweep has run, and says how to make it.
"""

import dataclasses
import json
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from analysis import sweep
from analysis.cells import NONMARKOV_RECURRENCE
from analysis.study import RUN_FORMAT, run_path
from cgpann import presets
from cgpann.evolve import main as evolve_main
from cgpann.task import make_task

ROOT = Path(__file__).resolve().parent.parent


def test_the_nonmarkov_grid_counts_and_its_base():
    g, plan = sweep.NV_FULL, sweep.NONMARKOV
    screen = sweep.screen_groups(g, plan)
    # per context: 4 shapes x 5 recurrence p x 2 feedback x 1 mode x 4 rates = 160; two contexts
    assert len(screen) == 2 * 160 and len({(x.context, x.storage) for x in screen}) == 320
    assert {x.context for x in screen} == {"canonical-nv", "gruau"}
    assert {x.setting.recurrence for x in screen} == {0.0, 0.1, 0.3, 0.5, 0.7}
    assert {x.setting.feedback for x in screen} == {False, True}
    # the screen starts from the canonical task's tuned setting (5x5, arity 6, 1 output, tanh, probability 0.1)
    assert {(x.setting.arity, x.setting.outputs, x.setting.functions) for x in screen} == {(6, 1, ("tanh",))}
    assert {x.setting.mode for x in screen} == {"probability"}
    assert {x.budget for x in screen} == {10_000} and {x.seeds for x in screen} == {tuple(range(8))}
    best = sweep.Setting(rows=10, cols=10, arity=6, outputs=1, functions=("tanh",), mode="probability", rate=0.03)
    best = best.replace(recurrence=0.3, feedback=True)
    refine = g.refine_settings(best)
    # 5 arities x 2 outputs x 2 function sets = 20, then 2 modes x 6 rates = 12; the best itself is in both: 31
    assert len(refine) == 31 and len(set(refine)) == 31 and best in refine
    assert all((s.shape, s.recurrence, s.feedback) == ("10x10", 0.3, True) for s in refine)
    # the markov sweep's grids are untouched: 3 contexts x 4 shapes x 2 modes x 6 rates; 5 x 2 x 2 refine
    assert len(sweep.screen_groups(sweep.FULL)) == 144
    assert len(sweep.FULL.refine_settings(sweep.PAPER_SETTING)) == 20
    # a setting without memory keeps the id of the committed results/sweep run folders
    assert sweep.PAPER_SETTING.id == "15x15-a6-o4-sigm+tanh-coun-r0.1"
    assert "recurrence" not in sweep.PAPER_SETTING.options() and "output_feedback" not in sweep.PAPER_SETTING.options()
    assert (best.options()["recurrence"], best.options()["output_feedback"]) == (0.3, True)
    assert best.id == "10x10-a6-o1-tanh-prob-r0.03-p0.3-fb"
    assert sweep.Setting.from_options(best.options()) == best


def test_the_held_out_stage_compares_with_the_nv_cells_cgpann_rows():
    g, plan = sweep.NV_FULL, sweep.NONMARKOV
    tuned = sweep.NV_BASE.replace(rows=15, cols=15, recurrence=0.5)
    groups = sweep.heldout_groups(g, {"canonical-nv": tuned, "gruau": tuned}, plan)
    assert len(groups) == 2 * 3  # tuned, feedforward, recurrent p 0.3, per context
    refs = {x.setting for x in groups} - {tuned}
    assert refs == {sweep.NV_BASE, sweep.NV_BASE.replace(recurrence=NONMARKOV_RECURRENCE)}
    assert sweep.NV_BASE.options() == presets.TUNED["canonical"]  # the NV-*-cgpann cells' setting
    assert all(x.seeds == tuple(range(1000, 1050)) and x.generalize and x.budget == 100_000 for x in groups)
    # a tuned setting equal to a reference is run once
    same = sweep.heldout_groups(g, {"gruau": sweep.NV_BASE.replace(recurrence=0.3)}, plan)
    assert len(same) == 2


def test_contexts_select_a_plan_and_its_folder(tmp_path):
    assert sweep.plan_of(None) is sweep.MARKOV and sweep.MARKOV.out == "results/sweep"
    nv = sweep.plan_of(["gruau", "canonical-nv"])
    assert nv.kind == "nonmarkov" and nv.tuned == ("canonical-nv", "gruau") and nv.out == "results/sweep-nonmarkov"
    assert sweep.plan_of(["gruau"]).heldout == ("gruau",)
    assert sweep.plan_of(["paper-zero"]).heldout == ("paper-zero", "paper-t4")
    with pytest.raises(ValueError, match="one sweep only"):
        sweep.plan_of(["canonical", "gruau"])
    with pytest.raises(SystemExit):
        sweep.main(["--ablation", "--contexts", "gruau", "--report-only", "--out", str(tmp_path / "ab")])
    for ctx in ("canonical-nv", "gruau"):
        assert sweep.context_task(ctx, 100_000) == make_task(ctx)


def write_runs(out: Path, grid: sweep.Grid, ctx: str, setting: sweep.Setting, results: list[tuple]) -> None:
    """Hand-made screen run files: (success, evaluations, best fitness) per seed."""
    group = sweep.Group("screen", ctx, setting, grid.screen_budget, grid.screen_seeds)
    cfg = group.config(grid)
    for seed, (ok, evals, best) in zip(grid.screen_seeds, results, strict=True):
        p = run_path(out, group.storage, seed)
        p.parent.mkdir(parents=True, exist_ok=True)
        result = {
            "seed": seed,
            "success": ok,
            "evaluations": evals,
            "evaluations_performed": evals,
            "best_fitness": best,
            "wall_time": 0.1,
        }
        doc = {"format": RUN_FORMAT, "seed": seed, "config": cfg.as_dict(), "result": result, "champion_file": None}
        p.write_text(json.dumps(doc))


def hand_grid(feedbacks: tuple[bool, ...]) -> sweep.NonMarkovGrid:
    """A screen of one shape x recurrence {0, 0.3} x the given feedback, 2 seeds, budget 10,000."""
    return dataclasses.replace(
        sweep.NV_FULL,
        shapes=((5, 5, None),),
        recurrences=(0.0, 0.3),
        feedbacks=feedbacks,
        screen_rates=(0.1,),
        screen_seeds=(0, 1),
    )


def best_screened(tmp_path: Path, ctx: str, runs: dict[tuple[float, bool], list[tuple]]) -> sweep.Setting:
    """The screen's choice on a context from hand-made runs per (recurrence, feedback)."""
    grid = hand_grid(tuple(sorted({fb for _, fb in runs})))
    plan = sweep.NONMARKOV.select([ctx])
    for (p, fb), results in runs.items():
        write_runs(tmp_path, grid, ctx, sweep.NV_BASE.replace(recurrence=p, feedback=fb), results)
    sw = sweep.resolve(tmp_path, grid, upto="refine", plan=plan)
    return sw.best_screen[ctx]


def test_damping_progress_is_the_mean_best_score(tmp_path):
    # Nothing succeeds: the tiebreak decides. p 0 reached scores 0 and 1.0 (mean 0.5), p 0.3 0.45 twice (mean 0.45).
    # The mean score prefers p 0; a mean of log10(1 + score) would prefer p 0.3 (0.151 against 0.161).
    b = 10_000
    runs = {(0.0, False): [(False, b, 0.0), (False, b, 1.0)], (0.3, False): [(False, b, 0.45), (False, b, 0.45)]}
    assert math.log10(2) / 2 < math.log10(1.45)  # the hand computation behind the comment above
    assert best_screened(tmp_path / "a", "gruau", runs).recurrence == 0.0
    # A success lowers the mean: it wins over any progress (the feedback setting, one run solved at 4,000).
    runs[(0.0, True)] = [(True, 4_000, 0.2), (False, b, 0.01)]
    runs[(0.3, True)] = [(False, b, 0.0), (False, b, 0.0)]
    assert best_screened(tmp_path / "b", "gruau", runs) == sweep.NV_BASE.replace(feedback=True)


def test_steps_progress_stays_orders_of_magnitude(tmp_path):
    # canonical-nv (steps fitness): p 0 balanced 3,000 decisions twice (mean log10(1+f) = 3.48), p 0.3 0 and 99,999
    # (2.50): the orders of magnitude prefer p 0, though p 0.3's plain mean (49,999.5) is far higher than p 0's.
    b = 10_000
    runs = {(0.0, False): [(False, b, 3_000), (False, b, 3_000)], (0.3, False): [(False, b, 0), (False, b, 99_999)]}
    assert math.log10(3_001) > (math.log10(1) + math.log10(100_000)) / 2
    assert best_screened(tmp_path, "canonical-nv", runs).recurrence == 0.0


def test_no_tuned_setting_yet_for_the_tasks_without_velocities_says_how_to_make_one(tmp_path, capsys, monkeypatch):
    for name in ("canonical-nv", "gruau"):
        monkeypatch.delitem(presets.TUNED, name, raising=False)  # as before the sweep's held-out stage had run
        with pytest.raises(presets.PresetError, match="no tuned CGPANN setting exists yet") as err:
            presets.preset_options("tuned", make_task(name))
        assert presets.NONMARKOV_SWEEP in str(err.value) and f"--task {name}" in str(err.value)
    # the named command is this sweep's command line, for these contexts, into results/sweep-nonmarkov
    args = sweep.build_parser().parse_args(presets.NONMARKOV_SWEEP.split()[3:])
    assert sweep.plan_of(args.contexts).tuned == ("canonical-nv", "gruau") and args.out is None
    with pytest.raises(SystemExit):
        evolve_main(["--task", "canonical-nv", "--preset", "tuned", "--runs", "1", "--out", str(tmp_path / "x")])
    assert "no tuned CGPANN setting exists yet for --task canonical-nv" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_tuned_entries_of_the_tasks_without_velocities_come_from_their_held_out_sweep():
    mine = {k: v for k, v in presets.TUNED.items() if k in sweep.NONMARKOV.tuned}
    path = ROOT / sweep.NONMARKOV.out / "report.json"
    if not path.exists():
        assert not mine, f"TUNED has {sorted(mine)} but {sweep.NONMARKOV.out} holds no sweep report"
        return
    doc = json.loads(path.read_text())
    assert mine == doc["tuned"] and {r["context"] for r in doc["heldout"]} >= set(mine)  # held out, then added


def test_a_tuned_entry_with_memory_is_applied_and_explicit_options_win(tmp_path, monkeypatch):
    entry = sweep.NV_BASE.replace(rows=3, cols=3, recurrence=0.5, feedback=True).options()
    monkeypatch.setitem(presets.TUNED, "canonical-nv", entry)
    out = tmp_path / "ev"
    args = ["--task", "canonical-nv", "--preset", "tuned", "--recurrence", "0.1", "--runs", "1", "--max-evals", "20"]
    args += ["--workers", "1"]
    assert evolve_main([*args, "--out", str(out)]) == 0
    cfg = json.loads((out / "summary.json").read_text())["config"]
    assert (cfg["rows"], cfg["recurrence"], cfg["output_feedback"], cfg["functions"]) == (3, 0.1, True, ["tanh"])
    # the preset's output feedback turned off from the command line
    assert evolve_main([*args, "--no-output-feedback", "--out", str(tmp_path / "off")]) == 0
    cfg = json.loads((tmp_path / "off" / "summary.json").read_text())["config"]
    assert (cfg["rows"], cfg["recurrence"], cfg.get("output_feedback", False)) == (3, 0.1, False)  # off: not recorded


TINY = dataclasses.replace(
    sweep.NV_QUICK,
    shapes=((3, 3, None),),
    recurrences=(0.0, 0.3),
    feedbacks=(False,),
    arities=(6,),
    rates=(0.1,),
    screen_seeds=(0,),
    screen_budget=100,
    confirm_top=1,
    confirm_seeds=(0,),
    heldout_seeds=(1000,),
    budget=200,
)


def test_a_quick_nonmarkov_sweep_runs_end_to_end_and_keeps_its_folder_kind(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sweep.PLANS, "nonmarkov", dataclasses.replace(sweep.NONMARKOV, quick=TINY))
    out = tmp_path / "nv"
    argv = ["--contexts", "canonical-nv", "gruau", "--quick", "--out", str(out), "--workers", "1", "--no-figures"]
    assert sweep.main(argv) == 0
    assert json.loads((out / "sweep.json").read_text())["kind"] == "nonmarkov"
    doc = json.loads((out / "report.json").read_text())
    assert set(doc["tuned"]) == {"canonical-nv", "gruau"}
    assert sum(1 for x in doc["groups"] if x["stage"] == "screen") == 2 * 2  # 1 shape x 2 p x 1 x 1 rate, 2 contexts
    for r in doc["heldout"]:
        assert [x["name"] for x in r["references"]] == ["feedforward", "recurrent"]
        assert r["references"][1]["setting"] == {**presets.TUNED["canonical"], "recurrence": NONMARKOV_RECURRENCE}
        assert r["tuned_stats"]["runs"] == 1 and "paper_stats" not in r
    text = (out / "report.md").read_text()
    assert "tuned vs feedforward" in text and "tuned vs recurrent" in text and "recurrence | 0.3 |" in text
    # beside the study's methods: CGPANN's held-out rows; no study cell, whose budget (100,000) is not this one's
    beside = [r for r in doc["nonmarkov_study"] if r["task"] == "gruau"]
    assert [r["method"].split(" (")[0] for r in beside] == ["CGPANN tuned", "CGPANN feedforward", "CGPANN recurrent"]
    assert "## Where a tuned CGPANN stands among the methods without velocities" in text
    with pytest.raises(SystemExit):  # the markov sweep refuses the folder: a folder keeps its kind
        sweep.main(["--quick", "--out", str(out), "--report-only", "--no-figures"])
    assert "a folder keeps its kind" in capsys.readouterr().err


def test_beside_the_study_only_complete_analytic_cells_of_that_task_on_the_sweeps_terms():
    sw = SimpleNamespace(grid=SimpleNamespace(budget=100_000, goal=100_000))
    st = {"runs": 50, "successes": 3, "generalization": {"all": {"mean": 12.5}}}

    def cell(label, evals=100_000, goal=100_000, backend="analytic", stats=st):
        return {
            "label": label,
            "config": {"max_evals": evals, "task": {"goal": goal}, "backend": backend},
            "stats": stats,
        }

    cells = {
        "NV-gruau-cma-es": cell("kept"),
        "NV-gruau-neat-150-mujoco": cell("MuJoCo: not the sweep's physics", backend="mujoco"),
        "NV-gruau-cosyne": cell("another budget", evals=20_000),
        "NV-gruau-neat-150": cell("another goal", goal=1_000),
        "NV-gruau-neat-1000": cell("incomplete", stats={"runs": 0}),
        "NV-canonical-nv-cma-es": cell("another task"),
    }
    rows = sweep.study_cell_rows(sw, cells, "NV-gruau-", "gruau", "0-49")
    assert [(r["method"], r["task"], r["seeds"], r["stats"]["generalization_mean"]) for r in rows] == [
        ("kept", "gruau", "0-49", 12.5)
    ]
