"""The paper's alternative readings as study cells: what a simulator would have had to do for 77.

    python -m analysis.study --readings [--cells 'printed-euler-II-*' ...] [--workers 1]

Two places in the paper's text allow a very different, easy problem (facts.md section 7;
issue 9). Each reading below is a task (cgpann/task.py) plus an integrator; its cells
are the paper's Table II (zero start) and Table III (random start drawn once per run),
all 12 cells each, on the analytic backend:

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

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from analysis.paper import OUTPUTS, PAPER_NOTES, PAPER_TABLES, RATES
from cgpann.experiment import RunConfig
from cgpann.task import PAPER, Task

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


def reading_cells(s) -> list:
    """Every reading cell for the study settings ``s`` (analysis.study.Settings), Table II first."""
    from analysis.study import Cell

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
                        cfg = RunConfig(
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


def check_folder(out: Path, readings: bool) -> None:
    """Refuse a study folder that holds the other kind of study (readings vs the paper's cells)."""
    path = out / "study.json"
    if not path.exists():
        return
    try:
        held = bool(json.loads(path.read_text()).get("settings", {}).get("readings", False))
    except (OSError, json.JSONDecodeError, AttributeError):
        return  # scan() reports unreadable run files; a broken study.json is rewritten
    if held != readings:
        kinds = {True: "the paper's alternative readings (--readings)", False: "the paper's cells"}
        raise ValueError(
            f"{out} holds a study of {kinds[held]}; a study of {kinds[readings]} goes in another "
            "--out folder, so readings and the correct physics never share one report"
        )
