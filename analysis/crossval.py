"""Cross-validate the MJCF double-pole model (MuJoCo) against Wieland's equations (analytic).

``python -m analysis.crossval [--out DIR] [--quick] [--seed S] [--model PATH]`` writes
``DIR/crossval.md`` and ``DIR/crossval.json`` (default ``results/crossval``, the committed
report; ``--quick`` writes to ``runs/crossval-quick`` unless ``--out`` says otherwise),
prints the Markdown and then the paths it wrote. Sections:

1. instantaneous accelerations (MuJoCo ``qacc`` vs the closed form), friction off and on;
2. open-loop trajectories with matched integrators, and the divergence horizon;
3. the paper's explicit Euler against RK4, open loop and for fixed controllers' survival;
4. energy (and momentum) conservation of every integrator with all friction zeroed;
5. MuJoCo's soft ``frictionloss`` against Coulomb friction, and the default it implies;
6. the printed equations (the paper's (2) and (4) with g = +9.8) as MuJoCo's model with
   its gravity flipped, against the analytic printed reading.

Every section is a function returning a JSON-ready dict; the error curves are kept as
lists (``..._curve`` keys) so a logger can plot them. ``run(quick, seed)`` runs all of
them and ``to_markdown(results)`` renders the report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np

from analysis.markdown import sig3
from cgpann import provenance
from cgpann.cli import OutputError, add_model_option, nonnegative_int, prepare_dir
from cgpann.network import Network
from cgpann.params import PHYSICS, TASK, CartPoleParams
from cgpann.physics import make_backend
from cgpann.physics.equations import energy
from cgpann.physics.model import ModelError
from cgpann.task import Task

EPS = float(np.finfo(np.float64).eps)
# Relative errors are |diff| / max(|a|, REL_FLOOR). Rounding error of the closed form
# scales with the size of the terms it sums (forces of 10 N, g sin(theta), l theta_dot^2,
# i.e. O(1)-O(1e3) in these units), not with the result, so where a result cancels to
# near zero its relative error is meaningless; below 1 unit (m/s^2 or rad/s^2) we
# therefore measure the absolute error. The count of samples under the floor is reported.
REL_FLOOR = 1.0
DIVERGENCE_THRESHOLD = 1e-3  # max |state difference| that ends the agreement horizon
REPORT_DECISIONS = (1, 10, 100, 200, 500)
ZERO_START = np.zeros(6)
CANONICAL_START = np.array([0.0, 0.0, 0.07, 0.0, 0.0, 0.0])
STARTS = {"zero": ZERO_START, "canonical": CANONICAL_START}
FAIL_BELOW = 1000  # survival classes: fails < 1000 decisions / middle / survives max_steps
DEFAULT_OUT = Path("results/crossval")  # the committed report
DEFAULT_QUICK_OUT = Path("runs/crossval-quick")  # quick runs never replace it by accident

SIZES = {
    "full": dict(
        n_acc=5000,
        n_traj_starts=100,
        n_traj_decisions=500,
        n_random_controllers=200,
        n_mujoco_controllers=40,
        survival_steps=TASK.goal,
        n_energy_decisions=5000,
        n_friction_states=4000,
        n_passive_starts=20,
        n_passive_decisions=200,
    ),
    "quick": dict(
        n_acc=300,
        n_traj_starts=6,
        n_traj_decisions=120,
        n_random_controllers=12,
        n_mujoco_controllers=4,
        survival_steps=2000,
        n_energy_decisions=400,
        n_friction_states=300,
        n_passive_starts=3,
        n_passive_decisions=30,
    ),
}


# ----------------------------------------------------------------------------- helpers


def versions() -> dict:
    """Versions of the packages the numbers depend on (cgpann.provenance.versions), and the CPU count."""
    return {**provenance.versions(), "cpu_count": os.cpu_count()}


def frictionless(params: CartPoleParams = PHYSICS) -> CartPoleParams:
    """The parameters with hinge and cart friction zeroed (for strict energy tests)."""
    return dataclasses.replace(params, hinge_friction=0.0, cart_friction=0.0)


def random_states(rng: np.random.Generator, n: int, theta_range: float = math.pi / 2) -> np.ndarray:
    """(n, 6) random states: x in +-2.4, x_dot +-3, theta +-theta_range, theta_dot +-5 / +-20."""
    lo = np.array([-2.4, -3.0, -theta_range, -5.0, -theta_range, -20.0])
    return rng.uniform(lo, -lo, (n, 6))


def trajectory_starts(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 6) start states near upright for open-loop rollouts."""
    lo = np.array([-1.0, -0.5, -0.2, -0.5, -0.2, -0.5])
    return rng.uniform(lo, -lo, (n, 6))


def bang_bang(rng: np.random.Generator, n_starts: int, n_decisions: int) -> np.ndarray:
    """(n_starts, n_decisions) random +-10 N force sequences."""
    return TASK.force * rng.choice([-1.0, 1.0], size=(n_starts, n_decisions))


def _coord_errors(a: np.ndarray, b: np.ndarray) -> dict:
    """Max abs and max relative error per acceleration coordinate."""
    names = ("x_ddot", "theta1_ddot", "theta2_ddot")
    diff = np.abs(a - b)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), REL_FLOOR)
    rel = diff / scale
    out = {}
    for k, name in enumerate(names):
        out[name] = {
            "max_abs": float(diff[:, k].max()),
            "max_rel": float(rel[:, k].max()),
            "max_abs_value": float(np.abs(a[:, k]).max()),
            "n_below_floor": int(np.sum(np.abs(a[:, k]) < REL_FLOOR)),
        }
    return out


def linearization(params: CartPoleParams = PHYSICS) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the frictionless equations at the upright zero state."""
    sim = make_backend("analytic", task=Task(cart_friction="off"), params=params)

    def f(s: np.ndarray, u: float) -> np.ndarray:
        acc = sim.accelerations(s[None], np.array([u]))[0]
        return np.array([s[1], acc[0], s[3], acc[1], s[5], acc[2]])

    h = 1e-6
    a = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        a[:, j] = (f(e, 0.0) - f(-e, 0.0)) / (2 * h)
    b = (f(np.zeros(6), h) - f(np.zeros(6), -h)) / (2 * h)
    return a, b[:, None]


def lqr_weights(q_diag: tuple, r: float) -> np.ndarray:
    """Network-order weights of a bang-bang LQR-derived linear controller, scaled to max |w| = 1.

    Discrete LQR of the linearization (tau = 0.02 s) gives u = -K s; the controller
    pushes +10 N when -K s >= 0, so the weights are -K permuted into the paper's input
    order. Scaling does not change the sign, so the weights are normalised into [-1, 1].
    """
    a, b = linearization()
    ad, bd = np.eye(6) + a * TASK.decision_interval, b * TASK.decision_interval
    q, rr = np.diag(q_diag), np.array([[r]])
    p = q.copy()
    for _ in range(5000):
        k = np.linalg.solve(rr + bd.T @ p @ bd, bd.T @ p @ ad)
        p = q + ad.T @ p @ (ad - bd @ k)
    w = -k[0][[0, 1, 2, 4, 3, 5]]
    return w / np.abs(w).max()


def linear_network(w: np.ndarray) -> Network:
    """One tanh node reading the six inputs with weights w (a linear bang-bang controller)."""
    return Network(
        n_inputs=6,
        functions=np.array([1], dtype=np.int64),
        fan_in=np.array([6], dtype=np.int64),
        sources=np.arange(6, dtype=np.int64)[None, :],
        weights=np.asarray(w, dtype=np.float64)[None, :],
        outputs=np.array([6], dtype=np.int64),
    )


def three_node_network(w: np.ndarray) -> Network:
    """Three tanh nodes computing the same sign as ``linear_network(w)`` (for benchmarks).

    node0 = tanh(0.05 w.s), node1 = tanh(node0), node2 = tanh(node1 + 0.5 node0): every
    node keeps the sign of w.s, so the decisions are those of the linear controller.
    """
    sources = np.zeros((3, 6), dtype=np.int64)
    weights = np.zeros((3, 6))
    sources[0] = np.arange(6)
    weights[0] = 0.05 * np.asarray(w)
    sources[1, 0], weights[1, 0] = 6, 1.0
    sources[2, :2], weights[2, :2] = (7, 6), (1.0, 0.5)
    return Network(
        n_inputs=6,
        functions=np.array([1, 1, 1], dtype=np.int64),
        fan_in=np.array([6, 1, 2], dtype=np.int64),
        sources=sources,
        weights=weights,
        outputs=np.array([8], dtype=np.int64),
    )


REFERENCE_LQR = {
    "lqr_a": ((1, 1, 10, 1, 10, 1), 0.1),
    "lqr_b": ((10, 1, 100, 1, 100, 1), 1.0),
    "lqr_c": ((1, 1, 1, 1, 1, 1), 1.0),
}


def reference_controllers() -> dict[str, np.ndarray]:
    """Hand-made fixed controllers: bang-bang linear controllers from a few LQR designs."""
    return {name: lqr_weights(q, r) for name, (q, r) in REFERENCE_LQR.items()}


def random_controllers(rng: np.random.Generator, n: int, spread: float = 0.5) -> np.ndarray:
    """(n, 6) weights: lqr_a's weights, each scaled by exp(N(0, spread)).

    Purely random single nodes with weights in [-1, 1] practically never balance (0 of
    1000 survive 1000 decisions), so the family is drawn around a working design: it
    gives a mix of controllers that fail fast, survive a while, and balance for good.
    """
    base = lqr_weights(*REFERENCE_LQR["lqr_a"])
    return base * np.exp(rng.normal(0.0, spread, (n, 6)))


def survival_class(decisions: np.ndarray, max_steps: int) -> np.ndarray:
    """0: fails before FAIL_BELOW decisions, 2: survives max_steps, 1: in between."""
    d = np.asarray(decisions)
    return np.where(d < FAIL_BELOW, 0, np.where(d >= max_steps, 2, 1))


def _parallel_evaluate(backend_factory, weights: np.ndarray, starts: np.ndarray, max_steps: int) -> np.ndarray:
    """(n_controllers, n_starts) decisions survived; one backend per thread (evaluate is nogil)."""
    n_threads = max(1, min(os.cpu_count() or 1, len(weights)))
    sims = [backend_factory() for _ in range(n_threads)]
    chunks = np.array_split(np.arange(len(weights)), n_threads)

    def work(k: int) -> list:
        return [sims[k].evaluate(linear_network(weights[i]), starts, max_steps) for i in chunks[k]]

    with ThreadPoolExecutor(n_threads) as pool:
        parts = list(pool.map(work, range(n_threads)))
    return np.array([r for part in parts for r in part], dtype=np.int64).reshape(len(weights), len(starts))


SURVIVAL_CONFIGS = {
    "analytic rk4 coulomb": ("analytic", "rk4", "coulomb"),
    "analytic euler coulomb": ("analytic", "euler", "coulomb"),
    "analytic semi-implicit coulomb": ("analytic", "semi-implicit", "coulomb"),
    "analytic rk4 off": ("analytic", "rk4", "off"),
    "mujoco rk4 coulomb": ("mujoco", "rk4", "coulomb"),
    "mujoco rk4 frictionloss": ("mujoco", "rk4", "frictionloss"),
}


def controller_survival(n_random: int, n_mujoco: int, max_steps: int, seed: int, model: str | None = None) -> dict:
    """Decisions survived by the reference and random controllers under every configuration.

    The analytic configurations see all random controllers; MuJoCo RK4 (about 14x slower
    per decision here) sees the first ``n_mujoco`` of them.
    """
    rng = np.random.default_rng(seed + 3)
    ref = reference_controllers()
    rand = random_controllers(rng, n_random)
    starts = np.array(list(STARTS.values()))
    table: dict = {"reference": {}, "random": {}}
    for label, (backend, integ, fr) in SURVIVAL_CONFIGS.items():

        def factory(backend=backend, integ=integ, fr=fr):
            return make_backend(
                backend, integrator=integ, task=Task(cart_friction=fr), model=model if backend == "mujoco" else None
            )

        ref_w = np.array(list(ref.values()))
        ref_res = _parallel_evaluate(factory, ref_w, starts, max_steps)
        table["reference"][label] = {
            name: dict(zip(STARTS, map(int, ref_res[i]), strict=True)) for i, name in enumerate(ref)
        }
        n = n_random if backend == "analytic" else min(n_mujoco, n_random)
        table["random"][label] = _parallel_evaluate(factory, rand[:n], starts, max_steps).tolist()
    return {
        "max_steps": max_steps,
        "starts": {k: v.tolist() for k, v in STARTS.items()},
        "reference_weights": {k: v.tolist() for k, v in ref.items()},
        "random_weights": rand.tolist(),
        "n_mujoco": min(n_mujoco, n_random),
        "decisions": table,
    }


def class_change(survival: dict, a: str, b: str) -> dict:
    """Fraction of (random controller, start) pairs whose survival class differs between configs."""
    ra = np.array(survival["decisions"]["random"][a])
    rb = np.array(survival["decisions"]["random"][b])
    n = min(len(ra), len(rb))
    ca, cb = survival_class(ra[:n], survival["max_steps"]), survival_class(rb[:n], survival["max_steps"])
    return {
        "pairs": int(ca.size),
        "fraction_changed": float(np.mean(ca != cb)),
        "n_changed": int(np.sum(ca != cb)),
        "class_counts_a": np.bincount(ca.ravel(), minlength=3).tolist(),
        "class_counts_b": np.bincount(cb.ravel(), minlength=3).tolist(),
        "fraction_decisions_equal": float(np.mean(ra[:n] == rb[:n])),
    }


def _curve_stats(err: np.ndarray) -> dict:
    """err: (n_starts, T+1) max-abs state difference per decision -> summary and curves."""
    t_max = err.shape[1] - 1
    at = {}
    for d in REPORT_DECISIONS:
        if d <= t_max:
            col = err[:, d]
            at[str(d)] = {"p50": float(np.median(col)), "p90": float(np.percentile(col, 90)), "max": float(col.max())}
    over = err > DIVERGENCE_THRESHOLD
    horizon = np.where(over.any(axis=1), over.argmax(axis=1), t_max + 1)
    return {
        "at_decision": at,
        "horizon_median": float(np.median(horizon)),
        "horizon_min": int(horizon.min()),
        "horizon_censored": int(np.sum(~over.any(axis=1))),  # starts that never exceeded it
        "p50_curve": np.median(err, axis=0).tolist(),
        "max_curve": err.max(axis=0).tolist(),
    }


def _rollouts(sim, starts: np.ndarray, forces: np.ndarray) -> np.ndarray:
    return np.stack([sim.rollout(s, f) for s, f in zip(starts, forces, strict=True)])


def _state_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, T+1, 6) pairs -> (n, T+1) max abs component difference (inf where non-finite)."""
    e = np.abs(a - b).max(axis=2)
    return np.where(np.isfinite(e), e, np.inf)


# ----------------------------------------------------------------------------- section 1


def _mujoco_friction_force(
    states: np.ndarray, forces: np.ndarray, model: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo frictionloss: (cart constraint force qfrc_constraint[0], unconstrained cart accel)."""
    sim = make_backend("mujoco", task=Task(cart_friction="frictionloss"), model=model)
    m, d = sim.model, mujoco.MjData(sim.model)
    f_con = np.empty(len(states))
    a_free = np.empty(len(states))
    for i, (s, u) in enumerate(zip(states, forces, strict=True)):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = s[[0, 2, 4]]
        d.qvel[:] = s[[1, 3, 5]]
        d.ctrl[0] = u
        mujoco.mj_forward(m, d)
        f_con[i] = d.qfrc_constraint[0]
        a_free[i] = d.qacc_smooth[0]
    return f_con, a_free


def acceleration_agreement(n: int = 5000, seed: int = 0, model: str | None = None) -> dict:
    """MuJoCo qacc vs the closed form at n random states and forces, friction off and on."""
    rng = np.random.default_rng(seed)
    states = random_states(rng, n)
    forces = rng.uniform(-TASK.force, TASK.force, n)
    n_zero = max(1, n // 10)
    rest = states[:n_zero].copy()
    rest[:, 1] = 0.0  # cart exactly at rest: frictionloss acts as static friction there
    pairs = {
        "friction off (analytic off vs mujoco off)": ("off", "off"),
        "analytic coulomb vs mujoco coulomb": ("coulomb", "coulomb"),
        "analytic coulomb vs mujoco frictionloss": ("coulomb", "frictionloss"),
    }
    out: dict = {"n_states": n, "n_rest_states": n_zero, "rel_floor": REL_FLOOR, "comparisons": {}}
    for label, (fa, fm) in pairs.items():
        ana = make_backend("analytic", task=Task(cart_friction=fa))
        muj = make_backend("mujoco", task=Task(cart_friction=fm), model=model)
        res = {"sliding": _coord_errors(ana.accelerations(states, forces), muj.accelerations(states, forces))}
        res["x_dot_zero"] = _coord_errors(
            ana.accelerations(rest, forces[:n_zero]), muj.accelerations(rest, forces[:n_zero])
        )
        out["comparisons"][label] = res
    # Where the frictionloss/coulomb mismatch must come from: a generalized force on the
    # cart dof only, so delta qacc = M^-1[:, 0] * delta f, and |delta f| <= 2 mu_c.
    muj = make_backend("mujoco", task=Task(cart_friction="off"), model=model)
    minv00 = []
    d = mujoco.MjData(muj.model)
    for s in states[:200]:
        d.qpos[:] = s[[0, 2, 4]]
        mujoco.mj_forward(muj.model, d)
        v = np.zeros(3)
        mujoco.mj_solveM(muj.model, d, v[None, :], np.array([[1.0, 0.0, 0.0]]))
        minv00.append(v[0])
    out["bound_x_ddot_frictionloss"] = float(2 * PHYSICS.cart_friction * max(minv00))
    out["expected_roundoff"] = (
        "both sides evaluate the same closed form (MuJoCo via the mass matrix M(q) and bias "
        "forces, solved by an LDL factorisation of a 3x3 SPD matrix); M's condition number is "
        "O(10^3) at worst (short-pole inertia 3.3e-5 vs cart 1.11), so agreement to ~1e3 eps "
        "relative (~1e-13) is the round-off expectation, and 1e-9 is a safe test tolerance"
    )
    return out


# ----------------------------------------------------------------------------- section 2


def trajectory_agreement(n_starts: int = 100, n_decisions: int = 500, seed: int = 0, model: str | None = None) -> dict:
    """Open-loop MuJoCo vs analytic trajectories under random bang-bang forces."""
    rng = np.random.default_rng(seed + 1)
    starts = trajectory_starts(rng, n_starts)
    forces = bang_bang(rng, n_starts, n_decisions)
    a_lin, _ = linearization()
    lam = float(np.max(np.linalg.eigvals(a_lin).real))
    growth = lam * TASK.decision_interval
    predicted = math.log(DIVERGENCE_THRESHOLD / (10 * EPS)) / growth
    cases = {
        "rk4, friction off": ("rk4", "off", "off"),
        "semi-implicit, friction off": ("semi-implicit", "off", "off"),
        "rk4, analytic coulomb vs mujoco coulomb": ("rk4", "coulomb", "coulomb"),
        "rk4, analytic coulomb vs mujoco frictionloss": ("rk4", "coulomb", "frictionloss"),
        "semi-implicit, analytic coulomb vs mujoco coulomb": ("semi-implicit", "coulomb", "coulomb"),
        "semi-implicit, analytic coulomb vs mujoco frictionloss": ("semi-implicit", "coulomb", "frictionloss"),
    }
    out: dict = {
        "n_starts": n_starts,
        "n_decisions": n_decisions,
        "threshold": DIVERGENCE_THRESHOLD,
        "upright_lyapunov_rate": lam,
        "predicted_roundoff_horizon": predicted,
        "cases": {},
    }
    for label, (integ, fa, fm) in cases.items():
        ra = _rollouts(make_backend("analytic", integrator=integ, task=Task(cart_friction=fa)), starts, forces)
        rm = _rollouts(
            make_backend("mujoco", integrator=integ, task=Task(cart_friction=fm), model=model), starts, forces
        )
        out["cases"][label] = _curve_stats(_state_error(ra, rm))
    return out


# ----------------------------------------------------------------------------- section 3


def euler_vs_rk4(
    n_starts: int = 100,
    n_decisions: int = 500,
    seed: int = 0,
    survival: dict | None = None,
    survival_kw: dict | None = None,
    model: str | None = None,
) -> dict:
    """The paper's explicit Euler (tau = 0.02 s) against RK4 (2 x 0.01 s), analytic backend."""
    rng = np.random.default_rng(seed + 1)
    starts = trajectory_starts(rng, n_starts)
    forces = bang_bang(rng, n_starts, n_decisions)

    def roll(integ: str, sub: int | None = None) -> np.ndarray:
        return _rollouts(
            make_backend("analytic", integrator=integ, substeps=sub, task=Task(cart_friction="off")), starts, forces
        )

    ref = roll("rk4", 32)
    rk4, rk4_half = roll("rk4"), roll("rk4", 4)
    eul = roll("euler")
    semi = roll("semi-implicit")
    out: dict = {
        "open_loop": {
            "euler vs rk4": _curve_stats(_state_error(eul, rk4)),
            "rk4 (h=0.01) vs rk4 (h=0.02/32)": _curve_stats(_state_error(rk4, ref)),
            "euler (h=0.02) vs rk4 (h=0.02/32)": _curve_stats(_state_error(eul, ref)),
            "semi-implicit (h=0.01) vs rk4 (h=0.02/32)": _curve_stats(_state_error(semi, ref)),
        }
    }
    # Observed order from the error after one decision at h and h/2 (median over starts).
    order = {}
    # Euler at h = 0.02 is pre-asymptotic for the short pole (omega h = 0.24): measure it at h/4, h/8.
    eul, eul_half = roll("euler", 4), roll("euler", 8)
    for name, full, half in (("rk4", rk4, rk4_half), ("euler", eul, eul_half)):
        e_full = np.median(_state_error(full, ref)[:, 1])
        e_half = np.median(_state_error(half, ref)[:, 1])
        order[name] = {
            "error_h": float(e_full),
            "error_h_over_2": float(e_half),
            "ratio": float(e_full / e_half),
            "order": float(np.log2(e_full / e_half)),
        }
    out["observed_order_decision_1"] = order
    if survival is None:
        survival = controller_survival(**(survival_kw or {}), seed=seed, model=model)
    dec = survival["decisions"]
    out["reference_controllers"] = {
        name: {
            cfg: dec["reference"][cfg][name]
            for cfg in (
                "analytic euler coulomb",
                "analytic rk4 coulomb",
                "analytic semi-implicit coulomb",
                "mujoco rk4 coulomb",
                "mujoco rk4 frictionloss",
            )
        }
        for name in survival["reference_weights"]
    }
    out["class_change"] = {
        "euler vs rk4 (analytic)": class_change(survival, "analytic euler coulomb", "analytic rk4 coulomb"),
        "semi-implicit vs rk4 (analytic)": class_change(
            survival, "analytic semi-implicit coulomb", "analytic rk4 coulomb"
        ),
        "analytic rk4 vs mujoco rk4 (coulomb)": class_change(survival, "analytic rk4 coulomb", "mujoco rk4 coulomb"),
        "analytic euler vs mujoco rk4 (coulomb)": class_change(
            survival, "analytic euler coulomb", "mujoco rk4 coulomb"
        ),
    }
    out["max_steps"] = survival["max_steps"]
    out["n_random"] = len(survival["random_weights"])
    out["n_mujoco"] = survival["n_mujoco"]
    return out


# ----------------------------------------------------------------------------- section 4


def _momentum(states: np.ndarray, params: CartPoleParams = PHYSICS) -> np.ndarray:
    """Horizontal momentum of cart and poles (conserved with zero force and zero cart friction)."""
    p = (params.cart_mass + sum(params.pole_masses)) * states[:, 1]
    for i, (th, thd) in enumerate(((states[:, 2], states[:, 3]), (states[:, 4], states[:, 5]))):
        p = p + params.pole_masses[i] * params.pole_half_lengths[i] * np.cos(th) * thd
    return p


ENERGY_START = np.array([0.0, 0.0, 0.3, 0.0, -0.2, 0.0])


def energy_conservation(n_decisions: int = 5000, model: str | None = None) -> dict:
    """Relative energy drift with zero force and all friction zeroed, for every integrator."""
    params = frictionless()
    e_ref = sum(params.pole_masses[i] * params.gravity * params.pole_half_lengths[i] for i in (0, 1))
    forces = np.zeros(n_decisions)
    cases = {
        "analytic rk4": ("analytic", "rk4", None),
        "analytic rk4 (4 substeps)": ("analytic", "rk4", 4),
        "analytic euler": ("analytic", "euler", None),
        "analytic euler (2 substeps)": ("analytic", "euler", 2),
        "analytic semi-implicit": ("analytic", "semi-implicit", None),
        "analytic semi-implicit (4 substeps)": ("analytic", "semi-implicit", 4),
        "mujoco rk4": ("mujoco", "rk4", None),
        "mujoco semi-implicit": ("mujoco", "semi-implicit", None),
    }
    out: dict = {"n_decisions": n_decisions, "start": ENERGY_START.tolist(), "energy_scale": e_ref, "cases": {}}
    stride = max(1, n_decisions // 500)
    for label, (backend, integ, sub) in cases.items():
        if backend == "analytic":
            sim = make_backend(backend, integrator=integ, substeps=sub, task=Task(cart_friction="off"), params=params)
        else:
            sim = make_backend(backend, integrator=integ, substeps=sub, task=Task(cart_friction="off"), model=model)
            sim.model.dof_damping[1:] = 0.0  # live MjModel: hinge damping off
        with np.errstate(all="ignore"):
            traj = sim.rollout(ENERGY_START, forces)
            e = energy(traj, params)
            rel = (e - e[0]) / e_ref
            mom = _momentum(traj, params)
        finite = np.isfinite(rel)
        n_ok = int(np.argmin(finite)) if not finite.all() else len(rel)
        out["cases"][label] = {
            "step_size": sim.step_size,
            "max_abs_rel_drift": float(np.nanmax(np.abs(rel[:n_ok]))),
            "final_rel_drift": float(rel[n_ok - 1]),
            "finite_decisions": n_ok - 1,
            "max_abs_momentum": float(np.nanmax(np.abs(mom[:n_ok]))),
            "drift_curve": [float(v) if np.isfinite(v) else None for v in rel[::stride]],
            "curve_stride": stride,
        }
    c = out["cases"]
    out["rk4_halving_ratio"] = c["analytic rk4"]["max_abs_rel_drift"] / max(
        c["analytic rk4 (4 substeps)"]["max_abs_rel_drift"], 1e-300
    )
    out["semi_implicit_halving_ratio"] = c["analytic semi-implicit"]["max_abs_rel_drift"] / max(
        c["analytic semi-implicit (4 substeps)"]["max_abs_rel_drift"], 1e-300
    )
    return out


# ----------------------------------------------------------------------------- section 5


def friction_comparison(
    n: int = 4000,
    seed: int = 0,
    survival: dict | None = None,
    survival_kw: dict | None = None,
    n_passive_starts: int = 20,
    n_passive_decisions: int = 200,
    model: str | None = None,
) -> dict:
    """MuJoCo's soft frictionloss force against Coulomb's -mu_c sgn(x_dot), and its effects."""
    rng = np.random.default_rng(seed + 2)
    mu_c = PHYSICS.cart_friction
    sim = make_backend("mujoco", task=Task(cart_friction="frictionloss"), model=model)
    solref, solimp = sim.model.dof_solref[0], sim.model.dof_solimp[0]
    timeconst = max(float(solref[0]), 2 * sim.model.opt.timestep)
    b = 2.0 / (float(solimp[1]) * timeconst)  # MuJoCo reference acceleration a_ref = -b v
    groups = {}
    base = random_states(rng, n, theta_range=0.6)
    forces = rng.uniform(-TASK.force, TASK.force, n)
    fast = base.copy()
    fast[:, 1] = rng.choice([-1, 1], n) * rng.uniform(0.2, 3.0, n)
    slow = base.copy()
    slow[:, 1] = rng.choice([-1, 1], n) * 10 ** rng.uniform(-5, np.log10(0.2), n)
    rest = base.copy()
    rest[:, 1] = 0.0
    for name, st in (("|x_dot| in [0.2, 3]", fast), ("|x_dot| in [1e-5, 0.2]", slow), ("x_dot = 0", rest)):
        f_con, a_free = _mujoco_friction_force(st, forces, model)
        coulomb = -mu_c * np.sign(st[:, 1])
        # The soft constraint drives the cart acceleration toward a_ref = -b v; with mu_c
        # tiny the box |f| <= mu_c saturates, so it predicts f = -mu_c sgn(a_free + b v).
        rule = -mu_c * np.sign(a_free + b * st[:, 1])
        groups[name] = {
            "n": len(st),
            "frac_matches_coulomb": float(np.mean(np.abs(f_con - coulomb) <= 1e-3 * mu_c)),
            "frac_opposite_to_coulomb": float(
                np.mean(np.abs(f_con + coulomb) <= 1e-3 * mu_c) if name != "x_dot = 0" else 0.0
            ),
            "frac_saturated": float(np.mean(np.abs(np.abs(f_con) - mu_c) <= 1e-3 * mu_c)),
            "max_abs_diff_over_mu_c": float(np.max(np.abs(f_con - coulomb)) / mu_c),
            "max_abs_force_over_mu_c": float(np.max(np.abs(f_con)) / mu_c),
            "frac_explained_by_aref_rule": float(np.mean(np.abs(f_con - rule) <= 1e-3 * mu_c)),
        }
    out: dict = {"mu_c": mu_c, "aref_b": b, "solref": solref.tolist(), "solimp": solimp.tolist(), "force": groups}
    if survival is None:
        survival = controller_survival(**(survival_kw or {}), seed=seed, model=model)
    dec = survival["decisions"]
    out["reference_controllers"] = {
        name: {
            cfg: dec["reference"][cfg][name]
            for cfg in ("analytic rk4 coulomb", "analytic rk4 off", "mujoco rk4 coulomb", "mujoco rk4 frictionloss")
        }
        for name in survival["reference_weights"]
    }
    out["class_change"] = {
        "analytic coulomb vs mujoco coulomb (rk4)": class_change(
            survival, "analytic rk4 coulomb", "mujoco rk4 coulomb"
        ),
        "analytic coulomb vs mujoco frictionloss (rk4)": class_change(
            survival, "analytic rk4 coulomb", "mujoco rk4 frictionloss"
        ),
        "mujoco coulomb vs mujoco frictionloss (rk4)": class_change(
            survival, "mujoco rk4 coulomb", "mujoco rk4 frictionloss"
        ),
        "analytic coulomb vs analytic friction off (rk4)": class_change(
            survival, "analytic rk4 coulomb", "analytic rk4 off"
        ),
    }
    out["max_steps"] = survival["max_steps"]
    return out


# ----------------------------------------------------------------------------- section 6

SENSITIVITY_PERTURBATION = 1e-12  # size of the start perturbation that measures round-off amplification
# Round-off of ~10 eps is injected at each of the d + 1 steps and each injection is amplified
# about as much as the start's, so |mujoco - analytic| <= 10 (d + 1) eps A(d) bounds round-off.
ROUNDOFF_RATIO_PER_DECISION = 10.0


def _linearization_eigenvalues(task: Task) -> list[complex]:
    """Eigenvalues of the continuous-time linearization at the zero state under ``task``'s equations."""
    sim = make_backend("analytic", task=task.replace(cart_friction="off"))

    def f(s: np.ndarray) -> np.ndarray:
        acc = sim.accelerations(s[None], np.zeros(1))[0]
        return np.array([s[1], acc[0], s[3], acc[1], s[5], acc[2]])

    h, a = 1e-6, np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        a[:, j] = (f(e) - f(-e)) / (2 * h)
    return sorted(np.linalg.eigvals(a).tolist(), key=lambda z: (-z.real, abs(z.imag)))


def reversed_gravity(n_acc: int = 5000, n_starts: int = 100, n_decisions: int = 500, seed: int = 0) -> dict:
    """MuJoCo with the model's gravity flipped against the analytic printed equations (2) and (4).

    The printed reading (``+ g sin(theta)`` in (2) and (4), g = +9.8) is exactly a reversed
    gravity, so MuJoCo offers it by flipping ``opt.gravity``; this section checks that
    the two are the same system to round-off: accelerations at random states, and open-loop
    trajectories with matched integrators against the round-off the system itself
    amplifies (the growth of a 1e-12 start perturbation on the analytic side alone).
    """
    printed = Task(equations="printed")
    rng = np.random.default_rng(seed + 6)
    states = random_states(rng, n_acc)
    forces = rng.uniform(-TASK.force, TASK.force, n_acc)
    acc = {}
    for fr in ("off", "coulomb"):
        t = printed.replace(cart_friction=fr)
        acc[f"friction {fr}"] = _coord_errors(
            make_backend("analytic", task=t).accelerations(states, forces),
            make_backend("mujoco", task=t).accelerations(states, forces),
        )
    starts = trajectory_starts(rng, n_starts)
    pushes = bang_bang(rng, n_starts, n_decisions)
    delta = SENSITIVITY_PERTURBATION * rng.choice([-1.0, 1.0], starts.shape)
    # the analytic code's printed reading is its correct equations with g -> -g, bit for bit
    flipped = make_backend("analytic", params=dataclasses.replace(PHYSICS, gravity=-PHYSICS.gravity))
    bitwise = all(
        np.array_equal(make_backend("analytic", task=printed).rollout(s, f), flipped.rollout(s, f))
        for s, f in zip(starts[:10], pushes[:10], strict=True)
    )
    cases, control = {}, None
    for integ in ("rk4", "semi-implicit"):
        for fr in ("off", "coulomb"):
            t = printed.replace(cart_friction=fr)
            ana = make_backend("analytic", integrator=integ, task=t)
            ra, rm = (
                _rollouts(ana, starts, pushes),
                _rollouts(make_backend("mujoco", integrator=integ, task=t), starts, pushes),
            )
            err = _state_error(ra, rm)
            amp = _state_error(ra, _rollouts(ana, starts + delta, pushes)) / SENSITIVITY_PERTURBATION
            c = _curve_stats(err)
            linear = amp * SENSITIVITY_PERTURBATION < DIVERGENCE_THRESHOLD  # the perturbation still grows linearly
            ratio = err / (EPS * np.maximum(amp, 1.0))
            c["roundoff_ratio"] = {}
            for d in map(str, REPORT_DECISIONS):
                k = int(d)
                if k < err.shape[1] and linear[:, k].any():  # else: every perturbation has saturated
                    r = ratio[linear[:, k], k]
                    c["roundoff_ratio"][d] = {
                        "p50": float(np.median(r)),
                        "max": float(r.max()),
                        "n": int(linear[:, k].sum()),
                    }
            c["roundoff_within_bound"] = bool(
                all(v["max"] <= ROUNDOFF_RATIO_PER_DECISION * (int(d) + 1) for d, v in c["roundoff_ratio"].items())
            )
            c["amplification_p50_curve"] = np.median(amp, axis=0).tolist()
            over = amp * 10 * EPS > DIVERGENCE_THRESHOLD
            c["predicted_horizon_median"] = float(
                np.median(np.where(over.any(axis=1), over.argmax(axis=1), n_decisions + 1))
            )
            cases[f"{integ}, friction {fr}"] = c
            if integ == "rk4" and fr == "off":  # the check has teeth: the upright equations are far away
                upright = _rollouts(
                    make_backend("analytic", integrator=integ, task=Task(cart_friction="off")), starts, pushes
                )
                control = _curve_stats(_state_error(upright, rm))
    return {
        "n_states": n_acc,
        "n_starts": n_starts,
        "n_decisions": n_decisions,
        "threshold": DIVERGENCE_THRESHOLD,
        "perturbation": SENSITIVITY_PERTURBATION,
        "analytic_printed_is_flipped_gravity_bitwise": bool(bitwise),
        "eigenvalues_at_zero": [[z.real, z.imag] for z in _linearization_eigenvalues(printed)],
        "accelerations": acc,
        "cases": cases,
        "control_correct_vs_mujoco_flipped": control,
    }


# ----------------------------------------------------------------------------- driver


def run(quick: bool = False, seed: int = 0, model: str | None = None) -> dict:
    """Run every section (MuJoCo on ``model``, default the packaged one); returns the JSON-ready results dict."""
    size = SIZES["quick" if quick else "full"]
    t0 = time.perf_counter()
    timings = {}

    def timed(name, fn, *args, **kw):
        t = time.perf_counter()
        r = fn(*args, **kw)
        timings[name] = time.perf_counter() - t
        return r

    skw = dict(
        n_random=size["n_random_controllers"], n_mujoco=size["n_mujoco_controllers"], max_steps=size["survival_steps"]
    )
    results = {
        "config": {"quick": quick, "seed": seed, **size, "threshold": DIVERGENCE_THRESHOLD, "rel_floor": REL_FLOOR},
        "versions": versions(),
        "physics": PHYSICS.as_dict(),
        "task": TASK.as_dict(),
        "backends": {
            "analytic": make_backend("analytic").describe(),
            "mujoco": make_backend("mujoco", model=model).describe(),
        },
    }
    results["accelerations"] = timed("accelerations", acceleration_agreement, size["n_acc"], seed, model)
    results["trajectories"] = timed(
        "trajectories", trajectory_agreement, size["n_traj_starts"], size["n_traj_decisions"], seed, model
    )
    survival = timed("survival", controller_survival, **skw, seed=seed, model=model)
    results["survival"] = survival
    results["euler_vs_rk4"] = timed(
        "euler_vs_rk4", euler_vs_rk4, size["n_traj_starts"], size["n_traj_decisions"], seed, survival=survival
    )
    results["energy"] = timed("energy", energy_conservation, size["n_energy_decisions"], model)
    results["friction"] = timed(
        "friction",
        friction_comparison,
        size["n_friction_states"],
        seed,
        survival=survival,
        n_passive_starts=size["n_passive_starts"],
        n_passive_decisions=size["n_passive_decisions"],
        model=model,
    )
    results["reversed_gravity"] = timed(
        "reversed_gravity", reversed_gravity, size["n_acc"], size["n_traj_starts"], size["n_traj_decisions"], seed
    )
    timings["total"] = time.perf_counter() - t0
    results["timings_s"] = timings
    return results


def _curve_table(cases: dict) -> list[str]:
    lines = []
    decisions = [d for d in map(str, REPORT_DECISIONS) if any(d in c["at_decision"] for c in cases.values())]
    head = " | ".join(f"d={d} p50 / max" for d in decisions)
    lines.append(f"| comparison | {head} | horizon median (min) |")
    lines.append("|" + " --- |" * (len(decisions) + 2))
    for label, c in cases.items():
        cells = " | ".join(
            f"{sig3(c['at_decision'][d]['p50'])} / {sig3(c['at_decision'][d]['max'])}" for d in decisions
        )
        cens = f", {c['horizon_censored']} never" if c["horizon_censored"] else ""
        lines.append(f"| {label} | {cells} | {c['horizon_median']:.0f} ({c['horizon_min']}{cens}) |")
    return lines


def _class_table(changes: dict) -> list[str]:
    lines = [
        "| configs | pairs | class changed | same decisions | classes a (fail/mid/survive) | classes b |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for label, c in changes.items():
        lines.append(
            f"| {label} | {c['pairs']} | {c['n_changed']} ({100 * c['fraction_changed']:.1f}%) | "
            f"{100 * c['fraction_decisions_equal']:.0f}% | {c['class_counts_a']} | {c['class_counts_b']} |"
        )
    return lines


def _reference_table(refs: dict) -> list[str]:
    cfgs = list(next(iter(refs.values())).keys())
    lines = ["| controller | start | " + " | ".join(cfgs) + " |", "|" + " --- |" * (len(cfgs) + 2)]
    for name, per_cfg in refs.items():
        for start in STARTS:
            lines.append(f"| {name} | {start} | " + " | ".join(str(per_cfg[c][start]) for c in cfgs) + " |")
    return lines


def to_markdown(results: dict) -> str:
    """Render the results dict as the Markdown report: the header, then one function per section."""
    L = header_md(results)
    for section in (accelerations_md, trajectories_md, euler_vs_rk4_md, energy_md, friction_md):
        L += section(results)
    if "reversed_gravity" in results:
        L += reversed_gravity_md(results["reversed_gravity"])
    return "\n".join(L)


def header_md(results: dict) -> list[str]:
    """The report's title and the run's seed, versions and time."""
    cfg, ver = results["config"], results["versions"]
    L: list[str] = []
    L.append("# Cross-validation: MJCF model (MuJoCo) vs Wieland's equations (analytic)")
    L.append("")
    L.append(
        f"seed {cfg['seed']}, {'quick' if cfg['quick'] else 'full'} run; python {ver['python']}, numpy "
        f"{ver['numpy']}, mujoco {ver['mujoco']}, numba {ver['numba']}; {ver['cpu_count']} CPUs. "
        f"Run time {results['timings_s']['total']:.1f} s."
    )
    L.append("")
    return L


def accelerations_md(results: dict) -> list[str]:
    """Section 1: instantaneous accelerations, MuJoCo against the closed form."""
    L: list[str] = []
    acc = results["accelerations"]
    L.append("## 1. Instantaneous accelerations")
    L.append("")
    L.append(
        f"{acc['n_states']} random states (x in +-2.4 m, x_dot +-3 m/s, theta +-pi/2, theta1_dot +-5, "
        f"theta2_dot +-20 rad/s) and forces uniform in [-10, 10] N; the first {acc['n_rest_states']} states are "
        f"repeated with x_dot = 0 exactly. Relative error = |diff| / max(|a|, {acc['rel_floor']:g}): the "
        "rounding error of the closed form scales with the terms it sums (10 N forces, g sin theta, "
        "l theta_dot^2: O(1)-O(1e3) here), not with a result that happens to cancel near zero, so below "
        f"{acc['rel_floor']:g} m/s^2 (rad/s^2) the error is measured absolutely."
    )
    L.append("")
    L.append("| comparison | states | x_ddot abs / rel | theta1_ddot abs / rel | theta2_ddot abs / rel |")
    L.append("| --- | --- | --- | --- | --- |")
    for label, res in acc["comparisons"].items():
        for grp in ("sliding", "x_dot_zero"):
            r = res[grp]
            cells = " | ".join(f"{sig3(r[k]['max_abs'])} / {sig3(r[k]['max_rel'])}" for k in r)
            L.append(f"| {label} | {'random x_dot' if grp == 'sliding' else 'x_dot = 0'} | {cells} |")
    L.append("")
    L.append(
        f"Expectation: {acc['expected_roundoff']}. Friction off and Coulomb-vs-Coulomb agree to round-off. "
        "Against frictionloss the difference is the friction law itself: it enters as a generalized force "
        "on the cart dof only, so |delta qacc_k| <= 2 mu_c |M^-1_k0| (x_ddot bound over these states: "
        f"{sig3(acc['bound_x_ddot_frictionloss'])} m/s^2). At x_dot = 0 the analytic sgn(0) = 0 applies no friction while "
        "frictionloss acts as static friction (up to mu_c against the would-be motion), so the difference "
        "there is one-sided but of the same size."
    )
    L.append("")
    return L


def trajectories_md(results: dict) -> list[str]:
    """Section 2: trajectories with matched integrators, error curves and horizons."""
    L: list[str] = []
    tr = results["trajectories"]
    L.append("## 2. Trajectories with matched integrators")
    L.append("")
    L.append(
        f"{tr['n_starts']} start states near upright (x +-1, x_dot +-0.5, theta +-0.2, theta_dot +-0.5), each "
        f"under its own random bang-bang (+-10 N) sequence of {tr['n_decisions']} decisions, open loop (no "
        "failure check). Error = max over the six state components of |mujoco - analytic|; "
        "cells are median / max across starts. Horizon = first decision where the error exceeds "
        f"{tr['threshold']:g}."
    )
    L.append("")
    L.extend(_curve_table(tr["cases"]))
    L.append("")
    L.append(
        f"Argument: the upright linearization has an unstable eigenvalue of {tr['upright_lyapunov_rate']:.2f} /s "
        f"(short pole), i.e. a difference grows by e^{tr['upright_lyapunov_rate'] * TASK.decision_interval:.3f} per decision while "
        "the poles are up. Round-off differences of ~10 eps therefore reach 1e-3 after about "
        f"{tr['predicted_roundoff_horizon']:.0f} decisions; a matched-integrator horizon of at least that order "
        "(and errors at decision 1-10 of 1e-15..1e-13) means the two simulators are the same map up to "
        "round-off. Open loop the poles fall within about a second; the swinging motion that follows amplifies "
        "differences far more slowly than the upright instability, so the measured horizons are longer than "
        "that estimate, and what growth there is later is chaotic amplification of round-off, not model error. "
        "With friction on, MuJoCo's `coulomb` mode adds -mu_c sgn(x_dot) to qfrc_passive from a compiled "
        "passive callback, which MuJoCo calls at every RK4 stage with that stage's velocity, exactly where the "
        "analytic RK4 evaluates sgn; so both integrators still agree to round-off, except that where x_dot "
        "passes through zero inside a step, a round-off difference in a stage velocity can flip sgn there "
        "(a 2 mu_c jump), which is why the friction-on rows sit a little above the friction-off ones. "
        "`frictionloss` is a different friction law wherever |x_dot| is "
        "below ~0.1 m/s (section 5), i.e. far more often, so its horizon is shorter still."
    )
    L.append("")
    return L


def euler_vs_rk4_md(results: dict) -> list[str]:
    """Section 3: the paper's explicit Euler against RK4, open and closed loop."""
    L: list[str] = []
    ev = results["euler_vs_rk4"]
    L.append("## 3. The paper's explicit Euler vs RK4")
    L.append("")
    L.append(
        "Open loop, same starts and forces as section 2, analytic backend with friction off (the Coulomb "
        "discontinuity would lower every method's order at velocity reversals); the reference is RK4 with "
        "h = 0.02/32 s."
    )
    L.append("")
    L.extend(_curve_table(ev["open_loop"]))
    L.append("")
    od = ev["observed_order_decision_1"]
    L.append(
        "Explicit Euler's local error is h^2/2 times the rate of change of the accelerations; for the short "
        "pole theta2_ddot ~ (3g/(4 l2)) theta2 = 147 theta2, so with theta2_dot ~ 0.5 rad/s that is "
        "~0.0002 * 147 * 0.5 ~ 0.015 rad/s per 0.02 s step, the size seen at decision 1. RK4's error at a "
        "fixed time is O(h^4). Observed from the error after one decision at h and h/2: RK4 (h = 0.01 vs "
        f"0.005) ratio {od['rk4']['ratio']:.1f} (order {od['rk4']['order']:.2f}; 16, order 4 expected); explicit "
        f"Euler (h = 0.005 vs 0.0025, since at h = 0.02 omega h = 0.24 is not yet asymptotic for the short "
        f"pole) ratio {od['euler']['ratio']:.2f} (order {od['euler']['order']:.2f}; order 1 expected). The paper's "
        "Euler error at h = 0.02 is "
        f"{ev['open_loop']['euler (h=0.02) vs rk4 (h=0.02/32)']['at_decision']['1']['p50'] / od['rk4']['error_h']:.0f}x "
        "RK4's after one decision and is then amplified "
        "by the same instability, so the Euler trajectory is a different trajectory within a few decisions."
    )
    L.append("")
    L.append(
        f"Fixed controllers (bang-bang linear controllers from LQR designs, one tanh node), decisions survived "
        f"(cap {ev['max_steps']}) from the zero start and the canonical start (theta1 = 0.07):"
    )
    L.append("")
    L.extend(_reference_table(ev["reference_controllers"]))
    L.append("")
    L.append(
        f"Survival class (fails < {FAIL_BELOW} / in between / survives {ev['max_steps']}) of {ev['n_random']} "
        f"random controllers (lqr_a's weights each scaled by exp(N(0, 0.5))) x 2 starts; MuJoCo sees the first "
        f"{ev['n_mujoco']} controllers:"
    )
    L.append("")
    L.extend(_class_table(ev["class_change"]))
    L.append("")
    return L


def energy_md(results: dict) -> list[str]:
    """Section 4: energy conservation of every integrator."""
    L: list[str] = []
    en = results["energy"]
    L.append("## 4. Energy conservation")
    L.append("")
    L.append(
        f"Zero force, hinge and cart friction both zeroed (analytic: params with mu_p = mu_c = 0; MuJoCo: "
        f"cart_friction='off' and dof_damping[1:] = 0), start theta = (0.3, -0.2) rad, {en['n_decisions']} "
        f"decisions: the poles fall and swing. Drift = (E(t) - E(0)) / {en['energy_scale']:.4f} J "
        "(sum m_i g l_i, the energy exchanged when the poles fall)."
    )
    L.append("")
    L.append("| integrator | h (s) | max abs drift | final drift | max abs momentum |")
    L.append("| --- | --- | --- | --- | --- |")
    for label, c in en["cases"].items():
        note = "" if c["finite_decisions"] == en["n_decisions"] else f" (non-finite after {c['finite_decisions']})"
        L.append(
            f"| {label} | {c['step_size']:g} | {sig3(c['max_abs_rel_drift'])}{note} | {sig3(c['final_rel_drift'])} | "
            f"{sig3(c['max_abs_momentum'])} |"
        )
    L.append("")
    L.append(
        f"Argument: RK4's global error over a fixed time is O(h^4), and for near-harmonic motion its energy "
        f"error is one order smaller still (per step |R|^2 = 1 - (omega h)^6/72, i.e. O(h^5) over a fixed "
        f"time), so halving h should cut the drift by 16x-32x: observed {en['rk4_halving_ratio']:.1f}x. "
        "Explicit Euler multiplies a linear oscillator's energy by "
        "1 + (omega h)^2 per step (omega ~ 12 /s for the short pole), so it pumps energy in systematically. "
        "Semi-implicit Euler is symplectic: the energy error oscillates with amplitude O(h) without secular "
        f"growth (halving h: {en['semi_implicit_halving_ratio']:.1f}x, 2x expected). Horizontal momentum "
        "(M + m1 + m2) x_dot + sum m_i l_i cos(theta_i) theta_dot_i is conserved by the dynamics but is not "
        "linear in the state, so the integrators keep it only to their own accuracy (same order as energy). "
        "MuJoCo's RK4 and semi-implicit Euler reproduce the analytic drift of the same method and h."
    )
    L.append("")
    return L


def friction_md(results: dict) -> list[str]:
    """Section 5: MuJoCo's frictionloss against Coulomb friction, and the decision."""
    L: list[str] = []
    fr = results["friction"]
    L.append("## 5. MuJoCo's frictionloss vs Coulomb friction")
    L.append("")
    L.append(
        f"Cart constraint force qfrc_constraint[0] after mj_forward, against -mu_c sgn(x_dot) with mu_c = "
        f"{fr['mu_c']:g} N (solref {fr['solref']}, solimp {fr['solimp'][:3]}; reference acceleration "
        f"a_ref = -b x_dot with b = 2/(dmax timeconst) = {fr['aref_b']:.1f} /s):"
    )
    L.append("")
    L.append(
        "| states | n | = Coulomb | opposite to Coulomb | saturated at mu_c | max abs diff / mu_c | "
        "explained by -mu_c sgn(a_free + b v) |"
    )
    L.append("| --- | --- | --- | --- | --- | --- | --- |")
    for name, g in fr["force"].items():
        L.append(
            f"| {name} | {g['n']} | {100 * g['frac_matches_coulomb']:.1f}% | {100 * g['frac_opposite_to_coulomb']:.1f}% | "
            f"{100 * g['frac_saturated']:.1f}% | {g['max_abs_diff_over_mu_c']:.3g} | "
            f"{100 * g['frac_explained_by_aref_rule']:.1f}% |"
        )
    L.append("")
    L.append(
        "frictionloss is a soft constraint that pulls the cart acceleration toward a_ref = -b x_dot; with "
        "mu_c = 5e-4 N tiny beside the other forces, the box |f| <= mu_c saturates, so the force is "
        "-mu_c sgn(a_free + b x_dot): Coulomb's sign only when |x_dot| > |a_free| / b (~0.1 m/s for "
        "|a_free| ~ 10 m/s^2). Slower, the force follows the acceleration, up to 2 mu_c from Coulomb; "
        "at x_dot = 0 it is static friction (-mu_c sgn(a_free)) where the analytic sgn(0) = 0 gives none. "
        "Trajectory effect: section 2's friction-on rows."
    )
    L.append("")
    L.append(f"Closed-loop survival (cap {fr['max_steps']}), reference controllers:")
    L.append("")
    L.extend(_reference_table(fr["reference_controllers"]))
    L.append("")
    L.extend(_class_table(fr["class_change"]))
    L.append("")
    L.append("### Decision")
    L.append("")
    L.append(
        'The MuJoCo backend defaults to `cart_friction="coulomb"`. Its job is to be an independent '
        "implementation of the paper's physics, so that a disagreement between the backends means a bug. "
        "With `coulomb` the friction law is the paper's: accelerations match the closed form to round-off "
        "and RK4 and semi-implicit trajectories match to the round-off horizon. `frictionloss` is a different law "
        "(sign set by the acceleration below ~0.1 m/s, static friction at rest; up to 2 mu_c from Coulomb); "
        "it stays available as the MuJoCo-native option. On closed-loop survival the choice is at the chaos "
        "floor: every perturbation here (either MuJoCo friction mode, or cart friction switched off "
        "altogether) flips the survival class of a few percent of controller/start pairs, because a "
        "bang-bang closed loop amplifies any difference, down to round-off. "
        "How `coulomb` is applied: MuJoCo's frictionloss constraint is switched off and a compiled (numba "
        "cfunc) `mjcb_passive` callback adds -mu_c sgn(x_dot) to qfrc_passive, with mu_c read from the "
        "model's own frictionloss. MuJoCo calls it at every RK4 stage, so friction is re-evaluated with each "
        "stage's velocity exactly as in the analytic RK4 (an earlier version set it once per step through "
        "qfrc_applied and lost agreement after ~49 decisions). The callback is process-global; it acts only "
        "on the mjData of live `coulomb` backends (a registry keyed by address, cleared when a backend is "
        "collected), and the backend refuses to run if another passive callback has replaced it."
    )
    L.append("")
    return L


def reversed_gravity_md(rg: dict) -> list[str]:
    """Section 6 of the report: MuJoCo with gravity flipped vs the analytic printed equations."""
    L = ["## 6. The printed equations: MuJoCo with gravity flipped vs the analytic printed reading", ""]
    L.append(
        "The paper prints (2) and (4) with `+ g sin(theta)`; taken with g = +9.8 (the paper never states g's "
        "sign) both are the correct equations with g = -9.8: a reversed gravity, the poles hang below the hinge. "
        "The task option `equations='printed'` gives it on both backends: the analytic code flips g in (2) and "
        "(4), the MuJoCo backend flips the model's `opt.gravity`. Analytic printed rollouts equal analytic "
        f"rollouts with `gravity = -9.8` bit for bit: {rg['analytic_printed_is_flipped_gravity_bitwise']}."
    )
    L.append("")
    L.append(f"Accelerations at {rg['n_states']} random states (the sampler of section 1), printed reading:")
    L.append("")
    L.append("| cart friction | x_ddot abs / rel | theta1_ddot abs / rel | theta2_ddot abs / rel |")
    L.append("| --- | --- | --- | --- |")
    for label, r in rg["accelerations"].items():
        L.append(f"| {label} | " + " | ".join(f"{sig3(r[k]['max_abs'])} / {sig3(r[k]['max_rel'])}" for k in r) + " |")
    L.append("")
    L.append(
        f"Trajectories: {rg['n_starts']} starts (the sampler of section 2: near theta = 0, which is now the bottom) "
        f"under their own random +-10 N sequences of {rg['n_decisions']} decisions, open loop:"
    )
    L.append("")
    L.extend(_curve_table(rg["cases"]))
    L.append("")
    ctl = rg["control_correct_vs_mujoco_flipped"]
    d1 = ctl["at_decision"]["1"]
    L.append(
        f"Control (the check can fail): the analytic upright (correct) equations against MuJoCo flipped, rk4, "
        f"friction off, differ by {sig3(d1['p50'])} (median) / {sig3(d1['max'])} (max) after one decision."
    )
    L.append("")
    eig = rg["eigenvalues_at_zero"]
    poles = [e for e in eig if abs(e[1]) > 0]
    freqs = sorted({round(abs(e[1]), 2) for e in poles})
    L.append(
        "Argument. Both sides evaluate the same rigid-body equations with the same gravity, so section 1's "
        "round-off expectation holds unchanged (relative ~1e3 eps from M's conditioning; 1e-9 a safe bound), "
        "and the acceleration table shows it. For trajectories section 2's prediction does not carry over: "
        "hanging, the linearization at zero is stable (a free cart: a double zero eigenvalue; pole modes "
        f"oscillating at {', '.join(f'{w:g}' for w in freqs)} rad/s with real parts "
        f"{', '.join(sig3(e[0]) for e in poles[::2])} /s), so there is no upright instability to amplify round-off. "
        "Under +-10 N bang-bang forcing, though, the short pole is driven through large swings and full turns (a "
        "chaotic driven pendulum) and round-off is amplified anyway. So we measure the amplification on the "
        f"analytic side alone, A(d): the growth of a {rg['perturbation']:g} perturbation of the start under the "
        "same forces, and compare the MuJoCo - analytic difference with eps A(d). Round-off of ~10 eps enters "
        "at each of the d + 1 steps and each entry is amplified about as much as the start's, so for the same "
        f"map up to round-off the ratio stays below {ROUNDOFF_RATIO_PER_DECISION:g} (d + 1); a model error (one "
        "wrong sign, a missing term) would show at decision 1 at the size of the control."
    )
    L.append("")
    ds = [d for d in map(str, REPORT_DECISIONS) if int(d) <= rg["n_decisions"]]
    L.append(
        "| comparison | "
        + " | ".join(f"d={d}: ratio p50 / max (n)" for d in ds)
        + " | within bound | horizon median: measured / predicted (10 eps A(d) > 1e-3) |"
    )
    L.append("|" + " --- |" * (len(ds) + 3))
    for label, c in rg["cases"].items():
        r = c["roundoff_ratio"]
        cells = " | ".join(
            f"{sig3(r[d]['p50'])} / {sig3(r[d]['max'])} ({r[d]['n']})" if d in r else "saturated" for d in ds
        )
        L.append(
            f"| {label} | {cells} | {'yes' if c['roundoff_within_bound'] else 'NO'} | "
            f"{c['horizon_median']:.0f} / {c['predicted_horizon_median']:.0f} |"
        )
    L.append("")
    ok = all(c["roundoff_within_bound"] for c in rg["cases"].values())
    early = max(c["at_decision"]["10"]["max"] for c in rg["cases"].values())
    acc_rel = max(v["max_rel"] for r in rg["accelerations"].values() for v in r.values())
    L.append(
        "Ratios are taken over the starts whose perturbed analytic run is still within 1e-3 of the unperturbed one "
        "(linear growth); n counts them, 'saturated' means none is. "
        + (
            f"Verdict: accelerations agree to {sig3(acc_rel)} relative, trajectories to {sig3(early)} over the first "
            "10 decisions, and every difference stays within the round-off bound, so MuJoCo with its gravity "
            "flipped is the analytic printed reading to round-off, with friction off and with Coulomb friction, "
            "for RK4 and semi-implicit Euler."
            if ok and early < 1e-12 and acc_rel < 1e-9
            else "**Verdict: the two do NOT agree to round-off here; see the rows marked NO.**"
        )
        + " (The paper's explicit Euler exists on the analytic backend only.)"
    )
    L.append("")
    return L


def write(results: dict, out: str | Path) -> tuple[Path, Path]:
    """Write crossval.json and crossval.md into out; return their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jp, mp = out / "crossval.json", out / "crossval.md"
    jp.write_text(json.dumps(results, indent=1, default=float))
    mp.write_text(to_markdown(results))
    return jp, mp


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: run every section, write Markdown and JSON (and a Rerun file)."""
    ap = argparse.ArgumentParser(prog="python -m analysis.crossval", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"output directory (default {DEFAULT_OUT}; with --quick {DEFAULT_QUICK_OUT})",
    )
    ap.add_argument("--quick", action="store_true", help="small sizes (a few seconds), for tests")
    ap.add_argument("--seed", type=nonnegative_int, default=0)
    add_model_option(ap)
    ap.add_argument("--rerun", metavar="PATH.rrd", default=None, help="also log the error curves to a Rerun file")
    args = ap.parse_args(argv)
    out = args.out or (DEFAULT_QUICK_OUT if args.quick else DEFAULT_OUT)
    try:
        make_backend("mujoco", model=args.model)  # a bad --model is reported now, before any folder is made
    except ModelError as err:
        ap.error(str(err))
    if args.rerun:  # an unwritable recording fails now, not after the run
        from cgpann.recording import check_writable

        try:
            check_writable(args.rerun)
        except OSError as err:
            print(f"{ap.prog}: error: {err}", file=sys.stderr)
            return 2
    try:
        prepare_dir(out)  # before minutes of simulation, not after
    except OutputError as err:
        ap.error(str(err))
    results = run(quick=args.quick, seed=args.seed, model=args.model)
    jp, mp = write(results, out)
    if args.rerun:
        from cgpann.recording import log_crossval

        log_crossval(results, args.rerun)
        sys.stderr.write(f"rerun: cross-validation curves written to {args.rerun}\n")
    sys.stdout.write(to_markdown(results) + "\n")
    sys.stderr.write(f"wrote {mp} and {jp}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
