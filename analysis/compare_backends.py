"""Table II of two studies side by side over the same seeds (e.g. analytic against MuJoCo).

    python -m analysis.compare_backends results/study-analytic results/study-mujoco [--seeds 20]

For every Table II run folder present in both studies, prints the successes and the mean
evaluations (failures counted at the budget) over seeds 0 .. --seeds - 1, using only
seeds finished in both, so the comparison is paired.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cgpann.cli import positive_int


def _result(folder: Path, seed: int) -> dict | None:
    f = folder / f"seed-{seed}.json"
    try:
        return json.loads(f.read_text())["result"]
    except (OSError, ValueError, KeyError):
        return None


def compare(a: Path, b: Path, n_seeds: int) -> list[dict]:
    """One row per Table II folder in both studies: paired successes and mean evaluations."""
    rows = []
    for folder in sorted((a / "runs").glob("II-*")):
        other = b / "runs" / folder.name
        if not other.is_dir():
            continue
        pairs = [(ra, rb) for s in range(n_seeds)
                 if (ra := _result(folder, s)) is not None and (rb := _result(other, s)) is not None]  # fmt: skip
        if not pairs:
            continue
        row = {"cell": folder.name, "seeds": len(pairs)}
        for tag, k in (("a", 0), ("b", 1)):
            row[f"{tag}_successes"] = sum(p[k]["success"] for p in pairs)
            row[f"{tag}_mean"] = float(np.mean([p[k]["evaluations"] for p in pairs]))
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: print the paired table as Markdown."""
    ap = argparse.ArgumentParser(prog="python -m analysis.compare_backends", description=__doc__.splitlines()[0])
    ap.add_argument("study_a", type=Path)
    ap.add_argument("study_b", type=Path)
    ap.add_argument("--seeds", type=positive_int, default=20)
    args = ap.parse_args(argv)
    for d in (args.study_a, args.study_b):
        if not (d / "runs").is_dir():
            ap.error(f"{d} is not a study folder (no runs/ inside)")
    rows = compare(args.study_a, args.study_b, args.seeds)
    a, b = args.study_a.name, args.study_b.name
    print(f"| cell | seeds | {a} successes | {a} mean | {b} successes | {b} mean |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['cell']} | {r['seeds']} | {r['a_successes']} | {r['a_mean']:,.0f} | {r['b_successes']} | "
              f"{r['b_mean']:,.0f} |")  # fmt: skip
    print(f"| total | {sum(r['seeds'] for r in rows)} | {sum(r['a_successes'] for r in rows)} | | "
          f"{sum(r['b_successes'] for r in rows)} | |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
