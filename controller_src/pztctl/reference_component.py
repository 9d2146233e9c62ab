"""The reference generators (TrajectoryGenerator.fmu, PathGenerator.fmu) as co-simulation components
(fmu_common/component.py).

The trajectory generator (TrajectoryGenerator.fmu) outputs x_ref, v_ref, a_ref at the communication
point t: the reference at t - t_start (t_start = the experiment's start time), with t = t_start + k h
counted from an integer k (exact at the master's t_k).  No inputs.  kind = 0:
cubic moves (eqs 16-19) through waypoints[1..n_waypoints] at ``speed`` with ``dwell``; kind = 1: a
sinusoid (amplitude, frequency, cycles, offset, dwell).  The path generator (PathGenerator.fmu) outputs
both axes' references of the X-Y table the same way: a circle (kind = 0) or a polyline of cubic sides
(kind = 1), pztctl/path.py.
"""

import math
from operator import itemgetter

from fmu_common.component import Clock, Component, Var, outputs

from .path import CirclePath, PolylinePath
from .trajectory import CubicTrajectory, SineTrajectory, TrajectoryError

MAX_WAYPOINTS = 16
KIND_CUBIC, KIND_SINE = 0, 1


def _trajectory_variables():
    par = lambda n, k, u, d, default: Var(n, "parameter", k, u, d, "fixed", default)  # noqa: E731
    return [
        *outputs({"x_ref": ("m", "Reference position"), "v_ref": ("m/s", "Reference velocity"),
                  "a_ref": ("m/s2", "Reference acceleration"),
                  "moving": ("1", "1 while the reference moves, else 0")}, integer=("moving",)),
        par("kind", "Integer", "", "0 = cubic moves, 1 = sinusoid", KIND_CUBIC),
        par("n_waypoints", "Integer", "", f"Number of waypoints used (2..{MAX_WAYPOINTS})", 2),
        *(par(f"waypoints[{i + 1}]", "Real", "m", f"Cubic: waypoint {i + 1}", 0.005 if i == 1 else 0.0)
          for i in range(MAX_WAYPOINTS)),
        par("speed", "Real", "m/s", "Cubic: average speed of each move", 0.005),
        par("dwell", "Real", "s", "Rest before the first move and after each move (cubic), before and after "
            "the sinusoid (sine)", 0.5),
        par("amplitude", "Real", "m", "Sine: amplitude", 0.001),
        par("frequency", "Real", "Hz", "Sine: frequency", 0.5),
        par("offset", "Real", "m", "Sine: centre position", 0.0),
        par("cycles", "Integer", "", "Sine: number of whole cycles", 2),
    ]


class ReferenceComponent(Component):
    """Base of the reference generators (no inputs): the outputs REFERENCE are the reference object's
    values at the communication point t - t_start, evaluated once per point, with t = t_start + k h from
    an integer k (fmu_common.component.Clock: exactly the master's t_k, so v_ref is exactly 0 where the
    plain trajectory gives 0), and ``moving`` (1 while the reference moves).  A subclass sets REFERENCE
    and ``_make()`` (the object from the parameters; TrajectoryError, a ValueError, names a bad one)."""

    REFERENCE = ()

    def __init__(self, log=None):
        super().__init__(log)
        self.reference = None
        self.clock = Clock(self.t0)
        self._ref_at = None
        self._ref_value = None

    def _changed(self):
        self.reference = None
        self._ref_at = None

    def setup(self, start_time):
        super().setup(start_time)
        self.clock.reset(start_time)

    def _make(self):
        raise NotImplementedError

    def _reference(self):
        if self.reference is None:
            self.reference = self._make()
        return self.reference

    def _get(self, name):
        if name == "moving":
            return 1 if self._reference().moving(self.time - self.t0) else 0
        if self._ref_at != self.time:
            self._ref_value = self._reference()(self.time - self.t0)
            self._ref_at = self.time
        return self._ref_value[self.REFERENCE.index(name)]

    def reader(self, names):
        """The outputs ``names`` as ``_get`` gives them, the reference evaluated once per point."""
        names = tuple(names)
        if not names or any(n not in self.REFERENCE for n in names):
            return super().reader(names)
        if names == self.REFERENCE:
            take = list
        elif len(names) == 1:
            i = self.REFERENCE.index(names[0])
            take = lambda value: [value[i]]  # noqa: E731
        else:
            pick = itemgetter(*(self.REFERENCE.index(n) for n in names))
            take = lambda value: list(pick(value))  # noqa: E731

        def read():
            time = self.time
            if self._ref_at != time:
                ref = self.reference
                self._ref_value = (ref if ref is not None else self._reference())(time - self.t0)
                self._ref_at = time
            return take(self._ref_value)

        return read

    def _initialize(self):
        self.reference = self._make()
        self._ref_at = None
        self.clock.reset(self.t0)

    def _step(self, t, h):
        self.time = self.clock.advance(t, h)
        return math.isfinite(self.time)

    def _state(self):
        return {"clock": self.clock.get_state()}

    def _load(self, state):
        self.reference = self._make()
        self.clock.set_state(state["clock"])
        self._ref_at = None


class TrajectoryComponent(ReferenceComponent):
    """TrajectoryGenerator.fmu: the cubic moves or the sinusoid of pztctl/trajectory.py."""

    NAME = "TrajectoryGenerator"
    VARIABLES = _trajectory_variables()
    REFERENCE = ("x_ref", "v_ref", "a_ref")

    def _make(self):
        p = self.params
        if p["kind"] == KIND_CUBIC:
            n = p["n_waypoints"]
            if not 2 <= n <= MAX_WAYPOINTS:
                raise TrajectoryError(f"n_waypoints: expected 2..{MAX_WAYPOINTS}, got {n!r}")
            return CubicTrajectory([p[f"waypoints[{i + 1}]"] for i in range(n)], p["speed"], p["dwell"])
        if p["kind"] == KIND_SINE:
            return SineTrajectory(p["amplitude"], p["frequency"], p["cycles"], p["offset"], p["dwell"])
        raise TrajectoryError(f"kind: expected 0 (cubic) or 1 (sine), got {p['kind']!r}")


KIND_CIRCLE, KIND_POLYLINE = 0, 1
MAX_POINTS = 16
PATH_OUTPUTS = ("x_ref", "vx_ref", "ax_ref", "y_ref", "vy_ref", "ay_ref")


def _path_variables():
    par = lambda n, k, u, d, default: Var(n, "parameter", k, u, d, "fixed", default)  # noqa: E731
    return [
        *outputs({"x_ref": ("m", "Reference position, x axis"), "vx_ref": ("m/s", "Reference velocity, x axis"),
                  "ax_ref": ("m/s2", "Reference acceleration, x axis"), "y_ref": ("m", "Reference position, y axis"),
                  "vy_ref": ("m/s", "Reference velocity, y axis"), "ay_ref": ("m/s2", "Reference acceleration, y axis"),
                  "moving": ("1", "1 while the reference moves, else 0")}, integer=("moving",)),
        par("kind", "Integer", "", "0 = circle, 1 = polyline", KIND_CIRCLE),
        par("centre_x", "Real", "m", "Circle: centre, x", 0.0),
        par("centre_y", "Real", "m", "Circle: centre, y", 0.0),
        par("radius", "Real", "m", "Circle: radius", 0.001),
        par("frequency", "Real", "Hz", "Circle: turns per second at full speed (0: use speed)", 0.5),
        par("speed", "Real", "m/s", "Circle: tangential speed when frequency = 0; polyline: average speed of each "
            "segment", 0.005),
        par("cycles", "Real", "1", "Circle: number of turns", 2.0),
        par("start_angle", "Real", "rad", "Circle: angle of the start point", 0.0),
        par("dwell", "Real", "s", "Rest before and after the motion, and at every polyline corner", 0.5),
        par("n_points", "Integer", "", f"Polyline: number of points used (2..{MAX_POINTS})", 2),
        *(par(f"points_x[{i + 1}]", "Real", "m", f"Polyline: point {i + 1}, x", 0.0) for i in range(MAX_POINTS)),
        *(par(f"points_y[{i + 1}]", "Real", "m", f"Polyline: point {i + 1}, y", 0.0) for i in range(MAX_POINTS)),
    ]


def make_path(p):
    """The path object of a PathGenerator parameter dict (TrajectoryError names a bad parameter)."""
    if p["kind"] == KIND_CIRCLE:
        f = p["frequency"]
        return CirclePath((p["centre_x"], p["centre_y"]), p["radius"], p["cycles"],
                          frequency=f if f > 0.0 else None, speed=p["speed"] if not f > 0.0 else None,
                          start_angle=p["start_angle"], dwell=p["dwell"])
    if p["kind"] == KIND_POLYLINE:
        n = p["n_points"]
        if not 2 <= n <= MAX_POINTS:
            raise TrajectoryError(f"n_points: expected 2..{MAX_POINTS}, got {n!r}")
        return PolylinePath([(p[f"points_x[{i + 1}]"], p[f"points_y[{i + 1}]"]) for i in range(n)], p["speed"],
                            p["dwell"])
    raise TrajectoryError(f"kind: expected 0 (circle) or 1 (polyline), got {p['kind']!r}")


class PathComponent(ReferenceComponent):
    """PathGenerator.fmu: both axes' references of a circle or polyline (pztctl/path.py)."""

    NAME = "PathGenerator"
    VARIABLES = _path_variables()
    REFERENCE = PATH_OUTPUTS

    def _make(self):
        return make_path(self.params)
