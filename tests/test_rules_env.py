"""The Gymnasium env's episode-end rules, worked out by hand from the physics.

A constant +10 N push from the zero start: x_ddot = F / (M + sum m_i / 4) = 9.73 m/s^2
tips the short pole back at theta2_ddot = -3 / (4 l2) x_ddot = -146 rad/s^2, so
theta2 = -73 t^2 passes the 0.628 rad limit between t = 0.08 s (-0.47 rad, decision 4)
and t = 0.10 s (-0.73 rad, decision 5): four decisions survive, the fifth fails. So

- with the goal past 5: steps 1-4 give reward 1, neither flag; step 5 gives reward 0,
  ``terminated and not truncated``;
- with goal 5: the failing decision is exactly the goal decision: still
  ``terminated and not truncated`` (the goal needs 5 survived decisions);
- with goal 4: step 4 survives and reaches the goal: ``truncated and not terminated``.
"""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import cgpann.envs  # noqa: E402,F401  (registers the ids)
from cgpann.network import Network  # noqa: E402
from cgpann.physics import make_backend  # noqa: E402

PUSH = 1  # Discrete(2): 1 pushes +F


def episode(backend: str, goal: int) -> list[tuple[float, bool, bool]]:
    """(reward, terminated, truncated) of every step of a constant-push episode from the zero start."""
    env = gym.make("cgpann/DoublePole-v0", backend=backend, goal=goal)
    env.reset(seed=0, options={"start": "zero"})
    steps = []
    while True:
        _, reward, terminated, truncated, _ = env.step(PUSH)
        steps.append((float(reward), bool(terminated), bool(truncated)))
        if terminated or truncated:
            env.close()
            return steps


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_failure_terminates_and_does_not_truncate(backend):
    assert episode(backend, 1000) == [(1.0, False, False)] * 4 + [(0.0, True, False)]


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_failure_on_exactly_the_goal_decision_terminates_and_does_not_truncate(backend):
    assert episode(backend, 5) == [(1.0, False, False)] * 4 + [(0.0, True, False)]


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_the_goal_truncates_and_does_not_terminate(backend):
    assert episode(backend, 4) == [(1.0, False, False)] * 3 + [(1.0, False, True)]
    assert episode(backend, 1) == [(1.0, False, True)]


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_the_return_is_the_count_evaluate_gives(backend):
    push = Network(6, np.array([1]), np.array([1]), np.zeros((1, 1), np.int64), np.zeros((1, 1)), np.array([6]))
    assert make_backend(backend).evaluate(push, np.zeros(6), 1000)[0] == 4
    assert sum(r for r, _, _ in episode(backend, 1000)) == 4


def test_stepping_after_the_end_is_refused():
    env = gym.make("cgpann/DoublePole-v0", goal=2)
    env.reset(seed=0, options={"start": "zero"})
    env.step(PUSH)
    assert env.step(PUSH)[3]
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(PUSH)


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_every_episode_of_one_env_is_the_backends_rollout_bit_for_bit(backend):
    # A reset starts afresh (MuJoCo resets its data at the first decision): the second and third episodes of
    # one env give the same states as the first, and as Backend.rollout of the same forces.
    rng = np.random.default_rng(2)
    actions = rng.integers(0, 2, 30)
    forces = np.where(actions == 1, 10.0, -10.0)
    start = np.array([0.1, 0.2, 0.02, -0.1, -0.01, 0.3])
    expected = make_backend(backend).rollout(start, forces)
    env = gym.make("cgpann/DoublePole-v0", backend=backend, goal=1000)
    for _ in range(3):
        obs, _ = env.reset(seed=0, options={"start": start})
        states = [obs]
        for a in actions:
            obs, _, terminated, truncated, _ = env.step(int(a))
            states.append(obs)
            if terminated or truncated:
                break
        assert np.array_equal(np.array(states), expected[: len(states)])
    env.close()
