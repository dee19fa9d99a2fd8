"""Decoding, the champion format and its round trip, and corrupt champion files."""

import json

import numpy as np
import pytest

from cgpann.functions import SIGMOID, TANH
from cgpann.genome import FORMAT, Genome, GenomeError, GenomeSpec
from cgpann.mutation import Mutation
from cgpann.network import Network
from cgpann.task import PAPER


def hand_genome() -> Genome:
    """2 rows x 2 cols, arity 2, 6 inputs (ids 0-5); nodes 6, 7 (col 0), 8, 9 (col 1)."""
    spec = GenomeSpec(rows=2, cols=2, arity=2, outputs=1)
    conn = np.array([[2, 3], [0, 1], [6, 4], [7, 6]])
    w = np.array([[0.5, -0.25], [1.0, 1.0], [0.8, 0.3], [0.1, 0.2]])
    sw = np.array([[1, 1], [1, 1], [1, 0], [1, 1]], dtype=bool)
    fn = np.array([TANH, SIGMOID, TANH, SIGMOID])
    return Genome(spec, conn, w, sw, fn, np.array([8]))


def test_active_nodes_follow_switched_on_connections():
    g = hand_genome()
    # output 8 reads node 6 (on) and input 4 (switched off); node 6 reads inputs 2, 3.
    assert g.active_nodes().tolist() == [0, 2]
    g.outputs[:] = 9  # node 9 reads 7 and 6; 7 reads inputs 0, 1
    assert g.active_nodes().tolist() == [0, 1, 3]
    g.outputs[:] = 4  # an output straight from a program input: no active node
    assert g.active_nodes().tolist() == []


def test_hand_built_genome_has_the_known_output():
    g = hand_genome()
    # state (x, x_dot, th1, th1_dot, th2, th2_dot); network inputs are (x, x_dot, th1, th2, th1_dot, th2_dot)
    state = np.array([0.3, -0.2, 0.05, 0.7, -0.04, 1.1])
    th1, th2 = 0.05, -0.04
    n6 = np.tanh(0.5 * th1 - 0.25 * th2)
    n8 = np.tanh(0.8 * n6)  # the switched-off input 4 contributes nothing
    net = g.network()
    assert net.n_nodes == 2
    assert net.output(state) == pytest.approx(n8, abs=1e-15)
    assert net.force(state) == (10.0 if n8 >= 0 else -10.0)


def test_compiled_force_matches_reference(analytic):
    from cgpann.network import network_force

    rng = np.random.default_rng(3)
    spec = GenomeSpec(rows=5, cols=5, outputs=4)
    for _ in range(50):
        net = Genome.random(spec, rng).network()
        for _ in range(5):
            s = rng.normal(size=6)
            buf = np.empty(6 + net.n_nodes)
            assert network_force(s, buf, net.arrays(), PAPER.control()) == net.force(s)


def test_several_outputs_are_averaged():
    g = hand_genome()
    g = Genome(
        GenomeSpec(rows=2, cols=2, arity=2, outputs=2),
        g.connections,
        g.weights,
        g.switches,
        g.functions,
        np.array([7, 2]),
    )
    state = np.array([0.3, -0.2, 0.05, 0.7, -0.04, 1.1])
    n7 = 1 / (1 + np.exp(-(0.3 - 0.2)))
    assert g.network().output(state) == pytest.approx((n7 + 0.05) / 2, abs=1e-15)


def test_network_rejects_a_forward_reference():
    with pytest.raises(ValueError, match="not computed before"):
        Network(6, np.array([1]), np.array([1]), np.array([[6]]), np.array([[1.0]]), np.array([6]))


def test_levels_back_limits_random_connections():
    spec = GenomeSpec(rows=3, cols=6, levels_back=2, outputs=2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        g = Genome.random(spec, rng)
        g.validate()
        for k in range(spec.n_nodes):
            col = k // 3
            for src in g.connections[k]:
                assert src < 6 or max(0, col - 2) * 3 <= src - 6 < col * 3


def test_champion_round_trip(tmp_path, analytic):
    rng = np.random.default_rng(1)
    g = Genome.random(GenomeSpec(rows=4, cols=4, outputs=4), rng)
    g.meta = {"seed": 7, "fitness": 42, "physics": analytic.describe(), "start_state": [0.0] * 6}
    path = tmp_path / "champ.json"
    g.save(path)
    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["n_inputs"] == 6 and len(doc["nodes"]) == 16
    assert doc["input_names"] == ["x", "x_dot", "theta1", "theta2", "theta1_dot", "theta2_dot"]
    assert set(doc["nodes"][0]) == {"function", "inputs", "weights", "switches"}
    back = Genome.load(path)
    assert back.network().key() == g.network().key()
    assert back.meta["seed"] == 7 and back.meta["physics"]["backend"] == "analytic"
    starts = rng.uniform(-0.05, 0.05, (20, 6))
    assert np.array_equal(analytic.evaluate(back.network(), starts, 500), analytic.evaluate(g.network(), starts, 500))


def test_champion_file_read_by_hand_gives_the_same_force(tmp_path):
    """The documented format is enough to evaluate a champion without our code."""
    g = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2), np.random.default_rng(5))
    doc = g.to_json()
    state = np.array([0.1, -0.3, 0.02, 0.4, -0.01, 0.2])
    values = dict(enumerate(state[[0, 1, 2, 4, 3, 5]]))
    for k, node in enumerate(doc["nodes"]):
        z = sum(w * values[i] for i, w, s in zip(node["inputs"], node["weights"], node["switches"], strict=True) if s)
        values[doc["n_inputs"] + k] = np.tanh(z) if node["function"] == "tanh" else 1 / (1 + np.exp(-z))
    out = np.mean([values[o] for o in doc["outputs"]])
    assert out == pytest.approx(g.network().output(state), abs=1e-12)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.update(format="other/2"), "format"),
        (lambda d: d.pop("nodes"), "missing keys"),
        (lambda d: d["nodes"].pop(), "nodes, expected"),
        (lambda d: d["nodes"][0]["weights"].pop(), "node 6 weights has 5 entries, expected arity = 6"),
        (lambda d: d["nodes"][0]["inputs"].__setitem__(0, 9 + 6), "later node"),
        (lambda d: d["nodes"][5]["inputs"].__setitem__(0, -1), "connects to -1: not an id"),
        (lambda d: d["nodes"][0].__setitem__("function", "relu"), "function"),
        (lambda d: d["nodes"][0]["weights"].__setitem__(0, 3.0), "node 6 weight 0 is 3.0, outside"),
        (lambda d: d["nodes"][0]["switches"].__setitem__(0, 2), "switches"),
        (lambda d: d["outputs"].__setitem__(0, 999), "output 0 points to 999"),
        (lambda d: d.update(rows="two"), 'rows must be an integer; got "two"'),
    ],
)
def test_inconsistent_champion_files_are_rejected(tmp_path, edit, message):
    doc = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2), np.random.default_rng(0)).to_json()
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(GenomeError, match=message):
        Genome.load(path)


# A champion file with a value of the wrong JSON type is rejected naming the field; nothing is
# silently converted ("5" -> 5, true -> 1, 11.7 -> 11, "0.5" -> 0.5). Genome of 3x3 nodes (ids 6-14).
WRONG_TYPES = {
    "rows as a string": (lambda d: d.update(rows="3"), 'rows must be an integer; got "3" (a string)'),
    "cols as a fraction": (lambda d: d.update(cols=3.0), "cols must be an integer; got 3.0"),
    "arity as a boolean": (lambda d: d.update(arity=True), "arity must be an integer; got true (a boolean)"),
    "n_inputs as a string": (lambda d: d.update(n_inputs="6"), 'n_inputs must be an integer; got "6"'),
    "levels_back as a string": (lambda d: d.update(levels_back="2"), "levels_back (an integer or null) must be"),
    "weight as a string": (
        lambda d: d["nodes"][1]["weights"].__setitem__(2, "0.5"),
        'node 7 weights[2] must be a number; got "0.5" (a string)',
    ),
    "weight as a boolean": (
        lambda d: d["nodes"][1]["weights"].__setitem__(0, False),
        "node 7 weights[0] must be a number; got false (a boolean)",
    ),
    "input id true": (
        lambda d: d["nodes"][0]["inputs"].__setitem__(1, True),
        "node 6 inputs[1] (a node or input id) must be an integer; got true (a boolean)",
    ),
    "input id as a fraction": (
        lambda d: d["nodes"][4]["inputs"].__setitem__(0, 2.5),
        "node 10 inputs[0] (a node or input id) must be an integer; got 2.5",
    ),
    "output 11.7": (
        lambda d: d["outputs"].__setitem__(1, 11.7),
        "outputs[1] (a node or input id) must be an integer; got 11.7",
    ),
    "output as a string": (lambda d: d["outputs"].__setitem__(0, "11"), "outputs[0] (a node or input id) must be"),
    "switch 1.0": (
        lambda d: d["nodes"][2]["switches"].__setitem__(3, 1.0),
        "node 8 switches[3] must be 0 or 1; got 1.0",
    ),
    "switch as a string": (
        lambda d: d["nodes"][2]["switches"].__setitem__(0, "1"),
        "node 8 switches[0] must be 0 or 1",
    ),
    "inputs as a string": (lambda d: d["nodes"][3].__setitem__("inputs", "012345"), "node 9 inputs must be a list"),
    "function as a number": (lambda d: d["nodes"][3].__setitem__("function", 0), "node 9 function 0 is not listed"),
    "node as a list": (lambda d: d["nodes"].__setitem__(0, [1, 2]), "node 6 must be an object"),
    "nodes as an object": (lambda d: d.update(nodes={"6": {}}), "nodes must be a list; got"),
    "functions as a string": (lambda d: d.update(functions="tanh"), 'functions must be a list; got "tanh"'),
    "outputs as a number": (lambda d: d.update(outputs=7), "outputs must be a list; got 7"),
    "input id beyond int64": (
        lambda d: d["nodes"][0]["inputs"].__setitem__(0, 10**30),
        "node 6 inputs[0] (a node or input id) is out of range; got 1000000000000000000000000000000",
    ),
    "task goal as a string": (
        lambda d: d.update(task={**PAPER.as_dict(), "goal": "1000"}),
        "task goal must be a positive",
    ),
}


@pytest.mark.parametrize("case", WRONG_TYPES, ids=list(WRONG_TYPES))
def test_champion_values_of_the_wrong_type_are_named(tmp_path, case):
    doc = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2), np.random.default_rng(0)).to_json()
    edit, message = WRONG_TYPES[case]
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(GenomeError) as err:
        Genome.load(path)
    assert f"{path}: {message}" in str(err.value), str(err.value)


def test_json_integers_and_booleans_where_they_belong_are_accepted():
    # JSON writers may spell a weight 1 or a switch true: those are the documented values.
    g = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2), np.random.default_rng(0))
    doc = g.to_json()
    doc["nodes"][0]["weights"][0] = 1
    doc["nodes"][0]["switches"] = [bool(v) for v in doc["nodes"][0]["switches"]]
    back = Genome.from_json(doc)
    assert back.weights[0, 0] == 1.0 and np.array_equal(back.switches, g.switches)


def test_connection_messages_say_what_is_wrong():
    spec = GenomeSpec(rows=2, cols=3, arity=2, outputs=1, levels_back=1)
    g = Genome.random(spec, np.random.default_rng(1))
    g.connections[4, 0] = -3  # node 10, column 2
    with pytest.raises(GenomeError, match=r"node 10 input 0 connects to -3: not an id \(inputs are 0..5"):
        g.validate()
    g.connections[4, 0] = 6  # column 0: two columns back, levels-back is 1
    with pytest.raises(GenomeError, match=r"node 10 input 0 connects to 6: outside levels-back \(levels_back = 1\)"):
        g.validate()
    g.connections[4, 0] = 11  # its own column
    with pytest.raises(GenomeError, match="connects to 11: a later node or its own column"):
        g.validate()


def test_corrupt_and_missing_files(tmp_path):
    path = tmp_path / "trunc.json"
    path.write_text('{"format": "cgpann-genome/1", "nodes": [')
    with pytest.raises(GenomeError, match="not valid JSON"):
        Genome.load(path)
    with pytest.raises(GenomeError, match="cannot read"):
        Genome.load(tmp_path / "absent.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(GenomeError, match="JSON object"):
        Genome.load(tmp_path / "list.json")


@pytest.mark.parametrize("kw", [{"rows": 0}, {"cols": -1}, {"arity": 0}, {"outputs": 0}, {"levels_back": 0}])
def test_nonsense_sizes(kw):
    with pytest.raises(GenomeError):
        GenomeSpec(**kw)


def test_a_function_set_is_part_of_the_genotype_and_its_champion_file():
    spec = GenomeSpec(rows=3, cols=4, outputs=2, functions=("tanh",))
    assert spec.n_functions == 1 and list(spec.function_ids) == [TANH]
    g = Genome.random(spec, np.random.default_rng(5))
    assert not g.functions.any()  # the only choice, index 0
    net = g.network()
    assert net.n_nodes > 0 and set(net.functions.tolist()) == {TANH}
    child = Mutation(1.0)(g, np.random.default_rng(3))  # every gene chosen: a lone function gene cannot change
    assert not child.functions.any()
    doc = g.to_json()
    assert doc["functions"] == ["tanh"] and {n["function"] for n in doc["nodes"]} == {"tanh"}
    back = Genome.from_json(json.loads(json.dumps(doc)))
    assert back.spec == spec and np.array_equal(back.network().functions, net.functions)
    # the default set maps gene value i to function id i: files written before sets existed read the same
    d = Genome.random(GenomeSpec(rows=3, cols=3), np.random.default_rng(0))
    assert np.array_equal(d.network().functions, d.functions[d.active_nodes()])


@pytest.mark.parametrize("functions", [(), ("relu",), ("tanh", "tanh"), "tanh"])
def test_a_bad_function_set_is_named(functions):
    with pytest.raises(GenomeError, match="functions"):
        GenomeSpec(functions=functions)
