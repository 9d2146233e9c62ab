"""Identified friction models: what the controllers believe about an axis's friction.

``pztsim identify`` (Section III, pztsim/identification/) writes ``identified.json``: eq (5)'s alpha0, alpha1,
sigma2, vs per direction.  The committed results for the two axes are ``data/identified/x_axis.json`` and
``data/identified/y_axis.json``; a scenario's controllers get the model of their axis's plant preset unless
the file names another (``model = "path/to/identified.json"``), and single values can still be set in
``[controller.parameters]``.

The controller parameters of a model (``controller_model``): Fc = alpha0, Fs = alpha0 + alpha1, vs, sigma2
per direction, and f_max = F_MAX_MARGIN x the larger Fs (eq (8)'s bound on the stuck force), each rounded to
6 significant digits: the fit's 95 % confidence intervals are in the third digit (docs/identification.md), so
six digits carry the model exactly and read the same in a scenario file, a table and an SSP parameter set.

F_MAX_MARGIN = 1.2: in eq (8)'s saturated branch the stuck force is clipped to f_max, and a plant whose static
friction is above it is pushed by the law's feedback alone: it stops at (Fs_plant - f_max) / k0 from the
reference (a y sine with friction 9-12 % above the model rested 3.5 um off at 1.0 x).  The bound covers what the
plant's static friction can be against the identified one: a 12 % model error, the 3.5 % ripple along the
travel and the drift of a run (1.16-1.17 x), and the committed 15 % files (1.15 x 1.035 = 1.19).
The paper's published laws (the controllers' ``preset = "paper"``) keep eq (8) as written: f_max = the larger
identified Fs (``paper_model``).

The observer's bristles (sigma0, sigma1; the paper identifies neither): the controllers' nominal sigma0 = 2.5e5 N/m
is a presliding range Fs/sigma0 of about 3.1 um at the larger static friction of x (0.77 N, pztctl/observer.py).
The same rule for every axis: sigma0 = max(Fs) / PRESLIDING_RANGE, to 2 significant digits (the range is "about
3 um"), and sigma1 = sqrt(sigma0 m) with Table 1's m, to 3: on x that is the nominal 2.5e5 and 189 exactly; on y
(Fs 2.0 N) 6.5e5 and 304, where x's 2.5e5 is a range of 8 um, 2.5 x y's.  A held force is swung by the
reference-led observer over the displacement 2 Fs/sigma0, so with 8 um every y start and reversal lagged the
slide's 3.6 um: docs/controllers.md, "The y break-away floor".
"""

from __future__ import annotations

import math
from pathlib import Path

from fmu_common import paper

from .errors import ScenarioError, UserError
from .jsonfile import load_json
from .fmu.sources import project_file

DIRECTIONS = ("pos", "neg")
FRICTION_PARAMETERS = ("Fc_pos", "Fs_pos", "vs_pos", "sigma2_pos", "Fc_neg", "Fs_neg", "vs_neg", "sigma2_neg", "f_max",
                       "sigma0", "sigma1")
DATA_ROOT = project_file("data").parent  # the folder holding data/identified/ (the checkout, or the package's files)
IDENTIFIED = project_file("data/identified")


F_MAX_MARGIN = 1.2
PRESLIDING_RANGE = 3.1e-6  # m, the observer's Fs/sigma0 at the larger static friction (the module docstring)
MASS = paper.FAT_TABLE1["m"]  # kg, Table 1's m: sigma1 = sqrt(sigma0 m)


def _digits(value: float) -> float:
    return float(f"{value:.6g}")


def controller_model(summary: dict) -> dict:
    """The LuGre friction parameters of a PIDController / FATController from an identification (identified.json's
    dict): Fc = alpha0, Fs = alpha0 + alpha1, vs, sigma2 per direction, and f_max = F_MAX_MARGIN x the larger
    Fs, to 6 significant digits (the module docstring says why)."""
    out = {}
    for d in DIRECTIONS:
        p = summary[d]
        out.update({f"Fc_{d}": _digits(p["alpha0"]), f"Fs_{d}": _digits(p["alpha0"] + p["alpha1"]),
                    f"vs_{d}": _digits(p["vs"]), f"sigma2_{d}": _digits(p["sigma2"])})
    fs = max(out["Fs_pos"], out["Fs_neg"])
    out["f_max"] = _digits(F_MAX_MARGIN * fs)
    out["sigma0"] = float(f"{fs / PRESLIDING_RANGE:.2g}")
    out["sigma1"] = float(f"{math.sqrt(out['sigma0'] * MASS):.3g}")
    return out


def paper_model(model: dict) -> dict:
    """``model`` (controller_model's dict) with eq (8)'s bound as the paper has it: f_max = the larger Fs."""
    return {**model, "f_max": _digits(max(model["Fs_pos"], model["Fs_neg"]))}


def default_model_file(preset: str) -> Path:
    """The committed identification of the axis whose plant preset is ``preset``."""
    return IDENTIFIED / f"{preset}_axis.json"


def resolve_model_file(value, scenario_path: Path, key: str) -> Path:
    """The identified.json a scenario's ``model = "..."`` names: a path relative to the scenario file, or
    else to the project folder that holds data/ (so ``model = "data/identified/y_axis.json"`` works from
    any scenario folder)."""
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{scenario_path}: {key}: expected the path of an identified.json (pztsim identify), "
                            f"got {value!r}")
    p = Path(value)
    candidates = [p] if p.is_absolute() else [Path(scenario_path).parent / p, DATA_ROOT / p]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise ScenarioError(f"{scenario_path}: {key}: expected the path of an identified.json, relative to the scenario "
                        f"file or to the project folder; no file at {' or '.join(str(c) for c in candidates)}")


def load_model(path: Path, where: str) -> dict:
    """The controller parameters of the identified.json at ``path``; ScenarioError naming ``where`` (the
    scenario file and key) when it is not a readable identification."""
    try:
        summary = load_json(path, "an identified.json (pztsim identify)")
    except UserError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    for d in DIRECTIONS:
        for k in ("alpha0", "alpha1", "sigma2", "vs"):
            v = summary.get(d, {}).get(k) if isinstance(summary.get(d), dict) else None
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"{where}: {path}: {d}.{k}: expected a finite number (an identified.json of "
                                    f"pztsim identify), got {v!r}")
    return controller_model(summary)
