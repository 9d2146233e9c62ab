"""Reference trajectories of the paper's runs: cubic point-to-point moves (eqs 16-19) and sinusoids.

Cubic (eqs 16-19): between waypoints L_i -> L_f over T = |L_f - L_i| / speed (speed = the average speed
of the move), with zero end velocities:
    L(t) = a0 + a1 t + a2 t^2 + a3 t^3,  a0 = L_i, a1 = dL_i,
    a2 = (3 (L_f - L_i) - T (2 dL_i + dL_f)) / T^2,  a3 = (-2 (L_f - L_i) + T (dL_i + dL_f)) / T^3.
The schedule: ``dwell`` s at rest at the first waypoint, then each move followed by ``dwell`` s at rest
(at least 0.25 s so that every run ends at rest for the steady-state metric).

Sine: x = offset + amplitude sin(2 pi f t') for ``cycles`` whole cycles; it starts and ends at rest by a
raised-cosine envelope on the first and the last half cycle (the amplitude ramps 0 -> A over the first
half cycle and A -> 0 over the last), so position, velocity and acceleration are continuous and zero at
both ends; ``dwell`` s at rest before and after.  The paper's figures show whole cycles of the steady
sinusoid; the envelope only removes the velocity step that a sine started at rest would demand.

Events at grid points: the generator FMUs evaluate these at the communication points of the step grid
counted from the experiment's start (fmu_common.component.Clock), and a move starts or ends at a point
within ``EVENT_TOLERANCE`` of its time, so the acceleration jump at a move boundary falls on the same
point in every host (issue 29).

Plain Python; used by the TrajectoryGenerator FMU and by the master (to know a run's length).
"""

import math

MIN_FINAL_REST = 0.25  # s
EVENT_TOLERANCE = 1e-9  # s: a time within 1 ns of an event (a move's start or end) is at the event: libcosim's
                        # time resolution; a communication point nominally at the event (the start of the
                        # run's second move, 0.5 + 1 + 0.5 s) is then the event's whatever its rounding


class TrajectoryError(ValueError):
    pass


def cubic_coefficients(Li, Lf, dLi, dLf, T):
    """Eq (19): (a0, a1, a2, a3) of L(t) = a0 + a1 t + a2 t^2 + a3 t^3 over [0, T]."""
    D = Lf - Li
    return (Li, dLi, (3.0 * D - T * (2.0 * dLi + dLf)) / T ** 2, (-2.0 * D + T * (dLi + dLf)) / T ** 3)


def move_coefficients(Li, Lf, T, move):
    """Eq (19) for a move from rest to rest over T, refused (TrajectoryError naming ``move``) where its time or a
    coefficient is not a finite double (a speed of 5e-324 or 1e308 m/s, positions of 1e308 m): a reference that is
    not finite when the move comes, or a ZeroDivisionError, otherwise."""
    try:  # float ** raises OverflowError where * gives inf
        coefficients = cubic_coefficients(Li, Lf, 0.0, 0.0, T) if T * T * T > 0.0 else (math.inf,)
    except OverflowError:
        coefficients = (math.inf,)
    if not (math.isfinite(T) and all(math.isfinite(c) for c in coefficients)):
        raise TrajectoryError(f"speed: the move {move} has a time or an acceleration that is not a finite double "
                              "(expected a speed and positions of plausible magnitude)")
    return coefficients


class CubicTrajectory:
    def __init__(self, waypoints, speed, dwell):
        if len(waypoints) < 2:
            raise TrajectoryError(f"waypoints: expected at least 2 positions, got {list(waypoints)!r}")
        if not speed > 0.0:
            raise TrajectoryError(f"speed: expected > 0 m/s, got {speed!r}")
        if not dwell >= MIN_FINAL_REST:
            raise TrajectoryError(f"dwell: expected >= {MIN_FINAL_REST} s (every run ends at rest), got {dwell!r}")
        self.waypoints = [float(w) for w in waypoints]
        self.speed = float(speed)
        self.dwell = float(dwell)
        self.segments = []  # (t_start, T, coefficients, end position)
        t = self.dwell
        for a, b in zip(self.waypoints[:-1], self.waypoints[1:]):
            if a == b:
                raise TrajectoryError(f"waypoints: consecutive equal positions {a!r}, {b!r}")
            T = abs(b - a) / self.speed
            self.segments.append((t, T, move_coefficients(a, b, T, f"{a!r} -> {b!r} m at {self.speed!r} m/s"), b))
            t += T + self.dwell
        self.duration = t
        self.start = self.waypoints[0]

    def __call__(self, t):
        """(x_ref, v_ref, a_ref) at time t (s from the start of the trajectory)."""
        pos = self.waypoints[0]
        for ts, T, (a0, a1, a2, a3), end in self.segments:
            if t < ts - EVENT_TOLERANCE:
                return pos, 0.0, 0.0
            if t < ts + T - EVENT_TOLERANCE:  # each move is the half-open interval [ts, ts + T)
                s = max(t - ts, 0.0)
                return (a0 + s * (a1 + s * (a2 + s * a3)), a1 + s * (2.0 * a2 + 3.0 * a3 * s), 2.0 * a2 + 6.0 * a3 * s)
            pos = end
        return pos, 0.0, 0.0

    def moving(self, t):
        return any(ts - EVENT_TOLERANCE <= t < ts + T - EVENT_TOLERANCE for ts, T, _, _ in self.segments)

    def moves(self):
        """[(start, end)] of every move (s from the start of the trajectory)."""
        return [(ts, ts + T) for ts, T, _, _ in self.segments]


class SineTrajectory:
    def __init__(self, amplitude, frequency, cycles, offset=0.0, dwell=MIN_FINAL_REST):
        if not amplitude > 0.0:
            raise TrajectoryError(f"amplitude: expected > 0 m, got {amplitude!r}")
        if not frequency > 0.0:
            raise TrajectoryError(f"frequency: expected > 0 Hz, got {frequency!r}")
        if not (float(cycles).is_integer() and cycles >= 1):
            raise TrajectoryError(f"cycles: expected a whole number >= 1, got {cycles!r}")
        if not dwell >= MIN_FINAL_REST:
            raise TrajectoryError(f"dwell: expected >= {MIN_FINAL_REST} s (every run ends at rest), got {dwell!r}")
        if not math.isfinite(float(amplitude) * (2.0 * math.pi * float(frequency)) ** 2):
            raise TrajectoryError(f"amplitude: {amplitude!r} m at {frequency!r} Hz has an acceleration that is not a "
                                  "finite double (expected an amplitude and frequency of plausible magnitude)")
        self.A = float(amplitude)
        self.f = float(frequency)
        self.cycles = int(cycles)
        self.offset = float(offset)
        self.dwell = float(dwell)
        self.T_motion = self.cycles / self.f
        self.duration = self.dwell + self.T_motion + self.dwell
        self.start = self.offset

    def _envelope(self, s):
        """(e, e', e'') with e rising 0 -> 1 over the first half cycle and falling over the last."""
        half = 0.5 / self.f
        if s < half:
            w = math.pi / half
            return 0.5 - 0.5 * math.cos(w * s), 0.5 * w * math.sin(w * s), 0.5 * w * w * math.cos(w * s)
        if s > self.T_motion - half:
            w = math.pi / half
            r = self.T_motion - s
            return 0.5 - 0.5 * math.cos(w * r), -0.5 * w * math.sin(w * r), 0.5 * w * w * math.cos(w * r)
        return 1.0, 0.0, 0.0

    def __call__(self, t):
        s = t - self.dwell
        if s <= EVENT_TOLERANCE or s >= self.T_motion - EVENT_TOLERANCE:
            return self.offset, 0.0, 0.0
        w = 2.0 * math.pi * self.f
        sn, cs = math.sin(w * s), math.cos(w * s)
        e, de, dde = self._envelope(s)
        x = self.A * e * sn
        v = self.A * (de * sn + e * w * cs)
        a = self.A * (dde * sn + 2.0 * de * w * cs - e * w * w * sn)
        return self.offset + x, v, a

    def moving(self, t):
        return -EVENT_TOLERANCE <= t - self.dwell < self.T_motion - EVENT_TOLERANCE

    def moves(self):
        """[(start, end)] of every stretch between two velocity reversals (s from the start of the
        trajectory): from the start of the motion to the first reversal, between reversals, and from the
        last one to the end of the motion (2 cycles + 1 stretches).  The reversals are located to 1e-12 s
        by bisection of v_ref (the envelope moves the first and the last off the quarter periods)."""
        def v(t):
            return self(t)[1]

        quarter = 0.25 / self.f
        cuts = [self.dwell]
        for k in range(2 * self.cycles):  # a reversal near each odd quarter period
            lo, hi = self.dwell + (2 * k + 1) * quarter - 0.5 * quarter, self.dwell + (2 * k + 1) * quarter + 0.5 * quarter
            if v(lo) * v(hi) >= 0.0:
                continue
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if v(lo) * v(mid) <= 0.0:
                    hi = mid
                else:
                    lo = mid
            cuts.append(0.5 * (lo + hi))
        cuts.append(self.dwell + self.T_motion)
        return list(zip(cuts[:-1], cuts[1:]))


KINDS = {"cubic": CubicTrajectory, "sine": SineTrajectory}
