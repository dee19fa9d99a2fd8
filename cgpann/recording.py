"""Rerun recordings of evolution and of champion controllers (all Rerun logging lives here).

A recording (``.rrd`` file, or a live viewer) holds, per champion under an entity prefix:

* ``PREFIX/trajectory/{x, theta1, theta2, force}``: the closed-loop run on the ``step``
  (decision index) and ``sim_time`` (seconds) timelines, one row per decision, sent as
  columns (:func:`log_trajectory`);
* ``PREFIX/scene/...``: the track (static), the cart and both poles, whose transforms
  follow the trajectory (:func:`log_scene`);
* ``PREFIX/network/graph``: the active network as a graph laid out in columns (program
  inputs, active neurons at their grid column, outputs), and ``PREFIX/network/weights``,
  the same drawing with each edge coloured by the sign of its weight and labelled with it
  (:func:`log_network`);

and, for evolution, ``progress/RUN``: parent fitness on the ``evaluations`` timeline
(:func:`log_progress`). :func:`build_blueprint` lays these out. Every function takes an
explicit :class:`rerun.RecordingStream`, so several recordings can be open at once.

Nothing here needs a display or a GPU to write a file; :func:`open_recording` refuses to
spawn a viewer where none can start (:class:`ViewerUnavailable`) instead of failing later.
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
import rerun.blueprint.archetypes as rrba

from cgpann.functions import FUNCTION_NAMES
from cgpann.genome import Genome
from cgpann.params import NETWORK_INPUT_NAMES, TASK

APP_ID = "cgpann"
DEFAULT_PORT = 9876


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
    "pole1": (230, 153, 26),
    "pole2": (26, 179, 77),
    "force": (200, 40, 200),
    "input": (90, 140, 230),
    "sigmoid": (240, 160, 40),
    "tanh": (60, 180, 110),
    "output": (210, 70, 70),
    "positive": (40, 110, 220),
    "negative": (220, 60, 50),
}
SERIES = {"x": "cart position x (m)", "theta1": "long pole angle theta1 (rad)",
          "theta2": "short pole angle theta2 (rad)", "force": "force (N)"}  # fmt: skip
STATE_COLUMN = {"x": 0, "theta1": 2, "theta2": 4}


class ViewerUnavailable(RuntimeError):
    """A live viewer was asked for where none can start (no display) or be reached.

    ``sink`` is "spawn" or "connect": the request that failed.
    """

    def __init__(self, message: str, sink: str) -> None:
        super().__init__(message)
        self.sink = sink


def display_problem() -> str | None:
    """Why a native viewer cannot start here, or None if it probably can."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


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

    Raises ViewerUnavailable when ``spawn`` is asked for where no viewer can start (no
    display), or when spawning fails; a file sink alone works on any machine.
    """
    if path is None and not spawn and connect is None:
        raise ValueError("open_recording needs a path, spawn=True or a connect URL")
    rec = rr.RecordingStream(app_id, recording_id=recording_id)
    sinks: list = []
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(path)))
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
    rec.set_sinks(*sinks)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


def close(rec: rr.RecordingStream) -> bool:
    """Flush everything logged and close the sinks (a file sink is complete afterwards).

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
    return ok


def _times(n: int, dt: float, start: int = 0) -> list[rr.TimeColumn]:
    steps = np.arange(start, start + n, dtype=np.int64)
    return [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=steps * float(dt))]


def log_progress(rec: rr.RecordingStream, run_label: str, history: Sequence[Sequence[float]]) -> None:
    """Parent fitness against evaluations for one run, at ``progress/RUN_LABEL`` (``evaluations`` timeline)."""
    h = np.asarray(history, dtype=np.float64).reshape(-1, 2)
    if len(h) == 0:
        return
    path = f"progress/{rr.escape_entity_path_part(str(run_label))}"
    rec.log(path, rr.SeriesLines(names=str(run_label), interpolation_mode="StepAfter"), static=True)
    rec.log(path, rr.SeriesPoints(markers="circle", marker_sizes=2.0), static=True)
    rec.send_columns(path, indexes=[rr.TimeColumn("evaluations", sequence=h[:, 0].astype(np.int64))],
                     columns=rr.Scalars.columns(scalars=h[:, 1]))  # fmt: skip


def log_trajectory(
    rec: rr.RecordingStream, prefix: str, states: np.ndarray, forces: np.ndarray,
    dt: float = TASK.decision_interval, label: str | None = None,
) -> None:  # fmt: skip
    """Cart position, both pole angles (T+1 rows) and the force (T rows) as columns.

    Row t of ``PREFIX/trajectory/{x,theta1,theta2}`` is the state after t decisions;
    row t of ``PREFIX/trajectory/force`` is the force held during decision t.
    """
    states = np.asarray(states, dtype=np.float64)
    forces = np.asarray(forces, dtype=np.float64).reshape(-1)
    if states.ndim != 2 or states.shape[1] != 6:
        raise ValueError(f"states must have shape (T+1, 6); got {states.shape}")
    label = label or prefix
    for name, col in STATE_COLUMN.items():
        path = f"{prefix}/trajectory/{name}"
        rec.log(path, rr.SeriesLines(names=f"{label}: {name}"), static=True)
        rec.send_columns(path, indexes=_times(len(states), dt), columns=rr.Scalars.columns(scalars=states[:, col]))
    if len(forces):
        path = f"{prefix}/trajectory/force"
        rec.log(path, rr.SeriesLines(names=f"{label}: force", interpolation_mode="StepAfter"), static=True)
        rec.send_columns(path, indexes=_times(len(forces), dt), columns=rr.Scalars.columns(scalars=forces))


def _pole_quaternions(theta: np.ndarray) -> np.ndarray:
    """Rotations about +y by theta (tip toward +x for theta > 0) as (x, y, z, w)."""
    q = np.zeros((len(theta), 4))
    q[:, 1] = np.sin(0.5 * theta)
    q[:, 3] = np.cos(0.5 * theta)
    return q


def log_scene(
    rec: rr.RecordingStream, prefix: str, states: np.ndarray, forces: np.ndarray | None = None,
    dt: float = TASK.decision_interval, offset: Sequence[float] = (0.0, 0.0, 0.0),
) -> None:  # fmt: skip
    """The track (static) and the cart and poles moving with ``states`` at ``PREFIX/scene``.

    ``offset`` shifts the whole scene (to put two backends' carts side by side).
    Entities: ``scene/track``, ``scene/cart`` (translation per step), ``scene/cart/poleI``
    (hinge position, static) and ``scene/cart/poleI/rod`` (rotation per step), and
    ``scene/cart/force`` (an arrow, 0.3 m per 10 N).
    """
    states = np.asarray(states, dtype=np.float64)
    n = len(states)
    root = f"{prefix}/scene"
    rec.log(root, rr.Transform3D(translation=[float(v) for v in offset]), static=True)
    geo = scene_geometry()
    rec.log(f"{root}/track", rr.Boxes3D(
        centers=geo["track_centers"], half_sizes=geo["track_half_sizes"],
        colors=[COLORS["track"], COLORS["stop"], COLORS["stop"]], fill_mode="solid",
    ), static=True)  # fmt: skip
    cart = f"{root}/cart"
    rec.log(cart, rr.Boxes3D(half_sizes=[geo["cart_half_size"]], colors=[COLORS["cart"]], fill_mode="solid"),
            static=True)  # fmt: skip
    translation = np.zeros((n, 3))
    translation[:, 0] = states[:, 0]
    rec.send_columns(cart, indexes=_times(n, dt), columns=rr.Transform3D.columns(translation=translation))
    for i, col in enumerate((2, 4)):
        pole = f"{cart}/pole{i + 1}"
        rec.log(pole, rr.Transform3D(translation=geo["hinges"][i]), static=True)
        rod = f"{pole}/rod"
        rec.log(rod, rr.Capsules3D(lengths=[geo["pole_lengths"][i]], radii=[geo["pole_radii"][i]],
                                   colors=[COLORS[f"pole{i + 1}"]]), static=True)  # fmt: skip
        rec.send_columns(rod, indexes=_times(n, dt),
                         columns=rr.Transform3D.columns(quaternion=_pole_quaternions(states[:, col])))  # fmt: skip
    if forces is not None and len(forces):
        f = np.asarray(forces, dtype=np.float64).reshape(-1)
        vec = np.zeros((len(f), 3))
        vec[:, 0] = 0.3 * f / TASK.force
        arrow = f"{cart}/force"
        rec.log(arrow, rr.Arrows3D.from_fields(origins=[(0.0, 0.0, 0.0)], colors=[COLORS["force"]],
                                               radii=[0.01]), static=True)  # fmt: skip
        rec.send_columns(arrow, indexes=_times(len(f), dt), columns=rr.Arrows3D.columns(vectors=vec))


def network_layout(genome: Genome) -> tuple[list[dict], list[dict]]:
    """Nodes and edges of the active network, laid out in columns as in the paper's Figures 4 and 6.

    Program inputs sit in column 0, active neuron k at column 1 + its grid column and row
    = its grid row, outputs in the column after the grid. Node dicts have id, label,
    kind ("input" | "neuron" | "output"), function (neurons), column, row and position;
    edge dicts have source, target and weight (1.0 for output edges). Only switched-on
    connections of active neurons are edges (a repeated connection gives two edges).
    """
    s = genome.spec
    spacing = 100.0
    nodes: list[dict] = []
    ids: dict[int, str] = {}

    def add(node_id: str, label: str, kind: str, column: int, row: int, function: str | None = None) -> None:
        nodes.append({"id": node_id, "label": label, "kind": kind, "function": function, "column": column,
                      "row": row, "position": (column * spacing * 2.0, row * spacing)})  # fmt: skip

    for i in range(s.n_inputs):
        ids[i] = f"in{i}"
        add(ids[i], NETWORK_INPUT_NAMES[i] if i < len(NETWORK_INPUT_NAMES) else f"input {i}", "input", 0, i)
    active = genome.active_nodes()
    for k in active:
        k = int(k)
        nid = s.n_inputs + k
        ids[nid] = f"n{nid}"
        fn = FUNCTION_NAMES[int(genome.functions[k])]
        add(ids[nid], f"{nid} {fn}", "neuron", 1 + int(s.node_column(k)), k % s.rows, fn)
    edges: list[dict] = []
    for k in active:
        k = int(k)
        for c in range(s.arity):
            if genome.switches[k, c]:
                edges.append({"source": ids[int(genome.connections[k, c])], "target": ids[s.n_inputs + k],
                              "weight": float(genome.weights[k, c])})  # fmt: skip
    for o, src in enumerate(genome.outputs):
        oid = f"out{o}"
        add(oid, f"output {o}", "output", s.cols + 1, o)
        edges.append({"source": ids[int(src)], "target": oid, "weight": 1.0})
    return nodes, edges


def _node_color(node: dict) -> tuple[int, int, int]:
    return COLORS[node["function"] or node["kind"]]


def log_network(rec: rr.RecordingStream, prefix: str, genome: Genome) -> None:
    """The champion's active network at ``PREFIX/network`` (static).

    ``network/graph``: GraphNodes (labels name the input or the neuron's id and
    function) and directed GraphEdges, positioned in columns. ``network/weights``: the
    same drawing as 2D lines whose colour is the weight's sign (blue +, red -), width
    grows with |w|, and label is the weight. ``network/summary``: a Markdown table.
    """
    nodes, edges = network_layout(genome)
    base = f"{prefix}/network"
    rec.log(f"{base}/graph", rr.GraphNodes(
        [n["id"] for n in nodes], positions=[n["position"] for n in nodes], labels=[n["label"] for n in nodes],
        colors=[_node_color(n) for n in nodes], show_labels=True, radii=12.0,
    ), static=True)  # fmt: skip
    rec.log(f"{base}/graph", rr.GraphEdges([(e["source"], e["target"]) for e in edges], graph_type="directed"),
            static=True)  # fmt: skip
    pos = {n["id"]: n["position"] for n in nodes}
    if edges:
        rec.log(f"{base}/weights/edges", rr.LineStrips2D(
            [[pos[e["source"]], pos[e["target"]]] for e in edges],
            colors=[COLORS["positive" if e["weight"] >= 0 else "negative"] for e in edges],
            radii=[0.5 + 3.0 * abs(e["weight"]) for e in edges],
            labels=[f"{e['weight']:+.3f}" if not e["target"].startswith("out") else "" for e in edges], show_labels=True,
        ), static=True)  # fmt: skip
    rec.log(f"{base}/weights/nodes", rr.Points2D(
        [n["position"] for n in nodes], radii=10.0, colors=[_node_color(n) for n in nodes],
        labels=[n["label"] for n in nodes], show_labels=True,
    ), static=True)  # fmt: skip
    meta = genome.meta
    lines = [f"### Active network: {sum(n['kind'] == 'neuron' for n in nodes)} of {genome.spec.n_nodes} neurons, "
             f"{genome.spec.outputs} outputs",
             "", f"fitness {meta.get('fitness', '?')}, seed {meta.get('seed', '?')}, "
             f"physics {meta.get('physics', {}).get('backend', '?')}", "",
             "force = +10 N if mean(outputs) >= 0 else -10 N", "",
             "| from | to | weight |", "|---|---|---|"]  # fmt: skip
    label = {n["id"]: n["label"] for n in nodes}
    lines += [f"| {label[e['source']]} | {label[e['target']]} | {e['weight']:+.4f} |" for e in edges]
    rec.log(f"{base}/summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)


def log_champion(
    rec: rr.RecordingStream, prefix: str, genome: Genome, backend, start: np.ndarray | None = None,
    max_steps: int | None = None, offset: Sequence[float] = (0.0, 0.0, 0.0), label: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Simulate a champion (start: ``meta["start_state"]`` or zeros) and log trajectory, scene and network."""
    if start is None:
        start = genome.meta.get("start_state") or np.zeros(6)
    if max_steps is None:
        max_steps = int(genome.meta.get("goal", TASK.goal))
    states, forces = backend.trajectory(genome.network(), np.asarray(start, dtype=np.float64), max_steps)
    log_trajectory(rec, prefix, states, forces, label=label)
    log_scene(rec, prefix, states, forces, offset=offset)
    log_network(rec, prefix, genome)
    return states, forces


def log_difference(
    rec: rr.RecordingStream, path: str, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray],
    names: tuple[str, str] = ("b", "a"), dt: float = TASK.decision_interval,
) -> int:  # fmt: skip
    """Log b - a (states and forces) over the common length at ``PATH/{x,theta1,theta2,force}``; return rows."""
    (sa, fa), (sb, fb) = a, b
    n = min(len(sa), len(sb))
    for name, col in STATE_COLUMN.items():
        p = f"{path}/{name}"
        rec.log(p, rr.SeriesLines(names=f"{name}: {names[0]} - {names[1]}"), static=True)
        rec.send_columns(p, indexes=_times(n, dt), columns=rr.Scalars.columns(scalars=sb[:n, col] - sa[:n, col]))
    m = min(len(fa), len(fb))
    if m:
        p = f"{path}/force"
        rec.log(p, rr.SeriesLines(names=f"force: {names[0]} - {names[1]}", interpolation_mode="StepAfter"),
                static=True)  # fmt: skip
        rec.send_columns(p, indexes=_times(m, dt), columns=rr.Scalars.columns(scalars=fb[:m] - fa[:m]))
    return n


def _series_views(prefixes: Sequence[str]) -> list[rrb.View]:
    def paths(*names: str) -> list[str]:
        return [f"{p}/trajectory/{n}" for p in prefixes for n in names]

    return [
        rrb.TimeSeriesView(name="cart position x (m)", origin="/", contents=paths("x")),
        rrb.TimeSeriesView(name="pole angles (rad)", origin="/", contents=paths("theta1", "theta2")),
        rrb.TimeSeriesView(name="force (N)", origin="/", contents=paths("force")),
    ]


def _scene_view(prefixes: Sequence[str], name: str) -> rrb.Spatial3DView:
    return rrb.Spatial3DView(
        name=name, origin="/", contents=[f"{p}/scene/**" for p in prefixes],
        eye_controls=rrb.EyeControls3D(position=(0.0, -4.5, 1.2), look_target=(0.0, 0.0, 0.4), eye_up=(0.0, 0.0, 1.0)),
    )  # fmt: skip


def _network_views(prefix: str) -> rrb.Container:
    return rrb.Tabs(
        rrb.GraphView(
            name=f"network {prefix}",
            origin=f"{prefix}/network/graph",  # positions are fixed
            force_link=rrba.ForceLink(enabled=False),
            force_many_body=rrba.ForceManyBody(enabled=False),
        ),
        rrb.Spatial2DView(name=f"weights {prefix}", origin=f"{prefix}/network/weights"),
        rrb.TextDocumentView(name=f"edges {prefix}", origin=f"{prefix}/network/summary"),
    )


def build_blueprint(
    champions: Sequence[str], *, progress: bool = False, together: bool = False, difference: str | None = None,
) -> rrb.Blueprint:  # fmt: skip
    """A layout: per champion the 3D scene, the time series and the network (one tab each).

    ``together`` puts all champions in one 3D scene and overlays their series (for
    comparing backends); ``difference`` adds a time-series view of that entity subtree;
    ``progress`` adds the evolution-progress view (``evaluations`` timeline).
    """
    tabs: list = []
    if together and champions:
        series = _series_views(champions)
        if difference:
            series.append(rrb.TimeSeriesView(name="difference", origin=difference))
        nets = rrb.Tabs(*[_network_views(p) for p in champions]) if len(champions) > 1 else _network_views(champions[0])
        tabs.append(rrb.Horizontal(
            rrb.Vertical(_scene_view(champions, "scene: " + " | ".join(champions)), nets, row_shares=[3, 2]),
            rrb.Vertical(*series), column_shares=[3, 2], name="champions",
        ))  # fmt: skip
    else:
        for p in champions:
            tabs.append(rrb.Horizontal(
                rrb.Vertical(_scene_view([p], f"scene {p}"), _network_views(p), row_shares=[3, 2]),
                rrb.Vertical(*_series_views([p])), column_shares=[3, 2], name=p,
            ))  # fmt: skip
    if progress:
        tabs.append(rrb.TimeSeriesView(name="evolution progress (timeline: evaluations)", origin="progress"))
    root = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs)
    return rrb.Blueprint(root, rrb.TimePanel(timeline="step"), collapse_panels=False)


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
    kept (they show as gaps). Writes ``path`` (unless ``rec`` is given) and returns the
    entity paths logged.
    """
    own = rec is None
    if own:
        if path is None:
            raise ValueError("log_crossval needs a path or a recording stream")
        rec = open_recording(path, app_id=f"{APP_ID}-crossval")
    logged = []
    for keys, arr in _walk_series(results, ()):
        ent = "crossval/" + "/".join(rr.escape_entity_path_part(k) for k in keys)
        rec.log(ent, rr.SeriesLines(names=".".join(keys)), static=True)
        rec.send_columns(ent, indexes=[rr.TimeColumn("index", sequence=np.arange(len(arr)))],
                         columns=rr.Scalars.columns(scalars=arr))  # fmt: skip
        logged.append(ent)
    send_blueprint(rec, rrb.Blueprint(rrb.TimeSeriesView(name="cross-validation curves", origin="crossval"),
                                      rrb.TimePanel(timeline="index")))  # fmt: skip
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


class EvolutionLogger:
    """What ``evolve`` logs: per finished run its progress and its champion (trajectory, scene, network).

    Call :meth:`run_finished` from ``on_result`` (main process) and :meth:`close` at the
    end (also after an interrupt). The blueprint is sent on close, and after every run
    too when ``live`` (streaming to a viewer), so new champions appear as they finish.
    """

    def __init__(self, rec: rr.RecordingStream, backend, live: bool = False) -> None:
        self.rec, self.backend, self.live = rec, backend, live
        self.prefixes: list[str] = []
        self.seconds = 0.0  # time spent logging

    def run_finished(self, result) -> None:
        """Log one finished run (a cgpann.experiment.RunResult)."""
        t0 = time.perf_counter()
        label = f"seed-{result.seed}"
        log_progress(self.rec, label, result.history)
        if result.champion is not None:
            prefix = f"champions/{label}"
            log_champion(self.rec, prefix, result.champion, self.backend, label=label)
            self.prefixes.append(prefix)
        if self.live:
            send_blueprint(self.rec, build_blueprint(self.prefixes, progress=True))
        self.seconds += time.perf_counter() - t0

    def close(self) -> bool:
        """Send the final layout and close the recording (False: a viewer was unreachable)."""
        t0 = time.perf_counter()
        if self.prefixes:
            send_blueprint(self.rec, build_blueprint(self.prefixes, progress=True))
        ok = close(self.rec)
        self.seconds += time.perf_counter() - t0
        return ok
