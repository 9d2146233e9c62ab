"""Running scenarios: the library behind ``pztsim run`` (and ``pztsim.run``).

``run(scenario)`` validates the scenario, resolves (and, for project FMUs, builds) the FMUs, runs every
controller's closed loop (its ``System``, pztsim/system.py) through the master and returns a
``ScenarioResult`` (pztsim/results.py): per controller label the metrics and the samples.  It writes
nothing; ``result.write(out)`` does, and the CLI composes the two.

Library rules: these functions raise (ScenarioError/UserError for the user's mistakes, FmuError for a
failed simulation, BuildError for a failed build, OSError for a failed write) and never print; the CLI
(pztsim/cli.py) prints, shows progress and maps exceptions onto exit codes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .fmu.build import DEFAULT_OUT, ensure_built
from .checks import shown
from .errors import ScenarioError, UserError
from .fmi import FmuInstance, check_loads, load_fmu
from .master import run_system
from .registry import CONTROLLERS, FMUS, PLANT
from .references import KINDS
from .results import Runs, ScenarioResult, evaluate
from .scenario import Scenario, load_scenario
from .scenario_controllers import check_fmu_parameters
from .system import compile_system, controller_diagnostics

BACKENDS = ("fmu", "plain", "auto")
# "auto": the plain classes for the project's own components (bit-identical to their FMUs: the same component
# code, tests/test_studies_backend.py), fmpy only for a user's controller FMU; what sweeps and scorecards use.


def resolve_controller_fmu(scn: Scenario, fmu: str, fmu_dir: Path) -> Path:
    """The .fmu file of a controller: a project FMU in ``fmu_dir``, or a user's file relative to the scenario."""
    if fmu in FMUS:
        return Path(fmu_dir) / f"{fmu}.fmu"
    path = Path(fmu)
    if not path.is_absolute():
        path = (scn.path.parent / path).resolve()
    if path.suffix != ".fmu" or not path.is_file():
        raise ScenarioError(f"{scn.path}: [[controller]] fmu: expected a project FMU name ({', '.join(CONTROLLERS)}) or "
                            f"the path of an existing .fmu file, got {fmu!r}")
    return path


class Prepared:
    """A scenario with its FMUs loaded (back end "fmu") and every controller's interface and parameters
    checked: ``system(label)`` is that controller's closed loop, ``instances(system)`` its instances."""

    def __init__(self, scn: Scenario, fmu_dir: Path, backend: str):
        self.scn = scn
        self.backend = backend
        self.fmu_dir = Path(fmu_dir)
        self._models = {}  # FMU name or user path -> FmuModel (back end "fmu")
        self._diagnostics = {}
        for spec in scn.controllers:
            if backend == "plain" or (backend == "auto" and spec.fmu in FMUS):
                if spec.fmu not in FMUS:
                    raise UserError(f"{scn.path}: [[controller]] {spec.label}: the plain back end runs project "
                                    f"controllers only, got fmu = {spec.fmu!r}")
                from .plain import component_variables

                self._diagnostics[spec.label] = controller_diagnostics(component_variables(spec.fmu, "output"),
                                                                       spec.fmu, component_variables(spec.fmu, "input"))
                continue
            model = load_fmu(resolve_controller_fmu(scn, spec.fmu, fmu_dir))
            self._models[spec.label] = model
            self._diagnostics[spec.label] = controller_diagnostics(model.names("output"), model.path,
                                                                   model.names("input"))
            if spec.fmu not in FMUS:
                check_loads(model)  # a user's FMU whose binary does not load: refused before anything runs
                for params in spec.parameters.values():
                    check_fmu_parameters(scn, spec.label, model, params)
        if backend == "fmu":
            plant = load_fmu(self.fmu_dir / f"{PLANT}.fmu")
            known = set(plant.names("parameter"))
            for axis in scn.axes.values():
                for k in axis.plant:
                    if k not in known:
                        raise ScenarioError(f"{scn.path}: plant parameter {k}: not a parameter of {plant.path.name}; "
                                            "rebuild the FMUs (pztsim build)")

    def system(self, label: str, coupling: str | None = None):
        """The closed loop of controller ``label`` (``coupling``: the master's, if not the scenario's)."""
        spec = self.scn.controller(label)
        fmu = str(self._models[label].path) if spec.fmu not in FMUS and self.backend != "plain" else spec.fmu
        return compile_system(self.scn, label, self._diagnostics[label], coupling=coupling, fmu=fmu)

    def check_loads(self) -> None:
        """Refuse (UserError naming the file) any FMU of this scenario's loops that does not load or
        instantiate here (fmi.check_loads): before a study sends them to workers that would each fail."""
        if self.backend != "fmu":
            return
        for spec in self.scn.controllers:
            for c in self.system(spec.label).components:
                check_loads(self.fmu_file(c))

    def fmu_file(self, component) -> Path:
        """The .fmu file of a system component (back end "fmu")."""
        return self.fmu_dir / f"{component.fmu}.fmu" if component.fmu in FMUS else Path(component.fmu)

    def instances(self, system) -> dict:
        """{component name: a new instance of this back end} for ``system``."""
        if self.backend != "fmu":
            from .plain import PlainInstance

            return {c.name: PlainInstance(c.fmu, c.name) if c.fmu in FMUS else FmuInstance(load_fmu(Path(c.fmu)), c.name)
                    for c in system.components}
        return {c.name: FmuInstance(load_fmu(self.fmu_file(c)), c.name) for c in system.components}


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


def writable_file(path: Path, what: str) -> Path:
    """Prove that the file ``path`` can be written (its folder created if needed, and writable; not a folder), or
    raise UserError naming it: checked before the work that ends in writing it, not after."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{what} {path}: expected a file name, got a folder")
    if not path.name or len(path.name.encode()) > 200:
        raise UserError(f"{what} {path}: expected a file name of 1 to 200 bytes")
    writable_dir(path.parent, what + " folder")
    return path


def prepare(scenarios, fmu_dir=None, *, backend: str = "fmu", build: bool = True, log=None) -> list[Prepared]:
    """Validate every scenario (paths or Scenario objects), build what is missing, load and check FMUs."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise UserError(f"backend: expected one of {BACKENDS}, got {shown(backend)}")
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    scenarios = [s if isinstance(s, Scenario) else load_scenario(s) for s in scenarios]
    names = [s.name for s in scenarios]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ScenarioError(f"scenario names {sorted(dup)} appear more than once; results would overwrite each other")
    if backend != "plain":
        for s in scenarios:  # user FMUs exist, and are archives that can be opened? (before any build)
            for c in s.controllers:
                path = resolve_controller_fmu(s, c.fmu, fmu_dir)
                if c.fmu not in FMUS:
                    load_fmu(path)
        if build and backend == "fmu":
            needed = {PLANT} | {KINDS[s.reference_kind].fmu for s in scenarios} | \
                {c.fmu for s in scenarios for c in s.controllers if c.fmu in FMUS}
            build_stale(sorted(needed), Path(fmu_dir), log=log)
    return [Prepared(s, fmu_dir, backend) for s in scenarios]


def build_stale(names, fmu_dir: Path, log=None) -> None:
    """Build the project FMUs of ``names`` that are missing, damaged or stale in ``fmu_dir``; the folder is checked
    for writing only then (a complete cache is only read: it may be read-only)."""
    from .fmu import sources
    from .fmu.build import BUILDS, is_stale

    stale = [n for n in names if is_stale(BUILDS[n], fmu_dir / f"{n}.fmu")]
    if stale:
        writable_dir(fmu_dir, "--fmu-dir" if fmu_dir != sources.default_fmu_dir() else
                     "the FMU cache (XDG_CACHE_HOME or ~/.cache, or give --fmu-dir)")
        ensure_built(stale, fmu_dir, log=log)


def run_prepared(prep: Prepared, progress=None, on_run=None, labels=None) -> ScenarioResult:
    """Run every controller of a prepared scenario (``labels``: only those).  ``progress(desc=..., total=...)``
    makes a bar; ``on_run(scenario, run)`` is called with each RunData as it is done (the CLI starts its figure
    then)."""
    scn = prep.scn
    result = ScenarioResult(scn, Runs())
    for spec in scn.controllers:
        if labels is not None and spec.label not in labels:
            continue
        system = prep.system(spec.label)
        bar = progress(desc=f"{scn.name}/{spec.label}", total=scn.n_steps) if progress else None
        try:
            trace, stepped = run_system(system, prep.instances(system), progress=bar.update if bar else None)
        finally:
            if bar is not None:
                bar.close()
        result.runs[spec.label] = evaluate(scn, system, spec.label, trace, stepped)
        if on_run is not None:
            on_run(scn, result.runs[spec.label])
    return result


def _check_arguments(**given):
    """The keyword arguments of ``run``: UserError naming the first of the wrong type (before any work)."""
    for name, value in given.items():
        if name in ("fmu_dir", "out"):
            ok = value is None or isinstance(value, (str, os.PathLike))
            expected = "a folder path (str or Path) or None"
        elif name in ("progress", "log"):
            ok, expected = value is None or callable(value), "a callable or None"
        else:
            ok, expected = isinstance(value, bool), "True or False"
        if not ok:
            raise UserError(f"run({name}=...): expected {expected}, got a value of type {type(value).__name__}")


def run(scenario, *, fmu_dir=None, out=None, plots=False, progress=None, backend="fmu", build=True,
        log=None) -> ScenarioResult:
    """Run one scenario with each of its controllers and return the results.

    Parameters
    ----------
    scenario : str, Path or Scenario
        A scenario TOML file (docs/scenarios.md), the name of a bundled scenario ("x_cubic_5mms") or a
        ``Scenario`` from ``load_scenario``.
    fmu_dir : path, optional
        Where the project FMUs are (default: the per-user cache, pztsim/fmu/sources.py); missing or stale ones are built
        there first unless ``build=False``.
    out : path, optional
        A convenience: ``result.write(out, plots=plots)`` after the run (``out/<scenario name>/`` gets exactly
        the files ``pztsim run`` writes).  When None nothing is written.
    plots : bool
        With ``out``: write the PNG figures too.
    progress : callable, optional
        ``progress(desc=str, total=int)`` returning an object with ``update(n)`` and ``close()`` (tqdm fits).
    backend : "fmu", "plain" or "auto"
        "fmu": the FMUs through fmpy (the default); "plain": the same components as Python classes;
        "auto": the project's components as Python classes, a user's controller FMU through fmpy.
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
    _check_arguments(fmu_dir=fmu_dir, out=out, progress=progress, log=log, plots=plots, build=build)
    out = Path(out).absolute() if out is not None else None  # now: a user's FMU may change the working folder
    prep = prepare([scenario], fmu_dir, backend=backend, build=build, log=log)[0]
    if out is not None:
        writable_dir(out, "out")
    result = run_prepared(prep, progress=progress)
    if out is not None:
        result.write(out, plots=plots)
    return result
