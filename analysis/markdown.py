"""Markdown for every report: tables, numbers, confidence intervals, ratios, a cell's statistics as table cells.

The study's report (analysis/report.py and its sections), the readings' and Table IV's
sections, and the cross-validation report (analysis/crossval.py) write their tables
and figures with these, so a number reads the same in every report.
"""

from __future__ import annotations

import math
import re

import numpy as np

# ---------------------------------------------------------------------------------------
# Tables and numbers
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


def pct(v: float | None) -> str:
    """A fraction as a whole percentage, e.g. '42%'."""
    return "n/a" if v is None else f"{100 * v:.0f}%"


def times(v: float | None) -> str:
    """A ratio as '1.23x'."""
    return "n/a" if v is None else f"{v:,.2f}x"


def sig3(v: float) -> str:
    """A figure to three significant digits (the cross-validation's errors)."""
    return f"{v:.3g}"


# ---------------------------------------------------------------------------------------
# A cell's statistics as table cells
# ---------------------------------------------------------------------------------------


def runs_txt(st: dict, planned: int) -> str:
    """Runs finished, marked when fewer than planned (and how many of the missing ones raised an error)."""
    if st["runs"] == planned:
        return f"{st['runs']}"
    raised = f", {st['raised']} raised" if st.get("raised") else ""
    return f"{st['runs']}/{planned} (incomplete{raised})"


def method_row(label: str, st: dict, planned: int) -> list[str]:
    """The first cells of a method's row: label, runs, success, mean, its CI, median, mean of successful runs."""
    rate = "n/a" if st["success_rate"] is None else f"{st['successes']}/{st['runs']} ({100 * st['success_rate']:.0f}%)"
    return [
        label,
        runs_txt(st, planned),
        rate,
        num(st.get("mean")),
        ci(st.get("ci95")),
        num(st.get("median")),
        num(st.get("mean_successful")),
    ]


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


def blank_after_tables(text: str) -> str:
    """The Markdown with a blank line wherever a table's last row runs straight into other text."""
    return re.sub(r"^(\|.*\|)\n(?=[^|\n])", r"\1\n\n", text, flags=re.M)


def dash_num(v: float | None, digits: int = 0) -> str:
    """A number with thousands separators, or a dash (None, NaN): the sweep's tables."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:,.{digits}f}"


def stats_cells(st: dict) -> str:
    """successes | mean [CI] | median | mean of successful | generalization, as table cells."""
    ci = st.get("ci95")
    ci_t = f" [{dash_num(ci[0])}, {dash_num(ci[1])}]" if ci else ""
    return (
        f"{st['successes']}/{st['runs']} | {dash_num(st['mean'])}{ci_t} | {dash_num(st['median'])} | "
        f"{dash_num(st.get('mean_successful'))} | {dash_num(st.get('generalization_mean'))}"
    )
