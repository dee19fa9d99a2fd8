"""The evolve and generalize commands: outputs, bad input, exit codes."""

import json
import subprocess
import sys

import numpy as np
import pytest
from independent import generalization_successes

from cgpann import evolve, generalize
from cgpann.genome import Genome, GenomeSpec
from cgpann.starts import gruau_starts


def test_evolve_writes_summary_and_champions(tmp_path):
    out = tmp_path / "run"
    rc = evolve.main(
        [
            "--runs",
            "3",
            "--workers",
            "2",
            "--seed",
            "1",
            "--goal",
            "100",
            "--max-evals",
            "5000",
            "--out",
            str(out),
            "--generalize",
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == [1, 2, 3] and summary["completed"] == 3
    assert {"mean", "median", "std", "success_rate"} <= set(summary["stats"])
    assert summary["versions"]["numpy"] and summary["config"]["task"]["goal"] == 100
    assert len(summary["runs"]) == 3 and all("evaluations" in r for r in summary["runs"])
    for seed in (1, 2, 3):
        champ = Genome.load(out / "champions" / f"seed-{seed}.json")
        assert champ.meta["seed"] == seed
        assert champ.meta["generalization"]["successes"] == generalization_successes(champ)
    assert "generalization" in summary


def test_parallel_and_serial_runs_agree(tmp_path):
    args = ["--runs", "2", "--seed", "4", "--goal", "100", "--max-evals", "3000"]
    assert evolve.main([*args, "--workers", "1", "--out", str(tmp_path / "a")]) == 0
    assert evolve.main([*args, "--workers", "2", "--out", str(tmp_path / "b")]) == 0
    a, b = (json.loads((tmp_path / d / "summary.json").read_text())["runs"] for d in "ab")
    strip = [{k: v for k, v in r.items() if k != "wall_time"} for r in a]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time"} for r in b]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--rows", "0"], "positive integer"),
        (["--arity", "0"], "positive integer"),
        (["--mutation-rate", "0"], "(0, 1]"),
        (["--mutation-rate", "1.5"], "(0, 1]"),
        (["--backend", "bullet"], "invalid choice"),
        (["--backend", "mujoco", "--integrator", "euler"], "no explicit Euler"),
        (["--cart-friction", "sticky"], "--cart-friction: invalid choice"),
        (["--backend", "mujoco", "--equations", "printed-2"], "printed-2"),
        (["--angle-limit", "-1"], "--angle-limit"),
        (["--task", "cartpole"], "--task: invalid choice"),
        (["--out", "/proc/forbidden"], "cannot write"),
    ],
)
def test_bad_input_is_a_clear_error_without_traceback(args, message):
    p = subprocess.run(
        [sys.executable, "-m", "cgpann.evolve", *args, "--runs", "1", "--max-evals", "5"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    assert message in p.stderr and "Traceback" not in p.stderr


def test_generalize_command(tmp_path, capsys, analytic):
    g = Genome.random(GenomeSpec(rows=3, cols=3), np.random.default_rng(0))
    g.meta = {"physics": analytic.describe()}
    path = tmp_path / "c.json"
    g.save(path)
    assert generalize.main([str(path), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    expect = generalization_successes(g)  # counted by an independent closed loop
    assert res["successes"] == expect and res["total"] == 625


def test_generalize_rejects_a_corrupt_champion(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    p = subprocess.run(
        [sys.executable, "-m", "cgpann.generalize", str(bad)], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2 and "not valid JSON" in p.stderr and "Traceback" not in p.stderr


def test_gruau_grid():
    s = gruau_starts()
    assert s.shape == (625, 6) and np.all(s[:, 4:] == 0)
    assert np.isclose(s[:, 0].max(), 0.9 * 2.16) and np.isclose(s[:, 2].min(), -0.9 * 0.06283152)
    assert len(np.unique(s[:, :4], axis=0)) == 625


def ctrl_c_interrupts() -> None:
    """In the child: SIGINT as a terminal's Ctrl-C finds it (a suite started in the background ignores SIGINT)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_interrupted_evolve_keeps_every_finished_run(tmp_path):
    """Ctrl-C (SIGINT to the process group) mid-batch: exit 130, finished runs and their champions kept."""
    import os
    import signal
    import time

    out = tmp_path / "int"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cgpann.evolve",
            "--runs",
            "20",
            "--workers",
            "2",
            "--max-evals",
            "20000",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=ctrl_c_interrupts,
    )
    summary = out / "summary.json"
    deadline = time.time() + 120
    while time.time() < deadline and not (summary.exists() and json.loads(summary.read_text())["completed"] >= 1):
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    doc = json.loads(summary.read_text())
    assert doc["interrupted"] is True and 1 <= doc["completed"] < 20
    for run in doc["runs"]:
        assert Genome.load(out / "champions" / f"seed-{run['seed']}.json").meta["seed"] == run["seed"]
    assert "Traceback" not in err
