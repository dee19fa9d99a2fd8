"""Two studies side by side over the same seeds (e.g. analytic against MuJoCo), cell by cell.

    python -m analysis.compare_backends results/study-analytic results/study-mujoco [--seeds 50] [--cells GLOB ...]

For every run folder present in both studies (Tables II-IV and the backend cells; the
``--cells`` globs pick some), prints the successes and the mean evaluations (failures
counted at the budget) over seeds 0 .. --seeds - 1, using only seeds finished in both,
so the comparison is paired by seed. Per folder: a two-sided Fisher exact test on the
success counts and a two-sided permutation test on the means (cgpann.stats), and
whether both folders hold the same configuration (read as the study reads it: fields
added since a run file was written take their defaults; then the runs must be identical,
seed for seed: the folder is the same cell, run twice). For such folders the table also
says how many seeds' runs are identical: the same result (success, evaluations counted
and performed, generations, best fitness, start, history of parent changes), the same
625-state test and the same champion genome; wall times and provenance may differ. So
``python -m analysis.compare_backends results/study-analytic MY-RERUN`` checks a rerun of
the committed study run for run (the exit status is 1 when a same-configuration run differs).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from pathlib import Path

import numpy as np

from analysis.study import normalized
from cgpann.cli import positive_int
from cgpann.methods import config_from_dict
from cgpann.stats import fisher_exact, permutation_test_means


def _doc(folder: Path, seed: int) -> dict | None:
    f = folder / f"seed-{seed}.json"
    try:
        doc = json.loads(f.read_text())
        doc["result"]["evaluations"]
        return doc
    except (OSError, ValueError, KeyError, TypeError):
        return None


RESULT_FIELDS = (
    "success",
    "evaluations",
    "evaluations_performed",
    "generations",
    "best_fitness",
    "start_state",
    "history",
)
GENERALIZATION_FIELDS = ("successes", "total", "steps")
CHAMPION_FIELDS = (
    "n_inputs",
    "rows",
    "cols",
    "arity",
    "levels_back",
    "functions",
    "nodes",
    "outputs",
    "start_state",
    "fitness",
    "evaluations",
    "evaluations_performed",
)


def _champion(folder: Path, doc: dict) -> dict | None:
    name = doc.get("champion_file")
    if not name:
        return None
    try:
        champ = json.loads((folder / name).read_text())
    except (OSError, ValueError):
        return None
    return {k: champ.get(k) for k in CHAMPION_FIELDS}


def _normalized_config(config: object) -> object:
    """A run file's configuration with the defaults of fields added since it was written filled in (as the study reads it)."""
    if not isinstance(config, dict):
        return config
    try:
        return normalized(config_from_dict(config))
    except (TypeError, ValueError, KeyError):
        return config


def same_run(folder_a: Path, da: dict, folder_b: Path, db: dict) -> bool:
    """True when two run documents (and their champion files) record the same run, timings and provenance aside."""
    ra, rb = da.get("result") or {}, db.get("result") or {}
    if any(ra.get(k) != rb.get(k) for k in RESULT_FIELDS):
        return False
    ga, gb = da.get("generalization") or {}, db.get("generalization") or {}
    if any(ga.get(k) != gb.get(k) for k in GENERALIZATION_FIELDS):
        return False
    return _champion(folder_a, da) == _champion(folder_b, db)


def compare(a: Path, b: Path, n_seeds: int, cells: list[str] | None = None) -> list[dict]:
    """One row per run folder in both studies: paired successes, mean evaluations and the two tests."""
    rows = []
    for folder in sorted((a / "runs").iterdir()):
        other = b / "runs" / folder.name
        if not folder.is_dir() or not other.is_dir():
            continue
        if cells and not any(fnmatch.fnmatchcase(folder.name, p) for p in cells):
            continue
        both = {s: (_doc(folder, s), _doc(other, s)) for s in range(n_seeds)}
        seeds = [s for s, (da, db) in both.items() if da is not None and db is not None]
        pairs = [both[s] for s in seeds]
        if not pairs:
            continue
        row = {"cell": folder.name, "seeds": len(pairs)}
        evals = {}
        for tag, k in (("a", 0), ("b", 1)):
            evals[tag] = [p[k]["result"]["evaluations"] for p in pairs]
            row[f"{tag}_successes"] = sum(bool(p[k]["result"]["success"]) for p in pairs)
            row[f"{tag}_mean"] = float(np.mean(evals[tag]))
        row["p_successes"] = fisher_exact(row["a_successes"], len(pairs), row["b_successes"], len(pairs))
        row["p_mean"] = permutation_test_means(evals["a"], evals["b"])
        configs = [p[k].get("config") for p in pairs for k in (0, 1)]
        row["same_config"] = all(c is not None for c in configs) and all(
            _normalized_config(pa.get("config")) == _normalized_config(pb.get("config")) for pa, pb in pairs
        )
        if row["same_config"]:
            row["different_seeds"] = [
                s for s, (pa, pb) in zip(seeds, pairs, strict=True) if not same_run(folder, pa, other, pb)
            ]
            row["identical"] = len(pairs) - len(row["different_seeds"])
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: print the paired table as Markdown."""
    ap = argparse.ArgumentParser(prog="python -m analysis.compare_backends", description=__doc__.splitlines()[0])
    ap.add_argument("study_a", type=Path)
    ap.add_argument("study_b", type=Path)
    ap.add_argument("--seeds", type=positive_int, default=50)
    ap.add_argument("--cells", nargs="+", default=None, metavar="GLOB", help="run folders to compare (default all)")
    args = ap.parse_args(argv)
    for d in (args.study_a, args.study_b):
        if not (d / "runs").is_dir():
            ap.error(f"{d} is not a study folder (no runs/ inside)")
    rows = compare(args.study_a, args.study_b, args.seeds, args.cells)
    a, b = args.study_a.name, args.study_b.name
    print(
        f"| cell | seeds | {a} successes | {a} mean | {b} successes | {b} mean | p (Fisher) | p (permutation) "
        "| identical runs |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        same = " (same configuration)" if r["same_config"] else ""
        ident = f"{r['identical']}/{r['seeds']}" if r["same_config"] else "(other configuration)"
        print(
            f"| {r['cell']}{same} | {r['seeds']} | {r['a_successes']} | {r['a_mean']:,.0f} | {r['b_successes']} | "
            f"{r['b_mean']:,.0f} | {r['p_successes']:.3f} | {r['p_mean']:.3f} | {ident} |"
        )
    same = [r for r in rows if r["same_config"]]
    print(
        f"| total | {sum(r['seeds'] for r in rows)} | {sum(r['a_successes'] for r in rows)} | | "
        f"{sum(r['b_successes'] for r in rows)} | | | | {sum(r['identical'] for r in same)}/"
        f"{sum(r['seeds'] for r in same)} |"
    )
    differ = [(r["cell"], r["different_seeds"]) for r in same if r["different_seeds"]]
    for cell, seeds in differ:
        print(f"runs differ in {cell} (same configuration): seeds {', '.join(map(str, seeds))}", file=sys.stderr)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
