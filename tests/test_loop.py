"""The compiled search loop makes exactly the run the plain-Python ask/tell reference makes from the same draws."""

import numpy as np
import pytest
from runs import same_run

from cgpann import loop
from cgpann.baselines import FixedNetwork, WeightsESConfig, run_weights_es, run_weights_es_reference
from cgpann.experiment import RunConfig, backend_for, run_evolution, run_evolution_reference
from cgpann.genome import Genome, GenomeSpec, draw_genes, gene_table
from cgpann.mutation import Mutation
from cgpann.task import make_task

CONFIGS = {
    "count, 1 output": RunConfig(task=make_task(goal=300), rows=5, cols=5, outputs=1, max_evals=3000),
    "probability, levels-back 2": RunConfig(
        task=make_task(goal=300), rows=4, cols=6, outputs=4, levels_back=2, mutation_mode="probability", max_evals=2000
    ),
    "levels-back 1, rate 0.2": RunConfig(
        task=make_task(goal=500), rows=3, cols=8, levels_back=1, mutation_rate=0.2, max_evals=2000
    ),
    "paper cell, 4 outputs": RunConfig(max_evals=1500),
    "random start per run": RunConfig(task=make_task(goal=300, init="random"), rows=5, cols=5, max_evals=1500),
    "random start per evaluation": RunConfig(
        task=make_task(goal=200, init="random", init_draw="evaluation"), rows=5, cols=5, max_evals=1500
    ),
    "no identical-network skip": RunConfig(
        task=make_task(goal=300), rows=5, cols=5, skip_identical=False, max_evals=1000
    ),
    "random search": RunConfig(
        task=make_task(goal=200, init="canonical"), method="random-search", rows=3, cols=3, max_evals=600
    ),
    "tanh only": RunConfig(task=make_task(goal=300), rows=5, cols=5, functions=("tanh",), max_evals=1500),
    "canonical task (bias input, continuous force)": RunConfig(
        task=make_task("canonical", goal=300), rows=5, cols=5, max_evals=1000
    ),
}


SKIP_FIRES = ("count, 1 output",)


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("seed", [0, 3])
def test_compiled_loop_equals_the_reference(name, seed):
    cfg = CONFIGS[name]
    a, b = run_evolution(cfg, seed), run_evolution_reference(cfg, seed)
    same_run(a, b)
    assert a.evaluations_performed <= a.evaluations
    if name in SKIP_FIRES:
        assert a.evaluations_performed < a.evaluations  # the skip fired, and both loops skipped the same ones


def test_a_run_that_reaches_the_goal_is_the_same_in_both():
    cfg = RunConfig(task=make_task(goal=2000), rows=5, cols=5, outputs=1, max_evals=5000)
    a, b = run_evolution(cfg, 0), run_evolution_reference(cfg, 0)
    same_run(a, b)
    assert a.success and a.evaluations < cfg.max_evals


def test_mujoco_backend_runs_the_same_loop():
    cfg = RunConfig(backend="mujoco", task=make_task(goal=200), rows=5, cols=5, max_evals=400)
    same_run(run_evolution(cfg, 2), run_evolution_reference(cfg, 2))


@pytest.mark.parametrize(
    "cfg",
    [
        WeightsESConfig(task=make_task(init="canonical", goal=1000), max_evals=2000),
        WeightsESConfig(task=make_task("canonical", goal=500), hidden=8, max_evals=1000),
        WeightsESConfig(task=make_task(init="random", init_draw="evaluation", goal=300), max_evals=800),
    ],
    ids=["6-5-1", "canonical 7-8-1", "per-evaluation start"],
)
def test_weight_only_baseline_equals_its_reference(cfg):
    for seed in (0, 5):
        same_run(run_weights_es(cfg, seed), run_weights_es_reference(cfg, seed))


def test_chunking_does_not_change_the_run(monkeypatch):
    """Tiny buffers and chunks: many returns to Python and refills, the same run as one long chunk."""
    cfg = CONFIGS["random start per evaluation"]
    cfg2 = CONFIGS["count, 1 output"]
    whole = run_evolution(cfg, 4), run_evolution(cfg2, 4)
    monkeypatch.setattr(loop, "BUFFER", 1)
    monkeypatch.setattr(loop, "CHUNK_SECONDS", 1e-6)
    calls = []
    chunked = run_evolution(cfg, 4, lambda *a: calls.append(a)), run_evolution(cfg2, 4)
    for a, b in zip(whole, chunked, strict=True):
        same_run(a, b)
    assert calls[-1] == (4, whole[0].evaluations, whole[0].best_fitness)


def test_progress_is_reported_at_the_end():
    seen = []
    r = run_evolution(RunConfig(rows=3, cols=3, max_evals=300), 0, lambda *a: seen.append(a))
    assert seen and seen[-1] == (0, 300, r.best_fitness)


def test_compiled_gene_draw_equals_from_uniforms():
    for spec in (GenomeSpec(rows=4, cols=5, outputs=3, levels_back=2), GenomeSpec(rows=2, cols=7, n_inputs=7)):
        u = np.random.default_rng(1).random(spec.length)
        ref = Genome.from_uniforms(spec, u)
        ref.validate()
        g = Genome.from_uniforms(spec, np.zeros(spec.length))
        draw_genes(
            g.connections,
            g.weights,
            g.switches,
            g.functions,
            g.outputs,
            gene_table(spec),
            np.arange(spec.length),
            u,
            spec.n_inputs,
        )
        assert ref.to_json() == g.to_json()


def test_weight_baseline_genome_decodes_to_the_fixed_network():
    for hidden, n_in in ((5, 6), (8, 7), (1, 6)):
        net = FixedNetwork.random(hidden, np.random.default_rng(hidden), n_in)
        g = net.to_genome()
        g.validate()
        assert g.network().key() == net.network().key()
        back = FixedNetwork.from_genome(g, hidden)
        assert np.array_equal(back.flat(), net.flat())
        genes = FixedNetwork.weight_genes(hidden, n_in)
        kinds = gene_table(g.spec)[genes, 0]
        assert len(genes) == len(net.flat()) and np.all(kinds == 1) and np.all(np.diff(genes) > 0)


def test_full_rate_mutation_stays_in_bounds():
    """Rate 1 in count mode chooses every gene: the chooser's scratch must not overflow."""
    spec = GenomeSpec(rows=2, cols=2, outputs=1)
    rng = np.random.default_rng(0)
    g = Genome.random(spec, rng)
    child = Mutation(1.0)(g, rng)
    child.validate()
    cfg = RunConfig(task=make_task(goal=100), rows=2, cols=2, outputs=1, mutation_rate=1.0, max_evals=200)
    same_run(run_evolution(cfg, 0), run_evolution_reference(cfg, 0))


def test_bad_search_arguments_are_named():
    cfg = RunConfig(rows=2, cols=2)
    sim = backend_for(cfg)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="offspring and initial"):
        loop.run_search(
            loop.Genotypes(cfg.spec(), cfg.mutation()), sim, 10, 10, np.zeros(6), rng, rng, True, offspring=0
        )
    with pytest.raises(ValueError, match="template"):
        loop.run_search(
            loop.Genotypes(cfg.spec(), cfg.mutation(), varying=np.arange(3)), sim, 10, 10, np.zeros(6), rng, rng, True
        )


@pytest.mark.parametrize(
    "name", ["count, 1 output", "paper cell, 4 outputs", "probability, levels-back 2", "random start per evaluation"]
)
def test_a_given_initial_population_reproduces_the_python_loops_run(name):
    """draw='python-loop': the compiled loop starts from Genome.random_python_loop's genotypes, as that loop did."""
    cfg = CONFIGS[name]
    for seed in (0, 3):
        a = run_evolution(cfg, seed, draw="python-loop")
        same_run(a, run_evolution_reference(cfg, seed, draw="python-loop"))
        assert (
            a.history != run_evolution(cfg, seed).history
            or a.champion.to_json() != run_evolution(cfg, seed).champion.to_json()
        )


def test_a_bad_initial_population_is_named():
    cfg = RunConfig(rows=2, cols=2)
    sim = backend_for(cfg)
    rng = np.random.default_rng(0)
    g = loop.Genotypes(cfg.spec(), cfg.mutation())
    pop = [Genome.random(cfg.spec(), rng) for _ in range(5)]
    with pytest.raises(ValueError, match="needs 5 genotypes; got 4"):
        loop.run_search(g, sim, 10, 10, np.zeros(6), rng, rng, True, population=pop[:4])
    other = Genome.random(GenomeSpec(rows=3, cols=2), rng)
    with pytest.raises(ValueError, match="initial genotype 2 has spec"):
        loop.run_search(g, sim, 10, 10, np.zeros(6), rng, rng, True, population=[*pop[:2], other, *pop[3:]])
    with pytest.raises(ValueError, match="only draw='compiled'"):
        run_evolution(RunConfig(rows=2, cols=2, method="random-search"), 0, draw="python-loop")


def test_the_compiled_loop_reproduces_a_committed_run_of_the_python_loop():
    """A MuJoCo run of the Python loop (tests/data); draw='python-loop' gives it in the compiled loop."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parent / "data" / "python-loop-mujoco-II-5x5-r0.1-o1-seed-18.json"
    doc = json.loads(path.read_text())
    r = run_evolution(RunConfig.from_dict(doc["config"]), doc["seed"], draw="python-loop")
    rec = doc["result"]
    assert (r.evaluations, r.best_fitness, r.success, r.history) == (
        rec["evaluations"],
        rec["best_fitness"],
        rec["success"],
        rec["history"],
    )
