"""The balancing task: what is simulated and what counts, as one description every tool takes.

A :class:`Task` holds the options that define the problem a controller solves, apart
from how it is integrated (backend and integrator are the simulator's choice):

- ``equations``: ``correct`` (Wieland's equations read right), ``printed`` (equations
  (2) and (4) with ``+ g sin(theta)`` as the paper prints them, taken with g = +9.8:
  exactly a reversed gravity, the poles hang), ``printed-2`` (only (2) as printed;
  analytic backend only);
- ``cart_friction``: ``coulomb`` (-mu_c sgn(x_dot)), ``off``, or ``frictionloss``
  (MuJoCo's own soft dry friction; MuJoCo only);
- ``force``: ``bang-bang`` (+F if the controller's output u >= 0, else -F; the paper)
  or ``continuous`` (F * clip(u, -1, 1); the canonical benchmark);
- ``inputs``: ``raw`` state values (the paper) or ``scaled`` as the canonical code
  scales them (x / 4.8, x_dot / 2, theta / 0.52, theta_dot / 2), and ``bias_input``: a
  constant extra input (0.5 in the canonical code) or none;
- ``angle_limit`` (rad, or None: no angle failure, only the track ends an episode) and
  ``track_limit`` (m);
- the start: ``init`` (zero, canonical, random) and ``init_draw`` (a random start drawn
  once per run or afresh per evaluation);
- ``goal``: decisions to balance for success;
- ``observe``: ``full`` (the six state values) or ``positions`` (only x, theta1, theta2: the
  task without velocities, where the controller must infer them from memory);
- ``fitness``: ``steps`` (decisions survived, success at the goal) or ``damping`` (Gruau,
  Whitley and Pyeatt 1996 as the NEAT 1.2 code computes it: 1,000-decision episodes scored
  0.1 f1 + 0.9 f2, see :mod:`cgpann.fitness`; success when the controller then balances the
  goal from the start and at least 200 of the 625 generalization starts for 1,000 decisions).

Network inputs are always in the paper's order (x, x_dot, theta1, theta2, theta1_dot,
theta2_dot), only the positions x, theta1, theta2 under ``observe="positions"``, then the bias
input if there is one. Presets: ``paper`` (the paper's task, the default), ``canonical`` (the
double-pole benchmark as the NEAT 1.2 code runs it: continuous force, no cart friction,
scaled inputs with a 0.5 bias input, long pole at 0.07 rad), ``canonical-nv`` (the
canonical task without velocities: x/4.8, theta1/0.52, theta2/0.52 and the 0.5 bias, as
NEAT 1.2's ``pole2_test(gens, 0)``; steps fitness) and ``gruau`` (``canonical-nv`` with the
damping fitness, NEAT 1.2's non-Markovian experiment). :func:`make_task` takes a preset
and overrides.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import NamedTuple

import numpy as np

from cgpann.params import NETWORK_INPUT_NAMES, NETWORK_INPUT_ORDER, TASK
from cgpann.starts import DRAWS, INITS

EQUATIONS = ("correct", "printed", "printed-2")
CART_FRICTIONS = ("coulomb", "off", "frictionloss")
FORCES = ("bang-bang", "continuous")
INPUTS = ("raw", "scaled")
OBSERVES = ("full", "positions")
FITNESSES = ("steps", "damping")
# the state indices a task observing only positions reads (x, theta1, theta2)
POSITION_STATE_INDICES = (0, 2, 4)
FORCE_MODE_IDS = {"bang-bang": 0, "continuous": 1}

# The canonical code's input scaling, per state variable in the physics order
# (x, x_dot, theta1, theta1_dot, theta2, theta2_dot): x / 4.8, x_dot / 2, theta / 0.52, theta_dot / 2.
CANONICAL_SCALE = (1 / 4.8, 1 / 2.0, 1 / 0.52, 1 / 2.0, 1 / 0.52, 1 / 2.0)


class Control(NamedTuple):
    """What the compiled closed loops read of a task (:meth:`Task.control`)."""

    in_index: np.ndarray  # state index of each network input, -1 for the constant bias input
    in_scale: np.ndarray  # each input's multiplier (the constant's value for the bias input)
    force_mode: int  # FORCE_MODE_IDS
    force: float  # force magnitude (N)
    track_limit: float  # m
    angle_limit: float  # rad, +inf when there is none


class TaskError(ValueError):
    """A task option that is unknown or out of range."""


@dataclass(frozen=True)
class Task:
    """The balancing task: physics reading, force, inputs, failure limits, start and goal."""

    equations: str = "correct"
    cart_friction: str = "coulomb"
    force: str = "bang-bang"
    force_magnitude: float = TASK.force
    inputs: str = "raw"
    bias_input: float | None = None
    angle_limit: float | None = TASK.angle_limit
    track_limit: float = TASK.track_limit
    init: str = "zero"
    init_draw: str = "run"
    goal: int = TASK.goal
    observe: str = "full"
    fitness: str = "steps"

    def __post_init__(self) -> None:
        for name, allowed in (
            ("equations", EQUATIONS),
            ("cart_friction", CART_FRICTIONS),
            ("force", FORCES),
            ("inputs", INPUTS),
            ("init", INITS),
            ("init_draw", DRAWS),
            ("observe", OBSERVES),
            ("fitness", FITNESSES),
        ):
            if getattr(self, name) not in allowed:
                raise TaskError(f"task {name} must be one of {allowed}; got {getattr(self, name)!r}")
        for name in ("force_magnitude", "track_limit"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (0.0 < v < math.inf):
                raise TaskError(f"task {name} must be a positive finite number; got {v!r}")
        a = self.angle_limit
        if a is not None and (isinstance(a, bool) or not isinstance(a, int | float) or not (0.0 < a < math.inf)):
            raise TaskError(f"task angle_limit must be a positive number of radians or None (no limit); got {a!r}")
        b = self.bias_input
        if b is not None and (isinstance(b, bool) or not isinstance(b, int | float) or not math.isfinite(b)):
            raise TaskError(f"task bias_input must be a finite number or None; got {b!r}")
        if isinstance(self.goal, bool) or not isinstance(self.goal, int | np.integer) or self.goal < 1:
            raise TaskError(f"task goal must be a positive integer; got {self.goal!r}")

    def state_inputs(self) -> tuple[int, ...]:
        """The state index of each state input, in network input order (without the bias input)."""
        if self.observe == "positions":
            return tuple(i for i in NETWORK_INPUT_ORDER if i in POSITION_STATE_INDICES)
        return NETWORK_INPUT_ORDER

    @property
    def n_inputs(self) -> int:
        """Number of network inputs: the observed state values (6, or 3 positions), plus the bias input if any."""
        return len(self.state_inputs()) + (0 if self.bias_input is None else 1)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the network inputs in order."""
        names = tuple(NETWORK_INPUT_NAMES[NETWORK_INPUT_ORDER.index(i)] for i in self.state_inputs())
        return names + (() if self.bias_input is None else ("bias",))

    def input_scales(self) -> np.ndarray:
        """Multiplier of each state input (network input order)."""
        if self.inputs == "raw":
            return np.ones(len(self.state_inputs()))
        return np.array([CANONICAL_SCALE[i] for i in self.state_inputs()])

    def control(self) -> Control:
        """What the compiled closed loops read: inputs, force rule and limits (:class:`Control`)."""
        index = list(self.state_inputs())
        scale = list(self.input_scales())
        if self.bias_input is not None:
            index.append(-1)
            scale.append(float(self.bias_input))
        return Control(
            np.array(index, dtype=np.int64),
            np.array(scale, dtype=np.float64),
            FORCE_MODE_IDS[self.force],
            float(self.force_magnitude),
            float(self.track_limit),
            math.inf if self.angle_limit is None else float(self.angle_limit),
        )

    def decision_rule(self) -> str:
        """The force rule in words, for champion files and reports."""
        f = f"{self.force_magnitude:g}"
        if self.force == "bang-bang":
            return f"force = +{f} N if u >= 0 else -{f} N"
        return f"force = {f} * clip(u, -1, 1) N"

    def replace(self, **changes) -> Task:
        """A copy with some options changed (checked like a new task)."""
        return replace(self, **changes)

    def as_dict(self) -> dict:
        """The task as JSON-ready values."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Task:
        """A task from :meth:`as_dict` output; TaskError naming an unknown or bad option."""
        if not isinstance(d, dict):
            raise TaskError(f"a task must be a JSON object; got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise TaskError(f"unknown task options {unknown}; known: {sorted(known)}")
        return cls(**d)

    def describe(self) -> str:
        """The task by the preset it differs least from: 'canonical task', "paper task with init='random'", ..."""

        def diffs(base: Task) -> list[str]:
            return [
                f"{f.name}={getattr(self, f.name)!r}"
                for f in fields(self)
                if getattr(self, f.name) != getattr(base, f.name)
            ]

        name, d = min(((n, diffs(t)) for n, t in TASKS.items()), key=lambda nd: len(nd[1]))
        return f"{name} task" + (f" with {', '.join(d)}" if d else "")


PAPER = Task()
CANONICAL = Task(cart_friction="off", force="continuous", inputs="scaled", bias_input=0.5, init="canonical")
CANONICAL_NV = CANONICAL.replace(observe="positions")
GRUAU = CANONICAL_NV.replace(fitness="damping")
TASKS = {"paper": PAPER, "canonical": CANONICAL, "canonical-nv": CANONICAL_NV, "gruau": GRUAU}


def make_task(name: str = "paper", **overrides) -> Task:
    """A preset task (``paper``, ``canonical``, ``canonical-nv``, ``gruau``) with the given options overriding it.

    Every given option is taken as it is: ``angle_limit=None`` means no angle limit.
    """
    if name not in TASKS:
        raise TaskError(f"unknown task {name!r}; choose one of {tuple(TASKS)}")
    return TASKS[name].replace(**overrides) if overrides else TASKS[name]


def task_of_champion(meta: dict) -> Task:
    """The task a champion file records; files written before tasks existed get the paper task they ran."""
    if "task" in meta:
        return Task.from_dict(meta["task"])
    phys = meta.get("physics") or {}
    old = {
        "cart_friction": phys.get("cart_friction"),
        "init": meta.get("init"),
        "init_draw": meta.get("init_draw"),
        "goal": meta.get("goal"),
    }
    return make_task("paper", **{k: v for k, v in old.items() if v is not None})


def input_names_of(meta: dict, n_inputs: int) -> list[str]:
    """The names of a champion's n_inputs network inputs: its recorded task's, else the full order (older files)."""
    try:
        names = task_of_champion(meta).input_names
    except TaskError:
        names = ()
    if len(names) == n_inputs:
        return list(names)
    full = (*NETWORK_INPUT_NAMES, "bias")
    return [full[i] if i < len(full) else f"input {i}" for i in range(n_inputs)]
