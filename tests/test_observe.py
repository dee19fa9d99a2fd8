"""The task without velocities (observe="positions"): inputs, both backends, the commands, the env, old files."""

import json

import gymnasium as gym
import numpy as np
import pytest

from cgpann import envs, evolve, generalize
from cgpann.experiment import RunConfig
from cgpann.functions import TANH
from cgpann.genome import Genome
from cgpann.network import Network, network_force
from cgpann.physics import make_backend
from cgpann.task import TASKS, Task, TaskError, make_task

BACKENDS = ("analytic", "mujoco")


def _linear_net(n_inputs: int, slots: list[int], weights: np.ndarray) -> Network:
    """One tanh neuron reading the given input slots with the given weights: u = tanh(w . inputs)."""
    k = len(slots)
    return Network(
        n_inputs,
        np.array([TANH]),
        np.array([k]),
        np.array([slots], dtype=np.int64),
        np.array([weights], dtype=np.float64),
        np.array([n_inputs]),
    )


def test_positions_inputs_are_x_theta1_theta2_then_the_bias():
    nv = make_task("canonical-nv")
    assert nv.observe == "positions" and nv.fitness == "steps" and nv.n_inputs == 4
    assert nv.input_names == ("x", "theta1", "theta2", "bias")
    index, scale = nv.control()[:2]
    # NEAT 1.2's non-Markovian inputs: x / 4.8, theta1 / 0.52, theta2 / 0.52, 0.5 (facts.md section 8)
    assert index.tolist() == [0, 2, 4, -1]
    np.testing.assert_allclose(scale, [1 / 4.8, 1 / 0.52, 1 / 0.52, 0.5])
    raw = Task(observe="positions")  # the paper's raw inputs, no bias input
    assert raw.n_inputs == 3 and raw.control()[0].tolist() == [0, 2, 4] and raw.control()[1].tolist() == [1, 1, 1]
    assert make_task("canonical-nv") == make_task("canonical", observe="positions")
    assert make_task("gruau") == make_task("canonical-nv", fitness="damping")
    assert set(TASKS) == {"paper", "canonical", "canonical-nv", "gruau"}


def test_bad_observe_and_fitness_are_named():
    with pytest.raises(TaskError, match="observe"):
        Task(observe="velocities")
    with pytest.raises(TaskError, match="fitness"):
        Task(fitness="jiggle")
    with pytest.raises(TaskError, match="unknown task 'nv'"):
        make_task("nv")


def test_old_task_dicts_without_the_keys_load_as_full_and_steps():
    old = {k: v for k, v in make_task("canonical").as_dict().items() if k not in ("observe", "fitness")}
    t = Task.from_dict(old)
    assert t == make_task("canonical") and (t.observe, t.fitness) == ("full", "steps")
    assert Task.from_dict(json.loads(json.dumps(make_task("gruau").as_dict()))) == make_task("gruau")


@pytest.mark.parametrize("backend", BACKENDS)
def test_positions_network_runs_as_a_full_network_that_ignores_velocities(backend):
    """A positions network is a full network with zero weight on the velocities: same episodes, both backends."""
    rng = np.random.default_rng(3)
    nv, full = make_task("canonical-nv"), make_task("canonical")
    starts = np.zeros((6, 6))
    starts[:, 0] = rng.uniform(-1, 1, 6)
    starts[:, 2] = rng.uniform(-0.1, 0.1, 6)
    starts[:, 4] = rng.uniform(-0.05, 0.05, 6)
    sims = make_backend(backend, task=nv), make_backend(backend, task=full)
    for _ in range(4):
        w = rng.uniform(-3, 3, 4)
        pos = _linear_net(4, [0, 1, 2, 3], w)
        # full order: x, x_dot, theta1, theta2, theta1_dot, theta2_dot, bias -> x is 0, theta1 2, theta2 3, bias 6
        ful = _linear_net(7, [0, 2, 3, 6], w)
        got, want = sims[0].evaluate(pos, starts, 2000), sims[1].evaluate(ful, starts, 2000)
        np.testing.assert_array_equal(got, want)
        s = starts[0] + np.array([0, 0.3, 0, -0.2, 0, 0.1])  # velocities present in the state: still not read
        f = network_force(s, np.empty(5), pos.arrays(), nv.control())
        assert f == network_force(s, np.empty(8), ful.arrays(), full.control())
        assert f == pytest.approx(pos.force(s, nv), rel=1e-12)  # the numpy reference (np.dot: round-off only)
    with pytest.raises(Exception, match="inputs"):
        sims[0].evaluate(_linear_net(7, [0, 2, 3, 6], w), starts)  # a full network on the positions task


def test_genome_inputs_follow_the_task():
    assert RunConfig(task=make_task("canonical-nv")).spec().n_inputs == 4
    assert RunConfig(task=make_task("paper", observe="positions")).spec().n_inputs == 3
    assert RunConfig(task=make_task("canonical")).spec().n_inputs == 7


@pytest.mark.parametrize("backend", BACKENDS)
def test_evolve_generalize_and_review_on_the_task_without_velocities(tmp_path, capsys, backend):
    out = tmp_path / "run"
    args = ["--task", "canonical-nv", "--backend", backend, "--runs", "1", "--goal", "60", "--max-evals", "400"]
    assert evolve.main([*args, "--seed", "2", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["task"]["observe"] == "positions"
    path = out / "champions" / "seed-2.json"
    doc = json.loads(path.read_text())
    assert doc["n_inputs"] == 4 and doc["input_names"] == ["x", "theta1", "theta2", "bias"]
    champ = Genome.load(path)
    assert Task.from_dict(champ.meta["task"]) == make_task("canonical-nv", goal=60)
    sim = make_backend(backend, task=make_task("canonical-nv", goal=60))
    if summary["runs"][0]["success"]:
        assert sim.evaluate(champ.network(), sim_start(sim))[0] >= 60
    capsys.readouterr()
    assert generalize.main([str(path), "--json", "--backend", backend]) == 0
    res = json.loads(capsys.readouterr().out)
    from cgpann.starts import gruau_starts

    expect = int((sim.evaluate(champ.network(), gruau_starts(), 1000) >= 1000).sum())
    assert res["successes"] == expect and res["total"] == 625
    from analysis import review

    assert review.main([str(path), "--steps", "50", "--rrd", str(tmp_path / "r.rrd")]) == 0
    assert (tmp_path / "r.rrd").stat().st_size > 0


def sim_start(sim) -> np.ndarray:
    """The task's fixed start as a (1, 6) array."""
    from cgpann.starts import fixed_start

    return fixed_start(sim.task.init)[None, :]


def test_cli_rejects_a_bad_observe(capsys):
    with pytest.raises(SystemExit):
        evolve.main(["--observe", "velocities", "--out", "unused"])
    assert "--observe" in capsys.readouterr().err


@pytest.mark.parametrize("backend", BACKENDS)
def test_env_without_velocities(backend):
    assert "cgpann/DoublePoleCanonicalNV-v0" in envs.IDS
    env = gym.make("cgpann/DoublePoleCanonicalNV-v0", backend=backend)
    assert env.unwrapped.task == make_task("canonical-nv")
    assert env.observation_space.shape == (3,)
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs, [0.0, 0.07, 0.0])  # x, theta1, theta2 of the canonical start
    net = gym.make("cgpann/DoublePoleCanonicalNV-v0", backend=backend, observation="network")
    assert net.observation_space.shape == (4,)
    np.testing.assert_allclose(net.reset()[0], [0.0, 0.07 / 0.52, 0.0, 0.5])
    assert gym.make("cgpann/DoublePoleCanonical-v0").observation_space.shape == (6,)  # the old id unchanged
    # a positions controller driven through the env survives what evaluate gives
    pos = _linear_net(4, [0, 1, 2, 3], np.array([0.5, 2.0, -1.0, 0.1]))
    act = env.unwrapped.policy(pos)
    obs, _ = env.reset()
    n = 0
    while True:
        obs, r, term, trunc, _ = env.step(act(obs))
        n += int(r)
        if term or trunc or n > 3000:
            break
    sim = make_backend(backend, task=make_task("canonical-nv"))
    assert n == sim.evaluate(pos, sim_start(sim), 3001)[0]


@pytest.mark.parametrize(
    ("method", "memory_options"),
    [
        ("cgpann", {"recurrence": 0.3}),
        ("cgpann", {"output_feedback": True}),
        ("random-search", {"recurrence": 0.3}),
        ("neat", {"recurrent": True}),
        ("cma-es", {"recurrent": True}),
        ("cosyne", {"recurrent": True}),
        ("weights-es", None),
    ],
)
def test_a_memoryless_network_on_the_positions_task_gets_a_note_naming_the_options_that_give_memory(
    method, memory_options
):
    from cgpann.methods import make_config

    nv, full = make_task("canonical-nv"), make_task("canonical")
    plain = make_config(method, task=nv)
    assert plain.memory is False
    note = evolve.memory_note(plain)
    assert note.startswith("note: this task shows the network only x, theta1 and theta2 (no velocities)")
    assert f"{method}'s networks here have no memory" in note
    assert evolve.memory_note(make_config(method, task=full)) is None  # velocities shown: nothing to say
    if memory_options is None:
        assert "has no recurrent form" in note
        return
    if method in ("cgpann", "random-search"):
        assert "--recurrence P (node-level) or --output-feedback gives them memory" in note
    else:
        assert "; --recurrent gives them memory" in note
    remembering = make_config(method, task=nv, **memory_options)
    assert remembering.memory is True and evolve.memory_note(remembering) is None


def test_evolve_says_it_before_the_work_starts(tmp_path, capsys):
    args = ["--task", "canonical-nv", "--method", "neat", "--runs", "1", "--pop-size", "10", "--max-evals", "20"]
    assert evolve.main([*args, "--out", str(tmp_path / "ff")]) == 0
    err = capsys.readouterr().err
    assert err.index("note: this task shows the network only") < err.index("evolving 1 runs")
    assert evolve.main([*args, "--recurrent", "--out", str(tmp_path / "rec")]) == 0
    assert "no memory" not in capsys.readouterr().err
