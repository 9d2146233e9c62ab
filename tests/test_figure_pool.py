"""The figures drawn in worker processes (pztsim/figure_pool.py): the same PNG bytes as drawn in-process,
a worker's failure raised in the caller with no result folder written, and the CLI's run with figures; one
Figure reused for every run of a scenario (plots.axis.RunFigures) gives each run's fresh figure's bytes.

A short run on the plain back end (no FMUs)."""

from pathlib import Path

import pytest

import pztsim
from pztsim.figure_pool import FigurePool, portable
from pztsim.results import RunData

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cubic():
    scn = pztsim.load_scenario(ROOT / "scenarios" / "x_cubic_5mms.toml").only("pid-karnopp", "fat")
    return pztsim.run(scn.with_overrides(run={"stop": 1.2}), backend="plain")


def test_the_workers_figures_are_the_in_process_figures_byte_for_byte(cubic, tmp_path):
    cubic.write(tmp_path / "here", plots=True)
    with FigurePool(2) as pool:
        for r in cubic.runs.values():
            pool.add_run(cubic.scenario, r)
        figures = pool.figures(cubic.scenario)
    assert sorted(figures) == ["comparison.png", "fat.png", "pid-karnopp.png"]
    folder = cubic.write(tmp_path / "pool", plots=True, figures=figures)
    here = tmp_path / "here" / cubic.scenario.name
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in here.iterdir())
    for name, png in figures.items():
        assert png == (here / name).read_bytes(), name


def test_a_reused_figure_is_each_runs_fresh_figure_byte_for_byte(cubic):
    import io

    from pztsim.plots.axis import RunFigures, plot_run

    def png(fig):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        return buf.getvalue()

    ref = cubic.scenario.make_reference()
    colors = {"pid-karnopp": "#1f77b4", "fat": "#ff7f0e"}
    reused = RunFigures(ref, colors)
    for label in ("fat", "pid-karnopp", "fat"):  # F_hat and f_hat panels come and go
        r = cubic.runs[label]
        assert png(reused.plot(r, label)) == png(plot_run(r, label, reference=ref, colors=colors)), label


def test_a_workers_failure_is_raised_here_and_writes_no_result(cubic, tmp_path):
    r = cubic.runs["fat"]
    broken = RunData(r.label, {**r.metrics, "axes": {"q": r.metrics["axes"]["x"]}}, portable(r).trace, [])
    with FigurePool(1) as pool:
        pool.add_run(cubic.scenario, broken)
        with pytest.raises(KeyError, match="q_x_ref|no column"):
            cubic.write(tmp_path, plots=True, figures=pool.figures_of(cubic.scenario))
    assert not (tmp_path / cubic.scenario.name).exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no hidden partial folder either


@pytest.mark.parametrize("workers", ["0", "2"])
def test_pztsim_run_writes_every_figure(project_fmus, tmp_path, capsys, workers):
    from pztsim.cli import main

    scn = ROOT / "scenarios" / "x_cubic_5mms.toml"
    assert main(["run", str(scn), "--out", str(tmp_path), "--fmu-dir", str(project_fmus), "--no-progress",
                 "--only", "pid-karnopp", "--only", "fat", "--set", "run.stop=1.2", "--figure-workers", workers]) == 0
    folder = tmp_path / "x_cubic_5mms"
    assert sorted(p.name for p in folder.glob("*.png")) == ["comparison.png", "fat.png", "pid-karnopp.png"]
    assert all(p.stat().st_size > 10_000 for p in folder.glob("*.png"))


def test_ctrl_c_with_figure_workers_exits_130_with_one_line_and_leaves_nothing(project_fmus, tmp_path):
    """The workers ignore Ctrl-C (the caller stops them): one line on stderr, no folder, no hidden one."""
    import signal
    import subprocess
    import sys
    import time

    scn = ROOT / "scenarios" / "x_cubic_5mms.toml"
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pztsim.cli", "run", str(scn), "--out", str(out), "--fmu-dir",
                             str(project_fmus), "--no-progress", "--figure-workers", "2", "--set", "run.stop=400"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # the workers started, the first run stepping
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, stderr[-3000:])
    assert stderr.strip().splitlines() == ["pztsim run: interrupted"], stderr[-3000:]
    assert not out.exists() or list(out.iterdir()) == []


def test_the_workers_leave_when_their_parent_is_killed(project_fmus, tmp_path):
    """SIGKILL (or SIGHUP before it was handled) of `pztsim run --figure-workers 2`: no clean-up runs, and the
    two workers and multiprocessing's resource tracker stayed for ever with parent pid 1.  Each worker now
    watches its parent and leaves within a second or two of its death (the tracker with them)."""
    import signal
    import subprocess
    import sys
    import time

    import psutil

    scn = ROOT / "scenarios" / "x_cubic_5mms.toml"
    proc = subprocess.Popen([sys.executable, "-m", "pztsim.cli", "run", str(scn), "--out", str(tmp_path / "out"),
                             "--fmu-dir", str(project_fmus), "--no-progress", "--figure-workers", "2", "--set",
                             "run.stop=400"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(children) < 3:  # two workers and the resource tracker
            time.sleep(0.5)
            children = psutil.Process(proc.pid).children(recursive=True)
        assert len(children) >= 3, children
        time.sleep(2.0)  # the workers' initializers ran
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        gone, alive = psutil.wait_procs(children, timeout=20)
        assert alive == [], [p.cmdline() for p in alive]
    finally:  # what this test started, by pid
        if proc.poll() is None:
            proc.kill()
        for p in children:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass
