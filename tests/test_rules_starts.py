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
from independent import champion_task, survivors

from cgpann.champion import load_champion
from cgpann.generalize import generalization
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
    assert random_start(rng).shape == (6,)
    for bad in ("random", "bogus", "zz", ""):  # names on either side of "zero" and "canonical" in string order
        with pytest.raises(ValueError, match="no fixed start"):
            fixed_start(bad)


# ---------------------------------------------------------------- generalization, counted independently


CHAMPION = "results/study-analytic/runs/II-5x5-r0.1-o1/seed-0.champion.json"  # 188 of 625 in the study


@pytest.mark.filterwarnings("ignore:overflow encountered in exp")  # sigmoid(-inf) = 0 is the intended value
def test_generalization_count_matches_an_independent_count(path=CHAMPION):
    champion = load_champion(REPO / path)
    sim = make_backend("analytic")
    net = champion.network()
    own = survivors(net, champion_task(champion), sim, gruau_starts(), 1000)
    got = generalization(champion, sim)
    assert got["total"] == 625 and got["steps"] == 1000
    assert got["successes"] == int(np.sum(own >= 1000))
    assert 0 < got["successes"] < 625  # a count that tells the two readings apart
    stored = json.loads((REPO / path.replace(".champion", "")).read_text())["generalization"]["successes"]
    assert got["successes"] == stored  # the committed study counted the same


def test_a_controller_passes_gruaus_test_at_200_of_625_starts():
    # facts.md section 2: the classic pass mark is 200 of the 625 starts (a controller passes at >= 200).
    # Counted through the code that applies it: the report's generalization statistics.
    from analysis.report import generalization_stats

    stats = generalization_stats([(199, True), (200, True), (201, False), (625, False), (0, True)])
    assert stats["all"]["passing"] == 3  # 200, 201 and 625
    assert stats["successful"]["passing"] == 1  # of 199, 200 and 0: only 200
