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


# ---------------------------------------------------------------- the reset contract and what a step reports


def test_reset_takes_its_seed_and_options_by_keyword_only():
    # Gymnasium's Env.reset(self, *, seed=None, options=None): a positional argument is a TypeError.
    env = gym.make("cgpann/DoublePole-v0")
    with pytest.raises(TypeError):
        env.unwrapped.reset(0)
    env.close()


def test_reset_and_step_report_the_decisions_survived_and_a_failure_only_on_the_failing_step():
    # The constant push (module docstring): decisions 1-4 survive, the fifth fails past the short pole's
    # limit only (theta2 = -0.73 rad; theta1 = -3 / (4 l1) x_ddot t^2 / 2 = -0.073 rad; x = 0.049 m).
    env = gym.make("cgpann/DoublePole-v0", goal=1000)
    _, info = env.reset(seed=0, options={"start": "zero"})
    assert info == {"decisions": 0} and env.unwrapped.decisions == 0
    infos = [env.step(PUSH)[4] for _ in range(5)]
    assert [i["decisions"] for i in infos] == [1, 2, 3, 4, 4]
    assert ["failure" in i for i in infos] == [False] * 4 + [True]
    assert infos[4]["failure"] == ("short pole",)
    env.close()


def test_an_episode_after_a_reset_is_a_fresh_envs_even_after_mujoco_warned():
    # A reset starts a new episode: what the last one did must not reach it. A start with theta1_dot = 1e11 rad/s
    # (within the limits, which bound x and the angles) makes MuJoCo warn at the first decision (a huge qvel): it
    # fails, and MuJoCo resets its data to qpos = qvel = 0. The next episode from the zero start must be a fresh
    # env's: the constant push survives four decisions and fails the fifth (module docstring).
    fresh = episode("mujoco", 1000)
    assert fresh == [(1.0, False, False)] * 4 + [(0.0, True, False)]
    env = gym.make("cgpann/DoublePole-v0", backend="mujoco", goal=1000)
    env.reset(seed=0, options={"start": np.array([0.0, 0.0, 0.0, 1e11, 0.0, 0.0])})
    with pytest.warns(UserWarning):  # Gymnasium's checker: the NaN observation is outside the space
        obs, reward, terminated, truncated, info = env.step(PUSH)
    assert np.all(np.isnan(obs)) and (reward, terminated, truncated) == (0.0, True, False)
    assert info["failure"] == ("not finite",)
    env.reset(seed=0, options={"start": "zero"})
    steps = []
    while not steps or not (steps[-1][1] or steps[-1][2]):
        _, reward, terminated, truncated, _ = env.step(PUSH)
        steps.append((float(reward), bool(terminated), bool(truncated)))
    assert steps == fresh
    env.close()


def test_a_recording_env_logs_each_episode_once_under_its_number(tmp_path):
    # Episodes 0 and 1: the constant push +F and -F from the zero start, 5 decisions each (the fifth fails; -F
    # by mirror symmetry), so 6 states and 5 forces; episode 2: two decisions, then close() logs it too.
    pytest.importorskip("rerun")  # the recording is an optional extra
    rrd = pytest.importorskip("tests.rrd")
    path = tmp_path / "episodes.rrd"
    env = gym.make("cgpann/DoublePole-v0", goal=1000, rerun=str(path))
    for action in (1, 0):
        env.reset(seed=0, options={"start": "zero"})
        while not any(env.step(action)[2:4]):
            pass
    env.reset(seed=0, options={"start": "zero"})
    env.step(1)
    env.step(1)
    env.close()
    data = rrd.read_rrd(path)
    episodes = sorted({p.split("/")[2] for p in data if p.startswith("/episodes/")})
    assert episodes == ["0", "1", "2"]
    for k, force, n in ((0, 10.0, 5), (1, -10.0, 5), (2, 10.0, 2)):
        steps, x = rrd.read_scalars(data[f"/episodes/{k}/trajectory/x"])
        assert np.array_equal(steps, np.arange(n + 1)) and x[0] == 0.0
        _, forces = rrd.read_scalars(data[f"/episodes/{k}/trajectory/force"])
        assert np.array_equal(forces, np.full(n, force))
