"""The study without velocities (issue 22): its cells, its folder kind, its report section, champions that load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from analysis.cells import (
    NONMARKOV_GROUP,
    NONMARKOV_TASKS,
    Settings,
    check_folder,
    define_cells,
    nonmarkov_cells,
    study_kind,
)
from analysis.paper import PUBLISHED_NONMARKOV, published_for
from analysis.report_nonmarkov import (
    NEAT_SETTINGS_NOTE,
    against_verified,
    backend_effect,
    network_size,
    nonmarkov_section,
    success_tests_txt,
)
from cgpann.champion import NetworkChampion, load_champion
from cgpann.methods.weights_es import FixedNetwork
from cgpann.network import Network
from cgpann.task import make_task


def test_every_method_runs_on_both_tasks_without_velocities_and_one_mujoco_cell_each():
    cells = define_cells(Settings(nonmarkov=True))
    assert cells == nonmarkov_cells(Settings(nonmarkov=True))
    assert {c.group for c in cells} == {NONMARKOV_GROUP}
    for tname in NONMARKOV_TASKS:
        mine = [c for c in cells if c.id.startswith(f"NV-{tname}-")]
        task = make_task(tname)
        assert all(c.config.task == task for c in mine)  # the preset itself: positions only, its fitness rule
        assert task.observe == "positions" and task.n_inputs == 4  # x, theta1, theta2 and the bias
        methods = {c.config.method for c in mine}
        assert methods == {"cgpann", "random-search", "weights-es", "neat", "cma-es", "cosyne"}
        cgp = [c.config for c in mine if c.config.method == "cgpann"]
        assert sorted((c.recurrence, c.output_feedback) for c in cgp) == [(0.0, False), (0.0, True), (0.3, False)]
        dense = [c.config for c in mine if c.config.method in ("cma-es", "cosyne")]
        assert len(dense) == 2 and all(c.recurrent and c.hidden == 3 for c in dense)
        neat = [c.config for c in mine if c.config.method == "neat" and c.config.backend == "analytic"]
        assert sorted(n.pop_size for n in neat) == [150, 1000]  # NEAT's published damping runs used 1,000
        assert all(not n.feed_forward for n in neat)  # recurrent: the task needs memory
        assert [c.config.backend for c in mine].count("mujoco") == 1
        assert all(c.config.max_evals == 100_000 and c.config.integrator == "rk4" for c in mine)
    assert make_task("gruau").fitness == "damping" and make_task("canonical-nv").fitness == "steps"
    # the paper's study and the readings never hold these cells
    assert not [c for c in define_cells(Settings()) if c.group == NONMARKOV_GROUP]
    assert not [c for c in define_cells(Settings(readings=True)) if c.group == NONMARKOV_GROUP]


def test_the_study_kinds_keep_to_their_folders(tmp_path):
    with pytest.raises(ValueError, match="separate folders"):
        study_kind(True, True)
    with pytest.raises(ValueError, match="analytic backend"):
        nonmarkov_cells(Settings(backend="mujoco", nonmarkov=True))
    (tmp_path / "study.json").write_text(json.dumps({"settings": {"readings": False, "nonmarkov": True}}))
    check_folder(tmp_path, False, True)
    with pytest.raises(ValueError, match="without velocities"):
        check_folder(tmp_path, False, False)
    with pytest.raises(ValueError, match="without velocities"):
        check_folder(tmp_path, True, False)
    (tmp_path / "study.json").write_text(json.dumps({"settings": {"readings": False}}))  # a paper study's folder
    with pytest.raises(ValueError, match="the paper's cells"):
        check_folder(tmp_path, False, True)


def test_published_figures_are_the_sources_and_marked():
    # facts.md section 8: Stanley & Miikkulainen 2002 Table 2 (verified); Gomez et al. 2008 (quoted)
    neat = [p for p in published_for("gruau") if p.method == "NEAT"]
    assert [(p.evaluations, p.sd, p.population, p.generalization, p.status) for p in neat] == [
        (33_184, 21_790, 1_000, 286, "verified")
    ]
    assert {p.method: p.evaluations for p in published_for("canonical-nv")} == {
        "CoSyNE": 1_249,
        "CMA-ES": 3_521,
        "ESP": 7_374,
    }
    assert {p.status for p in PUBLISHED_NONMARKOV if "Gomez" in p.source} == {"quoted"}


def test_network_size_counts_neurons_connections_and_recurrent_links(tmp_path):
    # 2 inputs, 2 nodes: node 0 reads input 0 and node 1's previous value (slot 2 + 2 + 1 = 5); node 1 reads
    # node 0 and its own previous value (slot 5): 4 connections, 2 of them recurrent
    net = Network(
        2,
        np.array([1, 1]),
        np.array([2, 2]),
        np.array([[0, 5], [2, 5]]),
        np.array([[0.5, -1.0], [1.0, 0.25]]),
        np.array([3]),
    )
    assert net.recurrent
    path = tmp_path / "c.json"
    NetworkChampion(net, "neat", {"task": make_task("canonical-nv", inputs="raw", bias_input=None).as_dict()}).save(
        path
    )
    assert network_size(path) == (2, 4, 2)
    assert network_size(tmp_path / "missing.json") is None


def test_a_weight_es_champion_without_velocities_loads_and_a_mismatched_one_is_refused(tmp_path):
    task = make_task("canonical-nv")
    fixed = FixedNetwork.random(3, np.random.default_rng(0), task.n_inputs)
    fixed.meta = {"task": task.as_dict()}
    path = tmp_path / "w.json"
    fixed.save(path)
    back = load_champion(path)
    assert back.n_inputs == 4 and np.array_equal(back.flat(), fixed.flat())
    doc = json.loads(path.read_text())
    doc["task"] = make_task("canonical").as_dict()  # 7 inputs: the widths disagree
    path.write_text(json.dumps(doc))
    with pytest.raises(Exception, match="task gives 7 inputs"):
        load_champion(path)


def test_the_report_section_adds_test_episodes_apart_and_shows_published_figures(tmp_path):
    cells = [c for c in nonmarkov_cells(Settings(nonmarkov=True)) if c.id == "NV-gruau-neat-1000"]
    docs = [
        {"seed": 0, "result": {"evaluations": 1000, "success": True, "test_episodes": 626}},
        {"seed": 1, "result": {"evaluations": 3000, "success": True, "test_episodes": 1}},
    ]
    assert success_tests_txt(docs) == ("314", "2,314")  # (626 + 1) / 2 = 313.5; (1626 + 3001) / 2 = 2,313.5
    assert success_tests_txt([{"result": {"evaluations": 5}}]) == ("", "")  # runs without the count: blank, not 0
    stats = {
        cells[0].id: {
            "runs": 2,
            "successes": 2,
            "success_rate": 1.0,
            "mean": 2000.0,
            "ci95": [1000.0, 3000.0],
            "median": 2000.0,
            "mean_successful": 2000.0,
            "generalization": None,
        }
    }
    md = "\n".join(nonmarkov_section(tmp_path, cells, stats, {cells[0].id: docs}, {}, 2, 100_000))
    assert "### gruau" in md and "314" in md and "2,314" in md
    assert "33,184 (NEAT, verified)" in md  # beside the population-1,000 cell
    assert "CE (Gruau) 840,000" in md and "quoted" in md
    assert nonmarkov_section(tmp_path, define_cells(Settings()), {}, {}, {}, 2, 100_000) == []


def test_the_report_title_names_the_study_it_reports(tmp_path):
    """A study without velocities is not titled as the paper's experiments, and the paper's study still is."""
    from analysis.cells import Settings
    from analysis.report import ReportData, header_section

    def title(settings: Settings) -> str:
        r = ReportData(tmp_path, [], {}, {}, settings, list(range(50)), {}, False, {}, {})
        return header_section(r)[0]

    assert "without velocities" in title(Settings(nonmarkov=True))
    assert "paper's experiments" not in title(Settings(nonmarkov=True))
    assert "paper's experiments" in title(Settings())


def test_the_backend_effect_compares_the_mujoco_cell_with_its_analytic_twin_on_the_same_seeds():
    cells = [c for c in nonmarkov_cells(Settings(nonmarkov=True)) if c.id.startswith("NV-canonical-nv-neat-150")]
    assert sorted(c.config.backend for c in cells) == ["analytic", "mujoco"]
    ana, muj = sorted(cells, key=lambda c: c.config.backend)

    def docs(evals):  # a failed run counts at the budget
        return [{"seed": s, "result": {"evaluations": e, "success": e < 100_000}} for s, e in enumerate(evals)]

    # hand-worked: 4 runs each; MuJoCo 2/4 solved (mean 50,750), analytic 4/4 (mean 1,750). Fisher: with 6 successes
    # in 8 runs, P(2 of MuJoCo's 4) = C(4,2) C(4,4) / C(8,6) = 6/28, as likely as P(4) = 6/28, the rest larger:
    # p = 12/28 = 0.43. Permutation: a split of the 8 into 4 + 4 is as extreme (|difference| >= 49,000) only with
    # both 100,000s on one side and two of the six others summing to >= 3,000 (12 of the 15 pairs): 2 x 12 = 24 of
    # the C(8,4) = 70 splits, p = 0.343 (sampled with 20,000 permutations: sd 0.0034)
    runs = {muj.id: docs([1_000, 2_000, 100_000, 100_000]), ana.id: docs([1_000, 1_500, 2_000, 2_500])}
    stats = {
        muj.id: {"runs": 4, "successes": 2, "mean": 50_750.0},
        ana.id: {"runs": 4, "successes": 4, "mean": 1_750.0},
    }
    (line,) = backend_effect([ana, muj], stats, runs, 4)
    assert "MuJoCo RK4 2/4 solved, mean 50,750 evaluations; analytic RK4 4/4, mean 1,750" in line
    assert "successes Fisher p = 0.43," in line
    p = float(line.split("permutation p = ")[1].rstrip(".\n"))
    assert abs(p - 24 / 70) < 0.02
    # incomplete: said, not computed
    (line,) = backend_effect([ana, muj], {**stats, muj.id: {"runs": 3, "successes": 2, "mean": 1.0}}, runs, 4)
    assert "not yet, both cells need all 4 runs" in line
    assert backend_effect([ana], stats, runs, 4) == []  # no MuJoCo cell, no line


def test_the_population_1000_neat_cell_stands_beside_the_verified_neat_figure_with_its_settings_note():
    cells = [c for c in nonmarkov_cells(Settings(nonmarkov=True)) if c.id.startswith("NV-gruau-neat")]
    by = {c.id: c for c in cells}
    big, small, muj = by["NV-gruau-neat-1000"], by["NV-gruau-neat-150"], by["NV-gruau-neat-150-mujoco"]
    (neat,) = [p for p in published_for("gruau") if p.method == "NEAT"]
    assert (neat.evaluations, neat.status, neat.population) == (33_184, "verified", 1_000)
    # hand-worked: 1 of 4 runs failed, so the mean 27,500 is a lower bound, 27,500 / 33,184 = 0.83x
    stats = {c.id: {"runs": 4, "successes": 3, "mean": 27_500.0} for c in cells}
    line, note = against_verified("gruau", cells, stats, 4)
    assert line.startswith("NV-gruau-neat-1000 beside the verified NEAT figure (33,184 mean evaluations, 20 runs)")
    assert "3/4 solved within 100,000, mean at least 27,500 (a lower bound" in line and "0.8x the published" in line
    assert note.strip() == NEAT_SETTINGS_NOTE and "p2nv.ne" in note
    # every run solved: no bound; population 150 and MuJoCo cells are not the published runs' kind; incomplete: nothing
    (line, _) = against_verified("gruau", [big], {big.id: {"runs": 4, "successes": 4, "mean": 66_368.0}}, 4)
    assert "mean 66,368 (2.0x the published mean)" in line
    assert against_verified("gruau", [small, muj], stats, 4) == []
    assert against_verified("gruau", [big], {big.id: {"runs": 3, "successes": 3, "mean": 1.0}}, 4) == []
    assert against_verified("canonical-nv", cells, stats, 4) == []  # no verified figure on that task
