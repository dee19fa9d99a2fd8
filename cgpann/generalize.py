"""Generalization test (paper Section VIII): Gruau's 625 start states, 1,000 decisions each.

python -m cgpann.generalize CHAMPION.json [--backend analytic|mujoco] [--integrator rk4]
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from cgpann.champion import load_champion
from cgpann.cli import add_model_option, add_task_arguments, positive_int, task_from_args
from cgpann.genome import GenomeError
from cgpann.physics import BACKENDS, Backend, PhysicsError, make_backend
from cgpann.physics.model import ModelError, model_mismatch
from cgpann.starts import PASS_MARK, gruau_starts
from cgpann.task import Task, task_of_champion

STEPS = 1000


def generalization(genome, sim: Backend, steps: int = STEPS) -> dict:
    """How many of the 625 Gruau start states the genome balances for ``steps`` decisions."""
    survived = sim.evaluate(genome.network(), gruau_starts(), steps)
    return {
        "successes": int(np.sum(survived >= steps)),
        "total": len(survived),
        "steps": steps,
        "physics": sim.describe(),
        "task": sim.task.as_dict(),
    }


def backend_of(
    genome,
    backend: str | None = None,
    integrator: str | None = None,
    task: Task | None = None,
    model: str | None = None,
) -> Backend:
    """The backend and task a champion was evolved on, unless overridden (``model``: an MJCF file for mujoco)."""
    phys = genome.meta.get("physics") or {}
    name = backend or phys.get("backend", "analytic")
    if model is not None and name != "mujoco":
        raise PhysicsError(
            f"--model is the MJCF file of the mujoco backend; this runs on {name} (add --backend mujoco)"
        )
    integ = integrator or (phys.get("integrator") if name == phys.get("backend") else None) or "rk4"
    return make_backend(name, integrator=integ, task=task or task_of_champion(genome.meta), model=model)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(prog="python -m cgpann.generalize", description=__doc__.splitlines()[0])
    ap.add_argument(
        "champion", help="a champion file of any method (cgpann-genome/1, cgpann-fixed-network/1, cgpann-network/1)"
    )
    ap.add_argument("--backend", choices=BACKENDS, default=None, help="default: the champion's own")
    ap.add_argument("--integrator", choices=("rk4", "euler", "semi-implicit"), default=None)
    ap.add_argument("--steps", type=positive_int, default=STEPS, help=f"decisions per start (default {STEPS})")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    add_task_arguments(ap, with_start=False, preset=None)
    add_model_option(ap)
    args = ap.parse_args(argv)
    try:
        genome = load_champion(args.champion)
        task = task_from_args(args, task_of_champion(genome.meta))
        sim = backend_of(genome, args.backend, args.integrator, task, args.model)
        warning = model_mismatch(genome.meta.get("physics") or {}, sim.describe())
        if warning:
            print(warning, file=sys.stderr)
        res = generalization(genome, sim, args.steps)
    except (GenomeError, PhysicsError, ModelError, ValueError) as err:
        text = str(err)  # name the champion file unless the message does (e.g. a champion run on the wrong task)
        print(f"error: {text if str(args.champion) in text else f'{args.champion}: {text}'}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        p = res["physics"]
        print(
            f"{args.champion}: balanced {res['successes']} of {res['total']} start states for {res['steps']} "
            f"decisions on {p['backend']}/{p['integrator']} (pass mark {PASS_MARK})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
