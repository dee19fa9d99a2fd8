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


# --- Node-level recurrence (Turner and Miller's recurrent CGP, cgpann.genome's docstring) ---------------------------
#
# A connection gene of node k (0-based; n nodes, n_in genome inputs) mutated by its uniform u under recurrence
# p > 0: u < p takes the recurrent class, the node ids n_in + k .. n_in + n - 1 (nodes at or after k), by v = u / p;
# otherwise the feedforward class, the gene's legal sources without recurrence (the genome's inputs and the nodes of
# the levels-back previous columns), by v = (u - p) / (1 - p). Within the class the gene takes another value than its
# own, uniformly by v (any value of the class if its own is in the other class), and keeps its own value if that is
# the class's only one. On the grid v = (j + 1/2) / m, j < m, of the m values it may take, a uniform choice takes
# each exactly once.


def legal_classes(spec: GenomeSpec, k: int) -> tuple[list[int], list[int]]:
    """(feedforward, recurrent) source ids of node k, from the genotype's definition, not from gene_table."""
    n_in, rows = spec.n_genome_inputs, spec.rows
    col = k // rows
    back = spec.cols if spec.levels_back is None else spec.levels_back
    earlier = [c * rows + r for c in range(max(0, col - back), col) for r in range(rows)]
    return list(range(n_in)) + [n_in + j for j in earlier], [n_in + j for j in range(k, spec.n_nodes)]


def change_recurrent(child: Genome, gene: int, u: float, path: str) -> bool | None:
    """Change one gene of child by u with its spec's recurrence: change_genes (count/probability) or change_gene (single)."""
    s = child.spec
    if path == "genes":
        mutate_genes(child, np.array([gene]), Draws([u]))
        return None
    c = child
    table = gene_table(s)
    return change_gene(
        c.connections,
        c.weights,
        c.switches,
        c.functions,
        c.outputs,
        table,
        gene,
        u,
        s.n_genome_inputs,
        0.0,
        s.recurrence,
    )


@pytest.mark.parametrize("path", ["genes", "single"])
@pytest.mark.parametrize(
    "spec",
    [
        GenomeSpec(rows=2, cols=3, arity=2, outputs=1, recurrence=0.25),
        GenomeSpec(rows=2, cols=3, arity=2, outputs=2, levels_back=1, recurrence=0.75, feedback=True),
    ],
    ids=["p0.25", "p0.75-levels-back-1-feedback"],
)
def test_a_recurrent_connection_is_redrawn_in_the_class_its_uniform_picks(spec, path):
    p, per = spec.recurrence, spec.genes_per_node
    parent = Genome.random(spec, np.random.default_rng(0))
    checked = 0
    for k in (0, 3, spec.n_nodes - 1):  # column 0, a middle column, the last node (its recurrent class: itself)
        forward, recurrent = legal_classes(spec, k)
        assert max(forward) < min(recurrent)  # the classes are disjoint: every recurrent id is at or after node k
        for current in (forward[0], forward[-1], recurrent[0], recurrent[-1]):
            parent.connections[k, 1] = current
            gene = k * per + 1
            for chosen, lo, width in ((recurrent, 0.0, p), (forward, p, 1.0 - p)):
                others = [v for v in chosen if v != current]
                if not others:  # the class holds only the gene's own value: kept, and nothing changed
                    child = parent.copy()
                    assert change_recurrent(child, gene, lo + 0.5 * width, path) in (None, False)
                    assert child.connections[k, 1] == current
                    continue
                got = []
                for j in range(len(others)):
                    child = parent.copy()
                    changed = change_recurrent(child, gene, lo + width * (j + 0.5) / len(others), path)
                    assert changed in (None, True)
                    got.append(int(child.connections[k, 1]))
                assert sorted(got) == others, (k, current, lo)
                checked += 1
            child = parent.copy()  # u = p exactly is not below p: the feedforward class, at its first value
            change_recurrent(child, gene, p, path)
            assert int(child.connections[k, 1]) == [v for v in forward if v != current][0], (k, current)
    assert checked == 3 * 4 * 2 - 2  # the last node's class {itself} is checked as kept, twice


class Script:
    """An rng stand-in whose random() returns the given uniforms one at a time, in order (and counts them)."""

    def __init__(self, u) -> None:
        self.u, self.used = list(u), 0

    def random(self, n: int | None = None) -> float:
        """The next uniform (single mode draws one at a time)."""
        assert n is None
        self.used += 1
        return self.u[self.used - 1]


def two_nodes(spec: GenomeSpec, output: int) -> Genome:
    """The hand-worked 1 x 2 genome of arity 1 on one input: node 0 reads input 0, node 1 reads node 0 (ids 0-2)."""
    return Genome(
        spec,
        np.array([[0], [1]]),
        np.array([[0.5], [0.5]]),
        np.array([[True], [True]]),
        np.zeros(2, np.int64),
        np.array([output]),
    )


@pytest.mark.parametrize("recurrence", [0.0, 0.5])
def test_a_connection_with_one_legal_value_is_kept_and_does_not_end_single_mutation(recurrence):
    # One program input, 1 x 2 nodes of arity 1: genes 0-3 node 0 (connection, weight, switch, function), 4-7 node 1,
    # 8 the output. Node 0 is in column 0, so its only feedforward source is input 0: a connection gene in that class
    # keeps it (u >= p picks that class). Single active mutation: "a gene that cannot change does not end the search",
    # and change_gene says True only if the value changed.
    spec = GenomeSpec(rows=1, cols=2, arity=1, outputs=1, n_inputs=1, functions=("tanh",), recurrence=recurrence)
    g = two_nodes(spec, output=1)
    for u in (0.5, 0.9, 0.999):
        for path in ("genes", "single"):
            child = g.copy()
            assert change_recurrent(child, 0, u, path) in (None, False)
            assert child.connections[0, 0] == 0
        child = g.copy()  # the function gene of a one-function set cannot change either
        assert change_recurrent(child, 3, u, "single") is False and child.functions[0] == 0
    rng = Script([0.5 / 9, 0.9, 3.5 / 9, 0.3, 8.5 / 9, 0.3])  # gene 0 (active: the output reads node 0), gene 3, 8
    child = Mutation(mode="single")(g, rng)
    assert rng.used == 6 and child.connections[0, 0] == 0 and child.functions[0] == 0
    assert child.outputs[0] != 1  # the search ended at the output gene, the first active gene that changed


def test_single_mutation_takes_two_uniforms_per_gene_tried_and_stops_when_they_run_out():
    # The compiled loop's single mode: from u[pos], one uniform picks the gene (varying[floor(u m)]), the next its
    # value; it returns the index after the pair of the first active gene that changed, -1 if fewer than two uniforms
    # are left before one did. Hand-worked: 1 x 2 nodes of arity 1, one input, the output reading input 0, so only the
    # output gene (8) is active; 3.5 / 9 picks the function gene 3 (two functions: it changes, but is inactive).
    from cgpann.mutation import active_genes, single_mutation

    spec = GenomeSpec(rows=1, cols=2, arity=1, outputs=1, n_inputs=1)
    table = gene_table(spec)
    g = two_nodes(spec, output=0)
    mask = np.zeros(spec.length, np.bool_)
    active_genes(g.connections, g.switches, g.outputs, table, 1, np.zeros(2, np.bool_), mask)
    assert mask.tolist() == [False] * 8 + [True]
    inactive, output = [3.5 / 9, 0.5], [8.5 / 9, 0.75]  # output: another of its 3 values, 2 (floor(0.75 * 2) = 1)

    def run(u, pos):
        c = g.copy()
        at = single_mutation(
            c.connections,
            c.weights,
            c.switches,
            c.functions,
            c.outputs,
            table,
            np.arange(spec.length),
            mask,
            np.array(u),
            pos,
            1,
            0.0,
        )
        return at, int(c.outputs[0]), int(c.functions[0])

    assert run(inactive * 4 + output, 0) == (10, 2, 0)  # the 5th gene tried ends it; function flipped 4 times
    assert run([0.1] + inactive * 4 + output, 1) == (11, 2, 0)  # the same from u[1]
    assert run(inactive * 4 + output[:1], 0) == (-1, 0, 0)  # one uniform left after 4 tries: ran out
    assert run(inactive * 3 + output, 2) == (8, 2, 0)  # from u[2]: 2 tries, then the output's pair, the last two


@pytest.mark.parametrize("path", ["genes", "single"])
def test_an_output_gene_is_resampled_uniformly_among_the_other_nodes_and_inputs(path):
    # 2 x 2 nodes, 4 inputs, 2 outputs: an output gene points at any of the 8 ids; on the grid u = (j + 1/2) / 7 a
    # uniform choice among the 7 others takes each once.
    spec = GenomeSpec(rows=2, cols=2, arity=2, outputs=2, n_inputs=4)
    parent = Genome.random(spec, np.random.default_rng(3))
    gene = spec.length - 1  # output 1
    for current in (0, 3, 4, 7):
        parent.outputs[1] = current
        got = []
        for j in range(7):
            child = parent.copy()
            change_one(child, gene, (j + 0.5) / 7, path)
            got.append(int(child.outputs[1]))
            assert child.outputs[0] == parent.outputs[0]
        assert sorted(got) == [v for v in range(8) if v != current], current


def test_the_normal_quantile_inverts_phi_in_the_tail_band_of_as241():
    # Wichura's AS241 uses its second polynomial for r = sqrt(-log(min(p, 1 - p))) <= 5, the third beyond; the band
    # 4 < r <= 5 (p from 1.4e-11 to 1.1e-7) is held here to Phi(x) = erfc(-x / sqrt 2) / 2 from the standard library,
    # not AS241. Tolerance: erfc's relative error at z = |x| / sqrt 2 (3 to 3.4) grows as 2 z^2 times the argument's
    # rounding, about 1e-14; measured at most 2.8e-14 over 2001 points of the band. A quantile off by 1e-13 relative
    # moves Phi by |x|^2 1e-13, about 3e-12.
    from cgpann.mutation import normal_quantile

    for p in (1e-7, 5e-8, 1e-8, 1e-9):
        assert 4.0 < math.sqrt(-math.log(p)) <= 5.0
        assert 0.5 * math.erfc(-normal_quantile(p) / math.sqrt(2)) == pytest.approx(p, rel=1e-13, abs=0)
        q = 1.0 - p
        assert 0.5 * math.erfc(normal_quantile(q) / math.sqrt(2)) == pytest.approx(1.0 - q, rel=1e-13, abs=0)
