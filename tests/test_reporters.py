"""cgpann/reporters.py: evolve's outputs behind one protocol, told of every event in order, closed in reverse."""

import json

from cgpann import evolve
from cgpann.reporters import BaseReporter, Batch, ReporterSet


class Tape(BaseReporter):
    """A reporter that writes down what it is told (and one file of its own on close)."""

    def __init__(self, name: str, tape: list, tmp_path) -> None:
        self.name, self.tape, self.file = name, tape, tmp_path / f"{name}.txt"

    def start(self, batch):
        super().start(batch)
        self.tape.append((self.name, "start", tuple(batch.todo)))

    def progress(self, seed, evaluations, best):
        self.tape.append((self.name, "progress", seed, evaluations))

    def run_done(self, result):
        self.tape.append((self.name, "done", result.seed, self.batch.finished))

    def run_failed(self, seed, failure):
        self.tape.append((self.name, "failed", seed, failure["error"]))

    def close(self, interrupted):
        self.tape.append((self.name, "close", interrupted))
        self.file.write_text(self.name)
        return [self.file]


class Result:
    def __init__(self, seed: int) -> None:
        self.seed = seed


def test_every_event_goes_to_every_reporter_in_order_and_closing_in_reverse(tmp_path):
    tape: list = []
    reporters = ReporterSet([Tape("a", tape, tmp_path), Tape("b", tape, tmp_path)])
    batch = Batch(None, [0, 1, 2], tmp_path, tmp_path, kept=[{"seed": 1}])
    reporters.start(batch)
    reporters.progress(0, 40, 12.0)
    reporters.run_done(Result(0))
    try:
        raise ValueError("no such thing")
    except ValueError as err:
        reporters.run_failed(2, err)
    files = reporters.close(interrupted=True)
    assert tape == [
        ("a", "start", (0, 2)),  # seed 1 was kept: not run again
        ("b", "start", (0, 2)),
        ("a", "progress", 0, 40),
        ("b", "progress", 0, 40),
        ("a", "done", 0, 2),  # the run is in the batch before any reporter hears of it: 1 kept + 1 done
        ("b", "done", 0, 2),
        ("a", "failed", 2, "ValueError: no such thing"),
        ("b", "failed", 2, "ValueError: no such thing"),
        ("b", "close", True),
        ("a", "close", True),
    ]
    assert files == [tmp_path / "b.txt", tmp_path / "a.txt"]
    assert batch.failed[2]["seed"] == 2 and "ValueError: no such thing" in batch.failed[2]["traceback"]


def test_evolve_closes_the_recording_before_the_run_files(tmp_path, capsys):
    out, rrd = tmp_path / "run", tmp_path / "evolve.rrd"
    args = ["--runs", "2", "--workers", "1", "--goal", "100", "--max-evals", "3000", "--out", str(out)]
    assert evolve.main([*args, "--rerun", str(rrd)]) == 0
    err = capsys.readouterr().err.splitlines()
    first = [i for i, line in enumerate(err) if line.startswith(("[1/2]", "[2/2]"))]
    rerun = next(i for i, line in enumerate(err) if line.startswith("rerun: logged 2 runs"))
    wrote = next(i for i, line in enumerate(err) if line.startswith(f"wrote {out / 'summary.json'}"))
    assert len(first) == 2 and max(first) < rerun < wrote == len(err) - 1
    assert rrd.is_file() and json.loads((out / "summary.json").read_text())["completed"] == 2
    assert sorted(p.name for p in (out / "champions").iterdir()) == ["seed-0.json", "seed-1.json"]
