"""The project's FMUs, written once: what each one is, where its sources are, and what runs inside it.

Every other module asks this table: the build (which script and packages make each FMU), the plain back
end (which component class an FMU runs), the runner and the scenario checks (which FMUs are the
project's, which law validates a controller's parameters), the system description (which reference
generator serves a reference kind) and the SSP export.

    name        the slave class = the model identifier = the file stem (``<name>.fmu``)
    role        "plant", "controller" or "reference"
    script      the pythonfmu slave script (a thin facade), relative to the source root
    packages    the helper packages bundled into the FMU, relative to the source root
    component   "module:Class" of the plain co-simulation component the FMU runs (fmu_common/component.py)
    law         controllers: "module:Class" of the control law, whose ``reset`` validates every parameter
    references  reference generators: the reference kinds they serve (pztsim/references.py)
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from .errors import UserError


@dataclass(frozen=True)
class ProjectFmu:
    name: str
    role: str
    script: str
    packages: tuple
    component: str
    law: str | None = None
    references: tuple = ()


_PLANT_PACKAGES = ("plant_src/pztstage_model", "fmu_common")
_CONTROLLER_PACKAGES = ("controller_src/pztctl", "fmu_common")

FMUS = {f.name: f for f in (
    ProjectFmu("PZTStage", "plant", "plant_src/PZTStage.py", _PLANT_PACKAGES,
               "pztstage_model.component:StageComponent"),
    ProjectFmu("FATController", "controller", "controller_src/FATController.py", _CONTROLLER_PACKAGES,
               "pztctl.fat_component:FATComponent", law="pztctl.fat:FATLaw"),
    ProjectFmu("PIDController", "controller", "controller_src/PIDController.py", _CONTROLLER_PACKAGES,
               "pztctl.pid_component:PIDComponent", law="pztctl.pid:PIDLaw"),
    ProjectFmu("TrajectoryGenerator", "reference", "controller_src/TrajectoryGenerator.py", _CONTROLLER_PACKAGES,
               "pztctl.reference_component:TrajectoryComponent", references=("cubic", "sine")),
    ProjectFmu("PathGenerator", "reference", "controller_src/PathGenerator.py", _CONTROLLER_PACKAGES,
               "pztctl.reference_component:PathComponent", references=("circle", "polyline")),
)}

PLANT = next(n for n, f in FMUS.items() if f.role == "plant")
CONTROLLERS = tuple(n for n, f in FMUS.items() if f.role == "controller")


def project_fmu(name: str) -> ProjectFmu:
    """The entry of a project FMU (UserError naming the known ones otherwise)."""
    try:
        return FMUS[name]
    except KeyError:
        raise UserError(f"unknown project FMU {name!r}: expected one of {', '.join(FMUS)}") from None


def reference_fmu(kind: str) -> str:
    """The reference generator that serves the reference ``kind`` (cubic, sine, circle, polyline)."""
    for name, f in FMUS.items():
        if kind in f.references:
            return name
    raise ValueError(f"no project FMU serves the reference kind {kind!r}")


def _load(ref: str):
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def component_class(name: str):
    """The plain component class that the project FMU ``name`` runs."""
    return _load(project_fmu(name).component)


def law_class(name: str):
    """The control law of the project controller ``name`` (None for FMUs that are not controllers)."""
    law = project_fmu(name).law
    return _load(law) if law else None


def law_presets(name: str) -> dict:
    """{preset name: parameters} of the project controller ``name``'s law (its module's PRESETS)."""
    law = project_fmu(name).law
    if not law:
        return {}
    return dict(getattr(importlib.import_module(law.partition(":")[0]), "PRESETS", {}))
