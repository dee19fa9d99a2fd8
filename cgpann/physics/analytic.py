"""The analytic backend: Wieland's equations integrated by compiled code."""

from __future__ import annotations

import numba
import numpy as np

from cgpann.network import Network, failed, network_force
from cgpann.params import PHYSICS, TASK, CartPoleParams
from cgpann.physics import equations as eq
from cgpann.physics.base import (
    DEFAULT_SUBSTEPS,
    Backend,
    PhysicsError,
    check_forces,
    check_states,
    check_steps,
)

CART_FRICTION_MODES = ("coulomb", "off")


@numba.njit(cache=True, nogil=True)
def _evaluate(starts, max_steps, integ, substeps, h, p, fns, fan, src, w, outs, fmag, xlim, alim, out):
    buf = np.empty(6 + fns.shape[0])
    s = np.empty(6)
    for i in range(starts.shape[0]):
        s[:] = starts[i]
        t = 0
        if not failed(s, xlim, alim):
            while t < max_steps:
                f = network_force(s, buf, fns, fan, src, w, outs, fmag)
                eq.advance(s, f, integ, substeps, h, p, s)
                if failed(s, xlim, alim):
                    break
                t += 1
        out[i] = t


@numba.njit(cache=True)
def _trajectory(start, max_steps, integ, substeps, h, p, fns, fan, src, w, outs, fmag, xlim, alim):
    states = np.empty((max_steps + 1, 6))
    forces = np.empty(max_steps)
    buf = np.empty(6 + fns.shape[0])
    states[0] = start
    t = 0
    if failed(start, xlim, alim):
        return states[:1], forces[:0]
    while t < max_steps:
        f = network_force(states[t], buf, fns, fan, src, w, outs, fmag)
        forces[t] = f
        eq.advance(states[t], f, integ, substeps, h, p, states[t + 1])
        t += 1
        if failed(states[t], xlim, alim):
            break
    return states[: t + 1], forces[:t]


class AnalyticBackend(Backend):
    """Equations (1)-(4) integrated with rk4, the paper's explicit Euler, or semi-implicit Euler."""

    name = "analytic"

    def __init__(
        self,
        integrator: str = "rk4",
        substeps: int | None = None,
        cart_friction: str = "coulomb",
        params: CartPoleParams = PHYSICS,
    ) -> None:
        if integrator not in eq.INTEGRATORS:
            raise PhysicsError(
                f"unknown integrator {integrator!r} for the analytic backend; choose one of {eq.INTEGRATORS}"
            )
        if cart_friction not in CART_FRICTION_MODES:
            raise PhysicsError(
                f"cart_friction {cart_friction!r} is not offered by the analytic backend; "
                f"choose one of {CART_FRICTION_MODES}"
            )
        self.integrator = integrator
        self.substeps = DEFAULT_SUBSTEPS[integrator] if substeps is None else int(substeps)
        if self.substeps < 1:
            raise PhysicsError(f"substeps must be >= 1; got {substeps}")
        self.cart_friction = cart_friction
        self.params = params
        self._p = eq.pack_params(params, cart_friction=cart_friction == "coulomb")
        self._integ = eq.INTEGRATOR_IDS[integrator]

    def accelerations(self, states: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """(x_ddot, theta1_ddot, theta2_ddot) from the equations at (N, 6) states."""
        s = check_states(states)
        return eq.derivatives_batch(s, check_forces(forces, len(s)), self._p)

    def rollout(self, initial_state: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Integrate open loop: (6,) start and (T,) forces -> (T+1, 6) states."""
        s0 = check_states(initial_state, "initial_state")
        if len(s0) != 1:
            raise PhysicsError("rollout takes a single initial state of shape (6,)")
        f = check_forces(forces)
        return eq.rollout_open_loop(s0[0], f, self._integ, self.substeps, self.step_size, self._p)

    def evaluate(self, network: Network, starts: np.ndarray, max_steps: int = TASK.goal) -> np.ndarray:
        """Decisions each start state survives under the controller, capped at max_steps."""
        s = check_states(starts, "starts")
        out = np.empty(len(s), dtype=np.int64)
        _evaluate(s, check_steps(max_steps), self._integ, self.substeps, self.step_size, self._p,
                  *network.arrays(), TASK.force, TASK.track_limit, TASK.angle_limit, out)  # fmt: skip
        return out

    def trajectory(
        self, network: Network, start: np.ndarray, max_steps: int = TASK.goal
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closed-loop run until failure or max_steps: (T+1, 6) states and (T,) forces."""
        s = check_states(start, "start")
        if len(s) != 1:
            raise PhysicsError("trajectory takes a single start state of shape (6,)")
        states, forces = _trajectory(s[0], check_steps(max_steps), self._integ, self.substeps,
                                     self.step_size, self._p, *network.arrays(), TASK.force,
                                     TASK.track_limit, TASK.angle_limit)  # fmt: skip
        return states.copy(), forces.copy()
