"""`pztsim identify`: the paper's friction identification (Section III, eqs 5-6) on the plant FMU.

    pztsim identify FILE [--out DIR] [--fmu-dir DIR] [--no-progress] [--no-plots]

FILE is a TOML file with a ``[plant]`` table (``preset`` and any PZTStage parameter: the plant's truth)
and an optional ``[identify]`` table (the plan, every key optional, SI):

    speeds            list of constant speeds [m/s], each run in both directions
                      (default: 16 log-spaced speeds 0.1 .. 20 mm/s)
    settle            s at each speed before the averaging window opens (default 0.5)
    settle_distance   m the stage must also have covered before the window opens (default 40 um)
    average           s of the averaging window (default 1.5)
    Kp                V/(m/s), proportional gain of the PI velocity loop (default 40 * M / 0.1425 kg)
    Ki                V/m, integral gain of the PI velocity loop (default 1.2e4 * M / 0.1425 kg)
    window            encoder samples of the velocity difference fed back (default 1)
    positions         list of start positions [m] of the sweep over all speeds (default: 4 positions
                      spread over the middle 80 % of the travel); the fit uses each speed's mean over them
    steady_tolerance  relative spread of the command and relative speed error over the window above which a
                      point is "unsteady" (stick-slip) and left out of the fit (default 0.02)
    dead_zone_positions   list of positions [m] of the break-away ramps ([] = none; default: 8 positions
                      spread over the middle 80 % of the travel)
    dead_zone_rate    V/s of the slow voltage ramp from 0 (default 0.2)
    dead_zone_criterion   m the encoder must have left the start by (default 10 um, as presets.py argues)

Other tables of a scenario file ([run], [trajectory], [[controller]]) are ignored, so a paper scenario
can be identified as it is.  The method, its defaults and what the numbers mean (the identified sigma2
holds the driver's damping and droop too) are in docs/identification.md.

Every plan problem is refused with one line naming the file and the key before any FMU runs, and
nothing is written.  Results go to ``DIR/<name>/`` (name = the file's ``name`` or its stem), assembled
in a temporary sibling and renamed into place only when complete:
``identified.json``, ``points.csv``, ``dead_zone.csv``, ``friction_velocity.png``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import time as _time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fmu_common import paper

from .atomic import atomic_folder
from .errors import ScenarioError, UserError

MM = 1e-3
UM = 1e-6
H = paper.SAMPLE_TIME  # 400 Hz, the paper's PC controller
M_REF = paper.FAT_TABLE1["m"]  # kg: the default gains are tuned for this mass and scale with M
DEFAULT_SPEEDS = tuple(float(v) for v in np.geomspace(0.1 * MM, 20.0 * MM, 16))
TRAVEL_MARGIN = 2.0 * MM  # m kept free at each travel limit
# The integrator starts each speed at this fraction of the last steady command of that direction: just below
# the friction to come, so the slide is not thrown ahead of its reference when the bristles let go.
PRESET_FRACTION = 0.9
DIRECTIONS = ("pos", "neg")
SIGN = {"pos": 1.0, "neg": -1.0}
KEYS = ("speeds", "settle", "settle_distance", "average", "Kp", "Ki", "window", "positions", "steady_tolerance",
        "dead_zone_positions", "dead_zone_rate", "dead_zone_criterion")


class IdentificationError(UserError):
    """The plant could not do what the plan asks (it never reached a speed, never broke away, ...)."""


# --- the plan ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    speeds: tuple  # m/s, magnitudes, ascending
    settle: float  # s
    settle_distance: float  # m
    average: float  # s
    Kp: float  # V/(m/s)
    Ki: float  # V/m
    window: int  # samples
    positions: tuple  # m, where each sweep over all speeds starts
    steady_tolerance: float  # 1
    dead_zone_positions: tuple  # m
    dead_zone_rate: float  # V/s
    dead_zone_criterion: float  # m

    def settle_steps(self, speed: float) -> int:
        """Samples before the window opens: settle s, and at least settle_distance m of travel."""
        return int(round(max(self.settle, self.settle_distance / speed) / H))

    @property
    def average_steps(self) -> int:
        return int(round(self.average / H))

    def segment_length(self, speed: float) -> float:
        """m covered by one constant-speed segment (settle + average)."""
        return speed * (self.settle_steps(speed) + self.average_steps) * H


@dataclass(frozen=True)
class Job:
    """A validated identification request: the file, its name, the plant's truth and the plan."""

    path: Path
    name: str
    preset: str
    plant: dict
    overrides: dict
    plan: Plan


def _fail(path, key, expected, got):
    raise ScenarioError(f"{path}: [identify] {key}: expected {expected}, got {got!r}")


def _number(path, table, key, default, *, positive=False, minimum=None):
    if key not in table:
        return default
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(path, key, "a finite number (SI)", v)
    if positive and not v > 0:
        _fail(path, key, "a number > 0", v)
    if minimum is not None and v < minimum:
        _fail(path, key, f"a number >= {minimum}", v)
    return float(v)


def _number_list(path, table, key, default):
    if key not in table:
        return default
    v = table[key]
    if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                                      for x in v):
        _fail(path, key, "a list of finite numbers (SI)", v)
    return tuple(float(x) for x in v)


def load_job(path) -> Job:
    """Read and validate FILE's [plant] and [identify]; raise ScenarioError naming file and key."""
    from .scenario import load_toml, plant_parameters

    path = Path(path)
    doc = load_toml(path)
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name or any(ch in name for ch in "/\\") or name.startswith("."):
        raise ScenarioError(f"{path}: name: expected a non-empty string without slashes, got {name!r}")
    preset, plant, overrides = plant_parameters(doc, path)
    from pztstage_model.model import ParameterError, validate_parameters

    try:
        validate_parameters(plant)
    except ParameterError as exc:
        raise ScenarioError(f"{path}: [plant] {exc}") from None
    table = doc.get("identify", {})
    if not isinstance(table, dict):
        raise ScenarioError(f"{path}: [identify]: expected a table, got {table!r}")
    for k in table:
        if k not in KEYS:
            _fail(path, k, f"one of the keys {', '.join(KEYS)} (unknown key)", k)
    return Job(path, name, preset, plant, overrides, make_plan(path, table, plant))


def make_plan(path, table: dict, plant: dict) -> Plan:
    """The plan of ``table`` with defaults filled in, checked against the plant (ScenarioError)."""
    scale = plant["M"] / M_REF
    speeds = _number_list(path, table, "speeds", DEFAULT_SPEEDS)
    if len(speeds) < 5:
        _fail(path, "speeds", "at least 5 speeds (eq 5 has 4 parameters per direction, and the fit needs "
              "one point more)", list(speeds))
    for v in speeds:
        if not v > 0:
            _fail(path, "speeds", "speeds > 0 m/s (each is run in both directions)", v)
    if len(set(speeds)) != len(speeds):
        _fail(path, "speeds", "distinct speeds", list(speeds))
    speeds = tuple(sorted(speeds))
    v_max = plant["v_max"]
    if v_max > 0 and speeds[-1] >= 0.5 * v_max:
        _fail(path, "speeds", f"speeds below half the plant's droop speed v_max = {v_max!r} m/s (the drive force "
              "vanishes at v_max)", speeds[-1])
    for d in DIRECTIONS:  # the command the fastest speed needs, from the plant's steady state
        v = speeds[-1]
        need = (plant[f"Fs_{d}"] * (1 + plant["offset_ripple"]) + (plant[f"sigma2_{d}"] + plant["Kfv"]) * v) \
            / (plant["Kf"] * (1 - v / v_max if v_max > 0 else 1.0))
        if need > 0.9 * plant["u_max"]:
            _fail(path, "speeds", f"speeds the drive reaches with a margin: {v!r} m/s in direction {d} needs about "
                  f"{need:.3g} V, more than 90 % of u_max = {plant['u_max']!r} V", v)
    q = plant["encoder_resolution"]
    settle = _number(path, table, "settle", 0.5, minimum=0.0)
    settle_distance = _number(path, table, "settle_distance", 40 * UM, minimum=0.0)
    average = _number(path, table, "average", 1.5, positive=True)
    if round(average / H) < 4:
        _fail(path, "average", f"at least 4 samples of {H} s", average)
    if q > 0 and speeds[0] * average < 20 * q:
        _fail(path, "average", f"a window in which the slowest speed {speeds[0]!r} m/s crosses at least 20 encoder "
              f"counts of {q!r} m (>= {20 * q / speeds[0]:.3g} s)", average)
    Kp = _number(path, table, "Kp", 40.0 * scale, minimum=0.0)
    Ki = _number(path, table, "Ki", 1.2e4 * scale, positive=True)
    window = table.get("window", 1)
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        _fail(path, "window", "a whole number of samples >= 1", window)
    lo, hi = plant["x_min"] + TRAVEL_MARGIN, plant["x_max"] - TRAVEL_MARGIN
    tol = _number(path, table, "steady_tolerance", 0.02, positive=True)
    plan = Plan(speeds, settle, settle_distance, average, Kp, Ki, window, (), tol, (), 0.2, 10 * UM)
    reach, v_reach = max((plan.segment_length(v), v) for v in speeds)
    if hi - lo < reach:
        _fail(path, "speeds", f"speeds that fit the travel: {v_reach!r} m/s for settle + average covers "
              f"{reach!r} m, but the travel [x_min, x_max] less {TRAVEL_MARGIN!r} m at each end is only {hi - lo!r} m "
              "(shorten settle/average or lower the speeds)", v_reach)
    mid = 0.5 * (lo + hi)
    span = hi - lo
    default_positions = (tuple(float(x) for x in np.linspace(lo + 0.1 * span, hi - 0.1 * span, 4))
                         if reach <= 0.5 * span else (lo,))
    positions = _number_list(path, table, "positions", default_positions)
    if not positions:
        _fail(path, "positions", "at least one sweep start position [m]", [])
    for p in positions:
        if not lo <= p <= hi:
            _fail(path, "positions", f"positions inside the travel [{lo!r}, {hi!r}] m", p)
        room = hi - p if p <= mid else p - lo  # a sweep starts towards the farther end
        if room < reach:
            _fail(path, "positions", f"sweep starts with room for the fastest segment: {speeds[-1]!r} m/s for "
                  f"settle + average covers {reach!r} m, but from {p!r} m only {room!r} m are free to the farther "
                  "travel end (move the position, shorten settle/average, or lower the speeds)", p)
    default_dz = tuple(float(x) for x in np.linspace(plant["x_min"] + 0.1 * (plant["x_max"] - plant["x_min"]),
                                                     plant["x_max"] - 0.1 * (plant["x_max"] - plant["x_min"]), 8))
    dz = _number_list(path, table, "dead_zone_positions", default_dz)
    for x in dz:
        if not lo <= x <= hi:
            _fail(path, "dead_zone_positions", f"positions inside the travel [{lo!r}, {hi!r}] m", x)
    rate = _number(path, table, "dead_zone_rate", 0.2, positive=True)
    crit = _number(path, table, "dead_zone_criterion", 10 * UM, positive=True)
    if q > 0 and crit < 2 * q:
        _fail(path, "dead_zone_criterion", f"at least 2 encoder counts ({2 * q!r} m)", crit)
    return Plan(speeds, settle, settle_distance, average, Kp, Ki, window, positions, tol, dz, rate, crit)


# --- the experiment ------------------------------------------------------------------------------------------
class PlantDoor:
    """The plant at 400 Hz through one FMU instance: set u, step [t_k, t_k + h], read the encoder x.

    Time is integer (t_k = t0 + k h).  Every call goes through ``pztsim.fmi.FmuInstance``.
    """

    def __init__(self, instance, t0: float = 0.0):
        self.inst = instance
        self.t0 = t0
        self.k = 0
        self._u = instance.vrs(["u"])
        self._x = instance.vrs(["x"])
        self.x = instance.get_real(self._x)[0]

    @property
    def t(self) -> float:
        return self.t0 + self.k * H

    def step(self, u: float) -> float:
        self.inst.set_real(self._u, [u])
        self.inst.do_step(self.t, H)
        self.k += 1
        self.x = self.inst.get_real(self._x)[0]
        return self.x


@dataclass
class Point:
    """One constant-speed measurement: the steady command over the averaging window."""

    direction: str
    speed_ref: float  # m/s, magnitude asked for
    speed: float  # m/s, magnitude measured by the encoder over the window
    force: float  # N, magnitude of Kf * mean(u) over the window
    force_std: float  # N, standard deviation of Kf * u over the window
    spread: float  # 1, standard deviation of Kf * u about its 0.1 s running mean, over force
    steady: bool  # spread and speed error <= steady_tolerance (else stick-slip: left out of the fit)
    position: float  # m, where this point's sweep started
    x_start: float  # m, encoder at the window's start
    x_end: float  # m, encoder at the window's end
    t_start: float  # s


@dataclass
class BreakAway:
    direction: str
    position: float  # m, encoder where the ramp started
    voltage: float  # V, magnitude of the command when the encoder had left the start by the criterion
    time: float  # s, when the ramp started


class Experiment:
    """The identification runs on one plant instance: dead-zone ramps, then the constant-speed sweep.

    The PI velocity loop, at each sample t_k (the command acts over [t_k, t_k + h], no delay):
        v_k = (x_k - x_{k-N}) / (N h)                     encoder difference over a window of N samples
        u_k = Kp (v_ref - v_k) + I_k,   I_k = I_0 + Ki * integral of (v_ref - v) dt
    The integral of the measured velocity is exactly the encoder's displacement, so
    I_k = I_0 + Ki (x_ref,k - x_k) with x_ref,k = x_0 + v_ref k h: no rounding accumulates.  I_0 presets the
    integrator at the start of each segment with PRESET_FRACTION of the last steady command of that direction
    (or of the break-away voltage), so the loop does not spend the settling time winding up.
    """

    def __init__(self, door: PlantDoor, plan: Plan, plant: dict, tick=None):
        self.door = door
        self.plan = plan
        self.Kf = plant["Kf"]
        self.u_max = plant["u_max"]
        self.x_lo = plant["x_min"] + TRAVEL_MARGIN / 2
        self.x_hi = plant["x_max"] - TRAVEL_MARGIN / 2
        self.tick = tick or (lambda: None)
        self.hist = deque([door.x] * (plan.window + 1), maxlen=plan.window + 1)
        self.last_u = {"pos": 0.0, "neg": 0.0}  # V, last steady command magnitude per direction
        self.points: list[Point] = []
        self.break_aways: list[BreakAway] = []

    # -- primitives ---------------------------------------------------------------------------------------
    def _step(self, u: float) -> float:
        u = max(-self.u_max, min(self.u_max, u))
        x = self.door.step(u)
        self.hist.append(x)
        if not self.x_lo <= x <= self.x_hi:
            raise IdentificationError(f"the stage reached x = {x!r} m at t = {self.door.t:.4g} s, outside the travel "
                                      f"kept free ([{self.x_lo!r}, {self.x_hi!r}] m); the plant did not follow the "
                                      "plan (check [identify] Kp, Ki, speeds and the [plant] parameters)")
        return x

    def _velocity(self) -> float:
        return (self.hist[-1] - self.hist[0]) / (self.plan.window * H)

    def _pi(self, v_ref: float, I0: float, n: int, on_sample=None):
        """Run the PI velocity loop for n samples; on_sample(k, u) sees each command."""
        Kp, Ki = self.plan.Kp, self.plan.Ki
        x0 = self.door.x
        for k in range(n):
            x = self.door.x
            u = Kp * (v_ref - self._velocity()) + I0 + Ki * (x0 + v_ref * k * H - x)
            if on_sample is not None:
                on_sample(k, u)
            self._step(u)

    def _rest(self, seconds: float = 0.3):
        for _ in range(int(round(seconds / H))):
            self._step(0.0)

    def move_to(self, target: float, speed: float):
        """Drive at ``speed`` under the PI loop until the encoder passes target, then let the stage stop."""
        d = target - self.door.x
        if abs(d) < 10 * UM:
            return
        direction = "pos" if d > 0 else "neg"
        s = SIGN[direction]
        n = int(math.ceil(abs(d) / speed / H))
        I0 = s * self.last_u[direction]
        Kp, Ki = self.plan.Kp, self.plan.Ki
        x0 = self.door.x
        for k in range(n + int(1.0 / H)):
            x = self.door.x
            if s * (target - x) <= 0:
                break
            self._step(Kp * (s * speed - self._velocity()) + I0 + Ki * (x0 + s * speed * k * H - x))
        self._rest()

    # -- dead zone --------------------------------------------------------------------------------------
    def break_away(self, direction: str) -> BreakAway:
        """Ramp u from 0 at dead_zone_rate until the encoder has left the start by the criterion."""
        s = SIGN[direction]
        x0 = self.door.x
        t0 = self.door.t
        rate = self.plan.dead_zone_rate
        n_max = int(math.ceil(self.u_max / rate / H))
        for k in range(1, n_max + 1):
            u = s * rate * k * H
            x = self._step(u)
            if s * (x - x0) >= self.plan.dead_zone_criterion:
                self._rest()
                self.last_u[direction] = abs(u)
                return BreakAway(direction, x0, abs(u), t0)
        raise IdentificationError(f"[identify] dead_zone_rate: the stage did not break away in direction {direction} "
                                  f"at x = {x0!r} m before |u| reached u_max = {self.u_max!r} V")

    def dead_zone(self):
        speed = min(10 * MM, self.plan.speeds[-1])
        for x in self.plan.dead_zone_positions:
            self.move_to(x, speed)
            self._rest()
            for direction in DIRECTIONS:
                self.break_aways.append(self.break_away(direction))
                self.tick()

    # -- the constant-speed sweep ---------------------------------------------------------------------------
    def segment(self, direction: str, speed: float, position: float = math.nan) -> Point:
        plan = self.plan
        s = SIGN[direction]
        ns, na = plan.settle_steps(speed), plan.average_steps
        us = np.empty(na)
        mark = {}

        def on_sample(k, u):
            if k >= ns:
                if k == ns:
                    mark["x"], mark["t"] = self.door.x, self.door.t
                us[k - ns] = u

        self._pi(s * speed, s * PRESET_FRACTION * self.last_u[direction], ns + na, on_sample)
        x_end = self.door.x
        v = s * (x_end - mark["x"]) / (na * H)
        us = np.clip(us, -self.u_max, self.u_max)
        F = s * self.Kf * float(us.mean())
        F_std = self.Kf * float(us.std())
        spread = self.Kf * _fast_std(us) / F if F > 0 else math.inf
        if v <= 0 or F <= 0:
            raise IdentificationError(f"[identify] speeds: the stage did not move in direction {direction} at "
                                      f"{speed!r} m/s (measured {s * v!r} m/s, mean command {s * F / self.Kf!r} V)")
        self.last_u[direction] = F / self.Kf
        steady = spread <= plan.steady_tolerance and abs(v - speed) <= plan.steady_tolerance * speed
        return Point(direction, speed, v, F, F_std, spread, steady, position, mark["x"], x_end, mark["t"])

    def sweep(self):
        """At each start position, every speed in both directions, first towards the farther travel end."""
        move = min(10 * MM, self.plan.speeds[-1])
        mid = 0.5 * (self.x_lo + self.x_hi)
        for x in self.plan.positions:
            self.move_to(x, move)
            self._rest()
            order = DIRECTIONS if x <= mid else DIRECTIONS[::-1]
            for direction in order:
                if self.last_u[direction] == 0.0:  # no break-away measured: a warm-up run presets the integrator
                    self.segment(direction, min(1 * MM, self.plan.speeds[-1]))
                    self.move_to(x, move)
            for v in self.plan.speeds:
                for direction in order:
                    self.points.append(self.segment(direction, v, x))
                    self.tick()


STEADY_SMOOTHING = 40  # samples (0.1 s): variations of the command slower than this are not stick-slip


def _fast_std(u: np.ndarray) -> float:
    """Standard deviation of u about its 0.1 s running mean: the stick-slip part of the command's variation.

    A friction level that varies along the travel (the ripple) makes the command wander slowly at high speed
    (10 mm period: 1 Hz at 10 mm/s); stick-slip under this loop oscillates at tens of Hz.  Only the latter
    makes a point unsteady."""
    n = STEADY_SMOOTHING
    if len(u) <= 2 * n:
        return float(np.std(u))
    mean = np.convolve(u, np.ones(n + 1) / (n + 1), mode="valid")
    return float(np.std(u[n // 2: n // 2 + len(mean)] - mean))


# --- the fit of eq (5), eq (6)'s cost ---------------------------------------------------------------------------
FIT_KEYS = ("alpha0", "alpha1", "sigma2", "vs")


def stribeck_curve(v, alpha0, alpha1, sigma2, vs):
    """Eq (5) for one direction, v >= 0 (magnitudes): alpha0 + alpha1 exp(-(v/vs)^2) + sigma2 v  [N]"""
    v = np.asarray(v, dtype=float)
    return alpha0 + alpha1 * np.exp(-(v / vs) ** 2) + sigma2 * v


def fit_direction(v, F):
    """Least squares of eq (6) on magnitudes (v [m/s], F [N]); returns the parameters, their 95 % intervals,
    the residual rms and the fit's status.

    The unknowns are scaled to order one inside (alpha0, alpha1 in N, sigma2 in N/(mm/s), vs in mm/s) and
    bounded: alpha0, alpha1, sigma2 >= 0 and vs between a tenth of the slowest and the fastest speed.  The
    start: a straight line through the fastest half of the points gives alpha0 and sigma2; alpha1 is the
    excess of the slowest point over that line; vs is the speed where the excess has fallen to 1/e of it.
    The intervals are t(0.975, n - 4) * sqrt(diag(s^2 (J'J)^-1)) with s^2 = SSR / (n - 4).
    """
    from scipy import optimize, stats

    v = np.asarray(v, dtype=float)
    F = np.asarray(F, dtype=float)
    order = np.argsort(v)
    v, F = v[order], F[order]
    n = len(v)
    if n < 5:
        raise IdentificationError(f"only {n} steady points in one direction; eq (5) needs at least 5 "
                                  "(add [identify] speeds or lengthen settle/average)")
    vm = v / MM  # mm/s
    fast = vm >= np.median(vm)
    slope, intercept = np.polyfit(vm[fast], F[fast], 1)
    slope = max(slope, 0.0)
    a0 = max(min(intercept, F.min()), 1e-9)
    excess = F - (a0 + slope * vm)
    a1 = max(excess[0], 1e-3 * a0)
    below = np.nonzero(excess < a1 / math.e)[0]
    vs0 = vm[below[0]] if len(below) else vm[len(vm) // 2]
    lo = np.array([0.0, 0.0, 0.0, vm[0] / 10])
    hi = np.array([np.inf, np.inf, np.inf, vm[-1]])
    x0 = np.clip([a0, a1, slope, vs0], lo + 1e-12, hi - 1e-12)

    def residual(p):
        return stribeck_curve(vm, *p) - F

    res = optimize.least_squares(residual, x0, bounds=(lo, hi), x_scale=np.maximum(np.abs(x0), 1e-6),
                                 method="trf", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=10000)
    ssr = float(np.sum(res.fun ** 2))
    dof = max(n - 4, 1)
    s2 = ssr / dof
    J = res.jac
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        half = stats.t.ppf(0.975, dof) * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        half = np.full(4, np.inf)
    unit = np.array([1.0, 1.0, 1.0 / MM, MM])  # back to SI: sigma2 N/(mm/s) -> N s/m, vs mm/s -> m/s
    p = res.x * unit
    half = half * unit
    at_bound = [k for k, val, l, h_ in zip(FIT_KEYS, res.x, lo, hi) if val <= l * (1 + 1e-9) or val >= h_ * (1 - 1e-9)]
    return ({k: float(x) for k, x in zip(FIT_KEYS, p)}, {k: float(x) for k, x in zip(FIT_KEYS, half)},
            math.sqrt(ssr / n), {"success": bool(res.success), "message": res.message, "at_bound": at_bound})


# --- one identification: FMU, runs, fit, files ------------------------------------------------------------------
def n_tasks(plan: Plan) -> int:
    return 2 * len(plan.dead_zone_positions) + 2 * len(plan.speeds) * len(plan.positions)


def run_experiment(job: Job, fmu_path: Path, progress=None) -> Experiment:
    """Instantiate the plant FMU once with the job's truth and run the dead zone ramps and the sweep."""
    from .fmi import FmuInstance, FmuModel

    model = FmuModel(fmu_path)
    known = set(model.names("parameter"))
    missing = [k for k in job.plant if k not in known]
    if missing:
        raise ScenarioError(f"{job.path}: [plant] {missing[0]}: not a parameter of {fmu_path.name}; rebuild the "
                            "FMUs (pztsim build)")
    inst = FmuInstance(model, "plant")
    try:
        inst.instantiate(0.0, job.plant)
        inst.exit_initialization()
        exp = Experiment(PlantDoor(inst), job.plan, job.plant, tick=progress)
        exp.dead_zone()
        exp.sweep()
        return exp
    finally:
        inst.close()
        model.cleanup()


def speed_means(points, direction: str):
    """(speeds, forces) of one direction: the steady points of each asked-for speed averaged over the sweep
    positions (the friction level may vary along the travel; the mean is what one model can hold)."""
    by_speed = {}
    for p in points:
        if p.direction == direction and p.steady:
            by_speed.setdefault(p.speed_ref, []).append(p)
    keys = sorted(by_speed)
    return (np.array([np.mean([p.speed for p in by_speed[k]]) for k in keys]),
            np.array([np.mean([p.force for p in by_speed[k]]) for k in keys]))


def summarize(job: Job, exp: Experiment, wall_s: float) -> dict:
    """identified.json: {"pos": {alpha0, alpha1, sigma2, vs}, "neg": {...}} in SI, plus the rest."""
    out = {}
    extra = {"ci95": {}, "residual_rms_N": {}, "n_points": {}, "n_unsteady": {}, "fit": {}}
    for d in DIRECTIONS:
        v, F = speed_means(exp.points, d)
        params, ci, rms, status = fit_direction(v, F)
        out[d] = params
        extra["ci95"][d] = ci
        extra["residual_rms_N"][d] = rms
        extra["n_points"][d] = len(v)
        extra["n_unsteady"][d] = sum(1 for p in exp.points if p.direction == d and not p.steady)
        extra.setdefault("n_runs", {})[d] = sum(1 for p in exp.points if p.direction == d)
        extra["fit"][d] = status
    out.update(extra)
    dz = {}
    for d in DIRECTIONS:
        volts = [b.voltage for b in exp.break_aways if b.direction == d]
        dz[d] = ({"min_V": min(volts), "max_V": max(volts), "mean_V": float(np.mean(volts)),
                  "positions_m": [b.position for b in exp.break_aways if b.direction == d], "voltages_V": volts}
                 if volts else None)
    dz["criterion_m"] = job.plan.dead_zone_criterion
    dz["rate_V_per_s"] = job.plan.dead_zone_rate
    out["dead_zone"] = dz
    out["units"] = {"alpha0": "N", "alpha1": "N", "sigma2": "N.s/m", "vs": "m/s"}
    out["meaning"] = ("eq (5) per direction, magnitudes, fitted to Kf * (steady command) at constant speeds: sigma2 "
                      "includes the driver's damping Kfv and droop Kf*|u|/v_max (docs/identification.md)")
    out["source"] = {"file": str(job.path), "name": job.name, "preset": job.preset, "overrides": job.overrides}
    plan = asdict(job.plan)
    plan["speeds"] = list(plan["speeds"])
    plan["dead_zone_positions"] = list(plan["dead_zone_positions"])
    plan["positions"] = list(plan["positions"])
    out["plan"] = plan
    out["simulated_s"] = exp.door.k * H
    out["wall_s"] = wall_s
    return out


POINT_COLUMNS = ("direction", "speed_ref_m_per_s", "speed_m_per_s", "force_N", "force_std_N", "spread", "steady",
                 "sweep_position_m", "x_start_m", "x_end_m", "t_start_s")


def points_csv(exp: Experiment) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(POINT_COLUMNS)
    for p in exp.points:
        w.writerow([p.direction, f"{p.speed_ref:.9g}", f"{p.speed:.9g}", f"{p.force:.9g}", f"{p.force_std:.6g}",
                    f"{p.spread:.6g}", int(p.steady), f"{p.position:.9g}", f"{p.x_start:.9g}", f"{p.x_end:.9g}",
                    f"{p.t_start:.6g}"])
    return buf.getvalue()


def dead_zone_csv(exp: Experiment) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("direction", "position_m", "break_away_V", "t_start_s"))
    for b in exp.break_aways:
        w.writerow([b.direction, f"{b.position:.9g}", f"{b.voltage:.6g}", f"{b.time:.6g}"])
    return buf.getvalue()


def write_results(job: Job, exp: Experiment, summary: dict, out: Path, plots=True) -> Path:
    """Assemble DIR/<name>/ in a temporary sibling, rename into place when complete (nothing on failure)."""
    out = Path(out)
    final = out / job.name
    with atomic_folder(out, job.name) as tmp:
        (tmp / "identified.json").write_text(json.dumps(summary, indent=2) + "\n")
        (tmp / "points.csv").write_text(points_csv(exp))
        (tmp / "dead_zone.csv").write_text(dead_zone_csv(exp))
        if plots:
            from .identify_plots import plot_identification

            plot_identification(exp, summary, f"{job.name}: steady-state friction (eq 5)",
                                tmp / "friction_velocity.png")
    return final


def format_summary(summary: dict) -> str:
    lines = [f"{'dir':<4} {'alpha0 N':>10} {'alpha1 N':>10} {'sigma2 N.s/m':>13} {'vs mm/s':>9} {'rms mN':>7} "
             f"{'steady':>8} {'dead zone V':>13}"]
    for d in DIRECTIONS:
        p, ci = summary[d], summary["ci95"][d]
        dz = summary["dead_zone"][d]
        band = f"{dz['min_V']:.3f}..{dz['max_V']:.3f}" if dz else "-"
        lines.append(f"{d:<4} {p['alpha0']:10.4f} {p['alpha1']:10.4f} {p['sigma2']:13.3f} {p['vs'] / MM:9.4f} "
                     f"{summary['residual_rms_N'][d] * 1e3:7.2f} "
                     f"{summary['n_runs'][d] - summary['n_unsteady'][d]:4d}/{summary['n_runs'][d]:<3d}"
                     f"{band:>14}")
        lines.append(f"{'+-':<4} {ci['alpha0']:10.4f} {ci['alpha1']:10.4f} {ci['sigma2']:13.3f} {ci['vs'] / MM:9.4f}")
    return "\n".join(lines)


def identify(path, out: Path, fmu_dir: Path, progress=True, plots=True) -> Path:
    from .build import ensure_built

    job = load_job(path)  # every plan problem is refused here, before anything is built or run
    fmu = ensure_built(["PZTStage"], Path(fmu_dir), log=lambda m: print(f"pztsim: {m}", file=sys.stderr))["PZTStage"]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_tasks(job.plan), desc=f"identify {job.name}", unit="run", leave=False, disable=None,
                   mininterval=0.5, file=sys.stderr)
    t0 = _time.perf_counter()
    try:
        exp = run_experiment(job, fmu, progress=bar.update if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    summary = summarize(job, exp, _time.perf_counter() - t0)
    folder = write_results(job, exp, summary, out, plots=plots)
    print(format_summary(summary))
    print(f"results: {folder}")
    return folder


def _cmd_identify(args) -> int:
    identify(Path(args.scenario), Path(args.out), Path(args.fmu_dir), progress=not args.no_progress,
             plots=not args.no_plots)
    return 0


def register(sub, add):
    from .build import DEFAULT_OUT

    p = add(sub, "identify", _cmd_identify,
            "Identify the steady-state LuGre friction (eq 5) and the dead zone of the plant in FILE's [plant].")
    p.add_argument("scenario", metavar="FILE", help="TOML file with [plant] and an optional [identify]")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=str(DEFAULT_OUT), metavar="DIR", help="where project FMUs are built")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figure")
    return p
