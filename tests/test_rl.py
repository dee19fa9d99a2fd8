"""Table IV's common currency: decisions simulated per run (every method), and the PPO row's runner (analysis/rl.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cgpann.methods import make_config
from cgpann.methods.base import CountingBackend
from cgpann.methods.cgpann import CGPANNConfig
from cgpann.physics import backend_for
from cgpann.starts import gruau_starts
from cgpann.task import make_task


class _Stub:
    """A backend whose evaluate returns fixed survival counts."""

    task = make_task("paper", goal=10)

    def __init__(self, survived):
        self.survived = np.array(survived)

    def evaluate(self, network, starts, max_steps=None):
        return self.survived[: len(starts)]


def test_counting_backend_counts_the_failing_decision_and_caps_at_the_steps():
    sim = CountingBackend(_Stub([3, 10, 0]))
    sim.evaluate(None, np.zeros((3, 6)), 10)  # 3 survived + the failing one, 10 (the goal, no failure), 0 + 1
    assert sim.decisions == 4 + 10 + 1
    sim.evaluate(None, np.zeros((1, 6)))  # max_steps None: the task's goal (10) caps; 3 + 1
    assert sim.decisions == 19 and sim.task.goal == 10  # everything else reaches the backend


@pytest.mark.parametrize("method", ["cgpann", "cma-es"])
def test_runs_record_decisions_simulated(method):
    task = make_task("paper", init="canonical", goal=200)
    if method == "cgpann":
        cfg = CGPANNConfig(task=task, rows=5, cols=5, max_evals=400)
    else:
        cfg = make_config("cma-es", task=task, hidden=5, max_evals=400)
    r = cfg.run(1)
    assert r.decisions is not None and r.as_dict()["decisions"] == r.decisions
    # every simulated evaluation costs at least one decision and at most the goal; a success simulated the goal
    assert r.evaluations_performed <= r.decisions <= r.evaluations_performed * task.goal
    if r.success:
        assert r.decisions >= task.goal


rl = pytest.importorskip("analysis.rl")
pytest.importorskip("stable_baselines3")


class _NetworkPolicy:
    """A cgpann network as a batch policy with GreedyPolicy's interface (bang-bang: action 1 when u >= 0)."""

    discrete = True

    def __init__(self, network, task):
        self.network, self.task = network, task

    def __call__(self, obs):
        return np.array([1 if self.network.force(s, self.task) > 0 else 0 for s in obs])


def test_closed_loop_counts_what_evaluate_counts():
    from tests.test_envs import lqr_genome

    task = rl.table4_task("paper")
    sim = backend_for(CGPANNConfig(task=task))
    genome = lqr_genome(task)
    starts = gruau_starts()[::25]  # 25 of the 625, balanced and failing ones
    got = rl.closed_loop(_NetworkPolicy(genome.network(), task), sim, starts, 300)
    want = sim.evaluate(genome.network(), starts, 300)
    np.testing.assert_array_equal(got, want)
    assert (want < 300).any() and (want == 300).any()  # both outcomes were exercised


def test_ppo_run_is_seeded_recorded_and_resumable(tmp_path, capsys):
    argv = ["--tasks", "paper", "--seeds", "3", "--out", str(tmp_path), "--budget", "2048", "--check-every", "2048"]
    argv += ["--goal", "50"]
    assert rl.main(argv) == 0
    path = rl.run_path(tmp_path, "paper", 3)
    doc = json.loads(path.read_text())
    r = doc["result"]
    assert doc["seed"] == 3 and doc["config"]["budget_timesteps"] == 2048 and doc["config"]["goal"] == 50
    assert {"torch", "stable-baselines3", "gymnasium", "numpy"} <= set(doc["versions"])
    assert r["timesteps"] == 2048 and len(r["checks"]) == 1
    survived = r["checks"][0][1]
    assert r["success"] == (survived >= 50)
    assert r["check_decisions"] == (survived if survived >= 50 else survived + 1)
    assert r["decisions"] == r["timesteps"] + r["check_decisions"]
    assert doc["generalization"]["total"] == 625
    assert doc["config"]["task"] == rl.table4_task("paper", 50).as_dict()
    # resumable: a finished (task, seed) is not run again
    mtime = path.stat().st_mtime_ns
    capsys.readouterr()
    assert rl.main(argv) == 0
    assert path.stat().st_mtime_ns == mtime and "wrote" not in capsys.readouterr().out
    # Table IV's PPO row: read from the run folder only for cells of the same task, goal and backend
    from types import SimpleNamespace

    from analysis.markdown import num
    from analysis.report_table4 import decisions_txt, ppo_row

    cell = SimpleNamespace(config=CGPANNConfig(task=rl.table4_task("paper", 50)))
    row = ppo_row([cell], "paper", tmp_path)
    assert row[1] == "1" and row[8] == num(float(r["decisions"])) and row[0].startswith("ppo: PPO")
    assert ppo_row([SimpleNamespace(config=CGPANNConfig(task=rl.table4_task("paper", 60)))], "paper", tmp_path) is None
    assert ppo_row([cell], "canonical", tmp_path) is None
    assert decisions_txt([{"result": {"decisions": 10}}, {"result": {}}]) == "not recorded (1/2 runs)"
    assert decisions_txt([{"result": {"decisions": 10}}, {"result": {"decisions": 20}}]) == num(15.0)
    # a seed fixes a run: the same seed again gives the same policy, hence the same checks and generalization
    again = rl.run_ppo("paper", 3, budget=2048, check_every=2048, goal=50)
    assert again["result"]["checks"] == r["checks"] and again["generalization"] == doc["generalization"]


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="multiple of PPO's rollout length 2048"):
        rl.run_ppo("paper", 0, budget=4096, check_every=1000)
    with pytest.raises(ValueError, match="task must be one of"):
        rl.table4_task("cartpole")
    with pytest.raises(SystemExit):
        rl.main(["--seeds", "a-b"])
