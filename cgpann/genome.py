"""The CGPANN genotype: a rows x cols grid of neurons, decoded to a :class:`Network`.

Node k (k = col * rows + row, numbered column by column) has id ``n_inputs + k``.
Each node has ``arity`` inputs, and per input three genes: a connection (a program
input or a node in one of the ``levels_back`` previous columns), a weight in
[-1, 1] and an on/off switch; plus one function gene, an index into the spec's
function set (default sigmoid and tanh; ``GenomeSpec.functions``). The network's weight of
a connection is its weight gene times the spec's ``weight_range`` R (default 1), so the
network's weights span [-R, R] while every gene operation (drawing, mutating, CMA-ES
tuning) stays in [-1, 1]. Output genes
point at any node or program input. Only nodes reachable from the outputs through
switched-on connections are active; decoding computes exactly those, in id order.

Genes, as mutation counts them (``GenomeSpec.length``): per node ``3 * arity + 1``
(arity connections, arity weights, arity switches, one function), then one gene per
output. Champion files use the documented JSON format ``cgpann-genome/1``
(see :meth:`Genome.to_json`).

Recurrence, two forms (both off by default; a genome without them is exactly as before):

- Node-level (``recurrence`` p; Turner and Miller's recurrent CGP, CGP-Library's
  ``recurrentConnectionProbability``): a connection gene may also point at a node at or
  after its own node (itself included), read with that node's value at the previous
  decision. A connection gene drawn (a new genome, or a mutation) is recurrent with
  probability p, else drawn as without recurrence. One uniform u per gene, as without it:
  u < p draws the recurrent source floor((u / p) * (n_nodes - k)) among nodes k..n-1 (node
  k's own index k); else v = (u - p) / (1 - p) draws as before (at p = 0, v = u: the same
  genes from the same uniforms). A mutated connection keeps the class u picks and changes
  within it (another value of the class, kept if the class holds only its value).
- Output feedback (``feedback``; Khan, Khan and Miller's RCGPANN, 2010): the genome has
  ``outputs`` extra inputs after the program inputs, ids ``n_inputs .. n_inputs + outputs - 1``
  (nodes start at ``n_genome_inputs``); feedback input i holds output gene i's value at the
  previous decision (0 at an episode start).

Decoding a recurrent genome: the active nodes are the ones reachable from the outputs
through switched-on connections, recurrent ones included; they are computed in node order;
a source at or after the reading node becomes that node's previous-value slot in the
:class:`Network` (``n_inputs + K + j``, K network nodes). Feedback input i becomes the
previous-value slot of the node output i points at. An output gene that points at an
input has no node whose previous value it is: the decoder appends a pass-through node
(identity, weight 1, reading that input), after the active nodes, for each such input
whose feedback is read (program inputs ascending, then feedback inputs ascending); an
output gene that points at a feedback input reads it through such a node too (a
network output must be a value of this decision).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from cgpann.functions import FUNCTION_NAMES, NEAT_IDENTITY
from cgpann.jsonio import write_json
from cgpann.network import Network
from cgpann.params import NETWORK_INPUT_NAMES
from cgpann.task import input_names_of, task_of_champion

FORMAT = "cgpann-genome/1"


WEIGHT_RANGE_MAX = 1000.0  # the largest weight range a spec takes (a network weight beyond is a typo, not a setting)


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
    recurrence: float = 0.0  # node-level recurrence: probability p that a drawn connection points at/after its node
    feedback: bool = False  # output feedback: the outputs at the previous decision are extra inputs
    weight_range: float = 1.0  # R: a connection's network weight is R times its weight gene (weights in [-R, R])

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
        p = self.recurrence
        if isinstance(p, bool | np.bool_) or not isinstance(p, int | float | np.integer | np.floating):
            raise GenomeError(f"recurrence (--recurrence) must be a probability in [0, 1]; got {p!r}")
        if not 0.0 <= float(p) <= 1.0:  # NaN fails too
            raise GenomeError(f"recurrence (--recurrence) must be a probability in [0, 1]; got {p!r}")
        object.__setattr__(self, "recurrence", float(p))
        if not isinstance(self.feedback, bool | np.bool_):
            raise GenomeError(f"feedback (--output-feedback) must be true or false; got {self.feedback!r}")
        object.__setattr__(self, "feedback", bool(self.feedback))
        r = self.weight_range
        if isinstance(r, bool | np.bool_) or not isinstance(r, int | float | np.integer | np.floating):
            raise GenomeError(f"weight_range (--weight-range) must be a number in (0, {WEIGHT_RANGE_MAX:g}]; got {r!r}")
        if not 0.0 < float(r) <= WEIGHT_RANGE_MAX:  # NaN fails too
            raise GenomeError(f"weight_range (--weight-range) must be a number in (0, {WEIGHT_RANGE_MAX:g}]; got {r!r}")
        object.__setattr__(self, "weight_range", float(r))

    @property
    def n_genome_inputs(self) -> int:
        """Ids below this are inputs: the program inputs, then (output feedback) one per output gene."""
        return self.n_inputs + (self.outputs if self.feedback else 0)

    @property
    def n_feedback(self) -> int:
        """Feedback inputs: one per output gene under output feedback, else 0."""
        return self.outputs if self.feedback else 0

    @property
    def recurrent(self) -> bool:
        """True when a decoded network may read previous-decision values (either form of recurrence)."""
        return self.recurrence > 0.0 or self.feedback

    @property
    def n_network_nodes(self) -> int:
        """Room a decoded network needs: every node, plus the pass-through nodes output feedback may add."""
        return self.n_nodes + (self.n_genome_inputs if self.feedback else 0)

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
        """Node index of the first node a node in column ``col`` may read (feedforward)."""
        return np.maximum(0, col - self.effective_levels_back) * self.rows

    def n_sources(self, col: np.ndarray | int) -> np.ndarray | int:
        """Number of legal feedforward connection values for a node in column ``col`` (inputs and earlier nodes)."""
        return self.n_genome_inputs + col * self.rows - self.first_source_node(col)

    def source_id(self, col: np.ndarray | int, index: np.ndarray | int) -> np.ndarray | int:
        """Map a legal-source index in [0, n_sources(col)) to a node or input id."""
        n_in = self.n_genome_inputs
        node_id = n_in + self.first_source_node(col) + (index - n_in)
        return np.where(index < n_in, index, node_id)


@dataclass(eq=False)
class Genome:
    """One CGPANN genotype; ``meta`` carries what a champion file records beside the genes."""

    spec: GenomeSpec
    connections: np.ndarray  # (n_nodes, arity) int64 node/input ids
    weights: np.ndarray  # (n_nodes, arity) float64 in [-1, 1]: weight genes (network weight: spec.weight_range x gene)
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
        floor(u * (n_genome_inputs + n_nodes)). With recurrence p > 0 a connection is
        recurrent when u < p (module docstring). The compiled loop draws genes the same way.
        """
        n, a = spec.n_nodes, spec.arity
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (spec.length,):
            raise GenomeError(f"from_uniforms needs {spec.length} uniforms; got shape {u.shape}")
        per_node = u[: n * spec.genes_per_node].reshape(n, spec.genes_per_node)
        cols = np.repeat(spec.node_column(np.arange(n)), a).reshape(n, a)
        uc = per_node[:, :a]
        p = spec.recurrence
        if p > 0.0:
            n_src = spec.n_sources(cols)
            forward = np.minimum(np.floor((uc - p) / (1.0 - p) * n_src) if p < 1.0 else 0.0 * uc, n_src - 1)
            connections = spec.source_id(cols, forward.astype(np.int64))
            own = np.repeat(np.arange(n), a).reshape(n, a)
            back = np.minimum(np.floor(uc / p * (n - own)), n - own - 1).astype(np.int64)
            connections = np.where(uc < p, spec.n_genome_inputs + own + back, connections)
        else:
            connections = spec.source_id(cols, np.floor(uc * spec.n_sources(cols)).astype(np.int64))
        return cls(
            spec=spec,
            connections=connections.astype(np.int64),
            weights=2.0 * per_node[:, a : 2 * a] - 1.0,
            switches=per_node[:, 2 * a : 3 * a] < 0.5,
            functions=np.floor(per_node[:, 3 * a] * spec.n_functions).astype(np.int64),
            outputs=np.floor(u[n * spec.genes_per_node :] * (spec.n_genome_inputs + n)).astype(np.int64),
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
        """Indices (0-based, not ids) of the nodes reachable from the outputs (recurrent links too), ascending."""
        s = self.spec
        return np.flatnonzero(
            _active_mask(self.connections, self.switches, self.outputs, s.n_genome_inputs, s.recurrence)
        )

    def network(self) -> Network:
        """Decode to the network of active neurons, in evaluation order (module docstring for recurrent genomes)."""
        s = self.spec
        fns, fan_in, sources, weights, outs = _compile(
            self.connections,
            self.switches,
            self.weights,
            self.functions,
            self.outputs,
            s.n_inputs,
            s.function_ids,
            s.n_feedback,
            s.recurrence,
            s.weight_range,
        )
        return Network(s.n_inputs, fns, fan_in, sources, weights, outs, check=False)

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
        n_in = s.n_genome_inputs
        cols = s.node_column(np.arange(n))[:, None]
        lo = n_in + s.first_source_node(cols)
        hi = n_in + cols * s.rows  # exclusive: the node's own column
        conn = self.connections
        bad = (conn < 0) | ((conn >= n_in) & ((conn < lo) | (conn >= hi)))
        if s.recurrence > 0.0:  # a node at or after the node itself (read with its previous value)
            bad &= ~((conn >= n_in + np.arange(n)[:, None]) & (conn < n_in + n))
        if bad.any():
            k, c = (int(v) for v in np.argwhere(bad)[0])
            v = int(conn[k, c])
            if v < 0:
                why = f"not an id (inputs are 0..{n_in - 1}, nodes {n_in} and up)"
            elif s.recurrence > 0.0 and v >= n_in + n:
                why = f"not an id (nodes are {n_in}..{n_in + n - 1})"
            elif v >= hi[k, 0]:
                why = (
                    "a node of its own column before it"
                    if s.recurrence > 0.0
                    else "a later node or its own column (recurrence is 0)"
                )
            else:
                why = f"outside levels-back (levels_back = {s.levels_back})"
            raise GenomeError(f"node {n_in + k} input {c} connects to {v}: {why}")
        if not np.all(np.isfinite(self.weights)) or np.any(np.abs(self.weights) > 1.0):
            k, c = (int(v) for v in np.argwhere(~(np.abs(self.weights) <= 1.0))[0])
            raise GenomeError(f"node {n_in + k} weight {c} is {float(self.weights[k, c])!r}, outside [-1, 1]")
        if np.any((self.functions < 0) | (self.functions >= s.n_functions)):
            k = int(np.argmax((self.functions < 0) | (self.functions >= s.n_functions)))
            raise GenomeError(f"node {n_in + k} function gene {int(self.functions[k])} is outside [0, {s.n_functions})")
        if np.any((self.outputs < 0) | (self.outputs >= n_in + n)):
            i = int(np.argmax((self.outputs < 0) | (self.outputs >= n_in + n)))
            raise GenomeError(f"output {i} points to {int(self.outputs[i])}, outside the ids [0, {n_in + n})")

    def to_json(self) -> dict:
        """The genome in the ``cgpann-genome/1`` interchange format (with ``meta`` merged in).

        A reader evaluates it without our code: node k has id n_inputs + k, column by
        column; node value = f(sum of R * weight * value(input) over inputs with switch 1),
        R the document's ``weight_range`` (absent: 1, as every file before it),
        f named in ``function`` ("sigmoid": 1/(1+exp(-z)), "tanh"); ids below n_inputs
        are program inputs in ``input_names`` order (state values as the recorded ``task``
        gives them: raw, or scaled, plus a constant bias input on some tasks); the controller
        output u is the mean of the ``outputs`` values; ``decision`` says how the task turns u
        into a force (the paper: +10 N if u >= 0 else -10 N).

        Recurrent genomes carry two more keys (absent: 0 and false, as every file before them):
        ``recurrence`` p > 0: an input id of a node at or after the node itself (``n_inputs + k``
        and up for node k) reads that node's value at the previous decision; ``output_feedback``
        true: ids ``n_inputs .. n_inputs + len(outputs) - 1`` hold the outputs' values at the
        previous decision (in ``outputs`` order) and node k has id ``n_inputs + len(outputs) + k``.
        Every previous value is 0 at an episode's first decision.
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
        if s.recurrence > 0.0:
            doc["recurrence"] = s.recurrence
        if s.feedback:
            doc["output_feedback"] = True
        if s.weight_range != 1.0:
            doc["weight_range"] = s.weight_range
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
        feedback = doc.get("output_feedback", False)
        if not isinstance(feedback, bool):
            raise GenomeError(f"output_feedback must be true or false; got {_json_text(feedback)}")
        spec = GenomeSpec(
            rows=json_int(doc["rows"], "rows"),
            cols=json_int(doc["cols"], "cols"),
            arity=json_int(doc["arity"], "arity"),
            n_inputs=json_int(doc["n_inputs"], "n_inputs"),
            outputs=len(json_list(doc["outputs"], "outputs")),
            levels_back=None if lb is None else json_int(lb, "levels_back (an integer or null)"),
            functions=tuple(fnames),
            recurrence=json_real(doc.get("recurrence", 0.0), "recurrence (a probability in [0, 1])"),
            feedback=feedback,
            weight_range=json_real(doc.get("weight_range", 1.0), "weight_range (a number in (0, 1000])"),
        )
        nodes = json_list(doc["nodes"], "nodes")
        if len(nodes) != spec.n_nodes:
            raise GenomeError(f"{len(nodes)} nodes, expected rows x cols = {spec.n_nodes}")
        n, a = spec.n_nodes, spec.arity
        conn, weights = np.empty((n, a), dtype=np.int64), np.empty((n, a))
        switches, functions = np.empty((n, a), dtype=bool), np.empty(n, dtype=np.int64)
        for k, node in enumerate(nodes):
            tag = f"node {spec.n_genome_inputs + k}"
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
        meta = {
            k: v
            for k, v in doc.items()
            if k
            not in (*required, "format", "input_names", "decision", "recurrence", "output_feedback", "weight_range")
        }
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
def mark_active_recurrent(connections, switches, outputs, n_in, active):
    """mark_active for genomes whose connections may point at or after their node: sweeps until nothing changes.

    A sweep runs backward (an earlier node marked by a later one is reached in the same sweep);
    a node marked by an earlier one (a recurrent link) needs the next sweep.
    """
    n, a = connections.shape
    active[:] = False
    for o in outputs:
        if o >= n_in:
            active[o - n_in] = True
    again = True
    while again:
        again = False
        for k in range(n - 1, -1, -1):
            if active[k]:
                for c in range(a):
                    src = connections[k, c]
                    if switches[k, c] and src >= n_in and not active[src - n_in]:
                        active[src - n_in] = True
                        again = again or src - n_in > k


@numba.njit(cache=True)
def _active_mask(connections, switches, outputs, n_in, recurrence=0.0):
    """Nodes reachable from the outputs, as a new boolean array (recurrence > 0: recurrent links followed)."""
    active = np.zeros(connections.shape[0], dtype=np.bool_)
    if recurrence > 0.0:
        mark_active_recurrent(connections, switches, outputs, n_in, active)
    else:
        mark_active(connections, switches, outputs, n_in, active)
    return active


@numba.njit(cache=True)
def decode(
    connections, switches, weights, functions, outputs, n_in, fids, active, slot, fns, fan, src, wts, outs, scale=1.0
):
    """Write the Network arrays of the active nodes into fns, fan, src, wts, outs; return their number.

    A network weight is ``scale`` (GenomeSpec.weight_range) times its weight gene.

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
                wts[j, f] = scale * weights[k, c]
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
def _feedback_slot(outputs, f, n_gin, n, pos, base):
    """The buffer slot of output gene f's value at the previous decision (``base``: the first previous-value slot)."""
    t = outputs[f]
    if t >= n_gin:  # a node: its previous value
        return base + pos[t - n_gin]
    return base + pos[n + t]  # an input: its pass-through node's previous value


@numba.njit(cache=True)
def decode_recurrent(
    connections,
    switches,
    weights,
    functions,
    outputs,
    n_in,
    n_fb,
    recurrence,
    fids,
    active,
    slot,
    fns,
    fan,
    src,
    wts,
    outs,
    scale=1.0,
):
    """decode for a genome with node-level recurrence and/or output feedback (module docstring); returns the nodes.

    A network weight is ``scale`` (GenomeSpec.weight_range) times its weight gene; a pass-through node's is 1.

    ``n_in`` program inputs, ``n_fb`` feedback inputs (ids n_in .. n_in + n_fb - 1), nodes from
    n_gin = n_in + n_fb. ``slot`` is scratch of :func:`decoder_scratch` entries: slot[q] the network
    position of node q (-1: inactive), slot[n + i] that of input i's pass-through node (-1: none),
    slot[n + n_gin + f] 1 when feedback input f is read. The network arrays need room for
    n_nodes + n_gin nodes (``GenomeSpec.n_network_nodes``).
    """
    n, a = connections.shape
    n_gin = n_in + n_fb
    if recurrence > 0.0:
        mark_active_recurrent(connections, switches, outputs, n_gin, active)
    else:
        mark_active(connections, switches, outputs, n_gin, active)
    pos, through, used = slot, n, n + n_gin
    m = 0
    for q in range(n):
        pos[q] = m if active[q] else -1
        m += active[q]
    for i in range(n_gin + n_fb):  # no pass-through node yet; no feedback input read yet
        slot[through + i] = -1 if i < n_gin else 0
    for q in range(n):
        if active[q]:
            for c in range(a):
                t = connections[q, c]
                if switches[q, c] and n_in <= t < n_gin:
                    slot[used + t - n_in] = 1
    for o in range(outputs.shape[0]):
        t = outputs[o]
        if n_in <= t < n_gin:  # an output gene that points at a feedback input reads it through a pass-through node
            slot[used + t - n_in] = 1
            pos[through + t] = 0
    for f in range(n_fb):
        if slot[used + f] == 1 and outputs[f] < n_gin:  # read feedback of an output gene pointing at an input
            pos[through + outputs[f]] = 0
    k_total = m
    for i in range(n_gin):  # pass-through nodes after the active ones: program inputs, then feedback inputs
        if pos[through + i] == 0:
            pos[through + i] = k_total
            k_total += 1
    base = n_in + k_total  # the first previous-value slot
    j = 0
    for k in range(n):
        if active[k]:
            fns[j] = fids[functions[k]]
            f = 0
            for c in range(a):  # written always, kept if switched on (the tail is cleared below)
                t = connections[k, c]
                if t < n_in:
                    v = t
                elif t < n_gin:
                    v = _feedback_slot(outputs, t - n_in, n_gin, n, pos, base) if switches[k, c] else 0
                elif t - n_gin < k:
                    v = n_in + pos[t - n_gin]
                else:  # a node at or after this one: its previous value
                    v = base + pos[t - n_gin]
                src[j, f] = v
                wts[j, f] = scale * weights[k, c]
                f += switches[k, c]
            for c in range(f, a):
                src[j, c] = 0
                wts[j, c] = 0.0
            fan[j] = f
            j += 1
    for i in range(n_gin):
        if pos[through + i] >= 0:
            fns[j] = NEAT_IDENTITY
            src[j, 0] = i if i < n_in else _feedback_slot(outputs, i - n_in, n_gin, n, pos, base)
            wts[j, 0] = 1.0
            for c in range(1, a):
                src[j, c] = 0
                wts[j, c] = 0.0
            fan[j] = 1
            j += 1
    for o in range(outputs.shape[0]):
        t = outputs[o]
        outs[o] = t if t < n_in else n_in + (pos[through + t] if t < n_gin else pos[t - n_gin])
    return k_total


def decoder_scratch(spec: GenomeSpec) -> int:
    """Entries of the decoder's slot scratch for genomes of spec (either decoder)."""
    return spec.n_nodes + spec.n_genome_inputs + spec.n_feedback


@numba.njit(cache=True)
def _compile(connections, switches, weights, functions, outputs, n_in, fids, n_fb=0, recurrence=0.0, scale=1.0):
    """Arrays of the Network of active nodes (switched-off inputs dropped); n_fb, recurrence: decode_recurrent.

    ``scale``: GenomeSpec.weight_range, the factor from weight gene to network weight.
    """
    n, a = connections.shape
    size = n + (n_in + n_fb if n_fb > 0 else 0)
    fns = np.empty(size, dtype=np.int64)
    fan = np.zeros(size, dtype=np.int64)
    src = np.zeros((size, a), dtype=np.int64)
    wts = np.zeros((size, a), dtype=np.float64)
    outs = np.empty(len(outputs), dtype=np.int64)
    active = np.empty(n, dtype=np.bool_)
    slot = np.empty(n + n_in + 2 * n_fb, dtype=np.int64)  # decoder_scratch
    if n_fb > 0 or recurrence > 0.0:
        m = decode_recurrent(
            connections,
            switches,
            weights,
            functions,
            outputs,
            n_in,
            n_fb,
            recurrence,
            fids,
            active,
            slot,
            fns,
            fan,
            src,
            wts,
            outs,
            scale,
        )
    else:
        m = decode(
            connections,
            switches,
            weights,
            functions,
            outputs,
            n_in,
            fids,
            active,
            slot,
            fns,
            fan,
            src,
            wts,
            outs,
            scale,
        )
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
    t[n * per :, GENE_CHOICES] = spec.n_genome_inputs + n
    t.setflags(write=False)
    return t


@numba.njit(cache=True)
def draw_connection(u, n_src, first, k, n, n_in, recurrence):
    """A connection value of node k drawn by u: recurrent (a node k..n-1) if u < recurrence, else as without recurrence.

    ``n_src``, ``first``: gene_table's choices and first source node; ``n_in``: the genome's inputs.
    """
    if u < recurrence:
        return n_in + k + min(int(u / recurrence * (n - k)), n - k - 1)
    idx = min(int((u - recurrence) / (1.0 - recurrence) * n_src), n_src - 1)
    return idx if idx < n_in else first + idx


@numba.njit(cache=True)
def draw_genes(conn, weights, switches, functions, outputs, table, genes, u, n_in, recurrence=0.0):
    """Set each gene genes[i] to the value u[i] in [0, 1) picks uniformly among its legal ones (as from_uniforms).

    ``n_in``: the genome's inputs (GenomeSpec.n_genome_inputs); ``recurrence``: GenomeSpec.recurrence.
    """
    n = conn.shape[0]
    for i in range(genes.shape[0]):
        g = genes[i]
        kind, k, c = table[g, GENE_KIND], table[g, GENE_NODE], table[g, GENE_INPUT]
        if kind == CONNECTION:
            if recurrence > 0.0:
                conn[k, c] = draw_connection(u[i], table[g, GENE_CHOICES], table[g, GENE_FIRST], k, n, n_in, recurrence)
                continue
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
