"""analysis.mutation_testing's bookkeeping: nothing computed is lost, and the report says what ran where.

No mutant is run here (cosmic-ray is not needed): entries are built by hand.
"""

from __future__ import annotations

import json

import pytest

from analysis import mutation_testing as mt


def entry(ran: list[str], tree: str | None = "abc12345", survivors: list | None = None, **kw) -> dict:
    """A target entry as run_target writes it (the fields the bookkeeping reads)."""
    e = {
        "target": "starts",
        "module": "cgpann/starts.py",
        "functions": [],
        "test_command": "pytest x",
        "numba": "fixed",
        "mutants": 10,
        "after_filters": 8,
        "run": len(ran),
        "sample_seed": 0,
        "killed": len(ran) - len(survivors or []),
        "survived": len(survivors or []),
        "incompetent": 0,
        "other": 0,
        "seconds": 1.0,
        "seconds_per_mutant": 1.0,
        "survivors": survivors or [],
        "date": "2026-12-17 16:00 UTC",
        "ran": ran,
        "batches": [{"tree": tree, "seed": 0, "run": len(ran), "seconds": 1.0, "date": "d"}],
        **kw,
    }
    if tree is not None:
        e["tree"] = tree
    return e


def test_an_entry_that_extends_the_current_one_replaces_it():
    results = {"targets": {"starts": entry(["A#0", "B#1"])}}
    mt.adopt(results, "starts", entry(["A#0", "B#1", "C#0"]))
    assert results["targets"]["starts"]["ran"] == ["A#0", "B#1", "C#0"] and "earlier" not in results


def test_an_entry_of_another_module_text_keeps_the_old_one_as_earlier():
    old = entry(["A#0", "B#1"], tree="old00000")
    results = {"targets": {"starts": old}}
    mt.adopt(results, "starts", entry(["C#0"], tree="new00000"))
    assert results["targets"]["starts"]["tree"] == "new00000"
    assert results["earlier"]["starts"] == [old]
    mt.adopt(results, "starts", results["targets"]["starts"])  # the same entry again (a repeated --merge)
    assert results["earlier"]["starts"] == [old]


def test_an_entry_written_before_mutant_names_were_recorded_is_kept_as_earlier():
    legacy = entry([], tree=None)
    del legacy["ran"]
    results = mt.with_trees({"targets": {"starts": legacy}, "versions": {"git_commit": "13d3919d"}})
    assert results["targets"]["starts"]["tree"] == "13d3919d"  # the commit the file's versions name
    mt.adopt(results, "starts", entry(["A#0"]))
    assert results["earlier"]["starts"][0]["tree"] == "13d3919d"


def test_the_report_lists_every_entry_its_tree_and_each_survivors_reason():
    s1 = {"job": "aaaaaaaa1111", "operator": "core/NumberReplacer", "line": 30, "diff": "-    x = 1\n+    x = 2\n"}
    s2 = {"job": "bbbbbbbb2222", "operator": "core/AddNot", "line": 12, "diff": "-    if a:\n+    if not a:\n"}
    results = {
        "targets": {"starts": entry(["A#0", "B#0"], tree="new00000", survivors=[s1])},
        "earlier": {"starts": [entry(["A#0"], tree="old00000", survivors=[s2])]},
        "versions": {},
    }
    text = mt.report(results, {"starts:aaaaaaaa": "equivalent: a test reason", "starts:bbbbbbbb": "killed since: t"})
    assert "| starts | `cgpann/starts.py` (all) | `new00000` | 10 | 8 | 2 | 1 | 1 |" in text
    assert "`old00000`" in text and "## Earlier trees" in text
    assert "line 30, NumberReplacer (job aaaaaaaa): equivalent: a test reason" in text
    assert "line 12, AddNot (job bbbbbbbb): killed since: t" in text
    assert "+    x = 2" in text
    for name in mt.TARGETS:
        if name != "starts":
            assert f"| {name} |" in text and name in text.split("Not run yet:")[1]
    assert "starts 2 of 8 (seed 0)" in text


def test_a_results_file_is_rewritten_without_losing_targets(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"targets": {"starts": entry(["A#0"])}, "versions": {}}))
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"targets": {"env": entry(["E#0"]) | {"module": "cgpann/envs.py"}}, "versions": {}}))
    assert mt.main(["--out", str(out), "--merge", str(other)]) == 0
    got = json.loads((out / "results.json").read_text())
    assert set(got["targets"]) == {"starts", "env"}
    assert "| env | `cgpann/envs.py`" in (out / "report.md").read_text()


def test_a_sample_must_be_positive(tmp_path):
    with pytest.raises(SystemExit):
        mt.main(["--out", str(tmp_path), "--sample", "0", "--targets", "starts"])


LAZY = """from __future__ import annotations

LIMIT: int | None = 3


def f(x: float | None, n: int = 2) -> tuple[int, ...]:
    y: list[int] = [n + 1]
    return (x + 1, y)
"""


def test_annotation_spans_cover_the_annotations_and_nothing_else(tmp_path):
    """Positions counted by hand in LAZY: inside each annotation yes; defaults, values and the body no."""
    p = tmp_path / "m.py"
    p.write_text(LAZY)
    spans = mt.annotation_spans(p)
    # int, None; float, None, int, tuple, int, ...; list, int
    inside = [(3, 7), (3, 13), (6, 9), (6, 17), (6, 26), (6, 38), (6, 44), (6, 49), (7, 7), (7, 12)]
    # the value 3; the name f, the default 2, the arrow; n + 1; x + 1
    outside = [(3, 20), (6, 4), (6, 32), (6, 35), (7, 20), (8, 14)]
    assert all(mt.in_annotation(pos, spans) for pos in inside)
    assert not any(mt.in_annotation(pos, spans) for pos in outside)


def test_a_module_that_evaluates_its_annotations_keeps_its_annotation_mutants(tmp_path):
    """Without the __future__ import an annotation is evaluated at definition: its mutants are real."""
    p = tmp_path / "m.py"
    p.write_text(LAZY.replace("from __future__ import annotations\n", ""))
    assert mt.annotation_spans(p) == []
