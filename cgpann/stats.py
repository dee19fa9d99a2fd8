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
        return {
            "mean": float(v.mean()),
            "median": float(np.median(v)),
            "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        }

    all_runs, succ = block(e), block(e[ok])
    return {
        "runs": int(len(e)),
        "successes": int(ok.sum()),
        "success_rate": float(ok.mean()) if len(e) else None,
        **all_runs,
        **{f"{k}_successful": v for k, v in succ.items()},
    }


def ranks(values: Sequence[float]) -> np.ndarray:
    """Ranks 1..n, ties given their average rank."""
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(v, kind="mergesort")
    r = np.empty(len(v))
    r[order] = np.arange(1, len(v) + 1)
    for u in np.unique(v):
        tie = v == u
        if tie.sum() > 1:
            r[tie] = r[tie].mean()
    return r


def spearman(x: Sequence[float], y: Sequence[float], n_perm: int = 10_000, seed: int = 0) -> dict:
    """Spearman rank correlation of paired values, with a two-sided permutation p-value.

    rho is the Pearson correlation of the (average-tie) ranks; p is the share of
    ``n_perm`` random pairings whose |rho| reaches the observed |rho| (the observed
    pairing counted once, so p > 0). rho is None when fewer than 3 pairs or a constant side.
    """
    rx, ry = ranks(x), ranks(y)
    n = len(rx)
    if n != len(ry):
        raise ValueError(f"spearman needs paired values; got {n} and {len(ry)}")
    if n < 3 or np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return {"rho": None, "p": None, "n": int(n)}
    rho = float(np.corrcoef(rx, ry)[0, 1])
    rng = np.random.default_rng(seed)
    perm = np.array([rng.permutation(ry) for _ in range(n_perm)])
    cx = rx - rx.mean()
    cp = perm - perm.mean(axis=1, keepdims=True)
    rhos = cp @ cx / (np.sqrt((cp**2).sum(axis=1)) * np.sqrt((cx**2).sum()))
    p = (1 + int(np.sum(np.abs(rhos) >= abs(rho) - 1e-12))) / (n_perm + 1)
    return {"rho": rho, "p": float(p), "n": int(n)}


def fisher_exact(successes_a: int, runs_a: int, successes_b: int, runs_b: int) -> float:
    """Two-sided Fisher exact test p-value of equal success rates (tables as likely as the observed or less)."""
    from math import comb

    k, n_a, n = successes_a + successes_b, runs_a, runs_a + runs_b
    lo, hi = max(0, k - runs_b), min(k, n_a)
    probs = {x: comb(n_a, x) * comb(runs_b, k - x) / comb(n, k) for x in range(lo, hi + 1)}
    observed = probs[successes_a]
    return float(min(1.0, sum(p for p in probs.values() if p <= observed * (1 + 1e-7))))


def permutation_test_means(a: Sequence[float], b: Sequence[float], n_perm: int = 20_000, seed: int = 0) -> float:
    """Two-sided permutation test p-value of equal means: (1 + #|mean diff| >= observed) / (1 + n_perm)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    pooled = np.concatenate([x, y])
    observed = abs(x.mean() - y.mean())
    if np.all(pooled == pooled[0]):
        return 1.0
    rng = np.random.default_rng(seed)
    idx = np.argsort(rng.random((n_perm, len(pooled))), axis=1)[:, : len(x)]
    sum_x = pooled[idx].sum(axis=1)
    diffs = np.abs(sum_x / len(x) - (pooled.sum() - sum_x) / len(y))
    return float((1 + np.sum(diffs >= observed - 1e-9 * max(1.0, observed))) / (1 + n_perm))
