"""The study report: statistics per cell, Markdown tables, report.json and PNG figures.

``build_report`` reads nothing but the run documents it is given (see analysis/study.py)
and writes ``report.md``, ``report.json`` and ``fig-*.png`` into the study folder.
Every statistic counts a failed run at its budget (what the run spent); the
"successful" columns use only the runs that reached the goal.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np

from analysis.paper import LITERATURE_TABLE_IV, PAPER_GENERALIZATION
from cgpann.params import TASK
from cgpann.stats import bootstrap_ci, fisher_exact, permutation_test_means, summarize

PASS_MARK = 200  # classic generalization pass mark out of 625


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
# Markdown helpers
# ---------------------------------------------------------------------------------------


def num(v: float | None, digits: int | None = None) -> str:
    """A figure for a table: thousands separated, a decimal only for small values."""
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a"
    if digits is None:
        digits = 0 if abs(v) >= 100 else 1
    return f"{v:,.{digits}f}"


def ci(v: list[float] | None) -> str:
    """A confidence interval as '[lo, hi]' text."""
    return "n/a" if not v else f"[{num(v[0])}, {num(v[1])}]"


def table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def runs_txt(st: dict, planned: int) -> str:
    """Runs finished, marked when fewer than planned (and how many of the missing ones raised an error)."""
    if st["runs"] == planned:
        return f"{st['runs']}"
    raised = f", {st['raised']} raised" if st.get("raised") else ""
    return f"{st['runs']}/{planned} (incomplete{raised})"


def ratio(ours: float | None, paper: float | None, lower_bound: bool = False) -> str:
    """ours / paper; marked >= when failed runs (counted at the budget) make ours a lower bound."""
    if ours is None or not paper:
        return "n/a"
    return f"{'>= ' if lower_bound else ''}{ours / paper:,.1f}x"


def eval_ratio(st: dict, paper: float | None) -> str:
    """Our mean over the paper's, as a lower bound ('>=') when any run failed."""
    return ratio(st.get("mean"), paper, lower_bound=st["successes"] < st["runs"])


EVAL_HEADER = [
    "cell",
    "runs",
    "success",
    "mean",
    "median",
    "std",
    "95% CI of mean",
    "mean (successful)",
    "median (successful)",
]


def eval_cells(st: dict, planned: int) -> list[str]:
    """The statistics columns of one cell's table row."""
    rate = "n/a" if st["success_rate"] is None else f"{st['successes']}/{st['runs']} ({100 * st['success_rate']:.0f}%)"
    return [
        runs_txt(st, planned),
        rate,
        num(st.get("mean")),
        num(st.get("median")),
        num(st.get("std")),
        ci(st.get("ci95")),
        num(st.get("mean_successful")),
        num(st.get("median_successful")),
    ]


# ---------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def evaluations_figure(path: Path, title: str, cells: list, runs: dict, budget: int, lines: dict | None = None) -> None:
    """Evaluations of every run per cell (log scale): box, points, failures as red x at the budget."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(cells) + 2), 4.8))
    rng = np.random.default_rng(0)
    for i, c in enumerate(cells):
        docs = runs.get(c.id, [])
        ev = np.array([d["result"]["evaluations"] for d in docs], dtype=float)
        ok = np.array([d["result"]["success"] for d in docs], dtype=bool)
        if len(ev):
            ax.boxplot([ev], positions=[i], widths=0.5, showfliers=False)
            jit = i + rng.uniform(-0.18, 0.18, len(ev))
            ax.scatter(jit[ok], ev[ok], s=10, alpha=0.6, color="tab:blue")
            ax.scatter(jit[~ok], ev[~ok], s=18, marker="x", color="tab:red")
        if c.paper:
            ax.scatter([i], [c.paper], marker="D", color="black", zorder=5)
    for k, (name, v) in enumerate(sorted((lines or {}).items(), key=lambda kv: kv[1])):
        ax.axhline(v, color="grey", lw=0.8, ls=":")
        # labels just outside the right edge, alternately above and below their line (close values don't collide)
        ax.text(
            len(cells) - 0.45,
            v,
            f" {name} {v:,}",
            va="bottom" if k % 2 == 0 else "top",
            ha="left",
            fontsize=7,
            color="grey",
            clip_on=False,
        )
    ax.axhline(budget, color="tab:red", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xticks(range(len(cells)), [c.id for c in cells], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("evaluations to reach the goal")
    ax.set_title(
        f"{title}\nblue: runs; red x: failed at the budget ({budget:,}, dashed); black diamond: paper", fontsize=9
    )
    ax.set_xlim(-0.5, len(cells) - 0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def generalization_figure(path: Path, cells: list, runs: dict, paper: float) -> None:
    """Successes out of 625 of every champion, per cell (the Fig. 10 test)."""
    plt = _plt()
    cells = [c for c in cells if any(d.get("generalization") for d in runs.get(c.id, []))]
    if not cells:
        return
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(cells) + 2), 4.8))
    rng = np.random.default_rng(0)
    for i, c in enumerate(cells):
        docs = [d for d in runs[c.id] if d.get("generalization")]
        g = np.array([d["generalization"]["successes"] for d in docs], dtype=float)
        ok = np.array([d["result"]["success"] for d in docs], dtype=bool)
        ax.boxplot([g], positions=[i], widths=0.5, showfliers=False)
        jit = i + rng.uniform(-0.18, 0.18, len(g))
        ax.scatter(jit[ok], g[ok], s=10, alpha=0.6, color="tab:blue")
        ax.scatter(jit[~ok], g[~ok], s=14, marker="x", color="tab:red")
    ax.axhline(paper, color="black", ls="--", lw=0.8)
    ax.axhline(PASS_MARK, color="grey", ls=":", lw=0.8)
    ax.set_ylim(-10, 635)
    ax.set_xticks(range(len(cells)), [c.id for c in cells], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("start states balanced 1,000 decisions (of 625)")
    ax.set_title(
        f"Generalization of every champion; dashed: paper mean {paper}; dotted: pass mark {PASS_MARK}\n"
        "blue: champions that reached the goal; red x: best genotype of a failed run",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def generalization_bars(path: Path, cell, docs: list[dict], paper: float) -> None:
    """Paper Fig. 10 for one cell: a bar per champion, successes out of 625."""
    plt = _plt()
    docs = [d for d in docs if d.get("generalization") and d["result"]["success"]]
    if not docs:
        return
    g = [d["generalization"]["successes"] for d in docs]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.2 * len(g) + 2), 3.8))
    ax.bar(range(len(g)), g, color="tab:blue")
    ax.axhline(paper, color="black", ls="--", lw=0.8, label=f"paper mean {paper}")
    ax.axhline(np.mean(g), color="tab:orange", lw=1.0, label=f"our mean {np.mean(g):.0f}")
    ax.set_xticks(range(len(g)), [str(d["seed"]) for d in docs], fontsize=6)
    ax.set_xlabel("champion (seed)")
    ax.set_ylabel("successes of 625")
    ax.set_ylim(0, 640)
    ax.legend(fontsize=8)
    ax.set_title(f"Generalization of the champions of {cell.id} (cf. paper Fig. 10)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def load_champion(path: Path):
    """A champion file of any method (cgpann/champion.py)."""
    from cgpann.champion import load_champion as load

    return load(path)


def trajectory_figure(
    path: Path, champion_file: Path, cell_id: str, steps: int = TASK.goal, model: str | None = None
) -> dict:
    """Closed-loop run of one champion from its start state for ``steps`` decisions (paper Figs. 6-9; model: MJCF)."""
    from cgpann.physics import make_backend
    from cgpann.task import task_of_champion

    champ = load_champion(champion_file)
    phys = champ.meta.get("physics", {})
    sim = make_backend(
        phys.get("backend", "analytic"),
        integrator=phys.get("integrator", "rk4"),
        task=task_of_champion(champ.meta),
        model=model if phys.get("backend") == "mujoco" else None,
    )
    start = np.array(champ.meta.get("start_state") or np.zeros(6), dtype=float)
    states, forces = sim.trajectory(champ.network(), start, steps)
    n = len(forces)
    t = np.arange(len(states)) * TASK.decision_interval / 60.0
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for ax, k, name in zip(
        axes, (0, 2, 4), ("cart position x (m)", "long pole theta1 (rad)", "short pole theta2 (rad)"), strict=True
    ):
        ax.plot(t, states[:, k], lw=0.4)
        ax.set_ylabel(name, fontsize=8)
    axes[-1].set_xlabel("time (minutes)")
    fig.suptitle(
        f"Champion {champion_file.name} of {cell_id} on {phys.get('backend')}/{phys.get('integrator')}:\n"
        f"{n:,} of {steps:,} decisions balanced (cf. paper Figs. 6-9)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return {
        "champion": str(champion_file),
        "cell": cell_id,
        "decisions_balanced": int(n),
        "steps": int(steps),
        "max_abs": {
            "x": float(np.abs(states[:, 0]).max()),
            "theta1": float(np.abs(states[:, 2]).max()),
            "theta2": float(np.abs(states[:, 4]).max()),
        },
    }


def pick_trajectory_champion(cells: list, runs: dict, owners: dict, out: Path, headline: str | None):
    """The champion to plot: the headline cell's first successful one, else any cell's, else the fittest."""
    order = sorted(cells, key=lambda c: (c.id != headline, c.method != "cgpann"))
    for c in order:
        for d in runs.get(c.id, []):
            if d["result"]["success"]:
                return c, out / "runs" / owners[c.id] / d["champion_file"]
    best = None
    for c in order:
        for d in runs.get(c.id, []):
            if best is None or d["result"]["best_fitness"] > best[0]:
                best = (d["result"]["best_fitness"], c, out / "runs" / owners[c.id] / d["champion_file"])
    return (best[1], best[2]) if best else (None, None)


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
    errors = errors or {}
    planned = len(seeds)
    stats = {c.id: cell_stats(runs.get(c.id, [])) for c in cells}
    for c in cells:
        if errors.get(c.id):
            stats[c.id]["raised"] = len(errors[c.id])
    groups = {g: [c for c in cells if c.group == g] for g in ("II", "III", "IV", "backend")}
    budget = settings.max_evals
    big = max(settings.sizes)
    headline = f"II-{big}x{big}-r0.1-o4"
    fig_files: dict[str, str] = {}
    md: list[str] = []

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

    if groups["IV"]:
        md.append("## Table IV: against the literature and two baselines, canonical start\n")
        md.append(
            "Canonical start: long pole at 0.07 rad, everything else 0. The published figures were measured "
            "on the canonical benchmark with a continuous force; the paper's CGPANN 77 is its own zero-start "
            "15x15 cell with a bang-bang force. Our three rows share physics, start state, goal and budget: "
            "CGPANN; random search over the same genotype (fresh random genotypes until one reaches the goal, "
            "every one counted); and the (1+4)-ES mutating only the weights of a fixed fully connected network "
            "(cgpann/baselines.py).\n"
        )
        rows = [
            [f"{name} (published)", "", "", num(v), "", "", "", "", "", ""] for name, v in LITERATURE_TABLE_IV.items()
        ]
        for c in groups["IV"]:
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
            evaluations_figure(
                out / name, "Table IV: canonical start", groups["IV"], runs, budget, lines=LITERATURE_TABLE_IV
            )
            fig_files["IV"] = name
            md.append(f"\n![Table IV]({name})\n")

    from analysis.report_table4 import table4_section

    md += table4_section(cells, stats, runs, planned, budget, out, figures, fig_files, owners)

    if groups["backend"]:
        md.append("## Backend effect\n")
        md.append(
            f"The same cell ({big}x{big}, rate 0.1, 4 outputs, zero start) on MuJoCo RK4, on the analytic "
            "equations with the paper's explicit Euler (one 0.02 s step per decision), and on the analytic "
            "equations with RK4 (two 0.01 s steps per decision, the benchmark's integrator). Cells with the "
            "same configuration as a Table II cell reuse its runs.\n"
        )
        ref = stats.get("backend-analytic-rk4", {}).get("mean")
        rows = []
        for c in groups["backend"]:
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
            evaluations_figure(out / name, "Backend effect", groups["backend"], runs, budget)
            fig_files["backend"] = name
            md.append(f"\n![Backend effect]({name})\n")

    from analysis.report_readings import readings_section  # the paper's alternative readings, their own section

    readings = readings_section(out, cells, runs, stats, settings, planned, figures)
    md += readings["markdown"]
    fig_files.update(readings["figures"])

    gen_cells = [c for c in cells if stats[c.id]["generalization"] and c.group != "readings"]
    if gen_cells:
        md.append("## Generalization (paper Section VIII, Fig. 10)\n")
        md.append(
            f"Every champion is tested on Gruau's 625 start states for 1,000 decisions on the physics it "
            f"was evolved on. The paper reports a mean of {PAPER_GENERALIZATION} over 28 champions; the "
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

    previous = previous_loop_comparison(out, cells, runs, owners, budget, seeds)
    if previous:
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

    trajectory = None
    if figures:
        tcell, tfile = pick_trajectory_champion(cells, runs, owners, out, headline)
        if tfile is not None:
            trajectory = trajectory_figure(out / "fig-trajectory.png", tfile, tcell.id, model=settings.model)
            fig_files["trajectory"] = "fig-trajectory.png"
            md.append("## One champion over 100,000 decisions (paper Figs. 6-9)\n")
            md.append(
                f"Champion `{Path(trajectory['champion']).relative_to(out)}` of {tcell.id}, from its own start "
                f"state: balanced {trajectory['decisions_balanced']:,} of {trajectory['steps']:,} decisions; "
                f"max |x| {trajectory['max_abs']['x']:.3f} m, max |theta1| {trajectory['max_abs']['theta1']:.4f}"
                f" rad, max |theta2| {trajectory['max_abs']['theta2']:.4f} rad.\n"
            )
            md.append("![Trajectory](fig-trajectory.png)\n")

    md.append("## Configuration, seeds and versions\n")
    rows = []
    for c in cells:
        cfg = c.config.as_dict()
        grid = (
            f"{cfg['rows']}x{cfg['cols']}, {cfg['outputs']} out"
            if "rows" in cfg
            else f"{c.config.task.n_inputs}-{cfg['hidden']}-1"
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
    commits = sorted({str(d.get("versions", {}).get("git_commit")) for v in runs.values() for d in v})
    digests = sorted({str((d.get("source") or {}).get("cgpann_sha256"))[:12] for v in runs.values() for d in v})
    flags = [(d.get("source") or {}).get("cgpann_modified_since_commit") for v in runs.values() for d in v]
    modified, unknown = any(flags), sum(f is None for f in flags)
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

    doc = {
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
        "readings": readings["json"],
        "previous_loop": previous,
        "figures": fig_files,
        "invocations": study.get("invocations", []),
        "git_commits": commits,
        "cgpann_source_digests": digests,
    }
    from cgpann.jsonio import update_json, update_text

    path = out / "report.md"
    done: dict[str, list[str]] = {"written": [], "unchanged": []}
    # the same figures give the same bytes: a file is rewritten only when more than its generation time changed
    changed = update_text(path, blank_after_tables("\n".join(md)) + "\n", ignore=r"^Generated \S+ \S+ \S+ from")
    done["written" if changed else "unchanged"].append(str(path))
    changed = update_json(out / "report.json", doc, ignore=("generated_at",))
    done["written" if changed else "unchanged"].append(str(out / "report.json"))
    return {"report": path, **done}


def blank_after_tables(text: str) -> str:
    """The Markdown with a blank line wherever a table's last row runs straight into other text."""
    return re.sub(r"^(\|.*\|)\n(?=[^|\n])", r"\1\n\n", text, flags=re.M)
