"""What two runs must share to be the same run: every recorded figure but the wall time, and the champion file."""


def same_run(a, b) -> None:
    """Assert that runs a and b (RunResult) are the same run: equal records (wall time aside) and champions."""
    da, db = a.as_dict(), b.as_dict()
    da.pop("wall_time")
    db.pop("wall_time")
    assert da == db
    assert a.champion.to_json() == b.champion.to_json()
