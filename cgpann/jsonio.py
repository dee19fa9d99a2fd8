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


def _layout_compact(text: str) -> bool:
    """Whether a JSON file's text is compact (no newline after its opening brace)."""
    return not text.lstrip().startswith("{\n")


def update_json(path: str | Path, doc: dict, ignore: tuple[str, ...] = (), compact: bool = False) -> bool:
    """Write ``doc`` unless the file already holds the same document; return whether it was written.

    Top-level keys in ``ignore`` (e.g. a generation time) do not count as a change, so
    an unchanged document keeps the file's bytes. An existing file keeps its layout
    (compact or indented); a new one is written ``compact`` or indented.
    """
    path = Path(path)
    if path.exists():
        try:
            old_text = path.read_text()
            old = json.loads(old_text)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            old = None
        if isinstance(old, dict):
            new = json.loads(json.dumps(doc))
            if {k: v for k, v in old.items() if k not in ignore} == {k: v for k, v in new.items() if k not in ignore}:
                return False
            compact = _layout_compact(old_text)
    write_json(path, doc, compact=compact)
    return True


def update_text(path: str | Path, text: str, ignore: str | None = None) -> bool:
    """Write ``text`` unless the file holds the same text (lines matching the regex ``ignore`` aside); return whether written."""
    import re

    path = Path(path)
    if path.exists():
        try:
            old = path.read_text()
        except (OSError, UnicodeDecodeError):
            old = None
        if old is not None:
            same = old == text
            if not same and ignore is not None:
                same = re.sub(ignore, "", old, flags=re.M) == re.sub(ignore, "", text, flags=re.M)
            if same:
                return False
    write_text_atomic(path, text)
    return True
