"""What a run gives back, and how it shows and saves itself.

``RunData`` is one controller's run of a scenario: its samples (a ``Trace``), its metrics per axis and, on
two axes, the contour metrics; ``ScenarioResult`` holds every controller's run of one scenario.  Computing
writes nothing: ``ScenarioResult.write(out)`` writes ``out/<scenario name>/`` (one ``<label>.csv`` per
controller, ``summary.json``, with ``plots`` the figures ``<label>.png``, ``comparison.png`` and, for
repeated moves, ``learning.png``), assembled in a hidden sibling and renamed into place only when complete
(pztsim/atomic.py): a failed write leaves no partial files, an older complete result stays untouched.

summary.json: {"scenario", "description", "file", "step", "stop", "coupling", "delay_steps", "axes": [...],
"runs": {label: metrics}}; a one-axis run's metrics are the keys of pztsim/metrics.py (SI units) with its
"moves"; a two-axis run's are the contour metrics with "axes": {axis: that axis's metrics}.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_folder
from .metrics import compute_metrics, contour_error, contour_metrics, move_metrics, move_summary
from .units import UM


@dataclass
class RunData:
    """One controller's run of a scenario.

    label      the controller's label in the scenario file
    axes       {axis: metrics of that axis} (pztsim/metrics.py keys, SI units, with "moves")
    contour    two axes: the contour metrics; None for one axis
    trace      the samples (pztsim/trace.py): ``trace.column(name)``, ``trace.columns``
    warnings   the instances' log lines that are not plain "ok" messages
    """

    label: str
    axes: dict
    contour: dict | None
    trace: object
    warnings: list

    @property
    def metrics(self) -> dict:
        """The summary.json dict of the run: one axis's metrics, or the contour metrics with "axes"."""
        if self.contour is None:
            return next(iter(self.axes.values()))
        return {**self.contour, "axes": self.axes}

    @property
    def data(self) -> np.ndarray:
        """The samples as a numpy structured array, one field per CSV column (time [s], x_ref [m], ...)."""
        return self.trace.structured()

    def plot(self, title=None, path=None):
        """The run's figure (error, reference, command, friction; moves from the metrics); saved to ``path``
        when given.  (Two-axis runs: ``ScenarioResult.plot``, which has the path.)"""
        from .plots import plot_run

        if self.contour is not None:
            raise ValueError(f"run {self.label!r} is a two-axis run: its figure needs the path; expected "
                             "ScenarioResult.plot(), got RunData.plot()")
        return plot_run(self, title or self.label, path)


def evaluate(scenario, system, label: str, trace, stepped) -> RunData:
    """The metrics of one run of ``system`` (compiled from ``scenario`` for ``label``)."""
    ref = scenario.make_reference()
    t = trace.column("time")
    moving = np.fromiter((ref.moving(tk) for tk in t), dtype=bool, count=len(t))
    moves = ref.moves() if hasattr(ref, "moves") else []
    axes, series = {}, {}
    for axis in system.axes:
        cols = system.axis_columns(axis)
        x_ref, v_ref, x, u, x_true = (trace.column(cols[n]) for n in ("x_ref", "v_ref", "x", "u", "x_true"))
        m = compute_metrics(t, x_ref, v_ref, x, u, moving, stepped.steps, stepped.wall_s, x_true)
        m["moves"] = move_metrics(t, x_ref, x, moves)
        m.update(move_summary(m["moves"]))
        axes[axis], series[axis] = m, (x_ref, v_ref, x, u)
    contour = None
    if scenario.two_axes:
        e = contour_error(ref, series["x"][2], series["y"][2])
        trace.add_column("contour_error", e)
        contour = contour_metrics(t, series, e, ref, stepped.steps, stepped.wall_s)
    warnings = [f"{name}: {line}" for name, lines in stepped.logs.items()
                if system.component(name).role != "reference" for line in lines if not line.startswith("[ok]")]
    return RunData(label, axes, contour, trace, warnings)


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
        return format_table(self.scenario.name, self.runs)

    def write(self, out, plots: bool = True) -> Path:
        """Write ``out/<scenario name>/`` atomically (the module docstring's files); return the folder."""
        with atomic_folder(Path(out), self.scenario.name) as tmp:
            for label, r in self.runs.items():
                r.trace.write_csv(tmp / f"{label}.csv")
            (tmp / "summary.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
            if plots:
                self._figures(tmp)
        self.folder = Path(out) / self.scenario.name
        return self.folder

    def _figures(self, folder: Path) -> None:
        from .plots import plot_learning, plot_run, plot_xy

        scn = self.scenario
        ref = scn.make_reference()
        for label, r in self.runs.items():
            if scn.two_axes:
                plot_xy({label: r}, ref, f"{scn.name}: {label}", folder / f"{label}.png")
            else:
                plot_run(r, f"{scn.name}: {label}", folder / f"{label}.png", reference=ref)
        self.plot(folder / "comparison.png")
        if scn.two_axes:
            return
        moves = {k: r.metrics.get("moves", []) for k, r in self.runs.items()}
        if max(len(m) for m in moves.values()) > 2:
            plot_learning(moves, f"{scn.name}: error per move", folder / "learning.png", kind=scn.reference_kind)


def _um(v, digits=2):
    return f"{v / UM:.{digits}f}" if v is not None else "-"


def aligned(head: list, rows: list) -> str:
    """A terminal table: the first two columns (names) left-aligned, the numbers right-aligned, each column as
    wide as its widest cell."""
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]

    def line(r):
        return "  ".join(str(v).ljust(w) if i < 2 else str(v).rjust(w) for i, (v, w) in enumerate(zip(r, widths)))

    return "\n".join([line(head), "-" * len(line(head)), *map(line, rows)])


def format_table(name: str, runs: dict) -> str:
    """The terminal table of one scenario's runs ({label: RunData}; µm, V/s, s)."""
    if any(r.contour is not None for r in runs.values()):
        return _format_xy_table(name, runs)
    head = ["scenario", "controller", "max|e| µm", "move 1 µm", "moves 2+ µm", "rms µm", "steady µm", "moving µm",
            "reversal µm", "TV(u) V/s", "wall s"]
    rows = []
    for label, r in runs.items():
        m = r.metrics
        rows.append([name, label, _um(m["max_abs_error_m"]), _um(m.get("first_move_max_error_m")),
                     _um(m.get("later_moves_max_error_m")), _um(m["rms_error_m"]), _um(m["steady_state_error_m"], 3),
                     _um(m["max_moving_error_m"]), _um(m["reversal_peak_m"]), f"{m['control_tv_V_per_s']:.2f}",
                     f"{m['wall_s']:.2f}"])
    return aligned(head, rows)


def _format_xy_table(name: str, runs: dict) -> str:
    head = ["scenario", "controller", "contour max µm", "rms µm", "glitch µm", "corner µm", "x max µm", "y max µm",
            "steady x/y µm", "wall s"]
    rows = []
    for label, r in runs.items():
        m = r.contour
        steady = f"{_um(m['steady_state_error_m']['x'])}/{_um(m['steady_state_error_m']['y'])}"
        rows.append([name, label, _um(m["max_contour_error_m"]), _um(m["rms_contour_error_m"]),
                     _um(m["quadrant_glitch_m"]), _um(m["corner_error_m"]), _um(m["max_axis_error_m"]["x"]),
                     _um(m["max_axis_error_m"]["y"]), steady, f"{m['wall_s']:.2f}"])
    return aligned(head, rows)
