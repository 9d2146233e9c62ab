"""Model-based PID of eq (7) with the three friction compensations of the paper.

    u = clip( Kp e + KD de + KI integral(e)  +  F_hat / Kc ,  u_max ),   e = x_ref - x_meas, de = v_ref - v_hat

F_hat by ``friction_model``: 0 none, 1 the LuGre observer, 2 the Karnopp-modified LuGre of eq (8)
(observer.py); v_hat from the velocity filter (velocity.py).  The integral is a plain rectangle rule
over each step, frozen while the command is saturated in the direction of e (anti-windup).
Gains default to the paper's (paper.PID_GAINS: 1e4 V/m, 7 V s/m, 0.2 V/(m s)).
"""

from fmu_common import paper
from .base import Param
from .common import COMMON_PARAMS, KARNOPP_MODEL, V_ESTIMATE, SampledLaw

PID_PARAMS = {
    "Kp": Param(paper.PID_GAINS["Kp"], "V/m", "Proportional gain", "nonneg"),
    "KD": Param(paper.PID_GAINS["KD"], "V.s/m", "Derivative gain", "nonneg"),
    "KI": Param(paper.PID_GAINS["KI"], "V/(m.s)", "Integral gain", "nonneg"),
    "friction_model": Param(KARNOPP_MODEL, "", "Friction compensation: 0 none, 1 LuGre, 2 Karnopp-modified LuGre",
                            "model"),
    "friction_velocity": Param(V_ESTIMATE, "", "Velocity driving the friction estimate: 0 v_hat, 1 reference-led",
                               "velocity"),
    **COMMON_PARAMS,
    # eq (8) as published: with the PID's v_hat-driven observer the stuck step starts a limit cycle at rest on
    # plants whose static friction is below the model's (docs/controllers.md, "The stuck step")
    "stick_gain": Param(0.0, "1", "Stuck branch of eq (8): fraction of the way to the observer's presliding force "
                        "for the error e taken per sample (0 = eq (8) as published)", "nonneg"),
}


class PIDLaw(SampledLaw):
    PARAMS = PID_PARAMS
    NAME = "PIDController"

    def _bind(self):
        p = self.p
        self._gains = (float(p["Kp"]), float(p["KD"]), float(p["KI"]))
        self.integral = 0.0  # integral of e  [m s]

    def _feedback(self, t, e, de, a_ref):
        Kp, KD, KI = self._gains
        return self._Kc * (Kp * e + KD * self.de_d + KI * self.integral), 0.0

    def _commit(self, h, t, e, de, u):
        # anti-windup: no integration while the command is pinned at the limit in the direction of e
        if abs(u) >= self._umax and u * e > 0.0:
            return
        self.integral += e * h

    def _state(self):
        return {"integral": self.integral}

    def _load(self, s):
        self.integral = s["integral"]
