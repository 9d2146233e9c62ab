"""The parts of a sampled controller that FAT and PID share: velocity filter, friction estimate, timing.

Timing (docs/controllers.md): ``compute(t, x_meas, x_ref, v_ref, a_ref)`` returns the command for the
sample taken at t_k from the inputs at t_k (direct feedthrough) and commits nothing, so it may be
called any number of times; ``advance(h)`` commits that sample and moves every internal state
(integrator, observer, adaptive weights, velocity filter) over [t_k, t_k + h] with the sample held.

Command, for both laws:   Kc u = u_fb + F_hat - f_hat          (clipped to |u| <= u_max)
    u_fb   the law's own force: PID  Kc (Kp e + KD de + KI int e);  FAT  m a_ref + k0 e + k1 de
    f_hat  the FAT's learned model error (0 for the PID)
    F_hat  the friction estimate (friction_model 0: none, 1: LuGre observer, 2: eq (8) over it)

Friction velocity (``friction_velocity``): the velocity v_f that drives the LuGre observer.
    0: the velocity estimate v_hat (the canonical observer).
    1: reference-led: v_ref, or v_hat when the slide outruns the reference in the same direction
       (|v_hat| > |v_ref|, same sign).  While the slide lags (starting, stuck) the estimate is a
       feedforward along the reference; while it outruns the reference (a slip in the Stribeck band)
       it follows the measured motion and cancels the Stribeck drop.  docs/controllers.md says why.
de = v_ref - v_hat (the law's damping term and the FAT's update law); with the FAT's de_filtered = 1 the
update law's de is v_ref_hat - v_hat instead, v_ref_hat = x_ref through the same velocity filter (fat.py).
Eq (8)'s "stuck" test is |v| < delta for both v_hat and v_f (for mode 0 they are the same).
In the stuck branches the total friction compensation F_hat - f_hat is set to the actuating force
Kc u(t_k-1) that static friction is currently balancing (clipped to f_max), see observer.py, and the
step added to it is the larger of the law's feedback (eq (8) as published) and stick_gain's part of the
way to the observer's presliding force for the error (``_stuck_step``; halved when the master delays
the command).
Release after a break-away at rest (``breakaway_release = 1``, opt-in): once a stuck branch has been active with
the reference at rest (|v_ref| < delta), the first sample at which the slide moves (the LuGre branch with
|e| > phi) limits the compensation F_hat - f_hat to the kinetic friction Fc of sgn(v_hat) if it holds more than
that in that direction (the observer's bristles are set to carry it); a held force that opposes the motion or is
below Fc is kept.  docs/controllers.md, "Release after a break-away at rest".
"""

from fmu_common import paper
from .base import Param, clip, merge_params, require, validate
from .observer import KARNOPP_PARAMS, LUGRE, OBSERVER_PARAMS, LuGreObserver, check_observer, karnopp
from .velocity import VelocityFilter

NONE, LUGRE_MODEL, KARNOPP_MODEL = 0, 1, 2
V_ESTIMATE, V_REFERENCE = 0, 1

COMMON_PARAMS = {
    "u_max": Param(paper.U_MAX, "V", "Command saturation: |u| <= u_max", "positive"),
    "Kc": Param(paper.KF_PAPER, "N/V", "Force per volt of command assumed by the controller", "positive"),
    # 20 Hz: docs/controllers.md (quantization noise vs. lag at the 38 Hz loop mode)
    "f_v": Param(20.0, "Hz", "Bandwidth of the velocity filter (alpha-beta tracking filter)", "positive"),
    # 0: the damping term uses the same estimate (docs/controllers.md: what a faster one does to both laws)
    "f_vd": Param(0.0, "Hz", "Bandwidth of the velocity estimate in the law's damping term (k1 de, KD de); "
                  "0 = the shared estimate of bandwidth f_v", "nonneg"),
    **KARNOPP_PARAMS,
    **OBSERVER_PARAMS,
}


class NotComputedError(RuntimeError):
    """advance() without a compute() at this sample, or compute() before reset()."""


def friction_velocity(mode, v_hat, v_ref):
    """The velocity v_f that drives the friction estimate (see the module docstring)."""
    if mode == V_ESTIMATE:
        return v_hat
    if v_hat * v_ref > 0.0 and abs(v_hat) > abs(v_ref):
        return v_hat
    return v_ref


class SampledLaw:
    """Base class: parameter handling, velocity filter, friction estimate, state save/restore.

    Subclasses define PARAMS (name -> Param), NAME, and
      ``_check()``                       cross-parameter rules (raise through self._require)
      ``_bind()``                        precompute from self.p; zero the law's own states
      ``_feedback(t, e, de, a_ref)``     -> (u_fb [N], f_hat [N]) at the sample (no commit)
      ``_commit(h, t, e, de, u)``        advance the law's own states over the step
      ``_state()`` / ``_load(d)``        the law's own states as a JSON-able dict
    """

    PARAMS = {}
    NAME = "SampledLaw"

    def __init__(self, **params):
        self.p = merge_params(self.PARAMS, params, self.NAME)
        self._ready = False
        self.pending = None
        self.e = self.de = self.v_hat = self.F_hat = self.f_hat = self.u = self.de_d = 0.0
        self.branch = LUGRE
        self.delay_steps = 0  # steps by which the master delays the command (set by the FMU component)

    # -- set-up -----------------------------------------------------------------------------------------
    def reset(self, t0=0.0):
        """Validate the parameters; zero every state; the first sample is expected at t0."""
        p = self.p
        validate(self.PARAMS, p, self.NAME)
        check_observer(p, self._require)
        self._check()
        self.t0 = float(t0)
        self.vf = VelocityFilter(p["f_v"])
        # the damping term's own velocity estimate (f_vd > 0), or the shared one (f_vd = 0)
        self.vfd = VelocityFilter(p["f_vd"]) if p["f_vd"] > 0.0 else None
        # the reference through the shared filter (de_filtered = 1, FAT): de = v_ref_hat - v_hat, lag against lag
        self.vfr = VelocityFilter(p["f_v"]) if p.get("de_filtered", 0) else None
        self.observer = LuGreObserver(p)
        self._fm = int(p["friction_model"])
        self._vmode = int(p["friction_velocity"])
        self._Kc = float(p["Kc"])
        self._umax = float(p["u_max"])
        self._karnopp = (float(p["delta"]), float(p["phi"]), float(p["f_max"]))
        self._stick_gain = float(p["stick_gain"])
        self._release = int(p["breakaway_release"])
        self._stuck_at_rest = False  # eq (8)'s stuck branch has been active since the reference came to rest
        self._bind()
        self.pending = None
        self.u_prev = 0.0  # the command applied over the last step (the actuating force of eq (8))
        self.e = self.de = self.v_hat = self.F_hat = self.f_hat = self.u = self.de_d = 0.0
        self.branch = LUGRE
        self._ready = True

    def _require(self, condition, name, expected, value):
        require(condition, name, expected, value, self.NAME)

    def _check(self):
        pass

    def _bind(self):
        pass

    # -- the sample -------------------------------------------------------------------------------------
    def compute(self, t, x_meas, x_ref, v_ref, a_ref):
        """Command u [V] for the sample at t from the inputs at t.  Commits nothing."""
        if not self._ready:
            raise NotComputedError(f"{self.NAME}.compute: call reset(t0) first")
        _, v_hat = self.vf.estimate(x_meas)
        e = x_ref - x_meas
        de = v_ref - v_hat  # the damping term's (with f_vd = 0)
        self.de_d = (v_ref - self.vfd.estimate(x_meas)[1]) if self.vfd is not None else de  # for the damping term
        if self.vfr is not None:
            de = self.vfr.estimate(x_ref)[1] - v_hat  # the error's velocity as the filter sees it (update law)
        u_fb, f_hat = self._feedback(t, e, de, a_ref)
        v_f = friction_velocity(self._vmode, v_hat, v_ref)
        branch = LUGRE
        release = 0  # 1: broke away from a stuck branch at rest this sample; 2: and the compensation was limited
        ref_rest = abs(v_ref) < self._karnopp[0]  # the reference at rest, by eq (8)'s own test (delta)
        if self._fm == NONE:
            F = 0.0
        else:
            F = self.observer.force(v_f)[0]
            if self._fm == KARNOPP_MODEL:
                delta, phi, f_max = self._karnopp
                v_stick = abs(v_f) if abs(v_f) > abs(v_hat) else abs(v_hat)
                C, branch = karnopp(F, self._Kc * self.u_prev, v_stick, e, delta, phi, f_max)
                if branch != LUGRE:
                    F = C + f_hat  # the total compensation F_hat - f_hat is the stuck friction C
                    u_fb = self._stuck_step(u_fb, C, e)
                elif self._release and self._stuck_at_rest and ref_rest and abs(e) > phi:
                    # the slide has broken away from eq (8)'s stuck branch while the reference is at rest
                    # (breakaway_release): what the compensation holds beyond the kinetic friction of the
                    # direction of motion is released
                    release = 1
                    Fk = self.observer.kinetic_force(v_hat)
                    if (F - f_hat) * Fk > 0.0 and abs(F - f_hat) > abs(Fk):
                        F, release = Fk + f_hat, 2
        u = clip((u_fb + F - f_hat) / self._Kc, self._umax)
        self.e, self.de, self.v_hat, self.F_hat, self.f_hat, self.u, self.branch = e, de, v_hat, F, f_hat, u, branch
        self.pending = (t, e, de, v_f, u, F, branch, release, ref_rest)
        return u

    def _stuck_step(self, u_fb, C, e):
        """The force added to the stuck friction C in eq (8)'s stuck branches (observer.py, stick_gain).

        Eq (8) as published adds the law's feedback u_fb.  With stick_gain = lam > 0 the step is
        lam (F_pre - C), F_pre = the observer's presliding force for the displacement e less 2 phi (one
        encoder count), whenever that is the larger push towards the reference; u_fb otherwise (near and
        beyond the break-away, where F_pre - C vanishes, so eq (8)'s integration carries the slide through
        a static friction above the model's).  With a delayed command (delay_steps = 1) the step is halved.
        """
        lam = self._stick_gain
        q = 2.0 * self._karnopp[1]  # one encoder count with the default phi (half a count)
        if lam > 0.0 and abs(e) > q:
            d = e - (q if e > 0.0 else -q)
            # aim at the displacement beyond the last count: a one-count error (the encoder's own
            # uncertainty) is left to eq (8)'s fine integration, so the step does not chatter on it
            step = lam * (self.observer.presliding_force(C, d) - C)
            if step * e > 0.0 and abs(step) > abs(u_fb):
                u_fb = step
        if self.delay_steps:
            # the command acts one step late (delay_compensation = 1): the slide answers a step only after the
            # next one has been taken, so the iteration C_k+1 = C_k + g (F - C_k-1) is stable for g < 1
            # instead of g < 2 without the delay; the stuck step is halved to keep the same margin
            return u_fb / (1 + self.delay_steps)
        return u_fb

    def advance(self, h):
        """Commit the sample of the last compute() and advance every state over [t_k, t_k + h]."""
        if self.pending is None:
            raise NotComputedError(f"{self.NAME}.advance: no sample computed at this step (call compute first)")
        t, e, de, v_f, u, F, branch, release, ref_rest = self.pending
        self._commit(h, t, e, de, u)
        if self._release:
            # armed by a stuck branch while the reference is at rest, disarmed by the release (until the slide
            # sticks again) and by the reference moving
            self._stuck_at_rest = ref_rest and (branch != LUGRE or (self._stuck_at_rest and not release))
        if self._fm != NONE:
            if branch != LUGRE or release == 2:
                # stuck: the bristles carry F_hat (bumpless return to LuGre); released: the limited force
                self.observer.hold(F)
            self.observer.advance(v_f, h)
        self.vf.advance(h)
        if self.vfd is not None:
            self.vfd.advance(h)
        if self.vfr is not None:
            self.vfr.advance(h)
        self.u_prev = u
        self.pending = None

    # -- state ------------------------------------------------------------------------------------------
    def get_state(self):
        """Complete internal state as a JSON-able dict."""
        if not self._ready:
            raise NotComputedError(f"{self.NAME}.get_state: call reset(t0) first")
        return {"params": dict(self.p), "t0": self.t0, "u_prev": self.u_prev,
                "stuck_at_rest": self._stuck_at_rest, "filter": self.vf.get_state(),
                "filter_d": self.vfd.get_state() if self.vfd is not None else None, "de_d": self.de_d,
                "filter_r": self.vfr.get_state() if self.vfr is not None else None,
                "observer": self.observer.get_state(), "law": self._state(),
                "pending": list(self.pending) if self.pending is not None else None,
                "last": [self.e, self.de, self.v_hat, self.F_hat, self.f_hat, self.u, self.branch]}

    def set_state(self, s):
        self.p = merge_params(self.PARAMS, s["params"], self.NAME)
        self.reset(s["t0"])
        self.u_prev = s["u_prev"]
        self._stuck_at_rest = bool(s.get("stuck_at_rest", False))
        self.vf.set_state(s["filter"])
        if self.vfd is not None:
            self.vfd.set_state(s["filter_d"])
        self.de_d = s["de_d"]
        if self.vfr is not None:
            self.vfr.set_state(s["filter_r"])
        self.observer.set_state(s["observer"])
        self._load(s["law"])
        self.pending = tuple(s["pending"]) if s["pending"] is not None else None
        (self.e, self.de, self.v_hat, self.F_hat, self.f_hat, self.u, self.branch) = s["last"]

    def _state(self):
        return {}

    def _load(self, s):
        pass
