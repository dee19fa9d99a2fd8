"""What ``cgpann.evolve`` logs: per finished run its progress and its champion (:class:`EvolutionLogger`)."""

from __future__ import annotations

import time
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from cgpann.genome import Genome
from cgpann.params import TASK
from cgpann.recording.layout import build_blueprint, trajectory_ranges
from cgpann.recording.progress import MAX_PROGRESS_PANELS, log_progress, log_progress_charts, nice_top
from cgpann.recording.sinks import close, send_blueprint
from cgpann.recording.style import run_color
from cgpann.recording.trajectory import log_champion
from cgpann.reporters import fitness_text


def _by_seed(label: str) -> tuple:
    """Sort key: labels ending in seed-N by N, others after them by name."""
    tail = label.rsplit("seed-", 1)[-1]
    return (0, int(tail)) if tail.isdigit() else (1, label)


class EvolutionLogger:
    """What ``evolve`` logs: per finished run its progress and its champion (trajectory, scene, network).

    Call :meth:`run_finished` from ``on_result`` (main process) and :meth:`close` at the
    end (also after an interrupt); :meth:`report` says what was written where. The
    blueprint is sent on close, and after every run too when ``live`` (streaming to a
    viewer), so new champions appear as they finish. ``path`` and ``viewer`` describe
    the sinks for the report.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        backend,
        live: bool = False,
        path: str | Path | None = None,
        viewer: str | None = None,
    ) -> None:
        self.rec, self.backend, self.live = rec, backend, live
        self.path, self.viewer = (Path(path) if path is not None else None), viewer
        self.prefixes: list[str] = []
        self.genomes: dict[str, Genome] = {}
        self.labels: dict[str, str] = {}
        self.rows: dict[str, str] = {}
        self.run_labels: list[str] = []
        self.progress: list[dict] = []
        self.ranges: dict[str, float] = {}
        self.runs = 0
        self.viewer_ok: bool | None = None
        self.seconds = 0.0  # time spent logging

    def _blueprint(self) -> rrb.Blueprint:
        return build_blueprint(
            sorted(self.prefixes, key=_by_seed),
            progress=True,
            genomes=self.genomes,
            labels=self.labels,
            runs=sorted(self.run_labels, key=_by_seed),
            task=getattr(self.backend, "task", None),
            ranges=self.ranges,
        )

    def run_finished(self, result) -> None:
        """Log one finished run (a cgpann.methods.RunResult)."""
        t0 = time.perf_counter()
        label = f"seed-{result.seed}"
        log_progress(self.rec, label, result.history, end=result.evaluations)
        self.progress.append(
            {
                "label": label,
                "history": [list(h) for h in result.history] or [[0, 0]],
                "end": int(result.evaluations),
                "success": bool(result.success),
                "color": run_color(label),
            }
        )
        self.progress.sort(key=lambda r: _by_seed(r["label"]))
        task = getattr(self.backend, "task", None)
        damping = getattr(task, "fitness", "steps") == "damping"
        if damping:  # a score, not decisions: the axis tops at the best score drawn, success is the test's
            top = nice_top(max(h[1] for r in self.progress for h in r["history"]))
            title = "parent fitness (damping score 0.1 f1 + 0.9 f2)"
        else:
            top, title = getattr(task, "goal", None) or TASK.goal, None
        log_progress_charts(
            self.rec, self.progress, top, one_chart=len(self.progress) > MAX_PROGRESS_PANELS, y_title=title
        )
        best = fitness_text(result.best_fitness)
        status = "success" if result.success else f"failed, best {best}"
        self.rows[label] = f"| {label} | {status} | {result.evaluations} | {best} |"
        self.run_labels.append(label)
        text = [
            "### Runs finished",
            "",
            "| run | result | evaluations | best fitness |",
            "|---|---|---|---|",
            *(self.rows[k] for k in sorted(self.rows, key=_by_seed)),
            "",
            (
                "Charts: the parent's damping score (0.1 f1 + 0.9 f2) from the evaluation that found it until "
                "the next improvement, every run on the same axes; green dot: a candidate passed the success "
                "test (100,000 decisions, then at least 200 of the 625 starts), red: the run stopped at --max-evals."
                if damping
                else "Charts: the parent's fitness (decisions balanced) from the evaluation that found "
                "it until the next improvement, every run on the same axes; green dot: the goal reached, "
                "red: the run stopped at --max-evals."
            ),
        ]
        self.rec.log(
            "progress_summary", rr.TextDocument("\n".join(text), media_type=rr.MediaType.MARKDOWN), static=True
        )
        if result.champion is not None:
            prefix = f"champions/{label}"
            states, _ = log_champion(self.rec, prefix, result.champion, self.backend, label=label, ranges=self.ranges)
            self.ranges.update(trajectory_ranges(prefix, states))
            self.prefixes.append(prefix)
            self.genomes[prefix] = result.champion
            self.labels[prefix] = f"{label}: {status}, {result.evaluations} evaluations"
        self.runs += 1
        if self.live:
            send_blueprint(self.rec, self._blueprint())
        self.seconds += time.perf_counter() - t0

    def close(self) -> bool:
        """Send the final layout and close the recording (False: a viewer was unreachable)."""
        t0 = time.perf_counter()
        if self.prefixes:
            send_blueprint(self.rec, self._blueprint())
        self.viewer_ok = close(self.rec)
        self.seconds += time.perf_counter() - t0
        return self.viewer_ok

    def report(self) -> str:
        """One line saying what was logged where (after close)."""
        runs = f"{self.runs} run{'' if self.runs == 1 else 's'}"
        where = []
        if self.path is not None:
            where.append(str(self.path))
        if self.viewer is not None and self.viewer_ok is not False:
            where.append(self.viewer)
        lost = f"{self.viewer} could not be reached, nothing was shown there; " if self.viewer_ok is False else ""
        if not where:
            return f"rerun: {lost}nothing was logged"
        tail = f"; open it with: rerun {self.path}" if self.path is not None else ""
        return f"rerun: {lost}logged {runs} to {' and '.join(where)} in {self.seconds:.2f} s{tail}"
