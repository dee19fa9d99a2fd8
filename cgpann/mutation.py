"""Point mutation of CGPANN genotypes.

A gene is one of: a connection, a weight, a switch (3 per node input), a node's
function (1 per node), or an output. ``mode="count"`` (the CGPANN literature's
reading of "mutation rate R") changes exactly ``max(1, round(R * length))`` distinct
genes chosen uniformly; ``mode="probability"`` changes each gene independently with
probability R. A chosen gene always changes value:

- connection: resampled uniformly among the other legal sources (program inputs and
  nodes of the levels-back previous columns); kept if it has no alternative. With
  node-level recurrence p > 0 (:mod:`cgpann.genome`) the gene's uniform u first picks the
  class: u < p the recurrent sources (nodes at or after its own), drawn by u / p, else the
  feedforward ones, drawn by (u - p) / (1 - p); within the class the gene takes another value
  than its own (any value of the class if its own is in the other class), kept if the class
  holds only its own value;
- weight: resampled uniformly in [-1, 1);
- switch: flipped;
- function: resampled among the other functions;
- output: resampled uniformly among the other nodes and program inputs.

``mode="single"`` is single active mutation (Goldman and Punch 2013, "Reducing wasted
evaluations in Cartesian genetic programming", EuroGP; CGP-Library's ``single``): genes
are chosen one at a time, uniformly (with replacement), and changed as above, until one
*active* gene of the parent has changed; the rate is not used. Active genes: the
function and the switches of an active node, the connection and weight of an active
node's switched-on input, and every output gene. Inactive genes changed on the way are
kept (neutral drift in the junk). A gene that cannot change (a lone legal value, or a
perturbed weight clipped back to its value) does not end the search.

Weight perturbation (``weight_sigma`` S): a mutated weight gene becomes clip(w + S z, -1, 1),
z standard normal, instead of a fresh uniform draw (genes, so under a weight range R,
``GenomeSpec.weight_range``, the network weight moves by R S z). With ``sigma_adaptation="lognormal"``
S is a strategy parameter of each genotype (the first genotypes start at ``weight_sigma``):
an offspring first draws S' = S exp(tau z0), tau = 1/sqrt(n), n the number of weight genes
(the single step size of Schwefel's self-adaptation; Beyer and Schwefel 2002, "Evolution
strategies: a comprehensive introduction", Natural Computing 1, Sec. 4.1), bounded to
[SIGMA_MIN, SIGMA_MAX], and mutates its weights with S'. The offspring carries S'.

Adaptive mutation rate (``rate_adaptation="one-fifth"``, the paper's future work): Rechenberg's
1/5 success rule (Rechenberg 1973; the constant 0.817 and the rule as in Beyer and Schwefel
2002, Sec. 4.1) on the (1+4)-ES. A generation is a success when its best offspring is strictly
fitter than the parent. After every ``window`` generations (the first, initial one not
counted) the rate is divided by 0.817 if more than 1/5 of them succeeded, multiplied by 0.817
if fewer, kept at exactly 1/5, and bounded to [1/length, 1]; the ES applies it
(:class:`cgpann.es.OnePlusLambda` ``rate_window``, and the compiled loop). It takes no uniforms.

Adaptive network size (``cols_start`` C, ``grow_after`` K; the paper's future work): the
genotype keeps its full grid, but output genes may point only at program inputs and nodes of
the first C columns, so the network lies in those columns (levels-back applies as before);
after K generations without a strict improvement of the parent, C grows by one column, up to
the grid's, and the count starts again. The rule is ours: it follows NEAT's start-small-and-grow
(complexification; Stanley and Miikkulainen 2002) with a stagnation trigger as in restart rules;
we found no published rule for CGP column growth. ``cols_used`` is the limit an ES passes to
its mutation (:func:`limited_table`).

Random numbers: with a self-adapted sigma one uniform first, for z0. Count mode takes
n uniforms to choose the genes (Floyd's algorithm), probability mode one per gene
(chosen if < R); then one uniform per chosen gene, ascending, picks its new value (for
a perturbed weight, z is that uniform's normal quantile, :func:`normal_quantile`).
Single mode takes two uniforms per gene tried: the gene, then its new value. The
compiled search loop (:mod:`cgpann.loop`) takes the same uniforms in the same order,
through the same functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from cgpann.genome import (
    CONNECTION,
    FUNCTION,
    GENE_CHOICES,
    GENE_FIRST,
    GENE_INPUT,
    GENE_KIND,
    GENE_NODE,
    OUTPUT,
    SWITCH,
    WEIGHT,
    Genome,
    GenomeError,
    gene_table,
    mark_active,
    mark_active_recurrent,
)

MODES = ("count", "probability", "single")
SIGMA_ADAPTATIONS = ("none", "lognormal")
RATE_ADAPTATIONS = ("none", "one-fifth")
ONE_FIFTH_FACTOR = 0.817  # Schwefel's constant for the 1/5 success rule (Beyer and Schwefel 2002, Sec. 4.1)
SIGMA_MIN, SIGMA_MAX = 1e-3, 2.0  # bounds of a self-adapted sigma (2: the width of the weight range)
SIGMA_KEY = "weight_sigma"  # where a genotype carries its self-adapted sigma (Genome.meta) in the reference ES


@dataclass(frozen=True)
class Mutation:
    """A mutation operator: rate R in (0, 1], mode, and how a mutated weight changes (module docstring)."""

    rate: float = 0.1
    mode: str = "count"
    weight_sigma: float | None = None  # None: a mutated weight is drawn afresh, uniform in [-1, 1)
    sigma_adaptation: str = "none"  # or "lognormal": sigma self-adapted per genotype
    rate_adaptation: str = "none"  # or "one-fifth": the rate adapted by the 1/5 success rule
    rate_window: int = 10  # generations per 1/5-rule step
    cols_used: int | None = None  # output genes point only into the first cols_used columns (None: all)

    def __post_init__(self) -> None:
        if not (0.0 < float(self.rate) <= 1.0):
            raise GenomeError(f"mutation rate must be in (0, 1]; got {self.rate!r}")
        if self.mode not in MODES:
            raise GenomeError(f"mutation mode must be one of {MODES}; got {self.mode!r}")
        if self.weight_sigma is not None and not (SIGMA_MIN <= float(self.weight_sigma) <= SIGMA_MAX):
            raise GenomeError(
                f"weight sigma (--weight-sigma) must be in [{SIGMA_MIN}, {SIGMA_MAX}]; got {self.weight_sigma!r}"
            )
        if self.sigma_adaptation not in SIGMA_ADAPTATIONS:
            raise GenomeError(
                f"sigma adaptation (--sigma-adaptation) must be one of {SIGMA_ADAPTATIONS}; got {self.sigma_adaptation!r}"
            )
        if self.sigma_adaptation != "none" and self.weight_sigma is None:
            raise GenomeError("sigma adaptation needs a weight sigma (its starting value)")
        if self.rate_adaptation not in RATE_ADAPTATIONS:
            raise GenomeError(
                f"rate adaptation (--rate-adaptation) must be one of {RATE_ADAPTATIONS}; got {self.rate_adaptation!r}"
            )
        if isinstance(self.rate_window, bool) or not isinstance(self.rate_window, int) or self.rate_window < 1:
            raise GenomeError(f"rate window (--rate-window) must be an integer >= 1; got {self.rate_window!r}")
        if self.rate_adaptation != "none" and self.mode == "single":
            raise GenomeError(
                "rate adaptation (--rate-adaptation) needs count or probability mode: single mode has no rate"
            )

    @property
    def window(self) -> int:
        """Generations per 1/5-rule step; 0 when the rate is fixed."""
        return self.rate_window if self.rate_adaptation == "one-fifth" else 0

    @property
    def sigma(self) -> float:
        """The perturbation's starting sigma; 0 means a mutated weight is drawn afresh."""
        return 0.0 if self.weight_sigma is None else float(self.weight_sigma)

    @property
    def adaptive(self) -> bool:
        """True when sigma is self-adapted per genotype."""
        return self.sigma_adaptation == "lognormal"

    def n_genes(self, length: int) -> int:
        """Genes changed per offspring in count mode."""
        return max(1, int(round(self.rate * length)))

    def choose(self, length: int, rng: np.random.Generator) -> np.ndarray:
        """Sorted indices of the genes to change."""
        if self.mode == "count":
            n = min(self.n_genes(length), length)
            return _floyd_sample(length, rng.random(n))
        return np.flatnonzero(rng.random(length) < self.rate)

    def __call__(self, parent: Genome, rng: np.random.Generator) -> Genome:
        """A mutated copy of parent (the parent is left unchanged)."""
        child = parent.copy()
        child.meta = {}
        table = gene_table(parent.spec) if self.cols_used is None else limited_table(parent.spec, self.cols_used)
        sigma = self.sigma
        if self.adaptive:
            sigma = adapt_sigma(float(parent.meta.get(SIGMA_KEY, sigma)), sigma_tau(parent.spec), rng.random())
            child.meta = {SIGMA_KEY: sigma}
        if self.mode == "single":
            mutate_single(child, rng, sigma, table)
        else:
            mutate_genes(child, self.choose(parent.spec.length, rng), rng, sigma, table)
        return child


def sigma_tau(spec) -> float:
    """The learning rate of a self-adapted sigma: 1/sqrt(number of weight genes)."""
    return 1.0 / math.sqrt(spec.n_nodes * spec.arity)


def limited_table(spec, cols_used: int) -> np.ndarray:
    """gene_table(spec) with the output genes' legal values cut to the inputs and the first cols_used columns."""
    t = gene_table(spec).copy()
    t[spec.n_nodes * spec.genes_per_node :, GENE_CHOICES] = spec.n_genome_inputs + spec.rows * cols_used
    return t


def random_limited(spec, rng: np.random.Generator, cols_used: int) -> Genome:
    """Genome.random with the output genes drawn among the inputs and the first cols_used columns' nodes."""
    u = rng.random(spec.length)
    g = Genome.from_uniforms(spec, u)
    choices = spec.n_genome_inputs + spec.rows * cols_used
    g.outputs = np.floor(u[spec.n_nodes * spec.genes_per_node :] * choices).astype(np.int64)
    return g


def mutate_genes(
    genome: Genome, genes: np.ndarray, rng: np.random.Generator, sigma: float = 0.0, table: np.ndarray | None = None
) -> None:
    """Change the given gene indices of genome in place (see the module docstring; sigma 0: weights drawn afresh)."""
    s = genome.spec
    genes = np.asarray(genes, dtype=np.int64)
    change_genes(
        genome.connections,
        genome.weights,
        genome.switches,
        genome.functions,
        genome.outputs,
        gene_table(s) if table is None else table,
        genes,
        len(genes),
        rng.random(len(genes)),
        s.n_genome_inputs,
        sigma,
        s.recurrence,
    )


def mutate_single(genome: Genome, rng: np.random.Generator, sigma: float = 0.0, table: np.ndarray | None = None) -> int:
    """Single active mutation of genome in place, drawing from rng one uniform at a time; returns the genes tried."""
    s = genome.spec
    table = gene_table(s) if table is None else table
    mask = np.zeros(s.length, dtype=np.bool_)
    active_genes(
        genome.connections,
        genome.switches,
        genome.outputs,
        table,
        s.n_genome_inputs,
        np.zeros(s.n_nodes, np.bool_),
        mask,
        s.recurrence,
    )
    tried = 0
    while True:
        g = int(rng.random() * s.length)
        changed = change_gene(
            genome.connections,
            genome.weights,
            genome.switches,
            genome.functions,
            genome.outputs,
            table,
            g,
            rng.random(),
            s.n_genome_inputs,
            sigma,
            s.recurrence,
        )
        tried += 1
        if changed and mask[g]:
            return tried


def _de_bruijn_table() -> np.ndarray:
    """Bit position of each isolated bit 1 << b, indexed by ((1 << b) * DE_BRUIJN mod 2**64) >> 58."""
    t = np.zeros(64, dtype=np.int64)
    for b in range(64):
        t[(((1 << b) * _DE_BRUIJN) & (2**64 - 1)) >> 58] = b
    return t


_DE_BRUIJN = 0x03F79D71B4CB0A89
_BIT_POSITION = _de_bruijn_table()


def chooser_scratch(length: int) -> np.ndarray:
    """The all-clear bit set :func:`choose_genes` needs for ``length`` indices."""
    return np.zeros((length + 63) // 64, dtype=np.uint64)


@numba.njit(cache=True)
def choose_genes(length, u, chosen, out):
    """Floyd's algorithm: len(u) distinct indices of range(length), uniformly, written sorted into out.

    ``chosen`` is an all-clear bit set (:func:`chooser_scratch`) and is left all-clear;
    ``out`` needs room for len(u) + 1; returns len(u). Index i = length - n + step draws
    t = floor(u * (i + 1)) and takes t, or i if t is taken already.
    """
    n = u.shape[0]
    one = np.uint64(1)
    for i in range(n):
        j = length - n + i
        t = int(u[i] * (j + 1))
        bit = one << np.uint64(t & 63)
        if chosen[t >> 6] & bit:
            chosen[j >> 6] |= one << np.uint64(j & 63)
        else:
            chosen[t >> 6] |= bit
    m = 0
    for w in range(chosen.shape[0]):  # the set bits, ascending: about 10% of the genes, in no pattern
        x = chosen[w]
        base = w << 6
        while x:
            low = x & (~x + one)  # the lowest set bit
            out[m] = base + _BIT_POSITION[(low * np.uint64(_DE_BRUIJN)) >> np.uint64(58)]
            m += 1
            x ^= low
        chosen[w] = 0
    return m


@numba.njit(cache=True)
def choose_by_probability(rate, u, out):
    """Indices i with u[i] < rate, ascending, written into out; returns how many."""
    m = 0
    for i in range(u.shape[0]):
        if u[i] < rate:
            out[m] = i
            m += 1
    return m


@numba.njit(cache=True)
def _floyd_sample(length, u):
    """Floyd's algorithm: len(u) distinct indices of range(length), uniformly, sorted."""
    out = np.empty(u.shape[0] + 1, dtype=np.int64)
    n = choose_genes(length, u, np.zeros((length + 63) // 64, dtype=np.uint64), out)
    return out[:n]


@numba.njit(cache=True)
def change_connection(cur, u, n_src, first, k, n, n_in, recurrence):
    """Another value for node k's connection gene cur under recurrence > 0, picked by u (module docstring)."""
    lo = n_in + k  # the recurrent sources: ids lo .. n_in + n - 1
    if u < recurrence:
        v, n_r = u / recurrence, n - k
        if cur >= lo:
            if n_r <= 1:
                return cur
            pick = min(int(v * (n_r - 1)), n_r - 2)
            return lo + pick + (pick >= cur - lo)
        return lo + min(int(v * n_r), n_r - 1)
    v = (u - recurrence) / (1.0 - recurrence)
    if cur >= lo:
        idx = min(int(v * n_src), n_src - 1)
    else:
        if n_src <= 1:
            return cur
        cur_idx = cur if cur < n_in else cur - first
        idx = min(int(v * (n_src - 1)), n_src - 2)
        idx += idx >= cur_idx
    return idx if idx < n_in else first + idx


@numba.njit(cache=True)
def change_genes(conn, weights, switches, functions, outputs, table, genes, count, u, n_in, sigma, recurrence=0.0):
    """Give genes[i] (i < count) another legal value, picked by u[i] in [0, 1) (module docstring; table: gene_table).

    ``sigma`` > 0: a weight is perturbed (:func:`perturb_weight`), else drawn afresh in [-1, 1).
    ``n_in``: the genome's inputs (GenomeSpec.n_genome_inputs); ``recurrence``: GenomeSpec.recurrence.

    One call for all the genes of a mutation. The genes are sorted by kind first, then each
    kind is changed in its own loop: the kind of the next chosen gene is unpredictable, and
    a mispredicted branch per gene cost more than the sort (every gene is distinct, so the
    order in which they change does not matter).
    """
    by_kind = np.empty((5, count), dtype=np.int64)
    n_kind = np.zeros(5, dtype=np.int64)
    for i in range(count):
        kind = table[genes[i], GENE_KIND]
        by_kind[kind, n_kind[kind]] = i
        n_kind[kind] += 1
    a = conn.shape[1]
    conn_flat, weights_flat, switches_flat = conn.reshape(-1), weights.reshape(-1), switches.reshape(-1)
    for q in range(n_kind[CONNECTION]):  # program inputs, then nodes of the levels-back columns
        i = by_kind[CONNECTION, q]
        g = genes[i]
        n_src = table[g, GENE_CHOICES]
        if recurrence > 0.0:
            at = table[g, GENE_NODE] * a + table[g, GENE_INPUT]
            conn_flat[at] = change_connection(
                conn_flat[at], u[i], n_src, table[g, GENE_FIRST], table[g, GENE_NODE], conn.shape[0], n_in, recurrence
            )
        elif n_src > 1:
            first = table[g, GENE_FIRST]
            at = table[g, GENE_NODE] * a + table[g, GENE_INPUT]
            cur = conn_flat[at]
            cur_idx = cur if cur < n_in else cur - first
            pick = int(u[i] * (n_src - 1))
            pick += pick >= cur_idx
            conn_flat[at] = pick if pick < n_in else first + pick
    for q in range(n_kind[WEIGHT]):
        i = by_kind[WEIGHT, q]
        g = genes[i]
        at = table[g, GENE_NODE] * a + table[g, GENE_INPUT]
        weights_flat[at] = perturb_weight(weights_flat[at], sigma, u[i]) if sigma > 0.0 else 2.0 * u[i] - 1.0
    for q in range(n_kind[SWITCH]):
        g = genes[by_kind[SWITCH, q]]
        at = table[g, GENE_NODE] * a + table[g, GENE_INPUT]
        switches_flat[at] = not switches_flat[at]
    for q in range(n_kind[FUNCTION]):
        i = by_kind[FUNCTION, q]
        g = genes[i]
        if table[g, GENE_CHOICES] > 1:
            k = table[g, GENE_NODE]
            pick = int(u[i] * (table[g, GENE_CHOICES] - 1))
            functions[k] = pick + 1 if pick >= functions[k] else pick
    for q in range(n_kind[OUTPUT]):  # any node or program input but the current one
        i = by_kind[OUTPUT, q]
        g = genes[i]
        k = table[g, GENE_NODE]
        pick = int(u[i] * (table[g, GENE_CHOICES] - 1))
        outputs[k] = pick + 1 if pick >= outputs[k] else pick


@numba.njit(cache=True)
def normal_quantile(p):
    """The standard normal quantile of p in [0, 1) (Wichura's AS241, as Python's statistics; p = 0 read as 2**-54)."""
    if p <= 0.0:
        p = 2.0**-54
    q = p - 0.5
    if abs(q) <= 0.425:
        r = 0.180625 - q * q
        num = (
            (
                (
                    (
                        (
                            ((2.5090809287301226727e3 * r + 3.3430575583588128105e4) * r + 6.7265770927008700853e4) * r
                            + 4.5921953931549871457e4
                        )
                        * r
                        + 1.3731693765509461125e4
                    )
                    * r
                    + 1.9715909503065514427e3
                )
                * r
                + 1.3314166789178437745e2
            )
            * r
            + 3.3871328727963666080e0
        ) * q
        den = (
            (
                (
                    (
                        ((5.2264952788528545610e3 * r + 2.8729085735721942674e4) * r + 3.9307895800092710610e4) * r
                        + 2.1213794301586595867e4
                    )
                    * r
                    + 5.3941960214247511077e3
                )
                * r
                + 6.8718700749205790830e2
            )
            * r
            + 4.2313330701600911252e1
        ) * r + 1.0
        return num / den
    r = p if q <= 0.0 else 1.0 - p
    r = math.sqrt(-math.log(r))
    if r <= 5.0:
        r = r - 1.6
        num = (
            (
                (
                    (
                        ((7.7454501427834140764e-4 * r + 2.2723844989269184583e-2) * r + 2.4178072517745061177e-1) * r
                        + 1.2704582524523683826e0
                    )
                    * r
                    + 3.6478483247632046050e0
                )
                * r
                + 5.7694972214606914055e0
            )
            * r
            + 4.6303378461565452959e0
        ) * r + 1.4234371107496835773e0
        den = (
            (
                (
                    (
                        ((1.0507500716444168432e-9 * r + 5.4759380849953449460e-4) * r + 1.5198666563616457197e-2) * r
                        + 1.4810397642748007459e-1
                    )
                    * r
                    + 6.8976733498510000455e-1
                )
                * r
                + 1.6763848301838038494e0
            )
            * r
            + 2.0531916266377588219e0
        ) * r + 1.0
    else:
        r = r - 5.0
        num = (
            (
                (
                    (
                        ((2.0103343992922881327e-7 * r + 2.7115555687434875782e-5) * r + 1.2426609473880784386e-3) * r
                        + 2.6532189526576123093e-2
                    )
                    * r
                    + 2.9656057182850489123e-1
                )
                * r
                + 1.7848265399172913358e0
            )
            * r
            + 5.4637849111641143699e0
        ) * r + 6.6579046435011037772e0
        den = (
            (
                (
                    (
                        ((2.0442631033899397856e-15 * r + 1.4215117583164458887e-7) * r + 1.8463183175100546818e-5) * r
                        + 7.8686913114561329059e-4
                    )
                    * r
                    + 1.4875361290850614852e-2
                )
                * r
                + 1.3692988092273580531e-1
            )
            * r
            + 5.9983220655588793769e-1
        ) * r + 1.0
    x = num / den
    return -x if q < 0.0 else x


@numba.njit(cache=True)
def perturb_weight(w, sigma, u):
    """w + sigma * z clipped to [-1, 1], z the standard normal quantile of u."""
    return min(1.0, max(-1.0, w + sigma * normal_quantile(u)))


@numba.njit(cache=True)
def adapt_sigma(sigma, tau, u):
    """sigma * exp(tau * z) bounded to [SIGMA_MIN, SIGMA_MAX], z the standard normal quantile of u."""
    return min(SIGMA_MAX, max(SIGMA_MIN, sigma * math.exp(tau * normal_quantile(u))))


@numba.njit(cache=True)
def change_gene(conn, weights, switches, functions, outputs, table, g, u, n_in, sigma, recurrence=0.0):
    """Give gene g another legal value picked by u, as change_genes does; True if its value changed."""
    kind, k, c = table[g, GENE_KIND], table[g, GENE_NODE], table[g, GENE_INPUT]
    if kind == CONNECTION and recurrence > 0.0:
        old = conn[k, c]
        conn[k, c] = change_connection(
            old, u, table[g, GENE_CHOICES], table[g, GENE_FIRST], k, conn.shape[0], n_in, recurrence
        )
        return conn[k, c] != old
    if kind == CONNECTION:
        n_src = table[g, GENE_CHOICES]
        if n_src <= 1:
            return False
        first = table[g, GENE_FIRST]
        cur = conn[k, c]
        cur_idx = cur if cur < n_in else cur - first
        pick = int(u * (n_src - 1))
        pick += pick >= cur_idx
        conn[k, c] = pick if pick < n_in else first + pick
        return True
    if kind == WEIGHT:
        old = weights[k, c]
        weights[k, c] = perturb_weight(old, sigma, u) if sigma > 0.0 else 2.0 * u - 1.0
        return weights[k, c] != old
    if kind == SWITCH:
        switches[k, c] = not switches[k, c]
        return True
    if kind == FUNCTION:
        if table[g, GENE_CHOICES] <= 1:
            return False
        pick = int(u * (table[g, GENE_CHOICES] - 1))
        functions[k] = pick + 1 if pick >= functions[k] else pick
        return True
    pick = int(u * (table[g, GENE_CHOICES] - 1))
    outputs[k] = pick + 1 if pick >= outputs[k] else pick
    return True


@numba.njit(cache=True)
def active_genes(conn, switches, outputs, table, n_in, active, mask, recurrence=0.0):
    """Set mask[g] for the active genes (module docstring); ``active`` (n_nodes) is scratch."""
    if recurrence > 0.0:
        mark_active_recurrent(conn, switches, outputs, n_in, active)
    else:
        mark_active(conn, switches, outputs, n_in, active)
    for g in range(table.shape[0]):
        kind, k, c = table[g, GENE_KIND], table[g, GENE_NODE], table[g, GENE_INPUT]
        if kind == OUTPUT:
            mask[g] = True
        elif kind == SWITCH or kind == FUNCTION:
            mask[g] = active[k]
        else:
            mask[g] = active[k] and switches[k, c]


@numba.njit(cache=True)
def single_mutation(
    conn, weights, switches, functions, outputs, table, varying, mask, u, pos, n_in, sigma, recurrence=0.0
):
    """Single active mutation over the varying genes with uniforms from u[pos]; the next uniform's index, -1 if u ran out.

    mask: active_genes of the genome before mutation. Two uniforms per gene tried.
    """
    m = varying.shape[0]
    while pos + 2 <= u.shape[0]:
        g = varying[int(u[pos] * m)]
        changed = change_gene(
            conn, weights, switches, functions, outputs, table, g, u[pos + 1], n_in, sigma, recurrence
        )
        pos += 2
        if changed and mask[g]:
            return pos
    return -1


@numba.njit(cache=True)
def one_fifth_rule(rate, successes, window, rate_min):
    """Rechenberg's 1/5 success rule on the mutation rate: the rate after a window of generations.

    Success share above 1/5: rate / ONE_FIFTH_FACTOR; below: rate * ONE_FIFTH_FACTOR; exactly 1/5:
    unchanged; bounded to [rate_min, 1].
    """
    if 5 * successes > window:
        rate = rate / ONE_FIFTH_FACTOR
    elif 5 * successes < window:
        rate = rate * ONE_FIFTH_FACTOR
    return min(1.0, max(rate_min, rate))


def rate_floor(length: int) -> float:
    """The lowest adapted mutation rate: one gene of the genome's length."""
    return 1.0 / length
