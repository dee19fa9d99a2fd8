"""The cross-validation curves in a recording: every list of numbers in a results dict, as a series."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cgpann.recording.sinks import APP_ID, close, discard, open_recording, send_blueprint


def _numeric_array(obj) -> np.ndarray | None:
    """obj as a float array if it is a (rectangular, 1D or 2D) list or array of real numbers, else None."""
    try:
        arr = np.asarray(obj)
    except ValueError:  # ragged
        return None
    if arr.dtype.kind not in "iuf" or arr.ndim not in (1, 2):
        return None
    return arr.astype(np.float64)


def _walk_series(obj, keys: tuple[str, ...]) -> Iterable[tuple[tuple[str, ...], np.ndarray]]:
    """(keys, 1D series) for every numeric list of length > 1 under obj.

    A 2D numeric list of shape (a, b) gives b column series when a > b (e.g. (T, 6)
    states), else a row series (e.g. one curve per start).
    """
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            yield from _walk_series(v, (*keys, str(k)))
        return
    if not isinstance(obj, np.ndarray | list | tuple):
        return
    arr = _numeric_array(obj) if len(obj) > 1 else None
    if arr is not None:
        if arr.ndim == 1:
            yield keys, arr
        elif arr.shape[0] > arr.shape[1]:
            for j in range(arr.shape[1]):
                yield (*keys, str(j)), arr[:, j]
        else:
            for i in range(arr.shape[0]):
                if arr.shape[1] > 1:
                    yield (*keys, str(i)), arr[i]
        return
    for i, v in enumerate(obj):
        yield from _walk_series(v, (*keys, str(i)))


def log_crossval(results: dict, path: str | Path | None = None, rec: rr.RecordingStream | None = None) -> list[str]:
    """Log every list of numbers (length > 1) found in a nested results dict as a series.

    The entity path is ``crossval/KEY/SUBKEY/...`` (list items by index; 2D lists per
    column); the timeline ``index`` is the position in the list. Non-finite values are
    kept (they show as gaps). Writes ``path`` (unless ``rec`` is given; atomically: an
    earlier file stays until the new one is complete) and returns the entity paths logged.
    """
    own = rec is None
    if own:
        if path is None:
            raise ValueError("log_crossval needs a path or a recording stream")
        rec = open_recording(path, app_id=f"{APP_ID}-crossval")
    try:
        logged = []
        for keys, arr in _walk_series(results, ()):
            ent = "crossval/" + "/".join(rr.escape_entity_path_part(k) for k in keys)
            rec.log(ent, rr.SeriesLines(names=".".join(keys)), static=True)
            rec.send_columns(
                ent,
                indexes=[rr.TimeColumn("index", sequence=np.arange(len(arr)))],
                columns=rr.Scalars.columns(scalars=arr),
            )
            logged.append(ent)
        send_blueprint(
            rec,
            rrb.Blueprint(
                rrb.TimeSeriesView(name="cross-validation curves", origin="crossval"), rrb.TimePanel(timeline="index")
            ),
        )
    except BaseException:
        if own:
            discard(rec)
        raise
    if own:
        close(rec)
    return logged
