"""Load ``models/double_pole.xml`` and check it against the parameter module."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from cgpann.params import PHYSICS, CartPoleParams

DEFAULT_MODEL_PATH = Path(__file__).resolve().parents[2] / "models" / "double_pole.xml"
JOINT_NAMES = ("slider", "hinge1", "hinge2")
# Values written at full precision parse to within a few ulps; a 5-digit rounding
# of an inertia is already a 1e-6 relative error, so 1e-12 separates the two.
REL_TOL = 1e-12


class ModelError(ValueError):
    """The MJCF file is missing, malformed, or does not match the parameter module."""


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= REL_TOL * max(abs(a), abs(b), 1e-300)


def check_model(model: mujoco.MjModel, params: CartPoleParams = PHYSICS) -> list[str]:
    """List every way the model differs from the double-pole cart of ``params``."""
    problems: list[str] = []
    if (model.nq, model.nv, model.njnt) != (3, 3, 3):
        return [f"expected 3 joints (slider, hinge1, hinge2) with nq = nv = 3; got njnt={model.njnt}, "
                f"nq={model.nq}, nv={model.nv}"]  # fmt: skip
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(3))
    if names != JOINT_NAMES:
        problems.append(f"joints must be {JOINT_NAMES} in this order; got {names}")
    want_types = (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_HINGE)
    want_axes = ((1, 0, 0), (0, 1, 0), (0, 1, 0))
    for j in range(3):
        if model.jnt_type[j] != want_types[j]:
            problems.append(f"joint {names[j]}: type {int(model.jnt_type[j])}, expected {int(want_types[j])}")
        if not np.allclose(model.jnt_axis[j], want_axes[j], rtol=0, atol=1e-12):
            problems.append(f"joint {names[j]}: axis {model.jnt_axis[j].tolist()}, expected {list(want_axes[j])}")
        if not np.allclose(model.jnt_pos[j], 0.0, atol=1e-12):
            problems.append(f"joint {names[j]}: must sit at its body's origin; pos {model.jnt_pos[j].tolist()}")
        if model.dof_armature[j] != 0.0:
            problems.append(f"joint {names[j]}: armature {model.dof_armature[j]}, expected 0")
        if model.jnt_limited[j]:
            problems.append(f"joint {names[j]}: must not be limited (failure is the task's, not the model's)")
    cart, pole1, pole2 = (int(model.jnt_bodyid[j]) for j in range(3))
    if model.body_parentid[pole1] != cart or model.body_parentid[pole2] != cart:
        problems.append("both poles must be hinged directly on the cart (side by side, not stacked)")
    if model.body_parentid[cart] != 0:
        problems.append("the cart must be a child of the world body")
    if not _close(float(model.body_mass[cart]), params.cart_mass):
        problems.append(f"cart mass {model.body_mass[cart]!r}, expected {params.cart_mass!r}")
    if not _close(float(model.body_subtreemass[cart]), params.cart_mass + sum(params.pole_masses)):
        problems.append(f"total moving mass {model.body_subtreemass[cart]!r}, expected "
                        f"{params.cart_mass + sum(params.pole_masses)!r}")  # fmt: skip
    for i, body in enumerate((pole1, pole2)):
        tag = f"pole{i + 1}"
        m, l = params.pole_masses[i], params.pole_half_lengths[i]
        inertia = params.pole_inertia_about_com(i)
        if not _close(float(model.body_mass[body]), m):
            problems.append(f"{tag} mass {model.body_mass[body]!r}, expected {m!r}")
        ipos = model.body_ipos[body]
        if not (abs(ipos[0]) < 1e-12 and abs(ipos[1]) < 1e-12 and _close(float(ipos[2]), l)):
            problems.append(
                f"{tag} centre of mass {ipos.tolist()}, expected [0, 0, {l!r}] (half-length above the hinge)"
            )
        if not np.allclose(np.abs(model.body_iquat[body]), [1, 0, 0, 0], atol=1e-12):
            problems.append(f"{tag} inertia frame is rotated ({model.body_iquat[body].tolist()}); write diaginertia")
        for ax in (0, 1):
            if not _close(float(model.body_inertia[body][ax]), inertia):
                problems.append(f"{tag} inertia about {'xy'[ax]} {model.body_inertia[body][ax]!r}, "
                                f"expected m(2l)^2/12 = {inertia!r}")  # fmt: skip
        if not _close(float(model.dof_damping[i + 1]), params.hinge_friction):
            problems.append(
                f"{tag} hinge damping {model.dof_damping[i + 1]!r}, expected mu_p = {params.hinge_friction!r}"
            )
        if model.dof_frictionloss[i + 1] != 0.0:
            problems.append(f"{tag} hinge frictionloss {model.dof_frictionloss[i + 1]!r}, expected 0")
    if not _close(float(model.dof_frictionloss[0]), params.cart_friction):
        problems.append(f"cart frictionloss {model.dof_frictionloss[0]!r}, expected mu_c = {params.cart_friction!r}")
    if model.dof_damping[0] != 0.0:
        problems.append(f"cart damping {model.dof_damping[0]!r}, expected 0 (cart friction is Coulomb)")
    if not np.allclose(model.opt.gravity, [0, 0, -params.gravity], rtol=0, atol=1e-12):
        problems.append(f"gravity {model.opt.gravity.tolist()}, expected [0, 0, {-params.gravity!r}]")
    if not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        problems.append('contacts must be disabled (<flag contact="disable"/>)')
    if model.nu != 1 or model.actuator_trntype[0] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_trnid[0, 0] != 0:
        problems.append("expected exactly one actuator, a motor on the slider joint")
    elif not (model.actuator_gear[0, 0] == 1.0 and model.actuator_gainprm[0, 0] == 1.0
              and not model.actuator_ctrllimited[0] and model.actuator_biastype[0] == 0):  # fmt: skip
        problems.append("the actuator must be a plain motor with gear 1 and no control limits (ctrl = force in N)")
    return problems


def load_model(path: str | Path = DEFAULT_MODEL_PATH, params: CartPoleParams = PHYSICS) -> mujoco.MjModel:
    """Load the MJCF model and check it; raise ModelError naming every problem."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:  # MuJoCo's parse and compile errors
        raise ModelError(f"cannot load model {path}: {err}") from None
    problems = check_model(model, params)
    if problems:
        listing = "\n  - ".join(problems)
        raise ModelError(f"model {path} does not match cgpann.params:\n  - {listing}")
    return model
