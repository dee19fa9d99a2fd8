"""Rerun recordings of evolution and of champion controllers (all Rerun logging lives here).

A recording (``.rrd`` file, or a live viewer) holds, per champion under an entity prefix:

* ``PREFIX/trajectory/{x, theta1, theta2, force}``: the closed-loop run on the ``step``
  (decision index) and ``sim_time`` (seconds) timelines, one row per decision, sent as
  columns, and ``PREFIX/trajectory/push_share`` (bang-bang: the percentage of +F decisions
  over a sliding window) or ``PREFIX/trajectory/mean_force`` (continuous force: the
  force's sliding mean) (:func:`log_trajectory`);
* ``PREFIX/scene/...``: the track (static), the cart and both poles, whose transforms
  follow the trajectory (:func:`log_scene`);
* ``PREFIX/network/weights/...``: the active network drawn in layers read left to
  right (inputs, neurons by depth, outputs, the force), each connection an arrow
  coloured by the sign of its weight and as wide as its size; ``PREFIX/network/graph``:
  the same nodes and edges as a graph; ``PREFIX/network/summary``: a table of every
  connection (:func:`log_network`);

and, for evolution, ``progress/RUN``: parent fitness against evaluations, as a series on
the ``evaluations`` timeline and as a static bar chart that every timeline shows
(:func:`log_progress`). :func:`build_blueprint` lays these out. Every function takes an
explicit :class:`rerun.RecordingStream`, so several recordings can be open at once.

A file is written to a temporary name beside its target and renamed into place by
:func:`close` (:func:`discard` drops it), so an existing recording is never truncated by
a run that fails. Nothing here needs a display or a GPU to write a file;
:func:`open_recording` refuses to spawn a viewer where none can start and to stream to
one it cannot reach (:class:`ViewerUnavailable`) instead of failing later.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from cgpann.genome import INPUT_NAMES, Genome
from cgpann.params import TASK
from cgpann.task import Task, task_of_champion

APP_ID = "cgpann"
DEFAULT_PORT = 9876
CONNECT_TIMEOUT = 5.0  # s a --connect viewer has to accept the stream
SHARE_WINDOW = 50  # decisions (1 s) of the sliding push share / mean force
LONG_WINDOW = 500  # decisions (10 s) of the whole-run push share / mean force
FORCE_TOLERANCE = 1e-6  # N: two forces of the same sign closer than this are the same force (round-off)


@functools.cache
def scene_geometry() -> dict:
    """The visual geometry of the scene, read from models/double_pole.xml (one source for the model)."""
    import mujoco

    from cgpann.physics.model import load_model

    m = load_model()

    def geom(name: str) -> tuple[np.ndarray, np.ndarray]:
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        return m.geom_pos[g].copy(), m.geom_size[g].copy()

    def body_pos(name: str) -> np.ndarray:
        return m.body_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)].copy()

    boxes = [geom(n) for n in ("track", "left_stop", "right_stop")]
    return {
        "track_centers": [tuple(map(float, c)) for c, _ in boxes],
        "track_half_sizes": [tuple(map(float, h)) for _, h in boxes],
        "cart_half_size": tuple(map(float, geom("cart")[1])),
        "hinges": [tuple(map(float, body_pos(f"pole{i + 1}"))) for i in range(2)],
        "pole_radii": [float(geom(f"pole{i + 1}")[1][0]) for i in range(2)],
        "pole_lengths": [2.0 * float(geom(f"pole{i + 1}")[1][1]) for i in range(2)],
    }


COLORS = {
    "track": (102, 102, 102),
    "stop": (204, 51, 51),
    "cart": (51, 102, 204),
    "pole1": (240, 160, 30),
    "pole2": (40, 200, 90),
    "force": (245, 225, 70),
    "x": (90, 160, 255),
    "share": (200, 200, 200),
    "input": (170, 190, 215),
    "unused": (95, 95, 95),
    "sigmoid": (240, 160, 40),
    "tanh": (60, 190, 120),
    "output": (200, 120, 230),
    "positive": (70, 140, 255),
    "negative": (235, 70, 60),
    "wire": (150, 150, 150),
}
# one colour per physics backend, for its cart and its curves wherever two are compared
BACKEND_COLORS = {"analytic": (70, 140, 255), "mujoco": (245, 100, 190)}
# distinct colours for runs (evolution progress), cycled
RUN_COLORS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
    (127, 127, 127),
]
SERIES = {
    "x": "cart position x (m)",
    "theta1": "long pole angle theta1 (rad)",
    "theta2": "short pole angle theta2 (rad)",
    "force": "force (N)",
}
STATE_COLUMN = {"x": 0, "theta1": 2, "theta2": 4}
BACKEND_NAMES = {"analytic": "analytic", "mujoco": "MuJoCo"}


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


def _times(n: int, dt: float, start: int = 0) -> list[rr.TimeColumn]:
    steps = np.arange(start, start + n, dtype=np.int64)
    return [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=steps * float(dt))]


def _log_cross(
    rec: rr.RecordingStream, path: str, label: str, step: int, value: float, dt: float, color, size: float = 8.0
) -> None:
    """A single cross on a time-series plot at decision ``step`` (static style, one point)."""
    rec.log(path, rr.SeriesPoints(names=label, colors=[color], markers="cross", marker_sizes=[size]), static=True)
    rec.send_columns(path, indexes=_times(1, dt, start=step), columns=rr.Scalars.columns(scalars=[value]))


def run_color(label: str, index: int | None = None) -> tuple[int, int, int]:
    """A stable colour for a run: by ``index`` if given, else by the number in its label (seed-N)."""
    if index is None:
        digits = "".join(ch for ch in str(label) if ch.isdigit())
        index = int(digits) if digits else abs(hash(label))
    return RUN_COLORS[index % len(RUN_COLORS)]


def log_progress(
    rec: rr.RecordingStream,
    run_label: str,
    history: Sequence[Sequence[float]],
    end: int | None = None,
    color: Sequence[int] | None = None,
) -> None:
    """Parent fitness against evaluations for one run, as a step series at ``progress/RUN_LABEL``.

    The series is on the ``evaluations`` timeline (for tools and the timeline view); the
    progress tab draws the same history as a chart on fixed axes (:func:`log_progress_charts`).
    ``end`` is accepted for symmetry with the chart and otherwise unused.
    """
    h = np.asarray(history, dtype=np.float64).reshape(-1, 2)
    if len(h) == 0:
        return
    color = tuple(color or run_color(str(run_label)))
    path = f"progress/{rr.escape_entity_path_part(str(run_label))}"
    rec.log(path, rr.SeriesLines(names=str(run_label), colors=[color], interpolation_mode="StepAfter"), static=True)
    rec.send_columns(
        path,
        indexes=[rr.TimeColumn("evaluations", sequence=h[:, 0].astype(np.int64))],
        columns=rr.Scalars.columns(scalars=h[:, 1]),
    )


def nice_ticks(top: float, count: int = 4) -> list[float]:
    """Round tick values 0, s, 2s, ... up to ``top`` (s = 1, 2, 2.5 or 5 times a power of ten, about ``count`` steps)."""
    if top <= 0:
        return [0.0]
    raw = top / count
    k = 10.0 ** np.floor(np.log10(raw))
    step = next(c * k for c in (1.0, 2.0, 2.5, 5.0, 10.0) if c * k >= raw * 0.999)
    return [float(v) for v in np.arange(0.0, top + 1e-9 * top, step)]


def tick_text(v: float) -> str:
    """A tick label: 20000 -> "20k", 2500 -> "2.5k", 500 -> "500"."""
    if abs(v) >= 1000:
        return f"{v / 1000:g}k"
    return f"{v:g}"


CHART_W, CHART_H = 16.0, 9.0  # the drawn progress chart's plot area, in its own units
PROGRESS_ENTITY = "progress_chart"


def progress_bounds() -> tuple[tuple[float, float], tuple[float, float]]:
    """(x range, y range) of a drawn progress chart with its tick labels and axis titles."""
    return (-2.6, CHART_W + 4.0), (-CHART_H - 1.6, 2.2)


def progress_chart_lines(history: Sequence[Sequence[float]], end: float, x_max: float, goal: float) -> np.ndarray:
    """The chart points of a parent-fitness step curve: each parent from the evaluation that found it to the next."""
    h = np.asarray(history, dtype=np.float64).reshape(-1, 2)
    pts = []
    for i, (ev, fit) in enumerate(h):
        nxt = h[i + 1, 0] if i + 1 < len(h) else max(float(end), ev)
        pts += [(ev, fit), (nxt, fit)]
    pts = np.asarray(pts, dtype=np.float64)
    return np.column_stack((pts[:, 0] / x_max * CHART_W, -pts[:, 1] / goal * CHART_H))


def log_progress_charts(rec: rr.RecordingStream, runs: Sequence[Mapping], goal: float, one_chart: bool = False) -> None:
    """Every run's parent fitness against evaluations, drawn on shared fixed axes (static, any timeline shows it).

    ``runs``: dicts with label, history ([[evaluations, parent fitness], ...]), end (the
    run's evaluations), success and color. Each run gets a chart at
    ``progress_chart/LABEL`` (``one_chart``: all runs in ``progress_chart/all``), all
    with the same axes (0 to the longest run's evaluations, 0 to the goal), tick labels,
    axis titles and the run's end marked: a green dot "goal at N" or a red cross "failed".
    Drawn, not plotted: Rerun 0.41's bar and time-series charts have no axis titles and
    cannot share a fixed x range on a timeline that is not the one the viewer is on.
    """
    if not runs:
        return
    x_max = float(max(max(r["end"], r["history"][-1][0] if len(r["history"]) else 0) for r in runs)) or 1.0
    xt, yt = nice_ticks(x_max), nice_ticks(float(goal))
    groups = [("all", list(runs))] if one_chart else [(str(r["label"]), [r]) for r in runs]
    for name, members in groups:
        base = f"{PROGRESS_ENTITY}/{rr.escape_entity_path_part(name)}"
        grid = [[(x / x_max * CHART_W, 0.0), (x / x_max * CHART_W, -CHART_H)] for x in xt[1:]]
        grid += [[(0.0, -y / goal * CHART_H), (CHART_W, -y / goal * CHART_H)] for y in yt[1:]]
        rec.log(f"{base}/grid", rr.LineStrips2D(grid, colors=[(60, 60, 60)], radii=[-0.5], draw_order=0.1), static=True)
        rec.log(
            f"{base}/axes",
            rr.LineStrips2D(
                [[(0.0, -CHART_H), (0.0, 0.0), (CHART_W, 0.0)]], colors=[(180, 180, 180)], radii=[-1.0], draw_order=0.2
            ),
            static=True,
        )
        ticks = [(x / x_max * CHART_W, 0.55) for x in xt] + [(-1.2, -y / goal * CHART_H) for y in yt]
        rec.log(
            f"{base}/ticks",
            rr.Points2D(
                ticks,
                radii=[-0.1],
                colors=[(200, 200, 200)],
                labels=[tick_text(x) for x in xt] + [tick_text(y) for y in yt],
                show_labels=True,
                draw_order=0.3,
            ),
            static=True,
        )
        rec.log(
            f"{base}/titles",
            rr.Points2D(
                [(CHART_W / 2.0, 1.5), (3.0, -CHART_H - 0.9)],
                radii=[-0.1],
                colors=[(220, 220, 220)],
                labels=["evaluations", f"parent fitness (decisions balanced, goal {goal:g})"],
                show_labels=True,
                draw_order=0.3,
            ),
            static=True,
        )
        for r in members:
            part = rr.escape_entity_path_part(str(r["label"])) if one_chart else "run"
            color = tuple(r["color"])
            line = progress_chart_lines(r["history"], r["end"], x_max, goal)
            rec.log(
                f"{base}/{part}/curve",
                rr.LineStrips2D(
                    [line], colors=[color], radii=[-1.6], labels=[str(r["label"])], show_labels=False, draw_order=1.0
                ),
                static=True,
            )
            last = line[-1]
            best = r["history"][-1][1] if len(r["history"]) else 0
            text = f"goal at {r['end']:,}" if r["success"] else f"failed: best {best:g} after {r['end']:,}"
            mark = (90, 220, 110) if r["success"] else FAILURE_COLOR
            rec.log(
                f"{base}/{part}/end",
                rr.Points2D(
                    [tuple(last)],
                    radii=[-5.0],
                    colors=[mark],
                    labels=[f"{r['label']}: {text}" if one_chart else text],
                    show_labels=True,
                    draw_order=2.0,
                ),
                static=True,
            )


def sliding_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of values[max(0, t - window + 1) : t + 1] for every t (a trailing window)."""
    v = np.asarray(values, dtype=np.float64)
    c = np.concatenate(([0.0], np.cumsum(v)))
    t = np.arange(1, len(v) + 1)
    lo = np.maximum(0, t - window)
    return (c[t] - c[lo]) / (t - lo)


def force_mode_of(forces: np.ndarray, magnitude: float = TASK.force) -> str:
    """Return "bang-bang" if every force is +-magnitude, else "continuous"."""
    f = np.asarray(forces, dtype=np.float64)
    return "bang-bang" if np.all(np.abs(f) == magnitude) else "continuous"


def log_trajectory(
    rec: rr.RecordingStream,
    prefix: str,
    states: np.ndarray,
    forces: np.ndarray,
    dt: float = TASK.decision_interval,
    label: str | None = None,
    colors: Mapping[str, Sequence[int]] | None = None,
    force_mode: str | None = None,
    window: int = SHARE_WINDOW,
    force_magnitude: float = TASK.force,
    width: float | None = None,
) -> None:
    """Cart position, both pole angles (T+1 rows), the force and its sliding summaries (T rows) as columns.

    Row t of ``PREFIX/trajectory/{x,theta1,theta2}`` is the state after t decisions;
    row t of ``PREFIX/trajectory/force`` is the force held during decision t. Every
    series is drawn with min/max aggregation, so a plot squeezing many decisions into
    a pixel still shows their full range (Rerun's default averages a +-10 N bang-bang
    force to a flat 0). Row t of ``push_share`` (bang-bang) is the percentage of +F
    decisions among decisions t-window+1..t; of ``mean_force`` (continuous) their
    mean force. ``push_share_long`` / ``mean_force_long`` are the same over LONG_WINDOW
    decisions (10 s), which stay readable when a plot shows 100,000 decisions. ``colors``
    maps series names (x, theta1, theta2, force, share) to RGB; ``force_mode`` (the
    task's "bang-bang" or "continuous"; default: read from the forces, bang-bang if all
    are +-``force_magnitude``) picks the summary; ``width`` is the line width in UI points.
    """
    states = np.asarray(states, dtype=np.float64)
    forces = np.asarray(forces, dtype=np.float64).reshape(-1)
    if states.ndim != 2 or states.shape[1] != 6:
        raise ValueError(f"states must have shape (T+1, 6); got {states.shape}")
    label = label or prefix
    col = {
        "x": COLORS["x"],
        "theta1": COLORS["pole1"],
        "theta2": COLORS["pole2"],
        "force": COLORS["force"],
        "share": COLORS["share"],
        **(colors or {}),
    }
    widths = [float(width)] if width is not None else None
    for name, c in STATE_COLUMN.items():
        path = f"{prefix}/trajectory/{name}"
        rec.log(
            path,
            rr.SeriesLines(names=f"{label}: {name}", colors=[col[name]], aggregation_policy="MinMax", widths=widths),
            static=True,
        )
        rec.send_columns(path, indexes=_times(len(states), dt), columns=rr.Scalars.columns(scalars=states[:, c]))
    if not len(forces):
        return
    path = f"{prefix}/trajectory/force"
    rec.log(
        path,
        rr.SeriesLines(
            names=f"{label}: force",
            colors=[col["force"]],
            interpolation_mode="StepAfter",
            aggregation_policy="MinMax",
            widths=widths,
        ),
        static=True,
    )
    rec.send_columns(path, indexes=_times(len(forces), dt), columns=rr.Scalars.columns(scalars=forces))
    mode = force_mode or force_mode_of(forces, force_magnitude)
    for win, tail in ((window, ""), (LONG_WINDOW, "_long")):
        if mode == "bang-bang":
            path, name = f"{prefix}/trajectory/push_share{tail}", "% +F"
            summary = 100.0 * sliding_mean(forces > 0, win)
        else:
            path, name, summary = f"{prefix}/trajectory/mean_force{tail}", "mean force", sliding_mean(forces, win)
        rec.log(
            path,
            rr.SeriesLines(
                names=f"{label}: {name}, {win * dt:g} s",
                colors=[col["share"]],
                aggregation_policy="MinMax",
                widths=widths,
            ),
            static=True,
        )
        rec.send_columns(path, indexes=_times(len(forces), dt), columns=rr.Scalars.columns(scalars=summary))


def _pole_quaternions(theta: np.ndarray) -> np.ndarray:
    """Rotations about +y by theta (tip toward +x for theta > 0) as (x, y, z, w)."""
    q = np.zeros((len(theta), 4))
    q[:, 1] = np.sin(0.5 * theta)
    q[:, 3] = np.cos(0.5 * theta)
    return q


def log_scene(
    rec: rr.RecordingStream,
    prefix: str,
    states: np.ndarray,
    forces: np.ndarray | None = None,
    dt: float = TASK.decision_interval,
    offset: Sequence[float] = (0.0, 0.0, 0.0),
    cart_color: Sequence[int] | None = None,
    label: str | None = None,
    force_magnitude: float = TASK.force,
) -> None:
    """The track (static) and the cart and poles moving with ``states`` at ``PREFIX/scene``.

    ``offset`` shifts the whole scene (to put two backends' carts side by side);
    ``cart_color`` and ``label`` (shown on the cart) tell two rigs apart.
    Entities: ``scene/track``, ``scene/cart`` (translation per step), ``scene/cart/poleI``
    (hinge position, static) and ``scene/cart/poleI/rod`` (rotation per step), and
    ``scene/cart/force`` (an arrow, 0.3 m long at ``force_magnitude``), ``scene/marks``
    (a line across the track every 0.5 m, the centre brighter) and ``scene/cart/label``.
    """
    states = np.asarray(states, dtype=np.float64)
    n = len(states)
    root = f"{prefix}/scene"
    rec.log(root, rr.Transform3D(translation=[float(v) for v in offset]), static=True)
    geo = scene_geometry()
    rec.log(
        f"{root}/track",
        rr.Boxes3D(
            centers=geo["track_centers"],
            half_sizes=geo["track_half_sizes"],
            colors=[COLORS["track"], COLORS["stop"], COLORS["stop"]],
            fill_mode="solid",
        ),
        static=True,
    )
    # a mark every 0.5 m along the track, so the track is seen sliding by under the followed cart
    top = geo["track_centers"][0][2] + geo["track_half_sizes"][0][2]
    half = geo["track_half_sizes"][0]
    marks = np.arange(-np.floor(half[0] / 0.5) * 0.5, half[0] + 1e-9, 0.5)
    rec.log(
        f"{root}/marks",
        rr.LineStrips3D(
            [[(m, -half[1], top + 0.002), (m, half[1], top + 0.002)] for m in marks],
            colors=[(235, 235, 235) if abs(m) < 1e-9 else (170, 170, 170) for m in marks],
            radii=[0.006],
        ),
        static=True,
    )
    cart = f"{root}/cart"
    rec.log(
        cart,
        rr.Boxes3D(half_sizes=[geo["cart_half_size"]], colors=[tuple(cart_color or COLORS["cart"])], fill_mode="solid"),
        static=True,
    )
    if label:  # above the rig, in light text (on the cart, its own colour made it unreadable)
        rec.log(
            f"{cart}/label",
            rr.Points3D([(0.0, 0.0, 1.25)], radii=[0.001], colors=[(230, 230, 230)], labels=[label], show_labels=True),
            static=True,
        )
    translation = np.zeros((n, 3))
    translation[:, 0] = states[:, 0]
    rec.send_columns(cart, indexes=_times(n, dt), columns=rr.Transform3D.columns(translation=translation))
    for i, col in enumerate((2, 4)):
        pole = f"{cart}/pole{i + 1}"
        rec.log(pole, rr.Transform3D(translation=geo["hinges"][i]), static=True)
        rod = f"{pole}/rod"
        rec.log(
            rod,
            rr.Capsules3D(
                lengths=[geo["pole_lengths"][i]], radii=[geo["pole_radii"][i]], colors=[COLORS[f"pole{i + 1}"]]
            ),
            static=True,
        )
        rec.send_columns(
            rod, indexes=_times(n, dt), columns=rr.Transform3D.columns(quaternion=_pole_quaternions(states[:, col]))
        )
    if forces is not None and len(forces):
        f = np.asarray(forces, dtype=np.float64).reshape(-1)
        vec = np.zeros((len(f), 3))
        vec[:, 0] = 0.3 * f / force_magnitude
        arrow = f"{cart}/force"
        rec.log(
            arrow,
            rr.Arrows3D.from_fields(origins=[(0.0, 0.0, 0.0)], colors=[COLORS["force"]], radii=[0.012]),
            static=True,
        )
        rec.send_columns(arrow, indexes=_times(len(f), dt), columns=rr.Arrows3D.columns(vectors=vec))


def failure_of(states: np.ndarray, task: Task, asked: int) -> dict | None:
    """How a run of fewer than ``asked`` decisions failed: {"step", "variable", "value", "limit"}, or None.

    The last state is the one past a limit: the cart beyond +-track_limit, or a pole
    beyond +-angle_limit (the first such, in the order x, theta1, theta2).
    """
    states = np.asarray(states, dtype=np.float64)
    if len(states) - 1 >= asked:
        return None
    last = states[-1]
    limits = {"x": task.track_limit, "theta1": task.angle_limit, "theta2": task.angle_limit}
    for name, c in STATE_COLUMN.items():
        lim = limits[name]
        if lim is not None and abs(last[c]) > lim:
            return {"step": len(states) - 1, "variable": name, "value": float(last[c]), "limit": float(lim)}
    return {"step": len(states) - 1, "variable": None, "value": None, "limit": None}


FAILURE_COLOR = (255, 60, 60)
UNITS = {"x": "m", "theta1": "rad", "theta2": "rad"}


def failure_text(failure: dict) -> str:
    """One line saying where and why a run failed, e.g. "failed at decision 1127: theta1 -0.63 rad, limit +-0.628"."""
    head = f"failed at decision {failure['step']}"
    name = failure["variable"]
    if name is None:
        return head
    return f"{head}: {name} {failure['value']:+.3g} {UNITS[name]}, limit +-{failure['limit']:.3g}"


def log_failure(rec: rr.RecordingStream, prefix: str, failure: dict, dt: float = TASK.decision_interval) -> None:
    """Mark where a run failed: a red cross on the plot of the variable past its limit, a red line in the scene.

    ``PREFIX/trajectory/failure/NAME`` (a point at the failing decision) and
    ``PREFIX/scene/cart/failure`` (a label above the rig from that decision on).
    """
    step, name = int(failure["step"]), failure["variable"]
    text = failure_text(failure)
    if name is not None:
        _log_cross(rec, f"{prefix}/trajectory/failure/{name}", text, step, failure["value"], dt, FAILURE_COLOR, 9.0)
    rec.set_time("step", sequence=step)
    rec.set_time("sim_time", duration=step * float(dt))
    rec.log(
        f"{prefix}/scene/cart/failure",
        rr.Points3D(
            [(0.0, 0.0, 1.4)],
            radii=[0.001],
            colors=[FAILURE_COLOR],
            labels=["FAILED" + text[len("failed") :]],
            show_labels=True,
        ),
    )
    rec.reset_time()


def _graph_of(champion) -> tuple:
    """(n_inputs, {neuron slot: [(source slot, weight)]}, output slots, slot -> function name) of a champion.

    A CGPANN genome gives its active neurons and switched-on connections; any other
    champion (cgpann/champion.py) gives every neuron of its network.
    """
    if isinstance(champion, Genome):
        s = champion.spec
        n_in = s.n_inputs
        active = [int(k) for k in champion.active_nodes()]
        sources = {
            n_in + k: [
                (int(champion.connections[k, c]), float(champion.weights[k, c]))
                for c in range(s.arity)
                if champion.switches[k, c]
            ]
            for k in active
        }
        return (
            n_in,
            sources,
            [int(o) for o in champion.outputs],
            lambda nid: s.functions[int(champion.functions[nid - n_in])],
        )
    from cgpann.functions import ALL_FUNCTION_NAMES

    net = champion.network()
    n_in = net.n_inputs
    sources = {
        n_in + j: [(int(net.sources[j, c]), float(net.weights[j, c])) for c in range(int(net.fan_in[j]))]
        for j in range(net.n_nodes)
    }
    return n_in, sources, [int(o) for o in net.outputs], lambda nid: ALL_FUNCTION_NAMES[int(net.functions[nid - n_in])]


def network_layout(genome: Genome) -> tuple[list[dict], list[dict]]:
    """Nodes and edges of the active network in layers read left to right.

    Layer 0 holds the program inputs (in the paper's order, top to bottom); an active
    neuron sits in layer 1 + the deepest layer among its switched-on sources; the
    outputs in the layer after the deepest neuron, and the force node after them.
    Inside a layer, neurons are ordered by the mean height of their sources (fewer
    crossings); every layer is centred on the inputs. Node dicts have id, label, kind
    ("input" | "neuron" | "output" | "force"), function (neurons), used (inputs: read
    by the network), column (layer), row (slot in the layer) and position (x right, y
    down). Edge dicts have source, target, weight and kind ("connection" for evolved
    weights, "output" for output genes, "force" into the force node). Switched-off
    connections and inactive neurons are left out; a repeated connection gives two edges.
    """
    n_in, sources, outputs, fname = _graph_of(genome)
    used = {src for lst in sources.values() for src, _ in lst if src < n_in} | {o for o in outputs if o < n_in}
    depth = dict.fromkeys(range(n_in), 0)
    for nid in sorted(sources):  # ids ascend in evaluation order: sources come first
        depth[nid] = 1 + max((depth[src] for src, _ in sources[nid]), default=0)
    out_layer = 1 + max((depth[nid] for nid in sources), default=0)
    members = {d: [nid for nid in sorted(sources) if depth[nid] == d] for d in range(1, out_layer)}
    tallest = max([n_in, len(outputs), *(len(m) for m in members.values())])
    centre = (tallest - 1) / 2.0
    # inputs spread over the tallest layer's height, every other layer centred at unit spacing
    slot = {i: (i * (tallest - 1) / (n_in - 1) if n_in > 1 else centre) for i in range(n_in)}
    layers: list[list[int]] = [list(range(n_in))]
    for d in range(1, out_layer):
        layer = sorted(
            members[d],
            key=lambda nid: (np.mean([slot[src] for src, _ in sources[nid]]) if sources[nid] else centre, nid),
        )
        for j, nid in enumerate(layer):
            slot[nid] = centre + j - (len(layer) - 1) / 2.0
        layers.append(layer)
    dx = max(1.6, 2.0 * max(tallest - 1, 1) / (out_layer + 1))  # about twice as wide as high
    nodes: list[dict] = []
    ids: dict[int, str] = {}

    def add(node_id: str, label: str, kind: str, column: int, row: float, **extra) -> None:
        nodes.append(
            {
                "id": node_id,
                "label": label,
                "kind": kind,
                "function": None,
                "used": True,
                "column": column,
                "row": row,
                "position": (column * dx, row),
                **extra,
            }
        )

    for i in range(n_in):
        ids[i] = f"in{i}"
        name = INPUT_NAMES[i] if i < len(INPUT_NAMES) else f"input {i}"
        add(ids[i], name if i in used else f"{name} (unused)", "input", 0, slot[i], used=i in used)
    for d, members in enumerate(layers[1:], start=1):
        for nid in members:
            ids[nid] = f"n{nid}"
            fn = fname(nid)
            add(ids[nid], f"{nid} {fn}", "neuron", d, slot[nid], function=fn)
    edges: list[dict] = []
    for nid in sorted(sources):
        for src, w in sources[nid]:
            edges.append({"source": ids[src], "target": ids[nid], "weight": w, "kind": "connection"})
    for o, src in enumerate(outputs):
        oid = f"out{o}"
        add(oid, f"output {o}", "output", out_layer, centre + o - (len(outputs) - 1) / 2.0)
        edges.append({"source": ids[src], "target": oid, "weight": 1.0, "kind": "output"})
    add("force", "force", "force", out_layer + 1, centre)
    edges += [{"source": f"out{o}", "target": "force", "weight": 1.0, "kind": "force"} for o in range(len(outputs))]
    return nodes, edges


def _node_color(node: dict) -> tuple[int, int, int]:
    if node["kind"] == "input":
        return COLORS["input" if node["used"] else "unused"]
    if node["kind"] in ("output", "force"):
        return COLORS["output"]
    fn = node["function"]
    return COLORS.get(fn) or COLORS["sigmoid" if "sigmoid" in fn else "tanh"]


EDGE_MAX = 6.0  # UI points: the widest connection


def edge_radius(weight: float) -> float:
    """Line radius of a connection in UI points (negative, as Rerun takes them): 0.4 + 1.2 log2(1 + |w|), at most 6.

    Logarithmic, so it keeps growing past |w| = 1 (NEAT weights reach |w| = 30):
    |w| = 0.1: 0.57, 1: 1.6, 2.4: 2.5, 28: 6 (capped).
    """
    return -min(0.4 + 1.2 * float(np.log2(1.0 + abs(weight))), EDGE_MAX)


def edge_offsets(edges: Sequence[dict], spacing: float = 0.09) -> list[float]:
    """Sideways offset of each edge: connections repeated between the same two nodes are drawn side by side.

    The k edges of one (source, target) pair get offsets spacing * (i - (k - 1) / 2); a
    single edge gets 0. (Overlaid, a positive and a negative one blended to purple.)
    """
    groups: dict[tuple, list[int]] = {}
    for i, e in enumerate(edges):
        groups.setdefault((e["source"], e["target"]), []).append(i)
    out = [0.0] * len(edges)
    for idx in groups.values():
        for j, i in enumerate(idx):
            out[i] = spacing * (j - (len(idx) - 1) / 2.0)
    return out


def network_bounds(nodes: Sequence[dict]) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x range, y range) that shows every node with room for its label."""
    xs = [n["position"][0] for n in nodes]
    ys = [n["position"][1] for n in nodes]
    dx = (max(xs) - min(xs)) / max(1, max(n["column"] for n in nodes))
    return (min(xs) - 0.6 * dx, max(xs) + 0.6 * dx), (min(ys) - 1.0, max(ys) + 1.0)


def log_network(rec: rr.RecordingStream, prefix: str, genome: Genome, task: Task | None = None) -> None:
    """The champion's active network at ``PREFIX/network`` (static).

    ``network/weights``: the drawing a person reads (nodes labelled with the input's
    name or the neuron's id and function; each switched-on connection an arrow, blue
    for a positive weight and red for a negative one, wider for larger |w|, its weight
    shown on hover; grey lines for the output genes and the force). ``network/graph``:
    the same nodes and edges as GraphNodes/GraphEdges. ``network/summary``: a Markdown
    table of every connection, headed by the task (default: the one the champion records).
    """
    task = task or task_of_champion(genome.meta)
    nodes, edges = network_layout(genome)
    base = f"{prefix}/network"
    pos = {n["id"]: np.asarray(n["position"], dtype=np.float64) for n in nodes}
    rec.log(
        f"{base}/graph",
        rr.GraphNodes(
            [n["id"] for n in nodes],
            positions=[tuple(100.0 * pos[n["id"]]) for n in nodes],
            labels=[n["label"] for n in nodes],
            colors=[_node_color(n) for n in nodes],
            show_labels=True,
            radii=12.0,
        ),
        static=True,
    )
    rec.log(
        f"{base}/graph", rr.GraphEdges([(e["source"], e["target"]) for e in edges], graph_type="directed"), static=True
    )
    conn = [e for e in edges if e["kind"] == "connection"]
    if conn:
        a = np.array([pos[e["source"]] for e in conn])
        b = np.array([pos[e["target"]] for e in conn])
        d = b - a
        length = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        normal = np.column_stack((-d[:, 1], d[:, 0])) / length
        side = np.asarray(edge_offsets(conn))[:, None] * normal
        gap = 0.2 / length  # start and stop short of the nodes (and their labels)
        rec.log(
            f"{base}/weights/edges",
            rr.Arrows2D(
                origins=a + d * gap + side,
                vectors=d * (1.0 - 2.0 * gap),
                colors=[(*COLORS["positive" if e["weight"] >= 0 else "negative"], 210) for e in conn],
                radii=[edge_radius(e["weight"]) for e in conn],
                labels=[f"{e['weight']:+.3f}" for e in conn],
                show_labels=False,
                draw_order=1.0,
            ),
            static=True,
        )
    wires = [e for e in edges if e["kind"] != "connection"]
    rec.log(
        f"{base}/weights/wires",
        rr.LineStrips2D(
            [[tuple(pos[e["source"]]), tuple(pos[e["target"]])] for e in wires],
            colors=[COLORS["wire"]],
            radii=[-0.8],
            draw_order=0.5,
        ),
        static=True,
    )
    rec.log(
        f"{base}/weights/nodes",
        rr.Points2D(
            [tuple(pos[n["id"]]) for n in nodes],
            radii=-6.0,
            colors=[_node_color(n) for n in nodes],
            labels=[n["label"] for n in nodes],
            show_labels=True,
            draw_order=2.0,
        ),
        static=True,
    )
    meta = genome.meta
    label = {n["id"]: n["label"] for n in nodes}
    n_neurons = sum(n["kind"] == "neuron" for n in nodes)
    n_out = sum(n["kind"] == "output" for n in nodes)
    if isinstance(genome, Genome):
        head = [
            f"### Active network: {n_neurons} of {genome.spec.n_nodes} neurons, {plural(genome.spec.outputs, 'output')}",
            "",
            f"{genome.spec.rows}x{genome.spec.cols} grid, ",
        ]
        u = "u = mean(outputs)"
    else:
        method = getattr(genome, "method", None) or meta.get("config", {}).get("method", "?")
        head = [f"### Network: {n_neurons} neurons, {plural(n_out, 'output')}", "", f"method {method}, "]
        a, b = genome.network().output_map
        u = (
            "u = mean(outputs)"
            if (a, b) == (1.0, 0.0)
            else f"u = {a:g} mean(outputs) {'+' if b >= 0 else '-'} {abs(b):g}"
        )
    lines = [
        *head[:-1],
        head[-1] + f"fitness {meta.get('fitness', '?')}, "
        f"seed {meta.get('seed', '?')}, evolved on {meta.get('physics', {}).get('backend', '?')}",
        "",
        f"Task: {task.describe()}; {u}; {task.decision_rule()}",
        "",
        "Arrows: blue = positive weight, red = negative, width grows with log(1 + |weight|) "
        "(|w| = 1: 1.6 pt, 2.4: 2.5 pt, 28 and more: 6 pt); two connections between the same "
        "two nodes are drawn side by side. Inputs on the left, neurons by depth, outputs and the "
        "force on the right.",
        "",
        "| from | to | weight |",
        "|---|---|---|",
    ]
    lines += [f"| {label[e['source']]} | {label[e['target']]} | {e['weight']:+.4f} |" for e in conn]
    lines += [
        f"| {label[e['source']]} | {label[e['target']]} | (output gene) |" for e in edges if e["kind"] == "output"
    ]
    rec.log(f"{base}/summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)


def backend_label(backend) -> str:
    """A short name of a backend and its options, e.g. "MuJoCo (rk4, coulomb cart friction, bang-bang force)"."""
    d = backend.describe()
    name = BACKEND_NAMES.get(d.get("backend"), str(d.get("backend")))
    task = getattr(backend, "task", None) or Task()
    friction = d.get("cart_friction", task.cart_friction)
    extra = ["no cart friction" if friction == "off" else f"{friction} cart friction", f"{task.force} force"]
    if d.get("equations", task.equations) != "correct":
        extra.append(f"{task.equations} equations: gravity reversed")
    return f"{name} ({', '.join([str(d.get('integrator')), *extra])})"


def log_champion(
    rec: rr.RecordingStream,
    prefix: str,
    genome: Genome,
    backend,
    start: np.ndarray | None = None,
    max_steps: int | None = None,
    offset: Sequence[float] = (0.0, 0.0, 0.0),
    label: str | None = None,
    network: bool = True,
    colors: Mapping[str, Sequence[int]] | None = None,
    cart_color: Sequence[int] | None = None,
    width: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate a champion (start: ``meta["start_state"]`` or zeros) and log trajectory, scene and network.

    The backend's task sets the force rule the recording shows; a run that stops before
    ``max_steps`` gets its failure marked (:func:`log_failure`). ``width``: line width of its series.

    ``network=False`` leaves the network out (log it once with :func:`log_network`
    when several backends run the same genome).
    """
    if start is None:
        start = genome.meta.get("start_state") or np.zeros(6)
    if max_steps is None:
        max_steps = int(genome.meta.get("goal", TASK.goal))
    task = getattr(backend, "task", None) or Task()
    states, forces = backend.trajectory(genome.network(), np.asarray(start, dtype=np.float64), max_steps)
    log_trajectory(
        rec,
        prefix,
        states,
        forces,
        label=label,
        colors=colors,
        force_mode=task.force,
        force_magnitude=task.force_magnitude,
        width=width,
    )
    log_scene(
        rec,
        prefix,
        states,
        forces,
        offset=offset,
        cart_color=cart_color,
        label=label,
        force_magnitude=task.force_magnitude,
    )
    failure = failure_of(states, task, max_steps)
    if failure is not None:
        log_failure(rec, prefix, failure)
    if network:
        log_network(rec, prefix, genome, task)
    return states, forces


def force_differences(fa: np.ndarray, fb: np.ndarray, tolerance: float = FORCE_TOLERANCE) -> dict[str, np.ndarray]:
    """Where two force sequences differ over their common length: {"sign": mask, "value": mask, "any": mask}.

    "sign": the forces push opposite ways (or one is zero and the other not); "value":
    the same sign but more than ``tolerance`` N apart (round-off, e.g. 1e-12 N between two
    continuous forces from states 1e-13 apart, does not count).
    """
    m = min(len(fa), len(fb))
    a, b = np.asarray(fa[:m], dtype=np.float64), np.asarray(fb[:m], dtype=np.float64)
    sign = np.sign(a) != np.sign(b)
    value = ~sign & (np.abs(a - b) > tolerance)
    return {"sign": sign, "value": value, "any": sign | value}


def first_index(mask: np.ndarray) -> int | None:
    """The first index where mask is True, or None."""
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None


def log_difference(
    rec: rr.RecordingStream,
    path: str,
    a: tuple[np.ndarray, np.ndarray],
    b: tuple[np.ndarray, np.ndarray],
    names: tuple[str, str] = ("b", "a"),
    dt: float = TASK.decision_interval,
    window: int = SHARE_WINDOW,
    marks: Mapping[str, int | None] | None = None,
) -> int:
    """Log b - a over the common length at ``PATH/{x,theta1,theta2,force}`` and where the forces differ; return rows.

    ``PATH/force_differs`` is the percentage of decisions among the last ``window`` whose
    forces differ (:func:`force_differences`: in sign, or by more than round-off) and
    ``PATH/force_differs/first`` a point at the first such decision. ``marks`` ({state
    name: decision}) puts a point on a state difference's plot (e.g. where the states part).
    """
    (sa, fa), (sb, fb) = a, b
    n = min(len(sa), len(sb))
    colors = {"x": COLORS["x"], "theta1": COLORS["pole1"], "theta2": COLORS["pole2"]}
    for name, col in STATE_COLUMN.items():
        p = f"{path}/{name}"
        diff = sb[:n, col] - sa[:n, col]
        rec.log(
            p,
            rr.SeriesLines(
                names=f"{name}: {names[0]} - {names[1]}", colors=[colors[name]], aggregation_policy="MinMax"
            ),
            static=True,
        )
        rec.send_columns(p, indexes=_times(n, dt), columns=rr.Scalars.columns(scalars=diff))
        step = (marks or {}).get(name)
        if step is not None and step < n:
            _log_cross(rec, f"{p}/mark", f"states part at decision {step}", step, diff[step], dt, (255, 255, 255))
    m = min(len(fa), len(fb))
    if m:
        p = f"{path}/force"
        rec.log(
            p,
            rr.SeriesLines(
                names=f"force: {names[0]} - {names[1]}",
                colors=[COLORS["force"]],
                interpolation_mode="StepAfter",
                aggregation_policy="MinMax",
            ),
            static=True,
        )
        rec.send_columns(p, indexes=_times(m, dt), columns=rr.Scalars.columns(scalars=fb[:m] - fa[:m]))
        differs = force_differences(fa, fb)["any"]
        p = f"{path}/force_differs"
        rec.log(
            p,
            rr.SeriesLines(
                names=f"% of decisions whose forces differ, last {window * dt:g} s",
                colors=[COLORS["force"]],
                aggregation_policy="MinMax",
            ),
            static=True,
        )
        share = 100.0 * sliding_mean(differs, window)
        rec.send_columns(p, indexes=_times(m, dt), columns=rr.Scalars.columns(scalars=share))
        first = first_index(differs)
        if first is not None:
            label = f"first different force: decision {first}"
            _log_cross(rec, f"{p}/first", label, first, share[first], dt, (255, 255, 255))
    return n


# ----------------------------------------------------------------------------------------------- layout


WINDOW = 250  # decisions (5 s) either side of the time cursor in the replay plots
NICE = (1.15, 1.6, 2.3, 3.45, 4.6, 11.5)  # half ranges (times a power of ten) whose power-of-ten ticks get labels


def nice_half_range(*arrays: np.ndarray, floor: float = 1e-6) -> float:
    """A plot's +-range covering every finite |value| with room above, chosen so the plot labels its ticks.

    The viewer (Rerun 0.41) labels ticks only at powers of ten, and only where they are
    more than about 20 px apart (seen: 18 px apart unlabelled, 26 px labelled): the plots,
    two to a row, some 270 px high, label the ticks of a +-(1.15 .. 4.6) x 10^k range at
    10^k. The top tick sits at least 13% below the edge, so its label is not cut.
    """
    vals = [np.abs(np.asarray(a, dtype=np.float64).ravel()) for a in arrays if np.size(a)]
    v = np.concatenate(vals) if vals else np.zeros(1)
    v = v[np.isfinite(v)]
    m = max(float(np.max(v)) if len(v) else 0.0, floor) * 1.02
    k = 10.0 ** np.floor(np.log10(m / NICE[0]))
    return float(next((c * k for c in NICE if c * k >= m), NICE[-1] * k))


def trajectory_ranges(prefix: str, states: np.ndarray) -> dict[str, float]:
    """{series entity path: +-range} for a trajectory's pole angles (explicit ranges give the plots their ticks)."""
    states = np.asarray(states, dtype=np.float64)
    return {f"{prefix}/trajectory/{n}": nice_half_range(states[:, STATE_COLUMN[n]]) for n in ("theta1", "theta2")}


def difference_ranges(path: str, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> dict:
    """{series entity path: +-range} for the state differences log_difference writes."""
    n = min(len(a[0]), len(b[0]))
    return {f"{path}/{k}": nice_half_range(b[0][:n, c] - a[0][:n, c]) for k, c in STATE_COLUMN.items()}


def _time_axis(window: int | None):
    """A plot's x range: +-window decisions around the time cursor (it scrolls along on playback), or the whole run."""
    if window is None:
        rng = rr.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    else:
        rng = rr.TimeRange(
            start=rrb.TimeRangeBoundary.cursor_relative(seq=-window),
            end=rrb.TimeRangeBoundary.cursor_relative(seq=window),
        )
    return rrb.TimeAxis(view_range=rng, link="Independent")


class _Layout:
    """What the views need to know beyond entity paths: the task (limits, force rule), data ranges, colour keys."""

    def __init__(self, task: Task | None, ranges: Mapping[str, float] | None, key: str = "") -> None:
        self.task = task or Task()
        self.ranges = dict(ranges or {})
        self.key = key  # which colour is which backend, for the replay tab's name (legends would cover data)

    def series(
        self, name: str, paths: Sequence[str], y_range: tuple[float, float] | None = None, window: int | None = WINDOW
    ) -> rrb.TimeSeriesView:
        """A time-series view of ``paths``; without ``y_range``, +- the widest known range of its series.

        Every plot gets an explicit y range: the viewer sizes a plot's tick labels to the
        first frame it draws, so a plot that opens on zeros keeps a lone "0" tick. No
        legend: the title says what each colour is (a legend covers the data under it).
        """
        if y_range is None:
            half = max((self.ranges[p] for p in paths if p in self.ranges), default=None)
            y_range = (-half, half) if half else None
        axis = rrb.ScalarAxis(range=y_range) if y_range else None
        return rrb.TimeSeriesView(
            name=name,
            origin="/",
            contents=list(paths),
            axis_y=axis,
            axis_x=_time_axis(window),
            plot_legend=rrb.PlotLegend(visible=False),
        )

    def trajectories(self, prefixes: Sequence[str], window: int | None = WINDOW) -> list:
        """x and each pole angle in its own plot, then (around the cursor) the force and its 1 s summary, or
        (whole run) its 10 s summary: a +-F force over 100,000 decisions is a solid band."""

        def paths(*names: str) -> list[str]:
            return [f"{p}/trajectory/{n}" for p in prefixes for n in names]

        t = self.task
        f, dt = t.force_magnitude, TASK.decision_interval
        # (a red cross on a plot marks where a run failed: log_failure)
        x_half = nice_half_range(np.array([t.track_limit]))
        views = [
            self.series(
                f"cart position x (m); track ends at +-{t.track_limit:g}",
                [*paths("x"), *paths("failure/x")],
                (-x_half, x_half),
                window,
            )
        ]
        limit = f"; fails beyond +-{t.angle_limit:.3g}" if t.angle_limit is not None else "; no angle limit"
        if t.equations != "correct":
            limit += f" ({t.equations} equations: hanging)"
        views += [
            self.series(f"long pole theta1 (rad){limit}", [*paths("theta1"), *paths("failure/theta1")], window=window),
            self.series(f"short pole theta2 (rad){limit}", [*paths("theta2"), *paths("failure/theta2")], window=window),
        ]
        long = "" if window else "_long"
        w = SHARE_WINDOW if window else LONG_WINDOW
        if t.force == "bang-bang":
            if window:
                views.append(
                    self.series(f"force (N): bang-bang +-{f:g} N", paths("force"), (-1.2 * f, 1.2 * f), window)
                )
            views.append(
                self.series(
                    f"% of decisions pushing +{f:g} N, last {w * dt:g} s",
                    paths(f"push_share{long}"),
                    (-5.0, 115.0),
                    window,
                )
            )
        else:
            if window:
                views.append(
                    self.series(
                        f"force (N): continuous, {f:g} N x clip(u, -1, 1)", paths("force"), (-1.2 * f, 1.2 * f), window
                    )
                )
            views.append(
                self.series(
                    f"mean force (N), last {w * dt:g} s", paths(f"mean_force{long}"), (-1.2 * f, 1.2 * f), window
                )
            )
        return views

    def differences(self, path: str, threshold: float | None = None) -> rrb.Container:
        """MuJoCo - analytic over the whole run: x and each angle on its own scale, and how often the forces differ."""
        part = f" (x: states part by > {threshold:g})" if threshold is not None else ""
        return rrb.Grid(
            self.series(f"x (m){part}", [f"{path}/x", f"{path}/x/mark"], window=None),
            self.series("long pole theta1 (rad)", [f"{path}/theta1", f"{path}/theta1/mark"], window=None),
            self.series("short pole theta2 (rad)", [f"{path}/theta2", f"{path}/theta2/mark"], window=None),
            self.series(
                f"% of forces differing, last {SHARE_WINDOW * TASK.decision_interval:g} s (x: first)",
                [f"{path}/force_differs", f"{path}/force_differs/first"],
                (-5.0, 115.0),
                window=None,
            ),
            grid_columns=2,
            name="MuJoCo - analytic, whole run",
        )


# camera in the cart's own frame (the view's origin is the cart, so it follows it): in front, a little to the
# left and above, so the short pole (hinged behind the long one) shows beside it and the rig fills the view.
# Not a tracking camera: Rerun 0.41 places the tracking eye of a view in a tab that is hidden when the file
# opens against the tracked entity (a face-filling close-up), so every champion tab but the first was useless.
CAMERA = {"position": (-0.8, -1.9, 0.8), "look_target": (0.0, 0.0, 0.45), "eye_up": (0.0, 0.0, 1.0)}


def _scene_view(prefix: str, name: str) -> rrb.Spatial3DView:
    return rrb.Spatial3DView(
        name=name,
        origin=f"{prefix}/scene/cart",
        contents=f"{prefix}/scene/**",
        eye_controls=rrb.EyeControls3D(**CAMERA),
    )


def _network_view(prefix: str, name: str, bounds) -> rrb.Spatial2DView:
    (x0, x1), (y0, y1) = bounds
    return rrb.Spatial2DView(
        name=name,
        origin=f"{prefix}/network/weights",
        background=(18, 18, 18),
        visual_bounds=rrb.VisualBounds2D(x_range=(x0, x1), y_range=(y0, y1)),
    )


def plural(n: int, noun: str) -> str:
    """'1 output', '4 outputs': a count and its noun, in the number the count needs."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def network_title(genome: Genome, who: str = "") -> str:
    """The name of a network view: whose network and how much of the grid it uses."""
    who = f" {who}" if who else ""
    if not isinstance(genome, Genome):
        net = genome.network()
        return f"network{who}: {plural(net.n_nodes, 'neuron')}, {plural(len(net.outputs), 'output')}"
    n = len(genome.active_nodes())
    s = genome.spec
    return f"network{who}: {n} of {s.n_nodes} neurons active ({s.rows}x{s.cols}), {plural(s.outputs, 'output')}"


def _network_pair(prefix: str, genome: Genome, name: str, horizontal: bool) -> rrb.Container:
    bounds = network_bounds(network_layout(genome)[0])
    views = (
        _network_view(prefix, network_title(genome), bounds),
        rrb.TextDocumentView(name="connections and weights", origin=f"{prefix}/network/summary"),
    )
    return rrb.Horizontal(*views, column_shares=[3, 1], name=name) if horizontal else rrb.Tabs(*views, name=name)


def _series_tabs(layout: _Layout, prefixes: Sequence[str], difference: rrb.Container | None = None) -> rrb.Tabs:
    # two plots to a row: a plot twice as high labels its ticks over twice the range
    tabs = [
        rrb.Grid(
            *layout.trajectories(prefixes),
            grid_columns=2,
            name=f"around the cursor (+-{WINDOW * TASK.decision_interval:g} s)",
        ),
        rrb.Grid(*layout.trajectories(prefixes, window=None), grid_columns=2, name="whole run"),
    ]
    if difference is not None:
        tabs.append(difference)
    return rrb.Tabs(*tabs, name="time series")


def champion_tab(
    prefix: str,
    genome: Genome | None,
    title: str,
    scene_name: str,
    layout: _Layout | None = None,
    network_below: bool = True,
):
    """One champion: its scene (and, ``network_below``, its network under it) left, its time series right.

    With ``network_below=False`` the network is left to a tab of its own (:func:`champion_tabs`).
    """
    layout = layout or _Layout(None, None)
    left = [_scene_view(prefix, scene_name)]
    if genome is not None and network_below:
        left.append(_network_pair(prefix, genome, "network", horizontal=False))
    return rrb.Horizontal(
        rrb.Vertical(*left, row_shares=[1, 1][: len(left)], name="scene and network"),
        _series_tabs(layout, [prefix]),
        column_shares=[1, 1],
        name=title,
    )


def comparison_tabs(
    prefixes: Sequence[str],
    genome: Genome | None,
    labels: Mapping[str, str],
    difference: str | None = None,
    network: str = "network",
    layout: _Layout | None = None,
    threshold: float | None = None,
) -> list:
    """Several backends running one genome: their scenes stacked, overlaid series, the difference; one network."""
    layout = layout or _Layout(None, None)
    scenes = rrb.Vertical(*[_scene_view(p, f"cart and poles: {labels.get(p, p)}") for p in prefixes], name="scenes")
    diff = layout.differences(difference, threshold) if difference else None
    names = " and ".join(labels.get(p, p).split(" (")[0] for p in prefixes) + layout.key
    tabs = [rrb.Horizontal(scenes, _series_tabs(layout, prefixes, diff), column_shares=[1, 1], name=f"replay: {names}")]
    if genome is not None:
        tabs.append(_network_pair(network, genome, "network", horizontal=True))
    return tabs


MAX_PROGRESS_PANELS = 12  # runs up to which each gets its own progress chart; more share one


def progress_tab(runs: Sequence[str] = ()) -> rrb.Container:
    """Parent fitness against evaluations (drawn charts, same axes: they show on any timeline) and a table of the runs.

    One chart per run (``runs``: their labels) up to MAX_PROGRESS_PANELS, else one chart of all
    (as :func:`log_progress_charts` draws them).
    """
    (x0, x1), (y0, y1) = progress_bounds()

    def chart(name: str, title: str) -> rrb.Spatial2DView:
        return rrb.Spatial2DView(
            name=title,
            origin=f"{PROGRESS_ENTITY}/{rr.escape_entity_path_part(name)}",
            background=(18, 18, 18),
            visual_bounds=rrb.VisualBounds2D(x_range=(x0, x1), y_range=(y0, y1)),
        )

    if runs and len(runs) <= MAX_PROGRESS_PANELS:
        charts = rrb.Grid(*[chart(r, f"{r}: parent fitness against evaluations") for r in runs], name="every run")
    else:
        charts = chart("all", "parent fitness against evaluations, every run")
    return rrb.Horizontal(
        charts,
        rrb.TextDocumentView(name="runs", origin="progress_summary"),
        column_shares=[3, 1],
        name="evolution progress",
    )


def build_blueprint(
    champions: Sequence[str],
    *,
    progress: bool = False,
    together: bool = False,
    difference: str | None = None,
    genomes: Mapping[str, Genome] | None = None,
    labels: Mapping[str, str] | None = None,
    network: str | None = None,
    runs: Sequence[str] = (),
    task: Task | None = None,
    ranges: Mapping[str, float] | None = None,
    key: str = "",
    threshold: float | None = None,
    network_tab: bool = False,
) -> rrb.Blueprint:
    """A layout on the ``step`` timeline, every view showing its data when its tab opens.

    Per champion a tab: its 3D scene (a camera following the cart), its network
    (``genomes[prefix]``; in a tab of its own with ``network_tab``, for one large
    network) and its time series (around the time cursor, and over the whole run).
    ``together``: the champions are one genome on several backends: their scenes
    stacked (one camera each), their series overlaid, the ``difference`` subtree in its
    own tab (``threshold``: the state difference its marks stand for), and one network
    tab (logged at ``network``/network). ``progress`` adds the evolution-progress tab
    (``runs``: the run labels log_progress_charts drew). ``labels`` names each champion;
    ``task`` gives the limits and force rule the plots show; ``ranges`` ({series path:
    +-range}, from trajectory_ranges / difference_ranges) the y ranges of plots whose
    scale depends on the data; ``key`` is added to every plot title (which colour is what).
    """
    genomes, labels = genomes or {}, labels or {}
    layout = _Layout(task, ranges, key)
    tabs: list = []
    if together and champions:
        net = champions[0] if network is None else network
        first = genomes.get(net) or next(iter(genomes.values()), None)
        tabs += comparison_tabs(champions, first, labels, difference, net, layout, threshold)
    else:
        for p in champions:
            lab = labels.get(p, p)
            tabs.append(champion_tab(p, genomes.get(p), lab, f"cart and poles: {lab}", layout, not network_tab))
            if network_tab and genomes.get(p) is not None:
                tabs.append(_network_pair(p, genomes[p], "network", horizontal=True))
    if progress:
        tabs.append(progress_tab(runs))
    root = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs, name="cgpann")
    return rrb.Blueprint(
        root,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="step", fps=1.0 / TASK.decision_interval, state="collapsed"),
    )


def send_blueprint(rec: rr.RecordingStream, blueprint: rrb.Blueprint) -> None:
    """Make ``blueprint`` the active and default layout of the recording."""
    rec.send_blueprint(blueprint, make_active=True, make_default=True)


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


def read_rrd(path: str | Path) -> dict[str, list]:
    """The recording store of an .rrd file as {entity path: [rerun.chunk.Chunk, ...]} (for tests and checks)."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def read_column(chunks: Sequence, component: str, index: str = "step") -> tuple[np.ndarray, list]:
    """Rows of ``component`` (e.g. "Scalars:scalars") over the temporal chunks, sorted by ``index``.

    Duration and timestamp indexes (``sim_time``) come back as integer nanoseconds.
    """
    times, values = [], []
    for c in chunks:
        if c.is_static:
            continue
        rb = c.to_record_batch()
        if component not in rb.schema.names or index not in rb.schema.names:
            continue
        col = rb.column(index)
        if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
            col = col.cast(pa.int64())  # nanoseconds
        times.extend(col.to_pylist())
        values.extend(rb.column(component).to_pylist())
    order = np.argsort(np.asarray(times), kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def read_scalars(chunks: Sequence, index: str = "step") -> tuple[np.ndarray, np.ndarray]:
    """(index values, scalars) of a one-scalar-per-row series, sorted by index."""
    t, v = read_column(chunks, "Scalars:scalars", index)
    return t, np.asarray([row[0] for row in v], dtype=np.float64)


_CONTAINER_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


def read_blueprint(path: str | Path) -> dict:
    """The last layout sent to an .rrd file, as plain data (for tests and checks).

    Returns {"timeline": the time panel's timeline, "panels": {panel: state}, "root": node};
    a container node is {"kind": "tabs" | "horizontal" | "vertical" | "grid", "name",
    "children"}; a view node is {"kind": "view", "class" (e.g. "TimeSeries", "3D"),
    "name", "origin", "contents" (query expressions), "properties" ({archetype: {field:
    value}}, e.g. properties["ScalarAxis"]["range"])}.
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    latest: dict[tuple[str, str], tuple[int, object]] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            rb = chunk.to_record_batch()
            names = rb.schema.names
            order = rb.column("blueprint").to_pylist() if "blueprint" in names else [0] * rb.num_rows
            for name in names:
                col = rb.column(name)
                if ":" not in name or pa.types.is_timestamp(col.type) or pa.types.is_duration(col.type):
                    continue
                for t, v in zip(order, col.to_pylist(), strict=True):
                    key = (chunk.entity_path, name)
                    if v is not None and (key not in latest or (t or 0) >= latest[key][0]):
                        latest[key] = (t or 0, v)
    comp: dict[str, dict[str, object]] = {}
    for (ent, name), (_, v) in latest.items():
        comp.setdefault(ent.strip("/"), {})[name] = v[0] if isinstance(v, list) and len(v) == 1 else v

    def uuid_path(raw) -> str:
        if isinstance(raw, list):  # a raw 16-byte id
            import uuid

            return str(uuid.UUID(bytes=bytes(raw)))
        return str(raw)

    def node(ref: str) -> dict:
        c = comp.get(ref, {})
        if ref.startswith("view/"):
            props = {}
            for ent, fields in comp.items():
                if ent.startswith(ref + "/"):
                    arch = ent[len(ref) + 1 :]
                    props[arch] = {k.split(":", 1)[1]: v for k, v in fields.items()}
            contents = props.pop("ViewContents", {}).get("query", [])
            return {
                "kind": "view",
                "class": c.get("ViewBlueprint:class_identifier"),
                "name": c.get("ViewBlueprint:display_name"),
                "origin": c.get("ViewBlueprint:space_origin"),
                "contents": contents if isinstance(contents, list) else [contents],
                "properties": props,
            }
        kids = c.get("ContainerBlueprint:contents") or []
        if isinstance(kids, str):  # a one-child container (single values are unwrapped above)
            kids = [kids]
        return {
            "kind": _CONTAINER_KINDS.get(c.get("ContainerBlueprint:container_kind"), "?"),
            "name": c.get("ContainerBlueprint:display_name"),
            "children": [node(k) for k in kids],
            "active_tab": c.get("ContainerBlueprint:active_tab"),
        }

    root = comp.get("viewport", {}).get("ViewportBlueprint:root_container")
    panels = {
        p: comp.get(p, {}).get("PanelBlueprint:state") for p in ("blueprint_panel", "selection_panel", "time_panel")
    }
    return {
        "timeline": comp.get("time_panel", {}).get("TimePanelBlueprint:timeline"),
        "panels": panels,
        "root": node(f"container/{uuid_path(root)}") if root is not None else None,
    }


def blueprint_views(tree: dict) -> list[dict]:
    """Every view in a read_blueprint tree (depth first), each with "tabs": the names of the containers above it."""
    out: list[dict] = []

    def walk(n: dict, above: tuple) -> None:
        if n["kind"] == "view":
            out.append({**n, "tabs": above})
        else:
            for k in n["children"]:
                walk(k, (*above, n["name"]))

    if tree.get("root"):
        walk(tree["root"], ())
    return out


def view_entities(view: dict, entities: Iterable[str]) -> list[str]:
    """The entity paths (as in read_rrd, "/a/b") that a view's contents select (simple include/exclude queries)."""
    origin = "/" + str(view["origin"] or "/").strip("/")
    inc, exc = [], []
    for expr in view["contents"]:
        expr = str(expr).strip()
        dest = exc if expr.startswith("-") else inc
        expr = expr.lstrip("+- ").replace("$origin", origin)
        dest.append("/" + expr.strip("/"))

    def match(pattern: str, ent: str) -> bool:
        if pattern.endswith("/**"):
            base = pattern[:-3].rstrip("/") or "/"
            return base == "/" or ent == base or ent.startswith(base + "/")
        return ent == pattern

    return [e for e in entities if any(match(p, e) for p in inc) and not any(match(p, e) for p in exc)]


def _by_seed(label: str) -> tuple:
    """Sort key: labels ending in seed-N by N, others after them by name."""
    tail = label.rsplit("seed-", 1)[-1]
    return (0, int(tail)) if tail.isdigit() else (1, label)


class EvolutionLogger:
    """What ``evolve`` logs: per finished run its progress and its champion (trajectory, scene, network).

    Call :meth:`run_finished` from ``on_result`` (main process) and :meth:`close` at the
    end (also after an interrupt); :meth:`report` says what was written where. The
    blueprint is sent on close, and after every run too when ``live`` (streaming to a
    viewer), so new champions appear as they finish. ``path`` and ``viewer`` describe
    the sinks for the report.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        backend,
        live: bool = False,
        path: str | Path | None = None,
        viewer: str | None = None,
    ) -> None:
        self.rec, self.backend, self.live = rec, backend, live
        self.path, self.viewer = (Path(path) if path is not None else None), viewer
        self.prefixes: list[str] = []
        self.genomes: dict[str, Genome] = {}
        self.labels: dict[str, str] = {}
        self.rows: dict[str, str] = {}
        self.run_labels: list[str] = []
        self.progress: list[dict] = []
        self.ranges: dict[str, float] = {}
        self.runs = 0
        self.viewer_ok: bool | None = None
        self.seconds = 0.0  # time spent logging

    def _blueprint(self) -> rrb.Blueprint:
        return build_blueprint(
            sorted(self.prefixes, key=_by_seed),
            progress=True,
            genomes=self.genomes,
            labels=self.labels,
            runs=sorted(self.run_labels, key=_by_seed),
            task=getattr(self.backend, "task", None),
            ranges=self.ranges,
        )

    def run_finished(self, result) -> None:
        """Log one finished run (a cgpann.experiment.RunResult)."""
        t0 = time.perf_counter()
        label = f"seed-{result.seed}"
        log_progress(self.rec, label, result.history, end=result.evaluations)
        self.progress.append(
            {
                "label": label,
                "history": [list(h) for h in result.history] or [[0, 0]],
                "end": int(result.evaluations),
                "success": bool(result.success),
                "color": run_color(label),
            }
        )
        self.progress.sort(key=lambda r: _by_seed(r["label"]))
        goal = getattr(getattr(self.backend, "task", None), "goal", None) or TASK.goal
        log_progress_charts(self.rec, self.progress, goal, one_chart=len(self.progress) > MAX_PROGRESS_PANELS)
        status = "success" if result.success else f"failed, best {result.best_fitness}"
        self.rows[label] = f"| {label} | {status} | {result.evaluations} | {result.best_fitness} |"
        self.run_labels.append(label)
        text = [
            "### Runs finished",
            "",
            "| run | result | evaluations | best fitness |",
            "|---|---|---|---|",
            *(self.rows[k] for k in sorted(self.rows, key=_by_seed)),
            "",
            "Charts: the parent's fitness (decisions balanced) from the evaluation that found "
            "it until the next improvement, every run on the same axes; green dot: the goal reached, "
            "red: the run stopped at --max-evals.",
        ]
        self.rec.log(
            "progress_summary", rr.TextDocument("\n".join(text), media_type=rr.MediaType.MARKDOWN), static=True
        )
        if result.champion is not None:
            prefix = f"champions/{label}"
            states, _ = log_champion(self.rec, prefix, result.champion, self.backend, label=label)
            self.ranges.update(trajectory_ranges(prefix, states))
            self.prefixes.append(prefix)
            self.genomes[prefix] = result.champion
            self.labels[prefix] = f"{label}: {status}, {result.evaluations} evaluations"
        self.runs += 1
        if self.live:
            send_blueprint(self.rec, self._blueprint())
        self.seconds += time.perf_counter() - t0

    def close(self) -> bool:
        """Send the final layout and close the recording (False: a viewer was unreachable)."""
        t0 = time.perf_counter()
        if self.prefixes:
            send_blueprint(self.rec, self._blueprint())
        self.viewer_ok = close(self.rec)
        self.seconds += time.perf_counter() - t0
        return self.viewer_ok

    def report(self) -> str:
        """One line saying what was logged where (after close)."""
        runs = f"{self.runs} run{'' if self.runs == 1 else 's'}"
        where = []
        if self.path is not None:
            where.append(str(self.path))
        if self.viewer is not None and self.viewer_ok is not False:
            where.append(self.viewer)
        lost = f"{self.viewer} could not be reached, nothing was shown there; " if self.viewer_ok is False else ""
        if not where:
            return f"rerun: {lost}nothing was logged"
        tail = f"; open it with: rerun {self.path}" if self.path is not None else ""
        return f"rerun: {lost}logged {runs} to {' and '.join(where)} in {self.seconds:.2f} s{tail}"
