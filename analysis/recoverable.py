"""How much of the paper's random-start range a good controller can recover at all.

    python -m analysis.recoverable [--starts 2000] [--steps 1000] [--seed 0] [--backend analytic] [--model PATH]
                                   [--integrator rk4] [--equations ...] [--angle-limit RAD|none] ...

Draws start states from the paper's random range (theta1, theta2 in (-0.6, 0.6) rad,
x in (-2.4, 2.4) m, velocities 0; cgpann.starts.random_start) and runs the three
bang-bang LQR reference controllers of the cross-validation on each. A start that none
of them balances for ``--steps`` decisions is one where a random-start CGPANN run
(whose start is drawn once) faces a far harder, possibly unsolvable, task. The task
options (cgpann/task.py) change the physics and limits the controllers face; the
controllers stay the ones designed for the correct, upright equations.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from analysis.crossval import REFERENCE_LQR, lqr_weights, three_node_network
from cgpann.cli import add_model_option, add_task_arguments, nonnegative_int, positive_int, task_from_args
from cgpann.physics import BACKENDS, PhysicsError, make_backend
from cgpann.physics.model import ModelError
from cgpann.provenance import versions
from cgpann.starts import random_start
from cgpann.task import PAPER, Task

THETA2_BINS = ((0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.6))


def recoverable(
    n_starts: int = 2000,
    steps: int = 1000,
    seed: int = 0,
    backend: str = "analytic",
    model: str | None = None,
    integrator: str = "rk4",
    task: Task = PAPER,
) -> dict:
    """Share of random starts each LQR reference controller (and any of them) balances for ``steps``."""
    sim = make_backend(backend, model=model, integrator=integrator, task=task)
    rng = np.random.default_rng(seed)
    starts = np.array([random_start(rng) for _ in range(n_starts)])
    any_ok = np.zeros(n_starts, dtype=bool)
    per = {}
    for name, design in REFERENCE_LQR.items():
        ok = sim.evaluate(three_node_network(lqr_weights(*design)), starts, steps) >= steps
        per[name] = float(ok.mean())
        any_ok |= ok
    bins = {}
    for lo, hi in THETA2_BINS:
        m = (np.abs(starts[:, 4]) >= lo) & (np.abs(starts[:, 4]) < hi)
        bins[f"|theta2| in [{lo}, {hi})"] = {"starts": int(m.sum()), "recoverable": float(any_ok[m].mean())}
    return {
        "starts": n_starts,
        "steps": steps,
        "seed": seed,
        "physics": sim.describe(),
        "task": task.as_dict(),
        "per_controller": per,
        "any_controller": float(any_ok.mean()),
        "by_theta2": bins,
        "versions": versions(),
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: prints a short table, or JSON with --json."""
    ap = argparse.ArgumentParser(prog="python -m analysis.recoverable", description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=positive_int, default=2000)
    ap.add_argument("--steps", type=positive_int, default=1000)
    ap.add_argument("--seed", type=nonnegative_int, default=0)
    ap.add_argument("--backend", choices=BACKENDS, default="analytic")
    add_model_option(ap)
    ap.add_argument("--integrator", choices=("rk4", "euler", "semi-implicit"), default="rk4")
    ap.add_argument("--json", action="store_true")
    add_task_arguments(ap, with_start=False)
    args = ap.parse_args(argv)
    try:
        res = recoverable(
            args.starts, args.steps, args.seed, args.backend, args.model, args.integrator, task_from_args(args)
        )
    except (PhysicsError, ModelError, ValueError) as err:  # ValueError: a task option (TaskError)
        ap.error(str(err))
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    p = res["physics"]
    print(
        f"{res['starts']} starts from the paper's random range on {p['backend']}/{p['integrator']}, "
        f"{Task.from_dict(res['task']).describe()}; balanced for {res['steps']} decisions by:"
    )
    for name, share in res["per_controller"].items():
        print(f"  {name}: {100 * share:.1f}%")
    print(f"  any of them: {100 * res['any_controller']:.1f}%")
    for label, b in res["by_theta2"].items():
        print(f"  {label}: {100 * b['recoverable']:.1f}% of {b['starts']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
