"""The committed study results are reproduced by the current code, seed for seed.

If this fails, the code no longer produces the committed runs: either the change is a
bug, or the study must be re-run and the results committed again. The committed runs
were made by the compiled loop (cgpann/loop.py); one run of the Python loop before it is
kept as test data (reproduced by the reference loop with that loop's genome draws).
"""

import json
from pathlib import Path

import pytest

from cgpann.baselines import WeightsESConfig, run_weights_es
from cgpann.experiment import RunConfig, run_evolution

ROOT = Path(__file__).resolve().parents[1] / "results"
# a MuJoCo run of the previous (Python) loop (made at 313f6bb4; committed in results/study-mujoco by 278c3e88)
PYTHON_LOOP_RUN = Path(__file__).resolve().parent / "data" / "python-loop-mujoco-II-5x5-r0.1-o1-seed-18.json"


@pytest.mark.parametrize(
    ("folder", "cell", "seed"),
    [
        ("study-analytic", "II-5x5-r0.1-o1", 7),
        ("study-analytic", "II-10x10-r0.1-o1", 3),
        ("study-analytic", "IV-weights-es", 5),
        ("table4-analytic", "T4-canonical-cgpann", 49),
        ("table4-analytic", "IV-cgpann", 7),
        ("table4-analytic", "T4-canonical-weights-es", 2),
        ("table4-analytic", "IV-random-search", 0),
        ("study-mujoco", "II-10x10-r0.2-o1", 44),
        ("study-mujoco", "IV-weights-es", 2),
    ],
)
def test_committed_run_is_reproduced(folder, cell, seed):
    doc = json.loads((ROOT / folder / "runs" / cell / f"seed-{seed}.json").read_text())
    if doc["config"]["method"] == "weights-es":
        r = run_weights_es(WeightsESConfig.from_dict(doc["config"]), seed)
    else:
        r = run_evolution(RunConfig.from_dict(doc["config"]), seed)
    rec = doc["result"]
    assert (r.evaluations, r.best_fitness, r.success) == (rec["evaluations"], rec["best_fitness"], rec["success"])
    assert r.history == rec["history"]


def test_runs_of_the_python_loop_are_reproduced():
    """A run of the Python loop before the compiled one: the reference loop with that loop's genome draws gives it."""
    from cgpann.experiment import run_evolution_reference

    doc = json.loads(PYTHON_LOOP_RUN.read_text())
    r = run_evolution_reference(RunConfig.from_dict(doc["config"]), doc["seed"], draw="python-loop")
    rec = doc["result"]
    assert (r.evaluations, r.best_fitness, r.success, r.history) == (
        rec["evaluations"],
        rec["best_fitness"],
        rec["success"],
        rec["history"],
    )
