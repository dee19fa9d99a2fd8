"""Physics backends for the double-pole cart: ``make_backend("analytic" | "mujoco", ...)``."""

from __future__ import annotations

from cgpann.physics.base import Backend, PhysicsError

BACKENDS = ("analytic", "mujoco")


def make_backend(name: str, integrator: str = "rk4", **options) -> Backend:
    """Build a backend by name; options go to its constructor (substeps, cart_friction, ...)."""
    if name == "analytic":
        from cgpann.physics.analytic import AnalyticBackend

        return AnalyticBackend(integrator=integrator, **options)
    if name == "mujoco":
        from cgpann.physics.mujoco_backend import MujocoBackend

        return MujocoBackend(integrator=integrator, **options)
    raise PhysicsError(f"unknown backend {name!r}; choose one of {BACKENDS}")


__all__ = ["BACKENDS", "Backend", "PhysicsError", "make_backend"]
