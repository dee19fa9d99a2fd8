"""What every method shares: its configuration's base class, the Python search loop, the run's start and finish.

A method is a configuration class (a frozen dataclass deriving from :class:`MethodConfig`)
that, with a seed, fixes a run. It says which command-line options it takes
(``OPTIONS``), makes its ask/tell optimizer (:meth:`MethodConfig.optimizer`) and turns
the best candidate into its champion (:meth:`MethodConfig.champion`); :meth:`MethodConfig.run`
runs one seed. By default that is :func:`run_python`, the Python loop :func:`search`;
cgpann, random search and the weight-only ES run the same rules in compiled code
(:func:`run_compiled`, :mod:`cgpann.loop`), with :func:`run_python` as their reference.

An optimizer's ``ask()`` returns candidates (anything with ``.network()``; a candidate may
carry ``known_fitness``, the fitness of an unchanged genotype evaluated before, e.g. a
NEAT elite), ``tell(fitnesses)`` takes one fitness per candidate of the last ask. The
counting rule is the paper's and NEAT 1.2's:

- every candidate asked for is counted, in the order asked, up to and including the
  first one that reaches the goal (the run stops there, even mid generation) or until
  ``max_evals`` are counted (a failure, counted at the budget);
- a candidate known not to need a simulation on a fixed start state (``skip``) is
  counted but not simulated; ``evaluations_performed`` counts the simulations.

Two rules differ between methods and are parameters of :func:`search` (``SKIPS``, ``HISTORIES``):

- ``skip``: ``"known"`` (a candidate's ``known_fitness``: NEAT's elites), ``"parent"``
  (the (1 + lambda)-ES: an offspring whose active network equals its parent's has the
  parent's fitness), ``"none"``;
- ``history``: ``"best"`` ([evaluations, fitness] at each new best; the batch the run
  ends in is not told), ``"parent"`` (the ES: every batch is told, the run's last one
  as the prefix evaluated, and [evaluations, parent fitness] is recorded at each change
  of the parent's fitness).

Under the task's damping fitness (:mod:`cgpann.fitness`; ``search(..., tests=SuccessTests(rule))``)
each evaluation is one 1,000-decision damping episode from the run's start and its fitness
the damping score, a float (ties still go to the later candidate, and the ES's offspring).
Reaching a fitness ends nothing: success is NEAT 1.2's test (the goal from the start, then
>= 200 of Gruau's 625 starts), made at the method's moments (``MethodConfig.SUCCESS_TEST``):
``"best"``, each candidate whose fitness is a new best of the run, at once, so the run stops
at that candidate (counted up to and including it, mid generation); ``"species"`` (NEAT),
after each whole generation the champion that ``optimizer.success_candidate(fitnesses)``
names (NEAT 1.2's choice of one not-yet-checked species), so the run stops with its
generation counted whole. The test episodes are not evaluations, as the literature counts:
``RunResult.test_episodes`` counts them apart (1 per candidate tested, plus 625 for each
that balanced the goal), ``evaluations_with_tests`` adds them to the evaluations, and
``decisions`` stays the evaluations' decisions. Under the steps fitness nothing of this
applies and every number is an integer, as before.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from cgpann.compat import config_fields
from cgpann.fitness import SuccessTests, damping_success
from cgpann.physics import Backend, backend_for
from cgpann.provenance import versions
from cgpann.starts import fixed_start, random_start
from cgpann.task import PAPER, Task

ProgressFn = Callable[[int, int, float], None]  # (seed, evaluations, best fitness)
SKIPS = ("known", "parent", "none")
HISTORIES = ("best", "parent")


@dataclass
class RunResult:
    """What one run produced."""

    seed: int
    success: bool
    evaluations: int  # as the paper counts them
    evaluations_performed: int  # genotypes actually simulated
    generations: int
    best_fitness: int | float  # steps: decisions (int); damping: the champion's damping score
    start_state: list[float] | None  # None when drawn per evaluation
    history: list[list] = field(default_factory=list)  # [evaluations, fitness] at each change
    wall_time: float = 0.0
    champion: Any = None
    decisions: int | None = None  # decisions simulated, the failing one included (None: not counted, older runs)
    rate_history: list[list] | None = None  # [evaluations, new rate] at each change of an adapted rate (else None)
    cols_history: list[list] | None = None  # [evaluations, columns] at each growth of an adaptive size (else None)
    tuning: dict | None = None  # the CGPANN hybrid's weight tunings (cgpann.tuning; else None)
    # Damping fitness only (None under steps): the success tests (methods.base module docstring).
    fitness_rule: str | None = None  # "damping"
    candidates_tested: int | None = None  # candidates put through the success test
    test_episodes: int | None = None  # episodes the tests simulated (not counted in evaluations)
    evaluations_with_tests: int | None = None  # evaluations + test_episodes

    def as_dict(self) -> dict:
        """The result without the champion, as JSON-ready values (histories and test counts only where they apply)."""
        d = asdict(self)
        d.pop("champion")
        for k in ("rate_history", "cols_history", "tuning", *DAMPING_FIELDS):
            if d[k] is None:
                d.pop(k)
        return d


DAMPING_FIELDS = ("fitness_rule", "candidates_tested", "test_episodes", "evaluations_with_tests")


@dataclass(frozen=True)
class MethodConfig:
    """Fields every method's configuration has; a subclass adds its own and says its options."""

    task: Task = PAPER  # what is simulated and what counts (start, goal, force rule, ...)
    backend: str = "analytic"
    integrator: str = "rk4"
    max_evals: int = 100_000
    # MJCF file of the mujoco backend (None: the packaged model). Not in as_dict(): a path is not
    # portable; the champion's physics block records the model's name and SHA-256 instead.
    model: str | None = None

    method = "?"  # each subclass sets its registry name as a field default
    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {}  # method name -> evolve options (argparse dest names)
    SUMMARY: ClassVar[dict[str, str]] = {}  # method name -> one line for --help
    CHAMPION_FORMAT: ClassVar[str] = "cgpann-network/1"
    SKIP: ClassVar[str] = "known"  # the search loop's rules for this method (module docstring)
    HISTORY: ClassVar[str] = "best"
    SUCCESS_TEST: ClassVar[str] = "best"  # damping fitness: when a candidate is tested (cgpann.fitness.TEST_RULES)

    def __post_init__(self) -> None:
        if not isinstance(self.task, Task):
            raise ValueError(f"task must be a cgpann.task.Task; got {type(self.task).__name__}")
        if self.method not in self.OPTIONS:
            raise ValueError(f"method must be one of {tuple(self.OPTIONS)}; got {self.method!r}")
        if self.max_evals < 1:
            raise ValueError(f"max_evals must be >= 1; got {self.max_evals}")
        if self.model is not None and self.backend != "mujoco":
            raise ValueError(f"a model file (--model) is for the mujoco backend; backend {self.backend!r} takes none")
        self.check()

    def check(self) -> None:
        """Method-specific checks (ValueError naming the bad field)."""

    # The options that give this method's networks memory (empty: it has no recurrent form).
    MEMORY_OPTIONS: ClassVar[str] = ""

    @property
    def memory(self) -> bool:
        """True when the evolved networks keep values from one decision to the next (recurrent)."""
        return False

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

    @classmethod
    def option_fields(cls, options: dict) -> dict:
        """Constructor fields from evolve options (argparse dest names; the same names unless a subclass says)."""
        return dict(options)

    def optimizer(self, rng: np.random.Generator, seed: int):
        """The ask/tell optimizer of a run, drawing from the run's evolution stream ``rng``."""
        raise NotImplementedError(f"{type(self).__name__} makes no optimizer")

    def champion(self, candidate, optimizer) -> Any:
        """The run's champion (with ``meta``, ``save``, ``to_json``) from its best candidate."""
        raise NotImplementedError(f"{type(self).__name__} makes no champion")

    def run_extras(self, source) -> dict:
        """Extra RunResult fields a run of this method records (from its optimizer or the compiled loop's outcome)."""
        return {}

    def skip_rule(self) -> str:
        """Which candidates the Python loop does not simulate (one of SKIPS)."""
        return self.SKIP

    def run(self, seed: int, progress: ProgressFn | None = None) -> RunResult:
        """One run from a seed (the Python loop unless the method has a compiled one)."""
        return run_python(self, seed, progress)

    def as_dict(self) -> dict:
        """The configuration as JSON-ready values (the task as a nested object; without the model path)."""
        d = asdict(self)
        d.pop("model")
        return d

    @classmethod
    def from_dict(cls, d: dict):
        """A configuration from :meth:`as_dict` output (or an older run file's, cgpann.compat)."""
        return cls(**config_fields(d))


def check_positive(config: Any, *names: str) -> None:
    """ValueError naming the first of these fields that is not an integer >= 1."""
    for n in names:
        v = getattr(config, n)
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValueError(f"{config.method} {n} must be an integer >= 1; got {v!r}")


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

    def damping(self, network, starts: np.ndarray, max_steps: int | None = None):
        """Backend.damping, adding min(balanced + 1, steps) per start to ``decisions``."""
        from cgpann.fitness import DAMPING_DECISIONS

        balanced, jiggle, fitness = self._sim.damping(network, starts, max_steps)
        steps = DAMPING_DECISIONS if max_steps is None else max_steps
        self.decisions += int(np.minimum(balanced + 1, steps).sum())
        return balanced, jiggle, fitness

    @property
    def uncounted(self) -> Backend:
        """The backend itself (the damping success tests' episodes are not counted as decisions)."""
        return self._sim

    def __getattr__(self, name: str):
        return getattr(self._sim, name)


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


def search(
    optimizer,
    sim: Backend,
    goal: int,
    max_evals: int,
    start: np.ndarray | None,
    start_rng: np.random.Generator,
    seed: int = 0,
    progress: ProgressFn | None = None,
    *,
    skip: str = "known",
    history: str = "best",
    tests: SuccessTests | None = None,
) -> tuple[int, int, int | float, Any, list[list]]:
    """Ask and tell until a candidate succeeds or max_evals are counted (the module's rules).

    ``start`` None means each evaluation draws its own start from ``start_rng`` (then
    nothing is skipped). ``tests`` None: the steps fitness (``sim.evaluate``, success at
    the goal); a :class:`cgpann.fitness.SuccessTests`: the damping fitness (``sim.damping``),
    success by its test at its ``rule``'s moments, the tests recorded into it. Returns
    (evaluations counted, evaluations simulated, best fitness, best candidate, history);
    under damping a passing candidate is the best candidate returned, with its fitness.
    """
    if skip not in SKIPS or history not in HISTORIES:
        raise ValueError(f"skip must be one of {SKIPS} and history one of {HISTORIES}; got {skip!r}, {history!r}")
    damping = tests is not None
    if damping and start is None:
        raise ValueError("the damping fitness needs one start per run (its success test runs from it); got None")
    value = float if damping else int
    tester = getattr(sim, "uncounted", sim)  # test episodes are not the evaluations' decisions

    def passes(cand, net) -> bool:
        return tests.record(damping_success(tester, net if net is not None else cand.network(), start))

    counted = performed = 0
    best, best_candidate, rows = -1, None, []
    parent_key = None  # the active network of the ES's parent (skip "parent")
    last_report = time.perf_counter()
    done = False
    while not done:
        batch = optimizer.ask()
        fits, keys = [], []
        for cand in batch:
            fit, net, key = None, None, None
            if start is not None and skip == "known" and getattr(cand, "known_fitness", None) is not None:
                fit = value(cand.known_fitness)
            elif start is not None and skip == "parent":
                net = cand.network()
                key = net.key()
                if key == parent_key:
                    fit = value(optimizer.parent_fitness)
            if fit is None:
                s0 = random_start(start_rng) if start is None else start
                net = cand.network() if net is None else net
                if damping:
                    fit = float(sim.damping(net, s0[None, :])[2][0])
                else:
                    fit = int(sim.evaluate(net, s0[None, :], goal)[0])
                performed += 1
            counted += 1
            fits.append(fit)
            keys.append(key)
            solved = False
            if fit > best:
                best, best_candidate = fit, cand
                if history == "best":
                    rows.append([counted, fit])
                solved = damping and tests.rule == "best" and passes(cand, net)
            if (fit >= goal if not damping else solved) or counted >= max_evals:
                done = True
                break
        whole = len(fits) == len(batch) and not (done and counted < max_evals)  # evaluated whole, nobody passed
        if damping and tests.rule == "species" and whole:  # NEAT 1.2: after the generation, one champion
            i = optimizer.success_candidate(fits)
            if i is not None and passes(batch[i], None):
                best, best_candidate, done = fits[i], batch[i], True
        if history == "parent":  # the ES: told every batch (the last one's evaluated prefix too)
            before = optimizer.parent_fitness
            if optimizer.tell(fits):
                parent_key = _parent_key(optimizer.parent, batch, keys, skip)
                if optimizer.parent_fitness != before:
                    rows.append([counted, value(optimizer.parent_fitness)])
        elif not done:
            optimizer.tell(fits)
        if not done and progress is not None and time.perf_counter() - last_report > 0.5:
            progress(seed, counted, best)
            last_report = time.perf_counter()
    if progress is not None:
        progress(seed, counted, best)
    return counted, performed, best, best_candidate, rows


def _parent_key(parent, batch: list, keys: list, skip: str):
    """The new parent's network key: its batch entry's, or its own when it is not in the batch (a tuned parent)."""
    for cand, key in zip(batch, keys, strict=False):  # keys: the evaluated prefix
        if cand is parent:
            return key
    return parent.network().key() if skip == "parent" else None


def run_python(
    config: MethodConfig, seed: int, progress: ProgressFn | None = None, optimizer: Callable | None = None
) -> RunResult:
    """One run of a method from a seed in the Python loop: its optimizer on the run's physics, start and budget.

    The start state comes from the seed's start stream (:func:`seeded_start`); the
    optimizer (``config.optimizer(rng, seed)``, or ``optimizer(rng, seed)`` when given)
    draws from its evolution stream.
    """
    t0 = time.perf_counter()
    sim = backend_for(config)
    rng, start_rng, start, _ = seeded_start(config.init, config.init_draw, seed)
    optimizer = (optimizer or config.optimizer)(rng, seed)
    counting = CountingBackend(sim)
    tests = SuccessTests(config.SUCCESS_TEST) if config.task.fitness == "damping" else None
    counted, performed, best, cand, history = search(
        optimizer,
        counting,
        config.goal,
        config.max_evals,
        start,
        start_rng,
        seed,
        progress,
        skip=config.skip_rule(),
        history=config.HISTORY,
        tests=tests,
    )
    champion = config.champion(cand, optimizer)
    info = getattr(optimizer, "run_info", dict)()
    counts = (counted, performed, best, optimizer.generation, history, counting.decisions)
    return finish_run(
        config, sim, seed, start, champion, *counts, t0, champion.meta, info, config.run_extras(optimizer), tests
    )


def run_compiled(
    config,
    seed: int,
    genotypes,
    progress: ProgressFn | None = None,
    *,
    skip_identical: bool,
    offspring: int,
    initial: int,
    random_search: bool = False,
    first: Callable[[np.random.Generator], Sequence] | None = None,
    champion: Callable = lambda genome: genome,
    grow_after: int = 0,
) -> RunResult:
    """One run of ``genotypes`` (a cgpann.loop.Genotypes) in the compiled loop from a seed (rules: cgpann.loop).

    ``first(rng)``, when given, draws the initial genotypes from the evolution stream
    (the Python loop's draw, cgpann.compat); ``champion(genome)`` makes the champion.
    """
    from cgpann.loop import run_search

    t0 = time.perf_counter()
    sim = backend_for(config)
    rng, start_rng, start, _ = seeded_start(config.init, config.init_draw, seed)
    population = None if first is None else first(rng)
    out = run_search(
        genotypes,
        sim,
        config.goal,
        config.max_evals,
        start,
        rng,
        start_rng,
        skip_identical,
        offspring,
        initial,
        random_search=random_search,
        seed=seed,
        progress=progress,
        population=population,
        grow_after=grow_after,
    )
    counts = (out.evaluations, out.performed, out.best_fitness, out.generations, out.history, out.decisions)
    extras = config.run_extras(out)
    best = champion(out.best.copy())
    return finish_run(config, sim, seed, start, best, *counts, t0, extras=extras, tests=out.tests)


def champion_meta(
    sim: Backend,
    config,
    start: np.ndarray | None,
    seed: int,
    fitness: int | float,
    evaluations: int,
    performed: int,
    tests: SuccessTests | None = None,
) -> dict:
    """What a champion file records beside the genes: physics, task, start, seed, fitness, counts, config, versions.

    Under the damping fitness (``tests`` given) ``fitness`` is the champion's damping score,
    ``success`` its success test's, and ``fitness_rule``, ``success_test`` (the rule, candidates
    tested, test episodes, the champion's test outcome) and ``evaluations_with_tests`` (the
    evaluations plus the test episodes, which the evaluations do not count) are added.
    """
    meta = {
        "physics": sim.describe(),
        "task": config.task.as_dict(),
        "init": config.init,
        "init_draw": config.init_draw,
        "start_state": None if start is None else [float(v) for v in start],
        "seed": int(seed),
        "fitness": int(fitness) if tests is None else float(fitness),
        "goal": int(config.goal),
        "success": bool(fitness >= config.goal) if tests is None else tests.passed is not None,
        "evaluations": int(evaluations),
        "evaluations_performed": int(performed),
        "config": config.as_dict(),
        "versions": versions(),
    }
    if tests is not None:
        meta["fitness_rule"], meta["success_test"] = "damping", tests.as_meta()
        meta["evaluations_with_tests"] = int(evaluations + tests.episodes)
    return meta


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
    decisions: int | None,
    t0: float,
    meta: dict | None = None,
    info: dict | None = None,
    extras: dict | None = None,
    tests: SuccessTests | None = None,
) -> RunResult:
    """The RunResult of a finished run of any method; the champion's meta is ``meta``, champion_meta, then ``info``.

    ``tests`` (the damping fitness): success is its passing, and the test counts are recorded.
    """
    champion.meta = {
        **(meta or {}),
        **champion_meta(sim, config, start, seed, best, counted, performed, tests),
        **(info or {}),
    }
    damping = {}
    if tests is not None:
        damping = {
            "fitness_rule": "damping",
            "candidates_tested": int(tests.tested),
            "test_episodes": int(tests.episodes),
            "evaluations_with_tests": int(counted + tests.episodes),
        }
    return RunResult(
        seed=int(seed),
        success=bool(best >= config.goal) if tests is None else tests.passed is not None,
        evaluations=int(counted),
        evaluations_performed=int(performed),
        generations=int(generations),
        best_fitness=int(best) if tests is None else float(best),
        start_state=None if start is None else [float(v) for v in start],
        history=history,
        wall_time=time.perf_counter() - t0,
        champion=champion,
        decisions=None if decisions is None else int(decisions),
        **damping,
        **(extras or {}),
    )
