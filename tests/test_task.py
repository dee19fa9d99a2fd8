"""The task description: presets, options honoured by both backends, and the compiled kernel."""

import dataclasses
import json
import math

import numba
import numpy as np
import pytest

from cgpann.genome import Genome, GenomeSpec
from cgpann.network import Network, network_force
from cgpann.params import PHYSICS
from cgpann.physics import PhysicsError, make_backend
from cgpann.task import CANONICAL, PAPER, Task, TaskError, make_task, task_of_champion


def test_presets_and_overrides():
    assert PAPER == Task() and PAPER.n_inputs == 6 and PAPER.force == "bang-bang"
    assert CANONICAL.n_inputs == 7 and CANONICAL.input_names[-1] == "bias" and CANONICAL.cart_friction == "off"
    t = make_task("canonical", init="zero", goal=500)
    assert (t.init, t.goal, t.force) == ("zero", 500, "continuous")
    assert make_task("paper", angle_limit=None).angle_limit is None  # None is a value: no angle limit
    assert Task.from_dict(json.loads(json.dumps(t.as_dict()))) == t
    assert Task.from_dict(json.loads(json.dumps(PAPER.replace(angle_limit=None).as_dict()))).angle_limit is None


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"equations": "typo"}, "equations"),
        ({"angle_limit": -1.0}, "angle_limit"),
        ({"goal": 0}, "goal"),
        ({"force_magnitude": math.inf}, "force_magnitude"),
        ({"bias_input": math.nan}, "bias_input"),
    ],
)
def test_bad_options_are_named(options, message):
    with pytest.raises(TaskError, match=message):
        Task(**options)
    with pytest.raises(TaskError, match="unknown task options"):
        Task.from_dict({"gravity": 1.0})


def test_legacy_champion_meta_is_the_paper_task():
    meta = {"physics": {"backend": "mujoco", "cart_friction": "frictionloss"}, "init": "random", "goal": 300}
    assert task_of_champion(meta) == PAPER.replace(cart_friction="frictionloss", init="random", goal=300)
    assert task_of_champion({"task": CANONICAL.as_dict()}) == CANONICAL


def test_control_scales_inputs_and_adds_the_bias():
    index, scale, mode, force, track, angle = CANONICAL.control()
    # network inputs in the paper's order: x, x_dot, theta1, theta2, theta1_dot, theta2_dot, bias
    assert index.tolist() == [0, 1, 2, 4, 3, 5, -1]
    np.testing.assert_allclose(scale, [1 / 4.8, 1 / 2, 1 / 0.52, 1 / 0.52, 1 / 2, 1 / 2, 0.5])
    assert (mode, force, track, angle) == (1, 10.0, 2.4, 0.628329)
    assert PAPER.replace(angle_limit=None).control()[5] == math.inf


def _identity_net(n_inputs: int, slot: int, output_map=(1.0, 0.0)) -> Network:
    """A network whose output u is output_map applied to input ``slot`` (no neurons)."""
    return Network(
        n_inputs,
        np.zeros(0, np.int64),
        np.zeros(0, np.int64),
        np.zeros((0, 1), np.int64),
        np.zeros((0, 1)),
        np.array([slot]),
        output_map=output_map,
    )


def test_continuous_force_clips_and_maps():
    task = PAPER.replace(force="continuous")
    net = _identity_net(6, 0)  # u = x
    for x, f in ((0.05, 0.5), (-0.02, -0.2), (3.0, 10.0), (-7.0, -10.0)):
        s = np.array([x, 0, 0, 0, 0, 0.0])
        assert net.force(s, task) == pytest.approx(f)
        assert network_force(s, np.empty(6), net.arrays(), task.control()) == pytest.approx(f)
    sig = _identity_net(6, 1, output_map=(2.0, -1.0))  # a [0, 1] output read as (u - 0.5) * 2, as NEAT 1.2 does
    assert sig.force(np.array([0, 0.75, 0, 0, 0, 0.0]), task) == pytest.approx(5.0)
    assert net.force(np.array([0.05, 0, 0, 0, 0, 0.0]), PAPER) == 10.0  # bang-bang


def test_compiled_force_matches_reference_on_every_task_kind():
    rng = np.random.default_rng(5)
    for task in (PAPER, CANONICAL, PAPER.replace(inputs="scaled"), CANONICAL.replace(force="bang-bang")):
        spec = GenomeSpec(rows=4, cols=4, outputs=3, n_inputs=task.n_inputs)
        for _ in range(20):
            g = Genome.random(spec, rng)
            n = g.network()
            net = Network(
                n.n_inputs,
                n.functions,
                n.fan_in,
                n.sources,
                n.weights,
                n.outputs,
                biases=rng.normal(size=n.n_nodes),
                responses=rng.normal(size=n.n_nodes),
            )
            s = rng.normal(size=6)
            ref = net.force(s, task)
            assert network_force(s, np.empty(task.n_inputs + net.n_nodes), net.arrays(), task.control()) == (
                pytest.approx(ref, rel=1e-14, abs=1e-14)
            )


def test_network_inputs_must_match_the_task():
    net = Genome.random(GenomeSpec(rows=2, cols=2), np.random.default_rng(0)).network()
    with pytest.raises(PhysicsError, match="reads 6 inputs but the task gives 7"):
        make_backend("analytic", task=CANONICAL).evaluate(net, np.zeros(6))


def test_printed_equations_are_reversed_gravity_exactly():
    """Printed (2) and (4) with g = +9.8 are the correct equations with g = -9.8: the same arithmetic, bit for bit."""
    rng = np.random.default_rng(1)
    s0, f = rng.uniform(-0.5, 0.5, 6), rng.choice([-10.0, 10.0], 300)
    printed = make_backend("analytic", task=PAPER.replace(equations="printed")).rollout(s0, f)
    flipped = make_backend("analytic", params=dataclasses.replace(PHYSICS, gravity=-9.8)).rollout(s0, f)
    assert np.array_equal(printed, flipped)
    # hanging poles: the printed system is stable, a pole started at 0.3 rad swings through the bottom
    free = make_backend("analytic", task=PAPER.replace(equations="printed", cart_friction="off"))
    swing = free.rollout(np.array([0, 0, 0.3, 0, 0, 0.0]), np.zeros(200))
    assert swing[:, 2].min() < -0.25 and np.abs(swing[:, 2]).max() < 0.31


def test_printed_2_flips_gravity_in_equation_2_only():
    rng = np.random.default_rng(2)
    states, forces = rng.uniform(-1, 1, (200, 6)), rng.uniform(-10, 10, 200)
    acc = make_backend("analytic", task=PAPER.replace(equations="printed-2", cart_friction="off")).accelerations(
        states, forces
    )
    g, mup, big_m = PHYSICS.gravity, PHYSICS.hinge_friction, PHYSICS.cart_mass
    (m1, m2), (l1, l2) = PHYSICS.pole_masses, PHYSICS.pole_half_lengths
    xd, t1, t1d, t2, t2d = states[:, 1], states[:, 2], states[:, 3], states[:, 4], states[:, 5]
    fh = sum(
        m * l * td**2 * np.sin(t) + 0.75 * m * np.cos(t) * (mup * td / (m * l) - g * np.sin(t))
        for m, l, t, td in ((m1, l1, t1, t1d), (m2, l2, t2, t2d))
    )
    mh = sum(m * (1 - 0.75 * np.cos(t) ** 2) for m, t in ((m1, t1), (m2, t2)))
    xdd = (forces + fh) / (big_m + mh)
    t1dd = -0.75 / l1 * (xdd * np.cos(t1) + g * np.sin(t1) + mup * t1d / (m1 * l1))  # (2) as printed: + g sin
    t2dd = -0.75 / l2 * (xdd * np.cos(t2) + g * np.sin(t2) + mup * t2d / (m2 * l2))
    del xd
    np.testing.assert_allclose(acc, np.stack([xdd, t1dd, t2dd], axis=1), rtol=1e-12, atol=1e-12)


def test_printed_2_is_refused_by_mujoco():
    with pytest.raises(PhysicsError, match="printed-2"):
        make_backend("mujoco", task=PAPER.replace(equations="printed-2"))


@pytest.mark.parametrize("friction", ["off", "coulomb"])
def test_printed_equations_agree_across_backends(friction):
    """MuJoCo's model with gravity flipped is the printed reading: rk4 vs rk4 differ by round-off only.

    Driven at +-10 N the hanging short pole swings through full turns, so round-off grows
    as in the upright case (tests/test_physics.py): the same 1e-9 bound over 100 decisions.
    """
    task = PAPER.replace(equations="printed", cart_friction=friction)
    rng = np.random.default_rng(3)
    for _ in range(5):
        s0, f = rng.uniform(-0.5, 0.5, 6), rng.choice([-10.0, 10.0], 100)
        a = make_backend("analytic", task=task).rollout(s0, f)
        m = make_backend("mujoco", task=task).rollout(s0, f)
        assert np.max(np.abs(a - m)) < 1e-9


def test_no_angle_limit_lets_the_poles_fall():
    push = _identity_net(6, 6 - 6, output_map=(0.0, 1.0))  # u = 1 always: +10 N
    for backend in ("analytic", "mujoco"):
        limited = make_backend(backend, task=PAPER)
        free = make_backend(backend, task=PAPER.replace(angle_limit=None))
        n_lim = int(limited.evaluate(push, np.zeros(6))[0])
        states, _ = free.trajectory(push, np.zeros(6), 10_000)
        n_free = int(free.evaluate(push, np.zeros(6), 10_000)[0])
        assert n_free == len(states) - 2  # the failing decision is recorded
        assert abs(states[-1, 0]) > 2.4 and np.abs(states[:, [2, 4]]).max() > 0.628329
        assert n_lim < n_free


@numba.njit
def _survived_via_kernel(episode, phys, ctrl, net, starts, steps):
    out = np.empty(starts.shape[0], dtype=np.int64)
    for i in range(starts.shape[0]):
        out[i] = episode(phys, ctrl, net, starts[i], steps)
    return out


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("task", [PAPER, CANONICAL], ids=["paper", "canonical"])
def test_kernel_episode_equals_evaluate(backend, task):
    sim = make_backend(backend, task=task)
    rng = np.random.default_rng(4)
    starts = rng.uniform(-0.05, 0.05, (8, 6))
    for _ in range(3):
        net = Genome.random(GenomeSpec(rows=3, cols=3, n_inputs=task.n_inputs), rng).network()
        episode, phys = sim.kernel()
        got = _survived_via_kernel(episode, phys, task.control(), net.arrays(), starts, 500)
        np.testing.assert_array_equal(got, sim.evaluate(net, starts, 500))
