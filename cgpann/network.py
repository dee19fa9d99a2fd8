"""A feedforward neural network in evaluation order: the one controller form the simulators run.

A CGPANN genome decodes to a :class:`Network` (only its active nodes, in order);
the fixed-topology baselines build one directly. The value buffer a network reads
is ``[inputs..., node 0, node 1, ...]``: node j writes slot ``n_inputs + j`` and may
read any earlier slot. The controller output is the mean of the output slots and
the force is ``+F`` if that mean is >= 0, else ``-F`` (paper Section VI).
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass

import numba
import numpy as np

from cgpann.functions import apply_function, apply_numpy
from cgpann.params import NETWORK_INPUT_ORDER, TASK

INPUT_ORDER = np.array(NETWORK_INPUT_ORDER, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Network:
    """Active neurons in evaluation order, as flat arrays the compiled loops read."""

    n_inputs: int
    functions: np.ndarray  # (K,) int64 function ids
    fan_in: np.ndarray  # (K,) int64 number of used connections of each node
    sources: np.ndarray  # (K, A) int64 buffer slots read (first fan_in[j] used)
    weights: np.ndarray  # (K, A) float64 weights (first fan_in[j] used)
    outputs: np.ndarray  # (O,) int64 buffer slots averaged into the output
    check: InitVar[bool] = True  # False only for arrays our own decoder built

    def __post_init__(self, check: bool) -> None:
        if not check:
            return
        k = len(self.functions)
        if self.sources.shape != self.weights.shape or self.sources.shape[0] != k:
            raise ValueError("network arrays disagree in shape")
        if len(self.outputs) == 0:
            raise ValueError("a network needs at least one output")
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
        parts = (np.int64(self.n_inputs), self.functions, self.fan_in, self.outputs,
                 self.sources[used], self.weights[used])  # fmt: skip
        return b"|".join(np.ascontiguousarray(p).tobytes() for p in parts)

    def arrays(self) -> tuple:
        """The arrays in the order the compiled loops take them."""
        return (self.functions, self.fan_in, self.sources, self.weights, self.outputs)

    def output(self, state: np.ndarray) -> float:
        """Mean network output for one physics state (plain numpy reference path)."""
        buf = np.empty(self.n_inputs + self.n_nodes)
        buf[: self.n_inputs] = np.asarray(state, dtype=np.float64)[INPUT_ORDER[: self.n_inputs]]
        for j in range(self.n_nodes):
            n = self.fan_in[j]
            z = float(np.dot(self.weights[j, :n], buf[self.sources[j, :n]]))
            buf[self.n_inputs + j] = apply_numpy(int(self.functions[j]), np.float64(z))
        return float(np.mean(buf[self.outputs]))

    def force(self, state: np.ndarray, magnitude: float = TASK.force) -> float:
        """Bang-bang force for one state: +magnitude if the output is >= 0, else -magnitude."""
        return magnitude if self.output(state) >= 0.0 else -magnitude


@numba.njit(cache=True)
def network_force(state, buf, functions, fan_in, sources, weights, outputs, magnitude):
    """Compiled :meth:`Network.force`: buf is scratch of size n_inputs + n_nodes."""
    n_in = buf.shape[0] - functions.shape[0]
    for k in range(n_in):
        buf[k] = state[INPUT_ORDER[k]]
    for j in range(functions.shape[0]):
        z = 0.0
        for c in range(fan_in[j]):
            z += weights[j, c] * buf[sources[j, c]]
        buf[n_in + j] = apply_function(functions[j], z)
    total = 0.0
    for o in range(outputs.shape[0]):
        total += buf[outputs[o]]
    return magnitude if total / outputs.shape[0] >= 0.0 else -magnitude


@numba.njit(cache=True, inline="always")
def failed(state, x_limit, angle_limit):
    """True when the cart left the track, a pole fell, or the state is not finite."""
    return not (abs(state[0]) <= x_limit and abs(state[2]) <= angle_limit and abs(state[4]) <= angle_limit)
