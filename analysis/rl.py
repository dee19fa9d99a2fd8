"""Table IV's RL row: PPO (Stable-Baselines3, default hyperparameters) on both Table IV tasks, resumable.

One run per (task, seed): PPO trains on :class:`cgpann.envs.DoublePoleEnv` with the Table IV
task (``paper`` or ``canonical``, both from the canonical start, long pole at 0.07 rad), the
backend's physics and a 1,000-decision episode cap (``--episode-cap``). Every ``--check-every``
timesteps (a whole number of PPO rollouts, so the chunked training is the same as one
``learn`` call) the policy is evaluated deterministically (the mode of its action
distribution: argmax for the paper task's two forces, the clipped mean for the continuous
force) from the task's start for the task's goal (100,000 decisions). The run succeeds at
the first check the policy passes, and fails when training reaches ``--budget`` timesteps
without one. The champion policy (the one that passed, else the last one) then gets the
same generalization test as every other method: Gruau's 625 starts, 1,000 decisions each.

Decisions simulated, the currency Table IV's column uses for every method: PPO's training
timesteps plus every decision its checks simulated (the failing decision included, as the
compiled search loop counts them); the run file records both parts.

Each finished run is written at once to ``OUT/<task>/seed-N.json`` (seed, configuration,
package versions, result); a run whose file exists is skipped, so a stopped command resumes
where it stopped. ``python -m analysis.rl --tasks paper canonical --seeds 0-49 --out
results/table4-rl`` makes the committed row; ``--out`` defaults to ``runs/table4-rl``, so a
quick try never writes into results/.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from cgpann.generalize import STEPS as GEN_STEPS
from cgpann.provenance import versions
from cgpann.starts import gruau_starts
from cgpann.task import Task, make_task

TASKS = ("paper", "canonical")
FORMAT = "cgpann-rl-run/1"
EPISODE_CAP = 1000
N_STEPS = 2048  # PPO's default rollout length (Stable-Baselines3 2.x)
CHECK_EVERY = 5 * N_STEPS
BUDGET = 150 * N_STEPS  # 307,200 timesteps


def table4_task(name: str, goal: int = 100_000) -> Task:
    """The Table IV task ``name`` (``paper`` | ``canonical``) from the canonical start, as ``table4_cells`` makes it."""
    if name not in TASKS:
        raise ValueError(f"task must be one of {TASKS}; got {name!r}")
    return make_task(name, init="canonical", goal=goal)


def rl_versions() -> dict:
    """Package versions of a PPO run: the project's, plus torch, Stable-Baselines3 and Gymnasium."""
    import gymnasium
    import stable_baselines3
    import torch

    return {
        **versions(),
        "torch": torch.__version__,
        "stable-baselines3": stable_baselines3.__version__,
        "gymnasium": gymnasium.__version__,
    }


class GreedyPolicy:
    """The deterministic action of an SB3 policy for a batch of raw states, as ``model.predict`` takes it."""

    def __init__(self, model) -> None:
        import torch

        self._torch, self._policy = torch, model.policy
        self.discrete = not hasattr(model.action_space, "low")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions for (n, 6) observations: (n,) ints 0/1, or (n,) floats in [-1, 1]."""
        th = self._torch
        with th.no_grad():
            a = self._policy._predict(th.as_tensor(obs, dtype=th.float32), deterministic=True).numpy()
        return a.astype(np.int64) if self.discrete else np.clip(a.reshape(len(obs)), -1.0, 1.0)


def closed_loop(policy: GreedyPolicy, sim, starts: np.ndarray, steps: int) -> np.ndarray:
    """Decisions each start survives under the policy, capped at ``steps`` (Backend.evaluate's count).

    The starts run in lockstep, one batched policy call per decision; a failed start stops.
    """
    task = sim.task
    f = float(task.force_magnitude)
    states = np.array(starts, dtype=np.float64)
    alive = np.ones(len(states), dtype=bool)
    survived = np.zeros(len(states), dtype=np.int64)
    row = np.empty(6)
    for k in range(steps):
        idx = np.flatnonzero(alive)
        if len(idx) == 0:
            break
        actions = policy(states[idx])
        for i, a in zip(idx, actions, strict=True):
            force = (f if a == 1 else -f) if policy.discrete else f * float(a)
            row[:] = states[i]
            if sim.decision(row, force, row, k == 0):
                alive[i] = False
            else:
                survived[i] += 1
            states[i] = row
    return survived


def run_ppo(
    task_name: str,
    seed: int,
    backend: str = "analytic",
    budget: int = BUDGET,
    check_every: int = CHECK_EVERY,
    episode_cap: int = EPISODE_CAP,
    goal: int = 100_000,
) -> dict:
    """One PPO run from a seed (see the module docstring); returns the run document."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    from cgpann.envs import DoublePoleEnv

    if check_every % N_STEPS or check_every <= 0:
        raise ValueError(
            f"check_every must be a positive multiple of PPO's rollout length {N_STEPS}; got {check_every}"
        )
    if budget < check_every:
        raise ValueError(f"budget ({budget}) must be at least one check ({check_every} timesteps)")
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    task = table4_task(task_name, goal)
    env = gym.wrappers.TimeLimit(DoublePoleEnv(backend, task=task), max_episode_steps=episode_cap)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    sim = env.unwrapped.backend
    start = env.unwrapped.reset(seed=seed)[0][None, :]  # the task's (fixed) start
    policy = GreedyPolicy(model)
    checks, check_decisions, success, survived = [], 0, False, 0
    while model.num_timesteps < budget:
        model.learn(total_timesteps=check_every, reset_num_timesteps=False)  # SB3 adds num_timesteps
        survived = int(closed_loop(policy, sim, start, goal)[0])
        check_decisions += survived + 1 if survived < goal else survived
        checks.append([int(model.num_timesteps), survived])
        if survived >= goal:
            success = True
            break
    train_wall = time.perf_counter() - t0
    gen = closed_loop(policy, sim, gruau_starts(), GEN_STEPS)
    hp = {
        k: _jsonable(getattr(model, k))
        for k in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm")
    }
    hp["learning_rate"] = _jsonable(model.learning_rate)
    hp["clip_range"] = _jsonable(model.clip_range(1.0))
    hp["net_arch"] = _jsonable(model.policy.net_arch)
    return {
        "format": FORMAT,
        "method": "ppo",
        "task_name": task_name,
        "seed": int(seed),
        "config": {
            "task": task.as_dict(),
            "backend": backend,
            "integrator": sim.describe()["integrator"],
            "physics": sim.describe(),
            "budget_timesteps": int(budget),
            "check_every": int(check_every),
            "episode_cap": int(episode_cap),
            "goal": int(goal),
            "policy": "MlpPolicy",
            "ppo": hp,
            "observation": "raw state (x, x_dot, theta1, theta1_dot, theta2, theta2_dot)",
            "evaluation": "deterministic (mode of the action distribution) from the task's start",
        },
        "result": {
            "success": success,
            "timesteps": int(model.num_timesteps),
            "check_decisions": int(check_decisions),
            "decisions": int(model.num_timesteps + check_decisions),
            "checks": checks,
            "best_survived": max(s for _, s in checks),
            "wall_time": time.perf_counter() - t0,
            "train_wall_time": train_wall,
        },
        "generalization": {"successes": int(np.sum(gen >= GEN_STEPS)), "total": len(gen), "steps": GEN_STEPS},
        "start_state": [float(v) for v in start[0]],
        "versions": rl_versions(),
        "host": os.uname().nodename,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, bool | int | float | str) or v is None:
        return v
    if isinstance(v, np.generic):
        return v.item()
    return repr(v)


def run_path(out: Path, task_name: str, seed: int) -> Path:
    """Where the run file of (task, seed) is written."""
    return Path(out) / task_name / f"seed-{seed}.json"


def load_runs(out: Path) -> dict[str, list[dict]]:
    """Every finished run file under ``out``, per task, ordered by seed."""
    runs = {}
    for t in TASKS:
        docs = [json.loads(p.read_text()) for p in sorted((Path(out) / t).glob("seed-*.json"))]
        runs[t] = sorted(docs, key=lambda d: d["seed"])
    return runs


def summary(docs: list[dict]) -> dict:
    """Per-task figures of PPO runs: successes, decisions simulated (failures at their count), wall time, generalization."""
    if not docs:
        return {"runs": 0}
    dec = np.array([d["result"]["decisions"] for d in docs], dtype=float)
    ok = np.array([d["result"]["success"] for d in docs])
    gen = np.array([d["generalization"]["successes"] for d in docs], dtype=float)
    wall = np.array([d["result"]["wall_time"] for d in docs], dtype=float)
    return {
        "runs": len(docs),
        "successes": int(ok.sum()),
        "seeds": [d["seed"] for d in docs],
        "decisions_mean": float(dec.mean()),
        "decisions_median": float(np.median(dec)),
        "decisions_mean_successful": float(dec[ok].mean()) if ok.any() else None,
        "timesteps_mean": float(np.mean([d["result"]["timesteps"] for d in docs])),
        "generalization_mean": float(gen.mean()),
        "generalization_mean_successful": float(gen[ok].mean()) if ok.any() else None,
        "wall_time_mean": float(wall.mean()),
        "wall_time_total": float(wall.sum()),
        "budget_timesteps": docs[0]["config"]["budget_timesteps"],
    }


def parse_seeds(text: str) -> list[int]:
    """'0-49' or '0,3,7' or '5' -> a list of seeds."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            seeds += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must look like 0-49 or 0,3,7; got {text!r}") from None
    if any(s < 0 for s in seeds):
        raise argparse.ArgumentTypeError(f"seeds must be >= 0; got {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> int:
    """Run the missing (task, seed) PPO runs one after another, writing each run file as it finishes."""
    ap = argparse.ArgumentParser(prog="python -m analysis.rl", description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", choices=TASKS, default=list(TASKS))
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-49"))
    ap.add_argument("--out", type=Path, default=Path("runs/table4-rl"))
    ap.add_argument("--backend", choices=("analytic", "mujoco"), default="analytic")
    ap.add_argument("--budget", type=int, default=BUDGET, help=f"training timesteps (default {BUDGET:,})")
    ap.add_argument("--check-every", type=int, default=CHECK_EVERY, help=f"default {CHECK_EVERY}")
    ap.add_argument("--episode-cap", type=int, default=EPISODE_CAP)
    ap.add_argument("--goal", type=int, default=100_000)
    ap.add_argument("--summary", action="store_true", help="print the per-task summary of the run files and stop")
    args = ap.parse_args(argv)
    if args.summary:
        print(json.dumps({t: summary(d) for t, d in load_runs(args.out).items()}, indent=1))
        return 0
    order = [(s, t) for s in args.seeds for t in args.tasks]  # seed-major: both tasks grow together
    for seed, t in order:
        path = run_path(args.out, t, seed)
        if path.exists():
            continue
        doc = run_ppo(t, seed, args.backend, args.budget, args.check_every, args.episode_cap, args.goal)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(doc, separators=(",", ":")))
        tmp.replace(path)
        r = doc["result"]
        print(
            f"wrote {path}: success {r['success']}, {r['timesteps']:,} timesteps, {r['decisions']:,} decisions, "
            f"generalization {doc['generalization']['successes']}/625, {r['wall_time']:.0f} s",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
