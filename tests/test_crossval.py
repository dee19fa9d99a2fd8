"""The cross-validation report runs in quick mode and writes both files with the expected keys."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analysis import crossval

SECTIONS = ("accelerations", "trajectories", "euler_vs_rk4", "energy", "friction")


def test_quick_run_writes_report(tmp_path):
    results = crossval.run(quick=True, seed=1)
    for key in ("config", "versions", "physics", "survival", *SECTIONS):
        assert key in results
    assert results["config"]["seed"] == 1 and results["config"]["quick"]
    for pkg in ("numpy", "mujoco", "numba", "python"):
        assert results["versions"][pkg]
    md = crossval.to_markdown(results)
    for heading in ("## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "### Decision"):
        assert heading in md
    jp, mp = crossval.write(results, tmp_path / "out")
    loaded = json.loads(jp.read_text())
    assert set(SECTIONS) <= set(loaded)
    assert mp.read_text() == md
    # the round-off claims hold even at quick sizes
    off = loaded["accelerations"]["comparisons"]["friction off (analytic off vs mujoco off)"]["sliding"]
    assert max(v["max_rel"] for v in off.values()) < 1e-9
    rk4 = loaded["trajectories"]["cases"]["rk4, friction off"]
    assert rk4["at_decision"]["10"]["max"] < 1e-9
    assert len(rk4["p50_curve"]) == loaded["config"]["n_traj_decisions"] + 1
    # RK4 energy drift over 400 decisions (seed 1): measured 3.6246e-7 on both backends (9 digits), 1.376e-8 with
    # 4 substeps (ratio 26.3: order 4-5); one 0.02 s step per decision would give >= 16x the bound below.
    energy_cases = loaded["energy"]["cases"]
    drift = energy_cases["analytic rk4"]["max_abs_rel_drift"]
    assert drift < 1e-6 and drift == pytest.approx(energy_cases["mujoco rk4"]["max_abs_rel_drift"], rel=1e-6)
    assert 16 < drift / energy_cases["analytic rk4 (4 substeps)"]["max_abs_rel_drift"] < 34


def test_cli_main(tmp_path, monkeypatch, capsys):
    """--quick without --out writes to runs/crossval-quick, never the committed results/, and says so."""
    monkeypatch.chdir(tmp_path)
    assert crossval.main(["--quick"]) == 0
    out = tmp_path / "runs" / "crossval-quick"
    assert (out / "crossval.md").exists() and (out / "crossval.json").exists()
    assert not (tmp_path / "results").exists()
    captured = capsys.readouterr()
    assert "# Cross-validation" in captured.out
    assert "wrote runs/crossval-quick/crossval.md and runs/crossval-quick/crossval.json" in captured.err
    assert crossval.DEFAULT_OUT == Path("results/crossval")  # the full run still regenerates the committed report


def test_reversed_gravity_section_agrees_to_roundoff_and_has_teeth():
    rg = crossval.reversed_gravity(n_acc=200, n_starts=4, n_decisions=60, seed=2)
    assert rg["analytic_printed_is_flipped_gravity_bitwise"]
    for res in rg["accelerations"].values():
        assert max(v["max_rel"] for v in res.values()) < 1e-9  # section 1's round-off bound
    assert set(rg["cases"]) == {f"{i}, friction {f}" for i in ("rk4", "semi-implicit") for f in ("off", "coulomb")}
    for c in rg["cases"].values():
        assert c["at_decision"]["10"]["max"] < 1e-12 and c["roundoff_within_bound"]
    assert rg["control_correct_vs_mujoco_flipped"]["at_decision"]["1"]["p50"] > 1e-3  # the upright system is far away
    # hanging poles: the pole modes of the linearization at zero are stable oscillations
    assert all(re <= 1e-9 for re, _ in rg["eigenvalues_at_zero"])
    md = "\n".join(crossval.reversed_gravity_md(rg))
    assert "## 6." in md and "Verdict: accelerations agree" in md
