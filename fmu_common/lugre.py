"""The canonical LuGre friction model (Canudas de Wit, Olsson, Astrom, Lischinsky 1995).

    dz/dt = v - sigma0 * |v| * z / g(v)
    F     = sigma0 * z + sigma1 * dz/dt + sigma2 * v
    g(v)  = Fc + (Fs - Fc) * exp(-(v / vs)^2)
    steady state: F_ss(v) = g(v) * sgn(v) + sigma2 * v      (eq (5): alpha0 = Fc, alpha1 = Fs - Fc)

The paper's eq (1) drops sigma0 and eq (4) then contradicts it; this is the canonical form (NOTES.md).
Per-direction parameters (Fc, Fs, vs, sigma2 for v > 0 and v < 0) are chosen by the caller from the
sign of v.  Plain floats in, floats out: these functions sit in the plant's inner loop and in the
controllers' observer.  This module is part of ``fmu_common``, bundled into
the plant and the controller FMUs, so the equations exist once.
"""

import math


def stribeck(v, Fc, Fs, vs):
    """g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)  [N]"""
    r = v / vs
    return Fc + (Fs - Fc) * math.exp(-r * r)


def bristle_rate(v, z, g, sigma0):
    """dz/dt = v - sigma0 |v| z / g  [m/s]"""
    return v - sigma0 * abs(v) * z / g


def friction_force(z, zdot, v, sigma0, sigma1, sigma2):
    """F = sigma0 z + sigma1 dz/dt + sigma2 v  [N]"""
    return sigma0 * z + sigma1 * zdot + sigma2 * v


def sigma1_of_v(v, sigma1, sigma1_vd):
    """Damping coefficient: constant by default; sigma1 exp(-(v/vd)^2) when vd > 0.

    The velocity-dependent form is the option discussed by Astrom & Canudas de Wit (2008) to keep
    the model dissipative at high speed; it is off (vd = 0) unless asked for.
    """
    if sigma1_vd > 0.0:
        r = v / sigma1_vd
        return sigma1 * math.exp(-r * r)
    return sigma1


def steady_state_friction(v, Fc, Fs, vs, sigma2):
    """F_ss(v) = g(v) sgn(v) + sigma2 v  [N], for one direction's parameters."""
    if v == 0.0:
        return 0.0
    return math.copysign(stribeck(v, Fc, Fs, vs), v) + sigma2 * v
