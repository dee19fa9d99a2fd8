"""The study's resume rule: a run counts only with its champion, so a run whose champion is missing is re-run."""

from __future__ import annotations

import json

import pytest

from analysis import study
from cgpann.methods.cgpann import CGPANNConfig

TINY = ["--sizes", "3", "--goal", "200", "--max-evals", "300", "--runs", "2", "--workers", "1", "--no-figures"]


def test_a_run_file_whose_champion_is_missing_is_rerun_on_resume(tmp_path, capsys):
    out = tmp_path / "s"
    args = [*TINY, "--cells", "IV-cgpann", "--out", str(out)]
    assert study.main(args) == 0
    folder = out / "runs" / "IV-cgpann"
    run1, champ1 = folder / "seed-1.json", folder / "seed-1.champion.json"
    before = {p.name: p.read_text() for p in (run1, champ1, folder / "seed-0.json", folder / "seed-0.champion.json")}
    champ1.unlink()
    capsys.readouterr()
    assert study.main(args) == 0
    err = capsys.readouterr().err
    assert "seed-1.json: its champion file is missing" in err
    assert "1 finished, 1 to run" in err
    assert champ1.exists()  # re-run: the champion is back
    assert json.loads(champ1.read_text()) | {"versions": None} == json.loads(before[champ1.name]) | {"versions": None}
    assert json.loads(run1.read_text())["result"] == json.loads(before[run1.name])["result"] | {
        "wall_time": json.loads(run1.read_text())["result"]["wall_time"]
    }
    assert (folder / "seed-0.json").read_text() == before["seed-0.json"]  # the complete run is untouched
    assert list(folder.glob("seed-1.json.corrupt-*"))  # the champion-less run file kept aside, not counted
    report = json.loads((out / "report.json").read_text())
    assert [r["seed"] for r in report["cells"]["IV-cgpann"]["runs"]] == [0, 1]


def run_file(tmp_path, seed: int, doc: dict):
    """A run file at out/runs/cell/seed-N.json holding doc (in the study's run format)."""
    path = tmp_path / "out" / "runs" / "cell" / f"seed-{seed}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"format": study.RUN_FORMAT, **doc}))
    return path


COMPLETE = {"seed": 3, "success": True, "evaluations": 10, "evaluations_performed": 9, "best_fitness": 200}


def test_a_corrupt_run_file_with_an_incomplete_result_block_is_refused_by_name(tmp_path):
    # Every result field a run counts with must be there (load_run's needed fields): one missing is corrupt.
    for missing in COMPLETE:
        result = {k: v for k, v in COMPLETE.items() if k != missing}
        path = run_file(tmp_path, 3, {"seed": 3, "result": result})
        with pytest.raises(study.CorruptRun, match="result block missing or incomplete"):
            study.load_run(path, CGPANNConfig(), 3)


@pytest.mark.parametrize("stored", [2, 4, "3"])
def test_a_corrupt_run_file_whose_seed_is_not_its_names_is_refused(tmp_path, stored):
    # A run file's seed (and its result's) must be the seed in its file name: any other, below, above or not an int.
    for doc in ({"seed": stored, "result": COMPLETE}, {"seed": 3, "result": COMPLETE | {"seed": stored}}):
        path = run_file(tmp_path, 3, doc)
        with pytest.raises(study.CorruptRun, match=f"is {stored!r}, expected 3"):
            study.load_run(path, CGPANNConfig(), 3)


@pytest.mark.parametrize("n", [1, 2])
def test_on_resume_run_files_of_another_configuration_stop_the_study_naming_the_first(tmp_path, n):
    # scan's rule: a valid run file made with another configuration stops the study (mixing configurations in one
    # folder would be silent); the message counts them and names the first in seed order.
    from types import SimpleNamespace

    made = CGPANNConfig(max_evals=300)
    for s in range(n):
        path = run_file(tmp_path, s, {"seed": s, "result": COMPLETE | {"seed": s}, "config": made.as_dict()})
        path.with_name(f"seed-{s}.champion.json").write_text("{}")  # present; read only once the config matches
    cell = SimpleNamespace(id="cell", config=CGPANNConfig(max_evals=301))
    with pytest.raises(study.StudyError, match=rf"^{n} run file\(s\) in .* First: .*seed-0\.json: made with another"):
        study.scan(tmp_path / "out", [cell], list(range(n)), {"cell": "cell"})
