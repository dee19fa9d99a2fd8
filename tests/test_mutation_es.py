"""Mutation (gene counts, legality) and the (1+4)-ES (ties, selection, counting, determinism)."""

import numpy as np
import pytest

from cgpann.es import OnePlusLambda
from cgpann.genome import Genome, GenomeError, GenomeSpec
from cgpann.methods.cgpann import CGPANNConfig, run_cgpann
from cgpann.mutation import Mutation
from cgpann.task import make_task


def changed_genes(a: Genome, b: Genome) -> int:
    return int(
        sum(
            np.sum(getattr(a, f) != getattr(b, f))
            for f in ("connections", "weights", "switches", "functions", "outputs")
        )
    )


def test_genome_length_counts_every_gene():
    spec = GenomeSpec(rows=15, cols=15, arity=6, outputs=4)
    assert spec.length == 225 * (3 * 6 + 1) + 4 == 4279
    assert Mutation(0.1).n_genes(spec.length) == 428


@pytest.mark.parametrize("levels_back", [None, 1, 3])
def test_count_mode_changes_exactly_round_rate_length_genes_and_stays_legal(levels_back):
    spec = GenomeSpec(rows=4, cols=6, outputs=3, levels_back=levels_back)
    mut = Mutation(0.2)
    rng = np.random.default_rng(11)
    g = Genome.random(spec, rng)
    for _ in range(500):
        child = mut(g, rng)
        child.validate()  # every connection legal for its column and levels-back
        assert changed_genes(g, child) == mut.n_genes(spec.length)
        assert np.all(np.abs(child.weights) <= 1.0)
        g = child


def test_parent_is_not_modified():
    rng = np.random.default_rng(0)
    g = Genome.random(GenomeSpec(rows=3, cols=3), rng)
    before = g.copy()
    Mutation(0.5)(g, rng)
    assert changed_genes(g, before) == 0


def test_probability_mode_changes_about_rate_times_length():
    spec = GenomeSpec(rows=10, cols=10, outputs=4)
    mut = Mutation(0.1, mode="probability")
    rng = np.random.default_rng(2)
    g = Genome.random(spec, rng)
    counts = [changed_genes(g, mut(g, rng)) for _ in range(200)]
    # binomial(n=1904, p=0.1): mean 190.4, std 13.1 per draw -> the mean of 200 draws within 4 sigma / sqrt(200)
    assert abs(np.mean(counts) - 0.1 * spec.length) < 4 * np.sqrt(spec.length * 0.09) / np.sqrt(200)


def test_each_gene_kind_is_reached():
    spec = GenomeSpec(rows=2, cols=3, arity=2, outputs=2)
    rng = np.random.default_rng(4)
    g = Genome.random(spec, rng)
    seen = set()
    for _ in range(300):
        c = Mutation(1 / spec.length)(g, rng)  # one gene at a time
        for f in ("connections", "weights", "switches", "functions", "outputs"):
            if np.any(getattr(c, f) != getattr(g, f)):
                seen.add(f)
    assert seen == {"connections", "weights", "switches", "functions", "outputs"}


@pytest.mark.parametrize("r", [0.0, -0.1, 1.5])
def test_bad_mutation_rates(r):
    with pytest.raises(GenomeError, match="rate"):
        Mutation(r)


def test_es_selection_ties_go_to_the_offspring():
    spec = GenomeSpec(rows=2, cols=2)
    es = OnePlusLambda(lambda r: Genome.random(spec, r), Mutation(0.2), np.random.default_rng(0))
    first = es.ask()
    assert len(first) == 5
    es.tell([3, 7, 7, 1, 2])
    assert es.parent is first[2] and es.parent_fitness == 7  # best; the later of equals
    kids = es.ask()
    assert len(kids) == 4
    assert es.tell([7, 5, 6, 7])  # ties with the parent: an offspring takes over
    assert es.parent is kids[3]
    kids = es.ask()
    assert not es.tell([1, 2, 3, 6])  # all worse: the parent stays
    assert es.parent_fitness == 7


def test_evaluation_counting_and_skipping():
    cfg = CGPANNConfig(task=make_task(goal=100), rows=5, cols=5, outputs=1, max_evals=3000)
    r = run_cgpann(cfg, 2)
    # the goal in generation G (the initial one is 1) counts 5 + 4 (G - 2) + k, k = 1..4
    assert 5 + 4 * (r.generations - 2) < r.evaluations <= 5 + 4 * (r.generations - 1)
    assert r.evaluations_performed < r.evaluations  # the skip fires on this cell (measured: 452 of 1,870)
    assert r.success == (r.best_fitness >= 100)
    # skipping identical networks never changes the outcome, only the work done
    r2 = run_cgpann(
        CGPANNConfig(task=make_task(goal=100), rows=5, cols=5, outputs=1, max_evals=3000, skip_identical=False), 2
    )
    assert (r2.evaluations, r2.best_fitness, r2.success) == (r.evaluations, r.best_fitness, r.success)
    assert r2.evaluations_performed == r2.evaluations


def test_budget_exhausted_is_a_failure():
    r = run_cgpann(CGPANNConfig(rows=3, cols=3, max_evals=37), 0)
    assert not r.success and r.evaluations == 37


def test_determinism_by_seed():
    cfg = CGPANNConfig(task=make_task(init="random", goal=200), max_evals=2000)
    a, b, c = run_cgpann(cfg, 5), run_cgpann(cfg, 5), run_cgpann(cfg, 6)
    assert a.as_dict() | {"wall_time": 0} == b.as_dict() | {"wall_time": 0}
    assert a.champion.network().key() == b.champion.network().key()
    assert a.start_state != c.start_state


def test_random_start_drawn_per_evaluation_has_no_single_start():
    r = run_cgpann(CGPANNConfig(task=make_task(init="random", init_draw="evaluation", goal=50), max_evals=500), 1)
    assert r.start_state is None and r.evaluations_performed == r.evaluations


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_short_real_evolution_reaches_the_goal(backend):
    from cgpann.physics import backend_for

    cfg = CGPANNConfig(task=make_task(goal=100), backend=backend, max_evals=5000)
    r = run_cgpann(cfg, 0)
    assert r.success
    survived = backend_for(cfg).evaluate(r.champion.network(), np.zeros((1, 6)), 100)
    assert survived[0] == 100
    assert r.champion.meta["physics"]["backend"] == backend


def test_full_goal_evolution_on_the_analytic_backend():
    """A real run of the paper's cell to 100,000 decisions (seed 1 takes 23,950 evaluations, ~2 s)."""
    cfg = CGPANNConfig(max_evals=60000)
    r = run_cgpann(cfg, 1)
    assert r.success and r.best_fitness == 100_000
