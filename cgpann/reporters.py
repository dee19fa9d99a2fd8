"""What ``cgpann.evolve`` reports while its runs go: console progress, the run's files, generalization, Rerun.

Every reporter follows one small protocol (:class:`Reporter`, modelled on neat-python's
reporters): :meth:`~Reporter.start` before the first run, :meth:`~Reporter.progress`
while a run goes, :meth:`~Reporter.run_done` or :meth:`~Reporter.run_failed` as each run
ends (in this process, in the order they finish), and :meth:`~Reporter.close` at the
end or after an interrupt, returning the files it wrote. :class:`ReporterSet` tells its
reporters of each event in their order, records the runs in the :class:`Batch` they
share, and closes them in reverse order (the Rerun recording first, the run's files
last, so the last lines say where the run is).

A new kind of output is one more reporter in the list :func:`cgpann.evolve.main` builds.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from cgpann.jsonio import write_json
from cgpann.provenance import versions
from cgpann.stats import summarize

if TYPE_CHECKING:
    from cgpann.methods import RunResult

STAGING = ".overwrite-new"  # --overwrite writes the new run here; the old one is replaced only once it is complete


@dataclass
class Batch:
    """The runs of one evolve invocation: the seeds asked for, the runs kept from an earlier one, those done now.

    ``out`` is the --out folder; ``target`` where the new runs are written (``out``, or
    its staging folder under --overwrite). ``old_summary`` is the summary.json a
    --resume continues (its wall time and generalization are carried on).
    """

    config: Any
    seeds: list[int]
    out: Path
    target: Path
    kept: list[dict] = field(default_factory=list)
    old_summary: dict = field(default_factory=dict)
    results: list[RunResult] = field(default_factory=list)
    failed: dict[int, dict] = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)

    @property
    def todo(self) -> list[int]:
        """The seeds still to run (those not kept)."""
        done = {r["seed"] for r in self.kept}
        return [s for s in self.seeds if s not in done]

    @property
    def finished(self) -> int:
        """Runs finished so far, kept ones included."""
        return len(self.kept) + len(self.results)

    def wall_time(self) -> float:
        """Seconds spent on this run folder: the earlier invocations' (--resume) and this one's so far."""
        return float(self.old_summary.get("wall_time") or 0.0) + time.perf_counter() - self.started


class Reporter(Protocol):
    """What evolve tells each of its outputs."""

    def start(self, batch: Batch) -> None:
        """Called once before the first run."""

    def progress(self, seed: int, evaluations: int, best: float) -> None:
        """A running run's count of evaluations and best fitness so far."""

    def run_done(self, result: RunResult) -> None:
        """A run finished (already recorded in the batch)."""

    def run_failed(self, seed: int, failure: dict) -> None:
        """A run raised; ``failure`` is its record in summary.json (seed, error, traceback)."""

    def close(self, interrupted: bool) -> list[Path]:
        """Finish (also after an interrupt) and return the files written."""


class BaseReporter:
    """A reporter that ignores every event; subclasses override the ones they use."""

    batch: Batch

    def start(self, batch: Batch) -> None:
        """Keep the batch."""
        self.batch = batch

    def progress(self, seed: int, evaluations: int, best: float) -> None:
        """Ignore progress."""

    def run_done(self, result: RunResult) -> None:
        """Ignore a finished run."""

    def run_failed(self, seed: int, failure: dict) -> None:
        """Ignore a failed run."""

    def close(self, interrupted: bool) -> list[Path]:
        """Nothing to close."""
        return []


def failure_record(seed: int, err: BaseException) -> dict:
    """A run's error as summary.json lists it: seed, error, and the worker's traceback when there is one."""
    remote = getattr(err.__cause__, "tb", None)  # the worker's traceback (concurrent.futures)
    return {
        "seed": seed,
        "error": f"{type(err).__name__}: {err}",
        "traceback": remote or "".join(traceback.format_exception(type(err), err, err.__traceback__)),
    }


class ReporterSet:
    """The reporters of one batch: each event goes to every reporter in order; closing goes in reverse order."""

    def __init__(self, reporters: list[Reporter]) -> None:
        self.reporters = reporters

    def start(self, batch: Batch) -> None:
        """Start every reporter."""
        self.batch = batch
        for r in self.reporters:
            r.start(batch)

    def progress(self, seed: int, evaluations: int, best: float) -> None:
        """Pass a running run's progress on."""
        for r in self.reporters:
            r.progress(seed, evaluations, best)

    def run_done(self, result: RunResult) -> None:
        """Record a finished run in the batch and pass it on."""
        self.batch.results.append(result)
        for r in self.reporters:
            r.run_done(result)

    def run_failed(self, seed: int, err: BaseException) -> None:
        """Record a run that raised in the batch and pass it on."""
        failure = self.batch.failed[seed] = failure_record(seed, err)
        for r in self.reporters:
            r.run_failed(seed, failure)

    def close(self, interrupted: bool = False) -> list[Path]:
        """Close every reporter, the last one first; the files they wrote."""
        return [p for r in reversed(self.reporters) for p in r.close(interrupted)]


class Generalization(BaseReporter):
    """Runs the 625-state generalization test on every champion and records it in the champion's metadata."""

    def __init__(self, backend) -> None:
        self.backend = backend

    def run_done(self, result: RunResult) -> None:
        """Test the champion (before the run's files are written)."""
        from cgpann.generalize import generalization

        result.champion.meta["generalization"] = generalization(result.champion, self.backend)


class Console(BaseReporter):
    """The progress lines on stderr: the batch, the running runs every 5 s, each run as it ends."""

    def __init__(self, describe: str, every: float = 5.0) -> None:
        self.describe, self.every = describe, every
        self.live: dict[int, tuple[int, float]] = {}
        self.last_print = 0.0

    def start(self, batch: Batch) -> None:
        """Say what is evolved."""
        self.batch = batch
        print(f"evolving {len(batch.todo)} runs of {self.describe}", file=sys.stderr)

    def progress(self, seed: int, evaluations: int, best: float) -> None:
        """Every ``every`` seconds, one line of every running run's evaluations and best fitness."""
        self.live[seed] = (evaluations, best)
        if time.perf_counter() - self.last_print > self.every:
            self.last_print = time.perf_counter()
            running = ", ".join(
                f"seed {s}: {e} evals, best {fitness_text(b)}" for s, (e, b) in sorted(self.live.items())
            )
            print(f"  [{self.batch.finished}/{len(self.batch.seeds)} done] {running}", file=sys.stderr, flush=True)

    def run_done(self, r: RunResult) -> None:
        """One line: the run's outcome, evaluations, time and generalization."""
        self.live.pop(r.seed, None)
        gen = r.champion.meta.get("generalization")
        gtxt = f", generalizes to {gen['successes']}/625" if gen else ""
        status = "success" if r.success else f"FAILED (best {fitness_text(r.best_fitness)})"
        tests = ""
        if r.test_episodes is not None:  # the damping fitness: its success tests, not counted as evaluations
            tests = f" + {r.test_episodes} success-test episodes ({r.candidates_tested} candidates tested)"
        print(
            f"[{self.batch.finished}/{len(self.batch.seeds)}] seed {r.seed}: {status} after {r.evaluations} "
            f"evaluations ({r.evaluations_performed} simulated){tests}, {r.wall_time:.1f} s{gtxt}",
            file=sys.stderr,
            flush=True,
        )

    def run_failed(self, seed: int, failure: dict) -> None:
        """One line: the run's error and what becomes of it."""
        self.live.pop(seed, None)
        print(
            f"[{self.batch.finished}/{len(self.batch.seeds)}] seed {seed}: RAISED {failure['error']} (recorded "
            "in summary.json as failed; a run is fixed by its seed, so --resume repeats it until its cause is "
            "fixed)",
            file=sys.stderr,
            flush=True,
        )


def fitness_text(b: float) -> str:
    """A best fitness for a progress line: whole decisions as an integer, a damping score to 4 digits."""
    return f"{b:.0f}" if float(b).is_integer() else f"{b:.4g}"


def with_tests_stats(runs: list[dict]) -> dict:
    """``stats_with_tests`` (evaluations plus success-test episodes) for damping-fitness runs; empty otherwise."""
    if not runs or not all("evaluations_with_tests" in r for r in runs):
        return {}
    return {"stats_with_tests": summarize([r["evaluations_with_tests"] for r in runs], [r["success"] for r in runs])}


def summary_doc(
    config,
    seeds: list[int],
    results: list[RunResult],
    wall: float,
    kept: list[dict] | None = None,
    failed: dict[int, dict] | None = None,
    **extra,
) -> dict:
    """The summary.json document for a batch of runs: finished runs (``kept`` from an earlier invocation) and failures."""
    runs = sorted([*(kept or []), *(r.as_dict() for r in results)], key=lambda r: r["seed"])
    failed = failed or {}
    return {
        "config": config.as_dict(),
        "seeds": seeds,
        "completed": len(runs),
        "failed": len(failed),  # runs that raised: no result, listed in "errors", not counted in the stats
        "stats": summarize([r["evaluations"] for r in runs], [r["success"] for r in runs]),
        "stats_performed": summarize([r["evaluations_performed"] for r in runs], [r["success"] for r in runs]),
        **with_tests_stats(runs),
        "runs": runs,
        "errors": [failed[s] for s in sorted(failed)],
        "wall_time": wall,
        "versions": versions(),
        "command": sys.argv,
        **extra,
    }


def old_run_files(out: Path) -> list[Path]:
    """The files of the run a folder holds: its summary.json and champions."""
    return [p for p in (out / "summary.json",) if p.is_file()] + sorted((out / "champions").glob("seed-*.json"))


def replace_run(out: Path, staged: Path) -> None:
    """Replace the run in ``out`` by the complete run in ``staged`` (its summary moved in last)."""
    for p in old_run_files(out):
        p.unlink()
    for p in sorted((staged / "champions").glob("seed-*.json")):
        os.replace(p, out / "champions" / p.name)
    os.replace(staged / "summary.json", out / "summary.json")
    shutil.rmtree(staged, ignore_errors=True)


def mean_generalization(old_summary: dict, results: list[RunResult], runs: list[dict]) -> dict | None:
    """summary.json's ``generalization``: per finished run (kept ones from ``old_summary``) its 625-state successes."""
    per_seed = {int(k): v for k, v in ((old_summary.get("generalization") or {}).get("per_seed") or {}).items()}
    per_seed.update({r.seed: r.champion.meta["generalization"]["successes"] for r in results})
    per_seed = {s: per_seed[s] for s in sorted(per_seed) if s in {r["seed"] for r in runs}}
    return {"mean": sum(per_seed.values()) / len(per_seed), "per_seed": per_seed} if per_seed else None


class RunFiles(BaseReporter):
    """The run's files: a champion file per finished run and summary.json, rewritten after every run.

    On close the final summary is written (with the mean generalization when
    ``generalize``), a staged --overwrite run replaces the old one, and the closing lines
    say what was written where (the stats on stdout, the rest on stderr).
    """

    def __init__(self, generalize: bool = False) -> None:
        self.generalize = generalize

    def summary(self, interrupted: bool) -> dict:
        """The summary.json document as the batch stands."""
        b = self.batch
        return summary_doc(
            b.config,
            b.seeds,
            b.results,
            b.wall_time(),
            b.kept,
            b.failed,
            interrupted=interrupted,
            generalize=self.generalize,
        )

    def run_done(self, result: RunResult) -> None:
        """Write the champion and the summary."""
        result.champion.save(self.batch.target / "champions" / f"seed-{result.seed}.json")
        write_json(self.batch.target / "summary.json", self.summary(False))

    def run_failed(self, seed: int, failure: dict) -> None:
        """Write the summary (it lists the failure)."""
        write_json(self.batch.target / "summary.json", self.summary(False))

    def close(self, interrupted: bool) -> list[Path]:
        """Write the final summary, move a staged run into place, and say so."""
        b = self.batch
        out, target, n = b.out, b.target, len(b.results)
        champions = [target / "champions" / f"seed-{r.seed}.json" for r in b.results]
        if interrupted:
            write_json(target / "summary.json", self.summary(True))
            where = (
                f"; the run {out} held is untouched, the new runs stay in {target} (a new --overwrite discards them)"
                if target != out
                else "; finish it with the same command and --resume"
            )
            print(
                f"interrupted: {b.finished} finished runs kept in {target}; wrote {target / 'summary.json'} and "
                f"{n} champion file(s) in {target / 'champions'}{where}",
                file=sys.stderr,
            )
            return [target / "summary.json", *champions]
        doc = self.summary(False)
        if self.generalize and (gen := mean_generalization(b.old_summary, b.results, doc["runs"])):
            doc["generalization"] = gen
        write_json(target / "summary.json", doc)
        if target != out:
            replace_run(out, target)
            print(f"replaced the run {out} held by the new one (written first in {target})", file=sys.stderr)
        st = doc["stats"]
        outcome, tests = "reached the goal", ""
        if "stats_with_tests" in doc:  # the damping fitness
            sw = doc["stats_with_tests"]
            outcome, tests = "passed the success test", f"; with the test episodes mean {sw['mean']:.1f}"
        if st["runs"]:
            print(
                f"done in {doc['wall_time']:.1f} s: {st['successes']}/{st['runs']} runs {outcome}; evaluations "
                f"mean {st['mean']:.1f}, median {st['median']:.1f}, std {st['std']:.1f}{tests}  ->  {out / 'summary.json'}"
            )
        print(f"wrote {out / 'summary.json'} and {n} champion file(s) in {out / 'champions'}", file=sys.stderr)
        if b.failed:
            print(
                f"{len(b.failed)} of {len(b.seeds)} runs raised an error (seeds {', '.join(map(str, sorted(b.failed)))}; "
                "summary.json lists them under errors): exit status 1",
                file=sys.stderr,
            )
        return [out / "summary.json", *(out / "champions" / p.name for p in champions)]


class Rerun(BaseReporter):
    """The Rerun recording (file, spawned or connected viewer): each finished run's progress and champion."""

    def __init__(self, logger) -> None:
        self.logger = logger

    @classmethod
    def open(cls, path: Path | None, spawn: bool, connect: str | None, backend) -> Rerun | None:
        """The recording the options ask for, or None; a viewer that cannot start or be reached is skipped with a warning.

        The file is written under a temporary name and renamed to ``path`` when the recording closes.
        """
        from cgpann.recording import EvolutionLogger, ViewerUnavailable, open_recording

        while path is not None or spawn or connect is not None:
            try:
                rec = open_recording(path, spawn=spawn, connect=connect, app_id="cgpann-evolve")
                viewer = (
                    f"the viewer at {connect}" if connect is not None else ("the spawned viewer" if spawn else None)
                )
                return cls(EvolutionLogger(rec, backend, live=viewer is not None, path=path, viewer=viewer))
            except ViewerUnavailable as err:  # drop the live viewer, keep any file
                print(f"warning: {err}; evolving without that viewer", file=sys.stderr)
                spawn, connect = (False, connect) if err.sink == "spawn" else (spawn, None)
            except OSError as err:
                print(f"warning: cannot write the Rerun recording {path}: {err}; evolving without it", file=sys.stderr)
                return None
        return None

    def run_done(self, result: RunResult) -> None:
        """Log the run's progress and champion."""
        self.logger.run_finished(result)

    def close(self, interrupted: bool) -> list[Path]:
        """Close the recording and say what was logged where."""
        self.logger.close()
        print(self.logger.report(), file=sys.stderr)
        return [] if self.logger.path is None else [self.logger.path]
