"""Issue 26's operators: single active mutation, weight perturbation (fixed, self-adapted), 1/5 rule, growing size.

Each operator against a hand-worked genotype, the compiled loop equal to the reference ES for
each option, and bad values rejected with a message naming the option.
"""

import math
import statistics

import numpy as np
import pytest
from runs import same_run

from cgpann import loop
from cgpann.es import OnePlusLambda
from cgpann.experiment import RunConfig, run_evolution, run_evolution_reference
from cgpann.genome import Genome, GenomeError, GenomeSpec, gene_table
from cgpann.methods import MethodOptionError, make_config
from cgpann.mutation import (
    SIGMA_KEY,
    SIGMA_MAX,
    SIGMA_MIN,
    Mutation,
    active_genes,
    adapt_sigma,
    limited_table,
    mutate_genes,
    normal_quantile,
    one_fifth_rule,
    perturb_weight,
    random_limited,
    rate_floor,
    sigma_tau,
    single_mutation,
)
from cgpann.task import make_task


class Uniforms:
    """A stand-in Generator whose random() returns given values in order (and counts them)."""

    def __init__(self, values):
        self.values, self.used = list(values), 0

    def random(self, n=None):
        if n is None:
            self.used += 1
            return self.values[self.used - 1]
        out = np.array(self.values[self.used : self.used + n])
        self.used += n
        return out


def tiny() -> Genome:
    """1 row x 2 columns, arity 2, 1 output: node 0 (id 6) active, node 1 (id 7) junk.

    Gene order per node: conn0, conn1, w0, w1, sw0, sw1, function; node 0 genes 0-6, node 1 genes
    7-13, the output gene 14 (15 genes). Node 0: inputs x (switched on) and x_dot (switched off);
    node 1 reads node 0 and theta1; the output points at node 0.
    """
    spec = GenomeSpec(rows=1, cols=2, arity=2, outputs=1)
    g = Genome(
        spec,
        np.array([[0, 1], [6, 2]]),
        np.array([[0.5, -0.25], [0.75, 0.1]]),
        np.array([[True, False], [True, True]]),
        np.array([0, 1]),
        np.array([6]),
    )
    g.validate()
    return g


def pick(gene: int, length: int = 15) -> float:
    """The uniform that single mode reads as 'try gene'."""
    return (gene + 0.5) / length


# By hand: node 0 active, node 1 not. Active: node 0's conn0 (0) and w0 (2) (input 0 switched on),
# both its switches (4, 5), its function (6), and the output (14). conn1 (1) and w1 (3) feed a
# switched-off input; node 1's genes 7-13 are junk.
ACTIVE_BY_HAND = {0, 2, 4, 5, 6, 14}


def test_active_genes_by_hand():
    g = tiny()
    mask = np.zeros(g.spec.length, np.bool_)
    active_genes(g.connections, g.switches, g.outputs, gene_table(g.spec), g.spec.n_inputs, np.zeros(2, np.bool_), mask)
    assert set(np.flatnonzero(mask)) == ACTIVE_BY_HAND


def test_single_active_mutation_by_hand():
    """Genes 8 (node 1's conn1) and 3 (node 0's w1, switched off) are junk: tried and kept; 2 (w0) ends it."""
    g = tiny()
    u = [pick(8), 0.0, pick(3), 0.75, pick(2), 0.25, 0.9, 0.9]
    rng = Uniforms(u)
    child = Mutation(mode="single")(g, rng)
    assert rng.used == 6  # three genes tried, two uniforms each
    # gene 8: node 1 input 1 had source 2 (theta1); 7 legal sources (6 inputs + node 0); u=0 picks the
    # first other one, input 0. Gene 3: w1 = 2 * 0.75 - 1 = 0.5. Gene 2: w0 = 2 * 0.25 - 1 = -0.5.
    assert child.connections.tolist() == [[0, 1], [6, 0]]
    assert child.weights.tolist() == [[-0.5, 0.5], [0.75, 0.1]]
    assert child.switches.tolist() == g.switches.tolist()
    assert child.functions.tolist() == [0, 1] and child.outputs.tolist() == [6]
    assert g.weights[0, 0] == 0.5  # the parent is unchanged
    # the compiled operator on the same uniforms: the same genes, and the index of the next uniform
    c = g.copy()
    pos = single_mutation(
        c.connections,
        c.weights,
        c.switches,
        c.functions,
        c.outputs,
        gene_table(g.spec),
        np.arange(15),
        np.isin(np.arange(15), list(ACTIVE_BY_HAND)),
        np.array(u),
        0,
        6,
        0.0,
    )
    assert pos == 6 and c.to_json() == child.to_json()
    assert (
        single_mutation(
            c.connections,
            c.weights,
            c.switches,
            c.functions,
            c.outputs,
            gene_table(g.spec),
            np.arange(15),
            np.zeros(15, np.bool_),
            np.array(u),
            0,
            6,
            0.0,
        )
        == -1
    )  # no active gene: runs out of uniforms and says so


def test_single_mutation_goes_on_past_a_gene_that_cannot_change():
    """With one function, node 0's active function gene (6) cannot change; the output gene (14) ends it."""
    g = tiny()
    spec = GenomeSpec(rows=1, cols=2, arity=2, outputs=1, functions=("tanh",))
    g = Genome(spec, g.connections, g.weights, g.switches, np.array([0, 0]), g.outputs)
    rng = Uniforms([pick(6), 0.5, pick(14), 0.0])
    child = Mutation(mode="single")(g, rng)
    assert rng.used == 4
    assert child.outputs.tolist() == [0]  # 8 legal values, current 6; u=0 picks the first other one
    # a perturbed weight clipped back to its value has not changed either: w0 = 1, z > 0
    g2 = tiny()
    g2.weights[0, 0] = 1.0
    rng = Uniforms([pick(2), 0.9, pick(5), 0.0])
    child = Mutation(mode="single", weight_sigma=0.5)(g2, rng)
    assert rng.used == 4 and child.weights[0, 0] == 1.0 and child.switches[0, 1]  # switch 5 flipped on


def test_normal_quantile_against_the_standard_library():
    nd = statistics.NormalDist()
    for p in (1e-300, 1e-12, 0.001, 0.02425, 0.1, 0.3, 0.5, 0.5 + 1e-9, 0.7, 0.975, 0.999, 1 - 2**-53):
        assert normal_quantile(p) == pytest.approx(nd.inv_cdf(p), rel=1e-14, abs=1e-15)
    assert normal_quantile(0.975) == pytest.approx(1.959963984540054, rel=1e-13)
    assert normal_quantile(0.0) == pytest.approx(nd.inv_cdf(2.0**-54))


PHI_1 = statistics.NormalDist().cdf(1.0)  # the uniform whose normal quantile is 1


def test_weight_perturbation_by_hand():
    assert perturb_weight(0.5, 0.2, PHI_1) == pytest.approx(0.7)
    assert perturb_weight(0.5, 0.2, 1 - PHI_1) == pytest.approx(0.3)
    assert perturb_weight(0.9, 0.5, 0.975) == 1.0  # 0.9 + 0.98, clipped
    assert perturb_weight(-0.9, 0.5, 0.025) == -1.0
    g = tiny()  # gene 2 is w0 = 0.5, gene 10 is node 1's w1 = 0.1
    mutate_genes(g, np.array([2, 10]), Uniforms([PHI_1, 1 - PHI_1]), 0.2)
    assert g.weights[0, 0] == pytest.approx(0.7) and g.weights[1, 1] == pytest.approx(-0.1)
    g = tiny()
    mutate_genes(g, np.array([2, 10]), Uniforms([0.25, 0.75]))  # sigma 0: drawn afresh, 2u - 1
    assert g.weights[0, 0] == -0.5 and g.weights[1, 1] == 0.5


def test_self_adapted_sigma_by_hand():
    g = tiny()
    tau = sigma_tau(g.spec)
    assert tau == pytest.approx(1 / math.sqrt(4))  # 2 nodes x arity 2 weight genes
    assert adapt_sigma(0.3, tau, PHI_1) == pytest.approx(0.3 * math.exp(0.5))
    assert adapt_sigma(1.9, tau, 0.999) == SIGMA_MAX and adapt_sigma(0.0011, tau, 0.001) == SIGMA_MIN
    g.meta = {SIGMA_KEY: 0.3}
    # one uniform for sigma', one choosing the gene (count mode, 1 of 15: Floyd picks floor(u * 15)), one for its value
    rng = Uniforms([PHI_1, pick(2), PHI_1])
    child = Mutation(rate=1 / 15, weight_sigma=0.1, sigma_adaptation="lognormal")(g, rng)
    s = 0.3 * math.exp(0.5)
    assert rng.used == 3 and child.meta[SIGMA_KEY] == pytest.approx(s)
    assert child.weights[0, 0] == pytest.approx(0.5 + s)
    first = Mutation(rate=1 / 15, weight_sigma=0.1, sigma_adaptation="lognormal")(
        tiny(), Uniforms([0.5, pick(2), PHI_1])
    )
    assert first.meta[SIGMA_KEY] == pytest.approx(0.1)  # a genotype without a sigma starts at weight_sigma


SMALL = dict(task=make_task(goal=300), rows=5, cols=5, outputs=1, max_evals=1500)
CONFIGS = {
    "single": RunConfig(**SMALL, mutation_mode="single"),
    "single, 4 outputs, levels-back 2": RunConfig(
        **{**SMALL, "outputs": 4, "max_evals": 1000}, levels_back=2, mutation_mode="single"
    ),
    "sigma 0.3, count": RunConfig(**SMALL, weight_sigma=0.3),
    "sigma 0.3, probability": RunConfig(**SMALL, weight_sigma=0.3, mutation_mode="probability", mutation_rate=0.05),
    "self-adapted sigma": RunConfig(**SMALL, weight_sigma=0.3, sigma_adaptation="lognormal"),
    "single + self-adapted sigma, canonical": RunConfig(
        **{**SMALL, "task": make_task("canonical", goal=300)},
        mutation_mode="single",
        weight_sigma=0.5,
        sigma_adaptation="lognormal",
    ),
    "1/5 rule, count": RunConfig(**SMALL, rate_adaptation="one-fifth"),
    "1/5 rule, probability, window 3, sigma 0.3": RunConfig(
        **SMALL, rate_adaptation="one-fifth", rate_window=3, mutation_mode="probability", weight_sigma=0.3
    ),
    "growing size from 1 column": RunConfig(**SMALL, cols_start=1, grow_after=5),
    "growing size, single, 4 outputs, levels-back 2": RunConfig(
        **{**SMALL, "outputs": 4, "rows": 4, "cols": 6},
        levels_back=2,
        cols_start=2,
        grow_after=3,
        mutation_mode="single",
    ),
    "single, random start per evaluation": RunConfig(
        **{**SMALL, "task": make_task(goal=200, init="random", init_draw="evaluation")}, mutation_mode="single"
    ),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_loop_equals_the_reference(name):
    for seed in (0, 3):
        a = run_evolution(CONFIGS[name], seed)
        same_run(a, run_evolution_reference(CONFIGS[name], seed))


def gene_values(g: Genome) -> np.ndarray:
    """Every gene's value, in gene order (as the gene table numbers them)."""
    t = gene_table(g.spec)
    arrays = (g.connections, g.weights, g.switches, g.functions, g.outputs)
    return np.array(
        [float(arrays[kind][k] if kind >= 3 else arrays[kind][k, c]) for kind, k, c in t[:, :3]], dtype=np.float64
    )


def test_single_mutation_changes_exactly_one_active_gene():
    """Over random parents: at least one active gene differs, and the last gene tried is the only active one changed.

    (The active network then differs too, unless two nodes compute the same thing: the skip still decides.)
    """
    spec = GenomeSpec(rows=3, cols=4, arity=3, outputs=2)
    rng = np.random.default_rng(7)
    mask = np.zeros(spec.length, np.bool_)
    for _ in range(200):
        parent = Genome.random(spec, rng)
        active_genes(
            parent.connections,
            parent.switches,
            parent.outputs,
            gene_table(spec),
            spec.n_inputs,
            np.zeros(spec.n_nodes, np.bool_),
            mask,
        )
        child = Mutation(mode="single", weight_sigma=0.3 if rng.random() < 0.5 else None)(parent, rng)
        child.validate()
        changed = gene_values(child) != gene_values(parent)
        assert np.count_nonzero(changed & mask) == 1


def test_the_skip_fires_with_perturbed_weights():
    """A weight clipped back to its value leaves the network as it was: not simulated, in both loops alike."""
    cfg = RunConfig(**SMALL, weight_sigma=1.0)
    a = run_evolution(cfg, 3)
    same_run(a, run_evolution_reference(cfg, 3))
    assert a.evaluations_performed < a.evaluations


def test_chunking_and_a_dry_buffer_do_not_change_the_run(monkeypatch):
    """Tiny buffers: single-mode generations run the buffer dry, are left undone and redone after a refill."""
    cfgs = CONFIGS["single"], CONFIGS["self-adapted sigma"], CONFIGS["1/5 rule, probability, window 3, sigma 0.3"]
    whole = [run_evolution(c, 4) for c in cfgs]
    monkeypatch.setattr(loop, "BUFFER", 1)
    monkeypatch.setattr(loop, "CHUNK_SECONDS", 1e-6)
    for c, w in zip(cfgs, whole, strict=True):
        same_run(w, run_evolution(c, 4))


def test_default_options_are_todays_and_not_written():
    cfg = RunConfig()
    assert cfg.mutation() == Mutation(0.1, "count") and cfg.mutation().sigma == 0.0
    assert "weight_sigma" not in cfg.as_dict() and "sigma_adaptation" not in cfg.as_dict()
    d = RunConfig(weight_sigma=0.3, sigma_adaptation="lognormal").as_dict()
    assert (d["weight_sigma"], d["sigma_adaptation"]) == (0.3, "lognormal")
    assert RunConfig.from_dict(d) == RunConfig(weight_sigma=0.3, sigma_adaptation="lognormal")


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"weight_sigma": 0.0}, r"weight sigma \(--weight-sigma\) must be in \[0.001, 2.0\]; got 0.0"),
        ({"weight_sigma": 2.5}, r"--weight-sigma"),
        ({"weight_sigma": "0.3"}, r"weight_sigma \(--weight-sigma\) must be a number"),
        ({"weight_sigma": 0.3, "sigma_adaptation": "cma"}, r"--sigma-adaptation\) must be one of"),
        ({"sigma_adaptation": "lognormal"}, r"--sigma-adaptation.*needs weight_sigma \(--weight-sigma\)"),
        ({"mutation_mode": "singel"}, r"mutation mode must be one of \('count', 'probability', 'single'\)"),
        ({"mutation_mode": "single", "method": "random-search"}, r"--mutation-mode\) 'single' is for the cgpann"),
        ({"rate_adaptation": "1/5"}, r"rate adaptation \(--rate-adaptation\) must be one of \('none', 'one-fifth'\)"),
        ({"rate_adaptation": "one-fifth", "rate_window": 0}, r"rate window \(--rate-window\) must be an integer >= 1"),
        ({"rate_window": 5}, r"rate_window \(--rate-window\) is for an adapted rate"),
        (
            {"rate_adaptation": "one-fifth", "mutation_mode": "single"},
            r"--rate-adaptation\) needs count or probability",
        ),
        ({"rate_adaptation": "one-fifth", "method": "random-search"}, r"--rate-adaptation\) is for the cgpann method"),
        ({"cols_start": 0}, r"cols_start \(--cols-start\) must be an integer in \[1, cols=15\]; got 0"),
        ({"cols_start": 16}, r"cols_start \(--cols-start\) must be an integer in \[1, cols=15\]; got 16"),
        ({"cols_start": 2, "grow_after": 0}, r"grow_after \(--grow-after\) must be an integer >= 1"),
        ({"grow_after": 50}, r"grow_after \(--grow-after\) is for an adaptive network size"),
        ({"cols_start": 2, "method": "random-search"}, r"cols_start \(--cols-start\) is for the cgpann method"),
    ],
)
def test_bad_values_are_named(kw, message):
    with pytest.raises((ValueError, GenomeError), match=message):
        RunConfig(**kw)


def test_the_options_are_the_cgpann_methods():
    cfg = make_config("cgpann", task=make_task(), weight_sigma=0.2, sigma_adaptation="lognormal")
    assert cfg.mutation() == Mutation(0.1, "count", 0.2, "lognormal")
    with pytest.raises(MethodOptionError, match="--weight-sigma does not apply to --method cma-es"):
        make_config("cma-es", task=make_task(), weight_sigma=0.2)


def test_one_fifth_rule_by_hand():
    c = 0.817
    assert one_fifth_rule(0.1, 3, 10, 0.01) == pytest.approx(0.1 / c)  # 3/10 > 1/5: larger
    assert one_fifth_rule(0.1, 1, 10, 0.01) == pytest.approx(0.1 * c)  # 1/10 < 1/5: smaller
    assert one_fifth_rule(0.1, 2, 10, 0.01) == 0.1  # exactly 1/5: kept
    assert one_fifth_rule(0.9, 10, 10, 0.01) == 1.0 and one_fifth_rule(0.011, 0, 10, 0.01) == 0.01  # bounded
    assert rate_floor(476) == 1 / 476


def test_the_es_adapts_its_rate_by_hand():
    """Window 2: the initial generation is not counted; (improved, tie) -> 1/2 > 1/5; (worse, tie) -> 0 < 1/5."""
    spec = GenomeSpec(rows=1, cols=2, arity=2, outputs=1)
    es = OnePlusLambda(
        lambda r: Genome.random(spec, r), Mutation(0.1), np.random.default_rng(0), rate_window=2, rate_min=0.01
    )
    fits = [[1, 3, 2, 0, 0], [5, 0, 0, 0], [5, 5, 1, 0], [4, 0, 0, 0], [5, 0, 0, 0]]
    for f in fits:
        es.ask()
        es.tell(f)
    assert es.rate_history == [[13, pytest.approx(0.1 / 0.817)], [21, pytest.approx(0.1)]]
    assert es.mutate.rate == pytest.approx(0.1) and es.parent_fitness == 5
    es.ask()
    es.tell([6, 0, 0, 0])  # one generation of the next window: no change yet
    assert len(es.rate_history) == 2


def test_rate_history_is_written_only_when_the_rate_adapts():
    a = run_evolution(CONFIGS["1/5 rule, count"], 0)
    assert a.rate_history and "rate_history" in a.as_dict()
    assert all(0 < r <= 1 for _, r in a.rate_history)
    assert [e for e, _ in a.rate_history] == sorted(e for e, _ in a.rate_history)
    assert "rate_history" not in run_evolution(RunConfig(**SMALL), 0).as_dict()


def test_a_column_limit_cuts_the_output_genes_by_hand():
    """1 row, limit 1 column: an output may point at the 6 inputs and node 0 (7 values), not node 1."""
    g = tiny()
    t = limited_table(g.spec, 1)
    assert t[14, 4] == 7 and gene_table(g.spec)[14, 4] == 8 and (t[:14] == gene_table(g.spec)[:14]).all()
    # output gene 14 at 6 (node 0), u = 0.99: among the 6 others, int(0.99 * 6) = 5 -> input 5;
    # without the limit int(0.99 * 7) = 6 -> 7 (node 1)
    mutate_genes(g, np.array([14]), Uniforms([0.99]), 0.0, t)
    assert g.outputs.tolist() == [5]
    g = tiny()
    mutate_genes(g, np.array([14]), Uniforms([0.99]))
    assert g.outputs.tolist() == [7]
    spec = GenomeSpec(rows=3, cols=5, outputs=4)
    for seed in range(20):
        a = random_limited(spec, np.random.default_rng(seed), 2)
        b = Genome.random(spec, np.random.default_rng(seed))
        assert (a.outputs < spec.n_inputs + 3 * 2).all()
        assert a.connections.tolist() == b.connections.tolist() and a.weights.tolist() == b.weights.tolist()
        assert (a.active_nodes() < 3 * 2).all()  # nodes of the first 2 columns only


def test_the_es_grows_its_network_by_hand():
    """grow_after 2: two generations without strict improvement add a column; an improvement restarts the count."""
    spec = GenomeSpec(rows=1, cols=3, arity=2, outputs=1)
    es = OnePlusLambda(
        lambda r: random_limited(spec, r, 1),
        Mutation(0.1, cols_used=1),
        np.random.default_rng(0),
        grow_after=2,
        cols_max=3,
    )
    fits = [[1, 3, 2, 0, 0], [3, 0, 0, 0], [4, 0, 0, 0], [4, 0, 0, 0], [1, 0, 0, 0], [0] * 4, [0] * 4, [0] * 4, [0] * 4]
    for f in fits:
        es.ask()
        es.tell(f)
    # evaluations after each generation: 5, 9, 13, 17, 21, 25, 29, 33, 37; stalls: 1, 0, 1, 2 -> grow at 21;
    # then 1, 2 -> grow at 29 (3 columns, the grid's); then 1, 2 -> no more columns
    assert es.cols_history == [[21, 2], [29, 3]] and es.mutate.cols_used == 3


def test_a_growing_network_stays_in_its_columns():
    cfg = CONFIGS["growing size from 1 column"]
    for seed in (0, 3):
        a = run_evolution(cfg, seed)
        assert a.cols_history and "cols_history" in a.as_dict()
        cols = [c for _, c in a.cols_history]
        assert cols == list(range(2, 2 + len(cols))) and cols[-1] <= cfg.cols
        assert (a.champion.active_nodes() < cfg.rows * cols[-1]).all()
    assert "cols_history" not in run_evolution(RunConfig(**SMALL), 0).as_dict()
    with pytest.raises(ValueError, match="only draw='compiled'"):
        run_evolution(cfg, 0, draw="python-loop")
