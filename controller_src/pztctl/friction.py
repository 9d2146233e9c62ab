"""The friction compensation of both laws, as parts chosen by ``friction_model`` (``FRICTION``).

    0 ``NoCompensation``         F_hat = 0
    1 ``LuGreCompensation``      F_hat = the LuGre observer's estimate (observer.py) at the friction velocity v_f
    2 ``KarnoppCompensation``    eq (8) over that observer, with its stuck-step and release policies

The command of either law is  Kc u = u_fb + F_hat - f_hat  (common.py); a part's ``compensate`` returns
F_hat and the u_fb to use (eq (8)'s stuck branches replace the law's feedback step), its ``commit`` moves
the observer over the step.  Units: forces in N, velocities in m/s, e in m.

Friction velocity (``friction_velocity``, parts 1 and 2): the velocity v_f that drives the LuGre observer.
    0: the velocity estimate v_hat (the canonical observer).
    1: reference-led: v_ref, or v_hat when the slide outruns the reference in the same direction
       (|v_hat| > |v_ref|, same sign).  While the slide lags (starting, stuck) the estimate is a
       feedforward along the reference; while it outruns the reference (a slip in the Stribeck band)
       it follows the measured motion and cancels the Stribeck drop.  docs/controllers.md says why.
Eq (8)'s "stuck" test is |v| < delta for both v_f and the slide's speed (``stuck_velocity``): 0 ``estimate_speed``,
|v_hat| (eq (8) as published); 1 ``lag_matched_speed``, |v_ref + v_hat - v_ref_hat|, v_ref_hat the integral of v_ref
through the same filter, so the filter's lag after a stop is not read as motion (docs/controllers.md 3.6); 2
``past_reference_speed``, the same, but 0 while the slide moves against sgn(v_ref) past the reference (3.8).
In the stuck branches the total friction compensation F_hat - f_hat is set to the actuating force
Kc u(t_k-1) that static friction is currently balancing (clipped to f_max), see observer.py, and the
step added to it is the stuck-step policy's (``stick_gain``): 0 ``PublishedStep``, the law's feedback
(eq (8) as published); > 0 ``PreslidingStep``, the larger of that and stick_gain's part of the way to the
observer's presliding force for the error.  Either is halved when the master delays the command
(delay_compensation = 1, delay.py).
Release after a break-away at rest (``breakaway_release``, opt-in): 0 ``KeepHeld``; 1 ``BreakawayRelease``:
once a stuck branch has been active with the reference at rest (|v_ref| < delta), the first sample at which
the slide moves (the LuGre branch with |e| > phi) limits the compensation F_hat - f_hat to the kinetic
friction Fc of sgn(v_hat) if it holds more than that in that direction (the observer's bristles are set to
carry it); a held force that opposes the motion or is below Fc is kept.  docs/controllers.md, "Release
after a break-away at rest".
Release at a hold (``hold_release``): 1: while the reference holds still (v_ref = a_ref = 0, the dwell after a
move), a compensation F_hat - f_hat that pushes the slide away from the reference, (F_hat - f_hat) e < 0 with
|e| > phi (the slide is past the reference by more than the encoder's half count), is released to 0 (the
observer's bristles are set to carry f_hat): the friction of the slide's slip past the end then stops it
instead of a held sliding-level force keeping it going; eq (8) walks it back.  docs/controllers.md 3.9.
"""

from typing import NamedTuple

from .base import Choice, NoState, positive
from .observer import KARNOPP_PARAMS, LUGRE, OBSERVER_PARAMS, LuGreObserver, karnopp

NONE, LUGRE_MODEL, KARNOPP_MODEL = 0, 1, 2
# Compensation.release: 2 the compensation limited (breakaway_release), 3 released while the reference holds
# (hold_release); the adaptation's parts skip a sample of either (handover.py, movelearn.py)
LIMITED_RELEASE, HELD_RELEASE = 2, 3
V_ESTIMATE, V_REFERENCE = 0, 1
_new = tuple.__new__  # a NamedTuple made without its keyword-handling __new__ (the same record)


class Compensation(NamedTuple):
    """What a friction part makes of one sample."""
    F_hat: float      # N, the friction estimate in use (eq (8)'s stuck branches: C + f_hat)
    u_fb: float       # N, the law's force to add (eq (8)'s stuck branches: the stuck step)
    branch: int       # eq (8)'s branch: observer.LUGRE, STICK or SATURATED (LUGRE without eq (8))
    v_f: float        # m/s, the velocity that drives the observer (0 without one)
    release: int      # 0; 1 broke away from a stuck branch at rest this sample; 2 and the compensation was limited;
                      # 3 released while the reference holds (hold_release)
    ref_rest: bool    # |v_ref| < delta, eq (8)'s own test (read by the release policy only)


def estimate_velocity(v_hat, v_ref):
    """friction_velocity = 0: the velocity estimate."""
    return v_hat


def reference_led_velocity(v_hat, v_ref):
    """friction_velocity = 1: v_ref, or v_hat when the slide outruns the reference in the same direction."""
    if v_hat * v_ref > 0.0 and abs(v_hat) > abs(v_ref):
        return v_hat
    return v_ref


FRICTION_VELOCITY = Choice("friction_velocity", {V_ESTIMATE: estimate_velocity, V_REFERENCE: reference_led_velocity})


class PublishedStep:
    """stick_gain = 0: eq (8) as published adds the law's feedback u_fb to the stuck friction C.  ``late`` = 1 +
    the steps by which the master delays the command (delay.py): the step is divided by it (exactly u_fb at 1):
    with the command one step late the slide answers a step only after the next one has been taken, so the
    iteration C_k+1 = C_k + g (F - C_k-1) is stable for g < 1 instead of g < 2 without the delay; the stuck
    step is halved to keep the same margin."""

    def __init__(self, p, observer, late):
        self.late = late

    def __call__(self, u_fb, C, e):
        return u_fb / self.late


class PreslidingStep(PublishedStep):
    """stick_gain = lam > 0: the step is lam (F_pre - C), F_pre = the observer's presliding force for the
    displacement e less 2 phi (one encoder count), whenever that is the larger push towards the reference;
    u_fb otherwise (near and beyond the break-away, where F_pre - C vanishes, so eq (8)'s integration carries
    the slide through a static friction above the model's).  observer.py says why."""

    def __init__(self, p, observer, late):
        super().__init__(p, observer, late)
        self.observer = observer
        self.lam = float(p["stick_gain"])
        self.q = 2.0 * float(p["phi"])  # one encoder count with the default phi (half a count)

    def __call__(self, u_fb, C, e):
        q = self.q
        if abs(e) > q:
            d = e - (q if e > 0.0 else -q)
            # aim at the displacement beyond the last count: a one-count error (the encoder's own
            # uncertainty) is left to eq (8)'s fine integration, so the step does not chatter on it
            step = self.lam * (self.observer.presliding_force(C, d) - C)
            if step * e > 0.0 and abs(step) > abs(u_fb):
                u_fb = step
        return u_fb / self.late


STUCK_STEP = Choice("stick_gain", {False: PublishedStep, True: PreslidingStep}, key=positive)


def estimate_speed(v_hat, v_ref, dv, e):
    """stuck_velocity = 0: |v_hat|, eq (8) as published."""
    return abs(v_hat)


def lag_matched_speed(v_hat, v_ref, dv, e):
    """stuck_velocity = 1: |v_ref + v_hat - v_ref_hat|, the slide's speed with the filter's lag on the reference
    removed (dv = v_hat - v_ref_hat: the velocity error through the filter)."""
    return abs(v_ref + dv)


def past_reference_speed(v_hat, v_ref, dv, e):
    """stuck_velocity = 2: the lag-matched speed, read as 0 while the slide moves against the planned direction
    sgn(v_ref) past the reference (e v_ref > 0): the old direction's slip out of a reversal, not the sliding the
    reference-led estimate assumes; a slide still catching up with a reference that turned (e v_ref < 0) is
    moving as planned (docs/controllers.md 3.8)."""
    v = v_ref + dv
    if v * v_ref < 0.0 and e * v_ref > 0.0:
        return 0.0
    return abs(v)


STUCK_VELOCITY = Choice("stuck_velocity", {0: estimate_speed, 1: lag_matched_speed, 2: past_reference_speed})


class KeepHeld:
    """breakaway_release = 0: the held compensation is kept through a break-away."""

    def __init__(self, p, observer):
        pass

    def reference_at_rest(self, v_ref):
        return False

    def limit(self, F, f_hat, e, v_hat, rest):
        return F, 0

    def commit(self, s):
        pass

    def get_state(self):
        return {}

    def set_state(self, s):
        pass


class BreakawayRelease(KeepHeld):
    """breakaway_release = 1 (module docstring): armed by a stuck branch while the reference is at rest,
    disarmed by the release (until the slide sticks again) and by the reference moving."""

    def __init__(self, p, observer):
        self.observer = observer
        self.delta, self.phi = float(p["delta"]), float(p["phi"])
        self.stuck_at_rest = False  # eq (8)'s stuck branch has been active since the reference came to rest

    def reference_at_rest(self, v_ref):
        return abs(v_ref) < self.delta  # by eq (8)'s own test

    def limit(self, F, f_hat, e, v_hat, rest):
        if self.stuck_at_rest and rest and abs(e) > self.phi:
            # the slide has broken away from eq (8)'s stuck branch while the reference is at rest: what the
            # compensation holds beyond the kinetic friction of the direction of motion is released
            Fk = self.observer.kinetic_force(v_hat)
            if (F - f_hat) * Fk > 0.0 and abs(F - f_hat) > abs(Fk):
                return Fk + f_hat, LIMITED_RELEASE
            return F, 1
        return F, 0

    def commit(self, s):
        self.stuck_at_rest = s.ref_rest and (s.branch != LUGRE or (self.stuck_at_rest and not s.release))

    def get_state(self):
        return {"stuck_at_rest": self.stuck_at_rest}

    def set_state(self, s):
        self.stuck_at_rest = bool(s.get("stuck_at_rest", False))


RELEASE = Choice("breakaway_release", {0: KeepHeld, 1: BreakawayRelease})


class NoCompensation(NoState):
    """friction_model = 0: no friction compensation."""

    NAME = "none"
    USES = ()

    def compensate(self, e, v_hat, v_ref, dv, u_fb, f_hat, u_act, holding):
        return _new(Compensation, (0.0, u_fb, LUGRE, 0.0, 0, False))

    def commit(self, s, h):
        pass


class LuGreCompensation(NoCompensation):
    """friction_model = 1: the LuGre observer at v_f."""

    NAME = "LuGre"
    USES = ("friction_velocity", *OBSERVER_PARAMS)

    def __init__(self, p, late):
        self.observer = LuGreObserver(p)
        self.velocity = FRICTION_VELOCITY.part(p)

    def compensate(self, e, v_hat, v_ref, dv, u_fb, f_hat, u_act, holding):
        v_f = self.velocity(v_hat, v_ref)
        return _new(Compensation, (self.observer.force(v_f)[0], u_fb, LUGRE, v_f, 0, False))

    def commit(self, s, h):
        self.observer.advance(s.v_f, h)

    def get_state(self):
        return {"observer": self.observer.get_state()}

    def set_state(self, s):
        self.observer.set_state(s["observer"])


class KarnoppCompensation(LuGreCompensation):
    """friction_model = 2: eq (8) over the LuGre observer (observer.py), u_act = Kc u(t_k-1) the actuating force."""

    NAME = "Karnopp-modified LuGre"
    USES = (*LuGreCompensation.USES, *KARNOPP_PARAMS)

    def __init__(self, p, late):
        super().__init__(p, late)
        self.delta, self.phi, self.f_max = float(p["delta"]), float(p["phi"]), float(p["f_max"])
        self.stuck_step = STUCK_STEP.part(p)(p, self.observer, late)
        self.release = RELEASE.part(p)(p, self.observer)
        self.stuck_velocity = STUCK_VELOCITY.part(p)
        self.hold_release = bool(int(p["hold_release"]))

    def compensate(self, e, v_hat, v_ref, dv, u_fb, f_hat, u_act, holding):
        v_f = self.velocity(v_hat, v_ref)
        F = self.observer.force(v_f)[0]
        rest = self.release.reference_at_rest(v_ref)
        v_s = self.stuck_velocity(v_hat, v_ref, dv, e)
        v_stick = abs(v_f) if abs(v_f) > v_s else v_s
        C, branch = karnopp(F, u_act, v_stick, e, self.delta, self.phi, self.f_max)
        if branch != LUGRE:
            # the total compensation F_hat - f_hat is the stuck friction C
            return _new(Compensation, (C + f_hat, self.stuck_step(u_fb, C, e), branch, v_f, 0, rest))
        F, release = self.release.limit(F, f_hat, e, v_hat, rest)
        if holding and self.hold_release and (F - f_hat) * e < 0.0 and abs(e) > self.phi:
            # the reference holds still and the slide has passed it: a compensation pushing it further away is
            # released (module docstring, hold_release)
            return _new(Compensation, (f_hat, u_fb, LUGRE, v_f, HELD_RELEASE, rest))
        return _new(Compensation, (F, u_fb, LUGRE, v_f, release, rest))

    def commit(self, s, h):
        self.release.commit(s)
        if s.branch != LUGRE or s.release >= LIMITED_RELEASE:
            # stuck: the bristles carry F_hat (bumpless return to LuGre); released: the limited force
            self.observer.hold(s.F_hat)
        self.observer.advance(s.v_f, h)

    def get_state(self):
        return {"observer": self.observer.get_state(), **self.release.get_state()}

    def set_state(self, s):
        self.observer.set_state(s["observer"])
        self.release.set_state(s)


FRICTION = Choice("friction_model", {NONE: NoCompensation, LUGRE_MODEL: LuGreCompensation,
                                     KARNOPP_MODEL: KarnoppCompensation},
                  owns=("friction_velocity", *OBSERVER_PARAMS, *KARNOPP_PARAMS))
