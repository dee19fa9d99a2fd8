"""An independent closed loop for tests: the task's rules written out here, vectorised over many starts.

It shares only the backend's accelerations (checked against MuJoCo to round-off) and the node
functions' numpy reference; the input mapping, the force rule, the integrator (two RK4 steps
of 0.01 s per decision, in the compiled code's order of operations, so the same arithmetic)
and the failure rule are its own. Used to count generalization successes independently.
"""

from __future__ import annotations

import numpy as np

from cgpann.functions import apply_numpy
from cgpann.params import TASK
from cgpann.task import Task, task_of_champion

# Network inputs in the paper's order: x, x_dot, theta1, theta2, theta1_dot, theta2_dot (state indices).
ORDER = [0, 1, 2, 4, 3, 5]
# The canonical benchmark's scaling of those inputs: x / 4.8, x_dot / 2, theta / 0.52, theta_dot / 2.
SCALED = np.array([1 / 4.8, 1 / 2, 1 / 0.52, 1 / 0.52, 1 / 2, 1 / 2])


def champion_task(champion) -> Task:
    """The task a champion was evolved on (its meta)."""
    return task_of_champion(champion.meta)


def _forces(net, task: Task, s: np.ndarray) -> np.ndarray:
    n = len(s)
    buf = np.empty((n, net.n_inputs + net.n_nodes))
    scale = np.ones(6) if task.inputs == "raw" else SCALED
    buf[:, :6] = s[:, ORDER] * scale
    if task.bias_input is not None:
        buf[:, 6] = task.bias_input
    for j in range(net.n_nodes):
        z = np.zeros(n)
        for c in range(net.fan_in[j]):
            z = z + net.weights[j, c] * buf[:, net.sources[j, c]]
        with np.errstate(over="ignore"):  # sigmoid of a huge negative sum is 0, as intended
            buf[:, net.n_inputs + j] = apply_numpy(int(net.functions[j]), net.biases[j] + net.responses[j] * z)
    u = net.output_map[0] * (buf[:, net.outputs].sum(axis=1) / len(net.outputs)) + net.output_map[1]
    if task.force == "bang-bang":
        return np.where(u >= 0.0, task.force_magnitude, -task.force_magnitude)
    return task.force_magnitude * np.clip(u, -1.0, 1.0)


def _failed(task: Task, y: np.ndarray) -> np.ndarray:
    out = np.abs(y[:, 0]) > task.track_limit
    if task.angle_limit is not None:
        out |= (np.abs(y[:, 2]) > task.angle_limit) | (np.abs(y[:, 4]) > task.angle_limit)
    return out | ~np.all(np.isfinite(y), axis=1)


def _rk4(sim, s: np.ndarray, f: np.ndarray, h: float) -> np.ndarray:
    x, xd, t1, t1d, t2, t2d = s.T
    hh = 0.5 * h
    a1 = sim.accelerations(s, f)
    xd2, t1d2, t2d2 = xd + hh * a1[:, 0], t1d + hh * a1[:, 1], t2d + hh * a1[:, 2]
    a2 = sim.accelerations(np.stack([x, xd2, t1 + hh * t1d, t1d2, t2 + hh * t2d, t2d2], 1), f)
    xd3, t1d3, t2d3 = xd + hh * a2[:, 0], t1d + hh * a2[:, 1], t2d + hh * a2[:, 2]
    a3 = sim.accelerations(np.stack([x, xd3, t1 + hh * t1d2, t1d3, t2 + hh * t2d2, t2d3], 1), f)
    xd4, t1d4, t2d4 = xd + h * a3[:, 0], t1d + h * a3[:, 1], t2d + h * a3[:, 2]
    a4 = sim.accelerations(np.stack([x, xd4, t1 + h * t1d3, t1d4, t2 + h * t2d3, t2d4], 1), f)
    h6 = h / 6.0
    return np.stack(
        [
            x + h6 * (xd + 2.0 * xd2 + 2.0 * xd3 + xd4),
            xd + h6 * (a1[:, 0] + 2.0 * a2[:, 0] + 2.0 * a3[:, 0] + a4[:, 0]),
            t1 + h6 * (t1d + 2.0 * t1d2 + 2.0 * t1d3 + t1d4),
            t1d + h6 * (a1[:, 1] + 2.0 * a2[:, 1] + 2.0 * a3[:, 1] + a4[:, 1]),
            t2 + h6 * (t2d + 2.0 * t2d2 + 2.0 * t2d3 + t2d4),
            t2d + h6 * (a1[:, 2] + 2.0 * a2[:, 2] + 2.0 * a3[:, 2] + a4[:, 2]),
        ],
        1,
    )


def survivors(net, task: Task, sim, starts: np.ndarray, steps: int) -> np.ndarray:
    """Decisions survived from each start under the controller (analytic rk4 backend with 2 substeps only)."""
    if sim.name != "analytic" or sim.integrator != "rk4" or sim.substeps != 2:
        raise ValueError("the independent loop integrates as the analytic rk4 backend with 2 substeps")
    s = np.array(starts, dtype=np.float64)
    alive = ~_failed(task, s)
    count = np.zeros(len(s), np.int64)
    h = TASK.decision_interval / 2
    for _ in range(steps):
        if not alive.any():
            break
        f = _forces(net, task, s)
        for _ in range(2):
            s = _rk4(sim, s, f, h)
        alive &= ~_failed(task, s)
        count += alive
    return count


def generalization_successes(champion, steps: int = 1000) -> int:
    """Gruau starts from which the champion balances ``steps`` decisions on its own task, counted by this loop."""
    from cgpann.physics import make_backend
    from cgpann.starts import gruau_starts

    sim = make_backend("analytic", task=champion_task(champion))
    return int(np.sum(survivors(champion.network(), champion_task(champion), sim, gruau_starts(), steps) >= steps))
