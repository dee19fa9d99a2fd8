"""Mutation testing of the modules results depend on, with cosmic-ray, in pieces that fit a session.

    python -m analysis.mutation_testing [--targets NAME ...] [--sample N] [--seed S]
                                        [--work DIR] [--out results/mutation] [--list]

Not in CI: it is slow (each mutant reruns its tests; a mutant in a numba module also
recompiles). Needs the extra ``mutation`` (``pip install -e ".[mutation]"``: cosmic-ray).

Why cosmic-ray and not mutmut: mutmut 3 does not mutate decorated functions (its
trampolines replace the function object), and every function of the physics and the
loop is ``@numba.njit``. cosmic-ray writes each mutant into the source file, runs a
test command, and restores the file, so numba compiles the mutant like any edit.

Where the mutants are made: a fresh copy of the committed tree (``git archive HEAD``)
under ``--work`` (default ``runs/mutation``), never the checkout itself. The package's
numba cache is keyed by a digest of its sources (cgpann/__init__.py), so a mutant of a
numba module recompiles what its tests use (tens of seconds). Mutants of pure-Python
modules run with one fixed ``NUMBA_CACHE_DIR``: numba revalidates a cached function
against its own file, and those files do not change. Targets whose tests only need the
analytic backend run with ``NUMBA_DISABLE_JIT=1`` (the same arithmetic, no compile). One difference:
Python checks indices, so a mutant that indexes past an array is killed by an IndexError
there, where the compiled function would read or write out of bounds.

Each target names a module, the functions to mutate in it, and the fast rule tests that
should kill its mutants. Operators: cosmic-ray's core set less the replacements that
only make noise here (binary operators by bit operations, shifts, modulo, floor division
and powers; ``is`` comparisons; decorator removal, which leaves a numba function the same
function in Python), and any mutant inside a type annotation of a module that never evaluates
them (``from __future__ import annotations``; annotation_spans). ``--sample N`` runs N mutants per target drawn with ``--seed`` and
marks the rest skipped (the report says how many). Results accumulate in
``OUT/results.json`` and ``OUT/report.md`` is rewritten from it. Resumable: each entry
records the module's digest and every mutant it ran (``operator#occurrence``, the same in
every session of the same text), so running a target again while its module's text is
unchanged runs only mutants not run before (``--sample N``: N more) and adds them to the
entry; when the text changed, the new entry replaces the old one, which moves to
``earlier`` (kept, and listed in the report). Every entry names the tree (commit) it ran on.
``--merge FILE`` adds the targets of another results.json (a run with another ``--out``). ``OUT/reasons.json`` maps ``"target:job"`` (the first
8 characters of the job id) to what became of a survivor: the test that kills it since, or why
it is left (an equivalent mutant, or one only a reproduction can see).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import platform
import random
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from cgpann.jsonio import write_json
from cgpann.provenance import versions

REPO = Path(__file__).resolve().parent.parent
EXCLUDED_OPERATORS = (
    r"core/ReplaceBinaryOperator_\w+_(BitOr|BitAnd|BitXor|LShift|RShift|Mod|FloorDiv|Pow)$",
    r"core/ReplaceComparisonOperator_\w+_(Is|IsNot)$",
    r"core/RemoveDecorator$",
)
# Committed files the targets' tests read besides the sources (results/ is otherwise not copied).
DATA = (
    "results/study-analytic/runs/II-5x5-r0.1-o1/seed-0.json",
    "results/study-analytic/runs/II-5x5-r0.1-o1/seed-0.champion.json",
)


@dataclass(frozen=True)
class Target:
    """One piece: a module, the functions mutated in it, the tests that should kill them, how numba runs."""

    name: str
    module: str
    functions: tuple[str, ...]
    tests: tuple[str, ...]
    numba: str  # "digest" (recompile per mutant), "fixed" (one cache folder), "off" (NUMBA_DISABLE_JIT=1)
    select: str = ""  # a pytest -k expression


TARGETS = {
    t.name: t
    for t in (
        Target(
            "physics-equations",
            "cgpann/physics/equations.py",
            (
                "pack_params",
                "_sgn",
                "accelerations",
                "_rk4_step",
                "_euler_step",
                "_semi_implicit_step",
                "advance",
                "rollout_open_loop",
            ),
            ("tests/test_rules_physics.py", "tests/test_physics.py"),
            "off",
            "not mujoco and not agree and not MUJOCO and not frictionloss and not closed and not lqr",
        ),
        Target(
            "physics-base",
            "cgpann/physics/base.py",
            ("check_states", "check_forces", "check_steps", "check_network", "step_size"),
            ("tests/test_rules_checks.py",),
            "off",
        ),
        Target(
            "network-failure",
            "cgpann/network.py",
            ("failed", "network_force", "network_buffer", "key"),
            ("tests/test_rules_network.py",),
            "off",
        ),
        Target(
            "loop",
            "cgpann/loop.py",
            ("generation", "_run_chunk", "same_network", "run_search"),
            ("tests/test_rules_counting.py",),
            "off",
        ),
        Target(
            "mutation",
            "cgpann/mutation.py",
            (),
            ("tests/test_rules_mutation.py", "tests/test_mutation_es.py", "tests/test_operators.py"),
            "off",
            "(test_rules_mutation or by_hand or quantile or cannot_change or exactly_one_active or count_mode"
            " or parent_is_not"
            " or probability_mode or each_gene_kind or bad_mutation or genome_length) and not es_adapts"
            " and not es_grows",
        ),
        Target(
            "methods-search",
            "cgpann/methods/base.py",
            ("search", "seeded_start", "run_python"),
            ("tests/test_rules_methods.py", "tests/test_rules_counting.py"),
            "off",
            "not compiled",
        ),
        Target(
            "methods-neat",
            "cgpann/methods/neat.py",
            ("ask", "tell"),
            ("tests/test_rules_counting.py", "tests/test_methods.py"),
            "fixed",
            "neat",
        ),
        Target("env", "cgpann/envs.py", ("step", "reset"), ("tests/test_rules_env.py",), "fixed"),
        Target("starts", "cgpann/starts.py", (), ("tests/test_rules_starts.py",), "fixed"),
        Target(
            "study-resume",
            "analysis/study.py",
            ("load_run", "champion_problem", "scan"),
            ("tests/test_rules_study.py", "tests/test_study.py"),
            "fixed",
            "resume or corrupt or champion",
        ),
    )
}


def function_lines(path: Path, names: tuple[str, ...]) -> list[tuple[int, int]]:
    """(first, last) line of each named function or method in a module (all of it when names is empty)."""
    if not names:
        return [(1, len(path.read_text().splitlines()))]
    tree = ast.parse(path.read_text())
    spans = [
        (n.lineno, n.end_lineno)
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name in names
    ]
    missing = set(names) - {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}
    if missing:
        raise SystemExit(f"{path}: no function(s) {sorted(missing)}")
    return spans


def annotation_spans(path: Path) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """(start, end) (line, column) of every type annotation, if the module never evaluates them; else none.

    With ``from __future__ import annotations`` an annotation stays a string nobody evaluates
    (dataclasses only look for a ``ClassVar``/``InitVar`` prefix, which no operator makes), so a
    mutant inside one is equivalent by construction and only makes noise in the survivors.
    """
    tree = ast.parse(path.read_text())
    lazy = any(
        isinstance(n, ast.ImportFrom) and n.module == "__future__" and any(a.name == "annotations" for a in n.names)
        for n in tree.body
    )
    if not lazy:
        return []
    notes = []
    for n in ast.walk(tree):
        if isinstance(n, ast.arg) and n.annotation is not None:
            notes.append(n.annotation)
        elif isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.returns is not None:
            notes.append(n.returns)
        elif isinstance(n, ast.AnnAssign):
            notes.append(n.annotation)
    return [((a.lineno, a.col_offset), (a.end_lineno, a.end_col_offset)) for a in notes]


def in_annotation(pos: tuple[int, int], spans: list[tuple[tuple[int, int], tuple[int, int]]]) -> bool:
    """Whether a (line, column) position lies inside one of the annotation spans."""
    return any(a <= tuple(pos) < b for a, b in spans)


def make_copy(work: Path, commit: str = "HEAD") -> Path:
    """A fresh copy of a commit's tree (plus the data files the tests read) at work/src."""
    src = work / "src"
    if src.exists():
        shutil.rmtree(src)
    src.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", commit, "--", ".", ":!results"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    for f in DATA:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / f, src / f)
    return src


def test_command(t: Target) -> str:
    """The shell command cosmic-ray runs for each mutant of the target."""
    k = f" -k '{t.select}'" if t.select else ""
    return f"nice -n 19 {sys.executable} -m pytest -x -q -p no:cacheprovider {' '.join(t.tests)}{k}"


def mutant_id(mutation) -> str:
    """A mutant's name that is the same in every cosmic-ray session of the same module text: operator#occurrence."""
    return f"{mutation.operator_name}#{mutation.occurrence}"


def module_digest(path: Path) -> str:
    """A short SHA-256 of a module's text: mutant names (mutant_id) compare only between equal digests."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def head_commit() -> str:
    """The commit whose tree make_copy archives."""
    return subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "HEAD"], check=True, capture_output=True, text=True
    ).stdout.strip()


def run_target(t: Target, work: Path, sample: int | None, seed: int, previous: dict | None = None) -> dict:
    """Init, filter, sample and execute one target with cosmic-ray; return its summary.

    With ``previous`` (this target's entry of an earlier run on the same module text, see resumable)
    only mutants not run then are candidates, and the summary returned adds the new ones to it.
    """
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkResult

    twork = work / t.name
    twork.mkdir(parents=True, exist_ok=True)
    tree = head_commit()  # before the copy: a commit made while the target runs is not its tree
    src = make_copy(twork, tree)
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    if t.numba == "off":
        env["NUMBA_DISABLE_JIT"] = "1"
    elif t.numba == "fixed":
        env["NUMBA_CACHE_DIR"] = str(twork / "numba-cache")
    config = twork / "cosmic-ray.toml"
    config.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{t.module}"\n'
        f"timeout = {600.0 if t.numba == 'digest' else 180.0}\n"  # a hanging mutant counts as killed
        "excluded-modules = []\n"
        f'test-command = "{test_command(t)}"\n\n'
        '[cosmic-ray.distributor]\nname = "local"\n'
    )
    session = twork / "session.sqlite"
    session.unlink(missing_ok=True)
    cr = [str(Path(sys.executable).parent / "cosmic-ray")]
    subprocess.run([*cr, "init", str(config), str(session)], cwd=src, env=env, check=True)
    spans = function_lines(src / t.module, t.functions)
    notes = annotation_spans(src / t.module)
    digest = module_digest(src / t.module)
    if previous is not None and previous.get("module_digest") != digest:
        raise ValueError(f"{t.name}: the earlier entry is of another text of {t.module}; it cannot be resumed")
    done = set(previous["ran"]) if previous is not None else set()
    excluded = re.compile("|".join(EXCLUDED_OPERATORS))
    with use_db(str(session), WorkDB.Mode.open) as db:
        items = list(db.pending_work_items)
        kept, candidates = [], []
        for item in items:
            m = item.mutations[0]
            inside = any(a <= m.start_pos[0] <= b for a, b in spans)
            if not inside or excluded.match(m.operator_name) or in_annotation(m.start_pos, notes):
                db.set_result(item.job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output="filtered"))
            else:
                kept.append(item)
                if mutant_id(m) not in done:
                    candidates.append(item)
        chosen = (
            candidates
            if sample is None or sample >= len(candidates)
            else random.Random(seed).sample(candidates, sample)
        )
        chosen_ids = {i.job_id for i in chosen}
        for item in kept:
            if item.job_id not in chosen_ids:
                db.set_result(item.job_id, WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output="not sampled"))
    print(
        f"{t.name}: {len(items)} mutants, {len(kept)} after filters, {len(done)} run before, running {len(chosen)}",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    subprocess.run([*cr, "exec", str(config), str(session)], cwd=src, env=env, check=True)
    seconds = time.perf_counter() - t0
    counts = {"killed": 0, "survived": 0, "incompetent": 0, "other": 0}
    survivors, ran = [], []
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if item.job_id not in chosen_ids:
                continue
            m = item.mutations[0]
            ran.append(mutant_id(m))
            if result.worker_outcome != WorkerOutcome.NORMAL:
                counts["other"] += 1
            elif result.test_outcome == TestOutcome.SURVIVED:
                counts["survived"] += 1
                survivors.append(
                    {"job": item.job_id, "operator": m.operator_name, "line": m.start_pos[0], "diff": result.diff}
                )
            elif result.test_outcome == TestOutcome.INCOMPETENT:
                counts["incompetent"] += 1
            else:
                counts["killed"] += 1
    date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    batch = {"tree": tree, "seed": seed, "run": len(chosen), "seconds": round(seconds, 1), "date": date}
    batch["test_command"] = test_command(t)
    if previous is not None:
        for k in counts:
            counts[k] += previous[k]
        survivors += previous["survivors"]
        ran = previous["ran"] + ran
        seconds += previous["seconds"]
    survivors.sort(key=lambda s: s["line"])
    batches = (previous.get("batches", []) if previous is not None else []) + [batch]
    return {
        "target": t.name,
        "module": t.module,
        "module_digest": digest,
        "functions": list(t.functions),
        "test_command": test_command(t),
        "numba": t.numba,
        "mutants": len(items),
        "after_filters": len(kept),
        "run": len(ran),
        "sample_seed": seed,
        **counts,
        "seconds": round(seconds, 1),
        "seconds_per_mutant": round(seconds / max(len(ran), 1), 1),
        "survivors": survivors,
        "date": date,
        "tree": batch["tree"],
        "batches": batches,
        "ran": ran,
    }


def committed_digest(module: str) -> str:
    """module_digest of the module's text at HEAD (what make_copy mutates)."""
    text = subprocess.run(["git", "-C", str(REPO), "show", f"HEAD:{module}"], check=True, capture_output=True).stdout
    return hashlib.sha256(text).hexdigest()[:16]


def adopt(results: dict, name: str, entry: dict) -> None:
    """Make entry the target's current one; a current entry it does not extend moves to results["earlier"]."""
    prev = results["targets"].get(name)
    ran = prev.get("ran") if prev is not None else None
    extends = bool(ran) and entry.get("ran", [])[: len(ran)] == ran
    if prev is not None and prev != entry and not extends:
        results.setdefault("earlier", {}).setdefault(name, []).append(prev)
    results["targets"][name] = entry


def with_trees(results: dict) -> dict:
    """Give every target entry without a ``tree`` the commit the file's versions name (entries written before it)."""
    commit = results.get("versions", {}).get("git_commit")
    for entry in [*results.get("targets", {}).values(), *sum(results.get("earlier", {}).values(), [])]:
        entry.setdefault("tree", commit)
    return results


def _trees(r: dict) -> str:
    trees = list(dict.fromkeys(b["tree"] for b in r.get("batches", []))) or [r.get("tree")]
    return ", ".join(f"`{(c or '?')[:8]}`" for c in trees)


def _row(name: str, r: dict, t: Target | None) -> str:
    fns = ", ".join(r.get("functions") or (t.functions if t else ())) or "all"
    return (
        f"| {name} | `{r['module']}` ({fns}) | {_trees(r)} | {r['mutants']} | {r['after_filters']} | "
        f"{r['run']} | {r['killed']} | {r['survived']} | {r['incompetent']} | {r['other']} | "
        f"{r['seconds_per_mutant']} | {r['date']} |"
    )


def _survivors(name: str, r: dict, reasons: dict) -> list[str]:
    lines = []
    for s in r["survivors"]:
        why = reasons.get(f"{name}:{s['job'][:8]}", "not yet examined")
        diff = "\n".join(ln for ln in (s["diff"] or "").splitlines() if ln[:1] in "+-" and ln[:3] not in ("+++", "---"))
        lines += [
            f"- line {s['line']}, {s['operator'].split('/')[-1]} (job {s['job'][:8]}): {why}",
            "",
            "  ```diff",
            *[f"  {ln}" for ln in diff.splitlines()],
            "  ```",
            "",
        ]
    return lines


def report(results: dict, reasons: dict) -> str:
    """The survivors report as markdown."""
    v = results.get("versions", {})
    head = (
        "| target | module (functions) | tree | mutants | after filters | run | killed | survived | incompetent "
        "| other | s / mutant | date |"
    )
    rule = "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"
    lines = [
        "# Mutation testing: survivors report",
        "",
        "Written by `python -m analysis.mutation_testing` (cosmic-ray; see the module docstring). Last run: "
        f"cosmic-ray {v.get('cosmic-ray')}, python {v.get('python')}, numpy {v.get('numpy')}, "
        f"numba {v.get('numba')}, mujoco {v.get('mujoco')}. Each row names the tree (commit) its mutants were made "
        "from; a survivor's line number is a line of that tree's module.",
        "",
        head,
        rule,
    ]
    for name, t in TARGETS.items():
        r = results["targets"].get(name)
        if r is None:
            lines.append(f"| {name} | `{t.module}` ({', '.join(t.functions) or 'all'}) | | not run | | | | | | | | |")
        else:
            lines.append(_row(name, r, t))
    stale = [name for name in results["targets"] if name not in TARGETS]
    for name in stale:
        lines.append(_row(name, results["targets"][name], None) + " (no longer a target)")
    notes = [f"- {name}: {r['note']}" for name, r in results["targets"].items() if r.get("note")]
    if notes:
        lines += ["", *notes]
    sampled = []
    for name, r in results["targets"].items():
        if r["run"] < r["after_filters"]:
            seeds = sorted({b["seed"] for b in r.get("batches", [])} or {r["sample_seed"]})
            sampled.append(f"{name} {r['run']} of {r['after_filters']} (seed {', '.join(map(str, seeds))})")
    if sampled:
        lines += [
            "",
            "Sampled (`--sample N --seed S`: N mutants drawn with random.Random(S) from those not run before): "
            + "; ".join(sampled)
            + ". The rest of each target remains to run (the same command again adds to the entry while the module's "
            "text is the same).",
        ]
    missing = [name for name in TARGETS if name not in results["targets"]]
    if missing:
        lines += ["", "Not run yet: " + ", ".join(missing) + "."]
    lines += ["", "Commands (each target's tests, run in a copy of the tree for every mutant):", ""]
    for name, r in results["targets"].items():
        commands = list(dict.fromkeys(b.get("test_command") or r["test_command"] for b in r.get("batches", [])))
        for c in commands or [r["test_command"]]:
            lines.append(f"- {name} (numba {r['numba']}): `{c}`")
    lines += ["", "## Survivors", ""]
    for name, r in results["targets"].items():
        if r["survivors"]:
            lines += [f"### {name}", "", *_survivors(name, r, reasons)]
    earlier = results.get("earlier", {})
    if earlier:
        lines += [
            "## Earlier trees",
            "",
            "Entries of targets run again on a later tree (their module's text changed since), kept as they were.",
            "",
            head,
            rule,
            *[_row(name, r, TARGETS.get(name)) for name, rs in earlier.items() for r in rs],
            "",
        ]
        for name, rs in earlier.items():
            for r in rs:
                if r["survivors"]:
                    lines += [f"### {name} (tree {_trees(r)})", "", *_survivors(name, r, reasons)]
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the chosen targets and rewrite the report."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", nargs="+", choices=list(TARGETS), help="default: all")
    ap.add_argument("--sample", type=int, help="mutants per target (default: all after filters)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", type=Path, default=Path("runs/mutation"), help="scratch folder (copies, sessions)")
    ap.add_argument("--out", type=Path, default=Path("results/mutation"), help="results.json and report.md")
    ap.add_argument("--list", action="store_true", help="list the targets and their test commands")
    ap.add_argument("--report-only", action="store_true", help="rewrite report.md from results.json")
    ap.add_argument("--merge", type=Path, nargs="+", default=[], help="add the targets of other results.json files")
    args = ap.parse_args(argv)
    if args.list:
        for t in TARGETS.values():
            print(f"{t.name}: {t.module} ({', '.join(t.functions) or 'all'}) <- {test_command(t)}")
        return 0
    if args.sample is not None and args.sample < 1:
        ap.error(f"--sample must be a positive number of mutants; got {args.sample}")
    args.out.mkdir(parents=True, exist_ok=True)
    store = args.out / "results.json"
    results = with_trees(json.loads(store.read_text())) if store.exists() else {"targets": {}}
    reasons_file = args.out / "reasons.json"
    reasons = json.loads(reasons_file.read_text()) if reasons_file.exists() else {}
    for other in args.merge:
        more = with_trees(json.loads(other.read_text()))
        for name, entry in more["targets"].items():
            adopt(results, name, entry)
        write_json(store, results)
        print(f"merged {', '.join(more['targets'])} from {other}", file=sys.stderr)
    if not args.report_only and not args.merge:
        import importlib.metadata

        results["versions"] = {
            **versions(),
            "cosmic-ray": importlib.metadata.version("cosmic-ray"),
            "python": platform.python_version(),
        }
        for name in args.targets or list(TARGETS):
            t = TARGETS[name]
            prev = results["targets"].get(name)
            resume = prev is not None and prev.get("module_digest") == committed_digest(t.module) and prev.get("ran")
            entry = run_target(t, args.work.resolve(), args.sample, args.seed, prev if resume else None)
            entry["versions"] = results["versions"]
            adopt(results, name, entry)
            write_json(store, results)
            (args.out / "report.md").write_text(report(results, reasons))
    (args.out / "report.md").write_text(report(results, reasons))
    wrote = [args.out / "report.md"] if args.report_only and not args.merge else [store, args.out / "report.md"]
    print(f"wrote {' and '.join(map(str, wrote))}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
