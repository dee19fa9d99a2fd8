"""The fixed network whose weights CMA-ES and CoSyNE search: n_inputs -> H tanh -> 1 tanh, fully connected.

No biases of its own (like CGPANN nodes and the weight-only ES): on the canonical task
the constant 0.5 bias input gives every neuron one. ``hidden=0`` is a single tanh
neuron reading every input. The weight vector is the hidden weights row by row
(hidden neuron j reads inputs 0..n_inputs-1), then the output neuron's weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgpann.functions import TANH
from cgpann.network import Network


def n_weights(n_inputs: int, hidden: int) -> int:
    """Number of weights of the n_inputs -> hidden -> 1 network."""
    return n_inputs * hidden + hidden if hidden else n_inputs


def dense_network(w: np.ndarray, n_inputs: int, hidden: int) -> Network:
    """The Network of a weight vector (slots: inputs, hidden neurons, output neuron)."""
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (n_weights(n_inputs, hidden),):
        raise ValueError(f"expected {n_weights(n_inputs, hidden)} weights, got shape {w.shape}")
    h = hidden
    width = max(n_inputs, h, 1)
    sources = np.zeros((h + 1, width), dtype=np.int64)
    weights = np.zeros((h + 1, width))
    if h:
        sources[:h, :n_inputs] = np.arange(n_inputs)
        weights[:h, :n_inputs] = w[: n_inputs * h].reshape(h, n_inputs)
        sources[h, :h] = n_inputs + np.arange(h)
        weights[h, :h] = w[n_inputs * h :]
        fan_in = np.array([n_inputs] * h + [h], dtype=np.int64)
    else:
        sources[0, :n_inputs] = np.arange(n_inputs)
        weights[0, :n_inputs] = w
        fan_in = np.array([n_inputs], dtype=np.int64)
    functions = np.full(h + 1, TANH, dtype=np.int64)
    return Network(n_inputs, functions, fan_in, sources, weights, np.array([n_inputs + h], dtype=np.int64), check=False)


@dataclass(eq=False)
class WeightVector:
    """A candidate of a weight-search method: the weights of the fixed dense network."""

    weights: np.ndarray
    n_inputs: int
    hidden: int

    def network(self) -> Network:
        """The controller as the simulators run it."""
        return dense_network(self.weights, self.n_inputs, self.hidden)
