"""What to record next to every result: package versions, platform and git commit."""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
from pathlib import Path

PACKAGES = ("cgpann", "numpy", "numba", "mujoco", "rerun-sdk", "matplotlib")


def versions() -> dict:
    """Python, platform, the key packages' versions and the git commit of the source tree."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    try:
        root = Path(__file__).resolve().parents[1]
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=5, check=False).stdout.strip()  # fmt: skip
        out["git_commit"] = commit or None
    except (OSError, subprocess.SubprocessError):
        out["git_commit"] = None
    return out
