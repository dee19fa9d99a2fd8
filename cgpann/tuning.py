"""Topology by CGP, weights by CMA-ES: the Lamarckian hybrid of issue 26 (``--tune-weights cma``).

At chosen moments of a CGPANN (1 + 4)-ES run, pycma (the ``cma`` package, as
:mod:`cgpann.methods.cmaes`) tunes the *active* weights of the parent's network for a
bounded number of evaluations, on the run's start and fitness; the best tuned weights
are written back into the parent's genotype when they are strictly fitter than the parent.

The rules (both loops follow them: the compiled loop stops its chunk after a tuning
generation and runs the tuning in Python, :func:`cgpann.loop.run_search`; the reference
ES is :class:`TunedES` in :func:`cgpann.methods.base.search`):

- **When** (``tune_when``): ``improve``, after every generation in which the parent's
  fitness rose strictly (the first generation, which makes the first parent, included);
  ``every:K``, after every K-th generation (the initial population is generation 1). A
  tuning's own write-back is not a generation: it triggers no tuning, and the 1/5 rule and
  the adaptive size do not count it.
- **What**: the active weight genes (:func:`active_weights`: the weight of each switched-on
  input of each active node, in gene order), one CMA-ES coordinate each, starting at the
  parent's values with step size ``tune_sigma``, pycma's default population 4 + floor(3 ln n).
  A parent without an active weight (its outputs read program inputs only) is not tuned.
- **Weight range**: the genes are not widened. CMA-ES is bounded to the weight genes' [-1, 1]
  (pycma's ``bounds``, its BoundTransform; each candidate also clipped), so every tuned genotype
  stays a valid ``cgpann-genome/1``. The network's weights are ``GenomeSpec.weight_range`` R times
  the genes (``--weight-range``), so with R > 1 CMA-ES searches network weights in [-R, R], its
  step size ``tune_sigma`` in gene units.
- **Budget**: at most ``tune_evals`` evaluations per tuning; a tuning also ends when pycma's
  termination criteria fire (e.g. a flat fitness sample). A population cut short by that
  budget (or by the run's end) is evaluated as far as it goes and not told to pycma.
- **Counting**: every tuning evaluation is one of the run's evaluations, under the run's
  counting rules (:mod:`cgpann.methods.base`): counted in order, the run stops at the first
  candidate that reaches the goal (mid tuning too) or when ``max_evals`` are counted. A
  candidate whose network equals the parent's (possible only if all its weights equal the
  parent's) has the parent's fitness and is not simulated, as the ES's skip.
- **Write-back** (the tie rule): the fittest candidate of the tuning (the first of equal ones)
  replaces the parent's active weights if its fitness is strictly greater than the parent's;
  ties keep the parent. The history then records [evaluations, new parent fitness] at the
  tuning's end; a candidate better than the best so far becomes the run's best genotype.
- **Randomness**: at each tuning moment one uniform u of the run's evolution stream (the next
  one after the generation's) seeds pycma: seed = 1 + floor(u (2^31 - 2)). pycma draws from
  numpy's global generator, which it seeds with that, so a seed fixes a run.

Recorded: the options in the configuration (``tune_*``), and per run ``tuning``:
{"tunings", "evaluations", "improved"} (tunings that evaluated something, evaluations they
counted, write-backs) in the summary's run results and the champion's meta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cgpann.es import OnePlusLambda
from cgpann.genome import Genome

TUNE_METHODS = ("none", "cma")
WEIGHT_BOUND = 1.0  # CMA-ES is bounded to the genotype's weight range [-1, 1] (not widened)
SEED_RANGE = 2**31 - 2  # pycma seeds 1 .. 2**31 - 1 (0 would mean "from the clock")


def parse_when(text: str) -> tuple[bool, int]:
    """``improve`` -> (True, 0); ``every:K`` (K >= 1) -> (False, K); anything else: ValueError naming the option."""
    if text == "improve":
        return True, 0
    head, sep, k = str(text).partition(":")
    if head == "every" and sep and k.isdigit() and int(k) >= 1:
        return False, int(k)
    raise ValueError(f"tune_when (--tune-when) must be 'improve' or 'every:K' with an integer K >= 1; got {text!r}")


@dataclass(frozen=True)
class Tuning:
    """When and how the parent's active weights are tuned (the options, checked)."""

    method: str = "cma"
    when: str = "improve"
    evals: int = 200
    sigma: float = 0.2

    def __post_init__(self) -> None:
        if self.method not in TUNE_METHODS[1:]:
            raise ValueError(f"tune_weights (--tune-weights) must be one of {TUNE_METHODS}; got {self.method!r}")
        parse_when(self.when)
        if isinstance(self.evals, bool) or not isinstance(self.evals, int) or self.evals < 1:
            raise ValueError(f"tune_evals (--tune-evals) must be an integer >= 1; got {self.evals!r}")
        if (
            isinstance(self.sigma, bool)
            or not isinstance(self.sigma, int | float)
            or not 0.0 < self.sigma <= 2 * WEIGHT_BOUND
        ):
            raise ValueError(f"tune_sigma (--tune-sigma) must be a number in (0, 2]; got {self.sigma!r}")

    @property
    def on_improve(self) -> bool:
        """Tune after every generation that improved the parent."""
        return parse_when(self.when)[0]

    @property
    def every(self) -> int:
        """Tune after every K-th generation (0: not by count)."""
        return parse_when(self.when)[1]

    def due(self, generation: int, improved: bool) -> bool:
        """Whether the generation just told (1 = the initial one) is a tuning moment."""
        return improved if self.on_improve else generation % self.every == 0


def cma_seed(u: float) -> int:
    """pycma's seed from one uniform of the run's evolution stream: 1 + floor(u (2^31 - 2))."""
    return 1 + int(u * SEED_RANGE)


def active_weights(genome: Genome) -> tuple[np.ndarray, np.ndarray]:
    """(nodes, inputs) of the active weight genes, in gene order: each switched-on input of each active node."""
    active = np.zeros(genome.spec.n_nodes, np.bool_)
    active[genome.active_nodes()] = True
    used = genome.switches & active[:, None]
    return np.nonzero(used)


class Tuner:
    """One tuning: pycma's CMA-ES on a weight vector, ask/tell, within an evaluation budget (module docstring)."""

    def __init__(self, x0: np.ndarray, sigma: float, seed: int, budget: int, parent_fitness: float) -> None:
        try:
            import cma
        except ImportError:
            raise ImportError(
                "--tune-weights cma needs pycma, an optional extra: pip install 'cgpann[baselines]'"
            ) from None
        opts = {
            "seed": int(seed),
            "bounds": [-WEIGHT_BOUND, WEIGHT_BOUND],
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "verb_time": False,
            "maxfevals": math.inf,
        }
        self.es = cma.CMAEvolutionStrategy(np.asarray(x0, dtype=np.float64), float(sigma), opts)
        self.remaining = int(budget)
        self.evaluations = 0
        self.best_fitness, self.best_x = parent_fitness, None  # best_x: the first candidate strictly above the parent
        self.done = False
        self.stop: dict = {}
        self._asked: list = []
        self._pending: list[np.ndarray] = []

    def ask(self) -> list[np.ndarray]:
        """The next candidates (pycma's population, cut to the remaining budget), clipped to the weight range."""
        if self.done:
            raise RuntimeError("the tuning is over")
        self._asked = self.es.ask()
        xs = [np.clip(np.asarray(x, dtype=np.float64), -WEIGHT_BOUND, WEIGHT_BOUND) for x in self._asked]
        self._pending = xs[: self.remaining]
        return list(self._pending)

    def tell(self, fitnesses) -> None:
        """Fitnesses of the last ask (a prefix: the run ended); pycma learns from a whole population only."""
        n = len(fitnesses)
        if not 0 < n <= len(self._pending):
            raise ValueError(f"tell needs 1..{len(self._pending)} fitnesses; got {n}")
        for x, f in zip(self._pending, fitnesses, strict=False):
            if f > self.best_fitness:
                self.best_fitness, self.best_x = f, x
        self.evaluations += n
        self.remaining -= n
        if n < len(self._asked):  # cut by the budget or the run's end
            self.done = True
            return
        try:
            self.es.tell(self._asked, [-float(f) for f in fitnesses])
        except ValueError as err:
            if self.es.N != 1:
                raise
            # pycma (4.6.0) cannot rescale a one-weight search whose step size reaches its limit (CMA-ES/pycma#302,
            # "not yet initialized (dimension needed)"): that tuning ends here, its evaluations counted, its best kept
            self.done, self.stop = True, {"pycma_1d_error": str(err)}
            return
        self.stop = dict(self.es.stop())
        self.done = self.remaining <= 0 or bool(self.stop)


def start_tuner(tuning: Tuning, parent: Genome, parent_fitness: float, u: float) -> tuple[Tuner, tuple] | None:
    """A tuning of parent's active weights seeded by uniform u, with their (nodes, inputs); None if it has none."""
    where = active_weights(parent)
    if len(where[0]) == 0:
        return None
    return Tuner(parent.weights[where], tuning.sigma, cma_seed(u), tuning.evals, parent_fitness), where


def with_weights(parent: Genome, where: tuple, x: np.ndarray) -> Genome:
    """A copy of parent whose active weight genes ``where`` hold x (every other gene as the parent's)."""
    g = parent.copy()
    g.weights[where] = x
    return g


class TunedES(OnePlusLambda):
    """The reference hybrid: the (1 + lambda)-ES whose asks, after a tuning moment, are a tuning's candidates.

    Driven by :func:`cgpann.methods.base.search`, which counts, stops and keeps the best as
    for any candidate; ``tuning`` is the run's record (module docstring).
    """

    def __init__(self, *args, tuning: Tuning, goal: float, max_evals: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.tune, self.goal, self.max_evals = tuning, goal, max_evals
        self._tuner: Tuner | None = None
        self._where: tuple = ()
        self._tuning_batch = False
        self.tunings = self.tune_evaluations = self.tune_improved = 0

    @property
    def tuning(self) -> dict:
        """The run's tuning record."""
        return {"tunings": self.tunings, "evaluations": self.tune_evaluations, "improved": self.tune_improved}

    def ask(self) -> list:
        """A tuning's next candidates while one runs, else the ES's next genotypes."""
        if self._tuner is None:
            self._tuning_batch = False
            return super().ask()
        if self._tuner.evaluations == 0:
            self.tunings += 1
        self._tuning_batch = True
        self._pending = [with_weights(self.parent, self._where, x) for x in self._tuner.ask()]
        return list(self._pending)

    def tell(self, fitnesses) -> bool:
        """Tell the tuning or the ES; True if the parent changed (by selection or a write-back)."""
        if self._tuning_batch:
            self._tuning_batch = False
            tuner = self._tuner
            tuner.tell(list(fitnesses))
            self.evaluations += len(fitnesses)
            self.tune_evaluations += len(fitnesses)
            if not (tuner.done or self._ended(fitnesses)):
                return False
            self._tuner = None
            if tuner.best_x is None:
                return False
            self.parent = with_weights(self.parent, self._where, tuner.best_x)
            self.parent_fitness = float(tuner.best_fitness)
            self.tune_improved += 1
            return True
        before = self.parent_fitness
        changed = super().tell(fitnesses)
        if not self._ended(fitnesses) and self.tune.due(self.generation, self.parent_fitness > before):
            started = start_tuner(self.tune, self.parent, self.parent_fitness, self.rng.random())
            if started is not None:
                self._tuner, self._where = started
        return changed

    def _ended(self, fitnesses) -> bool:
        """Whether the run ended with this batch (a candidate reached the goal, or the budget is counted)."""
        return max(fitnesses) >= self.goal or self.evaluations >= self.max_evals
