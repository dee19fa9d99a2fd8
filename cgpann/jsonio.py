"""Atomic writes of result files: a reader (or a killed writer) never sees half a file."""

from __future__ import annotations

import json
import os
from pathlib import Path


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write text to a temporary file in the same folder, flush it to disk, then rename it over path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_json(path: str | Path, doc: dict, compact: bool = False) -> None:
    """Write a JSON document atomically (see write_text_atomic); ``compact``: no whitespace (run and champion files)."""
    text = json.dumps(doc, separators=(",", ":")) if compact else json.dumps(doc, indent=1)
    write_text_atomic(path, text)
