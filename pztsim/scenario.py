"""Scenario files: one validated ``Scenario`` for one axis or the two axes of the X-Y table.

One axis (SI units throughout)::

    name = "x_cubic_5mms"            # optional, default: the file's stem
    description = "..."
    model = "data/identified/x_axis.json"   # optional: the controllers' friction model (pztsim/models.py);
                                     #   default: the committed identification of the plant's preset
    [run]         step = 0.0025, stop = <s, default: end of the reference>, coupling, delay_steps
    [plant]       preset = "x" | "y", then any PZTStage parameter by its FMU name (the plant's truth)
    [trajectory]  kind = "cubic" | "sine" (pztsim/references.py)
    [[controller]] label, fmu (a project FMU name or a path to an .fmu), [controller.parameters]
    [identify]    read by `pztsim identify` only (pztsim/identification/plan.py validates it)

Two axes: ``[axes.x]`` and ``[axes.y]`` instead of ``[plant]`` and a top-level ``model``, and ``[path]``
instead of ``[trajectory]``::

    [axes.x.plant]                 preset = "x" (default for x), any PZTStage parameter  (likewise y)
    [axes.y]  model = "..."        optional: that axis's controllers' friction model (default: its preset's)
    [axes.y.controllers.<label>]   that controller's parameters on the y axis (over [controller.parameters])
    [path]                         kind = "circle" | "polyline"
    [[controller]]                 one controller per axis: the same FMU on both

The project's controllers (PIDController, FATController) get the identified friction model of their axis
for the parameters their law uses (Fc, Fs, vs, sigma2 per direction; f_max for eq (8)), then the file's
own parameters over it.  Their parameters are validated by their law when the file is loaded; a user
FMU's parameter names are checked against its modelDescription.xml once it is at hand (pztsim/runner.py).

Every problem raises ScenarioError with one line: the file, the key, what was expected and what was
found.  Unknown keys are errors.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from pztstage_model.model import ParameterError, validate_parameters
from pztstage_model.presets import PARAMETERS as PLANT_PARAMETERS, PRESETS

from .checks import Checker, load_toml, shown
from .errors import ScenarioError
from . import plausibility
from .models import default_model_file, load_model, resolve_model_file
from .references import KINDS, extent, reference_table
from .scenario_controllers import ControllerSpec, controller_specs

COUPLINGS = ("feedthrough", "jacobi")
AXES = ("x", "y")
RUN_KEYS = {"step", "stop", "coupling", "delay_steps"}
MAX_DELAY_S = 1.0  # a computation delay of 1 s is 400 samples of the 400 Hz loop: far past any stable loop
ONE_AXIS_KEYS = {"name", "description", "model", "run", "plant", "trajectory", "controller", "identify"}
TWO_AXIS_KEYS = {"name", "description", "run", "axes", "path", "controller"}
AXIS_KEYS = {"plant", "controllers", "model"}


@dataclass(frozen=True)
class AxisSpec:
    """One axis: its plant (every PZTStage parameter, SI: the preset and the file's overrides) and the
    friction model its controllers are given (``model_file`` None: none applies)."""

    name: str
    preset: str
    plant: dict
    plant_overrides: dict
    model: dict
    model_file: Path | None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI units).  ``axes`` in order (x before y); one axis keeps the single-axis column
    names, two are the X-Y table."""

    path: Path
    name: str
    description: str
    step: float
    stop: float
    coupling: str
    delay_steps: int
    axes: dict
    reference_kind: str
    reference: dict  # the [trajectory] or [path] table, defaults filled in, without "kind"
    controllers: tuple
    identify: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict, repr=False)
    warnings: tuple = ()  # plausibility warnings (pztsim/plausibility.py): "<file>: <key>: ..." lines
    selected: tuple = ()  # .only(...)'s labels: the file's other controllers stay in ``raw`` (same_as may name them)

    @property
    def n_steps(self) -> int:
        return int(round(self.stop / self.step))

    @property
    def two_axes(self) -> bool:
        return len(self.axes) > 1

    @property
    def reference_section(self) -> str:
        return KINDS[self.reference_kind].section

    def make_reference(self):
        """The reference object (pztctl.trajectory / pztctl.path): ``ref(t)``, ``moving(t)``, ``duration``."""
        return KINDS[self.reference_kind].make(self.reference)

    @property
    def axis(self) -> AxisSpec:
        """The axis of a one-axis scenario."""
        if self.two_axes:
            raise ScenarioError(f"{self.path}: a two-axis scenario: expected one axis here (use .axes[name])")
        return next(iter(self.axes.values()))

    @property
    def plant(self) -> dict:
        """One-axis scenarios: every PZTStage parameter of the plant."""
        return self.axis.plant

    def controller(self, label: str) -> ControllerSpec:
        for c in self.controllers:
            if c.label == label:
                return c
        raise ScenarioError(f"{self.path}: [[controller]] {label}: no controller with that label; expected one of "
                            f"{[c.label for c in self.controllers]}")

    def with_overrides(self, *, plant=None, trajectory=None, path=None, controllers=None, run=None, axes=None,
                       name=None) -> "Scenario":
        """A new Scenario with some values replaced, validated exactly as a file would be.

        plant        {PZTStage parameter: value}, as in [plant] (one-axis scenarios)
        trajectory   {key: value}, as in [trajectory] (one axis; e.g. speed, waypoints, amplitude)
        path         {key: value}, as in [path] (two axes)
        controllers  {label: {parameter: value}}, merged into that controller's [controller.parameters]
        axes         {axis: {"plant": {...}, "controllers": {label: {...}}, "model": "..."}} (two axes)
        run          {key: value}, as in [run] (step, stop, coupling, delay_steps)
        name         a new scenario name
        Raises ScenarioError naming this scenario's file and the key.
        """
        for key, value in (("plant", plant), ("trajectory", trajectory), ("path", path), ("controllers", controllers),
                           ("run", run), ("axes", axes)):
            if value is not None and not isinstance(value, dict):
                raise ScenarioError(f"{self.path}: {key}=: expected a dict of {key} values, got a value of type "
                                    f"{type(value).__name__}")
        for group, tables in (("controllers", controllers or {}), ("axes", axes or {})):
            bad = next((k for k, v in tables.items() if not isinstance(v, dict)), None)
            if bad is not None:
                raise ScenarioError(f"{self.path}: {group}={{{bad!r}: ...}}: expected a dict, got a value of type "
                                    f"{type(tables[bad]).__name__}")
        doc = copy.deepcopy(self.raw)
        if name is not None:
            doc["name"] = name
        for key, values in (("plant", plant), ("trajectory", trajectory), ("path", path)):
            if values:
                if (key == "path") != self.two_axes:
                    raise ScenarioError(f"{self.path}: {key}=: not a table of this {len(self.axes)}-axis scenario")
                doc.setdefault(key, {}).update(values)
        if run:
            doc.setdefault("run", {}).update(run)
        for axis, tables in (axes or {}).items():
            if not self.two_axes:
                raise ScenarioError(f"{self.path}: axes={{{axis!r}: ...}}: a one-axis scenario has no [axes] tables; "
                                    "expected plant=, trajectory= or controllers= (--set plant.KEY=VALUE, ...)")
            if axis not in self.axes:
                raise ScenarioError(f"{self.path}: axes={{{axis!r}: ...}}: expected an axis of this two-axis scenario "
                                    f"({list(self.axes)})")
            entry = doc.setdefault("axes", {}).setdefault(axis, {})
            for key, values in tables.items():
                if key == "model":
                    entry["model"] = values
                elif key == "controllers":
                    for label, params in values.items():
                        entry.setdefault("controllers", {}).setdefault(label, {}).update(params)
                else:
                    entry.setdefault(key, {}).update(values)
        for label, params in (controllers or {}).items():
            self.controller(label)
            entry = next(c for c in doc["controller"] if c.get("label") == label)
            entry.setdefault("parameters", {}).update(params)
        new = scenario_from_document(doc, self.path)
        return new.only(*self.selected) if self.selected else new

    def only(self, *labels) -> "Scenario":
        """The same scenario with only the named controllers (ScenarioError for an unknown label)."""
        for lb in labels:
            self.controller(lb)
        return replace(self, controllers=tuple(c for c in self.controllers if c.label in labels), selected=tuple(labels))


# --- reading the file ------------------------------------------------------------------------------------
def bundled_scenarios() -> dict:
    """{name: path} of the scenario files that ship with the package (the checkout's or the wheel's
    scenarios/), in name order: what `pztsim scenarios` lists."""
    from .fmu.sources import project_file

    return {p.stem: p for p in sorted(project_file("scenarios").glob("*.toml"))}


def scenario_path(name_or_path) -> Path:
    """The file of a scenario: ``name_or_path`` itself when it is a file or looks like a path (a folder part
    or a suffix), else the bundled scenario of that name ("x_cubic_5mms"); ScenarioError when neither."""
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise ScenarioError(f"scenario {shown(name_or_path)}: expected a file path or the name of a bundled scenario "
                            f"(a str or a path), got a value of type {type(name_or_path).__name__}")
    path = Path(name_or_path)
    if path.exists() or path.suffix or len(path.parts) != 1:
        return path
    bundled = bundled_scenarios()
    if str(name_or_path) in bundled:
        return bundled[str(name_or_path)]
    raise ScenarioError(f"{name_or_path}: no such scenario file, nor a bundled scenario; expected a path or one of "
                        f"{list(bundled)} (`pztsim scenarios` lists them)")


def referenced_scenario(base: Path, value) -> Path | None:
    """The scenario file a suite or sweep file names (key ``scenario``): the path relative to ``base`` (the
    file's folder) when that file exists, else the bundled scenario of that bare name ("x_cubic_5mms", so a
    user's own suite or sweep works from an installed package); None when neither."""
    if not isinstance(value, str) or not value:
        return None
    path = Path(value) if Path(value).is_absolute() else base / value
    if path.is_file():
        return path
    return bundled_scenarios().get(value) if len(Path(value).parts) == 1 and not Path(value).suffix else None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario: a file's path, or the name of a bundled scenario ("x_cubic_5mms",
    ``bundled_scenarios``), one or two axes; raise ScenarioError naming the file and the key."""
    path = scenario_path(path)
    return scenario_from_document(load_toml(path, "scenario"), path)


def plant_parameters(doc: dict, path: Path, *, key: str = "plant", default_preset: str = "x") -> tuple[str, dict, dict]:
    """(preset name, all PZTStage parameters, the overrides) from a scenario's [plant] table (``doc[key]``, a
    dotted path such as "axes.x.plant"; errors name it as ``[key]``)."""
    c = Checker(path)
    plant = doc
    for part in key.split("."):
        plant = plant.get(part, {}) if isinstance(plant, dict) else None
    where = f"[{key}]"
    if not isinstance(plant, dict):
        c.fail(where, "a table", plant)
    preset = plant.get("preset", default_preset)
    if not isinstance(preset, str) or preset not in PRESETS:
        c.fail(f"{where} preset", f"one of {sorted(PRESETS)}", preset)
    overrides = {}
    for k, v in plant.items():
        if k == "preset":
            continue
        if k not in PLANT_PARAMETERS:
            c.fail(f"{where} {k}", f"a PZTStage parameter (one of {', '.join(PLANT_PARAMETERS)})", k)
        overrides[k] = c.number(v, f"{where} {k}")
    params = dict(PRESETS[preset])
    params.update(overrides)
    try:
        validate_parameters(dict(params, x0=min(max(params["x0"], params["x_min"]), params["x_max"])))
    except ParameterError as exc:
        raise ScenarioError(f"{path}: {where} {str(exc).removeprefix('parameter ')}") from None
    return preset, params, overrides


def _run_table(doc: dict, c: Checker) -> tuple[dict, float, str, int]:
    run = c.table(doc, "run")
    c.keys(run, RUN_KEYS, "[run] ")
    step = c.number(run.get("step", 0.0025), "[run] step", positive=True)
    coupling = run.get("coupling", "feedthrough")
    if not isinstance(coupling, str) or coupling not in COUPLINGS:
        c.fail("[run] coupling", f"one of {list(COUPLINGS)}", coupling)
    delay = c.whole(run.get("delay_steps", 0), "[run] delay_steps", minimum=0)
    if delay * step > MAX_DELAY_S:  # checked before the master allocates its delay line
        c.fail("[run] delay_steps", f"a delay of at most {MAX_DELAY_S:g} s ({int(MAX_DELAY_S / step)} steps of {step:g} s)",
               delay)
    return run, step, coupling, delay


def _run_stop(run: dict, step: float, duration: float, c: Checker) -> float:
    """[run] stop, a whole number of steps; default: the end of the reference rounded up to whole steps."""
    plausibility.check_step(c, step)  # before any count of steps is formed (a step of 1e-320 s overflows it)
    if "stop" in run:
        stop = c.number(run["stop"], "[run] stop", positive=True)
        n = stop / step
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            c.fail("[run] stop", f"a whole number (at least 1) of steps of {step} s", stop)
        return stop
    if not duration <= plausibility.MAX_STOP_S:  # also inf and NaN: before math.ceil
        c.fail("[run] stop", f"a reference that ends within {plausibility.MAX_STOP_S:g} s (this one lasts {duration!r} "
               "s: its speed, dwell, frequency or cycles?), or [run] stop", duration)
    return math.ceil(duration / step - 1e-9) * step


def _axis(doc, c: Checker, path: Path, name, plant_key: str, model_key: str, model_value, index: int, kind, table,
          ref) -> AxisSpec:
    """One axis (``name`` None: a one-axis file's, named by its plant preset): its plant (x0 defaults to the
    reference's start), checked against the travel, and its controllers' friction model."""
    preset, plant, overrides = plant_parameters(doc, path, key=plant_key, default_preset=name or "x")
    name = name or preset
    where = f"[{plant_key}]"
    if "x0" not in overrides:
        start = ref.start
        plant["x0"] = start[index] if isinstance(start, (tuple, list)) else start
    lo, hi = plant["x_min"], plant["x_max"]
    travel = f"inside the travel [{lo}, {hi}] m"
    if kind == "cubic":
        for i, w in enumerate(table["waypoints"]):
            if not lo < w < hi:
                c.fail(f"[trajectory] waypoints[{i}]", f"a position {travel}", w)
    else:
        low, high = extent(kind, table, index)
        if not (lo < low and high < hi):
            if kind == "sine":
                c.fail("[trajectory] amplitude", f"offset +- amplitude {travel}", table["amplitude"])
            c.fail("[path]", f"a path inside the {name} travel [{lo}, {hi}] m", [low, high])
    if not lo < plant["x0"] < hi:
        c.fail(f"{where} x0", f"a start inside the travel [{lo}, {hi}] m", plant["x0"])
    if model_value is None:
        model_file = default_model_file(preset)
        model = load_model(model_file, f"{path}: the default model of preset {preset!r}") if model_file.is_file() else {}
    else:
        model_file = resolve_model_file(model_value, path, model_key)
        model = load_model(model_file, f"{path}: {model_key}")
    return AxisSpec(name, preset, plant, overrides, model, model_file if model else None)


def _plant_findings(c: Checker, axes: dict, two_axes: bool) -> list:
    """Plausibility of every axis's plant (errors raised, warnings returned)."""
    warnings = []
    for axis in axes.values():
        where = f"[axes.{axis.name}.plant]" if two_axes else "[plant]"
        warnings += plausibility.check_plant(c, where, axis.plant, PRESETS[axis.preset],
                                             {k: u for k, (u, _) in PLANT_PARAMETERS.items()}, axis.preset)
    return warnings


def _axes(doc, c: Checker, path: Path, kind, table, ref) -> dict:
    if not KINDS[kind].two_axes:
        axis = _axis(doc, c, path, None, "plant", "model", doc.get("model"), 0, kind, table, ref)
        return {axis.name: axis}
    axes_doc = c.table(doc, "axes")
    c.keys(axes_doc, set(AXES), "[axes] ")
    out = {}
    for i, axis in enumerate(AXES):
        if not isinstance(axes_doc.get(axis), dict):
            c.fail(f"[axes.{axis}]", "a table (both axes are required)", axes_doc.get(axis))
        c.keys(axes_doc[axis], AXIS_KEYS, f"[axes.{axis}] ")
        out[axis] = _axis(doc, c, path, axis, f"axes.{axis}.plant", f"[axes.{axis}] model",
                          axes_doc[axis].get("model"), i, kind, table, ref)
    return out


def scenario_from_document(doc: dict, path: Path) -> Scenario:
    """Validate a scenario document (the parsed TOML of ``path``) into a Scenario."""
    path = Path(path)
    c = Checker(path)
    two_axes = "axes" in doc or "path" in doc
    c.keys(doc, TWO_AXIS_KEYS if two_axes else ONE_AXIS_KEYS, "")
    name = c.name(doc.get("name", path.stem), "name")
    description = doc.get("description", "")
    if not isinstance(description, str):
        c.fail("description", "a string", description)
    run, step, coupling, delay = _run_table(doc, c)
    if two_axes and not isinstance(doc.get("axes"), dict):
        c.fail("[axes]", "the tables [axes.x] and [axes.y] (a file with [path] has two axes)", doc.get("axes"))
    kind, table, ref = reference_table(c, doc, "path" if two_axes else "trajectory")
    axes = _axes(doc, c, path, kind, table, ref)
    warnings = _plant_findings(c, axes, two_axes)
    warnings += plausibility.check_reference(c, "path" if two_axes else "trajectory", kind, table, ref,
                                             min(a.plant["v_max"] for a in axes.values()), step)
    stop = _run_stop(run, step, ref.duration, c)
    plausibility.check_run(c, step, stop)
    for a, spec in axes.items():  # the plant refuses the step where 1 + rate t reaches 0: the file, before the run
        plausibility.check_drift(c, f"[{'axes.' + a + '.' if two_axes else ''}plant]", spec.plant, stop)
    controllers, ctrl_warnings = controller_specs(doc, c, axes, two_axes, coupling)
    identify = c.table(doc, "identify") if not two_axes else {}
    return Scenario(path=path, name=name, description=description, step=step, stop=stop, coupling=coupling,
                    delay_steps=delay, axes=axes, reference_kind=kind, reference=table, controllers=controllers,
                    identify=identify, raw=doc,
                    warnings=tuple(f"{path}: {w}" for w in [*warnings, *ctrl_warnings]))
