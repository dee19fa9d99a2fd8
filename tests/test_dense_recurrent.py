"""CMA-ES and CoSyNE with the fully recurrent network (cgpann.methods.dense, ``--recurrent``).

The rule checked is the network's definition, computed here by hand from the weight
vector alone: N = hidden + 1 tanh neurons, the last one the output, and
``y_j[t] = tanh(sum_i W[j, i] in_i[t] + sum_m W[j, n_in + m] y_m[t-1])`` with ``y[-1] = 0``
(W = the weight vector as N rows of n_inputs + N), force ``10 clip(y_out, -1, 1)`` on the
canonical task. The reference controller and the compiled closed loops of both backends
must give exactly these forces over whole episodes, the state cleared at every start.
"""

import importlib.util
import json
import math

import numpy as np
import pytest

from cgpann import evolve
from cgpann.champion import NetworkChampion, load_champion
from cgpann.methods import make_config
from cgpann.methods.cmaes import CMAESConfig
from cgpann.methods.cosyne import CoSyNE, CoSyNEConfig
from cgpann.methods.dense import RECURRENT_HIDDEN, WeightVector, dense_network, n_weights
from cgpann.network import ReferenceController, reference_episode
from cgpann.physics import make_backend
from cgpann.starts import gruau_starts
from cgpann.task import make_task

BACKENDS = ("analytic", "mujoco")
NV = make_task("canonical-nv")  # inputs x/4.8, theta1/0.52, theta2/0.52, 0.5; force 10 clip(u, -1, 1)
FAR = NV.replace(angle_limit=None, track_limit=1000.0)  # long episodes, where any difference would grow
HAS_CMA = importlib.util.find_spec("cma") is not None


def _hand_forces(w: np.ndarray, hidden: int, states: np.ndarray) -> list[float]:
    """The forces of the fully recurrent network from its weight vector, by the formula of the module docstring."""
    n_in, n = 4, hidden + 1
    rows = [[float(v) for v in w[j * (n_in + n) : (j + 1) * (n_in + n)]] for j in range(n)]
    y = [0.0] * n  # the previous decision's values: 0 at the episode start
    forces = []
    for s in states:
        obs = [float(s[0]) * (1 / 4.8), float(s[2]) * (1 / 0.52), float(s[4]) * (1 / 0.52), 0.5]
        new = []
        for j in range(n):
            z = 0.0
            for i in range(n_in):
                z += rows[j][i] * obs[i]
            for m in range(n):
                z += rows[j][n_in + m] * y[m]
            new.append(math.tanh(z))
        y = new
        forces.append(10.0 * min(1.0, max(-1.0, y[hidden])))
    return forces


def test_weights_count_and_layout():
    assert n_weights(4, 3, recurrent=True) == 4 * (4 + 4) == 32
    assert n_weights(4, 0, recurrent=True) == 5  # one self-recurrent neuron
    assert n_weights(4, 3) == 15  # the feedforward 4-3-1 is unchanged
    net = dense_network(np.arange(32.0), 4, 3, recurrent=True)
    assert net.recurrent and net.n_nodes == 4 and net.outputs.tolist() == [4 + 3]
    # neuron 2 reads the 4 inputs, then neurons 0..3 at the previous decision (slots 8..11)
    assert net.sources[2].tolist() == [0, 1, 2, 3, 8, 9, 10, 11]
    assert net.weights[2].tolist() == list(np.arange(16.0, 24.0))
    with pytest.raises(ValueError, match="expected 32 weights"):
        dense_network(np.zeros(15), 4, 3, recurrent=True)


def test_a_single_neuron_by_hand():
    """hidden=0: u[t] = tanh(w . in[t] + v u[t-1]); two decisions worked out on paper."""
    w = np.array([2.0, -1.0, 0.5, 0.4, 0.8])
    ref = ReferenceController(dense_network(w, 4, 0, recurrent=True), NV)
    s0 = np.array([0.48, 0.0, 0.052, 0.0, 0.0, 0.0])  # in = 0.1, 0.1, 0, 0.5
    s1 = np.zeros(6)  # in = 0, 0, 0, 0.5
    u0 = math.tanh(2.0 * 0.1 - 1.0 * 0.1 + 0.4 * 0.5)  # tanh(0.3), nothing remembered yet
    u1 = math.tanh(0.4 * 0.5 + 0.8 * u0)  # the same input as a fresh start gives tanh(0.2) ...
    assert ref.force(s0) == pytest.approx(10 * u0, abs=1e-15)
    assert ref.force(s1) == pytest.approx(10 * u1, abs=1e-15)
    ref.reset()
    assert ref.force(s1) == pytest.approx(10 * math.tanh(0.2), abs=1e-15)  # ... once the state is cleared


@pytest.mark.parametrize("backend", BACKENDS)
def test_compiled_and_reference_episodes_equal_the_hand_recurrence(backend):
    rng = np.random.default_rng(22)
    for task, steps in ((NV, 1000), (FAR, 400)):
        sim = make_backend(backend, task=task)
        starts = np.vstack([[[0.0, 0, 0.07, 0, 0, 0]], gruau_starts()[rng.choice(625, 3, replace=False)]])
        longest = 0
        for hidden in (0, 1, 3):
            w = rng.uniform(-2.0, 2.0, n_weights(4, hidden, recurrent=True))
            net = WeightVector(w, 4, hidden, recurrent=True).network()
            states, forces = sim.trajectory(net, starts[0], steps)
            hand = _hand_forces(w, hidden, states[: len(forces)])
            assert forces.tolist() == hand
            ref = ReferenceController(net, task)
            assert [ref.force(s) for s in states[: len(forces)]] == hand
            # the memory matters: the same weights without the recurrent ones give other forces
            w0 = w.reshape(hidden + 1, -1).copy()
            w0[:, 4:] = 0.0
            assert _hand_forces(w0.ravel(), hidden, states[: len(forces)]) != hand
            # several starts in one call: the state is cleared before each
            got = sim.evaluate(net, starts, steps)
            assert got.tolist() == [reference_episode(sim, net, s, steps) for s in starts]
            longest = max(longest, len(forces))
        assert longest >= (steps if task is FAR else 5)


def test_options_defaults_and_records():
    assert CMAESConfig().recurrent is False and CoSyNEConfig().recurrent is False  # committed runs reproduce
    for name in ("cma-es", "cosyne"):
        c = make_config(name, task=NV, recurrent=True)
        assert c.recurrent is True and c.hidden == RECURRENT_HIDDEN == 3
        assert make_config(name, task=NV, recurrent=True, hidden=1).hidden == 1
        assert make_config(name, task=NV, hidden=2).hidden == 2 and not make_config(name, task=NV).recurrent
        cls = type(c)
        assert cls.from_dict(c.as_dict()) == c and c.as_dict()["recurrent"] is True
        old = c.as_dict()
        del old["recurrent"]  # a run file from before the option
        assert cls.from_dict(old).recurrent is False
        with pytest.raises(ValueError, match=f"{name} recurrent must be true or false"):
            cls(task=NV, recurrent="yes")
        with pytest.raises(ValueError, match=f"{name} hidden must be an integer >= 0"):
            cls(task=NV, recurrent=True, hidden=-1)
    # the command line: --recurrent and its off form; neither leaves the method's default
    for flags, want in ((["--recurrent"], True), (["--no-recurrent"], False), ([], None)):
        args = evolve.build_parser().parse_args(["--method", "cosyne", *flags])
        assert getattr(args, "recurrent", None) is want
    c = make_config("cosyne", task=NV, recurrent=False)
    assert c.recurrent is False and c.hidden == CoSyNEConfig().hidden
    opt = CoSyNE(4, 3, np.random.default_rng(0), pop_size=8, recurrent=True)
    cands = opt.ask()
    assert opt.P.shape == (8, 32) and all(c.network().recurrent for c in cands)
    opt.tell(np.arange(8.0))
    assert opt.P.shape == (8, 32)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "method", ["cosyne", pytest.param("cma-es", marks=pytest.mark.skipif(not HAS_CMA, reason="cma"))]
)
def test_evolve_recurrent_end_to_end_and_reload(tmp_path, backend, method):
    out = tmp_path / "run"
    args = ["--task", "canonical-nv", "--method", method, "--recurrent", "--backend", backend, "--runs", "1"]
    if method == "cosyne" and backend == "analytic":  # the evolve recording holds the champion's memory too
        args += ["--rerun", str(tmp_path / "evolve.rrd")]
    assert evolve.main([*args, "--max-evals", "300", "--seed", "3", "--workers", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["recurrent"] is True and summary["config"]["hidden"] == 3
    champ = load_champion(out / "champions" / "seed-3.json")
    assert isinstance(champ, NetworkChampion) and champ.meta["config"]["recurrent"] is True
    assert champ.meta["network_shape"] == "fully recurrent, 4 inputs, 4 tanh neurons"
    net = champ.network()
    assert net.recurrent and net.n_nodes == 4 and net.n_inputs == 4
    sim = make_backend(backend, task=NV)
    assert sim.evaluate(net, np.array([[0.0, 0, 0.07, 0, 0, 0]]))[0] == summary["runs"][0]["best_fitness"]
    if "--rerun" in args:
        from tests.rrd import read_rrd

        memory = sorted(e for e in read_rrd(tmp_path / "evolve.rrd") if "/memory/" in e)
        assert memory == [f"/champions/seed-3/memory/n{s}" for s in (4, 5, 6, 7)]  # every neuron is read recurrently
