"""Every cell of the study: the paper's Tables II-IV and backend effect, Table IV on equal terms, the readings.

A cell is one configuration run with seeds first_seed .. first_seed + runs - 1; the study
(analysis/study.py) runs them and the report (analysis/report.py and its sections) shows
them, both reading the cells from here. The paper's figures the cells compare with are in
analysis/paper.py.

**The paper's cells** (``define_cells``): Tables II (zero start) and III (random start drawn
once per run), 12 cells each; Table IV from the canonical start (cgpann, random search, the
weight-only ES); the backend effect (one cell on three physics).

**Table IV on equal terms** (``table4_cells``): cells ``T4-<task>-<method>`` for task ``paper``
(bang-bang +-10 N, Coulomb cart friction, raw inputs) and ``canonical`` (the NEAT 1.2
benchmark: continuous force, no cart friction, scaled inputs plus a 0.5 bias input), each
method of cgpann/methods. Both tasks start from the canonical state (long pole at 0.07 rad),
where the published figures were measured, so the two tables differ only in the task. Every
cell has the study's goal and budget and the same seeds. On the paper task the cgpann,
random-search and weights-es cells have the configuration of the IV-* cells, so a study
folder holding both shares their runs.

**Without velocities** (``nonmarkov_cells``; ``python -m analysis.study --nonmarkov``, default
folder ``results/study-nonmarkov``): every method on the two tasks without velocities
(``canonical-nv``: decisions survived; ``gruau``: Gruau's damping fitness), analytic RK4,
and one MuJoCo cell per task for the backend effect; cell ids ``NV-<task>-<method>``.

**The paper's alternative readings** (``reading_cells``; ``python -m analysis.study --readings``):
what a simulator would have had to do for the paper's figures. Two places in the paper's
text allow a very different, easy problem (facts.md section 7; issue 9). Each reading below
is a task (cgpann/task.py) plus an integrator; its cells are the paper's Table II (zero
start) and Table III (random start drawn once per run), all 12 cells each, on the analytic
backend:

- ``printed-euler``: equations (2) and (4) as printed (``+ g sin(theta)``) with g = +9.8,
  i.e. a reversed gravity: the poles hang below the hinge; the paper's explicit Euler;
- ``printed2-euler``: only (2) as printed; explicit Euler;
- ``noangle-euler``: the correct equations but no angle failure (Section V's 36 compared
  with radians, or never tested): only the track ends an evaluation; explicit Euler;
- ``printed-noangle-euler``: both of the above; explicit Euler;
- ``printed-rk4``: the printed equations integrated with RK4 (2 x 0.01 s per decision).

The correct physics stays the default everywhere: these cells exist only in a study run
with ``--readings`` (default folder ``results/study-readings``), never beside the paper's
cells. Cell ids are ``<reading>-<table>-<size>x<size>-r<rate>-o<outputs>``; Table II
cells of every reading come first, so a study cut short has the headline question answered.
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from analysis.paper import (
    LITERATURE_TABLE_IV,
    OUTPUTS,
    PAPER_NOTES,
    PAPER_TABLE_II,
    PAPER_TABLE_III,
    PAPER_TABLES,
    PUBLISHED_BY_METHOD,
    RATES,
    SIZES,
)
from cgpann.methods import make_config
from cgpann.methods.cgpann import OPERATOR_OPTIONS, CGPANNConfig
from cgpann.methods.weights_es import WeightsESConfig
from cgpann.params import TASK
from cgpann.task import PAPER, Task, make_task

# ---------------------------------------------------------------------------------------
# The paper's cells
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """One row of a table: an id, what it compares to, and the run configuration."""

    id: str
    group: str  # "II", "III", "IV", "backend", "T4"
    config: CGPANNConfig | WeightsESConfig
    label: str
    paper: float | None = None
    note: str = ""

    @property
    def method(self) -> str:
        """The search method of the cell's configuration."""
        return self.config.method


@dataclass(frozen=True)
class Settings:
    """Study-wide settings that shape every cell."""

    backend: str = "analytic"
    sizes: tuple[int, ...] = SIZES
    max_evals: int = 100_000
    goal: int = TASK.goal
    hidden: int = 5  # hidden neurons of the weight-only baseline
    model: str | None = None  # MJCF file of the MuJoCo cells (None: the packaged model); study.json has its hash
    readings: bool = False  # the paper's alternative readings instead of its cells (reading_cells below)
    nonmarkov: bool = False  # the tasks without velocities instead of the paper's cells (nonmarkov_cells below)

    @property
    def kind(self) -> str:
        """Which study a folder of these settings holds: "readings", "nonmarkov" or "paper"."""
        return study_kind(self.readings, self.nonmarkov)


STUDY_KINDS = {
    "paper": "the paper's cells",
    "readings": "the paper's alternative readings (--readings)",
    "nonmarkov": "the tasks without velocities (--nonmarkov)",
}


def study_kind(readings: bool, nonmarkov: bool) -> str:
    """The kind of study of these settings; ValueError when both are asked for."""
    if readings and nonmarkov:
        raise ValueError("--readings and --nonmarkov are two studies of their own: run them in separate folders")
    return "readings" if readings else "nonmarkov" if nonmarkov else "paper"


def define_cells(s: Settings) -> list[Cell]:
    """Every cell of the study, in the order they are run and reported."""
    if s.readings:  # a study of its own: readings are never mixed with the correct physics' cells
        return reading_cells(s)
    if s.nonmarkov:  # a study of its own: the tasks without velocities
        return nonmarkov_cells(s)
    common = {"max_evals": s.max_evals, "model": s.model if s.backend == "mujoco" else None}
    cells: list[Cell] = []
    for group, init, paper in (("II", "zero", PAPER_TABLE_II), ("III", "random", PAPER_TABLE_III)):
        for rate in RATES:
            for size in s.sizes:
                for outputs in OUTPUTS:
                    cfg = CGPANNConfig(
                        task=make_task(init=init, init_draw="run", goal=s.goal),
                        backend=s.backend,
                        rows=size,
                        cols=size,
                        outputs=outputs,
                        mutation_rate=rate,
                        **common,
                    )
                    start = "zero start" if init == "zero" else "random start (drawn once per run)"
                    cells.append(
                        Cell(
                            f"{group}-{size}x{size}-r{rate:g}-o{outputs}",
                            group,
                            cfg,
                            f"{size}x{size}, rate {rate:g}, {outputs} output(s), {start}",
                            paper.get((size, rate, outputs)),
                            PAPER_NOTES.get((group, size, rate, outputs), ""),
                        )
                    )
    big = max(s.sizes)
    headline = {"rows": big, "cols": big, "outputs": 4, "mutation_rate": 0.1}
    start_canonical = make_task(init="canonical", goal=s.goal)
    canonical = CGPANNConfig(task=start_canonical, backend=s.backend, **headline, **common)
    cells += [
        Cell(
            "IV-cgpann",
            "IV",
            canonical,
            f"CGPANN (1+4)-ES, {big}x{big}, rate 0.1, 4 outputs",
            LITERATURE_TABLE_IV["CGPANN"] if big == 15 else None,
            f"the paper's {LITERATURE_TABLE_IV['CGPANN']} is its zero-start 15x15 cell, not the canonical start",
        ),
        Cell(
            "IV-random-search",
            "IV",
            CGPANNConfig(task=start_canonical, backend=s.backend, method="random-search", **headline, **common),
            f"random search over the same {big}x{big} CGPANN genotype",
        ),
        Cell(
            "IV-weights-es",
            "IV",
            WeightsESConfig(task=start_canonical, backend=s.backend, hidden=s.hidden, mutation_rate=0.1, **common),
            f"(1+4)-ES on the weights of a fixed 6-{s.hidden}-1 tanh network, rate 0.1",
        ),
    ]
    for backend, integrator in (("mujoco", "rk4"), ("analytic", "euler"), ("analytic", "rk4")):
        cfg = CGPANNConfig(
            task=make_task(init="zero", goal=s.goal),
            backend=backend,
            integrator=integrator,
            **headline,
            **{**common, "model": s.model if backend == "mujoco" else None},
        )
        what = (
            "explicit Euler, 1 step per decision (the paper's)"
            if integrator == "euler"
            else "RK4, 2 steps per decision"
        )
        cells.append(
            Cell(
                f"backend-{backend}-{integrator}",
                "backend",
                cfg,
                f"{backend} {what}; {big}x{big}, rate 0.1, 4 outputs, zero start",
                PAPER_TABLE_II.get((big, 0.1, 4)),
            )
        )
    cells += table4_cells(s)  # Table IV on equal terms: every method on both tasks
    return cells


# ---------------------------------------------------------------------------------------
# Table IV on equal terms: every method on both tasks, the same budget, start and goal for all
# ---------------------------------------------------------------------------------------

TASKS = ("paper", "canonical")
METHOD_ORDER = ("cgpann", "random-search", "weights-es", "neat", "cma-es", "cosyne")


def table4_cells(s: Settings) -> list[Cell]:
    """The T4-* cells for study settings ``s``; the published figures (analysis/paper.py) only on the canonical task."""
    big = max(s.sizes)
    cells = []
    for tname in TASKS:
        task = make_task(tname, init="canonical", goal=s.goal)
        common = {
            "task": task,
            "backend": s.backend,
            "max_evals": s.max_evals,
            "model": getattr(s, "model", None) if s.backend == "mujoco" else None,
        }
        for m in METHOD_ORDER:
            if m in ("cgpann", "random-search"):
                cfg = CGPANNConfig(method=m, rows=big, cols=big, outputs=4, mutation_rate=0.1, **common)
                label = (
                    f"CGPANN (1+4)-ES, {big}x{big}, rate 0.1, 4 outputs"
                    if m == "cgpann"
                    else f"random search over the {big}x{big} CGPANN genotype"
                )
            elif m == "weights-es":
                cfg = make_config(m, hidden=s.hidden, mutation_rate=0.1, **common)
                label = f"(1+4)-ES on the weights of a fixed {task.n_inputs}-{s.hidden}-1 tanh network, rate 0.1"
            elif m == "neat":
                cfg = make_config(m, **common)
                label = f"NEAT (neat-python 2.0.0), population {cfg.pop_size}"
            elif m == "cma-es":
                cfg = make_config(m, hidden=s.hidden, **common)
                label = f"CMA-ES (pycma) on a fixed {task.n_inputs}-{s.hidden}-1 tanh network, sigma0 {cfg.sigma0:g}"
            else:
                cfg = make_config(m, hidden=s.hidden, **common)
                label = f"CoSyNE on a fixed {task.n_inputs}-{s.hidden}-1 tanh network, {cfg.pop_size} per subpopulation"
            paper = PUBLISHED_BY_METHOD.get(m) if tname == "canonical" else None
            cells.append(Cell(f"T4-{tname}-{m}", "T4", cfg, label, paper))
    return cells


# ---------------------------------------------------------------------------------------
# The paper's alternative readings
# ---------------------------------------------------------------------------------------

GROUP = "readings"  # the cells' group: the paper-cell sections of the report skip it


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: task options over the paper task, and the integrator."""

    name: str
    title: str
    options: dict = field(default_factory=dict)
    integrator: str = "euler"

    def task(self, **start) -> Task:
        """The paper task with this reading's options (and the given start/goal options)."""
        return PAPER.replace(**self.options, **start)


READINGS: dict[str, Reading] = {
    r.name: r
    for r in (
        Reading(
            "printed-euler",
            "(i) (2) and (4) as printed: reversed gravity, hanging poles; explicit Euler",
            {"equations": "printed"},
        ),
        Reading("printed2-euler", "(ii) only (2) as printed; explicit Euler", {"equations": "printed-2"}),
        Reading(
            "noangle-euler",
            "(iii) correct equations, no angle limit (only the track ends a run); explicit Euler",
            {"angle_limit": None},
        ),
        Reading(
            "printed-noangle-euler",
            "(iv) (2) and (4) as printed and no angle limit; explicit Euler",
            {"equations": "printed", "angle_limit": None},
        ),
        Reading(
            "printed-rk4",
            "(i) on RK4: (2) and (4) as printed, RK4 (2 x 0.01 s per decision)",
            {"equations": "printed"},
            "rk4",
        ),
    )
}
# Reference problems for the random-genome solve rate only (no cells): the correct physics.
REFERENCE = {
    "correct-euler": Reading("correct-euler", "correct equations and angle limit (the default); explicit Euler"),
    "correct-rk4": Reading("correct-rk4", "correct equations and angle limit (the default); RK4", {}, "rk4"),
}
TABLE_INITS = {"II": "zero", "III": "random"}
CELL_ID = re.compile(r"^(?P<reading>.+)-(?P<table>II|III)-(?P<size>\d+)x\d+-r(?P<rate>[0-9.]+)-o(?P<outputs>\d+)$")


def cell_id(reading: str, table: str, size: int, rate: float, outputs: int) -> str:
    """The id of one reading cell."""
    return f"{reading}-{table}-{size}x{size}-r{rate:g}-o{outputs}"


def parse_cell_id(cid: str) -> tuple[str, str, tuple[int, float, int]] | None:
    """(reading, table, (size, rate, outputs)) of a reading cell id, or None for any other cell."""
    m = CELL_ID.match(cid)
    if not m or m["reading"] not in READINGS:
        return None
    return m["reading"], m["table"], (int(m["size"]), float(m["rate"]), int(m["outputs"]))


def reading_cells(s: Settings) -> list[Cell]:
    """Every reading cell for the study settings ``s``, Table II first."""
    if s.backend != "analytic":
        raise ValueError(
            "the reading cells run on the analytic backend (the paper's explicit Euler and the "
            "printed-2 reading exist only there); drop --backend"
        )
    cells = []
    for table, init in TABLE_INITS.items():
        start = "zero start" if init == "zero" else "random start (drawn once per run)"
        for r in READINGS.values():
            for rate in RATES:
                for size in s.sizes:
                    for outputs in OUTPUTS:
                        task = r.task(init=init, init_draw="run", goal=s.goal)
                        cfg = CGPANNConfig(
                            task=task,
                            backend="analytic",
                            integrator=r.integrator,
                            rows=size,
                            cols=size,
                            outputs=outputs,
                            mutation_rate=rate,
                            max_evals=s.max_evals,
                        )
                        key = (size, rate, outputs)
                        cells.append(
                            Cell(
                                cell_id(r.name, table, *key),
                                GROUP,
                                cfg,
                                f"{r.name}: {size}x{size}, rate {rate:g}, {outputs} output(s), {start}",
                                PAPER_TABLES[table].get(key),
                                PAPER_NOTES.get((table, *key), ""),
                            )
                        )
    return cells


def check_folder(out: Path, readings: bool, nonmarkov: bool = False) -> None:
    """Refuse a study folder that holds another kind of study (the paper's cells, the readings, no velocities)."""
    path = out / "study.json"
    if not path.exists():
        return
    try:
        saved = json.loads(path.read_text()).get("settings", {})
        held = study_kind(bool(saved.get("readings", False)), bool(saved.get("nonmarkov", False)))
    except (OSError, json.JSONDecodeError, AttributeError, ValueError):
        return  # scan() reports unreadable run files; a broken study.json is rewritten
    want = study_kind(readings, nonmarkov)
    if held != want:
        raise ValueError(
            f"{out} holds a study of {STUDY_KINDS[held]}; a study of {STUDY_KINDS[want]} goes in another "
            "--out folder, so each kind of study has a report of its own"
        )


# ---------------------------------------------------------------------------------------
# The issue-26 operator ablation: each operator alone and in combination on top of the tuned setting
# ---------------------------------------------------------------------------------------

ABLATION_GROUP = "ablation"
# The contexts of the ablation: the canonical task and the paper task from the zero and the canonical start, each
# on its issue-13 tuned setting (cgpann/presets.py; paper-t4 the paper-zero one), and the two tasks without
# velocities on theirs (issue 22's sweep). The first three are analysis.sweep's context names; the last two are
# "nv" and "gruau" rather than "canonical-nv", so that a cell glob like 'AB-canonical-*' still means one context.
ABLATION_CONTEXTS = {
    "canonical": ("canonical", "canonical"),
    "paper-zero": ("paper", "zero"),
    "paper-t4": ("paper", "canonical"),
    "nv": ("canonical-nv", "canonical"),
    "gruau": ("gruau", "canonical"),
}
ABLATION_TUNED_FROM = {
    "canonical": "canonical",
    "paper-zero": "paper-zero",
    "paper-t4": "paper-zero",
    "nv": "canonical-nv",
    "gruau": "gruau",
}
# Named operator combinations: the CGPANNConfig fields each sets on top of the tuned setting (the pilot's values,
# results/ablation-pilot). "tuned" (no operator) is the reference row the others are tested against.
OPERATOR_COMBOS: dict[str, dict] = {
    "tuned": {},
    "single": {"mutation_mode": "single"},
    "sigma0.3": {"weight_sigma": 0.3},
    "sigma0.3-lognormal": {"weight_sigma": 0.3, "sigma_adaptation": "lognormal"},
    "one-fifth": {"rate_adaptation": "one-fifth"},
    "grow1-50": {"cols_start": 1, "grow_after": 50},
    "single+sigma0.3": {"mutation_mode": "single", "weight_sigma": 0.3},
    "single+sigma0.3-lognormal": {"mutation_mode": "single", "weight_sigma": 0.3, "sigma_adaptation": "lognormal"},
    "sigma0.3-lognormal+grow1-50": {
        "weight_sigma": 0.3,
        "sigma_adaptation": "lognormal",
        "cols_start": 1,
        "grow_after": 50,
    },
    "sigma0.3-lognormal+one-fifth": {
        "weight_sigma": 0.3,
        "sigma_adaptation": "lognormal",
        "rate_adaptation": "one-fifth",
    },
    # The Lamarckian hybrid (cgpann.tuning): CMA-ES tunes the parent's active weights after each improvement,
    # or every 25 generations (settings A and C of the issue-26a pilot; B, improve/1000/sigma 0.5, had the worst mean).
    "cma300": {"tune_weights": "cma", "tune_evals": 300, "tune_sigma": 0.3},
    "cma200-every25": {"tune_weights": "cma", "tune_when": "every:25", "tune_evals": 200, "tune_sigma": 0.3},
}
# The fields an operator combination may set (mutation_mode only to "single": the other modes are the setting's;
# weight_range: the network's weight range, cgpann.genome).
OPERATOR_FIELDS = ("mutation_mode", *OPERATOR_OPTIONS, "weight_range")
# Why a context's task cannot run a combination (the report names the combinations left out): the Lamarckian
# hybrid (cgpann.tuning) tunes on decisions survived, so it has no form for Gruau's damping fitness.
NO_DAMPING_FORM = "the CMA-ES weight tuning counts decisions survived; it has no form for the damping fitness"


def combo_excluded(task: Task, ops: dict) -> str | None:
    """Why the combination cannot run on the task (then the ablation has no cell of it there), or None."""
    if task.fitness == "damping" and ops.get("tune_weights", "none") != "none":
        return NO_DAMPING_FORM
    return None


def operator_text(ops: dict) -> str:
    """An operator combination in words (the row labels of the ablation report)."""
    if not ops:
        return "no operator"
    parts = []
    if ops.get("weight_range", 1.0) != 1.0:
        parts.append(f"weights in [-{ops['weight_range']:g}, {ops['weight_range']:g}]")
    if ops.get("mutation_mode") == "single":
        parts.append("single active mutation")
    if ops.get("weight_sigma") is not None:
        ad = ops.get("sigma_adaptation", "none")
        parts.append(f"weight sigma {ops['weight_sigma']:g}" + ("" if ad == "none" else f" {ad}"))
    if ops.get("rate_adaptation", "none") != "none":
        parts.append(f"{ops['rate_adaptation']} rate rule (window {ops.get('rate_window', 10)})")
    if ops.get("cols_start") is not None:
        parts.append(
            f"growing size (from {ops['cols_start']} column(s), +1 after {ops.get('grow_after', 100)} stalled)"
        )
    if ops.get("tune_weights", "none") != "none":
        parts.append(
            f"CMA-ES weight tuning ({ops.get('tune_when', 'improve')}, {ops.get('tune_evals', 200)} evals, "
            f"sigma {ops.get('tune_sigma', 0.2):g})"
        )
    return " + ".join(parts)


def operator_config(base: CGPANNConfig, ops: dict) -> CGPANNConfig:
    """``base`` with an operator combination's fields set; a bad field or value raises ValueError naming it."""
    unknown = sorted(set(ops) - set(OPERATOR_FIELDS))
    if unknown:
        raise ValueError(f"unknown operator option(s) {unknown}; known: {list(OPERATOR_FIELDS)}")
    if "mutation_mode" in ops and ops["mutation_mode"] != "single":
        raise ValueError(
            f"operator option mutation_mode must be 'single' (the other modes are the setting's); "
            f"got {ops['mutation_mode']!r}"
        )
    return dataclasses.replace(base, **ops)


def ablation_cells(
    budget: int = 100_000,
    goal: int = TASK.goal,
    combos: dict[str, dict] | None = None,
    contexts: tuple[str, ...] = tuple(ABLATION_CONTEXTS),
) -> list[Cell]:
    """The ablation's cells: per context, the paper's setting, the tuned setting and each operator combination.

    Ids ``AB-<context>-<combo>`` (``AB-<context>-paper`` for the paper's setting); the configuration is the
    context's tuned preset plus exactly the combination's fields; analytic backend, RK4.
    """
    from cgpann.presets import PAPER_OPTIONS, TUNED

    combos = OPERATOR_COMBOS if combos is None else combos
    cells = []
    for ctx in contexts:
        tname, init = ABLATION_CONTEXTS[ctx]
        task = make_task(tname, init=init, goal=goal)
        paper = {**PAPER_OPTIONS, "functions": tuple(PAPER_OPTIONS["functions"])}
        tuned_opts = TUNED[ABLATION_TUNED_FROM[ctx]]
        tuned = CGPANNConfig(task=task, max_evals=budget, **{**tuned_opts, "functions": tuple(tuned_opts["functions"])})
        cells.append(
            Cell(
                f"AB-{ctx}-paper", ABLATION_GROUP, CGPANNConfig(task=task, max_evals=budget, **paper), "paper settings"
            )
        )
        for name, ops in combos.items():
            if combo_excluded(task, ops):
                continue  # the report lists it (excluded_combos)
            try:
                cfg = operator_config(tuned, ops)
            except ValueError as err:
                raise ValueError(f"operator combination {name!r}: {err}") from None
            label = "tuned" if not ops else f"tuned + {operator_text(ops)}"
            cells.append(Cell(f"AB-{ctx}-{name}", ABLATION_GROUP, cfg, label))
    return cells


def excluded_combos(ctx: str, combos: dict[str, dict] | None = None) -> dict[str, str]:
    """The context's combinations the ablation leaves out, name -> why (combo_excluded)."""
    tname, init = ABLATION_CONTEXTS[ctx]
    task = make_task(tname, init=init)
    combos = OPERATOR_COMBOS if combos is None else combos
    return {n: why for n, ops in combos.items() if (why := combo_excluded(task, ops))}


# Per-operator sensitivity (issue 26): each operator's main parameter at three values around the ablation's, on the
# context's tuned setting. Per operator: (the parameter's field, its name in words, the fields every value shares,
# {value: combination name}). A value the ablation already runs names its OPERATOR_COMBOS entry (that AB- cell is
# the point: no duplicate runs); the others are SENSITIVITY_COMBOS, cells ``SENS-<context>-<name>``, chosen only by
# ``--cells 'SENS-*'`` (a plain ``--ablation``, or ``--cells 'AB-<context>-*'``, runs exactly what it ran before).
# Single active mutation has no parameter and is not here.
SENSITIVITY_GROUP = "sensitivity"
SENSITIVITY: dict[str, tuple[str, str, dict, dict]] = {
    "sigma": ("weight_sigma", "weight sigma (fixed)", {}, {0.1: "sigma0.1", 0.3: "sigma0.3", 1.0: "sigma1.0"}),
    "sigma-lognormal": (
        "weight_sigma",
        "starting weight sigma (log-normal self-adaptation)",
        {"sigma_adaptation": "lognormal"},
        {0.1: "sigma0.1-lognormal", 0.3: "sigma0.3-lognormal", 1.0: "sigma1.0-lognormal"},
    ),
    "one-fifth": (
        "rate_window",
        "one-fifth rule window (generations)",
        {"rate_adaptation": "one-fifth"},
        {5: "one-fifth-w5", 10: "one-fifth", 20: "one-fifth-w20"},
    ),
    "grow": (
        "grow_after",
        "growth stall (generations without improvement)",
        {"cols_start": 1},
        {20: "grow1-20", 50: "grow1-50", 200: "grow1-200"},
    ),
    "cma": (
        "tune_evals",
        "CMA-ES evaluations per weight tuning",
        {"tune_weights": "cma", "tune_sigma": 0.3},
        {100: "cma100", 300: "cma300", 1000: "cma1000"},
    ),
}
SENSITIVITY_COMBOS: dict[str, dict] = {
    name: {**shared, field: value}
    for field, _, shared, points in SENSITIVITY.values()
    for value, name in points.items()
    if name not in OPERATOR_COMBOS
}


def sensitivity_cells(budget: int = 100_000, goal: int = TASK.goal) -> list[Cell]:
    """The sensitivity-only cells ``SENS-<context>-<name>`` (the values the ablation does not already run)."""
    cells = ablation_cells(budget=budget, goal=goal, combos=SENSITIVITY_COMBOS)
    return [
        dataclasses.replace(c, id="SENS-" + c.id.removeprefix("AB-"), group=SENSITIVITY_GROUP)
        for c in cells
        if not c.id.endswith("-paper")
    ]


# The weight range (issue 26, round 2; ``--weight-range``, cgpann/genome.py). In Table IV every CMA-ES and CoSyNE
# champion on the canonical task uses weights beyond +-1 (56% and 46% of its weights; median largest |w| 4.9 and
# 19.9), where CGPANN's network weights were confined to [-1, 1]. Round 2 tests the range on the two contexts with
# the targets, on their tuned setting: the range alone at 2, 4 and 8, and range 4 with the two operators
# round 1 ranked best there (weight sigma 0.3, genes: a network step of 1.2; the CMA-ES hybrid cma300). Cells
# ``WR-<context>-<name>``, chosen only by ``--cells 'WR-*'``; the round's rule is report_ablation.range_verdicts.
# nv joined the round once canonical's five tuning cells had run (the range helped there; paper-t4 had three of
# five, without such a gain) and before any nv cell of it ran: nv's force is continuous (10 N x clip(u, -1, 1)) on
# scaled inputs, as on the canonical task, where the paper task's is bang-bang (only the sign of u counts).
RANGE_GROUP = "weight-range"
RANGE_CONTEXTS = ("canonical", "paper-t4", "nv")
RANGE_COMBOS: dict[str, dict] = {
    "range2": {"weight_range": 2.0},
    "range4": {"weight_range": 4.0},
    "range8": {"weight_range": 8.0},
    "range4+sigma0.3": {"weight_range": 4.0, **OPERATOR_COMBOS["sigma0.3"]},
    "range4+cma300": {"weight_range": 4.0, **OPERATOR_COMBOS["cma300"]},
}


def range_cells(budget: int = 100_000, goal: int = TASK.goal) -> list[Cell]:
    """Round 2's cells ``WR-<context>-<name>``: each RANGE_COMBOS entry on each RANGE_CONTEXTS tuned setting."""
    cells = ablation_cells(budget=budget, goal=goal, combos=RANGE_COMBOS, contexts=RANGE_CONTEXTS)
    return [
        dataclasses.replace(c, id="WR-" + c.id.removeprefix("AB-"), group=RANGE_GROUP)
        for c in cells
        if not c.id.endswith("-paper")
    ]


# ---------------------------------------------------------------------------------------
# Without velocities (issue 22): every method on the double pole that shows only positions
# ---------------------------------------------------------------------------------------

NONMARKOV_GROUP = "NV"
NONMARKOV_TASKS = ("canonical-nv", "gruau")
NEAT_POPULATIONS = (150, 1000)  # neat-python's default double-pole population and NEAT's published damping runs'
# The one MuJoCo cell per task (the backend effect): the method that solves the task in the fewest simulations.
NONMARKOV_MUJOCO = "neat-150"
# CGPANN's node-level recurrence probability in these cells: of the issue-22 pilot's p 0.1 and 0.3 (10 seeds,
# canonical-nv, budget 20,000: 0/10 and 1/10 solved, feedforward 0/10), the one that solved a run. Not tuned.
NONMARKOV_RECURRENCE = 0.3


def nonmarkov_variants(task: Task, s: Settings) -> list[tuple[str, object, str]]:
    """(cell suffix, configuration, label) of every method on one task without velocities, analytic backend."""
    from cgpann.presets import TUNED

    common = {"task": task, "backend": "analytic", "max_evals": s.max_evals}
    tuned = {**TUNED["canonical"], "functions": tuple(TUNED["canonical"]["functions"])}
    grid = f"{tuned['rows']}x{tuned['cols']}, arity {tuned['arity']}, {tuned['outputs']} tanh output"
    p = NONMARKOV_RECURRENCE
    out = [
        (
            "cgpann",
            CGPANNConfig(**common, **tuned),
            f"CGPANN (1+4)-ES, the canonical task's tuned setting ({grid}), feedforward (no memory)",
        ),
        (
            "cgpann-recurrent",
            CGPANNConfig(**common, **tuned, recurrence=p),
            f"CGPANN (1+4)-ES, {grid}, node-level recurrence p {p:g} (Turner & Miller's recurrent CGP)",
        ),
        (
            "cgpann-feedback",
            CGPANNConfig(**common, **tuned, output_feedback=True),
            f"CGPANN (1+4)-ES, {grid}, output feedback (Khan, Khan & Miller's RCGPANN)",
        ),
        (
            "random-search",
            CGPANNConfig(method="random-search", **common, **tuned, recurrence=p),
            f"random search over the {tuned['rows']}x{tuned['cols']} CGPANN genotype with recurrence p {p:g}",
        ),
        (
            "weights-es",
            make_config("weights-es", hidden=s.hidden, mutation_rate=0.1, **common),
            f"(1+4)-ES on the weights of a fixed feedforward {task.n_inputs}-{s.hidden}-1 tanh network (no memory)",
        ),
    ]
    for m, what in (("cma-es", "CMA-ES (pycma)"), ("cosyne", "CoSyNE")):
        cfg = make_config(m, recurrent=True, **common)
        shape = f"{cfg.hidden + 1} tanh neurons, {task.n_inputs} inputs"
        out.append((m, cfg, f"{what} on the weights of a fully recurrent network ({shape})"))
    for pop in NEAT_POPULATIONS:
        out.append(
            (
                f"neat-{pop}",
                make_config("neat", pop_size=pop, recurrent=True, **common),
                f"NEAT (neat-python 2.0.0), recurrent networks, population {pop}",
            )
        )
    return out


def nonmarkov_cells(s: Settings) -> list[Cell]:
    """The NV-<task>-<method> cells: every method on both tasks without velocities, then one MuJoCo cell per task."""
    from analysis.paper import NONMARKOV_METHODS, published_for

    if s.backend != "analytic":
        raise ValueError(
            "the cells without velocities run on the analytic backend, with one MuJoCo cell per task for the backend "
            "effect; drop --backend"
        )
    cells = []
    mujoco = []
    for tname in NONMARKOV_TASKS:
        task = make_task(tname, goal=s.goal)
        published = {NONMARKOV_METHODS.get(p.method): p.evaluations for p in published_for(tname)}
        for suffix, cfg, label in nonmarkov_variants(task, s):
            paper = published.get(cfg.method) if cfg.method != "neat" or suffix == "neat-1000" else None
            cells.append(Cell(f"NV-{tname}-{suffix}", NONMARKOV_GROUP, cfg, label, paper))
            if suffix == NONMARKOV_MUJOCO:
                on_mujoco = dataclasses.replace(cfg, backend="mujoco", model=s.model)
                mujoco.append(Cell(f"NV-{tname}-{suffix}-mujoco", NONMARKOV_GROUP, on_mujoco, f"{label}; MuJoCo RK4"))
    return cells + mujoco


# How every report names a context (the sweep, the ablation and its section).
CONTEXT_TEXT = {
    "paper-zero": "paper task, zero start (Table II)",
    "paper-random": "paper task, random start drawn once per run (Table III)",
    "canonical": "canonical task (NEAT 1.2), canonical start (Table IV)",
    "paper-t4": "paper task, canonical start (Table IV's paper column)",
    "canonical-nv": "canonical task without velocities, steps fitness, canonical start",
    "gruau": "canonical task without velocities, Gruau's damping fitness (success: 100,000 decisions, 200 of 625)",
}
CONTEXT_TEXT["nv"] = CONTEXT_TEXT["canonical-nv"]  # the ablation's name of that context
