"""Reading a JSON file a user points pztsim at (a summary.json, an identified.json): every way it can be unreadable
is one error naming the file and what was expected, never a traceback (OSError, bytes that are not UTF-8, JSON
that does not parse, nesting deeper than the decoder's recursion, a document of the wrong shape)."""

from __future__ import annotations

import json
from pathlib import Path

from .errors import UserError


def load_json(path, expected: str, error=UserError, kind=dict):
    """The document of the JSON file ``path``; ``error`` (a UserError class) naming the file and ``expected`` when it
    cannot be read or is not a ``kind`` (None: any JSON value)."""
    from .checks import bounded_text

    text = bounded_text(path, expected, error)  # a regular file of at most 16 MB (a FIFO hung, /dev/zero grew)
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        why = "nested too deep" if isinstance(exc, RecursionError) else str(exc)[:200]
        raise error(f"{path}: expected {expected}, cannot read it ({why})") from None
    if kind is not None and not isinstance(doc, kind):
        raise error(f"{path}: expected {expected}, got a JSON {type(doc).__name__}")
    return doc
