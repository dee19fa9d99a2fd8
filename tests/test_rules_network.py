"""The compiled controller and failure rule (cgpann.network), on hand-worked cases.

The rules, from the paper and the task's definition, written out here:

- inputs: network input k is the state value NETWORK_INPUT_ORDER[k] in the paper's order
  (x, x_dot, theta1, theta2, theta1_dot, theta2_dot), times its scale (1 raw; 1/4.8, 1/2,
  1/0.52, 1/0.52, 1/2, 1/2 scaled), then the bias input's constant; ``observe="positions"``
  reads x, theta1, theta2 only;
- a node is f(bias + response * sum_c w_c v_c) over its used connections (fan_in), in order,
  reading inputs and earlier nodes (or, recurrent, a node's value of the previous decision:
  slot n_inputs + K + j, 0 at an episode's first decision);
- u = map[0] * mean(output slots) + map[1]; bang-bang: +F if u >= 0 else -F; continuous:
  F clip(u, -1, 1);
- failure: |x| > track limit or |theta_i| > angle limit (at the limit is not a failure);
  with no angle limit a state with a non-finite x_dot, theta1 or theta2 fails;
- key(): equal exactly when two networks compute the same thing (unused slots do not count).

Identity nodes (neat-identity, f(z) = z) and dyadic numbers make every expected value exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cgpann.functions import NEAT_IDENTITY, SIGMOID, TANH
from cgpann.network import Network, failed, network_buffer, network_force
from cgpann.params import NETWORK_INPUT_ORDER, TASK
from cgpann.task import Task

STATE = np.array(
    [0.5, -0.25, 0.125, 0.75, -0.0625, 0.875]
)  # |u| <= 1: not clipped  # x, x_dot, theta1, theta1_dot, theta2, theta2_dot
SCALE = {0: 1 / 4.8, 1: 1 / 2, 2: 1 / 0.52, 3: 1 / 2, 4: 1 / 0.52, 5: 1 / 2}  # by state index


def reader(n_inputs: int, k: int, weight: float = 1.0) -> Network:
    """One identity node reading input k with a weight: u = weight * input k."""
    return Network(
        n_inputs,
        np.array([NEAT_IDENTITY]),
        np.array([1]),
        np.array([[k]]),
        np.array([[weight]]),
        np.array([n_inputs]),
    )


def force(network: Network, task: Task, state=STATE, buf=None) -> float:
    """The compiled controller's force for one state."""
    ctrl = task.control()
    net = network.arrays()
    if buf is None:
        buf = network_buffer(ctrl, net)
    return float(network_force(np.asarray(state, dtype=np.float64), buf, net, ctrl))


CONTINUOUS = Task(force="continuous", force_magnitude=1.0)  # force = clip(u, -1, 1): reads u directly


@pytest.mark.parametrize("inputs", ["raw", "scaled"])
def test_each_input_is_its_state_value_in_the_papers_order_times_its_scale(inputs):
    task = CONTINUOUS.replace(inputs=inputs)
    order = [0, 1, 2, 4, 3, 5]  # x, x_dot, theta1, theta2, theta1_dot, theta2_dot
    assert tuple(order) == NETWORK_INPUT_ORDER
    for k, i in enumerate(order):
        expected = STATE[i] * (1.0 if inputs == "raw" else SCALE[i])
        assert force(reader(6, k), task) == expected, k


def test_the_bias_input_and_the_positions_observation():
    task = CONTINUOUS.replace(bias_input=0.375)
    assert force(reader(7, 6), task) == 0.375
    assert force(reader(7, 2), task) == STATE[2]
    positions = CONTINUOUS.replace(observe="positions")
    assert [force(reader(3, k), positions) for k in range(3)] == [STATE[0], STATE[2], STATE[4]]
    both = CONTINUOUS.replace(observe="positions", bias_input=-0.5, inputs="scaled")
    assert [force(reader(4, k), both) for k in range(4)] == [STATE[0] / 4.8, STATE[2] / 0.52, STATE[4] / 0.52, -0.5]


def test_a_node_is_its_function_of_bias_plus_response_times_the_weighted_sum():
    # node 0 = 0.25 + 0.5 (0.5 x + (-2) x_dot) = 0.25 + 0.5 (0.25 + 0.5) = 0.625 (identity)
    # node 1 = 0 + 1 (1 * node0 + 0.5 theta1) = 0.625 + 0.0625 = 0.6875 (identity); fan_in 2 of 3 slots
    net = Network(
        6,
        np.array([NEAT_IDENTITY, NEAT_IDENTITY]),
        np.array([2, 2]),
        np.array([[0, 1, 3], [6, 2, 0]]),
        np.array([[0.5, -2.0, 100.0], [1.0, 0.5, 100.0]]),  # third slots unused
        np.array([7]),
        biases=np.array([0.25, 0.0]),
        responses=np.array([0.5, 1.0]),
    )
    assert force(net, CONTINUOUS.replace(force_magnitude=8.0)) == 8.0 * 0.6875
    for fn, f in ((TANH, math.tanh), (SIGMOID, lambda z: 1 / (1 + math.exp(-z)))):
        one = Network(
            6,
            np.array([fn]),
            np.array([1]),
            np.array([[0]]),
            np.array([[0.5]]),
            np.array([6]),
            biases=np.array([0.25]),
            responses=np.array([-2.0]),
        )
        assert force(one, CONTINUOUS) == pytest.approx(f(0.25 - 2.0 * 0.25), abs=1e-15)


def test_the_output_is_the_mapped_mean_of_the_output_slots():
    two = Network(
        6,
        np.array([NEAT_IDENTITY, NEAT_IDENTITY]),
        np.array([1, 1]),
        np.array([[0], [2]]),
        np.array([[1.0], [1.0]]),
        np.array([6, 7, 1]),  # node 0 (x), node 1 (theta1) and input 1 (x_dot) itself
        output_map=(2.0, -0.25),
    )
    mean = (STATE[0] + STATE[2] + STATE[1]) / 3
    assert force(two, CONTINUOUS) == pytest.approx(2.0 * mean - 0.25, abs=1e-15)


@pytest.mark.parametrize(
    ("u", "expected"),
    [(0.5, 5.0), (-0.75, -7.5), (1.0, 10.0), (-1.0, -10.0), (1.5, 10.0), (-1.5, -10.0), (-3.0, -10.0)],
)
def test_continuous_force_is_f_times_u_clipped_to_one(u, expected):
    task = Task(force="continuous", force_magnitude=10.0)
    assert force(reader(6, 0, u / STATE[0]), task) == expected


@pytest.mark.parametrize(("u", "expected"), [(0.25, 10.0), (0.0, 10.0), (-0.0, 10.0), (-1e-300, -10.0), (-2.0, -10.0)])
def test_bang_bang_pushes_plus_f_when_u_is_not_negative(u, expected):
    net = reader(6, 0, 1.0)
    assert force(net, Task(force="bang-bang", force_magnitude=10.0), np.array([u, 0, 0, 0, 0, 0])) == expected


def test_a_recurrent_node_reads_its_previous_value_zero_at_the_start():
    # node 0 = x + 0.5 * node0(previous): over three decisions with x = 0.25, 0.5, 0.125: 0.25, 0.625, 0.4375
    net = Network(
        6, np.array([NEAT_IDENTITY]), np.array([2]), np.array([[0, 7]]), np.array([[1.0, 0.5]]), np.array([6])
    )
    assert net.recurrent
    task = CONTINUOUS
    ctrl = task.control()
    buf = network_buffer(ctrl, net.arrays())
    assert buf.shape == (6 + 2 * 1,) and np.all(buf == 0.0)
    got = [force(net, task, np.array([x, 0, 0, 0, 0, 0]), buf) for x in (0.25, 0.5, 0.125)]
    assert got == [0.25, 0.625, 0.4375]
    fresh = network_buffer(ctrl, net.arrays())  # a new episode starts from zero again
    assert force(net, task, np.array([0.125, 0, 0, 0, 0, 0]), fresh) == 0.125
    assert network_buffer(ctrl, reader(6, 0).arrays()).shape == (7,)  # feedforward: inputs and nodes only


def test_each_recurrent_node_reads_its_own_previous_value():
    # slots 6, 7: nodes 0, 1 now; 8, 9: their values of the previous decision.
    # node 0 = x + node1(prev), node 1 = 0.5 node0(prev) + 0.25 x; u = (node0 + node1) / 2. With x = 0.25, 0.5,
    # 0.125: (0.25, 0.0625), (0.5 + 0.0625, 0.125 + 0.125), (0.125 + 0.25, 0.28125 + 0.03125).
    net = Network(
        6,
        np.array([NEAT_IDENTITY, NEAT_IDENTITY]),
        np.array([2, 2]),
        np.array([[0, 9], [8, 0]]),
        np.array([[1.0, 1.0], [0.5, 0.25]]),
        np.array([6, 7]),
    )
    buf = network_buffer(CONTINUOUS.control(), net.arrays())
    assert buf.shape == (10,)
    got = [force(net, CONTINUOUS, np.array([x, 0, 0, 0, 0, 0]), buf) for x in (0.25, 0.5, 0.125)]
    assert got == [0.15625, 0.40625, 0.34375]


def test_a_network_reading_only_a_later_nodes_previous_value_is_recurrent():
    # slots 6, 7: nodes 0, 1 now; 8, 9: their previous values. Node 1 = x + node1(prev) reads slot 9 only (no link
    # reads slot 8): the buffer still needs the previous values, zero at the start. With x = 0.25, 0.5, 0.125 the
    # output (node 1) is 0.25, 0.75, 0.875.
    net = Network(
        6,
        np.array([NEAT_IDENTITY, NEAT_IDENTITY]),
        np.array([1, 2]),
        np.array([[0, 0], [0, 9]]),
        np.array([[1.0, 0.0], [1.0, 1.0]]),
        np.array([7]),
    )
    buf = network_buffer(CONTINUOUS.control(), net.arrays())
    assert buf.shape == (10,) and np.all(buf == 0.0)
    got = [force(net, CONTINUOUS, np.array([x, 0, 0, 0, 0, 0]), buf) for x in (0.25, 0.5, 0.125)]
    assert got == [0.25, 0.75, 0.875]


# ---------------------------------------------------------------- the failure rule


@pytest.mark.parametrize("index", [0, 2, 4], ids=["x", "theta1", "theta2"])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["plus", "minus"])
def test_failure_is_strictly_past_a_limit(index, sign):
    ctrl = Task().control()
    limit = TASK.track_limit if index == 0 else TASK.angle_limit
    assert (ctrl.track_limit, ctrl.angle_limit) == (2.4, 0.628329)
    s = np.zeros(6)
    s[index] = sign * limit
    assert not failed(s, ctrl)  # at the limit: still balancing
    s[index] = sign * np.nextafter(limit, np.inf)
    assert failed(s, ctrl)
    s[index] = np.nan
    assert failed(s, ctrl)


def test_velocities_never_fail_a_state_with_limits():
    ctrl = Task().control()
    assert not failed(np.array([0.0, 1e6, 0.0, -1e6, 0.0, 1e6]), ctrl)


def test_with_limits_a_non_finite_velocity_alone_does_not_fail():
    # The failure rule with limits reads x, theta1 and theta2 only (module docstring; the paper's limits): a
    # velocity, finite or not, never fails a state whose positions are within the limits.
    ctrl = Task().control()
    for i in (1, 3, 5):
        for bad in (np.inf, -np.inf, np.nan):
            s = np.zeros(6)
            s[i] = bad
            assert not failed(s, ctrl), (i, bad)


def test_without_an_angle_limit_only_the_track_and_a_non_finite_state_fail():
    ctrl = Task(angle_limit=None).control()
    assert ctrl.angle_limit == math.inf
    assert not failed(np.array([2.4, 50.0, 3.0, 0.0, -100.0, 0.0]), ctrl)  # the poles may fall
    assert failed(np.array([2.5, 0.0, 0.0, 0.0, 0.0, 0.0]), ctrl)
    for i in (0, 1, 2, 4):
        for bad in (np.inf, -np.inf, np.nan):
            s = np.zeros(6)
            s[i] = bad
            assert failed(s, ctrl), (i, bad)


# ---------------------------------------------------------------- the network key


def base_net(**changes) -> Network:
    """A two-node network whose every part the key must see; changes replace one part."""
    parts = dict(
        n_inputs=6,
        functions=np.array([TANH, SIGMOID]),
        fan_in=np.array([2, 1]),
        sources=np.array([[0, 2, 5], [6, 0, 0]]),
        weights=np.array([[0.5, -0.25, 0.75], [1.0, 0.0, 0.0]]),
        outputs=np.array([7]),
        biases=np.array([0.0, 0.125]),
        responses=np.array([1.0, 2.0]),
        output_map=(1.0, 0.0),
    )
    parts.update(changes)
    return Network(**parts)


def test_the_key_ignores_unused_slots():
    a = base_net()
    b = base_net(
        sources=np.array([[0, 2, 1], [6, 3, 4]]),
        weights=np.array([[0.5, -0.25, -0.5], [1.0, 0.875, 0.5]]),
    )
    assert a.key() == b.key()
    assert force(a, CONTINUOUS) == force(b, CONTINUOUS)  # they do compute the same thing


@pytest.mark.parametrize(
    "change",
    [
        {"n_inputs": 7, "sources": np.array([[0, 2, 5], [7, 0, 0]]), "outputs": np.array([8])},
        {"functions": np.array([SIGMOID, SIGMOID])},
        {"fan_in": np.array([3, 1])},
        {"fan_in": np.array([2, 2])},
        {"sources": np.array([[0, 3, 5], [6, 0, 0]])},
        {"sources": np.array([[0, 2, 5], [1, 0, 0]])},
        {"weights": np.array([[0.5, -0.25, 0.75], [-1.0, 0.0, 0.0]])},
        {"weights": np.array([[0.5, 0.25, 0.75], [1.0, 0.0, 0.0]])},
        {"outputs": np.array([6])},
        {"outputs": np.array([7, 6])},
        {"biases": np.array([0.0, 0.25])},
        {"responses": np.array([1.5, 2.0])},
        {"output_map": (2.0, 0.0)},
        {"output_map": (1.0, 0.5)},
    ],
    ids=[
        "n_inputs",
        "function",
        "fan_in-0",
        "fan_in-1",
        "source-0",
        "source-1",
        "weight-1",
        "weight-0",
        "output",
        "outputs",
        "bias",
        "response",
        "map-scale",
        "map-offset",
    ],
)
def test_the_key_sees_every_part_that_changes_the_computation(change):
    assert base_net(**change).key() != base_net().key()
