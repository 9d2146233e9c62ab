"""The Python API's argument checks: a wrong type or value is a UserError naming the function and the argument,
before any work (a raw TypeError, KeyError or IndexError before, or a string iterated character by character).
The CLI's bounds hold here too (``--workers`` 1 .. 256, ``--maxiter``/``--popsize`` 1 .. 1000, ``--seed``)."""

from __future__ import annotations

import os

from .errors import UserError

MAX_WORKERS = 256  # as the CLI's --workers
MAX_SEARCH = 1000  # as the CLI's --maxiter and --popsize
MAX_SEED = 2 ** 32 - 1  # numpy's and scipy's seeds


def _type(value) -> str:
    return type(value).__name__


def _given(value) -> bool:
    """A path that names something: str or os.PathLike, not empty."""
    return isinstance(value, (str, os.PathLike)) and os.fspath(value) != ""


def _got(value) -> str:
    return "an empty path" if isinstance(value, (str, os.PathLike)) else f"a value of type {_type(value)}"


def path(fn: str, name: str, value, optional: bool = False):
    """A file or folder path (str or os.PathLike, not empty), or None when ``optional``; returned as given."""
    if value is None and optional:
        return None
    if _given(value):
        return value
    what = "a file or folder path (str or Path)" + (" or None" if optional else "")
    raise UserError(f"{fn}({name}=...): expected {what}, got {_got(value)}")


def path_or(fn: str, name: str, value, kinds: tuple, kind_names: str):
    """A path, or an object of one of ``kinds`` (a loaded Scenario, Suite, Job, ...)."""
    if isinstance(value, kinds) or _given(value):
        return value
    raise UserError(f"{fn}({name}=...): expected a file path (str or Path) or {kind_names}, got {_got(value)}")


def paths(fn: str, name: str, value, optional: bool = False) -> list | None:
    """A list of paths; one path alone is a list of one (a str was iterated character by character)."""
    if value is None and optional:
        return None
    if isinstance(value, (str, os.PathLike)):
        return [path(fn, name, value)]
    if not isinstance(value, (list, tuple)):
        raise UserError(f"{fn}({name}=...): expected a list of file or folder paths, got a value of type "
                        f"{_type(value)}")
    return [path(fn, f"{name}[{i}]", v) for i, v in enumerate(value)]


def whole(fn: str, name: str, value, lo: int, hi: int, optional: bool = False):
    """A whole number in lo .. hi (not a bool), or None when ``optional``."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        got = repr(value) if isinstance(value, (int, float)) else f"a value of type {_type(value)}"
        raise UserError(f"{fn}({name}=...): expected a whole number in {lo} .. {hi}{' or None' if optional else ''}, "
                        f"got {got}")
    return value


def workers(fn: str, value):
    return whole(fn, "workers", value, 1, MAX_WORKERS, optional=True)


def text(fn: str, name: str, value, optional: bool = False):
    if value is None and optional:
        return None
    if not isinstance(value, str) or not value:
        raise UserError(f"{fn}({name}=...): expected a non-empty str, got "
                        f"{'an empty str' if isinstance(value, str) else 'a value of type ' + _type(value)}")
    return value

