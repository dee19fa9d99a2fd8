"""analysis.review: replay a champion file on one or both backends into a Rerun recording."""

import numpy as np
import pytest
from rerun.chunk import RrdReader

from analysis import review
from cgpann import recording
from cgpann.genome import Genome, GenomeSpec
from cgpann.starts import CANONICAL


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
    g.meta = {"physics": analytic.describe(), "start_state": [float(v) for v in CANONICAL], "seed": 3,
              "fitness": int(analytic.evaluate(g.network(), CANONICAL[None, :], 400)[0]), "goal": 400}  # fmt: skip
    path = tmp_path_factory.mktemp("champ") / "seed-3.json"
    g.save(path)
    return path


def test_both_backends_side_by_side(tmp_path, champion_file, analytic, mujoco_backend):
    rrd = tmp_path / "both.rrd"
    assert review.main([str(champion_file), "--backend", "both", "--steps", "300", "--rrd", str(rrd)]) == 0
    g = Genome.load(champion_file)
    sa, fa = analytic.trajectory(g.network(), CANONICAL, 300)
    sm, fm = mujoco_backend.trajectory(g.network(), CANONICAL, 300)
    data = recording.read_rrd(rrd)
    for name, (s, f) in (("analytic", (sa, fa)), ("mujoco", (sm, fm))):
        steps, x = recording.read_scalars(data[f"/{name}/trajectory/x"])
        np.testing.assert_array_equal(steps, np.arange(len(s)))
        np.testing.assert_array_equal(x, s[:, 0])
        _, th1 = recording.read_scalars(data[f"/{name}/trajectory/theta1"])
        np.testing.assert_array_equal(th1, s[:, 2])
        _, force = recording.read_scalars(data[f"/{name}/trajectory/force"])
        np.testing.assert_array_equal(force, f)
        assert f"/{name}/scene/cart/pole1/rod" in data and f"/{name}/network/graph" in data
    n = min(len(sa), len(sm))
    steps, dth2 = recording.read_scalars(data["/difference/theta2"])
    assert len(dth2) == n
    np.testing.assert_allclose(dth2, sm[:n, 4] - sa[:n, 4], rtol=0, atol=0)
    # the two scenes stand side by side
    offsets = {}
    for name in ("analytic", "mujoco"):
        rb = next(c for c in data[f"/{name}/scene"] if c.is_static).to_record_batch()
        offsets[name] = rb.column("Transform3D:translation").to_pylist()[0][0]
    assert offsets["analytic"][1] == 0.0 and offsets["mujoco"][1] == pytest.approx(review.SIDE_BY_SIDE)
    assert len(RrdReader(rrd).blueprints()) == 1


def test_default_backend_and_path(champion_file, capsys):
    assert review.main([str(champion_file), "--steps", "50"]) == 0
    rrd = champion_file.with_suffix(".rrd")
    assert rrd.exists()
    data = recording.read_rrd(rrd)
    assert "/analytic/trajectory/x" in data and "/mujoco/trajectory/x" not in data
    assert f"rerun {rrd}" in capsys.readouterr().out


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
    monkeypatch.setattr(recording.sys, "platform", "linux")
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
