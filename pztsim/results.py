"""What a run gives back, and how it shows and saves itself.

``RunData`` is one controller's run of a scenario: its samples (a ``Trace``), its metrics per axis and, on
two axes, the contour metrics; ``ScenarioResult`` holds every controller's run of one scenario.  Computing
writes nothing: ``ScenarioResult.write(out)`` writes ``out/<scenario name>/`` (one ``<label>.csv`` per
controller, ``summary.json``, with ``plots`` the figures ``<label>.png``, ``comparison.png`` and, for
repeated moves, ``learning.png``), assembled in a hidden sibling and renamed into place only when complete
(pztsim/atomic.py): a failed write leaves no partial files, an older complete result stays untouched.

summary.json: {"scenario", "description", "file", "step", "stop", "coupling", "delay_steps", "axes": [...],
"runs": {label: metrics}}; every run's metrics have the same keys, one axis or two (pztsim/metrics.py,
SI units): the whole run's, with "axes": {axis: that axis's metrics}.

This module is the one place that knows how many axes a run has: ``evaluate`` builds the metrics, and the
figures are chosen here (the contours for two axes); every other reader takes the keys as they are.
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_folder
from .metrics import (REST_LIMIT_M, SATURATION_LIMIT_S, axis_metrics, contour_error, contour_metrics,
                      run_metrics)
from .system import column_name
from .units import UM, fixed


@dataclass
class RunData:
    """One controller's run of a scenario.

    label      the controller's label in the scenario file
    metrics    summary.json's dict of the run (pztsim/metrics.py: the whole run's keys, "axes" per axis; SI)
    trace      the samples (pztsim/trace.py): ``trace.column(name)``, ``trace.columns``
    warnings   the instances' log lines that are not plain "ok" messages
    """

    label: str
    metrics: dict
    trace: object
    warnings: list

    @property
    def axes(self) -> list:
        """The axes of the run, in order: ["x"], ["y"] or ["x", "y"]."""
        return list(self.metrics["axes"])

    @property
    def data(self) -> np.ndarray:
        """The samples as a numpy structured array, one field per CSV column (time [s], x_ref [m], x [m],
        x_u [V], ...: pztsim/system.py's naming rule)."""
        return self.trace.structured()

    def column(self, axis: str, quantity: str) -> np.ndarray:
        """One axis's samples of ``quantity`` by its single-axis name (x_ref, v_ref, x, x_true, u, F_hat, ...)."""
        return self.trace.column(column_name(axis, quantity))

    def to_pandas(self):
        """The samples as a pandas DataFrame, one column per CSV column ("time" first), as python-control's
        TimeResponseData.to_pandas gives it.  Needs pandas (``pip install "pztsim[pandas]"``)."""
        try:
            import pandas
        except ImportError:
            raise ImportError("RunData.to_pandas needs pandas; expected it installed "
                              "(pip install \"pztsim[pandas]\")") from None
        return pandas.DataFrame({c: self.trace.column(c) for c in self.trace.columns})

    def plot(self, title=None, path=None, reference=None):
        """The run's figure (error, reference, command, friction per axis; moves from the metrics); saved to
        ``path`` when given.  (The X-Y contours of a two-axis run: ``ScenarioResult.plot``, which has the path.)"""
        from .plots import plot_run

        if len(self.axes) > 1:
            raise ValueError(f"run {self.label!r} is a two-axis run: its figure needs the path; expected "
                             "ScenarioResult.plot(), got RunData.plot()")
        return plot_run(self, title or self.label, path, reference=reference)


def evaluate(scenario, system, label: str, trace, stepped) -> RunData:
    """The metrics of one run of ``system`` (compiled from ``scenario`` for ``label``).  The one place that
    builds results: one axis or two give the same keys (pztsim/metrics.py)."""
    ref = scenario.make_reference()
    t = trace.column("time")
    moving = np.fromiter((ref.moving(tk) for tk in t), dtype=bool, count=len(t))
    moves = ref.moves() if hasattr(ref, "moves") else []
    axes, series = {}, {}
    for axis in system.axes:
        cols = system.axis_columns(axis)
        x_ref, v_ref, x, u, x_true = (trace.column(cols[n]) for n in ("x_ref", "v_ref", "x", "u", "x_true"))
        axes[axis] = axis_metrics(t, x_ref, v_ref, x, u, moving, moves, x_true, ref,
                                  u_max=scenario.axes[axis].plant["u_max"])
        series[axis] = (x_ref, v_ref, x, u)
    contour = None
    if scenario.two_axes:
        e = contour_error(ref, series["x"][2], series["y"][2])
        trace.add_column("contour_error", e)
        contour = contour_metrics(t, series, e, ref)
    warnings = [f"{name}: {line}" for name, lines in stepped.logs.items()
                if system.component(name).role != "reference" for line in lines if not line.startswith("[ok]")]
    return RunData(label, run_metrics(axes, contour, stepped.steps, stepped.wall_s), trace, warnings)


class Runs(dict):
    """{label: RunData}; a label that is not there is a KeyError naming the labels that are."""

    def __missing__(self, label):
        raise KeyError(f"no run labelled {label!r}; the runs are {list(self)}")


@dataclass
class ScenarioResult:
    """What ``pztsim.run`` returns: the scenario, ``runs[label]`` per controller, and the folder written."""

    scenario: object
    runs: Runs = field(default_factory=Runs)
    folder: Path | None = None

    def summary(self) -> dict:
        """The content of summary.json."""
        s = self.scenario
        return {"scenario": s.name, "description": s.description, "file": str(s.path), "step": s.step,
                "stop": s.stop, "coupling": s.coupling, "delay_steps": s.delay_steps, "axes": list(s.axes),
                "runs": {label: r.metrics for label, r in self.runs.items()}}

    def plot(self, path=None):
        """All controllers compared (errors, reference and commands, or the contours); saved to ``path`` when
        given."""
        from .plots import plot_comparison, plot_xy

        scn = self.scenario
        if scn.two_axes:
            return plot_xy(self.runs, scn.make_reference(), f"{scn.name}: contours compared", path)
        return plot_comparison(self.runs, f"{scn.name}: controllers compared", path, reference=scn.make_reference())

    def table(self) -> str:
        """The terminal table of the runs (um, V/s, s)."""
        quanta = {a.plant.get("encoder_resolution") for a in self.scenario.axes.values()}
        return format_table(self.scenario.name, self.runs, quanta.pop() if len(quanta) == 1 else None)

    def write(self, out, plots: bool = True, figures=None) -> Path:
        """Write ``out/<scenario name>/`` atomically (the module docstring's files); return the folder.
        ``figures``: {file name: PNG bytes} drawn elsewhere (pztsim/figure_pool.py: in worker processes
        while the runs went on), or a callable returning them (called once the CSVs are written), written
        instead of drawing them here; with ``plots`` False it is ignored."""
        from .apiargs import path

        path("ScenarioResult.write", "out", out)
        with atomic_folder(Path(out), self.scenario.name) as tmp:
            for label, r in self.runs.items():
                r.trace.write_csv(tmp / f"{label}.csv")
            (tmp / "summary.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
            if plots and figures is not None:
                for name, png in (figures() if callable(figures) else figures).items():
                    (tmp / name).write_bytes(png)
            elif plots:
                self._figures(tmp)
        self.folder = Path(out) / self.scenario.name
        return self.folder

    def _figures(self, folder: Path) -> None:
        from .plots import controller_colors

        colors = controller_colors(self.runs)  # each run keeps its colour of comparison.png
        reuse = {}  # one Figure for every run's figure (plots.axis.RunFigures)
        for label, r in self.runs.items():
            run_figure(self.scenario, label, r, colors, folder / f"{label}.png", reuse=reuse)
        for name in scenario_figure_names(self.scenario, self.runs):
            scenario_figure(self.scenario, self.runs, name, folder / name)


def run_figure(scn, label: str, r: RunData, colors: dict, path=None, reuse=None):
    """The figure of one run (``<label>.png``): the X-Y contours of a two-axis run, else plot_run.
    ``reuse``: a dict kept across the calls of one scenario's runs, in which a one-axis run's Figure is
    kept for the next run (plots.axis.RunFigures: the same figure in less time)."""
    from .plots import plot_xy
    from .plots.axis import RunFigures

    ref = scn.make_reference()
    if scn.two_axes:
        return plot_xy({label: r}, ref, f"{scn.name}: {label}", path, colors=colors)
    reuse = {} if reuse is None else reuse
    figures = reuse.setdefault((scn.name, tuple(sorted(colors.items()))), RunFigures(ref, colors))
    return figures.plot(r, f"{scn.name}: {label}", path)


def scenario_figure_names(scn, runs: dict) -> list:
    """The file names of the figures of all runs together: comparison.png, and learning.png for one axis
    and more than two moves."""
    if scn.two_axes or max(len(r.metrics["moves"]) for r in runs.values()) <= 2:
        return ["comparison.png"]
    return ["comparison.png", "learning.png"]


def scenario_figure(scn, runs: dict, name: str, path=None):
    """One of ``scenario_figure_names``: the controllers compared, or the error per move."""
    from .plots import plot_learning

    if name == "comparison.png":
        return ScenarioResult(scn, runs).plot(path)
    if name == "learning.png":
        moves = {k: r.metrics["moves"] for k, r in runs.items()}
        return plot_learning(moves, f"{scn.name}: error per move", path, kind=scn.reference_kind)
    raise ValueError(f"scenario_figure: expected one of {scenario_figure_names(scn, runs)}, got {name!r}")


def _um(v, digits=2):
    return f"{v / UM:.{digits}f}" if v is not None else "-"


def aligned(head: list, rows: list) -> str:
    """A terminal table: the first two columns (names) left-aligned, the numbers right-aligned, each column as
    wide as its widest cell."""
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]

    def line(r):
        return "  ".join(str(v).ljust(w) if i < 2 else str(v).rjust(w) for i, (v, w) in enumerate(zip(r, widths)))

    return "\n".join([line(head), "-" * len(line(head)), *map(line, rows)])


TABLE_LEGEND = ("max|e|: the largest axis error |x_ref - x| (x the encoder reading) over the run; move 1, "
                "moves 2+: the same within move 1 and over the later moves; rms: root mean square of e; at rest: "
                "max|e| over the final 0.25 s at rest, in encoder counts of {quantum} (so {quantum} is one count); "
                "reversal: max|e| within 50 ms of a velocity reversal; contour: the largest distance of (x, y) from "
                "the path (two axes); regulates: NO when the rest error is over {rest:g} µm or u stays at u_max for "
                "over {sat:g} s (metrics.regulation); -: does not apply to this run")


def format_table(name: str, runs: dict, quantum: float | None = None) -> str:
    """The terminal table of one scenario's runs ({label: RunData}; µm, V/s, s), the same columns for one axis
    or two, and a legend line below (``quantum`` the encoder step [m], written into it)."""
    head = ["scenario", "controller", "max|e| µm", "move 1 µm", "moves 2+ µm", "rms µm", "at rest µm",
            "reversal µm", "contour µm", "TV(u) V/s", "wall s", "regulates"]
    rows = []
    for label, r in runs.items():
        m = r.metrics
        rows.append([name, label, _um(m["max_abs_error_m"]), _um(m["first_move_max_error_m"]),
                     _um(m["later_moves_max_error_m"]), _um(m["rms_error_m"]), _um(m["steady_state_error_m"], 3),
                     _um(m["reversal_peak_m"]), _um(m["max_contour_error_m"]), fixed(m['control_tv_V_per_s'], 2),
                     f"{m['wall_s']:.2f}", _regulates(m)])
    q = "the encoder's step" if not quantum else f"{quantum / UM:g} µm"
    legend = TABLE_LEGEND.format(quantum=q, rest=REST_LIMIT_M / UM, sat=SATURATION_LIMIT_S)
    return aligned(head, rows) + _not_regulating(runs) + "\n" + textwrap.fill(legend, 110)


def _regulates(m) -> str:
    return "-" if m.get("regulates") is None else ("yes" if m["regulates"] else "NO")


def _not_regulating(runs: dict) -> str:
    """The lines under the table naming each run's axis whose loop does not regulate (metrics.regulation)."""
    out = []
    for label, r in runs.items():
        for axis, m in r.metrics["axes"].items():
            if m.get("regulates") is False:
                out.append(f"\nNOT REGULATING: {label} ({axis}): rest error {m['steady_state_error_m'] / UM:.1f} µm "
                           f"(limit {REST_LIMIT_M / UM:g}), command at u_max for {m['saturated_s']:.2f} s "
                           f"(limit {SATURATION_LIMIT_S:g} s)")
    return "".join(out)
