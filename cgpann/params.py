"""Table I of the paper and the task constants: the one parameter set of the project.

Every other module reads these numbers from here; nothing else hard-codes them.
State convention (both backends): ``(x, x_dot, theta1, theta1_dot, theta2, theta2_dot)``
in SI units; theta > 0 tilts a pole's tip toward +x; pole 1 is the long pole.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class CartPoleParams:
    """Physical constants of the double-pole cart (paper Table I, Wieland's equations)."""

    cart_mass: float = 1.0  # kg
    pole_masses: tuple[float, float] = (0.1, 0.01)  # kg, long pole first
    pole_half_lengths: tuple[float, float] = (0.5, 0.05)  # m (full lengths 1.0 and 0.1)
    hinge_friction: float = 0.000002  # mu_p, viscous: torque -mu_p * theta_dot
    cart_friction: float = 0.0005  # mu_c, Coulomb: force -mu_c * sgn(x_dot)
    gravity: float = 9.8  # m/s^2, positive; pulls toward -z

    def pole_inertia_about_com(self, i: int) -> float:
        """Moment of inertia of uniform thin rod ``i`` about its centre: m (2l)^2 / 12."""
        m, l = self.pole_masses[i], self.pole_half_lengths[i]
        return m * (2.0 * l) ** 2 / 12.0

    def as_dict(self) -> dict:
        """The parameters as plain JSON-ready values."""
        return asdict(self)


@dataclass(frozen=True)
class TaskParams:
    """Constants of the balancing task (paper Sections V-VI)."""

    force: float = 10.0  # N, bang-bang magnitude
    decision_interval: float = 0.02  # s, tau: one controller decision
    track_limit: float = 2.4  # m, fail if |x| > this (track is 4.8 m wide)
    angle_limit: float = 0.628329  # rad (36 deg), fail if |theta_i| > this
    goal: int = 100_000  # decisions, the "30 minutes" success goal

    def as_dict(self) -> dict:
        """The parameters as plain JSON-ready values."""
        return asdict(self)


PHYSICS = CartPoleParams()
TASK = TaskParams()

STATE_NAMES = ("x", "x_dot", "theta1", "theta1_dot", "theta2", "theta2_dot")
# Network inputs are the raw state in the paper's order (x, x_dot, theta1, theta2,
# theta1_dot, theta2_dot); NETWORK_INPUT_ORDER[k] is the state index of input k.
NETWORK_INPUT_NAMES = ("x", "x_dot", "theta1", "theta2", "theta1_dot", "theta2_dot")
NETWORK_INPUT_ORDER = (0, 1, 2, 4, 3, 5)
