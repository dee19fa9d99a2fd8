"""The issue-26 operator ablation: its cells (analysis/cells.py) and its command (python -m analysis.sweep --ablation).

The expected configurations are written out by hand from cgpann/presets.py's documented tuned settings
(issue 13: canonical 5x5, arity 6, 1 output, tanh, probability mode, rate 0.1; paper task 5x5, arity 5,
1 output, tanh, probability mode, rate 0.03) and the paper's headline cell (15x15, arity 6, 4 outputs,
sigmoid+tanh, count mode, rate 0.1), not read from the code under test.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
from pathlib import Path

import pytest

from analysis import sweep
from analysis.cells import NO_DAMPING_FORM, Settings, ablation_cells, define_cells, excluded_combos
from cgpann.methods.cgpann import CGPANNConfig, run_cgpann, run_cgpann_reference
from cgpann.task import make_task

ROOT = Path(__file__).resolve().parents[1]
CANONICAL_TUNED = {
    "rows": 5,
    "cols": 5,
    "arity": 6,
    "outputs": 1,
    "functions": ("tanh",),
    "mutation_mode": "probability",
    "mutation_rate": 0.1,
}
PAPER_TUNED = {**CANONICAL_TUNED, "arity": 5, "mutation_rate": 0.03}
PAPER_SETTINGS = {
    "rows": 15,
    "cols": 15,
    "arity": 6,
    "outputs": 4,
    "functions": ("sigmoid", "tanh"),
    "mutation_mode": "count",
    "mutation_rate": 0.1,
}


def by_id() -> dict:
    """The default ablation cells by id."""
    return {c.id: c for c in ablation_cells()}


def test_the_cells_of_every_context_exist():
    cells = by_id()
    combos = [
        "paper",
        "tuned",
        "single",
        "sigma0.3",
        "sigma0.3-lognormal",
        "one-fifth",
        "grow1-50",
        "single+sigma0.3",
        "single+sigma0.3-lognormal",
        "sigma0.3-lognormal+grow1-50",
        "sigma0.3-lognormal+one-fifth",
        "cma300",
        "cma200-every25",
    ]
    expected = {f"AB-{ctx}-{c}" for ctx in ("canonical", "paper-zero", "paper-t4", "nv") for c in combos}
    # Gruau's damping fitness: every combination but the CMA-ES hybrid, which tunes on decisions survived
    expected |= {f"AB-gruau-{c}" for c in combos if not c.startswith("cma")}
    assert set(cells) == expected
    assert all(c.group == "ablation" and c.config.max_evals == 100_000 for c in cells.values())
    # a context's cell glob selects that context only ("nv", not "canonical-nv", for the canonical task without
    # velocities)
    assert {cid for cid in cells if fnmatch.fnmatch(cid, "AB-canonical-*")} == {f"AB-canonical-{c}" for c in combos}


def test_the_contexts_without_velocities_are_their_tuned_presets_plus_the_operators_by_hand():
    cells = by_id()
    nv = make_task("canonical-nv", init="canonical")
    memory = {"rows": 1, "cols": 100, "levels_back": 25, "output_feedback": True}
    hand = CGPANNConfig(task=nv, max_evals=100_000, **{**CANONICAL_TUNED, **memory, "weight_sigma": 0.3})
    assert cells["AB-nv-sigma0.3"].config == hand
    assert (nv.observe, nv.fitness) == ("positions", "steps")
    gruau = make_task("gruau", init="canonical")
    hand = CGPANNConfig(
        task=gruau, max_evals=100_000, **{**CANONICAL_TUNED, "recurrence": 0.5, "mutation_mode": "single"}
    )
    assert cells["AB-gruau-single"].config == hand and gruau.fitness == "damping"
    assert sweep.CellGroup(cells["AB-gruau-single"], (0,)).context == "gruau"
    assert sweep.CellGroup(cells["AB-nv-tuned"], (0,)).context == "nv"
    assert excluded_combos("gruau") == {n: NO_DAMPING_FORM for n in ("cma300", "cma200-every25")}
    assert excluded_combos("nv") == {} and excluded_combos("canonical") == {}


@pytest.mark.parametrize("ctx", ["nv", "gruau"])
def test_every_operator_cell_without_velocities_runs_the_same_compiled_and_in_the_reference_es(ctx):
    """The compiled loop and the plain-Python reference ES give the same run for every combination with memory."""
    for cid, cell in by_id().items():
        if cid.startswith(f"AB-{ctx}-") and not cid.endswith("-paper"):
            cfg = dataclasses.replace(cell.config, max_evals=300)
            a, b = run_cgpann(cfg, 3).as_dict(), run_cgpann_reference(cfg, 3).as_dict()
            a.pop("wall_time"), b.pop("wall_time")
            assert a == b, cid


def test_sigma_lognormal_cell_is_the_tuned_config_plus_exactly_two_fields():
    cells = by_id()
    hand = CGPANNConfig(
        task=make_task("canonical", init="canonical"),
        max_evals=100_000,
        weight_sigma=0.3,
        sigma_adaptation="lognormal",
        **CANONICAL_TUNED,
    )
    assert cells["AB-canonical-sigma0.3-lognormal"].config == hand
    tuned = cells["AB-canonical-tuned"].config.as_dict()
    cell = cells["AB-canonical-sigma0.3-lognormal"].config.as_dict()
    assert {k: v for k, v in cell.items() if tuned.get(k, "absent") != v} == {
        "weight_sigma": 0.3,
        "sigma_adaptation": "lognormal",
    }
    assert set(tuned) <= set(cell)
    assert "weight sigma 0.3 lognormal" in cells["AB-canonical-sigma0.3-lognormal"].label


def test_reference_rows_and_the_paper_task_contexts_by_hand():
    cells = by_id()
    zero, canon = make_task("paper", init="zero"), make_task("paper", init="canonical")
    assert cells["AB-paper-zero-tuned"].config == CGPANNConfig(task=zero, max_evals=100_000, **PAPER_TUNED)
    # the paper task from the canonical start uses the paper-zero tuned setting (only the start differs)
    assert cells["AB-paper-t4-tuned"].config == CGPANNConfig(task=canon, max_evals=100_000, **PAPER_TUNED)
    assert cells["AB-paper-t4-paper"].config == CGPANNConfig(task=canon, max_evals=100_000, **PAPER_SETTINGS)
    assert cells["AB-canonical-paper"].config == CGPANNConfig(
        task=make_task("canonical", init="canonical"), max_evals=100_000, **PAPER_SETTINGS
    )
    grow = cells["AB-paper-zero-grow1-50"].config
    assert grow == CGPANNConfig(task=zero, max_evals=100_000, cols_start=1, grow_after=50, **PAPER_TUNED)
    single = cells["AB-canonical-single"].config
    assert single == CGPANNConfig(
        task=make_task("canonical", init="canonical"),
        max_evals=100_000,
        **{**CANONICAL_TUNED, "mutation_mode": "single"},
    )


def test_the_study_cells_are_unchanged_by_the_ablation():
    """Every committed study folder's cells are still defined (the full one's in the same order); no AB-* cell joined."""
    ids = [c.id for c in define_cells(Settings())]
    assert not [i for i in ids if i.startswith("AB-")]
    held = list(json.loads((ROOT / "results" / "study-mujoco" / "study.json").read_text())["cells"])
    assert held == ids  # the full study folder (42 cells): same ids, same order
    for name in ("study-analytic", "table4-analytic"):
        sub = list(json.loads((ROOT / "results" / name / "study.json").read_text())["cells"])
        assert set(sub) <= set(ids)


@pytest.mark.parametrize(
    ("spec", "named"),
    [
        ("x=weight_sigma:5", "weight sigma"),
        ("x=sigma:0.3", "'sigma'"),
        ("x=mutation_mode:count", "mutation_mode"),
        ("x=sigma_adaptation:lognormal", "weight_sigma"),
        ("x=cols_start:9", "cols_start"),
        ("x=weight_sigma", "field:value"),
        ("tuned=weight_sigma:0.5", "'tuned' is taken"),
        ("a/b=weight_sigma:0.5", "may hold only"),
    ],
)
def test_a_bad_operator_is_refused_naming_it(tmp_path, capsys, spec, named):
    out = tmp_path / "ab"
    with pytest.raises(SystemExit) as exc:
        sweep.main(["--ablation", "--report-only", "--operators", spec, "--out", str(out)])
    assert exc.value.code == 2
    assert named in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written


def test_ablation_options_need_ablation(tmp_path, capsys):
    with pytest.raises(SystemExit):
        sweep.main(["--runs", "2", "--out", str(tmp_path / "s")])
    assert "options of --ablation" in capsys.readouterr().err


def test_an_extra_combination_is_a_cell_and_the_report_shows_unrun_cells(tmp_path):
    out = tmp_path / "ab"
    code = sweep.main(
        [
            "--ablation",
            "--report-only",
            "--runs",
            "2",
            "--cells",
            "AB-canonical-tuned",
            "AB-canonical-s05",
            "--operators",
            "s05=weight_sigma:0.5,sigma_adaptation:lognormal",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    text = (out / "report-tuning.md").read_text()
    assert "| AB-canonical-s05 | tuned + weight sigma 0.5 lognormal | 0/2 runs done |" in text
    assert "| AB-canonical-tuned | tuned | 0/2 runs done |" in text
    assert "AB-paper-zero" not in text
    with pytest.raises(SystemExit):  # a sweep refuses the ablation's folder
        sweep.main(["--report-only", "--out", str(out)])
