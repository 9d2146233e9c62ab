"""The number and name checks shared by every input file (scenarios, identification plans, sweep specs).

A ``Checker`` is bound to one file; each method returns the checked value or raises ``ScenarioError``
with one line: ``<file>: <key>: expected <what>, got <value>``.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from .errors import ScenarioError

NAME_RE = re.compile(r"[A-Za-z0-9_.-]+")


def is_number(value) -> bool:
    """A finite int or float that is not a bool."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def is_safe_name(value) -> bool:
    """A name usable as a file or folder name: letters, digits, '_', '-', '.', not '.' or '..'."""
    return isinstance(value, str) and bool(NAME_RE.fullmatch(value)) and value not in (".", "..")


class Checker:
    """Checks on the values of one file; every failure names the file and the key."""

    def __init__(self, path, prefix: str = ""):
        self.path = Path(path)
        self.prefix = prefix  # e.g. "[identify] ", put before every key

    def fail(self, key, expected, got):
        raise ScenarioError(f"{self.path}: {self.prefix}{key}: expected {expected}, got {got!r}")

    def table(self, doc, key):
        value = doc.get(key, {})
        if not isinstance(value, dict):
            self.fail(f"[{key}]", "a table", value)
        return value

    def keys(self, table, allowed, where=""):
        for k in table:
            if k not in allowed:
                self.fail(f"{where}{k}", f"one of the keys {sorted(allowed)} (unknown key)", k)

    def number(self, value, key, positive=False, minimum=None):
        if not is_number(value):
            self.fail(key, "a finite number (SI)", value)
        if positive and not value > 0:
            self.fail(key, "a number > 0", value)
        if minimum is not None and value < minimum:
            self.fail(key, f"a number >= {minimum}", value)
        return float(value)

    def optional_number(self, table, key, default, *, positive=False, minimum=None):
        if key not in table:
            return default
        return self.number(table[key], key, positive=positive, minimum=minimum)

    def number_list(self, table, key, default):
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, list) or not all(is_number(x) for x in v):
            self.fail(key, "a list of finite numbers (SI)", v)
        return tuple(float(x) for x in v)

    def whole(self, value, key, minimum=None):
        if isinstance(value, bool) or not isinstance(value, int) or (minimum is not None and value < minimum):
            self.fail(key, "a whole number" + (f" >= {minimum}" if minimum is not None else ""), value)
        return value

    def name(self, value, key, what="a folder-safe name: letters, digits, '_', '-', '.' (not '.' or '..')"):
        if not is_safe_name(value):
            self.fail(key, what, value)
        return value


def load_toml(path, what: str = "scenario") -> dict:
    """The parsed TOML input file ``path`` (a ``what`` file: scenario, sweep spec, suite, ...); ScenarioError
    naming the file when it is missing, a folder, not TOML or not UTF-8."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: expected a {what} .toml file, got a folder")
    if not path.is_file():
        raise ScenarioError(f"{path}: no such {what} file")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text: {exc}") from None
