"""pztsim: FMI 2.0 co-simulation of a piezoelectric friction-drive positioning stage.

The Python API (README "Python API"); the ``pztsim`` command is a thin layer over it (pztsim/cli.py):

    load_scenario(path) -> Scenario               a validated scenario file (SI units)
    run(scenario, *, fmu_dir=None, out=None, plots=False, ...) -> ScenarioResult
                                                  result.runs[label].metrics / .data
    identify(scenario, *, fmu_dir=None, out=None, plots=False, ...) -> IdentificationResult
    export_ssp(scenario, label, out, fmu_dir=None) -> Path
    run_ssp(archive, tool="libcosim", observe=(...)) -> (times, columns)
    sweep(spec, *, out=None, scheduler=None, workers=None, ...) -> SweepResult   (Dask; rows, percentiles)
    score(suite=DEFAULT_SUITE, *, controllers=None, ...) -> Scorecard           (the scorecard)
    tune(cases, label, bounds, *, seed=0, ...) -> TuneResult                    (a controller tuned on cases)
    validate(paths=None) -> {fmu: [problems]}
    build(out=None, names=None) -> [paths]

Every function raises (``ScenarioError``/``UserError`` for the user's mistakes, naming the file and the
key; ``FmuError`` for a failed simulation; ``BuildError``) and never prints or exits.  The FMUs' sources
are in plant_src/, controller_src/ and fmu_common/; ``build`` packages them with pythonfmu.
"""

__version__ = "0.1.0"

from .errors import BuildError, FmuError, ScenarioError, UserError
from .results import RunData, ScenarioResult
from .runner import run
from .scenario import Scenario, load_scenario
from .score import Scorecard, load_suite, score
from .ssp.export import export_ssp
from .ssp.run import run_ssp
from .sweep import load_spec, sweep
from .tune import TuneResult, tune
from .fmu.validate import validate


def build(out=None, names=None):
    """Build the project's FMUs (all, or those named) into ``out`` (default: the per-user cache folder of the
    current sources, pztsim/fmu/sources.py); returns their paths.  Raises BuildError when pythonfmu fails or an FMU does not validate."""
    from . import apiargs
    from .fmu.build import build_all
    from .registry import FMUS

    apiargs.path("build", "out", out, optional=True)
    if isinstance(names, str):
        names = [names]  # one name alone (a str was iterated: KeyError 'P')
    if names is not None:
        unknown = [n for n in names if n not in FMUS] if isinstance(names, (list, tuple)) else [names]
        if unknown:
            raise UserError(f"build(names=...): expected names of the project's FMUs {list(FMUS)}, got "
                            f"{unknown[0]!r}")
    return build_all(out, names)


def identify(scenario, **kwargs):
    """LuGre identification of the plant of ``scenario`` (Section III); see pztsim.identification.identify."""
    from .identification import identify as _identify

    return _identify(scenario, **kwargs)


__all__ = ["BuildError", "FmuError", "RunData", "Scenario", "ScenarioError", "ScenarioResult", "UserError",
           "Scorecard", "build", "export_ssp", "identify", "load_scenario", "load_spec", "load_suite", "run", "run_ssp",
           "score", "sweep", "TuneResult", "tune", "validate"]
