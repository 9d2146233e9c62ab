"""argparse types shared by the command line (cli.py) and the benchmarks' scripts (benchmarks/_args.py)."""

from __future__ import annotations

import argparse


def path_text(text: str) -> str:
    """A file or folder option: any non-empty text (``--out ""`` would be the working folder, unasked)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a file or folder path, got {text!r}")
    return text


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def bounded_int(lo: int, hi: int, why: str = ""):
    """An argparse type: a whole number in lo .. hi (``why``: what the upper bound protects, for the message)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = lo - 1
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected a whole number in {lo} .. {hi}{why}, got {text[:40]!r}")
        return value

    parse.__name__ = f"whole number in {lo} .. {hi}"
    return parse


# an option with one of these metavars names a file or folder: it takes ``path_text`` unless it has a type
PATH_METAVARS = ("DIR", "FILE", "PATH")


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit 2), not the usage block; an option whose
    metavar names a file or folder (DIR, FILE, FILE.csv, ...) refuses an empty path."""

    def add_argument(self, *names, **kwargs):
        metavar = kwargs.get("metavar")
        if ("type" not in kwargs and isinstance(metavar, str)  # options and positionals (`export-cross-check ""`
                and metavar.partition(".")[0].endswith(PATH_METAVARS)):  # wrote into the working folder)
            kwargs["type"] = path_text
        return super().add_argument(*names, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
