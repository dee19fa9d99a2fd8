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

Random numbers: count mode takes n uniforms to choose the genes (Floyd's algorithm),
probability mode one per gene (chosen if < R); then one uniform per chosen gene,
ascending, picks its new value. The compiled search loop (:mod:`cgpann.loop`) takes the
same uniforms in the same order, through the same functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from cgpann.genome import (
    CONNECTION,
    FUNCTION,
    GENE_CHOICES,
    GENE_FIRST,
    GENE_INPUT,
    GENE_KIND,
    GENE_NODE,
    OUTPUT,
    SWITCH,
    WEIGHT,
    Genome,
    GenomeError,
    gene_table,
)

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
    genes = np.asarray(genes, dtype=np.int64)
    change_genes(
        genome.connections,
        genome.weights,
        genome.switches,
        genome.functions,
        genome.outputs,
        gene_table(s),
        genes,
        len(genes),
        rng.random(len(genes)),
        s.n_inputs,
    )


def _de_bruijn_table() -> np.ndarray:
    """Bit position of each isolated bit 1 << b, indexed by ((1 << b) * DE_BRUIJN mod 2**64) >> 58."""
    t = np.zeros(64, dtype=np.int64)
    for b in range(64):
        t[(((1 << b) * _DE_BRUIJN) & (2**64 - 1)) >> 58] = b
    return t


_DE_BRUIJN = 0x03F79D71B4CB0A89
_BIT_POSITION = _de_bruijn_table()


def chooser_scratch(length: int) -> np.ndarray:
    """The all-clear bit set :func:`choose_genes` needs for ``length`` indices."""
    return np.zeros((length + 63) // 64, dtype=np.uint64)


@numba.njit(cache=True)
def choose_genes(length, u, chosen, out):
    """Floyd's algorithm: len(u) distinct indices of range(length), uniformly, written sorted into out.

    ``chosen`` is an all-clear bit set (:func:`chooser_scratch`) and is left all-clear;
    ``out`` needs room for len(u) + 1; returns len(u). Index i = length - n + step draws
    t = floor(u * (i + 1)) and takes t, or i if t is taken already.
    """
    n = u.shape[0]
    one = np.uint64(1)
    for i in range(n):
        j = length - n + i
        t = int(u[i] * (j + 1))
        bit = one << np.uint64(t & 63)
        if chosen[t >> 6] & bit:
            chosen[j >> 6] |= one << np.uint64(j & 63)
        else:
            chosen[t >> 6] |= bit
    m = 0
    for w in range(chosen.shape[0]):  # the set bits, ascending: about 10% of the genes, in no pattern
        x = chosen[w]
        base = w << 6
        while x:
            low = x & (~x + one)  # the lowest set bit
            out[m] = base + _BIT_POSITION[(low * np.uint64(_DE_BRUIJN)) >> np.uint64(58)]
            m += 1
            x ^= low
        chosen[w] = 0
    return m


@numba.njit(cache=True)
def choose_by_probability(rate, u, out):
    """Indices i with u[i] < rate, ascending, written into out; returns how many."""
    m = 0
    for i in range(u.shape[0]):
        if u[i] < rate:
            out[m] = i
            m += 1
    return m


@numba.njit(cache=True)
def _floyd_sample(length, u):
    """Floyd's algorithm: len(u) distinct indices of range(length), uniformly, sorted."""
    out = np.empty(u.shape[0] + 1, dtype=np.int64)
    n = choose_genes(length, u, np.zeros((length + 63) // 64, dtype=np.uint64), out)
    return out[:n]


@numba.njit(cache=True)
def change_genes(conn, weights, switches, functions, outputs, table, genes, count, u, n_in):
    """Give genes[i] (i < count) another legal value, picked by u[i] in [0, 1) (module docstring; table: gene_table).

    One call for all the genes of a mutation. The genes are sorted by kind first, then each
    kind is changed in its own loop: the kind of the next chosen gene is unpredictable, and
    a mispredicted branch per gene cost more than the sort (every gene is distinct, so the
    order in which they change does not matter).
    """
    by_kind = np.empty((5, count), dtype=np.int64)
    n_kind = np.zeros(5, dtype=np.int64)
    for i in range(count):
        kind = table[genes[i], GENE_KIND]
        by_kind[kind, n_kind[kind]] = i
        n_kind[kind] += 1
    a = conn.shape[1]
    conn_flat, weights_flat, switches_flat = conn.reshape(-1), weights.reshape(-1), switches.reshape(-1)
    for q in range(n_kind[CONNECTION]):  # program inputs, then nodes of the levels-back columns
        i = by_kind[CONNECTION, q]
        g = genes[i]
        n_src = table[g, GENE_CHOICES]
        if n_src > 1:
            first = table[g, GENE_FIRST]
            at = table[g, GENE_NODE] * a + table[g, GENE_INPUT]
            cur = conn_flat[at]
            cur_idx = cur if cur < n_in else cur - first
            pick = int(u[i] * (n_src - 1))
            pick += pick >= cur_idx
            conn_flat[at] = pick if pick < n_in else first + pick
    for q in range(n_kind[WEIGHT]):
        i = by_kind[WEIGHT, q]
        g = genes[i]
        weights_flat[table[g, GENE_NODE] * a + table[g, GENE_INPUT]] = 2.0 * u[i] - 1.0
    for q in range(n_kind[SWITCH]):
        g = genes[by_kind[SWITCH, q]]
        at = table[g, GENE_NODE] * a + table[g, GENE_INPUT]
        switches_flat[at] = not switches_flat[at]
    for q in range(n_kind[FUNCTION]):
        i = by_kind[FUNCTION, q]
        g = genes[i]
        if table[g, GENE_CHOICES] > 1:
            k = table[g, GENE_NODE]
            pick = int(u[i] * (table[g, GENE_CHOICES] - 1))
            functions[k] = pick + 1 if pick >= functions[k] else pick
    for q in range(n_kind[OUTPUT]):  # any node or program input but the current one
        i = by_kind[OUTPUT, q]
        g = genes[i]
        k = table[g, GENE_NODE]
        pick = int(u[i] * (table[g, GENE_CHOICES] - 1))
        outputs[k] = pick + 1 if pick >= outputs[k] else pick
