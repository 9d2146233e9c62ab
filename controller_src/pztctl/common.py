"""The sampled loop that FAT and PID share, over parts chosen once in ``reset()`` by the parameters.

Timing (docs/controllers.md): ``compute(t, x_meas, x_ref, v_ref, a_ref)`` returns the command for the
sample taken at t_k from the inputs at t_k (direct feedthrough) and commits nothing, so it may be
called any number of times; ``advance(h)`` commits that sample (a ``Sample`` record) and moves every
internal state (integrator, observer, adaptive weights, velocity filters) over [t_k, t_k + h] with the
sample held.  ``output(sample)`` is the FMU's ``u``: the sample's command, or with delay_compensation = 1
the command predicted for the coming step (delay.py).

Command, for both laws:   Kc u = u_fb + F_hat - f_hat          (clipped to |u| <= u_max)
    u_fb   the law's own force (its ``FEEDBACK`` part): PID  Kc (Kp e + KD de + KI int e);
           FAT  m a_ref + k0 e + k1 de + ki int e  (ki = 0 by default); int e: ``IntegralAction``, shared
    f_hat  the FAT's learned model error (0 for the PID)
    F_hat  the friction estimate (friction.py: friction_model 0 none, 1 LuGre observer, 2 eq (8) over it)
e = x_ref - x_meas [m]; de = v_ref - v_hat [m/s], v_hat from the shared velocity filter (bandwidth f_v), and
v_ref_hat, the integral of v_ref (v_ref + a_ref h/2 over each step) through a filter like it (eq (8)'s stuck test,
friction.py, reads v_ref + v_hat - v_ref_hat); the
damping term (k1 de, KD de) reads de_d, its own estimate's with f_vd > 0 (velocity.py); the FAT's update
law reads its own velocity error (de_filtered, adaptation.py), recorded as the sample's ``de``.

The parts, each chosen by a ``base.Choice`` of one parameter (a law adds its own in FEEDBACK.CHOICES):
    velocity.DAMPING     f_vd                 the damping term's velocity estimate
    FEEDBACK             (the law's)          PID eq (7) / FAT (10) + (14): basis, gradient rule, ...
    friction.FRICTION    friction_model       none / LuGre / Karnopp (its stuck step and release inside)
    delay.PREDICTOR      delay_compensation   direct feedthrough / the one-step predictor (m_delay)
A parameter that has no effect in the chosen composition is refused by ``reset()`` unless it has its
default (``unused_parameters``); a law module's ``PRESETS`` are named compositions (``Law.preset``).
"""

from typing import NamedTuple

from fmu_common import paper
from .base import (ControllerParameterError, Param, merge_params, refuse_unused, require, unused_parameters,
                   validate)
from .delay import PREDICTOR
from .friction import FRICTION, V_REFERENCE
from .observer import KARNOPP_PARAMS, LUGRE, OBSERVER_PARAMS, check_observer
from .velocity import DAMPING, VelocityFilter

COMMON_PARAMS = {
    "u_max": Param(paper.U_MAX, "V", "Command saturation: |u| <= u_max", "positive"),
    "Kc": Param(paper.KF_PAPER, "N/V", "Force per volt of command assumed by the controller", "positive"),
    # 20 Hz: docs/controllers.md (quantization noise vs. lag at the 38 Hz loop mode)
    "f_v": Param(20.0, "Hz", "Bandwidth of the velocity filter (alpha-beta tracking filter)", "positive"),
    # 150 Hz, both laws: the damping term's own estimate, fast enough to damp the loop's mode (38 Hz on x, 23 on
    # y) where the 20 Hz estimate lags too much; its noise is harmless there (docs/controllers.md, "Shared parts")
    "f_vd": Param(150.0, "Hz", "Bandwidth of the velocity estimate in the law's damping term (k1 de, KD de); "
                  "0 = the shared estimate of bandwidth f_v", "nonneg"),
    # reference-led, both laws: the friction to compensate flips when the planned motion does (docs/controllers.md)
    "friction_velocity": Param(V_REFERENCE, "", "Velocity driving the friction estimate: 0 v_hat, 1 reference-led",
                               "velocity"),
    **KARNOPP_PARAMS,
    **OBSERVER_PARAMS,
}


class IntegralAction:
    """int e dt of both laws' integral term: the rectangle rule over each step, frozen while the command is
    pinned at the limit u_max in the direction of e (anti-windup)."""

    def __init__(self, umax):
        self.umax = float(umax)
        self.value = 0.0  # m s

    def commit(self, h, s):
        if abs(s.u) >= self.umax and s.u * s.e > 0.0:
            return
        self.value += s.e * h


class NotComputedError(RuntimeError):
    """advance() without a compute() at this sample, or compute() before reset()."""


class Sample(NamedTuple):
    """One computed sample, committed by advance(): the inputs at t_k and what the law made of them."""
    t: float          # s, the sample time t_k
    x_meas: float     # m
    x_ref: float      # m
    v_ref: float      # m/s
    a_ref: float      # m/s2
    e: float          # m, x_ref - x_meas
    de: float         # m/s, the update law's velocity error (v_ref - v_hat unless the FAT's de_filtered = 1)
    u: float          # V, the command, clipped
    F_hat: float      # N, the friction estimate in use
    f_hat: float      # N, the FAT's learned model error (0 for the PID)
    branch: int       # eq (8)'s branch (observer.LUGRE, STICK, SATURATED)
    v_f: float        # m/s, the velocity that drives the friction observer
    release: int      # breakaway_release: 0, 1 broke away at rest this sample, 2 and the compensation was limited;
                      # hold_release: 3 released while the reference holds
    ref_rest: bool    # the reference at rest by eq (8)'s test (read by the release policy)


_new_sample = tuple.__new__  # Sample(...) without its keyword-handling __new__ (the same record)


class SampledLaw:
    """Base class: the composition, parameter handling, the sample loop, state save/restore.

    A law sets PARAMS (name -> Param), NAME, PRESETS ({name: parameters}) and FEEDBACK, its own part:
      ``CHOICES``                                  the Choices it adds to the composition
      ``check(p, require)``                        its cross-parameter rules
      ``FEEDBACK(p, t0)``                          precompute from p; zero the part's states
      ``velocity_error(read, x_ref, v_hat, de)``   the update law's velocity error (de: the damping term's)
      ``force(t, e, de_d, v_ref, a_ref)``          -> (u_fb [N], f_hat [N]) at the sample (no commit)
      ``commit(h, s)``                             advance the part's states over the step (s: the Sample)
      ``get_state()`` / ``set_state(d)``           its states as JSON-able entries of the law's state: "law"
                                                   (what advance() commits) and any of its own filters
    """

    PARAMS = {}
    NAME = "SampledLaw"
    PRESETS = {}
    FEEDBACK = None

    def __init__(self, **params):
        self.p = merge_params(self.PARAMS, params, self.NAME)
        self._ready = False
        self.pending = None
        self.e = self.de = self.v_hat = self.F_hat = self.f_hat = self.u = self.de_d = 0.0
        self.branch = LUGRE

    @classmethod
    def preset(cls, name, **params):
        """The law of the named composition ``PRESETS[name]``, with ``params`` on top."""
        if name not in cls.PRESETS:
            raise ControllerParameterError(f"{cls.NAME}: preset {name!r}: expected one of {list(cls.PRESETS)}")
        return cls(**{**cls.PRESETS[name], **params})

    @classmethod
    def choices(cls):
        return (*cls.FEEDBACK.CHOICES, DAMPING, FRICTION, PREDICTOR)

    @classmethod
    def unused_parameters(cls, params):
        """{name: why} for every parameter that has no effect in the composition ``params`` chooses (params:
        the full parameter dict; missing names take their defaults).  reset() refuses these unless at their
        default; a scenario loader can apply a model to the other parameters only."""
        p = merge_params(cls.PARAMS, params, cls.NAME)
        validate(cls.PARAMS, p, cls.NAME)
        return unused_parameters(cls.choices(), p)

    # -- set-up -----------------------------------------------------------------------------------------
    def reset(self, t0=0.0):
        """Validate the parameters; choose the parts; zero every state; the first sample is expected at t0."""
        p = self.p
        validate(self.PARAMS, p, self.NAME)
        check_observer(p, self._require)
        self.FEEDBACK.check(p, self._require)
        refuse_unused(self.unused_parameters(p), self.PARAMS, p, self.NAME)
        self.t0 = float(t0)
        self._Kc = float(p["Kc"])
        self._umax = float(p["u_max"])
        self.vf = VelocityFilter(p["f_v"])  # the shared estimate v_hat
        self.vf_ref = VelocityFilter(p["f_v"])  # the reference velocity through the same filter: v_ref_hat
        self.x_int = 0.0  # m, the integral of v_ref that the filter reads (a step of x_ref alone is no motion)
        self.damping = DAMPING.part(p)(p)
        self.predictor = PREDICTOR.part(p)(p)
        self.friction = FRICTION.part(p)(p, self.predictor.LATE)
        self.feedback = self.FEEDBACK(p, self.t0)
        self.pending = None
        self.u_prev = 0.0  # the command applied over the last step (the actuating force of eq (8))
        self.e = self.de = self.v_hat = self.F_hat = self.f_hat = self.u = self.de_d = 0.0
        self.branch = LUGRE
        self._ready = True

    def _require(self, condition, name, expected, value):
        require(condition, name, expected, value, self.NAME)

    # -- the sample -------------------------------------------------------------------------------------
    def compute(self, t, x_meas, x_ref, v_ref, a_ref):
        """Command u [V] for the sample at t from the inputs at t.  Commits nothing."""
        if not self._ready:
            raise NotComputedError(f"{self.NAME}.compute: call reset(t0) first")
        self.pending = self._sample(t, x_meas, x_ref, v_ref, a_ref, VelocityFilter.estimate)
        return self.pending.u

    def output(self, sample):
        """The FMU's u: ``sample()`` (this sample's command, compute() for the inputs as set now) or, with
        delay_compensation = 1, the command predicted for the coming step (it depends on no input)."""
        return self.predictor.output(sample)

    def _held(self, t, x_meas, x_ref, v_ref, a_ref):
        """A sample at a predicted state, the velocity estimates held (the one-step predictor's)."""
        return self._sample(t, x_meas, x_ref, v_ref, a_ref, VelocityFilter.estimate_held)

    def _sample(self, t, x_meas, x_ref, v_ref, a_ref, read):
        _, v_hat = read(self.vf, x_meas)
        _, v_ref_hat = read(self.vf_ref, self.x_int)
        e = x_ref - x_meas
        de = v_ref - v_hat  # the damping term's (with f_vd = 0)
        de_d = self.damping.error(read, x_meas, v_ref, de)  # for the damping term
        de = self.feedback.velocity_error(read, x_ref, v_hat, de)  # for the update law
        u_fb, f_hat = self.feedback.force(t, e, de_d, v_ref, a_ref)
        Kc = self._Kc
        F_hat, u_fb, branch, v_f, release, ref_rest = self.friction.compensate(
            e, v_hat, v_ref, v_hat - v_ref_hat, u_fb, f_hat, Kc * self.u_prev, v_ref == 0.0 and a_ref == 0.0)
        u = (u_fb + F_hat - f_hat) / Kc
        umax = self._umax
        if u > umax:  # clip(u, u_max) written out
            u = umax
        elif u < -umax:
            u = -umax
        self.e, self.de, self.de_d, self.v_hat, self.F_hat, self.f_hat, self.u, self.branch = (
            e, de, de_d, v_hat, F_hat, f_hat, u, branch)
        return _new_sample(Sample, (t, x_meas, x_ref, v_ref, a_ref, e, de, u, F_hat, f_hat, branch, v_f, release,
                                    ref_rest))

    def advance(self, h):
        """Commit the sample of the last compute() and advance every state over [t_k, t_k + h]."""
        s = self.pending
        if s is None:
            raise NotComputedError(f"{self.NAME}.advance: no sample computed at this step (call compute first)")
        self.feedback.commit(h, s)
        self.friction.commit(s, h)
        self.vf.advance(h)
        self.vf_ref.advance(h)
        self.x_int += h * (s.v_ref + 0.5 * h * s.a_ref)
        self.damping.advance(h)
        self.u_prev = self.predictor.applied(s.u)
        self.pending = None
        self.predictor.advance(s, h, self._held)

    # -- state ------------------------------------------------------------------------------------------
    def get_state(self):
        """Complete internal state as a JSON-able dict."""
        if not self._ready:
            raise NotComputedError(f"{self.NAME}.get_state: call reset(t0) first")
        return {"params": dict(self.p), "t0": self.t0, "u_prev": self.u_prev, "filter": self.vf.get_state(),
                "filter_ref": self.vf_ref.get_state(), "x_int": self.x_int,
                "filter_d": self.damping.get_state(), "de_d": self.de_d, "friction": self.friction.get_state(),
                "predictor": self.predictor.get_state(), **self.feedback.get_state(),
                "pending": self.pending._asdict() if self.pending is not None else None,
                "last": [self.e, self.de, self.v_hat, self.F_hat, self.f_hat, self.u, self.branch]}

    def set_state(self, s):
        self.p = merge_params(self.PARAMS, s["params"], self.NAME)
        self.reset(s["t0"])
        self.u_prev = s["u_prev"]
        self.vf.set_state(s["filter"])
        self.vf_ref.set_state(s["filter_ref"])
        self.x_int = s["x_int"]
        self.damping.set_state(s["filter_d"])
        self.de_d = s["de_d"]
        self.friction.set_state(s["friction"])
        self.predictor.set_state(s["predictor"])
        self.feedback.set_state(s)
        self.pending = Sample(**s["pending"]) if s["pending"] is not None else None
        (self.e, self.de, self.v_hat, self.F_hat, self.f_hat, self.u, self.branch) = s["last"]
