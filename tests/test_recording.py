"""Rerun recordings: written to .rrd files and read back with rerun.chunk.RrdReader."""

import math
import time

import numpy as np
import pytest
from rerun.chunk import RrdReader

from cgpann import evolve, recording
from cgpann.genome import Genome, GenomeSpec
from cgpann.params import TASK

LONG = 100_000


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
    data = recording.read_rrd(path)
    for name, col in recording.STATE_COLUMN.items():
        steps, values = recording.read_scalars(data[f"/run/trajectory/{name}"])
        assert len(steps) == LONG + 1
        np.testing.assert_array_equal(steps, np.arange(LONG + 1))
        np.testing.assert_array_equal(values, states[:, col])
    steps, values = recording.read_scalars(data["/run/trajectory/force"])
    assert len(values) == LONG
    np.testing.assert_array_equal(values, forces)
    # sim_time is the decision index times the decision interval
    t, _ = recording.read_column(data["/run/trajectory/x"], "Scalars:scalars", index="sim_time")
    assert t[-1] == pytest.approx(LONG * TASK.decision_interval * 1e9)  # nanoseconds
    # the scene follows the trajectory: cart translation x, poles rotated about +y by theta
    _, trans = recording.read_column(data["/run/scene/cart"], "Transform3D:translation")
    assert len(trans) == LONG + 1
    np.testing.assert_allclose([r[0][0] for r in trans[::997]], states[::997, 0], rtol=1e-6, atol=1e-6)
    for i, col in ((1, 2), (2, 4)):
        _, quat = recording.read_column(data[f"/run/scene/cart/pole{i}/rod"], "Transform3D:quaternion")
        q = np.array([r[0] for r in quat[::991]])
        angle = 2.0 * np.arctan2(q[:, 1], q[:, 3])
        np.testing.assert_allclose(np.cos(angle), np.cos(states[::991, col]), atol=1e-5)
        np.testing.assert_allclose(np.sin(angle), np.sin(states[::991, col]), atol=1e-5)
    static = {p for p, cs in data.items() if any(c.is_static for c in cs)}
    assert {"/run/scene/track", "/run/scene/cart", "/run/scene/cart/pole1", "/run/scene/cart/pole1/rod"} <= static


def test_champion_trajectory_matches_backend(tmp_path, genome, analytic):
    path = tmp_path / "champ.rrd"
    rec = recording.open_recording(path)
    states, forces = recording.log_champion(rec, "champ", genome, analytic, start=np.zeros(6), max_steps=500)
    recording.close(rec)
    ref_states, ref_forces = analytic.trajectory(genome.network(), np.zeros(6), 500)
    np.testing.assert_array_equal(states, ref_states)
    data = recording.read_rrd(path)
    _, x = recording.read_scalars(data["/champ/trajectory/x"])
    _, th2 = recording.read_scalars(data["/champ/trajectory/theta2"])
    _, f = recording.read_scalars(data["/champ/trajectory/force"])
    np.testing.assert_array_equal(x, ref_states[:, 0])
    np.testing.assert_array_equal(th2, ref_states[:, 4])
    np.testing.assert_array_equal(f, ref_forces)
    assert {"/champ/network/graph", "/champ/network/weights/edges", "/champ/network/summary"} <= set(data)


def test_network_layout_columns(genome):
    nodes, edges = recording.network_layout(genome)
    s = genome.spec
    by_id = {n["id"]: n for n in nodes}
    inputs = [n for n in nodes if n["kind"] == "input"]
    neurons = [n for n in nodes if n["kind"] == "neuron"]
    outputs = [n for n in nodes if n["kind"] == "output"]
    assert [n["label"] for n in inputs] == ["x", "x_dot", "theta1", "theta2", "theta1_dot", "theta2_dot"]
    assert all(n["column"] == 0 for n in inputs)
    active = genome.active_nodes()
    assert sorted(int(n["id"][1:]) - s.n_inputs for n in neurons) == list(active)
    for n in neurons:
        k = int(n["id"][1:]) - s.n_inputs
        assert n["column"] == 1 + k // s.rows and n["row"] == k % s.rows
        assert n["function"] in ("sigmoid", "tanh") and n["function"] in n["label"]
    assert len(outputs) == s.outputs and all(n["column"] == s.cols + 1 for n in outputs)
    # one edge per switched-on connection of an active node, plus one per output
    expected = int(genome.switches[active].sum()) + s.outputs
    assert len(edges) == expected
    for e in edges:
        assert by_id[e["source"]]["column"] < by_id[e["target"]]["column"]
        assert -1.0 <= e["weight"] <= 1.0
    # x positions grow with the column
    assert all(by_id[e["source"]]["position"][0] < by_id[e["target"]]["position"][0] for e in edges)


def test_network_graph_in_file(tmp_path, genome):
    path = tmp_path / "net.rrd"
    rec = recording.open_recording(path)
    recording.log_network(rec, "c", genome)
    recording.close(rec)
    nodes, edges = recording.network_layout(genome)
    rbs = [c.to_record_batch() for c in recording.read_rrd(path)["/c/network/graph"]]
    node_ids = next(
        rb.column("GraphNodes:node_ids").to_pylist()[0] for rb in rbs if "GraphNodes:node_ids" in rb.schema.names
    )
    pairs = next(rb.column("GraphEdges:edges").to_pylist()[0] for rb in rbs if "GraphEdges:edges" in rb.schema.names)
    assert node_ids == [n["id"] for n in nodes]
    assert [(p["first"], p["second"]) for p in pairs] == [(e["source"], e["target"]) for e in edges]
    rb = recording.read_rrd(path)["/c/network/weights/edges"][0].to_record_batch()
    labels = rb.column("LineStrips2D:labels").to_pylist()[0]
    assert labels[0] == f"{edges[0]['weight']:+.3f}"


def test_progress_and_blueprint(tmp_path):
    path = tmp_path / "progress.rrd"
    rec = recording.open_recording(path)
    history = [[5, 3], [40, 120], [400, 2000]]
    recording.log_progress(rec, "seed-7", history)
    recording.send_blueprint(rec, recording.build_blueprint(["champions/seed-7"], progress=True))
    recording.close(rec)
    ev, fit = recording.read_scalars(recording.read_rrd(path)["/progress/seed-7"], index="evaluations")
    np.testing.assert_array_equal(ev, [5, 40, 400])
    np.testing.assert_array_equal(fit, [3, 120, 2000])
    assert len(RrdReader(path).blueprints()) == 1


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
    assert logged == ["crossval/trajectories/rk4/max_error_curve", "crossval/energy/cases/0/drift_curve",
                      "crossval/matrix/0", "crossval/matrix/1"]  # fmt: skip
    data = recording.read_rrd(path)
    idx, v = recording.read_scalars(data["/crossval/trajectories/rk4/max_error_curve"], index="index")
    np.testing.assert_array_equal(idx, [0, 1, 2])
    np.testing.assert_array_equal(v, [0.0, 1e-9, 3e-8])
    _, col1 = recording.read_scalars(data["/crossval/matrix/1"], index="index")
    np.testing.assert_array_equal(col1, [2.0, 4.0, 6.0])


def test_spawn_without_display_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(recording.sys, "platform", "linux")
    with pytest.raises(recording.ViewerUnavailable, match="no display"):
        recording.open_recording(spawn=True)
    with pytest.raises(ValueError):
        recording.open_recording()


def test_evolve_writes_recording(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "evo.rrd"
    rc = evolve.main(["--runs", "2", "--workers", "1", "--rows", "3", "--cols", "3", "--outputs", "1",
                      "--max-evals", "60", "--goal", "300", "--out", str(tmp_path / "out"),
                      "--rerun", str(rrd), "--rerun-spawn"])  # fmt: skip
    assert rc == 0
    assert "no display" in capsys.readouterr().err  # spawning was skipped, the file still written
    data = recording.read_rrd(rrd)
    for seed in (0, 1):
        champ = Genome.load(tmp_path / "out" / "champions" / f"seed-{seed}.json")
        steps, x = recording.read_scalars(data[f"/champions/seed-{seed}/trajectory/x"])
        # fixed zero start: the trajectory replays the fitness run (plus the failing decision if it failed)
        assert len(x) == champ.meta["fitness"] + 1 + (0 if champ.meta["success"] else 1)
        assert x[0] == 0.0
        assert f"/progress/seed-{seed}" in data
        assert f"/champions/seed-{seed}/network/graph" in data
        assert f"/champions/seed-{seed}/scene/cart/pole2/rod" in data
    assert len(RrdReader(rrd).blueprints()) == 1


def test_quaternion_sign_convention():
    q = recording._pole_quaternions(np.array([0.3]))[0]
    # rotating +z about +y by +0.3 rad tilts the tip toward +x
    x, y, z, w = q
    tip_x = 2.0 * (x * z + w * y)
    assert tip_x == pytest.approx(math.sin(0.3))
