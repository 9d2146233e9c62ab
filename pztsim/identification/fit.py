"""The fits: eq (5) by eq (6)'s least squares on the steady-state points, with 95 % intervals.

Pure numerics on the experiment's data; no FMU, no files.
"""

from __future__ import annotations

import math

import numpy as np

from ..units import MM
from .experiment import IdentificationError
from .plan import DIRECTIONS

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
