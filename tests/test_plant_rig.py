"""The presets against the paper's rig (Section III): dead-zone band and speed past the dead zone.

The experiment is the paper's: raise the command slowly from zero, at 400 Hz, and note the voltage
"when it begins to move", here the command at which the encoder has left its start by 10 um
(docs/plant.md, "Dead zone").  It is repeated at eight positions over one period of the friction
level's ripple, in both directions.  Two independent references:
  - LuGre's quasi-static creep law x(F) = -(g/sigma0) ln(1 - F/g), which gives the 10 um voltage
    F = g (1 - exp(-10 um sigma0 / g)) with g = Fs (1 + ripple sin(2 pi x0 / period)), in closed form;
  - the paper's measured band and slope (paper.py), which the presets must reproduce.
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


def steady_speed(p, u, x, side):
    """Stable steady sliding speed at |u| (v >> vs): Kf u (1 - v/v_max) = L(x) g(v) + (sigma2 + Kfv) v."""
    Fc, Fs, vs, s2 = (p[f"{k}_{side}"] for k in ("Fc", "Fs", "vs", "sigma2"))
    L = level(p, x)
    return brentq(lambda v: p["Kf"] * u * (1 - v / p["v_max"]) - L * (Fc + (Fs - Fc) * math.exp(-(v / vs) ** 2))
                  - (s2 + p["Kfv"]) * v, 5 * vs, 0.2)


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
            for _ in range(60):  # 0.15 s, twenty time constants M / (sigma2 + Kfv + droop)
                m.step(H)
            row = {"x0": x0, "u_dz": u_dz, "v": abs(m.v), "x_end": m.x, "u": u_dz + 0.1}
            m.u = sign * (u_dz + 0.2)  # and 0.1 V more: the incremental slope
            for _ in range(60):
                m.step(H)
            rows.append(dict(row, v2=abs(m.v), x_end2=m.x))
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


def test_speed_past_the_dead_zone_is_the_papers(rig):
    axis, p, runs = rig
    target = paper.SPEED_PER_0P1V[axis]
    speeds = []
    for side, rows in runs.items():
        v = [r["v"] for r in rows]
        print(f"{axis} {side}: 0.1 V past the dead zone: {min(v) * 1e3:.2f}..{max(v) * 1e3:.2f} mm/s "
              f"(paper about {target * 1e3:g})")
        for r in rows:  # a steady slide, where the force balance says it must be
            assert r["v"] == pytest.approx(steady_speed(p, r["u"], r["x_end"], side), rel=0.01), (side, r)
            assert r["v"] == pytest.approx(target, rel=0.2), (side, r)
        speeds += v
    assert np.mean(speeds) == pytest.approx(target, rel=0.1)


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
        slope = [(r["v2"] - r["v"]) / 0.1 for r in rows]
        linear = [p["Kf"] * (1 - r["v2"] / p["v_max"]) / (p[f"sigma2_{side}"] + p["Kfv"] + p["Kf"] * (r["u"] + 0.1)
                                                          / p["v_max"]) for r in rows]
        print(f"{axis} {side}: incremental slope {np.mean(slope) * 0.1e3:.2f} mm/s per 0.1 V")
        for r in rows:
            assert r["v2"] == pytest.approx(steady_speed(p, r["u"] + 0.1, r["x_end2"], side), rel=0.01)
        assert np.mean(slope) == pytest.approx(np.mean(linear), rel=0.1)
        assert np.mean(slope) * 0.1 < np.mean([r["v"] for r in rows])
