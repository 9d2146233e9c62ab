"""The identification runs through the plant FMU: break-away ramps, then constant-velocity runs.

One FMU instance for the whole identification, at the paper's 400 Hz (integer time t_k = t0 + k h), moving
back and forth inside the travel.  Only the encoder reading ``x`` is used.  Every FMI call goes through
``pztsim.fmi.FmuInstance``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ScenarioError, UserError
from ..units import MM, UM
from .plan import DIRECTIONS, H, SIGN, TRAVEL_MARGIN, Job, Plan

# The integrator starts each speed at this fraction of the last steady command of that direction: just below
# the friction to come, so the slide is not thrown ahead of its reference when the bristles let go.
PRESET_FRACTION = 0.9


class IdentificationError(UserError):
    """The plant could not do what the plan asks (it never reached a speed, never broke away, ...)."""


class PlantDoor:
    """The plant at 400 Hz through one FMU instance: set u, step [t_k, t_k + h], read the encoder x.

    Time is integer (t_k = t0 + k h).  Every call goes through ``pztsim.fmi.FmuInstance``.
    """

    def __init__(self, instance, t0: float = 0.0, interrupted=()):
        self.inst = instance
        self.t0 = t0
        self.k = 0
        self.interrupted = interrupted  # the signals master.deferred_interrupt holds: raised between two steps
        self._u = instance.vrs(["u"])
        self._x = instance.vrs(["x"])
        self.x = instance.get_real(self._x)[0]

    @property
    def t(self) -> float:
        return self.t0 + self.k * H

    def step(self, u: float) -> float:
        from ..errors import FmuError
        from ..master import _interrupt

        try:
            self.inst.set_real(self._u, [u])
            self.inst.do_step(self.t, H)
            self.k += 1
            self.x = self.inst.get_real(self._x)[0]
        except FmuError:
            if self.interrupted:  # a second signal, raised inside the FMU: the interrupt, not a failed FMU
                raise _interrupt(self.interrupted) from None
            raise
        if self.interrupted:  # Ctrl-C, SIGTERM, SIGHUP: between two steps (SIGTERM was an FMU's fmi2Fatal)
            raise _interrupt(self.interrupted)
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
    """One slow ramp from rest, with its trace (the creep before break-away, fitted in fit.py)."""

    direction: str
    position: float  # m, encoder where the ramp started
    voltage: float  # V, magnitude of the command when the encoder had left the start by the criterion
    time: float  # s, when the ramp started
    u: np.ndarray = field(repr=False)  # V, magnitudes of the command over [t_k, t_k + h], k = 1..
    x: np.ndarray = field(repr=False)  # m, encoder displacement from the start at t_k + h, along the direction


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
        us, xs = [], []
        for k in range(1, n_max + 1):
            u = s * rate * k * H
            x = self._step(u)
            us.append(abs(u))
            xs.append(s * (x - x0))
            if s * (x - x0) >= self.plan.dead_zone_criterion:
                self._rest()
                self.last_u[direction] = abs(u)
                return BreakAway(direction, x0, abs(u), t0, np.array(us), np.array(xs))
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


def run_experiment(job: Job, fmu_path: Path, progress=None) -> "Experiment":
    """Instantiate the plant FMU once with the job's truth and run the dead zone ramps and the sweep."""
    from ..fmi import FmuInstance, FmuModel

    model = FmuModel(fmu_path)
    known = set(model.names("parameter"))
    missing = [k for k in job.plant if k not in known]
    if missing:
        raise ScenarioError(f"{job.path}: [plant] {missing[0]}: not a parameter of {fmu_path.name}; rebuild the "
                            "FMUs (pztsim build)")
    from ..master import deferred_interrupt

    inst = FmuInstance(model, "plant")
    try:
        with deferred_interrupt() as interrupted:
            inst.instantiate(0.0, job.plant)
            inst.exit_initialization()
            exp = Experiment(PlantDoor(inst, interrupted=interrupted), job.plan, job.plant, tick=progress)
            exp.dead_zone()
            exp.sweep()
        return exp
    finally:
        inst.close()
        model.cleanup()
