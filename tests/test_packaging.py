"""The model ships with the package; every command that simulates takes --model; result files name
a model by a portable name and its SHA-256; provenance says "unknown" where it cannot know.

(The non-editable install itself is exercised by .ci/run: a fresh venv, `pip install .`, a
MuJoCo evolve from another folder.)
"""

import hashlib
import importlib.resources
import json
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import bench, crossval, recoverable, review, study
from cgpann import evolve, generalize, provenance
from cgpann.genome import Genome
from cgpann.physics import make_backend
from cgpann.physics.model import PACKAGED_MODEL, model_identity, model_mismatch, packaged_model_path

REPO = Path(__file__).resolve().parents[1]
PACKAGED_NAME = "cgpann.models/double_pole.xml"


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Three model files: an exact copy, a copy that differs only in a comment, one with a wrong cart mass."""
    d = tmp_path_factory.mktemp("models")
    xml = packaged_model_path().read_text()
    (d / "copy.xml").write_text(xml)
    (d / "commented.xml").write_text(xml + "\n<!-- same physics, another file -->\n")
    bad = xml.replace('<inertial pos="0 0 0" mass="1.0"', '<inertial pos="0 0 0" mass="1.5"')
    assert bad != xml
    (d / "heavy-cart.xml").write_text(bad)
    return d


@pytest.fixture(scope="module")
def mujoco_champion(tmp_path_factory):
    """A small champion evolved on MuJoCo with the packaged model."""
    out = tmp_path_factory.mktemp("evolve") / "run"
    args = [
        "--backend",
        "mujoco",
        "--rows",
        "2",
        "--cols",
        "2",
        "--runs",
        "1",
        "--workers",
        "1",
        "--max-evals",
        "20",
        "--goal",
        "50",
        "--out",
        str(out),
    ]
    assert evolve.main(args) == 0
    return out / "champions" / "seed-0.json"


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- the packaged model -----------------------------------------------------------------


def test_model_is_found_through_importlib_resources():
    res = importlib.resources.files("cgpann.models") / PACKAGED_MODEL
    assert res.is_file()
    assert packaged_model_path() == Path(str(res))
    # models/double_pole.xml stays where it is in the repository; in a checkout the package maps onto it
    assert (REPO / "models" / "double_pole.xml").read_bytes() == packaged_model_path().read_bytes()


def test_backend_describes_the_model_by_name_and_hash(models):
    packaged = make_backend("mujoco").describe()
    assert packaged["model"] == PACKAGED_NAME and packaged["model_sha256"] == sha(packaged_model_path())
    other = make_backend("mujoco", model=str(models / "commented.xml")).describe()
    assert other["model"] == "commented.xml" and other["model_sha256"] == sha(models / "commented.xml")
    assert model_identity(models / "copy.xml") == {"model": "copy.xml", "model_sha256": packaged["model_sha256"]}


def test_champion_records_a_portable_model_name_not_a_path(mujoco_champion):
    text = mujoco_champion.read_text()
    physics = json.loads(text)["physics"]
    assert physics["model"] == PACKAGED_NAME
    assert physics["model_sha256"] == sha(packaged_model_path())
    assert str(REPO) not in text and "site-packages" not in text
    assert "model" not in json.loads(text)["config"]  # the run configuration holds no path either


# --- --model on every command that simulates ---------------------------------------------


BAD_MODEL_COMMANDS = {
    "evolve": lambda m, c, tmp: evolve.main(["--backend", "mujoco", "--model", m, "--out", str(tmp / "e")]),
    "generalize": lambda m, c, tmp: generalize.main([str(c), "--model", m]),
    "review": lambda m, c, tmp: review.main([str(c), "--model", m, "--rrd", str(tmp / "r.rrd")]),
    "recoverable": lambda m, c, tmp: recoverable.main(["--backend", "mujoco", "--model", m, "--starts", "5"]),
    "crossval": lambda m, c, tmp: crossval.main(["--quick", "--model", m, "--out", str(tmp / "cv")]),
    "bench": lambda m, c, tmp: bench.main(["--quick", "--model", m, "--out", str(tmp / "b.json")]),
    "study": lambda m, c, tmp: study.main(["--cells", "backend-mujoco-rk4", "--model", m, "--out", str(tmp / "s")]),
}


@pytest.mark.parametrize("command", sorted(BAD_MODEL_COMMANDS))
def test_every_command_takes_model_and_rejects_a_bad_one_up_front(command, models, mujoco_champion, tmp_path, capsys):
    bad = str(models / "heavy-cart.xml")
    with pytest.raises(SystemExit) as exc:
        rc = BAD_MODEL_COMMANDS[command](bad, mujoco_champion, tmp_path)
        raise SystemExit(rc)
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert "heavy-cart.xml" in err and "cart mass" in err and "Traceback" not in err
    assert not (tmp_path / "cv" / "crossval.json").exists() and not (tmp_path / "b.json").exists()
    assert not list((tmp_path / "s").glob("runs/*/seed-*.json"))


def test_model_option_is_refused_where_no_mujoco_runs(models, tmp_path, capsys):
    m = str(models / "copy.xml")
    for call in (
        lambda: evolve.main(["--model", m, "--out", str(tmp_path / "e")]),
        lambda: recoverable.main(["--model", m, "--starts", "5"]),
        lambda: study.main(["--cells", "IV-*", "--model", m, "--out", str(tmp_path / "s")]),
    ):
        with pytest.raises(SystemExit) as exc:
            call()
        assert exc.value.code == 2
        assert "--model" in capsys.readouterr().err


def test_commands_run_on_the_given_model(models, mujoco_champion, tmp_path, capsys):
    m = models / "commented.xml"
    out = tmp_path / "e"
    assert (
        evolve.main(
            [
                "--backend",
                "mujoco",
                "--model",
                str(m),
                "--rows",
                "2",
                "--cols",
                "2",
                "--runs",
                "1",
                "--max-evals",
                "10",
                "--goal",
                "20",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    physics = json.loads((out / "champions" / "seed-0.json").read_text())["physics"]
    assert physics["model"] == "commented.xml" and physics["model_sha256"] == sha(m)
    capsys.readouterr()
    assert generalize.main([str(mujoco_champion), "--model", str(m), "--json", "--steps", "20"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["physics"]["model"] == "commented.xml"
    res = recoverable.recoverable(n_starts=60, steps=20, backend="mujoco", model=str(m))
    assert res["physics"]["model_sha256"] == sha(m)


# --- the hash check when a champion runs on another model ------------------------------------


def test_generalize_and_review_warn_when_the_model_hash_differs(models, mujoco_champion, tmp_path, capsys):
    assert generalize.main([str(mujoco_champion), "--model", str(models / "commented.xml"), "--steps", "20"]) == 0
    err = capsys.readouterr().err
    assert "warning: the champion was evolved on model cgpann.models/double_pole.xml" in err
    assert "commented.xml" in err
    rrd = tmp_path / "r.rrd"
    assert (
        review.main(
            [str(mujoco_champion), "--model", str(models / "commented.xml"), "--steps", "20", "--rrd", str(rrd)]
        )
        == 0
    )
    assert "warning: the champion was evolved on model" in capsys.readouterr().err
    # the same bytes under another name are the same model: no warning
    assert generalize.main([str(mujoco_champion), "--model", str(models / "copy.xml"), "--steps", "20"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_model_mismatch_rules():
    rec = {"backend": "mujoco", "model": "a.xml", "model_sha256": "1" * 64}
    assert model_mismatch(rec, {**rec, "model": "b.xml"}) is None  # same hash
    assert "warning" in model_mismatch(rec, {**rec, "model_sha256": "2" * 64})
    assert model_mismatch(rec, {"backend": "analytic"}) is None  # the model plays no part
    old = {"backend": "mujoco", "model": "/work/main/models/double_pole.xml"}  # written before hashes
    assert model_mismatch(old, rec).startswith("note: the champion records no model hash")


def test_old_champion_with_an_absolute_model_path_still_loads(mujoco_champion, tmp_path, capsys):
    doc = json.loads(mujoco_champion.read_text())
    doc["physics"] = {k: v for k, v in doc["physics"].items() if k != "model_sha256"}
    doc["physics"]["model"] = "/some/other/machine/models/double_pole.xml"
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc))
    Genome.load(old)
    assert generalize.main([str(old), "--steps", "20"]) == 0
    assert "records no model hash" in capsys.readouterr().err


# --- provenance ---------------------------------------------------------------------------


def test_provenance_in_this_checkout():
    assert provenance.source_checkout() == REPO
    assert provenance.git_commit() and provenance.modified_since_commit() in (True, False)


def test_provenance_is_unknown_outside_a_checkout(monkeypatch):
    monkeypatch.setattr(provenance, "source_checkout", lambda: None)
    assert provenance.modified_since_commit() is None
    assert provenance.versions()["git_commit"] is None


def test_an_installed_copy_inside_another_repository_is_not_that_checkout(tmp_path):
    repo = tmp_path / "repo"
    site = repo / ".venv" / "site-packages"
    (site / "cgpann").mkdir(parents=True)
    (site / "cgpann" / "__init__.py").write_text("")
    (repo / ".gitignore").write_text(".venv/\n")
    for cmd in (
        ["init", "-q"],
        ["add", ".gitignore"],
        ["-c", "user.email=a@b", "-c", "user.name=a", "commit", "-qm", "x"],
    ):
        subprocess.run(["git", "-C", str(repo), *cmd], check=True, capture_output=True)
    assert provenance._checkout_of(site) is None  # git would answer for repo/, whose files these are not
    (repo / "cgpann").mkdir()
    (repo / "cgpann" / "__init__.py").write_text("")
    subprocess.run(["git", "-C", str(repo), "add", "cgpann"], check=True, capture_output=True)
    assert provenance._checkout_of(repo) == repo.resolve()


def test_study_records_unknown_modification_when_not_in_a_checkout(monkeypatch):
    monkeypatch.setattr(study, "_SOURCE", None)
    monkeypatch.setattr(provenance, "source_checkout", lambda: None)
    src = study.source_state()
    assert src["cgpann_modified_since_commit"] is None and len(src["cgpann_sha256"]) == 64
    monkeypatch.setattr(study, "_SOURCE", None)


def test_module_runs_as_a_script_from_another_folder(tmp_path):
    p = subprocess.run(
        [sys.executable, "-c", "from cgpann.physics.model import packaged_model_path as p; print(p())"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0 and Path(p.stdout.strip()).is_file()


def test_study_keeps_to_one_model(models, tmp_path, capsys):
    tiny = [
        "--sizes",
        "3",
        "--goal",
        "50",
        "--max-evals",
        "30",
        "--runs",
        "1",
        "--workers",
        "1",
        "--cells",
        "backend-mujoco-rk4",
        "--no-generalize",
        "--no-figures",
    ]
    out = tmp_path / "packaged"
    assert study.main([*tiny, "--out", str(out)]) == 0
    saved = json.loads((out / "study.json").read_text())["settings"]
    assert saved["model"] == {"model": PACKAGED_NAME, "model_sha256": sha(packaged_model_path())}
    capsys.readouterr()
    assert study.main([*tiny, "--runs", "2", "--out", str(out), "--model", str(models / "commented.xml")]) == 2
    err = capsys.readouterr().err
    assert "the study was made with MuJoCo model cgpann.models/double_pole.xml" in err and "commented.xml" in err
    assert not (out / "runs" / "backend-mujoco-rk4" / "seed-1.json").exists()
    # a study on another model file: a resume without --model finds it again, by the path study.json records
    m = tmp_path / "mine.xml"
    m.write_text((models / "commented.xml").read_text())
    out2 = tmp_path / "custom"
    assert study.main([*tiny, "--out", str(out2), "--model", str(m)]) == 0
    assert study.main(["--out", str(out2), "--runs", "2", "--workers", "1", "--no-figures"]) == 0
    champion = json.loads((out2 / "runs" / "backend-mujoco-rk4" / "seed-1.champion.json").read_text())
    assert champion["physics"]["model"] == "mine.xml"
    m.unlink()
    capsys.readouterr()
    assert study.main(["--out", str(out2), "--runs", "3", "--workers", "1"]) == 2
    assert "the study was made with model mine.xml: pass --model PATH" in capsys.readouterr().err
