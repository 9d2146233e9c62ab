"""Scenario files: load, validate, and turn into one validated ``Scenario`` object.

    name = "x_cubic_5mms"            # optional, default: the file's stem
    description = "..."
    [run]         step = 0.0025, stop = <s, default: end of trajectory>, coupling, delay_steps
    [plant]       preset = "x" | "y", then any PZTStage parameter by its FMU name
    [trajectory]  kind = "cubic": waypoints, speed, dwell | kind = "sine": amplitude, frequency, cycles,
                  offset, dwell
    [[controller]] label, fmu, [controller.parameters]
    [identify]    read by `pztsim identify` only (pztsim/identification/plan.py validates it)

Everything is SI.  Every problem raises ScenarioError with one line: the file, the key, what was
expected and what was found.  Unknown keys are errors.  FMU parameter names of controllers are checked
against the FMU's modelDescription.xml by ``check_fmu_parameters`` once the FMU is at hand.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from pztctl.trajectory import KINDS, TrajectoryError
from pztstage_model.model import ParameterError, validate_parameters
from pztstage_model.presets import PARAMETERS as PLANT_PARAMETERS, PRESETS

from .checks import Checker, is_number
from .errors import ScenarioError
from .master import COUPLINGS
MAX_WAYPOINTS = 16  # the TrajectoryGenerator FMU's waypoints[1..16]
TOP_KEYS = {"name", "description", "run", "plant", "trajectory", "controller", "identify"}
RUN_KEYS = {"step", "stop", "coupling", "delay_steps"}
TRAJ_KEYS = {
    "cubic": {"kind": None, "waypoints": None, "speed": None, "dwell": 0.5},
    "sine": {"kind": None, "amplitude": None, "frequency": None, "cycles": None, "offset": 0.0, "dwell": 0.5},
}
CONTROLLER_KEYS = {"label", "fmu", "parameters"}


@dataclass
class ControllerSpec:
    label: str
    fmu: str  # a project FMU name or a path to an .fmu
    parameters: dict = field(default_factory=dict)


@dataclass
class Scenario:
    path: Path
    name: str
    description: str
    step: float
    stop: float
    coupling: str
    delay_steps: int
    plant_preset: str
    plant: dict  # every PZTStage parameter, SI (preset + overrides)
    plant_overrides: dict
    trajectory_kind: str
    trajectory: dict  # the [trajectory] table with defaults filled in (no "kind")
    controllers: list
    identify: dict
    raw: dict

    @property
    def n_steps(self) -> int:
        return int(round(self.stop / self.step))

    def make_trajectory(self):
        return KINDS[self.trajectory_kind](**self.trajectory)

    def with_overrides(self, *, plant=None, trajectory=None, controllers=None, run=None, name=None) -> "Scenario":
        """A new Scenario with some values replaced, validated exactly as a file would be.

        plant        {PZTStage parameter: value}, as in [plant]
        trajectory   {key: value}, as in [trajectory] (e.g. speed, waypoints, amplitude)
        controllers  {label: {parameter: value}}, merged into that controller's parameters
        run          {key: value}, as in [run] (step, stop, coupling, delay_steps)
        name         a new scenario name
        Raises ScenarioError naming this scenario's file and the key.
        """
        import copy

        doc = copy.deepcopy(self.raw)
        if name is not None:
            doc["name"] = name
        if plant:
            doc.setdefault("plant", {}).update(plant)
        if trajectory:
            doc.setdefault("trajectory", {}).update(trajectory)
        if run:
            doc.setdefault("run", {}).update(run)
        for label, params in (controllers or {}).items():
            entry = next((c for c in doc.get("controller", []) if isinstance(c, dict) and c.get("label") == label),
                         None)
            if entry is None:
                raise ScenarioError(f"{self.path}: [[controller]] {label}: no controller with that label; expected "
                                    f"one of {[c.label for c in self.controllers]}")
            entry.setdefault("parameters", {}).update(params)
        return scenario_from_document(doc, self.path)

    def only(self, *labels) -> "Scenario":
        """The same scenario with only the named controllers (ScenarioError for an unknown label)."""
        unknown = [lb for lb in labels if lb not in {c.label for c in self.controllers}]
        if unknown:
            raise ScenarioError(f"{self.path}: [[controller]] {unknown[0]}: no controller with that label; expected "
                                f"one of {[c.label for c in self.controllers]}")
        return replace(self, controllers=[c for c in self.controllers if c.label in labels])


def load_toml(path: Path) -> dict:
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: expected a scenario .toml file, got a folder")
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text: {exc}") from None


def plant_parameters(doc: dict, path: Path, *, key: str = "plant", default_preset: str = "x") -> tuple[str, dict, dict]:
    """(preset name, all PZTStage parameters, the overrides) from a scenario's [plant] table (``doc[key]``;
    errors name it as ``[key]``, e.g. ``[axes.x.plant]`` when ``key`` is that dotted path)."""
    c = Checker(path)
    plant = doc
    for part in key.split("."):
        plant = plant.get(part, {}) if isinstance(plant, dict) else None
    if not isinstance(plant, dict):
        c.fail(f"[{key}]", "a table", plant)
    where = f"[{key}]"
    preset = plant.get("preset", default_preset)
    if preset not in PRESETS:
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


def kind_table(c: Checker, table: dict, section: str, specs: dict, value) -> tuple[str, dict]:
    """A ``[section]`` table whose ``kind`` selects its keys (specs: {kind: {key: default, None = required}}):
    the kind and the keys are checked, required keys demanded, defaults filled in, and ``value(key, v)``
    checks and converts every given value.  Returns (kind, {key: value}) without "kind"."""
    kind = table.get("kind")
    if kind not in specs:
        c.fail(f"[{section}] kind", f"one of {sorted(specs)}", kind)
    spec = specs[kind]
    c.keys(table, set(spec), f"[{section}] ")
    out = {}
    for k, default in spec.items():
        if k == "kind":
            continue
        if k not in table:
            if default is None:
                c.fail(f"[{section}] {k}", f"a value (required for kind = \"{kind}\")", None)
            out[k] = default
        else:
            out[k] = value(k, table[k])
    return kind, out


def _trajectory(doc, c: Checker):
    traj = c.table(doc, "trajectory")
    if not traj:
        c.fail("[trajectory]", "a table with kind = \"cubic\" or \"sine\"", None)

    def value(k, v):
        if k == "waypoints":
            if not isinstance(v, list) or not 2 <= len(v) <= MAX_WAYPOINTS:
                c.fail("[trajectory] waypoints", f"a list of 2 to {MAX_WAYPOINTS} positions in m", v)
            return [c.number(w, f"[trajectory] waypoints[{i}]") for i, w in enumerate(v)]
        if k == "cycles":
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                c.fail("[trajectory] cycles", "a whole number >= 1", v)
            return v
        return c.number(v, f"[trajectory] {k}")

    kind, out = kind_table(c, traj, "trajectory", TRAJ_KEYS, value)
    try:
        KINDS[kind](**out)
    except TrajectoryError as exc:
        raise ScenarioError(f"{c.path}: [trajectory] {exc}") from None
    return kind, out


def _controllers(doc, c: Checker):
    ctrls = doc.get("controller")
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(x, dict) for x in ctrls):
        c.fail("[[controller]]", "at least one [[controller]] table", ctrls)
    out, labels = [], set()
    for i, ct in enumerate(ctrls):
        where = f"[[controller]] #{i + 1} "
        c.keys(ct, CONTROLLER_KEYS, where)
        label = ct.get("label")
        c.name(label, where + "label", "a file-safe name: letters, digits, '_', '-', '.'")
        if label in labels:
            c.fail(where + "label", "a label not used by another controller", label)
        labels.add(label)
        fmu = ct.get("fmu")
        if not isinstance(fmu, str) or not fmu:
            c.fail(f"[[controller]] {label} fmu", "a project FMU name (FATController, PIDController) or a path "
                   "to an .fmu", fmu)
        params = ct.get("parameters", {})
        if not isinstance(params, dict):
            c.fail(f"[[controller]] {label} parameters", "a table of FMU parameter values", params)
        for k, v in params.items():
            if isinstance(v, bool):
                continue
            if not is_number(v):
                c.fail(f"[[controller]] {label} parameters.{k}", "a finite number or a boolean", v)
        out.append(ControllerSpec(label, fmu, dict(params)))
    return out


def load_scenario(path):
    """Read and validate a scenario file; raise ScenarioError naming the file and the key.

    A single-axis file gives a ``Scenario``; a file with ``[axes.x]``/``[axes.y]`` and ``[path]`` an
    ``XYScenario`` (pztsim/xy.py)."""
    path = Path(path)
    doc = load_toml(path)
    if "axes" in doc:
        from .xy import xy_scenario_from_document

        return xy_scenario_from_document(doc, path)
    return scenario_from_document(doc, path)


def header(doc: dict, c: Checker, path: Path) -> tuple[str, str]:
    """(name, description) of a scenario document (single- or two-axis)."""
    name = c.name(doc.get("name", path.stem), "name")
    description = doc.get("description", "")
    if not isinstance(description, str):
        c.fail("description", "a string", description)
    return name, description


def run_table(doc: dict, c: Checker) -> tuple[dict, float, str, int]:
    """([run] table, step, coupling, delay_steps) of a scenario document, checked."""
    run = c.table(doc, "run")
    c.keys(run, RUN_KEYS, "[run] ")
    step = c.number(run.get("step", 0.0025), "[run] step", positive=True)
    coupling = run.get("coupling", "feedthrough")
    if coupling not in COUPLINGS:
        c.fail("[run] coupling", f"one of {list(COUPLINGS)}", coupling)
    delay = c.whole(run.get("delay_steps", 0), "[run] delay_steps", minimum=0)
    return run, step, coupling, delay


def run_stop(run: dict, step: float, duration: float, c: Checker) -> float:
    """[run] stop, a whole number of steps; default: the end of the reference (``duration``) rounded up to
    whole steps (the extra time is spent at rest)."""
    if "stop" in run:
        stop = c.number(run["stop"], "[run] stop", positive=True)
        n = stop / step
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            c.fail("[run] stop", f"a whole number of steps of {step} s", stop)
        return stop
    return math.ceil(duration / step - 1e-9) * step


def scenario_from_document(doc: dict, path: Path) -> Scenario:
    """Validate a scenario document (the parsed TOML of ``path``) into a Scenario."""
    path = Path(path)
    c = Checker(path)
    c.keys(doc, TOP_KEYS, "")
    name, description = header(doc, c, path)
    run, step, coupling, delay = run_table(doc, c)

    preset, plant, overrides = plant_parameters(doc, path)
    kind, traj = _trajectory(doc, c)
    trajectory = KINDS[kind](**traj)
    if "x0" not in overrides:
        plant["x0"] = trajectory.start
    if not plant["x_min"] < plant["x0"] < plant["x_max"]:
        c.fail("[plant] x0", f"a start inside the travel [{plant['x_min']}, {plant['x_max']}] m", plant["x0"])
    travel = f"inside the travel [{plant['x_min']}, {plant['x_max']}] m"
    for i, w in enumerate(traj.get("waypoints", [])):
        if not plant["x_min"] < w < plant["x_max"]:
            c.fail(f"[trajectory] waypoints[{i}]", f"a position {travel}", w)
    if kind == "sine":
        lo, hi = traj["offset"] - traj["amplitude"], traj["offset"] + traj["amplitude"]
        if not (plant["x_min"] < lo and hi < plant["x_max"]):
            c.fail("[trajectory] amplitude", f"offset +- amplitude {travel}", traj["amplitude"])
    stop = run_stop(run, step, trajectory.duration, c)
    controllers = _controllers(doc, c)
    identify = c.table(doc, "identify")
    return Scenario(path=path, name=name, description=description, step=step, stop=stop, coupling=coupling,
                    delay_steps=delay, plant_preset=preset, plant=plant, plant_overrides=overrides,
                    trajectory_kind=kind, trajectory=traj, controllers=controllers, identify=identify, raw=doc)


def check_fmu_parameters(scenario: Scenario, label: str, fmu_model, parameters: dict):
    """Refuse names that are not parameters of the FMU, and values of the wrong type (ScenarioError)."""
    known = {v.name: v for v in fmu_model.md.modelVariables if v.causality == "parameter"}
    for k, value in parameters.items():
        where = f"{scenario.path}: [[controller]] {label} parameters.{k}"
        if k not in known:
            raise ScenarioError(f"{where}: expected a parameter of {fmu_model.path.name} "
                                f"(one of {', '.join(known)}), got {k!r}")
        typ = known[k].type
        if typ in ("Integer", "Enumeration") and (isinstance(value, bool) or not float(value).is_integer()):
            raise ScenarioError(f"{where}: expected a whole number (an {typ} parameter), got {value!r}")
        if typ == "Real" and isinstance(value, bool):
            raise ScenarioError(f"{where}: expected a number (a Real parameter), got {value!r}")
        if typ == "Boolean" and not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false (a Boolean parameter), got {value!r}")


def check_project_controller(scenario: Scenario, label: str, fmu_name: str, parameters: dict):
    """For the project's own controllers, the plain law validates every parameter exactly as the FMU's
    exitInitializationMode does (rules, magnitude limits, delay_compensation and m_delay, parameters with no
    effect), before any FMU is started (an FMU refusing its parameters can only report fmi2Fatal, after
    which pythonfmu is fragile); the parameters are those the instance gets (``runner.controller_parameters``:
    with ``coupling = "jacobi"`` the delay compensation switched on unless the scenario sets it)."""
    if fmu_name == "FATController":
        from pztctl.fat import FATLaw as Law
    elif fmu_name == "PIDController":
        from pztctl.pid import PIDLaw as Law
    else:
        return
    from pztctl.base import ControllerParameterError

    from .runner import controller_parameters  # (runner imports this module)

    try:
        Law(**controller_parameters(scenario, fmu_name, parameters)).reset(0.0)
    except ControllerParameterError as exc:
        raise ScenarioError(f"{scenario.path}: [[controller]] {label} parameters: {exc}") from None
