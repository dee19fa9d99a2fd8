"""The report's "Without velocities" section: every method on the two tasks that show only positions.

For each task of ``nonmarkov_cells`` (analysis/cells.py) one table: method, runs, success,
mean and median evaluations (failures counted at the budget) with the 95% bootstrap CI of
the mean, the mean over successful runs, the success-test episodes of the damping rule
(not evaluations in the literature, so shown apart and added in a column of their own),
the 625-start generalization of the champions, the size of the champions' networks
(neurons, connections, recurrent connections: read from the champion files), and the
published figures of that task beside ours, each marked verified or quoted
(analysis/paper.py, facts.md section 8).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.cells import NONMARKOV_GROUP, NONMARKOV_TASKS
from analysis.markdown import method_row, num, table
from analysis.paper import NONMARKOV_METHODS, published_for
from cgpann.stats import fisher_exact, permutation_test_means

TASK_TEXT = {
    "canonical-nv": "the canonical benchmark without velocities (NEAT 1.2's `pole2_test(gens, 0)`): inputs x/4.8, "
    "theta1/0.52, theta2/0.52 and a constant 0.5 bias; fitness the decisions survived, success at the goal from the "
    "long pole at 0.07 rad",
    "gruau": "the same task with Gruau's damping fitness as NEAT 1.2 codes it: 1,000-decision episodes scored "
    "0.1 balanced/1000 + 0.9 * 0.75 / (sum of |x| + |x_dot| + |theta1| + |theta1_dot| over the last 100 balanced "
    "decisions, once more than 100 were balanced); a candidate succeeds when, its state cleared, it balances the "
    "goal from the start and then 1,000 decisions from at least 200 of Gruau's 625 starts",
}

# Why our NEAT rows are not a reproduction of the published NEAT runs without velocities (read in f3270/NEAT).
NEAT_SETTINGS_NOTE = (
    "Our NEAT rows use one settings block on every task (cgpann/methods/neat.py: Stanley and Miikkulainen's "
    "double pole with velocities, where neat-python has the knob). NEAT 1.2's parameter file for this task "
    "(`p2nv.ne`, f3270/NEAT; population 1,000) differs: add-link probability 0.3 (ours 0.05), add-node 0.01 "
    "(0.03), weight perturbation power 1.8 (2.5), compatibility threshold 4.0 with weight-difference "
    "coefficient 3.0 (3.0 and 0.4), the best 40% of a species reproduce (20%), 25% of children by mutation "
    "only (none) and 20% of link additions recurrent-only (no such knob). So these rows measure neat-python "
    "with our settings, not the published runs; how much of a gap the settings explain is not measured here."
)


def network_size(champion_path: Path) -> tuple[int, int, int] | None:
    """(neurons, connections, recurrent connections) of a champion file's network; None if it cannot be read."""
    from cgpann.champion import ChampionError, load_champion

    try:
        net = load_champion(champion_path).network()
    except (ChampionError, ValueError, OSError):
        return None
    k = net.n_nodes
    used = np.arange(net.sources.shape[1])[None, :] < net.fan_in[:, None]
    recurrent = used & (net.sources >= net.n_inputs + k)
    return k, int(used.sum()), int(recurrent.sum())


def size_txt(sizes: list[tuple[int, int, int]]) -> str:
    """Mean neurons / connections / recurrent connections of a cell's champions, e.g. '3.1 / 12.4 / 2.0'."""
    if not sizes:
        return ""
    a = np.array(sizes, dtype=float).mean(axis=0)
    return f"{a[0]:.1f} / {a[1]:.1f} / {a[2]:.1f}"


def success_tests_txt(docs: list[dict]) -> tuple[str, str]:
    """(mean success-test episodes, mean evaluations plus test episodes) of a cell's runs; blank without tests."""
    tests = [d["result"].get("test_episodes") for d in docs]
    if not docs or any(t is None for t in tests):
        return "", ""
    both = [d["result"]["evaluations"] + t for d, t in zip(docs, tests, strict=True)]
    return num(float(np.mean(tests))), num(float(np.mean(both)))


def published_txt(tname: str, method: str) -> str:
    """The published figures of one method of ours on a task, each marked verified or quoted."""
    out = [
        f"{p.evaluations:,} ({p.method}, {p.status})"
        for p in published_for(tname)
        if NONMARKOV_METHODS.get(p.method) == method
    ]
    return "; ".join(out)


def nonmarkov_section(
    out: Path, cells: list, stats: dict, runs: dict, owners: dict, planned: int, budget: int
) -> list[str]:
    """Markdown lines of the section (empty when the study has no NV-* cells)."""
    nv = [c for c in cells if c.group == NONMARKOV_GROUP]
    if not nv:
        return []
    md = ["## Without velocities: the non-Markovian double pole\n"]
    md.append(
        f"Every row is measured here on the same physics (analytic RK4, two 0.01 s steps per 0.02 s decision, unless "
        f"the row says MuJoCo), start (long pole at 0.07 rad), goal ({nv[0].config.goal:,} decisions), budget "
        f"({budget:,} evaluations, a failed run counted at it) and seeds. The controller sees x, theta1 and theta2 "
        "(and the bias input) and must infer the velocities: a feedforward network has no memory, a recurrent one "
        "keeps its node values from one decision to the next, cleared at every episode start (every start of the "
        "625-state test included). Evaluations are counted as on the task with velocities (every candidate asked "
        "for, up to the first success). Damping fitness: each evaluation is one 1,000-decision episode; the "
        "success test of a candidate (the goal from the start, then the 625 starts) is not counted as evaluations "
        "in the literature, and not here: 'test episodes' gives those episodes and 'evals + tests' the sum. "
        "Network size: mean neurons / connections / recurrent connections of the champions (best of a failed "
        "run included).\n"
    )
    for tname in NONMARKOV_TASKS:
        cs = [c for c in nv if c.config.task.fitness == _fitness(tname) and c.id.startswith(f"NV-{tname}-")]
        if cs:
            md += task_table(tname, cs, stats, runs, owners, planned, out)
    return md


def backend_effect(cs: list, stats: dict, runs: dict, planned: int) -> list[str]:
    """Each complete MuJoCo cell against its complete analytic twin on the same seeds: Fisher and permutation p."""
    by_id = {c.id: c for c in cs}
    md = []
    for c in cs:
        twin = by_id.get(c.id.removesuffix("-mujoco"))
        if c.config.backend != "mujoco" or twin is None:
            continue
        a, m = stats.get(twin.id, {}), stats.get(c.id, {})
        if a.get("runs") != planned or m.get("runs") != planned:
            md.append(f"Backend effect ({c.id} against {twin.id}): not yet, both cells need all {planned} runs.\n")
            continue
        ev = {
            k: [d["result"]["evaluations"] for d in sorted(runs[k], key=lambda d: d["seed"])] for k in (twin.id, c.id)
        }
        fisher = fisher_exact(m["successes"], m["runs"], a["successes"], a["runs"])
        perm = permutation_test_means(ev[c.id], ev[twin.id])
        md.append(
            f"Backend effect ({c.label.split(';')[0]}, the same seeds): MuJoCo RK4 {m['successes']}/{m['runs']} solved, "
            f"mean {num(m['mean'])} evaluations; analytic RK4 {a['successes']}/{a['runs']}, mean {num(a['mean'])}; "
            f"successes Fisher p = {fisher:.2g}, means permutation p = {perm:.2g}.\n"
        )
    return md


def against_verified(tname: str, cs: list, stats: dict, planned: int) -> list[str]:
    """Each complete comparable cell beside the verified published figure of its method: solved and the mean ratio."""
    md = []
    for p in published_for(tname):
        if p.status != "verified":
            continue
        for c in cs:
            st = stats.get(c.id, {})
            if NONMARKOV_METHODS.get(p.method) != c.config.method or not _comparable(c) or st.get("runs") != planned:
                continue
            bound = st["successes"] < st["runs"]
            md.append(
                f"{c.id} beside the verified {p.method} figure ({p.evaluations:,} mean evaluations"
                + (f", {p.runs} runs" if p.runs else "")
                + f"): {st['successes']}/{st['runs']} solved within {c.config.max_evals:,}, mean "
                + ("at least " if bound else "")
                + f"{num(st['mean'])} ({'a lower bound: failures counted at the budget; ' if bound else ''}"
                f"{st['mean'] / p.evaluations:.1f}x the published mean).\n"
            )
            if c.config.method == "neat":
                md.append(NEAT_SETTINGS_NOTE + "\n")
    return md


def _comparable(cell) -> bool:
    """True when the published figures of the cell's method stand beside it (NEAT: the published population 1,000)."""
    cfg = cell.config
    return cfg.backend == "analytic" and (cfg.method != "neat" or cfg.pop_size == 1000)


def _fitness(tname: str) -> str:
    return "damping" if tname == "gruau" else "steps"


def task_table(tname: str, cs: list, stats: dict, runs: dict, owners: dict, planned: int, out: Path) -> list[str]:
    """One task's table and its published figures."""
    md = [f"### {tname}\n\n{TASK_TEXT[tname]}.\n"]
    rows = []
    damping = tname == "gruau"
    for c in cs:
        st = stats[c.id]
        docs = runs.get(c.id, [])
        gen = (st.get("generalization") or {}).get("all") or {}
        sizes = [
            s
            for d in docs
            if d.get("champion_file")
            and (s := network_size(out / "runs" / owners.get(c.id, c.id) / d["champion_file"])) is not None
        ]
        row = method_row(f"{c.config.method}: {c.label}", st, planned)
        if damping:
            row += list(success_tests_txt(docs))
        row += [
            num(gen.get("mean")) + (f" ({gen['n']})" if gen.get("n") else ""),
            size_txt(sizes),
            published_txt(tname, c.config.method) if _comparable(c) else "",
        ]
        rows.append(row)
    header = ["method", "runs", "success", "mean evals", "95% CI of mean", "median", "mean (successful)"]
    if damping:
        header += ["test episodes (mean)", "evals + tests (mean)"]
    header += ["generalization (of 625)", "network size", "published (mean evals)"]
    md.append(table(header, rows))
    md.append("")
    md += backend_effect(cs, stats, runs, planned)
    md += against_verified(tname, cs, stats, planned)
    pub = published_for(tname)
    if pub:
        md.append("Published mean evaluations on this task (facts.md section 8):\n")
        for p in pub:
            extra = ", ".join(
                x
                for x in (
                    f"sd {p.sd:,}" if p.sd else "",
                    f"population {p.population:,}" if p.population else "",
                    f"{p.runs} runs" if p.runs else "",
                    f"generalization {p.generalization}" if p.generalization else "",
                    p.note,
                )
                if x
            )
            md.append(
                f"- {p.method} {p.evaluations:,}" + (f" ({extra})" if extra else "") + f": {p.source}; {p.status}"
            )
        md.append("")
    return md
