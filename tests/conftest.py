"""Shared fixtures: backends built once per session (numba compiles on first use)."""

import pytest

from cgpann.physics import make_backend


@pytest.fixture(scope="session")
def analytic():
    return make_backend("analytic")


@pytest.fixture(scope="session")
def mujoco_backend():
    return make_backend("mujoco")
