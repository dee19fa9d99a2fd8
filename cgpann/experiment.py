"""One evolutionary run of CGPANN, and many independent runs in parallel.

A run is fixed by its :class:`RunConfig` and its seed. Fitness is the number of
decisions balanced from the run's start state, capped at ``goal``. The run ends at
the first genotype whose fitness reaches the goal, or when ``max_evals`` genotype
evaluations have been counted (then it is a failure). Evaluations are counted as
the paper counts them: every genotype asked for, the initial ones included, in the
order asked, up to and including the one that reached the goal. An offspring whose
active network equals its parent's has the parent's fitness when the start state is
fixed, so it is not simulated (``evaluations_performed`` counts the simulations).

:func:`run_evolution` runs the whole search in compiled code (:mod:`cgpann.loop`),
returning to Python every chunk of about 0.25 s for progress and Ctrl-C. :func:`search`
is the same algorithm as a plain-Python ask/tell loop over any optimizer of
:mod:`cgpann.es`; fed the same random draws it makes exactly the same run
(:func:`run_evolution_reference`, tests/test_loop.py), so it is the compiled loop's
readable reference, and the loop for genotypes the compiled one does not hold.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field

import numpy as np

from cgpann.es import OnePlusLambda, RandomSearch
from cgpann.functions import FUNCTION_NAMES
from cgpann.genome import Genome, GenomeSpec
from cgpann.loop import Genotypes, run_search
from cgpann.mutation import Mutation
from cgpann.physics import Backend, make_backend
from cgpann.provenance import versions
from cgpann.starts import fixed_start, random_start
from cgpann.task import PAPER, Task, make_task

METHODS = ("cgpann", "random-search")
DRAWS_OF_LOOPS = ("compiled", "python-loop")  # initial genotypes drawn as the compiled loop or the Python loop did


@dataclass(frozen=True)
class RunConfig:
    """Everything that, with a seed, fixes an evolutionary run."""

    task: Task = PAPER  # what is simulated and what counts (start, goal, force rule, ...)
    backend: str = "analytic"
    integrator: str = "rk4"
    rows: int = 15
    cols: int = 15
    arity: int = 6
    outputs: int = 4
    levels_back: int | None = None
    functions: tuple[str, ...] = FUNCTION_NAMES  # the node function set (names of cgpann.functions.FUNCTION_NAMES)
    mutation_rate: float = 0.1
    mutation_mode: str = "count"
    max_evals: int = 100_000
    offspring: int = 4
    initial: int = 5
    skip_identical: bool = True
    method: str = "cgpann"  # or "random-search": fresh random genotypes until one succeeds
    # MJCF file of the mujoco backend (None: the packaged model). Not in as_dict(): a path is not
    # portable; the champion's physics block records the model's name and SHA-256 instead.
    model: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.functions, list):  # as read back from JSON
            object.__setattr__(self, "functions", tuple(self.functions))
        if not isinstance(self.task, Task):
            raise ValueError(f"task must be a cgpann.task.Task; got {type(self.task).__name__}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}; got {self.method!r}")
        if self.max_evals < 1:
            raise ValueError(f"max_evals must be >= 1; got {self.max_evals}")
        if self.model is not None and self.backend != "mujoco":
            raise ValueError(f"a model file (--model) is for the mujoco backend; backend {self.backend!r} takes none")
        self.spec()  # validates sizes
        self.mutation()  # validates rate and mode

    @property
    def goal(self) -> int:
        """Decisions to balance for success (the task's)."""
        return self.task.goal

    @property
    def init(self) -> str:
        """The start state kind (the task's)."""
        return self.task.init

    @property
    def init_draw(self) -> str:
        """When a random start is drawn (the task's)."""
        return self.task.init_draw

    def spec(self) -> GenomeSpec:
        """The genotype shape of this run."""
        return GenomeSpec(
            rows=self.rows,
            cols=self.cols,
            arity=self.arity,
            outputs=self.outputs,
            levels_back=self.levels_back,
            n_inputs=self.task.n_inputs,
            functions=self.functions,
        )

    def mutation(self) -> Mutation:
        """The mutation operator of this run."""
        return Mutation(self.mutation_rate, self.mutation_mode)

    def as_dict(self) -> dict:
        """The configuration as JSON-ready values (the task as a nested object; without the model path)."""
        d = asdict(self)
        d.pop("model")
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RunConfig:
        """A configuration from :meth:`as_dict` output, or from a file written before tasks existed."""
        return cls(**config_fields(d))


LEGACY_TASK_KEYS = ("cart_friction", "init", "init_draw", "goal")


def config_fields(d: dict) -> dict:
    """Constructor fields of a stored run configuration, with its task rebuilt as a Task.

    Files written before tasks existed kept cart friction, start and goal at the top
    level (a cart friction of None meant the backend's default, Coulomb); they become
    the paper task with those options.
    """
    d = dict(d)
    legacy = {k: d.pop(k) for k in LEGACY_TASK_KEYS if k in d}
    legacy = {k: v for k, v in legacy.items() if v is not None}  # None meant the backend's default
    task = Task.from_dict(d.pop("task")) if "task" in d else make_task("paper", **legacy)
    return {**d, "task": task}


@dataclass
class RunResult:
    """What one run produced."""

    seed: int
    success: bool
    evaluations: int  # as the paper counts them
    evaluations_performed: int  # genotypes actually simulated
    generations: int
    best_fitness: int
    start_state: list[float] | None  # None when drawn per evaluation
    history: list[list[int]] = field(default_factory=list)  # [evaluations, parent fitness] at each change
    wall_time: float = 0.0
    champion: Genome | None = None
    decisions: int | None = None  # decisions simulated, the failing one included (None: not counted, older runs)

    def as_dict(self) -> dict:
        """The result without the champion genome, as JSON-ready values."""
        d = asdict(self)
        d.pop("champion")
        return d


_BACKENDS: dict[tuple, Backend] = {}


class CountingBackend:
    """A backend whose ``evaluate`` also counts the decisions it simulates (the failing one included), as the loop does."""

    def __init__(self, sim: Backend) -> None:
        self._sim, self.decisions = sim, 0

    def evaluate(self, network, starts: np.ndarray, max_steps: int | None = None) -> np.ndarray:
        """Backend.evaluate, adding min(survived + 1, steps) per start to ``decisions``."""
        out = self._sim.evaluate(network, starts, max_steps)
        steps = self._sim.task.goal if max_steps is None else max_steps
        self.decisions += int(np.minimum(out + 1, steps).sum())
        return out

    def __getattr__(self, name: str):
        return getattr(self._sim, name)


def backend_for(config) -> Backend:
    """A backend for this config's backend, integrator, task and model, built once per process and reused."""
    from cgpann.fitness import check_searchable

    check_searchable(config.task)  # a search on a fitness no method optimizes yet: a clear error, before any work
    key = (config.backend, config.integrator, config.task, config.model)
    if key not in _BACKENDS:
        _BACKENDS[key] = make_backend(
            config.backend, integrator=config.integrator, task=config.task, model=config.model
        )
    return _BACKENDS[key]


def champion_meta(
    sim: Backend, config, start: np.ndarray | None, seed: int, fitness: int, evaluations: int, performed: int
) -> dict:
    """What a champion file records beside the genes: physics, task, start, seed, fitness, counts, config, versions."""
    return {
        "physics": sim.describe(),
        "task": config.task.as_dict(),
        "init": config.init,
        "init_draw": config.init_draw,
        "start_state": None if start is None else [float(v) for v in start],
        "seed": int(seed),
        "fitness": int(fitness),
        "goal": int(config.goal),
        "success": bool(fitness >= config.goal),
        "evaluations": int(evaluations),
        "evaluations_performed": int(performed),
        "config": config.as_dict(),
        "versions": versions(),
    }


def seeded_start(init: str, init_draw: str, seed: int):
    """A run's random streams and start state: (evolution rng, start rng, start or None, per-evaluation draw).

    Both streams are spawned from ``SeedSequence(seed)``, so the start state of a seed
    is the same for every method; with ``init_draw="evaluation"`` the start is None and
    each evaluation draws its own from the start stream.
    """
    evo_seq, start_seq = np.random.SeedSequence(seed).spawn(2)
    rng, start_rng = np.random.default_rng(evo_seq), np.random.default_rng(start_seq)
    per_eval = init == "random" and init_draw == "evaluation"
    if init == "random":
        start = None if per_eval else random_start(start_rng)
    else:
        start = fixed_start(init)
    return rng, start_rng, start, per_eval


ProgressFn = Callable[[int, int, float], None]  # (seed, evaluations, best fitness)


def search(
    optimizer: OnePlusLambda,
    sim: Backend,
    goal: int,
    max_evals: int,
    start: np.ndarray | None,
    start_rng: np.random.Generator,
    skip_identical: bool,
    seed: int = 0,
    progress: ProgressFn | None = None,
) -> tuple[int, int, int, object, list[list[int]]]:
    """Ask and tell until a genotype reaches the goal or max_evals are counted (the module's counting rules).

    The plain-Python reference of :func:`cgpann.loop.run_search` (one evaluate call per genotype).

    Genotypes are anything with ``.network()``. ``start`` None means each evaluation draws
    its own start from ``start_rng``. Returns (evaluations counted, evaluations simulated,
    best fitness, best genotype, history of [evaluations, parent fitness] at each change).
    """
    counted = performed = 0
    best, best_genotype = -1, None
    parent_key, history = None, []
    last_report = 0.0
    while counted < max_evals:
        batch = optimizer.ask()
        fits, keys = [], []
        for genotype in batch:
            net = genotype.network()
            key = net.key() if skip_identical else None
            if skip_identical and key == parent_key:
                fit = int(optimizer.parent_fitness)
            else:
                s0 = random_start(start_rng) if start is None else start
                fit = int(sim.evaluate(net, s0[None, :], goal)[0])
                performed += 1
            counted += 1
            fits.append(fit)
            keys.append(key)
            if fit > best:
                best, best_genotype = fit, genotype
            if fit >= goal or counted >= max_evals:
                break
        before = optimizer.parent_fitness
        if optimizer.tell(fits):
            parent_key = keys[batch.index(optimizer.parent)]
            if optimizer.parent_fitness != before:
                history.append([counted, int(optimizer.parent_fitness)])
        if best >= goal:
            break
        if progress is not None and time.perf_counter() - last_report > 0.5:
            progress(seed, counted, best)
            last_report = time.perf_counter()
    if progress is not None:
        progress(seed, counted, best)
    return counted, performed, best, best_genotype, history


def run_evolution(
    config: RunConfig, seed: int, progress: ProgressFn | None = None, draw: str = "compiled"
) -> RunResult:
    """One independent run from a seed, in the compiled loop; see the module docstring for the counting rules.

    ``draw="python-loop"``: the initial genotypes are drawn as the Python loop drew them
    (:meth:`Genome.random_python_loop`, as :func:`run_evolution_reference` with that draw),
    so the compiled loop reproduces that loop's ES runs seed for seed. Random search draws
    every genotype afresh, so it takes only the compiled draw.
    """
    if not isinstance(config, RunConfig):  # another method's configuration: the registry runs it
        from cgpann.methods import run

        return run(config, seed, progress)
    if draw not in DRAWS_OF_LOOPS:
        raise ValueError(f"draw must be one of {DRAWS_OF_LOOPS}; got {draw!r}")
    t0 = time.perf_counter()
    sim = backend_for(config)
    rng, start_rng, start, per_eval = seeded_start(config.init, config.init_draw, seed)
    random_search = config.method == "random-search"
    if random_search and draw != "compiled":
        raise ValueError("random search draws every genotype afresh: only draw='compiled' runs in the compiled loop")
    population = None
    if draw == "python-loop":  # drawn first, as OnePlusLambda's first ask draws them
        population = [Genome.random_python_loop(config.spec(), rng) for _ in range(config.initial)]
    out = run_search(
        Genotypes(config.spec(), config.mutation()),
        sim,
        config.goal,
        config.max_evals,
        start,
        rng,
        start_rng,
        config.skip_identical,
        config.offspring,
        config.initial,
        random_search=random_search,
        seed=seed,
        progress=progress,
        population=population,
    )
    return finish_run(
        config,
        sim,
        seed,
        start,
        out.best.copy(),
        out.evaluations,
        out.performed,
        out.best_fitness,
        out.generations,
        out.history,
        t0,
        out.decisions,
    )


def run_evolution_reference(config: RunConfig, seed: int, draw: str = "compiled") -> RunResult:
    """The same run as run_evolution by the plain-Python ask/tell loop (slow; the compiled loop's reference).

    ``draw="python-loop"`` draws random genomes as the Python loop did before the compiled
    loop existed (:meth:`Genome.random_python_loop`); the mutation stream is the same in
    both, so this reproduces, seed for seed, the runs committed by that loop.
    """
    if draw not in DRAWS_OF_LOOPS:
        raise ValueError(f"draw must be one of {DRAWS_OF_LOOPS}; got {draw!r}")
    t0 = time.perf_counter()
    sim = backend_for(config)
    rng, start_rng, start, per_eval = seeded_start(config.init, config.init_draw, seed)
    spec = config.spec()
    draw_genome = Genome.random if draw == "compiled" else Genome.random_python_loop

    def random_genome(r: np.random.Generator) -> Genome:
        return draw_genome(spec, r)

    if config.method == "random-search":
        optimizer = RandomSearch(random_genome, rng)
    else:
        optimizer = OnePlusLambda(random_genome, config.mutation(), rng, config.offspring, config.initial)
    skip = config.skip_identical and not per_eval and config.method == "cgpann"
    counting = CountingBackend(sim)
    counted, performed, best, best_genome, history = search(
        optimizer, counting, config.goal, config.max_evals, start, start_rng, skip, seed
    )
    return finish_run(
        config,
        sim,
        seed,
        start,
        best_genome.copy(),
        counted,
        performed,
        best,
        optimizer.generation,
        history,
        t0,
        counting.decisions,
    )


def finish_run(
    config,
    sim: Backend,
    seed: int,
    start: np.ndarray | None,
    champion,
    counted: int,
    performed: int,
    best: int,
    generations: int,
    history: list[list[int]],
    t0: float,
    decisions: int | None = None,
    meta: dict | None = None,
) -> RunResult:
    """The RunResult of a finished run of any method; the champion's meta becomes ``meta`` plus champion_meta."""
    champion.meta = {**(meta or {}), **champion_meta(sim, config, start, seed, best, counted, performed)}
    return RunResult(
        seed=int(seed),
        success=bool(best >= config.goal),
        evaluations=int(counted),
        evaluations_performed=int(performed),
        generations=int(generations),
        best_fitness=int(best),
        start_state=None if start is None else [float(v) for v in start],
        history=history,
        wall_time=time.perf_counter() - t0,
        champion=champion,
        decisions=None if decisions is None else int(decisions),
    )


_progress_queue = None


def _init_worker(queue, parent: int) -> None:
    global _progress_queue
    _progress_queue = queue
    from cgpann.workers import pool_worker

    pool_worker(parent)  # a killed driver leaves no workers behind; Ctrl-C is the parent's


def _queue_progress(seed: int, evaluations: int, best: float) -> None:
    if _progress_queue is not None:
        _progress_queue.put((seed, evaluations, best))


def _worker_run(config: RunConfig, seed: int) -> RunResult:
    return run_evolution(config, seed, _queue_progress)


def run_many(
    config: RunConfig,
    seeds: Iterable[int],
    workers: int = 1,
    on_result: Callable[[RunResult], None] | None = None,
    on_progress: ProgressFn | None = None,
    on_error: Callable[[int, BaseException], None] | None = None,
) -> list[RunResult]:
    """Run one evolution per seed over ``workers`` processes; results in completion order.

    ``on_result`` is called in this process as each run finishes (write it out there,
    so an interrupted batch keeps every finished run). ``on_error(seed, exception)``,
    when given, is called for a run that raises and the other runs go on (without it
    the first error propagates). On KeyboardInterrupt the pending runs are cancelled
    and the exception propagates.
    """
    seeds = list(seeds)
    results: list[RunResult] = []
    if workers <= 1 or len(seeds) <= 1:
        for s in seeds:
            try:
                r = run_evolution(config, s, on_progress)
            except Exception as err:  # noqa: BLE001 - reported, the other runs go on
                if on_error is None:
                    raise
                on_error(s, err)
                continue
            results.append(r)
            if on_result:
                on_result(r)
        return results
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(queue, os.getpid())
    )
    try:
        seed_of: dict[Future, int] = {pool.submit(_worker_run, config, s): s for s in seeds}
        pending: set[Future] = set(seed_of)
        while pending:
            done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            while not queue.empty():
                item = queue.get_nowait()
                if on_progress:
                    on_progress(*item)
            for fut in done:
                err = fut.exception()
                if err is not None and on_error is not None:
                    on_error(seed_of[fut], err)
                    continue
                r = fut.result()
                results.append(r)
                if on_result:
                    on_result(r)
    except BaseException:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # our own workers ignore SIGINT: stop them now rather than after their current run
            p.terminate()
        raise
    pool.shutdown(wait=True)
    return results
