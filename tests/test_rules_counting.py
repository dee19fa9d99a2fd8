"""Counting rules with scripted fitness: exact evaluation counts through every loop, worked out by hand.

A scripted backend returns a fixed fitness per simulated evaluation (in the order the
loop simulates), so the counts follow from the paper's rule alone: the five initial
genotypes count 1..5, generation g >= 1 counts its children 5 + 4 (g - 1) + 1 ..
5 + 4 g, and the run stops at the first genotype that reaches the goal or at
``max_evals``, even mid generation. The compiled loop (``cgpann.loop.run_search``) and the
plain-Python loop (``cgpann.methods.base.search``, with the ES's rules and with NEAT's) are
each held to it.

The identical-network skip is checked by what it must never skip: a child whose network
differs from its parent's in an active weight (every weight of a fixed 6-5-1 network is
active), and any child when each evaluation draws its own start.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
import pytest

from cgpann.es import OnePlusLambda
from cgpann.genome import Genome, GenomeSpec
from cgpann.loop import Genotypes, run_search
from cgpann.methods.base import search
from cgpann.methods.cgpann import CGPANNConfig, run_cgpann, run_cgpann_reference
from cgpann.methods.weights_es import FixedNetwork, WeightsESConfig, weight_genotypes
from cgpann.mutation import Mutation
from cgpann.physics.kernels import register_episode
from cgpann.starts import ZERO, random_start
from cgpann.task import make_task

GOAL = 1000


@numba.njit
def fingerprint(fan_in, weights, omap, out):
    """out = (nodes, sum over nodes j of (j + 1) * sum of its used weights, output map): which network it was."""
    total = 0.0
    for j in range(fan_in.shape[0]):
        for c in range(fan_in[j]):
            total += (j + 1) * weights[j, c]
    out[0], out[1], out[2], out[3] = fan_in.shape[0], total, omap[0], omap[1]


@numba.njit
def scripted_episode(phys, ctrl, net, start, max_steps):
    """The next scripted fitness: script[0] counts the simulations, script[1:] holds the script.

    Logs each simulated evaluation: its start state (columns 0-5) and its network's fingerprint (6-9).
    """
    script, log = phys
    i = int(script[0])
    script[0] = i + 1
    if i < log.shape[0]:
        log[i, :6] = start
        fingerprint(net[1], net[3], net[7], log[i, 6:])
    return min(int(script[1 + i]), max_steps)


class ScriptPhys(NamedTuple):
    """The scripted backend's physics arguments (the script with its counter, the log)."""

    script: np.ndarray
    log: np.ndarray


# the compiled loop picks a backend's episode from its physics arguments' class (not cached: not the package's)
register_episode(ScriptPhys, scripted_episode)


def network_fingerprint(network) -> np.ndarray:
    """fingerprint() of a Network."""
    out = np.zeros(4)
    fingerprint(network.fan_in, network.weights, np.asarray(network.output_map, dtype=np.float64), out)
    return out


class ScriptedSim:
    """A backend whose i-th simulated evaluation has fitness script[i], for the compiled and the Python loops."""

    def __init__(self, script, goal: int = GOAL, init: str = "zero", init_draw: str = "run") -> None:
        self.task = make_task("paper", goal=goal, init=init, init_draw=init_draw)
        self.script = np.concatenate([[0.0], np.asarray(script, dtype=np.float64), np.zeros(1000)])
        self.log = np.full((len(self.script), 10), np.nan)
        self.phys = ScriptPhys(self.script, self.log)

    @property
    def simulated(self) -> int:
        """Evaluations simulated so far."""
        return int(self.script[0])

    @property
    def starts(self) -> np.ndarray:
        """The start state of every simulated evaluation, in order."""
        return self.log[: self.simulated, :6]

    @property
    def networks(self) -> np.ndarray:
        """The fingerprint of every simulated network, in order."""
        return self.log[: self.simulated, 6:]

    def physics(self) -> ScriptPhys:
        """The physics arguments, as Backend.physics."""
        return self.phys

    def evaluate(self, network, starts, max_steps=None):
        """The next scripted fitness, as Backend.evaluate for one start."""
        net = network.arrays()
        return np.array([scripted_episode(self.phys, None, net, starts[0], GOAL if max_steps is None else max_steps)])


SPEC = GenomeSpec(rows=5, cols=5, outputs=1)
MUTATION = Mutation(0.1, "count")


def compiled(
    sim: ScriptedSim,
    max_evals: int,
    seed: int = 0,
    skip: bool = False,
    start: np.ndarray | None = ZERO,
    genotypes: Genotypes | None = None,
) -> tuple[int, int, int, list]:
    """(counted, performed, best, history) of the compiled loop on the scripted backend."""
    rng, start_rng = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    out = run_search(genotypes or Genotypes(SPEC, MUTATION), sim, GOAL, max_evals, start, rng, start_rng, skip)
    return out.evaluations, out.performed, out.best_fitness, out.history


def python_loop(
    sim: ScriptedSim, max_evals: int, seed: int = 0, skip: bool = False, start: np.ndarray | None = ZERO
) -> tuple[int, int, int, list]:
    """(counted, performed, best, history) of the plain-Python loop on the scripted backend."""
    rng, start_rng = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    es = OnePlusLambda(lambda r: Genome.random(SPEC, r), MUTATION, rng)
    counted, performed, best, _, history = es_search(es, sim, max_evals, start, start_rng, skip)
    return counted, performed, best, history


def es_search(es, sim, max_evals: int, start, start_rng, skip: bool):
    """methods.base.search with the ES's rules (skip an offspring with its parent's network, parent history)."""
    return search(es, sim, GOAL, max_evals, start, start_rng, skip="parent" if skip else "none", history="parent")


LOOPS = {"compiled": compiled, "python": python_loop}


def script_goal_at(g: int, k: int) -> list[int]:
    """Initial fitnesses 1..5; every child below the parent; child k of generation g reaches the goal."""
    if g == 0:
        return [1, 2, 3, 4, 5][: k - 1] + [GOAL]
    return [1, 2, 3, 4, 5] + [0] * (4 * (g - 1) + k - 1) + [GOAL]


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize(("g", "k"), [(0, 1), (0, 5), (1, 1), (1, 4), (3, 2), (7, 3)])
def test_the_goal_at_child_k_of_generation_g_counts_5_plus_4_g_minus_1_plus_k(loop, g, k):
    expected = k if g == 0 else 5 + 4 * (g - 1) + k
    sim = ScriptedSim(script_goal_at(g, k))
    counted, performed, best, _ = LOOPS[loop](sim, max_evals=10_000)
    assert (counted, performed, best) == (expected, expected, GOAL)
    assert sim.simulated == expected  # nothing after the goal was simulated


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("max_evals", [1, 3, 5, 6, 8, 9, 12, 27])
def test_the_budget_ends_the_run_at_exactly_max_evals(loop, max_evals):
    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 100)  # never reaches the goal
    counted, performed, best, _ = LOOPS[loop](sim, max_evals=max_evals)
    assert (counted, performed, sim.simulated) == (max_evals, max_evals, max_evals)
    assert best == min(max_evals, 5)


@pytest.mark.parametrize("loop", LOOPS)
def test_history_records_each_parent_change_at_its_count(loop):
    # initial 1..5: parent 5 after 5 counted; gen 1 [0, 0, 7, 0]: parent 7 at 9; gen 2 [7, 3, 7, 1]: a tie
    # goes to the (later) offspring, the parent's fitness does not change, no record; gen 3 [0, GOAL]:
    # the goal at count 15, recorded by the tell of the partial generation.
    script = [1, 2, 3, 4, 5, 0, 0, 7, 0, 7, 3, 7, 1, 0, GOAL]
    sim = ScriptedSim(script)
    counted, performed, best, history = LOOPS[loop](sim, max_evals=100)
    assert (counted, performed, best) == (15, 15, GOAL)
    assert history == [[5, 5], [9, 7], [15, GOAL]]


@pytest.mark.parametrize("loop", LOOPS)
def test_equal_fitness_is_no_parent_change_in_the_history(loop):
    # Ties go to the newest genotype (tests/test_mutation_es.py), but the parent's fitness stays: the history
    # (parent changes of fitness) holds only the first generation's record; counts stay exact.
    sim = ScriptedSim([5, 5, 5, 5, 5, 5, 5, 5, 5] + [0] * 50)
    counted, performed, best, history = LOOPS[loop](sim, max_evals=21)
    assert (counted, performed, best, history) == (21, 21, 5, [[5, 5]])


# ---------------------------------------------------------------- the identical-network skip


def test_compiled_skip_never_skips_a_child_that_differs_in_an_active_weight():
    # Only the weights of a fixed 6-5-1 network vary, and every one of them is active: each mutation changes
    # the network, so every child is simulated even with the skip on.
    cfg = WeightsESConfig(hidden=5)
    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 200)
    counted, performed, _, _ = compiled(sim, max_evals=105, skip=True, genotypes=weight_genotypes(cfg))
    assert (counted, performed, sim.simulated) == (105, 105, 105)


def test_python_skip_never_skips_a_child_that_differs_in_an_active_weight():
    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 200)
    rng = np.random.default_rng(0)
    es = OnePlusLambda(lambda r: FixedNetwork.random(5, r), lambda parent, r: parent.mutated(1, r), rng)
    counted, performed, _, _, _ = es_search(es, sim, 105, np.zeros(6), rng, True)
    assert (counted, performed, sim.simulated) == (105, 105, 105)


def test_network_key_tells_apart_networks_that_differ_in_one_active_weight():
    net = FixedNetwork.random(5, np.random.default_rng(3))
    for j in range(net.n_weights if hasattr(net, "n_weights") else len(net.flat())):
        w = net.flat()
        w[j] = -w[j] if w[j] != 0 else 0.5
        other = FixedNetwork.from_flat(5, w)
        assert other.network().key() != net.network().key(), j
    assert FixedNetwork.from_flat(5, net.flat()).network().key() == net.network().key()


@pytest.mark.parametrize("loop", LOOPS)
def test_skip_fires_on_the_5x5_one_output_cell_with_a_fixed_start(loop):
    # 5x5 genomes with one output have few active genes: a 10% mutation often leaves the network as it was.
    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 400)
    counted, performed, _, _ = LOOPS[loop](sim, max_evals=305, skip=True)
    assert counted == 305 and performed == sim.simulated and performed < counted


def test_compiled_skip_never_fires_with_a_start_drawn_per_evaluation():
    # run_search is asked to skip, but a start drawn per evaluation makes every evaluation a new one
    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 400, init="random", init_draw="evaluation")
    counted, performed, _, _ = compiled(sim, max_evals=305, skip=True, start=None)
    assert (counted, performed, sim.simulated) == (305, 305, 305)
    # each evaluation's start: the paper's range (x, theta1, theta2 uniform in +-2.4 m, +-0.6 rad, at rest),
    # drawn from the start stream (seed + 1 in compiled()) in that order, as starts.random_start draws it
    start_rng = np.random.default_rng(1)
    assert np.array_equal(sim.starts, np.array([random_start(start_rng) for _ in range(305)]))
    assert np.all(np.abs(sim.starts[:, 0]) < 2.4) and np.all(np.abs(sim.starts[:, [2, 4]]) < 0.6)
    assert np.all(sim.starts[:, [1, 3, 5]] == 0.0) and sim.starts[:, 4].min() < -0.5 < 0.5 < sim.starts[:, 4].max()


def test_the_champion_is_the_first_genotype_with_the_best_fitness():
    # fitness 5 first at the 2nd evaluation, again at the 5th and 7th: the best genotype is the 2nd's, in both
    # loops, and the network the compiled loop simulates is the genotype's decoded network (output map 1, 0)
    script = [1, 5, 2, 3, 5, 0, 5, 0, 0]
    for loop in ("compiled", "python"):
        sim = ScriptedSim(script)
        rng, start_rng = np.random.default_rng(0), np.random.default_rng(1)
        if loop == "compiled":
            out = run_search(Genotypes(SPEC, MUTATION), sim, GOAL, 9, ZERO, rng, start_rng, False)
            best = out.best
        else:
            es = OnePlusLambda(lambda r: Genome.random(SPEC, r), MUTATION, rng)
            best = es_search(es, sim, 9, ZERO, start_rng, False)[3]
        prints = sim.networks
        assert not np.array_equal(prints[1], prints[4]) and not np.array_equal(prints[1], prints[6])
        assert np.array_equal(network_fingerprint(best.network()), prints[1]), loop
        assert np.all(prints[:, 2:] == [1.0, 0.0])


@pytest.mark.parametrize("loop", LOOPS)
def test_a_fixed_start_is_the_start_of_every_evaluation(loop):
    start = np.array([0.1, -0.2, 0.03, 0.0, -0.04, 0.5])
    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 50)
    LOOPS[loop](sim, max_evals=17, start=start)
    assert np.array_equal(sim.starts, np.tile(start, (17, 1)))


@pytest.mark.parametrize("run", [run_cgpann, run_cgpann_reference], ids=["compiled", "python"])
def test_skip_never_fires_with_a_start_drawn_per_evaluation(run):
    # The 5x5 / 1-output cell, where a fixed start skips often (below): with a start per evaluation the same
    # network meets another start, so every evaluation must be simulated.
    per_eval = CGPANNConfig(
        task=make_task(init="random", init_draw="evaluation", goal=50), rows=5, cols=5, outputs=1, max_evals=300
    )
    fixed = CGPANNConfig(
        task=make_task(init="random", init_draw="run", goal=50), rows=5, cols=5, outputs=1, max_evals=300
    )
    r = run(per_eval, 4)
    assert r.evaluations_performed == r.evaluations and r.start_state is None
    f = run(fixed, 4)
    assert f.evaluations_performed < f.evaluations  # the skip does fire on this cell


# ---------------------------------------------------------------- NEAT's counting


class KeyedCandidate:
    """A NEAT candidate that tells the scripted backend which genome it is."""

    def __init__(self, cand, board: dict) -> None:
        self.cand, self.board = cand, board
        self.known_fitness = cand.known_fitness
        self.key = cand.key

    def network(self):
        """The candidate's network; notes its genome key for the backend."""
        self.board["key"] = self.cand.key
        return self.cand.network()


class KeyedSim:
    """Fitness by genome key: the goal for one (generation, key), else a fixed small value per key."""

    def __init__(self, target: tuple[int, int] | None, board: dict) -> None:
        self.target, self.board = target, board
        self.simulated = 0

    def evaluate(self, network, starts, max_steps=None):
        """Scripted fitness of the genome whose network was just asked for."""
        self.simulated += 1
        key = self.board["key"]
        if (self.board["generation"], key) == self.target:
            return np.array([GOAL])
        return np.array([key % 7])


def neat_run(pop_size: int, target, max_evals: int):
    """Run methods.base.search on NEAT with keyed fitness; return the counts and the population orders seen."""
    pytest.importorskip("neat")
    from cgpann.methods.base import search as method_search
    from cgpann.methods.neat import NEAT

    board: dict = {"generation": 0}
    orders: list[list[int]] = []
    opt = NEAT(6, pop_size, GOAL, seed=11)

    class Driver:
        generation = 0

        def ask(self):
            orders.append(list(opt.population.population))  # neat-python's population dict, in its order
            board["generation"] = len(orders) - 1
            return [KeyedCandidate(c, board) for c in opt.ask()]

        def tell(self, fits):
            opt.tell(fits)

    sim = KeyedSim(target, board)
    counted, performed, best, _, _ = method_search(
        Driver(), sim, GOAL, max_evals, np.zeros(6), np.random.default_rng(0)
    )
    return counted, performed, best, orders, sim


@pytest.mark.parametrize("generation", [0, 1, 3])
def test_neat_counts_pop_size_times_generation_plus_index_and_skips_elites(generation):
    pop = 12
    # First find the population orders of this seed, then aim the goal at a genome that is not an elite and
    # sits away from the middle of its generation (so order matters).
    _, _, _, orders, _ = neat_run(pop, None, pop * (generation + 1))
    previous = set().union(*orders[:generation]) if generation else set()
    fresh = [i for i, key in enumerate(orders[generation]) if key not in previous]
    index = fresh[0] if fresh[0] != (pop - 1) / 2 else fresh[1]
    target = (generation, orders[generation][index])
    counted, performed, best, orders2, sim = neat_run(pop, target, 10_000)
    assert best == GOAL and orders2 == orders[: generation + 1]
    assert counted == pop * generation + index + 1  # NEAT 1.2's pop_size * (generation - 1) + index, 1-based
    # elites: genomes of an earlier generation carried over unchanged (same key) are counted, not simulated
    elites = sum(1 for g in range(1, generation + 1) for key in orders[g] if key in set().union(*orders[:g]))
    elites_before_goal = elites - sum(1 for key in orders[generation][index:] if key in previous)
    assert performed == sim.simulated == counted - elites_before_goal
    if generation:
        assert elites_before_goal >= 1  # neat-python keeps each species' champion (elitism = 1)


def test_neat_tell_refuses_a_wrong_number_of_fitnesses():
    pytest.importorskip("neat")
    from cgpann.methods.neat import NEAT

    opt = NEAT(6, 10, GOAL, seed=1)
    n = len(opt.ask())
    for k in (n - 1, n + 1):
        with pytest.raises(ValueError, match=f"tell needs {n} fitnesses; got {k}"):
            opt.tell([0.0] * k)


# Fitness of genome index i (in the population's order) of generation g: a per-generation level that rises,
# holds (a tie with an earlier generation's best) and falls, and within a generation ties between odd indices.
LEVELS = (1.0, 3.0, 3.0, 2.0, 5.0, 5.0, 0.0, 4.0)


def neat_state(population) -> tuple:
    """What a neat.Population carries from one generation to the next, as plain data."""
    species = tuple(
        (sid, s.created, s.last_improved, tuple(s.members), tuple(s.fitness_history))
        for sid, s in sorted(population.species.species.items())
    )
    return population.generation, population.best_genome.key, tuple(population.population), species


def test_neat_ask_tell_is_neat_populations_own_run_split_at_the_evaluation():
    # NEAT's docstring: ask/tell is the body of neat.Population.run (neat-python 2.0.0) split at the evaluation.
    # So from the same configuration and seed, a generation told through tell leaves the population as
    # Population.run leaves it after evaluating that generation with the same fitnesses: the same generation
    # number, best genome ever (replaced only by a strictly fitter one), next population and species (their
    # creation and last-improvement generations, which stagnation reads).
    neat = pytest.importorskip("neat")
    from cgpann.methods.neat import NEAT, make_neat_config, neat_config_text

    pop_size, goal, seed = 12, 1000, 5

    def fitness(g: int, i: int) -> float:
        return LEVELS[g] + 0.5 * (i % 2)

    reference, told = [], []

    def evaluate(genomes, config):
        g = len(reference)
        for i, (_, genome) in enumerate(genomes):
            genome.fitness = fitness(g, i)
        reference.append(None)  # filled after the generation ends

    population = neat.Population(make_neat_config(neat_config_text(6, pop_size, goal)), seed=seed)
    for g in range(len(LEVELS)):
        population.run(evaluate, 1)
        reference[g] = neat_state(population)
    opt = NEAT(6, pop_size, goal, seed=seed)
    for g in range(len(LEVELS)):
        n = len(opt.ask())
        opt.tell([fitness(g, i) for i in range(n)])
        told.append(neat_state(opt.population))
        assert opt.generation == g + 1
    assert told == reference
    assert [r[1] for r in reference] != [reference[0][1]] * len(LEVELS)  # the best genome does change


def test_the_compiled_one_fifth_rule_changes_the_rate_after_each_window_by_its_success_share():
    # Rechenberg's 1/5 rule (cgpann.mutation.one_fifth_rule): after each window of 2 generations the rate is
    # divided by 0.817 when more than 1/5 of them succeeded (an offspring strictly fitter than its parent),
    # multiplied by 0.817 when fewer did. Initial fitnesses 1..5 (parent 5), then generations of 4 children:
    # 1: 6 (success), 2: 7 (success) -> 2 of 2: rate / 0.817 at evaluation 13; 3, 4: no child above 7 -> 0 of 2:
    # rate * 0.817 at 21; 5: a 7 (a tie: taken, no success), 6: nothing -> 0 of 2: rate * 0.817 at 29.
    mutation = Mutation(0.1, "count", rate_adaptation="one-fifth", rate_window=2)
    script = [1, 2, 3, 4, 5] + [6, 0, 0, 0] + [7, 0, 0, 0] + [0] * 8 + [7, 0, 0, 0] + [0] * 4
    sim = ScriptedSim(script)
    rng, start_rng = np.random.default_rng(0), np.random.default_rng(1)
    out = run_search(Genotypes(SPEC, mutation), sim, GOAL, 29, ZERO, rng, start_rng, False)
    up = 0.1 / 0.817
    assert out.evaluations == 29 and out.history == [[5, 5], [9, 6], [13, 7]]  # the parent's changes; the tie is none
    assert out.rate_history == [[13, up], [21, up * 0.817], [29, up * 0.817 * 0.817]]


def test_the_compiled_loop_refuses_a_damping_task_on_a_backend_without_a_damping_episode():
    # A damping task needs the damping episode (cgpann.fitness); a backend without one is refused by name
    # rather than run with the steps fitness. The scripted backend has none.
    sim = ScriptedSim([1] * 10)
    sim.task = make_task("paper", goal=GOAL, fitness="damping")
    rng, start_rng = np.random.default_rng(0), np.random.default_rng(1)
    with pytest.raises(ValueError, match="the damping fitness needs a compiled damping episode; ScriptPhys has none"):
        run_search(Genotypes(SPEC, MUTATION), sim, GOAL, 5, ZERO, rng, start_rng, False)
    assert sim.simulated == 0


def test_the_compiled_hybrid_tunes_after_every_kth_generation():
    # Tuning(when="every:2"): a tuning moment after generations 2, 4, ... (cgpann.tuning.Tuning.due; the initial
    # generation is 1), each tuning spending its budget of 3 evaluations when nothing improves (every scripted
    # fitness after the initial 1..5 is 0). 30 evaluations: generation 1 (5), 2 (9), tuning (12), 3 (16),
    # 4 (20), tuning (23), 5 (27), then generation 6 ends at the budget: two tunings, 6 of the evaluations.
    pytest.importorskip("cma")
    from cgpann.tuning import Tuning

    sim = ScriptedSim([1, 2, 3, 4, 5] + [0] * 200)
    rng, start_rng = np.random.default_rng(0), np.random.default_rng(1)
    genotypes = Genotypes(SPEC, MUTATION, tuning=Tuning(when="every:2", evals=3))
    out = run_search(genotypes, sim, GOAL, 30, ZERO, rng, start_rng, False)
    assert (out.evaluations, out.generations) == (30, 6)
    assert out.tuning == {"tunings": 2, "evaluations": 6, "improved": 0}


def test_the_compiled_adaptive_size_run_is_the_python_loops_seed_for_seed():
    # run_cgpann_reference is the same run as run_cgpann by the plain-Python loop (its docstring), here with an
    # adaptive network size: output genes limited to the first 1 of 6 columns, one more after every 2 generations
    # without improvement (the Python side's limit: cgpann.mutation.limited_table, inputs + rows * cols_used).
    cfg = CGPANNConfig(task=make_task(goal=200), rows=2, cols=6, outputs=1, max_evals=80, cols_start=1, grow_after=2)
    compiled_run, python_run = run_cgpann(cfg, 3), run_cgpann_reference(cfg, 3)
    assert compiled_run.cols_history == python_run.cols_history and len(compiled_run.cols_history) == 5
    assert (compiled_run.evaluations, compiled_run.history) == (python_run.evaluations, python_run.history)
