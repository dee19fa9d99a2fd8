"""The study report's PNG figures: evaluations per cell, generalization, one champion's trajectory.

Each figure function writes one file and reads nothing but what it is given (run
documents, cells, a champion file); matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from analysis.paper import PASS_MARK
from cgpann.params import TASK


def plt_module() -> ModuleType:
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def evaluations_figure(path: Path, title: str, cells: list, runs: dict, budget: int, lines: dict | None = None) -> None:
    """Evaluations of every run per cell (log scale): box, points, failures as red x at the budget."""
    plt = plt_module()
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(cells) + 2), 4.8))
    rng = np.random.default_rng(0)
    for i, c in enumerate(cells):
        docs = runs.get(c.id, [])
        ev = np.array([d["result"]["evaluations"] for d in docs], dtype=float)
        ok = np.array([d["result"]["success"] for d in docs], dtype=bool)
        if len(ev):
            ax.boxplot([ev], positions=[i], widths=0.5, showfliers=False)
            jit = i + rng.uniform(-0.18, 0.18, len(ev))
            ax.scatter(jit[ok], ev[ok], s=10, alpha=0.6, color="tab:blue")
            ax.scatter(jit[~ok], ev[~ok], s=18, marker="x", color="tab:red")
        if c.paper:
            ax.scatter([i], [c.paper], marker="D", color="black", zorder=5)
    for k, (name, v) in enumerate(sorted((lines or {}).items(), key=lambda kv: kv[1])):
        ax.axhline(v, color="grey", lw=0.8, ls=":")
        # labels just outside the right edge, alternately above and below their line (close values don't collide)
        ax.text(
            len(cells) - 0.45,
            v,
            f" {name} {v:,}",
            va="bottom" if k % 2 == 0 else "top",
            ha="left",
            fontsize=7,
            color="grey",
            clip_on=False,
        )
    ax.axhline(budget, color="tab:red", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xticks(range(len(cells)), [c.id for c in cells], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("evaluations to reach the goal")
    ax.set_title(
        f"{title}\nblue: runs; red x: failed at the budget ({budget:,}, dashed); black diamond: paper", fontsize=9
    )
    ax.set_xlim(-0.5, len(cells) - 0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def generalization_figure(path: Path, cells: list, runs: dict, paper: float) -> None:
    """Successes out of 625 of every champion, per cell (the Fig. 10 test)."""
    plt = plt_module()
    cells = [c for c in cells if any(d.get("generalization") for d in runs.get(c.id, []))]
    if not cells:
        return
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(cells) + 2), 4.8))
    rng = np.random.default_rng(0)
    for i, c in enumerate(cells):
        docs = [d for d in runs[c.id] if d.get("generalization")]
        g = np.array([d["generalization"]["successes"] for d in docs], dtype=float)
        ok = np.array([d["result"]["success"] for d in docs], dtype=bool)
        ax.boxplot([g], positions=[i], widths=0.5, showfliers=False)
        jit = i + rng.uniform(-0.18, 0.18, len(g))
        ax.scatter(jit[ok], g[ok], s=10, alpha=0.6, color="tab:blue")
        ax.scatter(jit[~ok], g[~ok], s=14, marker="x", color="tab:red")
    ax.axhline(paper, color="black", ls="--", lw=0.8)
    ax.axhline(PASS_MARK, color="grey", ls=":", lw=0.8)
    ax.set_ylim(-10, 635)
    ax.set_xticks(range(len(cells)), [c.id for c in cells], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("start states balanced 1,000 decisions (of 625)")
    ax.set_title(
        f"Generalization of every champion; dashed: paper mean {paper}; dotted: pass mark {PASS_MARK}\n"
        "blue: champions that reached the goal; red x: best genotype of a failed run",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def generalization_bars(path: Path, cell, docs: list[dict], paper: float) -> None:
    """Paper Fig. 10 for one cell: a bar per champion, successes out of 625."""
    plt = plt_module()
    docs = [d for d in docs if d.get("generalization") and d["result"]["success"]]
    if not docs:
        return
    g = [d["generalization"]["successes"] for d in docs]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.2 * len(g) + 2), 3.8))
    ax.bar(range(len(g)), g, color="tab:blue")
    ax.axhline(paper, color="black", ls="--", lw=0.8, label=f"paper mean {paper}")
    ax.axhline(np.mean(g), color="tab:orange", lw=1.0, label=f"our mean {np.mean(g):.0f}")
    ax.set_xticks(range(len(g)), [str(d["seed"]) for d in docs], fontsize=6)
    ax.set_xlabel("champion (seed)")
    ax.set_ylabel("successes of 625")
    ax.set_ylim(0, 640)
    ax.legend(fontsize=8)
    ax.set_title(f"Generalization of the champions of {cell.id} (cf. paper Fig. 10)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def load_champion(path: Path):
    """A champion file of any method (cgpann/champion.py)."""
    from cgpann.champion import load_champion as load

    return load(path)


def trajectory_figure(
    path: Path, champion_file: Path, cell_id: str, steps: int = TASK.goal, model: str | None = None
) -> dict:
    """Closed-loop run of one champion from its start state for ``steps`` decisions (paper Figs. 6-9; model: MJCF)."""
    from cgpann.physics import make_backend
    from cgpann.task import task_of_champion

    champ = load_champion(champion_file)
    phys = champ.meta.get("physics", {})
    sim = make_backend(
        phys.get("backend", "analytic"),
        integrator=phys.get("integrator", "rk4"),
        task=task_of_champion(champ.meta),
        model=model if phys.get("backend") == "mujoco" else None,
    )
    start = np.array(champ.meta.get("start_state") or np.zeros(6), dtype=float)
    states, forces = sim.trajectory(champ.network(), start, steps)
    n = len(forces)
    t = np.arange(len(states)) * TASK.decision_interval / 60.0
    plt = plt_module()
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for ax, k, name in zip(
        axes, (0, 2, 4), ("cart position x (m)", "long pole theta1 (rad)", "short pole theta2 (rad)"), strict=True
    ):
        ax.plot(t, states[:, k], lw=0.4)
        ax.set_ylabel(name, fontsize=8)
    axes[-1].set_xlabel("time (minutes)")
    fig.suptitle(
        f"Champion {champion_file.name} of {cell_id} on {phys.get('backend')}/{phys.get('integrator')}:\n"
        f"{n:,} of {steps:,} decisions balanced (cf. paper Figs. 6-9)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return {
        "champion": str(champion_file),
        "cell": cell_id,
        "decisions_balanced": int(n),
        "steps": int(steps),
        "max_abs": {
            "x": float(np.abs(states[:, 0]).max()),
            "theta1": float(np.abs(states[:, 2]).max()),
            "theta2": float(np.abs(states[:, 4]).max()),
        },
    }


def pick_trajectory_champion(cells: list, runs: dict, owners: dict, out: Path, headline: str | None):
    """The champion to plot: the headline cell's first successful one, else any cell's, else the fittest."""
    order = sorted(cells, key=lambda c: (c.id != headline, c.method != "cgpann"))
    for c in order:
        for d in runs.get(c.id, []):
            if d["result"]["success"]:
                return c, out / "runs" / owners[c.id] / d["champion_file"]
    best = None
    for c in order:
        for d in runs.get(c.id, []):
            if best is None or d["result"]["best_fitness"] > best[0]:
                best = (d["result"]["best_fitness"], c, out / "runs" / owners[c.id] / d["champion_file"])
    return (best[1], best[2]) if best else (None, None)
