"""The compiled search loop: a whole (1 + lambda)-ES or random-search run in numba, back in Python every chunk.

:func:`run_search` runs exactly the algorithm that :func:`cgpann.methods.base.search`
runs with :class:`cgpann.es.OnePlusLambda` or :class:`cgpann.es.RandomSearch` (the
counting rules of :mod:`cgpann.methods.base`, selection with ties to the newest, the
history of parent changes, the best genotype so far), but new genotypes, point
mutation, decoding to the active network, the identical-network skip, the closed-loop
episode, selection and counting all run in compiled code. Python gets control back
after every chunk of about ``CHUNK_SECONDS`` of work, for progress reports and Ctrl-C.

Genotypes are CGPANN genomes (:mod:`cgpann.genome`), feedforward or recurrent (node-level
recurrence, output feedback: decoded by ``decode_recurrent`` into a recurrent network, whose
episodes the backends' closed loops run with the state cleared at every start). A search may let only some genes
vary (:class:`Genotypes`): the weight-only baseline is a fixed 6-H-1 genome whose
weights alone are drawn and mutated (:mod:`cgpann.methods.weights_es`).

Random numbers. The loop takes uniforms in [0, 1) from buffers that Python fills from
the run's two numpy Generators (evolution and start streams). It stops a chunk before
a generation that could run a buffer dry; the unused tail is carried into the next
buffer. So a run consumes exactly the sequence of ``rng.random()`` values, whatever
the chunk sizes, and the plain-Python ES (``methods.base.search`` with OnePlusLambda,
``Genome.random`` and ``Mutation``) given the same Generators makes an identical run
(tests/test_loop.py). The uniforms are taken in this order:

- a new genotype: one per varying gene, in gene order (``Genome.from_uniforms``); none for the
  genotypes of a given initial population (``run_search(population=...)``); with node-level
  recurrence still one per connection gene (its value picks the class too, :mod:`cgpann.genome`);
- a mutation (``Mutation``): with a self-adapted weight sigma one for the offspring's sigma;
  count mode n uniforms choosing n distinct varying genes (Floyd's algorithm), probability
  mode one per varying gene (chosen if < rate); then one per chosen gene, ascending, for its
  new value; single mode two per gene tried (the gene, its new value) until an active one
  changed. A single-mode generation mutates all its offspring before evaluating any (as the
  ES's ask does); if the buffer runs dry on the way it is left undone, the state untouched
  (``starved``), and Python refills a larger buffer;
- a start drawn per evaluation (start stream): x, theta1, theta2, as ``starts.random_start``;
- the hybrid's tuning moment (:mod:`cgpann.tuning`): the chunk stops after that generation
  (``tune_due``), and Python takes one uniform, after the generation's, to seed pycma, then
  evaluates the tuning's candidates through the backend's ``evaluate``, counted in the run's state.

Under the task's damping fitness (``ESParams.damping``) an evaluation is the backend's damping
episode (:func:`cgpann.physics.kernels.damping_loop`, 1,000 decisions) scored by
:func:`cgpann.fitness.damping_score`, fitnesses are float64 (integral under steps, so steps
runs are unchanged), and each genotype whose fitness is a new best of the run is put through
the success test in compiled code (:func:`success_test`: the goal from the start, then the 625
starts of ``ESParams.test_starts``); ``RUN_STATE.solved`` ends the run at the first that passes,
and the test episodes are counted apart (``tested``, ``test_episodes``), never as evaluations.

The episode is the backend's compiled closed loop, :func:`cgpann.physics.kernels.closed_loop`,
which numba picks from the type of the backend's physics arguments when it compiles the loop:
the loop is compiled once per backend and cached on disk, so a process that has run a
search once before starts without compiling.

The compiled data are named tuples: the genomes of a search (:class:`GenomeArrays`, one per
slot), their decoded networks (:class:`Nets`), everything a search reads
(:class:`SearchArrays`), the ES parameters (:class:`ESParams`), and the run's state
(:class:`RunArrays`: a one-record array of :data:`RUN_STATE` fields, the slot order and the
history rows of a chunk).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
from numba.extending import overload

from cgpann.fitness import DAMPING_DECISIONS, DAMPING_PASS, DAMPING_WINDOW, DampingSuccess, SuccessTests, damping_score
from cgpann.genome import (
    GENE_CHOICES,
    Genome,
    GenomeSpec,
    decode,
    decode_recurrent,
    decoder_scratch,
    draw_genes,
    gene_table,
)
from cgpann.mutation import (
    Mutation,
    active_genes,
    adapt_sigma,
    change_genes,
    choose_by_probability,
    choose_genes,
    chooser_scratch,
    limited_table,
    one_fifth_rule,
    rate_floor,
    sigma_tau,
    single_mutation,
)
from cgpann.network import NetArrays
from cgpann.physics import kernels
from cgpann.physics.kernels import closed_loop, damping_loop
from cgpann.starts import RANDOM_THETA, RANDOM_X, gruau_starts
from cgpann.tuning import Tuning, start_tuner, with_weights

if TYPE_CHECKING:
    from cgpann.methods.base import ProgressFn

CHUNK_SECONDS = 0.25  # work between returns to Python
BUFFER = 1 << 20  # uniforms per buffer refill (8 MiB)
PROGRESS_SECONDS = 0.5

# The run's state, one record the compiled loop updates in place.
RUN_STATE = np.dtype(
    [
        ("counted", np.int64),  # evaluations counted
        ("performed", np.int64),  # evaluations simulated
        ("generations", np.int64),
        ("best", np.float64),  # best fitness so far (-1: none yet); steps: integral decisions, damping: the score
        ("parent_fitness", np.float64),  # -1 before the first generation
        ("decisions", np.int64),  # decisions simulated, each failing one included
        ("n_history", np.int64),  # history rows written in this chunk
        ("u_pos", np.int64),  # next uniform of the evolution buffer
        ("s_pos", np.int64),  # next uniform of the start buffer
        ("starved", np.int64),  # 1: a single-mode generation ran the evolution buffer dry (left undone)
        ("rate", np.float64),  # the mutation rate now (adapted by the 1/5 rule, else the given one)
        ("n_changed", np.int64),  # genes chosen in count mode at that rate
        ("successes", np.int64),  # 1/5 rule: generations of the current window whose parent improved
        ("window", np.int64),  # 1/5 rule: generations counted in the current window
        ("n_rates", np.int64),  # rate-history rows written in this chunk
        ("cols_used", np.int64),  # adaptive network size: columns the output genes may point into
        ("stall", np.int64),  # generations since the parent last improved (strictly)
        ("n_sizes", np.int64),  # column-growth rows written in this chunk
        ("tune_due", np.int64),  # 1: the last generation was a tuning moment (cgpann.tuning; Python tunes, clears it)
        ("solved", np.int64),  # 1: the run succeeded (steps: a fitness reached the goal; damping: a test passed)
        ("tested", np.int64),  # damping: candidates put through the success test
        ("test_episodes", np.int64),  # damping: episodes those tests simulated (not evaluations)
        ("test_long", np.int64),  # damping: the last test's decisions balanced from the start
        ("test_general", np.int64),  # damping: the last test's starts of the 625 balanced (0 if not run)
    ],
    align=True,
)
# order[PARENT_SLOT] is the parent's slot in the genome pool, order[BEST_SLOT] the best genotype's;
# order[2 + i] is the slot of the i-th genotype of the current generation.
PARENT_SLOT, BEST_SLOT = 0, 1


class GenomeArrays(NamedTuple):
    """CGPANN genes as arrays: one genome, or a pool of them with a leading slot axis."""

    connections: np.ndarray  # int64 (n_nodes, arity)
    weights: np.ndarray  # float64 (n_nodes, arity)
    switches: np.ndarray  # bool (n_nodes, arity)
    functions: np.ndarray  # int64 (n_nodes,)
    outputs: np.ndarray  # int64 (n_outputs,)


class Nets(NamedTuple):
    """The decoded active network of each slot (the first sizes[slot] nodes hold it)."""

    functions: np.ndarray
    fan_in: np.ndarray
    sources: np.ndarray
    weights: np.ndarray
    outputs: np.ndarray
    sizes: np.ndarray


class NodeConstants(NamedTuple):
    """What every CGPANN node shares: bias 0, response 1, and the identity output map."""

    biases: np.ndarray
    responses: np.ndarray
    output_map: np.ndarray


class MutationParams(NamedTuple):
    """Point mutation as the loop runs it (:class:`cgpann.mutation.Mutation`)."""

    by_probability: bool  # probability mode, else count mode
    n_changed: int  # genes chosen in count mode
    rate: float  # per-gene probability in probability mode
    single: bool  # single active mutation (the mode's two flags above are then unused)
    sigma: float  # weight perturbation sigma (0: a mutated weight is drawn afresh); a self-adapted one's start
    adaptive: bool  # sigma self-adapted per genotype (SearchArrays.sigmas)
    tau: float  # its learning rate
    rate_window: int  # 1/5 success rule every rate_window generations (0: the rate is fixed)
    rate_min: float  # its lower bound
    n_varying: int  # genes that vary (count mode: n_changed = max(1, round(rate * n_varying)), at most all)
    grow_after: int  # adaptive network size: one more column after this many generations without improvement (0: off)
    cols_max: int  # the grid's columns
    rows: int  # the grid's rows
    out_first: int  # the first output gene


class Scratch(NamedTuple):
    """Work arrays of the gene chooser and the decoder."""

    chosen: np.ndarray  # chooser_scratch bit set
    picked: np.ndarray  # chosen gene indices
    gene_mask: np.ndarray  # single mode: the parent's active genes (all genes)
    active: np.ndarray  # decoder: active nodes
    where: np.ndarray  # decoder: buffer slot of each input and node


class SearchArrays(NamedTuple):
    """Everything a search reads and writes besides its state: genomes, networks, what varies, how."""

    pool: GenomeArrays  # the genomes, one per slot
    nets: Nets  # their decoded networks
    constants: NodeConstants
    template: GenomeArrays  # one genome: the fixed genes' values
    given: GenomeArrays  # a given first generation (zero genomes: none)
    varying: np.ndarray  # ascending gene indices that are drawn and mutated
    table: np.ndarray  # gene_table(spec)
    n_inputs: int  # the genome's inputs (GenomeSpec.n_genome_inputs: program inputs, then feedback inputs)
    function_ids: np.ndarray  # GenomeSpec.function_ids
    mutation: MutationParams
    scratch: Scratch
    sigmas: np.ndarray  # weight sigma of each slot's genotype (self-adapted; else unused)
    recurrence: float = 0.0  # node-level recurrence p (GenomeSpec.recurrence)
    n_feedback: int = 0  # output feedback inputs (GenomeSpec.n_feedback)
    weight_range: float = 1.0  # network weight = weight_range x weight gene (GenomeSpec.weight_range)


class ESParams(NamedTuple):
    """The search's rules (:func:`run_search`)."""

    offspring: int
    initial: int
    fresh: bool  # random search: every genotype drawn afresh
    skip: bool  # the identical-network skip
    per_eval: bool  # a start drawn per evaluation
    goal: int
    max_evals: int
    damping: bool  # the task's damping fitness (cgpann.fitness), else decisions survived
    test_starts: np.ndarray  # (625, 6) Gruau's starts of the damping success test ((0, 6) under steps)
    tune_improve: bool = False  # the hybrid (cgpann.tuning): a tuning moment after each generation that improved
    tune_every: int = 0  # ... or after every tune_every-th generation (0: not by count)


class RunArrays(NamedTuple):
    """The run's state: one RUN_STATE record, the slot order, and this chunk's history rows."""

    state: np.ndarray
    order: np.ndarray
    history: np.ndarray  # (rows, 2) float64: [evaluations, parent fitness]
    rates: np.ndarray  # (rows, 2) float64: [evaluations, new mutation rate] at each change of an adapted rate
    sizes: np.ndarray  # (rows, 2) int64: [evaluations, columns] at each growth of the network size


@dataclass(frozen=True)
class Genotypes:
    """What a search varies: the genome shape, the mutation, and which genes vary (default all)."""

    spec: GenomeSpec
    mutation: Mutation
    template: Genome | None = None  # the fixed genes' values (required when not all genes vary)
    varying: np.ndarray | None = None  # ascending gene indices that are drawn and mutated
    tuning: Tuning | None = None  # the hybrid: the parent's active weights tuned by CMA-ES at moments (cgpann.tuning)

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
    best_fitness: int | float  # steps: decisions (int); damping: the score of the best genotype
    best: Genome
    history: list[list]
    generations: int
    decisions: int  # decisions simulated by evaluations, the failing one included (not the success tests')
    rate_history: list[list] | None = None  # [evaluations, new rate] at each change (an adapted rate only)
    cols_history: list[list] | None = None  # [evaluations, columns] at each growth (adaptive size only)
    tuning: dict | None = None  # the hybrid's record (cgpann.tuning): tunings, evaluations, improved
    success: bool = False  # steps: the best reached the goal; damping: the best genotype passed the success test
    tests: SuccessTests | None = None  # damping: the success tests (None under steps)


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
    _copy_row(pool.connections, src, dst)  # element loops over flat rows: 4x faster than numba's slice assignment
    _copy_row(pool.weights, src, dst)
    _copy_row(pool.switches, src, dst)
    _copy_row(pool.functions, src, dst)
    _copy_row(pool.outputs, src, dst)


@numba.njit(cache=True)
def set_genome(pool, slot, genes):
    """Write one genome (a GenomeArrays without the slot axis) into slot."""
    pool.connections[slot] = genes.connections
    pool.weights[slot] = genes.weights
    pool.switches[slot] = genes.switches
    pool.functions[slot] = genes.functions
    pool.outputs[slot] = genes.outputs


@numba.njit(cache=True)
def new_genome(search, slot, u, pos):
    """A random genome in slot: the template with every varying gene drawn; returns the next uniform's index."""
    pool, varying = search.pool, search.varying
    n_genes = pool.connections.shape[1] * (3 * pool.connections.shape[2] + 1) + pool.outputs.shape[1]
    if varying.shape[0] < n_genes:  # fixed genes exist
        set_genome(pool, slot, search.template)
    m = varying.shape[0]
    draw_genes(
        pool.connections[slot],
        pool.weights[slot],
        pool.switches[slot],
        pool.functions[slot],
        pool.outputs[slot],
        search.table,
        varying,
        u[pos : pos + m],
        search.n_inputs,
        search.recurrence,
    )
    return pos + m


@numba.njit(cache=True)
def mutate_genome(search, slot, u, pos, n_changed, rate):
    """Mutate the genome in slot, a copy of the parent (module docstring); returns the next uniform's index.

    -1: single mode ran out of uniforms (the genome is then half mutated; the generation is left undone).
    """
    pool, varying, mutation = search.pool, search.varying, search.mutation
    picked = search.scratch.picked
    m = varying.shape[0]
    sigma = mutation.sigma
    if mutation.adaptive:
        if pos >= u.shape[0]:
            return -1
        sigma = adapt_sigma(search.sigmas[slot], mutation.tau, u[pos])
        search.sigmas[slot] = sigma
        pos += 1
    if mutation.single:
        return single_mutation(
            pool.connections[slot],
            pool.weights[slot],
            pool.switches[slot],
            pool.functions[slot],
            pool.outputs[slot],
            search.table,
            varying,
            search.scratch.gene_mask,
            u,
            pos,
            search.n_inputs,
            sigma,
            search.recurrence,
        )
    if mutation.by_probability:
        k = choose_by_probability(rate, u[pos : pos + m], picked)
        pos += m
    else:
        k = choose_genes(m, u[pos : pos + n_changed], search.scratch.chosen, picked)
        pos += n_changed
    for i in range(k):
        picked[i] = varying[picked[i]]
    change_genes(
        pool.connections[slot],
        pool.weights[slot],
        pool.switches[slot],
        pool.functions[slot],
        pool.outputs[slot],
        search.table,
        picked,
        k,
        u[pos : pos + k],
        search.n_inputs,
        sigma,
        search.recurrence,
    )
    return pos + k


@numba.njit(cache=True)
def decode_slot(search, slot):
    """Decode the genome in slot into the network arrays of the same slot."""
    pool, nets = search.pool, search.nets
    if search.recurrence > 0.0 or search.n_feedback > 0:
        nets.sizes[slot] = decode_recurrent(
            pool.connections[slot],
            pool.switches[slot],
            pool.weights[slot],
            pool.functions[slot],
            pool.outputs[slot],
            search.n_inputs - search.n_feedback,
            search.n_feedback,
            search.recurrence,
            search.function_ids,
            search.scratch.active,
            search.scratch.where,
            nets.functions[slot],
            nets.fan_in[slot],
            nets.sources[slot],
            nets.weights[slot],
            nets.outputs[slot],
            search.weight_range,
        )
        return
    nets.sizes[slot] = decode(
        pool.connections[slot],
        pool.switches[slot],
        pool.weights[slot],
        pool.functions[slot],
        pool.outputs[slot],
        search.n_inputs,
        search.function_ids,
        search.scratch.active,
        search.scratch.where,
        nets.functions[slot],
        nets.fan_in[slot],
        nets.sources[slot],
        nets.weights[slot],
        nets.outputs[slot],
        search.weight_range,
    )


@numba.njit(cache=True)
def same_network(nets, a, b):
    """True when the decoded networks of slots a and b compute the same thing (as Network.key)."""
    m = nets.sizes[a]
    if m != nets.sizes[b]:
        return False
    outs, fns, fan, src, wts = nets.outputs, nets.functions, nets.fan_in, nets.sources, nets.weights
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
def network_of(search, slot):
    """The decoded network of slot as the episode's ``net`` (NetArrays)."""
    nets, constants = search.nets, search.constants
    m = nets.sizes[slot]
    return NetArrays(
        nets.functions[slot, :m],
        nets.fan_in[slot, :m],
        nets.sources[slot, :m],
        nets.weights[slot, :m],
        constants.biases[:m],
        constants.responses[:m],
        nets.outputs[slot],
        constants.output_map,
    )


# ---------------------------------------------------------------------------------------
# The algorithm: one generation, and a chunk of generations.
# ---------------------------------------------------------------------------------------


@numba.njit(inline="always")
def steps_fitness(phys, ctrl, net, start, goal):
    """(decisions survived, as a float; decisions simulated, the failing one included) of one steps evaluation."""
    fit = closed_loop(phys, ctrl, net, start, goal)
    return float(fit), fit + 1 if fit < goal else fit


@numba.njit(inline="always")
def damping_fitness(phys, ctrl, net, start):
    """(damping score, decisions simulated) of one 1,000-decision damping episode (cgpann.fitness)."""
    b, j = damping_loop(phys, ctrl, net, start, DAMPING_DECISIONS, DAMPING_WINDOW)
    return damping_score(b, j), b + 1 if b < DAMPING_DECISIONS else b


def evaluate_candidate(phys, ctrl, net, start, goal, damping):
    """(fitness, decisions simulated) of one evaluation: damping score of a 1,000-decision episode, or decisions survived.

    Compiled callers get the overload, which for a physics without a damping episode compiles
    only the steps rule.
    """
    if damping:
        return damping_fitness(phys, ctrl, net, start)
    return steps_fitness(phys, ctrl, net, start, goal)


@overload(evaluate_candidate)
def _evaluate_candidate(phys, ctrl, net, start, goal, damping):
    if getattr(phys, "instance_class", None) not in kernels.DAMPING_EPISODES:

        def steps_only(phys, ctrl, net, start, goal, damping):
            return steps_fitness(phys, ctrl, net, start, goal)

        return steps_only
    return evaluate_candidate


@numba.njit(inline="always")  # compiled only as part of run_chunk
def success_test(phys, ctrl, net, start, goal, starts):
    """The damping success test (cgpann.fitness.damping_success): (long run, starts passed, episodes simulated).

    The goal from ``start``; only if reached, 1,000 decisions from each of ``starts``. Each
    episode starts with the network's state cleared (the episode does it).
    """
    long_run = closed_loop(phys, ctrl, net, start, goal)
    if long_run < goal:
        return long_run, 0, 1
    passed = 0
    for i in range(starts.shape[0]):
        if closed_loop(phys, ctrl, net, starts[i], DAMPING_DECISIONS) >= DAMPING_DECISIONS:
            passed += 1
    return long_run, passed, 1 + starts.shape[0]


@numba.njit(inline="always")  # compiled (and cached) only as part of run_chunk
def generation(phys, ctrl, search, es, run, u, su, start):
    """Ask, evaluate and tell one generation (the rules of methods.base.search with OnePlusLambda / RandomSearch)."""
    st, order, history = run.state[0], run.order, run.history
    first = st.parent_fitness < 0
    k = es.initial if first else es.offspring
    given = search.given.connections.shape[0] > 0
    batch_fitness, batch_index = -1.0, -1
    premutated = search.mutation.single and not first and not es.fresh
    if premutated:  # all offspring first, as the ES asks them; undone if the buffer runs dry
        parent = order[PARENT_SLOT]
        active_genes(
            search.pool.connections[parent],
            search.pool.switches[parent],
            search.pool.outputs[parent],
            search.table,
            search.n_inputs,
            search.scratch.active,
            search.scratch.gene_mask,
            search.recurrence,
        )
        pos = st.u_pos
        for i in range(k):
            copy_genome(search.pool, parent, order[2 + i])
            search.sigmas[order[2 + i]] = search.sigmas[parent]
            pos = mutate_genome(search, order[2 + i], u, pos, st.n_changed, st.rate)
            if pos < 0:
                st.starved = 1
                return
        st.u_pos = pos
    for i in range(k):
        child = order[2 + i]
        if first and given:  # a given initial population
            set_genome(
                search.pool,
                child,
                GenomeArrays(
                    search.given.connections[i],
                    search.given.weights[i],
                    search.given.switches[i],
                    search.given.functions[i],
                    search.given.outputs[i],
                ),
            )
            search.sigmas[child] = search.mutation.sigma
        elif first or es.fresh:
            st.u_pos = new_genome(search, child, u, st.u_pos)
            search.sigmas[child] = search.mutation.sigma
        elif not premutated:  # (premutated: mutated above)
            copy_genome(search.pool, order[PARENT_SLOT], child)
            search.sigmas[child] = search.sigmas[order[PARENT_SLOT]]
            st.u_pos = mutate_genome(search, child, u, st.u_pos, st.n_changed, st.rate)
        decode_slot(search, child)
        if es.skip and not first and same_network(search.nets, child, order[PARENT_SLOT]):
            fit = st.parent_fitness
        else:
            if es.per_eval:
                p = st.s_pos
                start[0] = -RANDOM_X + (RANDOM_X - -RANDOM_X) * su[p]
                start[2] = -RANDOM_THETA + (RANDOM_THETA - -RANDOM_THETA) * su[p + 1]
                start[4] = -RANDOM_THETA + (RANDOM_THETA - -RANDOM_THETA) * su[p + 2]
                st.s_pos = p + 3
            fit, spent = evaluate_candidate(phys, ctrl, network_of(search, child), start, es.goal, es.damping)
            st.performed += 1
            st.decisions += spent
        st.counted += 1
        if fit > st.best:
            st.best = fit
            copy_genome(search.pool, child, order[BEST_SLOT])
            if es.damping:  # every new best is tested (cgpann.fitness.SuccessTests, rule "best")
                long_run, passed, episodes = success_test(
                    phys, ctrl, network_of(search, child), start, es.goal, es.test_starts
                )
                st.tested += 1
                st.test_episodes += episodes
                st.test_long, st.test_general = long_run, passed
                if long_run >= es.goal and passed >= DAMPING_PASS:
                    st.solved = 1
        if not es.damping and fit >= es.goal:
            st.solved = 1
        if fit >= batch_fitness:  # ties: the later genotype
            batch_fitness, batch_index = fit, i
        if st.solved or st.counted >= es.max_evals:
            break
    st.generations += 1
    success = not first and batch_fitness > st.parent_fitness
    if (es.tune_improve and batch_fitness > st.parent_fitness) or (
        es.tune_every > 0 and st.generations % es.tune_every == 0
    ):
        st.tune_due = 1  # the hybrid: the chunk stops, Python tunes (cgpann.tuning)
    if batch_fitness >= st.parent_fitness:  # ties go to the offspring
        if batch_fitness != st.parent_fitness:
            history[st.n_history, 0] = st.counted
            history[st.n_history, 1] = batch_fitness
            st.n_history += 1
        winner = order[2 + batch_index]
        order[2 + batch_index] = order[PARENT_SLOT]
        order[PARENT_SLOT] = winner
        st.parent_fitness = batch_fitness
    mutation = search.mutation
    if mutation.rate_window > 0 and not first:  # the 1/5 success rule (cgpann.mutation)
        st.successes += success
        st.window += 1
        if st.window == mutation.rate_window:
            rate = one_fifth_rule(st.rate, st.successes, st.window, mutation.rate_min)
            st.successes = 0
            st.window = 0
            if rate != st.rate:
                st.rate = rate
                st.n_changed = min(max(1, int(round(rate * mutation.n_varying))), mutation.n_varying)
                run.rates[st.n_rates, 0] = st.counted
                run.rates[st.n_rates, 1] = rate
                st.n_rates += 1
    if mutation.grow_after > 0 and not first:  # adaptive network size (cgpann.mutation)
        st.stall = 0 if success else st.stall + 1
        if st.stall == mutation.grow_after:
            st.stall = 0
            if st.cols_used < mutation.cols_max:
                st.cols_used += 1
                choices = search.n_inputs + mutation.rows * st.cols_used
                for g in range(mutation.out_first, search.table.shape[0]):
                    search.table[g, GENE_CHOICES] = choices
                run.sizes[st.n_sizes, 0] = st.counted
                run.sizes[st.n_sizes, 1] = st.cols_used
                st.n_sizes += 1


def _run_chunk(phys, ctrl, search, es, run, u, su, start, stop_counted, stop_decisions):
    """Generations until the run ends, a stop count is reached, or a buffer could run dry in the next one."""
    st = run.state[0]
    new_uniforms = search.varying.shape[0]
    mutation_uniforms = 2 * search.varying.shape[0] if search.mutation.by_probability else 2 * st.n_changed
    if search.mutation.single:  # unbounded: a generation that runs dry is left undone (starved)
        mutation_uniforms = 4
    mutation_uniforms += search.mutation.adaptive
    while st.counted < es.max_evals and not st.solved:
        if st.counted >= stop_counted or st.decisions >= stop_decisions:
            break
        first = st.parent_fitness < 0
        k = es.initial if first else es.offspring
        need = k * (new_uniforms if first or es.fresh else mutation_uniforms)
        if st.u_pos + need > u.shape[0] or (es.per_eval and st.s_pos + 3 * k > su.shape[0]):
            break
        if st.n_history >= run.history.shape[0] or st.n_rates >= run.rates.shape[0] or st.n_sizes >= run.sizes.shape[0]:
            break
        generation(phys, ctrl, search, es, run, u, su, start)
        if st.starved or st.tune_due:
            break


run_chunk = numba.njit(cache=True)(_run_chunk)
# For an episode from outside the package (kernels.cached): its code is not covered by the cache's digest.
run_chunk_uncached = numba.njit(_run_chunk)


# ---------------------------------------------------------------------------------------
# The Python driver.
# ---------------------------------------------------------------------------------------


def _genome_arrays(genomes: Sequence[Genome], spec: GenomeSpec) -> GenomeArrays:
    """Genomes stacked into a pool (zero genomes: an empty pool of spec's shape)."""
    n, a, n_out = spec.n_nodes, spec.arity, spec.outputs
    if not genomes:
        return GenomeArrays(
            np.zeros((0, n, a), np.int64),
            np.zeros((0, n, a)),
            np.zeros((0, n, a), np.bool_),
            np.zeros((0, n), np.int64),
            np.zeros((0, n_out), np.int64),
        )
    return GenomeArrays(
        np.stack([g.connections for g in genomes]).astype(np.int64),
        np.stack([g.weights for g in genomes]).astype(np.float64),
        np.stack([g.switches for g in genomes]).astype(np.bool_),
        np.stack([g.functions for g in genomes]).astype(np.int64),
        np.stack([g.outputs for g in genomes]).astype(np.int64),
    )


def _given_population(population: Sequence[Genome] | None, spec: GenomeSpec, initial: int) -> GenomeArrays:
    """A given initial population as a pool (empty: none given); checked against spec."""
    if population is None:
        return _genome_arrays([], spec)
    population = list(population)
    if len(population) != initial:
        raise ValueError(f"the initial population needs {initial} genotypes; got {len(population)}")
    for i, g in enumerate(population):
        if g.spec != spec:
            raise ValueError(f"initial genotype {i} has spec {g.spec}, the search {spec}")
        g.validate()
    return _genome_arrays(population, spec)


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


def run_search(
    genotypes: Genotypes,
    sim,
    goal: int,
    max_evals: int,
    start: np.ndarray | None,
    rng: np.random.Generator,
    start_rng: np.random.Generator,
    skip_identical: bool,
    offspring: int = 4,
    initial: int = 5,
    random_search: bool = False,
    seed: int = 0,
    progress: ProgressFn | None = None,
    population: Sequence[Genome] | None = None,
    grow_after: int = 0,
) -> SearchOutcome:
    """One whole run in compiled code: (1 + offspring)-ES, or random search; module docstring for the rules.

    ``sim`` is a backend (its ``physics()`` and ``task``). ``start`` None means each
    evaluation draws its own start from ``start_rng``. ``skip_identical`` is honoured only
    with a fixed start and the ES. ``population``: the first generation's genotypes
    (``initial`` of them; 1 for random search), e.g. drawn by ``compat.python_loop_genome``,
    instead of drawn from ``rng``; later draws come from rng. ``grow_after`` > 0 (with the mutation's
    ``cols_used``): adaptive network size (:mod:`cgpann.mutation`).
    """
    if grow_after and genotypes.mutation.cols_used is None:
        raise ValueError("an adaptive network size (grow_after) needs the mutation's cols_used (its start)")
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
    damping = sim.task.fitness == "damping"
    if damping and per_eval:
        raise ValueError("the damping fitness needs one start per run (its success test runs from it); got None")
    if damping and type(sim.physics()) not in kernels.DAMPING_EPISODES:
        raise ValueError(
            f"the damping fitness needs a compiled damping episode; {type(sim.physics()).__name__} has none"
        )
    skip = bool(skip_identical and not per_eval and not random_search)
    n, a, n_out = spec.n_nodes, spec.arity, spec.outputs
    slots = 2 + max(offspring, initial)
    pool = GenomeArrays(
        np.zeros((slots, n, a), np.int64),
        np.zeros((slots, n, a)),
        np.zeros((slots, n, a), np.bool_),
        np.zeros((slots, n), np.int64),
        np.zeros((slots, n_out), np.int64),
    )
    n_net = spec.n_network_nodes  # room for the pass-through nodes of output feedback
    nets = Nets(
        np.zeros((slots, n_net), np.int64),
        np.zeros((slots, n_net), np.int64),
        np.zeros((slots, n_net, a), np.int64),
        np.zeros((slots, n_net, a)),
        np.zeros((slots, n_out), np.int64),
        np.zeros(slots, np.int64),
    )
    t = genotypes.template
    if t is None:  # every gene varies: the template is never read
        template = GenomeArrays(*(x[0].copy() for x in pool))
    else:
        template = GenomeArrays(
            t.connections.astype(np.int64),
            t.weights.astype(np.float64),
            t.switches.astype(np.bool_),
            t.functions.astype(np.int64),
            t.outputs.astype(np.int64),
        )
    mut = genotypes.mutation
    mutation = MutationParams(
        mut.mode == "probability",
        genotypes.n_changed(),
        float(mut.rate),
        mut.mode == "single",
        mut.sigma,
        mut.adaptive,
        sigma_tau(spec),
        int(mut.window),
        rate_floor(len(varying)),
        len(varying),
        int(grow_after),
        spec.cols,
        spec.rows,
        spec.n_nodes * spec.genes_per_node,
    )
    scratch = Scratch(
        chooser_scratch(len(varying)),
        np.zeros(len(varying) + 1, np.int64),
        np.zeros(spec.length, np.bool_),
        np.zeros(n, np.bool_),
        np.zeros(decoder_scratch(spec), np.int64),
    )
    constants = NodeConstants(np.zeros(n_net), np.ones(n_net), np.array([1.0, 0.0]))
    search = SearchArrays(
        pool,
        nets,
        constants,
        template,
        given,
        varying,
        gene_table(spec).copy() if mut.cols_used is None else limited_table(spec, mut.cols_used),  # written as it grows
        spec.n_genome_inputs,
        spec.function_ids,
        mutation,
        scratch,
        np.full(slots, mut.sigma),
        spec.recurrence,
        spec.n_feedback,
        spec.weight_range,
    )
    tuning = genotypes.tuning
    if tuning is not None and (random_search or per_eval):
        raise ValueError("weight tuning (tune_weights) is for the ES on a start fixed per run")
    if tuning is not None and damping:
        raise ValueError("weight tuning (tune_weights) tunes on decisions survived, not on the damping fitness")
    es = ESParams(
        int(offspring),
        int(initial),
        bool(random_search),
        skip,
        per_eval,
        int(goal),
        int(max_evals),
        damping,
        gruau_starts() if damping else np.zeros((0, 6)),
        tuning is not None and tuning.on_improve,
        0 if tuning is None else tuning.every,
    )
    record = {"tunings": 0, "evaluations": 0, "improved": 0}
    state = np.zeros(1, RUN_STATE).view(np.recarray)  # a record array: fields by name in Python as in numba
    st = state[0]
    st["best"] = st["parent_fitness"] = -1
    st["rate"], st["n_changed"] = float(mut.rate), genotypes.n_changed()
    st["cols_used"] = spec.cols if mut.cols_used is None else mut.cols_used
    rate_rows: list[list] = []
    size_rows: list[list] = []
    order = np.arange(slots, dtype=np.int64)
    history_rows: list[list[int]] = []
    s0 = np.zeros(6) if per_eval else np.array(start, dtype=np.float64)

    per_genotype = 2 * len(varying) + mut.adaptive
    need = max(initial, offspring) * per_genotype
    uniforms = _Uniforms(rng, 4 * need)  # grows to BUFFER: a short run draws few uniforms ahead
    starts = _Uniforms(start_rng, 12 * max(initial, offspring) if per_eval else 0)
    chunk_evals, chunk_decisions, last_report = 256, 20_000, time.perf_counter()
    ctrl = sim.task.control()
    fitness_value = float if damping else int  # steps runs keep integer fitnesses in their files
    while st["counted"] < max_evals and not st["solved"]:
        history = np.zeros((chunk_evals + 1, 2))
        rates = np.zeros((chunk_evals + 1, 2))
        sizes = np.zeros((chunk_evals + 1, 2), np.int64)
        st["n_history"] = st["n_rates"] = st["n_sizes"] = 0
        phys = sim.physics()  # again before each chunk (the MuJoCo backend re-checks its callback)
        t0, evals0, decisions0 = time.perf_counter(), int(st["counted"]), int(st["decisions"])
        (run_chunk if kernels.cached(phys) else run_chunk_uncached)(
            phys,
            ctrl,
            search,
            es,
            RunArrays(state, order, history, rates, sizes),
            uniforms.u,
            starts.u,
            s0,
            evals0 + chunk_evals,
            decisions0 + chunk_decisions,
        )
        dt = time.perf_counter() - t0
        history_rows += [[int(c), fitness_value(f)] for c, f in history[: st["n_history"]]]
        rate_rows += [[int(c), float(r)] for c, r in rates[: st["n_rates"]]]
        size_rows += [[int(c), int(n)] for c, n in sizes[: st["n_sizes"]]]
        if dt > 0:  # aim the next chunk at CHUNK_SECONDS of work
            scale = CHUNK_SECONDS / dt
            chunk_evals = int(min(max((int(st["counted"]) - evals0) * scale, 16), 1_000_000))
            chunk_decisions = int(min(max((int(st["decisions"]) - decisions0) * scale, 1000), 10**9))
        if st["starved"]:  # a single-mode generation needs more than the buffer holds
            uniforms.refill(int(st["u_pos"]), max(need, uniforms.u.shape[0]))
            st["u_pos"] = st["starved"] = 0
        elif uniforms.u.shape[0] - st["u_pos"] < need:
            uniforms.refill(int(st["u_pos"]), need)
            st["u_pos"] = 0
        if per_eval and starts.u.shape[0] - st["s_pos"] < 3 * max(initial, offspring):
            starts.refill(int(st["s_pos"]), 3 * max(initial, offspring))
            st["s_pos"] = 0
        if st["tune_due"]:  # the hybrid: a tuning moment (after the refills: its uniform is in the buffer)
            st["tune_due"] = 0
            if st["counted"] < max_evals and not st["solved"]:
                u = float(uniforms.u[st["u_pos"]])
                st["u_pos"] += 1
                history_rows += _tune_parent(search, spec, sim, st, order, s0, es, tuning, u, record)
        if progress is not None and time.perf_counter() - last_report > PROGRESS_SECONDS:
            progress(seed, int(st["counted"]), fitness_value(st["best"]))
            last_report = time.perf_counter()
    if progress is not None:
        progress(seed, int(st["counted"]), fitness_value(st["best"]))
    b = order[BEST_SLOT]
    best = Genome(spec, *(x[b].copy() for x in pool))
    tests = None
    if damping:
        tests = SuccessTests("best", int(st["tested"]), int(st["test_episodes"]))
        if st["tested"]:
            general = int(st["test_general"])
            episodes = 1 + len(es.test_starts) if st["test_long"] >= goal else 1
            tests.last = DampingSuccess(int(st["test_long"]), general, int(goal), episodes)
            tests.passed = tests.last if st["solved"] else None
    return SearchOutcome(
        int(st["counted"]),
        int(st["performed"]),
        fitness_value(st["best"]),
        best,
        history_rows,
        int(st["generations"]),
        int(st["decisions"]),
        rate_rows if mut.window else None,
        size_rows if grow_after else None,
        None if tuning is None else record,
        bool(st["solved"]),
        tests,
    )


def _tune_parent(search, spec, sim, st, order, start, es, tuning: Tuning, u: float, record: dict) -> list[list[int]]:
    """One tuning of the parent's active weights (cgpann.tuning's rules), counted in the run's state; history rows.

    Candidates are evaluated by the backend's compiled ``evaluate`` on the run's start; a better
    one than the best so far goes to the best slot; the fittest, if strictly fitter than the
    parent, is written into the parent's slot (weights only) and decoded again.
    """
    p, b = order[PARENT_SLOT], order[BEST_SLOT]
    pool = search.pool
    parent = Genome(spec, *(x[p].copy() for x in pool))
    started = start_tuner(tuning, parent, int(st["parent_fitness"]), u)
    if started is None:
        return []
    tuner, where = started
    record["tunings"] += 1
    parent_key = parent.network().key()
    pf = int(st["parent_fitness"])
    over = False
    while not (tuner.done or over):
        fits = []
        for x in tuner.ask():
            cand = with_weights(parent, where, x)
            net = cand.network()
            if es.skip and net.key() == parent_key:
                fit = pf
            else:
                fit = int(sim.evaluate(net, start[None, :], es.goal)[0])
                st["performed"] += 1
                st["decisions"] += fit + 1 if fit < es.goal else fit
            st["counted"] += 1
            record["evaluations"] += 1
            fits.append(fit)
            if fit > st["best"]:
                st["best"] = fit
                for arr, genes in zip(
                    pool, (cand.connections, cand.weights, cand.switches, cand.functions, cand.outputs), strict=True
                ):
                    arr[b] = genes
            if fit >= es.goal:
                st["solved"] = 1  # the goal reached inside a tuning ends the run (steps fitness: tuning is refused
                # under damping)
            if st["solved"] or st["counted"] >= es.max_evals:
                over = True
                break
        tuner.tell(fits)
    if tuner.best_x is None:
        return []
    pool.weights[p][where] = tuner.best_x
    decode_slot(search, p)
    st["parent_fitness"] = int(tuner.best_fitness)
    record["improved"] += 1
    return [[int(st["counted"]), int(tuner.best_fitness)]]
