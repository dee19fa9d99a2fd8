"""Champion files: one loader for every method's champion, and the ``cgpann-network/1`` format.

Three formats hold a champion controller, each a JSON object with a ``format`` key and
the champion's metadata (``task``, ``physics``, ``seed``, ``fitness``, ``evaluations``,
``config``, ``versions``...) beside its parameters:

- ``cgpann-genome/1``: a CGPANN genotype (cgpann/genome.py; methods ``cgpann``,
  ``random-search``);
- ``cgpann-fixed-network/1``: the weights of the fixed 6-H-1 tanh network of the
  weight-only ES (cgpann/methods/weights_es.py; method ``weights-es``);
- ``cgpann-network/1`` (this module; methods ``neat``, ``cma-es``, ``cosyne``): any
  feedforward :class:`~cgpann.network.Network`, node by node.

A ``cgpann-network/1`` document, readable without our code::

    {"format": "cgpann-network/1", "method": "neat", "n_inputs": 7,
     "input_names": ["x", "x_dot", "theta1", "theta2", "theta1_dot", "theta2_dot", "bias"],
     "nodes": [{"function": "neat-sigmoid", "bias": 0.3, "response": 1.0,
                "sources": [0, 2, 5], "weights": [1.2, -0.4, 0.9]}, ...],
     "outputs": [9], "output_map": [2.0, -1.0],
     "decision": "u = 2 * mean(outputs) - 1; force = 10 * clip(u, -1, 1) N", ...metadata}

The value buffer is ``[inputs..., node 0, node 1, ...]``: node j writes slot
``n_inputs + j`` and reads the earlier slots ``sources``; its value is
``f(bias + response * sum(weight * value))`` with f named in ``function``
(cgpann/functions.py defines every name); the controller output is
``u = output_map[0] * mean(values of outputs) + output_map[1]``, and ``decision``
says how the recorded ``task`` turns u into a force. Inputs are the state in the
paper's order, scaled as the task says, then the task's constant bias input if any.

:func:`load_champion` reads any of the three; every champion it returns has
``.network()`` and ``.meta``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cgpann.functions import ALL_FUNCTION_NAMES
from cgpann.genome import Genome, GenomeError
from cgpann.jsonio import write_json
from cgpann.network import Network
from cgpann.task import input_names_of, task_of_champion

FORMAT = "cgpann-network/1"
_KEYS = ("format", "method", "n_inputs", "input_names", "nodes", "outputs", "output_map", "decision")


class ChampionError(GenomeError):
    """A champion file that is missing, corrupt, of an unknown format or inconsistent."""


@dataclass(eq=False)
class NetworkChampion:
    """A champion stored as its network (``cgpann-network/1``); ``meta`` as for a champion Genome."""

    net: Network
    method: str
    meta: dict = field(default_factory=dict)

    def network(self) -> Network:
        """The controller as the simulators run it."""
        return self.net

    def decision_text(self) -> str:
        """How the output nodes become a force, in words."""
        a, b = self.net.output_map
        u = "mean(outputs)" if (a, b) == (1.0, 0.0) else f"{a:g} * mean(outputs) {'+' if b >= 0 else '-'} {abs(b):g}"
        return f"u = {u}; {task_of_champion(self.meta).decision_rule()}"

    def to_json(self) -> dict:
        """The champion as a ``cgpann-network/1`` document (``meta`` merged in)."""
        n = self.net
        nodes = [
            {
                "function": ALL_FUNCTION_NAMES[int(n.functions[j])],
                "bias": float(n.biases[j]),
                "response": float(n.responses[j]),
                "sources": [int(v) for v in n.sources[j, : n.fan_in[j]]],
                "weights": [float(v) for v in n.weights[j, : n.fan_in[j]]],
            }
            for j in range(n.n_nodes)
        ]
        doc = {
            "format": FORMAT,
            "method": self.method,
            "n_inputs": int(n.n_inputs),
            "input_names": input_names_of(self.meta, n.n_inputs),
            "nodes": nodes,
            "outputs": [int(v) for v in n.outputs],
            "output_map": [float(v) for v in n.output_map],
            "decision": self.decision_text(),
        }
        doc.update({k: v for k, v in self.meta.items() if k not in doc})
        return doc

    def save(self, path: str | Path) -> None:
        """Write atomically (temporary file, then rename)."""
        write_json(path, self.to_json())

    @classmethod
    def from_json(cls, doc: dict, source: str = "champion") -> NetworkChampion:
        """Read a ``cgpann-network/1`` document; ChampionError naming what is wrong."""
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ChampionError(f"{source}: not a {FORMAT} document")
        missing = [k for k in ("n_inputs", "nodes", "outputs", "output_map") if k not in doc]
        if missing:
            raise ChampionError(f"{source}: missing keys {missing}")
        try:
            nodes = doc["nodes"]
            k = len(nodes)
            width = max([len(nd["sources"]) for nd in nodes] + [1])
            sources = np.zeros((k, width), dtype=np.int64)
            weights = np.zeros((k, width))
            fan_in = np.zeros(k, dtype=np.int64)
            for j, nd in enumerate(nodes):
                if nd["function"] not in ALL_FUNCTION_NAMES:
                    raise ChampionError(
                        f"{source}: node {j} has unknown function {nd['function']!r}; known {list(ALL_FUNCTION_NAMES)}"
                    )
                if len(nd["sources"]) != len(nd["weights"]):
                    raise ChampionError(
                        f"{source}: node {j} has {len(nd['sources'])} sources but {len(nd['weights'])} weights"
                    )
                fan_in[j] = len(nd["sources"])
                sources[j, : fan_in[j]] = nd["sources"]
                weights[j, : fan_in[j]] = nd["weights"]
            functions = np.array([ALL_FUNCTION_NAMES.index(nd["function"]) for nd in nodes], dtype=np.int64)
            biases = np.array([float(nd["bias"]) for nd in nodes])
            responses = np.array([float(nd["response"]) for nd in nodes])
            omap = tuple(float(v) for v in doc["output_map"])
            values = np.concatenate([weights.ravel(), biases, responses, omap])
            if not np.all(np.isfinite(values)):
                raise ChampionError(f"{source}: a weight, bias, response or output map value is not finite")
            net = Network(
                int(doc["n_inputs"]),
                functions,
                fan_in,
                sources,
                weights,
                np.array(doc["outputs"], dtype=np.int64),
                biases,
                responses,
                omap,
            )
        except ChampionError:
            raise
        except (TypeError, ValueError, KeyError, IndexError) as err:
            raise ChampionError(f"{source}: malformed network ({err})") from None
        return cls(net, str(doc.get("method", "unknown")), {k: v for k, v in doc.items() if k not in _KEYS})


def from_json(doc: dict, source: str = "champion"):
    """A champion of any of the three formats from its JSON document."""
    from cgpann.genome import FORMAT as GENOME
    from cgpann.methods.weights_es import FORMAT as FIXED
    from cgpann.methods.weights_es import FixedNetwork

    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt == GENOME:
        return Genome.from_json(doc, source)
    if fmt == FIXED:
        try:
            return FixedNetwork.from_json(doc)
        except (KeyError, TypeError, ValueError) as err:
            raise ChampionError(f"{source}: not a valid {FIXED} file ({err})") from None
    if fmt == FORMAT:
        return NetworkChampion.from_json(doc, source)
    raise ChampionError(f"{source}: unknown champion format {fmt!r}; known: {GENOME!r}, {FIXED!r}, {FORMAT!r}")


def load_champion(path: str | Path):
    """Read a champion file of any method (genome, fixed network or network); ChampionError if it cannot."""
    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError as err:
        raise ChampionError(
            f"{path}: not a text file (byte {err.start} is not UTF-8), so not a champion file"
        ) from None
    except OSError as err:
        raise ChampionError(f"cannot read champion file {path}: {err.strerror}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise ChampionError(f"{path}: not valid JSON ({err})") from None
    return from_json(doc, str(path))
