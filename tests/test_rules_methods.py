"""The Python search loop's rules (cgpann.methods.base.search, seeded_start), on scripted runs worked out by hand.

The rules are the module docstring's (the paper's and NEAT 1.2's counting): every candidate
asked for is counted in order, up to and including the first that reaches the goal or until
max_evals are counted; a candidate skipped (``known``: it carries its fitness; ``parent``: its
network's key is its parent's) is counted, not simulated, and only on a fixed start; the best
is the first candidate with the highest fitness; ``history="best"`` records [count, fitness]
at each new best and does not tell the batch the run ends in; ``history="parent"`` tells every
batch (the last one's evaluated prefix) and records each change of the parent's fitness. A run's
two random streams are spawned from SeedSequence(seed): evolution first, start second.
"""

from __future__ import annotations

import numpy as np
import pytest

from cgpann.methods.base import search, seeded_start
from cgpann.starts import CANONICAL, ZERO, random_start

GOAL = 100


class Net:
    """A network stand-in: its key is its name."""

    def __init__(self, name: str) -> None:
        self.name = name

    def key(self) -> bytes:
        """The name as bytes."""
        return self.name.encode()


class Cand:
    """A candidate with a network name and, optionally, a known fitness."""

    def __init__(self, name: str, known_fitness: int | None = None) -> None:
        self.name, self.known_fitness = name, known_fitness

    def network(self) -> Net:
        """Its network."""
        return Net(self.name)


class Sim:
    """Fitness by network name; logs (name, start, max_steps) of every simulation."""

    def __init__(self, fitness: dict[str, int]) -> None:
        self.fitness, self.log = fitness, []

    def evaluate(self, network, starts, max_steps=None):
        """The scripted fitness of the network."""
        assert starts.shape == (1, 6)
        self.log.append((network.name, starts[0].copy(), max_steps))
        return np.array([self.fitness[network.name]])


class Batches:
    """An optimizer that asks the given batches in turn and records what it was told."""

    def __init__(self, batches: list[list[Cand]]) -> None:
        self.batches, self.told, self.generation = batches, [], 0

    def ask(self) -> list[Cand]:
        """The next batch."""
        self.generation += 1
        return self.batches[self.generation - 1]

    def tell(self, fits) -> None:
        """Record the fitnesses."""
        self.told.append(list(fits))


class ES(Batches):
    """A (1 + lambda) stand-in: the parent is the first candidate; a candidate at least as fit replaces it."""

    def __init__(self, batches) -> None:
        super().__init__(batches)
        self.parent, self.parent_fitness = None, -1

    def tell(self, fits) -> bool:
        """Select; True when the parent changed (as OnePlusLambda.tell)."""
        super().tell(fits)
        batch = self.batches[self.generation - 1]
        changed = False
        for cand, f in zip(batch, fits, strict=False):
            if f >= self.parent_fitness:
                self.parent, self.parent_fitness, changed = cand, f, True
        return changed


def names(*ns: str) -> list[Cand]:
    """Candidates by name."""
    return [Cand(n) for n in ns]


def test_counting_stops_at_the_first_candidate_reaching_the_goal_mid_batch():
    sim = Sim({"a": 3, "b": 7, "c": 7, "d": 1, "e": GOAL, "f": GOAL, "g": 2})
    opt = Batches([names("a", "b", "c"), names("d", "e", "f", "g")])
    counted, performed, best, cand, history = search(opt, sim, GOAL, 1000, ZERO, np.random.default_rng(0))
    assert (counted, performed, best, cand.name) == (5, 5, GOAL, "e")
    assert [n for n, _, _ in sim.log] == ["a", "b", "c", "d", "e"]
    assert all(np.array_equal(s, ZERO) and m == GOAL for _, s, m in sim.log)  # the goal is the episode's length
    assert history == [[1, 3], [2, 7], [5, GOAL]]  # each new best; the tie at c is none
    assert opt.told == [[3, 7, 7]]  # the batch the run ends in is not told (history "best")


def test_a_fitness_above_the_goal_reaches_it():
    # "reaches the goal" is fitness >= goal: a backend that scores past the goal ends the run there too
    sim = Sim({"a": 3, "b": GOAL + 5, "c": GOAL})
    counted, performed, best, cand, _ = search(Batches([names("a", "b", "c")]), sim, GOAL, 9, ZERO, None)
    assert (counted, performed, best, cand.name) == (2, 2, GOAL + 5, "b")


@pytest.mark.parametrize("max_evals", [1, 2, 3, 4, 6])
def test_the_budget_ends_the_run_at_exactly_max_evals(max_evals):
    sim = Sim({n: i for i, n in enumerate("abcdef")})
    opt = Batches([names("a", "b", "c"), names("d", "e", "f")])
    counted, performed, best, cand, _ = search(opt, sim, GOAL, max_evals, ZERO, np.random.default_rng(0))
    assert (counted, performed, best, cand.name) == (max_evals, max_evals, max_evals - 1, "abcdef"[max_evals - 1])
    assert len(opt.told) == (1 if max_evals > 3 else 0)


def test_the_best_is_the_first_candidate_with_the_highest_fitness():
    sim = Sim({"a": 5, "b": 9, "c": 9, "d": 9})
    counted, _, best, cand, _ = search(Batches([names("a", "b"), names("c", "d")]), sim, GOAL, 4, ZERO, None)
    assert (counted, best, cand.name) == (4, 9, "b")


def test_known_fitness_is_counted_not_simulated_on_a_fixed_start_only():
    batches = [[Cand("a"), Cand("b", known_fitness=4), Cand("c")]]
    sim = Sim({"a": 1, "b": 0, "c": 2})  # b's simulated fitness would differ from the known one
    counted, performed, best, cand, _ = search(Batches(batches), sim, GOAL, 3, ZERO, None)
    assert (counted, performed, best, cand.name) == (3, 2, 4, "b")
    assert [n for n, _, _ in sim.log] == ["a", "c"]
    # skip "none" simulates it
    sim = Sim({"a": 1, "b": 0, "c": 2})
    assert search(Batches(batches), sim, GOAL, 3, ZERO, None, skip="none")[:3] == (3, 3, 2)
    # a start drawn per evaluation simulates it, each on its own draw from the start stream, in order
    sim = Sim({"a": 1, "b": 0, "c": 2})
    counted, performed, best, _, _ = search(Batches(batches), sim, GOAL, 3, None, np.random.default_rng(8))
    assert (counted, performed, best) == (3, 3, 2)
    draws = np.random.default_rng(8)
    for _, s, _ in sim.log:
        assert np.array_equal(s, random_start(draws))


def test_parent_skip_gives_a_child_with_the_parents_network_the_parents_fitness():
    # generation 1: a (5), b (3): a is the parent. generation 2: a copy of a's network (not simulated, 5),
    # c (6): c the parent (recorded). generation 3: a's network again is simulated (c is the parent now), then
    # c's network is skipped (6). The ES is told every batch; the last one's evaluated prefix.
    batches = [names("a", "b"), [Cand("a"), Cand("c")], [Cand("a"), Cand("c"), Cand("d")]]
    sim = Sim({"a": 5, "b": 3, "c": 6, "d": 1})
    opt = ES(batches)
    counted, performed, best, _, history = search(opt, sim, GOAL, 7, ZERO, None, skip="parent", history="parent")
    assert [n for n, _, _ in sim.log] == ["a", "b", "c", "a", "d"]
    assert (counted, performed, best) == (7, 5, 6)
    assert opt.told == [[5, 3], [5, 6], [5, 6, 1]]
    assert history == [[2, 5], [4, 6]]
    # the budget mid batch: the evaluated prefix is told
    opt = ES(batches)
    search(opt, Sim({"a": 5, "b": 3, "c": 6, "d": 1}), GOAL, 5, ZERO, None, skip="parent", history="parent")
    assert opt.told == [[5, 3], [5, 6], [5]]


def test_parent_skip_never_fires_with_a_start_per_evaluation():
    batches = [names("a", "b"), names("a", "a")]
    sim = Sim({"a": 5, "b": 3})
    out = search(ES(batches), sim, GOAL, 4, None, np.random.default_rng(1), skip="parent", history="parent")
    assert out[:2] == (4, 4)


def test_progress_is_told_the_final_count_and_best():
    calls = []
    sim = Sim({"a": 3, "b": GOAL})
    search(Batches([names("a", "b")]), sim, GOAL, 9, ZERO, None, 42, lambda *a: calls.append(a))
    assert calls == [(42, 2, GOAL)]
    search(Batches([names("a", "b")]), sim, GOAL, 9, ZERO, None, progress=lambda *a: calls.append(a))
    assert calls[1:] == [(0, 2, GOAL)]  # without a seed the report names seed 0 (search's default)


def test_progress_is_told_when_more_than_half_a_second_passed_since_it_was_last_told(monkeypatch):
    # A clock the optimizer moves: batch b is asked at 0.375 b s. A report is due after a batch when more than
    # 0.5 s passed since the last (the search's start at 0 s): after batches 2 (0.75 s), 4 (1.5 s) and 6 (2.25 s);
    # batch 7 reaches the goal: the final report. Each batch has one candidate of fitness b.
    import cgpann.methods.base as base

    clock = {"t": 0.0}

    class Clock:
        @staticmethod
        def perf_counter() -> float:
            return clock["t"]

    class Timed(Batches):
        def ask(self):
            clock["t"] = 0.375 * (self.generation + 1)
            return super().ask()

    monkeypatch.setattr(base, "time", Clock)
    calls = []
    sim = Sim({f"c{b}": b for b in range(1, 7)} | {"c7": GOAL})
    opt = Timed([names(f"c{b}") for b in range(1, 8)])
    search(opt, sim, GOAL, 100, ZERO, None, 3, lambda *a: calls.append(a))
    assert calls == [(3, 2, 2), (3, 4, 4), (3, 6, 6), (3, 7, GOAL)]


@pytest.mark.parametrize(("skip", "history"), [("parents", "best"), ("known", "all"), ("", "")])
def test_unknown_rules_are_refused_by_name(skip, history):
    with pytest.raises(ValueError, match=r"skip must be one of \('known', 'parent', 'none'\) and history one of"):
        search(Batches([]), Sim({}), GOAL, 1, ZERO, None, skip=skip, history=history)


@pytest.mark.parametrize("seed", [0, 7])
def test_a_runs_streams_are_spawned_from_the_seed_evolution_first(seed):
    evo, start = np.random.SeedSequence(seed).spawn(2)
    rng, start_rng, s, per_eval = seeded_start("random", "run", seed)
    assert rng.random() == np.random.default_rng(evo).random()
    assert np.array_equal(s, random_start(np.random.default_rng(start)))  # the start: the start stream's first draw
    after = np.random.default_rng(start)
    random_start(after)
    assert start_rng.random() == after.random() and per_eval is False
    rng, start_rng, s, per_eval = seeded_start("random", "evaluation", seed)
    assert s is None and per_eval is True
    assert start_rng.random() == np.random.default_rng(start).random()  # nothing drawn yet: each evaluation draws
    for init, fixed in (("zero", ZERO), ("canonical", CANONICAL)):
        for draw in ("run", "evaluation"):
            rng, start_rng, s, per_eval = seeded_start(init, draw, seed)
            assert np.array_equal(s, fixed) and per_eval is False
            assert start_rng.random() == np.random.default_rng(start).random()
            assert rng.random() == np.random.default_rng(evo).random()


# ---------------------------------------------------------------- the damping fitness and its success tests
# (cgpann.fitness: a candidate's fitness is sim.damping's third array; the success test is NEAT 1.2's: the goal
# from the start, then at least DAMPING_PASS = 200 of the 625 Gruau starts for 1,000 decisions; rule "best" tests
# each new best at once, rule "species" one champion after each whole generation; the run stops at the first pass.)


class DampSim:
    """Damping fitness, long run and generalization scripted by network name; logs every success-test episode."""

    def __init__(self, fitness: dict[str, float], long_run: dict[str, int], general: dict[str, int]) -> None:
        self.fitness, self.long_run, self.general = fitness, long_run, general
        self.task = type("T", (), {"goal": GOAL})()
        self.tested: list[str] = []

    def damping(self, network, starts):
        """(balanced, jiggle sums, fitnesses) of one start: three different arrays."""
        assert starts.shape == (1, 6)
        return np.array([7]), np.array([-5.0]), np.array([self.fitness[network.name]])

    def evaluate(self, network, starts, max_steps=None):
        """The success test's episodes: the long run from the start, or the 625 starts (the first n balance)."""
        if len(starts) == 1:
            self.tested.append(network.name)
            return np.array([self.long_run[network.name]])
        assert len(starts) == 625 and max_steps == 1000
        return np.where(np.arange(625) < self.general[network.name], 1000, 999)


class Species(Batches):
    """A NEAT stand-in: after each generation the success test's candidate is the generation's fittest."""

    def success_candidate(self, fits) -> int:
        """The index of the first highest fitness of the last batch (NEAT refuses a partial batch)."""
        assert len(fits) == len(self.batches[self.generation - 1])
        return int(np.argmax(fits))


DAMP = DampSim(
    {"a": 0.25, "b": 0.5, "c": 0.375, "d": 0.75, "e": 0.875, "f": 0.125},
    {"a": 40, "b": GOAL, "c": GOAL, "d": GOAL, "e": GOAL, "f": 0},
    {"a": 0, "b": 199, "c": 625, "d": 200, "e": 625, "f": 0},
)


def damp(fitness=DAMP) -> DampSim:
    """A fresh copy of the scripted damping backend."""
    return DampSim(fitness.fitness, fitness.long_run, fitness.general)


def test_damping_rule_best_tests_each_new_best_at_once_and_stops_at_the_first_pass():
    from cgpann.fitness import SuccessTests

    # a (0.25, a new best: its long run fails), b (0.5: reaches the goal, 199 of 625: fails), c (0.375: not a new
    # best, not tested, though it would pass). Then g, which carries a known fitness 0.625 (taken as it is, a
    # float; not simulated): a new best, tested, and its network (c's) passes: the run ends before d and e.
    sim, tests = damp(), SuccessTests("best")
    g = Cand("c", known_fitness=0.625)
    opt = Batches([names("a", "b", "c"), [g, Cand("d"), Cand("e")]])
    counted, performed, best, cand, history = search(opt, sim, GOAL, 100, ZERO, None, tests=tests)
    assert sim.tested == ["a", "b", "c"]
    assert (counted, performed, best, cand) == (4, 3, 0.625, g)
    assert history == [[1, 0.25], [2, 0.5], [4, 0.625]]
    assert (tests.tested, tests.episodes, tests.passed.generalization) == (3, 1 + 626 + 626, 625)
    assert opt.told == [[0.25, 0.5, 0.375]]


def test_damping_rule_species_tests_one_champion_after_each_whole_generation():
    from cgpann.fitness import SuccessTests

    # Generation 1: a, b, c: none tested during it (no test at a new best); after it the fittest, b, fails (199).
    # Generation 2: d, e, f: after it the fittest, e, passes: the run ends with every candidate of it counted.
    batches = [names("a", "b", "c"), names("d", "e", "f")]
    sim, tests = damp(), SuccessTests("species")
    counted, performed, best, cand, _ = search(Species(batches), sim, GOAL, 100, ZERO, None, tests=tests)
    assert sim.tested == ["b", "e"]
    assert (counted, performed, best, cand.name) == (6, 6, 0.875, "e")
    assert (tests.tested, tests.passed.generalization) == (2, 625)
    # A budget that ends exactly with generation 2 still tests it; one that ends inside it does not.
    sim, tests = damp(), SuccessTests("species")
    out = search(Species(batches), sim, GOAL, 6, ZERO, None, tests=tests)
    assert sim.tested == ["b", "e"] and out[3].name == "e" and tests.passed is not None
    sim, tests = damp(), SuccessTests("species")
    out = search(Species(batches), sim, GOAL, 5, ZERO, None, tests=tests)
    assert sim.tested == ["b"] and out[:3] == (5, 5, 0.875) and tests.passed is None


def test_progress_is_not_told_at_exactly_half_a_second(monkeypatch):
    # As above with batch b asked at 0.25 b s (exact in binary): after batch 2 exactly 0.5 s passed, which is not
    # more than 0.5 s: reports after batches 3 (0.75 s) and 6 (0.75 s after 3), then the final one at batch 7.
    import cgpann.methods.base as base

    clock = {"t": 0.0}

    class Clock:
        @staticmethod
        def perf_counter() -> float:
            return clock["t"]

    class Timed(Batches):
        def ask(self):
            clock["t"] = 0.25 * (self.generation + 1)
            return super().ask()

    monkeypatch.setattr(base, "time", Clock)
    calls = []
    sim = Sim({f"c{b}": b for b in range(1, 7)} | {"c7": GOAL})
    search(Timed([names(f"c{b}") for b in range(1, 8)]), sim, GOAL, 100, ZERO, None, 3, lambda *a: calls.append(a))
    assert calls == [(3, 3, 3), (3, 6, 6), (3, 7, GOAL)]


class Comma(Batches):
    """A comma-selection stand-in: the parent is each batch's first fittest, fitter than the last parent or not."""

    def __init__(self, batches) -> None:
        super().__init__(batches)
        self.parent, self.parent_fitness = None, -1

    def tell(self, fits) -> bool:
        """Select; True (the parent always changes)."""
        super().tell(fits)
        i = int(np.argmax(fits))
        self.parent, self.parent_fitness = self.batches[self.generation - 1][i], fits[i]
        return True


def test_parent_history_records_every_change_of_the_parents_fitness_a_fall_too():
    # history "parent" records [count, parent fitness] at each change of it: 5 after batch 1, 2 after batch 2
    # (a fall), the goal after batch 3 (told its evaluated prefix).
    sim = Sim({"a": 5, "b": 3, "c": 2, "d": 1, "e": GOAL})
    opt = Comma([names("a", "b"), names("c", "d"), names("e", "f")])
    out = search(opt, sim, GOAL, 100, ZERO, None, history="parent")
    assert out[4] == [[2, 5], [4, 2], [5, GOAL]]


def test_run_python_uses_the_optimizer_it_is_given_and_the_tasks_fitness():
    # run_python's docstring: the optimizer is ``optimizer(rng, seed)`` when given; the task's fitness "damping"
    # runs the damping fitness with its success tests (the result names the rule and counts the test episodes).
    from cgpann.methods.base import run_python
    from cgpann.methods.cgpann import CGPANNConfig
    from cgpann.task import make_task

    config = CGPANNConfig(task=make_task(goal=50), rows=1, cols=2, max_evals=3)
    made = []

    def factory(rng, seed):
        made.append(seed)
        return config.optimizer(rng, seed)

    r = run_python(config, 4, optimizer=factory)
    assert made == [4] and r.evaluations == 3 and r.fitness_rule is None
    damping = CGPANNConfig(task=make_task(goal=50, fitness="damping"), rows=1, cols=2, max_evals=3)
    d = run_python(damping, 4)
    assert d.fitness_rule == "damping" and d.test_episodes >= 1 and isinstance(d.best_fitness, float)
