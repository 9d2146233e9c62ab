"""The Dormand-Prince 5(4) pair of the plant's integrator (model.py): its tableau, its 4th-order continuous
extension (dense output) and the root finder that locates an event on it; the step-size control's constants.
"""

# Dormand-Prince 5(4) tableau (Hairer, Norsett & Wanner, Solving ODEs I, Table II.5.2)
_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# error weights: b - b_hat (the 7th stage is the FSAL evaluation at the new point)
_E1, _E3, _E4, _E5, _E6, _E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
# Continuous extension of order 4 (the coefficients of scipy's RK45 / Hairer's DOPRI5):
#   y(t + th h) = y + h th (c1 + th (c2 + th (c3 + th c4))),  c1 = k1,  c_j = sum_i D_j[i] k_i
# over the stages k_i, i = 1, 3, 4, 5, 6, 7 (k2 has weight 0).
_D2 = (-8048581381 / 2820520608, 131558114200 / 32700410799, -1754552775 / 470086768,
       127303824393 / 49829197408, -282668133 / 205662961, 40617522 / 29380423)
_D3 = (8663915743 / 2820520608, -68118460800 / 10900136933, 14199869525 / 1410260304,
       -318862633887 / 49829197408, 2019193451 / 616988883, -110615467 / 29380423)
_D4 = (-12715105075 / 11282082432, 87487479700 / 32700410799, -10690763975 / 1880347072,
       701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423)

# Step-size control (Hairer's DOPRI5 defaults): safety factor, bounds of the change per step
_SAFETY, _SHRINK_MIN, _GROW_MAX = 0.9, 0.2, 5.0
# The z tolerance is loosened by up to _LOOSE_MAX at zero bristle load, linearly to 1 at _PHI_TIGHT
_PHI_TIGHT, _LOOSE_MAX = 0.6, 31.0


def _dense(k1, k3, k4, k5, k6, k7):
    """Coefficients (c1, c2, c3, c4) of the continuous extension of one component."""
    k = (k1, k3, k4, k5, k6, k7)
    return (k1,
            sum(c * ki for c, ki in zip(_D2, k)),
            sum(c * ki for c, ki in zip(_D3, k)),
            sum(c * ki for c, ki in zip(_D4, k)))


def _interp(y, h, c, th):
    """y(t + th h) from the continuous extension ``c`` of a step of length h that started at y."""
    c1, c2, c3, c4 = c
    return y + h * th * (c1 + th * (c2 + th * (c3 + th * c4)))


def root(f0, f1, value_slope, tol=1e-14):
    """The th in [0, 1] where value(th) = 0, given a sign change f0 = value(0), f1 = value(1);
    ``value_slope(th)`` gives (value, d value / d th).  Newton's iteration safeguarded by bisection (the bracket
    always holds the root), to within ``tol`` of the step (exprb.py's continuous extension uses 1e-10)."""
    lo, hi = 0.0, 1.0
    th = f0 / (f0 - f1)  # the secant guess
    for _ in range(40):
        f, df = value_slope(th)
        if f == 0.0:
            return th
        if (f > 0.0) == (f0 > 0.0):
            lo = th
        else:
            hi = th
        nxt = th - f / df if df != 0.0 else -1.0
        if not lo < nxt < hi:
            nxt = 0.5 * (lo + hi)
        if abs(nxt - th) <= tol:
            return nxt
        th = nxt
    return th


def first_event(x, v, hh, cx, cv, d, x_min, x_max):
    """(th, side) of the first event within a step of length hh from (x, v) with continuous extensions cx, cv:
    a velocity reversal out of direction d (d = 0: none looked for; side 0) or reaching x_max (side +1) or
    x_min (side -1); th = 2.0 when there is none in [0, 1]."""
    th = 2.0  # no event
    if d:
        if v != 0.0:
            vn = _interp(v, hh, cv, 1.0)
            if vn * d < 0.0:
                th = root(v, vn, lambda s: (_interp(v, hh, cv, s),
                                            hh * (cv[0] + s * (2 * cv[1] + s * (3 * cv[2] + s * 4 * cv[3])))))
        else:
            # leaving v = 0 and coming back within the step: the root of v(th)/th
            c1, c2, c3, c4 = cv
            p0, p1 = c1, c1 + c2 + c3 + c4
            if p0 * d > 0.0 and p1 * d < 0.0:
                th = root(p0, p1, lambda s: (c1 + s * (c2 + s * (c3 + s * c4)), c2 + s * (2 * c3 + s * 3 * c4)))
    side = 0
    for limit, s in ((x_max, 1), (x_min, -1)):
        xn = _interp(x, hh, cx, 1.0)
        if (xn - limit) * s > 0.0 and (x - limit) * s <= 0.0:
            th_stop = root(x - limit, xn - limit, lambda q: (_interp(x, hh, cx, q) - limit,
                                                             hh * (cx[0] + q * (2 * cx[1] + q * (3 * cx[2] + q * 4 * cx[3])))))
            if th_stop < th:
                th, side = th_stop, s
    return th, side
