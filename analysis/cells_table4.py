"""Table IV on equal terms: every method on both tasks, the same budget, start and goal for all.

Cells ``T4-<task>-<method>`` for task ``paper`` (bang-bang +-10 N, Coulomb cart friction,
raw inputs) and ``canonical`` (the NEAT 1.2 benchmark: continuous force, no cart
friction, scaled inputs plus a 0.5 bias input), each method of cgpann/methods. Both
tasks start from the canonical state (long pole at 0.07 rad), where the published
figures were measured, so the two tables differ only in the task. Every cell has the
study's goal and budget and the same seeds.

On the paper task the cgpann, random-search and weights-es cells have the configuration
of the IV-* cells, so a study folder holding both shares their runs.
"""

from __future__ import annotations

from cgpann.experiment import RunConfig
from cgpann.methods import make_config
from cgpann.task import make_task

TASKS = ("paper", "canonical")
METHOD_ORDER = ("cgpann", "random-search", "weights-es", "neat", "cma-es", "cosyne")

# Published mean evaluations on the canonical benchmark (double pole with velocities); see
# analysis/report_table4.py for the sources. Only the canonical task's cells show them.
PUBLISHED = {"neat": 3600, "cosyne": 954}


def table4_cells(s, cell_type) -> list:
    """The T4-* cells for study settings ``s`` (analysis.study.Settings), built as ``cell_type`` (its Cell)."""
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
                cfg = RunConfig(method=m, rows=big, cols=big, outputs=4, mutation_rate=0.1, **common)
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
            paper = PUBLISHED.get(m) if tname == "canonical" else None
            cells.append(cell_type(f"T4-{tname}-{m}", "T4", cfg, label, paper))
    return cells
