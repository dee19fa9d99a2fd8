"""A neural network in evaluation order, feedforward or recurrent: the one controller form the simulators run.

A CGPANN genome decodes to a :class:`Network` (only its active nodes, in order);
the fixed-topology baselines and the other methods' genomes build one directly. The
value buffer a network reads is ``[inputs..., node 0, node 1, ...]``: node j writes
slot ``n_inputs + j`` and may read any earlier slot. A recurrent network's buffer goes
on with ``[node 0, node 1, ...]`` at the previous decision: slot ``n_inputs + K + m`` (K
nodes) holds node m's value one decision earlier, and any node may read it (itself
included). Those previous values are 0 at an episode's first decision: the state is
cleared at every episode start (every start of a generalization test included). A
network without such a source is feedforward and runs exactly as before. A node's value is
``f(bias + response * sum(weight * value))`` (CGPANN nodes: bias 0, response 1). The
controller's output is ``u = output_map[0] * mean(output slots) + output_map[1]``, and
the task turns it into a force (:mod:`cgpann.task`): bang-bang ``+F`` if ``u >= 0``
else ``-F`` (paper Section VI), or continuous ``F * clip(u, -1, 1)``.
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from cgpann.functions import ALL_FUNCTION_NAMES, apply_function, apply_numpy
from cgpann.task import PAPER, Task


class NetArrays(NamedTuple):
    """A network as the compiled loops read it (:meth:`Network.arrays`)."""

    functions: np.ndarray  # (K,) int64 function ids
    fan_in: np.ndarray  # (K,) int64
    sources: np.ndarray  # (K, A) int64 buffer slots
    weights: np.ndarray  # (K, A) float64
    biases: np.ndarray  # (K,) float64
    responses: np.ndarray  # (K,) float64
    outputs: np.ndarray  # (O,) int64 buffer slots averaged into u
    output_map: np.ndarray  # (2,) float64: u = output_map[0] * mean + output_map[1]


@dataclass(frozen=True, eq=False)
class Network:
    """Active neurons in evaluation order, as flat arrays the compiled loops read."""

    n_inputs: int
    functions: np.ndarray  # (K,) int64 function ids
    fan_in: np.ndarray  # (K,) int64 number of used connections of each node
    sources: np.ndarray  # (K, A) int64 buffer slots read (first fan_in[j] used)
    weights: np.ndarray  # (K, A) float64 weights (first fan_in[j] used)
    outputs: np.ndarray  # (O,) int64 buffer slots averaged into the output
    biases: np.ndarray | None = None  # (K,) float64 added to each node's weighted sum; None: zeros
    responses: np.ndarray | None = None  # (K,) float64 multiplying each node's weighted sum; None: ones
    output_map: tuple[float, float] = (1.0, 0.0)  # u = scale * mean(outputs) + offset
    check: InitVar[bool] = True  # False only for arrays our own decoder built
    _omap: np.ndarray = field(init=False, repr=False)
    recurrent: bool = field(init=False, default=False)  # some node reads a previous-decision value

    def __post_init__(self, check: bool) -> None:
        k = len(self.functions)
        cols = np.arange(self.sources.shape[1])[None, :]
        used = cols < np.asarray(self.fan_in)[:, None]
        object.__setattr__(self, "recurrent", bool(k and np.any(used & (self.sources >= self.n_inputs + k))))
        if self.biases is None:
            object.__setattr__(self, "biases", np.zeros(k))
        if self.responses is None:
            object.__setattr__(self, "responses", np.ones(k))
        object.__setattr__(self, "_omap", np.array(self.output_map, dtype=np.float64))
        if not check:
            return
        if self.biases.shape != (k,) or self.responses.shape != (k,) or self._omap.shape != (2,):
            raise ValueError("network biases, responses or output_map have the wrong shape")
        if self.sources.shape != self.weights.shape or self.sources.shape[0] != k:
            raise ValueError("network arrays disagree in shape")
        if len(self.outputs) == 0:
            raise ValueError("a network needs at least one output")
        if k and (self.functions.min() < 0 or self.functions.max() >= len(ALL_FUNCTION_NAMES)):
            raise ValueError(f"network node function ids must be in 0..{len(ALL_FUNCTION_NAMES) - 1}")
        limit = self.n_inputs + np.arange(k)[:, None]
        previous = (self.sources >= self.n_inputs + k) & (self.sources < self.n_inputs + 2 * k)
        bad = used & ((self.sources < 0) | ((self.sources >= limit) & ~previous))
        if bad.any():
            raise ValueError(
                f"node {int(np.argwhere(bad)[0][0])} reads a slot that is not computed before it and is not a node's "
                f"previous value (slots {self.n_inputs + k}..{self.n_inputs + 2 * k - 1})"
            )
        if np.any(self.outputs < 0) or np.any(self.outputs >= self.n_inputs + k):
            raise ValueError("an output points outside the network")

    @property
    def n_nodes(self) -> int:
        """Number of neurons computed per decision."""
        return len(self.functions)

    def key(self) -> bytes:
        """Bytes that are equal exactly when two networks compute the same thing."""
        used = np.arange(self.sources.shape[1])[None, :] < self.fan_in[:, None]
        parts = (
            np.int64(self.n_inputs),
            self.functions,
            self.fan_in,
            self.outputs,
            self.sources[used],
            self.weights[used],
            self.biases,
            self.responses,
            self._omap,
        )
        return b"|".join(np.ascontiguousarray(p).tobytes() for p in parts)

    def arrays(self) -> NetArrays:
        """The network as the compiled loops take it."""
        return NetArrays(
            self.functions,
            self.fan_in,
            self.sources,
            self.weights,
            self.biases,
            self.responses,
            self.outputs,
            self._omap,
        )

    @property
    def buffer_size(self) -> int:
        """Slots of the value buffer: inputs and nodes, and the nodes' previous values if recurrent."""
        return self.n_inputs + (2 if self.recurrent else 1) * self.n_nodes

    def output(self, state: np.ndarray, task: Task = PAPER) -> float:
        """The controller output u for one physics state (plain numpy reference path; feedforward networks)."""
        if self.recurrent:
            raise ValueError(
                "a recurrent network's output depends on its state: use cgpann.network.ReferenceController"
            )
        index, scale = task.control()[:2]
        if len(index) != self.n_inputs:
            raise ValueError(f"the network has {self.n_inputs} inputs but the task gives {len(index)}")
        state = np.asarray(state, dtype=np.float64)
        buf = np.empty(self.n_inputs + self.n_nodes)
        buf[: self.n_inputs] = np.where(index >= 0, state[np.maximum(index, 0)] * scale, scale)
        for j in range(self.n_nodes):
            n = self.fan_in[j]
            z = float(np.dot(self.weights[j, :n], buf[self.sources[j, :n]]))
            buf[self.n_inputs + j] = apply_numpy(
                int(self.functions[j]), np.float64(self.biases[j] + self.responses[j] * z)
            )
        return float(self._omap[0] * np.mean(buf[self.outputs]) + self._omap[1])

    def force(self, state: np.ndarray, task: Task = PAPER) -> float:
        """The force the task applies for one state (plain numpy reference path)."""
        u = self.output(state, task)
        f = float(task.force_magnitude)
        if task.force == "bang-bang":
            return f if u >= 0.0 else -f
        return f * min(1.0, max(-1.0, u))


class ReferenceController:
    """A network run decision by decision in plain Python (floats, sums in source order): the recurrence reference.

    ``reset()`` clears the state (the previous node values) as an episode start does.
    """

    def __init__(self, network: Network, task: Task) -> None:
        index, scale = task.control()[:2]
        if len(index) != network.n_inputs:
            raise ValueError(f"the network has {network.n_inputs} inputs but the task gives {len(index)}")
        self.network, self.task = network, task
        self.index, self.scale = [int(i) for i in index], [float(c) for c in scale]
        self.reset()

    def reset(self) -> None:
        """Clear the previous node values (0 at an episode's first decision)."""
        self.previous = [0.0] * self.network.n_nodes

    def force(self, state: np.ndarray) -> float:
        """The force for one state; the node values are kept for the next decision."""
        from cgpann.functions import apply_function

        n = self.network
        fn = getattr(apply_function, "py_func", apply_function)
        n_in, k = n.n_inputs, n.n_nodes
        values = [
            self.scale[i] if self.index[i] < 0 else float(state[self.index[i]]) * self.scale[i] for i in range(n_in)
        ]
        values += [0.0] * k
        for j in range(k):
            z = 0.0
            for c in range(int(n.fan_in[j])):
                s = int(n.sources[j, c])
                v = self.previous[s - n_in - k] if s >= n_in + k else values[s]
                z += float(n.weights[j, c]) * v
            values[n_in + j] = fn(int(n.functions[j]), float(n.biases[j]) + float(n.responses[j]) * z)
        self.previous = values[n_in:]
        total = 0.0
        for o in n.outputs:
            total += values[int(o)]
        u = float(n.output_map[0]) * (total / len(n.outputs)) + float(n.output_map[1])
        f = float(self.task.force_magnitude)
        if self.task.force == "bang-bang":
            return f if u >= 0.0 else -f
        return f * min(1.0, max(-1.0, u))


def reference_episode(sim, network: Network, start: np.ndarray, max_steps: int) -> int:
    """Decisions survived from start, the network run by :class:`ReferenceController` and sim.decision."""
    ctrl = sim.task.control()
    controller = ReferenceController(network, sim.task)
    state = np.array(start, dtype=np.float64)
    if failed(state, ctrl):
        return 0
    for t in range(max_steps):
        if sim.decision(state, controller.force(state), state, t == 0):
            return t
    return max_steps


@numba.njit(cache=True, inline="always")
def network_buffer(ctrl, net):
    """The value buffer of an episode: n_inputs + n_nodes slots, or zeros for them and the previous values if recurrent."""
    n_in, k = ctrl.in_index.shape[0], net.functions.shape[0]
    size = n_in + k
    for j in range(k):
        for c in range(net.fan_in[j]):
            if net.sources[j, c] >= size:
                return np.zeros(size + k)
    return np.empty(size)


@numba.njit(cache=True)
def network_force(state, buf, net, ctrl):
    """Compiled :meth:`Network.force`: ``net`` from Network.arrays(), ``ctrl`` from Task.control().

    buf is from :func:`network_buffer`: scratch of n_inputs + n_nodes slots, or for a recurrent
    network also the previous node values (kept from call to call: the network's state).
    """
    functions, fan_in, sources, weights, biases, responses, outputs, omap = net
    in_index, in_scale, force_mode, magnitude = ctrl.in_index, ctrl.in_scale, ctrl.force_mode, ctrl.force
    n_in = in_index.shape[0]
    n_nodes = functions.shape[0]
    if buf.shape[0] > n_in + n_nodes:  # recurrent: the node values of the previous decision
        for j in range(n_nodes):
            buf[n_in + n_nodes + j] = buf[n_in + j]
    for k in range(n_in):
        i = in_index[k]
        buf[k] = in_scale[k] if i < 0 else state[i] * in_scale[k]
    for j in range(functions.shape[0]):
        z = 0.0
        for c in range(fan_in[j]):
            z += weights[j, c] * buf[sources[j, c]]
        buf[n_in + j] = apply_function(functions[j], biases[j] + responses[j] * z)
    total = 0.0
    for o in range(outputs.shape[0]):
        total += buf[outputs[o]]
    u = omap[0] * (total / outputs.shape[0]) + omap[1]
    if force_mode == 0:
        return magnitude if u >= 0.0 else -magnitude
    if u > 1.0:
        u = 1.0
    elif u < -1.0:
        u = -1.0
    return magnitude * u


@numba.njit(cache=True, inline="always")
def failed(state, ctrl):
    """True when the cart left the track or a pole fell past the angle limit (a NaN x or angle fails too).

    Velocities are not looked at, except with no angle limit: then a non-finite angle or cart velocity fails.
    """
    x_limit, angle_limit = ctrl.track_limit, ctrl.angle_limit
    ok = abs(state[0]) <= x_limit and abs(state[2]) <= angle_limit and abs(state[4]) <= angle_limit
    if angle_limit == np.inf:  # no angle failure: still fail on a non-finite state
        ok = ok and np.isfinite(state[2]) and np.isfinite(state[4]) and np.isfinite(state[1])
    return not ok
