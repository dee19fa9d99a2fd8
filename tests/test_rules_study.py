"""The study's resume rule: a run counts only with its champion, so a run whose champion is missing is re-run."""

from __future__ import annotations

import json

from analysis import study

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
