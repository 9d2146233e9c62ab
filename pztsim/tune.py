"""Tuning named parameters of a controller on named training cases (``pztsim tune``; docs/usage.md).

The controller is a row of the training scenarios (``label``: a project law as the files give it), or a
user's FMU (``controller=(path, {parameter: value})``, as ``pztsim score`` takes it).  Each candidate set is
run on every training case (the plain back end for the project's laws) and scored by

    cost = sum over the training cases of ( max |e| + REST_WEIGHT x steady-state |e| )        [µm]

max |e| over the whole run, the steady-state error over its final 0.25 s at rest (the true position where
the encoder is noisy): tracking, plus the rest the paper asks for (0.3 µm) counted ten times over.  A run
that fails (a law that refuses the values, a simulation that diverges) costs FAILED_UM per case.  The
search is scipy's differential evolution over the bounds (a parameter's ``log`` bounds are searched in
log10), seeded, without the gradient polish; the starting values are the row's own where they lie within
the bounds.

Training cases never include the scorecard's mismatch cases: a case whose plant and reference are those of
a ``kind = "mismatch"`` case of the suite (by name or by content) is refused with a ScenarioError.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from .checks import SAFE_NAME, is_safe_name, shown
from .errors import ScenarioError, UserError
from .units import UM

REST_WEIGHT = 10.0
FAILED_UM = 1e4  # the cost of a failed run, per case [µm]


@dataclass(frozen=True)
class Bound:
    name: str
    low: float
    high: float
    log: bool = False
    integer: bool = False  # an Integer parameter: searched over the whole numbers LOW..HIGH (scipy's integrality)

    def to_search(self, v: float) -> float:
        return math.log10(v) if self.log else v

    def from_search(self, s: float):
        if self.integer:
            return int(round(s))
        return 10.0 ** s if self.log else s


@dataclass
class TuneResult:
    """What ``tune`` returns: the best parameters, their cost (µm) and each training case's numbers."""

    label: str
    fmu: str
    preset: str | None
    base: dict  # the row's own parameters (before tuning)
    parameters: dict  # the tuned ones
    cost_um: float
    start_cost_um: float
    cases: dict  # case name -> {"max_abs_error_m", "rest_m", "cost_um"} at the tuned parameters
    evaluations: int
    seed: int
    bounds: list = field(default_factory=list)
    improved: bool = True  # False: no set the search found beat the row as it was; ``parameters`` are the row's own

    def row(self, label: str | None = None, command: str = "") -> str:
        """The tuned controller as a scenario row (a [[controller]] table, TOML), with a comment naming the cost
        and, when given, the command."""
        label = label or self.label
        if not is_safe_name(label):  # a quote or a newline wrote invalid TOML, or a table of its own
            raise UserError(f"label {shown(label)}: expected {SAFE_NAME}")
        command = "".join(c if c.isprintable() else repr(c)[1:-1] for c in command)  # one comment line
        lines = [f"# tuned by `{command}`" if command else "# tuned by pztsim tune",
                 f"# cost {self.cost_um:.3f} µm (max |e| + {REST_WEIGHT:g} x rest, summed over "
                 f"{', '.join(self.cases)}; {self.start_cost_um:.3f} µm before), seed {self.seed}, "
                 f"{self.evaluations} runs of each case",
                 "[[controller]]", f'label = "{label}"', f'fmu = "{self.fmu}"']
        if self.preset:
            lines.append(f'preset = "{self.preset}"')
        lines.append("[controller.parameters]")
        for k, v in {**self.base, **self.parameters}.items():
            lines.append(f"{k} = {_toml_value(v)}")
        return "\n".join(lines) + "\n"

    def write(self, path, label: str | None = None, command: str = "") -> Path:
        from .atomic import atomic_file

        path = Path(path)
        text = self.row(label, command)
        with atomic_file(path) as staged:
            staged.write_text(text)
        return path


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def parse_bound(text: str) -> Bound:
    """``NAME=LOW:HIGH`` or ``NAME=LOW:HIGH:log`` (UserError naming the text)."""
    name, eq, rest = text.partition("=")
    parts = rest.split(":")
    try:
        if not (eq and name and len(parts) in (2, 3)) or (len(parts) == 3 and parts[2] != "log"):
            raise ValueError
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise UserError(f"--param {text!r}: expected NAME=LOW:HIGH or NAME=LOW:HIGH:log") from None
    return check_bound(Bound(name, low, high, len(parts) == 3))


def check_bound(b: Bound) -> Bound:
    if not (math.isfinite(b.low) and math.isfinite(b.high) and b.low < b.high):
        raise UserError(f"--param {b.name}: expected finite bounds LOW < HIGH, got {b.low:g}:{b.high:g}")
    if b.log and b.low <= 0:
        raise UserError(f"--param {b.name}: log bounds must be > 0, got {b.low:g}:{b.high:g}")
    return b


def _typed(bounds: list, kinds: dict) -> list:
    """The bounds with each Integer parameter's marked (``kinds``: name -> FMI type; a name not in it is left to
    the scenario's check, which names it).  UserError: a name given twice, a Boolean, an Integer's bounds not
    whole numbers or log."""
    names = [b.name for b in bounds]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UserError(f"--param {twice[0]}: given more than once (expected one range per parameter)")
    out = []
    for b in bounds:
        kind = kinds.get(b.name, "Real")
        if kind == "Boolean":
            raise UserError(f"--param {b.name}: a Boolean parameter cannot be searched (expected a Real or Integer "
                            f"parameter; compare true and false as two rows)")
        if kind in ("Integer", "Enumeration"):
            if b.log or not (b.low.is_integer() and b.high.is_integer()):
                raise UserError(f"--param {b.name}: an {kind} parameter: expected whole-number bounds LOW:HIGH "
                                f"(no :log), got {b.low:g}:{b.high:g}{':log' if b.log else ''}")
            b = Bound(b.name, b.low, b.high, False, True)
        out.append(b)
    return out


def _kinds(fmu: str, controller) -> dict:
    """{parameter name: FMI type} of a project controller (the variables its component declares, as its FMU
    does) or a user's FMU (its model description; {} when it cannot be read: loading it refuses it then, naming
    the file)."""
    if controller is None:
        from .registry import CONTROLLERS, component_class

        if fmu not in CONTROLLERS:
            return {}
        return {v.name: v.kind for v in component_class(fmu).VARIABLES if v.causality == "parameter"}
    return {v.name: v.type for v in _user_parameters(controller)}


def _user_parameters(controller) -> list:
    """The parameter variables of a user's FMU (fmpy's, from its model description; [] when it cannot be read:
    loading it refuses it then, naming the file)."""
    from fmpy import read_model_description

    try:
        md = read_model_description(str(controller[0]), validate=False)
    except Exception:  # noqa: BLE001 - fmpy raises many kinds for a broken file; prepare() names it
        return []
    return [v for v in md.modelVariables if v.causality == "parameter"]


def _row(scn, label: str) -> tuple[str, str | None, dict]:
    """(fmu, preset, parameters) of the row ``label`` as the file writes it (``same_as`` followed)."""
    entries = {c.get("label"): c for c in scn.raw.get("controller", [])}
    if label not in entries:
        raise ScenarioError(f"{scn.path}: [[controller]] {label}: no controller with that label; expected one of "
                            f"{list(entries)}")
    chain, lb = [], label
    while lb is not None:
        chain.append(entries[lb])
        lb = entries[lb].get("same_as")
    fmu = next(c["fmu"] for c in chain if "fmu" in c)
    preset = next((c["preset"] for c in chain if "preset" in c), None)
    params: dict = {}
    for c in reversed(chain):
        params.update(c.get("parameters", {}))
    return fmu, preset, params


def _training(cases, suite) -> list:
    """[(name, Scenario)] of the training cases: suite case names, scenario paths or Scenarios; refuses the
    suite's mismatch cases."""
    from .scenario import Scenario, load_scenario
    from .score import load_suite

    suite = load_suite(suite) if suite is not None and not hasattr(suite, "cases") else suite
    by_name = {c.name: c for c in suite.cases} if suite else {}
    forbidden = [c for c in suite.cases if c.kind == "mismatch"] if suite else []
    out = []
    for item in cases:
        if isinstance(item, Scenario):
            name, scn = item.name, item
        elif str(item) in by_name:
            name, scn = str(item), by_name[str(item)].scenario
        else:
            scn = load_scenario(item)
            name = scn.name
        for bad in forbidden:
            if name == bad.name or _same_case(scn, bad.scenario):
                raise ScenarioError(f"training case {name}: the scorecard's mismatch case {bad.name} "
                                    f"({suite.path}); expected nominal training cases only")
        out.append((name, scn))
    if not out:
        raise UserError("tune: expected at least one training case")
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise UserError(f"tune: training cases named more than once: {sorted({n for n in names if names.count(n) > 1})}")
    return out


def _same_case(a, b) -> bool:
    return a.reference_kind == b.reference_kind and a.reference == b.reference and \
        list(a.axes) == list(b.axes) and all(a.axes[k].plant == b.axes[k].plant for k in a.axes)


def _with_row(scn, label: str, controller):
    """``scn`` with only the row being tuned (a user's FMU added under ``label`` when ``controller`` is given)."""
    from .scenario import scenario_from_document

    if controller is None:
        return scn.only(label)
    fmu, params = controller
    doc = dict(scn.raw, controller=[*scn.raw["controller"], {"label": label, "fmu": str(Path(fmu).resolve()),
                                                             "parameters": dict(params)}])
    return scenario_from_document(doc, scn.path).only(label)


def _bounds_argument(bounds) -> list:
    """tune's ``bounds`` as [Bound or (name, (low, high[, "log"]))]: UserError for any other shape (a TypeError,
    IndexError or AttributeError before)."""
    if isinstance(bounds, dict):
        bounds = list(bounds.items())
    if not isinstance(bounds, list):
        raise UserError(f"tune(bounds=...): expected {{name: (low, high) or (low, high, 'log')}} or a list of "
                        f"Bound, got a value of type {type(bounds).__name__}")
    for b in bounds:
        if isinstance(b, Bound):
            continue
        ok = (isinstance(b, tuple) and len(b) == 2 and isinstance(b[0], str) and isinstance(b[1], (tuple, list))
              and len(b[1]) in (2, 3) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in b[1][:2])
              and (len(b[1]) == 2 or b[1][2] in ("log", "lin")))
        if not ok:
            raise UserError(f"tune(bounds=...): expected {{name: (low, high) or (low, high, 'log')}}, got "
                            f"{shown(b[0]) + ': ' + shown(b[1]) if isinstance(b, tuple) and len(b) == 2 else shown(b)}")
    return bounds


def tune(cases, label: str, bounds, *, controller=None, seed: int = 0, maxiter: int = 8, popsize: int = 6,
         backend=None, fmu_dir=None, suite="default", progress=None) -> TuneResult:
    """Tune the parameters ``bounds`` ([Bound] or {name: (low, high) or (low, high, "log")}) of controller
    ``label`` on the training ``cases`` (suite case names, scenario paths or Scenarios).  ``controller``: a
    user's FMU (path, {parameter: value}) run under ``label``; else ``label`` is a row of every training
    scenario.  ``backend``: "plain" (the default for the project's laws) or "fmu" (the default for a user's
    FMU).  ``suite``: whose mismatch cases are refused ("default": the default suite; None: none).
    ``progress(desc=, total=)``: a bar counting candidate sets.  Raises ScenarioError/UserError."""
    from scipy.optimize import differential_evolution

    from . import apiargs
    from .runner import prepare, run_prepared
    from .score import DEFAULT_SUITE

    cases = [cases] if isinstance(cases, (str, os.PathLike)) else cases  # one case alone (a str was iterated)
    if not isinstance(cases, (list, tuple)) or not cases:
        raise UserError(f"tune(cases=...): expected a list of case names, scenario paths or Scenarios, got "
                        f"{'an empty list' if isinstance(cases, (list, tuple)) else 'a value of type ' + type(cases).__name__}")
    apiargs.text("tune", "label", label)
    apiargs.whole("tune", "seed", seed, 0, apiargs.MAX_SEED)
    apiargs.whole("tune", "maxiter", maxiter, 1, apiargs.MAX_SEARCH)
    apiargs.whole("tune", "popsize", popsize, 1, apiargs.MAX_SEARCH)
    apiargs.path("tune", "fmu_dir", fmu_dir, optional=True)
    bounds = _bounds_argument(bounds)
    bounds = [check_bound(b if isinstance(b, Bound) else Bound(b[0], float(b[1][0]), float(b[1][1]),
                                                              len(b[1]) > 2 and b[1][2] == "log"))
              for b in (bounds if isinstance(bounds, list) else bounds.items())]
    if not bounds:
        raise UserError("tune: expected at least one parameter to tune (--param NAME=LOW:HIGH)")
    training = _training(cases, DEFAULT_SUITE if suite == "default" else suite)
    backend = backend or ("fmu" if controller is not None else "plain")
    scns = [(n, _with_row(s, label, controller)) for n, s in training]
    if controller is None:
        fmu, preset, base = _row(scns[0][1], label)
    else:
        fmu, preset, base = str(controller[0]), None, dict(controller[1])
    bounds = _typed(bounds, _kinds(fmu, controller))
    # every name is a parameter of the row, checked before the search (the scenario's validation names the key)
    mid = {b.name: b.from_search(0.5 * (b.to_search(b.low) + b.to_search(b.high))) for b in bounds}
    prepare([s.with_overrides(controllers={label: mid}) for _, s in scns], fmu_dir, backend=backend)

    def evaluate(values) -> tuple[float, dict]:
        return evaluate_set({b.name: b.from_search(v) for b, v in zip(bounds, values)})

    def evaluate_set(params) -> tuple[float, dict]:
        total, per = 0.0, {}
        for name, scn in scns:
            try:
                run_scn = scn.with_overrides(controllers={label: params})
                prep = prepare([run_scn], fmu_dir, backend=backend, build=False)[0]
                m = run_prepared(prep).runs[label].metrics
                noisy = scn.axes[next(iter(scn.axes))].plant.get("encoder_noise", 0.0) > 0
                rest = m["steady_state_true_error_m" if noisy else "steady_state_error_m"]
                cost = (m["max_abs_error_m"] + REST_WEIGHT * rest) / UM
                per[name] = {"max_abs_error_m": m["max_abs_error_m"], "rest_m": rest, "cost_um": cost}
            except (ScenarioError, RuntimeError, FloatingPointError, ValueError) as exc:
                cost = FAILED_UM
                per[name] = {"error": " ".join(str(exc).split())[:200], "cost_um": cost}
            total += cost
        return total, per

    n_pop = 2 ** math.ceil(math.log2(max(5, popsize * len(bounds))))  # scipy's Sobol start: a power of 2
    bar = progress(desc=f"tune {label}", total=(maxiter + 1) * n_pop) if progress else None
    count = [0]

    def cost(values):
        count[0] += 1
        if bar is not None:
            bar.update(1)
        return evaluate(values)[0]

    lo = [b.to_search(b.low) for b in bounds]
    hi = [b.to_search(b.high) for b in bounds]
    own = {**(_defaults(fmu) if controller is None else _start_values(controller)), **base}
    x0 = [b.to_search(own[b.name]) if b.name in own and b.low <= own[b.name] <= b.high else None for b in bounds]
    start, start_per = evaluate_set({})  # the row as it is
    if all("error" in c for c in start_per.values()):  # nothing to compare a candidate with: a failing FMU
        first = next(iter(start_per.items()))
        raise UserError(f"tune: every training run of {label} as it is failed ({first[0]}: {first[1]['error']}); "
                        "expected a controller that runs the training cases")
    try:
        res = differential_evolution(cost, list(zip(lo, hi)), seed=seed, maxiter=maxiter, popsize=popsize,
                                     polish=False, tol=0.0, init="sobol", integrality=[b.integer for b in bounds],
                                     x0=x0 if all(v is not None for v in x0) else None)
    finally:
        if bar is not None:
            bar.close()
    # the values as the row writes them (4 significant digits), and their cost, run again
    tuned = {b.name: b.from_search(v) if b.integer else float(f"{b.from_search(v):.4g}") for b, v in zip(bounds, res.x)}
    best, per = evaluate_set(tuned)
    if best > start and all(b.name in own for b in bounds):
        # never a row worse than the one it started from: a closed loop's cost can be rough at the scale of the
        # rounding (a threshold event moves by a sample), so the search's best need not survive it
        kept = {b.name: own[b.name] for b in bounds}  # the row's own values: its cost is the start's
        return TuneResult(label, fmu, preset, base, kept, start, start, start_per, count[0], seed, bounds,
                          improved=False)
    return TuneResult(label, fmu, preset, base, tuned, best, start, per, count[0], seed, bounds)


def _start_values(controller) -> dict:
    """{parameter: start value} of a user's FMU (its model description; {} when it cannot be read)."""
    convert = {"Real": float, "Integer": int, "Enumeration": int}
    out = {}
    for v in _user_parameters(controller):
        if v.type in convert and v.start is not None:
            try:
                out[v.name] = convert[v.type](v.start)
            except (TypeError, ValueError):
                pass
    return out


def _defaults(fmu) -> dict:
    """A project law's parameter defaults ({} for a user's FMU)."""
    from .registry import CONTROLLERS, law_class

    if fmu not in CONTROLLERS:
        return {}
    return {n: p.default for n, p in law_class(fmu).PARAMS.items()}
