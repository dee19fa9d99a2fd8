"""The gene chooser's rules (cgpann.mutation), from the algorithms they implement.

Floyd's algorithm (Bentley and Floyd 1987, "Programming pearls: a sample of brilliance"):
for i = length - n .. length - 1, draw t uniform in {0, .., i} and take t, or i if t is
taken. Every n-subset comes out equally often. With t = floor(u (i + 1)) the uniform
u = (k + 1/2) / (i + 1) gives t = k exactly, so running the chooser on every such grid
point enumerates each draw once: each subset must appear
length! / (length - n)! / C(length, n) = n! times.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest

from cgpann.genome import Genome, GenomeError, GenomeSpec, gene_table
from cgpann.mutation import (
    SIGMA_MAX,
    SIGMA_MIN,
    Mutation,
    change_gene,
    choose_by_probability,
    choose_genes,
    chooser_scratch,
    mutate_genes,
)


@pytest.mark.parametrize(("length", "n"), [(3, 1), (5, 2), (6, 3), (70, 2)])
def test_floyds_chooser_gives_every_subset_equally_often(length, n):
    steps = [length - n + i for i in range(n)]
    grids = [[(k + 0.5) / (i + 1) for k in range(i + 1)] for i in steps]
    chosen, out = chooser_scratch(length), np.empty(n + 1, dtype=np.int64)
    seen = Counter()
    for u in itertools.product(*grids):
        m = choose_genes(length, np.array(u), chosen, out)
        assert m == n
        picked = tuple(int(v) for v in out[:m])
        assert list(picked) == sorted(set(picked))  # distinct, ascending
        assert not chosen.any()  # the bit set is left all-clear for the next call
        seen[picked] += 1
    assert len(seen) == math.comb(length, n)
    assert set(seen.values()) == {math.factorial(n)}


def test_probability_mode_takes_exactly_the_genes_below_the_rate():
    u = np.array([0.5, 0.1, 0.0999, 0.1001, 0.0, 0.9, 0.05])
    out = np.empty(len(u), dtype=np.int64)
    m = choose_by_probability(0.1, u, out)
    assert list(out[:m]) == [2, 4, 6]  # u < rate strictly: 0.1 itself is not taken


@pytest.mark.parametrize("length", [1, 63, 64, 65, 4095, 4096, 4097, 4160, 4279, 8191, 8192, 8193])
def test_the_choosers_bit_set_holds_one_bit_per_gene(length):
    bits = chooser_scratch(length)
    assert bits.dtype == np.uint64 and not bits.any()
    assert len(bits) == math.ceil(length / 64)  # the fewest 64-bit words that hold length bits


def test_floyds_chooser_reaches_the_last_genes_of_the_papers_genome():
    length, n = 4279, 428  # 15 x 15 nodes of arity 6 and 4 outputs; 10% of the genes
    out = np.empty(n + 1, dtype=np.int64)
    m = choose_genes(length, np.full(n, 1 - 1e-12), chooser_scratch(length), out)  # t = i: the last n genes
    assert m == n and np.array_equal(out[:n], np.arange(length - n, length))


class Draws:
    """An rng stand-in whose random(n) returns the given uniforms."""

    def __init__(self, u) -> None:
        self.u = np.asarray(u, dtype=np.float64)

    def random(self, n: int) -> np.ndarray:
        """The uniforms."""
        assert n == len(self.u)
        return self.u.copy()


def change_one(child: Genome, gene: int, u: float, path: str) -> None:
    """Change one gene of child with the uniform u: count/probability modes' change_genes, or single mode's change_gene."""
    if path == "genes":
        mutate_genes(child, np.array([gene]), Draws([u]))
    else:
        c = child
        table = gene_table(c.spec)
        change_gene(c.connections, c.weights, c.switches, c.functions, c.outputs, table, gene, u, c.spec.n_inputs, 0.0)


@pytest.mark.parametrize("path", ["genes", "single"])
@pytest.mark.parametrize(
    ("levels_back", "node", "legal"),
    [
        (None, 0, range(6)),  # column 0: the program inputs
        (None, 4, range(10)),  # column 2: inputs, nodes 0-3 (slots 6-9)
        (1, 4, [0, 1, 2, 3, 4, 5, 8, 9]),  # levels-back 1: inputs and column 1's nodes 2, 3 only
    ],
)
def test_a_connection_is_resampled_uniformly_among_the_other_legal_sources(levels_back, node, legal, path):
    # 2 x 3 nodes of arity 6: node j's genes start at 19 j, its first connection first. On the grid
    # u = (k + 1/2) / (L - 1), k < L - 1, a uniform choice among the L - 1 other sources takes each once.
    spec = GenomeSpec(rows=2, cols=3, outputs=1, levels_back=levels_back)
    legal = list(legal)
    parent = Genome.random(spec, np.random.default_rng(0))
    for current in (legal[0], legal[len(legal) // 2], legal[-2], legal[-1]):
        parent.connections[node, 0] = current
        got = []
        for k in range(len(legal) - 1):
            child = parent.copy()
            change_one(child, 19 * node, (k + 0.5) / (len(legal) - 1), path)
            got.append(int(child.connections[node, 0]))
        assert sorted(got) == [v for v in legal if v != current], current


def test_a_weight_sigma_is_accepted_on_the_closed_range_only():
    assert SIGMA_MIN == 1e-3 and SIGMA_MAX == 2.0
    for sigma in (SIGMA_MIN, 0.5, SIGMA_MAX):
        assert Mutation(0.1, weight_sigma=sigma).weight_sigma == sigma
    for sigma in (np.nextafter(SIGMA_MIN, 0), 0.0, -0.5, np.nextafter(SIGMA_MAX, 3), 3.0):
        with pytest.raises(GenomeError, match=r"weight sigma \(--weight-sigma\) must be in \[0.001, 2.0\]"):
            Mutation(0.1, weight_sigma=sigma)


def test_bad_mutation_rate_windows_below_one_are_refused():
    # A window of generations per 1/5-rule step is a count: 1, 2, ... are windows; 0 and below are refused by name.
    for window in (1, 2, 10):
        assert Mutation(0.1, rate_adaptation="one-fifth", rate_window=window).window == window
    for window in (0, -1, -10):
        with pytest.raises(GenomeError, match=r"rate window \(--rate-window\) must be an integer >= 1"):
            Mutation(0.1, rate_adaptation="one-fifth", rate_window=window)


def test_the_one_fifth_rule_at_its_boundary_by_hand():
    # Rechenberg's 1/5 rule: a success share above 1/5 divides the rate by 0.817, below multiplies it, exactly 1/5
    # keeps it. 2 of 9 (0.222) is above, 2 of 10 exactly, 2 of 11 below; 1 of 4 (0.25) above.
    from cgpann.mutation import one_fifth_rule

    assert one_fifth_rule(0.1, 2, 9, 1e-3) == 0.1 / 0.817
    assert one_fifth_rule(0.1, 1, 4, 1e-3) == 0.1 / 0.817
    assert one_fifth_rule(0.1, 2, 10, 1e-3) == 0.1
    assert one_fifth_rule(0.1, 2, 11, 1e-3) == 0.1 * 0.817


def test_a_self_adapted_sigmas_learning_rate_by_hand():
    # tau = 1 / sqrt(number of weight genes) (sigma_tau's rule, the usual 1 / sqrt(N)): 5 x 5 nodes of arity 6: 150.
    from cgpann.mutation import sigma_tau

    assert GenomeSpec(rows=5, cols=5).arity == 6
    assert sigma_tau(GenomeSpec(rows=5, cols=5)) == 1.0 / math.sqrt(150)
    assert sigma_tau(GenomeSpec(rows=1, cols=2)) == 1.0 / math.sqrt(12)
