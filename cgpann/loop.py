"""The compiled search loop: a whole (1 + lambda)-ES or random-search run in numba, back in Python every chunk.

:func:`run_search` runs exactly the algorithm that :func:`cgpann.experiment.search`
runs with :class:`cgpann.es.OnePlusLambda` or :class:`cgpann.es.RandomSearch` (the
counting rules of :mod:`cgpann.experiment`, selection with ties to the newest, the
history of parent changes, the best genotype so far), but new genotypes, point
mutation, decoding to the active network, the identical-network skip, the closed-loop
episode, selection and counting all run in compiled code. Python gets control back
after every chunk of about ``CHUNK_SECONDS`` of work, for progress reports and Ctrl-C.

Genotypes are CGPANN genomes (:mod:`cgpann.genome`). A search may let only some genes
vary (:class:`Genotypes`): the weight-only baseline is a fixed 6-H-1 genome whose
weights alone are drawn and mutated (:mod:`cgpann.baselines`).

Random numbers. The loop takes uniforms in [0, 1) from buffers that Python fills from
the run's two numpy Generators (evolution and start streams). It stops a chunk before
a generation that could run a buffer dry; the unused tail is carried into the next
buffer. So a run consumes exactly the sequence of ``rng.random()`` values, whatever
the chunk sizes, and the plain-Python ES (``experiment.search`` with OnePlusLambda,
``Genome.random`` and ``Mutation``) given the same Generators makes an identical run
(tests/test_loop.py). The uniforms are taken in this order:

- a new genotype: one per varying gene, in gene order (``Genome.from_uniforms``); none for the
  genotypes of a given initial population (``run_search(population=...)``);
- a mutation (``Mutation``): count mode n uniforms choosing n distinct varying genes
  (Floyd's algorithm), probability mode one per varying gene (chosen if < rate); then
  one per chosen gene, ascending, for its new value;
- a start drawn per evaluation (start stream): x, theta1, theta2, as ``starts.random_start``.

The episode is the backend's compiled closed loop, passed in as a first-class function,
so one loop serves every backend.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba
import numpy as np

from cgpann.genome import Genome, GenomeSpec, decode, draw_genes, gene_table
from cgpann.mutation import Mutation, change_genes, choose_by_probability, choose_genes, chooser_scratch
from cgpann.starts import RANDOM_THETA, RANDOM_X

CHUNK_SECONDS = 0.25  # work between returns to Python
BUFFER = 1 << 20  # uniforms per buffer refill (8 MiB)
PROGRESS_SECONDS = 0.5

# Fields of the run's int64 state vector.
COUNTED, PERFORMED, GENERATIONS, BEST, PARENT_FITNESS, DECISIONS, N_HISTORY, U_POS, S_POS = range(9)
N_STATE = 9
# order[PARENT_SLOT] is the parent's slot in the genome pool, order[BEST_SLOT] the best genotype's;
# order[2 + i] is the slot of the i-th genotype of the current generation.
PARENT_SLOT, BEST_SLOT = 0, 1


@dataclass(frozen=True)
class Genotypes:
    """What a search varies: the genome shape, the mutation, and which genes vary (default all)."""

    spec: GenomeSpec
    mutation: Mutation
    template: Genome | None = None  # the fixed genes' values (required when not all genes vary)
    varying: np.ndarray | None = None  # ascending gene indices that are drawn and mutated

    def varying_genes(self) -> np.ndarray:
        """The indices of the genes that vary, ascending."""
        if self.varying is None:
            return np.arange(self.spec.length, dtype=np.int64)
        return np.asarray(self.varying, dtype=np.int64)

    def n_changed(self) -> int:
        """Genes changed per mutation in count mode."""
        m = len(self.varying_genes())
        return min(self.mutation.n_genes(m), m)


@dataclass
class SearchOutcome:
    """What :func:`run_search` returns."""

    evaluations: int  # counted
    performed: int  # simulated
    best_fitness: int
    best: Genome
    history: list[list[int]]
    generations: int
    decisions: int  # decisions simulated, the failing one included


# ---------------------------------------------------------------------------------------
# Genotype operations on a pool of genomes: (connections, weights, switches, functions,
# outputs), each with a leading slot axis.
# ---------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _copy_row(arr, src, dst):
    """arr[dst] = arr[src] for a C-contiguous array, as one flat loop."""
    flat = arr.reshape(arr.shape[0], -1)
    for i in range(flat.shape[1]):
        flat[dst, i] = flat[src, i]


@numba.njit(cache=True)
def copy_genome(pool, src, dst):
    """Copy the genome in slot src to slot dst."""
    conn, weights, switches, functions, outputs = pool
    _copy_row(conn, src, dst)  # element loops over flat rows: 4x faster than numba's slice assignment here
    _copy_row(weights, src, dst)
    _copy_row(switches, src, dst)
    _copy_row(functions, src, dst)
    _copy_row(outputs, src, dst)


@numba.njit(cache=True)
def new_genome(pool, slot, template, varying, u, pos, shape):
    """A random genome in slot: the template with every varying gene drawn; returns the next uniform's index."""
    conn, weights, switches, functions, outputs = pool
    table, n_in = shape[0], shape[1]
    if varying.shape[0] < conn.shape[1] * (3 * conn.shape[2] + 1) + outputs.shape[1]:  # fixed genes exist
        t_conn, t_weights, t_switches, t_functions, t_outputs = template
        conn[slot] = t_conn
        weights[slot] = t_weights
        switches[slot] = t_switches
        functions[slot] = t_functions
        outputs[slot] = t_outputs
    m = varying.shape[0]
    draw_genes(conn[slot], weights[slot], switches[slot], functions[slot], outputs[slot], table, varying,
               u[pos : pos + m], n_in)  # fmt: skip
    return pos + m


@numba.njit(cache=True)
def mutate_genome(pool, slot, varying, u, pos, shape, mutation, chosen, picked):
    """Point-mutate the genome in slot (module docstring); returns the next uniform's index."""
    conn, weights, switches, functions, outputs = pool
    table, n_in = shape[0], shape[1]
    by_probability, n_changed, rate = mutation
    m = varying.shape[0]
    if by_probability:
        k = choose_by_probability(rate, u[pos : pos + m], picked)
        pos += m
    else:
        k = choose_genes(m, u[pos : pos + n_changed], chosen, picked)
        pos += n_changed
    for i in range(k):
        picked[i] = varying[picked[i]]
    change_genes(conn[slot], weights[slot], switches[slot], functions[slot], outputs[slot], table, picked, k,
                 u[pos : pos + k], n_in)  # fmt: skip
    return pos + k


@numba.njit(cache=True)
def decode_slot(pool, nets, slot, n_in, fids, active, where):
    """Decode the genome in slot into the network arrays of the same slot."""
    conn, weights, switches, functions, outputs = pool
    fns, fan, src, wts, outs, sizes = nets
    sizes[slot] = decode(conn[slot], switches[slot], weights[slot], functions[slot], outputs[slot], n_in, fids, active,
                         where, fns[slot], fan[slot], src[slot], wts[slot], outs[slot])  # fmt: skip


@numba.njit(cache=True)
def same_network(nets, a, b):
    """True when the decoded networks of slots a and b compute the same thing (as Network.key)."""
    fns, fan, src, wts, outs, sizes = nets
    m = sizes[a]
    if m != sizes[b]:
        return False
    for o in range(outs.shape[1]):
        if outs[a, o] != outs[b, o]:
            return False
    for j in range(m):
        if fns[a, j] != fns[b, j] or fan[a, j] != fan[b, j]:
            return False
        for c in range(fan[a, j]):
            if src[a, j, c] != src[b, j, c] or wts[a, j, c] != wts[b, j, c]:
                return False
    return True


@numba.njit(cache=True)
def network_of(nets, slot, extras):
    """The decoded network of slot as the episode's ``net`` tuple."""
    fns, fan, src, wts, outs, sizes = nets
    biases, responses, output_map = extras
    m = sizes[slot]
    return (fns[slot, :m], fan[slot, :m], src[slot, :m], wts[slot, :m], biases[:m], responses[:m], outs[slot],
            output_map)  # fmt: skip


# ---------------------------------------------------------------------------------------
# The algorithm: one generation, and a chunk of generations.
# ---------------------------------------------------------------------------------------


@numba.njit  # not cached: numba cannot cache a function that takes a function (episode) argument
def generation(episode, phys, ctrl, genotypes, es, run, u, su, start):
    """Ask, evaluate and tell one generation (the rules of experiment.search with OnePlusLambda / RandomSearch)."""
    pool, nets, extras, template, given, varying, shape, mutation, chosen, picked, active, where = genotypes
    offspring, initial, fresh, skip, per_eval, goal, max_evals = es
    state, order, history = run
    n_in = shape[1]
    first = state[PARENT_FITNESS] < 0
    k = initial if first else offspring
    batch_fitness, batch_index = -1, -1
    for i in range(k):
        child = order[2 + i]
        if first and given[0].shape[0] > 0:  # a given initial population
            g_conn, g_weights, g_switches, g_functions, g_outputs = given
            conn, weights, switches, functions, outputs = pool
            conn[child] = g_conn[i]
            weights[child] = g_weights[i]
            switches[child] = g_switches[i]
            functions[child] = g_functions[i]
            outputs[child] = g_outputs[i]
        elif first or fresh:
            state[U_POS] = new_genome(pool, child, template, varying, u, state[U_POS], shape)
        else:
            copy_genome(pool, order[PARENT_SLOT], child)
            state[U_POS] = mutate_genome(pool, child, varying, u, state[U_POS], shape, mutation, chosen, picked)
        decode_slot(pool, nets, child, n_in, shape[2], active, where)
        if skip and not first and same_network(nets, child, order[PARENT_SLOT]):
            fit = state[PARENT_FITNESS]
        else:
            if per_eval:
                p = state[S_POS]
                start[0] = -RANDOM_X + (RANDOM_X - -RANDOM_X) * su[p]
                start[2] = -RANDOM_THETA + (RANDOM_THETA - -RANDOM_THETA) * su[p + 1]
                start[4] = -RANDOM_THETA + (RANDOM_THETA - -RANDOM_THETA) * su[p + 2]
                state[S_POS] = p + 3
            fit = episode(phys, ctrl, network_of(nets, child, extras), start, goal)
            state[PERFORMED] += 1
            state[DECISIONS] += fit + 1 if fit < goal else fit
        state[COUNTED] += 1
        if fit > state[BEST]:
            state[BEST] = fit
            copy_genome(pool, child, order[BEST_SLOT])
        if fit >= batch_fitness:  # ties: the later genotype
            batch_fitness, batch_index = fit, i
        if fit >= goal or state[COUNTED] >= max_evals:
            break
    state[GENERATIONS] += 1
    if batch_fitness >= state[PARENT_FITNESS]:  # ties go to the offspring
        if batch_fitness != state[PARENT_FITNESS]:
            history[state[N_HISTORY], 0] = state[COUNTED]
            history[state[N_HISTORY], 1] = batch_fitness
            state[N_HISTORY] += 1
        winner = order[2 + batch_index]
        order[2 + batch_index] = order[PARENT_SLOT]
        order[PARENT_SLOT] = winner
        state[PARENT_FITNESS] = batch_fitness


@numba.njit  # not cached, like generation
def run_chunk(episode, phys, ctrl, genotypes, es, run, u, su, start, stop_counted, stop_decisions):
    """Generations until the run ends, a stop count is reached, or a buffer could run dry in the next one."""
    varying, mutation = genotypes[5], genotypes[7]
    offspring, initial, fresh, skip, per_eval, goal, max_evals = es
    state, order, history = run
    new_uniforms = varying.shape[0]
    mutation_uniforms = 2 * varying.shape[0] if mutation[0] else 2 * mutation[1]
    while state[COUNTED] < max_evals and state[BEST] < goal:
        if state[COUNTED] >= stop_counted or state[DECISIONS] >= stop_decisions:
            break
        first = state[PARENT_FITNESS] < 0
        k = initial if first else offspring
        need = k * (new_uniforms if first or fresh else mutation_uniforms)
        if state[U_POS] + need > u.shape[0] or (per_eval and state[S_POS] + 3 * k > su.shape[0]):
            break
        if state[N_HISTORY] >= history.shape[0]:
            break
        generation(episode, phys, ctrl, genotypes, es, run, u, su, start)


# ---------------------------------------------------------------------------------------
# The Python driver.
# ---------------------------------------------------------------------------------------

ProgressFn = Callable[[int, int, float], None]  # (seed, evaluations, best fitness)


def _given_population(population: Sequence[Genome] | None, spec: GenomeSpec, initial: int) -> tuple:
    """A given initial population as stacked pool arrays (empty arrays: none given); checked against spec."""
    n, a, n_out = spec.n_nodes, spec.arity, spec.outputs
    if population is None:
        return (np.zeros((0, n, a), np.int64), np.zeros((0, n, a)), np.zeros((0, n, a), np.bool_),
                np.zeros((0, n), np.int64), np.zeros((0, n_out), np.int64))  # fmt: skip
    population = list(population)
    if len(population) != initial:
        raise ValueError(f"the initial population needs {initial} genotypes; got {len(population)}")
    for i, g in enumerate(population):
        if g.spec != spec:
            raise ValueError(f"initial genotype {i} has spec {g.spec}, the search {spec}")
        g.validate()
    return (np.stack([g.connections for g in population]).astype(np.int64),
            np.stack([g.weights for g in population]).astype(np.float64),
            np.stack([g.switches for g in population]).astype(np.bool_),
            np.stack([g.functions for g in population]).astype(np.int64),
            np.stack([g.outputs for g in population]).astype(np.int64))  # fmt: skip


class _Uniforms:
    """A buffer of uniforms from one Generator; refill() keeps the unused tail in front."""

    def __init__(self, rng: np.random.Generator, size: int) -> None:
        self.rng = rng
        self.u = rng.random(size) if size else np.empty(0)

    def refill(self, used: int, need: int) -> None:
        """Move the unused tail to the front and top up with fresh draws (growing towards BUFFER, at least need)."""
        n_rest = self.u.shape[0] - used
        size = max(min(2 * self.u.shape[0], BUFFER), 2 * need)
        if size == self.u.shape[0]:  # in place: no new pages to fault in
            self.u[:n_rest] = self.u[used:].copy()
        else:
            fresh = np.empty(size)
            fresh[:n_rest] = self.u[used:]
            self.u = fresh
        self.rng.random(out=self.u[n_rest:])


def run_search(genotypes: Genotypes, sim, goal: int, max_evals: int, start: np.ndarray | None,
               rng: np.random.Generator, start_rng: np.random.Generator, skip_identical: bool,
               offspring: int = 4, initial: int = 5, random_search: bool = False, seed: int = 0,
               progress: ProgressFn | None = None, population: Sequence[Genome] | None = None) -> SearchOutcome:  # fmt: skip
    """One whole run in compiled code: (1 + offspring)-ES, or random search; module docstring for the rules.

    ``start`` None means each evaluation draws its own start from ``start_rng``.
    ``skip_identical`` is honoured only with a fixed start and the ES. ``population``: the
    first generation's genotypes (``initial`` of them; 1 for random search), e.g. drawn by
    ``Genome.random_python_loop``, instead of drawn from ``rng``; later draws come from rng.
    """
    spec = genotypes.spec
    if random_search:
        offspring = initial = 1
    if offspring < 1 or initial < 1:
        raise ValueError(f"offspring and initial must be >= 1; got {offspring}, {initial}")
    if max_evals < 1 or goal < 1:
        raise ValueError(f"max_evals and goal must be >= 1; got {max_evals}, {goal}")
    varying = genotypes.varying_genes()
    if len(varying) < spec.length and genotypes.template is None:
        raise ValueError("a search that varies only some genes needs a template genome for the others")
    given = _given_population(population, spec, 1 if random_search else initial)
    per_eval = start is None
    skip = bool(skip_identical and not per_eval and not random_search)
    n, a, n_out = spec.n_nodes, spec.arity, spec.outputs
    slots = 2 + max(offspring, initial)
    pool = (np.zeros((slots, n, a), np.int64), np.zeros((slots, n, a)), np.zeros((slots, n, a), np.bool_),
            np.zeros((slots, n), np.int64), np.zeros((slots, n_out), np.int64))  # fmt: skip
    nets = (np.zeros((slots, n), np.int64), np.zeros((slots, n), np.int64), np.zeros((slots, n, a), np.int64),
            np.zeros((slots, n, a)), np.zeros((slots, n_out), np.int64), np.zeros(slots, np.int64))  # fmt: skip
    extras = (np.zeros(n), np.ones(n), np.array([1.0, 0.0]))  # biases, responses, output map of CGPANN nodes
    t = genotypes.template
    if t is None:  # every gene varies: the template is never read
        template = tuple(x[0].copy() for x in pool)
    else:
        template = (t.connections.astype(np.int64), t.weights.astype(np.float64), t.switches.astype(np.bool_),
                    t.functions.astype(np.int64), t.outputs.astype(np.int64))  # fmt: skip
    shape = (gene_table(spec), spec.n_inputs, spec.function_ids)
    mutation = (genotypes.mutation.mode == "probability", genotypes.n_changed(), float(genotypes.mutation.rate))
    scratch = (chooser_scratch(len(varying)), np.zeros(len(varying) + 1, np.int64), np.zeros(n, np.bool_),
               np.zeros(spec.n_inputs + n, np.int64))  # fmt: skip
    machinery = (pool, nets, extras, template, given, varying, shape, mutation, *scratch)
    es = (int(offspring), int(initial), bool(random_search), skip, per_eval, int(goal), int(max_evals))
    state = np.zeros(N_STATE, np.int64)
    state[BEST] = state[PARENT_FITNESS] = -1
    order = np.arange(slots, dtype=np.int64)
    history_rows: list[list[int]] = []
    s0 = np.zeros(6) if per_eval else np.array(start, dtype=np.float64)

    per_genotype = 2 * len(varying)
    need = max(initial, offspring) * per_genotype
    uniforms = _Uniforms(rng, 4 * need)  # grows to BUFFER: a short run draws few uniforms ahead
    starts = _Uniforms(start_rng, 12 * max(initial, offspring) if per_eval else 0)
    chunk_evals, chunk_decisions, last_report = 256, 20_000, time.perf_counter()
    ctrl = sim.task.control()
    while state[COUNTED] < max_evals and state[BEST] < goal:
        history = np.zeros((chunk_evals + 1, 2), np.int64)
        state[N_HISTORY] = 0
        episode, phys = sim.kernel()  # again before each chunk (the MuJoCo backend re-checks its callback)
        t0, evals0, decisions0 = time.perf_counter(), int(state[COUNTED]), int(state[DECISIONS])
        run_chunk(episode, phys, ctrl, machinery, es, (state, order, history), uniforms.u, starts.u, s0,
                  evals0 + chunk_evals, decisions0 + chunk_decisions)  # fmt: skip
        dt = time.perf_counter() - t0
        history_rows += [[int(c), int(f)] for c, f in history[: state[N_HISTORY]]]
        if dt > 0:  # aim the next chunk at CHUNK_SECONDS of work
            scale = CHUNK_SECONDS / dt
            chunk_evals = int(min(max((int(state[COUNTED]) - evals0) * scale, 16), 1_000_000))
            chunk_decisions = int(min(max((int(state[DECISIONS]) - decisions0) * scale, 1000), 10**9))
        if uniforms.u.shape[0] - state[U_POS] < need:
            uniforms.refill(int(state[U_POS]), need)
            state[U_POS] = 0
        if per_eval and starts.u.shape[0] - state[S_POS] < 3 * max(initial, offspring):
            starts.refill(int(state[S_POS]), 3 * max(initial, offspring))
            state[S_POS] = 0
        if progress is not None and time.perf_counter() - last_report > PROGRESS_SECONDS:
            progress(seed, int(state[COUNTED]), int(state[BEST]))
            last_report = time.perf_counter()
    if progress is not None:
        progress(seed, int(state[COUNTED]), int(state[BEST]))
    b = order[BEST_SLOT]
    best = Genome(spec, pool[0][b].copy(), pool[1][b].copy(), pool[2][b].copy(), pool[3][b].copy(),
                  pool[4][b].copy())  # fmt: skip
    return SearchOutcome(int(state[COUNTED]), int(state[PERFORMED]), int(state[BEST]), best, history_rows,
                         int(state[GENERATIONS]), int(state[DECISIONS]))  # fmt: skip
