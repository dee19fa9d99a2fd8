"""analysis.review: replay a champion file on one or both backends into a Rerun recording."""

import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from analysis import review
from cgpann import recording
from cgpann.genome import Genome, GenomeSpec
from cgpann.starts import CANONICAL
from cgpann.task import make_task, task_of_champion
from tests import rrd as readers
from tests.test_recording import REPO, check_every_view_shows_data, rgb, static_value


def _balancing_genome(analytic) -> Genome:
    """A small random genome that balances at least a few dozen decisions from the canonical start."""
    spec = GenomeSpec(rows=3, cols=3, outputs=2)
    for seed in range(200):
        g = Genome.random(spec, np.random.default_rng(seed))
        if analytic.evaluate(g.network(), CANONICAL[None, :], 400)[0] >= 40:
            return g
    return Genome.random(spec, np.random.default_rng(0))


@pytest.fixture(scope="module")
def champion_file(tmp_path_factory, analytic):
    g = _balancing_genome(analytic)
    g.meta = {
        "physics": analytic.describe(),
        "start_state": [float(v) for v in CANONICAL],
        "seed": 3,
        "fitness": int(analytic.evaluate(g.network(), CANONICAL[None, :], 400)[0]),
        "goal": 400,
    }
    path = tmp_path_factory.mktemp("champ") / "seed-3.json"
    g.save(path)
    return path


def test_both_backends_side_by_side(tmp_path, champion_file, analytic, mujoco_backend, capsys):
    rrd = tmp_path / "both.rrd"
    assert review.main([str(champion_file), "--backend", "both", "--steps", "300", "--rrd", str(rrd)]) == 0
    g = Genome.load(champion_file)
    sa, fa = analytic.trajectory(g.network(), CANONICAL, 300)
    sm, fm = mujoco_backend.trajectory(g.network(), CANONICAL, 300)
    data = readers.read_rrd(rrd)
    for name, (s, f) in (("analytic", (sa, fa)), ("mujoco", (sm, fm))):
        steps, x = readers.read_scalars(data[f"/{name}/trajectory/x"])
        np.testing.assert_array_equal(steps, np.arange(len(s)))
        np.testing.assert_array_equal(x, s[:, 0])
        _, th1 = readers.read_scalars(data[f"/{name}/trajectory/theta1"])
        np.testing.assert_array_equal(th1, s[:, 2])
        _, force = readers.read_scalars(data[f"/{name}/trajectory/force"])
        np.testing.assert_array_equal(force, f)
        assert f"/{name}/scene/cart/pole1/rod" in data
        assert f"/{name}/network/graph" not in data  # one genome: one network
    assert {"/network/graph", "/network/weights/edges", "/network/summary"} <= set(data)
    n = min(len(sa), len(sm))
    steps, dth2 = readers.read_scalars(data["/difference/theta2"])
    assert len(dth2) == n
    np.testing.assert_allclose(dth2, sm[:n, 4] - sa[:n, 4], rtol=0, atol=0)
    # the two scenes stand side by side, each cart in its backend's colour and labelled with its name
    offsets = {}
    for name in ("analytic", "mujoco"):
        rb = next(c for c in data[f"/{name}/scene"] if c.is_static).to_record_batch()
        offsets[name] = rb.column("Transform3D:translation").to_pylist()[0][0]
        cart = data[f"/{name}/scene/cart"]
        assert rgb(static_value(cart, "Boxes3D:colors")[0]) == recording.BACKEND_COLORS[name]
        # the name floats above the rig in light text (on the cart, in the cart's colour, it was unreadable)
        assert static_value(data[f"/{name}/scene/cart/label"], "Points3D:labels") == [recording.BACKEND_NAMES[name]]
        assert static_value(cart, "Boxes3D:labels") is None
    assert offsets["analytic"][1] == 0.0 and offsets["mujoco"][1] == pytest.approx(review.SIDE_BY_SIDE)
    assert len(RrdReader(rrd).blueprints()) == 1
    bp = readers.read_blueprint(rrd)
    check_every_view_shows_data(bp, data)
    views = readers.blueprint_views(bp)
    # one network view; one 3D view per backend, each in its own cart's frame (so its camera follows the cart)
    assert [v["origin"].strip("/") for v in views if v["class"] == "2D"] == ["network/weights"]
    scenes = [v for v in views if v["class"] == "3D"]
    assert [v["origin"] for v in scenes] == ["analytic/scene/cart", "mujoco/scene/cart"]
    for v in scenes:
        # no tracking camera: Rerun 0.41 puts the tracking eye of a tab hidden at load against the cart
        assert "tracking_entity" not in v["properties"]["EyeControls3D"]
        assert v["contents"] == [v["origin"].removesuffix("/cart") + "/**"]  # the track too, seen sliding by
        assert "MuJoCo" in v["name"] or "analytic" in v["name"]
    # every plot: distinct colours for its series; the force plots keep +-F in range
    for v in views:
        if v["class"] != "TimeSeries":
            continue
        lines = [e for e in readers.view_entities(v, data) if static_value(data[e], "SeriesLines:colors")]
        colors = [static_value(data[e], "SeriesLines:colors")[0] for e in lines]
        assert len(set(colors)) == len(colors), v["name"]
        if v["contents"][0].endswith("/force"):
            lo, hi = v["properties"]["ScalarAxis"]["range"]
            assert lo < -10.0 and hi > 10.0
    x_views = [v for v in views if v["contents"][:2] == ["analytic/trajectory/x", "mujoco/trajectory/x"]]
    assert {v["properties"]["TimeAxis"]["view_range"]["start"] for v in x_views} == {-recording.WINDOW, None}
    # the champion fails after 43 decisions: a red cross where the variable past its limit left it, on both backends
    task = task_of_champion(Genome.load(champion_file).meta)
    for name, s in (("analytic", sa), ("mujoco", sm)):
        fail = [e for e in data if e.startswith(f"/{name}/trajectory/failure/")]
        assert len(fail) == 1
        var = fail[0].rsplit("/", 1)[1]
        steps, vals = readers.read_scalars(data[fail[0]])
        assert list(steps) == [len(s) - 1]
        col = recording.STATE_COLUMN[var]
        assert vals[0] == s[-1, col]
        assert abs(vals[0]) > (task.track_limit if var == "x" else task.angle_limit)
        label = readers.read_column(data[f"/{name}/scene/cart/failure"], "Points3D:labels")
        assert list(label[0]) == [len(s) - 1] and label[1][0][0].startswith(f"FAILED at decision {len(s) - 1}: ")
    # the whole-run tab shows the 10 s push share, not the +-F force (a solid band over many decisions)
    whole = [v for v in views if any("whole run" in t for t in v["tabs"]) and v["class"] == "TimeSeries"]
    assert not any(c.endswith("/force") for v in whole for c in v["contents"])
    assert any(c.endswith("/push_share_long") for v in whole for c in v["contents"])
    # the difference tab: x, theta1, theta2 each on its own scale, and the share of decisions whose forces differ
    diff = [v for v in views if any("MuJoCo - analytic" in t for t in v["tabs"])]
    assert [v["contents"][0] for v in diff] == [
        "difference/x",
        "difference/theta1",
        "difference/theta2",
        "difference/force_differs",
    ]
    out = capsys.readouterr().out
    assert "the forces never differ in 43 decisions" in out and "None" not in out and "never," not in out


def test_rejected_option_leaves_an_existing_recording_alone(tmp_path, champion_file, capsys):
    rrd = tmp_path / "good.rrd"
    assert review.main([str(champion_file), "--steps", "40", "--rrd", str(rrd)]) == 0
    before = rrd.read_bytes()
    with pytest.raises(SystemExit) as exc:
        review.main([str(champion_file), "--backend", "mujoco", "--integrator", "euler", "--rrd", str(rrd)])
    assert exc.value.code == 2 and "Euler" in capsys.readouterr().err
    assert rrd.read_bytes() == before
    assert list(tmp_path.glob("*partial*")) == []


def test_failure_while_logging_leaves_an_existing_recording_alone(tmp_path, champion_file, monkeypatch):
    rrd = tmp_path / "good.rrd"
    assert review.main([str(champion_file), "--steps", "40", "--rrd", str(rrd)]) == 0
    before = rrd.read_bytes()

    def boom(*args, **kwargs):
        raise ValueError("simulated failure halfway")

    monkeypatch.setattr(recording, "send_blueprint", boom)
    with pytest.raises(SystemExit) as exc:
        review.main([str(champion_file), "--steps", "40", "--rrd", str(rrd)])
    assert exc.value.code == 2
    assert rrd.read_bytes() == before and list(tmp_path.glob("*partial*")) == []


def test_unwritable_rrd_is_one_line(tmp_path, champion_file, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    assert review.main([str(champion_file), "--rrd", str(blocker / "x.rrd")]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == f"python -m analysis.review: error: cannot write the recording {blocker / 'x.rrd'}: "
        f"{blocker} is a file, not a folder"
    )


def test_continuous_force_task_is_shown(tmp_path, analytic):
    """A champion of the canonical task (continuous force, bias input): no bang-bang plot, the rule in the table."""
    task = make_task("canonical")
    g = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2, n_inputs=task.n_inputs), np.random.default_rng(4))
    g.meta = {"physics": analytic.describe(), "task": task.as_dict(), "seed": 4, "fitness": 1, "goal": 60}
    champ = tmp_path / "seed-4.json"
    g.save(champ)
    rrd = tmp_path / "cont.rrd"
    assert review.main([str(champ), "--rrd", str(rrd)]) == 0
    data = readers.read_rrd(rrd)
    assert "/analytic/trajectory/mean_force" in data and "/analytic/trajectory/push_share" not in data
    text = static_value(data["/analytic/network/summary"], "TextDocument:text")[0]
    assert "clip(u, -1, 1)" in text
    labels = static_value(data["/analytic/network/weights/nodes"], "Points2D:labels")
    assert any(lab.startswith("bias") for lab in labels)
    names = [v["name"] for v in readers.blueprint_views(readers.read_blueprint(rrd))]
    assert any(n.startswith("force (N): continuous") for n in names)
    assert not any("bang-bang" in n for n in names)


def test_default_backend_and_path(champion_file, capsys, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert review.main([str(champion_file), "--steps", "50"]) == 0
    # never beside the champion (committed champions live in results/): runs/review/NAME.rrd here, said in a line
    assert not champion_file.with_suffix(".rrd").exists()
    rrd = Path("runs") / "review" / champion_file.with_suffix(".rrd").name
    assert (work / rrd).exists()
    data = readers.read_rrd(work / rrd)
    assert "/analytic/trajectory/x" in data and "/mujoco/trajectory/x" not in data
    out = capsys.readouterr().out
    assert f"no --rrd: writing the recording to {rrd}" in out and f"rerun {rrd}" in out
    # one backend: the scene and the series in the replay tab, the network in a tab of its own (not squeezed)
    bp = readers.read_blueprint(work / rrd)
    views = readers.blueprint_views(bp)
    tabs = [c["name"] for c in bp["root"]["children"]]
    assert tabs[1] == "network"
    assert [v["class"] for v in views if v["tabs"][1] == tabs[0]].count("3D") == 1  # a one-view column is read too
    assert [v["class"] for v in views if v["tabs"][1] == "network"] == ["2D", "TextDocument"]


def test_gitignore_keeps_recordings_out_of_results():
    lines = [ln.strip() for ln in (REPO / ".gitignore").read_text().splitlines()]
    assert "*.rrd" in lines
    assert not any(ln.startswith("!") and "rrd" in ln for ln in lines)  # no folder re-includes recordings


def test_help_names_every_champion_format(capsys):
    from cgpann.champion import FORMAT as NETWORK
    from cgpann.genome import FORMAT as GENOME
    from cgpann.methods.weights_es import FORMAT as FIXED

    with pytest.raises(SystemExit):
        review.main(["--help"])
    text = " ".join(capsys.readouterr().out.replace("-\n", "-").split()).replace("- ", "-")  # argparse wraps at "-"
    for fmt in (GENOME, NETWORK, FIXED):
        assert fmt in text


def test_difference_message_names_the_first_different_force():
    base = {"rows": 11, "max_abs": {"x": 0.0, "theta1": 0.0, "theta2": 1e-13}, "forces_compared": 10}
    never = review.difference_lines(
        {**base, "divergence_step": None, "first_force_sign": None, "first_force_value": None, "forces_differ": 0}
    )
    assert "the states never part by more than 0.001" in never and "the forces never differ in 10 decisions" in never
    assert "None" not in never and "decision never" not in never
    some = review.difference_lines(
        {**base, "divergence_step": 7, "first_force_sign": 8, "first_force_value": None, "forces_differ": 2}
    )
    assert "first part by more than 0.001 at decision 7" in some and "in sign at decision 8" in some


def test_force_differences_ignore_round_off():
    # a CMA-ES champion's continuous forces from states 1e-13 apart differ by ~1e-12 N: not a different force
    fa = np.array([3.0, -2.0, 5.0, 0.0, 4.0])
    fb = fa + np.array([1e-12, -1e-12, 0.0, 0.0, 0.0])
    d = recording.force_differences(fa, fb)
    assert not d["any"].any()
    fb[2], fb[4] = -5.0, 4.001  # one flips sign, one moves by 1e-3 N with the same sign
    d = recording.force_differences(fa, fb)
    assert list(np.flatnonzero(d["sign"])) == [2] and list(np.flatnonzero(d["value"])) == [4]
    assert recording.first_index(d["any"]) == 2


def test_init_choices(champion_file):
    g = Genome.load(champion_file)
    np.testing.assert_array_equal(review.start_state(g, "champion", 0), CANONICAL)
    np.testing.assert_array_equal(review.start_state(g, "zero", 0), np.zeros(6))
    r1, r2 = review.start_state(g, "random", 5), review.start_state(g, "random", 5)
    np.testing.assert_array_equal(r1, r2)
    g.meta.pop("start_state")
    np.testing.assert_array_equal(review.start_state(g, "champion", 0), np.zeros(6))


def test_spawn_without_display(champion_file, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert review.main([str(champion_file), "--spawn"]) == 3
    err = capsys.readouterr().err
    assert "no display" in err and "rerun PATH.rrd" in err


def test_bad_champion_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(SystemExit) as exc:
        review.main([str(bad)])
    assert exc.value.code == 2
    assert "format" in capsys.readouterr().err


@pytest.fixture(scope="module")
def printed_champion(tmp_path_factory):
    """A genome recorded as evolved on the printed equations (hanging poles) without an angle limit."""
    from cgpann.physics import make_backend
    from cgpann.task import PAPER

    task = PAPER.replace(equations="printed", angle_limit=None, goal=300)
    sim = make_backend("analytic", integrator="euler", task=task)
    g = Genome.random(GenomeSpec(rows=3, cols=3, outputs=2), np.random.default_rng(1))
    g.meta = {
        "physics": sim.describe(),
        "task": task.as_dict(),
        "start_state": [0.0, 0, 0.3, 0, -0.2, 0],
        "goal": 300,
        "seed": 1,
    }
    path = tmp_path_factory.mktemp("printed") / "seed-1.json"
    g.save(path)
    return path


def test_review_replays_the_champions_own_task(printed_champion, tmp_path, capsys):
    from cgpann.physics import make_backend
    from cgpann.task import Task

    g = Genome.load(printed_champion)
    task = Task.from_dict(g.meta["task"])
    rrd = tmp_path / "p.rrd"
    assert review.main([str(printed_champion), "--rrd", str(rrd)]) == 0
    assert "equations='printed'" in capsys.readouterr().out
    start = np.array(g.meta["start_state"])
    want, _ = make_backend("analytic", integrator="euler", task=task).trajectory(g.network(), start, 300)
    _, th1 = readers.read_scalars(readers.read_rrd(rrd)["/analytic/trajectory/theta1"])
    np.testing.assert_array_equal(th1, want[:, 2])
    # an explicit option overrides the recorded task: the upright reading with the paper's angle limit
    summary = review.review(
        g, recording.open_recording(tmp_path / "c.rrd"), task=task.replace(equations="correct", angle_limit=0.628329)
    )
    b = summary["backends"]["analytic"]
    assert b["task"]["equations"] == "correct" and b["task"]["angle_limit"] == 0.628329
    parsed = review.build_parser().parse_args([str(printed_champion), "--equations", "correct", "--angle-limit", "0.5"])
    got = review.task_from_args(parsed, task, with_start=False)
    assert (got.equations, got.angle_limit, got.goal) == ("correct", 0.5, 300)


def test_review_on_mujoco_honours_printed_and_refuses_printed_2(printed_champion, tmp_path, capsys):
    rrd = tmp_path / "m.rrd"
    assert review.main([str(printed_champion), "--backend", "both", "--steps", "100", "--rrd", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert out.count("equations='printed'") == 2  # both backends simulate the hanging poles
    with pytest.raises(SystemExit) as exc:
        review.main([str(printed_champion), "--backend", "mujoco", "--equations", "printed-2", "--rrd", str(rrd)])
    assert exc.value.code == 2 and "printed-2" in capsys.readouterr().err
