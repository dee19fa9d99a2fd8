"""The network's weight range (``--weight-range R``): a network weight is R times its weight gene.

Genes, their mutation and CMA-ES tuning stay in [-1, 1]; only decoding multiplies. Checked by hand
on small genotypes (both decoders), the compiled loop against the reference ES with the range on,
the champion file (written, read back, and read by hand), and bad values named.
"""

import dataclasses
import json
import math

import numpy as np
import pytest
from runs import same_run
from test_operators import tiny as operators_tiny

from cgpann.experiment import RunConfig, run_evolution, run_evolution_reference
from cgpann.functions import NEAT_IDENTITY
from cgpann.genome import WEIGHT_RANGE_MAX, Genome, GenomeError, GenomeSpec
from cgpann.physics import backend_for
from cgpann.task import make_task


def tiny(weight_range: float = 1.0) -> Genome:
    """test_operators' hand-worked genotype with the given weight range.

    1 row x 2 columns, arity 2, 1 output: node 0 (id 6, sigmoid) reads x (weight gene 0.5, on) and x_dot (off).
    """
    g = operators_tiny()
    g.spec = dataclasses.replace(g.spec, weight_range=weight_range)
    return g


def test_a_network_weight_is_the_range_times_its_gene_by_hand():
    net = tiny(4.0).network()
    assert net.weights[0, 0] == 2.0 and net.fan_in[0] == 1  # 4 x 0.5; the switched-off input dropped
    state = np.array([0.3, -1.0, 0.02, 0.1, 0.05, -0.2])
    assert net.output(state) == pytest.approx(1.0 / (1.0 + math.exp(-2.0 * 0.3)), abs=1e-15)
    assert tiny().network().output(state) == pytest.approx(1.0 / (1.0 + math.exp(-0.5 * 0.3)), abs=1e-15)


def test_the_recurrent_decoder_scales_node_weights_and_not_a_pass_through_node():
    """Output feedback, 2 outputs (feedback inputs ids 6 and 7, nodes from id 8), R = 4.

    Node 0 (id 8, tanh) reads x (gene 0.5) and feedback input 7 (gene -0.25), both on: output 1's previous
    value. Output 0 points at node 0, output 1 at x itself, so x's previous value is read and the decoder
    adds x's pass-through node (identity, weight 1) after node 0. By hand: node 0's network weights are
    2 and -1; the pass-through node's weight stays 1.
    """
    spec = GenomeSpec(rows=1, cols=2, arity=2, outputs=2, feedback=True, weight_range=4.0)
    conn, w = np.array([[0, 7], [8, 2]]), np.array([[0.5, -0.25], [0.75, 0.1]])
    sw, fn = np.array([[True, True], [True, True]]), np.array([1, 1])
    net = Genome(spec, conn, w, sw, fn, np.array([8, 0])).network()
    assert net.fan_in.tolist() == [2, 1]
    assert net.weights[0, :2].tolist() == [2.0, -1.0] and net.weights[1, 0] == 1.0


def test_the_range_multiplies_every_weight_and_changes_nothing_else():
    """On random genotypes of both decoders: R = 4 decodes to the R = 1 network with every weight x 4 (exact)."""
    rng, passes = np.random.default_rng(3), 0
    for kw in ({}, {"recurrence": 0.3}, {"feedback": True}):
        for _ in range(20):
            g1 = Genome.random(GenomeSpec(rows=4, cols=4, outputs=2, **kw), rng)
            g4 = Genome(GenomeSpec(rows=4, cols=4, outputs=2, weight_range=4.0, **kw), *g1_genes(g1))
            a, b = g1.network(), g4.network()
            assert np.array_equal(a.sources, b.sources) and np.array_equal(a.functions, b.functions)
            # a pass-through node (identity: no function gene picks it) keeps weight 1; every other weight x 4
            through = (a.functions == NEAT_IDENTITY)[:, None]
            assert np.array_equal(b.weights, np.where(through, a.weights, 4.0 * a.weights))
            passes += int(through.sum())
    assert passes > 0  # the feedback genotypes drew pass-through nodes


def tiny_like(g: Genome):
    """g's network decoded without its weight range (R = 1)."""
    return Genome(dataclasses.replace(g.spec, weight_range=1.0), *g1_genes(g)).network()


def g1_genes(g: Genome) -> tuple:
    return g.connections, g.weights, g.switches, g.functions, g.outputs


SMALL = dict(task=make_task(goal=300), rows=5, cols=5, outputs=1, max_evals=1500)
CONFIGS = {
    "range 4": RunConfig(**SMALL, weight_range=4.0),
    "range 0.5, probability": RunConfig(**SMALL, weight_range=0.5, mutation_mode="probability", mutation_rate=0.05),
    "range 4, sigma 0.3, single": RunConfig(**SMALL, weight_range=4.0, weight_sigma=0.3, mutation_mode="single"),
    "range 4, recurrence 0.3, output feedback": RunConfig(
        **SMALL, weight_range=4.0, recurrence=0.3, output_feedback=True
    ),
    "range 4, CMA-ES tuning": RunConfig(**SMALL, weight_range=4.0, tune_weights="cma", tune_evals=30),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_loop_equals_the_reference(name):
    for seed in (0, 3):
        same_run(run_evolution(CONFIGS[name], seed), run_evolution_reference(CONFIGS[name], seed))


def test_the_range_changes_the_search():
    """The same seed with and without the range: the same genes are drawn, so different fitnesses mean it decoded."""
    a, b = run_evolution(RunConfig(**SMALL), 0), run_evolution(RunConfig(**SMALL, weight_range=4.0), 0)
    assert a.history != b.history


def test_the_champion_file_records_the_range_and_reads_it_back(tmp_path):
    r = run_evolution(CONFIGS["range 4"], 0)
    path = tmp_path / "c.json"
    r.champion.save(path)
    doc = json.loads(path.read_text())
    assert doc["weight_range"] == 4.0 and doc["config"]["weight_range"] == 4.0
    back = Genome.load(path)
    assert back.spec.weight_range == 4.0 and back.network().key() == r.champion.network().key()
    start = np.array(doc["start_state"])[None, :]
    sim = backend_for(CONFIGS["range 4"])
    assert int(sim.evaluate(back.network(), start, 300)[0]) == doc["fitness"]  # the file's range is the run's
    assert int(sim.evaluate(tiny_like(back), start, 300)[0]) != doc["fitness"]  # (without it, another network)
    plain = tiny().to_json()
    assert "weight_range" not in plain and Genome.from_json(plain).spec.weight_range == 1.0  # older files read the same
    assert "weight_range" not in RunConfig(**SMALL).as_dict()


def test_the_champion_file_read_by_hand_gives_the_same_output():
    """The documented rule (node value = f(sum of R x weight x input)) evaluates a ranged champion without our code."""
    g = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2, weight_range=2.5), np.random.default_rng(5))
    doc = g.to_json()
    state = np.array([0.1, -0.3, 0.02, 0.4, -0.01, 0.2])
    values = dict(enumerate(state[[0, 1, 2, 4, 3, 5]]))
    r = doc.get("weight_range", 1.0)
    for k, node in enumerate(doc["nodes"]):
        z = sum(
            r * w * values[i] for i, w, s in zip(node["inputs"], node["weights"], node["switches"], strict=True) if s
        )
        values[doc["n_inputs"] + k] = np.tanh(z) if node["function"] == "tanh" else 1 / (1 + np.exp(-z))
    assert np.mean([values[o] for o in doc["outputs"]]) == pytest.approx(g.network().output(state), abs=1e-12)


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), WEIGHT_RANGE_MAX * 2, True, "4"])
def test_bad_ranges_are_named(value):
    with pytest.raises(GenomeError, match=r"weight_range \(--weight-range\) must be a number in \(0, 1000\]"):
        GenomeSpec(weight_range=value)
    with pytest.raises(ValueError, match=r"weight_range \(--weight-range\)"):
        RunConfig(weight_range=value)


@pytest.mark.parametrize("value", ["4", 0, None])
def test_a_champion_file_with_a_bad_range_is_named(value):
    doc = tiny().to_json()
    doc["weight_range"] = value
    with pytest.raises(GenomeError, match="weight_range"):
        Genome.from_json(doc, "c.json")


def test_evolve_takes_the_range_and_refuses_a_bad_one(tmp_path, capsys):
    from cgpann import evolve

    with pytest.raises(SystemExit) as exc:
        evolve.main(["--weight-range", "0", "--runs", "1", "--out", str(tmp_path / "bad")])
    assert exc.value.code == 2 and "--weight-range" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
    out = tmp_path / "ev"
    evolve.main(["--weight-range", "4", "--runs", "1", "--max-evals", "200", "--goal", "100", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["weight_range"] == 4.0
    printed = capsys.readouterr()
    assert "weights in +-4" in printed.out + printed.err  # the progress line names the range


def test_the_sweep_takes_the_range_as_an_operator_field():
    from analysis.cells import OPERATOR_COMBOS, ablation_cells, operator_text
    from analysis.sweep import parse_combo

    name, ops = parse_combo("r4=weight_range:4")
    cells = {c.id: c for c in ablation_cells(combos={**OPERATOR_COMBOS, name: ops})}
    assert cells["AB-canonical-r4"].config.spec().weight_range == 4.0
    assert cells["AB-canonical-r4"].config == dataclasses.replace(cells["AB-canonical-tuned"].config, weight_range=4.0)
    assert operator_text(ops) == "weights in [-4, 4]"


def test_a_recording_draws_the_network_weights_not_the_genes():
    from cgpann.recording.network import network_layout

    _, edges = network_layout(tiny(4.0))
    (conn,) = [e for e in edges if e["kind"] == "connection"]
    assert conn["weight"] == 2.0  # node 0 reads x with gene 0.5: network weight 4 x 0.5
