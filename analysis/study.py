"""The paper's experiments (Tables II-IV, generalization, backend effect) as one resumable study.

    python -m analysis.study [--backend analytic|mujoco] [--runs 50] [--workers K]
                             [--cells GLOB ...] [--out DIR] [--resume] [--quick]
                             [--executor local|ray [--address auto|HOST:PORT]]

Reading order of this file: the cells (what is run is defined in analysis/cells.py, the
paper's figures in analysis/paper.py), the run files (how one finished run is stored and checked), one
task (what a worker does), the executors (local processes or Ray), and the command line.

Every finished run is written atomically to ``DIR/runs/<cell>/seed-<S>.json`` (with
its champion beside it) by the driver process as soon as it completes. Running the
same command again skips every run whose file exists and parses, and re-runs any
file that is corrupt (it is moved aside as ``*.corrupt`` and reported). A run that
reaches the evaluation budget is recorded as a failure at the budget, never dropped.
At the end (and with ``--report-only``) ``DIR/report.md``, ``DIR/report.json`` and the
PNG figures are written from the run files (see analysis/report.py).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from analysis.cells import Cell, Settings, check_folder, define_cells, study_kind
from analysis.paper import SIZES
from cgpann.cli import HelpFormatter, OutputError, add_model_option, nonnegative_int, positive_int, prepare_dir
from cgpann.experiment import run_parallel
from cgpann.jsonio import write_json
from cgpann.lock import FolderLock, LockHeld, describe_holder
from cgpann.methods import MethodConfig
from cgpann.params import TASK
from cgpann.physics import backend_for
from cgpann.provenance import versions
from cgpann.reporters import fitness_text

RUN_FORMAT = "cgpann-study-run/1"
ERROR_FORMAT = "cgpann-study-error/1"  # a run that raised: seed-<S>.error.json, listed in the report, retried
STUDY_FORMAT = "cgpann-study/1"

# ---------------------------------------------------------------------------------------
# Cells (defined in analysis/cells.py): chosen by glob, run folders shared by equal configurations.
# ---------------------------------------------------------------------------------------


def select_cells(cells: list[Cell], patterns: Iterable[str] | None) -> list[Cell]:
    """The cells whose id matches any glob pattern (all cells when no pattern is given)."""
    patterns = list(patterns or [])
    if not patterns:
        return cells
    chosen = [c for c in cells if any(fnmatch.fnmatchcase(c.id, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(c.id, p) for c in cells)]
    if unmatched:
        raise StudyError(f"no cell matches {unmatched}; cell ids: {', '.join(c.id for c in cells)}")
    return chosen


def storage_ids(cells: list[Cell]) -> dict[str, str]:
    """Cell id -> the folder its runs live in: cells with the same configuration share one.

    E.g. ``backend-analytic-rk4`` is ``II-15x15-r0.1-o4`` on the analytic backend, so its
    runs are not run twice. The first cell (in definition order) owns the folder.
    """
    owner: dict[str, str] = {}
    first_by_config: dict[str, str] = {}
    for c in cells:
        key = json.dumps(c.config.as_dict(), sort_keys=True)
        owner[c.id] = first_by_config.setdefault(key, c.id)
    return owner


class StudyError(Exception):
    """A problem the user must resolve (bad option, mismatched run files, missing Ray)."""


# ---------------------------------------------------------------------------------------
# Run files: DIR/runs/<storage id>/seed-<S>.json plus seed-<S>.champion.json
# ---------------------------------------------------------------------------------------


def run_path(out: Path, storage: str, seed: int) -> Path:
    """Where one finished run's file lives."""
    return out / "runs" / storage / f"seed-{seed}.json"


def champion_path(out: Path, storage: str, seed: int) -> Path:
    """Where one finished run's champion lives."""
    return out / "runs" / storage / f"seed-{seed}.champion.json"


def error_path(out: Path, storage: str, seed: int) -> Path:
    """Where the record of a run that raised lives (removed once the run finishes)."""
    return out / "runs" / storage / f"seed-{seed}.error.json"


def error_doc(job: Job, err: BaseException) -> dict:
    """The record of a run that raised: cell, seed, configuration, the error and its traceback."""
    import traceback

    cause = getattr(err, "cause", None) or err  # ray.exceptions.RayTaskError wraps the task's own exception
    remote = getattr(err.__cause__, "tb", None)  # concurrent.futures' _RemoteTraceback: the worker's traceback
    tb = remote or "".join(traceback.format_exception(type(err), err, err.__traceback__))
    return {
        "format": ERROR_FORMAT,
        "cell": job.storage,
        "seed": job.seed,
        "method": job.config.method,
        "config": normalized(job.config),
        "error": f"{type(cause).__name__}: {cause}",
        "advice": retry_advice(err),
        "traceback": tb,
        "versions": versions(),
        "source": source_state(),
        "host": platform.node(),
        "failed_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def normalized(config: MethodConfig) -> dict:
    """The configuration as it reads back from JSON (tuples become lists, etc.)."""
    return json.loads(json.dumps(config.as_dict()))


class CorruptRun(Exception):
    """A run file that cannot be counted (truncated, wrong seed, missing or corrupt champion...).

    ``aside`` names a second file to move aside with the run file (a corrupt champion).
    """

    def __init__(self, message: str, aside: Path | None = None) -> None:
        super().__init__(message)
        self.aside = aside


class ConfigMismatch(Exception):
    """A valid run file made with another configuration than the cell's current one."""


def load_run(path: Path, config: MethodConfig, seed: int, champion: bool = True) -> dict:
    """Read and check one run file (and its champion unless ``champion`` is False); raise CorruptRun or ConfigMismatch."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CorruptRun(f"{path}: unreadable ({err})") from None
    if not isinstance(doc, dict) or doc.get("format") != RUN_FORMAT:
        raise CorruptRun(f"{path}: not a {RUN_FORMAT} document")
    res = doc.get("result")
    needed = ("seed", "success", "evaluations", "evaluations_performed", "best_fitness")
    if not isinstance(res, dict) or any(k not in res for k in needed):
        raise CorruptRun(f"{path}: result block missing or incomplete")
    for field, value in (("seed", doc.get("seed")), ("result.seed", res["seed"])):
        if value != seed:
            raise CorruptRun(f"{path}: its {field} is {value!r}, expected {seed} (the seed in its file name)")
    cp = champion_path(path.parent.parent.parent, path.parent.name, seed)
    if champion and not cp.exists():
        raise CorruptRun(f"{path}: its champion file is missing")
    try:
        stored = normalized(type(config).from_dict(doc.get("config")))
    except (TypeError, ValueError):
        raise CorruptRun(f"{path}: its configuration does not parse") from None
    if stored != normalized(config):
        raise ConfigMismatch(f"{path}: made with another configuration")
    if not champion:
        return doc
    problem = champion_problem(cp, seed)
    if problem:
        raise CorruptRun(f"{cp}: {problem}", aside=cp)
    return doc


def champion_problem(path: Path, seed: int) -> str | None:
    """What is wrong with a run's champion file (unreadable, not a valid genome or network, other seed), or None."""
    from cgpann.champion import from_json
    from cgpann.genome import GenomeError

    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict):
            return "not a JSON object"
        from_json(doc, path.name)  # any method's champion format (cgpann/champion.py)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, GenomeError, KeyError, TypeError, ValueError) as err:
        return f"unreadable champion ({err})"
    if doc.get("seed") != seed:
        return f"the champion records seed {doc.get('seed')!r}, expected {seed}"
    return None


def scan(out: Path, cells: list[Cell], seeds: list[int], owners: dict[str, str]) -> tuple[dict, list, list]:
    """Finished runs per storage id, the (storage, seed) pairs still to run, and corrupt files found.

    Corrupt files are moved aside (``*.corrupt``) so they are re-run and never counted;
    stale temporary files of killed writers are deleted. A file made with another
    configuration stops the study: mixing configurations in one folder would be silent.
    """
    finished: dict[str, dict[int, dict]] = {}
    todo, corrupt, mismatched = [], [], []
    for c in cells:
        storage = owners[c.id]
        if storage in finished:
            continue
        folder = out / "runs" / storage
        folder.mkdir(parents=True, exist_ok=True)
        for tmp in folder.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
        finished[storage] = {}
        for s in seeds:
            p = run_path(out, storage, s)
            if not p.exists():
                todo.append((storage, s))
                continue
            try:
                finished[storage][s] = load_run(p, c.config, s)
            except CorruptRun as err:
                stamp = time.strftime("%Y%m%d-%H%M%S")
                moved = []
                for f in (p, err.aside):
                    if f is not None and f.exists():
                        os.replace(f, f.with_name(f"{f.name}.corrupt-{stamp}"))
                        moved.append(f"{f.name}.corrupt-{stamp}")
                corrupt.append(f"{err} -> moved to {', '.join(moved)}, will re-run")
                todo.append((storage, s))
            except ConfigMismatch as err:
                mismatched.append(str(err))
    if mismatched:
        raise StudyError(
            f"{len(mismatched)} run file(s) in {out} were made with another configuration (e.g. another "
            f"--max-evals, --goal or --backend); use another --out folder. First: {mismatched[0]}"
        )
    return finished, todo, corrupt


def load_finished(
    out: Path, cells: list[Cell], seeds: list[int], owners: dict[str, str], errors: dict[str, list[dict]] | None = None
) -> dict[str, list[dict]]:
    """Cell id -> its finished run documents (seed order), for the report; never modifies files.

    ``errors``, when given, is filled with cell id -> the error records of seeds that
    have no run file but a ``seed-<S>.error.json`` (runs that raised).
    """
    runs: dict[str, list[dict]] = {}
    for c in cells:
        docs, failed = [], []
        for s in seeds:
            p = run_path(out, owners[c.id], s)
            if p.exists():
                try:
                    docs.append(load_run(p, c.config, s))
                except (CorruptRun, ConfigMismatch) as err:
                    print(f"report: skipping {err}", file=sys.stderr)
            elif (e := error_path(out, owners[c.id], s)).exists():
                try:
                    doc = json.loads(e.read_text())
                    failed.append({"seed": s, "error": str(doc.get("error")), "file": str(e)})
                except (OSError, UnicodeDecodeError, json.JSONDecodeError):
                    failed.append({"seed": s, "error": f"(unreadable error record {e})", "file": str(e)})
        runs[c.id] = docs
        if errors is not None and failed:
            errors[c.id] = failed
    return runs


def lost_runs(out: Path, runs: dict[str, list[dict]]) -> list[tuple[str, list[int]]]:
    """(cell, seeds) the folder's current report.json counts that the rebuilt report would not (run files gone)."""
    path = out / "report.json"
    if not path.exists():
        return []
    try:
        old = json.loads(path.read_text())
        cells = old.get("cells") or {}
        counted = {cid: {int(r["seed"]) for r in cdoc.get("runs", [])} for cid, cdoc in cells.items()}
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError, KeyError, TypeError, ValueError):
        return []  # an unreadable report holds nothing to keep
    lost = []
    for cid, seeds in counted.items():
        have = {int(d["seed"]) for d in runs.get(cid, [])}
        if seeds - have:
            lost.append((cid, sorted(seeds - have)))
    return lost


def same_runs(out: Path, runs: dict[str, list[dict]]) -> bool:
    """Whether the folder's report.json counts exactly these runs (cell by cell, seed by seed)."""
    try:
        cells = json.loads((out / "report.json").read_text()).get("cells") or {}
        counted = {cid: sorted(int(r["seed"]) for r in c.get("runs", [])) for cid, c in cells.items()}
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError, KeyError, TypeError, ValueError):
        return False
    return counted == {cid: sorted(int(d["seed"]) for d in docs) for cid, docs in runs.items()}


def seed_text(seeds: list[int]) -> str:
    """Seeds as ranges: '0-49' or '1, 3-5'."""
    parts, start = [], None
    for i, s in enumerate(seeds):
        if start is None:
            start = s
        if i + 1 == len(seeds) or seeds[i + 1] != s + 1:
            parts.append(str(s) if s == start else f"{start}-{s}")
            start = None
    return ", ".join(parts)


def lost_message(out: Path, lost: list[tuple[str, list[int]]]) -> str:
    """Why a report is not rebuilt: the runs it would drop, and what to do."""
    n = sum(len(v) for _, v in lost)
    first = "; ".join(f"{cid}: seeds {seed_text(v)}" for cid, v in lost[:3]) + ("; ..." if len(lost) > 3 else "")
    return (
        f"{out / 'report.json'} counts {n:,} run(s) in {len(lost)} cell(s) whose run files are not in "
        f"{out / 'runs'} ({first}); rebuilding the report would drop them, so report.md, report.json, "
        "study.json and the figures are left as they are. Restore the run files (run the study into this "
        "folder again: a run is fixed by its seed), or pass --drop-lost-runs to rebuild from the files there"
    )


# ---------------------------------------------------------------------------------------
# One task: one seed of one cell, run in a worker (local process or Ray).
# ---------------------------------------------------------------------------------------

_SOURCE: dict | None = None


def source_state() -> dict:
    """A digest of the cgpann sources actually imported, and whether git sees them modified (None: unknown).

    ``versions()`` records the git commit; with uncommitted edits the commit alone does not
    pin the code that produced a run, the digest does.
    """
    global _SOURCE
    if _SOURCE is None:
        import hashlib

        import cgpann
        from cgpann.provenance import modified_since_commit

        root = Path(cgpann.__file__).resolve().parent
        h = hashlib.sha256()
        for f in sorted(root.rglob("*.py")):
            h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
        # None (unknown) when the code does not come from a git checkout, e.g. an installed package
        _SOURCE = {"cgpann_sha256": h.hexdigest(), "cgpann_modified_since_commit": modified_since_commit()}
    return _SOURCE


@dataclass(frozen=True)
class Job:
    """One seed of one cell to run: a unit of work for a worker (local process or Ray)."""

    storage: str
    seed: int
    config: MethodConfig
    generalize: bool = True


def execute(job: Job) -> dict:
    """Run one seed, test its champion on the 625 starts, return the documents to write."""
    from cgpann.generalize import generalization

    result = job.config.run(job.seed)
    sim = backend_for(job.config)
    gen = generalization(result.champion, sim) if job.generalize else None
    if gen is not None:
        result.champion.meta["generalization"] = gen
    run = {
        "format": RUN_FORMAT,
        "cell": job.storage,
        "seed": job.seed,
        "method": job.config.method,
        "config": normalized(job.config),
        "result": result.as_dict(),
        "generalization": gen,
        "champion_file": champion_path(Path("."), job.storage, job.seed).name,
        "versions": versions(),
        "source": source_state(),
        "host": platform.node(),
        "pid": os.getpid(),
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    return {"run": run, "champion": result.champion.to_json()}


def store(out: Path, job: Job, docs: dict) -> None:
    """Write the champion, then the run file (so a run file always has its champion)."""
    write_json(champion_path(out, job.storage, job.seed), docs["champion"], compact=True)
    write_json(run_path(out, job.storage, job.seed), docs["run"], compact=True)


# ---------------------------------------------------------------------------------------
# Executors: each calls on_done(task, docs) in this process as every task finishes.
# ---------------------------------------------------------------------------------------

OnDone = Callable[[Job, dict], None]
OnError = Callable[[Job, BaseException], None]


def run_local(tasks: list[Job], workers: int, on_done: OnDone, on_error: OnError) -> None:
    """Spread the tasks over ``workers`` spawned processes (in this process when workers is 1): experiment.run_parallel."""

    def quiet(pending: int) -> None:
        print(f"  ... {pending} runs pending, none finished in the last minute", file=sys.stderr)

    run_parallel(_execute, tasks, workers, on_result=on_done, on_error=on_error, on_quiet=quiet)


def _execute(job: Job, _progress=None) -> dict:
    return execute(job)


def check_ray_address(address: str, timeout: float = 5.0) -> None:
    """Raise ConnectionError unless a Ray head answers at ``address`` ("auto" or HOST:PORT).

    ray.init keeps retrying an address where nothing listens; this fails in seconds
    instead. "auto" is resolved as Ray resolves it (RAY_ADDRESS, then a running instance).
    """
    import socket

    if "://" in address:  # ray:// client addresses: left to Ray
        return
    if address == "auto":
        try:
            from ray._private.services import canonicalize_bootstrap_address
        except ImportError:  # a Ray without this helper: let ray.init decide
            return
        address = canonicalize_bootstrap_address("auto")  # ConnectionError when no instance is found
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"expected HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as err:
        raise ConnectionError(f"nothing answers at {address} ({err.strerror or err})") from None


def ray_module():
    """The ray module, or a StudyError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise StudyError("--executor ray needs Ray, an optional extra: pip install 'cgpann[ray]'") from None
    return ray


def run_ray(tasks: list[Job], address: str | None, workers: int, on_done: OnDone, on_error: OnError) -> None:
    """Run the tasks as Ray tasks (one CPU each); the driver writes the files, as locally.

    ``address`` None starts a local Ray instance with ``workers`` CPUs; "auto" or
    "HOST:PORT" joins a running cluster. Every node needs this package installed.
    """
    ray = ray_module()
    hint = " (start one with `ray start --head`, or leave out --address to start a local Ray on this machine)"
    try:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            check_ray_address(address)
            ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, TimeoutError, ValueError) as err:
        where = "a local Ray instance" if address is None else f"a Ray cluster at --address {address}"
        raise StudyError(
            f"cannot connect to {where}: {str(err).strip().splitlines()[0]}{hint if address is not None else ''}"
        ) from None
    remote = ray.remote(num_cpus=1, max_retries=2)(execute)
    refs = {remote.remote(t): t for t in tasks}
    try:
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1, timeout=60)
            if not done:
                print(f"  ... {len(refs)} ray tasks pending, none finished in the last minute", file=sys.stderr)
            for ref in done:
                t = refs.pop(ref)
                try:
                    docs = ray.get(ref)
                except Exception as err:  # noqa: BLE001 - ray.exceptions.RayTaskError and friends
                    on_error(t, err)
                    continue
                on_done(t, docs)
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
    finally:
        ray.shutdown()


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------

QUICK = {"sizes": (5,), "runs": 3, "goal": 200, "max_evals": 1000}
DEFAULTS = {
    "backend": "analytic",
    "sizes": SIZES,
    "max_evals": 100_000,
    "goal": TASK.goal,
    "hidden": 5,
    "readings": False,
    "nonmarkov": False,
}
SHAPING = tuple(DEFAULTS)  # the settings that shape every cell's configuration; fixed for a study folder


def size_list(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated grid sizes, e.g. '5,10,15'."""
    try:
        sizes = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes like 5,10,15, got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"grid sizes must be positive, got {text!r}")
    return sizes


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    ap = argparse.ArgumentParser(
        prog="python -m analysis.study", description=__doc__.splitlines()[0], formatter_class=HelpFormatter
    )
    ap.add_argument(
        "--backend",
        choices=("analytic", "mujoco"),
        default=None,
        help="physics of the Table II/III/IV cells (the backend-* cells fix their own; default analytic)",
    )
    ap.add_argument("--runs", type=positive_int, default=None, help="runs per cell (default 50; --quick: 3)")
    ap.add_argument(
        "--seed", type=nonnegative_int, default=None, help="first seed; cell runs use seeds S .. S+runs-1 (default 0)"
    )
    ap.add_argument("--workers", type=positive_int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--cells", nargs="+", default=None, metavar="GLOB", help="cell ids to run, e.g. 'II-15x15-*'")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="default: results/study-<backend>; with --quick runs/study-<backend>-quick",
    )
    ap.add_argument(
        "--resume", action="store_true", help="require DIR to hold a study already (running again resumes in any case)"
    )
    ap.add_argument("--max-evals", type=positive_int, default=None, help="budget per run (default 100000)")
    ap.add_argument("--goal", type=positive_int, default=None, help=f"decisions to balance (default {TASK.goal})")
    ap.add_argument("--sizes", type=size_list, default=None, help="grid sizes of Tables II/III (default 5,10,15)")
    ap.add_argument(
        "--hidden", type=positive_int, default=None, help="hidden neurons of the weight-only baseline (default 5)"
    )
    add_model_option(ap)
    ap.add_argument(
        "--quick", action="store_true", help=f"smoke-test settings: {QUICK} (explicit options override them)"
    )
    ap.add_argument("--no-generalize", action="store_true", help="skip the 625-state test of the champions")
    ap.add_argument("--executor", choices=("local", "ray"), default="local")
    ap.add_argument("--address", default=None, help="Ray cluster: auto or HOST:PORT (default: start a local Ray)")
    ap.add_argument("--list", action="store_true", help="list the selected cells and exit")
    ap.add_argument(
        "--readings",
        action="store_const",
        const=True,
        default=None,
        help="the paper's alternative readings (printed equations, no angle limit; "
        "analysis/cells.py) instead of its cells; default --out results/study-readings "
        "(a folder keeps the kind it was made with)",
    )
    ap.add_argument(
        "--nonmarkov",
        action="store_const",
        const=True,
        default=None,
        help="the tasks without velocities (canonical-nv, gruau; every method, analytic, one MuJoCo cell per task; "
        "analysis/cells.py) instead of the paper's cells; default --out results/study-nonmarkov",
    )
    ap.add_argument("--report-only", action="store_true", help="write the report from the run files; run nothing")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument(
        "--drop-lost-runs",
        action="store_true",
        help="rebuild the report although runs its current report.json counts have no run file here "
        "(they leave the report); without it such a rebuild is refused",
    )
    return ap


def default_out(args: argparse.Namespace) -> Path:
    """The study folder when --out is not given (quick runs never land in the committed results/)."""
    backend = "readings" if args.readings else "nonmarkov" if args.nonmarkov else (args.backend or DEFAULTS["backend"])
    return Path("runs") / f"study-{backend}-quick" if args.quick else Path("results") / f"study-{backend}"


def stored_study(out: Path) -> dict | None:
    """The study.json of a study folder, or None when there is none; StudyError when it cannot be read."""
    path = out / "study.json"
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise StudyError(f"{path} cannot be read ({err}); fix or remove it") from None
    if not isinstance(doc, dict) or doc.get("format") != STUDY_FORMAT or not isinstance(doc.get("settings"), dict):
        raise StudyError(f"{path} is not a {STUDY_FORMAT} document")
    return doc


def stored_cells(stored: dict | None, cells: list[Cell]) -> list[str] | None:
    """The ids of the cells a study folder has run (a resume or report without --cells keeps to them)."""
    ids = set((stored or {}).get("cells") or {})
    chosen = [c.id for c in cells if c.id in ids]
    return chosen or None


def _option(key: str) -> str:
    return f"--{key.replace('_', '-')}"


def resolve(args: argparse.Namespace, stored: dict | None = None) -> tuple[Settings, int, int]:
    """Study settings, runs per cell and first seed: the options, else the folder's study.json, else the defaults.

    The settings that shape the cells (backend, sizes, budget, goal, baseline size, model)
    are fixed for a folder: an option or --quick that contradicts study.json is a
    StudyError. --runs and --seed may change between invocations (a resume may add runs).
    """
    q = QUICK if args.quick else {}
    saved = (stored or {}).get("settings", {})
    values, conflicts = {}, []
    for key in SHAPING:
        given = getattr(args, key)
        source = _option(key)
        if given is None and key in q:
            given, source = q[key], "--quick"
        if given is not None and key in saved:
            want = list(given) if isinstance(given, tuple) else given
            if want != saved[key]:
                conflicts.append(f"{key} {want} (from {source}) but the study was made with {saved[key]}")
        if given is not None:
            values[key] = tuple(given) if isinstance(given, list) else given
        elif key in saved:
            values[key] = tuple(saved[key]) if isinstance(saved[key], list) else saved[key]
        else:
            values[key] = DEFAULTS[key]
    if conflicts:
        raise StudyError(
            "these options contradict the settings stored in study.json: "
            + "; ".join(conflicts)
            + ". Leave them out to use the stored settings, or use another --out for other settings"
        )
    model = args.model if args.model is not None else saved_model_path(saved)
    settings = Settings(**values, model=model)
    study_kind(settings.readings, settings.nonmarkov)  # ValueError when both are asked for
    runs = args.runs or saved.get("runs") or q.get("runs", 50)
    seed = args.seed if args.seed is not None else (saved.get("seeds") or [0])[0]
    return settings, int(runs), int(seed)


def saved_model_path(saved: dict) -> str | None:
    """The model file a study was made with, when it was not the packaged one (study.json's model_path)."""
    ident = saved.get("model") or {}
    return None if ident.get("model", "").startswith("cgpann.models/") else saved.get("model_path")


def model_settings(settings: Settings, saved: dict, mujoco_cells: bool) -> dict:
    """study.json's record of the MuJoCo model: its portable name and SHA-256, and the path given (None: packaged).

    Recorded when MuJoCo cells are run; from then on the model in use must have the
    same hash (a StudyError otherwise: the folder's runs would mix two models).
    """
    from cgpann.physics.model import ModelError, model_identity, packaged_model_path

    old = saved.get("model")
    if not mujoco_cells:
        return {"model": old, "model_path": saved.get("model_path")}
    try:
        ident = model_identity(Path(settings.model) if settings.model is not None else packaged_model_path())
    except ModelError as err:
        hint = f" (the study was made with model {old.get('model')}: pass --model PATH)" if old else ""
        raise StudyError(f"{err}{hint}") from None
    if old and old.get("model_sha256") != ident["model_sha256"]:
        raise StudyError(
            f"the study was made with MuJoCo model {old.get('model')} (sha256 {str(old.get('model_sha256'))[:12]}...), "
            f"but this command uses {ident['model']} (sha256 {ident['model_sha256'][:12]}...); its runs "
            "would mix two models: pass --model with the study's file, or use another --out"
        )
    return {"model": ident, "model_path": None if settings.model is None else str(Path(settings.model).resolve())}


def fmt_time(seconds: float) -> str:
    """Seconds as '1h02m03s' text."""
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 60 * 60)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def report_scope(
    stored: dict | None, all_cells: list[Cell], cells: list[Cell], seeds: list[int]
) -> tuple[list[Cell], list[int]]:
    """The cells and seeds a folder's report covers: what study.json holds plus what this command runs.

    A partial command (``--cells X``, a smaller ``--runs``) adds runs; it never narrows the
    report or the stored settings. Only seeds beyond the stored ones (a larger ``--runs``
    or another ``--seed``) extend them.
    """
    ids = set((stored or {}).get("cells") or {}) | {c.id for c in cells}
    saved_seeds = ((stored or {}).get("settings") or {}).get("seeds") or []
    return [c for c in all_cells if c.id in ids], sorted({int(v) for v in saved_seeds} | set(seeds))


def record_invocation(
    out: Path,
    argv: list[str] | None,
    settings: Settings,
    seeds: list[int],
    cells: list[Cell],
    owners: dict[str, str],
    model: dict | None = None,
) -> tuple[dict, bool]:
    """DIR/study.json: settings, the report's seeds, its cells and their configurations, and every invocation that ran.

    ``argv`` None (``--report-only``, which runs nothing) records no invocation. The file
    is rewritten only when its content changes, in the layout it has (compact or indented).
    Returns the document and whether the file was written.
    """
    from cgpann.jsonio import update_json

    path = out / "study.json"
    doc = {}
    if path.exists():
        try:
            doc = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            doc = {}
    cell_docs = dict(doc.get("cells", {}))
    for c in cells:
        cell_docs[c.id] = {
            "group": c.group,
            "label": c.label,
            "storage": owners[c.id],
            "method": c.method,
            "paper": c.paper,
            "note": c.note,
            "config": normalized(c.config),
        }
    invocations = list(doc.get("invocations", []))
    if argv is not None:
        invocations.append(
            {
                "command": ["python", "-m", "analysis.study", *argv],
                "cwd": os.getcwd(),
                "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "host": platform.node(),
                "versions": versions(),
            }
        )
    doc = {
        "format": STUDY_FORMAT,
        "settings": {**normalized_settings(settings), "runs": len(seeds), "seeds": seeds, **(model or {})},
        "cells": cell_docs,
        "invocations": invocations,
    }
    return doc, update_json(path, doc)


def normalized_settings(s: Settings) -> dict:
    """The study settings as they read back from JSON (the model is recorded by model_settings)."""
    return {
        "backend": s.backend,
        "sizes": list(s.sizes),
        "max_evals": s.max_evals,
        "goal": s.goal,
        "hidden": s.hidden,
        "readings": s.readings,
        **({"nonmarkov": True} if s.nonmarkov else {}),  # only then: the other folders' study.json stay as they are
    }


# Errors a second attempt would repeat: a run is fixed by its seed and configuration, so
# anything the computation itself raises comes back; only infrastructure failures
# (a killed worker, a lost Ray node, memory, the disk) may pass on a retry.
RETRYABLE = (
    "BrokenProcessPool",
    "BrokenExecutor",
    "MemoryError",
    "OSError",
    "WorkerCrashedError",
    "NodeDiedError",
    "ObjectLostError",
    "OwnerDiedError",
    "RaySystemError",
    "TaskCancelledError",
    "GetTimeoutError",
    "LocalRayletDiedError",
    "OutOfMemoryError",
    "TimeoutError",
)


def retry_advice(err: BaseException) -> str:
    """'run again to retry' for failures a retry may cure; what to do instead for the others."""
    cause = getattr(err, "cause", None) or err  # ray.exceptions.RayTaskError wraps the task's own exception
    names = {k.__name__ for k in type(err).__mro__} | {k.__name__ for k in type(cause).__mro__}
    if names & set(RETRYABLE):
        return "not recorded; run again to retry"
    return "not recorded; running again repeats this error (a run is fixed by its seed): fix its cause first"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: run the missing runs, then write the report."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = build_parser()
    args = ap.parse_args(argv)
    out = args.out or default_out(args)
    if out.exists() and not out.is_dir():
        ap.error(f"--out {out} is a file, not a folder")
    try:
        stored = stored_study(out) if out.is_dir() else None
        settings, runs, first_seed = resolve(args, stored)
        all_cells = define_cells(settings)
        cells = select_cells(all_cells, args.cells or stored_cells(stored, all_cells))
    except (StudyError, ValueError) as err:
        ap.error(str(err))
    owners = storage_ids(all_cells)
    seeds = [first_seed + i for i in range(runs)]
    if args.model is not None and not any(c.config.backend == "mujoco" for c in cells):
        ap.error("--model is the MJCF file of the MuJoCo cells, and none of the selected cells runs on MuJoCo")
    if args.list:
        for c in cells:
            shared = f"  (runs shared with {owners[c.id]})" if owners[c.id] != c.id else ""
            print(f"{c.id:28s} {c.label}{shared}")
        return 0
    if args.resume and stored is None:
        ap.error(f"--resume: {out} holds no study (no study.json)")
    try:
        check_folder(out, settings.readings, settings.nonmarkov)
    except ValueError as err:
        ap.error(str(err))
    report_cells, report_seeds = report_scope(stored, all_cells, cells, seeds)
    saved = (stored or {}).get("settings", {})
    mujoco_cells = any(c.config.backend == "mujoco" for c in cells) and not args.report_only  # runs on MuJoCo
    try:  # every check that needs no folder comes before the folder is made
        model = model_settings(settings, saved, mujoco_cells)
        if mujoco_cells:
            from cgpann.physics import make_backend

            make_backend("mujoco", model=settings.model)  # a bad model is reported now, not once per run
        if args.executor == "ray" and not args.report_only:
            ray_module()
    except (StudyError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        prepare_dir(out, "study folder")
    except OutputError as err:
        ap.error(str(err))
    lock = FolderLock(out)
    try:
        lock.acquire()
    except LockHeld as err:
        print(f"error: {err}; wait for it to finish or stop it (its lock is released when it exits)", file=sys.stderr)
        return 2
    try:
        if lock.stale:
            print(
                f"note: took over the lock of a process that is gone ({describe_holder(lock.stale)})", file=sys.stderr
            )
        scope = (report_cells, report_seeds)
        return _run_study(out, argv, args, settings, runs, seeds, cells, owners, model, scope)
    finally:
        lock.release()


def _run_study(
    out: Path,
    argv: list[str],
    args: argparse.Namespace,
    settings: Settings,
    runs: int,
    seeds: list[int],
    cells: list[Cell],
    owners: dict[str, str],
    model: dict,
    scope: tuple[list[Cell], list[int]],
) -> int:
    """Main, once the folder is locked: run the missing runs, then write the report over the folder's whole scope."""
    report_cells, report_seeds = scope
    try:
        if args.report_only:
            errors: dict[str, list[dict]] = {}
            runs_found = load_finished(out, report_cells, report_seeds, owners, errors)
            lost = lost_runs(out, runs_found)
            if lost and not args.drop_lost_runs:
                raise StudyError(lost_message(out, lost))
            study, wrote = record_invocation(out, None, settings, report_seeds, report_cells, owners, model)
            return write_report(
                out, report_cells, report_seeds, owners, settings, (study, wrote), args, (runs_found, errors)
            )
        finished, todo, corrupt = scan(out, cells, seeds, owners)  # refuses mismatched run files first
        study = record_invocation(out, argv, settings, report_seeds, cells, owners, model)
    except (StudyError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for msg in corrupt:
        print(f"corrupt run file: {msg}", file=sys.stderr)

    config_of = {owners[c.id]: c.config for c in cells}
    tasks = [Job(storage, s, config_of[storage], not args.no_generalize) for storage, s in todo]
    n_done = sum(len(v) for v in finished.values())
    print(
        f"study in {out}: {len(set(owners[c.id] for c in cells))} cell folder(s) x {runs} runs; "
        f"{n_done} finished, {len(tasks)} to run on {args.executor} ({args.workers} workers); budget "
        f"{settings.max_evals} evaluations, goal {settings.goal} decisions",
        file=sys.stderr,
    )

    per_cell_total = {st: len(seeds) for st in finished}
    per_cell_done = {st: len(v) for st, v in finished.items()}
    t0 = time.perf_counter()
    session = {"done": 0, "errors": 0}

    def on_done(job: Job, docs: dict) -> None:
        store(out, job, docs)
        error_path(out, job.storage, job.seed).unlink(missing_ok=True)  # an earlier attempt's error is resolved
        session["done"] += 1
        per_cell_done[job.storage] += 1
        r = docs["run"]["result"]
        elapsed = time.perf_counter() - t0
        eta = elapsed / session["done"] * (len(tasks) - session["done"] - session["errors"])
        status = "success" if r["success"] else f"FAILED at budget (best {fitness_text(r['best_fitness'])})"
        gen = docs["run"]["generalization"]
        gtxt = f", {gen['successes']}/625 general" if gen else ""
        print(
            f"[{session['done']}/{len(tasks)}] {job.storage} seed {job.seed}: {status} after "
            f"{r['evaluations']} evals, {r['wall_time']:.1f} s{gtxt}; cell {per_cell_done[job.storage]}/"
            f"{per_cell_total[job.storage]}; elapsed {fmt_time(elapsed)}, ETA {fmt_time(eta)}",
            file=sys.stderr,
            flush=True,
        )

    def on_error(job: Job, err: BaseException) -> None:
        session["errors"] += 1
        path = error_path(out, job.storage, job.seed)
        write_json(path, error_doc(job, err))
        print(
            f"ERROR {job.storage} seed {job.seed}: {type(err).__name__}: {err} ({retry_advice(err)}); "
            f"recorded in {path}",
            file=sys.stderr,
            flush=True,
        )

    try:
        if tasks and args.executor == "ray":
            run_ray(tasks, args.address, args.workers, on_done, on_error)
        elif tasks:
            run_local(tasks, args.workers, on_done, on_error)
    except StudyError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"interrupted: {session['done']} runs finished in this session are kept in {out}; "
            f"run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    errors = f", {session['errors']} raised (recorded as seed-<S>.error.json)" if session["errors"] else ""
    print(
        f"{session['done']} runs finished in {fmt_time(time.perf_counter() - t0)}{errors}; wrote "
        f"{2 * session['done']} run and champion files under {out / 'runs'}",
        file=sys.stderr,
    )
    failed: dict[str, list[dict]] = {}
    runs_found = load_finished(out, report_cells, report_seeds, owners, failed)
    lost = lost_runs(out, runs_found)
    if lost and not args.drop_lost_runs:
        print(f"error: report not rebuilt: {lost_message(out, lost)}", file=sys.stderr)
        return 2
    if not session["done"] and not session["errors"] and not corrupt and same_runs(out, runs_found):
        print(
            f"report: {out / 'report.md'} left as it is: no new runs, and it counts every run there (this "
            f"invocation is recorded in {out / 'study.json'}; --report-only lists it)",
            file=sys.stderr,
        )
        return 0
    if args.no_figures and (out / "fig-trajectory.png").exists():
        print(
            "note: --no-figures: report.md is rebuilt without its figures (the fig-*.png files stay, from an "
            "earlier build); --report-only rebuilds them",
            file=sys.stderr,
        )
    if len(report_cells) > len(cells):
        print(f"report: over all {len(report_cells)} cells of {out} (this command ran {len(cells)})", file=sys.stderr)
    rc = write_report(out, report_cells, report_seeds, owners, settings, study, args, (runs_found, failed))
    if session["errors"]:
        print(f"{session['errors']} run(s) raised an error: exit status 1", file=sys.stderr)
    return 1 if session["errors"] else rc


def write_report(
    out: Path,
    cells: list[Cell],
    seeds: list[int],
    owners: dict[str, str],
    settings: Settings,
    study: tuple[dict, bool],
    args: argparse.Namespace,
    found: tuple[dict, dict],
) -> int:
    """Build report.md, report.json and the figures from the run files found; return the exit code."""
    from analysis.report import build_report

    runs, errors = found
    study, study_written = study
    done = build_report(out, cells, runs, owners, settings, seeds, study, figures=not args.no_figures, errors=errors)
    figures = sorted((json.loads((out / "report.json").read_text()).get("figures") or {}).values())
    print(f"report: {done['report']}", file=sys.stderr)
    (done["written"] if study_written else done["unchanged"]).append(str(out / "study.json"))
    written = ", ".join(done["written"]) or "nothing"
    same = f"; unchanged: {', '.join(done['unchanged'])}" if done["unchanged"] else ""
    print(
        f"wrote {written}" + (f" and {len(figures)} figures ({', '.join(figures)})" if figures else "") + same,
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
