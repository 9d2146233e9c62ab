"""The [[controller]] tables of a scenario file: each controller's parameters per axis, resolved and checked.

Resolution order (later wins): the identified friction model of the axis, for the parameters the law's
composition uses; the controller named by ``same_as``; the ``preset``; [controller.parameters]; the axis's
own [axes.<axis>.controllers.<label>].  The project's controllers are validated by their law exactly as the
FMU validates them; a user FMU's parameter names are checked once its modelDescription.xml is at hand
(check_fmu_parameters, from pztsim/runner.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import plausibility
from .checks import Checker, is_number
from .errors import ScenarioError
from .models import FRICTION_PARAMETERS, paper_model
from .registry import CONTROLLERS, FMUS, law_class, law_presets

CONTROLLER_KEYS = {"label", "fmu", "preset", "same_as", "parameters"}


@dataclass(frozen=True)
class ControllerSpec:
    """One [[controller]]: ``parameters[axis]`` is what that axis's instance is given (the identified model
    where the law uses it, the common parameters, then the axis's own)."""

    label: str
    fmu: str  # a project FMU name or the path of a user's .fmu
    parameters: dict


def _unused(fmu: str, given: dict):
    """The parameters that have no effect in the composition the law of the project controller ``fmu`` chooses
    with the parameters ``given`` over its defaults; None when the law refuses the values
    (check_project_controller reports that, naming the file and the controller)."""
    from pztctl.base import ControllerParameterError

    law = law_class(fmu)
    try:
        return set(law.unused_parameters({**{n: p.default for n, p in law.PARAMS.items()}, **given}))
    except ControllerParameterError:
        return None


def _model_keys(fmu: str, given: dict) -> list:
    """The friction-model parameters that the law uses with the parameters ``given`` and that ``given`` does
    not set (its composition decides: none without a friction estimate, f_max only for eq (8))."""
    unused = _unused(fmu, given)
    if unused is None:
        return []
    return [k for k in FRICTION_PARAMETERS if k not in unused and k not in given]


def instance_parameters(coupling: str, fmu: str, parameters: dict) -> dict:
    """The parameters a controller instance gets: the scenario's, and under a Jacobi coupling (a master that
    delays every connection by one step) the project controllers' one-step delay compensation unless the
    scenario sets it (docs/controllers.md, "Delayed masters")."""
    if coupling == "jacobi" and fmu in CONTROLLERS and "delay_compensation" not in parameters:
        return dict(parameters, delay_compensation=1)
    return dict(parameters)


def _idle(fmu: str, given: dict) -> set:
    """The parameters in ``given`` that have no effect in the composition they choose (empty when the law
    refuses the values)."""
    return _unused(fmu, given) or set()


def check_project_controller(scenario_path: Path, label: str, fmu_name: str, parameters: dict):
    """The project's controllers: their law validates every parameter the instance gets, exactly as the FMU's
    exitInitializationMode does (rules, magnitude limits, delay compensation, parameters with no effect),
    when the file is loaded, before any FMU starts (ScenarioError)."""
    from pztctl.base import ControllerParameterError

    try:
        law_class(fmu_name)(**parameters).reset(0.0)
    except ControllerParameterError as exc:
        raise ScenarioError(f"{scenario_path}: [[controller]] {label} parameters: {exc}") from None


def _controller_entries(doc, c: Checker) -> list:
    """[(label, fmu, preset, same_as, parameters)] of the [[controller]] tables, each checked."""
    ctrls = doc.get("controller")
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(x, dict) for x in ctrls):
        c.fail("[[controller]]", "at least one [[controller]] table", ctrls)
    entries, labels = [], []
    for i, ct in enumerate(ctrls):
        where = f"[[controller]] #{i + 1} "
        c.keys(ct, CONTROLLER_KEYS, where)
        label = ct.get("label")
        c.name(label, where + "label", "a file-safe name: 1 to 120 letters, digits, '_', '-', '.'")
        if label in labels:
            c.fail(where + "label", "a label not used by another controller", label)
        labels.append(label)
        same_as = ct.get("same_as")
        if same_as is not None and (same_as not in labels[:-1]):
            c.fail(f"[[controller]] {label} same_as", f"the label of a [[controller]] above this one ({labels[:-1]})",
                   same_as)
        fmu = ct.get("fmu")
        if fmu is None and same_as is not None:
            fmu = next(e[1] for e in entries if e[0] == same_as)
        if not isinstance(fmu, str) or not fmu:
            c.fail(f"[[controller]] {label} fmu", f"a project FMU name ({', '.join(CONTROLLERS)}) or a path to an .fmu",
                   fmu)
        if fmu in FMUS and fmu not in CONTROLLERS:  # the plant or a reference generator: refused by name, here
            c.fail(f"[[controller]] {label} fmu", f"a controller FMU ({', '.join(CONTROLLERS)}) or a path to your "
                   f".fmu ({fmu} is the project's {FMUS[fmu].role})", fmu)
        if same_as is not None and fmu != next(e[1] for e in entries if e[0] == same_as):
            c.fail(f"[[controller]] {label} fmu", f"the FMU of {same_as} (same_as) or no fmu key", fmu)
        preset = ct.get("preset")
        if preset is not None:
            presets = law_presets(fmu) if fmu in CONTROLLERS else {}
            if not isinstance(preset, str) or preset not in presets:
                c.fail(f"[[controller]] {label} preset", f"a preset of {fmu} ({sorted(presets) or 'it has none'})",
                       preset)
        params = ct.get("parameters", {})
        if not isinstance(params, dict):
            c.fail(f"[[controller]] {label} parameters", "a table of FMU parameter values", params)
        for k, v in params.items():
            if fmu in CONTROLLERS and isinstance(v, bool):  # the project's laws have Real and Integer parameters only
                c.fail(f"[[controller]] {label} parameters.{k}", f"a finite number ({fmu} has no Boolean parameter)",
                       v)
            if not (is_number(v) or isinstance(v, bool)):
                c.fail(f"[[controller]] {label} parameters.{k}", "a finite number or a boolean", v)
        entries.append((label, fmu, preset, same_as, dict(params)))
    return entries


def controller_specs(doc, c: Checker, axes: dict, two_axes: bool, coupling: str) -> tuple:
    """The controllers with each axis's parameters resolved: the identified model where the law uses it, the
    controller it is the same as (``same_as``), its preset, its [controller.parameters], the axis's own.
    ``axes`` maps each axis name to its AxisSpec (its ``plant`` and ``model``); returns (the ControllerSpecs,
    the plausibility warnings)."""
    entries = _controller_entries(doc, c)
    labels = [e[0] for e in entries]
    own = {}
    for axis in axes:
        tables = doc["axes"][axis].get("controllers", {}) if two_axes else {}
        if not isinstance(tables, dict):
            c.fail(f"[axes.{axis}.controllers]", f"a table of [axes.{axis}.controllers.<label>] tables", tables)
        for label, params in tables.items():
            if label not in labels:
                c.fail(f"[axes.{axis}.controllers.{label}]", f"the label of a [[controller]] ({sorted(labels)})", label)
            if not isinstance(params, dict) or not all(is_number(v) or isinstance(v, bool) for v in params.values()):
                c.fail(f"[axes.{axis}.controllers.{label}]", "a table of finite numbers", params)
        own[axis] = tables
    resolved: dict = {}  # label -> {axis: the parameters given (without the model)}
    presets: dict = {}  # label -> its preset, or that of the controller it is the same as
    specs = []
    for label, fmu, preset, same_as, params in entries:
        presets[label] = preset if preset is not None else presets.get(same_as)
        resolved[label] = {}
        for axis in axes:
            base = dict(resolved[same_as][axis]) if same_as else {}
            if preset is not None:
                base.update(law_presets(fmu)[preset])
            base.update(params)
            base.update(own[axis].get(label, {}))
            if preset is not None:  # a preset's value that the file's choices make idle is dropped, not refused
                idle = _idle(fmu, base)
                base = {k: v for k, v in base.items() if k not in idle or k in params or k in own[axis].get(label, {})}
            resolved[label][axis] = base
        specs.append((label, fmu, resolved[label], {axis: {**params, **own[axis].get(label, {})} for axis in axes}))
    out, warnings = [], []
    for label, fmu, given_per_axis, written in specs:
        per_axis = {}
        for axis, spec in axes.items():
            given = dict(given_per_axis[axis])
            if fmu in CONTROLLERS:
                model = paper_model(spec.model) if presets[label] == "paper" and spec.model else spec.model
                given = {**{k: model[k] for k in _model_keys(fmu, given) if k in model}, **given}
                check_project_controller(c.path, label, fmu, instance_parameters(coupling, fmu, given))
                law = law_class(fmu)
                where = f"[axes.{axis}.controllers.{label}] " if two_axes and label in own[axis] else \
                    f"[[controller]] {label} parameters."
                # the values this table writes itself (a preset's and the model's are the law's and the identification's)
                warnings += plausibility.check_controller(
                    c, where, {k: given[k] for k in written[axis]},
                    {n: p.default for n, p in law.PARAMS.items()}, {n: p.unit for n, p in law.PARAMS.items()},
                    spec.plant, fmu)
            per_axis[axis] = given
        out.append(ControllerSpec(label, fmu, per_axis))
    return tuple(out), warnings


def check_fmu_parameters(scenario, label: str, fmu_model, parameters: dict):
    """Refuse names that are not parameters of a user's FMU, and values of the wrong type (ScenarioError)."""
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
