"""examples/quickstart.ipynb runs as written: its code cells, in order, in a fresh Python process (what a
notebook kernel does with them), from a folder of its own."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import clean_env

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "quickstart.ipynb"


def test_the_notebook_is_a_notebook():
    nb = json.loads(NOTEBOOK.read_text())
    assert nb["nbformat"] == 4
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert len(code) >= 5 and all(c["outputs"] == [] for c in code)  # committed without outputs


@pytest.mark.fmu
@pytest.mark.slow
def test_the_quickstart_notebook_runs(tmp_path):
    nb = json.loads(NOTEBOOK.read_text())
    source = "\n\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    # as a kernel runs it: the main module is no file (python -c), so that Dask's spawned workers do not run it
    # again; a notebook displays the value of a cell's last expression, python just evaluates it
    env = dict(clean_env(), MPLBACKEND="Agg", XDG_CACHE_HOME=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", source], cwd=tmp_path, capture_output=True, text=True, env=env,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "pid-karnopp" in proc.stdout and "fat" in proc.stdout and "sweep quickstart_sweep" in proc.stdout
