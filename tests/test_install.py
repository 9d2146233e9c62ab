"""A plain install runs every command from any folder: the wheel, installed into a fresh virtual environment,
runs the main job from an empty folder (the FMUs built into the per-user cache, never into site-packages),
and `pztsim build --out DIR` resolves DIR against the working folder."""

import importlib.metadata
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import clean_env

ROOT = Path(__file__).resolve().parents[1]
DEPENDENCIES = ("fmpy", "pythonfmu", "numpy", "scipy", "matplotlib", "tqdm", "dask", "distributed")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the fresh environment's bin folder, an environment for its commands)."""
    root = tmp_path_factory.mktemp("wheel")
    env = clean_env()
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(root / "dist"), str(ROOT)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    wheel = next((root / "dist").glob("pztsim-*.whl"))
    subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True, env=env)
    pins = root / "constraints.txt"  # the versions of this environment: no new download, the same behaviour
    pins.write_text("".join(f"{n}=={importlib.metadata.version(n)}\n" for n in DEPENDENCIES))
    pip = [str(root / "venv" / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check"]
    proc = subprocess.run([*pip, "-c", str(pins), str(wheel)], capture_output=True, text=True, env=env, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_env = dict(env, XDG_CACHE_HOME=str(root / "cache"), MPLBACKEND="Agg")
    return root / "venv" / "bin", run_env, root


@pytest.mark.slow
@pytest.mark.fmu
def test_the_wheel_runs_the_main_job_from_an_empty_folder(installed, tmp_path):
    bin_dir, env, root = installed
    work = tmp_path / "empty"
    work.mkdir()
    version = subprocess.run([str(bin_dir / "pztsim"), "--version"], capture_output=True, text=True, env=env, cwd=work)
    assert version.returncode == 0 and version.stdout.startswith("pztsim "), version.stderr
    proc = subprocess.run([str(bin_dir / "pztsim"), "run", str(ROOT / "scenarios" / "x_cubic_5mms.toml"), "--no-progress"],
                          capture_output=True, text=True, env=env, cwd=work, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    folder = work / "results" / "x_cubic_5mms"
    assert {"fat.csv", "pid-karnopp.csv", "summary.json", "comparison.png"} <= {p.name for p in folder.iterdir()}
    cache = list((root / "cache" / "pztsim" / "fmus").glob("*/PZTStage.fmu"))
    assert len(cache) == 1  # built into the per-user cache, keyed by the sources' digest
    site = Path(subprocess.run([str(bin_dir / "python"), "-c", "import pztsim, pathlib; "
                                "print(pathlib.Path(pztsim.__file__).parents[1])"],
                               capture_output=True, text=True, env=env, cwd=work).stdout.strip())
    assert not list(site.rglob("*.fmu"))  # never into site-packages
    # the same FMUs again: current (the digest they record), not rebuilt
    again = subprocess.run([str(bin_dir / "pztsim"), "run", str(ROOT / "scenarios" / "x_cubic_5mms.toml"), "--no-progress",
                            "--no-plots", "--only", "fat", "--out", "again"], capture_output=True, text=True, env=env,
                           cwd=work, timeout=600)
    assert again.returncode == 0 and "building" not in again.stderr, again.stderr


@pytest.mark.slow
@pytest.mark.fmu
def test_build_out_is_relative_to_the_working_folder_and_prebuilt_fmus_are_accepted(installed, tmp_path):
    bin_dir, env, _ = installed
    work = tmp_path / "w"
    work.mkdir()
    proc = subprocess.run([str(bin_dir / "pztsim"), "build", "--out", "mine", "--fmu", "PZTStage", "--fmu",
                           "TrajectoryGenerator", "--fmu", "PIDController"],
                          capture_output=True, text=True, env=env, cwd=work, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert (work / "mine" / "PZTStage.fmu").is_file()
    scn = work / "s.toml"
    scn.write_text((ROOT / "scenarios" / "x_cubic_5mms.toml").read_text())
    proc = subprocess.run([str(bin_dir / "pztsim"), "run", "s.toml", "--fmu-dir", "mine", "--only", "pid-karnopp",
                           "--no-plots", "--no-progress"], capture_output=True, text=True, env=env, cwd=work, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "building" not in proc.stderr  # the prebuilt FMUs of these sources are current, whatever their age
    assert (work / "results" / "x_cubic_5mms" / "pid-karnopp.csv").is_file()
