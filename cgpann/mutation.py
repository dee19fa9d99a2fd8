"""Point mutation of CGPANN genotypes.

A gene is one of: a connection, a weight, a switch (3 per node input), a node's
function (1 per node), or an output. ``mode="count"`` (the CGPANN literature's
reading of "mutation rate R") changes exactly ``max(1, round(R * length))`` distinct
genes chosen uniformly; ``mode="probability"`` changes each gene independently with
probability R. A chosen gene always changes value:

- connection: resampled uniformly among the other legal sources (program inputs and
  nodes of the levels-back previous columns); kept if it has no alternative;
- weight: resampled uniformly in [-1, 1);
- switch: flipped;
- function: resampled among the other functions;
- output: resampled uniformly among the other nodes and program inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from cgpann.genome import Genome, GenomeError

MODES = ("count", "probability")


@dataclass(frozen=True)
class Mutation:
    """A mutation operator: rate R in (0, 1] and mode ``count`` or ``probability``."""

    rate: float = 0.1
    mode: str = "count"

    def __post_init__(self) -> None:
        if not (0.0 < float(self.rate) <= 1.0):
            raise GenomeError(f"mutation rate must be in (0, 1]; got {self.rate!r}")
        if self.mode not in MODES:
            raise GenomeError(f"mutation mode must be one of {MODES}; got {self.mode!r}")

    def n_genes(self, length: int) -> int:
        """Genes changed per offspring in count mode."""
        return max(1, int(round(self.rate * length)))

    def choose(self, length: int, rng: np.random.Generator) -> np.ndarray:
        """Sorted indices of the genes to change."""
        if self.mode == "count":
            n = min(self.n_genes(length), length)
            return _floyd_sample(length, rng.random(n))
        return np.flatnonzero(rng.random(length) < self.rate)

    def __call__(self, parent: Genome, rng: np.random.Generator) -> Genome:
        """A mutated copy of parent (the parent is left unchanged)."""
        child = parent.copy()
        child.meta = {}
        mutate_genes(child, self.choose(parent.spec.length, rng), rng)
        return child


def mutate_genes(genome: Genome, genes: np.ndarray, rng: np.random.Generator) -> None:
    """Change the given gene indices of genome in place (see the module docstring)."""
    s = genome.spec
    _mutate(genome.connections, genome.weights, genome.switches, genome.functions, genome.outputs,
            np.asarray(genes, dtype=np.int64), rng.random(len(genes)), s.rows, s.n_inputs,
            s.effective_levels_back, s.n_functions)  # fmt: skip


@numba.njit(cache=True)
def _floyd_sample(length, u):
    """Floyd's algorithm: len(u) distinct indices of range(length), uniformly, sorted."""
    chosen = np.zeros(length, dtype=np.bool_)
    n = u.shape[0]
    for i in range(n):
        j = length - n + i
        t = int(u[i] * (j + 1))
        if chosen[t]:
            chosen[j] = True
        else:
            chosen[t] = True
    return np.flatnonzero(chosen)


@numba.njit(cache=True)
def _mutate(conn, weights, switches, functions, outputs, genes, u, rows, n_in, levels_back, n_functions):
    """Apply one change per gene index; u[i] in [0, 1) picks gene i's new value."""
    n, a = conn.shape
    per = 3 * a + 1
    for i in range(genes.shape[0]):
        g = genes[i]
        if g >= n * per:  # an output gene: any node or program input but the current one
            o = g - n * per
            pick = int(u[i] * (n_in + n - 1))
            outputs[o] = pick + 1 if pick >= outputs[o] else pick
            continue
        k, pos = g // per, g % per
        if pos < a:  # connection: program inputs, then nodes of the levels-back columns
            col = k // rows
            first = max(0, col - levels_back) * rows
            n_src = n_in + col * rows - first
            if n_src > 1:
                cur = conn[k, pos]
                cur_idx = cur if cur < n_in else cur - first
                pick = int(u[i] * (n_src - 1))
                if pick >= cur_idx:
                    pick += 1
                conn[k, pos] = pick if pick < n_in else first + pick
        elif pos < 2 * a:
            weights[k, pos - a] = 2.0 * u[i] - 1.0
        elif pos < 3 * a:
            switches[k, pos - 2 * a] = not switches[k, pos - 2 * a]
        elif n_functions > 1:
            pick = int(u[i] * (n_functions - 1))
            functions[k] = pick + 1 if pick >= functions[k] else pick
