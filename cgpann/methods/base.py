"""What the population methods share: their configuration fields, one search loop, one run function.

A method is an ask/tell optimizer: ``ask()`` returns candidates (anything with
``.network()``; a candidate may carry ``known_fitness``, the fitness of an unchanged
genotype evaluated before, e.g. a NEAT elite), ``tell(fitnesses)`` takes one fitness
per candidate of the last ask. :func:`search` runs it on the compiled closed loop
(``backend.evaluate``, one network at a time) with the counting rule of NEAT 1.2 and
of the paper:

- every candidate asked for is counted, in the order asked, up to and including the
  first one that reaches the goal (the run stops there, even mid generation) or until
  ``max_evals`` are counted (a failure, counted at the budget);
- a candidate with a ``known_fitness`` on a fixed start state is not simulated again:
  it is counted (NEAT 1.2 counted every organism of every generation) but is not a new
  evaluation; ``evaluations_performed`` counts the simulations, i.e. the new ones.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from cgpann.experiment import (
    CountingBackend,
    RunConfig,
    RunResult,
    backend_for,
    config_fields,
    finish_run,
    seeded_start,
)
from cgpann.physics import Backend
from cgpann.starts import random_start
from cgpann.task import PAPER, Task

ProgressFn = Callable[[int, int, float], None]  # (seed, evaluations, best fitness)


@dataclass(frozen=True)
class MethodConfig:
    """Fields every method's configuration has (they mean what they mean in RunConfig)."""

    task: Task = PAPER
    backend: str = "analytic"
    integrator: str = "rk4"
    max_evals: int = 100_000
    model: str | None = None  # MJCF file of the mujoco backend; not in as_dict(), as in RunConfig

    method = "?"  # each subclass sets its registry name as a field default

    def __post_init__(self) -> None:
        if not isinstance(self.task, Task):
            raise ValueError(f"task must be a cgpann.task.Task; got {type(self.task).__name__}")
        if self.max_evals < 1:
            raise ValueError(f"max_evals must be >= 1; got {self.max_evals}")
        if self.model is not None and self.backend != "mujoco":
            raise ValueError(f"a model file (--model) is for the mujoco backend; backend {self.backend!r} takes none")
        self.check()

    def check(self) -> None:
        """Method-specific checks (ValueError naming the bad field)."""

    goal = RunConfig.goal
    init = RunConfig.init
    init_draw = RunConfig.init_draw

    def physics_config(self) -> RunConfig:
        """A RunConfig with this run's physics, so backends are shared via backend_for."""
        return RunConfig(task=self.task, backend=self.backend, integrator=self.integrator, model=self.model)

    def as_dict(self) -> dict:
        """The configuration as JSON-ready values (the task as a nested object; without the model path)."""
        d = asdict(self)
        d.pop("model")
        return d

    @classmethod
    def from_dict(cls, d: dict):
        """A configuration from :meth:`as_dict` output."""
        return cls(**config_fields(d))


def check_positive(config: Any, *names: str) -> None:
    """ValueError naming the first of these fields that is not an integer >= 1."""
    for n in names:
        v = getattr(config, n)
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValueError(f"{config.method} {n} must be an integer >= 1; got {v!r}")


def search(
    optimizer,
    sim: Backend,
    goal: int,
    max_evals: int,
    start: np.ndarray | None,
    start_rng: np.random.Generator,
    seed: int = 0,
    progress: ProgressFn | None = None,
) -> tuple[int, int, int, Any, list[list[int]]]:
    """Ask and tell until a candidate reaches the goal or max_evals are counted (the module's rules).

    Returns (evaluations counted, evaluations simulated, best fitness, best candidate,
    history of [evaluations, best fitness] at each improvement).
    """
    counted = performed = 0
    best, best_candidate, history = -1, None, []
    last_report = time.perf_counter()
    done = False
    while not done:
        batch = optimizer.ask()
        fits = []
        for cand in batch:
            known = getattr(cand, "known_fitness", None)
            if known is not None and start is not None:
                fit = int(known)
            else:
                s0 = random_start(start_rng) if start is None else start
                fit = int(sim.evaluate(cand.network(), s0[None, :], goal)[0])
                performed += 1
            counted += 1
            fits.append(fit)
            if fit > best:
                best, best_candidate = fit, cand
                history.append([counted, fit])
            if fit >= goal or counted >= max_evals:
                done = True
                break
        if not done:
            optimizer.tell(fits)
        if progress is not None and time.perf_counter() - last_report > 0.5:
            progress(seed, counted, best)
            last_report = time.perf_counter()
    if progress is not None:
        progress(seed, counted, best)
    return counted, performed, best, best_candidate, history


def run_method(
    config: MethodConfig, seed: int, make_optimizer: Callable, to_champion: Callable, progress: ProgressFn | None = None
) -> RunResult:
    """One run of a method from a seed: its optimizer on the run's physics, start and budget.

    ``make_optimizer(config, rng, seed)`` builds the optimizer from the run's evolution
    stream; ``to_champion(candidate, config)`` turns the best candidate into a champion
    object (with ``save``/``to_json``/``meta``). The start state comes from the same seed
    stream as every other method's (cgpann.experiment.seeded_start).
    """
    t0 = time.perf_counter()
    sim = backend_for(config)
    rng, start_rng, start, _ = seeded_start(config.init, config.init_draw, seed)
    optimizer = make_optimizer(config, rng, seed)
    counting = CountingBackend(sim)
    counted, performed, best, cand, history = search(
        optimizer, counting, config.goal, config.max_evals, start, start_rng, seed, progress
    )
    champion = to_champion(cand, config)
    info = getattr(optimizer, "run_info", dict)()
    result = finish_run(
        config,
        sim,
        seed,
        start,
        champion,
        counted,
        performed,
        best,
        optimizer.generation,
        history,
        t0,
        counting.decisions,
        champion.meta,
    )
    champion.meta.update(info)
    return result
