"""docs/rerun/make_screenshots.py: the README's screenshots come from the commands printed beside them.

No display needed: the script's plan is read from the README, the commands it runs are
the README's with only their output paths moved, and the recordings those commands make
now hold what docs/rerun/screenshots.json says the screenshots showed.
"""

import importlib.util
import json
import shlex
from pathlib import Path

import pytest

from analysis import review
from cgpann import recording

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "docs" / "rerun" / "make_screenshots.py"


@pytest.fixture(scope="module")
def shots():
    spec = importlib.util.spec_from_file_location("make_screenshots", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def plan(shots):
    return shots.readme_plan((REPO / "README.md").read_text())


@pytest.fixture(scope="module")
def facts(shots):
    return json.loads(shots.FACTS.read_text())


def test_every_readme_image_has_its_command_and_a_shot(shots, plan, facts):
    images = [img for p in plan for img in p["images"]]
    assert len(plan) == 2 and len(images) == len(set(images))
    assert sorted(images) == sorted(shots.SHOTS)  # no image the script cannot take, no stale shot
    for p in plan:
        assert p["command"].startswith("python -m ")
        assert shots.SHOTS[p["images"][0]] is None  # each command's first image: the recording as it opens
    for img in images:
        assert (shots.IMAGES / img).stat().st_size > 10_000
    # the screenshots were taken from the README's commands, as printed now
    assert [f["command"] for f in facts] == [p["command"] for p in plan]
    assert [f["images"] for f in facts] == [p["images"] for p in plan]
    # every image in the section is one the script made (none left from before)
    section = (REPO / "README.md").read_text().split(shots.SECTION, 1)[1].split("\n## ", 1)[0]
    assert sorted(set(section.count(f"docs/rerun/{i}") for i in images)) == [1]


def test_commands_run_as_printed_with_only_their_outputs_moved(shots, plan, tmp_path):
    for p in plan:
        printed = shlex.split(p["command"])
        moved, rrd = shots.moved_command(p["command"], tmp_path)
        assert len(moved) == len(printed)
        for i, (a, b) in enumerate(zip(printed, moved, strict=True)):
            if i and printed[i - 1] in shots.OUTPUT_OPTIONS:
                assert Path(b).parent == tmp_path and Path(b).name == Path(a).name
            else:
                assert a == b
        assert rrd.parent == tmp_path and rrd.suffix == ".rrd"
    with pytest.raises(ValueError, match="no recording"):
        shots.moved_command("python -m analysis.review x.json --spawn", tmp_path)


def test_clicks_reach_the_tabs_the_images_name(shots, plan, facts):
    for p, f in zip(plan, facts, strict=True):
        assert [shot["image"] for shot in f["shots"]] == p["images"]
        tabs = f["recording"]["tabs"]
        for shot in f["shots"][1:]:
            kind, index = shot["click"]
            assert (kind, index) == tuple(shots.SHOTS[shot["image"]])
            if kind == "top":
                assert -len(tabs) <= index < len(tabs)
    review_tabs, evolve_tabs = (f["recording"]["tabs"] for f in facts)
    assert review_tabs[1] == "network"
    assert [t.split(":")[0] for t in evolve_tabs] == ["seed-0", "seed-1", "seed-2", "evolution progress"]
    assert "failed" in evolve_tabs[0]  # the README's "one of which fails"


def test_tab_finder_reads_the_committed_screenshots(shots, facts):
    # the tab titles found on each command's first image are the recording's top-level tabs
    for f in facts:
        first = shots.IMAGES / f["images"][0]
        assert len(shots.find_tabs(first, shots.TOP_BAR)) == len(f["recording"]["tabs"])
        n_series = 3 if f["command"].startswith("python -m analysis.review") else 2
        top, sub = shots.find_tabs(first, shots.TOP_BAR), shots.find_tabs(first, shots.SUB_BAR, shots.SUB_X0)
        assert len(sub) == n_series
        # each committed image shows the tab it was clicked to as the selected one (white title)
        assert shots.active_tab(first, shots.TOP_BAR, top) == 0 and shots.active_tab(first, shots.SUB_BAR, sub) == 0
        for shot in f["shots"][1:]:
            kind, index = shot["click"]
            tabs = top if kind == "top" else sub
            band = shots.TOP_BAR if kind == "top" else shots.SUB_BAR
            assert shots.active_tab(shots.IMAGES / shot["image"], band, tabs) == range(len(tabs))[index], shot


def test_the_review_command_still_records_what_its_images_show(shots, plan, facts, tmp_path, capsys):
    (p,) = [p for p in plan if p["command"].startswith("python -m analysis.review")]
    args, rrd = shots.moved_command(p["command"], tmp_path)
    assert review.main(args[3:]) == 0
    now = shots.recording_facts(rrd)
    (saved,) = [f for f in facts if f["command"] == p["command"]]
    assert now == saved["recording"]
    # what the README says beside the images
    network_views = now["views"]["network"]
    assert any("32 of 225 neurons active" in v for v in network_views)
    assert "32 of 225 neurons active" in (REPO / "README.md").read_text()


def test_the_evolve_recording_rebuilt_from_its_runs_holds_what_its_images_show(shots, plan, facts, tmp_path):
    from cgpann.champion import load_champion
    from cgpann.methods.base import RunResult
    from cgpann.methods.cgpann import CGPANNConfig
    from cgpann.physics import backend_for

    (p,) = [p for p in plan if p["command"].startswith("python -m cgpann.evolve")]
    (saved,) = [f for f in facts if f["command"] == p["command"]]
    run = REPO / saved["run"]
    summary = json.loads((run / "summary.json").read_text())
    printed = shlex.split(p["command"])
    opt = {printed[i]: printed[i + 1] for i in range(len(printed) - 1) if printed[i].startswith("--")}
    cfg = summary["config"]
    assert len(summary["runs"]) == int(opt["--runs"])
    assert (cfg["rows"], cfg["cols"], cfg["max_evals"]) == (
        int(opt["--rows"]),
        int(opt["--cols"]),
        int(opt["--max-evals"]),
    )
    config = CGPANNConfig.from_dict(cfg)
    assert config.task.goal == int(opt["--goal"])
    rrd = tmp_path / "evolve.rrd"
    log = recording.EvolutionLogger(recording.open_recording(rrd), backend_for(config), path=rrd)
    for r in sorted(summary["runs"], key=lambda r: r["seed"]):
        log.run_finished(RunResult(**r, champion=load_champion(run / "champions" / f"seed-{r['seed']}.json")))
    log.close()
    assert shots.recording_facts(rrd) == saved["recording"]
