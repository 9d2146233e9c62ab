"""The number and name checks shared by every input file (scenarios, identification plans, sweep specs).

A ``Checker`` is bound to one file; each method returns the checked value or raises ``ScenarioError``
with one line: ``<file>: <key>: expected <what>, got <value>`` (a value longer than ``SHOWN_CHARS`` is
described, never echoed: "got a list of 150000 items").

Hostile input (issue 29) is bounded before it costs anything: ``load_toml`` refuses a file over
``MAX_FILE_BYTES``, arrays or inline tables nested deeper than ``MAX_DEPTH`` (a bracket scan before
tomllib, whose parser recurses), and after parsing any table nested deeper than ``MAX_DEPTH``, any string
or key over ``MAX_STRING_CHARS`` and any list over ``MAX_LIST_ITEMS``, each by key and bound.
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from pathlib import Path

from .errors import ScenarioError

# at most 120 characters: a result folder is built as ".<name>.tmp.<pid>.<random>" beside its place (atomic.py)
# and a file name holds 255 bytes
NAME_RE = re.compile(r"[A-Za-z0-9_.-]{1,120}")
# a suite's case name: a table row and, made file-safe, a scenario name; never a path (no '/', '\\', '..')
CASE_NAME_RE = re.compile(r"[A-Za-z0-9_.+%=-]{1,80}")

MAX_FILE_BYTES = 16 * 2 ** 20  # the largest committed input file is ~4 kB; parsing 16 MB takes ~2 s
MAX_DEPTH = 32  # committed files nest 3 deep ([[controller]] -> [controller.parameters] -> a list)
MAX_STRING_CHARS = 4096  # a description, a path (PATH_MAX), a label; summary.json copies the description
MAX_LIST_ITEMS = 10_000  # waypoints take 16 at most; a sweep's values list of 10k is already a huge grid
SHOWN_CHARS = 200  # a refused value longer than this is described, not echoed


INT64 = 2 ** 63  # TOML's integers are 64-bit (TOML 1.0: an integer it cannot hold losslessly is an error)


def is_number(value) -> bool:
    """A finite int (of TOML's 64 bits) or float that is not a bool."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return -INT64 <= value < INT64 if isinstance(value, int) else math.isfinite(value)


def shown(value) -> str:
    """``repr(value)``, or a description of it when that is longer than SHOWN_CHARS (an error line stays
    one short line whatever was given)."""
    if isinstance(value, (str, bytes, list, tuple, dict)) and len(value) > SHOWN_CHARS:
        what = {str: "a string of {} characters", bytes: "{} bytes", list: "a list of {} items",
                tuple: "a list of {} items", dict: "a table of {} keys"}[type(value)]
        return what.format(len(value))
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 600:
        return f"an integer of {value.bit_length()} bits"  # no repr: beyond 4300 digits it raises
    text = repr(value)
    return text if len(text) <= SHOWN_CHARS else f"a {type(value).__name__} of {len(text)} characters"


SAFE_NAME = "1 to 120 letters, digits, '_', '-' or '.'"  # what is_safe_name accepts, for messages


def is_safe_name(value) -> bool:
    """A name usable as a file or folder name: 1 to 120 letters, digits, '_', '-', '.', not '.' or '..'."""
    return isinstance(value, str) and bool(NAME_RE.fullmatch(value)) and value not in (".", "..")


class Checker:
    """Checks on the values of one file; every failure names the file and the key."""

    def __init__(self, path, prefix: str = ""):
        self.path = Path(path)
        self.prefix = prefix  # e.g. "[identify] ", put before every key

    def fail(self, key, expected, got):
        raise ScenarioError(f"{self.path}: {self.prefix}{key}: expected {expected}, got {shown(got)}")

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
        if not (isinstance(value, int) and is_number(value)) or (minimum is not None and value < minimum):
            self.fail(key, "a whole number" + (f" >= {minimum}" if minimum is not None else ""), value)
        return value

    def name(self, value, key, what="a folder-safe name: 1 to 120 letters, digits, '_', '-', '.' (not '.' or '..')"):
        if not is_safe_name(value):
            self.fail(key, what, value)
        return value

    def case_name(self, value, key):
        if not (isinstance(value, str) and CASE_NAME_RE.fullmatch(value) and ".." not in value):
            self.fail(key, "a case name of 1 to 80 letters, digits and '_-.+%=' (no '/' or '..')", value)
        return value


_INTERESTING = re.compile(r"[\[\]{}\"'#]")


def _string_end(text: str, i: int, quote: str) -> int:
    """The index just past the string opening at ``i`` with ``quote`` (a quote character, once or three
    times): a literal string (single quotes) ends at the next such quote, a basic one at the next unescaped
    one; a one-line string also ends at the end of its line (unterminated: tomllib says so)."""
    j = i + len(quote)
    while True:
        k = text.find(quote, j)
        nl = text.find("\n", j) if len(quote) == 1 else -1
        if nl >= 0 and (k < 0 or nl < k):
            return nl
        if k < 0:
            return len(text)
        if quote[0] == "'":
            return k + len(quote)
        slashes = 0
        while text[k - 1 - slashes] == "\\":
            slashes += 1
        if slashes % 2 == 0:
            return k + len(quote)
        j = k + 1


def bracket_depth(text: str) -> tuple[int, int]:
    """(the deepest nesting of [ ] and { } outside strings and comments, the line where it is first
    reached): a scan of the text before any parser sees it, in constant memory."""
    depth = deepest = at = 0
    i, n = 0, len(text)
    while i < n:
        m = _INTERESTING.search(text, i)
        if m is None:
            break
        i = m.start()
        ch = text[i]
        if ch in "[{":
            depth += 1
            if depth > deepest:
                deepest, at = depth, i
            i += 1
        elif ch in "]}":
            depth -= 1
            i += 1
        elif ch == "#":
            nl = text.find("\n", i)
            i = n if nl < 0 else nl + 1
        else:
            i = _string_end(text, i, ch * 3 if text.startswith(ch * 3, i) else ch)
    return deepest, text.count("\n", 0, at) + 1


def check_document(doc: dict, path: Path):
    """Refuse (ScenarioError naming the key and the bound) a parsed document with a table nested deeper than
    MAX_DEPTH, a key or string over MAX_STRING_CHARS, a list over MAX_LIST_ITEMS or an integer beyond 64 bits.
    Iterative: a deep document cannot exhaust the stack here."""
    todo = [((), doc, 0)]
    while todo:
        keys, value, depth = todo.pop()
        where = ".".join(str(k) for k in keys[:6]) + (" ..." if len(keys) > 6 else "")
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{path}: {where}: expected at most {MAX_DEPTH} nested tables or lists")
        if isinstance(value, dict):
            for k, v in value.items():
                if len(k) > MAX_STRING_CHARS:
                    raise ScenarioError(f"{path}: {where or 'top level'}: expected keys of at most "
                                        f"{MAX_STRING_CHARS} characters, got one of {len(k)}")
                todo.append(((*keys, k if len(k) <= 40 else k[:40] + "..."), v, depth + 1))
        elif isinstance(value, list):
            if len(value) > MAX_LIST_ITEMS:
                raise ScenarioError(f"{path}: {where}: expected a list of at most {MAX_LIST_ITEMS} items, got "
                                    f"{len(value)}")
            todo.extend(((*keys, i), v, depth + 1) for i, v in enumerate(value))
        elif isinstance(value, str) and len(value) > MAX_STRING_CHARS:
            raise ScenarioError(f"{path}: {where}: expected a string of at most {MAX_STRING_CHARS} characters, "
                                f"got {len(value)}")
        elif isinstance(value, int) and not isinstance(value, bool) and not -INT64 <= value < INT64:
            raise ScenarioError(f"{path}: {where}: expected an integer of TOML's 64 bits (-2^63 .. 2^63 - 1), got "
                                f"one of {value.bit_length() + 1} bits")


def bounded_text(path, expected: str, error=ScenarioError, encoding: str = "utf-8") -> str:
    """The text of the input file ``path``, read only when it is a regular file of at most MAX_FILE_BYTES
    (a FIFO hung, /dev/zero grew to 24 GB); ``error`` naming the file and ``expected`` otherwise."""
    path = Path(path)
    if not path.is_file():
        if not path.exists():
            raise error(f"{path}: expected {expected}, cannot read it (no such file)")
        raise error(f"{path}: expected {expected}, got {'a folder' if path.is_dir() else 'something that is not a regular file'}")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise error(f"{path}: expected {expected} of at most {MAX_FILE_BYTES // 2 ** 20} MB, got "
                    f"{size / 2 ** 20:.1f} MB")
    try:
        with open(path, "rb") as f:
            return f.read(MAX_FILE_BYTES + 1).decode(encoding)
    except UnicodeDecodeError as exc:
        raise error(f"{path}: expected {expected}, cannot read it (not UTF-8: {str(exc)[:200]})") from None
    except OSError as exc:
        raise error(f"{path}: expected {expected}, cannot read it ({exc.strerror or exc})") from None


def load_toml(path, what: str = "scenario") -> dict:
    """The parsed TOML input file ``path`` (a ``what`` file: scenario, sweep spec, suite, ...); ScenarioError
    naming the file when it is missing, a folder, not TOML or not UTF-8."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: expected a {what} .toml file, got a folder")
    if not path.exists():
        raise ScenarioError(f"{path}: no such {what} file")
    # a FIFO or a device, over 16 MB, unreadable (no permission, /proc/self/mem), not UTF-8: bounded_text's refusals
    text = bounded_text(path, f"a {what} file", ScenarioError, "utf-8-sig")  # a leading BOM read as none
    depth, line = bracket_depth(text)
    if depth > MAX_DEPTH:
        raise ScenarioError(f"{path}: line {line}: expected arrays and inline tables nested at most {MAX_DEPTH} "
                            "deep, got deeper")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {shown(str(exc))}") from None
    except ValueError:  # Python's limit on int(str): an integer of more than 4300 digits
        raise ScenarioError(f"{path}: expected integers of TOML's 64 bits (-2^63 .. 2^63 - 1), got one of more than "
                            f"{sys.get_int_max_str_digits()} digits") from None
    except RecursionError:  # the scan above should make this unreachable
        raise ScenarioError(f"{path}: expected TOML nested at most {MAX_DEPTH} deep, got deeper") from None
    check_document(doc, path)
    return doc
