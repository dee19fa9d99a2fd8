"""What keeps older files, runs and imports working: everything here exists only for them.

Four things, each kept because committed results or outside code depend on it:

1. Run files written before tasks existed (:func:`config_fields`). Their configuration
   kept cart friction, start state and goal at the top level (``LEGACY_TASK_KEYS``; a
   cart friction of None meant the backend's default, Coulomb). Committed run and
   champion files of that age (results/, tests/data) are read as the paper task with
   those options, so ``cgpann.methods.config_from_dict`` and ``load_champion`` still
   load them and their runs still reproduce.
2. The Python loop's random draw (``draw="python-loop"``, :func:`python_loop_genome`).
   Before the compiled loop existed, the plain-Python loop drew a random genome in its
   own order (connections, weights, switches, functions, outputs as separate draws).
   The mutation stream of both loops is the same, so with this draw of the initial
   genotypes the compiled loop and its Python reference reproduce, seed for seed, the
   runs that loop committed (tests/data/python-loop-mujoco-II-5x5-r0.1-o1-seed-18.json,
   README "Reproducing the older runs"). Random search draws every genotype afresh and
   has only the compiled draw.
3. Old import paths (``OLD_IMPORT_PATHS``): the cgpann and weights-es methods moved into
   cgpann/methods/ (issue 20), the backend cache into cgpann/physics/. cgpann/experiment.py
   and cgpann/baselines.py keep the old names importable (tests/test_reproduce.py and
   tests/test_loop.py import them so, and so may scripts outside the package), each
   bound to the very object at its new home (tests/test_methods.py checks it).
4. The key order of a recorded cgpann configuration (``CGPANN_CONFIG_KEYS``). Since the
   shared fields (task, backend, integrator, max_evals, model) moved into the methods'
   base class they come first in the dataclass; ``CGPANNConfig.as_dict`` keeps the order
   every committed run, champion and study.json file has, so files written again (a
   report rebuilt over committed runs) differ from the committed ones only where the
   content does.
"""

from __future__ import annotations

import numpy as np

from cgpann.genome import Genome, GenomeSpec
from cgpann.task import Task, make_task

LEGACY_TASK_KEYS = ("cart_friction", "init", "init_draw", "goal")


def config_fields(d: dict) -> dict:
    """Constructor fields of a stored run configuration, with its task rebuilt as a Task (older files: see 1.)."""
    d = dict(d)
    legacy = {k: d.pop(k) for k in LEGACY_TASK_KEYS if k in d}
    legacy = {k: v for k, v in legacy.items() if v is not None}  # None meant the backend's default
    task = Task.from_dict(d.pop("task")) if "task" in d else make_task("paper", **legacy)
    return {**d, "task": task}


DRAWS_OF_LOOPS = ("compiled", "python-loop")  # initial genotypes drawn as the compiled loop or the Python loop did


def check_draw(draw: str) -> None:
    """ValueError unless ``draw`` is one of DRAWS_OF_LOOPS."""
    if draw not in DRAWS_OF_LOOPS:
        raise ValueError(f"draw must be one of {DRAWS_OF_LOOPS}; got {draw!r}")


def python_loop_genome(spec: GenomeSpec, rng: np.random.Generator) -> Genome:
    """The random genome of the Python loop (cgpann before the compiled loop): its draws, in its order (see 2.)."""
    n, a = spec.n_nodes, spec.arity
    cols = np.repeat(spec.node_column(np.arange(n)), a).reshape(n, a)
    idx = np.floor(rng.random((n, a)) * spec.n_sources(cols)).astype(np.int64)
    connections = spec.source_id(cols, idx).astype(np.int64)
    weights = rng.uniform(-1.0, 1.0, (n, a))
    switches = rng.random((n, a)) < 0.5
    functions = rng.integers(0, spec.n_functions, n).astype(np.int64)
    outputs = rng.integers(0, spec.n_inputs + n, spec.outputs).astype(np.int64)
    return Genome(spec, connections, weights, switches, functions, outputs)


OLD_IMPORT_PATHS = {  # old "module:name" -> where it lives now (see 3.)
    "cgpann.experiment:RunConfig": "cgpann.methods.cgpann:CGPANNConfig",
    "cgpann.experiment:run_evolution": "cgpann.methods.cgpann:run_cgpann",
    "cgpann.experiment:run_evolution_reference": "cgpann.methods.cgpann:run_cgpann_reference",
    "cgpann.experiment:RunResult": "cgpann.methods.base:RunResult",
    "cgpann.experiment:backend_for": "cgpann.physics:backend_for",
    "cgpann.baselines:FixedNetwork": "cgpann.methods.weights_es:FixedNetwork",
    "cgpann.baselines:WeightsESConfig": "cgpann.methods.weights_es:WeightsESConfig",
    "cgpann.baselines:run_weights_es": "cgpann.methods.weights_es:run_weights_es",
    "cgpann.baselines:run_weights_es_reference": "cgpann.methods.weights_es:run_weights_es_reference",
    "cgpann.baselines:FORMAT": "cgpann.methods.weights_es:FORMAT",
}


CGPANN_CONFIG_KEYS = (  # as recorded since before issue 20 (see 4.)
    "task",
    "backend",
    "integrator",
    "rows",
    "cols",
    "arity",
    "outputs",
    "levels_back",
    "functions",
    "mutation_rate",
    "mutation_mode",
    "max_evals",
    "offspring",
    "initial",
    "skip_identical",
    "method",
)
