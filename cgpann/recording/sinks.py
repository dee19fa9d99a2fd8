"""Where a recording goes: a file, a spawned viewer, a viewer at a URL; and how it is closed.

A file is written to a temporary name beside its target (:func:`partial_path`) and renamed
into place by :func:`close` (:func:`discard` drops it), so an existing recording is never
truncated by a run that fails. :func:`open_recording` refuses to spawn a viewer where none
can start and to stream to one it cannot reach (:class:`ViewerUnavailable`) instead of
failing later.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

APP_ID = "cgpann"


DEFAULT_PORT = 9876


CONNECT_TIMEOUT = 5.0  # s a --connect viewer has to accept the stream


class ViewerUnavailable(RuntimeError):
    """A live viewer was asked for where none can start (no display) or be reached.

    ``sink`` is "spawn" or "connect": the request that failed.
    """

    def __init__(self, message: str, sink: str) -> None:
        super().__init__(message)
        self.sink = sink


class RecordingPathError(OSError):
    """A recording file that cannot be written there (its message is one line naming the path and why)."""


def display_problem() -> str | None:
    """Why a native viewer cannot start here, or None if it probably can."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def partial_path(path: str | Path) -> Path:
    """The temporary file a recording of ``path`` is written to until it is complete (same folder)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial-{os.getpid()}{path.suffix}")


def check_writable(path: str | Path) -> Path:
    """Create the recording's folder if needed and check a file can be written there; raise RecordingPathError."""
    path = Path(path)
    if path.is_dir():
        raise RecordingPathError(f"cannot write the recording {path}: it is a folder")
    existing = path.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise RecordingPathError(f"cannot write the recording {path}: {existing} is a file, not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe = partial_path(path)
        with open(probe, "wb"):
            pass
        probe.unlink()
    except OSError as err:
        raise RecordingPathError(f"cannot write the recording {path}: {err.strerror or err}") from None
    return path


_PENDING: dict[int, tuple[Path, Path]] = {}  # id(recording stream) -> (partial file, final path)


def open_recording(
    path: str | Path | None = None,
    *,
    spawn: bool = False,
    connect: str | None = None,
    app_id: str = APP_ID,
    recording_id: str | None = None,
    port: int = DEFAULT_PORT,
) -> rr.RecordingStream:
    """A recording stream writing to ``path`` and/or a spawned viewer and/or a viewer at ``connect``.

    The file is written to :func:`partial_path` and renamed to ``path`` by :func:`close`.
    Raises RecordingPathError when ``path`` cannot be written, and ViewerUnavailable when
    ``spawn`` is asked for where no viewer can start (no display) or spawning fails, or
    when no viewer accepts the stream at ``connect`` within CONNECT_TIMEOUT seconds.
    """
    if path is None and not spawn and connect is None:
        raise ValueError("open_recording needs a path, spawn=True or a connect URL")
    rec = rr.RecordingStream(app_id, recording_id=recording_id)
    sinks: list = []
    if spawn:
        why = display_problem()
        if why is not None:
            raise ViewerUnavailable(
                f"cannot spawn a Rerun viewer: {why}; save a file instead (evolve --rerun PATH.rrd, "
                "review --rrd PATH.rrd) and open it where there is a display with: rerun PATH.rrd",
                "spawn",
            )
        try:
            rec.spawn(port=port, connect=False)
        except Exception as err:  # the viewer binary is missing or failed to start
            raise ViewerUnavailable(f"cannot spawn a Rerun viewer: {err}", "spawn") from None
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
    if connect is not None:
        try:
            sinks.append(rr.GrpcSink(connect))
        except Exception as err:
            raise ViewerUnavailable(f"cannot connect to a Rerun viewer at {connect!r}: {err}", "connect") from None
    tmp = None
    if path is not None:
        path = check_writable(path)
        tmp = partial_path(path)
        sinks.append(rr.FileSink(str(tmp)))
    try:
        rec.set_sinks(*sinks)
    except RuntimeError as err:  # the file could not be created after all
        raise RecordingPathError(f"cannot write the recording {path}: {err}") from None
    if tmp is not None:
        _PENDING[id(rec)] = (tmp, path)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if connect is not None:
        try:
            rec.flush(timeout_sec=CONNECT_TIMEOUT)
        except RuntimeError as err:  # nothing listens there
            discard(rec)
            raise ViewerUnavailable(f"cannot reach a Rerun viewer at {connect}: {err}", "connect") from None
    return rec


def recording_path(rec: rr.RecordingStream) -> Path | None:
    """The file a recording stream will be renamed to on close, or None (no file, or closed)."""
    entry = _PENDING.get(id(rec))
    return entry[1] if entry else None


def close(rec: rr.RecordingStream) -> bool:
    """Flush everything logged, close the sinks and rename the file into place.

    Returns False, with a warning on stderr, when a live viewer could not be reached
    (its data is dropped; a file sink beside it is still written in full).
    """
    ok = True
    try:
        rec.flush()
    except RuntimeError as err:  # a gRPC sink that never connected
        print(f"warning: Rerun viewer unreachable, live data dropped: {err}", file=sys.stderr)
        ok = False
    rec.disconnect()
    entry = _PENDING.pop(id(rec), None)
    if entry is not None:
        os.replace(*entry)
    return ok


def discard(rec: rr.RecordingStream) -> None:
    """Close the sinks and delete the unfinished file (an earlier file at the path stays as it was)."""
    rec.disconnect()
    entry = _PENDING.pop(id(rec), None)
    if entry is not None:
        entry[0].unlink(missing_ok=True)


def send_blueprint(rec: rr.RecordingStream, blueprint: rrb.Blueprint) -> None:
    """Make ``blueprint`` the active and default layout of the recording."""
    rec.send_blueprint(blueprint, make_active=True, make_default=True)
