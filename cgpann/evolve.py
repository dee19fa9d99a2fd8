"""Evolve double-pole controllers with CGPANN or another method on either physics backend.

    python -m cgpann.evolve --backend analytic --runs 4 --out runs/demo
    python -m cgpann.evolve --method neat --task canonical --runs 4 --out runs/neat

Runs N independent runs of --method (seeds S, S+1, ...) over K processes, prints
progress, and writes DIR/summary.json and one champion file per run in
DIR/champions/ (cgpann-genome/1 for cgpann and random-search, cgpann-fixed-network/1
for weights-es, cgpann-network/1 for neat, cma-es and cosyne; see cgpann/champion.py).
A method option that does not apply to the chosen method is an error. A run that
reaches --max-evals is recorded as a failure. Interrupting (Ctrl-C) keeps every
finished run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from cgpann.cli import (
    OutputError,
    add_model_option,
    add_task_arguments,
    function_set,
    nonnegative_int,
    positive_float,
    positive_int,
    prepare_dir,
    rate,
    task_from_args,
)
from cgpann.experiment import RunConfig, RunResult, run_many
from cgpann.functions import FUNCTION_NAMES
from cgpann.genome import GenomeError
from cgpann.jsonio import write_json
from cgpann.methods import METHODS, make_config, option_defaults
from cgpann.mutation import MODES
from cgpann.physics import BACKENDS, PhysicsError
from cgpann.physics.model import ModelError
from cgpann.presets import PRESETS, preset_options
from cgpann.provenance import versions
from cgpann.stats import summarize

METHOD_DEFAULTS = option_defaults()
ALL_OPTIONS = sorted({o for m in METHODS.values() for o in m.options})


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    ap = argparse.ArgumentParser(prog="python -m cgpann.evolve", description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    ap.add_argument("--backend", choices=BACKENDS, default="analytic")
    ap.add_argument(
        "--integrator",
        choices=("rk4", "euler", "semi-implicit"),
        default="rk4",
        help="euler (the paper's explicit scheme) exists on the analytic backend only",
    )
    ap.add_argument("--preset", choices=PRESETS, default="paper",
                    help="CGPANN settings: paper (the paper's headline cell, the defaults) or tuned (chosen by "
                         "analysis.sweep for the task and start; results/sweep/report.md); explicit options override it")  # fmt: skip
    ap.add_argument("--method", choices=tuple(METHODS), default="cgpann",
                    help="; ".join(f"{m.name}: {m.summary}" for m in METHODS.values()))  # fmt: skip
    g = ap.add_argument_group("method options (each applies to the methods named; others reject it)")

    def opt(flag: str, help: str, **kw) -> None:
        dest = flag[2:].replace("-", "_")
        users = [m.name for m in METHODS.values() if dest in m.options]
        defaults = "; ".join(f"{k}: {v}" for k, v in METHOD_DEFAULTS.get(dest, {}).items())
        g.add_argument(flag, default=argparse.SUPPRESS, help=f"{help} [{', '.join(users)}]" + (f" (default {defaults})"
                                                                                 if defaults else ""), **kw)  # fmt: skip

    opt("--rows", "CGPANN grid rows", type=positive_int)
    opt("--cols", "CGPANN grid columns", type=positive_int)
    opt("--arity", "inputs per CGPANN node", type=positive_int)
    opt("--outputs", "CGPANN output genes", type=positive_int)
    opt("--levels-back", "CGPANN levels-back (default: unrestricted)", type=positive_int)
    opt("--functions", "CGPANN node function set, comma-separated from " + ",".join(FUNCTION_NAMES), type=function_set)
    opt("--mutation-rate", "mutation rate", type=rate)
    opt(
        "--mutation-mode",
        "count: exactly round(rate x genome length) genes; probability: each gene with p = rate",
        choices=MODES,
    )
    opt("--no-skip", "simulate offspring whose active network equals the parent's", action="store_const", const=True)
    opt(
        "--hidden",
        "hidden tanh neurons of the fixed network (cma-es, cosyne: 0 = a single tanh neuron)",
        type=nonnegative_int,
    )
    opt("--pop-size", "population size", type=positive_int)
    opt("--sigma0", "CMA-ES initial step size", type=positive_float)
    opt("--popsize", "CMA-ES population size (default: pycma's 4 + floor(3 ln n))", type=positive_int)
    opt("--mutation-prob", "CoSyNE per-weight mutation probability", type=rate)
    ap.add_argument("--seed", type=nonnegative_int, default=0)
    ap.add_argument("--runs", type=positive_int, default=4)
    ap.add_argument("--workers", type=positive_int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--max-evals", type=positive_int, default=100_000)
    ap.add_argument("--generalize", action="store_true", help="run the 625-state test on every champion")
    ap.add_argument("--out", type=Path, default=None, help="default: runs/<backend>-<init>-<time>")
    ap.add_argument("--overwrite", action="store_true", help="replace the run an --out folder already holds")
    add_model_option(ap)
    add_task_arguments(ap)
    rr_group = ap.add_argument_group("Rerun logging (progress and each champion; see cgpann/recording.py)")
    rr_group.add_argument("--rerun", type=Path, default=None, metavar="PATH.rrd", help="save a recording to this file")
    rr_group.add_argument("--rerun-spawn", action="store_true", help="stream to a newly spawned local viewer")
    rr_group.add_argument("--rerun-connect", default=None, metavar="URL",
                          help="stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")  # fmt: skip
    return ap


def rerun_path_problem(args) -> str | None:
    """Why the --rerun file cannot be written (checked before anything runs), or None."""
    if args.rerun is None:
        return None
    from cgpann.recording import check_writable

    try:
        check_writable(args.rerun)
    except OSError as err:
        return str(err)
    return None


def open_rerun_logger(args, config: RunConfig):
    """The Rerun logger the flags ask for, or None; a viewer that cannot start or be reached is skipped with a warning.

    The file is written under a temporary name and renamed to --rerun when the logger closes.
    """
    if args.rerun is None and not args.rerun_spawn and args.rerun_connect is None:
        return None
    from cgpann.experiment import backend_for
    from cgpann.recording import EvolutionLogger, ViewerUnavailable, open_recording

    spawn, connect = args.rerun_spawn, args.rerun_connect
    while args.rerun is not None or spawn or connect is not None:
        try:
            rec = open_recording(args.rerun, spawn=spawn, connect=connect, app_id="cgpann-evolve")
            viewer = f"the viewer at {connect}" if connect is not None else ("the spawned viewer" if spawn else None)
            return EvolutionLogger(rec, backend_for(config), live=viewer is not None, path=args.rerun, viewer=viewer)
        except ViewerUnavailable as err:  # drop the live viewer, keep any file
            print(f"warning: {err}; evolving without that viewer", file=sys.stderr)
            spawn, connect = (False, connect) if err.sink == "spawn" else (spawn, None)
        except OSError as err:
            print(f"warning: cannot write the Rerun recording {args.rerun}: {err}; evolving without it",
                  file=sys.stderr)  # fmt: skip
            return None
    return None


def method_text(config) -> str:
    """The method's settings in a few words, for the progress line."""
    d = config.as_dict()
    if "rows" in d:
        lb = "" if d.get("levels_back") is None else f" levels-back {d['levels_back']}"
        return (f"{d['rows']}x{d['cols']}{lb}, arity {d['arity']}, {d['outputs']} outputs, "
                f"{'+'.join(d['functions'])}, {d['mutation_mode']} rate {d['mutation_rate']}")  # fmt: skip
    skip = {"task", "backend", "integrator", "max_evals", "method"}
    return ", ".join(f"{k} {v}" for k, v in d.items() if k not in skip)


def prepare_out_dir(out: Path, overwrite: bool = False) -> Path:
    """Create the output folder (and champions/); refuse one holding another run unless overwrite.

    With overwrite, the earlier run's summary and champions are deleted first, so the
    folder never mixes two runs. Raises OutputError naming the problem.
    """
    prepare_dir(out)
    old = [p for p in (out / "summary.json",) if p.is_file()] + sorted((out / "champions").glob("seed-*.json"))
    if old and not overwrite:
        raise OutputError(f"output folder {out} already holds a run ({len(old)} files: {', '.join(p.name for p in old[:3])}"
                          f"{', ...' if len(old) > 3 else ''}); choose another --out, or pass --overwrite to replace it")  # fmt: skip
    prepare_dir(out / "champions")
    for p in old:
        p.unlink()
    return out


def summary_doc(config: RunConfig, seeds: list[int], results: list[RunResult], wall: float, **extra) -> dict:
    """The summary.json document for a batch of runs."""
    rs = sorted(results, key=lambda r: r.seed)
    return {
        "config": config.as_dict(),
        "seeds": seeds,
        "completed": len(rs),
        "stats": summarize([r.evaluations for r in rs], [r.success for r in rs]),
        "stats_performed": summarize([r.evaluations_performed for r in rs], [r.success for r in rs]),
        "runs": [r.as_dict() for r in rs],
        "wall_time": wall,
        "versions": versions(),
        "command": sys.argv,
        **extra,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        task = task_from_args(args)
        options = {o: getattr(args, o, None) for o in ALL_OPTIONS}
        if args.preset == "tuned":
            if args.method != "cgpann":
                raise ValueError(f"--preset tuned is a CGPANN setting; it does not apply to --method {args.method}")
            for k, v in preset_options("tuned", task).items():
                if options.get(k) is None:  # explicit options override the preset
                    options[k] = v
        config = make_config(args.method, task=task, backend=args.backend, integrator=args.integrator,
                             max_evals=args.max_evals, model=args.model, **options)  # fmt: skip
        from cgpann.experiment import backend_for

        backend_for(config)  # fail now on a bad backend, integrator or model
    except (GenomeError, PhysicsError, ModelError, ValueError) as err:
        ap.error(str(err))
    if problem := rerun_path_problem(args):  # before any folder is made or run started
        print(f"{ap.prog}: error: {problem}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / f"{args.backend}-{task.init}-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        prepare_out_dir(out, args.overwrite)
    except OutputError as err:
        ap.error(str(err))

    seeds = [args.seed + i for i in range(args.runs)]
    rerun_log = open_rerun_logger(args, config)
    results: list[RunResult] = []
    t0 = time.perf_counter()
    live: dict[int, tuple[int, float]] = {}
    last_print = [0.0]

    def on_progress(seed: int, evals: int, best: float) -> None:
        live[seed] = (evals, best)
        if time.perf_counter() - last_print[0] > 5.0:
            last_print[0] = time.perf_counter()
            running = ", ".join(f"seed {s}: {e} evals, best {b:.0f}" for s, (e, b) in sorted(live.items()))
            print(f"  [{len(results)}/{len(seeds)} done] {running}", file=sys.stderr, flush=True)

    def on_result(r: RunResult) -> None:
        live.pop(r.seed, None)
        if args.generalize:
            from cgpann.generalize import generalization

            r.champion.meta["generalization"] = generalization(r.champion, backend_for(config))
        r.champion.save(out / "champions" / f"seed-{r.seed}.json")
        results.append(r)
        gen = r.champion.meta.get("generalization")
        gtxt = f", generalizes to {gen['successes']}/625" if gen else ""
        status = "success" if r.success else f"FAILED (best {r.best_fitness})"
        print(f"[{len(results)}/{len(seeds)}] seed {r.seed}: {status} after {r.evaluations} evaluations "
              f"({r.evaluations_performed} simulated), {r.wall_time:.1f} s{gtxt}", file=sys.stderr, flush=True)  # fmt: skip
        write_json(out / "summary.json", summary_doc(config, seeds, results, time.perf_counter() - t0,
                                                     interrupted=False, generalize=args.generalize))  # fmt: skip
        if rerun_log is not None:
            rerun_log.run_finished(r)

    print(f"evolving {len(seeds)} runs of {args.method} on {args.backend}/{args.integrator}, {method_text(config)}, "
          f"{task.init} start; {task.describe()} -> {out}", file=sys.stderr)  # fmt: skip
    try:
        run_many(config, seeds, args.workers, on_result=on_result, on_progress=on_progress)
    except KeyboardInterrupt:
        write_json(out / "summary.json", summary_doc(config, seeds, results, time.perf_counter() - t0,
                                                     interrupted=True, generalize=args.generalize))  # fmt: skip
        print(f"interrupted: {len(results)} finished runs kept in {out}; wrote {out / 'summary.json'} and "
              f"{len(results)} champion file(s) in {out / 'champions'}", file=sys.stderr)  # fmt: skip
        if rerun_log is not None:
            rerun_log.close()
            print(rerun_log.report(), file=sys.stderr)
        return 130
    if rerun_log is not None:
        rerun_log.close()
        print(rerun_log.report(), file=sys.stderr)
    doc = summary_doc(config, seeds, results, time.perf_counter() - t0, interrupted=False, generalize=args.generalize)
    if args.generalize:
        gens = [r.champion.meta["generalization"]["successes"] for r in results]
        doc["generalization"] = {
            "mean": sum(gens) / len(gens),
            "per_seed": {r.seed: g for r, g in zip(results, gens, strict=True)},
        }
    write_json(out / "summary.json", doc)
    st = doc["stats"]
    print(f"done in {doc['wall_time']:.1f} s: {st['successes']}/{st['runs']} runs reached the goal; evaluations "
          f"mean {st['mean']:.1f}, median {st['median']:.1f}, std {st['std']:.1f}  ->  {out / 'summary.json'}")  # fmt: skip
    print(f"wrote {out / 'summary.json'} and {len(results)} champion file(s) in {out / 'champions'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
