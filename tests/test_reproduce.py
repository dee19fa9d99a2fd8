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


# NEAT, CMA-ES and CoSyNE (cgpann/methods/) run their own loops, and each needs its optional package (the extra
# baselines, pinned: neat-python 2.0.0, pycma 4.6.0). The CMA-ES cases are short runs on purpose: pycma's linear
# algebra goes through numpy's OpenBLAS, whose kernel depends on the CPU (versions()["openblas_core"]); its round-off
# changes a CMA-ES run once it changes a ranking, so the long committed CMA-ES runs (canonical seed 1: 1,102
# evaluations) come out otherwise on this machine's Haswell kernel (2,372). Runs that succeed within a few hundred
# evaluations reproduce on both (results/table4-decisions re-made the cell on Haswell: seed 12 the same run, seed 1 not).
@pytest.mark.parametrize(
    ("folder", "cell", "seed", "package"),
    [
        ("table4-analytic", "T4-canonical-cma-es", 12, "cma"),
        ("table4-analytic", "T4-paper-cma-es", 17, "cma"),
        ("table4-analytic", "T4-canonical-neat", 14, "neat"),
        ("table4-analytic", "T4-canonical-cosyne", 8, None),
        ("table4-analytic", "T4-paper-cosyne", 9, None),
    ],
)
def test_committed_method_run_is_reproduced(folder, cell, seed, package):
    """A committed NEAT / CMA-ES / CoSyNE run: same evaluations, history and champion network from its seed."""
    if package is not None:
        pytest.importorskip(package)
    from cgpann.methods import METHODS

    run_dir = ROOT / folder / "runs" / cell
    doc = json.loads((run_dir / f"seed-{seed}.json").read_text())
    method = METHODS[doc["config"]["method"]]
    r = method.run(method.config_class.from_dict(doc["config"]), seed)
    rec = doc["result"]
    assert (r.evaluations, r.best_fitness, r.success) == (rec["evaluations"], rec["best_fitness"], rec["success"])
    assert r.history == rec["history"]
    # the champion's network: its structure exactly; its weights to 1e-6, as the kernels' round-off moves a
    # CMA-ES sample in its last digits (canonical seed 12's first weight: 0.223593977996 committed, 0.223593977732
    # with the Haswell kernel) without changing the run
    nodes, committed = r.champion.to_json()["nodes"], json.loads((run_dir / doc["champion_file"]).read_text())["nodes"]
    assert [{**n, "weights": len(n["weights"])} for n in nodes] == [
        {**n, "weights": len(n["weights"])} for n in committed
    ]
    assert [n["weights"] for n in nodes] == [pytest.approx(n["weights"], rel=0, abs=1e-6) for n in committed]


def test_versions_record_what_fixes_a_method_run():
    """versions() names the installed pycma and neat-python (the modules' own version strings) and OpenBLAS's kernel."""
    cma, neat = pytest.importorskip("cma"), pytest.importorskip("neat")
    from cgpann.provenance import versions

    v = versions()
    assert v["cma"] == cma.__version__ and v["neat-python"] == neat.__version__
    assert v["openblas_core"] is None or (isinstance(v["openblas_core"], str) and v["openblas_core"])
