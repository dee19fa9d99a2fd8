"""Nothing lost, nothing silently wrong (issue 24): study reports, runs that raise, evolve's folder, bad values.

Every test runs a command end to end on a tiny configuration in a temporary folder.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import study

TINY = ["--sizes", "3", "--goal", "200", "--max-evals", "300", "--workers", "1"]
CELLS = ["II-3x3-r0.1-o1", "II-3x3-r0.2-o1"]


def snapshot(out: Path) -> dict[str, bytes]:
    """Every file of a folder (lock file aside) and its bytes."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()
            and p.name != "study.lock"}  # fmt: skip


def report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A finished tiny study: two cells x 3 runs, with figures."""
    out = tmp_path_factory.mktemp("rel") / "s"
    assert study.main([*TINY, "--runs", "3", "--cells", *CELLS, "--out", str(out)]) == 0
    return out


def copy_of(made: Path, tmp_path: Path) -> Path:
    import shutil

    out = tmp_path / "s"
    shutil.copytree(made, out)
    return out


# --- item 8: the same figures give the same bytes ----------------------------------------------


def test_report_only_on_an_unchanged_folder_changes_no_byte(made):
    out = made  # in place: a report names its folder, so a copy's report differs
    before = snapshot(out)
    assert study.main(["--out", str(out), "--report-only"]) == 0
    assert snapshot(out) == before


# --- item 1: --report-only never loses what the folder's report holds -------------------------


def test_report_only_refuses_to_drop_runs_whose_files_are_gone(made, tmp_path, capsys):
    out = copy_of(made, tmp_path)
    for p in (out / "runs" / CELLS[1]).glob("seed-[12].*"):  # like results/study-readings: run files not committed
        p.unlink()
    before = snapshot(out)
    assert study.main(["--out", str(out), "--report-only"]) == 2  # the README's command
    err = capsys.readouterr().err
    assert "counts 2 run(s) in 1 cell(s)" in err and f"{CELLS[1]}: seeds 1-2" in err and "--drop-lost-runs" in err
    assert snapshot(out) == before  # report.md/json, study.json, figures: every byte kept
    assert study.main(["--out", str(out), "--report-only", "--no-figures", "--drop-lost-runs"]) == 0
    assert [r["seed"] for r in report(out)["cells"][CELLS[1]]["runs"]] == [0]


def test_a_run_command_keeps_the_runs_but_not_a_report_that_would_lose_runs(made, tmp_path, capsys):
    out = copy_of(made, tmp_path)
    for p in (out / "runs" / CELLS[1]).glob("seed-*"):
        p.unlink()
    old = (out / "report.md").read_bytes()
    (out / "runs" / CELLS[0] / "seed-2.json").unlink()  # a run of the other cell is re-run
    assert study.main(["--cells", CELLS[0], "--out", str(out), "--no-figures"]) == 2
    assert "report not rebuilt" in capsys.readouterr().err
    assert (out / "runs" / CELLS[0] / "seed-2.json").exists() and (out / "report.md").read_bytes() == old


# --- item 2: a partial command adds runs; the report and the stored settings keep everything ----


def test_partial_study_adds_runs_and_reports_the_whole_folder(made, tmp_path, capsys):
    out = copy_of(made, tmp_path)
    assert study.main(["--cells", CELLS[0], "--runs", "2", "--no-figures", "--out", str(out)]) == 0
    settings = json.loads((out / "study.json").read_text())["settings"]
    assert settings["runs"] == 3 and settings["seeds"] == [0, 1, 2]
    doc = report(out)
    assert {c: [r["seed"] for r in v["runs"]] for c, v in doc["cells"].items()} == {c: [0, 1, 2] for c in CELLS}
    assert "from 6 run files" in (out / "report.md").read_text()
    assert study.main(["--out", str(out), "--report-only", "--no-figures"]) == 0
    assert "from 6 run files" in (out / "report.md").read_text()
    # more seeds extend the folder: that is the explicit option
    assert study.main(["--cells", CELLS[0], "--runs", "4", "--no-figures", "--out", str(out)]) == 0
    settings = json.loads((out / "study.json").read_text())["settings"]
    assert settings["runs"] == 4 and len(report(out)["cells"][CELLS[0]]["runs"]) == 4
    assert len(report(out)["cells"][CELLS[1]]["runs"]) == 3  # still there, reported as incomplete


# --- item 4: a run that raises is recorded, the others finish, the exit status says so ---------


def test_study_records_a_run_that_raises_and_retries_it(tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    real = study.run_evolution

    def flaky(config, seed, *a, **k):
        if seed == 1:
            raise RuntimeError("could not match pop_size=150 with min_species_size=2")
        return real(config, seed, *a, **k)

    monkeypatch.setattr(study, "run_evolution", flaky)
    assert study.main([*TINY, "--runs", "3", "--cells", CELLS[0], "--no-figures", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "seed 1: RuntimeError: could not match" in err and "exit status 1" in err
    folder = out / "runs" / CELLS[0]
    assert sorted(p.name for p in folder.glob("seed-?.json")) == ["seed-0.json", "seed-2.json"]
    rec = json.loads((folder / "seed-1.error.json").read_text())
    assert rec["seed"] == 1 and rec["error"].startswith("RuntimeError: could not match") and "Traceback" in rec["traceback"]
    md = (out / "report.md").read_text()
    assert "1 run(s) raised an error" in md and "| II-3x3-r0.1-o1 | 1 | RuntimeError: could not match" in md
    assert "2/3 (incomplete, 1 raised)" in md
    assert report(out)["cells"][CELLS[0]]["errors"] == [{"seed": 1, "error": rec["error"]}]
    monkeypatch.setattr(study, "run_evolution", real)  # the cause removed: running again retries that seed only
    assert study.main(["--out", str(out), "--no-figures"]) == 0
    assert not (folder / "seed-1.error.json").exists() and (folder / "seed-1.json").exists()
    assert "raised" not in (out / "report.md").read_text()


# --- item 8 again, last: it changes the module's study ------------------------------------------


def test_report_json_keeps_a_compact_layout(made):
    out = made  # in place, and last: it changes the folder
    for name in ("report.json", "study.json"):  # the committed reports are compact JSON
        (out / name).write_text(json.dumps(json.loads((out / name).read_text()), separators=(",", ":")))
    before = snapshot(out)
    assert study.main(["--out", str(out), "--report-only"]) == 0
    assert snapshot(out) == before
    (out / "runs" / CELLS[0] / "seed-0.json").unlink()  # a real change rewrites the report, in its layout
    assert study.main(["--out", str(out), "--report-only", "--drop-lost-runs"]) == 0
    text = (out / "report.json").read_text()
    assert text.startswith('{"') and "\n" not in text and len(report(out)["cells"][CELLS[0]]["runs"]) == 2
