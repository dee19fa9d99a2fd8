"""What to record next to every result: package versions, platform and git commit."""

from __future__ import annotations

import functools
import importlib.metadata
import platform
import subprocess
from pathlib import Path

PACKAGES = ("cgpann", "numpy", "numba", "mujoco", "rerun-sdk", "matplotlib")
# the optional packages a method's runs depend on: recorded always (None when absent) ...
METHOD_PACKAGES = ("cma", "neat-python")
# ... and, only when installed, those of the PPO row and the Gymnasium environments
OPTIONAL_PACKAGES = ("gymnasium", "stable-baselines3", "torch")


def _git(root: Path, *args: str) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None


def _checkout_of(root: Path) -> Path | None:
    """root if it is the top level of a git checkout that tracks root/cgpann/__init__.py, else None."""
    root = root.resolve()
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or top.returncode != 0 or Path(top.stdout.strip()).resolve() != root:
        return None
    tracked = _git(root, "ls-files", "--error-unmatch", "cgpann/__init__.py")
    return root if tracked is not None and tracked.returncode == 0 else None


@functools.cache
def source_checkout() -> Path | None:
    """The git checkout the imported cgpann comes from, or None (installed package, no git, not tracked).

    A package installed into a virtual environment that happens to lie inside some git
    repository is not that repository's code: the checkout must be the top level of
    the repository and track cgpann/__init__.py.
    """
    return _checkout_of(Path(__file__).resolve().parents[1])


def git_commit() -> str | None:
    """The commit of the source checkout, or None when the code does not come from one."""
    root = source_checkout()
    res = None if root is None else _git(root, "rev-parse", "HEAD")
    if res is None or res.returncode != 0:
        return None
    return res.stdout.strip() or None


def modified_since_commit() -> bool | None:
    """Whether git sees the package's files (cgpann/, models/) changed since the commit; None when unknown."""
    root = source_checkout()
    res = None if root is None else _git(root, "status", "--porcelain", "--", "cgpann", "models")
    if res is None or res.returncode != 0:
        return None
    return bool(res.stdout.strip())


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


# numpy's wheels ship OpenBLAS as scipy-openblas (64-bit ints, prefixed symbols); other builds use the plain names
_CORENAME_SYMBOLS = (
    "scipy_openblas_get_corename64_",
    "scipy_openblas_get_corename",
    "openblas_get_corename64_",
    "openblas_get_corename",
)


@functools.cache
def openblas_core() -> str | None:
    """The kernel OpenBLAS picked for this CPU (e.g. 'Haswell', 'SkylakeX'), or None when unknown.

    numpy's linear algebra (pycma's eigendecomposition) rounds differently per kernel, and a
    CMA-ES run diverges from the same seed once round-off changes a ranking: the kernel is
    part of what fixes such a run. Read from the OpenBLAS library numpy loaded (Linux).
    """
    import ctypes

    import numpy  # noqa: F401  (loads its OpenBLAS)

    try:
        with open("/proc/self/maps") as f:
            libs = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and ".so" in line})
    except OSError:
        return None
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for symbol in _CORENAME_SYMBOLS:
            fn = getattr(lib, symbol, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                name = fn()
                return name.decode() if name else None
    return None


def versions() -> dict:
    """Python, platform, the key and method packages' versions, OpenBLAS's kernel and the git commit (None if unknown)."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in (*PACKAGES, *METHOD_PACKAGES):
        out[name] = _version(name)
    for name in OPTIONAL_PACKAGES:
        if (v := _version(name)) is not None:
            out[name] = v
    out["openblas_core"] = openblas_core()
    out["git_commit"] = git_commit()
    return out
