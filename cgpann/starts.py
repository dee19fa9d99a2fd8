"""Start states of the balancing task: zero, canonical, the paper's random range, Gruau's 625.

All states use the physics convention (x, x_dot, theta1, theta1_dot, theta2, theta2_dot).
"""

from __future__ import annotations

import itertools

import numpy as np

INITS = ("zero", "random", "canonical")
DRAWS = ("run", "evaluation")

ZERO = np.zeros(6)
CANONICAL = np.array([0.0, 0.0, 0.07, 0.0, 0.0, 0.0])  # long pole at 0.07 rad (about 4 deg)

# Paper Section VI: theta1, theta2 uniform in (-0.6, 0.6) rad, x in (-2.4, 2.4) m;
# velocities are not stated and start at 0.
RANDOM_X, RANDOM_THETA = 2.4, 0.6

# Gruau et al.'s generalization grid (paper Section VIII): 5 levels of each of
# x, x_dot, theta1, theta1_dot mapped onto these half-ranges; the short pole at rest.
GRUAU_LEVELS = (0.05, 0.25, 0.5, 0.75, 0.95)
PASS_MARK = 200  # a controller generalizes when it balances at least this many of the 625 starts (Gruau et al. 1996)
GRUAU_HALF_RANGES = {"x": 2.16, "x_dot": 1.35, "theta1": 0.06283152, "theta1_dot": 0.15009752}


def random_start(rng: np.random.Generator) -> np.ndarray:
    """One start drawn from the paper's random range."""
    s = np.zeros(6)
    s[0] = rng.uniform(-RANDOM_X, RANDOM_X)
    s[2] = rng.uniform(-RANDOM_THETA, RANDOM_THETA)
    s[4] = rng.uniform(-RANDOM_THETA, RANDOM_THETA)
    return s


def fixed_start(init: str) -> np.ndarray:
    """The zero or canonical start state."""
    if init == "zero":
        return ZERO.copy()
    if init == "canonical":
        return CANONICAL.copy()
    raise ValueError(f"init {init!r} has no fixed start state; choose one of {INITS}")


def gruau_starts() -> np.ndarray:
    """The 625 generalization start states, (625, 6)."""
    levels = np.array(GRUAU_LEVELS)
    axes = [(2.0 * levels - 1.0) * GRUAU_HALF_RANGES[k] for k in ("x", "x_dot", "theta1", "theta1_dot")]
    out = np.zeros((625, 6))
    for i, (x, xd, t1, t1d) in enumerate(itertools.product(*axes)):
        out[i, :4] = x, xd, t1, t1d
    return out
