"""The fits, with 95 % intervals: pure numerics on the experiment's data (no FMU, no files).

1. ``fit_creep``: one break-away ramp.  Under a slowly rising force F < g the LuGre bristles creep
   quasi-statically (sigma0 z = F, dz/dx = 1 - sigma0 z / g), so the encoder follows
       x(F) = c - (g / sigma0) ln(1 - F / g),       g = Fs L (L the friction level at that position)
   on the first few um; fitted to the (Kf u, x) trace, it gives the static friction g and sigma0.
2. ``static_friction``: per direction, the mean of g over the ramps' positions (the level L varies along the
   travel; the mean over positions spread symmetrically about the travel's middle is what one model holds).
3. ``fit_constrained``: eq (5) on the steady points with alpha1 = Fs - alpha0 from step 2; alpha0, sigma2, vs
   free.  Without it the slowest points alone carry alpha1 and vs, which are then ill-conditioned
   (docs/identification.md).
``fit_direction`` is eq (5) with all four parameters free (the paper's eq (6) as printed), kept as a reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..units import MM
from .experiment import IdentificationError

FIT_KEYS = ("alpha0", "alpha1", "sigma2", "vs")


def stribeck_curve(v, alpha0, alpha1, sigma2, vs):
    """Eq (5) for one direction, v >= 0 (magnitudes): alpha0 + alpha1 exp(-(v/vs)^2) + sigma2 v  [N]"""
    v = np.asarray(v, dtype=float)
    return alpha0 + alpha1 * np.exp(-(v / vs) ** 2) + sigma2 * v


def _sorted_points(v, F, what: str, need: str):
    """(v, F) as float arrays sorted by speed; IdentificationError when there are fewer than 5 of them."""
    v = np.asarray(v, dtype=float)
    F = np.asarray(F, dtype=float)
    order = np.argsort(v)
    if len(v) < 5:
        raise IdentificationError(f"only {len(v)} {what} in one direction; {need}")
    return v[order], F[order]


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

    v, F = _sorted_points(v, F, "steady points", "eq (5) needs at least 5 (add [identify] speeds or lengthen "
                          "settle/average)")
    n = len(v)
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


def steady_speeds(points, direction: str) -> list:
    """The asked-for speeds of one direction that are steady at every sweep position (the ones fitted)."""
    by_speed = {}
    for p in points:
        if p.direction == direction:
            by_speed.setdefault(p.speed_ref, []).append(p.steady)
    return sorted(k for k, flags in by_speed.items() if all(flags))


def speed_means(points, direction: str):
    """(speeds, forces) of one direction: for each asked-for speed that is steady at every sweep position, the
    mean over the positions (the friction level may vary along the travel; the mean over all of them is what
    one model can hold, and a speed missing some positions would carry their ripple)."""
    by_speed = {}
    for p in points:
        if p.direction == direction:
            by_speed.setdefault(p.speed_ref, []).append(p)
    keys = steady_speeds(points, direction)
    return (np.array([np.mean([p.speed for p in by_speed[k]]) for k in keys]),
            np.array([np.mean([p.force for p in by_speed[k]]) for k in keys]))


def mean_force_noise(points, direction: str) -> float:
    """The data's own noise at the fitted points: the median over the fitted speeds of the standard error of
    the mean force across the sweep positions (s / sqrt(n)).  A fit whose residual exceeds it does not
    describe the data (a plant whose friction drifts during the runs, say)."""
    by_speed = {}
    for p in points:
        if p.direction == direction:
            by_speed.setdefault(p.speed_ref, []).append(p.force)
    sems = [float(np.std(by_speed[k], ddof=1) / math.sqrt(len(by_speed[k])))
            for k in steady_speeds(points, direction) if len(by_speed[k]) > 1]
    return float(np.median(sems)) if sems else math.inf


# a residual below 1 mN is accepted whatever the data's noise: on noiseless synthetic plants eq (5) leaves
# about 0.015 mN (its own model error), the committed identifications 1.7 / 2.2 mN against noise of 8.5 / 4.9
RESIDUAL_FLOOR_N = 1e-3


def check_fit(summary: dict, points, where: str) -> None:
    """Refuse an identification that is not one (IdentificationError, one line naming the direction and the
    parameter): a 95 % interval that is not finite, a parameter at the bound of its range (alpha0 = 0: no
    Coulomb friction at all), or a residual above the data's own noise (``mean_force_noise``, at least
    RESIDUAL_FLOOR_N)."""
    from .plan import DIRECTIONS

    for d in DIRECTIONS:
        for k, half in summary["ci95"][d].items():
            if not math.isfinite(half):
                raise IdentificationError(f"{where}: the fit of {d} {k} has no finite 95 % interval ({summary[d][k]:.4g} "
                                          "+- inf): the data do not determine it; a plant whose friction drifts during "
                                          "the runs (offset_drift_rate) cannot be identified")
        bound = summary["fit"][d].get("at_bound") or []
        if bound:
            raise IdentificationError(f"{where}: the fit of {d} {bound[0]} = {summary[d][bound[0]]:.4g} sits at the bound "
                                      "of its range: the data do not fit eq (5) (a plant whose friction drifts during "
                                      "the runs, or too few speeds)")
        noise = max(mean_force_noise(points, d), RESIDUAL_FLOOR_N)
        rms = summary["residual_rms_N"][d]
        if rms > noise:
            raise IdentificationError(f"{where}: the fit of {d} leaves a residual of {rms * 1e3:.3g} mN rms, above the "
                                      f"data's own noise {noise * 1e3:.3g} mN (the spread of the mean force across the "
                                      "positions): eq (5) does not describe these data (a drifting plant?)")


# --- 1. the creep before break-away ------------------------------------------------------------------------------
@dataclass
class Creep:
    """The presliding law fitted to one ramp: x = c - (g / sigma0) ln(1 - F / g) on the trace up to creep_range."""

    g: float  # N, static friction at this position (Fs times the local friction level)
    sigma0: float  # N/m, bristle stiffness
    offset: float  # m, c
    n: int  # samples fitted
    rms: float  # m, residual (the encoder's quantization: about q / sqrt(12))


def fit_creep(force, x, creep_range: float) -> Creep:
    """Fit the creep law to a ramp's trace: force [N] = Kf |u| rising, x [m] the displacement along the force.

    The samples fitted are those from the start up to the first one beyond ``creep_range``.  For a fixed g the
    law is linear in (c, g/sigma0): those two come from linear least squares, and g from a bounded scalar search
    over log((g - F_last) / F_last) (g must exceed the largest force fitted)."""
    from scipy import optimize

    force = np.asarray(force, dtype=float)
    x = np.asarray(x, dtype=float)
    beyond = np.nonzero(x > creep_range)[0]
    n = int(beyond[0]) if len(beyond) else len(x)
    if n < 10:
        raise IdentificationError(f"[identify] creep_range: only {n} ramp samples before the stage had crept "
                                  f"{creep_range!r} m; lower dead_zone_rate")
    F, xx = force[:n], x[:n]
    f_last = F[-1]

    def solve(lg):
        g = f_last * (1.0 + math.exp(lg))
        A = np.column_stack([np.ones(n), -np.log1p(-F / g)])
        coef = np.linalg.lstsq(A, xx, rcond=None)[0]
        r = A @ coef - xx
        return float(r @ r), g, coef

    best = optimize.minimize_scalar(lambda lg: solve(lg)[0], bounds=(math.log(1e-6), math.log(10.0)),
                                    method="bounded", options={"xatol": 1e-9, "maxiter": 500})
    ssr, g, (c, a) = solve(best.x)
    if not a > 0:
        raise IdentificationError("[identify] creep_range: the ramp's trace does not follow the creep law "
                                  f"(fitted presliding length {a!r} m)")
    return Creep(g, g / a, float(c), n, math.sqrt(ssr / n))


def static_friction(creeps) -> dict:
    """Per direction: Fs = mean of g over the ramps, sigma0 likewise, and their 95 % intervals
    t(0.975, n-1) s / sqrt(n) (the spread is the friction level's variation along the travel)."""
    from scipy import stats

    g = np.array([c.g for c in creeps])
    s0 = np.array([c.sigma0 for c in creeps])
    n = len(g)
    t = stats.t.ppf(0.975, n - 1) if n > 1 else math.inf
    half = (lambda a: float(t * np.std(a, ddof=1) / math.sqrt(n)) if n > 1 else math.inf)
    return {"Fs": float(g.mean()), "sigma0": float(s0.mean()), "Fs_ci95": half(g), "sigma0_ci95": half(s0),
            "n_ramps": n}


# --- 3. eq (5) with alpha1 = Fs - alpha0 ---------------------------------------------------------------------------
def _fit3(vm, F, Fs):
    from scipy import optimize

    def residual(p):
        a0, s2, vs = p
        return a0 + (Fs - a0) * np.exp(-(vm / vs) ** 2) + s2 * vm - F

    fast = vm >= np.median(vm)
    slope, intercept = np.polyfit(vm[fast], F[fast], 1)
    lo = np.array([0.0, 0.0, vm[0] / 10])
    hi = np.array([Fs, np.inf, vm[-1]])
    best = None
    for vs0 in (vm[0], 2 * vm[0], 4 * vm[0]):  # the Stribeck speed lies at or below the slowest steady speeds
        x0 = np.clip([min(intercept, F.min()), max(slope, 0.0), vs0], lo + 1e-12, np.minimum(hi, 1e300) * (1 - 1e-12))
        res = optimize.least_squares(residual, x0, bounds=(lo, hi), x_scale=np.maximum(np.abs(x0), 1e-6),
                                     method="trf", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=10000)
        if best is None or res.cost < best.cost:
            best = res
    return best, lo, hi


def fit_constrained(v, F, Fs: float, Fs_ci95: float = 0.0):
    """Eq (5) on magnitudes (v [m/s], F [N]) with alpha1 = Fs - alpha0; returns (parameters, 95 % intervals,
    residual rms, status) like ``fit_direction``.

    Unknowns alpha0 in [0, Fs], sigma2 >= 0 (N/(mm/s) inside), vs in [v_min / 10, v_max] (mm/s inside).  The
    intervals are the fit's own, t(0.975, n - 3) sqrt(diag(s^2 (J'J)^-1)), combined in quadrature with what the
    uncertainty of Fs moves each parameter by (refitted at Fs +- Fs_ci95); alpha1's is that of Fs - alpha0."""
    from scipy import stats

    v, F = _sorted_points(v, F, "steady speeds", "the fit needs at least 5 (add [identify] speeds, lengthen "
                          "settle/average or raise steady_tolerance)")
    n = len(v)
    vm = v / MM
    res, lo, hi = _fit3(vm, F, Fs)
    ssr = float(np.sum(res.fun ** 2))
    dof = n - 3
    try:
        cov = ssr / dof * np.linalg.inv(res.jac.T @ res.jac)
        half = stats.t.ppf(0.975, dof) * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        half = np.full(3, np.inf)
    if Fs_ci95 > 0 and math.isfinite(Fs_ci95):
        up, _, _ = _fit3(vm, F, Fs + Fs_ci95)
        down, _, _ = _fit3(vm, F, Fs - Fs_ci95)
        moved = 0.5 * np.abs(up.x - down.x)
        half = np.sqrt(half ** 2 + moved ** 2)
        a1_half = math.sqrt(Fs_ci95 ** 2 + half[0] ** 2)  # conservative: ignores the positive correlation
    else:
        a1_half = half[0]
    a0, s2, vs = res.x
    params = {"alpha0": float(a0), "alpha1": float(Fs - a0), "sigma2": float(s2 / MM), "vs": float(vs * MM)}
    ci = {"alpha0": float(half[0]), "alpha1": float(a1_half), "sigma2": float(half[1] / MM),
          "vs": float(half[2] * MM)}
    at_bound = [k for k, val, l, h_ in zip(("alpha0", "sigma2", "vs"), res.x, lo, hi)
                if val <= l * (1 + 1e-9) or val >= h_ * (1 - 1e-9)]
    return params, ci, math.sqrt(ssr / n), {"success": bool(res.success), "message": res.message,
                                            "at_bound": at_bound}
