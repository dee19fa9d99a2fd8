"""The study report: statistics per cell, its sections in report order, report.md and report.json.

``build_report`` reads nothing but the run documents it is given (see analysis/study.py)
and writes ``report.md``, ``report.json`` and ``fig-*.png`` into the study folder. The
report is a sequence of sections, each a function of the study's ``ReportData`` that
returns its Markdown lines (and draws its figures): the ones here, Table IV on equal
terms (analysis/report_table4.py) and the readings (analysis/report_readings.py).
Tables and numbers are written by analysis/markdown.py, figures by analysis/figures.py;
the paper's figures come from analysis/paper.py.
Every statistic counts a failed run at its budget (what the run spent); the
"successful" columns use only the runs that reached the goal.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analysis.figures import (
    evaluations_figure,
    generalization_bars,
    generalization_figure,
    pick_trajectory_champion,
    trajectory_figure,
)
from analysis.markdown import EVAL_HEADER, blank_after_tables, eval_cells, eval_ratio, num, ratio, table
from analysis.paper import LITERATURE_TABLE_IV, PAPER_GENERALIZATION, PAPER_GENERALIZATION_CHAMPIONS, PASS_MARK
from analysis.report_nonmarkov import nonmarkov_section
from analysis.report_readings import readings_section
from analysis.report_table4 import table4_section
from cgpann.jsonio import update_json, update_text
from cgpann.methods.dense import shape_text
from cgpann.params import TASK
from cgpann.stats import bootstrap_ci, fisher_exact, permutation_test_means, summarize

# ---------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------


def cell_stats(docs: list[dict]) -> dict:
    """Evaluation statistics, 95% bootstrap CIs and generalization figures of one cell's runs."""
    evals = [int(d["result"]["evaluations"]) for d in docs]
    ok = [bool(d["result"]["success"]) for d in docs]
    st = summarize(evals, ok) if docs else {"runs": 0, "successes": 0, "success_rate": None}
    succ_evals = [e for e, s in zip(evals, ok, strict=True) if s]
    st["ci95"] = bootstrap_ci(evals) if evals else None
    st["ci95_successful"] = bootstrap_ci(succ_evals) if succ_evals else None
    st["evaluations_performed_mean"] = (
        float(np.mean([d["result"]["evaluations_performed"] for d in docs])) if docs else None
    )
    st["wall_time_mean"] = float(np.mean([d["result"]["wall_time"] for d in docs])) if docs else None
    st["wall_time_total"] = float(np.sum([d["result"]["wall_time"] for d in docs])) if docs else 0.0
    gen = [(d["generalization"]["successes"], bool(d["result"]["success"])) for d in docs if d.get("generalization")]
    st["generalization"] = generalization_stats(gen)
    return st


def generalization_stats(pairs: list[tuple[int, bool]]) -> dict | None:
    """Successes out of 625 over all champions and over those that reached the goal."""
    if not pairs:
        return None
    allv = np.array([g for g, _ in pairs], dtype=float)
    succ = np.array([g for g, s in pairs if s], dtype=float)

    def block(v: np.ndarray) -> dict:
        if len(v) == 0:
            return {"n": 0, "mean": None, "median": None, "min": None, "max": None, "passing": 0}
        return {
            "n": int(len(v)),
            "mean": float(v.mean()),
            "median": float(np.median(v)),
            "min": float(v.min()),
            "max": float(v.max()),
            "passing": int(np.sum(v >= PASS_MARK)),
        }

    return {"all": block(allv), "successful": block(succ)}


# ---------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------


def previous_loop_comparison(
    out: Path, cells: list, runs: dict, owners: dict, budget: int, seeds: list[int]
) -> dict | None:
    """Per run folder: this study's runs against ``previous-loop.json`` (the same cells made by the Python loop).

    Only the previous runs of this study's seeds count. A folder whose runs serve another cell
    (Table IV's T4-paper-* cells keep theirs as IV-*) is compared under the folder's name.

    Success counts: two-sided Fisher exact test; mean evaluations (failures at the budget):
    two-sided permutation test (20,000 permutations, seed 0). None when there is no file.
    """
    path = out / "previous-loop.json"
    if not path.exists():
        return None
    doc = json.loads(path.read_text())
    prev = doc["cells"]
    rows = []
    for c in cells:
        storage = owners[c.id]  # a run folder is compared once, under its own name, whichever cell it serves
        if any(r["cell"] == storage for r in rows) or storage not in prev or not runs.get(c.id):
            continue
        kept = [r for seed, r in prev[storage]["per_run"].items() if int(seed) in set(seeds)]
        if not kept:
            continue
        old = [min(int(r["evaluations"]), budget) for r in kept]
        old_ok = sum(bool(r["success"]) for r in kept)
        new = [int(d["result"]["evaluations"]) for d in runs[c.id]]
        new_ok = sum(bool(d["result"]["success"]) for d in runs[c.id])
        rows.append(
            {
                "cell": storage,
                "previous_runs": len(old),
                "previous_successes": old_ok,
                "previous_mean": float(np.mean(old)),
                "runs": len(new),
                "successes": new_ok,
                "mean": float(np.mean(new)),
                "p_successes": fisher_exact(old_ok, len(old), new_ok, len(new)),
                "p_mean": permutation_test_means(old, new),
            }
        )
    if not rows:
        return None
    return {
        "source": doc.get("source_commit"),
        "rows": rows,
        "cells": len(rows),
        "p_successes_below_0.05": sum(r["p_successes"] < 0.05 for r in rows),
        "p_mean_below_0.05": sum(r["p_mean"] < 0.05 for r in rows),
    }


@dataclass
class ReportData:
    """What every section of the study report reads: the folder, its cells and runs, their statistics.

    ``fig_files`` (figure key -> file name) is filled by the sections in report order as they
    draw; report.json lists it in that order.
    """

    out: Path
    cells: list
    runs: dict
    owners: dict
    settings: Any
    seeds: list[int]
    study: dict
    figures: bool
    errors: dict
    stats: dict
    fig_files: dict[str, str] = field(default_factory=dict)

    @property
    def planned(self) -> int:
        """Runs planned per cell (one per seed)."""
        return len(self.seeds)

    @property
    def budget(self) -> int:
        """The evaluation budget of every run."""
        return self.settings.max_evals

    @property
    def big(self) -> int:
        """The largest grid size of the study."""
        return max(self.settings.sizes)

    @property
    def headline(self) -> str:
        """The id of the paper's headline cell (largest grid, rate 0.1, 4 outputs, zero start)."""
        return f"II-{self.big}x{self.big}-r0.1-o4"

    def group(self, name: str) -> list:
        """The cells of one group ("II", "III", "IV", "backend", ...), in report order."""
        return [c for c in self.cells if c.group == name]


def report_data(
    out: Path,
    cells: list,
    runs: dict,
    owners: dict,
    settings,
    seeds: list[int],
    study: dict,
    figures: bool = True,
    errors: dict | None = None,
) -> ReportData:
    """The report's input with every cell's statistics (runs that raised counted apart as ``raised``)."""
    errors = errors or {}
    stats = {c.id: cell_stats(runs.get(c.id, [])) for c in cells}
    for c in cells:
        if errors.get(c.id):
            stats[c.id]["raised"] = len(errors[c.id])
    return ReportData(out, cells, runs, owners, settings, seeds, study, figures, errors, stats)


def build_report(
    out: Path,
    cells: list,
    runs: dict,
    owners: dict,
    settings,
    seeds: list[int],
    study: dict,
    figures: bool = True,
    errors: dict | None = None,
) -> dict:
    """Write report.md and report.json (each only when its content changed) and the figures.

    ``errors``: cell id -> the error documents of runs that raised (no run file), listed
    in the report and never counted. Returns {"report": report.md path, "written": [...],
    "unchanged": [...]} (paths of report.md and report.json).
    """
    r = report_data(out, cells, runs, owners, settings, seeds, study, figures, errors)
    md = header_section(r) + reading_guide_section(r) + paper_tables_section(r) + literature_section(r)
    md += table4_section(cells, r.stats, runs, r.planned, r.budget, out, figures, r.fig_files, owners)
    md += backend_section(r)
    md += nonmarkov_section(out, cells, r.stats, runs, owners, r.planned, r.budget)
    readings = readings_section(out, cells, runs, r.stats, settings, r.planned, figures)
    md += readings["markdown"]
    r.fig_files.update(readings["figures"])
    md += generalization_section(r)
    previous = previous_loop_comparison(out, cells, runs, owners, r.budget, seeds)
    md += previous_loop_section(previous)
    trajectory = trajectory_of_champion(r)
    md += trajectory_section(r, trajectory) + configuration_section(r)
    return write_report_files(out, md, report_json(r, trajectory, readings["json"], previous))


def header_section(r: ReportData) -> list[str]:
    """Title, source folder, a warning when the settings are not the paper's, and the runs that raised."""
    out, cells, runs, owners, settings, planned, errors = (
        r.out,
        r.cells,
        r.runs,
        r.owners,
        r.settings,
        r.planned,
        r.errors,
    )
    md: list[str] = []
    if settings.nonmarkov:
        md.append("# CGPANN double-pole study: the tasks without velocities, every method, on our physics\n")
    else:
        md.append("# CGPANN double-pole study: the paper's experiments on our physics\n")
    n_files = len({(owners[c], d["seed"]) for c, v in runs.items() for d in v})
    md.append(f"Generated {time.strftime('%Y-%m-%d %H:%M:%S %z')} from {n_files} run files in `{out}/runs/`.\n")
    if settings.goal != TASK.goal or tuple(settings.sizes) != (5, 10, 15) or planned != 50:
        md.append(
            f"**These are not the paper's settings** (goal {settings.goal:,}, grid sizes "
            f"{', '.join(map(str, settings.sizes))}, {planned} runs per cell; the paper: goal 100,000, sizes "
            "5, 10, 15, 50 runs), so the ratios to the paper's figures are not a comparison.\n"
        )
    raised = [(c.id, e) for c in cells for e in errors.get(c.id, [])]
    if raised:
        md.append(
            f"**{len(raised)} run(s) raised an error** and have no result: they are not counted in any "
            "figure (their cells show fewer runs). A run is fixed by its seed; running the study again "
            "retries them.\n"
        )
        md.append(
            table(
                ["cell", "seed", "error"],
                [[cid, str(e.get("seed")), str(e.get("error")).replace("|", "\\|")] for cid, e in raised],
            )
        )
        md.append("")
    return md


def reading_guide_section(r: ReportData) -> list[str]:
    """How to read the figures: goal, budget, failures at the budget, CI, counting, seeds."""
    settings, budget, planned, seeds = r.settings, r.budget, r.planned, r.seeds
    md: list[str] = []
    md.append("## How to read the figures\n")
    md.append(
        f"- Goal: balance {settings.goal:,} decisions (0.02 s each). Budget: {budget:,} genotype evaluations per run.\n"
        f"- **A run that reaches the budget is a failure and counts at the budget** in mean, median, std and CI "
        "(so, when any run failed, our mean is a lower bound on what the method would need). The "
        "'(successful)' columns use only the runs that reached the goal.\n"
        "- 95% CI: percentile bootstrap of the mean (10,000 resamples, cgpann.stats.bootstrap_ci).\n"
        "- Evaluations are counted as the paper counts them: every genotype asked for, the 5 initial ones "
        "included, up to the first that reaches the goal.\n"
        "- Ratio: our mean / the paper's mean.\n"
        f"- Runs per cell: {planned} (seeds {seeds[0]}..{seeds[-1]}; the same seeds in every cell, so a random-start "
        "cell draws the same start states as every other random-start cell).\n"
    )
    return md


def paper_tables_section(r: ReportData) -> list[str]:
    """Tables II (zero start) and III (random start): every cell beside the paper's figure."""
    out, runs, stats, planned, budget, figures, fig_files = (
        r.out,
        r.runs,
        r.stats,
        r.planned,
        r.budget,
        r.figures,
        r.fig_files,
    )
    groups = {g: r.group(g) for g in ("II", "III")}
    md: list[str] = []
    for group, title, note in (
        ("II", "Table II: zero start", "Start state all zero."),
        (
            "III",
            "Table III: random start",
            "theta1, theta2 uniform in (-0.6, 0.6) rad, x in (-2.4, 2.4) m, velocities 0; drawn once per run "
            "(the same start for every evaluation of that run). 5x5 / 0.1 / 4 outputs is not legible in the paper; "
            '5x5 / 0.2 / 4 outputs is printed "12.1", which we read as 121.',
        ),
    ):
        if not groups[group]:
            continue
        md.append(f"## {title}\n\n{note}\n")
        rows = [
            [
                c.id,
                *eval_cells(stats[c.id], planned),
                num(c.paper) + ("*" if c.note else ""),
                eval_ratio(stats[c.id], c.paper),
            ]
            for c in groups[group]
        ]
        md.append(table([*EVAL_HEADER, "paper", "ours/paper"], rows))
        notes = [f"{c.id}: {c.note}" for c in groups[group] if c.note]
        if notes:
            md.append("\n" + "\n".join(f"\\* {n}" for n in notes))
        if figures:
            name = f"fig-table{group.lower()}.png"
            evaluations_figure(out / name, title, groups[group], runs, budget)
            fig_files[group] = name
            md.append(f"\n![{title}]({name})\n")
    return md


def literature_section(r: ReportData) -> list[str]:
    """Table IV from the canonical start: the published figures, then our CGPANN and two baselines."""
    out, runs, stats, planned, budget, figures, fig_files = (
        r.out,
        r.runs,
        r.stats,
        r.planned,
        r.budget,
        r.figures,
        r.fig_files,
    )
    cells = r.group("IV")
    if not cells:
        return []
    md: list[str] = []
    md.append("## Table IV: against the literature and two baselines, canonical start\n")
    md.append(
        "Canonical start: long pole at 0.07 rad, everything else 0. The published figures were measured "
        "on the canonical benchmark with a continuous force; the paper's CGPANN "
        f"{LITERATURE_TABLE_IV['CGPANN']} is its own zero-start "
        "15x15 cell with a bang-bang force. Our three rows share physics, start state, goal and budget: "
        "CGPANN; random search over the same genotype (fresh random genotypes until one reaches the goal, "
        "every one counted); and the (1+4)-ES mutating only the weights of a fixed fully connected network "
        "(cgpann/baselines.py).\n"
    )
    rows = [[f"{name} (published)", "", "", num(v), "", "", "", "", "", ""] for name, v in LITERATURE_TABLE_IV.items()]
    for c in cells:
        rows.append(
            [
                f"{c.id}: {c.label}",
                *eval_cells(stats[c.id], planned)[:7],
                num(c.paper),
                eval_ratio(stats[c.id], c.paper),
            ]
        )
    md.append(
        table(
            [
                "method",
                "runs",
                "success",
                "mean",
                "median",
                "std",
                "95% CI of mean",
                "mean (successful)",
                "published",
                "ours/published",
            ],
            rows,
        )
    )
    if figures:
        name = "fig-tableiv.png"
        evaluations_figure(out / name, "Table IV: canonical start", cells, runs, budget, lines=LITERATURE_TABLE_IV)
        fig_files["IV"] = name
        md.append(f"\n![Table IV]({name})\n")
    return md


def backend_section(r: ReportData) -> list[str]:
    """The backend effect: one cell on MuJoCo RK4, analytic Euler and analytic RK4."""
    out, runs, owners, stats, planned, budget, big, figures, fig_files = (
        r.out,
        r.runs,
        r.owners,
        r.stats,
        r.planned,
        r.budget,
        r.big,
        r.figures,
        r.fig_files,
    )
    cells = r.group("backend")
    if not cells:
        return []
    md: list[str] = []
    md.append("## Backend effect\n")
    md.append(
        f"The same cell ({big}x{big}, rate 0.1, 4 outputs, zero start) on MuJoCo RK4, on the analytic "
        "equations with the paper's explicit Euler (one 0.02 s step per decision), and on the analytic "
        "equations with RK4 (two 0.01 s steps per decision, the benchmark's integrator). Cells with the "
        "same configuration as a Table II cell reuse its runs.\n"
    )
    ref = stats.get("backend-analytic-rk4", {}).get("mean")
    rows = []
    for c in cells:
        st = stats[c.id]
        g = (st["generalization"] or {}).get("successful", {})
        shared = f" (runs of {owners[c.id]})" if owners[c.id] != c.id else ""
        rows.append([c.id + shared, *eval_cells(st, planned)[:7], num(g.get("mean")), ratio(st.get("mean"), ref)])
    md.append(
        table(
            [*EVAL_HEADER[:8], "generalization (mean of 625)", "mean / analytic-rk4 mean"],
            rows,
        )
    )
    if figures:
        name = "fig-backend.png"
        evaluations_figure(out / name, "Backend effect", cells, runs, budget)
        fig_files["backend"] = name
        md.append(f"\n![Backend effect]({name})\n")
    return md


def generalization_section(r: ReportData) -> list[str]:
    """Generalization (paper Section VIII, Fig. 10): every cell's champions on the 625 start states."""
    out, cells, runs, stats, headline, figures, fig_files = (
        r.out,
        r.cells,
        r.runs,
        r.stats,
        r.headline,
        r.figures,
        r.fig_files,
    )
    gen_cells = [c for c in cells if stats[c.id]["generalization"] and c.group != "readings"]
    if not gen_cells:
        return []
    md: list[str] = []
    md.append("## Generalization (paper Section VIII, Fig. 10)\n")
    md.append(
        f"Every champion is tested on Gruau's 625 start states for 1,000 decisions on the physics it "
        f"was evolved on. The paper reports a mean of {PAPER_GENERALIZATION} over "
        f"{PAPER_GENERALIZATION_CHAMPIONS} champions; the "
        f"classic pass mark is {PASS_MARK}. 'Successful' = champions of runs that reached the goal (the "
        "paper tested evolved solutions); 'all' includes the best genotype of failed runs.\n"
    )
    rows = []
    for c in gen_cells:
        g = stats[c.id]["generalization"]
        s, a = g["successful"], g["all"]
        rows.append(
            [
                c.id,
                str(s["n"]),
                num(s["mean"]),
                num(s["median"]),
                f"{num(s['min'])}-{num(s['max'])}" if s["n"] else "n/a",
                f"{s['passing']}/{s['n']}",
                str(a["n"]),
                num(a["mean"]),
                num(a["median"]),
                str(PAPER_GENERALIZATION),
                ratio(s["mean"], PAPER_GENERALIZATION),
            ]
        )
    md.append(
        table(
            [
                "cell",
                "champions (successful)",
                "mean",
                "median",
                "range",
                f">= {PASS_MARK}",
                "champions (all)",
                "mean (all)",
                "median (all)",
                "paper",
                "ours/paper",
            ],
            rows,
        )
    )
    if figures:
        generalization_figure(out / "fig-generalization.png", gen_cells, runs, PAPER_GENERALIZATION)
        fig_files["generalization"] = "fig-generalization.png"
        md.append("\n![Generalization](fig-generalization.png)\n")
        gcell = next((c for c in gen_cells if c.id == headline), gen_cells[0])
        generalization_bars(out / "fig-generalization-bars.png", gcell, runs[gcell.id], PAPER_GENERALIZATION)
        if (out / "fig-generalization-bars.png").exists():
            fig_files["generalization_bars"] = "fig-generalization-bars.png"
            md.append("![Generalization per champion](fig-generalization-bars.png)\n")
    return md


def previous_loop_section(previous: dict | None) -> list[str]:
    """Against the previous (Python) loop: per run folder, Fisher and permutation p-values (none without the file)."""
    if not previous:
        return []
    md: list[str] = []
    md.append("## Against the previous (Python) loop\n")
    md.append(
        "Until issue 8 these cells were run by a Python ask/tell loop; the compiled loop (cgpann/loop.py) "
        "makes the same runs from the same random draws, but takes its draws in another order, so a seed "
        "gives another run. `previous-loop.json` keeps the previous loop's per-cell figures (from commit "
        f"{str(previous['source'])[:10]}). Per cell: successes compared by a two-sided Fisher exact test, "
        "mean evaluations (failures at the budget) by a two-sided permutation test (20,000 permutations). "
        f"With {previous['cells']} cells and no real difference about {0.05 * previous['cells']:.1f} p-values "
        "per column fall below 0.05 by chance.\n"
    )
    rows = [
        [
            r["cell"],
            f"{r['previous_successes']}/{r['previous_runs']}",
            f"{r['successes']}/{r['runs']}",
            f"{r['p_successes']:.3f}",
            num(r["previous_mean"]),
            num(r["mean"]),
            f"{r['p_mean']:.3f}",
        ]
        for r in previous["rows"]
    ]
    md.append(
        table(
            [
                "cell",
                "successes (previous)",
                "successes (compiled)",
                "p (Fisher)",
                "mean (previous)",
                "mean (compiled)",
                "p (permutation)",
            ],
            rows,
        )
    )
    md.append(
        f"\np < 0.05: {previous['p_successes_below_0.05']} of {previous['cells']} cells for the success "
        f"counts, {previous['p_mean_below_0.05']} of {previous['cells']} for the means.\n"
    )
    return md


def trajectory_of_champion(r: ReportData) -> dict | None:
    """The trajectory figure of one champion (paper Figs. 6-9) and its figures; None without figures or runs."""
    if not r.figures:
        return None
    tcell, tfile = pick_trajectory_champion(r.cells, r.runs, r.owners, r.out, r.headline)
    if tfile is None:
        return None
    trajectory = trajectory_figure(r.out / "fig-trajectory.png", tfile, tcell.id, model=r.settings.model)
    r.fig_files["trajectory"] = "fig-trajectory.png"
    return trajectory


def trajectory_section(r: ReportData, trajectory: dict | None) -> list[str]:
    """One champion over 100,000 decisions: how long it balanced and how far it moved."""
    if trajectory is None:
        return []
    out = r.out
    md: list[str] = []
    md.append("## One champion over 100,000 decisions (paper Figs. 6-9)\n")
    md.append(
        f"Champion `{Path(trajectory['champion']).relative_to(out)}` of {trajectory['cell']}, from its own start "
        f"state: balanced {trajectory['decisions_balanced']:,} of {trajectory['steps']:,} decisions; "
        f"max |x| {trajectory['max_abs']['x']:.3f} m, max |theta1| {trajectory['max_abs']['theta1']:.4f}"
        f" rad, max |theta2| {trajectory['max_abs']['theta2']:.4f} rad.\n"
    )
    md.append("![Trajectory](fig-trajectory.png)\n")
    return md


def run_sources(runs: dict) -> dict:
    """The git commits and cgpann source digests the runs were made at, and whether any code was modified."""
    commits = sorted({str(d.get("versions", {}).get("git_commit")) for v in runs.values() for d in v})
    digests = sorted({str((d.get("source") or {}).get("cgpann_sha256"))[:12] for v in runs.values() for d in v})
    flags = [(d.get("source") or {}).get("cgpann_modified_since_commit") for v in runs.values() for d in v]
    modified, unknown = any(flags), sum(f is None for f in flags)
    return {"commits": commits, "digests": digests, "modified": modified, "unknown": unknown}


def configuration_section(r: ReportData) -> list[str]:
    """Configuration of every cell, seeds, command lines, commits, source digests and package versions."""
    cells, runs, owners, seeds, study = r.cells, r.runs, r.owners, r.seeds, r.study
    md: list[str] = []
    md.append("## Configuration, seeds and versions\n")
    rows = []
    for c in cells:
        cfg = c.config.as_dict()
        grid = (
            f"{cfg['rows']}x{cfg['cols']}, {cfg['outputs']} out"
            + (f", recurrence {cfg['recurrence']:g}" if "recurrence" in cfg else "")
            + (", output feedback" if cfg.get("output_feedback") else "")
            if "rows" in cfg
            else shape_text(c.config.task.n_inputs, cfg["hidden"], bool(cfg.get("recurrent", False)))
            if "hidden" in cfg
            else "evolved"
        )
        rate = f"{cfg['mutation_rate']:g}" if "mutation_rate" in cfg else "n/a"
        rows.append(
            [
                c.id,
                owners[c.id],
                cfg["method"],
                cfg["backend"],
                cfg["integrator"],
                grid,
                rate,
                c.config.init,
                f"{cfg['max_evals']:,}",
                f"{c.config.goal:,}",
            ]
        )
    md.append(
        table(
            ["cell", "run folder", "method", "backend", "integrator", "network", "rate", "start", "budget", "goal"],
            rows,
        )
    )
    md.append(
        f"\nSeeds: {seeds[0]}..{seeds[-1]} in every cell. Full configurations: `report.json` and each run file.\n"
    )
    md.append("Command lines (every invocation on this folder):\n")
    for inv in study.get("invocations", []):
        md.append(f"- `{' '.join(inv['command'])}` ({inv['started_at']}, {inv['host']})")
    src = run_sources(runs)
    commits, digests, modified, unknown = src["commits"], src["digests"], src["modified"], src["unknown"]
    md.append(
        f"\nGit commits the runs were made at: {', '.join(commits) or 'n/a'}; cgpann source digests "
        f"(sha256, first 12): {', '.join(digests) or 'n/a'}"
        f"{' (some runs were made with uncommitted changes to cgpann/)' if modified else ''}"
        f"{f'; {unknown} run(s) come from an installed package or no git, so whether their code was modified is unknown (the digest identifies it)' if unknown else ''}.\n"
    )
    if len(digests) > 1:
        md.append("**Warning: the runs were made with more than one version of the cgpann sources.**\n")
    vers = (study.get("invocations") or [{}])[-1].get("versions", {})
    md.append(table(["package", "version"], [[k, str(v)] for k, v in vers.items()]))
    md.append("")
    return md


def report_json(r: ReportData, trajectory: dict | None, readings: dict | None, previous: dict | None) -> dict:
    """The report.json document: settings, every cell's configuration, statistics and runs, and the sections' data."""
    cells, runs, owners, seeds, study, errors, stats, fig_files = (
        r.cells,
        r.runs,
        r.owners,
        r.seeds,
        r.study,
        r.errors,
        r.stats,
        r.fig_files,
    )
    src = run_sources(runs)
    return {
        "generated_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "settings": study.get("settings"),
        "seeds": seeds,
        "budget_rule": "failed runs count at the budget (max_evals); *_successful figures use successful runs only",
        "literature_table_iv": LITERATURE_TABLE_IV,
        "paper_generalization_mean": PAPER_GENERALIZATION,
        "cells": {
            c.id: {
                "group": c.group,
                "label": c.label,
                "storage": owners[c.id],
                "method": c.method,
                "paper": c.paper,
                "note": c.note,
                "config": c.config.as_dict(),
                "stats": stats[c.id],
                "runs": [
                    {
                        "seed": d["seed"],
                        "success": d["result"]["success"],
                        "evaluations": d["result"]["evaluations"],
                        "evaluations_performed": d["result"]["evaluations_performed"],
                        "best_fitness": d["result"]["best_fitness"],
                        "wall_time": d["result"]["wall_time"],
                        "generalization": (d.get("generalization") or {}).get("successes"),
                    }
                    for d in runs.get(c.id, [])
                ],
                **(
                    {"errors": [{"seed": e.get("seed"), "error": e.get("error")} for e in errors[c.id]]}
                    if errors.get(c.id)
                    else {}
                ),
            }
            for c in cells
        },
        "trajectory": trajectory,
        "readings": readings,
        "previous_loop": previous,
        "figures": fig_files,
        "invocations": study.get("invocations", []),
        "git_commits": src["commits"],
        "cgpann_source_digests": src["digests"],
    }


def write_report_files(out: Path, md: list[str], doc: dict) -> dict:
    """Write report.md and report.json, each only when more than its generation time changed."""
    path = out / "report.md"
    done: dict[str, list[str]] = {"written": [], "unchanged": []}
    # the same figures give the same bytes: a file is rewritten only when more than its generation time changed
    changed = update_text(path, blank_after_tables("\n".join(md)) + "\n", ignore=r"^Generated \S+ \S+ \S+ from")
    done["written" if changed else "unchanged"].append(str(path))
    changed = update_json(out / "report.json", doc, ignore=("generated_at",))
    done["written" if changed else "unchanged"].append(str(out / "report.json"))
    return {"report": path, **done}
