"""Evolution progress in a recording: each run's parent fitness against evaluations, as a series and as drawn charts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from cgpann.recording.style import FAILURE_COLOR, run_color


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


def nice_top(v: float) -> float:
    """The smallest 1, 2, 2.5 or 5 times a power of ten at or above v (1.0 for v <= 0): a chart's top."""
    if not v > 0:
        return 1.0
    k = 10.0 ** np.floor(np.log10(v))
    return next(c * k for c in (1.0, 2.0, 2.5, 5.0, 10.0) if c * k >= v * (1 - 1e-12))


def log_progress_charts(
    rec: rr.RecordingStream,
    runs: Sequence[Mapping],
    goal: float,
    one_chart: bool = False,
    y_title: str | None = None,
) -> None:
    """Every run's parent fitness against evaluations, drawn on shared fixed axes (static, any timeline shows it).

    ``runs``: dicts with label, history ([[evaluations, parent fitness], ...]), end (the
    run's evaluations), success and color. Each run gets a chart at
    ``progress_chart/LABEL`` (``one_chart``: all runs in ``progress_chart/all``), all
    with the same axes (0 to the longest run's evaluations, 0 to the goal), tick labels,
    axis titles and the run's end marked: a green dot "goal at N" or a red cross "failed".
    ``goal`` is the y axis' top; ``y_title`` its title (default: decisions balanced up to the goal).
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
                labels=["evaluations", y_title or f"parent fitness (decisions balanced, goal {goal:g})"],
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
            text = (
                f"{'goal' if y_title is None else 'success'} at {r['end']:,}"
                if r["success"]
                else f"failed: best {best:g} after {r['end']:,}"
            )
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


MAX_PROGRESS_PANELS = 12  # runs up to which each gets its own progress chart; more share one
