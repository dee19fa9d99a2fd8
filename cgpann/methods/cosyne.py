"""CoSyNE: Cooperative Synapse NeuroEvolution (Gomez, Schmidhuber and Miikkulainen, JMLR 9, 2008).

The population is an m x n matrix P: column i is the subpopulation of weight i (m
values), row j is the j-th network (the weights P[j, 0..n-1] of the fixed network of
:mod:`cgpann.methods.dense`: feedforward, or with ``recurrent`` (``--recurrent``) the fully
recurrent network of hidden + 1 tanh neurons the paper evolves for the task without
velocities; the evolve option then defaults hidden to ``dense.RECURRENT_HIDDEN``). One generation (the paper's Algorithm 1):

1. evaluate the m networks (rows), in row order;
2. sort the rows by fitness, best first;
3. recombine: the best quarter of the rows (at least 2) are the parents; pairs drawn
   uniformly from them (distinct) give two children each by one-point crossover of
   their weight vectors; each child weight is then mutated with probability
   ``mutation_prob`` by adding Cauchy noise of scale ``cauchy_scale``; the
   ``offspring`` children (a quarter of m by default) replace the worst rows;
4. permute: in every subpopulation (column), each weight of a surviving row j is
   marked with probability ``1 - ((f_j - f_min) / (f_max - f_min)) ** (1 / n)`` (all of
   them when every survivor has the same fitness), and the marked weights are shuffled
   among their rows. The best network is never broken up; weights of poor networks are
   recombined into new networks across the subpopulations. Children are not permuted
   (they have no fitness yet).

Initial weights are uniform in [-1, 1]. The operators are the functions below, tested
on their own (tests/test_methods.py).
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
class CoSyNEConfig(MethodConfig):
    """CoSyNE on the weights of the fixed n_inputs -> hidden -> 1 tanh network."""

    hidden: int = 5
    pop_size: int = 20  # m: networks per generation, the size of every subpopulation
    mutation_prob: float = 0.3
    cauchy_scale: float = 0.3
    recurrent: bool = False  # the fully recurrent network of hidden + 1 neurons (cgpann.methods.dense)
    method: str = "cosyne"

    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {"cosyne": ("hidden", "pop_size", "mutation_prob", "recurrent")}
    SUMMARY: ClassVar[dict[str, str]] = {
        "cosyne": "CoSyNE (Gomez et al. 2008) on the weights of a fixed 6-H-1 tanh network (or a fully recurrent one)"
    }

    MEMORY_OPTIONS: ClassVar[str] = "--recurrent"

    @property
    def memory(self) -> bool:
        """True when the evolved networks keep values from one decision to the next (recurrent)."""
        return self.recurrent

    def check(self) -> None:
        """ValueError naming a bad field."""
        check_shape(self)
        check_positive(self, "pop_size")
        if self.pop_size < 4:
            raise ValueError(f"cosyne pop_size must be >= 4 (a quarter of it are parents); got {self.pop_size}")
        if not 0.0 <= self.mutation_prob <= 1.0:
            raise ValueError(f"cosyne mutation_prob must be in [0, 1]; got {self.mutation_prob}")
        if not 0.0 < self.cauchy_scale < math.inf:
            raise ValueError(f"cosyne cauchy_scale must be positive; got {self.cauchy_scale}")

    @classmethod
    def option_fields(cls, options: dict) -> dict:
        """Constructor fields from evolve options: ``--recurrent`` without ``--hidden`` has RECURRENT_HIDDEN hidden."""
        return recurrent_option_fields(options)

    def optimizer(self, rng: np.random.Generator, seed: int) -> CoSyNE:
        """The population of weight vectors, drawn from the run's evolution stream."""
        return CoSyNE(
            self.task.n_inputs,
            self.hidden,
            rng,
            self.pop_size,
            self.mutation_prob,
            self.cauchy_scale,
            recurrent=self.recurrent,
        )

    def champion(self, candidate: WeightVector, optimizer) -> NetworkChampion:
        """The best weight vector's network (its shape in words as ``network_shape``)."""
        shape = shape_text(self.task.n_inputs, self.hidden, self.recurrent)
        return NetworkChampion(candidate.network(), "cosyne", {"network_shape": shape})


def one_point_crossover(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two children: a[:p] + b[p:] and b[:p] + a[p:], with the cut p uniform in 1..n-1 (n >= 2)."""
    n = len(a)
    p = int(rng.integers(1, n)) if n > 1 else 0
    return np.concatenate([a[:p], b[p:]]), np.concatenate([b[:p], a[p:]])


def cauchy_mutation(w: np.ndarray, prob: float, scale: float, rng: np.random.Generator) -> np.ndarray:
    """A copy with each weight, with probability prob, plus Cauchy(0, scale) noise."""
    mask = rng.random(w.shape) < prob
    return w + mask * scale * rng.standard_cauchy(w.shape)


def recombine(parents: np.ndarray, n_children: int, prob: float, scale: float, rng: np.random.Generator) -> np.ndarray:
    """``n_children`` mutated children of distinct random parent pairs (rows of ``parents``), (n_children, n)."""
    kids = []
    while len(kids) < n_children:
        i, j = rng.choice(len(parents), size=2, replace=False)
        kids.extend(one_point_crossover(parents[i], parents[j], rng))
    return np.array([cauchy_mutation(k, prob, scale, rng) for k in kids[:n_children]])


def permutation_probabilities(fitness: np.ndarray, n: int) -> np.ndarray:
    """Marking probability of each survivor's weights: 1 - ((f - f_min) / (f_max - f_min)) ** (1/n)."""
    f = np.asarray(fitness, dtype=np.float64)
    lo, hi = f.min(), f.max()
    if hi == lo:
        return np.ones_like(f)
    return 1.0 - ((f - lo) / (hi - lo)) ** (1.0 / n)


def permute_subpopulations(P: np.ndarray, prob: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """In each column, shuffle the weights of the rows marked (row j with probability prob[j]) among themselves."""
    P = P.copy()
    rows = len(prob)
    for i in range(P.shape[1]):
        marked = np.flatnonzero(rng.random(rows) < prob)
        if len(marked) > 1:
            P[marked, i] = P[rng.permutation(marked), i]
    return P


class CoSyNE:
    """CoSyNE with ask/tell: ask returns the m networks of the population, tell runs one generation."""

    def __init__(
        self,
        n_inputs: int,
        hidden: int,
        rng: np.random.Generator,
        pop_size: int = 20,
        mutation_prob: float = 0.3,
        cauchy_scale: float = 0.3,
        offspring: int | None = None,
        recurrent: bool = False,
    ) -> None:
        self.n_inputs, self.hidden, self.rng, self.recurrent = n_inputs, hidden, rng, recurrent
        self.n = n_weights(n_inputs, hidden, recurrent)
        self.m = pop_size
        self.n_parents = max(2, math.ceil(pop_size / 4))
        self.offspring = offspring if offspring is not None else max(1, math.ceil(pop_size / 4))
        if not 1 <= self.offspring < pop_size:
            raise ValueError(f"offspring must be in 1..pop_size-1; got {self.offspring}")
        self.mutation_prob, self.cauchy_scale = mutation_prob, cauchy_scale
        self.P = rng.uniform(-1.0, 1.0, (self.m, self.n))
        self.generation = 0

    def ask(self) -> list[WeightVector]:
        """The m networks of the current population, row by row."""
        return [WeightVector(self.P[j].copy(), self.n_inputs, self.hidden, self.recurrent) for j in range(self.m)]

    def tell(self, fitnesses) -> None:
        """One generation: sort, recombine into the worst rows, permute the survivors' subpopulations."""
        f = np.asarray(fitnesses, dtype=np.float64)
        if f.shape != (self.m,):
            raise ValueError(f"tell needs {self.m} fitnesses; got {len(f)}")
        order = np.argsort(-f, kind="stable")
        P, f = self.P[order], f[order]
        survivors = self.m - self.offspring
        P[survivors:] = recombine(P[: self.n_parents], self.offspring, self.mutation_prob, self.cauchy_scale, self.rng)
        prob = np.zeros(self.m)
        prob[:survivors] = permutation_probabilities(f[:survivors], self.n)
        self.P = permute_subpopulations(P, prob, self.rng)
        self.generation += 1


def run_cosyne(config: CoSyNEConfig, seed: int, progress: ProgressFn | None = None) -> RunResult:
    """One CoSyNE run from a seed (counting and stopping rules: cgpann.methods.base)."""
    return run_python(config, seed, progress)
