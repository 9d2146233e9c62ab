"""The plant's exponential Rosenbrock integrator exprb43 (``integrator = 1``; with 2, for stiff segments only).

The derivation, its error control and its accuracy are in docs/plant.md ("Integrator").  In short: with y = (x, w),
w = (v, z), the right-hand side f is linearized at the start of each substep, y' = f(y_n) + J (y - y_n) + r, and
the linear part is propagated exactly by the phi functions of hJ.  The x row of J is (0, 1, 0), so J is taken
block triangular, J~ = [[0, e_v], [0, B]] with B the 2x2 (v, z) block; the x column of J (the friction level's
ripple) and the time derivative (its drift) go into q, the remainder's rate at t_n, so that r(t_n) = r'(t_n) = 0.
Then the three stages of Hochbruck and Ostermann's exprb43 (Acta Numerica 19, 2010, 209-286) give order 4, with
an embedded solution of order 3 for the step-size control:

    U2    = y + (h/2) phi1(hJ~/2) f + (h/2)^2 phi2(hJ~/2) q
    U3    = y + h phi1(hJ~) (f + D2) + h^2 phi2(hJ~) q,      Di = f(t + c_i h, Ui) - f - J~ (Ui - y) - c_i h q
    y_new = y + h phi1(hJ~) f + h^2 phi2(hJ~) q + h (phi3 (16 D2 - 2 D3) + phi4 (12 D3 - 48 D2))(hJ~)

(the last term is the remainder r(s) = al (s/h)^2 + be (s/h)^3 through D2 and D3, integrated exactly; the
embedded solution drops the phi4 part, so the error estimate is 6 h phi4(hJ~) be).  phi_k(hJ~) (p_x, p_w) =
(p_x / k! + h [phi_(k+1)(hB) p_w]_v, phi_k(hB) p_w), and a function of the 2x2 matrix A = hB = mu I + N (N
traceless, N^2 = dd I) is c I + s N with c, s from the eigenvalues mu +- sqrt(dd) (``_phis``).  The stuck
mode (linear up to sigma0 |v| z / g) and the bristle relaxation while sliding are propagated exactly whatever the
substep, so the substep is set by the nonlinearity alone.  The same formulas at theta h (``dense``) are the
step's continuous extension, on which velocity reversals and stops are located, as on the Dormand-Prince pair's.
"""

import cmath
import math
from math import nan

from . import inline
from .dopri import _GROW_MAX, _LOOSE_MAX, _PHI_TIGHT, _SAFETY, _SHRINK_MIN, root

# phi_5's Taylor coefficients 1/(j + 5)!, highest first, truncated for |lambda| below 1/4, 1/2, 1 where the next
# term is below 1e-14 of phi_5 (|lambda|^9 / 14!, |lambda|^11 / 16!, |lambda|^14 / 19!)
_P5 = tuple(tuple(1.0 / math.factorial(j + 5) for j in range(n))[::-1] for n in (9, 11, 14))
# an event's time to 1e-10 of the substep (2.5e-13 s of a 2.5 ms substep: v = 0 is then set with an error
# below 1e-12 m/s at the stage's accelerations, four orders under the v tolerance)
_TH_TOL = 1e-10
_CONFLUENT = 5e-4
# a substep turns a ringing mode by at most this phase, so that v cannot change sign twice within it unseen
_NU_MAX = 0.5 * math.pi
# integrator = 2 (auto) takes exprb43 for a segment when sigma0 |v| dt / Fc > STIFF: the bristle rate times the
# time left in the communication step; above 3.3 the explicit pair is held by its stability bound
STIFF = 8.0  # |sqrt(dd)| below this (times max(1, |mu|)): eigenvalues nearly equal, see _phis


def _phi(lam):
    """(phi_0, .., phi_5)(lam) for a real or complex scalar: the series below |lam| = 1 (phi_5, then the stable
    recurrence phi_k = lam phi_(k+1) + 1/k!), else from exp(lam) by phi_(k+1) = (phi_k - 1/k!) / lam."""
    a = abs(lam)
    if a < 1.0:
        p5 = 0.0
        for c in _P5[0] if a < 0.25 else _P5[1] if a < 0.5 else _P5[2]:
            p5 = p5 * lam + c
        p4 = lam * p5 + 1.0 / 24.0
        p3 = lam * p4 + 1.0 / 6.0
        p2 = lam * p3 + 0.5
        p1 = lam * p2 + 1.0
        return lam * p1 + 1.0, p1, p2, p3, p4, p5
    e = cmath.exp(lam) if isinstance(lam, complex) else math.exp(lam)
    p1 = (e - 1.0) / lam
    p2 = (p1 - 1.0) / lam
    p3 = (p2 - 0.5) / lam
    p4 = (p3 - 1.0 / 6.0) / lam
    return e, p1, p2, p3, p4, (p4 - 1.0 / 24.0) / lam


def _cs(mu, dd):
    """(c_0..c_5, s_0..s_5) of phi_k(mu I + N) = c_k I + s_k N, N^2 = dd I, from the eigenvalues mu +- sqrt(dd)."""
    if dd < 0.0:  # complex pair mu +- i nu: F(mu - i nu) is the conjugate of F(mu + i nu)
        nu = math.sqrt(-dd)
        f0, f1, f2, f3, f4, f5 = _phi(complex(mu, nu))
        return (f0.real, f1.real, f2.real, f3.real, f4.real, f5.real,
                f0.imag / nu, f1.imag / nu, f2.imag / nu, f3.imag / nu, f4.imag / nu, f5.imag / nu)
    de = math.sqrt(dd)
    a0, a1, a2, a3, a4, a5 = _phi(mu + de)
    b0, b1, b2, b3, b4, b5 = _phi(mu - de)
    w = 0.5 / de
    return (0.5 * (a0 + b0), 0.5 * (a1 + b1), 0.5 * (a2 + b2), 0.5 * (a3 + b3), 0.5 * (a4 + b4), 0.5 * (a5 + b5),
            w * (a0 - b0), w * (a1 - b1), w * (a2 - b2), w * (a3 - b3), w * (a4 - b4), w * (a5 - b5))


def _phis(mu, dd):
    """``_cs`` without its cancellation at nearly equal eigenvalues: c, s are analytic in dd, so for |dd| < e^2
    they are interpolated linearly in dd between dd = e^2 and dd = -e^2 (error ~ e^4 times their scale)."""
    e = _CONFLUENT * (abs(mu) if abs(mu) > 1.0 else 1.0)
    e2 = e * e
    if abs(dd) >= e2:
        return _cs(mu, dd)
    r, i = _cs(mu, e2), _cs(mu, -e2)
    w = dd / e2
    return tuple(0.5 * (a + b) + 0.5 * (a - b) * w for a, b in zip(r, i))


def stiff(self, t_end):
    """Whether the segment from the model's state to t_end is stiff for the explicit pair (``STIFF``)."""
    Fc = self.p["Fc_pos"] if self.v >= 0.0 else self.p["Fc_neg"]
    return abs(self.v) * self.p["sigma0"] * (t_end - self.t) > STIFF * Fc


def f_and_jacobian(consts, t, x, v, z):
    """(fv, fz, bvv, bvz, bzv, bzz, qv, qz) at (t, x, v, z): dv/dt, dz/dt (model._fast_rhs's equations with the
    constants ``consts`` of ``_rhs_constants``), their Jacobian block B = [[bvv, bvz], [bzv, bzz]] in (v, z),
    and q = (d/dx of (dv/dt, dz/dt)) v + d/dt of them (the friction level's ripple and drift)."""
    (Fc, dF, inv_vs, rip, kr, drift, s0d, inv_vd, czd, su, vlim, c0, cv, cz, c0_free, cv_free) = consts
    r = v * inv_vs
    E = math.exp(-r * r)
    g0 = Fc + dF * E
    Lx = 1.0 + rip * math.sin(kr * x)
    Lt = 1.0 + drift * t
    g = g0 * Lx * Lt
    P = s0d * v * z / g  # sigma0 |v| z / g with |v| = d v
    fz = v - P
    bzv = 1.0 - (s0d * z / g + P * 2.0 * dF * E * r * inv_vs / g0)  # 1 - dP/dv, dP/dv = P (1/v - g_v/g)
    bzz = -s0d * v / g
    qz = P * (rip * kr * math.cos(kr * x) / Lx * v + drift / Lt)  # P (g_x v + g_t) / g
    if inv_vd:  # sigma1 exp(-(v/vd)^2)
        qd = v * inv_vd
        cs = czd * math.exp(-qd * qd)
        damp_v = cs * (bzv - 2.0 * qd * inv_vd * fz)
    else:
        cs = czd
        damp_v = cs * bzv
    if su * v < vlim:
        fv = c0 - cv * v - cz * z - cs * fz
        bvv = -cv - damp_v
    else:
        fv = c0_free - cv_free * v - cz * z - cs * fz
        bvv = -cv_free - damp_v
    return fv, fz, bvv, -cz - cs * bzz, bzv, bzz, -cs * qz, qz


# exprb43's loop (``integrate``), generated at import as inline.py generates the Dormand-Prince loop: its stages'
# right-hand sides (RHS lines) are inline.RHS_BODY, its set-up and its substep's test inline.SETUP and ACCEPT.
LOOP = """\
def integrate(self, t_end):
    SETUP
    consts = self._rhs_constants(d)
    (Fc, dF, inv_vs, rip, kr, drift, s0d, inv_vd, czd, su, vlim, c0, cv, cz, c0_free, cv_free) = consts
    exp, sin = math.exp, math.sin
    h = self.h_next if self.h_next > 0.0 else t_end - t
    fresh = False  # f and J at (t, x, v, z) not yet evaluated

    while True:
        if not fresh:
            fv, fz, bvv, bvz, bzv, bzz, qv, qz = f_and_jacobian(consts, t, x, v, z)
            self.n_evaluations += 1
            fresh = True
            disc = 0.25 * (bvv - bzz) ** 2 + bvz * bzv  # < 0: B's eigenvalues are complex, the mode rings
            h_ring = _NU_MAX / math.sqrt(-disc) if disc < 0.0 else math.inf
        hh = t_end - t
        last = h * 1.01 >= hh and hh <= h_ring
        if not last:
            hh = h if h < h_ring else h_ring
        h2 = hh * hh
        mu = 0.5 * hh * (bvv + bzz)  # A = hh B = mu I + N, N = [[n11, n12], [n21, -n11]], N^2 = dd I
        n11 = 0.5 * hh * (bvv - bzz)
        n12 = hh * bvz
        n21 = hh * bzv
        dd = n11 * n11 + n12 * n21
        nfv = n11 * fv + n12 * fz
        nfz = n21 * fv - n11 * fz
        nqv = n11 * qv + n12 * qz
        nqz = n21 * qv - n11 * qz
        # stage 2 at t + hh/2: phi_k(A/2) = c I + s N/2
        c0_, c1, c2, c3, c4, c5, s0_, s1, s2, s3, s4, s5 = _phis(0.5 * mu, 0.25 * dd)
        a = 0.5 * hh
        dv2 = a * (c1 * fv + s1 * 0.5 * nfv) + a * a * (c2 * qv + s2 * 0.5 * nqv)
        dz2 = a * (c1 * fz + s1 * 0.5 * nfz) + a * a * (c2 * qz + s2 * 0.5 * nqz)
        x2 = x + a * v + a * a * (c2 * fv + s2 * 0.5 * nfv) + a * a * a * (c3 * qv + s3 * 0.5 * nqv)
        # f at U2: f2v, f2z (inline.RHS_BODY, the body of model._fast_rhs; so f3v, f3z at U3 below)
        RHS(f2; t + a, x2, v + dv2, z + dz2)
        D2v = f2v - fv - (bvv * dv2 + bvz * dz2) - a * qv
        D2z = f2z - fz - (bzv * dv2 + bzz * dz2) - a * qz
        n2v = n11 * D2v + n12 * D2z
        n2z = n21 * D2v - n11 * D2z
        # stage 3 at t + hh: U3 = y + hh phi1 (f + D2) + hh^2 phi2 q
        c0_, c1, c2, c3, c4, c5, s0_, s1, s2, s3, s4, s5 = _phis(mu, dd)
        pv = c1 * fv + s1 * nfv  # [phi1(A) f]
        pz = c1 * fz + s1 * nfz
        p2v = c2 * qv + s2 * nqv  # [phi2(A) q]
        p2z = c2 * qz + s2 * nqz
        xb = x + hh * v + h2 * (c2 * fv + s2 * nfv) + h2 * hh * (c3 * qv + s3 * nqv)  # x of y + hh phi1 f + ...
        dv3 = hh * (pv + c1 * D2v + s1 * n2v) + h2 * p2v
        dz3 = hh * (pz + c1 * D2z + s1 * n2z) + h2 * p2z
        RHS(f3; t + hh, xb + h2 * (c2 * D2v + s2 * n2v), v + dv3, z + dz3)
        self.n_evaluations += 2
        D3v = f3v - fv - (bvv * dv3 + bvz * dz3) - hh * qv
        D3z = f3z - fz - (bzv * dv3 + bzz * dz3) - hh * qz
        # the remainder r(s) = al (s/hh)^2 + be (s/hh)^3 through D2, D3; y_new = ... + hh (2 phi3 al + 6 phi4 be)
        alv, alz = 8.0 * D2v - D3v, 8.0 * D2z - D3z
        bev, bez = 2.0 * (D3v - 4.0 * D2v), 2.0 * (D3z - 4.0 * D2z)
        nav, naz = n11 * alv + n12 * alz, n21 * alv - n11 * alz
        nbv, nbz = n11 * bev + n12 * bez, n21 * bev - n11 * bez
        # the embedded 3rd-order solution drops the phi4 term: the error estimate is 6 hh phi4(hh J~) (0, be)
        ev = 6.0 * hh * (c4 * bev + s4 * nbv)
        ez = 6.0 * hh * (c4 * bez + s4 * nbz)
        ex = 6.0 * h2 * (c5 * bev + s5 * nbv)
        vn = v + hh * pv + h2 * p2v + 2.0 * hh * (c3 * alv + s3 * nav) + ev
        zn = z + hh * pz + h2 * p2z + 2.0 * hh * (c3 * alz + s3 * naz) + ez
        xn = xb + 2.0 * h2 * (c4 * alv + s4 * nav) + ex
        ACCEPT
        reversal = d * vn < 0.0
        if reversal or xn > x_max or xn < x_min:
            step = (t, x, v, z, hh, mu, dd, fv, fz, nfv, nfz, qv, qz, nqv, nqz, alv, alz, nav, naz, bev, bez, nbv, nbz)
            if _land(self, step, xn, vn, d if reversal else 0):
                return
        t += hh
        x, v, z = xn, vn, zn
        fresh = False
        h = hh * (min(_GROW_MAX, _SAFETY * err ** -0.25) if err > 1e-12 else _GROW_MAX)
        self.h_next = h
        if last:
            break
    self.t, self.x, self.v, self.z = t, x, v, z
"""
integrate = inline.compile_loop(globals(), loop=LOOP, name="pztstage_model.exprb: integrate")
integrate.__doc__ = """Integrate until t_end, or until v changes sign or the stage reaches a stop: exprb43 in the place of
    ``PZTStageModel._integrate``, with its direction segments, events, error weights and budget."""


def dense(step, th):
    """(x, v, z, dv/dtheta) at t + th hh on the continuous extension of an exprb43 substep ``step`` (the tuple
    ``integrate`` makes): y + a phi1 f + a^2 phi2 q + 2 th^3 hh phi3 al + 6 th^4 hh phi4 be, a = th hh, with the
    phi_k of th hh J~ (N scaled by th): the remainder's quadratic-cubic model integrated up to th hh."""
    t, x, v, z, hh, mu, dd, fv, fz, nfv, nfz, qv, qz, nqv, nqz, alv, alz, nav, naz, bev, bez, nbv, nbz = step
    c0, c1, c2, c3, c4, c5, s0, s1, s2, s3, s4, s5 = _phis(th * mu, th * th * dd)
    a = th * hh
    t3 = th * th * th
    b3, b4 = 2.0 * t3 * hh, 6.0 * t3 * th * hh
    xt = (x + a * v + a * a * (c2 * fv + s2 * th * nfv) + a * a * a * (c3 * qv + s3 * th * nqv)
          + a * (b3 * (c4 * alv + s4 * th * nav) + b4 * (c5 * bev + s5 * th * nbv)))
    vt = (v + a * (c1 * fv + s1 * th * nfv) + a * a * (c2 * qv + s2 * th * nqv)
          + b3 * (c3 * alv + s3 * th * nav) + b4 * (c4 * bev + s4 * th * nbv))
    zt = (z + a * (c1 * fz + s1 * th * nfz) + a * a * (c2 * qz + s2 * th * nqz)
          + b3 * (c3 * alz + s3 * th * naz) + b4 * (c4 * bez + s4 * th * nbz))
    dv = (hh * (c0 * fv + s0 * th * nfv) + hh * a * (c1 * qv + s1 * th * nqv)
          + 2.0 * hh * th * th * (c2 * alv + s2 * th * nav) + 6.0 * hh * t3 * (c3 * bev + s3 * th * nbv))
    return xt, vt, zt, dv


def _land(self, step, xn, vn, d):
    """Cut an accepted step at its first event (a reversal out of direction d, d = 0: none; a stop) on the
    step's continuous extension; store the state there with v = 0.  False when there is none in the step."""
    t, x, v, z, hh = step[:5]
    fv = step[7]

    def at(th):
        return dense(step, th)

    th, side = 2.0, 0
    if d:
        if v != 0.0:
            th = root(v, vn, lambda s: at(s)[1::2], _TH_TOL)
        elif fv * d > 0.0:  # leaving v = 0 and coming back: the root of v(th) / th, hh fv at th = 0
            def ratio(s):
                _, vt, _, dv = at(s)
                return vt / s, (dv * s - vt) / (s * s)
            th = root(hh * fv, vn, ratio, _TH_TOL)
    for limit, s in ((self.p["x_max"], 1), (self.p["x_min"], -1)):
        if (xn - limit) * s > 0.0 and (x - limit) * s <= 0.0:
            th_stop = root(x - limit, xn - limit, lambda q: (at(q)[0] - limit, hh * at(q)[1]), _TH_TOL)
            if th_stop < th:
                th, side = th_stop, s
    if th > 1.0:
        return False
    xt, _, zt, _ = at(th)
    self.t = t + th * hh
    self.z = zt
    self.v = 0.0
    if side:
        self._hit_stop(side)
    else:
        self.x = xt
    return True
