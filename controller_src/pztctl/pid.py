"""Model-based PID of eq (7) with the three friction compensations of the paper.

    u = clip( Kp e + KD de + KI integral(e)  +  F_hat / Kc ,  u_max ),   e = x_ref - x_meas, de = v_ref - v_hat

F_hat by ``friction_model``: 0 none, 1 the LuGre observer, 2 the Karnopp-modified LuGre of eq (8)
(observer.py, friction.py); v_hat from the velocity filter (velocity.py).  The integral is a plain rectangle
rule over each step, frozen while the command is saturated in the direction of e (anti-windup: common.py's
``IntegralAction``, which the FAT's optional ki shares): the part ``PIDFeedback``.  Gains default to the paper's (paper.PID_GAINS: 1e4 V/m, 7 V s/m, 0.2 V/(m s)).

The law as a composition (common.py): ``PIDFeedback`` over the shared parts.  ``PRESETS["paper"]`` is
eqs (7)-(8) as published: eq (8) over the observer driven by v_hat, its stuck step the law's feedback, no
release (today's defaults, written out so that it stays the paper's when a default changes).
"""

from fmu_common import paper
from .base import Param
from .common import COMMON_PARAMS, IntegralAction, SampledLaw
from .delay import DELAY_PARAMS
from .friction import KARNOPP_MODEL, V_ESTIMATE

PID_PARAMS = {
    "Kp": Param(paper.PID_GAINS["Kp"], "V/m", "Proportional gain", "nonneg"),
    "KD": Param(paper.PID_GAINS["KD"], "V.s/m", "Derivative gain", "nonneg"),
    "KI": Param(paper.PID_GAINS["KI"], "V/(m.s)", "Integral gain", "nonneg"),
    "friction_model": Param(KARNOPP_MODEL, "", "Friction compensation: 0 none, 1 LuGre, 2 Karnopp-modified LuGre",
                            "model"),
    # every non-adaptive part is the FAT's (COMMON_PARAMS: the velocity estimates, the friction estimate's
    # velocity, eq (8)'s stuck step): a fair baseline; eq (7)-(8) as written is PRESETS["paper"]
    **COMMON_PARAMS,
    **DELAY_PARAMS,
}

# named compositions (PIDLaw.preset(name, **more)); a new one is one entry here
PRESETS = {
    "paper": {"friction_model": KARNOPP_MODEL, "friction_velocity": V_ESTIMATE, "stick_gain": 0.0,
              "breakaway_release": 0, "f_vd": 0.0, "stuck_velocity": 0, "hold_release": 0},
}


class PIDFeedback:
    """Eq (7): u_fb = Kc (Kp e + KD de + KI integral(e)), the integral with anti-windup."""

    CHOICES = ()

    @staticmethod
    def check(p, require):
        pass

    def __init__(self, p, t0):
        self.Kc = float(p["Kc"])
        self.gains = (float(p["Kp"]), float(p["KD"]), float(p["KI"]))
        self.integ = IntegralAction(p["u_max"])  # integral of e  [m s]

    def velocity_error(self, read, x_ref, v_hat, de):
        return de

    def force(self, t, e, de_d, v_ref, a_ref):
        Kp, KD, KI = self.gains
        return self.Kc * (Kp * e + KD * de_d + KI * self.integ.value), 0.0

    def commit(self, h, s):
        self.integ.commit(h, s)

    def get_state(self):
        return {"law": {"integral": self.integ.value}}

    def set_state(self, state):
        self.integ.value = state["law"]["integral"]


class PIDLaw(SampledLaw):
    """The model-based PID: ``PIDFeedback`` over the shared parts (common.py)."""

    PARAMS = PID_PARAMS
    NAME = "PIDController"
    PRESETS = PRESETS
    FEEDBACK = PIDFeedback
