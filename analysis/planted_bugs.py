"""Plant the bugs of issue 27 one at a time in a scratch clone, run the rule tests, revert: which test fails.

    git clone -q . /tmp/plant && cd /tmp/plant && python -m analysis.planted_bugs [--only ID ...] [--no-baseline]
                                                        [--no-x] [--out FILE.json] [--logs DIR] [--list]

Issue 27's demonstration that each bug of its table (and a few variants) fails a rule test that is
not a committed-run reproduction; the record of a run is results/mutation/planted.md. Not in CI.

CLONE is a scratch clone (never a worktree with work in it): the script refuses to start
unless ``git status --porcelain`` is empty, applies each plant as exact string replacements
(each old string must occur exactly once in its file, so a stale pattern fails loudly),
runs ``python -m pytest FILES -x -q -p no:cacheprovider -rf [-k SELECT]``, keeps the FAILED
lines and the first ``E `` line, restores the files with ``git checkout -- FILE`` and checks
the tree is clean again. A committed-run reproduction is never a catching test here
(tests/test_reproduce.py is refused).

Numba modes per plant (as analysis/mutation_testing.py): ``off`` runs with
NUMBA_DISABLE_JIT=1 (the tests need only the analytic backend or scripted episodes: the
same arithmetic, no compile); ``fixed`` keeps JIT on with one NUMBA_CACHE_DIR outside the
clone (the plant is in a module without numba functions, so the cache stays valid and is
warmed by the baseline; valid because numba revalidates a cached function against its own
file, and the plant's file either has no numba function or, for the compiled-loop plants run
with JIT on (2a-jit, 3a-jit), is the file of the functions the tests compile; a plant in a
function inlined into another file's cached function, e.g. network.failed, would need a fresh
cache, so those run with JIT off). First, unless ``--no-baseline``, every distinct test command runs
on the clean tree: a plant counts as caught only if its command passes there and fails
(pytest exit 1 with a FAILED line) on the plant; any other exit (collection error, a
plant that breaks imports) is reported as an error, not a catch.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPRODUCTIONS = ("tests/test_reproduce.py",)
FIXED_CACHE = Path("runs/planted-numba-cache").resolve()  # under runs/ (git ignores it): the clone stays clean


@dataclass(frozen=True)
class Plant:
    """One planted bug: its edits (file, old, new), the tests to run, a -k selection, the numba mode."""

    id: str
    bug: str
    edits: tuple[tuple[str, str, str], ...]
    tests: tuple[str, ...]
    select: str = ""
    numba: str = "off"  # "off" | "fixed" (see the module docstring)
    note: str = ""


GOAL_STOP_C = (
    "cgpann/loop.py",
    "        if st.solved or st.counted >= es.max_evals:\n            break\n    st.generations += 1\n",
    "        if st.counted >= es.max_evals:\n            break\n    st.generations += 1\n",
)
GOAL_STOP_PY = (
    "cgpann/methods/base.py",
    "            if (fit >= goal if not damping else solved) or counted >= max_evals:\n"
    "                done = True\n                break\n",
    "            if fit >= goal if not damping else solved:\n                done = True\n"
    "            if counted >= max_evals:\n                done = True\n                break\n",
)
SKIP_WEIGHTS_C = (
    "cgpann/loop.py",
    "            if src[a, j, c] != src[b, j, c] or wts[a, j, c] != wts[b, j, c]:\n",
    "            if src[a, j, c] != src[b, j, c]:\n",
)
SKIP_WEIGHTS_PY = (
    "cgpann/network.py",
    "            self.sources[used],\n            self.weights[used],\n",
    "            self.sources[used],\n",
)
SKIP_PER_EVAL_C = (
    "cgpann/loop.py",
    "    skip = bool(skip_identical and not per_eval and not random_search)\n",
    "    skip = bool(skip_identical and not random_search)\n",
)
SKIP_PER_EVAL_PY = (
    "cgpann/methods/base.py",
    '            elif start is not None and skip == "parent":\n',
    '            elif skip == "parent":\n',
)
KNOWN_PER_EVAL_PY = (
    "cgpann/methods/base.py",
    '            if start is not None and skip == "known" and getattr(cand, "known_fitness", None) is not None:\n',
    '            if skip == "known" and getattr(cand, "known_fitness", None) is not None:\n',
)
COUNTING = ("tests/test_rules_counting.py",)
METHODS = ("tests/test_rules_methods.py", "tests/test_rules_counting.py")
PHYSICS_ANALYTIC = "not mujoco and not agree"

PLANTS = (
    Plant(
        "1",
        "Coulomb sign at rest sgn(0) = +1, analytic only",
        (
            (
                "cgpann/physics/equations.py",
                "    if v > 0.0:\n        return 1.0\n",
                "    if v >= 0.0:\n        return 1.0\n",
            ),
        ),
        ("tests/test_rules_physics.py",),
        PHYSICS_ANALYTIC,
    ),
    Plant(
        "1m",
        "the same on the MuJoCo side (its Coulomb passive callback: sgn(0) = +1)",
        (
            (
                "cgpann/physics/mujoco_backend.py",
                "            if v > 0.0:\n                frc[0] -= mus[i, 3]\n",
                "            if v >= 0.0:\n                frc[0] -= mus[i, 3]\n",
            ),
        ),
        ("tests/test_rules_physics.py",),
        "mujoco and not agree",
        "fixed",
    ),
    Plant("2", "evaluate the rest of the generation after the goal, both loops", (GOAL_STOP_C, GOAL_STOP_PY), COUNTING),
    Plant("2a", "the same, compiled loop only (loop.generation)", (GOAL_STOP_C,), COUNTING),
    Plant("2a-jit", "2a with numba on (the compiled generation itself)", (GOAL_STOP_C,), COUNTING, "compiled", "fixed"),
    Plant(
        "2c",
        "the same inside a weight tuning of the compiled loop's driver (loop.py, the tuning's goal stop)",
        (
            (
                "cgpann/loop.py",
                '            if st["solved"] or st["counted"] >= es.max_evals:\n                over = True\n',
                '            if st["counted"] >= es.max_evals:\n                over = True\n',
            ),
        ),
        ("tests/test_hybrid.py",),
        "goal_stops or budget_is_exact",
    ),
    Plant("2b", "the same, Python loop only (methods.base.search)", (GOAL_STOP_PY,), METHODS, "not compiled"),
    Plant("3", "identical-network skip ignores weights, both sides", (SKIP_WEIGHTS_C, SKIP_WEIGHTS_PY), COUNTING),
    Plant("3a", "the same, compiled side only (loop.same_network)", (SKIP_WEIGHTS_C,), COUNTING),
    Plant(
        "3a-jit",
        "3a with numba on (the compiled same_network itself)",
        (SKIP_WEIGHTS_C,),
        COUNTING,
        "compiled",
        "fixed",
    ),
    Plant(
        "3b",
        "the same, Python side only (Network.key)",
        (SKIP_WEIGHTS_PY,),
        ("tests/test_rules_network.py", "tests/test_rules_counting.py"),
        "not compiled",
    ),
    Plant(
        "4",
        "skip also fires with a start drawn per evaluation, both loops",
        (SKIP_PER_EVAL_C, SKIP_PER_EVAL_PY),
        COUNTING,
    ),
    Plant("4a", "the same, compiled side only (loop.run_search)", (SKIP_PER_EVAL_C,), COUNTING),
    Plant(
        "4b",
        "the same, Python side only (methods.base.search, ES parent skip)",
        (SKIP_PER_EVAL_PY,),
        METHODS,
        "not compiled",
    ),
    Plant(
        "4c",
        "the same for NEAT's known-fitness skip (methods.base.search)",
        (KNOWN_PER_EVAL_PY,),
        METHODS,
        "not compiled",
    ),
    Plant(
        "5",
        "NEAT evaluation order reversed (NEAT.ask)",
        (
            (
                "cgpann/methods/neat.py",
                "        self._pending = list(self.population.population.items())\n",
                "        self._pending = list(self.population.population.items())[::-1]\n",
            ),
        ),
        COUNTING,
        "neat",
    ),
    Plant(
        "6",
        "truncated also set on a failure: the failing decision counted (envs.step)",
        (
            (
                "cgpann/envs.py",
                "        if not fell:\n            self._decisions += 1\n"
                "        truncated = not fell and self._decisions >= self.task.goal\n",
                "        self._decisions += 1\n        truncated = self._decisions >= self.task.goal\n",
            ),
        ),
        ("tests/test_rules_env.py",),
        numba="fixed",
    ),
    Plant(
        "6b",
        "truncated = fell or goal (envs.step)",
        (
            (
                "cgpann/envs.py",
                "        truncated = not fell and self._decisions >= self.task.goal\n",
                "        truncated = fell or self._decisions >= self.task.goal\n",
            ),
        ),
        ("tests/test_rules_env.py",),
        numba="fixed",
    ),
    Plant(
        "7",
        "Gruau x_dot half-range 1.35 -> 1.0 (starts.GRUAU_HALF_RANGES)",
        (("cgpann/starts.py", '"x_dot": 1.35,', '"x_dot": 1.0,'),),
        ("tests/test_rules_starts.py",),
        numba="fixed",
    ),
    Plant(
        "8",
        "resume no longer checks for a missing champion (study.scan loads runs with champion=False)",
        (
            (
                "analysis/study.py",
                "                finished[storage][s] = load_run(p, c.config, s)\n",
                "                finished[storage][s] = load_run(p, c.config, s, champion=False)\n",
            ),
        ),
        ("tests/test_rules_study.py",),
        numba="fixed",
    ),
    Plant(
        "8b",
        "the missing-champion check alone removed (study.load_run)",
        (
            (
                "analysis/study.py",
                "    if champion and not cp.exists():\n"
                '        raise CorruptRun(f"{path}: its champion file is missing")\n',
                "",
            ),
        ),
        ("tests/test_rules_study.py",),
        numba="fixed",
    ),
    Plant(
        "9",
        "abs dropped on theta2 in the failure test (network.failed)",
        (
            (
                "cgpann/network.py",
                "and abs(state[4]) <= angle_limit\n",
                "and state[4] <= angle_limit\n",
            ),
        ),
        ("tests/test_rules_network.py", "tests/test_rules_physics.py"),
        PHYSICS_ANALYTIC,
    ),
    Plant(
        "10",
        "RK4 substeps 2 -> 1 (physics.base.DEFAULT_SUBSTEPS)",
        (("cgpann/physics/base.py", 'DEFAULT_SUBSTEPS = {"rk4": 2,', 'DEFAULT_SUBSTEPS = {"rk4": 1,'),),
        ("tests/test_rules_physics.py",),
        PHYSICS_ANALYTIC,
    ),
)


@dataclass
class Outcome:
    """What one pytest command gave."""

    rc: int
    seconds: float
    failed: list[str] = field(default_factory=list)
    e_line: str = ""
    summary: str = ""


def git(*args: str) -> str:
    """Run git in the current directory, return its stdout."""
    return subprocess.run(["git", *args], check=True, capture_output=True, text=True).stdout


def assert_clean(when: str) -> None:
    """Stop unless the work tree has no changes (untracked ignored files such as .venv do not count)."""
    status = git("status", "--porcelain")
    if status.strip():
        raise SystemExit(f"work tree not clean {when}:\n{status}")


def command(p: Plant, first_only: bool = True) -> list[str]:
    """The pytest command of a plant (``-x`` unless first_only is False)."""
    bad = [t for t in p.tests if t in REPRODUCTIONS]
    if bad:
        raise SystemExit(f"plant {p.id}: {bad} is a committed-run reproduction, not a catching test")
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        *p.tests,
        *(["-x"] if first_only else []),
        "-q",
        "-p",
        "no:cacheprovider",
        "-rf",
    ]
    return cmd + (["-k", p.select] if p.select else [])


def environment(p: Plant) -> dict[str, str]:
    """The environment of a plant's run: JIT off, or on with the fixed cache folder."""
    env = dict(os.environ)
    if p.numba == "off":
        env["NUMBA_DISABLE_JIT"] = "1"
    elif p.numba == "fixed":
        env.pop("NUMBA_DISABLE_JIT", None)
        env["NUMBA_CACHE_DIR"] = str(FIXED_CACHE)
    else:
        raise SystemExit(f"plant {p.id}: unknown numba mode {p.numba!r}")
    return env


def run(p: Plant, log: Path, first_only: bool = True) -> Outcome:
    """Run a plant's tests; keep the FAILED lines and the first E line (cut to 300 characters)."""
    t0 = time.perf_counter()
    proc = subprocess.run(command(p, first_only), env=environment(p), capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    out = proc.stdout + proc.stderr
    log.write_text(out)
    lines = out.splitlines()
    failed = [ln for ln in lines if ln.startswith("FAILED ") or ln.startswith("ERROR ")]
    e_line = next((ln.rstrip() for ln in lines if ln.startswith("E ")), "")
    e_line = e_line if len(e_line) <= 300 else e_line[:297] + "..."
    summary = next((ln for ln in reversed(lines) if ln.strip()), "")
    return Outcome(proc.returncode, round(seconds, 1), failed, e_line, summary)


def apply(edits: tuple[tuple[str, str, str], ...]) -> None:
    """Apply exact replacements, each old string occurring exactly once in its file."""
    for path, old, new in edits:
        text = Path(path).read_text()
        n = text.count(old)
        if n != 1:
            raise SystemExit(f"{path}: the pattern occurs {n} times, not once (stale plant?):\n{old}")
        Path(path).write_text(text.replace(old, new))


def revert(edits: tuple[tuple[str, str, str], ...]) -> None:
    """Restore the planted files from the index."""
    git("checkout", "--", *sorted({path for path, _, _ in edits}))


def main(argv: list[str] | None = None) -> int:
    """Baseline every distinct command on the clean tree, then plant, run and revert each bug."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="plant ids to run (default: all)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the clean-tree runs")
    ap.add_argument("--out", type=Path, default=Path("runs/planted_bugs.json"))
    ap.add_argument("--logs", type=Path, default=Path("runs/planted-logs"))
    ap.add_argument("--no-x", action="store_true", help="run without -x: every failing test of a plant")
    ap.add_argument("--list", action="store_true", help="print the plants and their commands, run nothing")
    args = ap.parse_args(argv)
    plants = [p for p in PLANTS if not args.only or p.id in args.only]
    if args.list:
        for p in plants:
            print(p.id, p.bug, "|", " ".join(command(p, not args.no_x)[1:]), "| numba", p.numba)
        return 0
    assert_clean("at the start")
    args.logs.mkdir(parents=True, exist_ok=True)
    doc = {
        "commit": git("rev-parse", "HEAD").strip(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
        "python": sys.version.split()[0],
        "machine": platform.platform(),
        "load_at_start": os.getloadavg(),
        "first_failure_only": not args.no_x,
        "baseline": {},
        "plants": [],
    }
    if not args.no_baseline:
        seen = set()
        for p in plants:
            key = (p.tests, p.select, p.numba)
            if key in seen:
                continue
            seen.add(key)
            o = run(p, args.logs / f"baseline-{p.id}.log", not args.no_x)
            doc["baseline"][" ".join(command(p, not args.no_x)[3:]) + f" [numba {p.numba}]"] = o.__dict__
            print(f"baseline ({p.id}'s command, numba {p.numba}): rc {o.rc}, {o.seconds} s, {o.summary}", flush=True)
            if o.rc != 0:
                raise SystemExit(f"the clean tree fails {command(p)}: see {args.logs}/baseline-{p.id}.log")
    missed = 0
    for p in plants:
        load = os.getloadavg()[0]
        apply(p.edits)
        try:
            o = run(p, args.logs / f"plant-{p.id}{'-all' if args.no_x else ''}.log", not args.no_x)
        finally:
            revert(p.edits)
        assert_clean(f"after reverting plant {p.id}")
        caught = o.rc == 1 and bool(o.failed)
        missed += not caught
        doc["plants"].append(
            {
                "id": p.id,
                "bug": p.bug,
                "edits": [{"file": f, "old": a, "new": b} for f, a, b in p.edits],
                "command": " ".join(command(p, not args.no_x)[3:]),
                "numba": p.numba,
                "load_1min": round(load, 2),
                "caught": caught,
                **o.__dict__,
            }
        )
        print(
            f"plant {p.id}: {'caught' if caught else 'NOT CAUGHT'} rc {o.rc}, {o.seconds} s, load {load:.1f}",
            flush=True,
        )
        for ln in o.failed:
            print("   ", ln)
        print("   ", o.e_line, flush=True)
        args.out.write_text(json.dumps(doc, indent=1))
    doc["finished"] = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    args.out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {args.out}; {len(plants) - missed} of {len(plants)} plants caught")
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
