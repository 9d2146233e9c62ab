"""The X-Y table: two-axis scenario files and contour metrics.

A two-axis scenario file (SI units):

    name = "xy_circle_1mm_0p5hz"
    [run]          step, stop, coupling, delay_steps            (as single-axis files)
    [axes.x.plant] preset = "x" (the default for x), any PZTStage parameter
    [axes.y.plant] preset = "y" (the default for y), ...
    [axes.x.controllers.<label>]  that controller's parameters on this axis (merged over the common ones)
    [path]         kind = "circle": centre = [x, y], radius, frequency (Hz) or speed (m/s), cycles,
                                    start_angle (rad, default 0), dwell
                   kind = "polyline": points = [[x, y], ...], speed (m/s, each segment), dwell (each corner)
    [[controller]] label, fmu, [controller.parameters]: one controller pair, the same FMU on both axes

The master (pztsim/master.py ``run_axes``) steps the PathGenerator FMU, and per axis a controller and a
PZTStage, in one loop.  Columns: time, then the x axis's block (x_ref, x_v_ref, x_a_ref, x, x_true, x_v,
x_F_friction, x_z, x_u, x_u_plant, x_F_hat, ...), then the y axis's (y_ref, ..., y, ...), then
contour_error.

Metrics (summary.json, per controller; e = the encoder readings' distance from the path):
    max_contour_error_m, rms_contour_error_m   the contour error: the distance of the measured point
                          (x, y) from the commanded path (exact for circles and polylines), not from the
                          current reference point
    max_axis_error_m      {"x": .., "y": ..}: max |x_ref - x| per axis
    steady_state_error_m  {"x": .., "y": ..}: max |e| per axis over the final 0.25 s (at rest)
    quadrant_glitch_m     the largest contour error within 50 ms of any axis reversal while moving
                          (an axis's v_ref changes sign between samples, or through a single zero
                          sample); None when no axis reverses while moving
    corner_error_m        polylines: the largest contour error within 50 ms of arriving at or leaving a
                          corner; None for a circle
    corner_steady_state_m polylines: {"x": .., "y": ..}: max |e| per axis over the last 0.1 s of every
                          corner dwell; None for a circle
    control_tv_V_per_s    {"x": .., "y": ..}
    steps, wall_s
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checks import Checker, is_number
from .errors import ScenarioError
from .metrics import FINAL_REST_S, REVERSAL_WINDOW_S

AXES = ("x", "y")
PATH_KEYS = {
    "circle": {"kind": None, "centre": [0.0, 0.0], "radius": None, "frequency": 0.0, "speed": 0.0, "cycles": None,
               "start_angle": 0.0, "dwell": 0.5},
    "polyline": {"kind": None, "points": None, "speed": None, "dwell": 0.5},
}
TOP_KEYS = {"name", "description", "run", "axes", "path", "controller"}
CORNER_REST_S = 0.1
MAX_POINTS = 16


@dataclass
class XYController:
    label: str
    fmu: str
    parameters: dict  # axis -> {parameter: value}: the common ones updated with the axis's own


@dataclass
class XYScenario:
    """A validated two-axis scenario (SI units); ``plants[axis]`` is every PZTStage parameter of that axis."""

    path: Path
    name: str
    description: str
    step: float
    stop: float
    coupling: str
    delay_steps: int
    presets: dict
    plants: dict
    path_kind: str
    path_table: dict  # the [path] table with defaults filled in (no "kind")
    controllers: list = field(default_factory=list)
    raw: dict = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return int(round(self.stop / self.step))

    def make_path(self):
        from pztctl.path import CirclePath, PolylinePath

        t = self.path_table
        if self.path_kind == "circle":
            return CirclePath(t["centre"], t["radius"], t["cycles"], frequency=t["frequency"] or None,
                              speed=t["speed"] or None, start_angle=t["start_angle"], dwell=t["dwell"])
        return PolylinePath(t["points"], t["speed"], t["dwell"])

    def path_parameters(self) -> dict:
        """The PathGenerator FMU's parameters."""
        t = self.path_table
        if self.path_kind == "circle":
            return {"kind": 0, "centre_x": t["centre"][0], "centre_y": t["centre"][1], "radius": t["radius"],
                    "frequency": t["frequency"], "speed": t["speed"], "cycles": t["cycles"],
                    "start_angle": t["start_angle"], "dwell": t["dwell"]}
        p = {"kind": 1, "n_points": len(t["points"]), "speed": t["speed"], "dwell": t["dwell"]}
        for i, (x, y) in enumerate(t["points"]):
            p[f"points_x[{i + 1}]"], p[f"points_y[{i + 1}]"] = x, y
        return p

    def with_overrides(self, *, name=None, **sections) -> "XYScenario":
        """A revalidated copy; ``sections`` maps a dotted table ("axes.x.plant", "path", ...) to new values."""
        doc = copy.deepcopy(self.raw)
        if name is not None:
            doc["name"] = name
        for dotted, values in sections.items():
            table = doc
            for part in dotted.split("."):
                table = table.setdefault(part, {})
            table.update(values)
        return xy_scenario_from_document(doc, self.path)

    def only(self, *labels) -> "XYScenario":
        from dataclasses import replace

        unknown = [lb for lb in labels if lb not in {c.label for c in self.controllers}]
        if unknown:
            raise ScenarioError(f"{self.path}: [[controller]] {unknown[0]}: no controller with that label; expected "
                                f"one of {[c.label for c in self.controllers]}")
        return replace(self, controllers=[c for c in self.controllers if c.label in labels])


def _path_table(doc, c: Checker):
    from .scenario import kind_table

    def value(k, v):
        if k == "centre":
            if not isinstance(v, list) or len(v) != 2 or not all(is_number(x) for x in v):
                c.fail("[path] centre", "[x, y] in m", v)
            return [float(x) for x in v]
        if k == "points":
            if (not isinstance(v, list) or not 2 <= len(v) <= MAX_POINTS
                    or not all(isinstance(p, list) and len(p) == 2 and all(is_number(x) for x in p) for p in v)):
                c.fail("[path] points", f"a list of 2 to {MAX_POINTS} points [x, y] in m", v)
            return [[float(x), float(y)] for x, y in v]
        return c.number(v, f"[path] {k}", minimum=0.0 if k in ("frequency", "speed") else None)

    kind, out = kind_table(c, c.table(doc, "path"), "path", PATH_KEYS, value)
    if kind == "circle" and (out["frequency"] > 0.0) == (out["speed"] > 0.0):
        c.fail("[path] frequency", "exactly one of frequency (Hz) and speed (m/s) > 0", [out["frequency"], out["speed"]])
    return kind, out


def _controllers(doc, c: Checker, axes_doc):
    from .scenario import _controllers as single_axis_controllers

    common = single_axis_controllers(doc, c)
    labels = {s.label for s in common}
    out = []
    for axis in AXES:
        own = axes_doc[axis].get("controllers", {})
        if not isinstance(own, dict):
            c.fail(f"[axes.{axis}.controllers]", "a table of [axes.{axis}.controllers.<label>] tables", own)
        for label, params in own.items():
            if label not in labels:
                c.fail(f"[axes.{axis}.controllers.{label}]", f"the label of a [[controller]] ({sorted(labels)})", label)
            if not isinstance(params, dict) or not all(is_number(v) or isinstance(v, bool) for v in params.values()):
                c.fail(f"[axes.{axis}.controllers.{label}]", "a table of finite numbers", params)
    for spec in common:
        per_axis = {axis: dict(spec.parameters, **axes_doc[axis].get("controllers", {}).get(spec.label, {}))
                    for axis in AXES}
        out.append(XYController(spec.label, spec.fmu, per_axis))
    return out


def xy_scenario_from_document(doc: dict, path: Path) -> XYScenario:
    from .scenario import header, plant_parameters, run_stop, run_table

    path = Path(path)
    c = Checker(path)
    c.keys(doc, TOP_KEYS, "")
    name, description = header(doc, c, path)
    run, step, coupling, delay = run_table(doc, c)
    axes_doc = c.table(doc, "axes")
    c.keys(axes_doc, set(AXES), "[axes] ")
    for axis in AXES:
        if not isinstance(axes_doc.get(axis), dict):
            c.fail(f"[axes.{axis}]", "a table (both axes are required)", axes_doc.get(axis))
        c.keys(axes_doc[axis], {"plant", "controllers"}, f"[axes.{axis}] ")
    kind, table = _path_table(doc, c)
    from pztctl.trajectory import TrajectoryError

    scn = XYScenario(path, name, description, step, 0.0, coupling, delay, {}, {}, kind, table, [], doc)
    try:
        p = scn.make_path()
    except TrajectoryError as exc:
        raise ScenarioError(f"{path}: [path] {exc}") from None
    for i, axis in enumerate(AXES):
        preset, plant, overrides = plant_parameters(doc, path, key=f"axes.{axis}.plant", default_preset=axis)
        if "x0" not in overrides:
            plant["x0"] = p.start[i]
        scn.presets[axis], scn.plants[axis] = preset, plant
        lo, hi = plant["x_min"], plant["x_max"]
        # the path's extent on this axis (a circle's whole circle)
        if kind == "polyline":
            coords = [pt[i] for pt in table["points"]]
        else:
            centre = table["centre"][i]
            coords = [centre - table["radius"], centre + table["radius"]]
        if not (lo < min(coords) and max(coords) < hi):
            c.fail("[path]", f"a path inside the {axis} travel [{lo}, {hi}] m", [min(coords), max(coords)])
        if not lo < plant["x0"] < hi:
            c.fail(f"[axes.{axis}.plant] x0", f"a start inside the travel [{lo}, {hi}] m", plant["x0"])
    scn.stop = run_stop(run, step, p.duration, c)
    scn.controllers = _controllers(doc, c, axes_doc)
    return scn


# --- metrics -------------------------------------------------------------------------------------------------
def reversal_times(t, v, *, max_gap_samples=1):
    """Times where v changes sign while moving: between consecutive nonzero samples of opposite sign that
    are at most ``max_gap_samples`` zero samples apart (a stop-and-go is not a reversal)."""
    t, v = np.asarray(t), np.asarray(v)
    nz = np.nonzero(v != 0.0)[0]
    if nz.size < 2:
        return []
    flips = np.nonzero((np.sign(v[nz[:-1]]) != np.sign(v[nz[1:]])) & (nz[1:] - nz[:-1] <= max_gap_samples + 1))[0]
    return [0.5 * (t[nz[j]] + t[nz[j + 1]]) for j in flips]


def window_max(t, values, centres, half_width):
    """max of ``values`` within ``half_width`` of any of ``centres`` (None when there is no centre)."""
    if not len(centres):
        return None
    t = np.asarray(t)
    near = np.zeros(t.shape, dtype=bool)
    for c in centres:
        near |= np.abs(t - c) <= half_width + 1e-12
    return float(np.asarray(values)[near].max())


def contour_metrics(t, x_ref, y_ref, vx_ref, vy_ref, x, y, ux, uy, path, steps, wall_s) -> dict:
    """The two-axis metrics of the module docstring from the recorded samples and the path object."""
    t = np.asarray(t)
    contour = np.asarray(path.distance(np.asarray(x), np.asarray(y)), dtype=float)
    ex, ey = np.asarray(x_ref) - np.asarray(x), np.asarray(y_ref) - np.asarray(y)
    final = t >= t[-1] - FINAL_REST_S - 1e-12
    duration = t[-1] - t[0]
    revs = reversal_times(t, vx_ref) + reversal_times(t, vy_ref)
    m = {
        "max_contour_error_m": float(contour.max()),
        "rms_contour_error_m": float(np.sqrt(np.mean(contour ** 2))),
        "max_axis_error_m": {"x": float(np.abs(ex).max()), "y": float(np.abs(ey).max())},
        "steady_state_error_m": {"x": float(np.abs(ex[final]).max()), "y": float(np.abs(ey[final]).max())},
        "quadrant_glitch_m": window_max(t, contour, revs, REVERSAL_WINDOW_S),
        "corner_error_m": None,
        "corner_steady_state_m": None,
        "control_tv_V_per_s": {a: float(np.abs(np.diff(np.asarray(u))).sum() / duration) if duration > 0 else 0.0
                               for a, u in (("x", ux), ("y", uy))},
        "steps": int(steps),
        "wall_s": float(wall_s),
    }
    corners = getattr(path, "corner_times", None)
    if corners:
        ends = corners + [ts for ts, *_ in path.segments[1:]]
        m["corner_error_m"] = window_max(t, contour, ends, REVERSAL_WINDOW_S)
        rest = np.zeros(t.shape, dtype=bool)
        for tc in corners:
            end = tc + path.dwell
            rest |= (t >= end - CORNER_REST_S - 1e-12) & (t < end)
        m["corner_steady_state_m"] = {"x": float(np.abs(ex[rest]).max()), "y": float(np.abs(ey[rest]).max())}
    return m, contour
