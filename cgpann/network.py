"""A feedforward neural network in evaluation order: the one controller form the simulators run.

A CGPANN genome decodes to a :class:`Network` (only its active nodes, in order);
the fixed-topology baselines and the other methods' genomes build one directly. The
value buffer a network reads is ``[inputs..., node 0, node 1, ...]``: node j writes
slot ``n_inputs + j`` and may read any earlier slot. A node's value is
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

    def __post_init__(self, check: bool) -> None:
        k = len(self.functions)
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
        cols = np.arange(self.sources.shape[1])[None, :]
        used = cols < self.fan_in[:, None]
        limit = self.n_inputs + np.arange(k)[:, None]
        bad = used & ((self.sources < 0) | (self.sources >= limit))
        if bad.any():
            raise ValueError(f"node {int(np.argwhere(bad)[0][0])} reads a slot that is not computed before it")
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

    def output(self, state: np.ndarray, task: Task = PAPER) -> float:
        """The controller output u for one physics state (plain numpy reference path)."""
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


@numba.njit(cache=True)
def network_force(state, buf, net, ctrl):
    """Compiled :meth:`Network.force`: ``net`` from Network.arrays(), ``ctrl`` from Task.control().

    buf is scratch of size n_inputs + n_nodes.
    """
    functions, fan_in, sources, weights, biases, responses, outputs, omap = net
    in_index, in_scale, force_mode, magnitude = ctrl.in_index, ctrl.in_scale, ctrl.force_mode, ctrl.force
    n_in = buf.shape[0] - functions.shape[0]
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
    """True when the cart left the track, a pole fell past the task's angle limit, or the state is not finite."""
    x_limit, angle_limit = ctrl.track_limit, ctrl.angle_limit
    ok = abs(state[0]) <= x_limit and abs(state[2]) <= angle_limit and abs(state[4]) <= angle_limit
    if angle_limit == np.inf:  # no angle failure: still fail on a non-finite state
        ok = ok and np.isfinite(state[2]) and np.isfinite(state[4]) and np.isfinite(state[1])
    return not ok
