"""The paper's alternative readings: the cells, their study folder, and the report section that answers."""

import json

import numpy as np
import pytest

from analysis import study
from analysis.cells import READINGS, REFERENCE, check_folder, parse_cell_id, reading_cells
from analysis.paper import PAPER_TABLE_II, PAPER_TABLE_III, PAPER_TABLES
from analysis.report_readings import random_genome_rates, reading_summary, verdict
from analysis.study import Settings, define_cells, storage_ids

# --- cells ---------------------------------------------------------------------------


def test_reading_cells_cover_both_tables_for_every_reading():
    cells = define_cells(Settings(readings=True))
    assert len(cells) == len({c.id for c in cells}) == 5 * 24
    assert all(c.group == "readings" and c.config.backend == "analytic" for c in cells)
    # Table II of every reading first: a study cut short has the headline question answered
    tables = [parse_cell_id(c.id)[1] for c in cells]
    assert tables == ["II"] * 60 + ["III"] * 60
    by = {c.id: c for c in cells}
    head = by["printed-euler-II-15x15-r0.1-o4"]
    assert head.paper == 77 and head.config.integrator == "euler" and head.config.task.equations == "printed"
    assert head.config.task.angle_limit == 0.628329 and head.config.task.init == "zero"
    assert by["printed2-euler-III-5x5-r0.2-o4"].paper == 121 and "12.1" in by["printed2-euler-III-5x5-r0.2-o4"].note
    assert by["printed2-euler-II-5x5-r0.1-o1"].config.task.equations == "printed-2"
    noangle = by["noangle-euler-III-10x10-r0.2-o1"].config
    assert noangle.task.angle_limit is None and noangle.task.equations == "correct" and noangle.init == "random"
    both = by["printed-noangle-euler-II-5x5-r0.1-o1"].config.task
    assert (both.equations, both.angle_limit) == ("printed", None)
    assert by["printed-rk4-II-10x10-r0.2-o4"].config.integrator == "rk4"
    assert all(c.config.max_evals == 100_000 and c.config.goal == 100_000 for c in cells)
    # every cell has its own configuration, so no runs are shared between readings
    assert len(set(storage_ids(cells).values())) == len(cells)
    for c in cells:
        reading, table, key = parse_cell_id(c.id)
        assert reading in READINGS and c.paper == PAPER_TABLES[table].get(key)


def test_correct_physics_stays_the_default():
    cells = define_cells(Settings())
    assert not any(parse_cell_id(c.id) for c in cells)
    assert all(c.config.task.equations == "correct" and c.config.task.angle_limit == 0.628329 for c in cells)


def test_readings_refuse_mujoco_and_a_folder_of_the_other_kind(tmp_path, capsys):
    with pytest.raises(ValueError, match="analytic backend"):
        reading_cells(Settings(backend="mujoco", readings=True))
    with pytest.raises(SystemExit) as exc:
        study.main(["--readings", "--backend", "mujoco", "--list", "--out", str(tmp_path / "new")])
    assert exc.value.code == 2 and "analytic backend" in capsys.readouterr().err
    (tmp_path / "study.json").write_text(
        json.dumps({"format": study.STUDY_FORMAT, "settings": {"backend": "analytic"}})
    )
    check_folder(tmp_path, False)
    with pytest.raises(ValueError, match="holds a study of the paper's cells"):
        check_folder(tmp_path, True)
    with pytest.raises(SystemExit) as exc:
        study.main(["--readings", "--out", str(tmp_path), "--cells", "printed-euler-II-5x5-r0.1-o1"])
    assert exc.value.code == 2 and "another --out folder" in capsys.readouterr().err


def test_list_the_reading_cells(tmp_path, capsys):
    assert study.main(["--readings", "--list", "--cells", "*-II-15x15-r0.1-o4", "--out", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == [f"{r}-II-15x15-r0.1-o4" for r in READINGS]


# --- the section's statistics ----------------------------------------------------------


def _stats(mean: float, runs: int = 50, successes: int = 50, spread: float = 0.05) -> dict:
    return {
        "mean": float(mean),
        "ci95": [mean * (1 - spread), mean * (1 + spread)],
        "runs": runs,
        "successes": successes,
        "success_rate": successes / runs,
    }


def _cells(table: str, values: dict, spread: float = 0.05) -> dict:
    return {k: (None, _stats(v, spread=spread)) for k, v in values.items()}


def test_a_reading_equal_to_the_paper_reproduces_everything():
    for t, paper in (("II", PAPER_TABLE_II), ("III", PAPER_TABLE_III)):
        same = _cells(t, {k: (v if v is not None else 500) for k, v in paper.items()}, spread=0.01)
        s = reading_summary("printed-euler", t, same, (5, 10, 15), 50)
        assert s["geometric_mean_ratio"] == pytest.approx(1.0) and s["paper_size"]
        assert s["spearman"]["rho"] == pytest.approx(1.0) and s["spearman"]["p"] < 0.01
        for trend in s["trends"].values():
            assert trend["reproduced"] and trend["ours"]["reversed"] == trend["paper"]["reversed"]
    g = s["trends"]["bigger_grid_fewer"]
    assert g["n"] == 7 and g["paper"]["holds"] == 6  # Table III: 5x5/0.1/4 unreadable; 10x10/0.2/4 > 5x5/0.2/4


def test_a_reading_1000x_the_paper_and_reversed_trends_reproduces_nothing():
    paper = PAPER_TABLE_II
    # bigger grids need MORE evaluations and 4 outputs more than 1, 1,000x the paper's size
    flipped = {k: 100_000.0 * k[0] * (2 if k[2] == 4 else 1) for k in paper}
    s = reading_summary("noangle-euler", "II", _cells("II", flipped), (5, 10, 15), 50)
    assert not s["paper_size"] and s["geometric_mean_ratio"] > 1000
    assert not s["trends"]["bigger_grid_fewer"]["reproduced"]
    assert s["trends"]["bigger_grid_fewer"]["ours"]["reversed"] == 8
    assert not s["trends"]["four_outputs_no_more"]["reproduced"]
    found = {"noangle-euler": {"II": _cells("II", flipped)}}
    text = "\n".join(verdict(["noangle-euler"], {"noangle-euler": {"II": s}}, found, (15, 0.1, 4), {"readings": {}}))
    assert "**no reading** gives numbers of the paper's size" in text
    assert "'bigger grids need fewer evaluations': reproduced by **none**" in text
    assert "noangle-euler 3,000,000" in text.replace("3,000,000.0", "3,000,000")


def test_noise_is_unclear_not_reversed():
    paper = PAPER_TABLE_II
    flat = {k: 100.0 + (1 if k[0] == 15 else 0) for k in paper}  # bigger grid a hair worse, within the CIs
    s = reading_summary("printed-euler", "II", _cells("II", flat), (5, 10, 15), 50)
    ours = s["trends"]["bigger_grid_fewer"]["ours"]
    assert ours["reversed"] == 0 and ours["unclear"] == 4 and not s["trends"]["bigger_grid_fewer"]["reproduced"]


def test_random_genomes_are_the_same_under_every_reading():
    rates = random_genome_rates({**REFERENCE, "printed-euler": READINGS["printed-euler"]}, 300, 5, 300)
    assert {r["genomes"] for r in rates.values()} == {300}
    assert rates["correct-euler"]["solved"] == 0  # upright poles: random genotypes do not balance
    assert rates["printed-euler"]["solved"] > 0  # hanging poles: some balance before any search
    assert rates["printed-euler"]["task"]["equations"] == "printed"
    again = random_genome_rates({"printed-euler": READINGS["printed-euler"]}, 300, 5, 300)
    assert again["printed-euler"]["solved"] == rates["printed-euler"]["solved"]


# --- a tiny study of two readings end to end ---------------------------------------------


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("readings") / "r"
    args = [
        "--readings",
        "--sizes",
        "5",
        "--goal",
        "200",
        "--max-evals",
        "300",
        "--runs",
        "3",
        "--workers",
        "1",
        "--cells",
        "printed-euler-*",
        "noangle-euler-II-*",
        "--out",
        str(out),
    ]
    assert study.main(args) == 0
    return out


def test_tiny_readings_study_writes_the_section(tiny):
    md = (tiny / "report.md").read_text()
    assert "## Which reading reproduces the paper" in md and "### Verdict" in md
    assert "### Reading printed-euler" in md and "### Reading noangle-euler" in md
    assert "### Reading printed2-euler" not in md  # only readings that were run get a section
    assert "## Table II" not in md and "## Generalization (paper" not in md  # no paper-cell tables mixed in
    doc = json.loads((tiny / "report.json").read_text())
    sums = doc["readings"]["summaries"]
    assert set(sums) == {"printed-euler", "noangle-euler"} and set(sums["printed-euler"]) == {"II", "III"}
    s = sums["printed-euler"]["II"]
    assert s["cells"] == 4 and s["runs"] == 12 and s["spearman"]["n"] == 4
    assert s["runs_min"] == s["runs_max"] == 3
    assert set(doc["readings"]["random_genomes"]["readings"]) == {*REFERENCE, *READINGS}
    assert (tiny / "random-genomes.json").exists() and (tiny / "fig-readings.png").exists()
    study_doc = json.loads((tiny / "study.json").read_text())
    assert study_doc["settings"]["readings"] is True
    # every champion was tested on its own task: the printed reading's generalization ran on printed physics
    champ = json.loads(next((tiny / "runs" / "printed-euler-II-5x5-r0.1-o4").glob("*.champion.json")).read_text())
    assert champ["task"]["equations"] == "printed" and champ["physics"]["integrator"] == "euler"
    assert champ["generalization"]["task"]["equations"] == "printed"


def test_report_only_reuses_the_random_genomes(tiny, capsys):
    before = (tiny / "random-genomes.json").read_text()
    # the folder's study.json keeps the kind and settings: no --readings, --sizes, --goal needed
    args = ["--report-only", "--no-figures", "--out", str(tiny)]
    assert study.main(args) == 0
    assert "random" not in capsys.readouterr().err.split("report:")[0]
    assert (tiny / "random-genomes.json").read_text() == before
    assert np.isfinite(
        json.loads((tiny / "report.json").read_text())["readings"]["summaries"]["printed-euler"]["II"][
            "geometric_mean_ratio"
        ]
    )


@pytest.mark.parametrize(
    ("cell", "seed"),
    [
        ("printed-euler-II-15x15-r0.1-o4", 3),
        ("noangle-euler-III-5x5-r0.2-o1", 8),
        ("printed2-euler-II-10x10-r0.1-o1", 0),
    ],
)
def test_committed_reading_runs_are_reproduced(cell, seed):
    """results/study-readings is what the code produces, seed for seed, generalization included.

    The folder keeps every run's figures in report.json but only these run files (its 6,000
    run files would exceed the submission's size limit): they were made by the compiled loop,
    like the rest of the folder's runs.
    """
    from pathlib import Path

    from cgpann.generalize import generalization
    from cgpann.methods.cgpann import CGPANNConfig, run_cgpann
    from cgpann.physics import backend_for

    folder = Path(__file__).resolve().parents[1] / "results" / "study-readings"
    doc = json.loads((folder / "runs" / cell / f"seed-{seed}.json").read_text())
    cfg = CGPANNConfig.from_dict(doc["config"])
    r = run_cgpann(cfg, seed)
    rec = doc["result"]
    assert (r.evaluations, r.best_fitness, r.success, r.history) == (
        rec["evaluations"],
        rec["best_fitness"],
        rec["success"],
        rec["history"],
    )
    assert generalization(r.champion, backend_for(cfg))["successes"] == doc["generalization"]["successes"]
    # the report's figures are this run's
    listed = {d["seed"]: d for d in json.loads((folder / "report.json").read_text())["cells"][cell]["runs"]}
    assert (listed[seed]["evaluations"], listed[seed]["success"]) == (rec["evaluations"], rec["success"])
