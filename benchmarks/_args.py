"""Command-line pieces shared by the benchmark scripts."""

from __future__ import annotations

import argparse
from pathlib import Path

from pztsim.argtypes import positive_float, positive_int  # noqa: F401  (the scripts import them from here)
from pztsim.fmu.build import DEFAULT_OUT


def parser(doc: str, fmu_dir: bool = True) -> argparse.ArgumentParser:
    """A parser described by the first line of ``doc``, with ``--fmu-dir`` unless not ``fmu_dir``."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    if fmu_dir:
        ap.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help="where the project FMUs are (built there when missing; default: the per-user cache, "
                             "%(default)s)")
    return ap
