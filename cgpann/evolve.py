"""Evolve double-pole controllers with CGPANN or another method on either physics backend.

    python -m cgpann.evolve --backend analytic --runs 4 --out runs/demo
    python -m cgpann.evolve --method neat --task canonical --runs 4 --out runs/neat

Runs N independent runs of --method (seeds S, S+1, ...) over K processes, prints
progress, and writes DIR/summary.json and one champion file per run in
DIR/champions/ (cgpann-genome/1 for cgpann and random-search, cgpann-fixed-network/1
for weights-es, cgpann-network/1 for neat, cma-es and cosyne; see cgpann/champion.py).
A method option that does not apply to the chosen method is an error. A run that
reaches --max-evals is recorded as a failure. Interrupting (Ctrl-C) keeps every
finished run. What a run prints and writes is done by the reporters of
cgpann/reporters.py (console, run files, generalization, Rerun), built from the options.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from cgpann.cli import (
    HelpFormatter,
    OutputError,
    add_model_option,
    add_task_arguments,
    function_set,
    nonnegative_int,
    positive_float,
    positive_int,
    prepare_dir,
    probability,
    rate,
    task_from_args,
)
from cgpann.experiment import run_many
from cgpann.functions import FUNCTION_NAMES
from cgpann.genome import WEIGHT_RANGE_MAX, GenomeError
from cgpann.lock import FolderLock, LockHeld, describe_holder
from cgpann.methods import METHODS, config_from_dict, make_config, option_defaults
from cgpann.mutation import MODES, RATE_ADAPTATIONS, SIGMA_ADAPTATIONS, SIGMA_MAX, SIGMA_MIN
from cgpann.physics import BACKENDS, PhysicsError, backend_for
from cgpann.physics.model import ModelError
from cgpann.presets import PRESETS, preset_options
from cgpann.reporters import (
    STAGING,
    Batch,
    Console,
    Generalization,
    Reporter,
    ReporterSet,
    Rerun,
    RunFiles,
    old_run_files,
)
from cgpann.tuning import TUNE_METHODS

METHOD_DEFAULTS = option_defaults()
ALL_OPTIONS = sorted({o for m in METHODS.values() for o in m.options})


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    ap = argparse.ArgumentParser(
        prog="python -m cgpann.evolve", description=__doc__.splitlines()[0], formatter_class=HelpFormatter
    )
    ap.add_argument("--backend", choices=BACKENDS, default="analytic")
    ap.add_argument(
        "--integrator",
        choices=("rk4", "euler", "semi-implicit"),
        default="rk4",
        help="euler (the paper's explicit scheme) exists on the analytic backend only",
    )
    ap.add_argument(
        "--preset",
        choices=PRESETS,
        default="paper",
        help="CGPANN settings: paper (the paper's headline cell, the defaults) or tuned (chosen by "
        "analysis.sweep for the task and start; results/sweep/report.md, and results/sweep-nonmarkov for the "
        "tasks without velocities); explicit options override it",
    )
    ap.add_argument(
        "--method",
        choices=tuple(METHODS),
        default="cgpann",
        help="; ".join(f"{m.name}: {m.summary}" for m in METHODS.values()),
    )
    g = ap.add_argument_group("method options (each applies to the methods named; others reject it)")

    def opt(flag: str, help: str, **kw) -> None:
        dest = flag[2:].replace("-", "_")
        users = [m.name for m in METHODS.values() if dest in m.options]
        defaults = "; ".join(f"{k}: {v}" for k, v in METHOD_DEFAULTS.get(dest, {}).items())
        g.add_argument(
            flag,
            default=argparse.SUPPRESS,
            help=f"{help} [{', '.join(users)}]" + (f" (default {defaults})" if defaults else ""),
            **kw,
        )

    opt("--rows", "CGPANN grid rows", type=positive_int)
    opt("--cols", "CGPANN grid columns", type=positive_int)
    opt("--arity", "inputs per CGPANN node", type=positive_int)
    opt("--outputs", "CGPANN output genes", type=positive_int)
    opt("--levels-back", "CGPANN levels-back (default: unrestricted)", type=positive_int)
    opt("--functions", "CGPANN node function set, comma-separated from " + ",".join(FUNCTION_NAMES), type=function_set)
    opt(
        "--weight-range",
        f"R in (0, {WEIGHT_RANGE_MAX:g}]: a connection's network weight is R times its weight gene, so the "
        "network's weights span [-R, R] while genes, their mutation and CMA-ES tuning stay in [-1, 1] (default 1)",
        type=positive_float,
    )
    opt("--mutation-rate", "mutation rate", type=rate)
    opt(
        "--mutation-mode",
        "count: exactly round(rate x genome length) genes; probability: each gene with p = rate; "
        "single: genes one at a time until an active one changed (Goldman and Punch 2013; the rate is unused)",
        choices=MODES,
    )
    opt(
        "--weight-sigma",
        f"a mutated weight becomes clip(w + N(0, S), -1, 1) instead of a fresh uniform draw; S in "
        f"[{SIGMA_MIN}, {SIGMA_MAX}]",
        type=positive_float,
    )
    opt(
        "--sigma-adaptation",
        "lognormal: S self-adapted per genotype, S' = S exp(N(0, 1) / sqrt(n weights)), from --weight-sigma",
        choices=SIGMA_ADAPTATIONS,
    )
    opt(
        "--rate-adaptation",
        "one-fifth: the mutation rate adapted by Rechenberg's 1/5 success rule (x or / 0.817 every "
        "--rate-window generations, bounded to [1/genes, 1]); its changes are in each run's rate_history",
        choices=RATE_ADAPTATIONS,
    )
    opt("--rate-window", "generations per 1/5-rule step", type=positive_int)
    opt(
        "--cols-start",
        "adaptive network size: outputs point only into the first C columns at first, one more column after "
        "--grow-after generations without improvement (our rule); its growth is in each run's cols_history",
        type=positive_int,
    )
    opt("--grow-after", "generations without improvement before the network may use one more column", type=positive_int)
    opt(
        "--recurrence",
        "node-level recurrence (Turner and Miller's recurrent CGP; CGP-Library's recurrentConnectionProbability): "
        "a drawn connection points, with this probability, at a node at or after its own, read with its value "
        "at the previous decision",
        type=probability,
    )
    opt(
        "--output-feedback",
        "output feedback (Khan, Khan and Miller's RCGPANN): the output genes' values at the previous decision "
        "are extra genome inputs (0 at an episode start); --no-output-feedback turns off a preset's",
        action=argparse.BooleanOptionalAction,
    )
    opt(
        "--tune-weights",
        "cma: the Lamarckian hybrid, CMA-ES (pycma) tunes the parent's active weights at --tune-when moments "
        "within the genes' [-1, 1] and writes the best back if strictly fitter; every evaluation counted (cgpann/tuning.py)",
        choices=TUNE_METHODS,
    )
    opt("--tune-when", "improve: after each generation that improved the parent; every:K: every K-th generation")
    opt("--tune-evals", "evaluations per tuning (at most)", type=positive_int)
    opt("--tune-sigma", "CMA-ES's initial step size of a tuning, in (0, 2]", type=positive_float)
    opt("--no-skip", "simulate offspring whose active network equals the parent's", action="store_const", const=True)
    opt(
        "--hidden",
        "hidden tanh neurons of the fixed network (cma-es, cosyne: 0 = a single tanh neuron)",
        type=nonnegative_int,
    )
    opt("--pop-size", "population size", type=positive_int)
    opt(
        "--recurrent",
        "recurrent networks: neat-python's recurrent genomes (feed_forward = False; every node reads the others' "
        "previous values); cma-es, cosyne: the fully recurrent network of H + 1 tanh neurons (--hidden H, default 3 "
        "with --recurrent); --no-recurrent: feedforward, the default",
        action=argparse.BooleanOptionalAction,
    )
    opt("--sigma0", "CMA-ES initial step size", type=positive_float)
    opt("--popsize", "CMA-ES population size (default: pycma's 4 + floor(3 ln n))", type=positive_int)
    opt("--mutation-prob", "CoSyNE per-weight mutation probability", type=rate)
    ap.add_argument("--seed", type=nonnegative_int, default=0, help="first seed; runs use S, S+1, ...")
    ap.add_argument("--runs", type=positive_int, default=4, help="independent runs")
    ap.add_argument("--workers", type=positive_int, default=min(2, os.cpu_count() or 1), help="processes")
    ap.add_argument("--max-evals", type=positive_int, default=100_000, help="budget of evaluations per run")
    ap.add_argument("--generalize", action="store_true", help="run the 625-state test on every champion")
    ap.add_argument("--out", type=Path, default=None, help="default: runs/<backend>-<init>-<time>")
    ap.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run an --out folder holds (deleted only once the new runs are all written)",
    )
    ap.add_argument(
        "--resume",
        action="store_true",
        help="finish the run an --out folder holds: its finished runs are kept, the others run "
        "(same options as that run)",
    )
    add_model_option(ap)
    add_task_arguments(ap)
    rr_group = ap.add_argument_group("Rerun logging (progress and each champion; see cgpann/recording/)")
    rr_group.add_argument("--rerun", type=Path, default=None, metavar="PATH.rrd", help="save a recording to this file")
    rr_group.add_argument("--rerun-spawn", action="store_true", help="stream to a newly spawned local viewer")
    rr_group.add_argument(
        "--rerun-connect",
        default=None,
        metavar="URL",
        help="stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy",
    )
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


def task_text(task) -> str:
    """The task by the preset it is closest to (Task.describe): 'canonical task', 'paper task with init='random'', ..."""
    return task.describe()


def method_text(config) -> str:
    """The method's settings in a few words, for the progress line."""
    d = config.as_dict()
    if "rows" in d:
        lb = "" if d.get("levels_back") is None else f" levels-back {d['levels_back']}"
        return (
            f"{d['rows']}x{d['cols']}{lb}, arity {d['arity']}, {d['outputs']} outputs, "
            f"{'+'.join(d['functions'])}, {d['mutation_mode']} rate {d['mutation_rate']}"
            + (f", weights in +-{d['weight_range']:g}" if "weight_range" in d else "")
            + (f", weight sigma {d['weight_sigma']}" if "weight_sigma" in d else "")
            + (f" ({d['sigma_adaptation']})" if "sigma_adaptation" in d else "")
            + (f", rate {d['rate_adaptation']}" if "rate_adaptation" in d else "")
            + (f", columns from {d['cols_start']}" if "cols_start" in d else "")
            + (f", recurrence {d['recurrence']}" if "recurrence" in d else "")
            + (", output feedback" if d.get("output_feedback") else "")
            + (
                f", weights tuned by {d['tune_weights']} ({d.get('tune_when', 'improve')}, "
                f"{d.get('tune_evals', 200)} evals, sigma {d.get('tune_sigma', 0.2)})"
                if "tune_weights" in d
                else ""
            )
        )
    skip = {"task", "backend", "integrator", "max_evals", "method"}
    return ", ".join(f"{k} {v}" for k, v in d.items() if k not in skip)


def prepare_out_dir(out: Path, overwrite: bool = False, resume: bool = False) -> Path:
    """Create the output folder and return where the new runs are written; refuse one holding another run.

    A folder that already holds a run is refused unless ``resume`` (the runs are added to
    it) or ``overwrite``: then the new runs go to ``DIR/.overwrite-new/`` and the old run
    is deleted only after the last new run is written (:func:`replace_run`), so an
    interrupted --overwrite leaves the old run as it was. Raises OutputError.
    """
    prepare_dir(out)
    old = old_run_files(out)
    if old and not (overwrite or resume):
        raise OutputError(
            f"output folder {out} already holds a run ({len(old)} files: {', '.join(p.name for p in old[:3])}"
            f"{', ...' if len(old) > 3 else ''}); choose another --out, pass --resume to finish it, or "
            "--overwrite to replace it"
        )
    target = out
    if old and overwrite:
        import shutil

        target = out / STAGING
        shutil.rmtree(target, ignore_errors=True)  # an earlier interrupted --overwrite's partial run
    prepare_dir(target / "champions")
    return target


def resumed_runs(out: Path, config, seeds: list[int]) -> tuple[list[dict], dict]:
    """The finished runs of the run in ``out`` (kept by --resume) and its summary; OutputError if it is another run."""
    path = out / "summary.json"
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise OutputError(f"--resume: {out} holds no summary.json to resume") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise OutputError(f"--resume: {path} cannot be read ({err})") from None
    want = json.loads(json.dumps(config.as_dict()))
    have = doc.get("config")
    try:  # as this version records it: a file written before a newer option (e.g. the task's observe) lacks its key
        have = json.loads(json.dumps(config_from_dict(have).as_dict()))
    except (AttributeError, TypeError, ValueError, KeyError):
        pass  # not a configuration this version reads: it differs, and the message says where
    if have != want:
        diff = sorted(k for k in set(want) | set(have or {}) if (have or {}).get(k) != want.get(k))
        raise OutputError(
            f"--resume: {out} holds a run of another configuration (differs in {', '.join(diff)}); "
            "give the options of that run, or choose another --out"
        )
    if doc.get("seeds") != seeds:
        old = doc.get("seeds") or []
        raise OutputError(
            f"--resume: {out} holds the run of seeds {old[0] if old else '?'}..{old[-1] if old else '?'} "
            f"({len(old)} runs), not {seeds[0]}..{seeds[-1]}: give its --seed and --runs"
        )
    kept = [r for r in doc.get("runs", []) if (out / "champions" / f"seed-{r['seed']}.json").is_file()]
    return kept, doc


def out_folder(ap: argparse.ArgumentParser, args: argparse.Namespace, task) -> Path:
    """The --out folder (default runs/<backend>-<init>-<time>), created; a usage error if it cannot be."""
    out = args.out or Path("runs") / f"{args.backend}-{task.init}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and not out.is_dir():
        ap.error(f"output folder {out} is a file, not a folder")
    try:
        prepare_dir(out)
    except OutputError as err:
        ap.error(str(err))
    return out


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
        config = make_config(
            args.method,
            task=task,
            backend=args.backend,
            integrator=args.integrator,
            max_evals=args.max_evals,
            model=args.model,
            **options,
        )
        backend_for(config)  # fail now on a bad backend, integrator or model
    except (GenomeError, PhysicsError, ModelError, ValueError) as err:
        ap.error(str(err))
    if args.resume and args.overwrite:
        ap.error("--resume keeps the runs the folder holds and --overwrite replaces them: give one")
    if args.resume and args.out is None:
        ap.error("--resume needs the --out folder of the run to finish")
    if problem := rerun_path_problem(args):  # before any folder is made or run started
        print(f"{ap.prog}: error: {problem}", file=sys.stderr)
        return 2
    out = out_folder(ap, args, task)
    lock = FolderLock(out, "evolve.lock")
    try:
        lock.acquire()
    except LockHeld as err:
        print(
            f"{ap.prog}: error: {err}; two runs in one --out would mix: wait for it, or choose another --out",
            file=sys.stderr,
        )
        return 2
    try:
        if lock.stale:
            print(
                f"note: took over the lock of a process that is gone ({describe_holder(lock.stale)})", file=sys.stderr
            )
        if (note := memory_note(config)) is not None:
            print(note, file=sys.stderr)
        return evolve(ap, args, config, task, out)
    finally:
        lock.release()


def memory_note(config) -> str | None:
    """A note when the task shows only positions and the method's networks have no memory; else None."""
    if config.task.observe != "positions" or config.memory:
        return None
    fix = (
        f"{config.MEMORY_OPTIONS} gives them memory"
        if config.MEMORY_OPTIONS
        else f"{config.method} has no recurrent form (it is the memoryless reference)"
    )
    return (
        f"note: this task shows the network only x, theta1 and theta2 (no velocities), and {config.method}'s "
        f"networks here have no memory to infer the velocities from; {fix}"
    )


def evolve(ap: argparse.ArgumentParser, args: argparse.Namespace, config, task, out: Path) -> int:
    """Main, once --out is locked: run the missing runs, each reporter writing its output (cgpann/reporters.py)."""
    seeds = [args.seed + i for i in range(args.runs)]
    kept, old_summary, target = runs_to_keep(ap, args, config, out, seeds)
    reporters = ReporterSet(make_reporters(args, config, task, out))
    batch = Batch(config, seeds, out, target, kept, old_summary)
    reporters.start(batch)
    try:
        run_many(
            config,
            batch.todo,
            args.workers,
            on_result=reporters.run_done,
            on_progress=reporters.progress,
            on_error=reporters.run_failed,
        )
    except KeyboardInterrupt:
        reporters.close(interrupted=True)
        return 130
    reporters.close()
    return 1 if batch.failed else 0


def runs_to_keep(
    ap: argparse.ArgumentParser, args: argparse.Namespace, config, out: Path, seeds: list[int]
) -> tuple[list[dict], dict, Path]:
    """The finished runs --resume keeps, the summary they come from, and the folder the new runs go to."""
    kept: list[dict] = []
    old_summary: dict = {}
    try:
        if args.resume:
            kept, old_summary = resumed_runs(out, config, seeds)
        target = prepare_out_dir(out, args.overwrite, args.resume)
    except OutputError as err:
        ap.error(str(err))
    if args.resume:
        print(f"resuming {out}: {len(kept)} finished runs kept, {len(seeds) - len(kept)} to run", file=sys.stderr)
    return kept, old_summary, target


def make_reporters(args: argparse.Namespace, config, task, out: Path) -> list[Reporter]:
    """The reporters the options ask for, in the order they hear of each run."""
    reporters: list[Reporter] = []
    if args.generalize:
        reporters.append(Generalization(backend_for(config)))
    reporters.append(RunFiles(generalize=args.generalize))
    describe = (
        f"{args.method} on {args.backend}/{args.integrator}, {method_text(config)}, {task.init} start; "
        f"{task_text(task)} -> {out}"
    )
    reporters.append(Console(describe))
    if args.rerun is not None or args.rerun_spawn or args.rerun_connect is not None:
        if (rerun := Rerun.open(args.rerun, args.rerun_spawn, args.rerun_connect, backend_for(config))) is not None:
            reporters.append(rerun)
    return reporters


if __name__ == "__main__":
    sys.exit(main())
