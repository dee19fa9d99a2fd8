"""Rerun recordings: written to .rrd files and read back with rerun.chunk.RrdReader."""

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from cgpann import evolve, recording
from cgpann.genome import Genome, GenomeSpec
from cgpann.params import TASK
from tests import rrd as readers

LONG = 100_000
REPO = Path(__file__).resolve().parents[1]
CHAMPION_15 = REPO / "results/study-analytic/runs/II-15x15-r0.1-o4/seed-12.champion.json"  # fitness 100,000
MINMAX = rr.components.AggregationPolicy.MinMax.value


def static_value(chunks, component):
    """The first row of a static component (a list of instances), or None."""
    for c in chunks:
        if c.is_static:
            rb = c.to_record_batch()
            if component in rb.schema.names:
                return rb.column(component).to_pylist()[0]
    return None


def has_data_on(chunks, timeline: str) -> bool:
    """Whether an entity has rows a viewer on ``timeline`` can show (temporal on it, or static)."""
    return any(c.is_static or timeline in c.to_record_batch().schema.names for c in chunks)


def rgb(packed: int) -> tuple[int, int, int]:
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


@pytest.fixture(scope="module")
def genome():
    return Genome.random(GenomeSpec(rows=3, cols=3, outputs=2), np.random.default_rng(0))


@pytest.fixture(scope="module")
def long_run(analytic):
    """A 100,000-decision open-loop trajectory under random bang-bang forces."""
    rng = np.random.default_rng(1)
    forces = np.where(rng.random(LONG) < 0.5, -TASK.force, TASK.force)
    return analytic.rollout(np.array([0.0, 0.0, 0.05, 0.0, -0.02, 0.0]), forces), forces


def test_long_trajectory_rows_and_values(tmp_path, long_run):
    states, forces = long_run
    path = tmp_path / "long.rrd"
    rec = recording.open_recording(path)
    t0 = time.perf_counter()
    recording.log_trajectory(rec, "run", states, forces)
    recording.log_scene(rec, "run", states, forces)
    recording.close(rec)
    elapsed = time.perf_counter() - t0
    print(f"\n100k-decision trajectory + scene: {path.stat().st_size} bytes, {elapsed:.2f} s")
    assert elapsed < 10.0  # typically well under 2 s
    data = readers.read_rrd(path)
    for name, col in recording.STATE_COLUMN.items():
        steps, values = readers.read_scalars(data[f"/run/trajectory/{name}"])
        assert len(steps) == LONG + 1
        np.testing.assert_array_equal(steps, np.arange(LONG + 1))
        np.testing.assert_array_equal(values, states[:, col])
    steps, values = readers.read_scalars(data["/run/trajectory/force"])
    assert len(values) == LONG
    np.testing.assert_array_equal(values, forces)
    # sim_time is the decision index times the decision interval
    t, _ = readers.read_column(data["/run/trajectory/x"], "Scalars:scalars", index="sim_time")
    assert t[-1] == pytest.approx(LONG * TASK.decision_interval * 1e9)  # nanoseconds
    # the scene follows the trajectory: cart translation x, poles rotated about +y by theta
    _, trans = readers.read_column(data["/run/scene/cart"], "Transform3D:translation")
    assert len(trans) == LONG + 1
    np.testing.assert_allclose([r[0][0] for r in trans[::997]], states[::997, 0], rtol=1e-6, atol=1e-6)
    for i, col in ((1, 2), (2, 4)):
        _, quat = readers.read_column(data[f"/run/scene/cart/pole{i}/rod"], "Transform3D:quaternion")
        q = np.array([r[0] for r in quat[::991]])
        angle = 2.0 * np.arctan2(q[:, 1], q[:, 3])
        np.testing.assert_allclose(np.cos(angle), np.cos(states[::991, col]), atol=1e-5)
        np.testing.assert_allclose(np.sin(angle), np.sin(states[::991, col]), atol=1e-5)
    static = {p for p, cs in data.items() if any(c.is_static for c in cs)}
    assert {"/run/scene/track", "/run/scene/cart", "/run/scene/cart/pole1", "/run/scene/cart/pole1/rod"} <= static


def test_force_is_drawn_with_minmax_and_summarized(tmp_path, long_run):
    """Rerun's default averages a +-10 N bang-bang force to 0 when many decisions share a pixel."""
    states, forces = long_run
    path = tmp_path / "force.rrd"
    rec = recording.open_recording(path)
    recording.log_trajectory(rec, "run", states[:5001], forces[:5000])
    recording.log_difference(rec, "diff", (states[:5001], forces[:5000]), (states[:5001], -forces[:5000]))
    recording.close(rec)
    data = readers.read_rrd(path)
    for p in ("/run/trajectory/force", "/diff/force", "/run/trajectory/x", "/run/trajectory/theta2"):
        assert static_value(data[p], "SeriesLines:aggregation_policy") == [MINMAX], p
    # the sliding share of +F decisions, in percent, over the last SHARE_WINDOW decisions
    _, share = readers.read_scalars(data["/run/trajectory/push_share"])
    w = recording.SHARE_WINDOW
    push = forces[:5000] > 0
    for t in (0, 7, w - 1, w, 1234, 4999):
        assert share[t] == pytest.approx(100.0 * push[max(0, t - w + 1) : t + 1].mean())
    assert "/run/trajectory/mean_force" not in data
    # the difference force keeps its true +-20 N
    _, dforce = readers.read_scalars(data["/diff/force"])
    np.testing.assert_array_equal(np.unique(np.abs(dforce)), [2 * TASK.force])


def test_continuous_force_gets_a_mean_force_series(tmp_path):
    states = np.zeros((101, 6))
    forces = np.linspace(-10.0, 10.0, 100)
    path = tmp_path / "cont.rrd"
    rec = recording.open_recording(path)
    recording.log_trajectory(rec, "run", states, forces)  # mode read from the data: not all +-F
    recording.close(rec)
    data = readers.read_rrd(path)
    assert "/run/trajectory/push_share" not in data
    _, mean = readers.read_scalars(data["/run/trajectory/mean_force"])
    assert mean[-1] == pytest.approx(forces[-recording.SHARE_WINDOW :].mean())


def test_champion_trajectory_matches_backend(tmp_path, genome, analytic):
    path = tmp_path / "champ.rrd"
    rec = recording.open_recording(path)
    states, forces = recording.log_champion(rec, "champ", genome, analytic, start=np.zeros(6), max_steps=500)
    recording.close(rec)
    ref_states, ref_forces = analytic.trajectory(genome.network(), np.zeros(6), 500)
    np.testing.assert_array_equal(states, ref_states)
    data = readers.read_rrd(path)
    _, x = readers.read_scalars(data["/champ/trajectory/x"])
    _, th2 = readers.read_scalars(data["/champ/trajectory/theta2"])
    _, f = readers.read_scalars(data["/champ/trajectory/force"])
    np.testing.assert_array_equal(x, ref_states[:, 0])
    np.testing.assert_array_equal(th2, ref_states[:, 4])
    np.testing.assert_array_equal(f, ref_forces)
    assert {"/champ/network/graph", "/champ/network/weights/edges", "/champ/network/summary"} <= set(data)


def check_layers(genome):
    """The layout reads left to right: inputs, neurons by depth, outputs, force; only active, switched-on parts."""
    nodes, edges = recording.network_layout(genome)
    s = genome.spec
    by_id = {n["id"]: n for n in nodes}
    x = {n["id"]: n["position"][0] for n in nodes}
    inputs = [n for n in nodes if n["kind"] == "input"]
    neurons = [n for n in nodes if n["kind"] == "neuron"]
    outputs = [n for n in nodes if n["kind"] == "output"]
    assert [n["label"].split(" ")[0] for n in inputs] == ["x", "x_dot", "theta1", "theta2", "theta1_dot", "theta2_dot"]
    active = genome.active_nodes()
    assert sorted(int(n["id"][1:]) - s.n_inputs for n in neurons) == list(active)  # inactive neurons left out
    conn = [e for e in edges if e["kind"] == "connection"]
    assert len(conn) == int(genome.switches[active].sum())  # one per switched-on gene of an active neuron
    sources = {}
    for e in conn:
        sources.setdefault(e["target"], []).append(e["source"])
        k = int(e["target"][1:]) - s.n_inputs
        genes = [c for c in range(s.arity) if genome.switches[k, c] and genome.weights[k, c] == e["weight"]]
        assert genes, "every drawn connection is a switched-on gene"
    for n in neurons:  # a neuron's layer is 1 + its deepest source's
        want = 1 + max((by_id[src]["column"] for src in sources.get(n["id"], [])), default=0)
        assert n["column"] == want
        assert n["function"] in ("sigmoid", "tanh") and n["function"] in n["label"]
    for e in conn:
        assert x[e["source"]] < x[e["target"]]
    assert max(x[n["id"]] for n in inputs) < min((x[n["id"]] for n in neurons), default=math.inf)
    assert all(x[o["id"]] > max((x[n["id"]] for n in neurons), default=0.0) for o in outputs)
    assert x["force"] == max(x.values()) and len(outputs) == s.outputs
    used = {e["source"] for e in edges}
    assert all(n["used"] == (n["id"] in used) for n in inputs)
    # nodes in one layer never overlap: at least one unit apart
    for col in {n["column"] for n in nodes}:
        ys = sorted(n["position"][1] for n in nodes if n["column"] == col)
        assert all(b - a >= 1.0 - 1e-9 for a, b in zip(ys, ys[1:], strict=False))
    return nodes, edges


def test_network_layout_layers(genome):
    check_layers(genome)


def test_network_layout_of_a_15x15_champion():
    champ = Genome.load(CHAMPION_15)
    assert champ.meta["fitness"] == 100_000
    nodes, _ = check_layers(champ)
    (x0, x1), (y0, y1) = recording.network_bounds(nodes)
    for n in nodes:  # the view's bounds hold every node with room for its label
        px, py = n["position"]
        assert x0 < px < x1 and y0 < py < y1
    assert 1.2 <= (x1 - x0) / (y1 - y0) <= 3.0  # a wide panel's shape: labels stay legible at the default zoom


def test_network_drawing_in_file(tmp_path, genome):
    path = tmp_path / "net.rrd"
    rec = recording.open_recording(path)
    recording.log_network(rec, "c", genome)
    recording.close(rec)
    nodes, edges = recording.network_layout(genome)
    data = readers.read_rrd(path)
    # the graph data for graph tools: every node and edge
    assert static_value(data["/c/network/graph"], "GraphNodes:node_ids") == [n["id"] for n in nodes]
    pairs = static_value(data["/c/network/graph"], "GraphEdges:edges")
    assert [(p["first"], p["second"]) for p in pairs] == [(e["source"], e["target"]) for e in edges]
    # the drawing: one arrow per connection, blue if its weight is positive, red if negative, wider for larger |w|
    conn = [e for e in edges if e["kind"] == "connection"]
    ch = data["/c/network/weights/edges"]
    colors = [rgb(c) for c in static_value(ch, "Arrows2D:colors")]
    radii = np.array(static_value(ch, "Arrows2D:radii"))
    weights = np.array([e["weight"] for e in conn])
    assert len(colors) == len(conn)
    for c, w in zip(colors, weights, strict=True):
        assert c == recording.COLORS["positive" if w >= 0 else "negative"]
    assert np.all(radii < 0)  # UI points: the same width at any zoom
    order = np.argsort(np.abs(weights))
    assert np.all(np.diff(-radii[order]) >= -1e-6)
    assert static_value(ch, "Arrows2D:labels")[0] == f"{conn[0]['weight']:+.3f}"
    pos = {n["id"]: np.asarray(n["position"]) for n in nodes}
    origins = np.asarray(static_value(ch, "Arrows2D:origins"))
    vectors = np.asarray(static_value(ch, "Arrows2D:vectors"))
    offsets = recording.edge_offsets(conn)
    for o, v, e, off in zip(origins, vectors, conn, offsets, strict=True):
        a, b = pos[e["source"]], pos[e["target"]]
        d = b - a
        cross = lambda p, q: p[0] * q[1] - p[1] * q[0]  # noqa: E731
        # each arrow runs along its connection (shifted sideways by its offset), starting and ending short of the nodes
        assert abs(cross(v, d)) < 1e-5 * np.linalg.norm(d) ** 2
        assert abs(cross(o - a, d) / np.linalg.norm(d)) == pytest.approx(abs(off), abs=1e-5)
        t0, t1 = np.dot(o - a, d) / np.dot(d, d), np.dot(o + v - a, d) / np.dot(d, d)
        assert 0.0 < t0 < t1 < 1.0
    labels = static_value(data["/c/network/weights/nodes"], "Points2D:labels")
    assert labels == [n["label"] for n in nodes]
    assert "force = +10 N if u >= 0" in static_value(data["/c/network/summary"], "TextDocument:text")[0]


def test_progress_and_blueprint(tmp_path):
    path = tmp_path / "progress.rrd"
    rec = recording.open_recording(path)
    history = [[5, 3], [40, 120], [400, 2000]]
    recording.log_progress(rec, "seed-7", history, end=400)
    recording.log_progress(rec, "seed-8", [[5, 10], [90, 50]], end=1000)
    recording.send_blueprint(
        rec, recording.build_blueprint(["champions/seed-7"], progress=True, runs=["seed-7", "seed-8"])
    )
    recording.close(rec)
    data = readers.read_rrd(path)
    ev, fit = readers.read_scalars(data["/progress/seed-7"], index="evaluations")
    np.testing.assert_array_equal(ev, [5, 40, 400])
    np.testing.assert_array_equal(fit, [3, 120, 2000])
    # each run is named once (no second series on the same entity) and has its own colour
    assert static_value(data["/progress/seed-7"], "SeriesLines:names") == ["seed-7"]
    assert static_value(data["/progress/seed-7"], "SeriesPoints:marker_sizes") is None
    c7, c8 = (static_value(data[f"/progress/seed-{s}"], "SeriesLines:colors") for s in (7, 8))
    assert c7 != c8
    assert len(RrdReader(path).blueprints()) == 1
    bp = readers.read_blueprint(path)
    assert bp["timeline"] == "step"
    views = readers.blueprint_views(bp)
    charts = [v for v in views if "evolution progress" in v["tabs"] and v["class"] == "2D"]
    assert [v["origin"].strip("/") for v in charts] == ["progress_chart/seed-7", "progress_chart/seed-8"]
    # every chart has the same fixed bounds, so the runs compare at a glance
    assert len({str(v["properties"]["VisualBounds2D"]) for v in charts}) == 1


def test_progress_charts_share_axes_and_mark_the_end(tmp_path):
    path = tmp_path / "charts.rrd"
    rec = recording.open_recording(path)
    runs = [
        {"label": "seed-0", "history": [[1, 10], [500, 300]], "end": 4000, "success": False, "color": (1, 2, 3)},
        {
            "label": "seed-1",
            "history": [[1, 5], [900, 700], [1500, 2000]],
            "end": 1500,
            "success": True,
            "color": (4, 5, 6),
        },
    ]
    recording.log_progress_charts(rec, runs, goal=2000)
    recording.close(rec)
    data = readers.read_rrd(path)
    w, h = recording.CHART_W, recording.CHART_H
    # the curves are step functions on the same axes: x = evaluations / longest run (4000), y = -fitness / goal
    c1 = np.asarray(static_value(data["/progress_chart/seed-1/run/curve"], "LineStrips2D:strips")[0])
    np.testing.assert_allclose(
        c1,
        [
            [1 / 4000 * w, -5 / 2000 * h],
            [900 / 4000 * w, -5 / 2000 * h],
            [900 / 4000 * w, -700 / 2000 * h],
            [1500 / 4000 * w, -700 / 2000 * h],
            [1500 / 4000 * w, -h],
            [1500 / 4000 * w, -h],
        ],
        rtol=1e-6,
    )
    c0 = np.asarray(static_value(data["/progress_chart/seed-0/run/curve"], "LineStrips2D:strips")[0])
    assert c0[-1][0] == pytest.approx(w)  # the failed run's last parent held to its last evaluation
    assert static_value(data["/progress_chart/seed-1/run/end"], "Points2D:labels") == ["goal at 1,500"]
    assert static_value(data["/progress_chart/seed-0/run/end"], "Points2D:labels") == ["failed: best 300 after 4,000"]
    ticks = static_value(data["/progress_chart/seed-0/ticks"], "Points2D:labels")
    assert ticks == ["0", "1k", "2k", "3k", "4k", "0", "500", "1k", "1.5k", "2k"]
    titles = static_value(data["/progress_chart/seed-0/titles"], "Points2D:labels")
    assert titles[0] == "evaluations" and "parent fitness" in titles[1]


def test_damping_progress_is_drawn_against_the_score_not_the_goal(tmp_path):
    """Under damping the fitness is a score near 0.01-1, not decisions: drawn to a goal of 100,000 it is a flat line."""
    from cgpann.methods.base import RunResult
    from cgpann.physics import make_backend
    from cgpann.task import make_task

    path = tmp_path / "damping.rrd"
    log = recording.EvolutionLogger(recording.open_recording(path), make_backend("analytic", task=make_task("gruau")))
    hist = [[5, 0.004], [40, 0.0133]]
    best = 0.1 * 0.133  # 0.013300000000000001 in floating point: printed to 4 digits
    log.run_finished(RunResult(3, False, 200, 200, 50, best, [0.0] * 6, history=hist, fitness_rule="damping"))
    log.close()
    data = readers.read_rrd(path)
    h = recording.CHART_H
    curve = np.asarray(static_value(data["/progress_chart/seed-3/run/curve"], "LineStrips2D:strips")[0])
    # top: the smallest 1, 2, 2.5 or 5 x 10^k at or above the best score 0.0133, i.e. 0.02
    np.testing.assert_allclose(
        curve[:, 1], [-0.004 / 0.02 * h] * 2 + [-0.0133 / 0.02 * h] * 2, rtol=1e-6
    )  # float32 in the .rrd
    titles = static_value(data["/progress_chart/seed-3/titles"], "Points2D:labels")
    assert "damping score" in titles[1] and "goal" not in titles[1]
    ticks = static_value(data["/progress_chart/seed-3/ticks"], "Points2D:labels")
    assert ticks[-1] == "0.02"
    summary = static_value(data["/progress_summary"], "TextDocument:text")[0]
    assert "| seed-3 | failed, best 0.0133 | 200 | 0.0133 |" in summary and "damping score" in summary
    assert [recording.nice_top(v) for v in (0.0133, 0.02, 0.021, 3.0, 0.0)] == [0.02, 0.02, 0.025, 5.0, 1.0]


def test_crossval_generic_walk(tmp_path):
    results = {
        "trajectories": {"rk4": {"max_error_curve": [0.0, 1e-9, 3e-8], "horizon": 12}},
        "energy": {"cases": [{"drift_curve": [1.0, 2.0]}, {"drift_curve": [3.0]}]},
        "matrix": [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]],
        "name": "x",
        "flags": [True, False],
    }
    path = tmp_path / "cv.rrd"
    logged = recording.log_crossval(results, path)
    assert logged == [
        "crossval/trajectories/rk4/max_error_curve",
        "crossval/energy/cases/0/drift_curve",
        "crossval/matrix/0",
        "crossval/matrix/1",
    ]
    data = readers.read_rrd(path)
    idx, v = readers.read_scalars(data["/crossval/trajectories/rk4/max_error_curve"], index="index")
    np.testing.assert_array_equal(idx, [0, 1, 2])
    np.testing.assert_array_equal(v, [0.0, 1e-9, 3e-8])
    _, col1 = readers.read_scalars(data["/crossval/matrix/1"], index="index")
    np.testing.assert_array_equal(col1, [2.0, 4.0, 6.0])
    assert list(tmp_path.glob("*partial*")) == []


def test_recording_files_are_renamed_into_place_when_complete(tmp_path, monkeypatch):
    good = tmp_path / "good.rrd"
    recording.log_crossval({"a": [1.0, 2.0, 3.0]}, good)
    before = good.read_bytes()
    # while a new recording is written, the old file is untouched; dropped, it stays as it was
    rec = recording.open_recording(good)
    recording.log_trajectory(rec, "run", np.zeros((11, 6)), np.full(10, TASK.force))
    rec.flush()
    assert good.read_bytes() == before
    assert recording.partial_path(good).exists() and recording.recording_path(rec) == good
    recording.discard(rec)
    assert good.read_bytes() == before and not recording.partial_path(good).exists()
    # a logging function failing halfway: the earlier file survives
    monkeypatch.setattr(recording.crossval, "send_blueprint", lambda *a: (_ for _ in ()).throw(RuntimeError("boom")))
    with pytest.raises(RuntimeError, match="boom"):
        recording.log_crossval({"b": [4.0, 5.0]}, good)
    assert good.read_bytes() == before and list(tmp_path.glob("*partial*")) == []
    # a complete one replaces it
    rec = recording.open_recording(good)
    recording.log_trajectory(rec, "run", np.zeros((11, 6)), np.full(10, TASK.force))
    recording.close(rec)
    assert "/run/trajectory/x" in readers.read_rrd(good) and list(tmp_path.glob("*partial*")) == []


def test_unwritable_recording_path_is_one_clear_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for bad, why in ((blocker / "x.rrd", "is a file, not a folder"), (tmp_path, "it is a folder")):
        with pytest.raises(recording.RecordingPathError) as exc:
            recording.open_recording(bad)
        msg = str(exc.value)
        assert "\n" not in msg and str(bad) in msg and why in msg


def test_spawn_without_display_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(recording.ViewerUnavailable, match="no display"):
        recording.open_recording(spawn=True)
    with pytest.raises(ValueError):
        recording.open_recording()


def unused_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_evolve_with_unreachable_viewer_says_what_happened(tmp_path, capsys):
    """The viewer is dropped at the start with a warning; the report names only the file."""
    rrd = tmp_path / "evo.rrd"
    url = f"rerun+http://127.0.0.1:{unused_port()}/proxy"
    rc = evolve.main(
        [
            "--runs",
            "1",
            "--workers",
            "1",
            "--rows",
            "3",
            "--cols",
            "3",
            "--outputs",
            "1",
            "--max-evals",
            "30",
            "--goal",
            "100",
            "--out",
            str(tmp_path / "out"),
            "--rerun",
            str(rrd),
            "--rerun-connect",
            url,
        ]
    )
    assert rc == 0
    err = capsys.readouterr().err
    assert f"cannot reach a Rerun viewer at {url}" in err
    report = next(line for line in err.splitlines() if line.startswith("rerun: "))
    assert report.startswith(f"rerun: logged 1 run to {rrd} in") and "viewer" not in report
    assert "/champions/seed-0/trajectory/x" in readers.read_rrd(rrd)


def test_logger_report_after_a_viewer_was_lost(tmp_path, analytic):
    rec = recording.open_recording(tmp_path / "x.rrd")
    log = recording.EvolutionLogger(rec, analytic, path=tmp_path / "x.rrd", viewer="the viewer at URL")
    log.close()
    log.viewer_ok = False  # as close() reports when the viewer stopped answering
    assert log.report().startswith(
        f"rerun: the viewer at URL could not be reached, nothing was shown there; logged 0 runs to {tmp_path / 'x.rrd'}"
    )
    log.path = None
    assert log.report() == "rerun: the viewer at URL could not be reached, nothing was shown there; nothing was logged"


def test_evolve_unwritable_rerun_path_fails_before_running(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    out = tmp_path / "out"
    rc = evolve.main(
        [
            "--runs",
            "1",
            "--rows",
            "3",
            "--cols",
            "3",
            "--max-evals",
            "30",
            "--out",
            str(out),
            "--rerun",
            str(blocker / "evo.rrd"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "cannot write the recording" in err and "Traceback" not in err
    assert not out.exists()  # nothing ran, no folder left behind


def test_evolve_writes_recording(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "evo.rrd"
    rc = evolve.main(
        [
            "--runs",
            "2",
            "--workers",
            "1",
            "--rows",
            "3",
            "--cols",
            "3",
            "--outputs",
            "1",
            "--max-evals",
            "60",
            "--goal",
            "300",
            "--out",
            str(tmp_path / "out"),
            "--rerun",
            str(rrd),
            "--rerun-spawn",
        ]
    )
    assert rc == 0
    err = capsys.readouterr().err
    assert "no display" in err  # spawning was skipped, the file still written
    assert f"rerun: logged 2 runs to {rrd}" in err
    data = readers.read_rrd(rrd)
    for seed in (0, 1):
        champ = Genome.load(tmp_path / "out" / "champions" / f"seed-{seed}.json")
        steps, x = readers.read_scalars(data[f"/champions/seed-{seed}/trajectory/x"])
        # fixed zero start: the trajectory replays the fitness run (plus the failing decision if it failed)
        assert len(x) == champ.meta["fitness"] + 1 + (0 if champ.meta["success"] else 1)
        assert x[0] == 0.0
        assert f"/progress/seed-{seed}" in data
        assert f"/champions/seed-{seed}/network/graph" in data
        assert f"/champions/seed-{seed}/scene/cart/pole2/rod" in data
    assert len(RrdReader(rrd).blueprints()) == 1
    bp = readers.read_blueprint(rrd)
    check_every_view_shows_data(bp, data)
    top = [c["name"] for c in bp["root"]["children"]]
    assert top[0].startswith("seed-0: ") and top[1].startswith("seed-1: ") and top[2] == "evolution progress"


def check_every_view_shows_data(bp: dict, data: dict) -> None:
    """Each view of the layout has data on the layout's timeline; containers are named, names unique per level."""
    timeline = bp["timeline"]
    assert timeline == "step"

    def walk(n: dict) -> None:
        if n["kind"] == "view":
            return
        assert n["name"], "every container has a name"
        names = [k["name"] for k in n["children"]]
        assert len(set(names)) == len(names), names
        for k in n["children"]:
            walk(k)

    walk(bp["root"])
    for v in readers.blueprint_views(bp):
        ents = readers.view_entities(v, data)
        assert ents, f"view {v['name']!r} selects no entity"
        if v["class"] == "TimeSeries":
            assert all(timeline in c.to_record_batch().schema.names for e in ents for c in data[e] if not c.is_static)
            assert all(has_data_on(data[e], timeline) for e in ents)
            assert "ScalarAxis" in v["properties"], f"{v['name']!r} has no explicit y range"
        else:
            assert any(has_data_on(data[e], timeline) for e in ents), v["name"]


def test_quaternion_sign_convention():
    q = recording.trajectory._pole_quaternions(np.array([0.3]))[0]
    # rotating +z about +y by +0.3 rad tilts the tip toward +x
    x, y, z, w = q
    tip_x = 2.0 * (x * z + w * y)
    assert tip_x == pytest.approx(math.sin(0.3))


def test_nice_ranges_keep_every_value_and_a_labelled_tick_inside():
    # the rule (as seen in the viewer): ticks are labelled at powers of ten, when a plot 270 px high puts them
    # more than ~24 px apart (range <= 4.6 x the tick), and the top tick's label needs 13% headroom
    rng = np.random.default_rng(3)
    for m in np.concatenate((10.0 ** rng.uniform(-4, 2, 300), [0.295, 0.3, 0.352, 0.2, 2.4, 1.0, 0.1])):
        data = np.concatenate((rng.uniform(-0.2 * m, 0.2 * m, 2000), [m, -0.99 * m]))  # one rare peak
        r = recording.nice_half_range(data)
        assert r >= m, (m, r)  # nothing clipped (the 15x15 review cut theta2 peaks at 0.2 of 0.35)
        tick = 10.0 ** np.floor(np.log10(r / 1.15))
        assert tick * 1.15 <= r * (1 + 1e-9) and r <= 11.5 * tick * (1 + 1e-9)
        if r <= 4.6 * tick * (1 + 1e-9):
            assert tick <= r / 1.15 * (1 + 1e-9)  # the tick below the edge has room for its label
    # a failed champion's pole within +-0.3 gets about +-0.35, not +-1 (the old candidates jumped from 0.3 to 1.08)
    assert recording.nice_half_range(np.array([0.0, 0.295, -0.29])) == pytest.approx(0.345)
    assert recording.nice_half_range(np.array([0.0, 0.352])) == pytest.approx(0.46)
    assert recording.nice_half_range(np.zeros(5)) > 0.0


def test_network_titles_count_outputs_in_the_right_number():
    rng = np.random.default_rng(0)
    one = Genome.random(GenomeSpec(rows=5, cols=5, arity=5, outputs=1), rng)
    four = Genome.random(GenomeSpec(rows=5, cols=5, arity=5, outputs=4), rng)
    assert recording.network_title(one).endswith("(5x5), 1 output")
    assert recording.network_title(four).endswith("(5x5), 4 outputs")
    assert recording.plural(1, "neuron") == "1 neuron" and recording.plural(0, "neuron") == "0 neurons"


def test_edge_width_keeps_growing_past_one():
    # NEAT weights of -28 and -2.4 must not look alike; widths in UI points (negative radii), log-scaled, capped
    width = [-recording.edge_radius(w) for w in (0.1, 1.0, -2.4, 28.0, -28.0, 100.0)]
    assert width[0] < width[1] < width[2] < width[3]
    assert width[3] == width[4] == width[5] == recording.EDGE_MAX
    assert width[1] == pytest.approx(1.6) and width[2] == pytest.approx(0.4 + 1.2 * math.log2(3.4))


def test_repeated_connections_are_drawn_side_by_side():
    edges = [{"source": "in0", "target": "n9"}, {"source": "in0", "target": "n9"}, {"source": "in1", "target": "n9"}]
    off = recording.edge_offsets(edges)
    assert off[2] == 0.0 and off[0] == -off[1] != 0.0
