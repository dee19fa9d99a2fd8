"""Per-evaluation cost of every search method: simulation time and the Python overhead around it.

    python -m analysis.bench_methods [--evals 3000] [--task canonical] [--seed 0]

Runs each method of cgpann/methods for up to ``--evals`` evaluations (budget) on the
analytic backend and times, separately, the calls into the compiled closed loop
(``backend.evaluate``) and everything else inside the search loop (the optimizer's
ask/tell, building each network, the loop itself): ``overhead per evaluation = (time in
the search loop - time in evaluate) / evaluations``. Per-run constants (backend, champion
metadata) are left out. Writes the numbers to stdout as a table and, with ``--json PATH``, as JSON.
The machine is shared: compare methods within one run of this script.
"""

from __future__ import annotations

import argparse
import sys
import time

from cgpann.methods import METHODS, base, make_config
from cgpann.physics import backend_for
from cgpann.provenance import versions
from cgpann.task import make_task


def measure(method: str, task_name: str, evals: int, seed: int) -> dict:
    """Run one method once and split its wall time into simulation and overhead."""
    cfg = make_config(method, task=make_task(task_name, init="canonical"), max_evals=evals)
    sim = backend_for(cfg)
    spent = {"t": 0.0, "n": 0}
    original = sim.evaluate

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return original(*a, **k)
        finally:
            spent["t"] += time.perf_counter() - t0
            spent["n"] += 1

    in_search = {"t": 0.0}
    patched = []
    for mod in (base,):  # the Python search loop, where run_python looks it up
        loop = mod.search

        def timed_search(*a, _loop=loop, **k):
            t0 = time.perf_counter()
            try:
                return _loop(*a, **k)
            finally:
                in_search["t"] += time.perf_counter() - t0

        patched.append((mod, loop))
        mod.search = timed_search
    sim.evaluate = timed
    try:
        r = METHODS[method].run(cfg, seed)
    finally:
        del sim.evaluate
        for mod, loop in patched:
            mod.search = loop
    wall = in_search["t"]
    n = max(1, r.evaluations)
    return {
        "method": method,
        "task": task_name,
        "evaluations": r.evaluations,
        "simulated": spent["n"],
        "success": r.success,
        "search_s": wall,
        "evaluate_s": spent["t"],
        "overhead_us_per_eval": 1e6 * (wall - spent["t"]) / n,
        "evaluate_us_per_call": 1e6 * spent["t"] / max(1, spent["n"]),
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(prog="python -m analysis.bench_methods", description=__doc__.splitlines()[0])
    ap.add_argument("--evals", type=int, default=3000)
    ap.add_argument("--task", choices=("paper", "canonical"), default="canonical")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    for m in METHODS:  # compile and warm up every path first
        measure(m, args.task, 20, args.seed)
    rows = [measure(m, args.task, args.evals, args.seed) for m in METHODS]
    print(
        f"{'method':14s} {'evals':>7s} {'sim':>7s} {'search s':>8s} {'in evaluate s':>14s} "
        f"{'overhead us/eval':>17s} {'evaluate us/call':>17s}"
    )
    for r in rows:
        print(
            f"{r['method']:14s} {r['evaluations']:7d} {r['simulated']:7d} {r['search_s']:8.2f} {r['evaluate_s']:14.2f} "
            f"{r['overhead_us_per_eval']:17.1f} {r['evaluate_us_per_call']:17.1f}"
        )
    if args.json:
        from cgpann.jsonio import write_json

        write_json(args.json, {"rows": rows, "argv": sys.argv, "versions": versions()})
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
