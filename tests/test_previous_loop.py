"""previous-loop.json: a study's figures kept before its runs are replaced, and the report's comparison with them."""

import json
import shutil

import pytest

from analysis import previous_loop, study

TINY = ["--sizes", "3", "--goal", "200", "--max-evals", "300", "--runs", "4", "--workers", "1", "--no-figures"]


@pytest.fixture(scope="module")
def t4(tmp_path_factory):
    """A tiny Table IV study: T4-paper-cgpann keeps its runs in the folder IV-cgpann."""
    out = tmp_path_factory.mktemp("prev") / "t4"
    assert study.main([*TINY, "--cells", "T4-paper-cgpann", "T4-canonical-cgpann", "--out", str(out)]) == 0
    assert (out / "runs" / "IV-cgpann").is_dir() and not (out / "runs" / "T4-paper-cgpann").exists()
    return out


def test_figures_are_kept_per_run_folder(t4, capsys):
    rep = json.loads((t4 / "report.json").read_text())
    assert previous_loop.main([str(t4), "--source-commit", "HEAD", "--cells", "T4-paper-*"]) == 0
    doc = json.loads((t4 / "previous-loop.json").read_text())
    assert doc["format"] == previous_loop.FORMAT and len(doc["source_commit"]) == 40
    assert set(doc["cells"]) == {"IV-cgpann"}  # named by its run folder, the name the comparison looks up
    cell, runs = doc["cells"]["IV-cgpann"], rep["cells"]["T4-paper-cgpann"]["runs"]
    assert cell["runs"] == 4 and set(cell["per_run"]) == {"0", "1", "2", "3"}
    assert cell["successes"] == sum(r["success"] for r in runs)
    assert cell["mean"] == pytest.approx(sum(min(r["evaluations"], 300) for r in runs) / 4)
    with pytest.raises(SystemExit):  # never overwritten
        previous_loop.main([str(t4), "--source-commit", "HEAD"])
    assert "never overwritten" in capsys.readouterr().err
    (t4 / "previous-loop.json").unlink()


def test_report_compares_every_run_folder_once(t4, tmp_path):
    out = tmp_path / "t4"
    shutil.copytree(t4, out)
    assert previous_loop.main([str(out), "--source-commit", "HEAD"]) == 0
    doc = json.loads((out / "previous-loop.json").read_text())
    # one shifted run in the previous figures: the comparison must see it
    doc["cells"]["T4-canonical-cgpann"]["per_run"]["0"].update(evaluations=1, success=True)
    (out / "previous-loop.json").write_text(json.dumps(doc))
    assert study.main(["--out", str(out), "--report-only", "--no-figures"]) == 0
    prev = json.loads((out / "report.json").read_text())["previous_loop"]
    rows = {r["cell"]: r for r in prev["rows"]}
    assert set(rows) == {"IV-cgpann", "T4-canonical-cgpann"} and prev["cells"] == 2
    same = rows["IV-cgpann"]  # the very same runs on both sides
    assert (same["previous_successes"], same["previous_mean"]) == (same["successes"], same["mean"])
    assert same["p_successes"] == pytest.approx(1.0) and same["p_mean"] == pytest.approx(1.0)
    assert rows["T4-canonical-cgpann"]["previous_mean"] != rows["T4-canonical-cgpann"]["mean"]
    md = (out / "report.md").read_text()
    assert "## Against the previous (Python) loop" in md and "| IV-cgpann |" in md
    lines = md.splitlines()  # without figures too, every table ends in a blank line before the next text
    assert all(b == "" or b.startswith("|") for a, b in zip(lines[:-1], lines[1:], strict=True) if a.startswith("|"))


def test_bad_source_commit_and_missing_report_are_errors(tmp_path, t4, capsys):
    with pytest.raises(SystemExit):
        previous_loop.main([str(tmp_path), "--source-commit", "HEAD"])
    assert "cannot read" in capsys.readouterr().err
    out = tmp_path / "t4"
    shutil.copytree(t4, out)
    with pytest.raises(SystemExit):
        previous_loop.main([str(out), "--source-commit", "no-such-revision-xyz"])
    assert "is not a git commit" in capsys.readouterr().err
    assert not (out / "previous-loop.json").exists()
