"""Point mutation of CGPANN genotypes.

A gene is one of: a connection, a weight, a switch (3 per node input), a node's
function (1 per node), or an output. ``mode="count"`` (the CGPANN literature's
reading of "mutation rate R") changes exactly ``max(1, round(R * length))`` distinct
genes chosen uniformly; ``mode="probability"`` changes each gene independently with
probability R. A chosen gene always changes value:

- connection: resampled uniformly among the other legal sources (program inputs and
  nodes of the levels-back previous columns); kept if it has no alternative;
- weight: resampled uniformly in [-1, 1];
- switch: flipped;
- function: resampled among the other functions;
- output: resampled uniformly among the other nodes and program inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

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
            return np.sort(rng.choice(length, size=self.n_genes(length), replace=False))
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
    a, per = s.arity, s.genes_per_node
    node_part = genes[genes < s.n_nodes * per]
    out_idx = genes[genes >= s.n_nodes * per] - s.n_nodes * per
    k, pos = node_part // per, node_part % per

    conn = pos < a
    ck, cc = k[conn], pos[conn]
    if len(ck):
        col = s.node_column(ck)
        n_src = s.n_sources(col)
        cur = s.source_index(col, genome.connections[ck, cc])
        pick = np.floor(rng.random(len(ck)) * (n_src - 1)).astype(np.int64)
        new = np.where(n_src > 1, pick + (pick >= cur), cur)
        genome.connections[ck, cc] = s.source_id(col, new)

    wt = (pos >= a) & (pos < 2 * a)
    if wt.any():
        genome.weights[k[wt], pos[wt] - a] = rng.uniform(-1.0, 1.0, int(wt.sum()))

    sw = (pos >= 2 * a) & (pos < 3 * a)
    if sw.any():
        genome.switches[k[sw], pos[sw] - 2 * a] ^= True

    fn = pos == 3 * a
    if fn.any() and s.n_functions > 1:
        fk = k[fn]
        pick = rng.integers(0, s.n_functions - 1, len(fk))
        genome.functions[fk] = pick + (pick >= genome.functions[fk])

    if len(out_idx):
        n_src = s.n_inputs + s.n_nodes
        pick = rng.integers(0, n_src - 1, len(out_idx))
        genome.outputs[out_idx] = pick + (pick >= genome.outputs[out_idx])
