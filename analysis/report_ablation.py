"""What CGPANN needs (issue 26): the ablation's summary, from whichever ablation run files exist.

Every ``python -m analysis.sweep --ablation ...`` (running or ``--report-only``) writes ``report.md`` and
``report.json`` (this section) and ``fig-sensitivity-<operator>.png`` into the ablation folder, beside the
per-seed-set listings ``report-<seeds>.md`` (analysis/sweep.py). It reads every cell of the ablation
(``AB-*``) and of the sensitivity (``SENS-*``, analysis/cells.py ``SENSITIVITY``) on both seed sets, using
only cells whose runs are complete on a seed set, so it fills in as contexts and held-out seeds are added.

The hybrid's rows are also split into solved and failed runs (``hybrid_split``: median evaluations, share of the
evaluations spent in weight tunings, tunings per run), which says whether a failed run stalled without tunings or
was tuned again and again.

Read top to bottom: the targets, the rules (which row tuning chose, the targets check, the closest
operator), the sensitivity figures, the section's text, the file. The rules work on run summaries
(rows: a cell, its statistics from analysis.sweep.group_stats, its evaluations), not on run files.

The rules:
- tuning seeds choose, held-out seeds report: per context the *chosen* row is the complete tuning row of the
  ablation (``AB-*``; the sensitivity's ``SENS-*`` rows describe and are not candidates) with the lowest mean
  evaluations (failures at the budget), then most successes, then the cell id;
  the targets check uses that row's held-out runs when they are complete, otherwise its tuning runs,
  marked "provisional (tuning seeds)";
- the *closest operator* is, on the same seed set, the complete row with an operator (not ``tuned``,
  not ``paper``) with the lowest mean evaluations, then most successes, then the cell id: the mean is
  the targets' quantity, and it already counts every failure at the budget;
- the *preset* (``--preset tuned``, issue 26's "update where a combination wins on held-out seeds") changes in a
  context only when the chosen row is an operator row and, on the held-out seeds, its mean is lower than
  ``tuned``'s with a permutation p < ALPHA and it solves at least as many runs. That is one comparison per
  context, fixed by the tuning seeds before the held-out runs exist, so it needs no correction; ``preset_verdicts``.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from analysis.cells import (
    ABLATION_CONTEXTS,
    CONTEXT_TEXT,
    OPERATOR_COMBOS,
    RANGE_COMBOS,
    RANGE_CONTEXTS,
    SENSITIVITY,
    excluded_combos,
)
from analysis.markdown import stats_cells
from cgpann.stats import fisher_exact, permutation_test_means

if TYPE_CHECKING:  # matplotlib is imported only when a figure is drawn
    from matplotlib.figure import Figure

SEED_SETS = ("tuning", "heldout")
SEED_TEXT = {"tuning": "tuning seeds 0-49", "heldout": "held-out seeds 1000-1049"}
REFERENCE_COMBOS = ("tuned", "paper")  # the reference rows: no operator
ALPHA = 0.05


@dataclass(frozen=True)
class Target:
    """One context's target (issue 26, Targets): mean evaluations, successes of 50 runs, generalization of 625."""

    mean: float
    successes: int
    generalization: float
    source: str

    def text(self) -> str:
        """The target in words."""
        return f"mean <= {self.mean:,.0f} with >= {self.successes}/50 solved, generalization >= {self.generalization:g}"


# The CMA-ES means are results/table4-analytic's (seeds 0-49); the generalization figures are issue 13's held-out
# tuned CGPANN (results/sweep/report.md). The issue sets no target for the paper task from the zero start.
TARGETS = {
    "canonical": Target(
        2_400, 49, 194, "3x CMA-ES's 787 on the canonical task; issue 13's tuned CGPANN generalized 194"
    ),
    "paper-t4": Target(
        5_400, 50, 325, "3x CMA-ES's 1,787 on the paper task, canonical start; issue 13's tuned CGPANN generalized 325"
    ),
}


def rows_of(rows_by_set: dict[str, dict[str, list[dict]]], seed_set: str, ctx: str, prefix: str) -> list[dict]:
    """A context's rows on a seed set whose cell ids start with prefix (``AB-``, ``SENS-``, ``WR-``)."""
    return [r for r in rows_by_set.get(seed_set, {}).get(ctx, []) if r["cell"].id.startswith(prefix)]


def ablation_of(rows_by_set: dict[str, dict[str, list[dict]]], seed_set: str, ctx: str) -> list[dict]:
    """A context's ablation rows (``AB-*``) on a seed set: the candidates; the SENS-* rows only describe."""
    return rows_of(rows_by_set, seed_set, ctx, "AB-")


def combo_of(row: dict) -> str:
    """The combination name of a row's cell (``AB-``, ``SENS-`` or ``WR-<context>-<name>``)."""
    return row["cell"].id.partition("-")[2].removeprefix(f"{row['context']}-")


def complete(rows: list[dict]) -> list[dict]:
    """The rows whose runs are all done (their statistics exist)."""
    return [r for r in rows if r["stats"] is not None]


def rank_key(row: dict) -> tuple:
    """Lowest mean evaluations, then most successes, then the cell id."""
    return (row["stats"]["mean"], -row["stats"]["successes"], row["cell"].id)


def chosen_row(rows: list[dict]) -> dict | None:
    """The best complete row (``rank_key``); None when no row is complete."""
    done = complete(rows)
    return min(done, key=rank_key) if done else None


def closest_operator(rows: list[dict]) -> dict | None:
    """The complete operator row (not tuned, not paper) with the lowest mean, then most successes; None if none."""
    return chosen_row([r for r in rows if combo_of(r) not in REFERENCE_COMBOS])


def check_target(target: Target, st: dict) -> dict:
    """Each part of the target against a row's statistics: met or not, and by how much."""
    need = target.successes * st["runs"] / 50  # the target's share of the runs (50 runs: the issue's count)
    gen = st.get("generalization_mean")
    parts = {
        "mean": {"value": st["mean"], "target": target.mean, "met": st["mean"] <= target.mean},
        "successes": {"value": st["successes"], "of": st["runs"], "target": need, "met": st["successes"] >= need},
        "generalization": {
            "value": gen,
            "target": target.generalization,
            "met": gen is not None and gen >= target.generalization,
        },
    }
    parts["mean"]["over"] = max(0.0, st["mean"] - target.mean)
    parts["mean"]["ratio"] = st["mean"] / target.mean
    return {"met": all(p["met"] for p in parts.values()), "parts": parts}


def targets_check(rows_by_set: dict[str, dict[str, list[dict]]]) -> list[dict]:
    """Per context with complete tuning rows: the chosen row, the seed set that reports it, the check, the closest."""
    out = []
    for ctx in ABLATION_CONTEXTS:
        tuning = ablation_of(rows_by_set, "tuning", ctx)
        chosen = chosen_row(tuning)
        if chosen is None:
            continue
        held = {r["cell"].id: r for r in complete(ablation_of(rows_by_set, "heldout", ctx))}
        seed_set = "heldout" if chosen["cell"].id in held else "tuning"
        row = held.get(chosen["cell"].id, chosen)
        pool = list(held.values()) if seed_set == "heldout" else tuning
        target = TARGETS.get(ctx)
        out.append(
            {
                "context": ctx,
                "chosen": chosen["cell"].id,
                "seed_set": seed_set,
                "provisional": seed_set == "tuning",
                "stats": row["stats"],
                "tuning_stats": chosen["stats"],
                "target": target,
                "check": check_target(target, row["stats"]) if target else None,
                "closest": closest_operator(pool),
                "closest_check": None,
            }
        )
        c = out[-1]
        if target and c["closest"] is not None:
            c["closest_check"] = check_target(target, c["closest"]["stats"])
    return out


def preset_verdicts(rows_by_set: dict[str, dict[str, list[dict]]]) -> list[dict]:
    """Per context with a tuning choice: does the chosen combination replace the tuned preset (the module's rule)."""
    out = []
    for ctx in ABLATION_CONTEXTS:
        chosen = chosen_row(ablation_of(rows_by_set, "tuning", ctx))
        if chosen is None:
            continue
        combo = combo_of(chosen)
        v = {"context": ctx, "chosen": chosen["cell"].id, "combo": combo, "p": None, "stats": None, "tuned": None}
        held = {combo_of(r): r for r in complete(ablation_of(rows_by_set, "heldout", ctx))}
        if combo in REFERENCE_COMBOS:
            v.update(verdict="stays", why=f"the tuning seeds chose {combo} itself")
        elif combo not in held or "tuned" not in held:
            missing = [c for c in (combo, "tuned") if c not in held]
            v.update(verdict="waiting", why="no complete held-out runs of " + " and ".join(missing))
        else:
            v.update(held_out_verdict(held[combo], held["tuned"], "tuned", ALPHA))
            v["tuned"] = v.pop("ref_stats")
        out.append(v)
    return out


def held_out_verdict(row: dict, ref: dict, ref_name: str, alpha: float) -> dict:
    """The preset rule's held-out test of a row against the preset's: a lower mean at permutation p < alpha, and at
    least as many solved ("changes"; else "stays"), with the p-value, both rows' statistics and the reason."""
    st, rs = row["stats"], ref["stats"]
    p = permutation_test_means(row["evals"], ref["evals"])
    lower = st["mean"] < rs["mean"] and p < alpha
    enough = st["successes"] >= rs["successes"]
    why = (
        f"held-out mean {fmt(st['mean'])} against {ref_name}'s {fmt(rs['mean'])}, permutation p = {p:.2g}"
        f"{' <' if p < alpha else ' >='} {alpha:g}; {st['successes']}/{st['runs']} solved against "
        f"{rs['successes']}/{rs['runs']}"
    )
    return {"verdict": "changes" if lower and enough else "stays", "why": why, "p": p, "stats": st, "ref_stats": rs}


# ---------------------------------------------------------------------------------------
# Round 2: the weight range (analysis/cells.py RANGE_COMBOS), declared before its runs
# ---------------------------------------------------------------------------------------

# Round 2 is a second look at the held-out seeds of its contexts (round 1's preset verdicts were the first), so
# its one comparison per context is held to ALPHA / 2 (Bonferroni over the two looks).
RANGE_ALPHA = ALPHA / 2


def range_of(rows_by_set: dict[str, dict[str, list[dict]]], seed_set: str, ctx: str) -> list[dict]:
    """A context's round-2 rows (``WR-*``) on a seed set."""
    return rows_of(rows_by_set, seed_set, ctx, "WR-")


def preset_row_id(ctx: str, verdicts: list[dict]) -> str:
    """The cell whose setting ``--preset tuned`` runs after round 1: the chosen AB row if it changed, else tuned."""
    v = next((v for v in verdicts if v["context"] == ctx), None)
    return v["chosen"] if v is not None and v["verdict"] == "changes" else f"AB-{ctx}-tuned"


def range_verdicts(rows_by_set: dict[str, dict[str, list[dict]]], verdicts: list[dict]) -> list[dict]:
    """Round 2's rule per RANGE_CONTEXTS context: does the round's choice replace the preset (module comment).

    The choice: once every WR cell of the context is complete on the tuning seeds, the one with the lowest mean
    (then most successes). It changes the preset only if, on the held-out seeds, its mean is lower than the preset
    row's (round 1's result: tuned, or round 1's winner) with permutation p < RANGE_ALPHA and it solves at least
    as many runs.
    """
    out = []
    for ctx in RANGE_CONTEXTS:
        ref_id = preset_row_id(ctx, verdicts)
        tuning = range_of(rows_by_set, "tuning", ctx)
        v = {"context": ctx, "chosen": None, "reference": ref_id, "p": None, "stats": None, "ref_stats": None}
        if len(complete(tuning)) < len(RANGE_COMBOS):
            v.update(
                verdict="waiting",
                why=f"{len(complete(tuning))} of {len(RANGE_COMBOS)} WR cells complete on the tuning seeds",
            )
            out.append(v)
            continue
        chosen = chosen_row(tuning)
        v["chosen"] = chosen["cell"].id
        held = {r["cell"].id: r for r in complete(rows_by_set.get("heldout", {}).get(ctx, []))}
        missing = [c for c in (v["chosen"], ref_id) if c not in held]
        if missing:
            v.update(verdict="waiting", why="no complete held-out runs of " + " and ".join(missing))
        else:
            v.update(held_out_verdict(held[v["chosen"]], held[ref_id], ref_id, RANGE_ALPHA))
        out.append(v)
    return out


def range_lines(rows_by_set: dict[str, dict[str, list[dict]]], verdicts: list[dict], ranges: list[dict]) -> list[str]:
    """The report's round-2 section: the rule, each context's WR rows beside tuned on both seed sets, the verdicts.

    ``verdicts``, ``ranges``: preset_verdicts' and range_verdicts' of these rows.
    """
    L = [
        "### Round 2: the network's weight range",
        "",
        "Every CMA-ES and CoSyNE champion of Table IV on the canonical task uses weights beyond +-1, where CGPANN's "
        "network weights were confined to [-1, 1]. `--weight-range R` makes a network weight R times its gene "
        "(genes, mutation and CMA-ES tuning stay in [-1, 1]). Cells `WR-<context>-<name>` (analysis/cells.py "
        "`RANGE_COMBOS`), run by `python -m analysis.sweep --ablation --seeds tuning --cells 'WR-*'`.",
        "",
        f"The rule, declared before these runs: once a context's {len(RANGE_COMBOS)} WR cells are complete on the "
        "tuning seeds, the one with the lowest mean (then most successes) is the round's choice and runs on the "
        "held-out seeds. It replaces the preset only if its held-out mean is lower than the preset row's (round 1's "
        f"result) with permutation p < {RANGE_ALPHA:g} (0.05 halved: the second look at these held-out seeds) and it "
        "solves at least as many runs.",
        "",
    ]
    for ctx in RANGE_CONTEXTS:
        refs = (f"AB-{ctx}-tuned", preset_row_id(ctx, verdicts))  # tuned, and round 1's winner where it changed
        for seed_set in ("tuning", "heldout"):
            rs = range_of(rows_by_set, seed_set, ctx)
            if seed_set == "heldout":  # only the round's choice runs there
                rs = [r for r in rs if r["done"]]
            if not rs:
                continue
            ref = [r for r in complete(ablation_of(rows_by_set, seed_set, ctx)) if r["cell"].id in refs]
            lines, _ = ablation_table(ctx, ref + rs)
            L += [f"{CONTEXT_TEXT[ctx]}, {SEED_TEXT[seed_set]}:", "", *lines, ""]
    L += [
        "| context | chosen on tuning seeds | against | verdict | why | target (issue 26) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for v in ranges:
        t = range_target(rows_by_set, v)
        tgt = "-" if t is None else f"{t['target'].text()}: {check_text(t)} ({t['seeds']})"
        L.append(f"| {v['context']} | {v['chosen'] or '-'} | {v['reference']} | {v['verdict']} | {v['why']} | {tgt} |")
    return [*L, ""]


def range_target(rows_by_set: dict[str, dict[str, list[dict]]], v: dict) -> dict | None:
    """Round 2's choice against its context's target: on its held-out runs when complete, else provisional."""
    target = TARGETS.get(v["context"])
    if target is None or v["chosen"] is None:
        return None
    for seed_set, seeds in (("heldout", SEED_TEXT["heldout"]), ("tuning", "provisional, tuning seeds")):
        r = next(
            (r for r in complete(range_of(rows_by_set, seed_set, v["context"])) if r["cell"].id == v["chosen"]), None
        )
        if r is not None:
            return {"target": target, "check": check_target(target, r["stats"]), "seeds": seeds, "stats": r["stats"]}
    return None


def range_answer(rows_by_set: dict[str, dict[str, list[dict]]], ranges: list[dict]) -> str:
    """Round 2's sentences of the answer: each context's choice, its figures, target and verdict."""
    parts = []
    for v in ranges:
        t = range_target(rows_by_set, v)
        if t is None:
            continue
        st = t["stats"]
        s = (
            f"Round 2, the weight range, on {v['context']}: the tuning seeds chose {v['chosen']}, "
            f"{mean_ci(st)} evaluations, {st['successes']}/{st['runs']} solved ({t['seeds']}); target: {check_text(t)}"
        )
        if v["verdict"] == "changes":
            s += f"; `--preset tuned` now adds its fields ({v['why']})"
        elif v["verdict"] == "stays":
            s += f"; `--preset tuned` stays ({v['why']})"
        parts.append(s + ".")
    return " ".join(parts)


# ---------------------------------------------------------------------------------------
# Sensitivity figures
# ---------------------------------------------------------------------------------------


def sensitivity_id(ctx: str, name: str) -> str:
    """The cell of a sensitivity point: the ablation's own cell where it runs that value, else the SENS- cell."""
    return f"AB-{ctx}-{name}" if name in OPERATOR_COMBOS else f"SENS-{ctx}-{name}"


# The seed sets the sensitivity is drawn on: the tuning seeds, where the SENS-* cells run. Sensitivity describes
# the search around the chosen values; it chooses nothing and reports no target, so it needs no held-out runs
# (and a held-out series would be the ablation's middle value alone).
SENSITIVITY_SEEDS = ("tuning",)


def sensitivity_series(rows_by_set: dict[str, dict[str, list[dict]]], op: str) -> list[dict]:
    """The operator's series (a context on the tuning seeds) with at least one complete point, points by value."""
    _, _, _, points = SENSITIVITY[op]
    series = []
    for seed_set in SENSITIVITY_SEEDS:
        for ctx in ABLATION_CONTEXTS:
            by_id = {r["cell"].id: r for r in rows_by_set.get(seed_set, {}).get(ctx, [])}
            pts = []
            for value, name in sorted(points.items()):
                cid = sensitivity_id(ctx, name)
                row = by_id.get(cid)
                pts.append({"value": value, "cell": cid, "stats": row["stats"] if row else None})
            if any(p["stats"] for p in pts):
                tuned = by_id.get(f"AB-{ctx}-tuned")
                series.append(
                    {"context": ctx, "seed_set": seed_set, "points": pts, "tuned": tuned["stats"] if tuned else None}
                )
    return series


def missing_cells(series: list[dict]) -> list[str]:
    """The points of the series without complete runs, as ``cell (seed set)``."""
    return [f"{p['cell']} ({s['seed_set']})" for s in series for p in s["points"] if p["stats"] is None]


def dodge(i: int, n: int) -> float:
    """The factor that moves series i of n sideways on the log axis, so points at one value do not hide each other."""
    return 10 ** (0.025 * (i - (n - 1) / 2))


def sensitivity_plot(op: str, series: list[dict]) -> tuple[Figure, list[str]]:
    """The figure of one operator: mean evaluations [95% CI] against the parameter, successes annotated."""
    from analysis.figures import plt_module

    plt = plt_module()
    field, text, _, _ = SENSITIVITY[op]
    fig, ax = plt.subplots(figsize=(10, 4.8))
    for i, s in enumerate(series):
        pts = [p for p in s["points"] if p["stats"]]
        x = [p["value"] * dodge(i, len(series)) for p in pts]
        y = [p["stats"]["mean"] for p in pts]
        ci = [p["stats"].get("ci95") or (p["stats"]["mean"], p["stats"]["mean"]) for p in pts]
        err = [[m - lo for m, (lo, _) in zip(y, ci, strict=True)], [hi - m for m, (_, hi) in zip(y, ci, strict=True)]]
        line = ax.errorbar(
            x,
            y,
            yerr=err,
            marker="s" if s["seed_set"] == "heldout" else "o",
            capsize=4,
            label=f"{s['context']}, {SEED_TEXT[s['seed_set']]}",
        )
        if s.get("tuned"):
            ax.axhline(
                s["tuned"]["mean"],
                ls="--",
                lw=1,
                color=line[0].get_color(),
                label=f"{s['context']} tuned (no operator), {SEED_TEXT[s['seed_set']]}",
            )
        for p, xv, yv in zip(pts, x, y, strict=True):
            ax.annotate(
                f"{p['stats']['successes']}/{p['stats']['runs']}", (xv, yv), textcoords="offset points", xytext=(6, 6)
            )
    values = sorted(SENSITIVITY[op][3])
    ax.set_xscale("log")
    ax.set_xlim(values[0] / 1.5, values[-1] * 1.6)  # room right of the last points for their labels
    ax.set_xticks(values, [f"{v:g}" for v in values])
    ax.minorticks_off()
    ax.set_xlabel(f"{text} ({field})")
    ax.set_ylabel("mean evaluations (failures at the budget)")
    ax.yaxis.set_major_formatter(plt.FuncFormatter(lambda v, _: f"{v:,.0f}"))
    ax.set_title(f"Sensitivity: {text}; labels: runs solved")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.subplots_adjust(left=0.09, right=0.66, top=0.9)
    missing = missing_cells(series)
    if missing:
        fig.text(0.01, 0.01, "missing (no complete runs): " + ", ".join(missing), fontsize=7, wrap=True)
        fig.subplots_adjust(bottom=0.25)
    return fig, missing


def write_sensitivity_figure(path: Path, op: str, series: list[dict]) -> list[str]:
    """Draw and save one operator's figure; returns the missing cells it names."""
    if not series:
        raise ValueError(f"sensitivity figure {op!r}: no cell has complete runs; nothing to draw")
    from analysis.figures import plt_module

    fig, missing = sensitivity_plot(op, series)
    fig.savefig(path, dpi=110)
    plt_module().close(fig)
    return missing


# ---------------------------------------------------------------------------------------
# The section's text
# ---------------------------------------------------------------------------------------


def fmt(v: float | None) -> str:
    """A number with thousands separators, or a dash."""
    return "-" if v is None else f"{v:,.0f}"


def mean_ci(st: dict) -> str:
    """mean [CI] of a row's statistics."""
    ci = st.get("ci95")
    return fmt(st["mean"]) + (f" [{fmt(ci[0])}, {fmt(ci[1])}]" if ci else "")


def figures_set(rows_by_set: dict[str, dict[str, list[dict]]], ctx: str) -> str | None:
    """The seed set a context's figures come from: held-out if any row is complete there, else tuning, else None."""
    for seed_set in ("heldout", "tuning"):
        if complete(ablation_of(rows_by_set, seed_set, ctx)):
            return seed_set
    return None


def check_text(c: dict) -> str:
    """The targets-check cells of one context: met, or short by how much on which part."""
    if c["check"] is None:
        return "no target (the issue sets none for this context)"
    if c["check"]["met"]:
        return "met"
    p = c["check"]["parts"]
    short = []
    if not p["mean"]["met"]:
        short.append(f"mean {p['mean']['ratio']:.1f}x the target ({fmt(p['mean']['over'])} over)")
    if not p["successes"]["met"]:
        short.append(f"{p['successes']['value']}/{p['successes']['of']} solved, {p['successes']['target']:g} needed")
    if not p["generalization"]["met"]:
        short.append(f"generalization {fmt(p['generalization']['value'])} < {p['generalization']['target']:g}")
    return "not met: " + "; ".join(short)


def closest_text(c: dict) -> str:
    """The closest operator row of a context, with its mean as a multiple of the target."""
    r = c["closest"]
    if r is None:
        return "no operator row complete"
    st = r["stats"]
    tail = f", {c['closest_check']['parts']['mean']['ratio']:.1f}x the target" if c["closest_check"] else ""
    return f"{r['cell'].id} ({r['cell'].label}): {mean_ci(st)}, {st['successes']}/{st['runs']}{tail}"


def answer(
    rows_by_set: dict[str, dict[str, list[dict]]],
    checks: list[dict],
    verdicts: list[dict],
    ranges: list[dict] | None = None,
) -> str:
    """The one-paragraph answer, generated from the rows (each claim one the table above shows).

    ``checks``: targets_check's; ``verdicts``: preset_verdicts'; ``ranges``: range_verdicts' (all of these rows).
    """
    by_ctx = {c["context"]: c for c in checks}
    verdicts = {v["context"]: v for v in verdicts}
    later = {v["context"] for v in ranges or [] if v["verdict"] == "changes"}  # round 2 changed the preset there
    parts = []
    for ctx in ABLATION_CONTEXTS:
        seed_set = figures_set(rows_by_set, ctx)
        if seed_set is None:
            continue
        rs = complete(ablation_of(rows_by_set, seed_set, ctx))
        ref = next((r for r in rs if combo_of(r) == "tuned"), None)
        where = SEED_TEXT[seed_set] + (
            ", provisional: tuning seeds choose, they do not report" * (seed_set == "tuning")
        )
        if ref is None:
            parts.append(f"On {ctx} ({where}) the tuned row is not complete, so no operator is tested.")
            continue
        tests = tests_vs_tuned(ctx, rs)
        ops = [r for r in rs if combo_of(r) not in REFERENCE_COMBOS]
        defined = ablation_of(rows_by_set, seed_set, ctx)
        done = [r for r in defined if r["stats"] is not None]
        so_far = (
            f", {len(done)} of its {len(defined)} ablation cells complete so far" if len(done) < len(defined) else ""
        )
        better = [r for r in ops if tests[r["cell"].id][1] < ALPHA and r["stats"]["mean"] < ref["stats"]["mean"]]
        worse = [r for r in ops if tests[r["cell"].id][1] < ALPHA and r["stats"]["mean"] > ref["stats"]["mean"]]
        s = (
            f"On {ctx} ({where}{so_far}; {len(ops)} operator row{'s' * (len(ops) != 1)} against tuned's {mean_ci(ref['stats'])} evaluations, "
            f"{ref['stats']['successes']}/{ref['stats']['runs']} solved; permutation tests at p < {ALPHA}, "
            f"not corrected for the {len(ops)} comparison{'s' * (len(ops) != 1)}): "
        )
        if better:
            s += "lower mean with " + ", ".join(
                f"{combo_of(r)} ({fmt(r['stats']['mean'])}, p = {tests[r['cell'].id][1]:.2g})" for r in better
            )
        elif ops:
            lo = min(ops, key=rank_key)
            s += (
                f"no operator lowers the mean detectably; the lowest is {combo_of(lo)} "
                f"({mean_ci(lo['stats'])}, {lo['stats']['successes']}/{lo['stats']['runs']}, "
                f"p = {tests[lo['cell'].id][1]:.2g})"
            )
        else:
            s += "no operator row is complete"
        if worse:
            s += "; higher mean with " + ", ".join(combo_of(r) for r in worse)
        c = by_ctx.get(ctx)
        if c is not None and c["check"] is not None:
            s += f". Target ({c['target'].text()}): {check_text(c)}"
            s += " (provisional, tuning seeds)" if c["provisional"] else f" ({SEED_TEXT[c['seed_set']]})"
        v = verdicts.get(ctx)
        if v is not None and v["verdict"] == "changes":
            s += f". `--preset tuned` now adds {v['combo']}"
        elif v is not None and v["verdict"] == "stays":
            s += f". {'Round 1 left `--preset tuned` as it was' if ctx in later else '`--preset tuned` stays'} ({v['why']})"
            s += "; round 2 changed it (below)" if ctx in later else ""
        parts.append(s + ".")
    return " ".join(parts) if parts else "No ablation cell has complete runs yet: nothing to answer."


def beside_lines(
    rows_by_set: dict[str, dict[str, list[dict]]],
    beside: dict[str, list[dict]],
    verdicts: list[dict],
    ranges: list[dict] | None = None,
) -> list[str]:
    """The held-out CGPANN rows of each context beside the other methods' committed cells on the same terms.

    ``ranges``: round 2's verdicts (range_verdicts); its choice is listed once its held-out runs are complete.
    """
    verdicts = {v["context"]: v for v in verdicts}
    ranges_of = {v["context"]: v for v in ranges or []}
    L = [
        "### Beside the other methods",
        "",
        "CGPANN on the held-out seeds (the tuned reference, the row the tuning seeds chose, the closest operator), "
        "and the other methods' committed cells on the same task, start, budget and goal (seeds 0-49; analytic "
        "cells only). A context appears once its held-out tuned row is complete.",
        "",
        "| context | method | seeds | successes | mean [95% CI] | median | mean of successful | generalization |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    n = len(L)
    for ctx in ABLATION_CONTEXTS:
        held = {combo_of(r): r for r in complete(ablation_of(rows_by_set, "heldout", ctx))}
        if "tuned" not in held or ctx not in beside:
            continue
        v = verdicts.get(ctx)
        closest = closest_operator(list(held.values()))
        rv = ranges_of.get(ctx)
        ranged = {r["cell"].id: r for r in complete(range_of(rows_by_set, "heldout", ctx))}
        round2 = rv is not None and rv["chosen"] in ranged
        changes2 = round2 and rv["verdict"] == "changes"
        changes = v is not None and v["verdict"] == "changes" and not changes2
        picks = {"tuned": "the sweep's setting" + ("" if changes or changes2 else ", the preset")}
        if v is not None and v["combo"] in held and v["combo"] != "tuned":
            picks[v["combo"]] = "chosen on tuning seeds" + (", the preset" if changes else "")
        if closest is not None and combo_of(closest) not in picks:
            picks[combo_of(closest)] = "closest operator on these seeds"
        for combo, why in picks.items():
            r = held[combo]
            L.append(f"| {ctx} | CGPANN {combo} ({why}) | {SEED_TEXT['heldout']} | {stats_cells(r['stats'])} |")
        if round2:
            r, why = ranged[rv["chosen"]], "round 2's choice" + (", the preset" if changes2 else "")
            L.append(f"| {ctx} | CGPANN {combo_of(r)} ({why}) | {SEED_TEXT['heldout']} | {stats_cells(r['stats'])} |")
        L += [f"| {ctx} | {b['method']} | {b['seeds']} | {stats_cells(b['stats'])} |" for b in beside[ctx]]
    if len(L) == n:
        L.append("| (no context has a complete held-out tuned row yet) | | | | | | | |")
    return [*L, ""]


def hybrid_split(row: dict) -> dict:
    """Where a hybrid row's evaluations went, solved and failed runs apart: median, tuning share, tunings."""
    out = {"cell": row["cell"].id, "runs": len(row["evals"])}
    for part, want in (("solved", True), ("failed", False)):
        rs = [(e, r["tuning"] or {}) for e, r in zip(row["evals"], row["runs"], strict=True) if r["success"] == want]
        out[part] = {
            "runs": len(rs),
            "median_evaluations": statistics.median(e for e, _ in rs) if rs else None,
            "tuning_share": statistics.fmean(t.get("evaluations", 0) / e for e, t in rs) if rs else None,
            "tunings": statistics.fmean(t.get("tunings", 0) for _, t in rs) if rs else None,
        }
    return out


def hybrid_lines(rows_by_set: dict[str, dict[str, list[dict]]]) -> list[str]:
    """Per complete hybrid row (CMA-ES weight tuning) and its context's tuned row: solved and failed runs apart."""
    L = [
        "### Where the hybrid's evaluations go",
        "",
        "Solved and failed runs apart (every complete row with CMA-ES weight tuning, and the tuned row beside it): "
        "runs, median evaluations, the mean share of a run's evaluations spent in weight tunings, tunings per run. "
        "A failed run that spends little in tunings stalled with a parent that stopped improving (tuning on "
        "improvement then never runs); one that spends much had its weights tuned again and again and still failed: "
        "weight search did not rescue that topology.",
        "",
        "| seeds | cell | solved: runs, median | solved: tuning share, tunings | failed: runs | failed: tuning share, "
        "tunings |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    n = len(L)

    def share(x: dict, tuned: bool) -> str:
        return "no tuning" if tuned else "-" if x["runs"] == 0 else f"{x['tuning_share']:.0%}, {x['tunings']:.1f}"

    for seed_set in SEED_SETS:
        for ctx in ABLATION_CONTEXTS:
            rs = [r for r in complete(rows_by_set.get(seed_set, {}).get(ctx, [])) if r.get("runs")]
            hyb = [r for r in rs if getattr(r["cell"].config, "tune_weights", "none") != "none"]
            ref = [r for r in rs if combo_of(r) == "tuned"]
            if not hyb:
                continue
            for r in ref + hyb:
                h = hybrid_split(r)
                ok, bad = h["solved"], h["failed"]
                med = "-" if ok["runs"] == 0 else f"{ok['runs']}, {fmt(ok['median_evaluations'])}"
                L.append(
                    f"| {SEED_TEXT[seed_set]} | {r['cell'].id} | {med} | {share(ok, r in ref)} | {bad['runs']} "
                    f"| {share(bad, r in ref)} |"
                )
    if len(L) == n:
        L.append("| (no complete hybrid row yet) | | | | | |")
    return [*L, ""]


class Decisions(NamedTuple):
    """What the rules decide from the rows, computed once per report: the targets checks and both rounds' verdicts."""

    checks: list[dict]  # targets_check
    preset: list[dict]  # preset_verdicts (round 1)
    ranges: list[dict]  # range_verdicts (round 2)


def decide(rows_by_set: dict[str, dict[str, list[dict]]]) -> Decisions:
    """The targets checks and both rounds' verdicts of these rows."""
    preset = preset_verdicts(rows_by_set)
    return Decisions(targets_check(rows_by_set), preset, range_verdicts(rows_by_set, preset))


def needs_section(
    rows_by_set: dict[str, dict[str, list[dict]]],
    figures: dict[str, tuple[str, list[str]]] | None,
    beside: dict[str, list[dict]] | None = None,
    decided: Decisions | None = None,
) -> list[str]:
    """The section's Markdown lines; ``figures``: per operator, (file name, missing cells) drawn; None: not drawn.

    ``beside``: per context, the other methods' committed rows on the same terms (analysis.sweep.ablation_beside);
    ``decided``: decide(rows_by_set), when the caller has it.
    """
    checks, verdicts, ranges = decided or decide(rows_by_set)
    held = any(complete(rs) for rs in rows_by_set.get("heldout", {}).values())
    L = ["## What CGPANN needs", ""]
    if held:
        L.append(
            "Held-out runs exist: where a context has them, its table below is on held-out seeds 1000-1049 (the "
            "figures); the tuning seeds' table, which chose the rows to hold out, is report-tuning.md."
        )
    else:
        L.append(
            "No held-out runs yet: every table and figure below is on tuning seeds 0-49. Tuning seeds choose, "
            "they do not report: these are not the issue's figures, and every targets check is provisional."
        )
    tail = range_answer(rows_by_set, ranges)
    L += ["", "### The answer", "", answer(rows_by_set, checks, verdicts, ranges) + (" " + tail if tail else ""), ""]
    for ctx in ABLATION_CONTEXTS:
        seed_set = figures_set(rows_by_set, ctx)
        L += [f"### {CONTEXT_TEXT[ctx]}", ""]
        if left := excluded_combos(ctx):
            for why in dict.fromkeys(left.values()):
                names = ", ".join(n for n, w in left.items() if w == why)
                L += [f"Not run on this task: {names} ({why}).", ""]
        if seed_set is None:
            L += [f"No complete cells yet (`python -m analysis.sweep --ablation --cells 'AB-{ctx}-*'`).", ""]
            continue
        rs = complete(ablation_of(rows_by_set, seed_set, ctx))
        lines, _ = ablation_table(ctx, rs)
        L += [f"{SEED_TEXT[seed_set]}, complete cells only (all cells: report-{seed_set}.md).", "", *lines, ""]
    L += [
        "### Targets (issue 26)",
        "",
        "The row is the one the tuning seeds chose (lowest mean, then most successes), reported on its held-out "
        "runs when they are complete, else provisional on its tuning runs. Closest operator: on the same seeds, the "
        "operator row (not tuned, not paper) with the lowest mean, then most successes.",
        "",
        "| context | target | row (chosen on tuning seeds) | seeds | successes | mean [95% CI] | generalization "
        "| check | closest operator |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in checks:
        st = c["stats"]
        seeds = "provisional (tuning seeds)" if c["provisional"] else SEED_TEXT[c["seed_set"]]
        tgt = c["target"].text() if c["target"] else "-"
        t = c["tuning_stats"]
        chose = c["chosen"] + ("" if c["provisional"] else f" (tuning: {fmt(t['mean'])}, {t['successes']}/{t['runs']})")
        L.append(
            f"| {c['context']} | {tgt} | {chose} | {seeds} | {st['successes']}/{st['runs']} | {mean_ci(st)} "
            f"| {fmt(st.get('generalization_mean'))} | {check_text(c)} | {closest_text(c)} |"
        )
    if not checks:
        L.append("| (no context has complete tuning runs) | | | | | | | | |")
    L += ["", *[f"- {ctx}: {t.source}." for ctx, t in TARGETS.items()], ""]
    L += [
        "### The tuned preset",
        "",
        "`--preset tuned` changes in a context only when the row the tuning seeds chose is an operator row and, on "
        f"the held-out seeds, it has a lower mean than tuned (permutation p < {ALPHA}: one comparison per context, "
        "fixed before the held-out runs) and solves at least as many runs.",
        "",
        "| context | chosen on tuning seeds | verdict | why |",
        "| --- | --- | --- | --- |",
        *[f"| {v['context']} | {v['chosen']} | {v['verdict']} | {v['why']} |" for v in verdicts],
        "",
    ]
    if beside is not None:
        L += beside_lines(rows_by_set, beside, verdicts, ranges)
    L += hybrid_lines(rows_by_set)
    L += range_lines(rows_by_set, verdicts, ranges)
    L += [
        "### Per-operator sensitivity",
        "",
        "Each operator's main parameter at three values on the context's tuned setting (analysis/cells.py "
        "`SENSITIVITY`; the middle value is the ablation's own cell, the others are `SENS-*` cells, run by "
        "`python -m analysis.sweep --ablation --seeds tuning --cells 'SENS-<context>-*'`), on the tuning seeds "
        "0-49: sensitivity describes the search, it chooses nothing, so it has no held-out runs. Single active "
        "mutation has no parameter. Mean evaluations [95% CI] per value; p against tuned in report-tuning.md.",
        "",
    ]
    for op, (field, text, _, points) in SENSITIVITY.items():
        if figures is None:
            L.append(f"- {text} (`{field}` in {sorted(points)}): figures not drawn (--no-figures)")
        elif op in figures:
            name, missing = figures[op]
            L.append(f"- {text} (`{field}` in {sorted(points)}): ![{op}]({name})")
            if missing:
                L.append(f"  missing (no complete runs): {', '.join(missing)}")
        else:
            L.append(f"- {text} (`{field}` in {sorted(points)}): no cell has complete runs; no figure")
    return [*L, ""]


ABLATION_FORMAT = "cgpann-ablation/1"


def p_text(p: float | None) -> str:
    """A p-value as a table cell."""
    return "-" if p is None else f"{p:.2g}"


def tests_vs_tuned(ctx: str, rs: list[dict]) -> dict[str, tuple[float | None, float | None]]:
    """Per cell id, (Fisher p of the successes, permutation p of the mean) against the context's complete tuned row."""
    ref = next((r for r in rs if r["cell"].id == f"AB-{ctx}-tuned" and r["stats"]), None)
    out: dict[str, tuple[float | None, float | None]] = {}
    for r in rs:
        st = r["stats"]
        if ref is None or r is ref or st is None:
            out[r["cell"].id] = (None, None)
        else:
            fisher = fisher_exact(st["successes"], st["runs"], ref["stats"]["successes"], ref["stats"]["runs"])
            out[r["cell"].id] = (fisher, permutation_test_means(r["evals"], ref["evals"]))
    return out


ABLATION_TABLE_HEADER = [
    "| cell | setting | successes | mean [95% CI] | median | mean of successful | generalization (of 625) "
    "| Fisher p | permutation p |",
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
]


def ablation_table(ctx: str, rs: list[dict]) -> tuple[list[str], list[dict]]:
    """A context's ablation table (Markdown lines: every row tested against tuned) and its rows as JSON."""
    L, doc_rows = list(ABLATION_TABLE_HEADER), []
    tests = tests_vs_tuned(ctx, rs)
    for r in rs:
        cell, st = r["cell"], r["stats"]
        fisher, perm = tests[cell.id]
        if st is None:
            L.append(f"| {cell.id} | {cell.label} | {r['done']}/{len(r['seeds'])} runs done | | | | | | |")
        else:
            L.append(f"| {cell.id} | {cell.label} | {stats_cells(st)} | {p_text(fisher)} | {p_text(perm)} |")
        doc_rows.append(
            {
                "cell": cell.id,
                "context": ctx,
                "label": cell.label,
                "config": cell.config.as_dict(),
                "seeds": list(r["seeds"]),
                "runs_done": r["done"],
                "stats": st,
                "fisher_p_vs_tuned": fisher,
                "permutation_p_vs_tuned": perm,
            }
        )
    return L, doc_rows


def needs_report(
    out: Path,
    rows_by_set: dict[str, dict[str, list[dict]]],
    figures: bool = True,
    beside: dict[str, list[dict]] | None = None,
) -> list[Path]:
    """Write report.md / report.json (the section) and the sensitivity figures into out.

    ``rows_by_set``: per seed set ("tuning", "heldout"), per context, the rows analysis.sweep's
    ``ablation_rows`` reads from the folder's run files (this module reads no run file itself); ``beside``: the
    other methods' committed rows per context (analysis.sweep.ablation_beside).
    """
    import time

    from cgpann.jsonio import write_json
    from cgpann.provenance import versions

    written, drawn = [], {}
    decided = decide(rows_by_set)
    for op in SENSITIVITY:
        series = sensitivity_series(rows_by_set, op)
        if series and figures:
            p = out / f"fig-sensitivity-{op}.png"
            drawn[op] = (p.name, write_sensitivity_figure(p, op, series))
            written.append(p)
    L = [
        "# CGPANN operator ablation (issue 26): what CGPANN needs",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M')} by `python -m analysis.sweep --ablation` (any seeds and "
        "cells) from every complete cell in this folder, both seed sets. Analytic backend, RK4; means count a "
        "failed run at its budget; CIs are 95% bootstrap intervals; p-values against the context's `tuned` row "
        "on the same seeds (Fisher's exact test of the successes, permutation test of the means).",
        "",
        *needs_section(rows_by_set, drawn if figures else None, beside, decided),
    ]
    md = out / "report.md"
    md.write_text("\n".join(L))
    write_json(
        out / "report.json",
        {
            "format": ABLATION_FORMAT,
            "versions": versions(),
            "generated_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "targets": [
                {
                    "context": c["context"],
                    "chosen": c["chosen"],
                    "seed_set": c["seed_set"],
                    "provisional": c["provisional"],
                    "stats": c["stats"],
                    "target": None if c["target"] is None else vars(c["target"]),
                    "check": c["check"],
                    "closest": None if c["closest"] is None else c["closest"]["cell"].id,
                }
                for c in decided.checks
            ],
            "preset": [{k: v[k] for k in ("context", "chosen", "verdict", "why", "p")} for v in decided.preset],
            "range": [
                {k: v[k] for k in ("context", "chosen", "reference", "verdict", "why", "p")} for v in decided.ranges
            ],
            "figures": {op: {"file": f, "missing": m} for op, (f, m) in drawn.items()},
        },
    )
    return [md, out / "report.json", *written]
