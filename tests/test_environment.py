"""The process's environment as users' machines have it: closed or narrow output streams, XDG_CACHE_HOME.  (A
full disk, resource limits and other PID namespaces were tried by a hunt: docs/changelog.md, "the environment".)"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

pytestmark = pytest.mark.fmu

SCN = ROOT / "scenarios" / "x_cubic_5mms.toml"


def _run(tmp_path, project_fmus, redirect="", env=None):
    out = tmp_path / "out"
    command = (f'exec "{sys.executable}" -m pztsim.cli run "{SCN}" --only fat --no-plots --out "{out}" '
               f'--fmu-dir "{project_fmus}" {redirect}')
    proc = subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})
    return proc, out / "x_cubic_5mms"


def test_a_closed_stderr_is_no_failure(project_fmus, tmp_path):
    """`2>&-`: sys.stderr is None, and the progress bar's AttributeError failed the run (exit 1) with no word."""
    proc, folder = _run(tmp_path, project_fmus, "2>&-")
    assert proc.returncode == 0 and (folder / "summary.json").is_file(), proc.stdout[-2000:]


def test_an_ascii_stdout_gets_the_tables_escaped(project_fmus, tmp_path):
    """PYTHONIOENCODING=ascii: the table's µ was a UnicodeEncodeError traceback, exit 1 after the results were
    written."""
    proc, folder = _run(tmp_path, project_fmus, env={"PYTHONIOENCODING": "ascii"})
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr[-2000:]
    assert "max|e| \\xb5m" in proc.stdout and (folder / "summary.json").is_file()


@pytest.mark.parametrize("value", ["relcache", "", None])
def test_a_relative_xdg_cache_home_is_ignored(monkeypatch, value):
    """The XDG Base Directory specification: a relative XDG_CACHE_HOME is invalid and ignored (it made a cache in
    every working folder)."""
    from pztsim.fmu.sources import cache_root

    if value is None:
        monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    else:
        monkeypatch.setenv("XDG_CACHE_HOME", value)
    assert cache_root() == Path.home() / ".cache" / "pztsim" / "fmus"
    monkeypatch.setenv("XDG_CACHE_HOME", "/somewhere/absolute")
    assert cache_root() == Path("/somewhere/absolute/pztsim/fmus")


def _fresh(project_fmus, tmp_path, name="PIDController"):
    """An FmuModel of its own (a copy of the file: the per-process cache of loaded FMUs is not involved)."""
    from pztsim.fmi import FmuModel

    copy = tmp_path / f"{name}.fmu"
    copy.write_bytes((project_fmus / f"{name}.fmu").read_bytes())
    return FmuModel(copy)


def test_a_full_temporary_folder_is_named_not_blamed_on_the_fmu(project_fmus, tmp_path, monkeypatch):
    """TMPDIR with 300 kB free: "its binary for this platform does not load ... (pztsim build)", exit 2, and a
    half-unpacked folder left in TMPDIR.  Now the machine's cause, exit 1, and nothing left."""
    import errno
    import tempfile

    import pztsim.fmi as fmi
    from pztsim.errors import MachineError

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))

    def full(filename, unzipdir=None):
        (Path(unzipdir) / "binaries").mkdir()
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fmi, "extract", full)
    model = _fresh(project_fmus, tmp_path)
    inst = fmi.FmuInstance(model, "x")
    with pytest.raises(MachineError, match=rf"cannot be loaded on this machine now: the temporary folder {tmp} is "
                                           r"full \(.*No space left on device\)"):
        inst.instantiate(0.0)
    assert list(tmp.iterdir()) == []


def test_a_deleted_working_folder_is_named(project_fmus, tmp_path, monkeypatch):
    """The working folder removed under the process (fmpy asks for it when it loads an FMU): it was blamed on the
    FMU's binary too."""
    import pztsim.fmi as fmi
    from pztsim.errors import MachineError

    model = _fresh(project_fmus, tmp_path)
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    inst = fmi.FmuInstance(model, "x")
    try:
        with pytest.raises(MachineError, match="the working folder no longer exists"):
            inst.instantiate(0.0)
    finally:
        inst.close()
        model.cleanup()


@pytest.mark.parametrize("error, said", [
    (MemoryError(), "pztsim scenarios: failed: out of memory (a limit such as ulimit -v, or the machine's)"),
    (OSError(28, "No space left on device"), "pztsim scenarios: failed: [Errno 28] No space left on device "
                                             "(writing to the temporary folder "),
], ids=["MemoryError", "ENOSPC"])
def test_what_the_machine_lacks_is_one_line(monkeypatch, capsys, error, said):
    """ulimit -v: a MemoryError traceback; a full disk: "[Errno 28] No space left on device", naming nothing."""
    import pztsim.cli as cli

    def fail(args):
        raise error

    monkeypatch.setattr(cli, "cmd_scenarios", fail)
    assert cli.main(["scenarios"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(said) and err.count("\n") == 1, err
