"""A champion's active network in a recording: drawn in layers left to right, as a graph, and as a table of weights."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from cgpann.genome import Genome
from cgpann.recording.style import COLORS, plural
from cgpann.task import Task, input_names_of, task_of_champion


def _by_genes(champion) -> bool:
    """True for a feedforward CGPANN genome, drawn from its genes (node ids as the genome numbers them)."""
    return isinstance(champion, Genome) and not champion.spec.recurrent


def _graph_of(champion) -> tuple:
    """(n_inputs, {neuron slot: [(source slot, weight)]}, output slots, slot -> function name) of a champion.

    A CGPANN genome gives its active neurons and switched-on connections; any other
    champion (cgpann/champion.py) gives every neuron of its network, and so does a recurrent
    genome (its decoded network: previous-value slots, pass-through nodes).
    """
    if _by_genes(champion):
        s = champion.spec
        n_in = s.n_inputs
        active = [int(k) for k in champion.active_nodes()]
        sources = {
            n_in + k: [
                (int(champion.connections[k, c]), s.weight_range * float(champion.weights[k, c]))
                for c in range(s.arity)
                if champion.switches[k, c]
            ]
            for k in active
        }
        return (
            n_in,
            sources,
            [int(o) for o in champion.outputs],
            lambda nid: s.functions[int(champion.functions[nid - n_in])],
        )
    from cgpann.functions import ALL_FUNCTION_NAMES

    net = champion.network()
    n_in = net.n_inputs
    sources = {
        n_in + j: [(int(net.sources[j, c]), float(net.weights[j, c])) for c in range(int(net.fan_in[j]))]
        for j in range(net.n_nodes)
    }
    return n_in, sources, [int(o) for o in net.outputs], lambda nid: ALL_FUNCTION_NAMES[int(net.functions[nid - n_in])]


def network_layout(genome: Genome) -> tuple[list[dict], list[dict]]:
    """Nodes and edges of the active network in layers read left to right.

    Layer 0 holds the program inputs (in the paper's order, top to bottom); an active
    neuron sits in layer 1 + the deepest layer among its switched-on sources; the
    outputs in the layer after the deepest neuron, and the force node after them.
    Inside a layer, neurons are ordered by the mean height of their sources (fewer
    crossings); every layer is centred on the inputs. Node dicts have id, label, kind
    ("input" | "neuron" | "output" | "force"), function (neurons), used (inputs: read
    by the network), column (layer), row (slot in the layer) and position (x right, y
    down). Edge dicts have source, target, weight and kind ("connection" for evolved
    weights, "recurrent" for a weight read from a neuron's value at the previous decision
    (a recurrent network's source slot n_inputs + K + m: drawn from neuron m, and not
    counted in the layering), "output" for output genes, "force" into the force node).
    Switched-off connections and inactive neurons are left out; a repeated connection
    gives two edges. Inputs are named as the champion's task observes them.
    """
    n_in, sources, outputs, fname = _graph_of(genome)
    names = input_names_of(genome.meta, n_in)
    k = genome.spec.n_nodes if _by_genes(genome) else len(sources)
    previous = n_in + k  # a source slot at or past this reads neuron (slot - k) at the previous decision
    sources, recurrent = (
        {nid: [(s, w) for s, w in lst if s < previous] for nid, lst in sources.items()},
        {nid: [(s - k, w) for s, w in lst if s >= previous] for nid, lst in sources.items()},
    )
    used = {src for lst in sources.values() for src, _ in lst if src < n_in} | {o for o in outputs if o < n_in}
    depth = dict.fromkeys(range(n_in), 0)
    for nid in sorted(sources):  # ids ascend in evaluation order: sources come first
        depth[nid] = 1 + max((depth[src] for src, _ in sources[nid]), default=0)
    out_layer = 1 + max((depth[nid] for nid in sources), default=0)
    members = {d: [nid for nid in sorted(sources) if depth[nid] == d] for d in range(1, out_layer)}
    tallest = max([n_in, len(outputs), *(len(m) for m in members.values())])
    centre = (tallest - 1) / 2.0
    # inputs spread over the tallest layer's height, every other layer centred at unit spacing
    slot = {i: (i * (tallest - 1) / (n_in - 1) if n_in > 1 else centre) for i in range(n_in)}
    layers: list[list[int]] = [list(range(n_in))]
    for d in range(1, out_layer):
        layer = sorted(
            members[d],
            key=lambda nid: (np.mean([slot[src] for src, _ in sources[nid]]) if sources[nid] else centre, nid),
        )
        for j, nid in enumerate(layer):
            slot[nid] = centre + j - (len(layer) - 1) / 2.0
        layers.append(layer)
    dx = max(1.6, 2.0 * max(tallest - 1, 1) / (out_layer + 1))  # about twice as wide as high
    nodes: list[dict] = []
    ids: dict[int, str] = {}

    def add(node_id: str, label: str, kind: str, column: int, row: float, **extra) -> None:
        nodes.append(
            {
                "id": node_id,
                "label": label,
                "kind": kind,
                "function": None,
                "used": True,
                "column": column,
                "row": row,
                "position": (column * dx, row),
                **extra,
            }
        )

    for i in range(n_in):
        ids[i] = f"in{i}"
        name = names[i]
        add(ids[i], name if i in used else f"{name} (unused)", "input", 0, slot[i], used=i in used)
    for d, members in enumerate(layers[1:], start=1):
        for nid in members:
            ids[nid] = f"n{nid}"
            fn = fname(nid)
            add(ids[nid], f"{nid} {fn}", "neuron", d, slot[nid], function=fn)
    edges: list[dict] = []
    for nid in sorted(sources):
        for src, w in sources[nid]:
            edges.append({"source": ids[src], "target": ids[nid], "weight": w, "kind": "connection"})
        for src, w in recurrent[nid]:
            edges.append({"source": ids[src], "target": ids[nid], "weight": w, "kind": "recurrent"})
    for o, src in enumerate(outputs):
        oid = f"out{o}"
        add(oid, f"output {o}", "output", out_layer, centre + o - (len(outputs) - 1) / 2.0)
        edges.append({"source": ids[src], "target": oid, "weight": 1.0, "kind": "output"})
    add("force", "force", "force", out_layer + 1, centre)
    edges += [{"source": f"out{o}", "target": "force", "weight": 1.0, "kind": "force"} for o in range(len(outputs))]
    return nodes, edges


def _node_color(node: dict) -> tuple[int, int, int]:
    if node["kind"] == "input":
        return COLORS["input" if node["used"] else "unused"]
    if node["kind"] in ("output", "force"):
        return COLORS["output"]
    fn = node["function"]
    return COLORS.get(fn) or COLORS["sigmoid" if "sigmoid" in fn else "tanh"]


EDGE_MAX = 6.0  # UI points: the widest connection


def edge_radius(weight: float) -> float:
    """Line radius of a connection in UI points (negative, as Rerun takes them): 0.4 + 1.2 log2(1 + |w|), at most 6.

    Logarithmic, so it keeps growing past |w| = 1 (NEAT weights reach |w| = 30):
    |w| = 0.1: 0.57, 1: 1.6, 2.4: 2.5, 28: 6 (capped).
    """
    return -min(0.4 + 1.2 * float(np.log2(1.0 + abs(weight))), EDGE_MAX)


def edge_offsets(edges: Sequence[dict], spacing: float = 0.09) -> list[float]:
    """Sideways offset of each edge: connections repeated between the same two nodes are drawn side by side.

    The k edges of one (source, target) pair get offsets spacing * (i - (k - 1) / 2); a
    single edge gets 0. (Overlaid, a positive and a negative one blended to purple.)
    """
    groups: dict[tuple, list[int]] = {}
    for i, e in enumerate(edges):
        groups.setdefault((e["source"], e["target"]), []).append(i)
    out = [0.0] * len(edges)
    for idx in groups.values():
        for j, i in enumerate(idx):
            out[i] = spacing * (j - (len(idx) - 1) / 2.0)
    return out


def recurrent_arc(a: np.ndarray, b: np.ndarray, points: int = 25) -> list[tuple[float, float]]:
    """A recurrent connection from a to b as a curve bowing upward; from a node to itself, a loop above it."""
    t = np.linspace(0.0, 1.0, points)
    if np.allclose(a, b):
        ang = np.pi / 2 + 2 * np.pi * t  # a circle of radius 0.3 touching the node from above
        return [(float(a[0] + 0.3 * np.cos(x)), float(a[1] - 0.3 - 0.3 * np.sin(x))) for x in ang]
    mid = (a + b) / 2 + np.array([0.0, -0.4 - 0.15 * float(np.linalg.norm(b - a))])  # y grows downward
    curve = ((1 - t) ** 2)[:, None] * a + (2 * (1 - t) * t)[:, None] * mid + (t**2)[:, None] * b
    return [tuple(map(float, p)) for p in curve]


def network_bounds(nodes: Sequence[dict]) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x range, y range) that shows every node with room for its label."""
    xs = [n["position"][0] for n in nodes]
    ys = [n["position"][1] for n in nodes]
    dx = (max(xs) - min(xs)) / max(1, max(n["column"] for n in nodes))
    return (min(xs) - 0.6 * dx, max(xs) + 0.6 * dx), (min(ys) - 1.0, max(ys) + 1.0)


def log_network(rec: rr.RecordingStream, prefix: str, genome: Genome, task: Task | None = None) -> None:
    """The champion's active network at ``PREFIX/network`` (static).

    ``network/weights``: the drawing a person reads (nodes labelled with the input's
    name or the neuron's id and function; each switched-on connection an arrow, blue
    for a positive weight and red for a negative one, wider for larger |w|, its weight
    shown on hover; grey lines for the output genes and the force). ``network/graph``:
    the same nodes and edges as GraphNodes/GraphEdges. ``network/summary``: a Markdown
    table of every connection, headed by the task (default: the one the champion records).
    """
    task = task or task_of_champion(genome.meta)
    nodes, edges = network_layout(genome)
    base = f"{prefix}/network"
    pos = {n["id"]: np.asarray(n["position"], dtype=np.float64) for n in nodes}
    rec.log(
        f"{base}/graph",
        rr.GraphNodes(
            [n["id"] for n in nodes],
            positions=[tuple(100.0 * pos[n["id"]]) for n in nodes],
            labels=[n["label"] for n in nodes],
            colors=[_node_color(n) for n in nodes],
            show_labels=True,
            radii=12.0,
        ),
        static=True,
    )
    rec.log(
        f"{base}/graph", rr.GraphEdges([(e["source"], e["target"]) for e in edges], graph_type="directed"), static=True
    )
    conn = [e for e in edges if e["kind"] == "connection"]
    if conn:
        a = np.array([pos[e["source"]] for e in conn])
        b = np.array([pos[e["target"]] for e in conn])
        d = b - a
        length = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        normal = np.column_stack((-d[:, 1], d[:, 0])) / length
        side = np.asarray(edge_offsets(conn))[:, None] * normal
        gap = 0.2 / length  # start and stop short of the nodes (and their labels)
        rec.log(
            f"{base}/weights/edges",
            rr.Arrows2D(
                origins=a + d * gap + side,
                vectors=d * (1.0 - 2.0 * gap),
                colors=[(*COLORS["positive" if e["weight"] >= 0 else "negative"], 210) for e in conn],
                radii=[edge_radius(e["weight"]) for e in conn],
                labels=[f"{e['weight']:+.3f}" for e in conn],
                show_labels=False,
                draw_order=1.0,
            ),
            static=True,
        )
    back = [e for e in edges if e["kind"] == "recurrent"]
    if back:
        rec.log(
            f"{base}/weights/recurrent",
            rr.LineStrips2D(
                [recurrent_arc(pos[e["source"]], pos[e["target"]]) for e in back],
                colors=[(*COLORS["positive" if e["weight"] >= 0 else "negative"], 210) for e in back],
                radii=[edge_radius(e["weight"]) for e in back],
                labels=[f"{e['weight']:+.3f} (previous decision)" for e in back],
                show_labels=False,
                draw_order=1.0,
            ),
            static=True,
        )
    wires = [e for e in edges if e["kind"] not in ("connection", "recurrent")]
    rec.log(
        f"{base}/weights/wires",
        rr.LineStrips2D(
            [[tuple(pos[e["source"]]), tuple(pos[e["target"]])] for e in wires],
            colors=[COLORS["wire"]],
            radii=[-0.8],
            draw_order=0.5,
        ),
        static=True,
    )
    rec.log(
        f"{base}/weights/nodes",
        rr.Points2D(
            [tuple(pos[n["id"]]) for n in nodes],
            radii=-6.0,
            colors=[_node_color(n) for n in nodes],
            labels=[n["label"] for n in nodes],
            show_labels=True,
            draw_order=2.0,
        ),
        static=True,
    )
    meta = genome.meta
    label = {n["id"]: n["label"] for n in nodes}
    n_neurons = sum(n["kind"] == "neuron" for n in nodes)
    n_out = sum(n["kind"] == "output" for n in nodes)
    if isinstance(genome, Genome):
        head = [
            f"### Active network: {n_neurons} of {genome.spec.n_nodes} neurons, {plural(genome.spec.outputs, 'output')}",
            "",
            f"{genome.spec.rows}x{genome.spec.cols} grid, "
            + (
                f"weights {genome.spec.weight_range:g} x their genes (--weight-range), "
                if genome.spec.weight_range != 1.0
                else ""
            ),
        ]
        u = "u = mean(outputs)"
    else:
        method = getattr(genome, "method", None) or meta.get("config", {}).get("method", "?")
        head = [f"### Network: {n_neurons} neurons, {plural(n_out, 'output')}", "", f"method {method}, "]
        a, b = genome.network().output_map
        u = (
            "u = mean(outputs)"
            if (a, b) == (1.0, 0.0)
            else f"u = {a:g} mean(outputs) {'+' if b >= 0 else '-'} {abs(b):g}"
        )
    lines = [
        *head[:-1],
        head[-1] + f"fitness {meta.get('fitness', '?')}, "
        f"seed {meta.get('seed', '?')}, evolved on {meta.get('physics', {}).get('backend', '?')}",
        "",
        f"Task: {task.describe()}; {u}; {task.decision_rule()}",
        "",
        "Arrows: blue = positive weight, red = negative, width grows with log(1 + |weight|) "
        "(|w| = 1: 1.6 pt, 2.4: 2.5 pt, 28 and more: 6 pt); two connections between the same "
        "two nodes are drawn side by side. Inputs on the left, neurons by depth, outputs and the "
        "force on the right."
        + (
            " A curve bowing upward (a loop for a neuron's own value) is a recurrent weight on a neuron's value "
            "at the previous decision; it does not count in the layering."
            if back
            else ""
        ),
        "",
        "| from | to | weight |",
        "|---|---|---|",
    ]
    lines += [f"| {label[e['source']]} | {label[e['target']]} | {e['weight']:+.4f} |" for e in conn]
    lines += [f"| {label[e['source']]} (previous decision) | {label[e['target']]} | {e['weight']:+.4f} |" for e in back]
    lines += [
        f"| {label[e['source']]} | {label[e['target']]} | (output gene) |" for e in edges if e["kind"] == "output"
    ]
    rec.log(f"{base}/summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)


def network_title(genome: Genome, who: str = "") -> str:
    """The name of a network view: whose network and how much of the grid it uses."""
    who = f" {who}" if who else ""
    if not isinstance(genome, Genome):
        net = genome.network()
        return f"network{who}: {plural(net.n_nodes, 'neuron')}, {plural(len(net.outputs), 'output')}"
    n = len(genome.active_nodes())
    s = genome.spec
    return f"network{who}: {n} of {s.n_nodes} neurons active ({s.rows}x{s.cols}), {plural(s.outputs, 'output')}"
