"""The move table's convergence bound: the highest cutoff f_q of Q with |Q (1 - gamma T)| < 1 at every frequency.

    python -m experiments.move_table_bound

Per loop, gain gamma and lead (T e^(j w lead) in place of T), up to Nyquist.  Quoted in docs/controllers.md
(4.11, "The move table").

T(jw) = C P / (1 + C P), from the residual force to the law's feedback force k0 e + k1 de_d: P = ZOH / (M s^2 +
c s) (the slide and the driver's damping), C = k0 + k1 s / (1 + s / (2 pi f_vd)) (the damping term's 150 Hz
estimate); Q = the table's low-pass, first order at f_q, forward and backward twice, |Q| = |H(e^(jwh))|^4.
The loops are those of docs/controllers.md 4.3 (x: M 0.1425 kg, c 10.0 N s/m; y: 0.40, 16.2), and each with the
controller's damping alone (c = k1 = 4 N s/m), the margin case.
"""

from __future__ import annotations

import argparse

import numpy as np

H, K0, K1, F_VD = 0.0025, 8000.0, 4.0, 150.0
LOOPS = (("x", 0.1425, 10.0), ("y", 0.40, 16.2), ("x, c = k1", 0.1425, 4.0), ("y, c = k1", 0.40, 4.0))
W = np.linspace(1e-3, np.pi / H, 4000)


def complementary(M, c):
    s = 1j * W
    zoh = (1 - np.exp(-s * H)) / (s * H)
    P = zoh / (M * s ** 2 + c * s)
    C = K0 + K1 * s / (1 + s / (2 * np.pi * F_VD))
    return C * P / (1 + C * P)


def q_gain(f_q, passes=2):
    a = 1 - np.exp(-2 * np.pi * f_q * H)
    return np.abs(a / (1 - (1 - a) * np.exp(-1j * W * H))) ** (2 * passes)


def bound(T, gamma, lead):
    """The highest f_q (0.5 Hz grid) with max |Q (1 - gamma T e^(j w lead h))| < 1."""
    A = np.abs(1 - gamma * T * np.exp(1j * W * H * lead))
    ok = [f for f in np.arange(0.5, 100.0, 0.5) if np.max(q_gain(f) * A) < 1.0]
    return max(ok, default=0.0)


def main(argv=None) -> int:
    argparse.ArgumentParser(prog="python -m experiments.move_table_bound",
                            description=__doc__.splitlines()[0]).parse_args(argv)
    print("loop          phase of T at 5/10/15/20 Hz [deg] | f_q bound [Hz] for gamma 0.25/0.5/1 at lead 0..3 samples")
    for name, M, c in LOOPS:
        T = complementary(M, c)
        ph = [np.angle(T[np.argmin(abs(W - 2 * np.pi * f))], deg=True) for f in (5, 10, 15, 20)]
        cells = ["/".join(f"{bound(T, g, lead):g}" for lead in range(4)) for g in (0.25, 0.5, 1.0)]
        print(f"{name:12s} " + " ".join(f"{p:6.1f}" for p in ph) + " | " + "  ".join(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
