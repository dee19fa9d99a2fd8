"""Neuron transfer functions: CGPANN's sigmoid and tanh (paper Section IV), and neat-python 2.0.0's.

Ids 0 and 1 are the CGPANN node functions a genome's function gene chooses from
(:data:`FUNCTION_NAMES`). Ids from 2 on are the activation functions of neat-python
2.0.0 (``neat/activations.py``), computed exactly as it computes them (the same
clamps and steepness, the same libm calls), so a NEAT genome translated into a
:class:`~cgpann.network.Network` gives neat-python's outputs to round-off.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# Function ids as stored in genomes and champion files; the order is part of the format.
FUNCTION_NAMES = ("sigmoid", "tanh")  # CGPANN's node functions (the function gene's choices)
SIGMOID, TANH = 0, 1
# neat-python 2.0.0's activations, under their neat names prefixed "neat-".
NEAT_FUNCTION_NAMES = (
    "neat-sigmoid",
    "neat-tanh",
    "neat-identity",
    "neat-relu",
    "neat-clamped",
    "neat-sin",
    "neat-gauss",
    "neat-abs",
)
ALL_FUNCTION_NAMES = FUNCTION_NAMES + NEAT_FUNCTION_NAMES
NEAT_SIGMOID, NEAT_TANH, NEAT_IDENTITY, NEAT_RELU, NEAT_CLAMPED, NEAT_SIN, NEAT_GAUSS, NEAT_ABS = range(2, 10)


@numba.njit(cache=True, inline="always")
def apply_function(fn: int, z: float) -> float:
    """Apply node function ``fn`` (see ALL_FUNCTION_NAMES) to the node's input z."""
    if fn == SIGMOID:  # 1 / (1 + exp(-z)) for z >= 0, exp(z) / (1 + exp(z)) below: one exp, no branch on z
        e = math.exp(-abs(z))
        return (1.0 if z >= 0.0 else e) / (1.0 + e)
    if fn == TANH:
        return math.tanh(z)
    if fn == NEAT_SIGMOID:
        z = max(-60.0, min(60.0, 5.0 * z))
        return 1.0 / (1.0 + math.exp(-z))
    if fn == NEAT_TANH:
        z = max(-60.0, min(60.0, 2.5 * z))
        return math.tanh(z)
    if fn == NEAT_IDENTITY:
        return z
    if fn == NEAT_RELU:
        return z if z > 0.0 else 0.0
    if fn == NEAT_CLAMPED:
        return max(-1.0, min(1.0, z))
    if fn == NEAT_SIN:
        z = max(-60.0, min(60.0, 5.0 * z))
        return math.sin(z)
    if fn == NEAT_GAUSS:
        z = max(-3.4, min(3.4, z))
        return math.exp(-5.0 * z**2)
    return abs(z)  # NEAT_ABS


def apply_numpy(fn: int, z: np.ndarray) -> np.ndarray:
    """Vectorised reference of :func:`apply_function`, for readers and tests."""
    z = np.asarray(z, dtype=np.float64)
    if fn == SIGMOID:
        return 1.0 / (1.0 + np.exp(-z))
    if fn == TANH:
        return np.tanh(z)
    if fn == NEAT_SIGMOID:
        return 1.0 / (1.0 + np.exp(-np.clip(5.0 * z, -60.0, 60.0)))
    if fn == NEAT_TANH:
        return np.tanh(np.clip(2.5 * z, -60.0, 60.0))
    if fn == NEAT_IDENTITY:
        return z
    if fn == NEAT_RELU:
        return np.where(z > 0.0, z, 0.0)
    if fn == NEAT_CLAMPED:
        return np.clip(z, -1.0, 1.0)
    if fn == NEAT_SIN:
        return np.sin(np.clip(5.0 * z, -60.0, 60.0))
    if fn == NEAT_GAUSS:
        return np.exp(-5.0 * np.clip(z, -3.4, 3.4) ** 2)
    if fn == NEAT_ABS:
        return np.abs(z)
    raise ValueError(f"unknown node function id {fn}; known: {list(enumerate(ALL_FUNCTION_NAMES))}")
