"""The presets against the paper's rig (Section III): dead-zone band and the slope past the dead zone.

The experiment is the paper's: raise the command slowly from zero, at 400 Hz, and note the voltage
"when it begins to move", here the command at which the encoder has left its start by 10 um
(docs/plant.md, "Dead zone").  It is repeated at eight positions over one period of the friction
level's ripple, in both directions.  Two independent references:
  - LuGre's quasi-static creep law x(F) = -(g/sigma0) ln(1 - F/g), which gives the 10 um voltage
    F = g (1 - exp(-10 um sigma0 / g)) with g = Fs (1 + ripple sin(2 pi x0 / period)), in closed form;
  - the paper's measured band and slope (paper.py), which the presets must reproduce; the slope is the
    incremental one (the paper's own x table, 1/sigma2, gives it), averaged over the two directions.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from fmu_common import paper
from pztstage_model.model import PZTStageModel
from pztstage_model.presets import PRESETS

H = paper.SAMPLE_TIME
D = 10e-6  # m, "begins to move": the encoder has left its start by 10 um
RAMP = {"x": 0.1, "y": 0.25}  # V/s; the result does not depend on it (test_dead_zone_...ramp_rate)
EDGE_TOL = {"x": 0.025, "y": 0.04}  # V, simulated band edge against the paper's measured edge
SIDES = {"pos": 1, "neg": -1}


def level(p, x):
    return 1 + p["offset_ripple"] * math.sin(2 * math.pi * x / p["offset_ripple_period"])


def ramp_to_dead_zone(p, x0, sign, rate):
    """Raise |u| at `rate` from 0 until the encoder has moved D; returns (|u| then, the model)."""
    m = PZTStageModel(**dict(p, x0=x0))
    start = m.x_meas()
    k = 0
    while abs(m.x_meas() - start) < D:
        k += 1
        m.u = sign * rate * k * H
        m.step(H)
        assert k * H * rate < 3.0, "the stage never started moving"
    return rate * k * H, m


def creep_law_dead_zone(p, x0, side):
    g = p[f"Fs_{side}"] * level(p, x0)
    return g * (1 - math.exp(-D * p["sigma0"] / g))


def steady_speed(p, u, x, side, accel=0.0):
    """Sliding speed at |u| (v >> vs) with the bristles in steady state:
    Kf u (1 - v/v_max) = L(x) g(v) + (sigma2 + Kfv) v + M a  (a = 0: the steady line; else the slide's
    acceleration as it follows the friction level along the travel)."""
    Fc, Fs, vs, s2 = (p[f"{k}_{side}"] for k in ("Fc", "Fs", "vs", "sigma2"))
    L = level(p, x)
    return brentq(lambda v: p["Kf"] * u * (1 - v / p["v_max"]) - L * (Fc + (Fs - Fc) * math.exp(-(v / vs) ** 2))
                  - (s2 + p["Kfv"]) * v - p["M"] * accel, 5 * vs, 0.2)


def hold(m, n):
    """n steps at the present command; returns (|v| at the end, |dv/dt| over the last step)."""
    for _ in range(n - 1):
        m.step(H)
    v_prev = abs(m.v)
    m.step(H)
    return abs(m.v), (abs(m.v) - v_prev) / H


@pytest.fixture(scope="module", params=["x", "y"])
def rig(request):
    """Per preset and direction, at 8 positions: the dead zone, then the steady speed 0.1 V past it."""
    axis = request.param
    p = PRESETS[axis]
    runs = {}
    for side, sign in SIDES.items():
        rows = []
        for j in range(8):
            x0 = j * p["offset_ripple_period"] / 8
            u_dz, m = ramp_to_dead_zone(p, x0, sign, RAMP[axis])
            m.u = sign * (u_dz + 0.1)
            v, a = hold(m, 60)  # 0.15 s, ten time constants M / (sigma2 + Kfv + droop)
            row = {"x0": x0, "u_dz": u_dz, "v": v, "a": a, "x_end": m.x, "u": u_dz + 0.1}
            m.u = sign * (u_dz + 0.2)  # and 0.1 V more
            v2, a2 = hold(m, 60)
            rows.append(dict(row, v2=v2, a2=a2, x_end2=m.x))
        runs[side] = rows
    return axis, p, runs


def test_dead_zone_follows_the_creep_law(rig):
    axis, p, runs = rig
    for side, rows in runs.items():
        for r in rows:
            assert r["u_dz"] == pytest.approx(creep_law_dead_zone(p, r["x0"], side), abs=0.003), (side, r)


def test_dead_zone_band_reproduces_the_papers(rig):
    axis, p, runs = rig
    for side, rows in runs.items():
        u = [r["u_dz"] for r in rows]
        lo, hi = paper.DEAD_ZONE_BAND_V[axis][side]
        print(f"{axis} {side}: dead zone {min(u):.3f}..{max(u):.3f} V (paper {lo}..{hi} V)")
        assert min(u) == pytest.approx(lo, abs=EDGE_TOL[axis])
        assert max(u) == pytest.approx(hi, abs=EDGE_TOL[axis])
        assert max(u) - min(u) >= 0.4 * (hi - lo)  # it varies with position (one ripple serves both bands)


def test_speed_past_the_dead_zone_is_the_steady_line(rig):
    axis, p, runs = rig
    for side, rows in runs.items():
        v = [r["v"] for r in rows]
        print(f"{axis} {side}: 0.1 V past the dead zone: {min(v) * 1e3:.2f}..{max(v) * 1e3:.2f} mm/s")
        for r in rows:  # a steady slide, where the force balance says it must be
            assert r["v"] == pytest.approx(steady_speed(p, r["u"], r["x_end"], side, r["a"]), rel=0.002), (side, r)


SLOPE_TOL = 1.5e-3  # m/s per 0.1 V: the band about the paper's "about 7" / "about 4.6"


@pytest.fixture(scope="module", params=["x", "y"])
def slope(request):
    """Per direction, the incremental slope past the dead zone: the steady speeds 0.1 V and 0.2 V past it,
    0.3 s each, averaged over 8 starts.  The friction level's variation along the travel is taken out
    (offset_ripple = 0): along the 2-4 mm the slide covers it moves the speed by up to (L - 1) g / 10.8 N s/m
    = +-2 mm/s on x, which is a position effect (the dead-zone band), not the slope of the steady line."""
    axis = request.param
    p = dict(PRESETS[axis], offset_ripple=0.0)
    out = {}
    for side, sign in SIDES.items():
        rows = []
        for j in range(8):
            u_dz, m = ramp_to_dead_zone(p, j * 1e-3, sign, RAMP[axis])
            m.u = sign * (u_dz + 0.1)
            v1, _ = hold(m, 120)
            m.u = sign * (u_dz + 0.2)
            v2, a2 = hold(m, 120)
            assert v2 == pytest.approx(steady_speed(p, u_dz + 0.2, m.x, side), rel=1e-3)  # steady
            rows.append(v2 - v1)
        out[side] = float(np.mean(rows))
    return axis, out


def test_incremental_slope_is_the_papers(slope):
    """The paper: "each 0.1 V extra control voltage will cause about 7 mm/sec velocity change in axis x, and
    about 4.6 mm/sec ... in axis y": the incremental slope past the dead zone, averaged over the directions.
    On x the paper's own table gives 1/sigma2 = 9.3 / 5.3 mm/s per 0.1 V (7.3 on average), and the preset's
    steady-state curve is the paper's (presets.py), so each direction is also checked against that (within
    10 %: the droop makes the speed a little concave in the command, and 0.1 V is a secant)."""
    axis, per_side = slope
    mean = np.mean(list(per_side.values()))
    print(f"{axis}: incremental slope {per_side['pos'] * 1e3:.2f} / {per_side['neg'] * 1e3:.2f} mm/s per 0.1 V, "
          f"mean {mean * 1e3:.2f} (paper about {paper.SPEED_PER_0P1V[axis] * 1e3:g})")
    assert mean == pytest.approx(paper.SPEED_PER_0P1V[axis], abs=SLOPE_TOL)
    if axis == "x":
        for side, value in per_side.items():
            assert value == pytest.approx(0.1 / paper.X_IDENTIFIED[side]["sigma2"], rel=0.1), side


@pytest.mark.parametrize("axis", ["x", "y"])
def test_dead_zone_does_not_depend_on_the_ramp_rate(axis):
    p = PRESETS[axis]
    for sign in (1, -1):
        u = [ramp_to_dead_zone(p, 2.5e-3, sign, rate)[0] for rate in (RAMP[axis] / 2, 2 * RAMP[axis])]
        assert u[0] == pytest.approx(u[1], abs=0.002)


def test_incremental_slope_past_the_dead_zone_is_the_linear_damping(rig):
    # past the Stribeck region, d(Kf u (1 - v/v_max) - g - (sigma2 + Kfv) v) = 0 gives the slope
    # dv/du = Kf (1 - v/v_max) / (sigma2 + Kfv + Kf u / v_max): lower than the speed reached 0.1 V past
    # the dead zone (divided by 0.1 V), because the steady line extrapolates to Fc, below the dead zone
    axis, p, runs = rig
    for side, rows in runs.items():
        for r in rows:
            assert r["v2"] == pytest.approx(steady_speed(p, r["u"] + 0.1, r["x_end2"], side, r["a2"]), rel=0.002)
        slope = [(r["v2"] - r["v"]) / 0.1 for r in rows]
        assert np.mean(slope) * 0.1 < np.mean([r["v"] for r in rows])
