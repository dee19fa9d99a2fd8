"""Ask/tell optimizers over genotypes: the (1 + lambda)-ES of CGP, and random search.

Both work on any genotype (a CGPANN :class:`~cgpann.genome.Genome`, or the fixed
network of the weight-only baseline): they are given a function that draws a random
genotype and, for the ES, one that mutates a parent.

:class:`OnePlusLambda`: the first ``ask`` returns ``initial`` random genotypes (the
paper: 5); later asks return ``offspring`` mutated copies of the parent (the paper:
4). ``tell`` selects: the best of the initial population becomes the parent;
afterwards the best offspring replaces the parent if its fitness is at least the
parent's (neutral drift: ties go to the offspring). Among equally fit candidates the
last one asked wins, so the newest genotype is always preferred on ties. With
``rate_window`` > 0 the mutation (a :class:`cgpann.mutation.Mutation`) adapts its rate by
the 1/5 success rule every ``rate_window`` generations (:mod:`cgpann.mutation`);
``rate_history`` lists [evaluations, new rate] at each change. With ``grow_after`` > 0 the
mutation's ``cols_used`` grows by one after that many generations without improvement, up to
``cols_max`` (adaptive network size); ``cols_history`` lists [evaluations, columns] at each growth.

:class:`RandomSearch`: every ``ask`` returns one fresh random genotype; its "parent"
is the best genotype so far (ties: the newest), so progress reads the same way.

Driven by :func:`cgpann.methods.base.search`, these are the readable reference of the
compiled search loop (:mod:`cgpann.loop`), which runs the same rules without a Python
call per genotype.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from cgpann.mutation import one_fifth_rule

RandomFn = Callable[[np.random.Generator], Any]
MutateFn = Callable[[Any, np.random.Generator], Any]


class OnePlusLambda:
    """(1 + lambda)-ES with ask/tell."""

    def __init__(
        self,
        random_genotype: RandomFn,
        mutate: MutateFn,
        rng: np.random.Generator,
        offspring: int = 4,
        initial: int = 5,
        rate_window: int = 0,
        rate_min: float = 0.0,
        grow_after: int = 0,
        cols_max: int = 0,
    ) -> None:
        if offspring < 1 or initial < 1:
            raise ValueError(f"offspring and initial must be >= 1; got {offspring}, {initial}")
        self.random_genotype, self.mutate, self.rng = random_genotype, mutate, rng
        self.offspring, self.initial = offspring, initial
        self.parent: Any = None
        self.parent_fitness = -np.inf
        self.generation = 0
        self._pending: list = []
        self.rate_window, self.rate_min = rate_window, rate_min
        self.evaluations = self._successes = self._window = 0
        self.rate_history: list[list] = []
        self.grow_after, self.cols_max, self._stall = grow_after, cols_max, 0
        self.cols_history: list[list] = []

    def ask(self) -> list:
        """The next genotypes to evaluate."""
        if self.parent is None:
            self._pending = [self.random_genotype(self.rng) for _ in range(self.initial)]
        else:
            self._pending = [self.mutate(self.parent, self.rng) for _ in range(self.offspring)]
        return list(self._pending)

    def tell(self, fitnesses: Sequence[float]) -> bool:
        """Select from the last ask (fitness per genotype, prefix allowed); True if the parent changed."""
        if not 0 < len(fitnesses) <= len(self._pending):
            raise ValueError(f"tell needs 1..{len(self._pending)} fitnesses; got {len(fitnesses)}")
        f = np.asarray(fitnesses, dtype=np.float64)
        best = int(len(f) - 1 - np.argmax(f[::-1]))  # last index of the maximum
        changed, first, before = False, self.parent is None, self.parent_fitness
        if self.parent is None or f[best] >= self.parent_fitness:
            self.parent, self.parent_fitness = self._pending[best], float(f[best])
            changed = True
        self._pending = []
        self.generation += 1
        self.evaluations += len(f)
        if self.rate_window and not first:
            self._adapt_rate(bool(f[best] > before))
        if self.grow_after and not first:
            self._grow(bool(f[best] > before))
        return changed

    def _grow(self, success: bool) -> None:
        """Adaptive network size: after grow_after generations without improvement, one more column."""
        self._stall = 0 if success else self._stall + 1
        if self._stall == self.grow_after:
            self._stall = 0
            if self.mutate.cols_used < self.cols_max:
                self.mutate = dataclasses.replace(self.mutate, cols_used=self.mutate.cols_used + 1)
                self.cols_history.append([self.evaluations, self.mutate.cols_used])

    def _adapt_rate(self, success: bool) -> None:
        """Count a generation for the 1/5 success rule; at a window's end, change the mutation's rate."""
        self._successes += success
        self._window += 1
        if self._window == self.rate_window:
            rate = float(one_fifth_rule(self.mutate.rate, self._successes, self._window, self.rate_min))
            self._successes = self._window = 0
            if rate != self.mutate.rate:
                self.mutate = dataclasses.replace(self.mutate, rate=rate)
                self.rate_history.append([self.evaluations, rate])


class RandomSearch(OnePlusLambda):
    """Fresh random genotypes, one per ask; the parent is the best so far (ties: the newest)."""

    def __init__(self, random_genotype: RandomFn, rng: np.random.Generator) -> None:
        super().__init__(random_genotype, lambda parent, rng: random_genotype(rng), rng, offspring=1, initial=1)

    def ask(self) -> list:
        """One fresh random genotype."""
        self._pending = [self.random_genotype(self.rng)]
        return list(self._pending)
