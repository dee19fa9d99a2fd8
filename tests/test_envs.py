"""The Gymnasium env: API conformance, the decisions Backend.evaluate counts, bad input, rendering, Rerun."""

from __future__ import annotations

import functools
import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium import spaces  # noqa: E402
from gymnasium.error import ResetNeeded  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from analysis.crossval import REFERENCE_LQR, linearization, lqr_weights  # noqa: E402
from cgpann import envs, recording  # noqa: E402
from cgpann.functions import TANH  # noqa: E402
from cgpann.genome import Genome, GenomeSpec  # noqa: E402
from cgpann.params import TASK  # noqa: E402
from cgpann.physics import PhysicsError  # noqa: E402
from cgpann.starts import CANONICAL, RANDOM_THETA, RANDOM_X, random_start  # noqa: E402
from cgpann.task import TaskError, make_task, task_of_champion  # noqa: E402
from tests import rrd as readers  # noqa: E402

BACKENDS = ("analytic", "mujoco")
IDS = tuple(envs.ENV_IDS.values())
BANG, CONT = envs.ENV_IDS["bang-bang"], envs.ENV_IDS["continuous"]


@functools.cache
def gl_problem() -> str | None:
    """Why MuJoCo cannot render in this process (no OpenGL backend), or None if it can."""
    try:
        import mujoco

        from cgpann.physics.model import load_model

        mujoco.Renderer(load_model(), 36, 64).close()
    except Exception as err:
        return f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: {type(err).__name__}: {err}"
    return None


def needs_gl():
    if gl_problem() is not None:
        pytest.skip(f"no OpenGL backend for MuJoCo here ({gl_problem()})")


def lqr_genome(task) -> Genome:
    """A CGPANN genome implementing a linear (LQR) controller for the task: a stand-in champion.

    paper (bang-bang, raw inputs): one tanh node with the sign of lqr_a's design. canonical
    (continuous, scaled inputs + bias): the discrete LQR force -K s / F as u, computed as
    tanh(c tanh(w s / c)) ~ tanh(w s) so that every weight fits in [-1, 1].
    """
    n_in = task.n_inputs
    if task.force == "bang-bang":
        w, c = lqr_weights(*REFERENCE_LQR["lqr_a"]), 1
    else:
        a, b = linearization()
        ad, bd = np.eye(6) + a * TASK.decision_interval, b * TASK.decision_interval
        q, r = np.eye(6), np.array([[1.0]])
        p = q.copy()
        for _ in range(5000):
            k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
            p = q + ad.T @ p @ (ad - bd @ k)
        w = (-k[0][[0, 1, 2, 4, 3, 5]] / task.force_magnitude) / task.input_scales()
        c = math.ceil(np.abs(w).max())
    spec = GenomeSpec(rows=1, cols=2, arity=6, outputs=1, n_inputs=n_in)
    conn = np.array([np.arange(6), np.full(6, n_in)], dtype=np.int64)
    weights = np.array([w / c, np.ones(6)])
    switches = np.array([np.ones(6, bool), np.arange(6) < c])
    out = n_in + (0 if c == 1 else 1)
    return Genome(spec, conn, weights, switches, np.array([TANH, TANH]), np.array([out]))


def saved_champion(tmp_path, preset: str) -> Genome:
    """The stand-in champion for a preset task, saved as a champion file and loaded back."""
    task = make_task(preset)
    g = lqr_genome(task)
    start = CANONICAL if task.init == "canonical" else np.zeros(6)
    g.meta = {"task": task.as_dict(), "start_state": [float(v) for v in start], "fitness": None}
    path = tmp_path / f"{preset}.json"
    g.save(path)
    return Genome.load(path)


def run_episode(env, act, start) -> tuple[np.ndarray, float, bool, bool]:
    """Drive env from start with act(obs) until the episode ends: (observations, return, terminated, truncated)."""
    obs, _ = env.reset(options={"start": start})
    seen, total = [obs], 0.0
    while True:
        obs, r, term, trunc, _ = env.step(act(obs))
        seen.append(obs)
        total += r
        if term or trunc:
            return np.array(seen), total, term, trunc


# --- the API -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id, backend):
    env = gym.make(env_id, backend=backend)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=gl_problem() is not None)
    # no remarks: the velocity bounds are finite (the dtype's largest value, as CartPole-v1's)
    assert not caught, [str(w.message) for w in caught]
    env.close()


@pytest.mark.parametrize(
    "options",
    [{"task": "canonical", "angle_limit": None}, {"init": "random", "init_draw": "evaluation", "cart_friction": "off"}],
)
def test_check_env_other_tasks(options):
    env = gym.make(CONT, backend="mujoco", **options)
    check_env(env.unwrapped, skip_render_check=True)


def test_spaces_and_registration():
    env = gym.make(BANG)
    assert env.action_space == spaces.Discrete(2)
    obs_space = env.observation_space
    assert obs_space.dtype == np.float64 and obs_space.shape == (6,)
    t, big = TASK, np.finfo(np.float64).max
    a = 2 * t.angle_limit
    np.testing.assert_array_equal(obs_space.high, [2 * t.track_limit, big, a, big, a, big])
    np.testing.assert_array_equal(obs_space.low, -obs_space.high)
    assert env.spec.max_episode_steps == TASK.goal and env.spec.kwargs["id_options"] == {"force": "bang-bang"}
    cont = gym.make(CONT, angle_limit=None)
    assert cont.action_space == spaces.Box(-1.0, 1.0, (1,), np.float64)
    assert (cont.observation_space.high[[2, 4]] == big).all()  # no angle limit: angles as the velocities
    assert cont.unwrapped.task.force == "continuous" and cont.unwrapped.task.angle_limit is None
    as_dict = gym.make(CONT, task=make_task("canonical", goal=500).as_dict()).unwrapped.task  # a champion's task
    assert as_dict == make_task("canonical", goal=500)
    # the module:id form imports the registering module itself
    assert gym.make(f"cgpann.envs:{BANG}").unwrapped.task == make_task("paper")


@pytest.mark.parametrize("backend", BACKENDS)
def test_observations_stay_in_bounds_and_reward_counts_survived_decisions(backend):
    env = gym.make(BANG, backend=backend)
    env.action_space.seed(0)
    u = env.unwrapped
    for seed in range(6):
        obs, _ = env.reset(seed=seed, options={"start": "random"})
        rewards, obs_list, term = [], [obs], False
        while not term:
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            rewards.append(r)
            obs_list.append(obs)
        states = np.array(obs_list)
        assert all(s in env.observation_space for s in states)  # the failing state too
        inside = (np.abs(states[:, 0]) <= TASK.track_limit) & (np.abs(states[:, [2, 4]]) <= TASK.angle_limit).all(1)
        assert inside[:-1].all() and not inside[-1]  # ends exactly at the first state past a limit
        assert rewards == [1.0] * (len(rewards) - 1) + [0.0] and u.decisions == len(rewards) - 1


# --- the same decisions as Backend.evaluate ----------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("preset", ["paper", "canonical"])
def test_champion_survives_what_evaluate_gives(tmp_path, preset, backend):
    champ = saved_champion(tmp_path, preset)
    task, net = task_of_champion(champ.meta), champ.network()
    start = np.array(champ.meta["start_state"])
    env = gym.make(envs.ENV_IDS[task.force], backend=backend, task=task)
    sim = env.unwrapped.backend
    counted = int(sim.evaluate(net, start[None])[0])
    assert counted == task.goal  # the design balances for the whole goal
    seen, total, term, trunc = run_episode(env, env.unwrapped.policy(net), start)
    print(f"\n{preset} {backend}: env {total:.0f} decisions, evaluate {counted}")
    assert total == counted and trunc and not term and len(seen) == task.goal + 1
    np.testing.assert_array_equal(seen, sim.trajectory(net, start)[0])  # the same states, bit for bit
    # from random starts of the paper's range (most fail), on a shorter goal
    short = gym.make(envs.ENV_IDS[task.force], backend=backend, task=task, goal=3000)
    rng = np.random.default_rng(11)
    ends = []
    for s in [random_start(rng) for _ in range(8)]:
        seen, total, term, trunc = run_episode(short, short.unwrapped.policy(net), s)
        counted = int(sim.evaluate(net, s[None], 3000)[0])
        assert total == counted and len(seen) - 1 == (counted + 1 if term else 3000)
        np.testing.assert_array_equal(seen, sim.trajectory(net, s, 3000)[0])
        ends.append(term)
    assert any(ends)  # the failure path was exercised


@pytest.mark.parametrize("backend", BACKENDS)
def test_absurd_start_fails_at_once_as_in_evaluate(backend, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning log to the working directory
    env = gym.make(BANG, backend=backend)
    start = np.array([0.0, 1e200, 0.0, 0.0, 0.0, 0.0])  # finite, but MuJoCo's limit is 1e10
    env.reset(options={"start": start})
    _, reward, term, _, _ = env.step(1)
    assert term and reward == 0.0
    assert env.unwrapped.backend.evaluate(saved_champion(tmp_path, "paper").network(), start[None])[0] == 0


def test_policy_matches_the_compiled_force_rule(tmp_path):
    for preset in ("paper", "canonical"):
        champ = saved_champion(tmp_path, preset)
        task = task_of_champion(champ.meta)
        env = gym.make(envs.ENV_IDS[task.force], task=task)
        act = env.unwrapped.policy(champ.network())
        for s in np.random.default_rng(2).normal(0.0, 0.3, (50, 6)):
            a = act(s)
            assert a in env.action_space
            force = env.unwrapped._force(a)
            assert force == pytest.approx(champ.network().force(s, task), rel=1e-12, abs=1e-12)


def test_goal_and_max_episode_steps_truncate():
    env = gym.make(CONT, goal=40)  # no force from the zero start: the state stays at the (unstable) equilibrium
    env.reset()
    rewards = []
    for t in range(40):
        _, r, term, trunc, _ = env.step(np.zeros(1))
        rewards.append(r)
        assert not term and trunc == (t == 39)
    assert sum(rewards) == 40
    with pytest.raises(ResetNeeded, match="episode has ended"):
        env.unwrapped.step(0)
    limited = gym.make(CONT, max_episode_steps=7)
    limited.reset()
    ends = [limited.step(np.zeros(1))[3] for t in range(7)]
    assert ends == [False] * 6 + [True]


def test_reset_starts():
    env = gym.make(BANG)
    np.testing.assert_array_equal(env.reset()[0], np.zeros(6))
    np.testing.assert_array_equal(env.reset(options={"start": "canonical"})[0], CANONICAL)
    np.testing.assert_array_equal(gym.make(CONT, task="canonical").reset()[0], CANONICAL)
    a = env.reset(seed=3, options={"start": "random"})[0]
    np.testing.assert_array_equal(a, env.reset(seed=3, options={"start": "random"})[0])
    assert abs(a[0]) < RANDOM_X and abs(a[2]) < RANDOM_THETA and abs(a[4]) < RANDOM_THETA and not a[[1, 3, 5]].any()
    assert not np.array_equal(a, env.reset(options={"start": "random"})[0])  # the stream moves on
    s = np.array([0.5, -0.1, 0.02, 0.3, -0.01, 0.0])
    np.testing.assert_array_equal(env.reset(options={"start": s.tolist()})[0], s)
    # init="random": one start per run (per seed) or one per episode (evaluation)
    run = gym.make(BANG, init="random")
    r1 = run.reset(seed=1)[0]
    np.testing.assert_array_equal(run.reset()[0], r1)
    assert not np.array_equal(run.reset(seed=2)[0], r1)
    each = gym.make(BANG, init="random", init_draw="evaluation")
    e1 = each.reset(seed=1)[0]
    assert not np.array_equal(each.reset()[0], e1)
    np.testing.assert_array_equal(each.reset(seed=1)[0], e1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_make_vec_sync(backend):
    n = 3
    venv = gym.make_vec(BANG, num_envs=n, vectorization_mode="sync", backend=backend, init="random")
    obs, _ = venv.reset(seed=5)
    assert obs.shape == (n, 6) and obs.dtype == np.float64 and len({tuple(o) for o in obs}) == n
    starts = obs.copy()
    lengths = [None] * n
    for t in range(300):
        _, _, term, trunc, _ = venv.step(np.ones(n, dtype=np.int64))  # push right until each one fails
        for i in np.flatnonzero(term | trunc):
            lengths[i] = lengths[i] or t + 1
        if all(lengths):
            break
    venv.close()
    single = gym.make(BANG, backend=backend)
    for i in range(n):
        _, total, term, _ = run_episode(single, lambda obs: 1, starts[i])
        assert term and lengths[i] == total + 1


# --- bad input ------------------------------------------------------------------------------------------


def test_bad_actions():
    env = gym.make(BANG)
    env.reset()
    for bad in (2, -1, 0.5, "1", np.array([1])):
        with pytest.raises(envs.ActionError, match=r"0 \(push -10 N\) or 1 \(push \+10 N\) in Discrete\(2\)"):
            env.step(bad)
    cont = gym.make(CONT)
    cont.reset()
    for bad in (np.array([1.5]), np.array([np.nan]), np.array([-np.inf]), 0.3, np.array([0.1, 0.2]), "x"):
        with pytest.raises(envs.ActionError, match=r"shape \(1,\)"):
            cont.step(bad)
    cont.step(np.array([1.0]))  # the bounds themselves are fine
    with pytest.raises(ResetNeeded):
        gym.make(BANG).unwrapped.step(0)


def test_bad_starts():
    env = gym.make(BANG)
    cases = [
        (np.zeros(5), r"shape \(6,\).*got shape \(5,\)"),
        (np.zeros((1, 6)), r"got shape \(1, 6\)"),
        ([0, 0, np.nan, 0, 0, 0], "non-finite value at index 2"),
        ([0, np.inf, 0, 0, 0, 0], "non-finite value at index 1"),
        ("upright", r"must be one of \('zero', 'random', 'canonical'\)"),
        ([2.5, 0, 0, 0, 0, 0], "already outside the task's limits"),
        ([0, 0, 0, 0, 0.7, 0], "already outside the task's limits"),
        (["a"] * 6, "must be one of"),
    ]
    for start, msg in cases:
        with pytest.raises(ValueError, match=msg):
            env.reset(options={"start": start})
    with pytest.raises(ValueError, match=r"unknown reset options \['state'\]"):
        env.reset(options={"state": np.zeros(6)})
    # with no angle limit a large angle is a legal start
    gym.make(BANG, angle_limit=None).reset(options={"start": [0, 0, 3.0, 0, 0, 0]})


def test_bad_construction():
    with pytest.raises(PhysicsError, match="unknown backend 'bullet'"):
        gym.make(BANG, backend="bullet")
    with pytest.raises(PhysicsError, match="unknown integrator 'leapfrog'"):
        gym.make(BANG, integrator="leapfrog")
    with pytest.raises(PhysicsError, match="no explicit Euler"):
        gym.make(BANG, backend="mujoco", integrator="euler")
    with pytest.raises(TaskError, match=r"unknown option\(s\) \['cart_fricton'\]"):
        gym.make(BANG, cart_fricton="off")
    with pytest.raises(TaskError, match="unknown task 'neat'"):
        gym.make(BANG, task="neat")
    with pytest.raises(TaskError, match="cart_friction must be one of"):
        gym.make(BANG, cart_friction="sticky")
    with pytest.raises(PhysicsError, match="'frictionloss' is not offered by the analytic backend"):
        gym.make(BANG, cart_friction="frictionloss")
    with pytest.raises(TaskError, match="reaches past this task's limits"):
        gym.make(BANG, init="random", angle_limit=0.3)
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        envs.DoublePoleEnv(render_mode="depth")
    with pytest.raises(ValueError, match="rerun must be an .rrd path"):
        gym.make(BANG, rerun=3)


# --- rendering and recording ------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_render_rgb_array(backend):
    needs_gl()
    env = gym.make(BANG, backend=backend, render_mode="rgb_array")
    pictures = []
    for x in (-1.5, 1.5):
        env.reset(options={"start": [x, 0, 0.3, 0, 0, 0]})
        img = env.render()
        assert img.shape == (360, 640, 3) and img.dtype == np.uint8
        blue = (img[..., 2] > 150) & (img[..., 0] < 100)  # the cart
        pictures.append(np.argwhere(blue)[:, 1].mean())
    assert pictures[1] - pictures[0] > 200  # the cart moved right by 3 m on a ~6 m wide view
    env.close()
    assert gym.make(BANG).unwrapped.render() is None  # no render_mode: nothing to draw


def test_render_without_gl_is_a_clear_error():
    code = (
        "import gymnasium as gym, cgpann.envs\n"
        "try:\n    gym.make('cgpann/DoublePole-v0', render_mode='rgb_array')\n"
        "except cgpann.envs.RenderUnavailable as e:\n    print('ERROR', e)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "disable"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120).stdout
    assert out.startswith("ERROR render_mode='rgb_array' needs an OpenGL context") and "MUJOCO_GL=egl" in out


def test_episodes_logged_to_rerun(tmp_path):
    path = tmp_path / "episodes.rrd"
    env = gym.make(BANG, rerun=str(path), max_episode_steps=500)
    runs = []
    for push in (1, 0):
        seen, _, term, _ = run_episode(env, lambda obs, push=push: push, np.zeros(6))
        assert term
        runs.append(seen)
    env.reset()
    for _ in range(5):  # an episode cut short by close() is logged too
        env.step(1)
    env.close()
    data = readers.read_rrd(path)
    for k, seen in enumerate(runs):
        for name, col in recording.STATE_COLUMN.items():
            steps, values = readers.read_scalars(data[f"/episodes/{k}/trajectory/{name}"])
            np.testing.assert_array_equal(steps, np.arange(len(seen)))
            np.testing.assert_array_equal(values, seen[:, col])
        _, forces = readers.read_scalars(data[f"/episodes/{k}/trajectory/force"])
        np.testing.assert_array_equal(forces, np.full(len(seen) - 1, 10.0 if k == 0 else -10.0))
        assert f"/episodes/{k}/scene/cart" in data
    assert len(readers.read_scalars(data["/episodes/2/trajectory/x"])[0]) == 6


def test_bench_rows():
    from analysis.bench import bench_gym_env, format_table

    rows = bench_gym_env({"analytic_decisions": 300, "mujoco_decisions": 300, "repeats": 1})
    assert [r["name"] for r in rows] == [f"{b} rk4 gym env ({d})" for b in BACKENDS for d in ("actions", "policy")]
    assert all(r["decisions"] == 300 and r["vs_closed_loop"] > 0 for r in rows)
    text = format_table(
        {
            "rows": rows,
            "targets": [],
            "size": {"repeats": 1},
            "versions": {"python": "", "numpy": "", "mujoco": "", "numba": "", "cpu_count": 2},
        }
    )
    assert "the compiled closed loop's time per decision" in text


# --- issue 25: what an RL library needs ----------------------------------------------------------------------

ALL_IDS = tuple(envs.IDS)
MOVING = np.array([0.1, 0.5, 0.03, -0.2, -0.01, 0.1])  # the cart moving: Coulomb friction acts from the start


def lqr_trajectory(env, start=MOVING, steps=300) -> np.ndarray:
    """The observations of an LQR-driven episode from ``start`` (a long one: friction has time to matter)."""
    act = env.unwrapped.policy(lqr_genome(env.unwrapped.task).network())
    obs, _ = env.reset(options={"start": start})
    seen = [obs]
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(act(obs))
        seen.append(obs)
        if term or trunc:
            break
    return np.array(seen)


def _copied(how: str, env):
    import copy
    import pickle

    if how == "deepcopy":
        return copy.deepcopy(env)
    return pickle.loads(pickle.dumps(env))


@pytest.mark.parametrize(
    "backend", ["analytic", "mujoco"]
)  # analytic: the same rule on a backend without the defect, so the test itself is shown to pass
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copied_env_keeps_cart_friction(backend, how):
    env = envs.DoublePoleEnv(backend)  # the paper task: Coulomb cart friction on
    original = lqr_trajectory(env)
    assert len(original) == 301  # the LQR design balances the whole stretch
    without = lqr_trajectory(envs.DoublePoleEnv(backend, cart_friction="off"))
    assert not np.array_equal(original, without)  # friction changes this trajectory: losing it is visible
    np.testing.assert_array_equal(lqr_trajectory(_copied(how, env)), original)  # the copy: bit for bit
    np.testing.assert_array_equal(lqr_trajectory(env), original)  # and the original is untouched by the copy


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_built_env_handed_to_a_vector_env_keeps_cart_friction(backend):
    env = envs.DoublePoleEnv(backend)
    original = lqr_trajectory(env, steps=100)
    act = env.policy(lqr_genome(env.task).network())
    # with forkserver workers (SB3's SubprocVecEnv default) AsyncVectorEnv pickles the env factory, and the built
    # env in it, into the worker; a fork context would copy the process instead and hide the defect
    venv = gym.vector.AsyncVectorEnv([lambda: env], context="forkserver")
    obs, _ = venv.reset(options={"start": MOVING})
    seen = [obs[0]]
    for _ in range(100):
        obs, _, term, trunc, _ = venv.step(np.array([act(obs[0])]))
        seen.append(obs[0])
        assert not (term[0] or trunc[0])
    venv.close()
    np.testing.assert_array_equal(np.array(seen), original)


def test_ids_name_the_benchmark_variants_and_fix_their_force():
    paper, canonical = make_task("paper"), make_task("canonical")
    for env_id in ("cgpann/DoublePole-v0", "cgpann/DoublePolePaper-v0"):  # the old id and its clear alias
        env = gym.make(env_id)
        assert env.unwrapped.task == paper and env.action_space == spaces.Discrete(2)
        assert env.spec.max_episode_steps == 100_000
    cont = gym.make("cgpann/DoublePoleContinuous-v0").unwrapped.task  # the old id: still the paper task
    assert cont == paper.replace(force="continuous")
    env = gym.make("cgpann/DoublePoleCanonical-v0")
    assert env.unwrapped.task == canonical and isinstance(env.action_space, spaces.Box)
    np.testing.assert_array_equal(env.reset()[0], [0, 0, 0.07, 0, 0, 0])  # the long pole at 0.07 rad
    with pytest.raises(TaskError, match=r"fixes force='bang-bang'.*cgpann/DoublePoleContinuous-v0"):
        gym.make("cgpann/DoublePole-v0", force="continuous")
    with pytest.raises(TaskError, match=r"fixes force='continuous'.*cgpann/DoublePole-v0"):
        gym.make("cgpann/DoublePoleCanonical-v0", force="bang-bang")
    gym.make("cgpann/DoublePole-v0", force="bang-bang")  # agreeing with the id is fine
    # the documented RL episode cap: Gymnasium's TimeLimit ends an episode at 1,000 decisions
    rl = gym.make("cgpann/DoublePoleCanonical-v0", max_episode_steps=envs.RL_EPISODE_STEPS)
    obs, _ = rl.reset()
    act = rl.unwrapped.policy(lqr_genome(canonical).network())
    ends = []
    for _ in range(1000):
        obs, _, term, trunc, _ = rl.step(act(obs))
        ends.append((term, trunc))
    assert ends[-1] == (False, True) and not any(any(e) for e in ends[:-1])


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_rl_checkers_pass_without_remarks_in_float32(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for observation in envs.OBSERVATIONS:
        env = gym.make(env_id, dtype=np.float32, observation=observation)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=True)
            sb3_check_env(env.unwrapped)
        assert not caught, [str(w.message) for w in caught]
        assert env.observation_space.dtype == np.float32 and np.isfinite(env.observation_space.high).all()


def test_observations_in_each_order_and_scaling():
    s = np.array([0.5, -0.4, 0.03, 0.2, -0.02, 0.1])
    got = {}
    for observation in envs.OBSERVATIONS:
        env = gym.make("cgpann/DoublePoleCanonical-v0", observation=observation)
        got[observation] = env.reset(options={"start": s})[0]
        assert got[observation] in env.observation_space
    np.testing.assert_array_equal(got["state"], s)
    # the canonical benchmark's scaling, written out: x/4.8, x_dot/2, theta/0.52, theta_dot/2
    np.testing.assert_allclose(got["scaled"], s / [4.8, 2, 0.52, 2, 0.52, 2], rtol=1e-15)
    # a network's inputs: x, x_dot, theta1, theta2, theta1_dot, theta2_dot, scaled, then the 0.5 bias input
    want = [0.5 / 4.8, -0.4 / 2, 0.03 / 0.52, -0.02 / 0.52, 0.2 / 2, 0.1 / 2, 0.5]
    np.testing.assert_allclose(got["network"], want, rtol=1e-15)
    # the paper task's network inputs are raw, without a bias input: the same order, unscaled
    raw = gym.make(BANG, observation="network").reset(options={"start": s})[0]
    np.testing.assert_array_equal(raw, s[[0, 1, 2, 4, 3, 5]])
    f32 = gym.make(BANG, dtype="float32").reset(options={"start": s})[0]
    assert f32.dtype == np.float32 and np.array_equal(f32, s.astype(np.float32))
    with pytest.raises(ValueError, match="observation='state'"):
        gym.make(BANG, observation="scaled").unwrapped.policy(lqr_genome(make_task("paper")).network())
    with pytest.raises(ValueError, match="observation must be one of"):
        gym.make(BANG, observation="pixels")
    with pytest.raises(ValueError, match="dtype must be float64 or float32"):
        gym.make(BANG, dtype=np.int32)


@pytest.mark.parametrize(
    "start, push, limits",
    [
        ([2.39, 2.0, 0.0, 0.0, 0.0, 0.0], 0, ("track",)),  # 2 m/s carries the cart 0.04 m: past 2.4
        ([0.0, 0.0, 0.627, 1.0, 0.0, 0.0], 1, ("long pole",)),  # 1 rad/s carries it 0.02 rad: past 0.628329
        ([0.0, 0.0, 0.0, 0.0, 0.62, 3.0], 1, ("short pole",)),
        ([2.39, 2.0, 0.627, 1.0, 0.0, 0.0], 0, ("track", "long pole")),
    ],
)
def test_info_counts_decisions_and_names_the_limit_that_ended_it(start, push, limits):
    env = gym.make(BANG)
    _, info = env.reset(options={"start": start})
    assert info == {"decisions": 0}
    obs, reward, term, _, info = env.step(push)
    assert term and reward == 0.0 and info["failure"] == limits and info["decisions"] == 0
    # the rule on a long episode: decisions = the rewards so far; the limits named are exactly those passed
    env = gym.make(BANG, angle_limit=None)
    obs, _ = env.reset(options={"start": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    total = 0.0
    while True:
        obs, r, term, _, info = env.step(1)
        total += r
        assert info["decisions"] == total and info["force"] == 10.0
        if term:
            break
    assert info["failure"] == ("track",) and obs[0] > 2.4  # no angle limit: only the track ends it


def test_start_noise_is_uniform_around_the_task_start_and_seeded():
    eps = 0.05
    env = gym.make("cgpann/DoublePoleCanonical-v0", start_noise=eps)
    first = env.reset(seed=4)[0]
    starts = np.array([first] + [env.reset()[0] for _ in range(200)])
    d = starts - [0, 0, 0.07, 0, 0, 0]
    assert (np.abs(d) < eps).all() and (np.abs(d).max(0) > 0.9 * eps).all()  # every value moves, within eps
    assert len({tuple(s) for s in starts}) == len(starts)
    np.testing.assert_array_equal(env.reset(seed=4)[0], first)
    np.testing.assert_array_equal(env.reset(options={"start": "canonical"})[0], CANONICAL)  # explicit: as it is
    for bad in (-0.1, 2.0, "0.1", True):
        with pytest.raises(ValueError, match="start_noise must be a number"):
            gym.make(BANG, start_noise=bad)
    with pytest.raises(ValueError, match="init='random' draws its own"):
        gym.make(BANG, start_noise=0.01, init="random")


def _run(code: str, **env_vars) -> subprocess.CompletedProcess:
    env = {**os.environ, **env_vars}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)


def test_module_prefixed_id_works_with_no_import_and_in_forkserver_workers():
    pytest.importorskip("stable_baselines3")
    code = (
        "import sys\n"
        "import gymnasium as gym\n"
        "from gymnasium.error import NamespaceNotFound\n"
        "from stable_baselines3.common.env_util import make_vec_env\n"
        "from stable_baselines3.common.vec_env import SubprocVecEnv\n"
        "if __name__ == '__main__':\n"
        "    try:\n"
        "        gym.make('cgpann/DoublePole-v0')\n"
        "    except NamespaceNotFound:\n"
        "        print('plain id needs the import')\n"
        "    venv = make_vec_env('cgpann.envs:cgpann/DoublePole-v0', n_envs=2, vec_env_cls=SubprocVecEnv,\n"
        "                        vec_env_kwargs={'start_method': 'forkserver'})\n"
        "    obs = venv.reset()\n"
        "    obs, rewards, dones, infos = venv.step([1, 0])\n"
        "    venv.close()\n"
        "    print('workers', obs.shape, [float(r) for r in rewards], [i['decisions'] for i in infos])\n"
        "    print('parent imported cgpann.envs:', 'cgpann.envs' in sys.modules)\n"
    )
    out = _run(code)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.splitlines()
    assert "plain id needs the import" in lines  # Gymnasium 1.x reads no entry points: what the prefix is for
    assert "workers (2, 6) [1.0, 1.0] [1, 1]" in lines
    assert "parent imported cgpann.envs: False" in lines  # only the workers made (and imported) it


def test_compile_is_announced_once_on_a_cold_cache(tmp_path):
    # warm: once this process has compiled the kernels (and numba cached them), a new process says nothing
    env = envs.DoublePoleEnv()
    env.reset()
    env.step(1)
    assert not any(envs._needs_compile(k) for k in envs._kernels("analytic"))
    code = "import cgpann.envs as E\nE.DoublePoleEnv()\nE.DoublePoleEnv()\nprint('built')"
    warm = _run(code)
    assert warm.returncode == 0 and "compiles" not in warm.stderr, warm.stderr[-2000:]
    # cold: an empty cache folder, as on a fresh machine; the line comes at construction, before any compile
    cold = _run(code, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert cold.returncode == 0 and cold.stdout.strip() == "built", cold.stderr[-2000:]
    said = [ln for ln in cold.stderr.splitlines() if "compiles the analytic closed loop" in ln]
    assert len(said) == 1 and "decision" in said[0], cold.stderr[-2000:]


README_SB3_STEPS = 300


def test_readme_sb3_snippet_runs_as_printed(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = [b.split("```", 1)[0] for b in readme.split("```python\n")[1:]]
    snippet = [b for b in blocks if "from stable_baselines3 import PPO" in b]
    assert len(snippet) == 1, "the README's Gymnasium section has one SB3 snippet"
    code = snippet[0]
    assert "TIMESTEPS = 200_000" in code
    monkeypatch.chdir(tmp_path)
    ns = {"__name__": "__main__"}
    exec(compile(code.replace("TIMESTEPS = 200_000", f"TIMESTEPS = {README_SB3_STEPS}"), "README.md", "exec"), ns)
    assert ns["model"].num_timesteps >= README_SB3_STEPS
    assert ns["survived"] >= 1  # the snippet's own evaluation ran
