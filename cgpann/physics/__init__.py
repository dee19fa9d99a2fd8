"""Physics backends for the double-pole cart: ``make_backend("analytic" | "mujoco", ...)``."""

from __future__ import annotations

from pathlib import Path

from cgpann.physics.base import Backend, PhysicsError
from cgpann.task import PAPER, Task

BACKENDS = ("analytic", "mujoco")


def make_backend(
    name: str, integrator: str = "rk4", task: Task = PAPER, model: str | Path | None = None, **options
) -> Backend:
    """Build a backend by name for a task; ``model`` is the MJCF file (mujoco only); options: substeps, params."""
    if name == "analytic":
        from cgpann.physics.analytic import AnalyticBackend

        if model is not None:
            raise PhysicsError("the analytic backend takes no model file (--model is for the mujoco backend)")
        return AnalyticBackend(integrator=integrator, task=task, **options)
    if name == "mujoco":
        from cgpann.physics.mujoco_backend import MujocoBackend

        return MujocoBackend(integrator=integrator, task=task, model=model, **options)
    raise PhysicsError(f"unknown backend {name!r}; choose one of {BACKENDS}")


__all__ = ["BACKENDS", "Backend", "PhysicsError", "make_backend"]
