"""A copied or unpickled backend simulates exactly what the original does (issue 24, item 3).

The MuJoCo backend's Coulomb cart friction acts only on mjData registered for the passive
callback; a copy that shared or duplicated the data without registering it simulated
without cart friction. Every copy must give the original's trajectory bit for bit, and a
trajectory that differs from one without cart friction (so the check can fail).
"""

import copy
import pickle

import numpy as np
import pytest

from cgpann.physics import make_backend
from cgpann.task import make_task

FORCES = np.tile([10.0, -10.0, -10.0, 10.0, 10.0], 40)  # 200 decisions, the cart moving both ways
START = np.array([0.1, 0.3, 0.02, -0.1, -0.03, 0.2])


def _copies(sim):
    yield "deepcopy", copy.deepcopy(sim)
    yield "copy", copy.copy(sim)
    yield "pickle", pickle.loads(pickle.dumps(sim))


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("friction", ["coulomb", "frictionloss"])
def test_a_copy_simulates_what_the_original_does(backend, friction):
    if backend == "analytic" and friction == "frictionloss":
        pytest.skip("frictionloss is MuJoCo's own friction")
    sim = make_backend(backend, task=make_task(cart_friction=friction))
    want = sim.rollout(START, FORCES)
    off = make_backend(backend, task=make_task(cart_friction="off")).rollout(START, FORCES)
    assert np.abs(want - off).max() > 1e-4  # friction matters here, so a copy without it is caught
    for how, other in _copies(sim):
        got = other.rollout(START, FORCES)
        assert np.array_equal(got, want), how
        assert other.task == sim.task and other.describe() == sim.describe(), how
    assert np.array_equal(sim.rollout(START, FORCES), want)  # the original is untouched by its copies


def test_a_copy_outlives_its_original():
    """The copy has its own registered data: dropping the original does not unregister it."""
    sim = make_backend("mujoco", task=make_task(cart_friction="coulomb"))
    want = sim.rollout(START, FORCES)
    other = pickle.loads(pickle.dumps(sim))
    del sim
    import gc

    gc.collect()
    assert np.array_equal(other.rollout(START, FORCES), want)
