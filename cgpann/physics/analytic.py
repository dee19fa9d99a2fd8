"""The analytic backend: Wieland's equations integrated by compiled code."""

from __future__ import annotations

import numba
import numpy as np

from cgpann.fitness import jiggle, window_sum
from cgpann.network import failed, network_buffer, network_force
from cgpann.params import PHYSICS, CartPoleParams
from cgpann.physics import equations as eq
from cgpann.physics.base import Backend, Kernels
from cgpann.physics.kernels import AnalyticPhys, register_damping_episode, register_episode
from cgpann.task import PAPER, Task

CART_FRICTION_MODES = ("coulomb", "off")


@numba.njit(cache=True, nogil=True)
def episode(phys, ctrl, net, start, max_steps):
    """Decisions survived from one start under the network (0 if the start already fails)."""
    buf = network_buffer(ctrl, net)
    s = start.copy()
    t = 0
    if failed(s, ctrl):
        return 0
    while t < max_steps:
        f = network_force(s, buf, net, ctrl)
        eq.advance(s, f, phys.integrator, phys.substeps, phys.step, phys.params, s)
        if failed(s, ctrl):
            break
        t += 1
    return t


register_episode(AnalyticPhys, episode)


@numba.njit(cache=True, nogil=True)
def damping_episode(phys, ctrl, net, start, max_steps, window):
    """(decisions balanced, jiggle summed over the last ``window`` of them, oldest first): cgpann.fitness."""
    buf = network_buffer(ctrl, net)
    ring = np.zeros(window)
    s = start.copy()
    t = 0
    if failed(s, ctrl):
        return 0, 0.0
    while t < max_steps:
        f = network_force(s, buf, net, ctrl)
        eq.advance(s, f, phys.integrator, phys.substeps, phys.step, phys.params, s)
        if failed(s, ctrl):
            break
        ring[t % window] = jiggle(s)
        t += 1
    return t, window_sum(ring, t, window)


register_damping_episode(AnalyticPhys, damping_episode)


@numba.njit(cache=True, nogil=True)
def decision(phys, ctrl, state, force, out, restart):
    """One decision with force held from state into out; True if out fails the task."""
    eq.advance(state, force, phys.integrator, phys.substeps, phys.step, phys.params, out)
    return failed(out, ctrl)


@numba.njit(cache=True)
def trajectory(phys, ctrl, net, start, max_steps, states, forces):
    """Closed loop into states/forces; returns the decisions run (the failing one included)."""
    buf = network_buffer(ctrl, net)
    states[0] = start
    t = 0
    if failed(start, ctrl):
        return 0
    while t < max_steps:
        f = network_force(states[t], buf, net, ctrl)
        forces[t] = f
        eq.advance(states[t], f, phys.integrator, phys.substeps, phys.step, phys.params, states[t + 1])
        t += 1
        if failed(states[t], ctrl):
            break
    return t


@numba.njit(cache=True)
def rollout(phys, s0, forces, out):
    """Open loop into out ((T+1, 6) states); returns -1 (the equations never warn)."""
    out[0] = s0
    for t in range(forces.shape[0]):
        eq.advance(out[t], forces[t], phys.integrator, phys.substeps, phys.step, phys.params, out[t + 1])
    return -1


@numba.njit(cache=True)
def accelerations(phys, states, forces, out):
    """(x_ddot, theta1_ddot, theta2_ddot) at each state into out; returns -1 (the equations never warn)."""
    for i in range(states.shape[0]):
        s = states[i]
        a, b, c = eq.accelerations(s[1], s[2], s[3], s[4], s[5], forces[i], phys.params)
        out[i, 0], out[i, 1], out[i, 2] = a, b, c
    return -1


class AnalyticBackend(Backend):
    """Equations (1)-(4) integrated with rk4, the paper's explicit Euler, or semi-implicit Euler."""

    name = "analytic"
    integrators = eq.INTEGRATORS
    cart_friction_modes = CART_FRICTION_MODES
    kernels = Kernels(episode, decision, trajectory, rollout, accelerations)

    def __init__(
        self,
        integrator: str = "rk4",
        substeps: int | None = None,
        task: Task = PAPER,
        params: CartPoleParams = PHYSICS,
    ) -> None:
        self._configure(integrator, substeps, task)
        self.params = params
        self._p = eq.pack_params(params, cart_friction=task.cart_friction == "coulomb", equations=task.equations)
        self._phys = AnalyticPhys(eq.INTEGRATOR_IDS[integrator], self.substeps, self.step_size, self._p)

    def physics(self) -> AnalyticPhys:
        """The compiled kernels' physics arguments."""
        return self._phys
