"""Neuron transfer functions of CGPANN nodes (paper Section IV): sigmoid and tanh."""

from __future__ import annotations

import math

import numba
import numpy as np

# Function ids as stored in genomes and champion files; the order is part of the format.
FUNCTION_NAMES = ("sigmoid", "tanh")
SIGMOID, TANH = 0, 1


@numba.njit(cache=True, inline="always")
def apply_function(fn: int, z: float) -> float:
    """Apply node function ``fn`` (0 sigmoid, 1 tanh) to the weighted input sum z."""
    if fn == SIGMOID:
        if z >= 0.0:
            return 1.0 / (1.0 + math.exp(-z))
        e = math.exp(z)
        return e / (1.0 + e)
    return math.tanh(z)


def apply_numpy(fn: int, z: np.ndarray) -> np.ndarray:
    """Vectorised reference of :func:`apply_function`, for readers and tests."""
    if fn == SIGMOID:
        return 1.0 / (1.0 + np.exp(-z))
    if fn == TANH:
        return np.tanh(z)
    raise ValueError(f"unknown node function id {fn}; known: {list(enumerate(FUNCTION_NAMES))}")
