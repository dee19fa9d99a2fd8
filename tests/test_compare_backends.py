"""The paired Table II comparison of two studies."""

import json

from analysis.compare_backends import compare, main


def _run(root, cell, seed, success, evaluations):
    d = root / "runs" / cell
    d.mkdir(parents=True, exist_ok=True)
    (d / f"seed-{seed}.json").write_text(json.dumps({"result": {"success": success, "evaluations": evaluations}}))


def test_only_seeds_finished_in_both_are_paired(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "II-5x5-r0.1-o1", 0, True, 100)
    _run(a, "II-5x5-r0.1-o1", 1, False, 1000)
    _run(a, "II-5x5-r0.1-o1", 2, True, 300)  # not in b: left out
    _run(b, "II-5x5-r0.1-o1", 0, True, 200)
    _run(b, "II-5x5-r0.1-o1", 1, True, 400)
    _run(a, "II-10x10-r0.1-o1", 0, True, 5)  # folder missing in b: left out
    rows = compare(a, b, 10)
    assert [{k: r[k] for k in ("cell", "seeds", "a_successes", "a_mean", "b_successes", "b_mean")} for r in rows] == [
        {"cell": "II-5x5-r0.1-o1", "seeds": 2, "a_successes": 1, "a_mean": 550.0, "b_successes": 2, "b_mean": 300.0}
    ]
    assert rows[0]["p_successes"] == 1.0 and 0 < rows[0]["p_mean"] <= 1 and not rows[0]["same_config"]
    assert main([str(a), str(b)]) == 0
    assert "| II-5x5-r0.1-o1 | 2 | 1 | 550 | 2 | 300 | 1.000 |" in capsys.readouterr().out


def test_every_folder_in_both_is_compared_and_cells_select(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        _run(root, "III-5x5-r0.1-o1", 0, False, 1000)
        _run(root, "IV-weights-es", 0, True, 50)
    assert [r["cell"] for r in compare(a, b, 5)] == ["III-5x5-r0.1-o1", "IV-weights-es"]
    assert [r["cell"] for r in compare(a, b, 5, ["IV-*"])] == ["IV-weights-es"]


def _full_run(root, cell, seed, history, nodes, wall_time, general=300):
    d = root / "runs" / cell
    d.mkdir(parents=True, exist_ok=True)
    result = {
        "seed": seed,
        "success": True,
        "evaluations": 500,
        "evaluations_performed": 480,
        "generations": 125,
        "best_fitness": 100000,
        "start_state": [0.0] * 6,
        "history": history,
        "wall_time": wall_time,
    }
    doc = {
        "config": {"rows": 5},
        "result": result,
        "champion_file": f"seed-{seed}.champion.json",
        "generalization": {"successes": general, "total": 625, "steps": 1000},
        "finished_at": str(wall_time),
    }
    (d / f"seed-{seed}.json").write_text(json.dumps(doc))
    (d / f"seed-{seed}.champion.json").write_text(json.dumps({"nodes": nodes, "outputs": [7], "versions": wall_time}))


def test_same_configuration_runs_are_checked_run_for_run(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    for root, t in ((a, 1.0), (b, 2.0)):  # timings and provenance differ: still the same runs
        _full_run(root, "II-5x5-r0.1-o1", 0, [[5, 10]], [[1, 2]], t)
        _full_run(root, "II-5x5-r0.1-o1", 3, [[5, 10]], [[1, 2]], t)
    _full_run(a, "II-5x5-r0.1-o1", 1, [[5, 10]], [[1, 2]], 1.0)
    _full_run(b, "II-5x5-r0.1-o1", 1, [[6, 10]], [[1, 2]], 2.0)  # another history
    _full_run(a, "II-5x5-r0.1-o1", 2, [[5, 10]], [[1, 2]], 1.0)
    _full_run(b, "II-5x5-r0.1-o1", 2, [[5, 10]], [[1, 3]], 2.0)  # another champion genome
    _full_run(a, "II-10x10-r0.1-o1", 0, [[5, 10]], [[1, 2]], 1.0, general=300)
    _full_run(b, "II-10x10-r0.1-o1", 0, [[5, 10]], [[1, 2]], 2.0, general=301)  # another 625-state test
    rows = {r["cell"]: r for r in compare(a, b, 10)}
    assert rows["II-5x5-r0.1-o1"]["same_config"]
    assert rows["II-5x5-r0.1-o1"]["identical"] == 2 and rows["II-5x5-r0.1-o1"]["different_seeds"] == [1, 2]
    assert rows["II-10x10-r0.1-o1"]["different_seeds"] == [0]
    assert main([str(a), str(b)]) == 1
    out, err = capsys.readouterr()
    assert "| 2/4 |" in out and "| 2/5 |" in out  # per folder, and in the total row
    assert "runs differ in II-5x5-r0.1-o1 (same configuration): seeds 1, 2" in err
    for root in (a, b):  # the same runs in both: exit status 0
        (root / "runs" / "II-10x10-r0.1-o1" / "seed-0.json").unlink()
        for s in (1, 2):
            (root / "runs" / "II-5x5-r0.1-o1" / f"seed-{s}.json").unlink()
    assert main([str(a), str(b)]) == 0


def test_a_field_added_since_counts_at_its_default(tmp_path):
    """A run file written before CGPANNConfig.functions existed is the same configuration as one with the default set."""
    from cgpann.methods.cgpann import CGPANNConfig

    new = json.loads(json.dumps(CGPANNConfig().as_dict()))
    old = {k: v for k, v in new.items() if k != "functions"}
    other = {**new, "functions": ["tanh"]}
    for root, config in ((tmp_path / "a", old), (tmp_path / "b", new), (tmp_path / "c", other)):
        _full_run(root, "II-15x15-r0.1-o4", 0, [[5, 10]], [[1, 2]], 1.0)
        f = root / "runs" / "II-15x15-r0.1-o4" / "seed-0.json"
        doc = json.loads(f.read_text())
        f.write_text(json.dumps({**doc, "config": config}))
    assert compare(tmp_path / "a", tmp_path / "b", 1)[0]["same_config"]
    assert not compare(tmp_path / "a", tmp_path / "c", 1)[0]["same_config"]
