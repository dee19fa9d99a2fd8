"""Nothing lost, nothing silently wrong (issue 24): study reports, runs that raise, evolve's folder, bad values.

Every test runs a command end to end on a tiny configuration in a temporary folder.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import study

TINY = ["--sizes", "3", "--goal", "200", "--max-evals", "300", "--workers", "1"]
CELLS = ["II-3x3-r0.1-o1", "II-3x3-r0.2-o1"]


def snapshot(out: Path) -> dict[str, bytes]:
    """Every file of a folder (lock file aside) and its bytes."""
    return {
        str(p.relative_to(out)): p.read_bytes()
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name != "study.lock"
    }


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
    assert study.main(["--cells", CELLS[0], "--workers", "1", "--out", str(out), "--no-figures"]) == 2
    assert "report not rebuilt" in capsys.readouterr().err
    assert (out / "runs" / CELLS[0] / "seed-2.json").exists() and (out / "report.md").read_bytes() == old


# --- item 2: a partial command adds runs; the report and the stored settings keep everything ----


def test_partial_study_adds_runs_and_reports_the_whole_folder(made, tmp_path, capsys):
    out = copy_of(made, tmp_path)
    assert study.main(["--cells", CELLS[0], "--runs", "2", "--workers", "1", "--no-figures", "--out", str(out)]) == 0
    settings = json.loads((out / "study.json").read_text())["settings"]
    assert settings["runs"] == 3 and settings["seeds"] == [0, 1, 2]
    doc = report(out)
    assert {c: [r["seed"] for r in v["runs"]] for c, v in doc["cells"].items()} == {c: [0, 1, 2] for c in CELLS}
    assert "from 6 run files" in (out / "report.md").read_text()
    assert study.main(["--out", str(out), "--report-only", "--no-figures"]) == 0
    assert "from 6 run files" in (out / "report.md").read_text()
    # more seeds extend the folder: that is the explicit option
    assert study.main(["--cells", CELLS[0], "--runs", "4", "--workers", "1", "--no-figures", "--out", str(out)]) == 0
    settings = json.loads((out / "study.json").read_text())["settings"]
    assert settings["runs"] == 4 and len(report(out)["cells"][CELLS[0]]["runs"]) == 4
    assert len(report(out)["cells"][CELLS[1]]["runs"]) == 3  # still there, reported as incomplete


# --- item 4: a run that raises is recorded, the others finish, the exit status says so ---------


def test_study_records_a_run_that_raises_and_retries_it(tmp_path, monkeypatch, capsys):
    from cgpann.methods.cgpann import CGPANNConfig

    out = tmp_path / "s"
    real = CGPANNConfig.run

    def flaky(config, seed, *a, **k):
        if seed == 1:
            raise RuntimeError("could not match pop_size=150 with min_species_size=2")
        return real(config, seed, *a, **k)

    monkeypatch.setattr(CGPANNConfig, "run", flaky)
    assert study.main([*TINY, "--runs", "3", "--cells", CELLS[0], "--no-figures", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "seed 1: RuntimeError: could not match" in err and "exit status 1" in err
    folder = out / "runs" / CELLS[0]
    assert sorted(p.name for p in folder.glob("seed-?.json")) == ["seed-0.json", "seed-2.json"]
    rec = json.loads((folder / "seed-1.error.json").read_text())
    assert (
        rec["seed"] == 1
        and rec["error"].startswith("RuntimeError: could not match")
        and "Traceback" in rec["traceback"]
    )
    md = (out / "report.md").read_text()
    assert "1 run(s) raised an error" in md and "| II-3x3-r0.1-o1 | 1 | RuntimeError: could not match" in md
    assert "2/3 (incomplete, 1 raised)" in md
    assert report(out)["cells"][CELLS[0]]["errors"] == [{"seed": 1, "error": rec["error"]}]
    monkeypatch.setattr(CGPANNConfig, "run", real)  # the cause removed: running again retries that seed only
    assert study.main(["--out", str(out), "--workers", "1", "--no-figures"]) == 0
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


# --- item 4 in evolve: a run that raises is recorded as failed, the others finish ----------------

EVOLVE = ["--rows", "2", "--cols", "2", "--workers", "1", "--max-evals", "200", "--goal", "30"]


def test_evolve_records_a_run_that_raises(tmp_path, monkeypatch, capsys):
    from cgpann import evolve
    from cgpann.methods.cgpann import CGPANNConfig

    real = CGPANNConfig.run

    def flaky(config, seed, *a, **k):
        if seed == 1:
            raise RuntimeError("could not match pop_size=150 with min_species_size=2")
        return real(config, seed, *a, **k)

    monkeypatch.setattr(CGPANNConfig, "run", flaky)
    out = tmp_path / "e"
    assert evolve.main([*EVOLVE, "--runs", "3", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "seed 1: RAISED RuntimeError: could not match" in err and "exit status 1" in err
    doc = json.loads((out / "summary.json").read_text())
    assert doc["completed"] == 2 and doc["failed"] == 1 and doc["interrupted"] is False
    assert [r["seed"] for r in doc["runs"]] == [0, 2] and doc["stats"]["runs"] == 2
    assert doc["errors"][0]["seed"] == 1 and doc["errors"][0]["error"].startswith("RuntimeError: could not match")
    assert sorted(p.name for p in (out / "champions").iterdir()) == ["seed-0.json", "seed-2.json"]
    monkeypatch.setattr(CGPANNConfig, "run", real)  # cause removed: --resume runs seed 1 only
    assert evolve.main([*EVOLVE, "--runs", "3", "--out", str(out), "--resume"]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["completed"] == 3 and doc["failed"] == 0 and "resuming" in capsys.readouterr().err


def test_adjust_spawn_exact_goes_on_where_neat_python_stops():
    """Hand-worked: 26 offspring planned for 20, two species above the minimum of 2.

    neat-python 2.0.0 removes one from each of them (24 left) and raises; three passes
    of two give [7, 7, 2, 2, 2].
    """
    neat = pytest.importorskip("neat")
    from cgpann.methods.neat import adjust_spawn_exact, make_neat_config, neat_config_text

    config = make_neat_config(neat_config_text(4, 20, 100))
    stock = neat.DefaultReproduction(config.reproduction_config, neat.reporting.ReporterSet(), None)
    with pytest.raises(RuntimeError, match="could not match pop_size=20"):
        stock._adjust_spawn_exact([10, 10, 2, 2, 2], 20, 2)
    assert adjust_spawn_exact([10, 10, 2, 2, 2], 20, 2) == [7, 7, 2, 2, 2]
    import random

    rng = random.Random(0)
    for _ in range(2000):  # wherever neat-python succeeds, the same split
        spawn = [rng.randint(2, 30) for _ in range(rng.randint(1, 8))]
        pop = rng.randint(2 * len(spawn), 120)
        try:
            expected = stock._adjust_spawn_exact(list(spawn), pop, 2)
        except RuntimeError:
            got = adjust_spawn_exact(spawn, pop, 2)
            assert sum(got) == pop and min(got) >= 2
            continue
        assert adjust_spawn_exact(spawn, pop, 2) == expected


@pytest.mark.parametrize("pop, seed", [(10, 3), (2, 0)])
def test_neat_runs_that_neat_python_crashed_on_finish(tmp_path, pop, seed):
    """canonical task, pop 10 seed 3: "could not match"; pop 2 seed 0: "Configuration conflict" (neat-python 2.0.0)."""
    pytest.importorskip("neat")
    out = tmp_path / "n"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "cgpann.evolve",
            "--method",
            "neat",
            "--task",
            "canonical",
            "--pop-size",
            str(pop),
            "--seed",
            str(seed),
            "--runs",
            "1",
            "--workers",
            "1",
            "--max-evals",
            "3000",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    doc = json.loads((out / "summary.json").read_text())
    assert doc["completed"] == 1 and doc["failed"] == 0


# --- item 5: evolve --out is locked; an interrupted evolve is resumed; --overwrite replaces last --


def test_a_second_evolve_on_the_same_out_is_refused(tmp_path, capsys):
    from cgpann import evolve

    out = tmp_path / "e"
    first = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cgpann.evolve",
            "--task",  # the paper settings solve no canonical run (results/ablation: 0/50 at this budget), so
            "canonical",  # every run takes its whole budget and the first evolve holds its lock for minutes
            "--runs",
            "50",
            "--workers",
            "1",
            "--max-evals",
            "100000",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        import time

        deadline = time.time() + 120
        while time.time() < deadline and not (out / "evolve.lock").exists():
            time.sleep(0.1)
        assert (out / "evolve.lock").exists()
        assert first.poll() is None, "the first evolve ended before the second could meet its lock"
        assert evolve.main([*EVOLVE, "--runs", "1", "--seed", "9", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"pid {first.pid}" in err and "would mix" in err
        assert not (out / "champions" / "seed-9.json").exists()
    finally:
        first.kill()
        first.communicate()


def test_resume_finishes_an_interrupted_evolve(tmp_path, capsys):
    from cgpann import evolve

    full, out = tmp_path / "full", tmp_path / "e"
    assert evolve.main([*EVOLVE, "--runs", "3", "--out", str(full)]) == 0
    assert evolve.main([*EVOLVE, "--runs", "3", "--out", str(out)]) == 0
    doc = json.loads((out / "summary.json").read_text())  # what Ctrl-C after two runs leaves
    doc["runs"] = [r for r in doc["runs"] if r["seed"] != 2]
    doc["completed"], doc["interrupted"] = 2, True
    (out / "summary.json").write_text(json.dumps(doc))
    (out / "champions" / "seed-2.json").unlink()
    kept = {p.name: p.read_bytes() for p in (out / "champions").iterdir()}
    with pytest.raises(SystemExit):  # another configuration is not this run
        evolve.main([*EVOLVE, "--runs", "3", "--max-evals", "300", "--out", str(out), "--resume"])
    assert "another configuration (differs in max_evals)" in capsys.readouterr().err
    assert evolve.main([*EVOLVE, "--runs", "3", "--out", str(out), "--resume"]) == 0
    assert "1 champion file(s)" in capsys.readouterr().err
    assert all((out / "champions" / k).read_bytes() == v for k, v in kept.items())
    doc, ref = (json.loads((d / "summary.json").read_text()) for d in (out, full))
    assert doc["interrupted"] is False and doc["completed"] == 3
    strip = ("wall_time",)
    assert [{k: v for k, v in r.items() if k not in strip} for r in doc["runs"]] == [
        {k: v for k, v in r.items() if k not in strip} for r in ref["runs"]
    ]


def test_resume_reads_a_summary_written_before_the_task_had_observe_and_fitness(tmp_path, capsys):
    """A folder an older version wrote (its task without the later keys) resumes: the defaults are what it ran."""
    from cgpann import evolve

    out = tmp_path / "e"
    assert evolve.main([*EVOLVE, "--runs", "1", "--out", str(out)]) == 0
    doc = json.loads((out / "summary.json").read_text())
    for key in ("observe", "fitness"):
        del doc["config"]["task"][key]
    doc["seeds"], doc["interrupted"] = [0, 1], True
    (out / "summary.json").write_text(json.dumps(doc))
    assert evolve.main([*EVOLVE, "--runs", "2", "--out", str(out), "--resume"]) == 0
    assert json.loads((out / "summary.json").read_text())["completed"] == 2
    with pytest.raises(SystemExit):  # a task option that differs is still another configuration
        evolve.main([*EVOLVE, "--runs", "2", "--observe", "positions", "--out", str(out), "--resume"])
    assert "another configuration (differs in task)" in capsys.readouterr().err


def test_overwrite_deletes_the_old_run_only_after_the_new_one_is_written(tmp_path, monkeypatch):
    from cgpann import evolve
    from cgpann.methods.cgpann import CGPANNConfig

    out = tmp_path / "e"
    assert evolve.main([*EVOLVE, "--runs", "2", "--out", str(out)]) == 0
    before = {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*.json")}
    real = CGPANNConfig.run

    def interrupted(config, seed, *a, **k):
        if seed == 8:
            raise KeyboardInterrupt
        return real(config, seed, *a, **k)

    monkeypatch.setattr(CGPANNConfig, "run", interrupted)
    assert evolve.main([*EVOLVE, "--runs", "2", "--seed", "7", "--out", str(out), "--overwrite"]) == 130
    assert {
        str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*.json") if ".overwrite-new" not in str(p)
    } == before
    monkeypatch.setattr(CGPANNConfig, "run", real)
    assert evolve.main([*EVOLVE, "--runs", "2", "--seed", "7", "--out", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in (out / "champions").iterdir()) == ["seed-7.json", "seed-8.json"]
    assert json.loads((out / "summary.json").read_text())["seeds"] == [7, 8] and not (out / ".overwrite-new").exists()


# --- item 6: bad values get a clear error before any folder is made -------------------------------

BIG = "100000000000000000000000"  # 1e23 written out: past 64 bits


@pytest.mark.parametrize(
    "module, args",
    [
        ("cgpann.evolve", ["--max-evals", BIG]),
        ("cgpann.evolve", ["--goal", BIG]),
        ("cgpann.evolve", ["--seed", BIG]),
        ("analysis.study", ["--max-evals", BIG]),
        ("analysis.study", ["--goal", BIG]),
    ],
)
def test_integers_past_64_bits_are_refused_before_any_folder(tmp_path, module, args, capsys):
    import importlib

    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exc:
        importlib.import_module(module).main([*args, "--out", str(out)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "expected an integer of at most 9,223,372,036,854,775,807 (64 bits)" in err
    assert not out.exists()


def test_generalize_steps_past_64_bits(tmp_path):
    from cgpann import generalize

    with pytest.raises(SystemExit) as exc:
        generalize.main(["no-such-champion.json", "--steps", BIG])
    assert exc.value.code == 2


def test_bad_model_or_missing_ray_makes_no_folder(tmp_path, monkeypatch, capsys):
    from analysis import crossval

    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco")
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exc:
        crossval.main(["--quick", "--model", str(bad), "--out", str(out)])
    assert exc.value.code == 2 and str(bad) in capsys.readouterr().err and not out.exists()
    assert study.main(["--cells", "backend-mujoco-rk4", *TINY, "--model", str(bad), "--out", str(out)]) == 2
    assert str(bad) in capsys.readouterr().err and not out.exists()
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError: Ray not installed
    out = tmp_path / "r"
    assert study.main([*TINY, "--runs", "1", "--cells", CELLS[0], "--executor", "ray", "--out", str(out)]) == 2
    assert "pip install 'cgpann[ray]'" in capsys.readouterr().err and not out.exists()


# --- item 9: messages -------------------------------------------------------------------------------


def test_champion_errors_name_the_file(tmp_path, capsys):
    from cgpann import generalize
    from cgpann.genome import Genome, GenomeError

    bad = tmp_path / "champ.json"
    bad.write_bytes(b'\xff\xfe{"format": "cgpann-genome/1"}')
    assert generalize.main([str(bad)]) == 2
    assert f"{bad}: not a text file (byte 0 is not UTF-8)" in capsys.readouterr().err
    with pytest.raises(GenomeError, match=f"{bad}: not a text file"):
        Genome.load(bad)
    out = tmp_path / "e"  # a paper-task champion (6 inputs) run on the canonical task (7 inputs)
    from cgpann import evolve

    assert evolve.main([*EVOLVE, "--runs", "1", "--out", str(out)]) == 0
    champ = out / "champions" / "seed-0.json"
    capsys.readouterr()
    assert generalize.main([str(champ), "--task", "canonical", "--steps", "10"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {champ}: ") and "6 inputs" in err


def test_program_names_help_defaults_and_task_names(capsys):
    from analysis import bench, crossval
    from cgpann import evolve

    for main, prog in ((crossval.main, "python -m analysis.crossval"), (bench.main, "python -m analysis.bench")):
        with pytest.raises(SystemExit):
            main(["--no-such-option"])
        assert f"{prog}: error" in capsys.readouterr().err
    for parser in (evolve.build_parser(), study.build_parser()):
        text = " ".join(parser.format_help().split())
        assert "(default: None)" not in text and not re.search(r"\(default [^()]*\) \(default", text), text
    from cgpann.task import make_task

    assert evolve.task_text(make_task("canonical")) == "canonical task"
    assert evolve.task_text(make_task("canonical", init="zero")) == "canonical task with init='zero'"
    assert evolve.task_text(make_task("paper", goal=30)) == "paper task with goal=30"


def test_every_task_is_described_by_the_preset_it_differs_least_from():
    """Each preset by its own name (review, Rerun and the progress line say it); one change named after it."""
    from cgpann.task import TASKS, make_task

    for name in TASKS:
        assert make_task(name).describe() == f"{name} task"
    assert make_task("gruau", goal=500).describe() == "gruau task with goal=500"
    assert make_task("canonical-nv", observe="full").describe() == "canonical task"
