"""Start states against the published numbers, and the generalization count against an independent count.

Gruau et al.'s grid (paper Section VIII; shared/reference/facts.md section 2): each of
x, x_dot, theta1, theta1_dot takes the levels {0.05, 0.25, 0.5, 0.75, 0.95} mapped
linearly onto [-a, a], i.e. (2 level - 1) a, with a = 2.16 m, 1.35 m/s, 0.06283152 rad
(3.6 deg) and 0.15009752 rad/s (8.6 deg/s); the short pole at rest at 0; all 5^4
combinations. The numbers below are written out from those ranges, not computed by
the package.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cgpann.champion import load_champion
from cgpann.functions import apply_numpy
from cgpann.generalize import generalization
from cgpann.params import TASK
from cgpann.physics import make_backend
from cgpann.starts import CANONICAL, RANDOM_THETA, RANDOM_X, ZERO, fixed_start, gruau_starts, random_start

REPO = Path(__file__).resolve().parent.parent

# (2 level - 1) a for levels 0.05, 0.25, 0.5, 0.75, 0.95: -0.9 a, -0.5 a, 0, 0.5 a, 0.9 a
PUBLISHED = {
    0: [-1.944, -1.08, 0.0, 1.08, 1.944],  # x, a = 2.16 m
    1: [-1.215, -0.675, 0.0, 0.675, 1.215],  # x_dot, a = 1.35 m/s
    2: [-0.056548368, -0.03141576, 0.0, 0.03141576, 0.056548368],  # theta1, a = 0.06283152 rad
    3: [-0.135087768, -0.07504876, 0.0, 0.07504876, 0.135087768],  # theta1_dot, a = 0.15009752 rad/s
}


def test_gruau_grid_levels_are_the_published_half_ranges():
    s = gruau_starts()
    assert s.shape == (625, 6)
    for axis, values in PUBLISHED.items():
        assert np.allclose(np.unique(s[:, axis]), values, rtol=1e-12, atol=1e-15), axis
        for v in values:
            assert np.sum(np.isclose(s[:, axis], v, rtol=1e-12, atol=1e-15)) == 125  # each level in 5^3 states
    assert np.array_equal(s[:, 4:], np.zeros((625, 2)))  # the short pole at rest, upright
    assert len({tuple(row) for row in s[:, :4]}) == 625  # every combination once
    assert math.degrees(0.06283152) == pytest.approx(3.6, abs=1e-4)  # Gruau rounds 3.6 deg to 7 digits
    assert math.degrees(0.15009752) == pytest.approx(8.6, abs=1e-4)


def test_fixed_and_random_starts_are_the_papers():
    assert np.array_equal(fixed_start("zero"), np.zeros(6)) and np.array_equal(ZERO, np.zeros(6))
    assert np.array_equal(CANONICAL, [0.0, 0.0, 0.07, 0.0, 0.0, 0.0])  # the canonical long pole at ~4 deg
    assert np.array_equal(fixed_start("canonical"), CANONICAL)
    assert (RANDOM_X, RANDOM_THETA) == (2.4, 0.6)  # paper Section VI
    rng = np.random.default_rng(0)
    draws = np.array([random_start(rng) for _ in range(4000)])
    assert np.all(draws[:, [1, 3, 5]] == 0.0)
    for axis, half in ((0, 2.4), (2, 0.6), (4, 0.6)):
        assert np.all(np.abs(draws[:, axis]) < half) and np.abs(draws[:, axis]).max() > 0.99 * half
        assert abs(draws[:, axis].mean()) < 4 * half / math.sqrt(3 * 4000)  # uniform: sd a / sqrt(3)
    with pytest.raises(ValueError, match="no fixed start"):
        fixed_start("random")


# ---------------------------------------------------------------- generalization, counted independently


def survivors(net, sim, starts: np.ndarray, steps: int) -> np.ndarray:
    """Decisions survived by each start, stepped here: a vectorised network, RK4 on the backend's accelerations.

    The force rule (paper Section VI: +F if u >= 0 else -F, raw inputs in the paper's order), the
    integrator (two RK4 steps of 0.01 s, in the compiled code's order of operations, so the same
    arithmetic) and the failure rule (|x| > 2.4 or |theta_i| > 0.628329) are written out here.
    """
    n = len(starts)
    s = starts.astype(np.float64).copy()
    alive = np.ones(n, bool)
    count = np.zeros(n, np.int64)
    h = TASK.decision_interval / 2
    order = [0, 1, 2, 4, 3, 5]  # network inputs (paper order): x, x_dot, theta1, theta2, theta1_dot, theta2_dot

    def failed(y):
        return (
            (np.abs(y[:, 0]) > TASK.track_limit)
            | (np.abs(y[:, 2]) > TASK.angle_limit)
            | (np.abs(y[:, 4]) > TASK.angle_limit)
        )

    alive &= ~failed(s)
    for _ in range(steps):
        buf = np.empty((n, net.n_inputs + net.n_nodes))
        buf[:, : net.n_inputs] = s[:, order]
        for j in range(net.n_nodes):
            k = net.fan_in[j]
            z = np.zeros(n)
            for c in range(k):
                z = z + net.weights[j, c] * buf[:, net.sources[j, c]]
            buf[:, net.n_inputs + j] = apply_numpy(int(net.functions[j]), net.biases[j] + net.responses[j] * z)
        u = buf[:, net.outputs].sum(axis=1) / len(net.outputs)
        f = np.where(u >= 0.0, TASK.force, -TASK.force)
        for _ in range(2):
            x, xd, t1, t1d, t2, t2d = s.T
            a1 = sim.accelerations(s, f)
            hh = 0.5 * h
            xd2, t1d2, t2d2 = xd + hh * a1[:, 0], t1d + hh * a1[:, 1], t2d + hh * a1[:, 2]
            a2 = sim.accelerations(np.stack([x, xd2, t1 + hh * t1d, t1d2, t2 + hh * t2d, t2d2], 1), f)
            xd3, t1d3, t2d3 = xd + hh * a2[:, 0], t1d + hh * a2[:, 1], t2d + hh * a2[:, 2]
            a3 = sim.accelerations(np.stack([x, xd3, t1 + hh * t1d2, t1d3, t2 + hh * t2d2, t2d3], 1), f)
            xd4, t1d4, t2d4 = xd + h * a3[:, 0], t1d + h * a3[:, 1], t2d + h * a3[:, 2]
            a4 = sim.accelerations(np.stack([x, xd4, t1 + h * t1d3, t1d4, t2 + h * t2d3, t2d4], 1), f)
            h6 = h / 6.0
            s = np.stack(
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
        alive &= ~failed(s)
        count += alive
        if not alive.any():
            break
    return count


CHAMPION = "results/study-analytic/runs/II-5x5-r0.1-o1/seed-0.champion.json"  # 188 of 625 in the study


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")  # sigmoid(-inf) = 0 is the intended value
def test_generalization_count_matches_an_independent_count(path=CHAMPION):
    champion = load_champion(REPO / path)
    sim = make_backend("analytic")
    net = champion.network()
    own = survivors(net, sim, gruau_starts(), 1000)
    got = generalization(champion, sim)
    assert got["total"] == 625 and got["steps"] == 1000
    assert got["successes"] == int(np.sum(own >= 1000))
    assert 0 < got["successes"] < 625  # a count that tells the two readings apart
    stored = json.loads((REPO / path.replace(".champion", "")).read_text())["generalization"]["successes"]
    assert got["successes"] == stored  # the committed study counted the same
