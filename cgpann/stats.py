"""Summary statistics of evaluations-to-success over independent runs."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def bootstrap_ci(values: Sequence[float], level: float = 0.95, n_boot: int = 10_000, seed: int = 0) -> list[float]:
    """Percentile bootstrap confidence interval of the mean."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return [float("nan"), float("nan")]
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), (n_boot, len(v)))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return [float(lo), float(hi)]


def summarize(evaluations: Sequence[int], successes: Sequence[bool]) -> dict:
    """Mean, median, sample std and success rate; failed runs count at their budget.

    ``*_successful`` figures use only the runs that reached the goal.
    """
    e = np.asarray(evaluations, dtype=np.float64)
    ok = np.asarray(successes, dtype=bool)

    def block(v: np.ndarray) -> dict:
        if len(v) == 0:
            return {"mean": None, "median": None, "std": None}
        return {"mean": float(v.mean()), "median": float(np.median(v)),
                "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0}  # fmt: skip

    all_runs, succ = block(e), block(e[ok])
    return {
        "runs": int(len(e)),
        "successes": int(ok.sum()),
        "success_rate": float(ok.mean()) if len(e) else None,
        **all_runs,
        **{f"{k}_successful": v for k, v in succ.items()},
    }
