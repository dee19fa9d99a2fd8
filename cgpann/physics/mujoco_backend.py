"""The MuJoCo backend: the MJCF model stepped by MuJoCo, controller loops compiled.

The closed loop runs in numba and calls MuJoCo's C ``mj_step`` directly (ctypes,
no GIL, no Python per step), so a decision costs what MuJoCo costs plus the network.
"""

from __future__ import annotations

import ctypes
import glob
import os
import weakref
from pathlib import Path

import mujoco
import numba
import numpy as np
from llvmlite import binding as llvm
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from cgpann.fitness import jiggle, window_sum
from cgpann.network import failed, network_buffer, network_force
from cgpann.params import PHYSICS, CartPoleParams
from cgpann.physics.base import Backend, Kernels, PhysicsError
from cgpann.physics.kernels import MujocoLib, MujocoPhys, register_damping_episode, register_episode
from cgpann.physics.model import load_model, model_identity, packaged_model_path
from cgpann.task import PAPER, Task

INTEGRATORS = ("rk4", "semi-implicit")
# coulomb (default): the paper's Coulomb force -mu_c sgn(x_dot), mu_c read from the
#   model's frictionloss, added to qfrc_passive by a compiled MuJoCo passive callback,
#   so it is re-evaluated at every RK4 stage exactly as the equations are (MuJoCo's
#   frictionloss constraint is switched off);
# frictionloss: MuJoCo's own soft dry friction from the model, which equals Coulomb while
#   |x_dot| > ~0.2 m/s but differs by up to 2 mu_c below that and acts as static
#   friction at rest (measured in analysis/crossval);
# off: no cart friction.
CART_FRICTION_MODES = ("frictionloss", "coulomb", "off")


def _load_libmujoco() -> ctypes.CDLL:
    """The libmujoco the Python bindings already use, for direct calls from compiled code."""
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not found:
        raise ImportError(f"cannot find libmujoco.so beside the mujoco package ({mujoco.__file__})")
    return ctypes.CDLL(found[0])


def _address(lib: ctypes.CDLL, name: str) -> int:
    return int(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value)


_lib = _load_libmujoco()
# Passed to the kernels as arguments (not read as globals), so the compiled kernels hold no
# address of this process and numba caches them on disk.
LIB = MujocoLib(
    *(_address(_lib, n) for n in ("mj_step", "mj_forward", "mj_resetData", "mj_checkPos", "mj_checkVel", "mj_checkAcc"))
)


# --- Exact Coulomb cart friction through mjcb_passive -----------------------------------
# MuJoCo's passive callback is process-global, so it only acts on the mjData registered
# here: each row holds (mjData address, qvel address, qfrc_passive address, mu_c bits).
# A backend registers its data on creation and a finalizer clears the row when the
# backend is collected, so a recycled address is never mistaken for ours.
_REGISTRY_SIZE = 256
_REGISTRY = np.zeros((_REGISTRY_SIZE, 4), dtype=np.int64)
# The callback finds the registry through a symbol of this process, resolved when its code is
# loaded, so the compiled callback holds no address and numba caches it on disk.
_REGISTRY_SYMBOL = "cgpann_coulomb_registry"
llvm.add_symbol(_REGISTRY_SYMBOL, _REGISTRY.ctypes.data)


@intrinsic
def _registry_address(typingctx):
    """The address of _REGISTRY in this process (the symbol registered above)."""

    def codegen(context, builder, signature, args):
        g = builder.module.globals.get(_REGISTRY_SYMBOL)
        if g is None:
            g = ir.GlobalVariable(builder.module, ir.IntType(8), name=_REGISTRY_SYMBOL)
            g.linkage = "external"
        return builder.ptrtoint(g, ir.IntType(64))

    return types.int64(), codegen


def _pointer_cast(element: types.Type):
    """A numba intrinsic turning an int64 address into a pointer to ``element``."""
    pointer = types.CPointer(element)

    @intrinsic
    def cast(typingctx, addr):
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(pointer))

        return pointer(types.int64), codegen

    return cast


_f64_pointer = _pointer_cast(types.float64)
_i64_pointer = _pointer_cast(types.int64)


@intrinsic
def _address_of(typingctx, ptr):
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], context.get_value_type(types.int64))

    return sig, codegen


@numba.cfunc(types.void(types.voidptr, types.voidptr), nopython=True, cache=True)
def _coulomb_passive(m, d):
    """mjcb_passive: qfrc_passive[0] -= mu_c sgn(qvel[0]) for registered mjData only."""
    registry = _registry_address()
    rows = numba.carray(_i64_pointer(registry), (_REGISTRY_SIZE, 4))
    mus = numba.carray(_f64_pointer(registry), (_REGISTRY_SIZE, 4))
    addr = _address_of(d)
    for i in range(_REGISTRY_SIZE):
        if rows[i, 0] == addr:
            v = numba.carray(_f64_pointer(rows[i, 1]), (1,))[0]
            frc = numba.carray(_f64_pointer(rows[i, 2]), (1,))
            if v > 0.0:
                frc[0] -= mus[i, 3]
            elif v < 0.0:
                frc[0] += mus[i, 3]
            return


def _install_coulomb_callback() -> None:
    current = mujoco.get_mjcb_passive()
    if current is None:
        mujoco.set_mjcb_passive(_coulomb_passive.ctypes)
    elif current is not _coulomb_passive.ctypes:
        raise PhysicsError(
            "cart_friction='coulomb' needs MuJoCo's passive callback (mjcb_passive), but another one is "
            "installed in this process; remove it or use cart_friction='frictionloss'"
        )


def _register_coulomb(data: mujoco.MjData, mu_c: float) -> int:
    free = np.flatnonzero(_REGISTRY[:, 0] == 0)
    if len(free) == 0:
        raise PhysicsError(f"more than {_REGISTRY_SIZE} live MuJoCo backends with Coulomb friction in one process")
    row = int(free[0])
    _REGISTRY[row, 1] = data.qvel.ctypes.data
    _REGISTRY[row, 2] = data.qfrc_passive.ctypes.data
    _REGISTRY[row, 3] = np.float64(mu_c).view(np.int64)
    _REGISTRY[row, 0] = data._address  # last: the row goes live only once complete
    return row


def _unregister_coulomb(row: int) -> None:
    _REGISTRY[row, :] = 0


# --- MuJoCo's warnings ---------------------------------------------------------------------
# A bad number (a value beyond 1e10, inf or NaN in qpos, qvel or qacc: an instability) makes
# MuJoCo print a warning, count it in mjData.warning[i].number and reset the state to qpos0
# at rest, after which the cart would "balance" for ever; a bad ctrl is replaced by 0 N.
# The kernels read those counters (a live int32 view of mjData, ``warn``) after every
# decision: mj_resetData at the start of each episode zeroes them, so any count is a warning
# of this episode. A closed-loop episode ends there as a failure; rollout, accelerations
# and trajectory raise PhysicsError.


# What MuJoCo does after each warning (so why the run cannot be trusted from there).
_WARNING_CONSEQUENCE = {
    "mjWARN_BADQPOS": "MuJoCo then resets the state to rest",
    "mjWARN_BADQVEL": "MuJoCo then resets the state to rest",
    "mjWARN_BADQACC": "MuJoCo then resets the state to rest",
    "mjWARN_BADCTRL": "MuJoCo then applies no force",
}


def _warning_error(data: mujoco.MjData, where: str) -> PhysicsError:
    """PhysicsError naming the MuJoCo warnings counted in data (after a kernel stopped on one)."""
    texts = []
    for i in range(len(data.warning)):
        if data.warning[i].number:
            name = mujoco.mjtWarning(i).name
            text = mujoco.mju_warningText(i, int(data.warning[i].lastinfo)).rstrip(".")
            texts.append(f"{name}: {text}; {_WARNING_CONSEQUENCE.get(name, 'the result is not to be trusted')}")
    return PhysicsError(f"MuJoCo warned {where}: {'; '.join(texts)}")


@intrinsic
def _call(typingctx, fn, m, d):
    """Call the C function at address fn with (mjModel*, mjData*): mj_step and its kin (no GIL, no Python)."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, inline="always")
def _warned(warn):
    """True when MuJoCo has raised any warning since the last reset."""
    for i in range(warn.shape[0]):
        if warn[i] != 0:
            return True
    return False


@numba.njit(cache=True, inline="always")
def _set_state(phys, s):
    _call(phys.lib.reset, phys.model, phys.data)
    qpos, qvel = phys.qpos, phys.qvel
    qpos[0], qvel[0], qpos[1], qvel[1], qpos[2], qvel[2] = s[0], s[1], s[2], s[3], s[4], s[5]


@numba.njit(cache=True, inline="always")
def _get_state(phys, s):
    qpos, qvel = phys.qpos, phys.qvel
    s[0], s[1], s[2], s[3], s[4], s[5] = qpos[0], qvel[0], qpos[1], qvel[1], qpos[2], qvel[2]


@numba.njit(cache=True, inline="always")
def _hold(phys, force):
    """Hold force for one decision; True if MuJoCo warned (the state is then not to be trusted)."""
    phys.ctrl[0] = force
    for _ in range(phys.substeps):
        _call(phys.lib.step, phys.model, phys.data)
    return _warned(phys.warnings)


@numba.njit(cache=True, nogil=True)
def accelerations(phys, states, forces, out):
    """qacc at each state into out; returns the index of the first state MuJoCo warned on, or -1."""
    m, d, lib = phys.model, phys.data, phys.lib
    qacc = phys.qacc
    for i in range(states.shape[0]):
        _set_state(phys, states[i])
        phys.ctrl[0] = forces[i]
        _call(lib.check_pos, m, d)  # the checks mj_step makes around mj_forward (mj_forward makes none)
        _call(lib.check_vel, m, d)
        _call(lib.forward, m, d)
        _call(lib.check_acc, m, d)
        if _warned(phys.warnings):
            return i
        out[i, 0], out[i, 1], out[i, 2] = qacc[0], qacc[1], qacc[2]
    return -1


@numba.njit(cache=True, nogil=True)
def rollout(phys, s0, forces, out):
    """Open loop into out; returns the first decision MuJoCo warned on, or -1."""
    _set_state(phys, s0)
    out[0] = s0
    for t in range(forces.shape[0]):
        if _hold(phys, forces[t]):
            return t
        _get_state(phys, out[t + 1])
    return -1


@numba.njit(cache=True, nogil=True)
def decision(phys, ctrl, state, force, out, restart):
    """One decision from state; the data is reset to state at a restart or if it holds another state.

    A decision MuJoCo warns on fails (as in episode) and leaves out NaN: MuJoCo has reset the state.
    """
    qpos, qvel = phys.qpos, phys.qvel
    same = (
        qpos[0] == state[0]
        and qvel[0] == state[1]
        and qpos[1] == state[2]
        and qvel[1] == state[3]
        and qpos[2] == state[4]
        and qvel[2] == state[5]
    )
    if restart or not same:
        _set_state(phys, state)
    if _hold(phys, force):
        out[:] = np.nan
        return True
    _get_state(phys, out)
    return failed(out, ctrl)


@numba.njit(cache=True, nogil=True)
def episode(phys, ctrl, net, start, max_steps):
    """Decisions survived from one start under the network (0 if the start already fails).

    A decision on which MuJoCo warns (a bad number: it would reset the state) fails the episode.
    """
    buf = network_buffer(ctrl, net)
    s = start.copy()
    _set_state(phys, s)
    if failed(s, ctrl):
        return 0
    t = 0
    while t < max_steps:
        f = network_force(s, buf, net, ctrl)
        if _hold(phys, f):
            break
        _get_state(phys, s)
        if failed(s, ctrl):
            break
        t += 1
    return t


register_episode(MujocoPhys, episode)


@numba.njit(cache=True, nogil=True)
def damping_episode(phys, ctrl, net, start, max_steps, window):
    """(decisions balanced, jiggle summed over the last ``window`` of them, oldest first): cgpann.fitness.

    A decision on which MuJoCo warns fails, as in episode.
    """
    buf = network_buffer(ctrl, net)
    ring = np.zeros(window)
    s = start.copy()
    _set_state(phys, s)
    if failed(s, ctrl):
        return 0, 0.0
    t = 0
    while t < max_steps:
        f = network_force(s, buf, net, ctrl)
        if _hold(phys, f):
            break
        _get_state(phys, s)
        if failed(s, ctrl):
            break
        ring[t % window] = jiggle(s)
        t += 1
    return t, window_sum(ring, t, window)


register_damping_episode(MujocoPhys, damping_episode)


@numba.njit(cache=True, nogil=True)
def trajectory(phys, ctrl, net, start, max_steps, states, forces):
    """Closed loop into states/forces; returns the decisions run, or -(t + 1) if MuJoCo warned on decision t."""
    buf = network_buffer(ctrl, net)
    _set_state(phys, start)
    states[0] = start
    if failed(start, ctrl):
        return 0
    t = 0
    while t < max_steps:
        f = network_force(states[t], buf, net, ctrl)
        forces[t] = f
        if _hold(phys, f):
            return -(t + 1)
        t += 1
        _get_state(phys, states[t])
        if failed(states[t], ctrl):
            break
    return t


class MujocoBackend(Backend):
    """The MJCF model stepped by MuJoCo with RK4 or semi-implicit Euler (eulerdamp off).

    A copy or an unpickled backend (``copy.deepcopy``, ``pickle``, a vector env's worker)
    is built afresh from the same arguments, so it has its own mjData registered for the
    Coulomb callback and simulates exactly what the original does.
    """

    name = "mujoco"
    integrators = INTEGRATORS
    cart_friction_modes = CART_FRICTION_MODES
    kernels = Kernels(episode, decision, trajectory, rollout, accelerations)

    def __init__(
        self,
        integrator: str = "rk4",
        substeps: int | None = None,
        task: Task = PAPER,
        model: str | Path | None = None,
        params: CartPoleParams = PHYSICS,
    ) -> None:
        if integrator == "euler":
            raise PhysicsError(
                "the mujoco backend has no explicit Euler (MuJoCo's Euler is semi-implicit); "
                "use integrator='semi-implicit' or 'rk4', or the analytic backend for the paper's Euler"
            )
        if task.equations == "printed-2":
            raise PhysicsError(
                "equations='printed-2' (only equation (2) as printed) is not a rigid-body system, so the MJCF model "
                "cannot express it; use the analytic backend, or equations='printed' (a reversed gravity)"
            )
        self._configure(integrator, substeps, task)
        self._arguments = (integrator, substeps, task, model, params)
        self.params = params
        self.model_path = packaged_model_path() if model is None else Path(model)
        self.model = load_model(self.model_path, params)
        self.model_id = model_identity(self.model_path)  # portable name and SHA-256, for result files
        m = self.model
        m.opt.timestep = self.step_size
        if task.equations == "printed":  # (2) and (4) as printed with g = +9.8: gravity reversed
            m.opt.gravity[2] = -m.opt.gravity[2]
        if integrator == "rk4":
            m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        else:
            m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        cart_friction = task.cart_friction
        self.mu_c = float(m.dof_frictionloss[0]) if cart_friction == "coulomb" else 0.0
        if cart_friction != "frictionloss":
            m.dof_frictionloss[0] = 0.0
        self.data = mujoco.MjData(m)
        if cart_friction == "coulomb":
            _install_coulomb_callback()
            weakref.finalize(self, _unregister_coulomb, _register_coulomb(self.data, self.mu_c))

    def __reduce__(self) -> tuple:
        """Copies and pickles rebuild the backend from its arguments (its own mjData, registered for friction)."""
        return (type(self), self._arguments)

    def physics(self) -> MujocoPhys:
        """The compiled kernels' physics arguments: the model and data and live views of the data."""
        if self.cart_friction == "coulomb":
            _install_coulomb_callback()  # re-check: someone may have replaced or removed it
        d = self.data
        return MujocoPhys(
            self.model._address, d._address, d.qpos, d.qvel, d.qacc, d.ctrl, d.warning.number, self.substeps, LIB
        )

    def warning_error(self, where: str) -> PhysicsError:
        """PhysicsError naming the MuJoCo warnings counted in the data (after a kernel stopped on one)."""
        return _warning_error(self.data, where)

    def describe(self) -> dict:
        """The backend's configuration, with the model's portable name and SHA-256 and the MuJoCo version."""
        return {**super().describe(), **self.model_id, "mujoco": mujoco.__version__}
