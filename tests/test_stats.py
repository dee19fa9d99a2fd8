"""Statistics of the study: known samples give known figures."""

import math

import numpy as np
import pytest

from analysis.markdown import eval_ratio, num, ratio
from analysis.report import cell_stats, generalization_stats
from cgpann.stats import bootstrap_ci, summarize


def test_summarize_known_sample():
    st = summarize([1, 2, 3, 4, 5], [True] * 5)
    assert st["runs"] == 5 and st["successes"] == 5 and st["success_rate"] == 1.0
    assert st["mean"] == 3.0 and st["median"] == 3.0
    assert st["std"] == pytest.approx(math.sqrt(2.5))  # sample std, ddof = 1
    assert st["mean_successful"] == 3.0


def test_failures_count_at_the_budget_and_successful_only_figures():
    evals = [100, 300, 100_000, 100_000]  # two runs failed at the budget
    st = summarize(evals, [True, True, False, False])
    assert st["success_rate"] == 0.5
    assert st["mean"] == pytest.approx(50_100.0)
    assert st["median"] == pytest.approx(50_150.0)
    assert st["std"] == pytest.approx(np.std(evals, ddof=1))
    assert st["mean_successful"] == 200.0 and st["median_successful"] == 200.0
    assert st["std_successful"] == pytest.approx(math.sqrt(20_000.0))


def test_no_success_gives_none_for_successful_figures():
    st = summarize([10, 10], [False, False])
    assert st["successes"] == 0 and st["mean"] == 10.0 and st["mean_successful"] is None


def test_bootstrap_ci_constant_sample_is_a_point():
    assert bootstrap_ci([7.0] * 20) == [7.0, 7.0]


def test_bootstrap_ci_is_deterministic_and_brackets_the_mean():
    v = np.arange(1, 51, dtype=float)  # mean 25.5
    a, b = bootstrap_ci(v), bootstrap_ci(v)
    assert a == b
    lo, hi = a
    assert lo < 25.5 < hi
    # For n = 50 the bootstrap mean is nearly normal with sd = population sd / sqrt(n).
    half = 1.96 * np.std(v) / math.sqrt(len(v))
    assert lo == pytest.approx(25.5 - half, abs=0.6)
    assert hi == pytest.approx(25.5 + half, abs=0.6)


def test_bootstrap_ci_empty_sample():
    lo, hi = bootstrap_ci([])
    assert math.isnan(lo) and math.isnan(hi)


def _doc(seed, evals, success, gen=None):
    return {
        "seed": seed,
        "result": {
            "seed": seed,
            "evaluations": evals,
            "evaluations_performed": evals // 2,
            "success": success,
            "best_fitness": 1 if success else 0,
            "wall_time": 1.5,
        },
        "generalization": None if gen is None else {"successes": gen},
    }


def test_cell_stats_known_runs():
    docs = [_doc(0, 100, True, 600), _doc(1, 300, True, 500), _doc(2, 1000, False, 10)]
    st = cell_stats(docs)
    assert st["runs"] == 3 and st["successes"] == 2
    assert st["mean"] == pytest.approx(1400 / 3)
    assert st["median"] == 300.0
    assert st["mean_successful"] == 200.0
    lo, hi = st["ci95"]
    assert 100 <= lo <= st["mean"] <= hi <= 1000
    assert st["ci95_successful"][0] >= 100 and st["ci95_successful"][1] <= 300
    assert st["evaluations_performed_mean"] == pytest.approx((50 + 150 + 500) / 3)
    assert st["wall_time_total"] == pytest.approx(4.5)
    g = st["generalization"]
    assert g["successful"] == {"n": 2, "mean": 550.0, "median": 550.0, "min": 500.0, "max": 600.0, "passing": 2}
    assert g["all"]["n"] == 3 and g["all"]["mean"] == pytest.approx(370.0) and g["all"]["passing"] == 2


def test_cell_stats_without_runs():
    st = cell_stats([])
    assert st["runs"] == 0 and st["ci95"] is None and st["generalization"] is None
    assert eval_ratio(st, 77) == "n/a"


def test_generalization_stats_none_successful():
    g = generalization_stats([(5, False)])
    assert g["successful"]["n"] == 0 and g["successful"]["mean"] is None and g["all"]["mean"] == 5.0


def test_ratio_and_number_formatting():
    assert ratio(154.0, 77) == "2.0x"
    assert ratio(154.0, None) == "n/a"
    assert eval_ratio({"mean": 770.0, "successes": 1, "runs": 2}, 77) == ">= 10.0x"  # failures: a lower bound
    assert eval_ratio({"mean": 770.0, "successes": 2, "runs": 2}, 77) == "10.0x"
    assert num(52237.0) == "52,237" and num(7.25) == "7.2" and num(None) == "n/a"


def test_spearman_ranks_ties_and_permutation_p():
    from cgpann.stats import ranks, spearman

    np.testing.assert_array_equal(ranks([10, 30, 20, 20]), [1, 4, 2.5, 2.5])
    up = spearman([1, 2, 3, 4, 5, 6, 7, 8], [3, 5, 9, 10, 20, 21, 40, 41])
    assert up["rho"] == pytest.approx(1.0) and up["p"] < 0.001  # 8! = 40320 pairings, 2 of them as extreme
    down = spearman([1, 2, 3, 4, 5, 6], [6, 5, 4, 3, 2, 1])
    assert down["rho"] == pytest.approx(-1.0)
    # a textbook case with ties: rho of the average ranks equals the Pearson correlation of those ranks
    x, y = [1, 2, 2, 3, 4, 5], [2, 1, 4, 3, 6, 5]
    assert spearman(x, y)["rho"] == pytest.approx(np.corrcoef(ranks(x), ranks(y))[0, 1])
    rng = np.random.default_rng(0)
    noise = spearman(rng.normal(size=12), rng.normal(size=12))
    assert -1 < noise["rho"] < 1 and 0 < noise["p"] <= 1
    assert spearman([1, 2], [2, 1])["rho"] is None and spearman([1, 1, 1], [1, 2, 3])["rho"] is None


def test_fisher_exact_against_known_values():
    from cgpann.stats import fisher_exact

    # scipy.stats.fisher_exact([[3, 7], [9, 1]]) -> 0.01977; [[1, 49], [6, 44]] -> 0.1117
    assert fisher_exact(3, 10, 9, 10) == pytest.approx(0.019767, abs=1e-6)
    assert fisher_exact(1, 50, 6, 50) == pytest.approx(0.11175, abs=1e-5)
    assert fisher_exact(23, 50, 23, 50) == pytest.approx(1.0)


def test_permutation_test_of_means():
    from cgpann.stats import permutation_test_means

    # fully separated groups of 5: the exact two-sided p is 2 / C(10, 5) = 0.0079
    assert permutation_test_means([1, 2, 3, 4, 5], [6, 7, 8, 9, 10]) == pytest.approx(2 / 252, abs=0.002)
    assert permutation_test_means([5, 5, 5], [5, 5, 5]) == 1.0
    rng = np.random.default_rng(0)
    assert permutation_test_means(rng.normal(size=40), rng.normal(size=40)) > 0.01
