"""Physics backends: agreement, integrator order, energy, hand-checkable values, input checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from analysis.crossval import bang_bang, lqr_weights, random_states, trajectory_starts
from cgpann.network import Network
from cgpann.params import PHYSICS, TASK
from cgpann.physics import PhysicsError, make_backend
from cgpann.physics.equations import energy
from cgpann.task import Task, make_task

FRICTIONLESS = dataclasses.replace(PHYSICS, hinge_friction=0.0, cart_friction=0.0)


def constant_network(sign: float) -> Network:
    """A controller that always pushes +F (sign > 0) or always -F."""
    # node0 = tanh(0 * x) = 0 >= 0 -> always +F
    if sign > 0:
        return Network(6, np.array([1]), np.array([1]), np.zeros((1, 1), np.int64), np.zeros((1, 1)), np.array([6]))
    # node0 = sigmoid(0) = 0.5; node1 = tanh(-1 * node0) < 0 -> always -F
    return Network(
        6, np.array([0, 1]), np.array([1, 1]), np.array([[0], [6]]), np.array([[0.0], [-1.0]]), np.array([7])
    )


@pytest.fixture(scope="module")
def ana_off():
    return make_backend("analytic", task=Task(cart_friction="off"))


@pytest.fixture(scope="module")
def muj_off():
    return make_backend("mujoco", task=Task(cart_friction="off"))


# ---------------------------------------------------------------- agreement between backends


def test_accelerations_agree_friction_off(ana_off, muj_off):
    # Both evaluate the same closed form in double precision (MuJoCo through a 3x3 SPD mass
    # matrix with condition number <~1e3), so ~1e3 eps = 1e-13 is the round-off level; 1e-9
    # leaves four orders of margin yet is six below any modelling error (5-digit inertia: 1e-6).
    rng = np.random.default_rng(0)
    s = random_states(rng, 2000)
    f = rng.uniform(-10, 10, 2000)
    a, m = ana_off.accelerations(s, f), muj_off.accelerations(s, f)
    rel = np.abs(a - m) / np.maximum(np.abs(a), 1.0)
    assert rel.max() < 1e-9


def test_accelerations_agree_coulomb():
    rng = np.random.default_rng(1)
    s = random_states(rng, 500)
    f = rng.uniform(-10, 10, 500)
    a = make_backend("analytic", task=Task(cart_friction="coulomb")).accelerations(s, f)
    m = make_backend("mujoco", task=Task(cart_friction="coulomb")).accelerations(s, f)
    assert np.max(np.abs(a - m) / np.maximum(np.abs(a), 1.0)) < 1e-9


def test_frictionloss_differs_by_at_most_two_mu_c():
    rng = np.random.default_rng(2)
    s = random_states(rng, 500)
    f = rng.uniform(-10, 10, 500)
    a = make_backend("analytic", task=Task(cart_friction="coulomb")).accelerations(s, f)
    m = make_backend("mujoco", task=Task(cart_friction="frictionloss")).accelerations(s, f)
    # delta x_ddot = M^-1_00 delta f with |delta f| <= 2 mu_c and M^-1_00 <= 1/M (cart mass 1 kg).
    assert np.max(np.abs(a[:, 0] - m[:, 0])) <= 2 * PHYSICS.cart_friction / PHYSICS.cart_mass * (1 + 1e-9)


@pytest.mark.parametrize("integrator", ["rk4", "semi-implicit"])
def test_trajectories_agree_matched_integrators(integrator):
    # Over 100 decisions round-off (~1e-16) grows at most e^(12.1 * 2 s) ~ 3e10 (upright
    # short-pole instability), so 1e-9 still bounds the difference of the same map.
    rng = np.random.default_rng(3)
    starts = trajectory_starts(rng, 5)
    forces = bang_bang(rng, 5, 100)
    a = make_backend("analytic", integrator=integrator, task=Task(cart_friction="off"))
    m = make_backend("mujoco", integrator=integrator, task=Task(cart_friction="off"))
    for s, f in zip(starts, forces, strict=True):
        assert np.max(np.abs(a.rollout(s, f) - m.rollout(s, f))) < 1e-9


def test_semi_implicit_coulomb_agrees():
    # Semi-implicit Euler samples sgn(x_dot) once per step on both sides: same map.
    rng = np.random.default_rng(4)
    s, f = trajectory_starts(rng, 1)[0], bang_bang(rng, 1, 100)[0]
    a = make_backend("analytic", integrator="semi-implicit", task=Task(cart_friction="coulomb")).rollout(s, f)
    m = make_backend("mujoco", integrator="semi-implicit", task=Task(cart_friction="coulomb")).rollout(s, f)
    assert np.max(np.abs(a - m)) < 1e-9


# ---------------------------------------------------------------- integrator order


def _one_decision_errors(integrator: str, substeps: list[int], ref_substeps: int) -> np.ndarray:
    rng = np.random.default_rng(5)
    starts = trajectory_starts(rng, 8)
    errs = []
    for sub in substeps:
        sim = make_backend("analytic", integrator=integrator, substeps=sub, task=Task(cart_friction="off"))
        ref = make_backend("analytic", integrator="rk4", substeps=ref_substeps, task=Task(cart_friction="off"))
        f = np.array([10.0, -10.0, 10.0])
        errs.append(max(np.max(np.abs(sim.rollout(s, f)[-1] - ref.rollout(s, f)[-1])) for s in starts))
    return np.array(errs)


def test_rk4_order_four():
    e = _one_decision_errors("rk4", [2, 4, 8], 64)
    orders = np.log2(e[:-1] / e[1:])
    assert np.all((orders > 3.5) & (orders < 4.5)), orders


def test_euler_order_one():
    # At h = 0.02 s the short pole's omega h = 0.24 is pre-asymptotic; from h = 0.005 on it is not.
    e = _one_decision_errors("euler", [4, 8, 16], 64)
    orders = np.log2(e[:-1] / e[1:])
    assert np.all((orders > 0.8) & (orders < 1.2)), orders


# ---------------------------------------------------------------- energy


def _energy_drift(sim, n: int = 1000) -> float:
    start = np.array([0.0, 0.0, 0.3, 0.0, -0.2, 0.0])
    traj = sim.rollout(start, np.zeros(n))
    e = energy(traj, FRICTIONLESS)
    scale = sum(m * PHYSICS.gravity * l for m, l in zip(PHYSICS.pole_masses, PHYSICS.pole_half_lengths, strict=True))
    return float(np.max(np.abs(e - e[0])) / scale)


def test_energy_rk4_bounded_by_order():
    d2 = _energy_drift(make_backend("analytic", task=Task(cart_friction="off"), params=FRICTIONLESS))
    d4 = _energy_drift(make_backend("analytic", substeps=4, task=Task(cart_friction="off"), params=FRICTIONLESS))
    # Measured 7.779e-7 (h = 0.01) and 2.43e-8 (h = 0.005) over 20 s; MuJoCo's RK4 gives 7.779e-7 to 8 digits
    # with its own round-off, so the value is set by truncation, not round-off: 1e-3 relative is ample.
    # One RK4 step of 0.02 s per decision gives 2.42e-5 (32x more).
    assert d2 == pytest.approx(7.779e-7, rel=1e-3)
    # O(h^4) global error, O(h^5) for this near-harmonic motion: halving h gives 32x (measured 32.0).
    assert 30 < d2 / d4 < 34


def test_energy_mujoco_rk4_matches_analytic():
    sim = make_backend("mujoco", task=Task(cart_friction="off"))
    sim.model.dof_damping[1:] = 0.0
    d = _energy_drift(sim)
    assert d == pytest.approx(7.779e-7, rel=1e-3)  # the analytic backend's figure (test above): the same scheme


def test_energy_semi_implicit_bounded_euler_grows():
    semi = _energy_drift(
        make_backend("analytic", integrator="semi-implicit", task=Task(cart_friction="off"), params=FRICTIONLESS)
    )
    eul = make_backend("analytic", integrator="euler", task=Task(cart_friction="off"), params=FRICTIONLESS)
    traj = eul.rollout(np.array([0.0, 0.0, 0.3, 0.0, -0.2, 0.0]), np.zeros(1000))
    e = energy(traj, FRICTIONLESS)
    off = Task(cart_friction="off")
    semi4 = _energy_drift(
        make_backend("analytic", integrator="semi-implicit", substeps=4, task=off, params=FRICTIONLESS)
    )
    # symplectic: a bounded O(h) oscillation of the energy, measured 0.0523 at h = 0.01 and 0.0252 at h = 0.005
    assert 0.04 < semi < 0.065 and 1.8 < semi / semi4 < 2.3
    assert e[-1] - e[0] > 0.1  # explicit Euler pumps energy in


def test_friction_dissipates():
    sim = make_backend("analytic")  # hinge and cart friction on
    traj = sim.rollout(np.array([0.0, 1.0, 0.3, 0.0, -0.2, 0.0]), np.zeros(500))
    e = energy(traj)
    assert np.all(np.diff(e) < 1e-9)  # RK4 error << friction loss per step here


# ---------------------------------------------------------------- hand-checkable values


def test_upright_push(ana_off):
    m1, m2 = PHYSICS.pole_masses
    l1, l2 = PHYSICS.pole_half_lengths
    xdd, t1dd, t2dd = ana_off.accelerations(np.zeros(6), np.array([10.0]))[0]
    want = 10.0 / (PHYSICS.cart_mass + m1 / 4 + m2 / 4)  # m_hat = m (1 - 3/4) at theta = 0
    assert xdd == pytest.approx(want, rel=1e-15)
    assert t1dd == pytest.approx(-3 / (4 * l1) * want, rel=1e-15)
    assert t2dd == pytest.approx(-3 / (4 * l2) * want, rel=1e-15)


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_gravity_sign(backend):
    sim = make_backend(backend, task=Task(cart_friction="off"))
    s = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    xdd, t1dd, _ = sim.accelerations(s, np.array([0.0]))[0]
    assert t1dd > 0  # falls toward +x
    assert xdd < 0  # and pushes the cart to -x
    traj = sim.rollout(s, np.zeros(10))
    assert traj[-1, 2] > 0.1 and traj[-1, 0] < 0


# ---------------------------------------------------------------- bad inputs


def test_bad_state_shape(analytic):
    with pytest.raises(PhysicsError, match=r"shape \(6,\) or \(N, 6\).*got shape \(5,\)"):
        analytic.accelerations(np.zeros(5), np.zeros(1))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_state(analytic, mujoco_backend, bad):
    s = np.zeros(6)
    s[3] = bad
    for sim in (analytic, mujoco_backend):
        with pytest.raises(PhysicsError, match=r"non-finite value at index \(0, 3\)"):
            sim.rollout(s, np.zeros(3))
        with pytest.raises(PhysicsError, match="starts has a non-finite"):
            sim.evaluate(constant_network(1), s[None], 10)


def test_non_finite_force(analytic, mujoco_backend):
    for sim in (analytic, mujoco_backend):
        with pytest.raises(PhysicsError, match="forces has a non-finite value at index 2"):
            sim.rollout(np.zeros(6), np.array([1.0, 2.0, np.nan]))


def test_force_count_mismatch(analytic):
    with pytest.raises(PhysicsError, match=r"forces must have shape \(2,\)"):
        analytic.accelerations(np.zeros((2, 6)), np.zeros(3))


def test_unknown_backend():
    with pytest.raises(PhysicsError, match="unknown backend 'bullet'"):
        make_backend("bullet")


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_unknown_integrator(backend):
    with pytest.raises(PhysicsError, match=f"unknown integrator 'leapfrog' for the {backend} backend"):
        make_backend(backend, integrator="leapfrog")


def test_euler_refused_by_mujoco():
    with pytest.raises(PhysicsError, match="no explicit Euler"):
        make_backend("mujoco", integrator="euler")


def test_bad_cart_friction():
    with pytest.raises(PhysicsError, match="cart_friction 'frictionloss' is not offered by the analytic backend"):
        make_backend("analytic", task=Task(cart_friction="frictionloss"))
    with pytest.raises(ValueError, match="task cart_friction must be one of"):
        Task(cart_friction="viscous")


def test_bad_max_steps(analytic):
    with pytest.raises(PhysicsError, match="positive integer"):
        analytic.evaluate(constant_network(1), np.zeros(6), 0)


# ---------------------------------------------------------------- closed loop


def test_constant_push_fails_fast_and_backends_agree(analytic, mujoco_backend):
    # Always +10 N: x_ddot ~ 9.7 m/s^2 tips both poles back (theta_ddot = -3/(4l) x_ddot), the
    # short pole (-146 rad/s^2) passes 0.628 rad after ~0.09 s: a handful of decisions.
    for sign in (1, -1):
        net = constant_network(sign)
        assert net.force(np.zeros(6)) == sign * TASK.force
        n_a = analytic.evaluate(net, np.zeros(6), 1000)
        n_m = mujoco_backend.evaluate(net, np.zeros(6), 1000)
        # theta2 ~ -73 t^2: -0.47 rad after decision 4 (t = 0.08 s), -0.73 after decision 5: 4 survive
        assert n_a[0] == 4
        assert n_a[0] == n_m[0]
        # the short pole is what fails
        states, _ = analytic.trajectory(net, np.zeros(6), 1000)
        assert abs(states[-1, 4]) > TASK.angle_limit


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_evaluate_matches_trajectory(backend):
    sim = make_backend(backend)
    rng = np.random.default_rng(6)
    w = lqr_weights((1, 1, 10, 1, 10, 1), 0.1)
    for k in range(4):
        net = Network(
            6,
            np.array([1]),
            np.array([6]),
            np.arange(6)[None, :],
            (w * np.exp(rng.normal(0, 0.7, 6)))[None],
            np.array([6]),
        )
        start = np.array([0.0, 0.0, 0.07 * k, 0.0, 0.0, 0.0])
        n = int(sim.evaluate(net, start[None], 300)[0])
        states, forces = sim.trajectory(net, start, 300)
        # evaluate counts decisions survived; trajectory also records the failing decision
        # and its (failed) state, so it is one longer whenever the run ends in failure.
        failed_at_end = n < 300
        assert len(states) - 1 == len(forces) == n + failed_at_end
        assert not np.any(np.abs(states[: n + 1, [2, 4]]) > TASK.angle_limit)
        if failed_at_end:
            last = states[-1]
            assert abs(last[0]) > TASK.track_limit or np.any(np.abs(last[[2, 4]]) > TASK.angle_limit)
        # the forces are the network's decisions on the recorded states
        assert all(net.force(states[t]) == forces[t] for t in range(0, n, 17))


def test_lqr_controller_balances_on_both_backends():
    w = lqr_weights((1, 1, 10, 1, 10, 1), 0.1)
    net = Network(6, np.array([1]), np.array([6]), np.arange(6)[None, :], w[None], np.array([6]))
    starts = np.array([np.zeros(6), [0.0, 0.0, 0.07, 0.0, 0.0, 0.0]])
    for backend in ("analytic", "mujoco"):
        assert np.all(make_backend(backend).evaluate(net, starts, 2000) == 2000)


def test_failure_at_start_counts_zero(analytic, mujoco_backend):
    start = np.array([0.0, 0.0, math.radians(40), 0.0, 0.0, 0.0])
    for sim in (analytic, mujoco_backend):
        assert sim.evaluate(constant_network(1), start[None], 10)[0] == 0
        states, forces = sim.trajectory(constant_network(1), start, 10)
        assert len(states) == 1 and len(forces) == 0


# MuJoCo resets the state to rest when it meets a bad number (beyond 1e10, inf, NaN in qpos,
# qvel or qacc) and only prints a warning; the backend must not report the reset run as survival.
# MuJoCo also appends each warning to MUJOCO_LOG.TXT in the working directory: these tests run in a tmp dir.
@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def huge_velocity_start() -> np.ndarray:
    s = np.zeros(6)
    s[1] = 1e200  # finite, so check_states accepts it; MuJoCo's limit is 1e10
    return s


def test_mujoco_warning_fails_the_episode(analytic, mujoco_backend, in_tmp):
    starts = np.vstack([np.zeros(6), huge_velocity_start(), np.zeros(6)])
    # Before the check: [3, 3, 3] (reset to rest, then "balanced"). The analytic backend
    # overflows to a non-finite state and fails at once; the MuJoCo episode now fails there too,
    # and the warning of one start does not leak into the next.
    assert analytic.evaluate(constant_network(1), starts, 3).tolist() == [3, 0, 3]
    assert mujoco_backend.evaluate(constant_network(1), starts, 3).tolist() == [3, 0, 3]
    episode, phys = mujoco_backend.kernel()
    ctrl, net = mujoco_backend.task.control(), constant_network(1).arrays()
    assert episode(phys, ctrl, net, huge_velocity_start(), 3) == 0  # the compiled callers' entry point
    assert episode(phys, ctrl, net, np.zeros(6), 3) == 3


@pytest.mark.parametrize("force", [9e9, 1e12])
def test_mujoco_warning_on_a_huge_force_fails_both_backends(force, in_tmp):
    # 9e9 N: the long pole's theta_ddot = -1.46 F/N ~ -1.3e10 is beyond MuJoCo's 1e10 (bad qacc: reset
    # to rest); 1e12 N is itself a bad ctrl (MuJoCo applies 0 N). Either way the first decision fails.
    task = make_task("paper", force_magnitude=force)
    for name in ("analytic", "mujoco"):
        assert make_backend(name, task=task).evaluate(constant_network(1), np.zeros((1, 6)), 10)[0] == 0


def test_mujoco_warning_raises_in_rollout_trajectory_and_accelerations(mujoco_backend, in_tmp):
    with pytest.raises(PhysicsError, match=r"MuJoCo warned on decision 0 of the rollout: mjWARN_BADQVEL"):
        mujoco_backend.rollout(huge_velocity_start(), np.zeros(3))
    forces = np.array([10.0, -10.0, 10.0, 9e9, 10.0])
    with pytest.raises(PhysicsError, match=r"on decision 3 of the rollout: mjWARN_BADQACC.*resets the state"):
        mujoco_backend.rollout(np.zeros(6), forces)
    forces[3] = 1e12
    with pytest.raises(PhysicsError, match=r"on decision 3 of the rollout: mjWARN_BADCTRL.*applies no force"):
        mujoco_backend.rollout(np.zeros(6), forces)
    with pytest.raises(PhysicsError, match=r"on decision 0 of the trajectory: mjWARN_BADQVEL"):
        mujoco_backend.trajectory(constant_network(1), huge_velocity_start(), 10)
    states = np.vstack([np.zeros(6), huge_velocity_start()])
    with pytest.raises(PhysicsError, match=r"at state 1: mjWARN_BADQVEL"):
        mujoco_backend.accelerations(states, np.zeros(2))
    big_x = np.zeros((1, 6))
    big_x[0, 0] = 1e11
    with pytest.raises(PhysicsError, match=r"at state 0: mjWARN_BADQPOS"):
        mujoco_backend.accelerations(big_x, np.zeros(1))
    # and a good call afterwards is unaffected
    assert len(mujoco_backend.rollout(np.zeros(6), np.zeros(3))) == 4


def test_rk4_coulomb_agrees():
    """Coulomb friction is re-evaluated at every RK4 stage on both backends (MuJoCo: the passive callback).

    Where x_dot passes through zero inside a step a round-off difference in a stage velocity can flip
    sgn (a 2 mu_c jump), so the bound is the friction-off one times a small margin, 1e-9 over 100 decisions.
    """
    rng = np.random.default_rng(7)
    ana, mj = make_backend("analytic"), make_backend("mujoco")  # both default to Coulomb
    worst = 0.0
    for _ in range(20):
        s = rng.uniform(-0.3, 0.3, 6)
        f = rng.choice([-10.0, 10.0], 100)
        worst = max(worst, float(np.max(np.abs(ana.rollout(s, f) - mj.rollout(s, f)))))
    assert worst < 1e-9


def test_coulomb_callback_touches_only_its_own_data():
    rng = np.random.default_rng(8)
    s, f = rng.normal(size=(200, 6)), rng.uniform(-10, 10, 200)
    alive = make_backend("mujoco", task=Task(cart_friction="coulomb"))  # installs the global callback
    off = make_backend("mujoco", task=Task(cart_friction="off")).accelerations(s, f)
    np.testing.assert_allclose(
        off, make_backend("analytic", task=Task(cart_friction="off")).accelerations(s, f), atol=1e-11
    )
    assert np.max(np.abs(alive.accelerations(s, f) - off)) > 1e-4  # and the Coulomb one does see friction


def test_replaced_passive_callback_is_refused():
    import mujoco

    from cgpann.physics import PhysicsError

    sim = make_backend("mujoco")
    mujoco.set_mjcb_passive(lambda m, d: None)
    try:
        with pytest.raises(PhysicsError, match="passive callback"):
            sim.rollout(np.zeros(6), np.ones(3))
    finally:
        mujoco.set_mjcb_passive(None)
    sim.rollout(np.zeros(6), np.ones(3))  # re-installed on the next call


DECISION_CONFIGS = [
    ("analytic", "rk4", "coulomb"),
    ("analytic", "euler", "off"),
    ("analytic", "semi-implicit", "coulomb"),
    ("mujoco", "rk4", "coulomb"),
    ("mujoco", "semi-implicit", "off"),
    ("mujoco", "rk4", "frictionloss"),
]


@pytest.mark.parametrize("backend,integrator,friction", DECISION_CONFIGS)
def test_single_decisions_reproduce_rollout(backend, integrator, friction):
    """Backend.decision, one call per decision (restart at the first), gives rollout's states bit for bit."""
    sim = make_backend(backend, integrator=integrator, task=Task(cart_friction=friction, angle_limit=0.3))
    rng = np.random.default_rng(21)
    s0 = np.array([0.3, 0.1, 0.05, 0.0, -0.04, 0.2])
    forces = rng.choice([-10.0, 10.0], 120)
    ref = sim.rollout(s0, forces)
    out = np.empty_like(ref)
    out[0] = s0
    fails = [sim.decision(out[t], float(forces[t]), out[t + 1], restart=t == 0) for t in range(len(forces))]
    np.testing.assert_array_equal(out, ref)
    rule = (np.abs(ref[1:, 0]) > 2.4) | (np.abs(ref[1:, 2]) > 0.3) | (np.abs(ref[1:, 4]) > 0.3)
    assert fails == rule.tolist() and any(fails)  # the task's failure rule, its own angle limit
    s = s0.copy()  # in place (out is state), as the Gymnasium env calls it
    for t in range(len(forces)):
        sim.decision(s, float(forces[t]), s, restart=t == 0)
    np.testing.assert_array_equal(s, ref[-1])


def test_mujoco_decision_resumes_after_other_work(mujoco_backend, analytic):
    """Another call on the same MuJoCo data between decisions does not change the next decision."""
    rng = np.random.default_rng(22)
    s0 = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    forces = rng.choice([-10.0, 10.0], 60)
    ref = mujoco_backend.rollout(s0, forces)
    s = s0.copy()
    net = Network(
        n_inputs=6,
        functions=np.array([1]),
        fan_in=np.array([6]),
        sources=np.arange(6)[None, :],
        weights=lqr_weights((1, 1, 10, 1, 10, 1), 0.1)[None, :],
        outputs=np.array([6]),
    )
    for t in range(len(forces)):
        mujoco_backend.decision(s, float(forces[t]), s, restart=t == 0)
        if t % 7 == 3:
            mujoco_backend.evaluate(net, rng.uniform(-0.1, 0.1, (2, 6)), 50)  # moves the data elsewhere
        np.testing.assert_array_equal(s, ref[t + 1])
    assert not analytic.decision(np.zeros(6), 0.0, np.empty(6))  # the equilibrium stays inside the limits


def test_decision_fails_where_mujoco_warns(mujoco_backend, analytic, in_tmp):
    out = np.empty(6)
    assert mujoco_backend.decision(huge_velocity_start(), 0.0, out, restart=True) and np.isnan(out).all()
    assert analytic.decision(huge_velocity_start(), 0.0, out)  # x overflows past the track at once
    s = np.zeros(6)
    assert not mujoco_backend.decision(s, 10.0, s, restart=True)  # the next episode starts clean
    np.testing.assert_array_equal(s, mujoco_backend.rollout(np.zeros(6), np.array([10.0]))[1])
    assert mujoco_backend.decision(s, 9e9, s) and np.isnan(s).all()  # a warning mid-episode


def test_compiled_sigmoid_is_the_two_branch_form_bit_for_bit():
    """apply_function's one-exp sigmoid equals 1/(1+exp(-z)) for z >= 0 and exp(z)/(1+exp(z)) below, bit for bit.

    (A NaN input gives NaN in both; only the NaN's sign bit may differ, which no comparison sees.)
    """
    import math

    import numba

    from cgpann.functions import SIGMOID, apply_function

    @numba.njit
    def both(z):
        a, b = np.empty(z.shape[0]), np.empty(z.shape[0])
        for i in range(z.shape[0]):
            a[i] = apply_function(SIGMOID, z[i])
            b[i] = 1.0 / (1.0 + math.exp(-z[i])) if z[i] >= 0.0 else math.exp(z[i]) / (1.0 + math.exp(z[i]))
        return a, b

    rng = np.random.default_rng(0)
    z = np.concatenate(
        [
            rng.normal(0.0, 5.0, 100_000),
            np.linspace(-800.0, 800.0, 10_001),
            [0.0, -0.0, 5e-324, -5e-324, np.inf, -np.inf],
        ]
    )
    a, b = both(z)
    assert np.array_equal(a.view(np.int64), b.view(np.int64))
    assert np.isnan(both(np.array([np.nan]))[0][0])
