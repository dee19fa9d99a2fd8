"""The interface both physics backends share: the public methods and their checks, once.

A backend is a set of compiled kernels (:class:`Kernels`) and the physics arguments they
take (:meth:`Backend.physics`, a named tuple of :mod:`cgpann.physics.kernels`). This class
checks every input and calls them; a backend module implements only the kernels, its
configuration and what its simulator's warnings mean.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from cgpann.network import NetArrays, Network
from cgpann.params import TASK
from cgpann.physics import kernels
from cgpann.task import Task

DEFAULT_SUBSTEPS = {"rk4": 2, "euler": 1, "semi-implicit": 2}


class PhysicsError(ValueError):
    """A request the physics layer cannot honour (bad state, unknown integrator, ...)."""


def check_states(states: np.ndarray, name: str = "state") -> np.ndarray:
    """Return states as a float64 (N, 6) array, or raise naming the shape or value problem."""
    a = np.asarray(states, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 6:
        raise PhysicsError(
            f"{name} must have shape (6,) or (N, 6) as (x, x_dot, theta1, theta1_dot, "
            f"theta2, theta2_dot); got shape {np.shape(states)}"
        )
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise PhysicsError(f"{name} has a non-finite value at index {tuple(int(i) for i in bad)}")
    return np.ascontiguousarray(a)


def check_forces(forces: np.ndarray, n: int | None = None) -> np.ndarray:
    """Return forces as a finite float64 (T,) array, or raise naming the problem."""
    f = np.asarray(forces, dtype=np.float64)
    if f.ndim != 1 or (n is not None and f.shape[0] != n):
        want = f"({n},)" if n is not None else "(T,)"
        raise PhysicsError(f"forces must have shape {want}; got shape {np.shape(forces)}")
    if not np.all(np.isfinite(f)):
        raise PhysicsError(f"forces has a non-finite value at index {int(np.argmax(~np.isfinite(f)))}")
    return np.ascontiguousarray(f)


def check_steps(max_steps: int) -> int:
    """Return a positive decision count, or raise."""
    if int(max_steps) != max_steps or max_steps < 1:
        raise PhysicsError(f"the number of decisions must be a positive integer; got {max_steps!r}")
    return int(max_steps)


def check_network(network: Network, task: Task) -> NetArrays:
    """The network's arrays for the compiled loops, or raise if its inputs do not match the task's."""
    if network.n_inputs != task.n_inputs:
        raise PhysicsError(
            f"the network reads {network.n_inputs} inputs but the task gives {task.n_inputs} "
            f"({', '.join(task.input_names)})"
        )
    return network.arrays()


class Kernels(NamedTuple):
    """A backend's compiled functions; each takes the backend's physics arguments first.

    - ``episode(phys, ctrl, net, start, max_steps) -> int``: decisions survived (registered
      with :func:`cgpann.physics.kernels.register_episode`);
    - ``decision(phys, ctrl, state, force, out, restart) -> bool``: one decision into out,
      True if out fails the task;
    - ``trajectory(phys, ctrl, net, start, max_steps, states, forces) -> int``: the closed loop
      into states/forces, the decisions run, or -(t + 1) if the simulator warned on decision t;
    - ``rollout(phys, s0, forces, out) -> int``: open loop into out, -1, or the decision warned on;
    - ``accelerations(phys, states, forces, out) -> int``: into out, -1, or the state warned on.
    """

    episode: object
    decision: object
    trajectory: object
    rollout: object
    accelerations: object


class Backend(ABC):
    """A double-pole simulator: open-loop rollouts and closed-loop controller evaluation.

    Each force is held for one decision of ``TASK.decision_interval`` seconds, which
    the integrator covers in ``substeps`` steps. The backend simulates one
    :class:`~cgpann.task.Task` (``self.task``): its equations and cart friction shape the
    physics, its force rule, inputs and limits the closed loop.
    """

    name: ClassVar[str]
    integrators: ClassVar[tuple[str, ...]]
    cart_friction_modes: ClassVar[tuple[str, ...]]
    kernels: ClassVar[Kernels]
    integrator: str
    substeps: int
    task: Task

    def _configure(self, integrator: str, substeps: int | None, task: Task) -> None:
        """Check and set the integrator, substeps and task (PhysicsError naming what this backend offers)."""
        if integrator not in self.integrators:
            raise PhysicsError(
                f"unknown integrator {integrator!r} for the {self.name} backend; choose one of {self.integrators}"
            )
        if task.cart_friction not in self.cart_friction_modes:
            raise PhysicsError(
                f"cart_friction {task.cart_friction!r} is not offered by the {self.name} backend; "
                f"choose one of {self.cart_friction_modes}"
            )
        self.integrator = integrator
        self.substeps = DEFAULT_SUBSTEPS[integrator] if substeps is None else int(substeps)
        if self.substeps < 1:
            raise PhysicsError(f"substeps must be >= 1; got {substeps}")
        self.task = task
        self._ctrl = task.control()

    @abstractmethod
    def physics(self) -> tuple:
        """The physics arguments the kernels take (a named tuple); fetch it again before each chunk of work."""

    def warning_error(self, where: str) -> PhysicsError:
        """The error for a kernel that stopped on a simulator warning ``where`` (e.g. "on decision 3")."""
        return PhysicsError(f"the {self.name} simulator warned {where}")

    @property
    def cart_friction(self) -> str:
        """The cart friction law simulated (the task's)."""
        return self.task.cart_friction

    def _steps(self, max_steps: int | None) -> int:
        return check_steps(self.task.goal if max_steps is None else max_steps)

    @property
    def step_size(self) -> float:
        """Integrator step in seconds (decision interval / substeps)."""
        return TASK.decision_interval / self.substeps

    def describe(self) -> dict:
        """The backend's configuration as JSON-ready values."""
        return {
            "backend": self.name,
            "integrator": self.integrator,
            "substeps": self.substeps,
            "step_size": self.step_size,
            "cart_friction": self.task.cart_friction,
            "equations": self.task.equations,
        }

    def kernel(self) -> tuple:
        """(episode, phys) for compiled callers: ``episode(phys, ctrl, net, start, max_steps) -> int``.

        ``episode`` is the numba function that runs one closed-loop episode (the rule of
        :meth:`evaluate`); ``ctrl`` is ``task.control()`` and ``net`` is ``Network.arrays()``.
        Compiled code calls :func:`cgpann.physics.kernels.closed_loop` with ``phys`` instead,
        which picks this episode from phys's type. Call again before each chunk of compiled work.
        """
        return self.kernels.episode, self.physics()

    def accelerations(self, states: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """(x_ddot, theta1_ddot, theta2_ddot) at (N, 6) states under (N,) forces."""
        s = check_states(states)
        f = check_forces(forces, len(s))
        out = np.empty((len(s), 3))
        bad = self.kernels.accelerations(self.physics(), s, f, out)
        if bad >= 0:
            raise self.warning_error(f"at state {bad}")
        return out

    def rollout(self, initial_state: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Integrate open loop: (6,) start and (T,) forces -> (T+1, 6) states."""
        s0 = check_states(initial_state, "initial_state")
        if len(s0) != 1:
            raise PhysicsError("rollout takes a single initial state of shape (6,)")
        f = check_forces(forces)
        out = np.empty((len(f) + 1, 6))
        bad = self.kernels.rollout(self.physics(), s0[0], f, out)
        if bad >= 0:
            raise self.warning_error(f"on decision {bad} of the rollout")
        return out

    def decision(self, state: np.ndarray, force: float, out: np.ndarray, restart: bool = False) -> bool:
        """One decision with ``force`` held, from ``state`` into ``out``; True if ``out`` fails the task.

        The per-decision path for callers that choose each force themselves (the Gymnasium
        env). It checks nothing: pass float64 C-contiguous (6,) arrays (``out`` may be
        ``state``) and a finite force. ``restart`` marks an episode's first decision, where
        MuJoCo resets its data as :meth:`evaluate` does, so a run of decisions reproduces
        :meth:`trajectory` and :meth:`rollout` bit for bit. A decision the simulator warns
        on fails, with ``out`` NaN.
        """
        return self.kernels.decision(self.physics(), self._ctrl, state, force, out, restart)

    def evaluate(self, network: Network, starts: np.ndarray, max_steps: int | None = None) -> np.ndarray:
        """Decisions each start state survives under the controller, capped at max_steps (None: the task's goal).

        A decision counts when the state after it is still within the track and angle
        limits; a start state already outside them survives 0 decisions. A decision the
        simulator warns on (MuJoCo: a bad number) fails the episode.
        """
        s = check_states(starts, "starts")
        out = np.empty(len(s), dtype=np.int64)
        net = check_network(network, self.task)
        kernels.evaluate(self.physics(), self._ctrl, net, s, self._steps(max_steps), out)
        return out

    def damping(
        self, network: Network, starts: np.ndarray, max_steps: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Damping episodes (cgpann.fitness) from each start: (decisions balanced, jiggle sums, fitnesses).

        ``max_steps`` None: the rule's 1,000 decisions. Computed by the compiled damping episode.
        """
        from cgpann.fitness import DAMPING_DECISIONS, DAMPING_WINDOW

        s = check_states(starts, "starts")
        net = check_network(network, self.task)
        phys = self.physics()
        if type(phys) not in kernels.DAMPING_EPISODES:
            raise PhysicsError(f"the {self.name} backend has no compiled damping episode")
        n = len(s)
        balanced, jiggle, fitness = np.empty(n, dtype=np.int64), np.empty(n), np.empty(n)
        steps = check_steps(DAMPING_DECISIONS if max_steps is None else max_steps)
        kernels.evaluate_damping(phys, self._ctrl, net, s, steps, DAMPING_WINDOW, balanced, jiggle, fitness)
        return balanced, jiggle, fitness

    def trajectory(
        self, network: Network, start: np.ndarray, max_steps: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closed-loop run until failure or max_steps: (T+1, 6) states and (T,) forces.

        The failing decision and its state are included, so T = evaluate(...) + 1 when
        the run fails and T = max_steps when it does not (T = 0 for a start already outside the limits).
        """
        s = check_states(start, "start")
        if len(s) != 1:
            raise PhysicsError("trajectory takes a single start state of shape (6,)")
        n = self._steps(max_steps)
        net = check_network(network, self.task)
        states, forces = np.empty((n + 1, 6)), np.empty(n)
        t = self.kernels.trajectory(self.physics(), self._ctrl, net, s[0], n, states, forces)
        if t < 0:
            raise self.warning_error(f"on decision {-t - 1} of the trajectory")
        return states[: t + 1].copy(), forces[:t].copy()
