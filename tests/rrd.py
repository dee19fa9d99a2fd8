"""Reading ``.rrd`` recordings back, for the tests: the store by entity, a column, the layout and its views."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa


def read_rrd(path: str | Path) -> dict[str, list]:
    """The recording store of an .rrd file as {entity path: [rerun.chunk.Chunk, ...]} (for tests and checks)."""
    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def read_column(chunks: Sequence, component: str, index: str = "step") -> tuple[np.ndarray, list]:
    """Rows of ``component`` (e.g. "Scalars:scalars") over the temporal chunks, sorted by ``index``.

    Duration and timestamp indexes (``sim_time``) come back as integer nanoseconds.
    """
    times, values = [], []
    for c in chunks:
        if c.is_static:
            continue
        rb = c.to_record_batch()
        if component not in rb.schema.names or index not in rb.schema.names:
            continue
        col = rb.column(index)
        if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
            col = col.cast(pa.int64())  # nanoseconds
        times.extend(col.to_pylist())
        values.extend(rb.column(component).to_pylist())
    order = np.argsort(np.asarray(times), kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def read_scalars(chunks: Sequence, index: str = "step") -> tuple[np.ndarray, np.ndarray]:
    """(index values, scalars) of a one-scalar-per-row series, sorted by index."""
    t, v = read_column(chunks, "Scalars:scalars", index)
    return t, np.asarray([row[0] for row in v], dtype=np.float64)


_CONTAINER_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


def read_blueprint(path: str | Path) -> dict:
    """The last layout sent to an .rrd file, as plain data (for tests and checks).

    Returns {"timeline": the time panel's timeline, "panels": {panel: state}, "root": node};
    a container node is {"kind": "tabs" | "horizontal" | "vertical" | "grid", "name",
    "children"}; a view node is {"kind": "view", "class" (e.g. "TimeSeries", "3D"),
    "name", "origin", "contents" (query expressions), "properties" ({archetype: {field:
    value}}, e.g. properties["ScalarAxis"]["range"])}.
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    latest: dict[tuple[str, str], tuple[int, object]] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            rb = chunk.to_record_batch()
            names = rb.schema.names
            order = rb.column("blueprint").to_pylist() if "blueprint" in names else [0] * rb.num_rows
            for name in names:
                col = rb.column(name)
                if ":" not in name or pa.types.is_timestamp(col.type) or pa.types.is_duration(col.type):
                    continue
                for t, v in zip(order, col.to_pylist(), strict=True):
                    key = (chunk.entity_path, name)
                    if v is not None and (key not in latest or (t or 0) >= latest[key][0]):
                        latest[key] = (t or 0, v)
    comp: dict[str, dict[str, object]] = {}
    for (ent, name), (_, v) in latest.items():
        comp.setdefault(ent.strip("/"), {})[name] = v[0] if isinstance(v, list) and len(v) == 1 else v

    def uuid_path(raw) -> str:
        if isinstance(raw, list):  # a raw 16-byte id
            import uuid

            return str(uuid.UUID(bytes=bytes(raw)))
        return str(raw)

    def node(ref: str) -> dict:
        c = comp.get(ref, {})
        if ref.startswith("view/"):
            props = {}
            for ent, fields in comp.items():
                if ent.startswith(ref + "/"):
                    arch = ent[len(ref) + 1 :]
                    props[arch] = {k.split(":", 1)[1]: v for k, v in fields.items()}
            contents = props.pop("ViewContents", {}).get("query", [])
            return {
                "kind": "view",
                "class": c.get("ViewBlueprint:class_identifier"),
                "name": c.get("ViewBlueprint:display_name"),
                "origin": c.get("ViewBlueprint:space_origin"),
                "contents": contents if isinstance(contents, list) else [contents],
                "properties": props,
            }
        kids = c.get("ContainerBlueprint:contents") or []
        if isinstance(kids, str):  # a one-child container (single values are unwrapped above)
            kids = [kids]
        return {
            "kind": _CONTAINER_KINDS.get(c.get("ContainerBlueprint:container_kind"), "?"),
            "name": c.get("ContainerBlueprint:display_name"),
            "children": [node(k) for k in kids],
            "active_tab": c.get("ContainerBlueprint:active_tab"),
        }

    root = comp.get("viewport", {}).get("ViewportBlueprint:root_container")
    panels = {
        p: comp.get(p, {}).get("PanelBlueprint:state") for p in ("blueprint_panel", "selection_panel", "time_panel")
    }
    return {
        "timeline": comp.get("time_panel", {}).get("TimePanelBlueprint:timeline"),
        "panels": panels,
        "root": node(f"container/{uuid_path(root)}") if root is not None else None,
    }


def blueprint_views(tree: dict) -> list[dict]:
    """Every view in a read_blueprint tree (depth first), each with "tabs": the names of the containers above it."""
    out: list[dict] = []

    def walk(n: dict, above: tuple) -> None:
        if n["kind"] == "view":
            out.append({**n, "tabs": above})
        else:
            for k in n["children"]:
                walk(k, (*above, n["name"]))

    if tree.get("root"):
        walk(tree["root"], ())
    return out


def view_entities(view: dict, entities: Iterable[str]) -> list[str]:
    """The entity paths (as in read_rrd, "/a/b") that a view's contents select (simple include/exclude queries)."""
    origin = "/" + str(view["origin"] or "/").strip("/")
    inc, exc = [], []
    for expr in view["contents"]:
        expr = str(expr).strip()
        dest = exc if expr.startswith("-") else inc
        expr = expr.lstrip("+- ").replace("$origin", origin)
        dest.append("/" + expr.strip("/"))

    def match(pattern: str, ent: str) -> bool:
        if pattern.endswith("/**"):
            base = pattern[:-3].rstrip("/") or "/"
            return base == "/" or ent == base or ent.startswith(base + "/")
        return ent == pattern

    return [e for e in entities if any(match(p, e) for p in inc) and not any(match(p, e) for p in exc)]
