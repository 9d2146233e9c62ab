"""Issue 12, the master under faults (``pztsim run`` in subprocesses):

- Ctrl-C (SIGINT) exits 130 with one line "interrupted" and leaves nothing half-written;
- the hidden partial folder a killed run (SIGKILL) leaves is removed by the next run into that folder;
- two runs into one --out at the same time both succeed;
- a user FMU without a binary for this platform is exit 2 with one line;
- results are streamed: the peak memory of a run does not grow with its length beyond the few columns the
  metrics and figures keep (a one-hour run at 400 Hz stays far below 400 MB).
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.fmu

LONG = textwrap.dedent("""\
    name = "{name}"
    [run]
    step = 0.0025
    [plant]
    preset = "x"
    [trajectory]
    kind = "sine"
    amplitude = 0.001
    frequency = 0.5
    cycles = {cycles}
    offset = 0.0
    dwell = 0.5
    [[controller]]
    label = "pid"
    fmu = "PIDController"
    [[controller]]
    label = "fat"
    fmu = "FATController"
    """)


def scenario(tmp_path, name="faults", cycles=400):
    """A sine run long enough (800 s simulated, tens of seconds of wall time per controller) that a
    signal sent a few seconds in always finds it in the stepping loop, on any machine."""
    path = tmp_path / f"{name}.toml"
    path.write_text(LONG.format(name=name, cycles=cycles))
    return path


def start(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "pztsim.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def run_args(scn, out, fmus):
    return ["run", scn, "--out", out, "--fmu-dir", fmus, "--no-progress", "--no-plots"]


def hidden(out: Path):
    return sorted(p.name for p in Path(out).iterdir() if p.name.startswith(".")) if Path(out).exists() else []


@pytest.mark.parametrize("delay", [1.5, 3.0, 5.0])
def test_ctrl_c_exits_130_with_one_line_and_leaves_nothing(project_fmus, tmp_path, delay):
    out = tmp_path / "out"
    proc = start(run_args(scenario(tmp_path), out, project_fmus))
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, stderr[-3000:])
    assert stderr.strip().splitlines() == ["pztsim run: interrupted"], stderr[-3000:]
    assert not (out / "faults").exists() and hidden(out) == []


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_exits_143_with_one_line_and_leaves_nothing(project_fmus, tmp_path, sig):
    """SIGTERM (a job scheduler's, `kill`'s) ended the process at once: a staging folder with some CSVs stayed in
    --out (which `report` listed) and unpacked FMUs in the temporary folder.  It is held and raised like Ctrl-C
    now, with the same clean-up.  So is SIGHUP (a closed terminal, a dropped ssh session: exit 129 and the same
    leftovers before), with exit 128 + 1."""
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    tmp.mkdir()
    proc = start(run_args(scenario(tmp_path), out, project_fmus), env={**os.environ, "TMPDIR": str(tmp)})
    time.sleep(3.0)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, (proc.returncode, stderr[-3000:])
    assert stderr.strip().splitlines() == [f"pztsim run: terminated ({sig.name})"], stderr[-3000:]
    assert not (out / "faults").exists() and hidden(out) == []
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("sig, code, said", [(signal.SIGINT, 130, "interrupted"),
                                              (signal.SIGTERM, 143, "terminated (SIGTERM)")])
def test_a_second_signal_stops_a_user_fmu_that_never_returns(pgain_fmu, project_fmus, tmp_path, sig, code, said):
    """A user's controller whose doStep never returns (here: from t = 0.5 s on): the first signal is held until the
    step returns, which it never does, so pztsim could not be stopped (the hunt: still running 11 minutes after
    three Ctrl-C).  A second signal raises at once inside the FMU's Python; the run ends as interrupted, with
    the unpacked FMUs removed."""
    scn = tmp_path / "hang.toml"
    scn.write_text(LONG.format(name="hang", cycles=4).split("[[controller]]")[0]
                   + f'[[controller]]\nlabel = "mine"\nfmu = "{pgain_fmu}"\n[controller.parameters]\nhang_at = 0.5\n')
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    tmp.mkdir()
    proc = start(run_args(scn, out, project_fmus), env={**os.environ, "TMPDIR": str(tmp)})
    time.sleep(4.0)  # stuck in the step at 0.5 s by now
    proc.send_signal(sig)
    time.sleep(1.0)
    assert proc.poll() is None  # the first signal waits for the step
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, (proc.returncode, stderr[-3000:])
    assert stderr.strip().splitlines() == [f"pztsim run: {said}"], stderr[-3000:]
    assert not (out / "hang").exists() and hidden(out) == [] and list(tmp.iterdir()) == []


def test_a_user_fmu_that_calls_os_exit_fails_the_run_with_one_line(pgain_fmu, project_fmus, tmp_path):
    """A user's controller that calls os._exit(0) in a doStep (its Python runs in pztsim's process) ended pztsim
    with exit 0, no output and no result. The call is refused inside the FMU: the run fails, exit 1, one line."""
    scn = tmp_path / "leaves.toml"
    scn.write_text(LONG.format(name="leaves", cycles=1).split("[[controller]]")[0]
                   + f'[[controller]]\nlabel = "mine"\nfmu = "{pgain_fmu}"\n[controller.parameters]\nexit_at = 0.5\n')
    out = tmp_path / "out"
    proc = start(run_args(scn, out, project_fmus))
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1, (proc.returncode, stderr[-3000:])
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pztsim run: failed: mine: fmi2DoStep failed") and \
        "os._exit(0)" in lines[0] and "refused" in lines[0], stderr[-3000:]
    assert not (out / "leaves").exists() and hidden(out) == []


def test_a_killed_run_leaves_nothing_and_stale_partial_folders_are_removed_by_the_next_run(project_fmus, tmp_path):
    """The samples are spooled to an anonymous file while the loop runs, so a run killed in the stepping loop
    leaves nothing in --out; the folder a run killed while writing leaves (a hidden .<name>.tmp.<pid>.<hex>)
    and the older naming (tempfile.mkdtemp) are removed by the next run into the same --out."""
    out = tmp_path / "out"
    scn = scenario(tmp_path)
    proc = start(run_args(scn, out, project_fmus))
    time.sleep(4.0)  # in the stepping loop
    proc.kill()
    proc.wait(timeout=60)
    assert hidden(out) == [] and not (out / "faults").exists()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    killed = out / f".faults.tmp.{int(dead.stdout)}.0123abcd"  # a writer whose process is gone
    killed.mkdir(parents=True)
    (killed / "fat.csv").write_text("time\n0\n")
    legacy = out / ".faults.k3j9x_2a"
    legacy.mkdir()
    (legacy / "fat.csv").write_text("time\n0\n")
    old = time.time() - 3600
    os.utime(legacy, (old, old))
    short = scenario(tmp_path, name="faults", cycles=1)
    proc = start(run_args(short, out, project_fmus))
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr[-3000:]
    assert hidden(out) == []
    assert sorted(p.name for p in (out / "faults").iterdir()) == ["fat.csv", "pid.csv", "summary.json"]


def test_concurrent_runs_into_one_out_both_succeed(project_fmus, tmp_path):
    out = tmp_path / "out"
    scn = scenario(tmp_path, cycles=1)
    for _ in range(3):
        procs = [start(run_args(scn, out, project_fmus)) for _ in range(2)]
        results = [p.communicate(timeout=300) for p in procs]
        for p, (_, err) in zip(procs, results):
            assert p.returncode == 0, err[-3000:]
        assert hidden(out) == []
        assert sorted(p.name for p in (out / "faults").iterdir()) == ["fat.csv", "pid.csv", "summary.json"]


def test_a_user_fmu_without_a_binary_for_this_platform_is_a_one_line_user_error(pgain_fmu, project_fmus, tmp_path):
    fmu = tmp_path / "NoLinux.fmu"
    with zipfile.ZipFile(pgain_fmu) as zin, zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                zout.writestr(info, zin.read(info.filename))
    scn = tmp_path / "user.toml"
    scn.write_text(LONG.format(name="user", cycles=1).split("[[controller]]")[0]
                   + '[[controller]]\nlabel = "mine"\nfmu = "NoLinux.fmu"\n')
    proc = start(run_args(scn, tmp_path / "out", project_fmus))
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2, stderr[-3000:]
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "no binary for this platform (binaries/linux64/PGainController.so)" in lines[0], lines


PEAK = textwrap.dedent("""\
    import resource, sys
    from pztsim.cli import main
    code = main(sys.argv[1:])
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)  # kB
    sys.exit(code)
    """)


def _peak_kb(args):
    proc = subprocess.run([sys.executable, "-c", PEAK, *map(str, args)], capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return int(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_results_are_streamed_memory_does_not_grow_with_the_run(project_fmus, tmp_path):
    """A 10x longer run (22 s -> 202 s of simulated time; 8.8k -> 81k samples per controller) may add only
    what the kept columns need (9 of 14 columns, 81k samples: 6 MB) plus slack, not the full data and its
    copies (before issue 12: ~4 copies of 14 columns)."""
    short = _peak_kb(run_args(scenario(tmp_path, "short", cycles=10), tmp_path / "out", project_fmus))
    long = _peak_kb(run_args(scenario(tmp_path, "long", cycles=100), tmp_path / "out", project_fmus))
    assert long - short < 20_000, (short, long)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_during_identify_is_an_interrupt_not_a_failed_fmu(project_fmus, tmp_path, sig):
    """identify stepped the plant without master.deferred_interrupt: SIGTERM was "failed: plant: fmi2GetReal
    failed with status fatal ... Terminated()" (exit 1).  Now it is held like a run's: exit 128 + N, one line."""
    out = tmp_path / "out"
    proc = start(["identify", ROOT / "data" / "identify" / "x_axis.toml", "--out", out, "--fmu-dir", project_fmus,
                  "--no-progress"])
    time.sleep(4.0)  # in the ramps (the whole identification takes about a minute)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    said = "interrupted" if sig == signal.SIGINT else f"terminated ({sig.name})"
    assert proc.returncode == 128 + sig, (proc.returncode, stderr[-3000:])
    assert stderr.strip().splitlines() == [f"pztsim identify: {said}"], stderr[-3000:]
    assert not out.exists() or not any(out.rglob("*.json"))
