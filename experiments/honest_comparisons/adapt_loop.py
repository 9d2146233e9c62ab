"""The sampled loop with the adaptation, linearised: how fast may f_hat learn?  And the damping term's estimate.

    python -m experiments.honest_comparisons loop            # the learning rate lambda against the mode's damping
    python -m experiments.honest_comparisons loop --fvd      # f_vd, both laws, both axes (no adaptation)
    python -m experiments.honest_comparisons loop --noise    # the alpha-beta filter's velocity noise

experiments/loop_damping.py's linear model of the position loop (mass M, the plant's viscous slope c under
zero-order hold, the master's feedthrough order, the alpha-beta filters of pztctl.velocity) with the FAT's
adaptation added.  With Z constant over a move (basis 2: Z = [1, c_d d]) the update acts on f_hat = W'Z as
one integrator:
    f_hat_k+1 = f_hat_k - h Qf_inv |Z|^2 s_k,   s_k = (Kc Q11 / (2 k0)) (e_k + (m / k1) de_k)
    de_k      = the shared 20 Hz filter's velocity of e (de_filtered = 1)
    u_k       = m a_ref + F_hat - f_hat_k + k0 e_k + k1 de_d,k   (de_d from the damping term's f_vd filter)
Quasi-statically (e = (f_hat - f) / k0) that is f_hat' = -lambda (f_hat - f) with the learning rate
    lambda = Qf_inv |Z|^2 Kc Q11 / (2 k0^2)     [1/s]
by which the table is indexed.  For each lambda: the damping ratio and frequency of the loop mode, the slowest
real pole (the learning pole, about -lambda) and the largest |z| (< 1: stable).  The plant's friction enters
only as its viscous slope c (the Coulomb level is what f_hat and F_hat cancel).
"""

from __future__ import annotations

import math

import numpy as np

from fmu_common import paper
from pztctl.velocity import VelocityFilter
from pztstage_model.presets import PRESETS

from experiments.loop_damping import mode, plant_zoh

LAMBDAS = (0.0, 1.17, 2.34, 4.7, 9.4, 18.8)


def closed_loop(M, c, k0, k1, m, K_I, f_v, f_vd, h):
    """Transition matrix over one step; state [x, v, xp, vp, xpd, vpd, f_hat] (x = -e, reference at rest)."""
    Ad, Bd = plant_zoh(M, c, h)
    n = 7
    a1, b1 = VelocityFilter(f_v).gains(h)
    a2, b2 = VelocityFilter(f_vd).gains(h)
    eye = np.eye(n)
    x = eye[0]
    xc1, vc1 = a1 * x + (1 - a1) * eye[2], b1 * x - b1 * eye[2] + eye[3]
    xc2, vc2 = a2 * x + (1 - a2) * eye[4], b2 * x - b2 * eye[4] + eye[5]
    fh = eye[6]
    tau = m / k1
    u = -k0 * x - k1 * vc2 - fh  # e = -x, de = -v_hat: u = k0 e + k1 de - f_hat
    T = np.zeros((n, n))
    T[:2, :2] = Ad
    T[:2, :] += Bd @ u[None, :]
    T[2, :], T[3, :] = xc1 + h * vc1, vc1
    T[4, :], T[5, :] = xc2 + h * vc2, vc2
    # f_hat' = -Qf |Z|^2 s, s = (Q11 / 2 k0)(e + tau de) = -(Q11 / 2 k0)(x + tau v_hat): f_hat grows with x
    T[6, :] = fh + h * K_I * (x + tau * vc1)
    return T


def poles(M, c, lam, f_vd=150.0, f_v=20.0):
    """(damping ratio, frequency [Hz] of the loop mode, the slowest real pole [1/s], max |z|) at the rate lam."""
    k0, k1, m, h = paper.FAT_TABLE1["k0"], paper.FAT_TABLE1["k1"], paper.FAT_TABLE1["m"], 1.0 / paper.SAMPLE_RATE
    K_I = lam * k0  # Qf |Z|^2 Q11 / (2 k0) = lam k0
    z = np.linalg.eigvals(closed_loop(M, c, k0, k1, m, K_I, f_v, f_vd, h)).astype(complex)
    s = np.log(z) / h
    osc = [q for q in s if q.imag > 1.0]
    i = max(osc, key=lambda q: q.imag)
    real = [q.real for q in s if abs(q.imag) < 1e-6 and q.real > -200.0]
    return -i.real / abs(i), i.imag / (2 * math.pi), max(real) if real else float("nan"), max(abs(z))


def learning_rate(Qf_inv, c_d=3.0, Q11=1.5e6, k0=paper.FAT_TABLE1["k0"], Kc=1.0):
    """lambda = Qf_inv (1 + c_d^2) Kc Q11 / (2 k0^2) of the direction basis while moving [1/s]."""
    return Qf_inv * (1.0 + c_d * c_d) * Kc * Q11 / (2.0 * k0 * k0)


def plants():
    x, y = PRESETS["x"], PRESETS["y"]
    return {"x (M 0.1425, c 10.0)": (x["M"], x["sigma2_pos"] + x["Kfv"] + x["Kf"] * 0.6 / x["v_max"]),
            "y (M 0.40, c 16.2)": (y["M"], y["sigma2_pos"] + y["Kfv"] + y["Kf"] * 1.9 / y["v_max"])}


def rate_table(f_vd=150.0) -> str:
    lines = [f"damping term's estimate f_vd = {f_vd:g} Hz; the update law's de: the 20 Hz filter (de_filtered = 1); "
             f"lambda = {learning_rate(20.0):.2f} /s at the default Qf_inv = 20",
             "plant | " + " | ".join(f"lambda {q:g}/s" for q in LAMBDAS)]
    for name, (M, c) in plants().items():
        cells = []
        for q in LAMBDAS:
            zeta, hz, real, rho = poles(M, c, q, f_vd)
            cells.append(f"zeta {zeta:+.3f} ({hz:.0f} Hz), learn {real:.1f}, |z| {rho:.3f}")
        lines.append(f"{name} | " + " | ".join(cells))
    return "\n".join(lines)


def fvd_table() -> str:
    """experiments/loop_damping.py's mode for each law's own gains (PID Kp 1e4 V/m, KD 7; FAT k0 8e3, k1 4)."""
    x = PRESETS["x"]
    fs = (20.0, 75.0, 150.0, 300.0, 1000.0)
    cases = {"x (M 0.1425, c 9.97)": (x["M"], x["sigma2_pos"] + x["Kfv"] + x["Kf"] * 0.6 / x["v_max"]),
             "y (M 0.40, c 17.1)": (PRESETS["y"]["M"], 17.1)}
    lines = ["damping ratio of the loop mode against the damping term's estimate f_vd [Hz] (no adaptation)",
             "plant, law | " + " | ".join(f"{f:g}" for f in fs)]
    for name, (M, c) in cases.items():
        for law, k0, kd in (("PID", paper.PID_GAINS["Kp"], paper.PID_GAINS["KD"]),
                            ("FAT", paper.FAT_TABLE1["k0"], paper.FAT_TABLE1["k1"])):
            cells = [f"{mode(M, c, k0, kd, f, 1.0 / paper.SAMPLE_RATE)[0]:+.3f}" for f in fs]
            lines.append(f"{name}, {law} | " + " | ".join(cells))
    return "\n".join(lines)


def noise_table() -> str:
    """sigma_v / sigma of the alpha-beta filter for white position noise (closed form), and at 0.1 um rms."""
    h = 1.0 / paper.SAMPLE_RATE
    lines = ["f [Hz] | sigma_v / sigma [1/s] | sigma_v at 0.1 um rms [mm/s] | KD sigma_v [mN] | k1 sigma_v [mN]"]
    for f in (20.0, 75.0, 150.0, 300.0):
        a, b = VelocityFilter(f).gains(h)
        bb = b * h
        g = math.sqrt(2 * bb * bb / (a * (4 - 2 * a - bb))) / h
        sv = g * 1e-7
        lines.append(f"{f:g} | {g:.1f} | {sv * 1e3:.4f} | {paper.PID_GAINS['KD'] * sv * 1e3:.3f} | "
                     f"{paper.FAT_TABLE1['k1'] * sv * 1e3:.3f}")
    return "\n".join(lines)
