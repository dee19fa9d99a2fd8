"""Table IV's decisions column: counts taken from re-runs only when the re-run has the committed run's outcome."""

from types import SimpleNamespace

from analysis.markdown import num
from analysis.report_table4 import RL_DIR, decisions_txt, ppo_row, resample_note
from cgpann.methods.cgpann import CGPANNConfig


def run(seed: int, evaluations: int, decisions: int | None = None, wall: float = 1.0) -> dict:
    """A run file of the cgpann method as the study writes it (only the fields the section reads)."""
    result = {"seed": seed, "success": True, "evaluations": evaluations, "best_fitness": 100, "wall_time": wall}
    if decisions is not None:
        result["decisions"] = decisions
    return {"cell": "T4-x", "seed": seed, "config": CGPANNConfig().as_dict(), "result": result}


def test_a_recount_with_the_same_outcome_gives_the_count():
    committed = [run(0, 50), run(1, 70)]
    recounts = {("T4-x", 0): run(0, 50, 1000, wall=9.0), ("T4-x", 1): run(1, 70, 3000, wall=0.5)}
    assert decisions_txt(committed, recounts) == num(2000.0) + " †"  # the wall time may differ
    assert resample_note(committed, recounts, "cgpann") is None  # nothing differs: no note


def test_a_recount_with_another_outcome_is_not_the_committed_runs_count():
    committed = [run(0, 50), run(1, 70)]
    recounts = {("T4-x", 0): run(0, 50, 1000), ("T4-x", 1): run(1, 71, 3000)}  # seed 1 took one more evaluation
    assert decisions_txt(committed, recounts) == "not recorded (1/2 runs)"
    note = resample_note(committed, recounts, "cma-es")
    assert note.startswith("- cma-es:") and "1 of 2 differ" in note
    assert "2/2 solved" in note and f"mean {num(60.5)} evaluations" in note and f"mean {num(2000.0)} decisions" in note


def test_counts_recorded_by_the_run_itself_need_no_recount():
    assert decisions_txt([run(0, 50, 10), run(1, 70, 30)], {}) == num(20.0)


def test_ppo_rows_from_files_written_before_the_task_had_observe_and_fitness():
    """The committed PPO runs record a task without the later keys: they still match the cells' task."""
    from analysis.rl import table4_task

    docs = sorted((RL_DIR / "paper").glob("seed-*.json"))
    assert docs, "the committed PPO runs of the paper task"
    row = ppo_row([SimpleNamespace(config=CGPANNConfig(task=table4_task("paper")))], "paper", RL_DIR)
    assert row is not None and row[1] == str(len(docs))
