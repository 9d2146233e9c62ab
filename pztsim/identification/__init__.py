"""Friction identification on the plant FMU: the paper's Section III (eqs 5-6), as a library.

    from pztsim.identification import identify, format_summary
    result = identify("data/identify/y_axis.toml", out="results")   # -> IdentificationResult
    print(format_summary(result))

``identify`` never prints or exits.  A mistake in the file raises ``ScenarioError`` (a ``UserError``),
naming the file and the key, before anything is built or run; a plan the plant cannot follow raises
``IdentificationError`` (a ``UserError``).  Nothing is written unless ``out`` is given; then
``out/<name>/`` (``identified.json``, ``points.csv``, ``dead_zone.csv``, ``friction_velocity.png`` when
``plots``) is assembled in a temporary sibling and renamed into place only when complete.

Modules, one job each: ``plan`` (the [identify] table), ``experiment`` (the runs through the FMU),
``fit`` (eq (5)), ``report`` (files, figure, table).  The method is in docs/identification.md.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from pathlib import Path

from .experiment import BreakAway, IdentificationError, Point, run_experiment
from .fit import Creep, check_fit, fit_constrained, fit_creep, fit_direction, static_friction, stribeck_curve
from .plan import DEFAULT_SPEEDS, DIRECTIONS, Job, Plan, load_job, make_plan
from ..models import FRICTION_PARAMETERS, controller_model
from .report import DEAD_ZONE_COLUMNS, POINT_COLUMNS, format_summary, summarize, write_results

__all__ = ["identify", "check_fit", "format_summary", "IdentificationResult", "IdentificationError", "load_job", "make_plan",
           "Plan", "Job", "Point", "BreakAway", "Creep", "fit_creep", "static_friction", "fit_constrained", "fit_direction", "stribeck_curve", "DEFAULT_SPEEDS", "DIRECTIONS",
           "POINT_COLUMNS", "DEAD_ZONE_COLUMNS", "controller_model", "FRICTION_PARAMETERS"]


@dataclass
class IdentificationResult:
    """One identification: ``summary`` is identified.json's dict; ``points`` the constant-speed runs,
    ``break_aways`` the ramps (dead zone) and ``creeps`` their creep-law fits; ``folder`` the written folder, or None when nothing was written."""

    job: Job
    summary: dict
    points: list
    break_aways: list
    creeps: list  # the creep-law fit of each break-away ramp (fit.Creep), same order
    folder: Path | None = None

    @property
    def name(self) -> str:
        return self.job.name

    @property
    def plant(self) -> dict:
        return self.job.plant


def identify(scenario_or_path, *, fmu_dir=None, out=None, plots=False, progress=None) -> IdentificationResult:
    """Identify the plant in FILE's [plant] with the plan in its [identify].

    scenario_or_path: a path to the TOML file, or a ``Job`` already loaded with ``load_job``.
    fmu_dir: where the project's PZTStage.fmu is (built there on the way when missing or stale); None = the per-user FMU cache, pztsim/fmu/sources.py.
    out: a results folder; None = write nothing.  plots: also draw friction_velocity.png (only with out).
    progress: None, or a callable(n) told of each n runs done (n_tasks in all: ``job.plan.n_tasks``).
    """
    from .. import apiargs
    from ..fmu.build import DEFAULT_OUT, ensure_built

    apiargs.path_or("identify", "scenario_or_path", scenario_or_path, (Job,), "a Job (load_job)")
    apiargs.path("identify", "fmu_dir", fmu_dir, optional=True)
    apiargs.path("identify", "out", out, optional=True)
    if progress is not None and not callable(progress):
        raise UserError(f"identify(progress=...): expected a callable or None, got a value of type "
                        f"{type(progress).__name__}")
    job = scenario_or_path if isinstance(scenario_or_path, Job) else load_job(scenario_or_path)
    fmu = ensure_built(["PZTStage"], Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT)["PZTStage"]
    t0 = _time.perf_counter()
    tick = (lambda: progress(1)) if progress is not None else None
    try:  # what the runs find (no motion in a direction, too few ramp samples): named with the file
        exp = run_experiment(job, fmu, progress=tick)
        creeps = [fit_creep(job.plant["Kf"] * b.u, b.x, job.plan.creep_range) for b in exp.break_aways]
    except IdentificationError as exc:
        if str(exc).startswith(str(job.path)):
            raise
        raise IdentificationError(f"{job.path}: {exc}") from None
    summary = summarize(job, exp, creeps, _time.perf_counter() - t0)
    check_fit(summary, exp.points, str(job.path))
    result = IdentificationResult(job, summary, exp.points, exp.break_aways, creeps)
    if out is not None:
        result.folder = write_results(result, Path(out), plots=plots)
    return result
