"""Load ``models/double_pole.xml`` and check it against the parameter module.

The model ships with the package as ``cgpann.models`` (the folder ``models/`` of the
repository, mapped in pyproject.toml), so it is found through importlib.resources both
in an editable checkout and in a normal install. Result files record a model by a
portable name and its SHA-256 (``model_identity``), never by a path of the machine.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cgpann.params import PHYSICS, CartPoleParams

if TYPE_CHECKING:
    import mujoco

JOINT_NAMES = ("slider", "hinge1", "hinge2")
# Values written at full precision parse to within a few ulps; a 5-digit rounding
# of an inertia is already a 1e-6 relative error, so 1e-12 separates the two.
REL_TOL = 1e-12
PACKAGED_MODEL = "double_pole.xml"  # in the package cgpann.models (models/ in the repository)


class ModelError(ValueError):
    """The MJCF file is missing, malformed, or does not match the parameter module."""


def packaged_model_path() -> Path:
    """The MJCF file shipped with the package, found through importlib.resources."""
    try:
        res = importlib.resources.files("cgpann.models") / PACKAGED_MODEL
    except ModuleNotFoundError:
        raise ModelError(
            "the packaged model cgpann.models is not installed: install the package (pip install .) "
            "or give a model file (--model PATH)"
        ) from None
    return Path(str(res))


DEFAULT_MODEL_PATH = packaged_model_path()


def model_identity(path: str | Path) -> dict:
    """How result files name a model: a portable name and the file's SHA-256 (not a path of this machine).

    The packaged model is named ``cgpann.models/double_pole.xml``; any other file by its
    file name. Raises ModelError if the file cannot be read.
    """
    path = Path(path)
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as err:
        raise ModelError(f"cannot read model file {path}: {err.strerror or err}") from None
    try:
        packaged = path.resolve() == packaged_model_path().resolve()
    except ModelError:
        packaged = False
    return {"model": f"cgpann.models/{PACKAGED_MODEL}" if packaged else path.name, "model_sha256": digest}


def model_mismatch(recorded: dict, used: dict) -> str | None:
    """A warning when a champion's recorded MuJoCo model differs from the one it is now run on, else None.

    Both arguments are physics blocks (``Backend.describe()``); only MuJoCo on both sides
    is compared. A champion without a recorded hash (written before hashes were
    recorded) gets a note that it cannot be checked.
    """
    if recorded.get("backend") != "mujoco" or used.get("backend") != "mujoco":
        return None
    want, got = recorded.get("model_sha256"), used.get("model_sha256")
    if want is None:
        return (
            f"note: the champion records no model hash (model {recorded.get('model')!r}); cannot check that "
            f"{used.get('model')} is the model it was evolved on"
        )
    if want == got:
        return None
    return (
        f"warning: the champion was evolved on model {recorded.get('model')} (sha256 {want[:12]}...) but runs on "
        f"{used.get('model')} (sha256 {str(got)[:12]}...): a different model file, so its results may differ"
    )


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= REL_TOL * max(abs(a), abs(b), 1e-300)


def _num(x: float) -> str:
    """A number as plain text (``1.12``, not ``np.float64(1.12)``)."""
    return repr(float(x))


def _nums(a) -> str:
    """An array as a plain list of numbers."""
    return "[" + ", ".join(_num(v) for v in np.ravel(a)) + "]"


def _kind(enum, value) -> str:
    """An enum value by its MJCF name: mjGAIN_FIXED -> fixed."""
    return enum(int(value)).name.split("_", 1)[1].lower()


# --- What the check covers, and why --------------------------------------------------------
# The compiled MjModel is compared with the double-pole cart of cgpann.params field by field.
# Every MuJoCo feature that can put a force, a constraint, an inertia or a delay on the three
# dofs has to be at its "absent" value, whether or not our MJCF file writes it, because a
# model that adds one (a joint stiffness, a fluid, an armature) is no longer the system of
# Wieland's equations and the backends no longer agree (a hinge stiffness of 5 moves the
# state by 33 within 100 decisions).
# Deliberately not checked, because they cannot act on this model:
# - opt.timestep and opt.integrator: the backend sets both (and eulerdamp) from its options;
# - opt.magnetic: only magnetometer sensors read it;
# - opt.o_margin/o_solref/o_solimp/o_friction, opt.impratio, opt.cone, the ccd/sdf settings,
#   geom friction/solref/margin/contype, contact pairs and excludes: contacts only, and
#   contacts must be off (checked);
# - opt.jacobian (dense or sparse: the same numbers to round-off) and sensors, keyframes,
#   visuals, lights, cameras, materials, user data; bodies outside the cart's tree (static
#   or mocap: with contacts off and no equality constraints nothing couples them to it);
# - joint solref/solimp/margin and control/force ranges: they act only with limits, which
#   are checked absent; actuator dynprm/biasprm/cranklength: they act only for the dynamics,
#   bias and transmission types that are checked absent;
# - the cart's own inertia, centre of mass and position and the hinge positions on it:
#   the cart only translates along x, so none of them enters the equations of motion.

# Disable flags that cannot act on a model passing the other checks (or that the backend sets);
# every other bit must be as in the shipped model: contacts off, nothing else.
_INERT_DISABLE = {
    "mjDSBL_EULERDAMP": "the backend sets it",
    "mjDSBL_AUTORESET": "the backend detects MuJoCo's warnings with or without a reset",
    "mjDSBL_SENSOR": "sensors do not act",
    "mjDSBL_FILTERPARENT": "contacts only",
    "mjDSBL_MIDPHASE": "contacts only",
    "mjDSBL_NATIVECCD": "contacts only",
    "mjDSBL_MULTICCD": "contacts only",
    "mjDSBL_SPRING": "no springs (checked)",
    "mjDSBL_LIMIT": "no limits (checked)",
    "mjDSBL_EQUALITY": "no equality constraints (checked)",
    "mjDSBL_CLAMPCTRL": "no control range (checked)",
}
_DISABLE_WHY = {
    "mjDSBL_CONSTRAINT": "switches off the constraint solver and with it MuJoCo's frictionloss cart friction",
    "mjDSBL_FRICTIONLOSS": "switches off MuJoCo's frictionloss cart friction",
    "mjDSBL_DAMPER": "switches off joint damping, the hinge friction mu_p",
    "mjDSBL_GRAVITY": "switches off gravity",
    "mjDSBL_ACTUATION": "switches off the motor: the controller's force never acts",
    "mjDSBL_WARMSTART": "changes how the constraint solver computes the frictionloss cart friction",
    "mjDSBL_REFSAFE": "changes the softness of the frictionloss cart friction",
    "mjDSBL_ISLAND": "changes how the constraint solver computes the frictionloss cart friction",
}
_INERT_ENABLE = {
    "mjENBL_ENERGY": "diagnostics only",
    "mjENBL_FWDINV": "diagnostics only",
    "mjENBL_INVDISCRETE": "inverse dynamics only",
    "mjENBL_OVERRIDE": "contacts only",
    "mjENBL_SPECULATIVE": "contacts only",
}
_ENABLE_WHY = {
    "mjENBL_SLEEP": "a body whose speed falls below sleep_tolerance stops being simulated",
    "mjENBL_DIAGEXACT": "changes how the constraint solver computes the frictionloss cart friction",
}
# Solver settings that shape the frictionloss cart friction (cart_friction="frictionloss");
# its behaviour was measured (analysis.crossval) with MuJoCo's defaults.
_SOLVER_OPTIONS = ("solver", "iterations", "tolerance", "ls_iterations", "ls_tolerance", "noslip_iterations")


@functools.cache
def _defaults() -> mujoco.MjModel:
    """One slide joint with MuJoCo's defaults everywhere: where the defaults above are read."""
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    xml = '<mujoco><worldbody><body><joint type="slide"/><geom size="0.1"/></body></worldbody></mujoco>'
    return mujoco.MjModel.from_xml_string(xml)


def _flag_name(prefix: str, member: str) -> str:
    """MJCF spelling of a flag: mjDSBL_DAMPER -> damper."""
    return member[len(prefix) :].lower()


def _check_flags(opt) -> list[str]:
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    problems = []
    for enum, prefix, flags, want, inert, why, word in (
        (
            mujoco.mjtDisableBit,
            "mjDSBL_",
            opt.disableflags,
            int(mujoco.mjtDisableBit.mjDSBL_CONTACT),
            _INERT_DISABLE,
            _DISABLE_WHY,
            "disable",
        ),
        (mujoco.mjtEnableBit, "mjENBL_", opt.enableflags, 0, _INERT_ENABLE, _ENABLE_WHY, "enable"),
    ):
        names = {int(v): k for k, v in enum.__members__.items() if not k.startswith("mjN")}
        diff = int(flags) ^ want
        for bit in (1 << i for i in range(int(diff).bit_length())):
            if not diff & bit:
                continue
            member = names.get(bit)
            if member in inert:
                continue
            if member is None:
                problems.append(f"option {word}flags has unknown bit {bit} set")
            elif want & bit:
                problems.append(f'contacts must be disabled (<flag {_flag_name(prefix, member)}="{word}"/>)')
            else:
                reason = why.get(member, "not part of the double-pole cart")
                problems.append(f'option flag {_flag_name(prefix, member)}="{word}": {reason}')
    return problems


def _check_options(model: mujoco.MjModel, params: CartPoleParams) -> list[str]:
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    opt = model.opt
    problems = []
    if not np.allclose(opt.gravity, [0, 0, -params.gravity], rtol=0, atol=1e-12):
        problems.append(f"gravity {_nums(opt.gravity)}, expected [0.0, 0.0, {_num(-params.gravity)}]")
    # A medium acts on every moving geom: drag and buoyancy (density), Stokes drag (viscosity),
    # and wind makes that drag push even a cart at rest.
    if opt.density != 0.0:
        problems.append(f"option density {_num(opt.density)}, expected 0 (fluid drag and buoyancy on the poles)")
    if opt.viscosity != 0.0:
        problems.append(f"option viscosity {_num(opt.viscosity)}, expected 0 (viscous drag on cart and poles)")
    if np.any(opt.wind != 0.0):
        problems.append(f"option wind {_nums(opt.wind)}, expected [0.0, 0.0, 0.0] (drag relative to moving air)")
    problems += _check_flags(opt)
    default = _defaults().opt
    for name in _SOLVER_OPTIONS:
        got, want = getattr(opt, name), getattr(default, name)
        if got != want:
            if name == "solver":
                got, want = _kind(mujoco.mjtSolver, got), _kind(mujoco.mjtSolver, want)
            problems.append(
                f"option {name} {got}, expected MuJoCo's default {want} (the constraint solver "
                "computes the frictionloss cart friction)"
            )
    return problems


def _check_joints(model: mujoco.MjModel, names: tuple, params: CartPoleParams) -> list[str]:
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    problems = []
    want_types = (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_HINGE)
    want_axes = ((1, 0, 0), (0, 1, 0), (0, 1, 0))
    want_damping = (0.0, params.hinge_friction, params.hinge_friction)
    want_frictionloss = (params.cart_friction, 0.0, 0.0)
    default = _defaults()
    for j in range(3):
        tag = f"joint {names[j]}"
        if model.jnt_type[j] != want_types[j]:
            problems.append(
                f"{tag}: type {_kind(mujoco.mjtJoint, model.jnt_type[j])}, "
                f"expected {_kind(mujoco.mjtJoint, want_types[j])}"
            )
        if not np.allclose(model.jnt_axis[j], want_axes[j], rtol=0, atol=1e-12):
            problems.append(f"{tag}: axis {_nums(model.jnt_axis[j])}, expected {_nums(want_axes[j])}")
        if not np.allclose(model.jnt_pos[j], 0.0, atol=1e-12):
            problems.append(f"{tag}: must sit at its body's origin; pos {_nums(model.jnt_pos[j])}")
        # qpos0 is the joint's ref: qpos = ref is the pose the MJCF draws, so a ref shifts
        # the state convention (theta = 0 would no longer be upright, x = 0 not the centre).
        if model.qpos0[j] != 0.0:
            problems.append(f"{tag}: ref {_num(model.qpos0[j])}, expected 0 (qpos would not be the state)")
        # A spring torque -k (q - springref) (plus high-order and plastic terms): not in the equations.
        if model.jnt_stiffness[j] != 0.0:
            problems.append(
                f"{tag}: stiffness {_num(model.jnt_stiffness[j])}, expected 0 (a spring the equations do not have)"
            )
        if np.any(model.jnt_stiffnesspoly[j] != 0.0):
            problems.append(
                f"{tag}: nonlinear stiffness (stiffness's 2nd and 3rd values) "
                f"{_nums(model.jnt_stiffnesspoly[j])}, expected none (a spring)"
            )
        if model.qpos_spring[j] != 0.0:
            problems.append(f"{tag}: springref {_num(model.qpos_spring[j])}, expected 0")
        if model.jnt_springyield[j] != 0.0 or model.jnt_plasticadr[j] != -1:
            problems.append(f"{tag}: springyield {_num(model.jnt_springyield[j])}, expected 0 (plastic spring)")
        if model.jnt_limited[j]:
            problems.append(f"{tag}: must not be limited (failure is the task's, not the model's)")
        # Clamps the total actuator force on the joint: the 10 N would be cut.
        if model.jnt_actfrclimited[j]:
            problems.append(f"{tag}: actuatorfrcrange must not be set (it clamps the motor's force)")
        # Armature adds rotor inertia to the dof's diagonal of the mass matrix.
        if model.dof_armature[j] != 0.0:
            problems.append(f"{tag}: armature {_num(model.dof_armature[j])}, expected 0 (extra inertia on the dof)")
        part = "cart" if j == 0 else f"pole{j} hinge"
        if not _close(float(model.dof_damping[j]), want_damping[j]):
            what = "(cart friction is Coulomb)" if j == 0 else "= mu_p (the viscous hinge friction)"
            problems.append(f"{part} damping {_num(model.dof_damping[j])}, expected {_num(want_damping[j])} {what}")
        if np.any(model.dof_dampingpoly[j] != 0.0):
            problems.append(
                f"{tag}: nonlinear damping (damping's 2nd and 3rd values) "
                f"{_nums(model.dof_dampingpoly[j])}, expected none"
            )
        if not _close(float(model.dof_frictionloss[j]), want_frictionloss[j]):
            what = "= mu_c (the cart friction)" if j == 0 else "(hinge friction is viscous)"
            problems.append(
                f"{part} frictionloss {_num(model.dof_frictionloss[j])}, expected {_num(want_frictionloss[j])} {what}"
            )
    # The softness of the cart's frictionloss constraint (cart_friction="frictionloss").
    for name in ("dof_solref", "dof_solimp"):
        got, want = getattr(model, name)[0], getattr(default, name)[0]
        if not np.array_equal(got, want):
            problems.append(
                f"joint {names[0]}: {name[4:]}friction {_nums(got)}, expected MuJoCo's default "
                f"{_nums(want)} (the softness of the frictionloss cart friction)"
            )
    return problems


def _check_bodies(model: mujoco.MjModel, params: CartPoleParams) -> list[str]:
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    problems = []
    cart, pole1, pole2 = (int(model.jnt_bodyid[j]) for j in range(3))
    if model.body_parentid[pole1] != cart or model.body_parentid[pole2] != cart:
        problems.append("both poles must be hinged directly on the cart (side by side, not stacked)")
    if model.body_parentid[cart] != 0:
        problems.append("the cart must be a child of the world body")
    # A rotated body frame rotates its joint axis and centre of mass with it, so theta = 0
    # would not be upright (or the slide not horizontal).
    for body, tag in ((cart, "cart"), (pole1, "pole1"), (pole2, "pole2")):
        if not np.allclose(np.abs(model.body_quat[body]), [1, 0, 0, 0], atol=1e-12):
            problems.append(f"{tag} body frame is rotated (quat {_nums(model.body_quat[body])}); it must not be")
    if not _close(float(model.body_mass[cart]), params.cart_mass):
        problems.append(f"cart mass {_num(model.body_mass[cart])}, expected {_num(params.cart_mass)}")
    total = params.cart_mass + sum(params.pole_masses)
    if not _close(float(model.body_subtreemass[cart]), total):
        problems.append(f"total moving mass {_num(model.body_subtreemass[cart])}, expected {_num(total)}")
    for i, body in enumerate((pole1, pole2)):
        tag = f"pole{i + 1}"
        m, l = params.pole_masses[i], params.pole_half_lengths[i]
        inertia = params.pole_inertia_about_com(i)
        if not _close(float(model.body_mass[body]), m):
            problems.append(f"{tag} mass {_num(model.body_mass[body])}, expected {_num(m)}")
        ipos = model.body_ipos[body]
        if not (abs(ipos[0]) < 1e-12 and abs(ipos[1]) < 1e-12 and _close(float(ipos[2]), l)):
            problems.append(
                f"{tag} centre of mass {_nums(ipos)}, expected [0.0, 0.0, {_num(l)}] (half-length above the hinge)"
            )
        if not np.allclose(np.abs(model.body_iquat[body]), [1, 0, 0, 0], atol=1e-12):
            problems.append(f"{tag} inertia frame is rotated ({_nums(model.body_iquat[body])}); write diaginertia")
        for ax in (0, 1):
            if not _close(float(model.body_inertia[body][ax]), inertia):
                problems.append(
                    f"{tag} inertia about {'xy'[ax]} {_num(model.body_inertia[body][ax])}, "
                    f"expected m(2l)^2/12 = {_num(inertia)}"
                )
    # Any other body in the cart's tree adds its mass and inertia to the cart or a pole (a
    # geom's mass counts through its body); bodies in other trees cannot act (see above).
    ours = {0, cart, pole1, pole2}
    for b in range(model.nbody):
        if b in ours or model.body_rootid[b] != model.body_rootid[cart]:
            continue
        if model.body_mass[b] != 0.0 or np.any(model.body_inertia[b] != 0.0):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}"
            problems.append(
                f"body {name} moves with the cart and has mass {_num(model.body_mass[b])}, inertia "
                f"{_nums(model.body_inertia[b])}; only the cart and the poles may carry mass"
            )
    # gravcomp: an upward force of gravcomp x the body's weight (an antigravity the equations lack).
    for b in np.flatnonzero(model.body_gravcomp != 0.0):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(b)) or f"#{b}"
        problems.append(f"body {name}: gravcomp {_num(model.body_gravcomp[b])}, expected 0 (gravity compensation)")
    return problems


def _check_actuator(model: mujoco.MjModel) -> list[str]:
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    if model.nu != 1 or model.actuator_trntype[0] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_trnid[0, 0] != 0:
        return ["expected exactly one actuator, a motor on the slider joint"]
    problems = []
    tag = "actuator"
    # ctrl must be the force in N, applied at once: gear 1, fixed gain 1, no bias, no
    # activation dynamics (a filter or integrator between ctrl and force), no delay.
    if model.actuator_gear[0, 0] != 1.0:
        problems.append(f"{tag}: gear {_num(model.actuator_gear[0, 0])}, expected 1.0 (ctrl = force in N)")
    if model.actuator_gaintype[0] != mujoco.mjtGain.mjGAIN_FIXED or model.actuator_gainprm[0, 0] != 1.0:
        problems.append(
            f"{tag}: gain must be fixed at 1.0 (a motor); got gaintype "
            f"{_kind(mujoco.mjtGain, model.actuator_gaintype[0])}, "
            f"gainprm[0] {_num(model.actuator_gainprm[0, 0])}"
        )
    if model.actuator_biastype[0] != mujoco.mjtBias.mjBIAS_NONE:
        kind = _kind(mujoco.mjtBias, model.actuator_biastype[0])
        problems.append(f"{tag}: biastype {kind}, expected none (a motor has no bias force)")
    if model.actuator_dyntype[0] != mujoco.mjtDyn.mjDYN_NONE or model.na != 0:
        problems.append(
            f"{tag}: dyntype {_kind(mujoco.mjtDyn, model.actuator_dyntype[0])}, expected none "
            "(activation dynamics would filter the force)"
        )
    if model.actuator_delay[0] != 0.0 or model.nhistory != 0:
        problems.append(f"{tag}: delay {_num(model.actuator_delay[0])}, expected 0 (the force acts when decided)")
    if model.actuator_ctrllimited[0]:
        problems.append(f"{tag}: ctrlrange must not be set (it clamps ctrl, the force in N)")
    if model.actuator_forcelimited[0]:
        problems.append(f"{tag}: forcerange must not be set (it clamps the force)")
    # Actuator damping and armature are added to the slider joint's own.
    if model.actuator_damping[0] != 0.0 or np.any(model.actuator_dampingpoly[0] != 0.0):
        coeffs = _nums([model.actuator_damping[0], *model.actuator_dampingpoly[0]])
        problems.append(f"{tag}: damping {coeffs}, expected 0 (a viscous force on the cart)")
    if model.actuator_armature[0] != 0.0:
        problems.append(f"{tag}: armature {_num(model.actuator_armature[0])}, expected 0 (extra inertia on the cart)")
    if model.actuator_plugin[0] != -1:
        problems.append(f"{tag}: must not be a plugin")
    if (int(model.opt.disableactuator) >> int(model.actuator_group[0])) & 1:
        problems.append(f"{tag}: its group {int(model.actuator_group[0])} is disabled (option actuatorgroupdisable)")
    return problems


def check_model(model: mujoco.MjModel, params: CartPoleParams = PHYSICS) -> list[str]:
    """List every way the model differs from the double-pole cart of ``params``.

    Covers what the MJCF writes (masses, inertias, frictions, gravity) and every other MuJoCo
    feature that could act on the three dofs (see the notes above ``_INERT_DISABLE``).
    """
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    if (model.nq, model.nv, model.njnt) != (3, 3, 3):
        return [
            f"expected 3 joints (slider, hinge1, hinge2) with nq = nv = 3; got njnt={model.njnt}, "
            f"nq={model.nq}, nv={model.nv}"
        ]
    problems: list[str] = []
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(3))
    if names != JOINT_NAMES:
        problems.append(f"joints must be {JOINT_NAMES} in this order; got {names}")
    # Elements that add forces or constraints on the dofs: equality constraints (they couple
    # or pin joints), tendons (springs, damping, friction, limits), flexes, plugins (passive forces).
    for count, what in (
        ("neq", "equality constraints"),
        ("ntendon", "tendons"),
        ("nflex", "flexes"),
        ("nplugin", "plugins"),
    ):
        if getattr(model, count):
            problems.append(f"the model has {getattr(model, count)} {what}; the double-pole cart has none")
    problems += _check_joints(model, names, params)
    problems += _check_bodies(model, params)
    problems += _check_actuator(model)
    problems += _check_options(model, params)
    return problems


def load_model(path: str | Path | None = None, params: CartPoleParams = PHYSICS) -> mujoco.MjModel:
    """Load the MJCF model (default: the packaged one) and check it; raise ModelError naming every problem."""
    import mujoco  # here, not at the top: an analytic run never loads MuJoCo

    path = packaged_model_path() if path is None else Path(path)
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
