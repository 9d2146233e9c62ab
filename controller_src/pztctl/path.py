"""Two-axis reference paths for the X-Y table: a circle and a polyline (plain Python, SI units).

Each path gives, at time t (s from its start), ``(x, vx, ax, y, vy, ay)``; ``moving(t)``; ``duration``;
``start`` (x, y); and ``distance(px, py)``, the exact distance of a point from the commanded path (the
contour error), not from the current reference point.

Circle: centre (cx, cy), radius R, angular speed w = 2 pi f (or tangential ``speed`` / R), ``cycles``
turns from ``start_angle``.  The angle theta(s) accelerates from rest to w over a ramp of T_r = half a
turn's time with a raised-cosine angular velocity (w e(s), e = (1 - cos(pi s / T_r)) / 2), runs at w, and
decelerates the same way, so the point stays on the circle with continuous velocity and acceleration:
    x = cx + R cos(theta),  y = cy + R sin(theta).
Each axis reverses where the other is at its extreme: the quadrant points of the classic glitch.

Polyline: points P0 .. Pn; each segment P_i -> P_i+1 is travelled along the straight line with the arc
length s(t) a cubic of eqs (16)-(19) (zero end velocities) over T_i = L_i / ``speed``; ``dwell`` s at
rest before the first segment and at every corner after a segment.

``dwell`` is also the rest before and after the circle; every run ends at rest for >= 0.25 s.
"""

import math

from .trajectory import EVENT_TOLERANCE, MIN_FINAL_REST, TrajectoryError, move_coefficients


def _check_positive(name, value, unit):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise TrajectoryError(f"{name}: expected > 0 {unit}, got {value!r}")


def _check_dwell(dwell):
    if not dwell >= MIN_FINAL_REST:
        raise TrajectoryError(f"dwell: expected >= {MIN_FINAL_REST} s (every run ends at rest), got {dwell!r}")


class CirclePath:
    def __init__(self, centre, radius, cycles, frequency=None, speed=None, start_angle=0.0,
                 dwell=MIN_FINAL_REST):
        if len(centre) != 2:
            raise TrajectoryError(f"centre: expected [x, y] in m, got {centre!r}")
        _check_positive("radius", radius, "m")
        _check_positive("cycles", cycles, "turns")
        if (frequency is None) == (speed is None):
            raise TrajectoryError(f"frequency / speed: expected exactly one of them, got {frequency!r} / {speed!r}")
        if frequency is not None:
            _check_positive("frequency", frequency, "Hz")
            self.w = 2.0 * math.pi * float(frequency)
        else:
            _check_positive("speed", speed, "m/s")
            self.w = float(speed) / float(radius)
        _check_dwell(dwell)
        self.cx, self.cy = float(centre[0]), float(centre[1])
        self.R = float(radius)
        self.cycles = float(cycles)
        self.theta0 = float(start_angle)
        self.dwell = float(dwell)
        self.T_r = math.pi / self.w  # half a turn at full speed
        self.total = 2.0 * math.pi * self.cycles
        # the two ramps each cover w T_r / 2 of angle less than full speed would
        self.T_motion = self.total / self.w + self.T_r
        if self.T_motion < 2.0 * self.T_r:
            raise TrajectoryError(f"cycles: expected at least 0.5 turn (the start and stop ramps), got {cycles!r}")
        self.duration = self.dwell + self.T_motion + self.dwell
        self.start = (self.cx + self.R * math.cos(self.theta0), self.cy + self.R * math.sin(self.theta0))

    def _ramp(self, s):
        """(angle covered, angular speed, angular acceleration) after s seconds of the ramp up."""
        k = math.pi / self.T_r
        angle = self.w * (0.5 * s - math.sin(k * s) / (2.0 * k))
        return angle, self.w * (0.5 - 0.5 * math.cos(k * s)), self.w * 0.5 * k * math.sin(k * s)

    def angle(self, t):
        """(theta, theta', theta'') at time t."""
        s = t - self.dwell
        if s <= EVENT_TOLERANCE:
            return self.theta0, 0.0, 0.0
        if s >= self.T_motion - EVENT_TOLERANCE:
            return self.theta0 + self.total, 0.0, 0.0
        if s < self.T_r:
            a, w, dw = self._ramp(s)
            return self.theta0 + a, w, dw
        if s > self.T_motion - self.T_r:
            a, w, dw = self._ramp(self.T_motion - s)
            return self.theta0 + self.total - a, w, -dw
        return self.theta0 + self.w * (s - 0.5 * self.T_r), self.w, 0.0

    def __call__(self, t):
        th, w, dw = self.angle(t)
        c, s = math.cos(th), math.sin(th)
        R = self.R
        return (self.cx + R * c, -R * s * w, -R * (c * w * w + s * dw),
                self.cy + R * s, R * c * w, R * (-s * w * w + c * dw))

    def moving(self, t):
        return -EVENT_TOLERANCE <= t - self.dwell < self.T_motion - EVENT_TOLERANCE

    def distance(self, px, py):
        """Distance of (px, py) from the circle [m] (numpy arrays welcome)."""
        return abs(((px - self.cx) ** 2 + (py - self.cy) ** 2) ** 0.5 - self.R)

    def nearest(self, px, py):
        """The point of the circle nearest to (px, py) (numpy arrays welcome; not at the centre)."""
        r = ((px - self.cx) ** 2 + (py - self.cy) ** 2) ** 0.5
        return self.cx + self.R * (px - self.cx) / r, self.cy + self.R * (py - self.cy) / r


class PolylinePath:
    def __init__(self, points, speed, dwell=MIN_FINAL_REST):
        pts = [tuple(float(c) for c in p) for p in points]
        if len(pts) < 2 or any(len(p) != 2 for p in pts):
            raise TrajectoryError(f"points: expected at least 2 points [x, y] in m, got {points!r}")
        _check_positive("speed", speed, "m/s")
        _check_dwell(dwell)
        self.points = pts
        self.speed = float(speed)
        self.dwell = float(dwell)
        self.segments = []  # (t_start, T, (x0, y0), (ux, uy), coefficients of s(t), end point)
        t = self.dwell
        for a, b in zip(pts[:-1], pts[1:]):
            L = math.hypot(b[0] - a[0], b[1] - a[1])
            if L <= 0.0:
                raise TrajectoryError(f"points: consecutive equal points {a!r}, {b!r}")
            T = L / self.speed
            coefficients = move_coefficients(0.0, L, T, f"{a!r} -> {b!r} ({L!r} m) at {self.speed!r} m/s")
            self.segments.append((t, T, a, ((b[0] - a[0]) / L, (b[1] - a[1]) / L), coefficients, b))
            t += T + self.dwell
        self.duration = t
        self.start = pts[0]
        self.corner_times = [ts + T for ts, T, *_ in self.segments]  # arrival at each point after the first

    def __call__(self, t):
        pos = self.points[0]
        for ts, T, (x0, y0), (ux, uy), (a0, a1, a2, a3), end in self.segments:
            if t < ts - EVENT_TOLERANCE:
                return pos[0], 0.0, 0.0, pos[1], 0.0, 0.0
            if t < ts + T - EVENT_TOLERANCE:
                s_ = max(t - ts, 0.0)
                s = a0 + s_ * (a1 + s_ * (a2 + s_ * a3))
                v = a1 + s_ * (2.0 * a2 + 3.0 * a3 * s_)
                a = 2.0 * a2 + 6.0 * a3 * s_
                return x0 + ux * s, ux * v, ux * a, y0 + uy * s, uy * v, uy * a
            pos = end
        return pos[0], 0.0, 0.0, pos[1], 0.0, 0.0

    def moving(self, t):
        return any(ts - EVENT_TOLERANCE <= t < ts + T - EVENT_TOLERANCE for ts, T, *_ in self.segments)

    def nearest(self, px, py):
        """The point of the polyline nearest to (px, py): the nearest of its segments' (numpy arrays welcome)."""
        import numpy as np

        px, py = np.asarray(px, dtype=float), np.asarray(py, dtype=float)
        best = np.full(np.broadcast(px, py).shape, np.inf)
        nx, ny = np.zeros_like(best), np.zeros_like(best)
        for a, b in zip(self.points[:-1], self.points[1:]):
            dx, dy = b[0] - a[0], b[1] - a[1]
            u = np.clip(((px - a[0]) * dx + (py - a[1]) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
            qx, qy = a[0] + u * dx, a[1] + u * dy
            d = np.hypot(px - qx, py - qy)
            closer = d < best
            best = np.where(closer, d, best)
            nx, ny = np.where(closer, qx, nx), np.where(closer, qy, ny)
        return nx, ny

    def distance(self, px, py):
        """Distance of (px, py) from the polyline [m] (numpy arrays welcome)."""
        import numpy as np

        nx, ny = self.nearest(px, py)
        return np.hypot(np.asarray(px, dtype=float) - nx, np.asarray(py, dtype=float) - ny)


PATHS = {"circle": CirclePath, "polyline": PolylinePath}
