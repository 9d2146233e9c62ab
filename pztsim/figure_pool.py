"""A scenario's figures drawn in worker processes while its runs go on (``pztsim run``).

Drawing and writing a PNG costs matplotlib 0.25-0.35 s per figure, importing it 0.4-0.9 s: more than the
runs of x_cubic_5mms take together.  ``FigurePool`` starts its workers (``spawn``: a fresh interpreter, no
fork of a process that holds FMUs and threads) when created, so that matplotlib is imported while the
FMUs load and the first run steps; each finished run is handed over at once (``add_run``: its samples
copied into memory, the spooled Trace stays here), the figures of all runs (comparison.png, learning.png)
once the last run is in (``figures``).  The workers return PNG bytes; the caller writes them into its
atomic result folder (``ScenarioResult.write(..., figures=...)``), so a figure that fails leaves no file,
and the worker's exception is raised here, in the caller.  The figures are the same functions' figures
as drawn in-process (pztsim/results.py: ``run_figure``, ``scenario_figure``), byte for byte.

Opt-in (``pztsim run --figure-workers N``): a worker costs about 1 s of CPU of its own (a fresh
interpreter importing pztsim and matplotlib), and on the project's shared 2-core machine the runs with
2 workers were slower than drawing in-process in every measurement (docs/performance.md); it pays only
where cores are idle.
"""

from __future__ import annotations

import io
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from .results import RunData, Runs, run_figure, scenario_figure, scenario_figure_names

WORKERS = 2  # the project's machine has 2 cores; more workers only add imports of matplotlib


class Samples:
    """A run's samples in memory (what the figures read of a Trace: ``columns``, ``column(name)``); picklable."""

    def __init__(self, trace):
        self._cols = {name: trace.column(name) for name in trace.columns}

    @property
    def columns(self) -> list:
        return list(self._cols)

    def column(self, name: str):
        try:
            return self._cols[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; the columns are {self.columns}") from None


def portable(r: RunData) -> RunData:
    """``r`` with its samples in memory, to be sent to a worker."""
    return RunData(r.label, r.metrics, Samples(r.trace), r.warnings)


PARENT_POLL_S = 1.0  # how often a worker looks whether the process that started it is still there


def _leave_with(parent: int) -> None:
    """A worker's watch: once its parent is gone (SIGKILL, SIGHUP: no clean-up ran), the worker leaves too,
    instead of staying for ever with its resource tracker."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os.kill(os.getpid(), signal.SIGKILL)  # nothing of the worker's is worth keeping: its results had no reader


def _warm() -> None:
    """Import what drawing needs (run in each worker as it starts, while the caller's runs go on).  Ctrl-C
    is the caller's to handle (it stops the pool): a worker ignores it instead of printing a traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_leave_with, args=(os.getppid(),), daemon=True, name="pztsim-parent-watch").start()
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends import backend_agg  # noqa: F401

    from . import plots  # noqa: F401


def _png(fig) -> bytes:
    from .plots.style import DPI

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


_REUSE: dict = {}  # a worker's Figures kept for its next run of the same scenario (plots.axis.RunFigures)


def _draw_run(scn, labels, r) -> bytes:
    from .plots import controller_colors

    return _png(run_figure(scn, r.label, r, controller_colors(labels), reuse=_REUSE))


def _draw_scenario(scn, runs, name) -> bytes:
    return _png(scenario_figure(scn, runs, name))


class FigurePool:
    """Worker processes drawing figures; use as a context manager (its exit stops the workers, cancelling
    what is left when the block fails)."""

    def __init__(self, workers: int = WORKERS):
        if workers < 1:
            raise ValueError(f"FigurePool: expected workers >= 1, got {workers}")
        self._pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_warm)
        self._pending: dict = {}  # scenario name -> {file name: future}
        self._runs: dict = {}  # scenario name -> Runs of portable runs
        try:  # the workers start with Ctrl-C ignored (inherited; Python keeps an ignored SIGINT ignored)
            handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
        except ValueError:  # not the main thread: no signal handlers there
            handler = None
        try:
            for _ in range(workers):  # start every worker now: its import overlaps the caller's runs
                self._pool.submit(int)
        finally:
            if handler is not None:
                signal.signal(signal.SIGINT, handler)

    def add_run(self, scn, r: RunData) -> None:
        """Start drawing ``<label>.png`` of a finished run of scenario ``scn``."""
        p = portable(r)
        self._runs.setdefault(scn.name, Runs())[r.label] = p
        labels = [c.label for c in scn.controllers]
        self._pending.setdefault(scn.name, {})[f"{r.label}.png"] = self._pool.submit(_draw_run, scn, labels, p)

    def figures(self, scn) -> dict:
        """{file name: PNG bytes} of every figure of ``scn`` (its runs all added): waits for them; a worker's
        exception is raised here."""
        runs = self._runs.pop(scn.name, Runs())
        pending = self._pending.pop(scn.name, {})
        if runs:
            for name in scenario_figure_names(scn, runs):
                pending[name] = self._pool.submit(_draw_scenario, scn, runs, name)
        return {name: f.result() for name, f in pending.items()}

    def figures_of(self, scn):
        """``figures(scn)`` deferred: a callable for ``ScenarioResult.write`` (it writes the CSVs first)."""
        return lambda: self.figures(scn)

    def close(self, cancel: bool = False) -> None:
        self._pool.shutdown(wait=True, cancel_futures=cancel)

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        self.close(cancel=kind is not None)
        return False
