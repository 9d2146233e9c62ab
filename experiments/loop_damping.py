"""Damping of the sampled position loop's mode (about 37 Hz on x): the linear model of issue #10's analysis.

    python -m experiments.loop_damping            # x preset, the FAT's k1 and the PID's KD
    python -m experiments.loop_damping --c 0      # a plant without viscous friction, driver damping or droop

The loop as the controllers run it, linearised about a constant velocity (friction then acts as the
viscous slope c; its Coulomb level is a constant the feedforward cancels):
  plant        M x'' = u - c x'   under zero-order hold over the step h (exact discretisation),
  estimate     the alpha-beta filter of pztctl.velocity (bandwidth f) reading the position at t_k,
  law          u_k = -k0 x_k - kd v_hat_k  (applied over [t_k, t_k + h]: the master's feedthrough order).
For each bandwidth f of the estimate in the damping term and each damping gain kd it prints the damping
ratio and frequency of the oscillatory closed-loop pole pair (z = exp(s h)).  c defaults to the x preset's
sigma2_pos + Kfv + Kf u / v_max at u = 0.6 V (the drive's droop), about 10 N s/m.  Quoted in
docs/controllers.md ("The damping term's estimate", the y axis's mass and Q11).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from scipy.linalg import expm

from fmu_common import paper
from pztctl.velocity import VelocityFilter
from pztstage_model.presets import PRESETS


def plant_zoh(M, c, h):
    """The slide (mass M, viscous c) over one step of a held force: (Ad, Bd) on the state [x, v]."""
    A = np.array([[0.0, 1.0], [0.0, -c / M]])
    B = np.array([[0.0], [1.0 / M]])
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2:] = A, B
    E = expm(aug * h)
    return E[:2, :2], E[:2, 2:]


def closed_loop(M, c, k0, kd, f, h):
    """The closed-loop transition matrix over one step; state [x, v, x_pred, v_pred]."""
    Ad, Bd = plant_zoh(M, c, h)
    alpha, beta_h = VelocityFilter(f).gains(h)
    x_c = np.array([alpha, 0.0, 1.0 - alpha, 0.0])  # corrected position estimate, as a row on the state
    v_c = np.array([beta_h, 0.0, -beta_h, 1.0])  # corrected velocity estimate
    u = -k0 * np.array([1.0, 0.0, 0.0, 0.0]) - kd * v_c
    T = np.zeros((4, 4))
    T[:2, :2] = Ad
    T[:2, :] += Bd @ u[None, :]
    T[2, :] = x_c + h * v_c  # the filter's prediction to t_k + h
    T[3, :] = v_c
    return T


def mode(M, c, k0, kd, f, h):
    """(damping ratio, frequency [Hz], |z|) of the oscillatory pole pair of the sampled loop."""
    z = np.linalg.eigvals(closed_loop(M, c, k0, kd, f, h)).astype(complex)
    s = np.log(z) / h
    i = int(np.argmax(s.imag))
    return -s[i].real / abs(s[i]), s[i].imag / (2.0 * math.pi), abs(z[i])


def main(argv=None):
    x = PRESETS["x"]
    c_default = x["sigma2_pos"] + x["Kfv"] + x["Kf"] * 0.6 / x["v_max"]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--c", type=float, default=c_default, help="viscous slope of the plant [N s/m]")
    ap.add_argument("--mass", type=float, default=x["M"], help="moving mass [kg]")
    a = ap.parse_args(argv)
    k0, h = paper.FAT_TABLE1["k0"], 1.0 / paper.SAMPLE_RATE
    gains = (0.0, paper.FAT_TABLE1["k1"], paper.PID_GAINS["KD"], 10.0, 20.0)
    print(f"M = {a.mass} kg, c = {a.c:.2f} N s/m, k0 = {k0:g} N/m, h = {h * 1e3:g} ms")
    print("damping ratio of the loop mode; rows: bandwidth f of the damping term's velocity estimate, columns: kd")
    print("f [Hz] | " + " | ".join(f"kd = {g:g} N s/m" for g in gains))
    for f in (10.0, 20.0, 40.0, 80.0, 150.0, 300.0):
        cells = []
        for g in gains:
            zeta, hz, _ = mode(a.mass, a.c, k0, g, f, h)
            cells.append(f"{zeta:+.3f} ({hz:.1f} Hz)")
        print(f"{f:6g} | " + " | ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
