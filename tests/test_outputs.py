"""Results are never overwritten by accident, bad output locations are clear errors before any work,
and every command says which files it wrote (crossval --quick: tests/test_crossval.py::test_cli_main)."""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import bench, crossval, study
from cgpann import evolve

TINY_EVOLVE = ["--rows", "2", "--cols", "2", "--runs", "2", "--workers", "1", "--max-evals", "20", "--goal", "30"]


@pytest.fixture
def a_file(tmp_path) -> Path:
    """A regular file, to stand where a folder is expected (a path below it cannot be created either)."""
    f = tmp_path / "a-file"
    f.write_text("not a folder")
    return f


# --- quick runs go elsewhere than results/, and commands print what they wrote -----------------


def test_quick_bench_writes_outside_results_and_says_where(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(
        bench,
        "run",
        lambda quick, model=None: {
            "quick": quick,
            "rows": [],
            "targets": [],
            "size": {"repeats": 1},
            "versions": _versions(),
        },
    )
    assert bench.main(["--quick"]) == 0
    assert json.loads((tmp_path / "runs" / "bench-quick.json").read_text())["quick"] is True
    assert not (tmp_path / "results").exists()
    assert "wrote runs/bench-quick.json" in capsys.readouterr().err
    assert bench.DEFAULT_OUT == Path("results/bench.json")


def _versions() -> dict:
    return {"python": "3", "numpy": "2", "mujoco": "4", "numba": "0", "cpu_count": 2}


def test_quick_study_defaults_outside_results(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = study.build_parser().parse_args(["--quick", "--backend", "mujoco"])
    assert study.default_out(args) == Path("runs/study-mujoco-quick")
    assert study.default_out(study.build_parser().parse_args([])) == Path("results/study-analytic")


def test_evolve_and_study_say_which_files_they_wrote(tmp_path, capsys):
    out = tmp_path / "e"
    assert evolve.main([*TINY_EVOLVE, "--out", str(out)]) == 0
    assert f"wrote {out / 'summary.json'} and 2 champion file(s) in {out / 'champions'}" in capsys.readouterr().err
    s = tmp_path / "s"
    args = [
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
        "IV-cgpann",
        "--out",
        str(s),
        "--no-generalize",
    ]
    assert study.main(args) == 0
    err = capsys.readouterr().err
    assert f"wrote 2 run and champion files under {s / 'runs'}" in err
    assert f"wrote {s / 'report.md'}, {s / 'report.json'}, {s / 'study.json'} and" in err and "fig-" in err


# --- evolve --out refuses another run's folder -------------------------------------------------------


def test_evolve_refuses_a_folder_holding_another_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert evolve.main([*TINY_EVOLVE, "--out", str(out)]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*.json")}
    with pytest.raises(SystemExit) as exc:
        evolve.main([*TINY_EVOLVE, "--seed", "7", "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--overwrite" in err
    assert {p: p.read_bytes() for p in out.rglob("*.json")} == before  # nothing touched
    assert evolve.main([*TINY_EVOLVE, "--seed", "7", "--out", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in (out / "champions").glob("*.json")) == ["seed-7.json", "seed-8.json"]
    assert json.loads((out / "summary.json").read_text())["seeds"] == [7, 8]  # one run, not a mix of two


def test_evolve_into_an_empty_or_unrelated_folder_is_fine(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    assert evolve.main([*TINY_EVOLVE, "--out", str(out)]) == 0
    assert (out / "notes.txt").read_text() == "my notes"


def test_evolve_negative_seed_is_a_clear_error_and_leaves_no_folder(tmp_path):
    out = tmp_path / "neg"
    p = subprocess.run(
        [sys.executable, "-m", "cgpann.evolve", "--seed", "-1", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "argument --seed: expected an integer >= 0, got -1" in p.stderr
    assert "Traceback" not in p.stderr and not out.exists()


# --- unwritable outputs are reported before any work ------------------------------------------------------


def _must_not_run(*args, **kw):
    raise AssertionError("the work started although the output cannot be written")


@pytest.mark.parametrize("where", ["is-a-file", "below-a-file"])
def test_unwritable_crossval_out_is_reported_before_running(where, a_file, monkeypatch, capsys):
    monkeypatch.setattr(crossval, "run", _must_not_run)
    out = a_file if where == "is-a-file" else a_file / "sub"
    with pytest.raises(SystemExit) as exc:
        crossval.main(["--quick", "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert str(out) in err and ("is a file, not a folder" in err or "Not a directory" in err)


@pytest.mark.parametrize("where", ["is-a-folder", "below-a-file"])
def test_unwritable_bench_out_is_reported_before_the_benchmark(where, a_file, monkeypatch, capsys):
    monkeypatch.setattr(bench, "run", _must_not_run)
    out = a_file.parent if where == "is-a-folder" else a_file / "bench.json"
    with pytest.raises(SystemExit) as exc:
        bench.main(["--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert str(out) in err and ("is a folder, not a file" in err or "is a file, not a folder" in err)


def test_study_out_pointing_at_a_file(a_file, monkeypatch, capsys):
    monkeypatch.setattr(study, "scan", _must_not_run)
    with pytest.raises(SystemExit) as exc:
        study.main(["--quick", "--out", str(a_file)])
    assert exc.value.code == 2
    assert f"--out {a_file} is a file, not a folder" in capsys.readouterr().err
    assert a_file.read_text() == "not a folder"


def test_unwritable_study_out(a_file, monkeypatch, capsys):
    monkeypatch.setattr(study, "scan", _must_not_run)
    with pytest.raises(SystemExit) as exc:
        study.main(["--quick", "--out", str(a_file / "study")])
    assert exc.value.code == 2
    assert f"cannot write to study folder {a_file / 'study'}: Not a directory" in capsys.readouterr().err


def test_read_only_study_out(tmp_path, capsys, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    if os.access(ro, os.W_OK):  # root (CI): the kernel grants root every write, so answer as it does for others
        real = Path.write_text

        def denied(self, *args, **kwargs):
            if self.parent == ro:
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
            return real(self, *args, **kwargs)

        monkeypatch.setattr(Path, "write_text", denied)
    try:
        with pytest.raises(SystemExit) as exc:
            study.main(["--quick", "--out", str(ro)])
        assert exc.value.code == 2
        assert f"cannot write to study folder {ro}: Permission denied" in capsys.readouterr().err
        assert list(ro.iterdir()) == []  # nothing written, nothing left behind
    finally:
        ro.chmod(0o700)


def test_bench_es_reports_both_runs_and_targets_issue_8s():
    """bench_es: issue 8's run (Python-loop draw) and the compiled draw, each measured; only the first has targets."""
    size = {"es_evals": 150, "repeats": 1, "analytic_decisions": 2000, "mujoco_decisions": 200}
    rows = bench.bench_es(size)
    assert [(r["backend"], r["draw"]) for r in rows] == [
        ("analytic", "python-loop"),
        ("analytic", "compiled"),
        ("mujoco", "python-loop"),
        ("mujoco", "compiled"),
    ]
    from cgpann.methods.cgpann import CGPANNConfig, run_cgpann

    for r in rows:
        assert r["evaluations"] == 150 and r["cpu_us_per_evaluation"] > 0 and r["loop_only_cpu_us_per_evaluation"] > 0
        if r["backend"] == "analytic":  # the run measured is the run of run_cgpann with that draw
            ref = run_cgpann(CGPANNConfig(max_evals=150), bench.ES_SEED, draw=r["draw"])
            assert r["performed"] == ref.evaluations_performed and r["evaluation_in_decisions"] > 0
        if r["backend"] == "mujoco":  # the loop's share of the time outside mj_step (a noisy 150-evaluation run)
            assert 0 < r["share_loop"] < 1 and r["loop_per_mj_step_time"] > 0
        else:
            assert 0 < r["loop_only_in_decisions"] < r["evaluation_in_decisions"]
    targets = [t["target"] for t in bench.targets(rows)]
    assert len(targets) == 3 and all("issue 8's run" in t for t in targets)


def test_interleaved_times_every_function_in_each_repeat_after_a_warm_up():
    calls = []
    reps = bench._interleaved([lambda: calls.append("a"), lambda: calls.append("b")], 3)
    assert calls == ["a", "b"] * 4  # one warm-up round, then 3 timed ones in order
    assert len(reps) == 3 and all(len(r) == 2 and all(w >= 0 and c >= 0 for w, c in r) for r in reps)
