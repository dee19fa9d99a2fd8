"""Report section "Which reading reproduces the paper" for a study of the readings (analysis/cells.py).

Per reading: the cell means of Tables II and III beside the paper's, the ratio, the
success rate, whether the paper's trends hold (bigger grids need fewer evaluations;
4 outputs need no more than 1; the Spearman rank correlation of the cell means with
the paper's), the 625-state generalization of its champions, and the solve rate of
random genotypes before any search. Every table holds one reading, or names the
reading of each row.

The random-genome solve rates are computed once per study folder and kept in
``DIR/random-genomes.json`` (recomputed when its configuration changes).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analysis.cells import READINGS, REFERENCE, TABLE_INITS, Reading, parse_cell_id
from analysis.figures import plt_module
from analysis.markdown import ci, eval_ratio, num, pct, table, times
from analysis.paper import (
    OUTPUTS,
    PAPER_GENERALIZATION,
    PAPER_GENERALIZATION_CHAMPIONS,
    PAPER_HEADLINE,
    PAPER_TABLES,
    RATES,
)
from cgpann.stats import spearman

RANDOM_GENOMES = 2000
RANDOM_FORMAT = "cgpann-random-genomes/1"
PAPER_SIZE = 2.0  # "of the paper's size": geometric-mean ratio ours/paper within [1/2, 2]
SPEARMAN_ALPHA = 0.05


# ---------------------------------------------------------------------------------------
# Random genotypes before any search
# ---------------------------------------------------------------------------------------


def random_genome_rates(readings: dict[str, Reading], n: int, size: int, goal: int, seed: int = 0) -> dict:
    """Share of n random size x size genotypes (the paper's arity and outputs) that balance ``goal`` from zero.

    The same genotypes (one seed) are tried under every reading.
    """
    from cgpann.genome import Genome
    from cgpann.methods.cgpann import CGPANNConfig
    from cgpann.physics import make_backend

    spec = CGPANNConfig(rows=size, cols=size).spec()
    genomes = [Genome.random(spec, g) for g in np.random.default_rng(seed).spawn(n)]
    nets = [g.network() for g in genomes]
    zero = np.zeros((1, 6))
    out = {}
    for name, r in readings.items():
        t0 = time.perf_counter()
        sim = make_backend("analytic", integrator=r.integrator, task=r.task(init="zero", goal=goal))
        d = np.array([int(sim.evaluate(net, zero, goal)[0]) for net in nets])
        out[name] = {
            "title": r.title,
            "task": sim.task.as_dict(),
            "integrator": r.integrator,
            "genomes": n,
            "solved": int(np.sum(d >= goal)),
            "solve_rate": float(np.mean(d >= goal)),
            "median_decisions": float(np.median(d)),
            "balanced_1000": int(np.sum(d >= min(1000, goal))),
            "wall_time": time.perf_counter() - t0,
        }
    return out


def load_or_compute_random(out: Path, size: int, goal: int, n: int = RANDOM_GENOMES) -> dict:
    """The random-genome solve rates of every reading and of the correct physics, cached in DIR."""
    from cgpann.jsonio import write_json
    from cgpann.provenance import versions

    config = {
        "genomes": n,
        "rows": size,
        "cols": size,
        "goal": goal,
        "seed": 0,
        "start": "zero",
        "readings": sorted([*REFERENCE, *READINGS]),
    }
    path = out / "random-genomes.json"
    if path.exists():
        try:
            doc = json.loads(path.read_text())
            if doc.get("format") == RANDOM_FORMAT and doc.get("config") == config:
                return doc
        except (OSError, json.JSONDecodeError):
            pass
    print(
        f"report: trying {n} random {size}x{size} genotypes under {len(config['readings'])} readings ...",
        file=sys.stderr,
    )
    rates = random_genome_rates({**REFERENCE, **READINGS}, n, size, goal)
    doc = {
        "format": RANDOM_FORMAT,
        "config": config,
        "readings": rates,
        "versions": versions(),
        "command": "python -m analysis.study --readings --report-only (analysis/report_readings.py)",
    }
    write_json(path, doc)
    print(f"report: wrote {path}", file=sys.stderr)
    return doc


# ---------------------------------------------------------------------------------------
# Trends and comparisons
# ---------------------------------------------------------------------------------------


def compare(ours_a: dict | None, ours_b: dict | None, paper_a: float | None, paper_b: float | None) -> dict:
    """Is a <= b (the paper's trend direction)? For ours: holds / unclear / reversed (95% CIs apart)."""
    res: dict = {"paper": None, "ours": None}
    if paper_a is not None and paper_b is not None:
        res["paper"] = "holds" if paper_a <= paper_b else "reversed"
    if ours_a and ours_b and ours_a.get("mean") is not None and ours_b.get("mean") is not None:
        ma, mb = ours_a["mean"], ours_b["mean"]
        ca, cb = ours_a.get("ci95"), ours_b.get("ci95")
        if ma <= mb:
            res["ours"] = "holds"
        elif ca and cb and ca[0] > cb[1]:
            res["ours"] = "reversed"
        else:
            res["ours"] = "unclear"
    return res


def trends(cells: dict, paper: dict, sizes: tuple[int, ...]) -> dict:
    """The paper's two trends in one table of one reading; ``cells`` maps (size, rate, outputs) to stats."""
    grid = []  # bigger grid needs fewer evaluations: mean(bigger) <= mean(smaller), consecutive sizes
    for rate in RATES:
        for outputs in OUTPUTS:
            for small, big in zip(sizes, sizes[1:], strict=False):
                a, b = (big, rate, outputs), (small, rate, outputs)
                grid.append(
                    {"cells": [list(a), list(b)], **compare(cells.get(a), cells.get(b), paper.get(a), paper.get(b))}
                )
    outs = []  # 4 outputs need no more evaluations than 1
    for rate in RATES:
        for size in sizes:
            a, b = (size, rate, 4), (size, rate, 1)
            outs.append(
                {"cells": [list(a), list(b)], **compare(cells.get(a), cells.get(b), paper.get(a), paper.get(b))}
            )
    return {"bigger_grid_fewer": summarize_trend(grid), "four_outputs_no_more": summarize_trend(outs)}


def summarize_trend(comparisons: list[dict]) -> dict:
    """Counts of a trend's comparisons, for the paper and for us, and whether ours follows the paper's."""
    both = [c for c in comparisons if c["paper"] is not None and c["ours"] is not None]
    count = {
        who: {k: sum(c[who] == k for c in both) for k in ("holds", "unclear", "reversed")} for who in ("paper", "ours")
    }
    # reproduced: wherever the paper shows the trend, ours goes the same way
    shown = [c for c in both if c["paper"] == "holds"]
    reproduced = bool(shown) and all(c["ours"] == "holds" for c in shown)
    return {
        "comparisons": comparisons,
        "n": len(both),
        "paper": count["paper"],
        "ours": count["ours"],
        "paper_shows": len(shown),
        "ours_follow": sum(c["ours"] == "holds" for c in shown),
        "reproduced": reproduced,
    }


def reading_summary(reading: str, table_id: str, by_key: dict, sizes: tuple[int, ...], planned: int) -> dict:
    """Ratios, success, rank correlation and trends of one reading's cells of one table."""
    paper = PAPER_TABLES[table_id]
    stats = {k: st for k, (_, st) in by_key.items()}
    keys = [k for k in sorted(by_key) if paper.get(k) is not None and stats[k].get("mean") is not None]
    ratios = [stats[k]["mean"] / paper[k] for k in keys]
    runs = [stats[k]["runs"] for k in by_key]
    succ = sum(stats[k]["successes"] for k in by_key)
    total = sum(runs)
    rho = spearman([paper[k] for k in keys], [stats[k]["mean"] for k in keys])
    geo = float(math.exp(np.mean(np.log(ratios)))) if ratios else None
    return {
        "reading": reading,
        "table": table_id,
        "cells": len(by_key),
        "cells_with_runs": sum(r > 0 for r in runs),
        "runs_min": min(runs) if runs else 0,
        "runs_max": max(runs) if runs else 0,
        "planned": planned,
        "runs": total,
        "successes": succ,
        "success_rate": succ / total if total else None,
        "geometric_mean_ratio": geo,
        "ratio_min": min(ratios) if ratios else None,
        "ratio_max": max(ratios) if ratios else None,
        "paper_size": geo is not None and 1 / PAPER_SIZE <= geo <= PAPER_SIZE,
        "spearman": rho,
        "trends": trends(stats, paper, sizes),
    }


# ---------------------------------------------------------------------------------------
# The section
# ---------------------------------------------------------------------------------------


def _rho(s: dict) -> str:
    r = s["spearman"]
    return "n/a" if r["rho"] is None else f"{r['rho']:+.2f} (p {r['p']:.3f}, n {r['n']})"


def _trend(t: dict) -> str:
    if not t["n"]:
        return "n/a"
    mark = "yes" if t["reproduced"] else "no"
    o = t["ours"]
    return (
        f"{mark}: {t['ours_follow']}/{t['paper_shows']} where the paper shows it (ours overall {o['holds']} "
        f"hold, {o['unclear']} unclear, {o['reversed']} reversed of {t['n']})"
    )


def _runs(s: dict) -> str:
    if s["runs_min"] == s["runs_max"] == s["planned"]:
        return str(s["planned"])
    got = str(s["runs_min"]) if s["runs_min"] == s["runs_max"] else f"{s['runs_min']}-{s['runs_max']}"
    return f"{got} of {s['planned']} (incomplete)"


def _paper(v: float | None) -> str:
    return num(v, 0)


@dataclass(frozen=True)
class ReadingsData:
    """What every part of the readings section reads: the study's reading cells, their summaries, the random genomes."""

    out: Path
    runs: dict
    settings: Any
    found: dict  # reading -> table -> (size, rate, outputs) -> (cell, stats)
    order: list  # the readings found, in READINGS order
    summaries: dict  # reading -> table -> reading_summary
    rnd: dict  # the random-genome solve rates (random-genomes.json)
    big: int  # the largest grid size
    head_key: tuple  # the headline cell's (size, rate, outputs)


def readings_section(
    out: Path,
    cells: list,
    runs: dict,
    stats: dict,
    settings,
    planned: int,
    figures: bool = True,
    random_genomes: int = RANDOM_GENOMES,
) -> dict:
    """Markdown lines, JSON and figure files of the readings section ({} parts when the study has no reading cells)."""
    found: dict[str, dict[str, dict]] = {}
    for c in cells:
        parsed = parse_cell_id(c.id)
        if parsed:
            reading, table_id, key = parsed
            found.setdefault(reading, {}).setdefault(table_id, {})[key] = (c, stats[c.id])
    if not found:
        return {"markdown": [], "json": None, "figures": {}}
    sizes = tuple(settings.sizes)
    big = max(sizes)
    head_key = (big, PAPER_HEADLINE[1], PAPER_HEADLINE[2])
    order = [r for r in READINGS if r in found]
    summaries = {
        r: {t: reading_summary(r, t, found[r][t], sizes, planned) for t in TABLE_INITS if t in found[r]} for r in order
    }
    rnd = load_or_compute_random(out, big, settings.goal, random_genomes)
    v = ReadingsData(out, runs, settings, found, order, summaries, rnd, big, head_key)
    md: list[str] = []
    for section in (intro_md, summary_md, verdict_and_trends_md, cells_md, generalization_md, random_genomes_md):
        md += section(v)
    fig_files = {}
    if figures:
        name = "fig-readings.png"
        if readings_figure(out / name, order, found):
            fig_files["readings"] = name
            md.append(f"![Our cell means against the paper's, per reading]({name})\n")
    doc = {
        "summaries": summaries,
        "random_genomes": rnd,
        "headline_cell": list(head_key),
        "paper_size_rule": f"geometric-mean ratio ours/paper within [1/{PAPER_SIZE:g}, {PAPER_SIZE:g}]",
    }
    return {"markdown": md, "json": doc, "figures": fig_files}


def intro_md(v: ReadingsData) -> list[str]:
    """The section's title, why the readings exist, and what each one simulates."""
    order = v.order
    md: list[str] = ["## Which reading reproduces the paper\n"]
    md.append(
        "On the correct physics CGPANN needs orders of magnitude more evaluations than the paper reports (the "
        "paper-cell study, `python -m analysis.study`). Two places in the paper's "
        "text allow a very different, easy problem (facts.md section 7): equations (2) and (4) printed with "
        "`+ g sin(theta)`, which with g = +9.8 reverse gravity (the poles hang below the hinge; crossval "
        "section 6 shows the reading is exactly a reversed gravity), and an angle limit that never fires (36 "
        "compared with radians), leaving only the track to end an evaluation. Each reading below is run on "
        "all 12 cells of Tables II (zero start) and III (random start, drawn once per run), on the analytic "
        "backend; every table holds one reading. The correct physics is not in this study (run "
        "`python -m analysis.study` for it); it appears here only as the reference of the random-genome "
        "table.\n"
    )
    md.append("| reading | what is simulated | task options | integrator |")
    md.append("| --- | --- | --- | --- |")
    for r in order:
        rd = READINGS[r]
        opts = ", ".join(f"{k}={v!r}" for k, v in rd.options.items())
        md.append(f"| {r} | {rd.title} | {opts} | {rd.integrator} |")
    md.append("")
    return md


def summary_md(v: ReadingsData) -> list[str]:
    """The answer first: one row per reading (headline cell, success, ratio, Spearman rho, random genomes)."""
    settings, found, order, summaries, rnd, big, head_key = (
        v.settings,
        v.found,
        v.order,
        v.summaries,
        v.rnd,
        v.big,
        v.head_key,
    )
    md: list[str] = []
    md.append(f"### Summary: one row per reading (headline cell {big}x{big} / rate 0.1 / 4 outputs, zero start)\n")
    rows = []
    for r in order:
        s2, s3 = summaries[r].get("II"), summaries[r].get("III")
        head = found[r].get("II", {}).get(head_key)
        hst = head[1] if head else None
        rg = rnd["readings"].get(r, {})
        rows.append(
            [
                r,
                _runs(s2) if s2 else "n/a",
                num(hst.get("mean")) if hst else "n/a",
                _paper(PAPER_TABLES["II"].get(head_key)),
                eval_ratio(hst, PAPER_TABLES["II"].get(head_key)) if hst else "n/a",
                *(
                    x
                    for s in (s2, s3)
                    for x in (
                        (f"{100 * s['success_rate']:.0f}%" if s and s["success_rate"] is not None else "n/a"),
                        times(s["geometric_mean_ratio"]) if s else "n/a",
                        _rho(s) if s else "n/a",
                    )
                ),
                f"{rg['solved']:,}/{rg['genomes']:,} ({100 * rg['solve_rate']:.1f}%)" if rg else "n/a",
            ]
        )
    md.append(
        table(
            [
                "reading",
                "runs per cell",
                "headline: ours",
                "paper",
                "ours/paper",
                "II success",
                "II ratio (geo. mean)",
                "II Spearman rho",
                "III success",
                "III ratio (geo. mean)",
                "III Spearman rho",
                "random genomes solved",
            ],
            rows,
        )
    )
    md.append(
        "\nRatio (geo. mean): the geometric mean over the table's cells of our mean / the paper's mean; failed runs "
        "count at the budget, so with failures it is a lower bound. Spearman rho: rank correlation of our 12 cell "
        "means (11 in Table III: one figure is not legible) with the paper's, two-sided permutation p-value "
        "(10,000 pairings). Random genomes: share of "
        f"{rnd['config']['genomes']:,} random {big}x{big} genotypes (arity 6, 4 outputs) balancing "
        f"{settings.goal:,} decisions from the zero start, before any search.\n"
    )
    return md


def verdict_and_trends_md(v: ReadingsData) -> list[str]:
    """The verdict, computed, and the paper's two trends per reading and table."""
    found, order, summaries, rnd, head_key = v.found, v.order, v.summaries, v.rnd, v.head_key
    md: list[str] = []
    md.append("### Verdict\n")
    md.extend(verdict(order, summaries, found, head_key, rnd))

    md.append("\n### Trends per reading\n")
    md.append(
        "Bigger grids need fewer evaluations: for each rate and number of outputs, the mean of each grid size "
        "against the next smaller one (8 comparisons per table; 7 in Table III). 4 outputs need no more than 1: "
        "for each size and rate, the 4-output mean against the 1-output mean (6 per table; 5 in Table III). "
        "'holds': our means go the paper's way; 'reversed': the other way with the 95% bootstrap CIs apart; "
        "'unclear': the other way within the noise. A trend is reproduced when ours holds wherever the paper's "
        "own figures show it (the paper's tables do not show either trend everywhere).\n"
    )
    rows = []
    for r in order:
        for t, s in summaries[r].items():
            tr = s["trends"]
            p1, p2 = tr["bigger_grid_fewer"]["paper"], tr["four_outputs_no_more"]["paper"]
            rows.append(
                [
                    r,
                    t,
                    f"{p1['holds']}/{tr['bigger_grid_fewer']['n']}",
                    _trend(tr["bigger_grid_fewer"]),
                    f"{p2['holds']}/{tr['four_outputs_no_more']['n']}",
                    _trend(tr["four_outputs_no_more"]),
                    _rho(s),
                ]
            )
    md.append(
        table(
            [
                "reading",
                "table",
                "paper: bigger grid fewer",
                "ours reproduces it",
                "paper: 4 outputs <= 1",
                "ours reproduces it",
                "Spearman rho vs paper",
            ],
            rows,
        )
    )
    md.append("")
    return md


def cells_md(v: ReadingsData) -> list[str]:
    """Per reading and table: every cell beside the paper's figure."""
    found, order, summaries = v.found, v.order, v.summaries
    md: list[str] = []
    for r in order:
        md.append(f"### Reading {r}: {READINGS[r].title}\n")
        for t in TABLE_INITS:
            if t not in found[r]:
                continue
            s = summaries[r][t]
            start = "zero start" if t == "II" else "random start drawn once per run"
            md.append(f"Table {t} ({start}), runs per cell: {_runs(s)}.\n")
            rows = []
            for key in sorted(found[r][t], key=lambda k: (k[1], k[0], k[2])):
                c, st = found[r][t][key]
                rate = "n/a" if st["success_rate"] is None else f"{st['successes']}/{st['runs']}"
                g = (st.get("generalization") or {}).get("successful") or {}
                rows.append(
                    [
                        f"{key[0]}x{key[0]} / {key[1]:g} / {key[2]}",
                        _paper(c.paper) + ("*" if c.note else ""),
                        num(st.get("mean")),
                        ci(st.get("ci95")),
                        num(st.get("median")),
                        rate,
                        eval_ratio(st, c.paper),
                        num(g.get("mean")),
                    ]
                )
            md.append(
                table(
                    [
                        "size / rate / outputs",
                        "paper",
                        "ours: mean",
                        "95% CI",
                        "median",
                        "success",
                        "ours/paper",
                        "generalization (mean of 625)",
                    ],
                    rows,
                )
            )
            notes = [f"{k[0]}x{k[0]} / {k[1]:g} / {k[2]}: {c.note}" for k, (c, _) in found[r][t].items() if c.note]
            if notes:
                md.append("\n" + "; ".join(f"\\* {n}" for n in notes))
            md.append("")
    return md


def generalization_md(v: ReadingsData) -> list[str]:
    """Generalization of every reading's champions (625 start states)."""
    runs, found, order, head_key = v.runs, v.found, v.order, v.head_key
    md: list[str] = []
    md.append("### Generalization per reading (625 start states, 1,000 decisions, on the champion's own task)\n")
    rows = []
    for r in order:
        for t in TABLE_INITS:
            if t not in found[r]:
                continue
            vals = [
                d["generalization"]["successes"]
                for c, _ in found[r][t].values()
                for d in runs.get(c.id, [])
                if d.get("generalization") and d["result"]["success"]
            ]
            head = found[r][t].get(head_key)
            hv = (
                [
                    d["generalization"]["successes"]
                    for d in runs.get(head[0].id, [])
                    if d.get("generalization") and d["result"]["success"]
                ]
                if head
                else []
            )
            rows.append(
                [
                    r,
                    t,
                    str(len(vals)),
                    num(float(np.mean(vals))) if vals else "n/a",
                    num(float(np.median(vals))) if vals else "n/a",
                    str(len(hv)),
                    num(float(np.mean(hv))) if hv else "n/a",
                    str(PAPER_GENERALIZATION),
                ]
            )
    md.append(
        table(
            [
                "reading",
                "table",
                "champions (successful)",
                "mean of 625",
                "median",
                "headline champions",
                "headline mean",
                f"paper ({PAPER_GENERALIZATION_CHAMPIONS} champions)",
            ],
            rows,
        )
    )
    md.append("")
    return md


def random_genomes_md(v: ReadingsData) -> list[str]:
    """Random genotypes before any search: the solve rate per reading and of the correct physics."""
    settings, rnd, big = v.settings, v.rnd, v.big
    md: list[str] = []
    md.append("### Random genotypes before any search\n")
    md.append(
        f"{rnd['config']['genomes']:,} random {big}x{big} genotypes (one seed, the same genotypes under every "
        f"reading), each run once from the zero start for up to {settings.goal:,} decisions. The first two rows "
        "are the correct physics (the default task), for reference.\n"
    )
    rows = []
    for name, v in rnd["readings"].items():
        rows.append(
            [
                name,
                v["title"],
                f"{v['solved']:,} ({100 * v['solve_rate']:.1f}%)",
                f"{v['balanced_1000']:,}",
                num(v["median_decisions"]),
            ]
        )
    md.append(
        table(
            [
                "problem",
                "what is simulated",
                f"balance {settings.goal:,}",
                "balance 1,000",
                "median decisions balanced",
            ],
            rows,
        )
    )
    md.append("")
    return md


def verdict(order: list[str], summaries: dict, found: dict, head_key: tuple, rnd: dict) -> list[str]:
    """The plain answer: which readings give numbers of the paper's size, and which trends none reproduces."""
    lines = []
    every = [s for r in order for s in summaries[r].values() if s["runs"]]
    if every and all(s["successes"] == s["runs"] for s in every):
        worst = max(
            max(s["geometric_mean_ratio"], 1 / s["geometric_mean_ratio"]) for s in every if s["geometric_mean_ratio"]
        )
        lines.append(
            f"- Every reading makes the task easy: all {sum(s['runs'] for s in every):,} runs reach the goal, "
            f"in every cell, and each table's geometric-mean ratio to the paper is within {worst:.1f}x "
            "(on the correct physics the paper's figures are missed by orders of magnitude)."
        )
    sized = {t: [r for r in order if t in summaries[r] and summaries[r][t]["paper_size"]] for t in TABLE_INITS}
    for t in TABLE_INITS:
        have = [r for r in order if t in summaries[r]]
        if not have:
            continue
        geo = ", ".join(
            f"{r} {times(summaries[r][t]['geometric_mean_ratio'])}"
            + (
                f" (cells {times(summaries[r][t]['ratio_min'])}-{times(summaries[r][t]['ratio_max'])}, "
                f"{pct(summaries[r][t]['success_rate'])} of runs succeed)"
                if summaries[r][t]["ratio_min"] is not None
                else ""
            )
            for r in have
        )
        if sized[t]:
            lines.append(
                f"- Table {t}: numbers of the paper's size (geometric-mean ratio within {PAPER_SIZE:g}x) "
                f"come from **{', '.join(sized[t])}**; ratios: {geo}."
            )
        else:
            lines.append(
                f"- Table {t}: **no reading** gives numbers of the paper's size (within {PAPER_SIZE:g}x); "
                f"ratios: {geo}."
            )
    heads = []
    for r in order:
        h = found[r].get("II", {}).get(head_key)
        if h and h[1].get("mean") is not None:
            heads.append(f"{r} {num(h[1]['mean'])}")
    if heads:
        lines.append(f"- Headline cell (paper: {_paper(PAPER_TABLES['II'].get(head_key))}): {', '.join(heads)}.")
    for key, label in (
        ("bigger_grid_fewer", "bigger grids need fewer evaluations"),
        ("four_outputs_no_more", "4 outputs need no more evaluations than 1"),
    ):
        for t in TABLE_INITS:
            have = [r for r in order if t in summaries[r] and summaries[r][t]["trends"][key]["n"]]
            if not have:
                continue
            ok = [r for r in have if summaries[r][t]["trends"][key]["reproduced"]]
            if ok:
                lines.append(f"- Table {t}, '{label}': reproduced by {', '.join(ok)}.")
            else:
                lines.append(f"- Table {t}, '{label}': reproduced by **none** of the readings.")
    for t in TABLE_INITS:
        have = [r for r in order if t in summaries[r] and summaries[r][t]["spearman"]["rho"] is not None]
        if not have:
            continue
        sig = [
            r
            for r in have
            if summaries[r][t]["spearman"]["rho"] > 0 and summaries[r][t]["spearman"]["p"] < SPEARMAN_ALPHA
        ]
        rhos = ", ".join(f"{r} {summaries[r][t]['spearman']['rho']:+.2f}" for r in have)
        if sig:
            lines.append(
                f"- Table {t}, the ranking of the 12 cells: positively rank-correlated with the paper's "
                f"(p < {SPEARMAN_ALPHA:g}) for {', '.join(sig)}; rho: {rhos}."
            )
        else:
            lines.append(
                f"- Table {t}, the ranking of the cells: **no reading** reproduces the paper's ranking "
                f"(no positive rank correlation at p < {SPEARMAN_ALPHA:g}); rho: {rhos}."
            )
    rg = rnd["readings"]
    easy = [r for r in order if r in rg]
    if easy:
        lines.append(
            "- Before any search, random genotypes solve: "
            + ", ".join(f"{r} {100 * rg[r]['solve_rate']:.1f}%" for r in [*REFERENCE, *easy] if r in rg)
            + " (the first two: the correct physics)."
        )
    return lines


def readings_figure(path: Path, order: list[str], found: dict) -> bool:
    """Our cell means against the paper's, log-log, one marker per reading, one panel per table."""
    plt = plt_module()
    tables = [t for t in TABLE_INITS if any(t in found[r] for r in order)]
    if not tables:
        return False
    fig, axes = plt.subplots(1, len(tables), figsize=(5.2 * len(tables), 4.6), squeeze=False)
    markers = "osD^v<>"
    for ax, t in zip(axes[0], tables, strict=True):
        lo, hi = math.inf, 0.0
        for i, r in enumerate(order):
            pts = [
                (c.paper, st["mean"])
                for c, st in found[r].get(t, {}).values()
                if c.paper and st.get("mean") is not None
            ]
            if not pts:
                continue
            x, y = np.array(pts, dtype=float).T
            ax.scatter(x, y, marker=markers[i % len(markers)], s=22, alpha=0.8, label=r)
            lo, hi = min(lo, x.min(), y.min()), max(hi, x.max(), y.max())
        if hi > 0:
            ax.plot([lo / 2, hi * 2], [lo / 2, hi * 2], color="grey", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("paper: mean evaluations")
        ax.set_ylabel("ours: mean evaluations (failures at the budget)")
        ax.set_title(f"Table {t}: one point per cell; dashed: ours = paper", fontsize=9)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
