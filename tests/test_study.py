"""The study: cells, a small study end to end, resume after corrupt files and killed runs, Ray."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from analysis import study
from analysis.study import Settings, define_cells, select_cells, storage_ids

TINY = ["--sizes", "3", "--goal", "200", "--max-evals", "300", "--runs", "3", "--workers", "1"]
TINY_CELLS = ["--cells", "II-3x3-r0.1-o4", "III-3x3-r0.2-o1", "IV-*", "backend-analytic-*"]


def run_files(out: Path) -> dict[Path, str]:
    return {p: p.read_text() for p in sorted((out / "runs").glob("*/seed-*.json")) if "champion" not in p.name}


# --- cells ---------------------------------------------------------------------------


def test_cells_of_the_paper():
    cells = define_cells(Settings())
    ids = [c.id for c in cells]
    assert len(ids) == len(set(ids)) == 24 + 3 + 3 + 12  # Tables II, III, IV, backend, T4 (analysis/cells.py)
    by = {c.id: c for c in cells}
    assert by["II-15x15-r0.1-o4"].paper == 77 and by["II-5x5-r0.1-o1"].paper == 205
    assert by["III-5x5-r0.1-o4"].paper is None and "not legible" in by["III-5x5-r0.1-o4"].note
    assert by["III-5x5-r0.2-o4"].paper == 121 and "12.1" in by["III-5x5-r0.2-o4"].note
    assert by["III-10x10-r0.2-o1"].config.init == "random" and by["III-10x10-r0.2-o1"].config.init_draw == "run"
    assert by["II-10x10-r0.2-o4"].config.mutation_rate == 0.2 and by["II-10x10-r0.2-o4"].config.outputs == 4
    assert by["IV-cgpann"].config.init == "canonical" and by["IV-random-search"].config.method == "random-search"
    assert by["IV-weights-es"].config.method == "weights-es" and by["IV-weights-es"].config.init == "canonical"
    assert by["backend-analytic-euler"].config.integrator == "euler"
    assert by["backend-mujoco-rk4"].config.backend == "mujoco"
    assert all(c.config.max_evals == 100_000 and c.config.goal == 100_000 for c in cells)


def test_select_cells_by_glob():
    cells = define_cells(Settings())
    assert [c.id for c in select_cells(cells, ["IV-*"])] == ["IV-cgpann", "IV-random-search", "IV-weights-es"]
    assert len(select_cells(cells, ["II-*", "III-*"])) == 24
    assert len(select_cells(cells, None)) == len(cells)
    with pytest.raises(study.StudyError, match="no cell matches"):
        select_cells(cells, ["nope-*"])


def test_identical_configurations_share_runs():
    owners = storage_ids(define_cells(Settings(backend="analytic")))
    assert owners["backend-analytic-rk4"] == "II-15x15-r0.1-o4"
    assert owners["backend-mujoco-rk4"] == "backend-mujoco-rk4"
    owners = storage_ids(define_cells(Settings(backend="mujoco")))
    assert owners["backend-mujoco-rk4"] == "II-15x15-r0.1-o4"
    assert owners["backend-analytic-rk4"] == "backend-analytic-rk4"


# --- a small study end to end ----------------------------------------------------------


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "s"
    rc = study.main([*TINY, *TINY_CELLS, "--out", str(out)])
    assert rc == 0
    return out


def test_small_study_writes_every_run_and_the_report(small_study):
    out = small_study
    files = run_files(out)
    # 7 cells, backend-analytic-rk4 shares II-3x3-r0.1-o4's runs: 6 folders x 3 seeds.
    assert len(files) == 6 * 3
    assert not (out / "runs" / "backend-analytic-rk4").exists()
    for p, text in files.items():
        doc = json.loads(text)
        assert doc["format"] == study.RUN_FORMAT and doc["seed"] == int(p.stem.split("-")[1])
        assert doc["config"]["max_evals"] == 300 and doc["config"]["task"]["goal"] == 200
        assert doc["versions"]["numpy"] and "git_commit" in doc["versions"]
        assert doc["generalization"]["total"] == 625
        r = doc["result"]
        assert r["success"] == (r["best_fitness"] >= 200)
        assert r["success"] or r["evaluations"] == 300  # failures recorded at the budget
        assert (p.parent / doc["champion_file"]).exists()
    report = (out / "report.md").read_text()
    for needle in (
        "Table II",
        "Table III",
        "Table IV",
        "Backend effect",
        "Generalization",
        "CoSyNE",
        "counts at the budget",
        "95% CI",
        "python -m analysis.study",
        "git_commit",
    ):
        assert needle in report, needle
    rep = json.loads((out / "report.json").read_text())
    assert set(rep["cells"]) == {
        "II-3x3-r0.1-o4",
        "III-3x3-r0.2-o1",
        "IV-cgpann",
        "IV-random-search",
        "IV-weights-es",
        "backend-analytic-euler",
        "backend-analytic-rk4",
    }
    cell = rep["cells"]["IV-weights-es"]
    evals = [
        json.loads(files[out / "runs" / "IV-weights-es" / f"seed-{s}.json"])["result"]["evaluations"] for s in range(3)
    ]
    assert cell["stats"]["mean"] == pytest.approx(sum(evals) / 3)
    assert rep["cells"]["backend-analytic-rk4"]["stats"] == rep["cells"]["II-3x3-r0.1-o4"]["stats"]
    assert rep["seeds"] == [0, 1, 2]
    for name in rep["figures"].values():
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {"II", "III", "IV", "backend", "generalization", "trajectory"} <= set(rep["figures"])


def test_running_again_runs_nothing(small_study, capsys):
    before = run_files(small_study)
    assert study.main([*TINY, *TINY_CELLS, "--out", str(small_study), "--resume"]) == 0
    assert run_files(small_study) == before
    assert "18 finished, 0 to run" in capsys.readouterr().err


def test_changed_configuration_is_refused(small_study, capsys):
    args = [*TINY, *TINY_CELLS, "--out", str(small_study)]
    args[args.index("--max-evals") + 1] = "301"
    with pytest.raises(SystemExit) as exc:  # study.json says 300
        study.main(args)
    assert exc.value.code == 2
    assert "max_evals 301 (from --max-evals) but the study was made with 300" in capsys.readouterr().err


def test_run_files_of_another_configuration_are_refused(small_study, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(small_study / "runs", out / "runs")  # run files without their study.json
    args = [*TINY, *TINY_CELLS, "--out", str(out)]
    args[args.index("--max-evals") + 1] = "301"
    assert study.main(args) == 2
    assert "another configuration" in capsys.readouterr().err


def test_resume_is_required_to_find_a_study(tmp_path):
    with pytest.raises(SystemExit):
        study.main([*TINY, "--cells", "IV-cgpann", "--out", str(tmp_path / "none"), "--resume"])


# --- resume after deleted, truncated and killed runs --------------------------------------


def test_resume_reruns_deleted_and_corrupt_files_only(tmp_path, capsys):
    out = tmp_path / "s"
    args = [*TINY, "--cells", "IV-cgpann", "IV-weights-es", "--out", str(out), "--no-figures"]
    assert study.main(args) == 0
    first = run_files(out)
    gone = out / "runs" / "IV-cgpann" / "seed-1.json"
    broken = out / "runs" / "IV-weights-es" / "seed-2.json"
    gone.unlink()
    broken.write_text(first[broken][: len(first[broken]) // 2])  # a truncated write
    (out / "runs" / "IV-cgpann" / ".seed-0.json.999.tmp").write_text("{")  # a killed writer's leftover
    capsys.readouterr()
    assert study.main(args) == 0
    err = capsys.readouterr().err
    assert "corrupt run file" in err and "seed-2.json" in err
    assert "4 finished, 2 to run" in err
    second = run_files(out)
    assert set(second) == set(first)  # nothing lost, nothing duplicated
    for p in first:
        a, b = json.loads(first[p]), json.loads(second[p])
        assert a["result"]["evaluations"] == b["result"]["evaluations"]  # re-runs reproduce
        if p not in (gone, broken):
            assert first[p] == second[p]  # untouched
    assert list((out / "runs" / "IV-weights-es").glob("seed-2.json.corrupt-*"))  # kept aside, not counted
    assert not list((out / "runs").glob("*/.*.tmp"))
    rep = json.loads((out / "report.json").read_text())
    assert [r["seed"] for r in rep["cells"]["IV-weights-es"]["runs"]] == [0, 1, 2]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_resume_after_the_study_process_is_killed(tmp_path, sig):
    out = tmp_path / "s"
    args = [
        "--sizes",
        "3",
        "--goal",
        "100000",
        "--max-evals",
        "4000",
        "--runs",
        "6",
        "--workers",
        "2",
        "--cells",
        "II-3x3-r0.1-o1",
        "--out",
        str(out),
        "--no-figures",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "analysis.study", *args],
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as Ctrl-C finds it (not ignored)
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    folder = out / "runs" / "II-3x3-r0.1-o1"
    deadline = time.time() + 40
    while time.time() < deadline and not list(folder.glob("seed-*.champion.json")):
        time.sleep(0.05)
    os.killpg(proc.pid, sig) if sig == signal.SIGKILL else proc.send_signal(sig)
    rc = proc.wait(timeout=30)
    err = proc.stderr.read().decode()
    if sig == signal.SIGINT:
        assert rc == 130 and "run the same command again to resume" in err
    else:
        os.killpg(proc.pid, signal.SIGKILL) if _group_alive(proc.pid) else None
    before = run_files(out)
    assert len(before) < 6, "the study finished before it was interrupted; make the runs longer"
    assert study.main(args) == 0
    after = run_files(out)
    assert sorted(p.name for p in after) == [f"seed-{s}.json" for s in range(6)]  # none lost, none twice
    for p, text in before.items():
        assert after[p] == text  # runs finished before the kill are kept as they were
    rep = json.loads((out / "report.json").read_text())
    assert [r["seed"] for r in rep["cells"]["II-3x3-r0.1-o1"]["runs"]] == list(range(6))


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


# --- executors -------------------------------------------------------------------------------


def test_missing_ray_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(study.StudyError, match=r"pip install 'cgpann\[ray\]'"):
        study.run_ray([], None, 1, lambda t, d: None, lambda t, e: None)


def test_ray_executor_writes_the_same_run_files(tmp_path, small_study):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    cells = ["--cells", "IV-weights-es", "II-3x3-r0.1-o4"]
    assert study.main([*TINY, *cells, "--workers", "2", "--executor", "ray", "--out", str(out), "--no-figures"]) == 0
    local = {p.relative_to(small_study): json.loads(t) for p, t in run_files(small_study).items()}
    remote = {p.relative_to(out): json.loads(t) for p, t in run_files(out).items()}
    assert set(remote) == {
        Path("runs") / c / f"seed-{s}.json" for c in ("IV-weights-es", "II-3x3-r0.1-o4") for s in range(3)
    }
    for rel, doc in remote.items():
        ref = local[rel]
        for key in ("format", "cell", "seed", "method", "config", "generalization"):
            assert doc[key] == ref[key], (rel, key)
        drop = {"wall_time"}
        assert {k: v for k, v in doc["result"].items() if k not in drop} == {
            k: v for k, v in ref["result"].items() if k not in drop
        }


# --- a study folder's settings, lock, workers and files (issue 12) ------------------------------------


def copy_study(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_report_only_and_resume_read_the_stored_settings(small_study, tmp_path, capsys):
    out = copy_study(small_study, tmp_path / "s")
    assert study.main(["--out", str(out), "--report-only", "--no-figures"]) == 0  # no other option
    rep = json.loads((out / "report.json").read_text())
    assert rep["settings"]["max_evals"] == 300 and rep["settings"]["goal"] == 200 and rep["seeds"] == [0, 1, 2]
    assert set(rep["cells"]) == set(json.loads((small_study / "report.json").read_text())["cells"])
    assert all(len(c["runs"]) == 3 for c in rep["cells"].values())  # not "from 0 run files"
    assert "skipping" not in capsys.readouterr().err
    assert study.main(["--out", str(out), "--resume", "--workers", "1", "--no-figures"]) == 0
    assert "18 finished, 0 to run" in capsys.readouterr().err


@pytest.mark.parametrize(
    "option, expect",
    [
        (["--quick"], "sizes [5] (from --quick) but the study was made with [3]"),
        (["--backend", "mujoco"], "backend mujoco (from --backend) but the study was made with analytic"),
        (["--goal", "100"], "goal 100 (from --goal) but the study was made with 200"),
    ],
)
def test_options_contradicting_study_json_are_an_error(small_study, tmp_path, option, expect, capsys):
    out = copy_study(small_study, tmp_path / "s")
    before = (out / "study.json").read_text()
    for mode in ([], ["--report-only"]):
        with pytest.raises(SystemExit) as exc:
            study.main(["--out", str(out), *option, *mode])
        assert exc.value.code == 2
        assert expect in capsys.readouterr().err
    assert (out / "study.json").read_text() == before


def test_corrupt_champion_beside_a_valid_run_file_is_moved_aside_and_rerun(small_study, tmp_path, capsys):
    out = copy_study(small_study, tmp_path / "s")
    folder = out / "runs" / "IV-cgpann"
    truncated, foreign = folder / "seed-1.champion.json", folder / "seed-2.champion.json"
    good = {p: p.read_text() for p in (truncated, foreign)}
    truncated.write_text(good[truncated][:200])
    doc = json.loads(good[foreign])
    doc["seed"] = 7
    foreign.write_text(json.dumps(doc))
    assert study.main(["--out", str(out), "--workers", "1", "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "corrupt run file" in err and "seed-1.champion.json: unreadable champion" in err
    assert "seed-2.champion.json: the champion records seed 7, expected 2" in err
    assert "16 finished, 2 to run" in err
    for p in good:
        assert json.loads(p.read_text()) == json.loads(good[p])  # re-run reproduces the champion
        assert list(folder.glob(f"{p.name}.corrupt-*")) and list(folder.glob(f"{p.name.split('.')[0]}.json.corrupt-*"))


def test_seed_mismatch_message_names_the_field(small_study, tmp_path):
    cell = next(c for c in define_cells(Settings(sizes=(3,), max_evals=300, goal=200)) if c.id == "IV-cgpann")
    src = small_study / "runs" / "IV-cgpann" / "seed-1.json"
    doc = json.loads(src.read_text())
    doc["seed"] = 5  # the result block still says 1
    bad = tmp_path / "runs" / "IV-cgpann" / "seed-1.json"
    bad.parent.mkdir(parents=True)
    bad.write_text(json.dumps(doc))
    with pytest.raises(study.CorruptRun, match=r"its seed is 5, expected 1 \(the seed in its file name\)"):
        study.load_run(bad, cell.config, 1)
    doc["seed"], doc["result"]["seed"] = 1, 4
    bad.write_text(json.dumps(doc))
    with pytest.raises(study.CorruptRun, match=r"its result.seed is 4, expected 1"):
        study.load_run(bad, cell.config, 1)


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _cpu_ticks(pid: int) -> int:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0
    return int(fields[11]) + int(fields[12])  # utime + stime


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


LONG = [
    "--sizes",
    "3",
    "--goal",
    "100000",
    "--max-evals",
    "100000",
    "--runs",
    "40",  # more than the workers can finish before the tests stop them (a 3x3 run takes about 1 s of CPU)
    "--cells",
    "II-3x3-r0.1-o1",
    "--no-figures",
]


def _start_study(out: Path, workers: int) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "analysis.study", *LONG, "--workers", str(workers), "--out", str(out)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not (out / "study.lock").exists():
        time.sleep(0.05)
    assert (out / "study.lock").exists(), proc.stderr.read().decode() if proc.poll() is not None else "no lock"
    return proc


def test_second_study_process_on_a_folder_is_refused_naming_the_first(tmp_path, capsys):
    out = tmp_path / "s"
    first = _start_study(out, workers=1)
    try:
        for extra in ([], ["--report-only"]):
            assert study.main([*LONG, "--workers", "1", "--out", str(out), *extra]) == 2
            err = capsys.readouterr().err
            assert f"{out} is in use by another process (pid {first.pid} on host" in err and "analysis.study" in err
        assert not list((out / "runs").glob("*/seed-*.json"))  # the refused process wrote nothing
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=30)


def test_killed_study_leaves_no_workers_and_its_stale_lock_is_taken_over(tmp_path, capsys):
    out = tmp_path / "s"
    proc = _start_study(out, workers=2)
    deadline = time.time() + 120  # until two workers are computing (>= 2 s of CPU each: past their imports)
    while time.time() < deadline and sum(_cpu_ticks(c) >= 200 for c in _children(proc.pid)) < 2:
        time.sleep(0.1)
    workers = _children(proc.pid)
    assert sum(_cpu_ticks(c) >= 200 for c in workers) >= 2, "the study's workers are not computing"
    os.kill(proc.pid, signal.SIGKILL)  # the driver only, as `kill -9 PID` does
    proc.wait(timeout=30)
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.2)
    left = [w for w in workers if _alive(w)]
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not left, "worker processes outlived the killed study"
    lock = study.FolderLock(out).acquire()  # the dead driver's lock is stale: taken over, and named
    try:
        assert lock.stale["pid"] == proc.pid
    finally:
        lock.release()
    assert not (out / "study.lock").exists()


def test_lock_without_flock_judges_the_recorded_pid(tmp_path, monkeypatch):
    import errno
    import fcntl
    import platform

    from cgpann import lock as lockmod

    def no_flock(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_flock)
    path = tmp_path / "study.lock"
    path.write_text(json.dumps({"pid": os.getppid(), "host": platform.node(), "started_at": "t", "command": ["x"]}))
    with pytest.raises(lockmod.LockHeld, match=f"pid {os.getppid()}"):
        lockmod.FolderLock(tmp_path).acquire()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    path.write_text(json.dumps({"pid": dead.pid, "host": platform.node(), "started_at": "t", "command": ["x"]}))
    held = lockmod.FolderLock(tmp_path).acquire()
    assert held.stale["pid"] == dead.pid and json.loads(path.read_text())["pid"] == os.getpid()
    held.release()


def test_ray_address_without_a_cluster_is_a_clear_error(tmp_path, monkeypatch, capsys):
    pytest.importorskip("ray")
    import ray._private.services as services

    args = [*TINY, "--cells", "IV-cgpann", "--executor", "ray", "--no-figures"]
    t0 = time.time()
    assert study.main([*args, "--address", "127.0.0.1:1", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "cannot connect to a Ray cluster at --address 127.0.0.1:1: nothing answers" in err
    assert "ray start --head" in err and "Traceback" not in err
    # auto with no running instance (hidden from this test whatever else runs on the machine)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setattr(services, "find_gcs_addresses", lambda: [])
    monkeypatch.setattr(services, "find_bootstrap_address", lambda temp_dir=None: None)
    assert study.main([*args, "--address", "auto", "--out", str(tmp_path / "b")]) == 2
    assert "cannot connect to a Ray cluster at --address auto: Could not find any running Ray instance" in (
        capsys.readouterr().err
    )
    assert time.time() - t0 < 30


def test_errors_a_retry_cannot_fix_do_not_say_run_again(tmp_path, monkeypatch, capsys):
    from concurrent.futures.process import BrokenProcessPool

    from cgpann.physics.model import ModelError

    assert "run again to retry" in study.retry_advice(BrokenProcessPool("a worker died"))
    assert "run again to retry" in study.retry_advice(MemoryError())
    for err in (ModelError("model x does not match"), ValueError("bad"), ZeroDivisionError()):
        assert "running again repeats this error" in study.retry_advice(err)

    def broken(task):
        raise ModelError("the model has a problem a retry cannot fix")

    monkeypatch.setattr(study, "execute", broken)
    assert study.main([*TINY, "--cells", "IV-cgpann", "--out", str(tmp_path / "s"), "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert "ModelError: the model has a problem" in err and "running again repeats this error" in err
    assert "run again to retry" not in err


def test_blank_after_tables_separates_a_table_from_the_text_after_it():
    from analysis.markdown import blank_after_tables

    text = "intro\n| a | b |\n| --- | --- |\n| 1 | 2 |\n## next\n\n| c |\n|---|\n| 3 |\n\nend"
    assert blank_after_tables(text) == text.replace("| 2 |\n## next", "| 2 |\n\n## next")  # the one table without


def test_table4_text_names_the_backend_its_cells_run_on():
    from types import SimpleNamespace as NS

    from analysis.report_table4 import _physics

    cell = lambda backend, integrator: NS(config=NS(backend=backend, integrator=integrator))  # noqa: E731
    assert _physics([cell("mujoco", "rk4"), cell("mujoco", "rk4")]) == "MuJoCo RK4"
    assert _physics([cell("analytic", "rk4")]) == "analytic RK4"
    assert _physics([cell("analytic", "rk4"), cell("mujoco", "rk4")]) == "MuJoCo RK4 / analytic RK4 (the cells differ)"
