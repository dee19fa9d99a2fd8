"""Recurrent CGPANN genotypes: node-level recurrence (--recurrence p) and output feedback (--output-feedback).

The rules checked come from the genotype's meaning (cgpann/genome.py's docstring), read
here without the decoder: a node reads an input, an earlier node's value of this decision,
or a node at or after itself at its previous-decision value; a feedback input holds its
output gene's value at the previous decision; all previous values are 0 at an episode
start. :func:`genome_forces` evaluates a genome so, gene by gene, in plain Python; the
decoded Network must give the same forces decision by decision on both backends, and the
compiled loop the same runs as the plain-Python reference ES.
"""

import json

import numpy as np
import pytest
from runs import same_run

from cgpann import evolve, generalize
from cgpann.champion import load_champion
from cgpann.functions import NEAT_IDENTITY, TANH, apply_function
from cgpann.genome import Genome, GenomeError, GenomeSpec, gene_table
from cgpann.methods import config_from_dict
from cgpann.methods.cgpann import CGPANNConfig, run_cgpann, run_cgpann_reference
from cgpann.mutation import Mutation, active_genes
from cgpann.network import Network, ReferenceController
from cgpann.physics import make_backend
from cgpann.task import make_task

BACKENDS = ("analytic", "mujoco")
NV = make_task("canonical-nv")  # inputs x/4.8, theta1/0.52, theta2/0.52, 0.5; force 10 clip(u, -1, 1)
FAR = NV.replace(angle_limit=None, track_limit=1000.0)  # long episodes: any difference would grow
FN = getattr(apply_function, "py_func", apply_function)


def genome_forces(genome: Genome, task, states: np.ndarray) -> list[float]:
    """The forces a genome gives along a state sequence, read from its genes (not decoded): the module's rule."""
    s = genome.spec
    n_in, n_gin, n = s.n_inputs, s.n_genome_inputs, s.n_nodes
    index, scale = task.control()[:2]
    prev_nodes, prev_outs = [0.0] * n, [0.0] * s.outputs
    forces = []
    for state in states:
        inputs = [float(scale[i]) if index[i] < 0 else float(state[index[i]]) * float(scale[i]) for i in range(n_in)]
        now = [0.0] * n

        def value(src: int, reader: int, inputs=inputs, now=now, prev_nodes=prev_nodes, prev_outs=prev_outs) -> float:
            if src < n_in:
                return inputs[src]
            if src < n_gin:
                return prev_outs[src - n_in]
            q = src - n_gin
            return now[q] if q < reader else prev_nodes[q]  # at or after the reader: its previous value

        for k in range(n):  # inactive nodes too: they cannot change the outputs' values
            z = 0.0
            for c in range(s.arity):
                if genome.switches[k, c]:
                    z += float(genome.weights[k, c]) * value(int(genome.connections[k, c]), k)
            now[k] = FN(int(s.function_ids[genome.functions[k]]), 0.0 + 1.0 * z)
        outs = [value(int(o), n) for o in genome.outputs]  # an output reads this decision's values
        u = sum(outs) / len(outs)
        forces.append(10.0 * min(1.0, max(-1.0, u)) if task.force == "continuous" else (10.0 if u >= 0 else -10.0))
        prev_nodes, prev_outs = now, outs
    return forces


def _genome(spec: GenomeSpec, nodes: list, outputs: list, functions=None) -> Genome:
    """A genome from per-node (inputs, weights, switches); functions default tanh."""
    conn = np.array([nd[0] for nd in nodes], np.int64)
    wts = np.array([nd[1] for nd in nodes], float)
    sws = np.array([nd[2] for nd in nodes], bool)
    fns = np.array(functions or [spec.functions.index("tanh")] * len(nodes), np.int64)
    g = Genome(spec, conn, wts, sws, fns, np.array(outputs, np.int64))
    g.validate()
    return g


def _checked(net: Network) -> Network:
    """The decoded network rebuilt with the Network's own checks on."""
    return Network(net.n_inputs, net.functions, net.fan_in, net.sources, net.weights, net.outputs)


def _episode_matches(genome: Genome, backend: str, task, start, steps: int) -> int:
    """Compiled trajectory forces == ReferenceController == genome_forces, bitwise; returns the decisions compared."""
    net = _checked(genome.network())
    sim = make_backend(backend, task=task)
    states, forces = sim.trajectory(net, np.asarray(start, float), steps)
    ref = ReferenceController(net, task)
    assert forces.tolist() == [ref.force(x) for x in states[: len(forces)]]
    assert forces.tolist() == genome_forces(genome, task, states[: len(forces)])
    return len(forces)


# --- Hand-worked genomes -----------------------------------------------------------------------------------------


def _hand_worked() -> Genome:
    """The node-level genome of the next test."""
    spec = GenomeSpec(rows=1, cols=5, arity=2, outputs=1, n_inputs=4, recurrence=0.5)
    return _genome(
        spec,
        [
            ([0, 6], [0.5, -0.8], [1, 1]),
            ([4, 5], [0.9, 0.3], [1, 1]),
            ([5, 7], [-0.7, 0.6], [1, 1]),
            ([1, 2], [0.4, -0.9], [1, 1]),
            ([8, 0], [1, 1], [1, 0]),
        ],
        [5],
    )


def test_node_level_recurrent_genome_decodes_to_the_hand_worked_network():
    """1 x 5 grid, 4 inputs, p = 0.5. Node ids 4..8 (k = 0..4).

    node 4 reads x and node 6 (after it: previous value); node 5 reads node 4 (now) and itself
    (previous); node 6 reads node 5 (now) and node 7 (after it: previous); node 7 reads theta1
    and theta2; node 8 reads itself (switched off: x) and nothing reads it. Output -> node 5.
    Active: 5, then 4 (read by 5), 6 (read by 4: a recurrent link) and 7 (read by 6, reached only
    through that link: one backward sweep misses it). K = 4; slots: inputs 0-3, nodes 4-7,
    previous values 8-11.
    """
    g = _hand_worked()
    assert g.active_nodes().tolist() == [0, 1, 2, 3]
    net = _checked(g.network())
    assert net.recurrent and net.n_nodes == 4 and net.buffer_size == 4 + 2 * 4
    assert net.fan_in.tolist() == [2, 2, 2, 2]
    assert [net.sources[j].tolist() for j in range(4)] == [[0, 10], [4, 9], [5, 11], [1, 2]]
    assert [net.weights[j].tolist() for j in range(4)] == [[0.5, -0.8], [0.9, 0.3], [-0.7, 0.6], [0.4, -0.9]]
    assert net.outputs.tolist() == [5] and net.functions.tolist() == [TANH] * 4
    for backend in BACKENDS:
        assert _episode_matches(g, backend, FAR, [0.3, -0.2, 0.04, 0.1, -0.02, 0.0], 300) == 300
        assert _episode_matches(g, backend, NV, [0.0, 0.0, 0.07, 0.0, 0.0, 0.0], 1000) > 10


def test_single_mutation_counts_a_node_reached_through_a_recurrent_link_as_active():
    """The hand-worked genome above: node 7 (k = 3) is active only through node 6's recurrent link."""
    g = _hand_worked()
    s = g.spec
    mask = np.zeros(s.length, np.bool_)
    active_genes(g.connections, g.switches, g.outputs, gene_table(s), 4, np.zeros(5, np.bool_), mask, s.recurrence)
    per = s.genes_per_node
    function_gene = [k * per + 3 * s.arity for k in range(5)]
    assert mask[function_gene].tolist() == [True, True, True, True, False]


def test_output_feedback_genome_decodes_with_a_pass_through_node_for_an_output_at_an_input():
    """4 inputs, 2 outputs, feedback inputs 4 (output 0's last value) and 5 (output 1's); nodes 6, 7.

    Output 0 -> node 6, output 1 -> program input 0 (x). Node 6 reads feedback 5 (so x at the
    previous decision: no node holds it, so a pass-through node P = identity(x) is appended
    and feedback 5 reads P's previous value) and feedback 4 (node 6's own previous value).
    Node 7 is inactive. K = 2 (node 6, P); slots: inputs 0-3, now 4-5, previous 6-7.
    """
    spec = GenomeSpec(rows=1, cols=2, arity=2, outputs=2, n_inputs=4, feedback=True)
    assert spec.n_genome_inputs == 6 and spec.n_feedback == 2
    g = _genome(spec, [([5, 4], [0.9, -0.6], [1, 1]), ([6, 2], [0.4, 0.4], [1, 1])], [6, 0])
    net = _checked(g.network())
    assert net.n_inputs == 4 and net.n_nodes == 2 and net.recurrent
    assert [net.sources[j, : net.fan_in[j]].tolist() for j in range(2)] == [[7, 6], [0]]
    assert net.functions.tolist() == [TANH, NEAT_IDENTITY] and net.weights[1, 0] == 1.0
    assert net.outputs.tolist() == [4, 0]
    for backend in BACKENDS:
        assert _episode_matches(g, backend, FAR, [0.5, 0.3, -0.05, 0.0, 0.01, 0.0], 300) == 300


def test_an_output_at_a_feedback_input_reads_it_through_a_pass_through_node():
    """Output 0 -> feedback input 5 (output 1 a decision ago), output 1 -> node 6 (reads x and feedback 4).

    Output 0's value this decision is node 6's previous value: a network output must be a slot
    of this decision, so a pass-through node Q = identity(node 6's previous value) is appended
    and output 0 reads Q; feedback 4 (output 0 a decision ago) is Q's previous value.
    K = 2 (node 6, Q); slots: inputs 0-3, now 4-5, previous 6-7.
    """
    spec = GenomeSpec(rows=1, cols=1, arity=2, outputs=2, n_inputs=4, feedback=True)
    g = _genome(spec, [([0, 4], [0.8, 0.5], [1, 1])], [5, 6])
    net = _checked(g.network())
    assert [net.sources[j, : net.fan_in[j]].tolist() for j in range(2)] == [[0, 7], [6]]
    assert net.functions.tolist() == [TANH, NEAT_IDENTITY] and net.outputs.tolist() == [5, 4]
    for backend in BACKENDS:
        assert _episode_matches(g, backend, FAR, [-0.4, 0.2, 0.02, -0.1, 0.0, 0.0], 300) == 300


def _random_genomes(p: float, feedback: bool, count: int = 40):
    spec = GenomeSpec(rows=3, cols=4, arity=3, outputs=3, n_inputs=4, recurrence=p, feedback=feedback)
    rng = np.random.default_rng(11)
    return [Genome.random(spec, rng) for _ in range(count)]


@pytest.mark.parametrize("p, feedback", [(0.3, False), (1.0, False), (0.0, True), (0.3, True)])
def test_random_recurrent_genomes_give_the_genome_rule_forces(p, feedback):
    """Random genomes of each form: decoded networks pass the Network checks and give genome_forces bitwise."""
    recurrent = 0
    for g in _random_genomes(p, feedback):
        g.validate()
        recurrent += g.network().recurrent
        _episode_matches(g, "analytic", FAR, [0.2, -0.1, 0.03, 0.05, 0.0, 0.0], 150)
    assert recurrent >= 10  # the check is not vacuous: many of the networks read previous values


# --- Draws and mutation --------------------------------------------------------------------------------------------


def _connection_classes(g: Genome) -> np.ndarray:
    """True for each connection gene pointing at or after its own node."""
    s = g.spec
    own = s.n_genome_inputs + np.arange(s.n_nodes)[:, None]
    return g.connections >= own


def test_with_p_one_every_drawn_and_mutated_connection_points_at_or_after_its_node():
    spec = GenomeSpec(rows=3, cols=5, arity=4, outputs=2, n_inputs=4, recurrence=1.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        g = Genome.random(spec, rng)
        assert _connection_classes(g).all()
        for mode in ("count", "probability", "single"):
            child = Mutation(0.3, mode)(g, rng)
            child.validate()
            assert _connection_classes(child).all()


def test_connections_are_recurrent_with_probability_p_drawn_as_documented():
    """u < p: node k + floor(u / p * (n - k)); else the feedforward draw of (u - p) / (1 - p); other genes as at p = 0."""
    p = 0.25
    spec = GenomeSpec(rows=5, cols=5, arity=6, outputs=1, n_inputs=4, recurrence=p)
    rng = np.random.default_rng(1)
    share = np.mean([_connection_classes(Genome.random(spec, rng)).mean() for _ in range(200)])
    assert abs(share - p) < 0.01  # 30,000 genes: sd 0.0025
    plain = GenomeSpec(rows=5, cols=5, arity=6, outputs=1, n_inputs=4)
    u = np.random.default_rng(2).random(plain.length)
    g = Genome.from_uniforms(spec, u)
    n, a, per = spec.n_nodes, spec.arity, spec.genes_per_node
    uc = u[: n * per].reshape(n, per)[:, :a]
    u_forward = u.copy()
    u_forward[: n * per].reshape(n, per)[:, :a] = np.where(uc < p, 0.0, (uc - p) / (1 - p))
    h = Genome.from_uniforms(plain, u_forward)
    own = np.arange(n)[:, None]
    want = np.where(uc < p, 4 + own + np.floor(uc / p * (n - own)).astype(int), h.connections)
    assert (g.connections == want).all() and 0 < (uc < p).sum() < uc.size
    assert (g.weights == h.weights).all() and (g.switches == h.switches).all() and (g.outputs == h.outputs).all()


def test_a_mutated_recurrent_connection_changes_and_keeps_the_share_p():
    spec = GenomeSpec(rows=4, cols=4, arity=3, outputs=1, n_inputs=4, recurrence=0.4)
    rng = np.random.default_rng(5)
    changed = recurrent = total = 0
    for _ in range(300):
        g = Genome.random(spec, rng)
        child = Mutation(0.5, "probability")(g, rng)
        child.validate()
        diff = child.connections != g.connections
        changed += diff.sum()
        recurrent += _connection_classes(child)[diff].sum()
        total += diff.size
    # each connection gene is chosen with probability 0.5 and then changes (unless its class holds only its
    # own value: the last node reading itself), so about half change; of those a share p is recurrent
    assert 0.45 * total < changed <= 0.5 * total * 1.05
    assert abs(recurrent / changed - 0.4) < 0.03


# --- The compiled loop against the plain-Python reference ES -------------------------------------------------------

CONFIGS = {
    "recurrence 0.2, count": dict(rows=4, cols=4, outputs=2, recurrence=0.2),
    "recurrence 1.0, probability, 1 output": dict(
        rows=3, cols=5, outputs=1, recurrence=1.0, mutation_mode="probability", mutation_rate=0.05
    ),
    "output feedback, 4 outputs": dict(rows=4, cols=4, output_feedback=True),
    "both, single mode, levels-back 2": dict(
        rows=3, cols=5, outputs=2, levels_back=2, recurrence=0.1, output_feedback=True, mutation_mode="single"
    ),
    "both, adaptive size and weight sigma": dict(
        rows=3, cols=5, outputs=1, recurrence=0.3, output_feedback=True, cols_start=1, grow_after=5, weight_sigma=0.2
    ),
    "random search, both": dict(method="random-search", rows=3, cols=3, recurrence=0.5, output_feedback=True),
}


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("seed", [0, 3])
def test_compiled_loop_equals_the_reference(name, seed):
    cfg = CGPANNConfig(task=make_task("canonical-nv", goal=300), max_evals=600, **CONFIGS[name])
    a, b = run_cgpann(cfg, seed), run_cgpann_reference(cfg, seed)
    same_run(a, b)
    assert a.champion.spec.recurrent


def test_the_identical_network_skip_fires_and_a_recurrent_run_reaches_the_goal_the_same_way():
    cfg = CGPANNConfig(
        task=make_task("canonical-nv", goal=300),
        rows=5,
        cols=5,
        outputs=1,
        functions=("tanh",),
        mutation_mode="probability",
        recurrence=0.1,
        output_feedback=True,
        max_evals=1500,
    )
    a, b = run_cgpann(cfg, 4), run_cgpann_reference(cfg, 4)
    same_run(a, b)
    assert a.evaluations_performed < a.evaluations  # skipped offspring: the same ones in both loops
    a, b = run_cgpann(cfg, 5), run_cgpann_reference(cfg, 5)
    same_run(a, b)
    assert a.success and a.evaluations < cfg.max_evals and a.champion.network().recurrent


def test_mujoco_backend_runs_the_same_recurrent_loop():
    task = make_task("canonical-nv", goal=200)
    cfg = CGPANNConfig(backend="mujoco", task=task, rows=3, cols=3, recurrence=0.2, output_feedback=True, max_evals=300)
    same_run(run_cgpann(cfg, 2), run_cgpann_reference(cfg, 2))


def test_per_evaluation_random_starts():
    task = make_task("canonical-nv", goal=200, init="random", init_draw="evaluation")
    cfg = CGPANNConfig(task=task, rows=3, cols=4, recurrence=0.3, output_feedback=True, max_evals=400)
    same_run(run_cgpann(cfg, 4), run_cgpann_reference(cfg, 4))


# --- Options, records, bad values ----------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), True, "0.1"])
def test_bad_recurrence_is_refused_naming_it(bad):
    with pytest.raises(GenomeError, match="recurrence"):
        GenomeSpec(recurrence=bad)
    with pytest.raises(ValueError, match="recurrence"):
        CGPANNConfig(recurrence=bad)


def test_bad_feedback_and_incompatible_settings_are_refused():
    with pytest.raises(ValueError, match="output_feedback"):
        CGPANNConfig(output_feedback="yes")
    with pytest.raises(GenomeError, match="feedback"):
        GenomeSpec(feedback=1)
    for kw in ({"recurrence": 0.1}, {"output_feedback": True}):
        cfg = CGPANNConfig(max_evals=10, **kw)
        with pytest.raises(ValueError, match="draw='compiled'"):
            run_cgpann(cfg, 0, draw="python-loop")
        with pytest.raises(ValueError, match="draw='compiled'"):
            run_cgpann_reference(cfg, 0, draw="python-loop")


def test_evolve_refuses_bad_values(capsys):
    for argv, words in (
        (["--recurrence", "1.5"], "probability in [0, 1]"),
        (["--recurrence", "x"], "probability"),
        (["--method", "neat", "--output-feedback"], "--output-feedback does not apply to --method neat"),
        (["--method", "cma-es", "--recurrence", "0.1"], "--recurrence does not apply"),
    ):
        with pytest.raises(SystemExit) as err:
            evolve.main([*argv, "--out", "unused"])
        assert err.value.code == 2
        assert words in capsys.readouterr().err, argv


def test_a_genome_file_must_say_it_is_recurrent():
    """A recurrent connection in a file without ``recurrence`` is an error naming the node; the keys round-trip."""
    spec = GenomeSpec(rows=1, cols=2, arity=1, outputs=1, n_inputs=4, recurrence=0.5, feedback=True)
    g = _genome(spec, [([6], [0.5], [1]), ([4], [1.0], [1])], [6])  # node 5 reads node 6 (after it), 6 feedback 4
    doc = g.to_json()
    assert doc["recurrence"] == 0.5 and doc["output_feedback"] is True
    back = Genome.from_json(json.loads(json.dumps(doc)))
    assert back.spec == spec and back.to_json() == doc
    doc.pop("recurrence")
    with pytest.raises(GenomeError, match="node 5 input 0 connects to 6: a later node"):
        Genome.from_json(doc)
    plain = Genome.random(GenomeSpec(rows=2, cols=2), np.random.default_rng(0)).to_json()
    assert "recurrence" not in plain and "output_feedback" not in plain  # older files are unchanged


def test_the_options_are_recorded_and_read_back():
    cfg = CGPANNConfig(task=NV, recurrence=0.1, output_feedback=True)
    d = cfg.as_dict()
    assert d["recurrence"] == 0.1 and d["output_feedback"] is True
    assert config_from_dict(json.loads(json.dumps(d))) == cfg
    plain = CGPANNConfig().as_dict()
    assert "recurrence" not in plain and "output_feedback" not in plain


@pytest.mark.parametrize("backend", BACKENDS)
def test_evolve_canonical_nv_end_to_end_and_the_champion_replays(tmp_path, capsys, backend):
    out = tmp_path / "run"
    args = ["--task", "canonical-nv", "--recurrence", "0.1", "--output-feedback", "--backend", backend, "--runs", "1"]
    grid = ["--rows", "5", "--cols", "5", "--outputs", "1", "--functions", "tanh", "--mutation-mode", "probability"]
    assert evolve.main([*args, *grid, "--max-evals", "800", "--seed", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["recurrence"] == 0.1 and summary["config"]["output_feedback"] is True
    path = out / "champions" / "seed-1.json"
    champ = load_champion(path)
    assert isinstance(champ, Genome) and champ.spec.recurrence == 0.1 and champ.spec.feedback
    net = champ.network()
    sim = make_backend(backend, task=NV)
    rec = summary["runs"][0]
    assert sim.evaluate(net, np.array([[0.0, 0, 0.07, 0, 0, 0]]), NV.goal)[0] == rec["best_fitness"]
    capsys.readouterr()
    assert generalize.main([str(path), "--json", "--backend", backend]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["total"] == 625
    from analysis import review

    rrd = tmp_path / "replay.rrd"
    assert review.main([str(path), "--steps", "200", "--rrd", str(rrd), "--backend", backend]) == 0
    assert rrd.stat().st_size > 0
