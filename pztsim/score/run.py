"""Running a suite: every case's scenario for the scored controllers, on this process or on Dask."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..checks import shown
from ..errors import ScenarioError, UserError
from .families import family_table
from .suite import DEFAULT_SUITE, Suite, case_scenarios, load_suite
from .tables import compact_markdown, format_table, markdown_table
from .targets import targets


@dataclass
class Scorecard:
    suite: Suite
    rows: dict  # case name -> {label: the run's metrics (summary.json's dict), or the error text of a failed run}
    labels: list  # the controllers scored, in order
    targets: list
    folder: Path | None = None

    def summary(self) -> dict:
        """scorecard.json's content."""
        return {"suite": self.suite.name, "file": str(self.suite.path), "controllers": self.labels,
                "roles": {"adaptive": self.suite.adaptive, "ablation": self.suite.ablation,
                          "baseline": self.suite.baseline, "compare": self.suite.compare},
                "cases": {c.name: {"kind": c.kind, "scenario": str(c.scenario.path), "runs": self.rows[c.name]}
                          for c in self.suite.cases},
                "families": family_table(self),
                "targets": [t.__dict__ for t in self.targets]}

    def table(self) -> str:
        return format_table(self)

    def markdown(self, compact: bool = False) -> str:
        """Markdown: a row per case and controller, or (``compact``) a row per case."""
        return compact_markdown(self) if compact else markdown_table(self)

    def write(self, out, plots: bool = True) -> Path:
        """``out/<suite name>/``: scorecard.json, scorecard.md and, with ``plots``, scorecard.png (atomically)."""
        from ..atomic import atomic_folder

        with atomic_folder(Path(out), f"score_{self.suite.name}") as tmp:
            (tmp / "scorecard.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
            (tmp / "scorecard.md").write_text(self.markdown() + "\n")
            if plots:
                from ..plots.score import plot_scorecard

                plot_scorecard(self, tmp / "scorecard.png")
        self.folder = Path(out) / f"score_{self.suite.name}"
        return self.folder


def _one_line(exc) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


def _controllers_argument(controllers) -> dict:
    """score's ``controllers``: {label: (path of an .fmu, {parameter: value})}, a bare path meaning no parameters;
    UserError naming the label for any other shape (a ValueError or TypeError before)."""
    from .. import apiargs

    if controllers is None:
        return {}
    if not isinstance(controllers, dict):
        raise UserError(f"score(controllers=...): expected {{label: (path of an .fmu, {{parameter: value}})}}, got a "
                        f"value of type {type(controllers).__name__}")
    extra = {}
    for label, value in controllers.items():
        apiargs.text("score", "controllers' label", label)
        if isinstance(value, (str, os.PathLike)):
            value = (value, {})
        if not (isinstance(value, (tuple, list)) and len(value) == 2 and isinstance(value[1], dict)):
            raise UserError(f"score(controllers=...): {label}: expected (path of an .fmu, {{parameter: value}}), got "
                            f"{shown(value)}")
        extra[label] = (Path(apiargs.path("score", f"controllers[{label!r}]", value[0])), dict(value[1]))
    return extra


def score(suite=DEFAULT_SUITE, *, controllers=None, fmu_dir=None, backend="auto", workers=None, scheduler=None,
          progress=None, out=None, plots=True) -> Scorecard:
    """Run a suite (a path or a Suite) for its controllers and the caller's ``controllers`` ({label: (path of
    an .fmu, {parameter: value})}) and return the scorecard; ``out``: also write it there.  ``workers`` > 1
    or ``scheduler``: the runs go to Dask as the sweep's samples do (docs/sweep.md).  A run that fails is
    recorded with its error (its row shows it); mistakes in the suite, and an FMU of ``controllers`` that does not
    load, raise a UserError before anything runs.  ``backend``: "auto" (the project's laws on the plain back end,
    which gives the FMUs' samples bit for bit, tests/test_api.py, at a fraction of the cost; a user's FMU through
    fmpy; with Dask, the same on the workers: pztsim/sweep/worker.py), "fmu" (everything through fmpy) or "plain"."""
    from .. import apiargs
    from ..runner import prepare, run_prepared

    apiargs.path_or("score", "suite", suite, (Suite,), "a Suite (load_suite)")
    apiargs.workers("score", workers)
    apiargs.text("score", "scheduler", scheduler, optional=True)
    apiargs.path("score", "out", out, optional=True)
    apiargs.path("score", "fmu_dir", fmu_dir, optional=True)
    suite = suite if isinstance(suite, Suite) else load_suite(suite)
    extra = _controllers_argument(controllers)
    clash = [lb for lb in extra if lb in suite.controllers]
    if clash:
        raise ScenarioError(f"--controller {clash[0]}: the label of one of the suite's controllers; choose another")
    cases = case_scenarios(suite, extra)
    labels = [*suite.controllers, *extra]
    if backend == "auto" and ((workers and workers > 1) or scheduler):
        backend = "fmu"  # the FMU files go to Dask's workers (built and checked here); they run them on "auto"
    # "auto" (runner.py): within each case's loops, the project's laws as plain classes, a user's FMU via fmpy
    preps = prepare([scn for _, scn in cases], fmu_dir, backend=backend)
    rows: dict = {}
    if (workers and workers > 1) or scheduler:
        from ..sweep import run_scenarios

        for prep in preps:  # an FMU that does not load: refused here, not a scorecard of failed rows
            prep.check_loads()

        results = run_scenarios([scn for _, scn in cases], fmu_dir=fmu_dir, workers=workers, scheduler=scheduler,
                                progress=progress)
        for (case, _), res in zip(cases, results):
            rows[case.name] = res
    else:
        bar = progress(desc=f"score {suite.name}", total=len(cases)) if progress else None
        try:
            for (case, scn), prep in zip(cases, preps):
                row = {}
                for ct in scn.controllers:  # each run on its own: a user's FMU that fails fails its own cell only
                    try:
                        row[ct.label] = run_prepared(prep, labels=[ct.label]).runs[ct.label].metrics
                    except Exception as exc:  # noqa: BLE001 - one failed run is a cell, not the end of the scorecard
                        if isinstance(exc, UserError):
                            raise
                        row[ct.label] = _one_line(exc)
                rows[case.name] = row
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
    card = Scorecard(suite, rows, labels, targets(suite, rows))
    if out is not None:
        card.write(out, plots=plots)
    return card

