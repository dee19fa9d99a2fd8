"""The settings sweep (analysis.sweep): stages, choices from the files, resume, held-out seeds; the presets."""

import json
from pathlib import Path

import pytest

from analysis import sweep
from cgpann import presets
from cgpann.evolve import main as evolve_main
from cgpann.task import make_task

ROOT = Path(__file__).resolve().parent.parent


def test_held_out_seeds_take_no_part_in_the_choice():
    g = sweep.FULL
    tuning = set(g.screen_seeds) | set(g.confirm_seeds)
    assert not tuning & set(g.heldout_seeds)
    assert len(g.heldout_seeds) == 50 and g.budget == 100_000 and g.goal == 100_000


@pytest.fixture(scope="module")
def quick_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    assert sweep.main(["--quick", "--out", str(out), "--workers", "1", "--no-figures"]) == 0
    return out


def test_a_quick_sweep_runs_every_stage_and_reports_the_held_out_comparison(quick_sweep):
    doc = json.loads((quick_sweep / "report.json").read_text())
    assert set(doc["tuned"]) == set(sweep.TUNED_CONTEXTS)
    assert [r["context"] for r in doc["heldout"]] == list(sweep.HELDOUT_CONTEXTS)
    g = sweep.QUICK
    n_screen = len(sweep.TUNED_CONTEXTS) * len(g.shapes) * len(g.modes) * len(g.rates)
    assert sum(1 for x in doc["groups"] if x["stage"] == "screen") == n_screen
    rates = [x for x in doc["groups"] if x["stage"] == "rates"]  # every rate and mode at each tuned setting
    assert len(rates) == len(sweep.TUNED_CONTEXTS) * len(g.modes) * len(g.rates)
    assert {(x["context"], x["setting"]["arity"]) for x in rates} == {(c, t["arity"]) for c, t in doc["tuned"].items()}
    for r in doc["heldout"]:
        assert r["tuned_stats"]["runs"] == r["paper_stats"]["runs"] == len(g.heldout_seeds)
    # the tuned setting is the best of its context's confirm stage, by the documented ranking
    sw = sweep.resolve(quick_sweep, g)
    for ctx in sweep.TUNED_CONTEXTS:
        conf = sweep.stage_stats(sw, "confirm", ctx)
        assert conf[0][0].setting == sw.tuned[ctx]
        assert conf[0][1]["mean"] == min(st["mean"] for _, st in conf)
        assert sw.tuned[ctx] in sw.finalists[ctx] and len(sw.finalists[ctx]) == g.confirm_top
    for gr in sw.groups:  # tuning runs keep figures only; confirm and held-out runs keep their champions
        champions = list((quick_sweep / "runs" / gr.storage).glob("*.champion.json"))
        assert (len(champions) > 0) == gr.keeps_champions, gr.storage
    text = (quick_sweep / "report.md").read_text()
    for heading in ("Held-out comparison", "Sensitivity", "Confirm", "Screen"):
        assert heading in text
    # Table IV rows only on the same terms: the quick grid's budget is not Table IV's
    assert doc["table4"] == [] or all("CGPANN" in r["method"] for r in doc["table4"])


def test_running_again_resumes_and_a_corrupt_run_is_redone(quick_sweep, capsys):
    files = sorted((quick_sweep / "runs").rglob("seed-*.json"))
    victim = next(f for f in files if not f.name.endswith(".champion.json"))
    victim.write_text("{ truncated")
    assert sweep.main(["--quick", "--out", str(quick_sweep), "--workers", "1", "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "moved aside" in err and "wrote 1 run file(s)" in err
    assert json.loads(victim.read_text())["format"] == "cgpann-study-run/1"


def test_a_stage_before_its_predecessor_and_another_grid_are_refused(tmp_path, quick_sweep, capsys):
    assert sweep.main(["--quick", "--out", str(tmp_path / "new"), "--stages", "confirm", "--no-figures"]) == 1
    assert "needs stage refine complete first" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        sweep.main(["--out", str(quick_sweep), "--report-only", "--no-figures"])  # the full grid on a quick folder
    assert "another grid" in capsys.readouterr().err


def test_presets_match_the_committed_sweep():
    path = ROOT / "results" / "sweep" / "report.json"
    if not path.exists():
        pytest.skip("no committed sweep")
    doc = json.loads(path.read_text())
    assert {k: v for k, v in presets.TUNED.items() if k in sweep.TUNED_CONTEXTS} == doc["tuned"]
    assert set(presets.TUNED) <= set(sweep.TUNED_CONTEXTS) | set(sweep.NONMARKOV.tuned)  # the rest: sweep-nonmarkov


def test_the_tuned_preset_is_chosen_by_task_and_start_and_explicit_options_win(tmp_path, monkeypatch):
    monkeypatch.setitem(
        presets.TUNED,
        "paper-zero",
        {**presets.PAPER_OPTIONS, "rows": 4, "cols": 4, "mutation_rate": 0.02, "functions": ["tanh"]},
    )
    assert presets.task_context(make_task("paper", init="canonical")) == "paper-zero"
    assert presets.task_context(make_task("paper", equations="printed")) is None
    with pytest.raises(presets.PresetError, match="no tuned CGPANN setting"):
        presets.preset_options("tuned", make_task("paper", angle_limit=None))
    out = tmp_path / "ev"
    args = ["--preset", "tuned", "--mutation-rate", "0.05", "--runs", "1", "--max-evals", "20", "--out", str(out)]
    assert evolve_main(args) == 0
    cfg = json.loads((out / "summary.json").read_text())["config"]
    assert (cfg["rows"], cfg["functions"], cfg["mutation_rate"]) == (4, ["tanh"], 0.05)
    assert presets.preset_options("paper", make_task()) == presets.PAPER_OPTIONS
