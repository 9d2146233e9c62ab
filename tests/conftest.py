"""Shared fixtures.  FMUs are built through a subprocess (`python -m pztsim.cli build`), never in the
test process: importing a slave script here would make later FMU instances run that import instead of
the packaged copy."""

import importlib.metadata
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
# each axis's FAT feedback in the committed feedthrough files (docs/controllers.md 4.13: pid-tuned's Kp and KD as k0
# and k1, Q11 ~ k0^2, y's own mass; 4.14: the damping estimate at 300 Hz); the Jacobi file keeps Table 1's
FAT_FEEDBACK = {"x": {"k0": 17480.0, "k1": 43.6, "f_vd": 300.0, "Q11": 7.16e6},
                "y": {"m": 0.40, "k0": 40720.0, "k1": 118.9, "f_vd": 300.0, "Q11": 3.886e7}}


def compile_c_host(directory: Path, source: str, *libs: str) -> Path:
    """Compile ``source`` into ``directory/host`` with the system C compiler (skips without one)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler on this machine")
    (directory / "host.c").write_text(source)
    subprocess.run([cc, "-O1", "-o", str(directory / "host"), str(directory / "host.c"), *libs], check=True,
                   capture_output=True)
    return directory / "host"


def run_ssp_cli(ssp, observe, out, tool="libcosim"):
    """``pztsim run-ssp SSP --with TOOL --observe ... --out OUT`` in a subprocess; the CSV's columns as arrays."""
    import csv

    import numpy as np

    cmd = [sys.executable, "-m", "pztsim.cli", "run-ssp", str(ssp), "--with", tool, "--out", str(out)]
    for o in observe:
        cmd += ["--observe", o]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with open(out) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def build_fmus(out: Path, names=None) -> Path:
    cmd = [sys.executable, "-m", "pztsim.cli", "build", "--out", str(out)]
    for n in names or []:
        cmd += ["--fmu", n]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"pztsim build failed:\n{proc.stdout}\n{proc.stderr}")
    return out


@pytest.fixture(scope="session")
def project_fmus(tmp_path_factory) -> Path:
    """Every project FMU, built fresh once per test session."""
    return build_fmus(tmp_path_factory.mktemp("project_fmus"))


@pytest.fixture(scope="session")
def pgain_fmu(tmp_path_factory) -> Path:
    """tests/fmu_src/PGainController.py built as a user's own controller FMU."""
    out = tmp_path_factory.mktemp("user_fmus")
    code = ("import sys; from pathlib import Path; from pztsim.fmu.build import FmuSpec, build_one; "
            "print(build_one(FmuSpec('PGainController', Path(sys.argv[1]), ()), Path(sys.argv[2])))")
    subprocess.run([sys.executable, "-c", code, str(ROOT / "tests" / "fmu_src" / "PGainController.py"), str(out)],
                   check=True, capture_output=True)
    return out / "PGainController.fmu"


# --- a fresh virtual environment without pztsim (tests/test_standalone.py, tests/test_reliability.py) -------
HOST_PACKAGES = ("fmpy", "pythonfmu", "numpy", "scipy")


def clean_env():
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


@pytest.fixture(scope="session")
def bare_python(tmp_path_factory):
    """A fresh virtual environment with only fmpy, pythonfmu, numpy and scipy; its python executable."""
    root = tmp_path_factory.mktemp("bare_env")
    subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True, cwd=root, env=clean_env())
    py = root / "venv" / "bin" / "python"
    pins = [f"{name}=={importlib.metadata.version(name)}" for name in HOST_PACKAGES]
    proc = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", *pins],
                          capture_output=True, text=True, cwd=root, env=clean_env(), timeout=1200)
    if proc.returncode != 0:
        pytest.fail(f"could not create the bare environment (pip install {' '.join(pins)}):\n{proc.stderr[-2000:]}")
    return py
