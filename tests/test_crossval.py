"""The cross-validation report runs in quick mode and writes both files with the expected keys."""

from __future__ import annotations

import json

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
    assert loaded["energy"]["cases"]["analytic rk4"]["max_abs_rel_drift"] < 1e-5


def test_cli_main(tmp_path, capsys):
    assert crossval.main(["--quick", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "crossval.md").exists() and (tmp_path / "crossval.json").exists()
    assert "# Cross-validation" in capsys.readouterr().out
