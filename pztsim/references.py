"""The references a scenario follows: their kinds, keys, the generator FMU that plays them, its parameters.

One axis, the scenario's ``[trajectory]`` table, played by TrajectoryGenerator.fmu:
    kind = "cubic"     waypoints = [m, ...] (2..16), speed = m/s (average of each move), dwell = s
                       (eqs 16-19: a cubic between each pair of waypoints, at rest at both ends)
    kind = "sine"      amplitude = m, frequency = Hz, cycles (whole), offset = m, dwell = s; the amplitude
                       ramps in over the first half cycle and out over the last (a raised-cosine envelope,
                       so that the run starts and ends at rest: the first peak is below the amplitude)
Two axes (the X-Y table), the ``[path]`` table, played by PathGenerator.fmu:
    kind = "circle"    centre = [x, y], radius, frequency (Hz) or speed (m/s, exactly one > 0), cycles,
                       start_angle (rad), dwell
    kind = "polyline"  points = [[x, y], ...] (2..16), speed (each side a cubic in arc length), dwell (at
                       every corner)
SI units throughout.  ``KINDS[kind].signals(axis)`` names the generator's outputs (position, velocity,
acceleration) that feed that axis's controller.
"""

from __future__ import annotations

from dataclasses import dataclass

from pztctl.path import CirclePath, PolylinePath
from pztctl.trajectory import CubicTrajectory, SineTrajectory, TrajectoryError

from .checks import Checker, is_number
from .errors import ScenarioError
from .registry import reference_fmu

MAX_POINTS = 16  # the generators' waypoints[1..16] / points_x[1..16]


@dataclass(frozen=True)
class ReferenceKind:
    name: str
    section: str  # the scenario table: "trajectory" (one axis) or "path" (two axes)
    keys: dict  # key -> default (None: required)
    make: object  # table -> the reference object (pztctl.trajectory / pztctl.path)
    parameters: object  # table -> the generator FMU's parameters
    two_axes: bool

    @property
    def fmu(self) -> str:
        return reference_fmu(self.name)

    def signals(self, axis: str) -> tuple:
        """The generator's outputs (position, velocity, acceleration) for ``axis``."""
        if not self.two_axes:
            return ("x_ref", "v_ref", "a_ref")
        return (f"{axis}_ref", f"v{axis}_ref", f"a{axis}_ref")


def _cubic_parameters(t):
    p = {"kind": 0, "n_waypoints": len(t["waypoints"]), "speed": t["speed"], "dwell": t["dwell"]}
    p.update({f"waypoints[{i + 1}]": w for i, w in enumerate(t["waypoints"])})
    return p


def _sine_parameters(t):
    return {"kind": 1, "amplitude": t["amplitude"], "frequency": t["frequency"], "cycles": t["cycles"],
            "offset": t["offset"], "dwell": t["dwell"]}


def _circle_parameters(t):
    return {"kind": 0, "centre_x": t["centre"][0], "centre_y": t["centre"][1], "radius": t["radius"],
            "frequency": t["frequency"], "speed": t["speed"], "cycles": t["cycles"], "start_angle": t["start_angle"],
            "dwell": t["dwell"]}


def _polyline_parameters(t):
    p = {"kind": 1, "n_points": len(t["points"]), "speed": t["speed"], "dwell": t["dwell"]}
    for i, (x, y) in enumerate(t["points"]):
        p[f"points_x[{i + 1}]"], p[f"points_y[{i + 1}]"] = x, y
    return p


def _circle(t):
    return CirclePath(t["centre"], t["radius"], t["cycles"], frequency=t["frequency"] or None,
                      speed=t["speed"] or None, start_angle=t["start_angle"], dwell=t["dwell"])


KINDS = {k.name: k for k in (
    ReferenceKind("cubic", "trajectory", {"kind": None, "waypoints": None, "speed": None, "dwell": 0.5},
                  lambda t: CubicTrajectory(**t), _cubic_parameters, False),
    ReferenceKind("sine", "trajectory", {"kind": None, "amplitude": None, "frequency": None, "cycles": None,
                                         "offset": 0.0, "dwell": 0.5},
                  lambda t: SineTrajectory(**t), _sine_parameters, False),
    ReferenceKind("circle", "path", {"kind": None, "centre": [0.0, 0.0], "radius": None, "frequency": 0.0,
                                     "speed": 0.0, "cycles": None, "start_angle": 0.0, "dwell": 0.5},
                  _circle, _circle_parameters, True),
    ReferenceKind("polyline", "path", {"kind": None, "points": None, "speed": None, "dwell": 0.5},
                  lambda t: PolylinePath(t["points"], t["speed"], t["dwell"]), _polyline_parameters, True),
)}


def _value(c: Checker, section: str, k: str, v):
    """One value of a reference table, checked and converted (SI)."""
    where = f"[{section}] {k}"
    if k == "waypoints":
        if not isinstance(v, list) or not 2 <= len(v) <= MAX_POINTS:
            c.fail(where, f"a list of 2 to {MAX_POINTS} positions in m", v)
        return [c.number(w, f"[{section}] waypoints[{i}]") for i, w in enumerate(v)]
    if k == "points":
        if (not isinstance(v, list) or not 2 <= len(v) <= MAX_POINTS
                or not all(isinstance(p, list) and len(p) == 2 and all(is_number(x) for x in p) for p in v)):
            c.fail(where, f"a list of 2 to {MAX_POINTS} points [x, y] in m", v)
        return [[float(x), float(y)] for x, y in v]
    if k == "centre":
        if not isinstance(v, list) or len(v) != 2 or not all(is_number(x) for x in v):
            c.fail(where, "[x, y] in m", v)
        return [float(x) for x in v]
    if k == "cycles" and section == "trajectory":
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            c.fail(where, "a whole number >= 1", v)
        return v
    if section == "path" and k in ("frequency", "speed"):
        return c.number(v, where, minimum=0.0)
    return c.number(v, where)


def reference_table(c: Checker, doc: dict, section: str) -> tuple[str, dict, object]:
    """(kind, the table with defaults filled in and without "kind", the reference object) of a scenario's
    ``[section]`` table ("trajectory" or "path"); ScenarioError naming the file and the key."""
    table = c.table(doc, section)
    kinds = {n: k for n, k in KINDS.items() if k.section == section}
    if not table:
        c.fail(f"[{section}]", f"a table with kind = one of {sorted(kinds)}", None)
    name = table.get("kind")
    if not isinstance(name, str) or name not in kinds:
        c.fail(f"[{section}] kind", f"one of {sorted(kinds)}", name)
    kind = kinds[name]
    c.keys(table, set(kind.keys), f"[{section}] ")
    out = {}
    for k, default in kind.keys.items():
        if k == "kind":
            continue
        if k not in table:
            if default is None:
                c.fail(f"[{section}] {k}", f"a value (required for kind = \"{name}\")", None)
            out[k] = default
        else:
            out[k] = _value(c, section, k, table[k])
    if name == "circle" and (out["frequency"] > 0.0) == (out["speed"] > 0.0):
        c.fail("[path] frequency", "exactly one of frequency (Hz) and speed (m/s) > 0", [out["frequency"], out["speed"]])
    try:
        obj = kind.make(out)
    except TrajectoryError as exc:
        raise ScenarioError(f"{c.path}: [{section}] {exc}") from None
    return name, out, obj


def extent(kind: str, table: dict, index: int) -> tuple[float, float]:
    """The positions the reference visits on axis ``index`` (0 = x): (lowest, highest) [m]."""
    if kind == "cubic":
        return min(table["waypoints"]), max(table["waypoints"])
    if kind == "sine":
        return table["offset"] - table["amplitude"], table["offset"] + table["amplitude"]
    if kind == "polyline":
        coords = [p[index] for p in table["points"]]
        return min(coords), max(coords)
    centre = table["centre"][index]
    return centre - table["radius"], centre + table["radius"]
