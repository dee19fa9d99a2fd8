"""NEAT (Stanley and Miikkulainen 2002) through neat-python 2.0.0, as an ask/tell optimizer.

neat-python does the evolution (speciation, crossover, structural and weight
mutation, stagnation, elitism); we drive its generation loop ourselves (the body of
``neat.Population.run``) so that a run stops at the first genome that reaches the
goal, even in the middle of a generation, as NEAT 1.2 counted it. Genomes are
evaluated compiled: :func:`to_network` translates a genome into our
:class:`~cgpann.network.Network` exactly as neat-python 2.0.0's
``FeedForwardNetwork.create``/``activate`` computes it (the same nodes in the same
order, the same links in the same order, ``act(bias + response * sum(value * weight))``
with its activation functions, cgpann/functions.py), tested against ``activate``.

Settings (:func:`neat_config_text`): the published double-pole settings of Stanley
and Miikkulainen (2002, Section 4.1) where neat-python has the same knob: population
150; compatibility c1 = c2 = 1.0 (neat-python has one disjoint/excess coefficient),
c3 = 0.4, threshold 3.0; add-node probability 0.03, add-link 0.05; weights mutated
with probability 0.8, replaced with probability 0.1; species stagnant after 15
generations; the champion of each species copied unchanged (neat-python: ``elitism =
1`` in every species); the best 20% of a species reproduce. Weight perturbation power
2.5, the ``weigh_mut_power`` of NEAT 1.2's double-pole parameter block (there a uniform
perturbation, here neat-python's Gaussian of that standard deviation): with
neat-python's usual 0.5, 2 of 3 canonical-task runs failed within 15,000 evaluations
(seeds 0-2; with 2.5 all 3 succeeded, in 1,919, 671 and 1,308). Start networks connect
every input to the output directly, no hidden nodes; feedforward (``feed_forward = False``,
``--recurrent``: neat-python's recurrent genomes, :func:`to_recurrent_network`); sigmoid
(neat-python's 1 / (1 + exp(-5 z)), close to NEAT 1.2's steepened sigmoid) and sum
aggregation everywhere; responses fixed at 1. What neat-python does not offer is
left at its behaviour: every child comes from crossover (of two distinct or equal
parents) followed by mutation (NEAT 1.2: 25% mutation only), no interspecies mating,
and nodes carry their own bias (NEAT 1.2 used only the bias input).

Two repairs of neat-python 2.0.0's reproduction (:func:`make_neat_config`), each acting
only where neat-python would raise, so a run neat-python completes is unchanged: the
spawn adjustment goes on past its first pass (:func:`adjust_spawn_exact`), and species
beyond the population's capacity (pop_size // 2) lose their least fit ones, as if stagnant.

Output: the one output node is a sigmoid in [0, 1], read as ``u = 2 * out - 1``
(``output_map = (2, -1)``), so the canonical task's force 10 * clip(u, -1, 1) equals
NEAT 1.2's ``(out - 0.5) * 20`` N and the paper task's bang-bang switches at out = 0.5.

Counting: every genome of every generation is counted in the order neat-python's
population dict lists them (NEAT 1.2's ``pop_size * (generation - 1) + index``), and the
elites carried over unchanged are counted again but not simulated again on a fixed
start (their fitness is known): ``evaluations`` is NEAT 1.2's count,
``evaluations_performed`` the new evaluations.

neat-python draws from Python's global ``random`` module; each run seeds it from the
run's seed stream (``neat.Population(config, seed=...)``), so a seed fixes a run in
one process.
"""

from __future__ import annotations

import functools
import os
import tempfile
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cgpann.champion import NetworkChampion
from cgpann.functions import (
    NEAT_ABS,
    NEAT_CLAMPED,
    NEAT_GAUSS,
    NEAT_IDENTITY,
    NEAT_RELU,
    NEAT_SIGMOID,
    NEAT_SIN,
    NEAT_TANH,
)
from cgpann.methods.base import MethodConfig, ProgressFn, RunResult, check_positive, run_python
from cgpann.network import Network

NEAT_VERSION = "2.0.0"
OUTPUT_MAP = (2.0, -1.0)  # u = 2 * sigmoid - 1: force 10 * u = (out - 0.5) * 20 N, as NEAT 1.2


@functools.cache
def _neat():
    try:
        import neat
    except ImportError:
        raise ImportError(
            f"method neat needs neat-python {NEAT_VERSION}, an optional extra: pip install 'cgpann[baselines]'"
        ) from None
    import importlib.metadata

    v = importlib.metadata.version("neat-python")
    if v != NEAT_VERSION:
        raise ImportError(
            f"method neat is pinned to neat-python {NEAT_VERSION} (its genomes are translated "
            f"exactly as that version computes them); found {v}"
        )
    return neat


@dataclass(frozen=True)
class NEATConfig(MethodConfig):
    """NEAT through neat-python 2.0.0 with the published double-pole settings (module docstring)."""

    pop_size: int = 150
    feed_forward: bool = True  # False: neat-python's recurrent genomes and RecurrentNetwork (--recurrent)
    method: str = "neat"

    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {"neat": ("pop_size", "recurrent")}
    SUCCESS_TEST: ClassVar[str] = (
        "species"  # damping: NEAT 1.2's champion of one unchecked species (NEAT.success_candidate)
    )
    SUMMARY: ClassVar[dict[str, str]] = {"neat": "NEAT through neat-python 2.0.0, the published double-pole settings"}

    MEMORY_OPTIONS: ClassVar[str] = "--recurrent"

    @property
    def memory(self) -> bool:
        """True when the evolved networks keep values from one decision to the next (recurrent)."""
        return not self.feed_forward

    def check(self) -> None:
        """ValueError naming a bad field."""
        check_positive(self, "pop_size")
        if self.pop_size < 2:
            raise ValueError(f"neat pop_size must be >= 2; got {self.pop_size}")
        if not isinstance(self.feed_forward, bool):
            raise ValueError(f"neat feed_forward must be true or false; got {self.feed_forward!r}")

    @classmethod
    def option_fields(cls, options: dict) -> dict:
        """Constructor fields from evolve options: ``recurrent`` is ``feed_forward=False``."""
        fields = dict(options)
        if "recurrent" in fields:
            fields["feed_forward"] = not fields.pop("recurrent")
        return fields

    def optimizer(self, rng: np.random.Generator, seed: int) -> NEAT:
        """neat-python's population, seeded from the run's evolution stream."""
        return NEAT(self.task.n_inputs, self.pop_size, self.goal, int(rng.integers(0, 2**31 - 1)), self.feed_forward)

    def champion(self, candidate: NEATCandidate, optimizer) -> NetworkChampion:
        """The best genome's network, with its key in neat-python's population."""
        return NetworkChampion(candidate.network(), "neat", {"neat_genome_key": int(candidate.key)})


def neat_config_text(n_inputs: int, pop_size: int, goal: int, feed_forward: bool = True) -> str:
    """The neat-python configuration file of our NEAT runs (the settings of the module docstring)."""
    return f"""[NEAT]
fitness_criterion     = max
fitness_threshold     = {goal}
no_fitness_termination = False
pop_size              = {pop_size}
reset_on_extinction   = True

[DefaultGenome]
num_inputs              = {n_inputs}
num_outputs             = 1
num_hidden              = 0
feed_forward            = {bool(feed_forward)}
initial_connection      = full_direct
activation_default      = sigmoid
activation_mutate_rate  = 0.0
activation_options      = sigmoid
aggregation_default     = sum
aggregation_mutate_rate = 0.0
aggregation_options     = sum
bias_init_mean          = 0.0
bias_init_stdev         = 1.0
bias_init_type          = gaussian
bias_max_value          = 30.0
bias_min_value          = -30.0
bias_mutate_power       = 0.5
bias_mutate_rate        = 0.7
bias_replace_rate       = 0.1
response_init_mean      = 1.0
response_init_stdev     = 0.0
response_init_type      = gaussian
response_max_value      = 30.0
response_min_value      = -30.0
response_mutate_power   = 0.0
response_mutate_rate    = 0.0
response_replace_rate   = 0.0
weight_init_mean        = 0.0
weight_init_stdev       = 1.0
weight_init_type        = gaussian
weight_max_value        = 30
weight_min_value        = -30
weight_mutate_power     = 2.5
weight_mutate_rate      = 0.8
weight_replace_rate     = 0.1
enabled_default         = True
enabled_mutate_rate     = 0.0
compatibility_disjoint_coefficient = 1.0
compatibility_weight_coefficient   = 0.4
conn_add_prob           = 0.05
conn_delete_prob        = 0.0
node_add_prob           = 0.03
node_delete_prob        = 0.0

[DefaultSpeciesSet]
compatibility_threshold = 3.0

[DefaultStagnation]
species_fitness_func = max
max_stagnation       = 15
species_elitism      = 1

[DefaultReproduction]
elitism            = 1
survival_threshold = 0.2
min_species_size   = 2
"""


def adjust_spawn_exact(spawn_amounts: list[int], pop_size: int, min_species_size: int) -> list[int]:
    """neat-python 2.0.0's ``DefaultReproduction._adjust_spawn_exact`` without its one-pass limit.

    neat-python trims an excess of offspring one per species per pass, largest species
    first, but stops after the first pass and raises "could not match pop_size=... with
    min_species_size=..." whenever the excess is larger than the number of species above
    the minimum, although min_species_size * species <= pop_size can be met. This
    function makes the same first pass (so every split neat-python finds is found
    identically, and a run that never hit the error is unchanged bit for bit) and goes on
    with further passes while a pass still removes an offspring. A real conflict (more
    species than pop_size / min_species_size) is still raised, as neat-python does.
    """
    spawn_amounts = list(spawn_amounts)
    total = sum(spawn_amounts)
    if total == pop_size:
        return spawn_amounts
    if len(spawn_amounts) * min_species_size > pop_size:
        raise RuntimeError(
            f"Configuration conflict: population size {pop_size} is less than num_species * min_species_size "
            f"{len(spawn_amounts) * min_species_size} ({len(spawn_amounts)} * {min_species_size}). Cannot satisfy "
            "per-species minima."
        )
    diff = pop_size - total
    indexed = list(enumerate(spawn_amounts))
    if diff > 0:  # as neat-python: extras to the smaller species first, round robin
        indexed.sort(key=lambda x: x[1])
        i = 0
        while diff > 0:
            idx, val = indexed[i]
            spawn_amounts[idx] = val + 1
            indexed[i] = (idx, val + 1)
            diff -= 1
            i = (i + 1) % len(indexed)
        return spawn_amounts
    remaining = -diff
    indexed.sort(key=lambda x: x[1], reverse=True)  # as neat-python: from the larger species first
    while remaining > 0:
        removed = 0
        for i, (idx, val) in enumerate(indexed):
            if remaining == 0:
                break
            if val > min_species_size:
                spawn_amounts[idx] = val - 1
                indexed[i] = (idx, val - 1)
                remaining -= 1
                removed += 1
        if removed == 0:  # cannot happen when species * min_species_size <= pop_size
            raise RuntimeError(f"could not match pop_size={pop_size} with min_species_size={min_species_size}")
    return spawn_amounts


def make_neat_config(text: str):
    """A neat.Config from configuration text (neat-python reads configurations from files)."""
    neat = _neat()

    class DefaultReproduction(neat.DefaultReproduction):  # the name neat-python reads its config section by
        """neat-python's reproduction that cannot fail on a split of the population (see reproduce_fix)."""

        species_dropped = 0

        def _adjust_spawn_exact(self, spawn_amounts, pop_size, min_species_size):
            return adjust_spawn_exact(spawn_amounts, pop_size, min_species_size)

        def reproduce(self, config, species, pop_size, generation):
            """neat-python's reproduce; more species than the population can hold lose their least fit ones.

            Each species is given at least max(min_species_size, elitism) = 2 offspring, so
            neat-python raises "Configuration conflict" when more than pop_size // 2
            species survive. Here the least fit species beyond that capacity are removed
            as if stagnant (ascending fitness, the order neat-python's stagnation lists
            them), which happens only where neat-python would raise.
            """
            rc = self.reproduction_config
            capacity = pop_size // max(rc.min_species_size, rc.elitism)
            stagnation, update = self.stagnation, self.stagnation.update

            def capped(species_set, gen):
                marked = update(species_set, gen)
                excess = sum(not stagnant for _, _, stagnant in marked) - capacity
                if excess <= 0:
                    return marked
                out = []
                for sid, s, stagnant in marked:
                    if not stagnant and excess > 0:
                        stagnant, excess = True, excess - 1
                        self.species_dropped += 1
                    out.append((sid, s, stagnant))
                return out

            stagnation.update = capped
            try:
                return super().reproduce(config, species, pop_size, generation)
            finally:
                del stagnation.update

    fd, path = tempfile.mkstemp(suffix=".ini", prefix="cgpann-neat-")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        return neat.Config(
            neat.DefaultGenome, DefaultReproduction, neat.DefaultSpeciesSet, neat.DefaultStagnation, path
        )
    finally:
        os.unlink(path)


def _activation_ids() -> dict:
    import neat.activations as a

    return {
        a.sigmoid_activation: NEAT_SIGMOID,
        a.tanh_activation: NEAT_TANH,
        a.identity_activation: NEAT_IDENTITY,
        a.relu_activation: NEAT_RELU,
        a.clamped_activation: NEAT_CLAMPED,
        a.sin_activation: NEAT_SIN,
        a.gauss_activation: NEAT_GAUSS,
        a.abs_activation: NEAT_ABS,
    }


def to_network(genome, config, output_map: tuple[float, float] = OUTPUT_MAP) -> Network:
    """Our Network computing what neat-python 2.0.0 computes for this genome (as its configuration's feed_forward says).

    With feed_forward = False, :func:`to_recurrent_network`; otherwise what its FeedForwardNetwork
    computes: nodes in neat-python's evaluation order, links in its order (sums are added in the
    same order, so the results agree to the last bit up to libm); an output node that
    neat-python never evaluates keeps its initial 0.0, here a node computing identity(0).
    Raises ValueError for an activation or aggregation we do not compile (only ``sum``).
    """
    if not config.genome_config.feed_forward:
        return to_recurrent_network(genome, config, output_map)
    neat = _neat()
    import neat.aggregations as agg

    ff = neat.nn.FeedForwardNetwork.create(genome, config)
    acts = _activation_ids()
    slot = {k: i for i, k in enumerate(ff.input_nodes)}
    n_in = len(ff.input_nodes)
    evals = list(ff.node_evals)
    missing = [o for o in ff.output_nodes if o not in {e[0] for e in evals}]
    rows = []
    for node, act, aggf, bias, response, links in evals:
        if aggf is not agg.sum_aggregation:
            raise ValueError(f"node {node}: only sum aggregation is compiled; got {getattr(aggf, '__name__', aggf)}")
        if act not in acts:
            raise ValueError(f"node {node}: activation {getattr(act, '__name__', act)} is not compiled")
        rows.append((node, acts[act], float(bias), float(response), links))
    for o in missing:
        rows.append((o, NEAT_IDENTITY, 0.0, 1.0, []))
    width = max([len(r[4]) for r in rows] + [1])
    k = len(rows)
    sources = np.zeros((k, width), dtype=np.int64)
    weights = np.zeros((k, width))
    fan_in = np.zeros(k, dtype=np.int64)
    functions = np.zeros(k, dtype=np.int64)
    biases, responses = np.zeros(k), np.ones(k)
    for j, (node, fn, bias, response, links) in enumerate(rows):
        for c, (src, w) in enumerate(links):
            if src not in slot:
                raise ValueError(f"node {node} reads node {src}, which neat-python evaluates after it")
            sources[j, c], weights[j, c] = slot[src], w
        fan_in[j], functions[j], biases[j], responses[j] = len(links), fn, bias, response
        slot[node] = n_in + j
    outputs = np.array([slot[o] for o in ff.output_nodes], dtype=np.int64)
    return Network(n_in, functions, fan_in, sources, weights, outputs, biases, responses, output_map)


def to_recurrent_network(genome, config, output_map: tuple[float, float] = OUTPUT_MAP) -> Network:
    """Our recurrent Network computing exactly what neat-python 2.0.0's RecurrentNetwork computes for this genome.

    neat-python's ``RecurrentNetwork.activate`` is double-buffered: every node is computed
    from the values all nodes had at the previous call (``ivalues``, 0.0 after ``reset``)
    and the current inputs, and written to the other buffer, so the order of its nodes does
    not matter. Here: its nodes in its order; a link from input key i reads input slot i, a
    link from any node m (itself included, and also a "forward" link to a node evaluated
    later) reads slot ``n_inputs + K + m``, node m's previous value; the outputs read the
    nodes' current values (``ovalues``). Nodes neat-python keeps at 0.0 forever (an output
    or a link source with no expressed incoming connection) are nodes computing
    identity(0) = 0.0 here. Links keep their order, so sums are added in the same order.
    Raises ValueError for an activation or aggregation we do not compile (only ``sum``).
    """
    neat = _neat()
    import neat.aggregations as agg

    rn = neat.nn.RecurrentNetwork.create(genome, config)
    acts = _activation_ids()
    inputs = {k: i for i, k in enumerate(rn.input_nodes)}
    n_in = len(rn.input_nodes)
    rows = []
    for node, act, aggf, bias, response, links in rn.node_evals:
        if aggf is not agg.sum_aggregation:
            raise ValueError(f"node {node}: only sum aggregation is compiled; got {getattr(aggf, '__name__', aggf)}")
        if act not in acts:
            raise ValueError(f"node {node}: activation {getattr(act, '__name__', act)} is not compiled")
        rows.append((node, acts[act], float(bias), float(response), list(links)))
    index = {r[0]: j for j, r in enumerate(rows)}
    constant = [o for o in rn.output_nodes if o not in index]
    constant += [s for r in rows for s, _ in r[4] if s not in inputs and s not in index and s not in constant]
    for node in dict.fromkeys(constant):  # held at 0.0 by neat-python: identity(0 + 1 * 0)
        index[node] = len(rows)
        rows.append((node, NEAT_IDENTITY, 0.0, 1.0, []))
    k = len(rows)
    width = max([len(r[4]) for r in rows] + [1])
    sources = np.zeros((k, width), dtype=np.int64)
    weights = np.zeros((k, width))
    fan_in = np.zeros(k, dtype=np.int64)
    functions = np.zeros(k, dtype=np.int64)
    biases, responses = np.zeros(k), np.ones(k)
    for j, (_, fn, bias, response, links) in enumerate(rows):
        for c, (src, w) in enumerate(links):
            sources[j, c] = inputs[src] if src in inputs else n_in + k + index[src]
            weights[j, c] = w
        fan_in[j], functions[j], biases[j], responses[j] = len(links), fn, bias, response
    outputs = np.array([n_in + index[o] for o in rn.output_nodes], dtype=np.int64)
    return Network(n_in, functions, fan_in, sources, weights, outputs, biases, responses, output_map)


@dataclass(eq=False)
class NEATCandidate:
    """One genome of the population; ``known_fitness`` set for an unchanged genome evaluated before (an elite)."""

    key: int
    genome: object
    config: object
    known_fitness: float | None = None

    def network(self) -> Network:
        """The genome as our compiled network."""
        return to_network(self.genome, self.config)


class NEAT:
    """neat-python's generation loop as ask/tell (the body of neat.Population.run, split at the evaluation)."""

    def __init__(self, n_inputs: int, pop_size: int, goal: int, seed: int, feed_forward: bool = True) -> None:
        neat = _neat()
        self.config = make_neat_config(neat_config_text(n_inputs, pop_size, goal, feed_forward))
        self.population = neat.Population(self.config, seed=int(seed))
        self.generation = 0
        self.extinctions = 0
        self._seen: set[int] = set()
        self._pending: list = []
        self._checked: set[int] = set()  # species ids marked checked (success_candidate)
        self._ever: dict[int, float] = {}  # species id -> its best fitness of the generations before
        self._tested: set[int] = set()  # genome keys put through the success test

    def ask(self) -> list[NEATCandidate]:
        """Every genome of the current generation, in the population's order."""
        self._pending = list(self.population.population.items())
        return [
            NEATCandidate(k, g, self.config, g.fitness if k in self._seen and g.fitness is not None else None)
            for k, g in self._pending
        ]

    def tell(self, fitnesses) -> None:
        """Assign fitnesses, then reproduce and speciate as neat.Population.run does."""
        if len(fitnesses) != len(self._pending):
            raise ValueError(f"tell needs {len(self._pending)} fitnesses; got {len(fitnesses)}")
        p = self.population
        for (k, g), f in zip(self._pending, fitnesses, strict=True):
            g.fitness = float(f)
            self._seen.add(k)
        best = max((g for _, g in self._pending), key=lambda g: g.fitness)
        if p.best_genome is None or best.fitness > p.best_genome.fitness:
            p.best_genome = best
        p.population = p.reproduction.reproduce(self.config, p.species, self.config.pop_size, p.generation)
        if not p.species.species:  # complete extinction: a new random population (reset_on_extinction)
            self.extinctions += 1
            p.population = p.reproduction.create_new(
                self.config.genome_type, self.config.genome_config, self.config.pop_size
            )
        p.species.speciate(self.config, p.population, p.generation)
        p.generation += 1
        self.generation += 1

    def success_candidate(self, fitnesses) -> int | None:
        """The index, in the last ask, of the champion to put through the damping success test (None: no test).

        NEAT 1.2's ``pole2_epoch``: the species are sorted by their best fitness this
        generation, descending; a species whose best beats its best of the generations
        before (``max_fitness_ever``, 0 at first) is unchecked again; the first unchecked
        species is chosen (if every one is checked, the first) and marked checked; its
        champion (its fittest member, the first listed on ties) is tested. Ours: neat-python's
        species as speciated for this generation; a champion already tested is not tested
        again (the test is deterministic: same start, state cleared), so None then.
        """
        if len(fitnesses) != len(self._pending):
            raise ValueError(f"success_candidate needs {len(self._pending)} fitnesses; got {len(fitnesses)}")
        index = {k: i for i, (k, _) in enumerate(self._pending)}
        ranked = []  # (best fitness, species id, champion index), species in neat-python's order
        for sid, s in self.population.species.species.items():
            members = [index[k] for k in s.members if k in index]
            if members:
                champ = max(members, key=lambda i: fitnesses[i])  # the first of equals
                ranked.append((float(fitnesses[champ]), sid, champ))
        if not ranked:
            return None
        ranked.sort(key=lambda r: -r[0])  # stable: ties keep neat-python's species order
        for best, sid, _ in ranked:
            if best > self._ever.get(sid, 0.0):
                self._checked.discard(sid)
        chosen = next((r for r in ranked if r[1] not in self._checked), ranked[0])
        self._checked.add(chosen[1])
        for best, sid, _ in ranked:  # max_fitness_ever, as NEAT 1.2's epoch updates it after the test
            self._ever[sid] = max(self._ever.get(sid, 0.0), best)
        key = self._pending[chosen[2]][0]
        if key in self._tested:
            return None
        self._tested.add(key)
        return chosen[2]

    def run_info(self) -> dict:
        """What the champion file records about the search itself."""
        info = {
            "neat_generations": self.generation,
            "neat_extinctions": self.extinctions,
            "neat_species": len(self.population.species.species),
            "neat_python": NEAT_VERSION,
        }
        dropped = getattr(self.population.reproduction, "species_dropped", 0)
        return {**info, "neat_species_dropped": dropped} if dropped else info  # recorded only where it happened


def run_neat(config: NEATConfig, seed: int, progress: ProgressFn | None = None) -> RunResult:
    """One NEAT run from a seed (counting and stopping rules: cgpann.methods.base and this module)."""
    return run_python(config, seed, progress)
