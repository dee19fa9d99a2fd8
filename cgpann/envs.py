"""Gymnasium environments of the double-pole cart, on either physics backend.

Ids (registered by ``import cgpann.envs``; see "Registration" below):

- ``cgpann/DoublePole-v0`` (alias ``cgpann/DoublePolePaper-v0``): the paper's task (bang-bang
  +-10 N, Coulomb cart friction, zero start), ``Discrete(2)``: 0 pushes -F, 1 pushes +F;
- ``cgpann/DoublePoleContinuous-v0``: the paper's task with the continuous force,
  ``Box(-1, 1, (1,))``: the force is F * a. Still Coulomb friction and the zero start;
- ``cgpann/DoublePoleCanonical-v0``: the canonical benchmark (``task="canonical"``: the
  continuous force, no cart friction, the canonical start with the long pole at 0.07 rad);
- ``cgpann/DoublePoleCanonicalNV-v0``: the canonical benchmark without velocities
  (``task="canonical-nv"``): the observation holds only x, theta1 and theta2 (3 values).

Each id fixes its force rule (its action space): ``force=`` contradicting it is an error naming
the id to use instead. Every id registers ``max_episode_steps`` = 100,000 (the paper's goal);
for RL training pass ``max_episode_steps=1000`` to ``gym.make`` (CartPole-v1's 500-step
setting, doubled), which Gymnasium's TimeLimit applies before the task's goal.

Registration: Gymnasium 1.x removed the plugin system (the ``gymnasium.envs`` entry points
Gymnasium 0.2x read at import), so no installed package can register ids without being
imported. The module-prefixed id ``gym.make("cgpann.envs:cgpann/DoublePole-v0")`` imports this
module itself, so it works with no import anywhere, also inside the worker processes of
Stable-Baselines3's ``SubprocVecEnv`` or Gymnasium's ``AsyncVectorEnv`` (``make_vec_env`` and
``gym.make_vec`` pass the id string to each worker, which calls ``gym.make`` on it).

:class:`DoublePoleEnv` builds on :func:`cgpann.physics.make_backend`, and every keyword after
the id reaches it: ``backend`` ("analytic" | "mujoco"), ``integrator``, ``substeps``, ``model``
(an MJCF file, mujoco only), ``task`` ("paper" | "canonical" | a :class:`~cgpann.task.Task` |
its dict) and any Task option overriding it (``cart_friction``, ``angle_limit`` (None: no angle
failure), ``init``, ``init_draw``, ``goal``, ...), ``observation``, ``dtype``, ``start_noise``,
``render_mode="rgb_array"`` with ``width``/``height``, and ``rerun`` (an .rrd path, complete
once ``env.close()`` has run, or a rerun.RecordingStream of the caller's) that every episode
is logged to with :mod:`cgpann.recording`, one tab per episode.

- One step is one 0.02 s decision: the force is held while the backend's integrator takes
  its substeps, exactly as in :meth:`Backend.evaluate <cgpann.physics.base.Backend.evaluate>`.
- Observation (``observation=``): ``"state"`` (default) the state in the state order
  (x, x_dot, theta1, theta1_dot, theta2, theta2_dot), SI units, unscaled, whatever the task's
  ``inputs`` (a task with ``observe="positions"``: only x, theta1, theta2, for every kind of
  observation); ``"scaled"`` the same order divided by (4.8, 2, 0.52, 2, 0.52, 2) (the canonical
  benchmark's scaling); ``"network"`` exactly what a cgpann network gets under the task: the
  network order (x, x_dot, theta1, theta2, theta1_dot, theta2_dot), scaled when the task's
  ``inputs="scaled"``, then the bias input if the task has one (7 values; bounded by +-max(|b|, 1)). ``dtype`` float64
  (default: the values evaluate computes with, bit for bit) or float32 (what SB3 prefers; the
  continuous action space then is float32 too). The simulation is float64 either way.
- Bounds: positions and angles twice the task's track and angle limits (Gymnasium's CartPole
  convention), so they hold every non-failed state and also the failing one, unless that single
  decision carried x or an angle a whole limit past its limit. Velocities (and angles when the
  task has no angle limit) get the largest finite value of the dtype, as CartPole-v1 does: no
  finite physical bound holds for them, since the limits bound positions only: any velocity is a
  valid start (``reset(options={"start": ...})`` takes it, and ``Backend.evaluate`` counts its
  decisions), and the failing state lies past the limits by however far its decision carried it.
- Reward: 1 for each decision survived; the decision that fails gives 0 and ``terminated``
  (the task's failure rule, the compiled one evaluate applies), so an episode's return is
  the count ``Backend.evaluate`` gives from the same start. ``info``: ``"force"`` the force
  held (N), ``"decisions"`` the decisions survived in this episode, and on termination
  ``"failure"``: which limits the state passed, a tuple of ``"track"``, ``"long pole"``,
  ``"short pole"``, or ``("not finite",)`` for a decision MuJoCo warned on. ``reset`` gives
  ``{"decisions": 0}``. ``env.unwrapped.policy(network)`` drives a cgpann controller (a
  champion; ``observation="state"``). A decision MuJoCo warns on (a bad number, from an absurd
  start or force) terminates, as it fails evaluate's episode, with a NaN observation.
- ``truncated`` at the task's goal (``goal=`` to change it), or at ``max_episode_steps``.
- ``reset(seed=, options={"start": "zero" | "canonical" | "random" | (6,) array})``; without a
  start option the task's ``init`` applies (``random``: the paper's range drawn from the env's
  ``np_random``; with the default ``init_draw="run"`` one start is drawn per seeded reset and
  repeated until the next seed, as one evolutionary run keeps one start; ``init_draw=
  "evaluation"`` draws one at every reset, which is what RL training wants).
  ``start_noise=eps`` adds uniform(-eps, eps) noise, drawn from ``np_random``, to every value of
  the task's start at each reset (CartPole-v1 uses 0.05), so a fixed start becomes a small
  region; an explicit ``options["start"]`` is taken as it is.
- The first env of a process on a fresh numba cache compiles the closed loop (tens of seconds);
  the env logs one line (logger ``cgpann.envs``, level WARNING) before it does.
"""

from __future__ import annotations

import ctypes.util
import logging
import math
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import InvalidAction, ResetNeeded

from cgpann.network import Network, failed, network_force
from cgpann.params import TASK
from cgpann.physics import PhysicsError, make_backend
from cgpann.physics.base import check_network
from cgpann.starts import INITS, RANDOM_THETA, RANDOM_X, fixed_start, random_start
from cgpann.task import CANONICAL_SCALE, POSITION_STATE_INDICES, TASKS, Task, TaskError

ENV_IDS = {"bang-bang": "cgpann/DoublePole-v0", "continuous": "cgpann/DoublePoleContinuous-v0"}
# every registered id: the env keywords it sets, and the options it fixes (its action space)
IDS = {
    "cgpann/DoublePole-v0": ({}, {"force": "bang-bang"}),
    "cgpann/DoublePolePaper-v0": ({}, {"force": "bang-bang"}),
    "cgpann/DoublePoleContinuous-v0": ({}, {"force": "continuous"}),
    "cgpann/DoublePoleCanonical-v0": ({"task": "canonical"}, {"force": "continuous"}),
    "cgpann/DoublePoleCanonicalNV-v0": ({"task": "canonical-nv"}, {"force": "continuous"}),
}
OBSERVATIONS = ("state", "scaled", "network")
RL_EPISODE_STEPS = 1000  # the documented episode cap for RL training (gym.make(..., max_episode_steps=1000))
log = logging.getLogger(__name__)
RENDER_SIZE = (640, 360)  # width, height; the model's offscreen buffer is 1280 x 720
CAMERA = {"lookat": (0.0, 0.0, 0.35), "distance": 4.0, "azimuth": 90.0, "elevation": -8.0}


class ActionError(InvalidAction, ValueError):
    """An action outside the env's action space."""


class RenderUnavailable(RuntimeError):
    """rgb_array rendering was asked for where MuJoCo cannot make an OpenGL context."""


def _headless_gl_default() -> None:
    """On a Linux machine without a display but with libEGL, let MuJoCo render through EGL unless told otherwise.

    MuJoCo reads MUJOCO_GL once, when it is first imported; its default (GLFW) needs a display.
    """
    if (
        sys.platform.startswith("linux")
        and "MUJOCO_GL" not in os.environ
        and "mujoco" not in sys.modules
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        and ctypes.util.find_library("EGL")
    ):
        os.environ["MUJOCO_GL"] = "egl"


_headless_gl_default()


def resolve_task(task: str | Task | Mapping = "paper", **options) -> Task:
    """A Task from a preset name, a Task or its dict, with individual options overriding it."""
    if isinstance(task, str):
        if task not in TASKS:
            raise TaskError(f"unknown task {task!r}; choose one of {tuple(TASKS)} or pass a cgpann.task.Task")
        base = TASKS[task]
    elif isinstance(task, Task):
        base = task
    elif isinstance(task, Mapping):
        base = Task.from_dict(dict(task))
    else:
        raise TaskError(
            f"task must be one of {tuple(TASKS)}, a cgpann.task.Task or its dict; got {type(task).__name__}"
        )
    known = {f.name for f in fields(Task)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TaskError(
            f"unknown option(s) {unknown} for the double-pole env; task options: {sorted(known)}; env options: "
            "backend, integrator, substeps, model, task, render_mode, width, height, rerun"
        )
    return base.replace(**options) if options else base


_ANNOUNCED: set[str] = set()


def _kernels(backend: str) -> list:
    """The numba functions an env's first reset and step run (compiled on first use)."""
    from cgpann.network import failed as failed_kernel

    if backend == "analytic":
        from cgpann.physics.analytic import decision
    else:
        from cgpann.physics.mujoco_backend import decision
    return [failed_kernel, decision]


def _needs_compile(dispatcher) -> bool:
    """True if calling this numba function compiles it: not yet compiled here and not in the on-disk cache."""
    if getattr(dispatcher, "signatures", None):
        return False
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return index is None or not os.path.exists(index)


def announce_compile(backend: str) -> bool:
    """Log once per process and backend, before the first compile, that the first decision compiles (True if it logged)."""
    if backend in _ANNOUNCED:
        return False
    _ANNOUNCED.add(backend)
    try:
        cold = [k for k in _kernels(backend) if _needs_compile(k)]
    except Exception:  # numba internals moved: say nothing rather than fail
        return False
    if not cold:
        return False
    where = os.environ.get("NUMBA_CACHE_DIR", "numba's default cache")
    log.warning(
        "cgpann: the first reset/step compiles the %s closed loop with numba (%s): tens of seconds, once; "
        "cached in %s for the next processes",
        backend,
        ", ".join(k.__name__ for k in cold),
        where,
    )
    return True


def _render_error(err: Exception) -> RenderUnavailable:
    gl = os.environ.get("MUJOCO_GL") or "glfw (the default)"
    return RenderUnavailable(
        f"render_mode='rgb_array' needs an OpenGL context, and MuJoCo's MUJOCO_GL={gl} backend could not make one "
        f"({type(err).__name__}: {err}). Without a display, set MUJOCO_GL=egl (Mesa's libEGL: Debian packages libegl1 "
        "libegl-mesa0) or MUJOCO_GL=osmesa (libosmesa6) before Python imports mujoco; or use render_mode=None "
        "and rerun=PATH.rrd to record episodes instead"
    )


class DoublePoleEnv(gym.Env):
    """The double-pole cart as a Gymnasium env: one step = one decision of the task, simulated by a backend."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / TASK.decision_interval)}

    def __init__(
        self,
        backend: str = "analytic",
        integrator: str = "rk4",
        task: str | Task | Mapping = "paper",
        *,
        model: str | Path | None = None,
        substeps: int | None = None,
        render_mode: str | None = None,
        width: int = RENDER_SIZE[0],
        height: int = RENDER_SIZE[1],
        rerun: Any = None,
        observation: str = "state",
        dtype: Any = np.float64,
        start_noise: float = 0.0,
        id_options: Mapping | None = None,
        **task_options,
    ) -> None:
        for k, v in (id_options or {}).items():  # what the registered id fixes: its action space
            if k in task_options and task_options[k] != v:
                raise TaskError(_id_conflict(k, v, task_options[k]))
            task_options[k] = v
        self.task = resolve_task(task, **task_options)
        t = self.task
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}; got {observation!r}")
        try:
            self._dtype = np.dtype(dtype)
        except TypeError:
            raise ValueError(f"dtype must be float64 or float32; got {dtype!r}") from None
        if self._dtype not in (np.float64, np.float32):
            raise ValueError(f"dtype must be float64 or float32; got {dtype!r}")
        if (
            isinstance(start_noise, bool)
            or not isinstance(start_noise, int | float)
            or not (0.0 <= start_noise < min(t.track_limit, math.inf if t.angle_limit is None else t.angle_limit) / 2)
        ):
            raise ValueError(
                f"start_noise must be a number in [0, half the smallest limit); got {start_noise!r} (track "
                f"{t.track_limit} m, angles {t.angle_limit} rad)"
            )
        if start_noise and t.init == "random":
            raise ValueError(
                "start_noise perturbs a fixed start (init 'zero' or 'canonical'); init='random' draws its own"
            )
        self.observation, self._start_noise = observation, float(start_noise)
        if t.init == "random" and (
            RANDOM_X > t.track_limit or (t.angle_limit is not None and RANDOM_THETA > t.angle_limit)
        ):
            raise TaskError(
                f"init='random' draws x in (-{RANDOM_X}, {RANDOM_X}) m and angles in (-{RANDOM_THETA}, {RANDOM_THETA}) "
                f"rad, which reaches past this task's limits (track {t.track_limit} m, angles {t.angle_limit} rad)"
            )
        if not isinstance(backend, str):
            raise PhysicsError(f"backend must be a name, 'analytic' or 'mujoco'; got {type(backend).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}; got {render_mode!r}")
        options = {} if substeps is None else {"substeps": substeps}
        self.backend = make_backend(backend, integrator=integrator, task=t, model=model, **options)
        self._ctrl = t.control()
        self._discrete = t.force == "bang-bang"
        if self._discrete:
            self.action_space = spaces.Discrete(2)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=self._dtype)
        self._obs_index, self._obs_scale = self._observation_map()
        self.observation_space = self._observation_box()
        announce_compile(backend)
        self.render_mode = render_mode
        self._force_magnitude = float(t.force_magnitude)
        self._state: np.ndarray | None = None
        self._done = False
        self._restart = True
        self._decisions = 0
        self._run_start: np.ndarray | None = None  # init="random", init_draw="run": the drawn start
        self._renderer = self._render_data = self._camera = None
        if render_mode == "rgb_array":
            self._open_renderer(model, int(width), int(height))
        self._rec, self._own_rec, self._episode = None, False, -1
        self._prefixes: list[str] = []
        self._labels: dict[str, str] = {}
        self._ranges: dict[str, float] = {}
        self._states: list[np.ndarray] = []
        self._forces: list[float] = []
        if rerun is not None:
            self._open_recording(rerun)

    # --- the Gymnasium API ---------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode at the task's start, or at ``options["start"]``; returns (observation, {})."""
        super().reset(seed=seed)
        start = self._start(options, seeded=seed is not None)
        self._log_episode()
        self._state = start
        self._done, self._restart, self._decisions = False, True, 0
        if self._rec is not None:
            self._episode += 1
            self._states, self._forces = [start.copy()], []
        return self._observe(start), {"decisions": 0}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold the action's force for one decision; reward 1 if the state after it is within the task's limits."""
        if self._state is None:
            raise ResetNeeded("call reset() before step()")
        if self._done:
            raise ResetNeeded("the episode has ended (terminated or truncated); call reset() before step()")
        force = self._force(action)
        fell = self.backend.decision(self._state, force, self._state, self._restart)
        self._restart = False
        if not fell:
            self._decisions += 1
        truncated = not fell and self._decisions >= self.task.goal
        self._done = fell or truncated
        if self._rec is not None:
            self._states.append(self._state.copy())
            self._forces.append(force)
            if self._done:
                self._log_episode()
        info = {"force": force, "decisions": self._decisions}
        if fell:
            info["failure"] = self._failure(self._state)
        return self._observe(self._state), 0.0 if fell else 1.0, bool(fell), bool(truncated), info

    def render(self) -> np.ndarray | None:
        """An (height, width, 3) uint8 picture of the current state (render_mode="rgb_array"), else None."""
        if self._renderer is None:
            return None
        import mujoco

        s = np.zeros(6) if self._state is None else self._state
        d = self._render_data
        d.qpos[:] = (s[0], s[2], s[4])
        d.qvel[:] = (s[1], s[3], s[5])
        mujoco.mj_forward(self._renderer.model, d)
        self._renderer.update_scene(d, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        """Free the renderer and finish the Rerun recording (the episode in progress is logged too)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._rec is not None:
            from cgpann import recording

            self._log_episode()
            if self._own_rec:
                if self._prefixes:
                    layout = recording.build_blueprint(
                        self._prefixes, labels=self._labels, task=self.task, ranges=self._ranges
                    )
                    recording.send_blueprint(self._rec, layout)
                recording.close(self._rec)
            self._rec = None

    # --- helpers ---------------------------------------------------------------------------

    @property
    def decisions(self) -> int:
        """Decisions survived so far in this episode."""
        return self._decisions

    def policy(self, network: Network) -> Callable[[np.ndarray], Any]:
        """obs -> the action a cgpann Network takes by the task's rule (the compiled one ``evaluate`` runs).

        The continuous action is the clipped output u itself, so the env applies the very force
        ``evaluate`` computes, F * u, bit for bit.
        """
        if self.observation != "state":
            raise ValueError(
                f"policy() reads the state; this env observes {self.observation!r}: build it with observation='state'"
            )
        check_network(network, self.task)
        if network.recurrent:
            raise ValueError(
                "policy() drives feedforward networks; a recurrent one keeps a state the env does not reset"
            )
        net = network.arrays()
        unit = self.task.replace(force_magnitude=1.0).control()  # the rule with F = 1: +-1 or clip(u, -1, 1)
        buf = np.empty(self.task.n_inputs + network.n_nodes)
        if self.task.observe != "full":  # the observation holds only some state values: place them in a state
            index, state = self._obs_index, np.zeros(6)

            def full(obs) -> np.ndarray:
                state[index] = np.asarray(obs, dtype=np.float64)
                return state

            if self._discrete:
                return lambda obs: 1 if network_force(full(obs), buf, net, unit) > 0.0 else 0
            return lambda obs: np.array([network_force(full(obs), buf, net, unit)])
        if self._discrete:
            return lambda obs: 1 if network_force(np.asarray(obs, dtype=np.float64), buf, net, unit) > 0.0 else 0
        return lambda obs: np.array([network_force(np.asarray(obs, dtype=np.float64), buf, net, unit)])

    def _observation_map(self) -> tuple[np.ndarray, np.ndarray]:
        """(state index or -1 for the bias input, multiplier or the bias value) of each observation."""
        observed = np.array(POSITION_STATE_INDICES if self.task.observe == "positions" else range(6))
        if self.observation == "state":
            return observed, np.ones(len(observed))
        if self.observation == "scaled":
            return observed, np.array(CANONICAL_SCALE)[observed]
        index, scale = self.task.control()[:2]
        return index, scale

    def _observation_box(self) -> spaces.Box:
        """Bounds of the observation (see the module docstring): positions 2x their limits, velocities the dtype's max."""
        t, big = self.task, float(np.finfo(self._dtype).max)
        a = big if t.angle_limit is None else 2.0 * t.angle_limit
        state_high = (2.0 * t.track_limit, big, a, big, a, big)
        low, high = [], []
        for i, c in zip(self._obs_index, self._obs_scale, strict=True):
            if i < 0:  # the constant bias input: +-max(|b|, 1) (Gymnasium flags a Box whose bounds are equal)
                low.append(-max(abs(c), 1.0))
                high.append(max(abs(c), 1.0))
            else:
                h = state_high[i] if state_high[i] == big else state_high[i] * abs(c)
                low.append(-h)
                high.append(h)
        return spaces.Box(np.array(low, dtype=self._dtype), np.array(high, dtype=self._dtype), dtype=self._dtype)

    def _observe(self, state: np.ndarray) -> np.ndarray:
        """The observation of a state (a new array)."""
        if self.observation == "state" and self.task.observe == "full":
            return state.astype(self._dtype)  # a copy, also for float64
        i = self._obs_index
        return np.where(i >= 0, state[np.maximum(i, 0)] * self._obs_scale, self._obs_scale).astype(self._dtype)

    def _failure(self, state: np.ndarray) -> tuple[str, ...]:
        """Which limits a failed state passed: "track", "long pole", "short pole"; ("not finite",) for a NaN state."""
        if not np.all(np.isfinite(state)):
            return ("not finite",)
        t = self.task
        lim = math.inf if t.angle_limit is None else t.angle_limit
        names = [
            n
            for n, past in (
                ("track", abs(state[0]) > t.track_limit),
                ("long pole", abs(state[2]) > lim),
                ("short pole", abs(state[4]) > lim),
            )
            if past
        ]
        return tuple(names)

    def _force(self, action) -> float:
        f = self._force_magnitude
        if self._discrete:  # what Discrete(2).contains accepts, without its ~10 us per call
            if isinstance(action, int | np.integer) or (
                isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu"
            ):
                if action == 1:
                    return f
                if action == 0:
                    return -f
            raise ActionError(f"action must be 0 (push -{f:g} N) or 1 (push +{f:g} N) in Discrete(2); got {action!r}")
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ActionError(f"action must be a float array of shape (1,) in [-1, 1]; got {action!r}") from None
        if a.shape != (1,) or not (-1.0 <= a[0] <= 1.0):
            raise ActionError(
                f"action must be an array of shape (1,) with a value in [-1, 1] (force = {f:g} N x a); got {action!r}"
            )
        return f * float(a[0])

    def _start(self, options: dict | None, seeded: bool) -> np.ndarray:
        opts = {} if options is None else options
        if not isinstance(opts, Mapping):
            raise ValueError(f"reset options must be a dict such as {{'start': 'zero'}}; got {type(opts).__name__}")
        unknown = sorted(set(opts) - {"start"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; the env takes 'start': one of {INITS} or a (6,) state")
        spec = opts.get("start")
        t = self.task
        if spec is None:
            if t.init != "random":
                s = fixed_start(t.init)
                if self._start_noise:
                    s = s + self.np_random.uniform(-self._start_noise, self._start_noise, 6)
            elif t.init_draw == "evaluation":
                s = random_start(self.np_random)
            else:  # one random start per run: drawn at a seeded (or the first) reset, kept until the next seed
                if seeded or self._run_start is None:
                    self._run_start = random_start(self.np_random)
                s = self._run_start.copy()
        elif isinstance(spec, str):
            if spec not in INITS:
                raise ValueError(f"options['start'] must be one of {INITS} or a (6,) state; got {spec!r}")
            s = random_start(self.np_random) if spec == "random" else fixed_start(spec)
        else:
            try:
                s = np.array(spec, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"options['start'] must be one of {INITS} or a (6,) state; got {spec!r}") from None
            if s.shape != (6,):
                raise ValueError(
                    f"options['start'] must have shape (6,) as (x, x_dot, theta1, theta1_dot, theta2, "
                    f"theta2_dot); got shape {s.shape}"
                )
            if not np.all(np.isfinite(s)):
                raise ValueError(f"options['start'] has a non-finite value at index {int(np.argmax(~np.isfinite(s)))}")
        if failed(s, self._ctrl):
            raise ValueError(
                f"start state {s.tolist()} is already outside the task's limits (|x| <= {t.track_limit} m, "
                f"|theta| <= {t.angle_limit} rad): Backend.evaluate counts it 0 decisions and no episode can start there"
            )
        return s

    def _open_renderer(self, model: str | Path | None, width: int, height: int) -> None:
        try:  # with MUJOCO_GL=osmesa and no libOSMesa, importing mujoco itself fails
            import mujoco
        except Exception as err:
            raise _render_error(err) from None
        m = getattr(self.backend, "model", None)
        if m is None:
            from cgpann.physics.model import DEFAULT_MODEL_PATH, load_model

            m = load_model(DEFAULT_MODEL_PATH if model is None else model)
        if not (0 < width <= m.vis.global_.offwidth and 0 < height <= m.vis.global_.offheight):
            raise ValueError(
                f"render width x height must be within the model's offscreen buffer "
                f"{m.vis.global_.offwidth} x {m.vis.global_.offheight}; got {width} x {height}"
            )
        try:
            self._renderer = mujoco.Renderer(m, height=height, width=width)
        except Exception as err:  # ImportError, mujoco.FatalError, AttributeError: no usable GL library
            raise _render_error(err) from None
        self._render_data = mujoco.MjData(m)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = CAMERA["lookat"]
        cam.distance, cam.azimuth, cam.elevation = CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"]
        self._camera = cam

    def _open_recording(self, rerun: Any) -> None:
        from cgpann import recording

        if isinstance(rerun, str | Path):
            self._rec, self._own_rec = recording.open_recording(rerun, app_id=f"{recording.APP_ID}-gym"), True
        elif hasattr(rerun, "send_columns"):  # a rerun.RecordingStream the caller owns
            self._rec = rerun
        else:
            raise ValueError(f"rerun must be an .rrd path or a rerun.RecordingStream; got {type(rerun).__name__}")

    def _log_episode(self) -> None:
        """Log the episode in progress (if it took a decision) at ``episodes/N``: trajectory and scene."""
        if self._rec is None or not self._forces:
            return
        from cgpann import recording

        prefix, t = f"episodes/{self._episode}", self.task
        states, forces = np.array(self._states), np.array(self._forces)
        label = f"episode {self._episode}"
        recording.log_trajectory(
            self._rec, prefix, states, forces, label=label, force_mode=t.force, force_magnitude=t.force_magnitude
        )
        recording.log_scene(self._rec, prefix, states, forces, force_magnitude=t.force_magnitude)
        self._prefixes.append(prefix)
        self._labels[prefix] = f"{label}: {self._decisions} decisions"
        self._ranges.update(recording.trajectory_ranges(prefix, states))
        self._states, self._forces = [], []


def _id_conflict(option: str, fixed: Any, given: Any) -> str:
    """The error of an option that contradicts what the registered id fixes."""
    ids = [i for i, (_, fx) in IDS.items() if fx.get(option) == given]
    other = f"; the ids for {option}={given!r}: {', '.join(ids)}" if ids else ""
    return (
        f"this id fixes {option}={fixed!r} (its action space); got {option}={given!r}{other} (or build "
        f"cgpann.envs.DoublePoleEnv({option}={given!r}) directly)"
    )


def register() -> None:
    """Register every id of ``IDS`` (idempotent), each with a 100,000-decision ``max_episode_steps``."""
    for env_id, (kwargs, fixed) in IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="cgpann.envs:DoublePoleEnv",
                max_episode_steps=TASK.goal,
                reward_threshold=float(TASK.goal),
                kwargs={**kwargs, "id_options": dict(fixed)},
            )


register()
