"""CMA-ES (pycma, the ``cma`` package) on the weights of a fixed network, as an ask/tell optimizer.

The network is :mod:`cgpann.methods.dense` (n_inputs -> H tanh -> 1 tanh, no biases of
its own; the canonical task's 0.5 bias input gives every neuron one); H = 5 by
default, the 6-5-1 network of the weight-only ES. With ``recurrent`` (``--recurrent``)
it is the fully recurrent network of H + 1 tanh neurons of :mod:`cgpann.methods.dense`
(every neuron reads every input and every neuron's previous value), for the task without
velocities; the evolve option then defaults H to :data:`RECURRENT_HIDDEN` (3, the hidden
units of the CMA-ES figure Gomez et al. 2008 quote, facts.md section 8). CMA-ES minimizes, so it is told
``-fitness`` (decisions balanced). Every option that writes to disk or the console is
off (``verb_log=0``, ``verb_disp=0``, ``verbose=-9``). The mean starts at weights drawn
uniformly in [-1, 1] from the run's seed stream, with step size ``sigma0``; the
population size is pycma's default 4 + floor(3 ln n) unless ``popsize`` is given.
pycma's own sampling is seeded from the run's stream, so a seed fixes a run.

When pycma's termination criteria fire (e.g. a flat fitness landscape: every
candidate fell at the same decision), the search restarts from a fresh random mean
with the same settings, as often as needed until the budget is spent; the champion
file records the number of restarts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cgpann.champion import NetworkChampion
from cgpann.methods.base import MethodConfig, ProgressFn, RunResult, check_positive, run_python
from cgpann.methods.dense import WeightVector, check_shape, n_weights, recurrent_option_fields, shape_text


@dataclass(frozen=True)
class CMAESConfig(MethodConfig):
    """CMA-ES on the weights of the fixed n_inputs -> hidden -> 1 tanh network."""

    hidden: int = 5
    sigma0: float = 0.5
    popsize: int | None = None  # None: pycma's default 4 + floor(3 ln n)
    recurrent: bool = False  # the fully recurrent network of hidden + 1 neurons (cgpann.methods.dense)
    method: str = "cma-es"

    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {"cma-es": ("hidden", "sigma0", "popsize", "recurrent")}
    SUMMARY: ClassVar[dict[str, str]] = {
        "cma-es": "CMA-ES (pycma) on the weights of a fixed 6-H-1 tanh network (or a fully recurrent one)"
    }

    MEMORY_OPTIONS: ClassVar[str] = "--recurrent"

    @property
    def memory(self) -> bool:
        """True when the evolved networks keep values from one decision to the next (recurrent)."""
        return self.recurrent

    def check(self) -> None:
        """ValueError naming a bad field."""
        check_shape(self)
        if not (isinstance(self.sigma0, int | float) and 0.0 < self.sigma0 < math.inf):
            raise ValueError(f"cma-es sigma0 must be a positive number; got {self.sigma0!r}")
        if self.popsize is not None:
            check_positive(self, "popsize")
            if self.popsize < 2:
                raise ValueError(f"cma-es popsize must be >= 2; got {self.popsize}")

    @classmethod
    def option_fields(cls, options: dict) -> dict:
        """Constructor fields from evolve options: ``--recurrent`` without ``--hidden`` has RECURRENT_HIDDEN hidden."""
        return recurrent_option_fields(options)

    @property
    def n_weights(self) -> int:
        """Number of weights searched."""
        return n_weights(self.task.n_inputs, self.hidden, self.recurrent)

    def optimizer(self, rng: np.random.Generator, seed: int) -> CMAES:
        """pycma's strategy, its mean and seed drawn from the run's evolution stream."""
        return CMAES(self.task.n_inputs, self.hidden, rng, self.sigma0, self.popsize, self.recurrent)

    def champion(self, candidate: WeightVector, optimizer) -> NetworkChampion:
        """The best weight vector's network (its shape in words as ``network_shape``)."""
        shape = shape_text(self.task.n_inputs, self.hidden, self.recurrent)
        return NetworkChampion(candidate.network(), "cma-es", {"network_shape": shape})


class CMAES:
    """pycma's CMAEvolutionStrategy behind ask/tell, restarting when it terminates."""

    def __init__(
        self,
        n_inputs: int,
        hidden: int,
        rng: np.random.Generator,
        sigma0: float = 0.5,
        popsize: int | None = None,
        recurrent: bool = False,
    ) -> None:
        try:
            import cma
        except ImportError:
            raise ImportError("method cma-es needs pycma, an optional extra: pip install 'cgpann[baselines]'") from None
        self._cma = cma
        self.n_inputs, self.hidden, self.rng, self.recurrent = n_inputs, hidden, rng, recurrent
        self.sigma0, self.popsize = float(sigma0), popsize
        self.n = n_weights(n_inputs, hidden, recurrent)
        self.generation = 0
        self.restarts = 0
        self.stops: list[str] = []
        self._new_strategy()
        self._pending: list[np.ndarray] = []

    def _new_strategy(self) -> None:
        opts = {
            "seed": int(self.rng.integers(1, 2**31 - 1)),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "verb_time": False,
            "maxfevals": math.inf,
        }
        if self.popsize is not None:
            opts["popsize"] = int(self.popsize)
        x0 = self.rng.uniform(-1.0, 1.0, self.n)
        self.es = self._cma.CMAEvolutionStrategy(x0, self.sigma0, opts)

    def ask(self) -> list[WeightVector]:
        """The next population (pycma's sample)."""
        self._pending = [np.asarray(x, dtype=np.float64) for x in self.es.ask()]
        return [WeightVector(x.copy(), self.n_inputs, self.hidden, self.recurrent) for x in self._pending]

    def tell(self, fitnesses) -> None:
        """Update the distribution from one fitness per candidate; restart if pycma says stop."""
        if len(fitnesses) != len(self._pending):
            raise ValueError(f"tell needs {len(self._pending)} fitnesses; got {len(fitnesses)}")
        self.es.tell(self._pending, [-float(f) for f in fitnesses])
        self.generation += 1
        stop = self.es.stop()
        if stop:
            self.stops.append(",".join(sorted(stop)))
            self.restarts += 1
            self._new_strategy()

    def run_info(self) -> dict:
        """What the champion file records about the search itself."""
        return {
            "cma_restarts": self.restarts,
            "cma_stop_reasons": sorted(set(self.stops)),
            "cma_popsize": int(self.es.popsize),
            "cma_version": self._cma.__version__,
        }


def run_cmaes(config: CMAESConfig, seed: int, progress: ProgressFn | None = None) -> RunResult:
    """One CMA-ES run from a seed (counting and stopping rules: cgpann.methods.base)."""
    return run_python(config, seed, progress)
