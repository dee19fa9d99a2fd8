"""A recurrent champion's network view: recurrent weights as their own edges, inputs named as its task observes."""

import json

import numpy as np

from cgpann.champion import load_champion
from cgpann.recording.network import network_layout, recurrent_arc
from cgpann.task import make_task


def recurrent_champion(tmp_path):
    """A champion on canonical-nv: neuron 4 reads the inputs and neuron 5's last value; 5 reads 4 and itself."""
    task = make_task("canonical-nv", init="canonical")
    doc = {
        "format": "cgpann-network/1",
        "method": "neat",
        "n_inputs": 4,
        "input_names": ["x", "theta1", "theta2", "bias"],
        "nodes": [
            {
                "function": "neat-sigmoid",
                "bias": 0.5,
                "response": 1.0,
                "sources": [0, 1, 2, 3, 7],
                "weights": [-2.9, -10.3, 7.7, 2.0, -1.8],
            },
            {"function": "neat-sigmoid", "bias": 0.0, "response": 1.0, "sources": [4, 7], "weights": [1.5, 0.25]},
        ],
        "outputs": [5],
        "output_map": [2.0, -1.0],
        "task": task.as_dict(),
        "config": {"task": task.as_dict(), "method": "neat"},
    }
    path = tmp_path / "champion.json"
    path.write_text(json.dumps(doc))
    return load_champion(path)


def test_recurrent_weights_are_edges_of_their_own(tmp_path):
    nodes, edges = network_layout(recurrent_champion(tmp_path))
    # slots: inputs 0-3, neurons 4-5, previous values 6-7 (K = 2): slot 7 is neuron 5's value a decision ago
    rec = [(e["source"], e["target"], e["weight"]) for e in edges if e["kind"] == "recurrent"]
    assert rec == [("n5", "n4", -1.8), ("n5", "n5", 0.25)]
    forward = [(e["source"], e["target"]) for e in edges if e["kind"] == "connection"]
    assert forward == [("in0", "n4"), ("in1", "n4"), ("in2", "n4"), ("in3", "n4"), ("n4", "n5")]
    column = {n["id"]: n["column"] for n in nodes}
    assert column["n4"] == 1 and column["n5"] == 2  # the recurrent weight n5 -> n4 does not push n4 past n5
    assert [n["label"] for n in nodes if n["kind"] == "input"] == ["x", "theta1", "theta2", "bias"]


def test_a_self_loop_is_drawn_as_a_loop_above_its_node():
    a = np.array([2.0, 1.0])
    loop = np.array(recurrent_arc(a, a))
    assert np.allclose(loop[0], loop[-1]) and np.allclose(loop.min(axis=0)[1], 0.4)  # up to 0.6 above (y down)
    assert np.min(np.linalg.norm(loop - a, axis=1)) < 1e-9  # it touches the node
    arc = np.array(recurrent_arc(np.array([0.0, 0.0]), np.array([2.0, 0.0])))
    assert np.allclose(arc[0], [0, 0]) and np.allclose(arc[-1], [2, 0]) and arc[:, 1].min() < -0.3
