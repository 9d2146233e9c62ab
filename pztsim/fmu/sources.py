"""Where the project's files are, in a source checkout and in an installed wheel, and where FMUs are built.

The FMU sources (plant_src/, controller_src/, fmu_common/), the committed identifications (data/) and the
scenario files (scenarios/) ship with the package: the helper packages as the importable packages they
are (pztstage_model, pztctl, fmu_common, the shim's C source as fmu_common's package data), the rest as
package data under ``pztsim/_files/`` (pyproject.toml).  ``project_file("plant_src/PZTStage.py")`` names a
file by its path in the checkout and finds it in either layout.

FMUs are built, unless a folder is named (``--fmu-dir``, ``--out``), into a per-user cache,
``$XDG_CACHE_HOME/pztsim/fmus/<digest>/`` (``~/.cache`` when unset), keyed by the digest of every FMU
source, of the builder and of the Python and pythonfmu that build them: never into site-packages, and a
changed source gets a folder of its own.  Each FMU records the digest of its own sources
(``fmu_digest``); an FMU in any folder is current when that record matches, however old its file is.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[2]
INSTALLED = Path(__file__).resolve().parents[1] / "_files"
# the helper packages bundled into FMUs: their path in the checkout -> the importable package
PACKAGES = {"plant_src/pztstage_model": "pztstage_model", "controller_src/pztctl": "pztctl",
            "fmu_common": "fmu_common"}
BUILDERS = ("pztsim/fmu/build.py", "pztsim/fmu/model_description.py", "pztsim/fmu/native.py",
            "pztsim/fmu/documentation.py",
            "fmu_common/native/fmi2_status_shim.c")


def in_checkout() -> bool:
    """Running from a source checkout (an editable install or the repository on sys.path)."""
    return (CHECKOUT / "pyproject.toml").is_file() and (CHECKOUT / "plant_src").is_dir()


def _package_dir(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(f"the package {name} is not installed")
    return Path(next(iter(spec.submodule_search_locations)))


def project_file(rel: str) -> Path:
    """The file or folder at ``rel`` (its path in the checkout: "plant_src/PZTStage.py", "data/identified",
    "fmu_common/native/fmi2_status_shim.c", "scenarios/suites/default.toml") in this installation."""
    if in_checkout():
        return CHECKOUT / rel
    for prefix, package in PACKAGES.items():
        if rel == prefix or rel.startswith(prefix + "/"):
            return _package_dir(package) / rel[len(prefix):].lstrip("/")
    if rel.startswith("pztsim/"):
        return Path(__file__).resolve().parents[1] / rel[len("pztsim/"):]
    return INSTALLED / rel


def _files(rel: str) -> list[Path]:
    p = project_file(rel)
    return sorted(f for f in p.rglob("*.py") if "__pycache__" not in f.parts) if p.is_dir() else [p]


def _digest(rels, extra: str = "") -> str:
    import pythonfmu

    h = hashlib.sha256(f"{sys.version_info[:2]} pythonfmu {pythonfmu.__version__} {extra}".encode())
    for rel in rels:
        base = project_file(rel)
        for f in _files(rel):
            name = f"{rel}/{f.relative_to(base)}" if base.is_dir() else rel
            h.update(name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def fmu_digest(script: str, packages) -> str:
    """The digest of one FMU's sources (its script, its packages) and of the builder."""
    return _digest([script, *packages, *BUILDERS])


def sources_digest() -> str:
    """The digest of every project FMU's sources and of the builder: the name of the cache folder."""
    from ..registry import FMUS

    rels = sorted({r for f in FMUS.values() for r in (f.script, *f.packages)})
    return _digest([*rels, *BUILDERS])


def cache_root() -> Path:
    """XDG_CACHE_HOME/pztsim/fmus; ~/.cache/... when XDG_CACHE_HOME is unset, empty or relative (the XDG Base
    Directory specification: a relative path is invalid and ignored; it made a cache in every working folder)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):
        base = str(Path.home() / ".cache")
    return Path(base) / "pztsim" / "fmus"


def default_fmu_dir() -> Path:
    """Where FMUs are built when no folder is named: the per-user cache folder of these sources."""
    return cache_root() / sources_digest()
