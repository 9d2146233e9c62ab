"""Velocity estimate from the quantized encoder: a critically damped alpha-beta tracking filter.

The encoder reads 0.1 um steps; at 400 Hz a plain backward difference moves in steps of 0.04 mm/s,
which is of the order of the Stribeck velocities (0.10 / 0.18 mm/s) and of the Karnopp window.  The
filter is the kinematic (constant-velocity) observer of the position, in its exact discrete form:

    predict over [t_k, t_k + h]:  x- = x + h v,          v- = v
    correct with the sample y_k:  r  = y_k - x-,         x = x- + alpha r,   v = v- + (beta / h) r
    alpha = 1 - p^2,  beta = (1 - p)^2,  p = exp(-2 pi f_v h)

which puts both poles of the estimation error at z = p (a double real pole: no overshoot), i.e. a
continuous-time bandwidth of f_v.  It is of type 2: a constant velocity is estimated without
error; a constant acceleration a is followed with constant lags, 14.8 ms times a in velocity and 1.38 um at
0.03 m/s2 in position at f_v = 20 Hz, h = 2.5 ms (docs/controllers.md; tests/test_controllers.py checks the
velocity lag).  The gains
follow the actual step h, so a master that changes the communication step still gets a filter of
bandwidth f_v.  ``estimate(y)`` gives the corrected (x, v) at the sample without committing it;
``advance(h)`` commits the last sample and predicts to t_k + h.  See docs/controllers.md for the choice
of f_v (quantization noise against lag).

The velocity estimates of a law (common.py) are parts: the shared estimate v_hat (bandwidth f_v), always;
the damping term's (k1 de, KD de) own estimate of bandwidth f_vd (``OwnDamping``, f_vd > 0) or the shared one
(``SharedDamping``, f_vd = 0: docs/controllers.md says what a faster one does to both laws).  Every part
reads its filter through ``read``: ``VelocityFilter.estimate`` for a sample, ``VelocityFilter.estimate_held``
for the one-step predictor's sample at a predicted position (delay.py).
"""

import math

from .base import Choice, NoState, positive

TWO_PI = 2.0 * math.pi


class VelocityFilter:
    STATE = ("x_pred", "v_pred", "h_last", "started", "x_corr", "v_corr", "pending")

    def __init__(self, f_v):
        self.f_v = float(f_v)
        self._gains_h, self._gains = None, (0.0, 0.0)  # gains() of the last step length asked
        self.reset()

    def reset(self):
        self.x_pred = 0.0  # predicted position at the coming sample  [m]
        self.v_pred = 0.0  # predicted velocity at the coming sample  [m/s]
        self.h_last = 0.0  # length of the step that led to the coming sample  [s]
        self.started = False  # no sample seen yet
        self.x_corr = 0.0  # corrected estimate at the last estimate() call
        self.v_corr = 0.0
        self.pending = False

    def gains(self, h):
        """(alpha, beta / h) of the filter for a step h (0, 0 before the first step), kept for the last h (the
        same floats: the same expression of the same h)."""
        if h != self._gains_h:
            if h <= 0.0:
                gains = 0.0, 0.0
            else:
                p = math.exp(-TWO_PI * self.f_v * h)
                gains = 1.0 - p * p, (1.0 - p) * (1.0 - p) / h
            self._gains_h, self._gains = h, gains
        return self._gains

    def estimate(self, y):
        """Corrected (x, v) at the sample y, without committing it (may be called repeatedly)."""
        if not self.started:
            x, v = y, 0.0  # the first sample: at rest where the encoder says
        else:
            h = self.h_last
            a, b = self._gains if h == self._gains_h else self.gains(h)
            x_pred = self.x_pred
            r = y - x_pred
            x = x_pred + a * r
            v = self.v_pred + b * r
        self.x_corr, self.v_corr, self.pending = x, v, True
        return x, v

    def estimate_held(self, y):
        """estimate() at a predicted position y with no innovation (the one-step predictor, delay.py): read as if
        the filter had predicted y itself with its velocity held, so v is the last estimate's velocity (a
        predicted velocity through the LuGre observer's bristle damping would feed the force error back with a
        gain above one); the filter's own prediction is left as it was."""
        saved = self.x_pred, self.v_pred
        self.x_pred, self.v_pred = y, self.v_corr
        try:
            return self.estimate(y)
        finally:
            self.x_pred, self.v_pred = saved

    def advance(self, h):
        """Commit the last estimate() and predict over a step h."""
        if not self.pending:
            raise RuntimeError("VelocityFilter.advance: no sample estimated at this step (call estimate first)")
        self.x_pred = self.x_corr + h * self.v_corr
        self.v_pred = self.v_corr
        self.h_last = h
        self.started = True
        self.pending = False

    def get_state(self):
        return {k: getattr(self, k) for k in self.STATE}

    def set_state(self, s):
        for k in self.STATE:
            setattr(self, k, s[k])


class SharedDamping(NoState):
    """f_vd = 0: the damping term's velocity error is the shared one, de = v_ref - v_hat."""

    def error(self, read, x_meas, v_ref, de):
        return de

    def advance(self, h):
        pass


class OwnFilter:
    """A part that reads its own VelocityFilter of bandwidth f: its advance and its state are the filter's
    (the damping term's estimate here, the FAT update law's reference, adaptation.py)."""

    def __init__(self, f):
        self.filter = VelocityFilter(f)

    def advance(self, h):
        self.filter.advance(h)

    def get_state(self):
        return self.filter.get_state()

    def set_state(self, s):
        self.filter.set_state(s)


class OwnDamping(OwnFilter):
    """f_vd > 0: the damping term reads its own estimate of bandwidth f_vd, de_d = v_ref - v_hat(f_vd)."""

    def __init__(self, p):
        super().__init__(p["f_vd"])

    def error(self, read, x_meas, v_ref, de):
        return v_ref - read(self.filter, x_meas)[1]


DAMPING = Choice("f_vd", {False: SharedDamping, True: OwnDamping}, key=positive)
