"""Physics rules derived on their own, on both backends: symmetry, rest, momentum, the integrator, friction.

Each check follows from the equations (or the task's failure rule), not from earlier output:

- mirror symmetry: the equations are odd under (state, force) -> (-state, -force) (sin and
  sgn odd, cos even) and IEEE arithmetic is exact under negation, so a rollout of the
  mirrored problem is the negated rollout bit for bit, with Coulomb friction on;
- rest: at the zero state with F = 0 every term vanishes (sgn(0) = 0), so the cart stays at
  exactly zero;
- momentum: with cart friction off and F = 0 no external horizontal force acts (hinge
  friction is internal), so the horizontal momentum is conserved up to the integrator's
  truncation error;
- the integrator: one decision is two classic RK4 steps of 0.01 s of the backend's own
  accelerations;
- friction agreement from the zero and canonical starts (x_dot = 0 at the first stage).
"""

from __future__ import annotations

import numpy as np
import pytest

from cgpann.network import Network
from cgpann.params import PHYSICS, TASK
from cgpann.physics import make_backend
from cgpann.starts import CANONICAL, ZERO
from cgpann.task import Task

BACKENDS = ["analytic", "mujoco"]


@pytest.fixture(scope="module")
def forces() -> np.ndarray:
    rng = np.random.default_rng(27)
    return np.where(rng.random(200) < 0.5, -TASK.force, TASK.force)


@pytest.fixture(scope="module", params=BACKENDS)
def coulomb(request):
    return make_backend(request.param, task=Task(cart_friction="coulomb"))


def horizontal_momentum(states: np.ndarray) -> np.ndarray:
    """M x_dot + sum m_i (x_dot + l_i cos(theta_i) theta_dot_i): the centre-of-mass velocity times the total mass."""
    p = PHYSICS
    out = p.cart_mass * states[:, 1]
    for i, (th, thd) in enumerate(((states[:, 2], states[:, 3]), (states[:, 4], states[:, 5]))):
        out = out + p.pole_masses[i] * (states[:, 1] + p.pole_half_lengths[i] * np.cos(th) * thd)
    return out


# ---------------------------------------------------------------- mirror symmetry and rest


@pytest.mark.parametrize(
    "start",
    [np.array([0.3, -0.4, 0.05, 0.2, -0.03, -0.6]), ZERO, CANONICAL],
    ids=["moving", "zero", "canonical"],
)
def test_mirror_symmetry_bit_for_bit_with_coulomb_friction(coulomb, forces, start):
    a = coulomb.rollout(start, forces)
    b = coulomb.rollout(-start, -forces)
    assert np.array_equal(b, -a)  # exact: every operation commutes with negation


def test_rest_stays_exactly_at_rest_with_coulomb_friction(coulomb):
    states = coulomb.rollout(ZERO, np.zeros(100))
    assert np.array_equal(states, np.zeros((101, 6)))  # sgn(0) = 0: no friction force on a cart at rest


def test_a_force_from_rest_moves_the_cart_in_its_direction(coulomb):
    # From rest x_ddot = (F - mu_c sgn(0)) / (M + sum m_hat_i) > 0 for F = +10 N: after one decision x_dot > 0.
    s = coulomb.rollout(ZERO, np.array([TASK.force]))[1]
    m_hat = sum(m * (1 - 0.75) for m in PHYSICS.pole_masses)  # cos(0) = 1
    expected = TASK.force / (PHYSICS.cart_mass + m_hat) * TASK.decision_interval  # constant to first order
    assert s[1] == pytest.approx(expected, rel=0.05)  # the poles tip within 0.02 s: a few percent


# ---------------------------------------------------------------- momentum


@pytest.mark.parametrize("backend", BACKENDS)
def test_momentum_conserved_without_cart_friction_and_force(backend):
    # RK4's global error is O(h^4): at h = 0.01 the drift over 20 s measured 4.14e-7 kg m/s on both
    # backends (the same numbers to 8 digits), 1.61e-8 at h = 0.005 (ratio 25.8, between 2^4 and 2^5).
    # The bound 1e-6 is 2.4x the measured value; one RK4 step of 0.02 s per decision would give >= 16x more.
    start = np.array([0.0, 0.0, 0.3, 0.0, -0.2, 0.0])
    p2 = horizontal_momentum(make_backend(backend, task=Task(cart_friction="off")).rollout(start, np.zeros(1000)))
    sim4 = make_backend(backend, task=Task(cart_friction="off"), substeps=4)
    p4 = horizontal_momentum(sim4.rollout(start, np.zeros(1000)))
    d2, d4 = np.abs(p2 - p2[0]).max(), np.abs(p4 - p4[0]).max()
    assert p2[0] == 0.0
    assert d2 < 1e-6
    assert 16 < d2 / d4 < 32  # fourth-order method (fifth for this near-harmonic motion)


@pytest.mark.parametrize("backend", BACKENDS)
def test_momentum_changes_by_the_applied_impulse(backend, forces):
    # Without cart friction the only horizontal external force is F: P(T) - P(0) = sum F dt exactly up to the
    # integrator's error (same 1e-6 argument as above; the impulse is O(10) N s, so this is 1e-7 relative).
    sim = make_backend(backend, task=Task(cart_friction="off"))
    states = sim.rollout(ZERO, forces[:20])
    p = horizontal_momentum(states)
    impulse = np.concatenate([[0.0], np.cumsum(forces[:20]) * TASK.decision_interval])
    assert np.abs(p - impulse).max() < 1e-6


# ---------------------------------------------------------------- the integrator


def rk4_decision(sim, s: np.ndarray, force: float, steps: int = 2) -> np.ndarray:
    """One decision as ``steps`` classic RK4 steps of the backend's own accelerations (written out here)."""
    h = TASK.decision_interval / steps

    def f(y):
        a = sim.accelerations(y[None, :], np.array([force]))[0]
        return np.array([y[1], a[0], y[3], a[1], y[5], a[2]])

    y = s.astype(np.float64)
    for _ in range(steps):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@pytest.mark.parametrize("backend", BACKENDS)
def test_default_decision_is_two_rk4_steps_of_ten_ms(backend, forces):
    # The canonical scheme: two RK4 steps of 0.01 s per 0.02 s decision. Summation order differs from the
    # compiled code, so agreement is to round-off (~1e-16 per step); one RK4 step of 0.02 s differs from two
    # by the local truncation error, measured ~1e-7 here: nine orders apart.
    sim = make_backend(backend)
    rng = np.random.default_rng(5)
    for _ in range(5):
        s = np.array(
            [
                rng.uniform(-1, 1),
                rng.uniform(-1, 1),
                rng.uniform(-0.3, 0.3),
                rng.uniform(-1, 1),
                rng.uniform(-0.3, 0.3),
                rng.uniform(-1, 1),
            ]
        )
        f = float(forces[0])
        got = sim.rollout(s, np.array([f]))[1]
        assert np.abs(got - rk4_decision(sim, s, f, 2)).max() < 1e-13
        assert np.abs(got - rk4_decision(sim, s, f, 1)).max() > 1e-9


# ---------------------------------------------------------------- friction agreement from rest


@pytest.mark.parametrize("start", [ZERO, CANONICAL], ids=["zero", "canonical"])
def test_coulomb_backends_agree_from_rest(start, forces):
    # Both apply -mu_c sgn(x_dot) at every RK4 stage, with sgn(0) = 0 at the first one. Round-off alone
    # separates them: it starts at ~100 eps and grows at most at the upright short pole's rate (12.1/s), so
    # 100 eps e^(12.1 n dt) bounds it after n decisions (measured: 2.8e-17 / 4.4e-16 after 1, 5.3e-15 /
    # 3.6e-15 after 10, below the bound's 2.8e-14 and 2.5e-13). A friction law that differed at x_dot = 0
    # would differ by mu_c dt / M ~ 1e-5 after the first decision.
    a = make_backend("analytic", task=Task(cart_friction="coulomb"))
    m = make_backend("mujoco", task=Task(cart_friction="coulomb"))
    for n in (1, 2, 5, 10):
        bound = 100 * np.finfo(float).eps * np.exp(12.1 * n * TASK.decision_interval)
        assert np.abs(a.rollout(start, forces[:n]) - m.rollout(start, forces[:n])).max() < bound
    assert np.abs(a.rollout(start, np.zeros(10)) - m.rollout(start, np.zeros(10))).max() < 1e-15


# ---------------------------------------------------------------- the failure rule


def constant_push() -> Network:
    """Always +F: node tanh(0 * x) = 0 >= 0."""
    return Network(6, np.array([1]), np.array([1]), np.zeros((1, 1), np.int64), np.zeros((1, 1)), np.array([6]))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("index", [0, 2, 4], ids=["x", "theta1", "theta2"])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["plus", "minus"])
def test_a_start_past_any_limit_survives_nothing(backend, index, sign):
    sim = make_backend(backend)
    limit = TASK.track_limit if index == 0 else TASK.angle_limit
    s = np.zeros(6)
    s[index] = sign * limit * 1.001
    assert sim.evaluate(constant_push(), s, 10)[0] == 0
    s[index] = 0.5 * sign * limit  # well inside: one decision moves theta by at most 0.03 rad, x by 2 mm
    assert sim.evaluate(constant_push(), s, 1)[0] == 1
