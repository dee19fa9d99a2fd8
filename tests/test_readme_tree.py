"""The README's "What is where" table names every module of the tree, and names only paths that exist."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def table_paths() -> list[str]:
    """The backquoted paths of the first column of the README's "What is where" table."""
    text = (ROOT / "README.md").read_text()
    table = text.split("## What is where", 1)[1].split("\n## ", 1)[0]
    paths = []
    for line in table.splitlines():
        if line.startswith("| `"):
            paths += re.findall(r"`([^`]+)`", line.split("|")[1])
    return paths


def covered(module: str, paths: list[str]) -> bool:
    """A module is named by its own path, a folder path that holds it, or a glob."""
    return any(module == p or (p.endswith("/") and module.startswith(p)) or Path(module).match(p) for p in paths)


def test_every_module_is_in_the_table():
    paths = table_paths()
    modules = [
        str(p.relative_to(ROOT))
        for top in ("cgpann", "analysis")
        for p in sorted((ROOT / top).rglob("*.py"))
        if p.name != "__init__.py"
    ]
    missing = [m for m in modules if not covered(m, paths)]
    assert not missing, f"modules the README's What is where table does not name: {missing}"


def test_every_path_in_the_table_exists():
    absent = [p for p in table_paths() if not list(ROOT.glob(p.rstrip("/")))]
    assert not absent, f"the What is where table names paths that do not exist: {absent}"
