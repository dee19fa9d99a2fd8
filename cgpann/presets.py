"""CGPANN settings presets: the paper's, and the ones tuned on correct physics by ``analysis.sweep``.

``paper`` is the paper's headline cell and today's defaults (15x15 grid, arity 6, 4
outputs, sigmoid and tanh, count mode, rate 0.1). ``tuned`` is the setting the sweep
chose on tuning seeds for a task and start, and reported on held-out seeds in
``results/sweep/report.md`` (tests/test_sweep.py checks this table against that report),
plus, where issue 26's operator ablation found a combination that wins on held-out seeds,
that combination's operator fields (``ABLATION_WINS``, results/ablation/report.md).
A tuned setting exists for the paper task from the zero start, from a random start
drawn once per run, and from the canonical start (the zero start's setting: only the
start differs), for the canonical task, and for the two tasks without velocities (below);
other tasks have none.

The tasks without velocities (``canonical-nv``, ``gruau``) are served by contexts of the
same names, tuned by their own sweep (``NONMARKOV_SWEEP``, into results/sweep-nonmarkov;
tests/test_sweep_nonmarkov.py checks their entries against its report). Their entries hold the
memory options ``recurrence`` and ``output_feedback`` beside the others. A context of that
sweep without a TUNED entry (none today) makes ``--preset tuned`` say so and name the command.
"""

from __future__ import annotations

from cgpann.task import Task, make_task

PRESETS = ("paper", "tuned")
PAPER_OPTIONS = {
    "rows": 15,
    "cols": 15,
    "levels_back": None,
    "arity": 6,
    "outputs": 4,
    "functions": ["sigmoid", "tanh"],
    "mutation_mode": "count",
    "mutation_rate": 0.1,
}

# The sweep's tuned settings per context (results/sweep/report.json, "tuned"); held-out results in
# results/sweep/report.md (50 fresh seeds, budget 100,000: paper-zero 48/50 vs the paper settings' 22/50,
# paper-random 8/50 vs 1/50, the paper task from the canonical start 46/50 vs 15/50, canonical 35/50 vs 0/50).
TUNED: dict[str, dict] = {
    "paper-zero": {
        "rows": 5,
        "cols": 5,
        "levels_back": None,
        "arity": 5,
        "outputs": 1,
        "functions": ["tanh"],
        "mutation_mode": "probability",
        "mutation_rate": 0.03,
    },
    "paper-random": {
        "rows": 15,
        "cols": 15,
        "levels_back": None,
        "arity": 3,
        "outputs": 1,
        "functions": ["tanh"],
        "mutation_mode": "probability",
        "mutation_rate": 0.01,
    },
    "canonical": {
        "rows": 5,
        "cols": 5,
        "levels_back": None,
        "arity": 6,
        "outputs": 1,
        "functions": ["tanh"],
        "mutation_mode": "probability",
        "mutation_rate": 0.1,
    },
    # Without velocities (results/sweep-nonmarkov/report.json, "tuned"; held out on seeds 1000-1049, budget
    # 100,000: canonical-nv 9/50, mean 91,475, against the study's feedforward setting's 0/50 (Fisher p 0.0026)
    # and its recurrent p 0.3 setting's 8/50 (p 1); gruau 2/50 against 0/50 (p 0.49) and 1/50 (p 1)).
    "canonical-nv": {
        "rows": 1,
        "cols": 100,
        "levels_back": 25,
        "arity": 6,
        "outputs": 1,
        "functions": ["tanh"],
        "mutation_mode": "probability",
        "mutation_rate": 0.1,
        "output_feedback": True,
    },
    "gruau": {
        "rows": 5,
        "cols": 5,
        "levels_back": None,
        "arity": 6,
        "outputs": 1,
        "functions": ["tanh"],
        "mutation_mode": "probability",
        "mutation_rate": 0.1,
        "recurrence": 0.5,
    },
}

# Which tuned context serves a task and start: (task preset, init, init_draw) -> context.
CONTEXT_OF = {
    ("paper", "zero", "run"): "paper-zero",
    ("paper", "random", "run"): "paper-random",
    ("paper", "canonical", "run"): "paper-zero",
    ("canonical", "canonical", "run"): "canonical",
    ("canonical-nv", "canonical", "run"): "canonical-nv",
    ("gruau", "canonical", "run"): "gruau",
}
# Issue 26's operator ablation (results/ablation/report.md, "The tuned preset"): per task and start (CONTEXT_OF's
# keys), the operator fields ``--preset tuned`` adds to the tuned setting where the combination the tuning seeds
# chose beat that setting on the held-out seeds (analysis/report_ablation.py ``preset_verdicts``, and round 2's
# ``range_verdicts`` for the weight range; tests/test_report_ablation.py checks this table against
# results/ablation/report.json). TUNED itself stays the sweep's setting: it is the ablation's reference row. Where
# every verdict is "stays" there is no entry (both paper starts and gruau today).
ABLATION_WINS: dict[tuple[str, str, str], dict] = {
    # canonical, round 2 (the weight range; its rule compares with round 1's result at p < 0.025): held out on seeds
    # 1000-1049, budget 100,000: 48/50 solved, mean 13,441, against the sweep's setting's 35/50, 48,683 (permutation
    # p 5e-05); the combination the tuning seeds chose among round 2's cells (50/50, 9,562 against 39/50, 40,590).
    ("canonical", "canonical", "run"): {"weight_range": 4.0, "weight_sigma": 0.3},
    # nv: held out on seeds 1000-1049, budget 100,000: 37/50 solved, mean 43,532, against the sweep's setting's 9/50,
    # 91,475 (permutation p 5e-05); the combination the tuning seeds chose (41/50, 37,551 against 21/50, 71,153).
    ("canonical-nv", "canonical", "run"): {
        "tune_weights": "cma",
        "tune_when": "every:25",
        "tune_evals": 200,
        "tune_sigma": 0.3,
    },
}
# The command that makes the tuned settings of the tasks without velocities (analysis/sweep.py's nonmarkov plan).
NONMARKOV_SWEEP = "python -m analysis.sweep --contexts canonical-nv gruau --workers 2"
SWEEP_OF = {"canonical-nv": NONMARKOV_SWEEP, "gruau": NONMARKOV_SWEEP}


class PresetError(ValueError):
    """A preset that does not exist, or has no setting for the chosen task."""


def task_key(task: Task) -> tuple[str, str, str] | None:
    """The (task preset, init, init_draw) key of CONTEXT_OF that this task and start is, or None (any goal)."""
    for key in CONTEXT_OF:
        name, init, draw = key
        if task.init == init and task.init_draw == draw:
            if task.replace(goal=make_task(name).goal) == make_task(name, init=init, init_draw=draw):
                return key
    return None


def task_context(task: Task) -> str | None:
    """The tuned context that serves this task and start, or None (any goal is accepted)."""
    key = task_key(task)
    return None if key is None else CONTEXT_OF[key]


def preset_options(preset: str, task: Task) -> dict:
    """The CGPANN options (CGPANNConfig field -> value) of a preset for a task; raise PresetError if none."""
    if preset == "paper":
        return dict(PAPER_OPTIONS)
    if preset != "tuned":
        raise PresetError(f"unknown preset {preset!r}; known {list(PRESETS)}")
    key = task_key(task)
    ctx = None if key is None else CONTEXT_OF[key]
    if ctx in SWEEP_OF and ctx not in TUNED:
        raise PresetError(
            f"no tuned CGPANN setting exists yet for --task {ctx} (context {ctx!r}): its sweep has not been run; "
            f"make one with `{SWEEP_OF[ctx]}` (results/sweep-nonmarkov), then add the held-out winner to "
            "cgpann/presets.py's TUNED; until then use --preset paper or explicit options"
        )
    if ctx is None or ctx not in TUNED:
        served = ", ".join(f"--task {n} --init {i}" for (n, i, _), c in CONTEXT_OF.items() if c in TUNED)
        raise PresetError(
            f"no tuned CGPANN setting for this task and start ({task.describe()}, {task.init} start); "
            f"tuned settings exist for: {served}"
        )
    return {**TUNED[ctx], **ABLATION_WINS.get(key, {})}
