"""analysis/ has no import circle, and the paper's published figures stand only in analysis/paper.py.

Both rules are read off the source with ``ast`` (no module is imported): an import
inside a function counts like one at the top, since either closes a circle once the
function runs; a published figure is an int literal equal to one of analysis/paper.py's
Table IV or Section VIII figures.
"""

from __future__ import annotations

import ast
from pathlib import Path

from analysis.paper import LITERATURE_TABLE_IV, PAPER_GENERALIZATION

ROOT = Path(__file__).resolve().parents[1]


def analysis_imports(folder: Path) -> dict[str, set[str]]:
    """Module name -> the analysis modules it imports (module or function level)."""
    mods = {p.stem for p in folder.glob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m in mods:
        for node in ast.walk(ast.parse((folder / f"{m}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and node.module == "analysis":
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("analysis."):
                targets = [node.module.split(".")[1]]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".")[1] for a in node.names if a.name.startswith("analysis.")]
            else:
                continue
            graph[m] |= {t for t in targets if t in mods and t != m}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import path that returns to its start, as the list of modules on it (each circle once per start)."""
    found = []

    def walk(path: list[str]) -> None:
        for nxt in sorted(graph[path[-1]]):
            if nxt == path[0]:
                found.append([*path, nxt])
            elif nxt not in path and nxt > path[0]:  # a circle is reported from its smallest module only
                walk([*path, nxt])

    for m in sorted(graph):
        walk([m])
    return found


def test_circle_finder_finds_a_planted_circle():
    """The finder itself: a -> b -> c -> a (one edge at function level) is found, a tree is not."""
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert circles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_analysis_has_no_import_circle():
    """No module of analysis/ reaches itself through its imports (e.g. cells never import the study)."""
    graph = analysis_imports(ROOT / "analysis")
    assert "cells" in graph and "study" in graph["sweep"]  # the graph is read (a known edge is there)
    assert circles(graph) == []


def test_published_figures_stand_only_in_paper_py():
    """Table IV's published figures and the Section VIII mean appear as literals nowhere in code but paper.py."""
    figures = {*LITERATURE_TABLE_IV.values(), PAPER_GENERALIZATION}
    assert {3600, 954, 532} <= figures  # the figures the rule is about (facts.md section 4)
    hits = []
    for path in sorted([*(ROOT / "analysis").rglob("*.py"), *(ROOT / "cgpann").rglob("*.py")]):
        if path == ROOT / "analysis" / "paper.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and type(node.value) is int and node.value in figures:
                hits.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value}")
    assert hits == []
