"""The CGPANN genotype: a rows x cols grid of neurons, decoded to a :class:`Network`.

Node k (k = col * rows + row, numbered column by column) has id ``n_inputs + k``.
Each node has ``arity`` inputs, and per input three genes: a connection (a program
input or a node in one of the ``levels_back`` previous columns), a weight in
[-1, 1] and an on/off switch; plus one function gene, an index into the spec's
function set (default sigmoid and tanh; ``GenomeSpec.functions``). Output genes
point at any node or program input. Only nodes reachable from the outputs through
switched-on connections are active; decoding computes exactly those, in id order.

Genes, as mutation counts them (``GenomeSpec.length``): per node ``3 * arity + 1``
(arity connections, arity weights, arity switches, one function), then one gene per
output. Champion files use the documented JSON format ``cgpann-genome/1``
(see :meth:`Genome.to_json`).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from cgpann.functions import FUNCTION_NAMES
from cgpann.jsonio import write_json
from cgpann.network import Network
from cgpann.params import NETWORK_INPUT_NAMES
from cgpann.task import input_names_of, task_of_champion

FORMAT = "cgpann-genome/1"


class GenomeError(ValueError):
    """A genome (or champion file) that is malformed, of another format, or inconsistent."""


# --- Reading typed values from a JSON document: a value of the wrong JSON type is an error
# naming the field, never silently converted ("5" -> 5, true -> 1, 11.7 -> 11).
def _json_text(value: object) -> str:
    """A value as JSON spells it, with its JSON type: '"5" (a string)', 'true (a boolean)'."""
    kind = (
        "a boolean"
        if isinstance(value, bool)
        else "a string"
        if isinstance(value, str)
        else "null"
        if value is None
        else "a list"
        if isinstance(value, list)
        else "an object"
        if isinstance(value, dict)
        else "a number"
    )
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    text = text if len(text) <= 40 else text[:37] + "..."
    return text if kind in ("a number", "null") else f"{text} ({kind})"


def json_int(value: object, field: str, error: type[ValueError] = GenomeError) -> int:
    """``value`` as an int if it is a JSON integer (not a boolean, string or fraction); else raise naming field."""
    if isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_):
        if not -(2**63) <= int(value) < 2**63:
            raise error(f"{field} is out of range; got {_json_text(value)}")
        return int(value)
    raise error(f"{field} must be an integer; got {_json_text(value)}")


def json_real(value: object, field: str, error: type[ValueError] = GenomeError) -> float:
    """``value`` as a float if it is a JSON number (not a boolean or string); else raise naming field."""
    if isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_):
        try:
            return float(value)
        except OverflowError:
            raise error(f"{field} is out of range; got {_json_text(value)}") from None
    raise error(f"{field} must be a number; got {_json_text(value)}")


def json_list(
    value: object, field: str, length: int | None = None, length_name: str = "", error: type[ValueError] = GenomeError
) -> list:
    """``value`` if it is a JSON list (of ``length`` items when given); else raise naming field."""
    if not isinstance(value, list):
        raise error(f"{field} must be a list; got {_json_text(value)}")
    if length is not None and len(value) != length:
        raise error(f"{field} has {len(value)} entries, expected {length_name + ' = ' if length_name else ''}{length}")
    return value


@dataclass(frozen=True)
class GenomeSpec:
    """The shape of a CGPANN genotype: grid size, node arity, outputs and connectivity."""

    rows: int = 15
    cols: int = 15
    arity: int = 6
    outputs: int = 4
    levels_back: int | None = None  # None: unrestricted (any earlier column)
    n_inputs: int = len(NETWORK_INPUT_NAMES)
    functions: tuple[str, ...] = FUNCTION_NAMES  # the function set a function gene chooses from

    def __post_init__(self) -> None:
        for name in ("rows", "cols", "arity", "outputs", "n_inputs"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 1:
                raise GenomeError(f"{name} must be a positive integer; got {v!r}")
        fs = self.functions
        if isinstance(fs, str) or not isinstance(fs, tuple | list) or not fs:
            raise GenomeError(f"functions must be a non-empty list of names from {list(FUNCTION_NAMES)}; got {fs!r}")
        unknown = [f for f in fs if f not in FUNCTION_NAMES]
        if unknown or len(set(fs)) != len(fs):
            raise GenomeError(f"functions must be distinct names from {list(FUNCTION_NAMES)}; got {list(fs)}")
        object.__setattr__(self, "functions", tuple(fs))
        if self.levels_back is not None and (
            not isinstance(self.levels_back, int | np.integer) or self.levels_back < 1
        ):
            raise GenomeError(f"levels_back must be a positive integer or unrestricted; got {self.levels_back!r}")

    @property
    def n_nodes(self) -> int:
        """Number of neuron nodes in the grid."""
        return self.rows * self.cols

    @property
    def n_functions(self) -> int:
        """Number of functions a function gene chooses from."""
        return len(self.functions)

    @property
    def function_ids(self) -> np.ndarray:
        """The network function id (cgpann.functions) of each function gene value, as int64."""
        return np.array([FUNCTION_NAMES.index(f) for f in self.functions], dtype=np.int64)

    @property
    def genes_per_node(self) -> int:
        """Genes of one node: arity connections, weights and switches, plus a function."""
        return 3 * self.arity + 1

    @property
    def length(self) -> int:
        """Number of genes in the genotype (what a mutation rate is a share of)."""
        return self.n_nodes * self.genes_per_node + self.outputs

    @property
    def effective_levels_back(self) -> int:
        """Levels-back as a number of columns (cols when unrestricted)."""
        return self.cols if self.levels_back is None else min(self.levels_back, self.cols)

    def node_column(self, k: np.ndarray | int) -> np.ndarray | int:
        """Column of node index k (0-based, column by column)."""
        return k // self.rows

    def first_source_node(self, col: np.ndarray | int) -> np.ndarray | int:
        """Node index of the first node a node in column ``col`` may read."""
        return np.maximum(0, col - self.effective_levels_back) * self.rows

    def n_sources(self, col: np.ndarray | int) -> np.ndarray | int:
        """Number of legal connection values for a node in column ``col``."""
        return self.n_inputs + col * self.rows - self.first_source_node(col)

    def source_id(self, col: np.ndarray | int, index: np.ndarray | int) -> np.ndarray | int:
        """Map a legal-source index in [0, n_sources(col)) to a node or input id."""
        node_id = self.n_inputs + self.first_source_node(col) + (index - self.n_inputs)
        return np.where(index < self.n_inputs, index, node_id)


@dataclass(eq=False)
class Genome:
    """One CGPANN genotype; ``meta`` carries what a champion file records beside the genes."""

    spec: GenomeSpec
    connections: np.ndarray  # (n_nodes, arity) int64 node/input ids
    weights: np.ndarray  # (n_nodes, arity) float64 in [-1, 1]
    switches: np.ndarray  # (n_nodes, arity) bool
    functions: np.ndarray  # (n_nodes,) int64 function ids
    outputs: np.ndarray  # (outputs,) int64 node/input ids
    meta: dict = field(default_factory=dict)

    @classmethod
    def random(cls, spec: GenomeSpec, rng: np.random.Generator) -> Genome:
        """A genome with every gene drawn uniformly from its legal values (``spec.length`` uniforms of rng)."""
        return cls.from_uniforms(spec, rng.random(spec.length))

    @classmethod
    def from_uniforms(cls, spec: GenomeSpec, u: np.ndarray) -> Genome:
        """The genome whose gene i is drawn from its legal values by u[i] in [0, 1), in gene order.

        Gene order as mutation counts it (node by node: connections, weights, switches,
        function; then the outputs). Connection: source index floor(u * n_sources);
        weight 2u - 1; switch on if u < 0.5; function floor(u * n_functions); output
        floor(u * (n_inputs + n_nodes)). The compiled loop draws genes the same way.
        """
        n, a = spec.n_nodes, spec.arity
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (spec.length,):
            raise GenomeError(f"from_uniforms needs {spec.length} uniforms; got shape {u.shape}")
        per_node = u[: n * spec.genes_per_node].reshape(n, spec.genes_per_node)
        cols = np.repeat(spec.node_column(np.arange(n)), a).reshape(n, a)
        idx = np.floor(per_node[:, :a] * spec.n_sources(cols)).astype(np.int64)
        return cls(
            spec=spec,
            connections=spec.source_id(cols, idx).astype(np.int64),
            weights=2.0 * per_node[:, a : 2 * a] - 1.0,
            switches=per_node[:, 2 * a : 3 * a] < 0.5,
            functions=np.floor(per_node[:, 3 * a] * spec.n_functions).astype(np.int64),
            outputs=np.floor(u[n * spec.genes_per_node :] * (spec.n_inputs + n)).astype(np.int64),
        )

    def copy(self) -> Genome:
        """A deep copy (meta copied shallowly)."""
        return Genome(
            self.spec,
            self.connections.copy(),
            self.weights.copy(),
            self.switches.copy(),
            self.functions.copy(),
            self.outputs.copy(),
            dict(self.meta),
        )

    def active_nodes(self) -> np.ndarray:
        """Indices (0-based, not ids) of the nodes reachable from the outputs, ascending."""
        return np.flatnonzero(_active_mask(self.connections, self.switches, self.outputs, self.spec.n_inputs))

    def network(self) -> Network:
        """Decode to the network of active neurons, in evaluation order."""
        n_in = self.spec.n_inputs
        fns, fan_in, sources, weights, outs = _compile(
            self.connections, self.switches, self.weights, self.functions, self.outputs, n_in, self.spec.function_ids
        )
        return Network(n_in, fns, fan_in, sources, weights, outs, check=False)

    def validate(self) -> None:
        """Raise GenomeError naming the first gene that breaks the spec's rules."""
        s = self.spec
        n, a = s.n_nodes, s.arity
        for name, arr, shape in (
            ("connections", self.connections, (n, a)),
            ("weights", self.weights, (n, a)),
            ("switches", self.switches, (n, a)),
            ("functions", self.functions, (n,)),
            ("outputs", self.outputs, (s.outputs,)),
        ):
            if np.shape(arr) != shape:
                raise GenomeError(f"{name} has shape {np.shape(arr)}, expected {shape}")
        cols = s.node_column(np.arange(n))[:, None]
        lo = s.n_inputs + s.first_source_node(cols)
        hi = s.n_inputs + cols * s.rows  # exclusive: the node's own column
        conn = self.connections
        bad = (conn < 0) | ((conn >= s.n_inputs) & ((conn < lo) | (conn >= hi)))
        if bad.any():
            k, c = (int(v) for v in np.argwhere(bad)[0])
            v = int(conn[k, c])
            if v < 0:
                why = f"not an id (inputs are 0..{s.n_inputs - 1}, nodes {s.n_inputs} and up)"
            elif v >= hi[k, 0]:
                why = "a later node or its own column"
            else:
                why = f"outside levels-back (levels_back = {s.levels_back})"
            raise GenomeError(f"node {s.n_inputs + k} input {c} connects to {v}: {why}")
        if not np.all(np.isfinite(self.weights)) or np.any(np.abs(self.weights) > 1.0):
            k, c = (int(v) for v in np.argwhere(~(np.abs(self.weights) <= 1.0))[0])
            raise GenomeError(f"node {s.n_inputs + k} weight {c} is {float(self.weights[k, c])!r}, outside [-1, 1]")
        if np.any((self.functions < 0) | (self.functions >= s.n_functions)):
            k = int(np.argmax((self.functions < 0) | (self.functions >= s.n_functions)))
            raise GenomeError(
                f"node {s.n_inputs + k} function gene {int(self.functions[k])} is outside [0, {s.n_functions})"
            )
        if np.any((self.outputs < 0) | (self.outputs >= s.n_inputs + n)):
            i = int(np.argmax((self.outputs < 0) | (self.outputs >= s.n_inputs + n)))
            raise GenomeError(f"output {i} points to {int(self.outputs[i])}, outside the ids [0, {s.n_inputs + n})")

    def to_json(self) -> dict:
        """The genome in the ``cgpann-genome/1`` interchange format (with ``meta`` merged in).

        A reader evaluates it without our code: node k has id n_inputs + k, column by
        column; node value = f(sum of weight * value(input) over inputs with switch 1),
        f named in ``function`` ("sigmoid": 1/(1+exp(-z)), "tanh"); ids below n_inputs
        are program inputs in ``input_names`` order (state values as the recorded ``task``
        gives them: raw, or scaled, plus a constant bias input on some tasks); the controller
        output u is the mean of the ``outputs`` values; ``decision`` says how the task turns u
        into a force (the paper: +10 N if u >= 0 else -10 N).
        """
        s = self.spec
        nodes = [
            {
                "function": s.functions[int(self.functions[k])],
                "inputs": [int(v) for v in self.connections[k]],
                "weights": [float(v) for v in self.weights[k]],
                "switches": [int(v) for v in self.switches[k]],
            }
            for k in range(s.n_nodes)
        ]
        doc = {
            "format": FORMAT,
            "n_inputs": s.n_inputs,
            "input_names": input_names_of(self.meta, s.n_inputs),
            "rows": s.rows,
            "cols": s.cols,
            "arity": s.arity,
            "levels_back": s.levels_back,
            "functions": list(s.functions),
            "decision": f"u = mean(outputs); {task_of_champion(self.meta).decision_rule()}",
            "nodes": nodes,
            "outputs": [int(v) for v in self.outputs],
        }
        doc.update({k: v for k, v in self.meta.items() if k not in doc})
        return doc

    def save(self, path: str | Path) -> None:
        """Write the champion file atomically (temporary file, then rename)."""
        write_json(path, self.to_json())

    @classmethod
    def from_json(cls, doc: dict, source: str = "genome") -> Genome:
        """Read a ``cgpann-genome/1`` document; raise GenomeError naming what is wrong."""
        if not isinstance(doc, dict):
            raise GenomeError(f"{source}: expected a JSON object, got {type(doc).__name__}")
        if doc.get("format") != FORMAT:
            raise GenomeError(f"{source}: format is {doc.get('format')!r}, expected {FORMAT!r}")
        required = ("n_inputs", "rows", "cols", "arity", "levels_back", "functions", "nodes", "outputs")
        missing = [k for k in required if k not in doc]
        if missing:
            raise GenomeError(f"{source}: missing keys {missing}")
        try:
            genome = cls._from_doc(doc, required)
            genome.validate()
        except GenomeError as err:
            raise GenomeError(f"{source}: {err}") from None
        return genome

    @classmethod
    def _from_doc(cls, doc: dict, required: tuple) -> Genome:
        fnames = json_list(doc["functions"], "functions")
        unknown = [f for f in fnames if not isinstance(f, str) or f not in FUNCTION_NAMES]
        if unknown:
            raise GenomeError(f"unknown node functions {unknown}; known {list(FUNCTION_NAMES)}")
        if not fnames or len(set(fnames)) != len(fnames):
            raise GenomeError(f"functions must list distinct node functions; got {fnames}")
        lb = doc["levels_back"]
        spec = GenomeSpec(
            rows=json_int(doc["rows"], "rows"),
            cols=json_int(doc["cols"], "cols"),
            arity=json_int(doc["arity"], "arity"),
            n_inputs=json_int(doc["n_inputs"], "n_inputs"),
            outputs=len(json_list(doc["outputs"], "outputs")),
            levels_back=None if lb is None else json_int(lb, "levels_back (an integer or null)"),
            functions=tuple(fnames),
        )
        nodes = json_list(doc["nodes"], "nodes")
        if len(nodes) != spec.n_nodes:
            raise GenomeError(f"{len(nodes)} nodes, expected rows x cols = {spec.n_nodes}")
        n, a = spec.n_nodes, spec.arity
        conn, weights = np.empty((n, a), dtype=np.int64), np.empty((n, a))
        switches, functions = np.empty((n, a), dtype=bool), np.empty(n, dtype=np.int64)
        for k, node in enumerate(nodes):
            tag = f"node {spec.n_inputs + k}"
            if not isinstance(node, dict):
                raise GenomeError(f"{tag} must be an object; got {_json_text(node)}")
            for key in ("function", "inputs", "weights", "switches"):
                if key not in node:
                    raise GenomeError(f"{tag} lacks {key!r}")
            if not isinstance(node["function"], str) or node["function"] not in fnames:
                raise GenomeError(f"{tag} function {_json_text(node['function'])} is not listed in functions")
            functions[k] = fnames.index(node["function"])
            ins, ws, sws = (
                json_list(node[key], f"{tag} {key}", a, "arity") for key in ("inputs", "weights", "switches")
            )
            for c in range(a):
                conn[k, c] = json_int(ins[c], f"{tag} inputs[{c}] (a node or input id)")
                weights[k, c] = json_real(ws[c], f"{tag} weights[{c}]")
                if sws[c] not in (0, 1) or isinstance(sws[c], float):
                    raise GenomeError(f"{tag} switches[{c}] must be 0 or 1; got {_json_text(sws[c])}")
                switches[k, c] = bool(sws[c])
        outputs = np.array(
            [json_int(v, f"outputs[{i}] (a node or input id)") for i, v in enumerate(doc["outputs"])], dtype=np.int64
        )
        meta = {k: v for k, v in doc.items() if k not in (*required, "format", "input_names", "decision")}
        try:
            task_of_champion(meta)  # the recorded task (or the legacy fields it is read from) must be valid
        except ValueError as err:
            raise GenomeError(str(err)) from None
        return cls(spec, conn, weights, switches, functions, outputs, meta)

    @classmethod
    def load(cls, path: str | Path) -> Genome:
        """Read a champion file; raise GenomeError for a missing, corrupt or inconsistent one."""
        path = Path(path)
        try:
            text = path.read_text()
        except UnicodeDecodeError as err:
            raise GenomeError(
                f"{path}: not a text file (byte {err.start} is not UTF-8), so not a genome file"
            ) from None
        except OSError as err:
            raise GenomeError(f"cannot read genome file {path}: {err.strerror}") from None
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as err:
            raise GenomeError(f"{path}: not valid JSON ({err})") from None
        return cls.from_json(doc, source=str(path))


@numba.njit(cache=True)
def mark_active(connections, switches, outputs, n_in, active):
    """Set active[k] for the nodes reachable from the outputs; one backward sweep, since sources precede nodes."""
    n, a = connections.shape
    active[:] = False
    for o in outputs:
        if o >= n_in:
            active[o - n_in] = True
    for k in range(n - 1, -1, -1):
        if active[k]:
            for c in range(a):  # no branch on the switch (unpredictable): a program input marks node 0 with False
                src = connections[k, c]
                at = src - n_in if src >= n_in else 0
                active[at] = active[at] or (switches[k, c] and src >= n_in)


@numba.njit(cache=True)
def _active_mask(connections, switches, outputs, n_in):
    """Nodes reachable from the outputs, as a new boolean array."""
    active = np.zeros(connections.shape[0], dtype=np.bool_)
    mark_active(connections, switches, outputs, n_in, active)
    return active


@numba.njit(cache=True)
def decode(connections, switches, weights, functions, outputs, n_in, fids, active, slot, fns, fan, src, wts, outs):
    """Write the Network arrays of the active nodes into fns, fan, src, wts, outs; return their number.

    ``fids`` maps a function gene value to its network function id (GenomeSpec.function_ids).
    ``active`` (n_nodes) and ``slot`` (n_inputs + n_nodes) are scratch; the network
    arrays need room for every node. Switched-off inputs are dropped.
    """
    n, a = connections.shape
    mark_active(connections, switches, outputs, n_in, active)
    m = 0
    for i in range(n_in):
        slot[i] = i
    for k in range(n):
        slot[n_in + k] = n_in + m if active[k] else -1
        m += active[k]
    j = 0
    for k in range(n):
        if active[k]:
            fns[j] = fids[functions[k]]
            f = 0
            for c in range(a):  # written always, kept if switched on (the tail is cleared below)
                src[j, f] = slot[connections[k, c]]
                wts[j, f] = weights[k, c]
                f += switches[k, c]
            for c in range(f, a):
                src[j, c] = 0
                wts[j, c] = 0.0
            fan[j] = f
            j += 1
    for i in range(outputs.shape[0]):
        outs[i] = slot[outputs[i]]
    return m


@numba.njit(cache=True)
def _compile(connections, switches, weights, functions, outputs, n_in, fids):
    """Arrays of the Network of active nodes (switched-off inputs dropped)."""
    n, a = connections.shape
    fns = np.empty(n, dtype=np.int64)
    fan = np.zeros(n, dtype=np.int64)
    src = np.zeros((n, a), dtype=np.int64)
    wts = np.zeros((n, a), dtype=np.float64)
    outs = np.empty(len(outputs), dtype=np.int64)
    active = np.empty(n, dtype=np.bool_)
    slot = np.empty(n_in + n, dtype=np.int64)
    m = decode(connections, switches, weights, functions, outputs, n_in, fids, active, slot, fns, fan, src, wts, outs)
    return fns[:m].copy(), fan[:m].copy(), src[:m].copy(), wts[:m].copy(), outs


# Columns of gene_table(spec): what gene g is and where it lives.
GENE_KIND, GENE_NODE, GENE_INPUT, GENE_FIRST, GENE_CHOICES = range(5)
CONNECTION, WEIGHT, SWITCH, FUNCTION, OUTPUT = range(5)


@functools.lru_cache(maxsize=64)
def gene_table(spec: GenomeSpec) -> np.ndarray:
    """(length, 5) int64, one row per gene in gene order: kind, node (or output) index, input index,
    the id offset of its first legal source node, and its number of legal values (connections and outputs).

    Precomputed so the compiled draw and mutation of a gene need no division.
    """
    n, a, per = spec.n_nodes, spec.arity, spec.genes_per_node
    t = np.zeros((spec.length, 5), dtype=np.int64)
    k = np.repeat(np.arange(n), per)
    pos = np.tile(np.arange(per), n)
    kind = np.select([pos < a, pos < 2 * a, pos < 3 * a], [CONNECTION, WEIGHT, SWITCH], FUNCTION)
    col = spec.node_column(k)
    t[: n * per, GENE_KIND] = kind
    t[: n * per, GENE_NODE] = k
    t[: n * per, GENE_INPUT] = np.where(kind == FUNCTION, 0, pos % a)
    t[: n * per, GENE_FIRST] = spec.first_source_node(col)
    t[: n * per, GENE_CHOICES] = np.where(
        kind == CONNECTION, spec.n_sources(col), np.where(kind == FUNCTION, spec.n_functions, 2)
    )
    t[n * per :, GENE_KIND] = OUTPUT
    t[n * per :, GENE_NODE] = np.arange(spec.outputs)
    t[n * per :, GENE_CHOICES] = spec.n_inputs + n
    t.setflags(write=False)
    return t


@numba.njit(cache=True)
def draw_genes(conn, weights, switches, functions, outputs, table, genes, u, n_in):
    """Set each gene genes[i] to the value u[i] in [0, 1) picks uniformly among its legal ones (as from_uniforms)."""
    for i in range(genes.shape[0]):
        g = genes[i]
        kind, k, c = table[g, GENE_KIND], table[g, GENE_NODE], table[g, GENE_INPUT]
        if kind == CONNECTION:
            idx = int(u[i] * table[g, GENE_CHOICES])
            conn[k, c] = idx if idx < n_in else table[g, GENE_FIRST] + idx
        elif kind == WEIGHT:
            weights[k, c] = 2.0 * u[i] - 1.0
        elif kind == SWITCH:
            switches[k, c] = u[i] < 0.5
        elif kind == FUNCTION:
            functions[k] = int(u[i] * table[g, GENE_CHOICES])
        else:
            outputs[k] = int(u[i] * table[g, GENE_CHOICES])
