"""The recoverability check of the paper's random start range."""

from analysis.recoverable import recoverable


def test_recoverable_shares_are_consistent():
    res = recoverable(n_starts=60, steps=200, seed=1)
    shares = list(res["per_controller"].values())
    assert all(0.0 <= s <= 1.0 for s in shares)
    assert max(shares) <= res["any_controller"] <= min(1.0, sum(shares))
    assert sum(b["starts"] for b in res["by_theta2"].values()) == 60
