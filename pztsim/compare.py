"""Two results folders of ``pztsim run`` compared: did a change change any result (``pztsim compare``)?

    pztsim compare BEFORE_DIR AFTER_DIR

Used to show that a change of structure changed no result: run the committed scenarios before and after
(``pztsim run scenarios/*.toml --out DIR --no-plots``) and compare.  Every ``*/*.csv`` of either folder is
compared byte for byte ("same", "DIFF", or "missing" on one side), and every ``*/summary.json``'s metrics
(its "runs"; a summary without "runs", a sweep's, as a whole) key by key, except the measured ``wall_s``
at any depth; the summary's other fields (the scenario file's path, ...) are not results.

``compare`` returns a ``Comparison``; it raises UserError when a folder does not exist or has no
``*/*.csv`` (a wrong path, most likely).  ``format_comparison`` is the text the command prints.
"""

from __future__ import annotations

import filecmp
import math
from dataclasses import dataclass
from pathlib import Path

from .errors import UserError
from .jsonfile import load_json

IGNORED_KEYS = frozenset({"wall_s"})  # measured, not simulated


@dataclass(frozen=True)
class Entry:
    """One compared file: ``name`` relative to both folders (``scenario/label.csv``, ``scenario/summary.json``);
    ``status`` "same", "DIFF" or "missing"; ``missing_in`` "BEFORE" or "AFTER"; ``keys`` the metrics that
    differ (summaries: dotted paths such as ``fat.max_abs_error_m`` or ``fat.moves[0].rms_error_m``)."""

    name: str
    status: str
    missing_in: str | None = None
    keys: tuple = ()


@dataclass(frozen=True)
class Comparison:
    before: Path
    after: Path
    csvs: tuple  # Entry per CSV file
    summaries: tuple  # Entry per summary.json

    @property
    def identical(self) -> bool:
        return all(e.status == "same" for e in (*self.csvs, *self.summaries))


def _folder(path, what: str) -> Path:
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{what} {path}: expected a results folder of pztsim run, "
                        f"{'got a file' if path.exists() else 'no such folder'}")
    if not any(path.glob("*/*.csv")):
        raise UserError(f"{what} {path}: expected a results folder of pztsim run (<scenario>/<label>.csv), "
                        "it has no */*.csv")
    return path


def _names(a: Path, b: Path, pattern: str) -> list:
    # not the hidden staging folders (.<name>.tmp.<pid>.<hex>) of a run being written or killed while writing
    return sorted({str(p.relative_to(root)) for root in (a, b) for p in root.glob(pattern)
                   if p.is_file() and not p.relative_to(root).parts[0].startswith(".")})


def _missing(a: Path, b: Path, name: str) -> str | None:
    if not (a / name).is_file():
        return "BEFORE"
    if not (b / name).is_file():
        return "AFTER"
    return None


def _leaves(value, prefix: str = ""):
    """(dotted path, value) of every number, string or null in a JSON document, without IGNORED_KEYS."""
    if isinstance(value, dict):
        for k, v in value.items():
            if k not in IGNORED_KEYS:
                yield from _leaves(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, value


def _same(x, y) -> bool:
    """Equal JSON values: the same type and value (NaN equals NaN)."""
    if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
        return True
    return type(x) is type(y) and x == y


def _metrics(path: Path) -> dict:
    doc = load_json(path, "the summary.json of pztsim run", kind=None)
    doc = doc.get("runs", doc) if isinstance(doc, dict) else doc
    return dict(_leaves(doc))


def _compare_summary(a: Path, b: Path, name: str) -> Entry:
    missing = _missing(a, b, name)
    if missing:
        return Entry(name, "missing", missing)
    x, y = _metrics(a / name), _metrics(b / name)
    keys = tuple(k for k in sorted(x.keys() | y.keys()) if k not in x or k not in y or not _same(x[k], y[k]))
    return Entry(name, "DIFF" if keys else "same", keys=keys)


def compare(before, after) -> Comparison:
    """Compare two results folders of ``pztsim run`` (see the module docstring)."""
    a, b = _folder(before, "BEFORE"), _folder(after, "AFTER")
    csvs = []
    for name in _names(a, b, "*/*.csv"):
        missing = _missing(a, b, name)
        same = missing is None and filecmp.cmp(a / name, b / name, shallow=False)  # by blocks, not whole files
        csvs.append(Entry(name, "missing" if missing else "same" if same else "DIFF", missing))
    summaries = [_compare_summary(a, b, name) for name in _names(a, b, "*/summary.json")]
    return Comparison(a, b, tuple(csvs), tuple(summaries))


def _line(e: Entry, what: str = "") -> str:
    if e.status == "missing":
        return f"missing {e.name}{what} (not in {e.missing_in})"
    return f"{e.status} {e.name}{what}" + (": " + ", ".join(e.keys) if e.keys else "")


def format_comparison(c: Comparison) -> str:
    """One line per CSV, one per summary.json's metrics, and the counts."""
    lines = [_line(e) for e in c.csvs] + [_line(e, " metrics") for e in c.summaries]
    same_csv = sum(e.status == "same" for e in c.csvs)
    same_sum = sum(e.status == "same" for e in c.summaries)
    lines.append(f"{same_csv} of {len(c.csvs)} CSV files identical; the metrics of {same_sum} of {len(c.summaries)} "
                 f"summary.json identical ({', '.join(sorted(IGNORED_KEYS))} not compared)")
    return "\n".join(lines)
