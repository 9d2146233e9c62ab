"""The PZT stage: a moving mass driven by an averaged piezo driver, with LuGre friction.

    M dv/dt = Kf sat(u) (1 - sgn(u) v / v_max)^+ - Kfv v + F_ext - F_friction
    dx/dt   = v
    F_friction: the LuGre model (lugre.py) with per-direction Fc, Fs, vs, sigma2, and a friction level
            L(x, t) = (1 + offset_ripple sin(2 pi x / offset_ripple_period)) (1 + offset_drift_rate t)
            that multiplies g(v) (the dead zone moves with position and drifts with time)
    x_meas  = encoder_resolution * round((x + n_k) / encoder_resolution),   n_k ~ N(0, encoder_noise^2)

``PZTStageModel.step(h)`` integrates over one communication step with u and F_ext held (zero-order
hold, as an FMI master delivers them):

- the parameter ``integrator`` selects the method: 0 an embedded Dormand-Prince 5(4) pair with step-size
  control (local extrapolation, FSAL; dopri.py), 1 the exponential Rosenbrock exprb43 (exprb.py), 2 (the
  default) exprb43 on the segments where the bristle mode is stiff for the explicit pair, 0 elsewhere;
- between two velocity reversals the direction d = sgn(v) is fixed, |v| is written d*v and that
  direction's parameters are used, so the right-hand side is smooth and the pair keeps its order;
- a step over which v changes sign is not repeated: the pair's 4th-order continuous extension
  (dense output, no extra evaluation) locates the reversal, the state there is interpolated with
  v = 0 exactly, and integration restarts in the new direction.  The same dense output lands the
  slide on a hard stop.

Accuracy and cost, measured against an independent Radau reference (docs/plant.md; tests in
tests/test_plant_model.py): position within about 1 nm over a 10 s stick-slip-reversal run for
communication steps from 0.1 ms to 10 ms.  Pure-Python floats: three states do not pay numpy's
per-call overhead.

Encoder noise (``encoder_noise`` m rms, ``noise_seed``; off by default): n_k is the k-th deviate of the
counter-based stream of noise.py, k = the communication points since reset (k = 0 at t0, one more after
each step of h > 0), so the reading at a communication point is the same however often it is read, and the
state (the counter k) restores it exactly.  The noise is white from sample to sample; it does not enter the
dynamics (x, v, z and ``x_true`` are the slide's).
"""

import math

from fmu_common import lugre
from . import exprb, inline, noise
from .dopri import (_A21, _A31, _A32, _A41, _A42, _A43, _A51, _A52, _A53, _A54, _A61, _A62, _A63, _A64, _A65, _B1,
                    _B3, _B4, _B5, _B6, _C2, _C3, _C4, _C5, _E1, _E3, _E4, _E5, _E6, _E7, _GROW_MAX, _LOOSE_MAX,
                    _PHI_TIGHT, _SAFETY, _SHRINK_MIN, _dense, _interp, first_event)
from .parameters import ParameterError, validate_parameters
from .presets import DEFAULTS

TWO_PI = 2.0 * math.pi

# The integrator's budget per communication step: a step that needs more substeps (accepted and rejected)
# fails with StepBudgetError instead of running on (absurd parameters such as sigma0 = 1e12 or M = 1e-12
# would need millions; the committed scenarios need at most a few dozen).  About 0.2-0.5 s of CPU.
MAX_SUBSTEPS_PER_STEP = 20000


class StepBudgetError(RuntimeError):
    """One communication step needed more than MAX_SUBSTEPS_PER_STEP integrator substeps."""


class PZTStageModel:
    """Plain model class; the FMU facade (PZTStage.py) only forwards to it.

    State: ``x`` (m), ``v`` (m/s), ``z`` (m), ``t`` (s).  Inputs ``u`` (V) and ``F_ext`` (N) are held
    over a step.  ``step(h)`` advances by h; ``x_meas()`` and ``friction_now()`` give the outputs.
    ``get_state()``/``set_state()`` save and restore everything that the next step depends on.
    """

    STATE = ("t", "x", "v", "z", "at_stop", "stop_events", "h_next", "n_substeps", "noise_index", "noise")

    def __init__(self, **params):
        p = dict(DEFAULTS)
        unknown = set(params) - set(p)
        if unknown:
            raise ParameterError(f"unknown plant parameter(s): {sorted(unknown)}; expected names from {list(p)}")
        p.update(params)
        self.p = p
        self.u = 0.0
        self.F_ext = 0.0
        self.reset()

    # -- set-up ---------------------------------------------------------------------------------------
    def reset(self, t0=0.0):
        """Validate parameters and start at rest at x0 with relaxed bristles."""
        validate_parameters(self.p)
        self._bind()
        self.t = float(t0)
        self.x = float(self.p["x0"])
        self.v = 0.0
        self.z = 0.0
        self.at_stop = 0  # -1 at x_min, +1 at x_max, 0 free
        self.stop_events = 0
        self.h_next = 0.0  # integrator's step-size guess carried between calls
        self._budget_end = math.inf
        self.n_substeps = 0  # integrator steps tried (accepted and rejected) since reset
        self.n_evaluations = 0  # right-hand sides evaluated by exprb43 since reset (with J: one per accepted substep)
        self.noise_index = 0  # communication points since reset: the encoder noise stream's counter
        self.noise = self._noise_at(0)  # the encoder noise of the current reading [m]

    def _bind(self):
        p = self.p
        self._M_inv = 1.0 / p["M"]
        self._pos = (p["Fc_pos"], p["Fs_pos"], p["vs_pos"], p["sigma2_pos"])
        self._neg = (p["Fc_neg"], p["Fs_neg"], p["vs_neg"], p["sigma2_neg"])
        self._k_ripple = TWO_PI / p["offset_ripple_period"] if p["offset_ripple"] > 0.0 else 0.0
        self._v_max_inv = 1.0 / p["v_max"] if p["v_max"] > 0.0 else 0.0
        self._noise_rms = float(p["encoder_noise"])
        self._noise_seed = int(p["noise_seed"])
        self._integrator = int(p["integrator"])  # 0 Dormand-Prince, 1 exprb43, 2 exprb43 where stiff (exprb.py)
        # Error weights of the step-size control (docs/plant.md, "Integrator").  The position error
        # that the importer sees is what matters: a local error in x stays in x; one in v ends up in x
        # times the velocity time constant (at most ~10 ms on either preset); one in z ends up in x up
        # to ~100 times over just before a break-away (the creep rate sets the break-away time), but
        # only 1-3 times while the bristles carry less than 60 % of the friction level (the slide
        # stays stuck and x - z is what persists).  Hence tolerances atol_x, atol_x/1e-2 s and
        # atol_x/100 on x, v and z, the last loosened up to 31 times at light bristle load.
        a = p["atol_x"]
        self._tol_scale = (a, a * 1e3, a * 1e-2)
        g_bound = max(p["Fs_pos"], p["Fs_neg"]) * (1.0 + p["offset_ripple"])
        self._z_to_phi = p["sigma0"] / g_bound  # sigma0 |z| / g_bound <= sigma0 |z| / g(v, x, t) at t = 0

    # -- physics: the readable form -------------------------------------------------------------------
    def level(self, x, t):
        """Friction-level multiplier L(x, t) of g(v)."""
        p = self.p
        L = 1.0
        if self._k_ripple:
            L += p["offset_ripple"] * math.sin(self._k_ripple * x)
        if p["offset_drift_rate"]:
            L *= 1.0 + p["offset_drift_rate"] * t
        return L

    def drive_force(self, v):
        """Kf sat(u) (1 - sgn(u) v / v_max)^+ - Kfv v + F_ext  [N]"""
        p = self.p
        u = self.u
        umax = p["u_max"]
        if u > umax:
            u = umax
        elif u < -umax:
            u = -umax
        f = p["Kf"] * u
        if self._v_max_inv:
            droop = 1.0 - (v if u >= 0.0 else -v) * self._v_max_inv
            f *= droop if droop > 0.0 else 0.0
        return f - p["Kfv"] * v + self.F_ext

    def friction(self, x, v, z, t, direction):
        """(F, dz/dt) of LuGre with the parameters of ``direction`` (+1 / -1) at position x, time t.

        |v| is evaluated as direction * v: identical to |v| while sgn(v) == direction, and smooth
        when an integration step runs a little past a velocity reversal (which is then located).
        """
        p = self.p
        Fc, Fs, vs, s2 = self._pos if direction > 0 else self._neg
        g = lugre.stribeck(v, Fc, Fs, vs) * self.level(x, t)
        zdot = v - p["sigma0"] * (direction * v) * z / g  # lugre.bristle_rate with |v| = d v
        s1 = lugre.sigma1_of_v(v, p["sigma1"], p["sigma1_vd"])
        return lugre.friction_force(z, zdot, v, p["sigma0"], s1, s2), zdot

    def rhs(self, t, x, v, z, direction):
        """(dx/dt, dv/dt, dz/dt) with the parameters of ``direction``; the readable form."""
        F, zdot = self.friction(x, v, z, t, direction)
        return v, (self.drive_force(v) - F) * self._M_inv, zdot

    # -- physics: the inner loop's form ---------------------------------------------------------------
    def _fast_rhs(self, d):
        """The right-hand side of ``rhs`` with u, F_ext and direction d bound: the inner loop.

        The same equations with the constants folded: dv/dt = c0 - cv v - cz z - czd dz/dt, where
        c0 = (Kf sat(u) + F_ext)/M, cv = (Kfv + sigma2 + droop)/M (the droop Kf|sat(u)|/v_max is the
        slope of the drive force), cz = sigma0/M, czd = sigma1/M.  Beyond v_max the drive is zero.
        tests/test_plant_model.py checks it against ``rhs`` and both against an independent RHS.
        """
        (Fc, dF, inv_vs, rip, kr, drift, s0d, inv_vd, czd, su, vlim, c0, cv, cz, c0_free,
         cv_free) = self._rhs_constants(d)
        exp = math.exp
        sin = math.sin

        def rhs(t, x, v, z):
            r = v * inv_vs
            g = (Fc + dF * exp(-r * r)) * (1.0 + rip * sin(kr * x)) * (1.0 + drift * t)
            zd = v - s0d * v * z / g
            if inv_vd:
                q = v * inv_vd
                damp = czd * exp(-q * q) * zd
            else:
                damp = czd * zd
            if su * v < vlim:
                return v, c0 - cv * v - cz * z - damp, zd
            return v, c0_free - cv_free * v - cz * z - damp, zd

        return rhs

    def _rhs_constants(self, d):
        """The constants of ``_fast_rhs`` for direction d, with u and F_ext bound (also the generated loop's)."""
        p = self.p
        Fc, Fs, vs, s2 = self._pos if d > 0 else self._neg
        dF = Fs - Fc
        inv_vs = 1.0 / vs
        s0d = p["sigma0"] * d
        rip = p["offset_ripple"]
        kr = self._k_ripple
        drift = p["offset_drift_rate"]
        vd = p["sigma1_vd"]
        inv_vd = 1.0 / vd if vd > 0.0 else 0.0
        Minv = self._M_inv
        umax = p["u_max"]
        u = max(-umax, min(umax, self.u))
        su = 1.0 if u >= 0.0 else -1.0
        Kf_u = p["Kf"] * u
        droop = abs(Kf_u) * self._v_max_inv  # N s/m
        vlim = p["v_max"] if self._v_max_inv else math.inf
        c0 = (Kf_u + self.F_ext) * Minv
        cv = (p["Kfv"] + s2 + droop) * Minv
        c0_free = self.F_ext * Minv  # past v_max (in the direction of u): no drive force
        cv_free = (p["Kfv"] + s2) * Minv
        cz = p["sigma0"] * Minv
        czd = p["sigma1"] * Minv
        return Fc, dF, inv_vs, rip, kr, drift, s0d, inv_vd, czd, su, vlim, c0, cv, cz, c0_free, cv_free

    # -- integration ----------------------------------------------------------------------------------
    def step(self, h):
        """Advance the state by h seconds with u and F_ext held.  Returns the number of substeps."""
        if h <= 0.0:
            return 0
        if not (math.isfinite(self.u) and math.isfinite(self.F_ext)):
            name, value = ("u", self.u) if not math.isfinite(self.u) else ("F_ext", self.F_ext)
            raise ValueError(f"PZTStageModel.step: input {name} = {value!r}; expected a finite number")
        t_end = self.t + h
        done = 4.0 * math.ulp(t_end)  # a remainder below this is round-off, not time to integrate
        n0 = self.n_substeps
        self._budget_end = n0 + MAX_SUBSTEPS_PER_STEP
        while t_end - self.t > done:
            if self.at_stop:
                if self._pushed_into_stop():
                    break  # held at the stop for the rest of the step: v = 0, so z does not change
                self.at_stop = 0
            if self._integrator == 1 or (self._integrator == 2 and exprb.stiff(self, t_end)):
                exprb.integrate(self, t_end)
            else:
                self._integrate(t_end)
        self.t = t_end
        if self._noise_rms:
            self.noise_index += 1
            self.noise = self._noise_at(self.noise_index)
        return self.n_substeps - n0

    def _noise_at(self, k):
        """The encoder noise of the k-th communication point [m] (0.0 when encoder_noise = 0)."""
        return self._noise_rms * noise.gauss(self._noise_seed, k) if self._noise_rms else 0.0

    # Integrate until t_end, or until v changes sign or the stage reaches a stop (inline.py: the loop with
    # _fast_rhs's body written out in it, bit for bit the same floats).
    _integrate = inline.compile_loop(dict(globals(), exp=math.exp, sin=math.sin, nan=math.nan))
    _integrate.__doc__ = """Integrate until t_end, or until v changes sign or the stage reaches a stop.

    Within one call the direction d = +1/-1 is fixed: |v| is replaced by d*v and the parameters
    of that direction are used, so the right-hand side is smooth and the 5th-order pair keeps its
    accuracy.  An accepted step whose end velocity has the other sign (or whose end position is
    past a stop) is cut at the event, located on the step's continuous extension; the state there
    is interpolated, and the next call restarts in the new direction.
    """

    def _over_budget(self, t_end, t, hh, x, v, z):
        raise StepBudgetError(
            f"PZTStageModel: the step to t = {t_end!r} s needs more than {MAX_SUBSTEPS_PER_STEP} integrator "
            f"substeps (stuck at t = {t!r} s, substep {hh!r} s; x={x!r}, v={v!r}, z={z!r}): the parameters "
            f"make the model too stiff (M = {self.p['M']!r} kg, sigma0 = {self.p['sigma0']!r} N/m)")

    def _land(self, t, x, v, z, hh, stages, reversal, d):
        """Cut an accepted step at its first event: a velocity reversal or a stop.

        ``stages`` are the step's stage derivatives of x, v, z.  The event time comes from the step's
        continuous extension (4th order, no extra evaluation); the state there is interpolated and
        stored, with v = 0.  Returns False when there is no event to land on (the step stands).
        """
        cx, cv, cz = (_dense(*k) for k in stages)
        th, side = first_event(x, v, hh, cx, cv, d if reversal else 0, self.p["x_min"], self.p["x_max"])
        if th > 1.0:
            return False
        self.t = t + th * hh
        self.z = _interp(z, hh, cz, th)
        self.v = 0.0
        if side:
            self._hit_stop(side)
        else:
            self.x = _interp(x, hh, cx, th)
        return True

    def _direction(self, v, z):
        """Sign of the motion about to happen: sgn(v), or at v == 0 the sign of the acceleration.

        At v = 0 the acceleration does not depend on the direction's parameters (dz/dt = 0 and the
        friction is sigma0 z): it is (Kf sat(u) + F_ext - sigma0 z) / M.
        """
        if v > 0.0:
            return 1
        if v < 0.0:
            return -1
        return -1 if self.rhs(self.t, self.x, 0.0, z, 1)[1] < 0.0 else 1

    # -- hard stops -----------------------------------------------------------------------------------
    def _hit_stop(self, side):
        """The slide reaches x_max (side +1) or x_min (-1): it stops there; the bristles keep z."""
        self.x = self.p["x_max"] if side > 0 else self.p["x_min"]
        self.v = 0.0
        self.at_stop = side
        self.stop_events += 1
        self.h_next = 0.0

    def _pushed_into_stop(self):
        """At a stop, the stage stays while the net force pushes into it."""
        a = self.rhs(self.t, self.x, 0.0, self.z, 1)[1]
        return a * self.at_stop >= 0.0

    # -- outputs --------------------------------------------------------------------------------------
    def x_meas(self):
        """Encoder reading [m]: x plus the encoder noise, quantized to encoder_resolution (0 = ideal); a state that is
        not finite (a refused step's) is read as it is, for the facade to name the output."""
        q = self.p["encoder_resolution"]
        x = self.x + self.noise if self._noise_rms else self.x
        return q * round(x / q) if q > 0.0 and math.isfinite(x) else x

    def friction_now(self):
        """LuGre friction force on the slide at the current state [N].

        At v = 0 both directions give sigma0 z, so sgn(v) (or +1 at rest) selects the parameters.
        """
        return self.friction(self.x, self.v, self.z, self.t, -1 if self.v < 0.0 else 1)[0]

    def get_state(self):
        return {k: getattr(self, k) for k in self.STATE}

    def set_state(self, s):
        for k, val in s.items():
            setattr(self, k, val)
