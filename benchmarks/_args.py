"""Command-line pieces shared by the benchmark scripts."""

from __future__ import annotations

import argparse
from pathlib import Path

from pztsim.build import DEFAULT_OUT


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def parser(doc: str, fmu_dir: bool = True) -> argparse.ArgumentParser:
    """A parser described by the first line of ``doc``, with ``--fmu-dir`` unless not ``fmu_dir``."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    if fmu_dir:
        ap.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help="where the project FMUs are (built there when missing; default: fmus/)")
    return ap
