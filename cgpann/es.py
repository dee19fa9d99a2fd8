"""The (1 + lambda) evolution strategy of CGP, as an ask/tell optimizer.

The first ``ask`` returns ``initial`` random genotypes (the paper: 5); later asks
return ``offspring`` mutated copies of the parent (the paper: 4). ``tell`` selects:
the best of the initial population becomes the parent; afterwards the best
offspring replaces the parent if its fitness is at least the parent's (neutral
drift: ties go to the offspring). Among equally fit candidates the last one asked
wins, so the newest genotype is always preferred on ties.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from cgpann.genome import Genome, GenomeSpec


class OnePlusLambda:
    """(1 + lambda)-ES over CGPANN genotypes with ask/tell."""

    def __init__(
        self,
        spec: GenomeSpec,
        mutate: Callable[[Genome, np.random.Generator], Genome],
        rng: np.random.Generator,
        offspring: int = 4,
        initial: int = 5,
    ) -> None:
        if offspring < 1 or initial < 1:
            raise ValueError(f"offspring and initial must be >= 1; got {offspring}, {initial}")
        self.spec, self.mutate, self.rng = spec, mutate, rng
        self.offspring, self.initial = offspring, initial
        self.parent: Genome | None = None
        self.parent_fitness = -np.inf
        self.generation = 0
        self._pending: list[Genome] = []

    def ask(self) -> list[Genome]:
        """The next genotypes to evaluate."""
        if self.parent is None:
            self._pending = [Genome.random(self.spec, self.rng) for _ in range(self.initial)]
        else:
            self._pending = [self.mutate(self.parent, self.rng) for _ in range(self.offspring)]
        return list(self._pending)

    def tell(self, fitnesses: Sequence[float]) -> bool:
        """Select from the last ask (fitness per genotype, prefix allowed); True if the parent changed."""
        if not 0 < len(fitnesses) <= len(self._pending):
            raise ValueError(f"tell needs 1..{len(self._pending)} fitnesses; got {len(fitnesses)}")
        f = np.asarray(fitnesses, dtype=np.float64)
        best = int(len(f) - 1 - np.argmax(f[::-1]))  # last index of the maximum
        changed = False
        if self.parent is None or f[best] >= self.parent_fitness:
            self.parent, self.parent_fitness = self._pending[best], float(f[best])
            changed = True
        self._pending = []
        self.generation += 1
        return changed
