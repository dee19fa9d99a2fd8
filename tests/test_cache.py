"""numba's on-disk cache is keyed by the package's sources, so a change in one module recompiles its users."""

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

import cgpann
from cgpann.task import PAPER

PROBE = """
import numpy as np
from cgpann.network import Network, network_force
from cgpann.task import PAPER
net = Network(6, np.array([1]), np.array([1]), np.array([[2]]), np.array([[1.0]]), np.array([6]))
s = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
print(network_force(s, np.empty(7), net.arrays(), PAPER.replace(force="continuous").control()))
"""


def _probe(root: Path, home: Path) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(HOME=str(home), PYTHONPATH=str(root))
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, cwd=root, capture_output=True, text=True, timeout=300, check=True
    )
    return float(out.stdout.split()[-1])


def test_a_change_in_an_inlined_module_is_not_hidden_by_the_cache(tmp_path):
    """network_force inlines functions.apply_function: editing functions.py alone must change the result.

    numba validates a cache entry against its own file only, so without the source-keyed
    cache folder the second probe would reuse the first compilation and print 10 * tanh(0.3).
    """
    root = tmp_path / "src"
    shutil.copytree(Path(cgpann.__file__).parent, root / "cgpann", ignore=shutil.ignore_patterns("__pycache__"))
    first = _probe(root, tmp_path)
    assert abs(first - 10 * 0.2913126124515909) < 1e-12  # 10 N * tanh(0.3), continuous force
    f = root / "cgpann" / "functions.py"
    f.write_text(f.read_text().replace("return math.tanh(z)", "return 0.5 * math.tanh(z)"))
    assert _probe(root, tmp_path) == first / 2
    assert len(list((tmp_path / ".cache" / "cgpann" / "numba").iterdir())) == 2  # one folder per source version


def test_the_search_loop_and_the_kernels_are_kept_on_disk_for_both_backends():
    """Every compiled signature of the loop and the kernels has a cache entry: a new process loads, not compiles.

    numba cannot cache a function that takes a function argument or holds an address of this
    process (a ctypes function, a global pointer); such a function would be compiled anew in
    every process (issue 21: 25-31 s per evolve). Reads numba's cache through its dispatcher.
    """
    from cgpann import loop
    from cgpann.genome import Genome, GenomeSpec
    from cgpann.methods.cgpann import CGPANNConfig, run_cgpann
    from cgpann.physics import kernels, make_backend, mujoco_backend
    from cgpann.task import make_task

    dispatchers = [loop.run_chunk, kernels.evaluate_starts]
    net = Genome.random(GenomeSpec(rows=2, cols=2), np.random.default_rng(0)).network()
    for backend in ("analytic", "mujoco"):
        run_cgpann(CGPANNConfig(backend=backend, task=make_task(goal=50), rows=2, cols=2, max_evals=20), 0)
        sim = make_backend(backend)
        sim.evaluate(net, np.zeros((1, 6)), 5)
        sim.trajectory(net, np.zeros(6), 5)
        sim.rollout(np.zeros(6), np.ones(3))
        sim.accelerations(np.zeros((1, 6)), np.ones(1))
        sim.decision(np.zeros(6), 10.0, np.zeros(6), True)
        episode, phys = sim.kernel()
        episode(phys, sim.task.control(), net.arrays(), np.zeros(6), 5)
        dispatchers += list(sim.kernels)
    for d in dispatchers:
        assert d.signatures, d
        for sig in d.signatures:
            assert d._cache.load_overload(sig, d.targetctx) is not None, f"{d.py_func.__qualname__}{sig} is not cached"
    callback = mujoco_backend._coulomb_passive  # the Coulomb friction callback (a cfunc)
    assert callback._cache.load_overload(callback._sig, callback._targetdescr.target_context) is not None


class _OutsidePhys(NamedTuple):
    """A stand-in physics defined outside the package: its episode returns fitness[counter[0]++]."""

    fitness: np.ndarray
    counter: np.ndarray


@numba.njit
def _outside_episode(phys, ctrl, net, start, max_steps):
    n = phys.counter[0]
    phys.counter[0] = n + 1
    return min(phys.fitness[n], max_steps)


class _OutsideSim:
    task = PAPER

    def __init__(self, fitness):
        self.phys = _OutsidePhys(np.asarray(fitness, dtype=np.int64), np.zeros(1, np.int64))

    def physics(self):
        return self.phys


def test_an_episode_from_outside_the_package_runs_in_the_uncached_loop():
    """The cache folder is keyed by the package's sources only, so a loop holding another module's episode is not
    written to it (an edit of that episode would otherwise be hidden by a stale entry)."""
    from cgpann import loop
    from cgpann.genome import GenomeSpec
    from cgpann.mutation import Mutation
    from cgpann.physics import kernels

    kernels.register_episode(_OutsidePhys, _outside_episode)
    sim = _OutsideSim([1, 2, 3, 4, 5, 0, 0, 9, 0, 100])
    assert not kernels.cached(sim.physics()) and kernels.cached(
        kernels.ScriptedPhys(sim.phys.fitness, sim.phys.counter)
    )
    rng = np.random.default_rng(0)
    out = loop.run_search(
        loop.Genotypes(GenomeSpec(rows=2, cols=2), Mutation(0.5)), sim, 100, 50, np.zeros(6), rng, rng, False
    )
    assert (out.evaluations, out.best_fitness, out.history) == (10, 100, [[5, 5], [9, 9], [10, 100]])
    assert any("_OutsidePhys" in str(sig) for sig in loop.run_chunk_uncached.signatures)
    assert not any("_OutsidePhys" in str(sig) for sig in loop.run_chunk.signatures)
