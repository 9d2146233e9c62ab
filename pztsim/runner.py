"""Running scenarios: the library behind ``pztsim run`` (and ``pztsim.run``).

``run(scenario)`` validates the scenario, resolves (and, for project FMUs, builds) the FMUs, runs every
controller through the master and returns a ``ScenarioResult``: per controller label the summary.json
metrics and the samples as a numpy structured array.  Nothing is written unless ``out`` is given; then,
per scenario, ``out/<name>/`` holds ``<label>.csv`` per controller, ``summary.json``, and with
``plots=True`` ``<label>.png`` and ``comparison.png``.  The folder is assembled in a hidden sibling and
renamed into place only when every run of the scenario has succeeded (pztsim/atomic.py): a failed run
leaves no partial files, and an older complete result of the same scenario stays untouched.

Library rules: these functions raise (ScenarioError/UserError for the user's mistakes, FmuError for a
failed simulation, BuildError for a failed build, OSError for a failed write) and never print; the CLI
(pztsim/cli.py) prints, shows progress and maps exceptions onto exit codes.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_folder
from .build import DEFAULT_OUT, FMUS, ensure_built
from .errors import ScenarioError, UserError
from .fmi import FmuInstance, FmuModel
from .master import Axis, RunResult, controller_interface, run_axes, run_closed_loop, trajectory_parameters
from .metrics import compute_metrics, move_metrics
from .scenario import Scenario, check_fmu_parameters, check_project_controller, load_scenario
from .units import UM
from .xy import XYScenario

BACKENDS = ("fmu", "plain")


@dataclass
class RunData:
    """One controller's run of a scenario.

    label      the controller's label in the scenario file
    metrics    the summary.json dict of the run (keys in pztsim/metrics.py; SI units)
    data       numpy structured array, one field per CSV column (time [s], x_ref [m], v_ref [m/s], ...)
    warnings   the plant's and the controller's log lines that are not plain "ok" messages
    result     the master's RunResult (the same samples as a 2-D array with ``columns``)
    """

    label: str
    metrics: dict
    data: np.ndarray
    warnings: list
    result: RunResult

    def plot(self, title=None, path=None):
        """The run's figure (position, error, command, friction); saved to ``path`` when given.
        (Two-axis runs: ``ScenarioResult.plot``.)"""
        from .plots import plot_run

        return plot_run(self.result, title or self.label, path)


@dataclass
class ScenarioResult:
    """What ``run`` returns: the scenario, ``runs[label]`` per controller, and the folder written (or None)."""

    scenario: Scenario
    runs: dict = field(default_factory=dict)
    folder: Path | None = None

    def summary(self) -> dict:
        """The content of summary.json."""
        s = self.scenario
        return {"scenario": s.name, "description": s.description, "file": str(s.path), "step": s.step,
                "stop": s.stop, "coupling": s.coupling, "delay_steps": s.delay_steps,
                "runs": {label: r.metrics for label, r in self.runs.items()}}

    def plot(self, path=None):
        """All controllers' errors and commands compared; saved to ``path`` when given."""
        from .plots import plot_comparison, plot_xy

        results = {k: r.result for k, r in self.runs.items()}
        if isinstance(self.scenario, XYScenario):
            return plot_xy(results, self.scenario.make_path(), f"{self.scenario.name}: contours", path)
        return plot_comparison(results, f"{self.scenario.name}: controllers compared", path)


# --- FMUs ----------------------------------------------------------------------------------------------
_MODELS: dict = {}  # (resolved path, mtime, size) -> FmuModel: each FMU file loaded (extracted) once per process


def load_model(path: Path) -> FmuModel:
    """The FmuModel of ``path``, loaded once per process (a rebuilt file is loaded again)."""
    path = Path(path).resolve()
    try:
        st = path.stat()
    except OSError:
        raise UserError(f"FMU {path} does not exist") from None
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _MODELS:
        _MODELS[key] = FmuModel(path)
    return _MODELS[key]


def resolve_controller_fmu(scn: Scenario, fmu: str, fmu_dir: Path) -> Path:
    if fmu in FMUS:
        return Path(fmu_dir) / f"{fmu}.fmu"
    path = Path(fmu)
    if not path.is_absolute():
        path = (scn.path.parent / path).resolve()
    if path.suffix != ".fmu" or not path.is_file():
        raise ScenarioError(f"{scn.path}: [[controller]] fmu: expected a project FMU name ({', '.join(FMUS)}) or the "
                            f"path of an existing .fmu file, got {fmu!r}")
    return path


class Prepared:
    """A scenario with its FMUs loaded and every controller's interface and parameters checked.

    Single-axis scenarios step TrajectoryGenerator, the controller and PZTStage; two-axis scenarios
    (pztsim/xy.py) PathGenerator and, per axis, the controller and a PZTStage."""

    def __init__(self, scn, fmu_dir: Path, backend: str):
        self.scn = scn
        self.backend = backend
        self.xy = isinstance(scn, XYScenario)
        self.ref_fmu = "PathGenerator" if self.xy else "TrajectoryGenerator"
        self.controllers = []
        params_of = (lambda spec: list(spec.parameters.values())) if self.xy else (lambda spec: [spec.parameters])
        if backend == "plain":
            from .plain import component_class

            for spec in scn.controllers:
                if spec.fmu not in FMUS:
                    raise UserError(f"{scn.path}: [[controller]] {spec.label}: the plain back end runs project "
                                    f"controllers only, got fmu = {spec.fmu!r}")
                component_class(spec.fmu)
                for params in params_of(spec):
                    check_project_controller(scn, spec.label, spec.fmu, params)
                self.controllers.append((spec, spec.fmu))
            return
        self.plant = load_model(Path(fmu_dir) / "PZTStage.fmu")
        self.traj = load_model(Path(fmu_dir) / f"{self.ref_fmu}.fmu")
        for spec in scn.controllers:
            model = load_model(resolve_controller_fmu(scn, spec.fmu, fmu_dir))
            controller_interface(model.names, model.path)
            for params in params_of(spec):
                check_fmu_parameters(scn, spec.label, model, params)
                check_project_controller(scn, spec.label, spec.fmu, params)
            self.controllers.append((spec, model))
        plant_known = set(self.plant.names("parameter"))
        for plant in (scn.plants.values() if self.xy else [scn.plant]):
            for k in plant:
                if k not in plant_known:
                    raise ScenarioError(f"{scn.path}: plant parameter {k}: not a parameter of {self.plant.path.name}; "
                                        "rebuild the FMUs (pztsim build)")

    def instance(self, what, name):
        if self.backend == "plain":
            from .plain import PlainInstance

            return PlainInstance(what, name)
        return FmuInstance(what, name)

    def instances(self, ctrl, label):
        """(trajectory, controller, plant) instances of this back end for one single-axis run."""
        traj = self.ref_fmu if self.backend == "plain" else self.traj
        plant = "PZTStage" if self.backend == "plain" else self.plant
        return self.instance(traj, "trajectory"), self.instance(ctrl, label), self.instance(plant, "plant")


PROJECT_CONTROLLERS = ("FATController", "PIDController")


def controller_parameters(scn, fmu: str, parameters: dict) -> dict:
    """The parameters a controller instance gets: the scenario's, and with ``coupling = "jacobi"`` the
    one-step delay compensation of the project's controllers switched on unless the scenario sets it
    (a Jacobi master delays the command by one step: docs/controllers.md, "Delayed masters")."""
    if scn.coupling == "jacobi" and fmu in PROJECT_CONTROLLERS and "delay_compensation" not in parameters:
        return dict(parameters, delay_compensation=1)
    return dict(parameters)


def writable_dir(path: Path, what: str) -> Path:
    """Create ``path`` if needed and prove it writable, or raise UserError naming it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise UserError(f"{what} {path}: expected a writable folder ({exc.strerror or exc})") from None
    return path


def _as_scenario(s):
    return s if isinstance(s, (Scenario, XYScenario)) else load_scenario(s)


def prepare(scenarios, fmu_dir=None, *, backend: str = "fmu", build: bool = True, log=None) -> list[Prepared]:
    """Validate every scenario (paths or Scenario objects), build what is missing, load and check FMUs."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    scenarios = [_as_scenario(s) for s in scenarios]
    names = [s.name for s in scenarios]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ScenarioError(f"scenario names {sorted(dup)} appear more than once; results would overwrite each other")
    if backend == "fmu":
        for s in scenarios:  # user FMUs exist? (before any build)
            for c in s.controllers:
                resolve_controller_fmu(s, c.fmu, fmu_dir)
        if build:
            refs = {"PathGenerator" if isinstance(s, XYScenario) else "TrajectoryGenerator" for s in scenarios}
            needed = {"PZTStage", *refs} | {c.fmu for s in scenarios for c in s.controllers if c.fmu in FMUS}
            writable_dir(fmu_dir, "--fmu-dir")
            ensure_built(sorted(needed), fmu_dir, log=log)
    return [Prepared(s, fmu_dir, backend) for s in scenarios]


class CsvSink:
    """A master ``sink`` that writes the samples to a CSV as they come: the header, then the rows, exactly
    as ``np.savetxt(path, data, delimiter=",", header=..., comments="", fmt=CSV_FORMAT)`` writes them."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._f = open(self.path, "w")
        self._header = False

    def __call__(self, columns, rows):
        if not self._header:
            self._f.write(",".join(columns) + "\n")
            self._header = True
        np.savetxt(self._f, rows, delimiter=",", fmt=CSV_FORMAT)

    def close(self):
        self._f.close()


CSV_FORMAT = "%.12g"


def run_prepared(prep: Prepared, progress=None, csv_dir: Path | None = None, keep_data: bool = True) -> ScenarioResult:
    """Run every controller of a prepared scenario.  ``progress(desc=..., total=...)`` makes a bar.

    ``csv_dir``: write ``<label>.csv`` there while each run goes (streamed); ``keep_data=False``: keep only
    the columns the metrics and figures need (``RunData.data`` is None then): for long runs.  Two-axis
    runs always keep their data (the contour error is computed from the whole run) and write their CSV
    when the run ends."""
    scn = prep.scn
    result = ScenarioResult(scn)
    for spec, ctrl in prep.controllers:
        bar = progress(desc=f"{scn.name}/{spec.label}", total=scn.n_steps) if progress else None
        try:
            if prep.xy:
                run = _run_xy(prep, spec, ctrl, bar)
                if csv_dir is not None:
                    sink = CsvSink(Path(csv_dir) / f"{spec.label}.csv")
                    try:
                        sink(run.result.columns, run.result.data)
                    finally:
                        sink.close()
            else:
                run = _run_single(prep, spec, ctrl, bar, csv_dir, keep_data)
        finally:
            if bar is not None:
                bar.close()
        result.runs[spec.label] = run
    return result


def _warnings(res, label):
    return ([f"plant: {line}" for line in res.plant_log if not line.startswith("[ok]")]
            + [f"{label}: {line}" for line in res.controller_log if not line.startswith("[ok]")])


def _run_single(prep, spec, ctrl, bar, csv_dir, keep_data) -> RunData:
    scn = prep.scn
    traj_i, ctrl_i, plant_i = prep.instances(ctrl, spec.label)
    sink = CsvSink(Path(csv_dir) / f"{spec.label}.csv") if csv_dir is not None else None
    try:
        res = run_closed_loop(traj=traj_i, ctrl=ctrl_i, plant=plant_i, plant_params=scn.plant,
                              traj_params=trajectory_parameters(scn.trajectory_kind, scn.trajectory),
                              ctrl_params=controller_parameters(scn, spec.fmu, spec.parameters), step=scn.step,
                              n_steps=scn.n_steps, coupling=scn.coupling, delay_steps=scn.delay_steps,
                              progress=bar.update if bar is not None else None, sink=sink, keep_data=keep_data)
    finally:
        if sink is not None:
            sink.close()
    traj = scn.make_trajectory()
    t = res.column("time")
    moving = np.fromiter((traj.moving(tk) for tk in t), dtype=bool, count=len(t))
    metrics = compute_metrics(t, res.column("x_ref"), res.column("v_ref"), res.column("x"), res.column("u"),
                              moving, res.steps, res.wall_s)
    metrics["moves"] = move_metrics(t, res.column("x_ref"), res.column("x"), traj.moves())
    data = res.structured() if res.data is not None else None
    return RunData(spec.label, metrics, data, _warnings(res, spec.label), res)


def _run_xy(prep, spec, ctrl, bar) -> RunData:
    from .xy import contour_metrics

    scn = prep.scn
    plant = "PZTStage" if prep.backend == "plain" else prep.plant
    axes = [Axis(a, prep.instance(ctrl, f"{spec.label}_{a}"), prep.instance(plant, f"plant_{a}"),
                 controller_parameters(scn, spec.fmu, spec.parameters[a]), scn.plants[a],
                 (f"{a}_ref", f"v{a}_ref", f"a{a}_ref"), a) for a in ("x", "y")]
    traj = prep.instance(prep.ref_fmu if prep.backend == "plain" else prep.traj, "path")
    res = run_axes(traj=traj, traj_params=scn.path_parameters(), axes=axes, step=scn.step, n_steps=scn.n_steps,
                   coupling=scn.coupling, delay_steps=scn.delay_steps,
                   progress=bar.update if bar is not None else None)
    c = res.column
    metrics, contour = contour_metrics(c("time"), c("x_ref"), c("y_ref"), c("x_v_ref"), c("y_v_ref"), c("x"), c("y"),
                                       c("x_u"), c("y_u"), scn.make_path(), res.steps, res.wall_s)
    res.columns.append("contour_error")
    res.data = np.column_stack([res.data, contour])
    return RunData(spec.label, metrics, res.structured(), _warnings(res, spec.label), res)


def _write_rest(result: ScenarioResult, folder: Path, plots: bool) -> None:
    """summary.json and the figures into ``folder``."""
    scn = result.scenario
    (folder / "summary.json").write_text(json.dumps(result.summary(), indent=2) + "\n")
    if plots and isinstance(scn, XYScenario):
        from .plots import plot_xy

        path = scn.make_path()
        for label, r in result.runs.items():
            plot_xy({label: r.result}, path, f"{scn.name}: {label}", folder / f"{label}.png")
        plot_xy({k: r.result for k, r in result.runs.items()}, path, f"{scn.name}: contours compared",
                folder / "comparison.png")
    elif plots:
        from .plots import plot_comparison, plot_learning, plot_run

        for label, r in result.runs.items():
            plot_run(r.result, f"{scn.name}: {label}", folder / f"{label}.png")
        plot_comparison({k: r.result for k, r in result.runs.items()}, f"{scn.name}: controllers compared",
                        folder / "comparison.png")
        if max(len(r.metrics.get("moves", [])) for r in result.runs.values()) > 2:
            plot_learning({k: r.metrics["moves"] for k, r in result.runs.items()},
                          f"{scn.name}: error per move", folder / "learning.png")


def write_results(result: ScenarioResult, out: Path, plots=True) -> Path:
    """Write ``out/<scenario name>/`` atomically (the files of the module docstring) from a result that
    kept its data; return the folder."""
    scn = result.scenario
    with atomic_folder(out, scn.name) as tmp:
        for label, r in result.runs.items():
            sink = CsvSink(tmp / f"{label}.csv")
            try:
                sink(r.result.columns, r.result.data)
            finally:
                sink.close()
        _write_rest(result, tmp, plots)
    result.folder = Path(out) / scn.name
    return result.folder


def run_into(prep: Prepared, out: Path, *, plots=True, progress=None, keep_data=False) -> ScenarioResult:
    """Run a prepared scenario straight into ``out/<name>/``: the CSVs are written while the runs go (into
    the hidden folder that becomes ``out/<name>/`` when every run has succeeded), and with
    ``keep_data=False`` only the columns the metrics and figures need stay in memory (a one-hour run at
    400 Hz needs tens of MB, not GB)."""
    scn = prep.scn
    with atomic_folder(out, scn.name) as tmp:
        result = run_prepared(prep, progress=progress, csv_dir=tmp, keep_data=keep_data)
        _write_rest(result, tmp, plots)
    result.folder = Path(out) / scn.name
    return result


def run(scenario, *, fmu_dir=None, out=None, plots=False, progress=None, backend="fmu", build=True,
        log=None) -> ScenarioResult:
    """Run one scenario with each of its controllers and return the results.

    Parameters
    ----------
    scenario : str, Path or Scenario
        A scenario TOML file (see README "Scenario files") or a ``Scenario`` from ``load_scenario``.
    fmu_dir : path, optional
        Where the project FMUs are (default: the project's ``fmus/``); missing or stale ones are built
        there first unless ``build=False``.
    out : path, optional
        Results folder: when given, ``out/<scenario name>/`` gets exactly the files ``pztsim run`` writes
        (CSV per controller, summary.json, and the figures when ``plots``); when None nothing is written.
    plots : bool
        Write the PNG figures (only with ``out``).
    progress : callable, optional
        ``progress(desc=str, total=int)`` returning an object with ``update(n)`` and ``close()`` (tqdm fits).
    backend : "fmu" or "plain"
        "fmu": the FMUs through fmpy (the default); "plain": the same components as Python classes.
    log : callable, optional
        Called with one line of text for each FMU built on the way.

    Returns
    -------
    ScenarioResult
        ``result.runs[label].metrics`` is summary.json's dict for that controller (SI units: m, s, V/s);
        ``result.runs[label].data`` a numpy structured array with the CSV's columns.

    Raises
    ------
    ScenarioError / UserError (the user's mistake: file, key, expected), FmuError (a failed simulation),
    BuildError (a failed FMU build), OSError (a failed write).
    """
    prep = prepare([scenario], fmu_dir, backend=backend, build=build, log=log)[0]
    if out is not None:
        writable_dir(out, "out")
    if out is not None:
        return run_into(prep, Path(out), plots=plots, progress=progress, keep_data=True)
    return run_prepared(prep, progress=progress)


def format_table(name: str, metrics: dict) -> str:
    """The terminal table of one scenario's runs (um, V/s, s)."""
    if metrics and "max_contour_error_m" in next(iter(metrics.values())):
        return _format_xy_table(name, metrics)
    head = (f"{'scenario':<18} {'controller':<14} {'max|e| um':>10} {'rms um':>8} {'steady um':>10} "
            f"{'moving um':>10} {'reversal um':>12} {'TV(u) V/s':>10} {'wall s':>7}")
    lines = [head, "-" * len(head)]
    for label, m in metrics.items():
        rev = f"{m['reversal_peak_m'] / UM:12.2f}" if m["reversal_peak_m"] is not None else f"{'-':>12}"
        lines.append(f"{name:<18} {label:<14} {m['max_abs_error_m'] / UM:10.2f} {m['rms_error_m'] / UM:8.2f} "
                     f"{m['steady_state_error_m'] / UM:10.3f} {m['max_moving_error_m'] / UM:10.2f} {rev} "
                     f"{m['control_tv_V_per_s']:10.2f} {m['wall_s']:7.2f}")
    return "\n".join(lines)


def _format_xy_table(name: str, metrics: dict) -> str:
    um = lambda v: f"{v / UM:.2f}" if v is not None else "-"  # noqa: E731
    head = (f"{'scenario':<20} {'controller':<14} {'contour max um':>14} {'rms um':>7} {'glitch um':>9} "
            f"{'corner um':>9} {'x max um':>9} {'y max um':>9} {'steady x/y um':>14} {'wall s':>7}")
    lines = [head, "-" * len(head)]
    for label, m in metrics.items():
        steady = f"{um(m['steady_state_error_m']['x'])}/{um(m['steady_state_error_m']['y'])}"
        lines.append(f"{name:<20} {label:<14} {um(m['max_contour_error_m']):>14} {um(m['rms_contour_error_m']):>7} "
                     f"{um(m['quadrant_glitch_m']):>9} {um(m['corner_error_m']):>9} "
                     f"{um(m['max_axis_error_m']['x']):>9} {um(m['max_axis_error_m']['y']):>9} {steady:>14} "
                     f"{m['wall_s']:7.2f}")
    return "\n".join(lines)
