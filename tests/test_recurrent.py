"""Recurrent networks: a node reads another's (or its own) value of the previous decision; state cleared per episode."""

import numpy as np
import pytest

from cgpann.functions import NEAT_IDENTITY, TANH
from cgpann.network import Network, ReferenceController, reference_episode
from cgpann.physics import make_backend
from cgpann.starts import gruau_starts
from cgpann.task import make_task

BACKENDS = ("analytic", "mujoco")
NV = make_task("canonical-nv")  # inputs x/4.8, theta1/0.52, theta2/0.52, 0.5; continuous force 10 * clip(u)


def _net(n_inputs, functions, sources, weights, outputs, output_map=(1.0, 0.0)) -> Network:
    """A network from per-node source and weight lists."""
    a = max(len(s) for s in sources)
    src = np.zeros((len(sources), a), np.int64)
    wts = np.zeros((len(sources), a))
    for j, (s, w) in enumerate(zip(sources, weights, strict=True)):
        src[j, : len(s)], wts[j, : len(w)] = s, w
    fan = np.array([len(s) for s in sources])
    return Network(n_inputs, np.array(functions), fan, src, wts, np.array(outputs), output_map=output_map)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_delay_reads_the_previous_decision_and_starts_at_zero(backend):
    """node 0 = x/4.8 now; node 1 = -3 * node 0 at the previous decision: force t = 10 clip(-3 x[t-1] / 4.8), force 0 = 0."""
    k = 2  # nodes; slots: inputs 0-3, nodes 4-5, previous values 6-7
    net = _net(4, [NEAT_IDENTITY, NEAT_IDENTITY], [[0], [4 + k + 0]], [[1.0], [-3.0]], [5])
    assert net.recurrent and net.buffer_size == 4 + 2 * k
    sim = make_backend(backend, task=NV)
    start = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    states, forces = sim.trajectory(net, start, 400)
    assert len(forces) > 5 and np.all(np.abs(forces[1:]) < 10.0)  # several decisions, never clipped
    expect = np.empty(len(forces))
    expect[0] = 0.0  # the previous value is cleared at the episode start
    expect[1:] = 10.0 * np.clip(-3.0 * (1.0 * (states[:-2, 0] * (1 / 4.8))), -1.0, 1.0)
    np.testing.assert_array_equal(forces, expect)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_self_loop_sums_its_input_over_the_episode(backend):
    """node 0 = x/4.8 + node 0 at the previous decision: u[t] = 5 * sum of x[s]/4.8 for s <= t."""
    net = _net(4, [NEAT_IDENTITY], [[0, 4 + 1]], [[1.0, 1.0]], [4], output_map=(5.0, 0.0))
    sim = make_backend(backend, task=NV)
    states, forces = sim.trajectory(net, np.array([0.2, -0.4, 0.03, 0.0, 0.0, 0.0]), 300)
    total = np.cumsum(1.0 * (states[:-1, 0] * (1 / 4.8)))
    np.testing.assert_array_equal(forces, 10.0 * np.clip(5.0 * total[: len(forces)], -1.0, 1.0))


def _random_recurrent(rng: np.random.Generator, hidden: int = 4) -> Network:
    """4 inputs -> hidden tanh nodes reading every input and every node's previous value -> a tanh output."""
    n_in, k = 4, hidden + 1
    prev = [n_in + k + m for m in range(k)]
    sources = [list(range(n_in)) + prev for _ in range(hidden)]
    sources.append([n_in + j for j in range(hidden)] + [n_in + k + hidden])  # the output reads its own past too
    scale = rng.uniform(0.5, 3.0)
    weights = [list(rng.uniform(-scale, scale, len(s))) for s in sources]
    return _net(n_in, [TANH] * k, sources, weights, [n_in + hidden])


@pytest.mark.parametrize("backend", BACKENDS)
def test_compiled_episodes_equal_the_plain_python_reference(backend):
    # the usual limits and, for long chaotic episodes where any difference would grow, none but a far track
    for task in (NV, NV.replace(angle_limit=None, track_limit=1000.0)):
        _compare_with_reference(make_backend(backend, task=task))


def _compare_with_reference(sim) -> None:
    """Whole episodes and every force of the compiled loop = the plain-Python reference, exactly."""
    rng = np.random.default_rng(5)
    starts = np.vstack([gruau_starts()[rng.choice(625, 6, replace=False)], [[0.0, 0, 0.07, 0, 0, 0]]])
    lengths = []
    for _ in range(6):
        net = _random_recurrent(rng)
        got = sim.evaluate(net, starts, 1500)
        want = [reference_episode(sim, net, s, 1500) for s in starts]
        assert got.tolist() == want
        lengths += want
        states, forces = sim.trajectory(net, starts[-1], 1500)  # the forces themselves, decision by decision
        ref = ReferenceController(net, NV)
        assert forces.tolist() == [ref.force(s) for s in states[: len(forces)]]
    assert max(lengths) >= (1500 if sim.task.angle_limit is None else 15)


@pytest.mark.parametrize("backend", BACKENDS)
def test_state_is_cleared_at_every_episode_start(backend):
    sim = make_backend(backend, task=NV)
    net = _random_recurrent(np.random.default_rng(8))
    a, b = gruau_starts()[[100, 400]]
    together = sim.evaluate(net, np.array([a, b, a, b]), 1000)
    alone = [sim.evaluate(net, s[None], 1000)[0] for s in (a, b)]
    assert together.tolist() == alone * 2
    _, d, _ = sim.damping(net, np.array([a, b, a]))  # the damping episodes too
    assert d[0] == d[2]


def test_bad_recurrent_sources_are_refused():
    with pytest.raises(ValueError, match="previous value"):
        _net(4, [TANH], [[4 + 2]], [[1.0]], [4])  # slot 6 of a 1-node network: neither now nor a previous value
    with pytest.raises(ValueError, match="recurrent"):
        _net(4, [TANH], [[5]], [[1.0]], [4]).output(np.zeros(6), NV)  # the numpy path is feedforward only
    ff = _net(4, [TANH], [[0, 1]], [[1.0, 1.0]], [4])
    assert not ff.recurrent and ff.buffer_size == 5


@pytest.mark.parametrize("backend", BACKENDS)
def test_damping_episodes_of_recurrent_networks_equal_the_reference(backend):
    from cgpann.fitness import damping_reference

    sim = make_backend(backend, task=make_task("gruau", angle_limit=None, track_limit=1000.0))
    rng = np.random.default_rng(9)
    starts = gruau_starts()[rng.choice(625, 3, replace=False)]
    for _ in range(2):
        net = _random_recurrent(rng)
        b, j, f = sim.damping(net, starts)
        assert [(int(b[i]), float(j[i]), float(f[i])) for i in range(3)] == [
            damping_reference(sim, net, s) for s in starts
        ]
