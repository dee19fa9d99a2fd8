"""CGPANN at its best on correct physics: a settings sweep on tuning seeds, judged on held-out seeds.

    python -m analysis.sweep [--stages screen refine confirm heldout] [--workers 1] [--out DIR]
                             [--contexts CONTEXT ...] [--quick] [--report-only] [--no-figures]
    python -m analysis.sweep --ablation [--seeds tuning|heldout] [--runs N] [--max-evals B] [--cells GLOB ...]
                             [--operators NAME=field:value,...] [--out results/ablation] [--report-only]

The second form is issue 26's operator ablation: the ``AB-*`` cells of analysis/cells.py (each
context's tuned setting plus exactly one named operator combination, and the paper's settings)
on tuning seeds 0-49 or held-out seeds 1000-1049, with the same runner and run files as the
sweep; its report (``report-<seeds>.md``) tests every row against the ``tuned`` row.

Read top to bottom: the settings and contexts, the stages (what is run, and how each
stage's choice follows from the run files of the stages before it), the runner, the
report, the command line.

A *context* is a task and a start: the paper task from the zero start (Table II), the
paper task from a random start drawn once per run (Table III), and the NEAT 1.2
canonical task from its canonical start (Table IV). A *setting* is everything else
CGPANN lets a user choose: grid shape (a 1-row grid with levels-back is the common CGP
choice), node arity, outputs, function set, mutation mode and rate.

Stages (each one's runs are kept; running again resumes, and a stage's choice is made
again from the files, so an interrupted sweep continues where it stopped):

1. ``screen``: every rate x mode x shape at arity 6, 4 outputs, sigmoid+tanh (the paper's
   other settings), ``Grid.screen_seeds`` tuning seeds, budget ``Grid.screen_budget``. Cheap: a failing
   run stops at the small budget.
2. ``refine``: around the screen's best (rate, mode, shape) of each context, every arity
   x outputs x function set, same seeds and budget.
3. ``confirm``: the ``Grid.confirm_top`` best settings of screen and refine together, on
   ``Grid.confirm_seeds`` tuning seeds at the full budget. The best of these is the context's
   *tuned* setting. Ranking everywhere: mean evaluations with failures counted at the
   budget (the study's mean), then more successes, then further progress (mean log10 of
   1 + the best fitness reached: the signal left where nothing succeeds), then the setting id.
4. ``heldout``: the tuned and the paper's settings (15x15, arity 6, 4 outputs,
   sigmoid+tanh, count mode, rate 0.1) on ``Grid.heldout_seeds``, fresh seeds that took no part
   in any choice, full budget, champions tested on the 625 starts. The paper task from the
   canonical start (Table IV's paper column) is held out too, with the paper-zero
   context's tuned setting (the start is the only difference; it is not tuned separately).
5. ``rates`` (after the choice, for the report only): every rate x mode at each tuned
   setting, at the screen's seeds and budget (the screen varied the rate only at the
   paper's arity, outputs and function set).

**Without velocities** (issue 22; ``--contexts canonical-nv gruau``, the ``NONMARKOV`` plan,
default folder ``results/sweep-nonmarkov``, which keeps its kind: ``"kind": "nonmarkov"`` in
its sweep.json): the canonical task without velocities under the steps fitness and under
Gruau's damping fitness (success: 100,000 decisions from the start, then >= 200 of the 625
starts), each from the canonical start. Same stages; the grid is ``NonMarkovGrid``: the screen
starts from the canonical task's tuned setting and ranges over shape x node-level recurrence p
x output feedback x rate (probability mode), 160 settings per context; the refine stage adds
every mode x rate to arity x outputs x function set (31 settings); the held-out stage compares
the tuned setting with the two CGPANN settings of the study's NV cells (``feedforward``: the
canonical task's tuned setting; ``recurrent``: the same with recurrence p 0.3). The progress
tiebreak follows each run's fitness rule (:func:`progress`).

Cost of the full nonmarkov sweep, from a measurement (2026-12-17, this 2-core machine at load
5-6, nice 10; CPU time per run from getrusage, one process): a sample of every 10th screen
group (16 per context, seeds 0-1, budget 10,000) took 1.20 s CPU per run (max 3.7 s, a 15x15
with p 0.5 and feedback; 0 of 64 succeeded); the two reference rows at the full budget with
the 625-start test took 4.0 s per run (0 of 12 succeeded). Estimate, failures at the budget:
screen 2 x 160 x 8 = 2,560 runs x 1.2 s = 3,100 s; refine about 2 x 27 new settings x 8 = 432
runs, 520 s; rates at most 128 runs, 150 s; confirm 2 x 3 x 30 = 180 runs at about 10 x the
screen cost (12 s), 2,200 s; held out 2 x 50 tuned runs (12 s) and 2 x 2 x 50 reference runs
(4 s), 2,000 s. In all about 7,900 s, 2.2 CPU hours (1.1 h on 2 idle workers); about 3.4 CPU
hours if every finalist is a 15x15 grid; successes make it cheaper.

Run files are the study's (``DIR/runs/<storage>/seed-<S>.json``, written atomically by
analysis.study's machinery); storage ids are ``<context>--<setting>--b<budget>``. The
confirm and held-out runs keep their champions beside them; the screen and refine runs
(thousands, at a small budget) keep their figures only (``"champion_file": null``).
"""

from __future__ import annotations

import argparse
import dataclasses
import fnmatch
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.cells import (
    ABLATION_CONTEXTS,
    CONTEXT_TEXT,
    NONMARKOV_RECURRENCE,
    OPERATOR_COMBOS,
    Cell,
    ablation_cells,
    range_cells,
    sensitivity_cells,
)
from analysis.markdown import dash_num, stats_cells
from analysis.report_ablation import ABLATION_FORMAT, SEED_SETS, ablation_table, needs_report
from analysis.study import (
    ConfigMismatch,
    CorruptRun,
    Job,
    load_run,
    run_local,
    run_path,
    store,
)
from cgpann.cli import HelpFormatter, OutputError, positive_int, prepare_dir
from cgpann.jsonio import write_json
from cgpann.lock import FolderLock, LockHeld
from cgpann.methods.cgpann import CGPANNConfig
from cgpann.presets import TUNED
from cgpann.provenance import versions
from cgpann.stats import bootstrap_ci, fisher_exact, permutation_test_means, summarize
from cgpann.task import Task, make_task

SWEEP_FORMAT = "cgpann-sweep/1"

# ---------------------------------------------------------------------------------------
# Settings and contexts
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """The CGPANN options a user chooses: grid, arity, outputs, function set, mutation."""

    rows: int = 15
    cols: int = 15
    levels_back: int | None = None
    arity: int = 6
    outputs: int = 4
    functions: tuple[str, ...] = ("sigmoid", "tanh")
    mode: str = "count"
    rate: float = 0.1
    recurrence: float = 0.0  # node-level recurrence p (issue 22); named in id, text and options only when on
    feedback: bool = False  # output feedback (issue 22); likewise

    @property
    def shape(self) -> str:
        """The grid as a short name: 15x15, or 1x100-lb25."""
        return f"{self.rows}x{self.cols}" + ("" if self.levels_back is None else f"-lb{self.levels_back}")

    @property
    def id(self) -> str:
        """A file-name-safe id naming every option."""
        fs = "+".join(f[:4] for f in self.functions)
        memory = (f"-p{self.recurrence:g}" if self.recurrence else "") + ("-fb" if self.feedback else "")
        return f"{self.shape}-a{self.arity}-o{self.outputs}-{fs}-{self.mode[:4]}-r{self.rate:g}{memory}"

    def text(self) -> str:
        """The setting in words."""
        lb = "" if self.levels_back is None else f", levels-back {self.levels_back}"
        memory = (f", recurrence p {self.recurrence:g}" if self.recurrence else "") + (
            ", output feedback" if self.feedback else ""
        )
        return (
            f"{self.rows}x{self.cols}{lb}, arity {self.arity}, {self.outputs} output(s), "
            f"{'+'.join(self.functions)}, {self.mode} mode rate {self.rate:g}{memory}"
        )

    def options(self) -> dict:
        """The CGPANNConfig fields of this setting (also what ``--preset tuned`` applies)."""
        return {
            "rows": self.rows,
            "cols": self.cols,
            "levels_back": self.levels_back,
            "arity": self.arity,
            "outputs": self.outputs,
            "functions": list(self.functions),
            "mutation_mode": self.mode,
            "mutation_rate": self.rate,
            **({"recurrence": self.recurrence} if self.recurrence else {}),
            **({"output_feedback": True} if self.feedback else {}),
        }

    @classmethod
    def from_options(cls, o: dict) -> Setting:
        """The setting of :meth:`options` output (a ``cgpann.presets.TUNED`` entry)."""
        return cls(
            rows=o["rows"],
            cols=o["cols"],
            levels_back=o["levels_back"],
            arity=o["arity"],
            outputs=o["outputs"],
            functions=tuple(o["functions"]),
            mode=o["mutation_mode"],
            rate=o["mutation_rate"],
            recurrence=o.get("recurrence", 0.0),
            feedback=o.get("output_feedback", False),
        )

    def config(self, task: Task, budget: int) -> CGPANNConfig:
        """The run configuration of this setting on a task and budget."""
        o = self.options()
        o["functions"] = tuple(o["functions"])
        return CGPANNConfig(task=task, max_evals=budget, **o)

    def replace(self, **kw) -> Setting:
        """A copy with some options changed."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d.update(kw)
        return Setting(**d)


PAPER_SETTING = Setting()  # the paper's headline cell: 15x15, arity 6, 4 outputs, sigmoid+tanh, count 0.1


@dataclass(frozen=True)
class Grid:
    """What the stages range over."""

    rates: tuple[float, ...] = (0.001, 0.003, 0.01, 0.03, 0.1, 0.2)  # log-spaced, about half a decade apart
    modes: tuple[str, ...] = ("count", "probability")
    shapes: tuple[tuple[int, int, int | None], ...] = ((5, 5, None), (10, 10, None), (15, 15, None), (1, 100, 25))
    arities: tuple[int, ...] = (2, 3, 4, 5, 6)
    outputs: tuple[int, ...] = (1, 4)
    function_sets: tuple[tuple[str, ...], ...] = (("sigmoid", "tanh"), ("tanh",))
    screen_seeds: tuple[int, ...] = tuple(range(8))
    screen_budget: int = 10_000
    confirm_top: int = 3
    confirm_seeds: tuple[int, ...] = tuple(range(30))
    heldout_seeds: tuple[int, ...] = tuple(range(1000, 1050))
    budget: int = 100_000
    goal: int = 100_000

    def __post_init__(self) -> None:
        if not self.screen_budget < self.budget:  # tuning and full-budget runs must not share a folder
            raise ValueError(
                f"the screen budget must be below the full budget; got {self.screen_budget}, {self.budget}"
            )

    def screen_settings(self, base: Setting) -> list[Setting]:
        """The screen's settings: every shape x mode x rate at the base's other options."""
        return [
            base.replace(rows=rows, cols=cols, levels_back=lb, mode=mode, rate=rate)
            for rows, cols, lb in self.shapes
            for mode in self.modes
            for rate in self.rates
        ]

    def refine_settings(self, best: Setting) -> list[Setting]:
        """The refine stage's settings: every arity x outputs x function set around the best screened setting."""
        return [
            best.replace(arity=arity, outputs=n_out, functions=fs)
            for arity in self.arities
            for n_out in self.outputs
            for fs in self.function_sets
        ]


@dataclass(frozen=True)
class NonMarkovGrid(Grid):
    """The grid of the tasks without velocities: the screen adds the memory (node-level recurrence p and output
    feedback) to the shape and rate; the refine stage adds every mode x rate to arity x outputs x function set."""

    screen_modes: tuple[str, ...] = ("probability",)  # the canonical task's tuned mode
    screen_rates: tuple[float, ...] = (0.01, 0.03, 0.1, 0.2)
    recurrences: tuple[float, ...] = (0.0, 0.1, 0.3, 0.5, 0.7)
    feedbacks: tuple[bool, ...] = (False, True)

    def screen_settings(self, base: Setting) -> list[Setting]:
        """Every shape x recurrence p x output feedback x screen mode x screen rate at the base's other options."""
        return [
            base.replace(rows=rows, cols=cols, levels_back=lb, recurrence=p, feedback=fb, mode=mode, rate=rate)
            for rows, cols, lb in self.shapes
            for p in self.recurrences
            for fb in self.feedbacks
            for mode in self.screen_modes
            for rate in self.screen_rates
        ]

    def refine_settings(self, best: Setting) -> list[Setting]:
        """Arity x outputs x function set, then every mode x rate, around the best screened setting (each once)."""
        rates = [best.replace(mode=mode, rate=rate) for mode in self.modes for rate in self.rates]
        return list(dict.fromkeys(super().refine_settings(best) + rates))


FULL = Grid()
QUICK = Grid(
    rates=(0.03, 0.1),
    modes=("count",),
    shapes=((3, 3, None), (1, 9, 3)),
    arities=(3, 6),
    outputs=(1,),
    function_sets=(("sigmoid", "tanh"),),
    screen_seeds=(0, 1),
    screen_budget=300,
    confirm_top=2,
    confirm_seeds=(0, 1, 2),
    heldout_seeds=(1000, 1001, 1002),
    budget=600,
    goal=200,
)
# The tasks without velocities (issue 22). Per context: screen 4 shapes x 5 p x 2 feedback x 4 rates = 160 groups,
# refine 5 x 2 x 2 + 2 x 6 - 1 = 31 (the best screened setting is in both blocks); cost in the module docstring.
NV_FULL = NonMarkovGrid()
NV_QUICK = NonMarkovGrid(
    rates=(0.03, 0.1),
    modes=("probability",),
    shapes=((3, 3, None), (1, 9, 3)),
    arities=(3, 6),
    outputs=(1,),
    function_sets=(("tanh",),),
    screen_seeds=(0, 1),
    screen_budget=300,
    confirm_top=2,
    confirm_seeds=(0, 1, 2),
    heldout_seeds=(1000, 1001, 1002),
    budget=600,
    goal=200,
    screen_rates=(0.1,),
    recurrences=(0.0, 0.3),
    feedbacks=(False, True),
)

TUNED_CONTEXTS = ("paper-zero", "paper-random", "canonical")
HELDOUT_CONTEXTS = ("paper-zero", "paper-random", "paper-t4", "canonical")
TUNED_FROM = {"paper-t4": "paper-zero"}  # held out with another context's tuned setting


@dataclass(frozen=True)
class Plan:
    """A kind of sweep: the contexts it tunes and holds out, the setting its screen starts from, the rows its
    held-out stage compares the tuned setting with, its grids and its default folder (a folder keeps its kind)."""

    kind: str
    tuned: tuple[str, ...]
    heldout: tuple[str, ...]
    base: Setting
    references: tuple[tuple[str, Setting], ...]  # (name, setting), each beside the tuned on the held-out seeds
    full: Grid
    quick: Grid
    out: str
    tuned_from: tuple[tuple[str, str], ...] = ()  # (held-out context, the tuned context whose setting it uses)

    def source(self, ctx: str) -> str:
        """The tuned context whose setting a held-out context uses."""
        return dict(self.tuned_from).get(ctx, ctx)

    def select(self, contexts: list[str]) -> Plan:
        """This plan restricted to some of its tuned contexts (and the held-out contexts they serve)."""
        unknown = [c for c in contexts if c not in self.tuned]
        if unknown:
            raise ValueError(f"contexts {unknown} are not tuned by the {self.kind} sweep ({list(self.tuned)})")
        return dataclasses.replace(
            self,
            tuned=tuple(c for c in self.tuned if c in contexts),
            heldout=tuple(c for c in self.heldout if self.source(c) in contexts),
        )


MARKOV = Plan(
    "markov",
    TUNED_CONTEXTS,
    HELDOUT_CONTEXTS,
    PAPER_SETTING,
    (("paper", PAPER_SETTING),),
    FULL,
    QUICK,
    "results/sweep",
    tuple(TUNED_FROM.items()),
)
# The tasks without velocities: the screen starts from the canonical task's tuned setting, and the held-out stage
# compares the tuned setting with the study's NV-*-cgpann cell (that setting, feedforward) and its
# NV-*-cgpann-recurrent cell (the same with node-level recurrence p NONMARKOV_RECURRENCE), on the fresh seeds.
NV_BASE = Setting.from_options(TUNED["canonical"])
NONMARKOV = Plan(
    "nonmarkov",
    ("canonical-nv", "gruau"),
    ("canonical-nv", "gruau"),
    NV_BASE,
    (("feedforward", NV_BASE), ("recurrent", NV_BASE.replace(recurrence=NONMARKOV_RECURRENCE))),
    NV_FULL,
    NV_QUICK,
    "results/sweep-nonmarkov",
)
PLANS = {"markov": MARKOV, "nonmarkov": NONMARKOV}


def plan_of(contexts: list[str] | None) -> Plan:
    """The plan whose tuned contexts hold all of these (None: the markov sweep's three); ValueError when none does."""
    if not contexts:
        return MARKOV
    for plan in PLANS.values():
        if all(c in plan.tuned for c in contexts):
            return plan.select(contexts)
    known = {k: list(p.tuned) for k, p in PLANS.items()}
    raise ValueError(f"--contexts {contexts}: give contexts of one sweep only; the sweeps tune {known}")


def context_task(name: str, goal: int) -> Task:
    """The task (with its start and goal) of a context."""
    if name == "paper-zero":
        return make_task("paper", init="zero", goal=goal)
    if name == "paper-random":
        return make_task("paper", init="random", init_draw="run", goal=goal)
    if name == "paper-t4":
        return make_task("paper", init="canonical", goal=goal)
    if name in ("canonical", "canonical-nv", "gruau"):  # each from its canonical start
        return make_task(name, goal=goal)
    raise ValueError(f"unknown context {name!r}; known {list(CONTEXT_TEXT)}")


# ---------------------------------------------------------------------------------------
# Stages: the (context, setting, budget, seeds) groups each one runs
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Group:
    """One setting run on one context at one budget over some seeds."""

    stage: str
    context: str
    setting: Setting
    budget: int
    seeds: tuple[int, ...]
    generalize: bool = False

    @property
    def keeps_champions(self) -> bool:
        """Whether this group's runs keep their champion files (not the cheap tuning stages)."""
        return self.stage in ("confirm", "heldout")

    @property
    def storage(self) -> str:
        """The run-file folder (shared by groups with the same context, setting and budget)."""
        return f"{self.context}--{self.setting.id}--b{self.budget}"

    def config(self, grid: Grid) -> CGPANNConfig:
        """The run configuration."""
        return self.setting.config(context_task(self.context, grid.goal), self.budget)


STAGES = ("screen", "refine", "confirm", "heldout", "rates")


def screen_groups(grid: Grid, plan: Plan = MARKOV) -> list[Group]:
    """The grid's screen settings (Grid.screen_settings) from the plan's base, on each tuned context."""
    return [
        Group("screen", ctx, s, grid.screen_budget, grid.screen_seeds)
        for ctx in plan.tuned
        for s in grid.screen_settings(plan.base)
    ]


def refine_groups(grid: Grid, best_screen: dict[str, Setting]) -> list[Group]:
    """The grid's refine settings (Grid.refine_settings) around each context's best screened setting."""
    return [
        Group("refine", ctx, s, grid.screen_budget, grid.screen_seeds)
        for ctx, best in best_screen.items()
        for s in grid.refine_settings(best)
    ]


def confirm_groups(grid: Grid, finalists: dict[str, list[Setting]]) -> list[Group]:
    """The finalists of each context on more tuning seeds at the full budget."""
    return [Group("confirm", ctx, s, grid.budget, grid.confirm_seeds) for ctx, ss in finalists.items() for s in ss]


def heldout_groups(grid: Grid, tuned: dict[str, Setting], plan: Plan = MARKOV) -> list[Group]:
    """Tuned and reference settings (the paper's; the NV cells' for the tasks without velocities) of every
    held-out context on the fresh seeds."""
    out = []
    for ctx in plan.heldout:
        src = plan.source(ctx)
        if src not in tuned:
            continue
        for s in dict.fromkeys([tuned[src], *(r for _, r in plan.references)]):  # once if tuned is a reference
            out.append(Group("heldout", ctx, s, grid.budget, grid.heldout_seeds, generalize=True))
    return out


def rates_groups(grid: Grid, tuned: dict[str, Setting]) -> list[Group]:
    """Every rate x mode at each context's tuned setting (the screen's seeds and budget): the rate's effect
    with the tuned grid, arity, outputs and function set, which the screen did not vary together."""
    return [
        Group("rates", ctx, s.replace(mode=mode, rate=rate), grid.screen_budget, grid.screen_seeds)
        for ctx, s in tuned.items()
        for mode in grid.modes
        for rate in grid.rates
    ]


def rank_key(stats: dict, setting: Setting) -> tuple:
    """Sort key: lower mean (failures at the budget), then more successes, then further progress, then the id.

    Progress (:func:`progress`) is how far the runs got: where no setting succeeds within
    a stage's budget (the random start and the canonical task at the screen's budget), it
    is the only signal left.
    """
    return (stats["mean"], -stats["successes"], -round(stats["progress"], 9), setting.id)


# ---------------------------------------------------------------------------------------
# Run files and the runner
# ---------------------------------------------------------------------------------------


class SweepError(Exception):
    """A problem the user must resolve."""


def load_group(out: Path, group: Group, grid: Grid) -> dict[int, dict]:
    """The finished runs of a group by seed (corrupt or mismatched files are skipped and reported)."""
    cfg = group.config(grid)
    docs = {}
    for s in group.seeds:
        p = run_path(out, group.storage, s)
        if p.exists():
            try:
                docs[s] = load_run(p, cfg, s, champion=group.keeps_champions)
            except ConfigMismatch as err:
                raise SweepError(f"{err}; this folder was made with other sweep settings (use another --out)") from None
            except CorruptRun as err:
                stamp = time.strftime("%Y%m%d-%H%M%S")
                for f in (p, err.aside):
                    if f is not None and f.exists():
                        os.replace(f, f.with_name(f"{f.name}.corrupt-{stamp}"))
                print(f"sweep: {err}; moved aside, will re-run", file=sys.stderr)
    return docs


def fitness_rule(docs: list[dict]) -> str:
    """The fitness rule of a group's runs: "steps" or "damping" (run files from before the rule existed: steps)."""
    rules = {d["config"].get("task", {}).get("fitness", "steps") for d in docs}
    if len(rules) > 1:
        raise SweepError(f"a group's runs mix fitness rules {sorted(rules)}")
    return rules.pop() if rules else "steps"


def progress(docs: list[dict]) -> float:
    """How far a group's runs got, higher is further: the ranking's tiebreak after the mean and the successes.

    Steps fitness (decisions balanced, 1 to the goal): the mean of log10(1 + best fitness), the
    orders of magnitude reached, so that one long run does not outweigh the rest. Damping fitness
    (Gruau's score, 0.1 f1 + 0.9 f2): the mean best score itself. The score is already on a
    bounded-in-practice linear scale (at most 0.1 until an episode passes 100 decisions; about
    0.1 to 1 for a controller that balances the 1,000 decisions, more the better it damps; +inf
    only for a state exactly at rest), and its log would only rescale it, unevenly.
    """
    if not docs:
        return 0.0
    best = [float(d["result"]["best_fitness"]) for d in docs]
    if fitness_rule(docs) == "damping":
        return float(np.mean(best))
    return float(np.mean([math.log10(1 + f) for f in best]))


def group_stats(docs: list[dict]) -> dict:
    """The study's statistics of a group's runs (failures at the budget)."""
    ev = [int(d["result"]["evaluations"]) for d in docs]
    ok = [bool(d["result"]["success"]) for d in docs]
    st = summarize(ev, ok)
    st["ci95"] = bootstrap_ci(ev) if ev else None
    st["progress"] = progress(docs)
    st["best_fitness_median"] = float(np.median([d["result"]["best_fitness"] for d in docs])) if docs else None
    gen = [d["generalization"]["successes"] for d in docs if d.get("generalization")]
    st["generalization_mean"] = float(np.mean(gen)) if gen else None
    st["cpu_time_total"] = float(sum(d["result"]["wall_time"] for d in docs))
    return st


def run_groups(out: Path, groups: list[Group], grid: Grid, workers: int) -> list[str]:
    """Run every missing seed of the groups; returns the files written."""
    tasks, seen, slim = [], set(), {g.storage for g in groups if not g.keeps_champions}
    for g in groups:
        have = load_group(out, g, grid)
        for s in g.seeds:
            if s not in have and (g.storage, s) not in seen:
                seen.add((g.storage, s))
                tasks.append(Job(g.storage, s, g.config(grid), generalize=g.generalize))
    if not tasks:
        return []
    for g in {g.storage for g in groups}:
        prepare_dir(out / "runs" / g)
    written: list[str] = []
    errors: list[str] = []
    t0 = time.perf_counter()

    def on_done(job: Job, docs: dict) -> None:
        if job.storage in slim:  # a tuning run: its figures, not its champion
            write_json(run_path(out, job.storage, job.seed), {**docs["run"], "champion_file": None}, compact=True)
        else:
            store(out, job, docs)
        written.append(str(run_path(out, job.storage, job.seed)))
        r = docs["run"]["result"]
        n = len(written)
        if n % 25 == 0 or n == len(tasks):
            print(
                f"  [{n}/{len(tasks)}] {job.storage} seed {job.seed}: "
                f"{'success' if r['success'] else 'failure'} after {r['evaluations']} "
                f"({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )

    def on_error(job: Job, err: BaseException) -> None:
        errors.append(f"{job.storage} seed {job.seed}: {type(err).__name__}: {err}")
        print(f"  error: {errors[-1]}", file=sys.stderr, flush=True)

    print(f"running {len(tasks)} runs on {workers} worker(s)", file=sys.stderr, flush=True)
    run_local(tasks, workers, on_done, on_error)
    if errors:
        raise SweepError(f"{len(errors)} run(s) failed (finished runs are kept; run again to retry): {errors[0]}")
    return written


# ---------------------------------------------------------------------------------------
# Choices: what each stage selects from the runs before it (deterministic from the files)
# ---------------------------------------------------------------------------------------


@dataclass
class Sweep:
    """The groups of every stage run so far, their statistics, and the choices made from them."""

    grid: Grid
    stats: dict[str, dict]  # storage -> stats over the group's seeds (as far as run)
    groups: list[Group]
    best_screen: dict[str, Setting]
    finalists: dict[str, list[Setting]]
    tuned: dict[str, Setting]
    plan: Plan = MARKOV


def complete(out: Path, group: Group, grid: Grid) -> dict | None:
    """The group's statistics when every one of its seeds has a run file, else None."""
    docs = load_group(out, group, grid)
    if len(docs) < len(group.seeds):
        return None
    return group_stats([docs[s] for s in group.seeds])


def resolve(out: Path, grid: Grid, upto: str = "rates", plan: Plan = MARKOV) -> Sweep:
    """Every stage's groups and choices as far as the run files allow (a stage needs the previous one complete)."""
    stats: dict[str, dict] = {}
    groups: list[Group] = []

    def take(gs: list[Group]) -> bool:
        ok = True
        for g in gs:
            st = complete(out, g, grid)
            groups.append(g)
            if st is None:
                ok = False
            else:
                stats[f"{g.stage}:{g.storage}"] = st
        return ok

    best_screen: dict[str, Setting] = {}
    finalists: dict[str, list[Setting]] = {}
    tuned: dict[str, Setting] = {}
    sw = Sweep(grid, stats, groups, best_screen, finalists, tuned, plan)
    screen = screen_groups(grid, plan)
    if not take(screen) or upto == "screen":
        return sw
    for ctx in plan.tuned:
        cands = [g for g in screen if g.context == ctx]
        best_screen[ctx] = min(cands, key=lambda g: rank_key(stats[f"screen:{g.storage}"], g.setting)).setting
    refine = refine_groups(grid, best_screen)
    if not take(refine) or upto == "refine":
        return sw
    for ctx in plan.tuned:
        cands = {g.setting: stats[f"{g.stage}:{g.storage}"] for g in screen + refine if g.context == ctx}
        order = sorted(cands, key=lambda s: rank_key(cands[s], s))
        finalists[ctx] = order[: grid.confirm_top]
    confirm = confirm_groups(grid, finalists)
    if not take(confirm) or upto == "confirm":
        return sw
    for ctx in plan.tuned:
        cands = {g.setting: stats[f"confirm:{g.storage}"] for g in confirm if g.context == ctx}
        tuned[ctx] = min(cands, key=lambda s: rank_key(cands[s], s))
    take(heldout_groups(grid, tuned, plan))
    if upto != "heldout":
        take(rates_groups(grid, tuned))
    return sw


# ---------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------


def stage_stats(sw: Sweep, stage: str, ctx: str) -> list[tuple[Group, dict]]:
    """(group, stats) of a stage's complete groups on a context, best first."""
    rows = [
        (g, sw.stats[f"{stage}:{g.storage}"])
        for g in sw.groups
        if g.stage == stage and g.context == ctx and f"{stage}:{g.storage}" in sw.stats
    ]
    return sorted(rows, key=lambda r: rank_key(r[1], r[0].setting))


def heldout_comparison(out: Path, sw: Sweep) -> list[dict]:
    """Per held-out context: tuned vs each reference setting on the same fresh seeds, with two-sample tests.

    The markov sweep's one reference is the paper's settings (keys ``paper_stats``, ``fisher_p``,
    ``permutation_p``, as results/sweep/report.json has them); the nonmarkov sweep's are listed
    under ``references``.
    """
    rows = []
    plan = sw.plan
    for ctx in plan.heldout:
        src = plan.source(ctx)
        if src not in sw.tuned:
            continue
        gs = {g.setting: g for g in sw.groups if g.stage == "heldout" and g.context == ctx}
        groups = [gs.get(sw.tuned[src]), *(gs.get(r) for _, r in plan.references)]
        if any(g is None for g in groups):
            continue
        docs = [load_group(out, g, sw.grid) for g in groups]
        if any(len(d) < len(g.seeds) for d, g in zip(docs, groups, strict=True)):
            continue
        sts = [group_stats([d[s] for s in g.seeds]) for d, g in zip(docs, groups, strict=True)]
        evs = [[d[s]["result"]["evaluations"] for s in g.seeds] for d, g in zip(docs, groups, strict=True)]
        st_t, refs = sts[0], []
        for (name, setting), st, ev in zip(plan.references, sts[1:], evs[1:], strict=True):
            refs.append(
                {
                    "name": name,
                    "setting": setting.options(),
                    "text": setting.text(),
                    "stats": st,
                    "fisher_p": fisher_exact(st_t["successes"], st_t["runs"], st["successes"], st["runs"]),
                    "permutation_p": permutation_test_means(evs[0], ev),
                }
            )
        row = {
            "context": ctx,
            "tuned_from": src,
            "tuned": sw.tuned[src].options(),
            "tuned_text": sw.tuned[src].text(),
            "tuned_stats": st_t,
        }
        if plan.kind == "markov":
            row.update(
                paper_stats=refs[0]["stats"], fisher_p=refs[0]["fisher_p"], permutation_p=refs[0]["permutation_p"]
            )
        else:
            row["references"] = refs
        row["seeds"] = [min(groups[0].seeds), max(groups[0].seeds)]
        rows.append(row)
    return rows


def sensitivity(sw: Sweep, ctx: str) -> list[dict]:
    """Per option value: the best mean any screened/refined setting with that value reaches, vs the best overall."""
    rows = stage_stats(sw, "screen", ctx) + stage_stats(sw, "refine", ctx)
    if not rows:
        return []
    best = min(st["mean"] for _, st in rows)
    out = []
    options = [
        ("rate", lambda s: f"{s.rate:g}"),
        ("mode", lambda s: s.mode),
        ("shape", lambda s: s.shape),
        ("arity", lambda s: str(s.arity)),
        ("outputs", lambda s: str(s.outputs)),
        ("functions", lambda s: "+".join(s.functions)),
    ]
    if sw.plan.kind == "nonmarkov":  # the memory, which the markov sweep never varied
        options += [
            ("recurrence", lambda s: f"{s.recurrence:g}"),
            ("feedback", lambda s: "on" if s.feedback else "off"),
        ]
    for opt, get in options:
        values: dict[str, list] = {}
        for g, st in rows:
            values.setdefault(get(g.setting), []).append(st)
        for v, sts in values.items():
            b = min(sts, key=lambda x: (x["mean"], -x["successes"]))
            out.append(
                {
                    "option": opt,
                    "value": v,
                    "best_mean": b["mean"],
                    "best_successes": b["successes"],
                    "runs": b["runs"],
                    "x_best": b["mean"] / best,
                }
            )
    return out


def study_cell_rows(sw: Sweep, cells: dict, prefix: str, task: str, seeds: str) -> list[dict]:
    """The complete cells of a committed study report whose id starts with ``prefix``, on the sweep's budget and goal.

    Only analytic cells: the sweep's runs are analytic, so a MuJoCo cell is not on the same terms.
    """
    return committed_rows(cells, prefix, task, seeds, sw.grid.budget, sw.grid.goal)


def committed_rows(cells: dict, prefix: str, task: str, seeds: str, budget: int, goal: int) -> list[dict]:
    """The complete analytic cells of a committed study report whose id starts with ``prefix``, on this budget and goal."""
    out = []
    for cid, c in cells.items():
        cfg = c.get("config", {})
        same_terms = cfg.get("max_evals") == budget and cfg.get("task", {}).get("goal") == goal
        analytic = cfg.get("backend", "analytic") == "analytic"
        if cid.startswith(prefix) and c.get("stats", {}).get("runs") and same_terms and analytic:
            s = c["stats"]
            gen = (s.get("generalization") or {}).get("all", {}).get("mean")
            out.append({"task": task, "method": c["label"], "seeds": seeds, "stats": {**s, "generalization_mean": gen}})
    return out


def committed_cells(folder: str) -> dict | None:
    """The cells of a committed study report (results/<folder>/report.json), or None if there is none."""
    path = Path(__file__).resolve().parent.parent / "results" / folder / "report.json"
    return json.loads(path.read_text()).get("cells", {}) if path.exists() else None


def nonmarkov_study_rows(sw: Sweep, heldout: list[dict]) -> list[dict]:
    """Tuned CGPANN (held out) beside every method of the study without velocities (results/study-nonmarkov)."""
    cells = committed_cells("study-nonmarkov")
    if cells is None:
        return []
    out = []
    for r in heldout:
        ctx, held = r["context"], "held-out " + "-".join(map(str, r["seeds"]))
        out.append(
            {"task": ctx, "method": f"CGPANN tuned ({r['tuned_text']})", "stats": r["tuned_stats"], "seeds": held}
        )
        for ref in r["references"]:
            out.append(
                {"task": ctx, "method": f"CGPANN {ref['name']} ({ref['text']})", "stats": ref["stats"], "seeds": held}
            )
        out += study_cell_rows(sw, cells, f"NV-{ctx}-", ctx, "0-49 (results/study-nonmarkov)")
    return out


def table4_rows(sw: Sweep, heldout: list[dict]) -> list[dict]:
    """Tuned CGPANN beside the Table IV methods (results/table4-analytic) on the same task and budget."""
    cells = committed_cells("table4-analytic")
    if cells is None:
        return []
    by_ctx = {r["context"]: r for r in heldout}
    out = []
    for tname, ctx in (("paper", "paper-t4"), ("canonical", "canonical")):
        if ctx not in by_ctx:
            continue
        r = by_ctx[ctx]
        out.append(
            {
                "task": tname,
                "method": f"CGPANN tuned ({r['tuned_text']})",
                "stats": r["tuned_stats"],
                "seeds": "held-out " + "-".join(map(str, r["seeds"])),
            }
        )
        out.append(
            {
                "task": tname,
                "method": "CGPANN paper settings",
                "stats": r["paper_stats"],
                "seeds": "held-out " + "-".join(map(str, r["seeds"])),
            }
        )
        out += study_cell_rows(sw, cells, f"T4-{tname}-", tname, "0-49 (results/table4-analytic)")
    return out


def markov_head(sw: Sweep, heldout: list[dict], t4: list[dict]) -> list[str]:
    """The markov report's title, method, held-out comparison and Table IV."""
    g = sw.grid
    L = [
        "# CGPANN settings sweep on correct physics (analytic backend, RK4)",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M')} by `python -m analysis.sweep` from the run files in this folder. "
        "Every mean counts a failed run at its budget; CIs are 95% bootstrap intervals of the mean.",
        "",
        "## How the settings were chosen",
        "",
        f"- screen: every rate in {list(g.rates)} x mode {list(g.modes)} x shape "
        f"{[Setting(rows=r, cols=c, levels_back=lb).shape for r, c, lb in g.shapes]}, at arity 6, 4 outputs, "
        f"sigmoid+tanh; tuning seeds {g.screen_seeds[0]}-{g.screen_seeds[-1]}, budget {g.screen_budget:,};",
        f"- refine: arity {list(g.arities)} x outputs {list(g.outputs)} x function sets "
        f"{['+'.join(f) for f in g.function_sets]} around each context's best screened setting; same seeds and budget;",
        f"- confirm: the {g.confirm_top} best of screen and refine on tuning seeds {g.confirm_seeds[0]}-"
        f"{g.confirm_seeds[-1]} at the full budget {g.budget:,}; the best is the tuned setting;",
        f"- held out: tuned and paper settings on seeds {g.heldout_seeds[0]}-{g.heldout_seeds[-1]}, which took no "
        "part in any choice; full budget; champions tested on the 625 starts.",
        "- ranking: lowest mean evaluations (failures at the budget), then most successes, then further progress "
        "(mean log10(1 + best fitness) of the runs: where no setting succeeds within the budget, how far the runs "
        "got is the only signal left), then the setting id.",
        "- the paper task from the canonical start (Table IV's paper column) is held out with the paper-zero "
        "context's tuned setting: only the start differs, it was not tuned separately.",
        "",
    ]
    L += [
        "## Held-out comparison: tuned vs the paper's settings on the same fresh seeds",
        "",
        "| context | settings | successes | mean [95% CI] | median | mean of successful | generalization (of 625) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in heldout:
        L.append(f"| {CONTEXT_TEXT[r['context']]} | tuned: {r['tuned_text']} | {stats_cells(r['tuned_stats'])} |")
        L.append(f"| | paper: {PAPER_SETTING.text()} | {stats_cells(r['paper_stats'])} |")
        L.append(
            f"| | tests | successes Fisher p = {r['fisher_p']:.2g} | means permutation p = "
            f"{r['permutation_p']:.2g} | | | |"
        )
    if not heldout:
        L.append("| (held-out stage not complete) | | | | | | |")
    L.append("")
    if t4:
        L += [
            "## Where a tuned CGPANN stands in Table IV (same task, start, goal and budget)",
            "",
            "The other methods are the committed Table IV cells (seeds 0-49); CGPANN's rows are the held-out seeds.",
            "",
            "| task | method | seeds | successes | mean [95% CI] | median | mean of successful | generalization |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        L += [f"| {r['task']} | {r['method']} | {r['seeds']} | {stats_cells(r['stats'])} |" for r in t4]
        L.append("")
    return L


def nonmarkov_head(sw: Sweep, heldout: list[dict], rows: list[dict]) -> list[str]:
    """The report of the tasks without velocities: title, method, held-out comparison, the study's methods beside."""
    g = sw.grid
    refs = "; ".join(f"{name}: {st.text()}" for name, st in sw.plan.references)
    L = [
        "# CGPANN settings sweep without velocities (analytic backend, RK4)",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M')} by `python -m analysis.sweep --contexts "
        f"{' '.join(sw.plan.tuned)}` from the run files in this folder. Every mean counts a failed run at its "
        "budget; CIs are 95% bootstrap intervals of the mean.",
        "",
        "## How the settings were chosen",
        "",
        f"- screen: from the canonical task's tuned setting ({sw.plan.base.text()}), every shape "
        f"{[Setting(rows=r, cols=c, levels_back=lb).shape for r, c, lb in g.shapes]} x node-level recurrence p "
        f"{list(g.recurrences)} x output feedback {['on' if f else 'off' for f in g.feedbacks]} x "
        f"{'/'.join(g.screen_modes)} mode rate {list(g.screen_rates)}; tuning seeds "
        f"{g.screen_seeds[0]}-{g.screen_seeds[-1]}, budget {g.screen_budget:,};",
        f"- refine: arity {list(g.arities)} x outputs {list(g.outputs)} x function sets "
        f"{['+'.join(f) for f in g.function_sets]}, then every rate in {list(g.rates)} x mode {list(g.modes)}, "
        "around each context's best screened setting; same seeds and budget;",
        f"- confirm: the {g.confirm_top} best of screen and refine on tuning seeds {g.confirm_seeds[0]}-"
        f"{g.confirm_seeds[-1]} at the full budget {g.budget:,}; the best is the tuned setting;",
        f"- held out: the tuned setting and the study's CGPANN settings without velocities ({refs}) on seeds "
        f"{g.heldout_seeds[0]}-{g.heldout_seeds[-1]}, which took no part in any choice; full budget; champions "
        "tested on the 625 starts.",
        "- ranking: lowest mean evaluations (failures at the budget), then most successes, then further progress "
        "(steps fitness: mean log10(1 + best decisions balanced); damping fitness: the mean best damping score), "
        "then the setting id.",
        "",
        "## Held-out comparison: tuned vs the study's CGPANN settings (the NV cells) on the same fresh seeds",
        "",
        "| context | settings | successes | mean [95% CI] | median | mean of successful | generalization (of 625) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in heldout:
        L.append(f"| {CONTEXT_TEXT[r['context']]} | tuned: {r['tuned_text']} | {stats_cells(r['tuned_stats'])} |")
        for ref in r["references"]:
            L.append(f"| | {ref['name']}: {ref['text']} | {stats_cells(ref['stats'])} |")
            L.append(
                f"| | tuned vs {ref['name']} | successes Fisher p = {ref['fisher_p']:.2g} | means permutation p = "
                f"{ref['permutation_p']:.2g} | | | |"
            )
    if not heldout:
        L.append("| (held-out stage not complete) | | | | | | |")
    L.append("")
    if rows:
        L += [
            "## Where a tuned CGPANN stands among the methods without velocities (same task, start, goal and budget)",
            "",
            "The other methods are the complete analytic cells of the study without velocities (seeds 0-49, "
            "results/study-nonmarkov/report.md); CGPANN's tuned and reference rows are the held-out seeds.",
            "",
            "| task | method | seeds | successes | mean [95% CI] | median | mean of successful | generalization |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        L += [f"| {r['task']} | {r['method']} | {r['seeds']} | {stats_cells(r['stats'])} |" for r in rows]
        L.append("")
    return L


def write_report(out: Path, sw: Sweep, figures: bool = True) -> list[Path]:
    """report.md, report.json and the figures from the run files; returns the files written."""
    g = sw.grid
    heldout = heldout_comparison(out, sw)
    nonmarkov = sw.plan.kind == "nonmarkov"
    t4 = [] if nonmarkov else table4_rows(sw, heldout)
    beside = nonmarkov_study_rows(sw, heldout) if nonmarkov else []
    L = nonmarkov_head(sw, heldout, beside) if nonmarkov else markov_head(sw, heldout, t4)
    for ctx in sw.plan.tuned:
        L += [f"## {CONTEXT_TEXT[ctx]}", ""]
        damping = context_task(ctx, g.goal).fitness == "damping"  # a score near 0.1-1, not decisions: 3 decimals
        if ctx in sw.tuned:
            L += [f"Tuned: **{sw.tuned[ctx].text()}**.", ""]
        conf = stage_stats(sw, "confirm", ctx)
        if conf:
            L += [
                f"Confirm ({len(g.confirm_seeds)} tuning seeds, budget {g.budget:,}):",
                "",
                "| setting | successes | mean [95% CI] | median | mean of successful | generalization |",
                "| --- | --- | --- | --- | --- | --- |",
            ]
            L += [f"| {gr.setting.text()} | {stats_cells(st)} |" for gr, st in conf]
            L.append("")
        rates = stage_stats(sw, "rates", ctx)
        if rates:
            by = {(gr.setting.mode, gr.setting.rate): st for gr, st in rates}
            L += [
                f"Mutation rate at the tuned setting ({len(g.screen_seeds)} seeds, budget {g.screen_budget:,}; "
                "successes, mean evaluations):",
                "",
                "| rate | " + " | ".join(f"{m} mode" for m in g.modes) + " |",
                "| --- |" + " --- |" * len(g.modes),
            ]
            for r in g.rates:
                cells = [
                    f"{by[(m, r)]['successes']}/{by[(m, r)]['runs']}, {dash_num(by[(m, r)]['mean'])}"
                    if (m, r) in by
                    else "-"
                    for m in g.modes
                ]
                L.append(f"| {r:g} | " + " | ".join(cells) + " |")
            L.append("")
        sens = sensitivity(sw, ctx)
        if sens:
            L += [
                f"Sensitivity (screen and refine, {len(g.screen_seeds)} seeds, budget {g.screen_budget:,}): the "
                "best mean any setting with that option value reached, as a multiple of the best overall.",
                "",
                "| option | value | best mean | successes | x best |",
                "| --- | --- | --- | --- | --- |",
            ]
            L += [
                f"| {r['option']} | {r['value']} | {dash_num(r['best_mean'])} | {r['best_successes']}/{r['runs']} | "
                f"{r['x_best']:.2f} |"
                for r in sens
            ]
            L.append("")
        scr = stage_stats(sw, "screen", ctx)
        ref = stage_stats(sw, "refine", ctx)
        best = min((st["mean"] for _, st in scr + ref), default=None)
        for name, rows in (("Screen", scr), ("Refine", ref)):
            if not rows:
                continue
            L += [
                f"{name}, all {len(rows)} settings, best first (x best: mean / the best mean of screen and refine; "
                f"progress: {'mean best damping score' if damping else 'mean log10(1 + best fitness)'}):",
                "",
                "| setting | successes | mean | median | median best fitness | progress | x best |",
                "| --- | --- | --- | --- | --- | --- | --- |",
            ]
            L += [
                f"| {gr.setting.text()} | {st['successes']}/{st['runs']} | {dash_num(st['mean'])} | {dash_num(st['median'])} | "
                f"{dash_num(st['best_fitness_median'], 3 if damping else 0)} | {st['progress']:.{3 if damping else 2}f} | "
                f"{st['mean'] / best:.2f} |"
                for gr, st in rows
            ]
            L.append("")
    written = []
    figs = plot_figures(out, sw) if figures else []
    if figs:
        L += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figs] + [""]
    cpu = sum({k.split(":", 1)[1]: st["cpu_time_total"] for k, st in sw.stats.items()}.values())  # each folder once
    L += [f"Run time in the complete groups: {cpu / 60:,.1f} min of run time in all (per-run wall time, summed).", ""]
    (out / "report.md").write_text("\n".join(L))
    doc = {
        "format": SWEEP_FORMAT,
        "generated_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "grid": grid_doc(g),
        "versions": versions(),
        "best_screen": {k: v.options() for k, v in sw.best_screen.items()},
        "finalists": {k: [s.options() for s in v] for k, v in sw.finalists.items()},
        "tuned": {k: v.options() for k, v in sw.tuned.items()},
        "heldout": heldout,
        "table4": t4,
        **({"nonmarkov_study": beside} if nonmarkov else {}),
        "groups": [
            {
                "stage": gr.stage,
                "context": gr.context,
                "setting": gr.setting.options(),
                "budget": gr.budget,
                "seeds": list(gr.seeds),
                "storage": gr.storage,
                "stats": sw.stats.get(f"{gr.stage}:{gr.storage}"),
            }
            for gr in sw.groups
        ],
        "sensitivity": {ctx: sensitivity(sw, ctx) for ctx in sw.plan.tuned},
    }
    write_json(out / "report.json", doc)
    written += [out / "report.md", out / "report.json", *figs]
    return written


def grid_doc(g: Grid) -> dict:
    """The grid as JSON."""
    return {k: getattr(g, k) for k in g.__dataclass_fields__}


def nonmarkov_screen_figures(out: Path, sw: Sweep, plt: object) -> list[Path]:
    """fig-sweep-<context>.png of the tasks without velocities: success rate, mean evaluations and progress against
    the recurrence p, a line per shape and output feedback, each point the best of its rates (the ranking's)."""
    files = []
    g = sw.grid
    for ctx in sw.plan.tuned:
        rows = stage_stats(sw, "screen", ctx)  # best first: the first row of a point is its best rate
        if not rows:
            continue
        damping = context_task(ctx, g.goal).fitness == "damping"
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
        shapes = list(dict.fromkeys(gr.setting.shape for gr, _ in rows))
        colors = dict(zip(shapes, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
        for shape in shapes:
            for fb, style in ((False, "-"), (True, "--")):
                best: dict[float, dict] = {}
                for gr, st in rows:
                    if gr.setting.shape == shape and gr.setting.feedback == fb:
                        best.setdefault(gr.setting.recurrence, st)
                if not best:
                    continue
                x = sorted(best)
                label = f"{shape}, feedback {'on' if fb else 'off'}"
                axes[0].plot(
                    x, [best[p]["success_rate"] for p in x], style, marker="o", color=colors[shape], label=label
                )
                axes[1].plot(x, [best[p]["mean"] for p in x], style, marker="o", color=colors[shape])
                axes[2].plot(x, [best[p]["progress"] for p in x], style, marker="o", color=colors[shape])
        progress_text = "mean best damping score" if damping else "mean log10(1 + best decisions)"
        for ax, yl in (
            (axes[0], "success rate"),
            (axes[1], "mean evaluations (failures at the budget)"),
            (axes[2], f"progress ({progress_text})"),
        ):
            ax.set_xlabel("node-level recurrence p (best rate of each point)")
            ax.set_ylabel(yl)
            ax.grid(alpha=0.3)
        axes[0].set_ylim(-0.03, 1.03)
        axes[0].legend(fontsize=7, ncol=2)
        fig.suptitle(
            f"Screen: {CONTEXT_TEXT[ctx]}; {len(g.screen_seeds)} seeds, budget {g.screen_budget:,}", fontsize=10
        )
        fig.tight_layout()
        p = out / f"fig-sweep-{ctx}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    return files


def plot_figures(out: Path, sw: Sweep) -> list[Path]:
    """fig-sweep-<context>.png: success rate and mean evaluations against the mutation rate, a line per shape."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = nonmarkov_screen_figures(out, sw, plt) if sw.plan.kind == "nonmarkov" else []
    for ctx in sw.plan.tuned if sw.plan.kind == "markov" else ():
        rows = stage_stats(sw, "screen", ctx)
        if not rows:
            continue
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
        shapes = list(dict.fromkeys(gr.setting.shape for gr, _ in rows))
        colors = dict(zip(shapes, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
        for shape in shapes:
            for mode, style in (("count", "-"), ("probability", "--")):
                pts = sorted(
                    (gr.setting.rate, st) for gr, st in rows if gr.setting.shape == shape and gr.setting.mode == mode
                )
                if not pts:
                    continue
                x = [p[0] for p in pts]
                axes[0].plot(
                    x,
                    [p[1]["success_rate"] for p in pts],
                    style,
                    marker="o",
                    color=colors[shape],
                    label=f"{shape}, {mode}",
                )
                axes[1].plot(x, [p[1]["mean"] for p in pts], style, marker="o", color=colors[shape])
                axes[2].plot(x, [p[1]["best_fitness_median"] for p in pts], style, marker="o", color=colors[shape])
        for ax, yl in (
            (axes[0], "success rate"),
            (axes[1], "mean evaluations (failures at the budget)"),
            (axes[2], "median best fitness (decisions balanced)"),
        ):
            ax.set_xscale("log")
            ax.set_xlabel("mutation rate (count: share of genes; probability: per gene)")
            ax.set_ylabel(yl)
            ax.grid(alpha=0.3)
        axes[0].set_ylim(-0.03, 1.03)
        axes[1].set_yscale("log")
        axes[2].set_yscale("log")
        axes[0].legend(fontsize=7, ncol=2)
        g = sw.grid
        fig.suptitle(
            f"Screen: {CONTEXT_TEXT[ctx]}; arity 6, 4 outputs, sigmoid+tanh; "
            f"{len(g.screen_seeds)} seeds, budget {g.screen_budget:,}",
            fontsize=10,
        )
        fig.tight_layout()
        p = out / f"fig-sweep-{ctx}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    rates = {ctx: stage_stats(sw, "rates", ctx) for ctx in sw.plan.tuned}
    if any(rates.values()):
        fig, axes = plt.subplots(1, len(sw.plan.tuned), figsize=(15, 4.2), squeeze=False)
        for ax, ctx in zip(axes[0], sw.plan.tuned, strict=True):
            for mode, style in (("count", "-"), ("probability", "--")):
                pts = sorted((gr.setting.rate, st["success_rate"]) for gr, st in rates[ctx] if gr.setting.mode == mode)
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], style, marker="o", label=f"{mode} mode")
            ax.set_xscale("log")
            ax.set_ylim(-0.03, 1.03)
            ax.set_xlabel("mutation rate")
            ax.set_ylabel("success rate")
            ax.grid(alpha=0.3)
            tuned = sw.tuned.get(ctx)
            ax.set_title(f"{CONTEXT_TEXT[ctx]}\nat {tuned.text() if tuned else '-'}", fontsize=8)
            ax.legend(fontsize=7)
        fig.suptitle(
            f"Mutation rate at each tuned setting ({len(sw.grid.screen_seeds)} seeds, budget "
            f"{sw.grid.screen_budget:,})",
            fontsize=10,
        )
        fig.tight_layout()
        p = out / "fig-sweep-rates.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    return files


# ---------------------------------------------------------------------------------------
# The operator ablation (issue 26): the cells of analysis/cells.py on tuning or held-out seeds
# ---------------------------------------------------------------------------------------

ABLATION_SEEDS = {"tuning": tuple(range(50)), "heldout": tuple(range(1000, 1050))}


@dataclass(frozen=True)
class CellGroup:
    """One ablation cell run over some seeds (the runner's view of a group: storage, seeds, configuration)."""

    cell: Cell
    seeds: tuple[int, ...]
    generalize: bool = False
    stage: str = "ablation"
    keeps_champions: bool = True

    @property
    def context(self) -> str:
        """The cell's context (the middle of ``AB-``, ``SENS-`` or ``WR-<context>-<combo>``)."""
        return next(c for c in ABLATION_CONTEXTS if self.cell.id.partition("-")[2].startswith(f"{c}-"))

    @property
    def storage(self) -> str:
        """The run-file folder: the cell id and its budget (tuning and held-out seeds share it)."""
        return f"{self.cell.id}--b{self.cell.config.max_evals}"

    def config(self, grid: Grid | None = None) -> CGPANNConfig:
        """The run configuration (the grid plays no part)."""
        return self.cell.config


def parse_value(text: str) -> object:
    """An operator value from the command line: none, an int, a float, or the text itself."""
    if text.lower() == "none":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_combo(spec: str) -> tuple[str, dict]:
    """``NAME=field:value,field:value`` -> (NAME, fields); a malformed spec raises ValueError saying why."""
    name, sep, body = spec.partition("=")
    if not sep or not name or not body:
        raise ValueError(f"--operators {spec!r}: expected NAME=field:value[,field:value...]")
    if not re.fullmatch(r"[A-Za-z0-9.+_-]+", name):
        raise ValueError(f"--operators {spec!r}: the name {name!r} may hold only letters, digits and . + _ -")
    ops = {}
    for part in body.split(","):
        key, sep, val = part.partition(":")
        if not sep:
            raise ValueError(f"--operators {spec!r}: {part!r} is not field:value")
        ops[key.strip().replace("-", "_")] = parse_value(val.strip())
    return name, ops


def ablation_groups(cells: list[Cell], seeds: tuple[int, ...], generalize: bool) -> list[CellGroup]:
    """A group per ablation cell over the seeds."""
    return [CellGroup(c, seeds, generalize) for c in cells]


def ablation_rows(out: Path, groups: list[CellGroup]) -> dict[str, list[dict]]:
    """Per context, a row per group: its cell, seeds, finished runs, statistics (None unless every seed is done)."""
    rows: dict[str, list[dict]] = {}
    for g in groups:
        docs = load_group(out, g, FULL)
        done = [docs[s] for s in g.seeds if s in docs]
        st = group_stats(done) if len(done) == len(g.seeds) else None
        ev = [int(d["result"]["evaluations"]) for d in done]
        runs = [{"success": bool(d["result"]["success"]), "tuning": d["result"].get("tuning")} for d in done]
        rows.setdefault(g.context, []).append(
            {
                "cell": g.cell,
                "context": g.context,
                "seeds": g.seeds,
                "stats": st,
                "evals": ev,
                "runs": runs,
                "done": len(done),
            }
        )
    return rows


# The committed cells each ablation context stands beside: (results folder, cell id prefix).
ABLATION_BESIDE = {
    "canonical": ("table4-analytic", "T4-canonical-"),
    "paper-t4": ("table4-analytic", "T4-paper-"),
    "nv": ("study-nonmarkov", "NV-canonical-nv-"),
    "gruau": ("study-nonmarkov", "NV-gruau-"),
}


def ablation_beside(budget: int, goal: int) -> dict[str, list[dict]]:
    """Per ablation context, the other methods' committed cells on the same task, start, budget and goal."""
    out = {}
    for ctx, (folder, prefix) in ABLATION_BESIDE.items():
        cells = committed_cells(folder)
        if cells:
            out[ctx] = committed_rows(cells, prefix, ctx, f"0-49 (results/{folder})", budget, goal)
    return out


def ablation_report(out: Path, groups: list[CellGroup], seed_set: str) -> list[Path]:
    """report-<seed set>.md and .json: per context, every cell's figures and its tests against the tuned row."""
    rows = ablation_rows(out, groups)
    L = [
        f"# CGPANN operator ablation (issue 26), {seed_set} seeds",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M')} by `python -m analysis.sweep --ablation --seeds {seed_set}` "
        "from the run files in this folder. Analytic backend, RK4. Every mean counts a failed run at its budget; "
        "CIs are 95% bootstrap intervals of the mean; p-values against the row `tuned` of the same context on "
        "the same seeds: successes by Fisher's exact test, mean evaluations by a two-sided permutation test "
        "(cgpann/stats.py). Each cell's configuration is its context's tuned setting from the sweep (cgpann/presets.py "
        "`TUNED`) plus exactly the operator fields named in its label (analysis/cells.py: `OPERATOR_COMBOS`; "
        "`SENSITIVITY` for SENS-* cells, `RANGE_COMBOS` for the weight range's WR-* cells).",
        "",
    ]
    doc_rows = []
    for ctx, rs in rows.items():
        seeds = rs[0]["seeds"]
        L += [
            f"## {CONTEXT_TEXT[ctx]}",
            "",
            f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} runs per cell), budget {rs[0]['cell'].config.max_evals:,}.",
            "",
        ]
        lines, docs = ablation_table(ctx, rs)
        L += [*lines, ""]
        doc_rows += docs
    cpu = sum(r["stats"]["cpu_time_total"] for rs in rows.values() for r in rs if r["stats"])
    L += [f"Run time of the complete cells: {cpu / 60:,.1f} min (per-run wall time, summed).", ""]
    md, js = out / f"report-{seed_set}.md", out / f"report-{seed_set}.json"
    md.write_text("\n".join(L))
    write_json(
        md.with_suffix(".json"),
        {
            "format": ABLATION_FORMAT,
            "seed_set": seed_set,
            "versions": versions(),
            "generated_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "cells": doc_rows,
        },
    )
    return [md, js]


def ablation_main(args: argparse.Namespace, ap: argparse.ArgumentParser) -> int:
    """The ``--ablation`` command: run the missing runs of the ablation cells and write the report."""
    combos = dict(OPERATOR_COMBOS)
    try:
        for spec in args.operators or []:
            name, ops = parse_combo(spec)
            if name in combos or name == "paper":
                raise ValueError(f"--operators: combination name {name!r} is taken; known {['paper', *combos]}")
            combos[name] = ops
        cells = ablation_cells(budget=args.max_evals or FULL.budget, combos=combos)
    except ValueError as err:
        ap.error(str(err))
    budget = args.max_evals or FULL.budget
    every = cells + sensitivity_cells(budget=budget) + range_cells(budget=budget)  # what the report's section reads
    if args.cells:  # the sensitivity (SENS-*) and weight-range (WR-*) cells only by name: a plain --ablation, AB-*
        cells = [c for c in every if any(fnmatch.fnmatchcase(c.id, p) for p in args.cells)]
        if not cells:
            ap.error(
                f"--cells {args.cells} matches no ablation cell; ids are AB-<context>-<combination>, "
                "SENS-<context>-<combination> (the sensitivity cells) and WR-<context>-<combination> (the weight range)"
            )
    seeds = ABLATION_SEEDS[args.seeds][: args.runs or None]
    out = args.out or Path("results/ablation")
    try:
        prepare_dir(out)
    except OutputError as err:
        ap.error(str(err))
    if (out / "sweep.json").exists():
        ap.error(f"{out} holds a settings sweep (sweep.json); the ablation goes in another --out")
    lock = FolderLock(out, "sweep.lock")
    try:
        lock.acquire()
    except LockHeld as err:
        ap.error(str(err))
    written: list[str] = []
    try:
        marker = out / "ablation.json"
        if not marker.exists():
            write_json(
                marker,
                {"format": ABLATION_FORMAT, "versions": versions(), "created_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")},
            )
            written.append(str(marker))
        groups = ablation_groups(cells, tuple(seeds), generalize=not args.no_generalize)
        if not args.report_only:
            print(f"ablation: {len(groups)} cells x {len(seeds)} seeds ({args.seeds})", file=sys.stderr, flush=True)
            written += run_groups(out, groups, FULL, args.workers)
        written += [str(p) for p in ablation_report(out, groups, args.seeds)]
        rows_by_set = {s: ablation_rows(out, [CellGroup(c, ABLATION_SEEDS[s]) for c in every]) for s in SEED_SETS}
        beside = ablation_beside(every[0].config.max_evals, every[0].config.task.goal) if every else {}
        written += [str(p) for p in needs_report(out, rows_by_set, figures=not args.no_figures, beside=beside)]
    except SweepError as err:
        print(f"{ap.prog}: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: every finished run is kept in {out}; run the same command to continue", file=sys.stderr)
        return 130
    finally:
        lock.release()
    n_runs = sum(1 for w in written if "/runs/" in w)
    print(
        f"wrote {n_runs} run file(s) under {out / 'runs'}; {', '.join(w for w in written if '/runs/' not in w)}",
        file=sys.stderr,
    )
    return 0


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    ap = argparse.ArgumentParser(
        prog="python -m analysis.sweep", description=__doc__.splitlines()[0], formatter_class=HelpFormatter
    )
    ap.add_argument(
        "--stages",
        nargs="+",
        choices=STAGES,
        default=list(STAGES),
        help="stages to run, in order (each needs the ones before it complete)",
    )
    ap.add_argument("--workers", type=positive_int, default=min(2, os.cpu_count() or 1))
    ap.add_argument(
        "--contexts",
        nargs="+",
        default=None,
        metavar="CONTEXT",
        help=f"the contexts to tune (default: {' '.join(MARKOV.tuned)}); the tasks without velocities, "
        f"{' '.join(NONMARKOV.tuned)}, are a sweep of their own (default --out {NONMARKOV.out})",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"default {MARKOV.out} ({NONMARKOV.out} for the tasks without velocities); --quick: runs/sweep-quick "
        "(runs/sweep-nonmarkov-quick)",
    )
    ap.add_argument("--quick", action="store_true", help="a tiny grid for a smoke test (never in results/)")
    ap.add_argument("--report-only", action="store_true", help="write the report from the run files; run nothing")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ab = ap.add_argument_group("the operator ablation (issue 26; analysis/cells.py's AB-* cells)")
    ab.add_argument("--ablation", action="store_true", help="run the operator ablation instead of the sweep")
    ab.add_argument(
        "--seeds", choices=tuple(ABLATION_SEEDS), default="tuning", help="tuning 0-49 or held-out 1000-1049"
    )
    ab.add_argument("--runs", type=positive_int, default=None, help="the first N seeds of the set (default all 50)")
    ab.add_argument("--max-evals", type=positive_int, default=None, help=f"budget per run (default {FULL.budget})")
    ab.add_argument("--cells", nargs="+", default=None, metavar="GLOB", help="ablation cell ids, e.g. 'AB-canonical-*'")
    ab.add_argument(
        "--operators",
        nargs="+",
        default=None,
        metavar="NAME=FIELD:VALUE,...",
        help="extra combinations on top of the tuned setting, e.g. sigma0.5=weight_sigma:0.5,sigma_adaptation:lognormal",
    )
    ab.add_argument("--no-generalize", action="store_true", help="skip the 625-state test of the champions")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.ablation and args.contexts:
        ap.error("--contexts is an option of the settings sweep; the ablation's contexts are its cells (--cells)")
    if args.ablation:
        return ablation_main(args, ap)
    ablation_only = [o for o in ("runs", "max_evals", "cells", "operators") if getattr(args, o)]
    if ablation_only or args.no_generalize or args.seeds != "tuning":
        ap.error("--seeds, --runs, --max-evals, --cells, --operators and --no-generalize are options of --ablation")
    try:
        plan = plan_of(args.contexts)
    except ValueError as err:
        ap.error(str(err))
    grid = plan.quick if args.quick else plan.full
    quick_out = "runs/sweep-quick" if plan.kind == "markov" else "runs/sweep-nonmarkov-quick"
    out = args.out or Path(quick_out if args.quick else plan.out)
    try:
        prepare_dir(out)
    except OutputError as err:
        ap.error(str(err))
    marker = out / "sweep.json"
    kind = {"format": SWEEP_FORMAT, "grid": json.loads(json.dumps(grid_doc(grid)))}
    if plan.kind != "markov":  # the markov sweep's folders (results/sweep) predate the key
        kind["kind"] = plan.kind
    if (out / "ablation.json").exists():
        ap.error(f"{out} holds the operator ablation (ablation.json); the sweep goes in another --out")
    if marker.exists():
        try:
            saved = json.loads(marker.read_text())
        except (OSError, json.JSONDecodeError) as err:
            ap.error(f"{marker} is unreadable ({err}); it records the sweep's grid: restore it or use another --out")
        if saved.get("kind", "markov") != plan.kind:
            ap.error(
                f"{out} holds the {saved.get('kind', 'markov')} sweep (contexts "
                f"{' '.join(PLANS[saved.get('kind', 'markov')].tuned) if saved.get('kind', 'markov') in PLANS else '?'}"
                f"), not the {plan.kind} one: a folder keeps its kind; use another --out"
            )
        if saved.get("grid") != kind["grid"]:
            ap.error(
                f"{out} holds a sweep made with another grid ({'--quick' if not args.quick else 'the full one'}?);"
                " use another --out"
            )
    lock = FolderLock(out, "sweep.lock")
    try:
        lock.acquire()
    except LockHeld as err:
        ap.error(str(err))
    written: list[str] = []
    try:
        if not marker.exists():
            write_json(marker, {**kind, "versions": versions(), "created_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
            written.append(str(marker))
        if not args.report_only:
            for stage in STAGES:
                if stage not in args.stages:
                    continue
                sw = resolve(out, grid, upto=stage, plan=plan)
                gs = [gr for gr in sw.groups if gr.stage == stage]
                if not gs:
                    before = STAGES[STAGES.index(stage) - 1]
                    raise SweepError(f"stage {stage} needs stage {before} complete first (run --stages {before})")
                print(f"stage {stage}: {len(gs)} groups", file=sys.stderr, flush=True)
                written += run_groups(out, gs, grid, args.workers)
        sw = resolve(out, grid, plan=plan)
        written += [str(p) for p in write_report(out, sw, figures=not args.no_figures)]
    except SweepError as err:
        print(f"{ap.prog}: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: every finished run is kept in {out}; run the same command to continue", file=sys.stderr)
        return 130
    finally:
        lock.release()
    n_runs = sum(1 for w in written if w.endswith(".json") and "/runs/" in w)
    print(
        f"wrote {n_runs} run file(s) (with champions) under {out / 'runs'}; "
        f"{', '.join(w for w in written if '/runs/' not in w)}",
        file=sys.stderr,
    )
    for ctx, s in sw.tuned.items():
        print(f"tuned for {CONTEXT_TEXT[ctx]}: {s.text()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
