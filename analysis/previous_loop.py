"""Keep a study folder's per-cell figures before its runs are replaced: ``previous-loop.json``.

    python -m analysis.previous_loop DIR --source-commit REV [--cells GLOB ...]

Reads ``DIR/report.json`` (written by analysis.study from the runs about to be replaced,
e.g. the runs of the Python loop before the compiled loop re-makes them) and writes
``DIR/previous-loop.json``: per run folder the success count, the mean and median
evaluations (failures at the budget) and every run's figures by seed. The next report
of DIR compares its runs with these, cell by cell (analysis.report.previous_loop_comparison).
Run it before re-running the study: the re-run's report overwrites report.json. An
existing previous-loop.json is never overwritten.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from cgpann.jsonio import write_json

FORMAT = "cgpann-previous-loop/1"


def previous_figures(report: dict, patterns: list[str] | None = None) -> dict[str, dict]:
    """Run folder -> its runs' figures, from a study's report.json (cells sharing a folder counted once)."""
    budget = int(report["settings"]["max_evals"])
    cells: dict[str, dict] = {}
    for cid, c in report["cells"].items():
        storage = c["storage"]
        if storage in cells or not c["runs"]:
            continue
        if patterns and not any(fnmatch.fnmatchcase(n, p) for p in patterns for n in (cid, storage)):
            continue
        evals = [min(int(r["evaluations"]), budget) for r in c["runs"]]
        cells[storage] = {
            "runs": len(evals),
            "successes": sum(bool(r["success"]) for r in c["runs"]),
            "mean": float(np.mean(evals)),
            "median": float(np.median(evals)),
            "wall_time_total_s": float(sum(r["wall_time"] for r in c["runs"])),
            "per_run": {
                str(r["seed"]): {
                    "evaluations": int(r["evaluations"]),
                    "success": bool(r["success"]),
                    "evaluations_performed": int(r["evaluations_performed"]),
                    "wall_time": float(r["wall_time"]),
                }
                for r in c["runs"]
            },
        }
    return cells


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: write DIR/previous-loop.json from DIR/report.json."""
    ap = argparse.ArgumentParser(prog="python -m analysis.previous_loop", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path, help="a study folder whose report.json describes the runs to be replaced")
    ap.add_argument(
        "--source-commit",
        required=True,
        help="the git revision (of the repository in the current folder) holding those runs' report.json",
    )
    ap.add_argument(
        "--cells",
        nargs="+",
        default=None,
        metavar="GLOB",
        help="only these cells or run folders (default: every cell of the report)",
    )
    ap.add_argument(
        "--what",
        default="per-cell figures of the runs made by the Python ask/tell loop, before they "
        "were replaced by runs of the compiled loop (cgpann/loop.py)",
        help="one line for the file",
    )
    args = ap.parse_args(argv)
    report_path, out = args.folder / "report.json", args.folder / "previous-loop.json"
    if out.exists():
        ap.error(f"{out} exists; it is never overwritten (move it aside first)")
    try:
        report = json.loads(report_path.read_text())
        cells = previous_figures(report, args.cells)
    except (OSError, ValueError, KeyError, TypeError) as err:
        ap.error(f"cannot read the runs' figures from {report_path}: {err!r}")
    if not cells:
        ap.error(f"no cell of {report_path} matches {args.cells}")
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--verify", f"{args.source_commit}^{{commit}}"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        ap.error(f"--source-commit {args.source_commit!r} is not a git commit of this repository")
    doc = {
        "format": FORMAT,
        "what": args.what,
        "source_commit": rev,
        "source_report": str(report_path),
        "run_commits": report.get("git_commits"),
        "failures_counted_at": "the budget (evaluations = max_evals)",
        "cells": cells,
    }
    write_json(out, doc)
    print(f"wrote {out}: {len(cells)} run folders, {sum(c['runs'] for c in cells.values())} runs", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
