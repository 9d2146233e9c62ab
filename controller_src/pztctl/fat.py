"""The adaptive FAT controller, eqs (9)-(15) and Table 1, in the sign convention e = x_ref - x.

Plant model (9):  m x'' = Kc u - F_hat + f,   f = the lumped friction-model error and disturbance.
Control law (10): u = (1/Kc) [ m a_ref + F_hat - f_hat + k0 e + k1 de ],  e = x_ref - x_meas, de = v_ref - v_hat
Error dynamics:   e'' + (k1/m) e' + (k0/m) e = (f_hat - f)/m,  i.e.  E' = A E + b (f_hat - f)/Kc,
                  E = [e, de],  A = [[0, 1], [-k0/m, -k1/m]],  b = [0, Kc/m]
Approximation:    f_hat = W' Z,  Z a known function of the time and of the reference (``basis``: 0 paper,
                  Table 1's Fourier series in t; 1 directional, with the direction of the planned motion and,
                  c_v > 0, two velocity terms: adaptation.py)
Update law (14):  W' = -Qf_inv Z b'P E - sigma_f W,    A'P + PA = -Q  (closed form, ``lyapunov_P``); the gradient
                  rule (plain, or normalized by n_norm), its freeze in eq (8)'s stuck branches (directional
                  bases) and the velocity error in E (de_filtered): adaptation.py

The minus sign in the update is the paper's (14) with E = x - x_d (its Table 1 writes -K'E in the control
law, which is that convention); docs/controllers.md derives it from V = E'PE + W~'W~/(Kc Qf_inv) and says
what each basis can represent.  F_hat is the Karnopp-modified LuGre estimate by default (friction_model
= 2, as the paper's FAT runs: "the LuGre friction model, eq. (8) is employed"), driven by the
reference-led velocity (friction_velocity = 1, friction.py); in eq (8)'s stuck branches the whole friction
compensation F_hat - f_hat of (10) becomes the stuck friction (the actuating force), so f_hat does not
bias the rest position.

Sampled: f_hat(t_k) = W_k' Z_k uses the weights committed at t_k and Z_k = Z(t_k, d_k), d_k from v_ref(t_k)
and d_k-1 (so f_hat depends directly on the input v_ref); ``advance(h)`` integrates the update law over
[t_k, t_k + h] with Z and E held at t_k: W_k+1 = exp(-sigma_f h) W_k - h Qf_inv Z_k s_k, s_k = b'P E_k
(the sigma-decay exactly, the driving term by the rectangle rule), and commits d_k.  Each weight is then
projected onto |W_i| <= Kc u_max, the drive's whole force: a term that alone asks for more than the command
can give is of no use to (10), and an absurd but finite sample (x_meas = 1e200 m) no longer leaves weights of
1e202 N that the sigma decay takes years to forget (docs/controllers.md, "The weights' box").

The law as a composition (common.py): ``FATFeedback`` (10) + (14) over adaptation.py's BASIS,
VELOCITY_TERMS, GRADIENT and UPDATE_ERROR; ``PRESETS["paper"]`` (= PAPER_PRESET) is Table 1's law.
"""

import math

from fmu_common import paper
from .adaptation import (BASIS, DIRECTION_BASIS, GRADIENT, N_BASIS, PAPER_BASIS, UPDATE_ERROR, VELOCITY_TERMS,
                         direction, directional_basis, fourier_basis, velocity_terms)
from .base import Param
from .common import COMMON_PARAMS, IntegralAction, SampledLaw
from .delay import DELAY_PARAMS
from .friction import KARNOPP_MODEL
from .handover import HANDOVER, INTEGRAL
from .movelearn import ADAPTATION, MOVE_PARAMS, MOVE_TABLE, move_table

__all__ = ["FATLaw", "FATFeedback", "FAT_PARAMS", "N_BASIS", "PAPER_PRESET", "PRESETS", "direction",
           "directional_basis", "fourier_basis", "lyapunov_P", "velocity_terms"]

_T1 = paper.FAT_TABLE1

# The paper's law exactly as Table 1 and eq (8) as published: FATLaw(**PAPER_PRESET).  Every part that differs
# from the published law in the defaults is pinned here (the Fourier basis, Table 1's Qf_inv and sigma_f, the update
# with the control law's v_ref - v_hat, the shared velocity estimate in the damping term, eq (8)'s own stuck step and
# stuck test; the Fourier basis has no move table, movelearn.py)
PAPER_PRESET = {"basis": PAPER_BASIS, "Q11": 2.0e6, "T_basis": 100.0, "sigma_f": _T1["sigma_f"], "stick_gain": 0.0,
                "Qf_inv": _T1["Qf_inv"], "de_filtered": 0, "f_vd": 0.0, "stuck_velocity": 0,
                "breakaway_release": 0, "hold_release": 0}
# named compositions (FATLaw.preset(name, **more)); a new one is one entry here
PRESETS = {"paper": PAPER_PRESET}

FAT_PARAMS = {
    "m": Param(_T1["m"], "kg", "Moving mass assumed by the controller", "positive"),
    "k0": Param(_T1["k0"], "N/m", "Position error gain k0 (A = [[0, 1], [-k0/m, -k1/m]])", "positive"),
    "k1": Param(_T1["k1"], "N.s/m", "Velocity error gain k1", "positive"),
    # 0: no integral action (the paper's law (10)); > 0 adds ki int e to the feedback, the PID's integral with its
    # anti-windup (common.py, IntegralAction); docs/controllers.md, "The integral action"
    "ki": Param(0.0, "N/(m.s)", "Integral gain ki: the feedback k0 e + k1 de + ki integral(e)", "nonneg"),
    # 0: off (opt-in, measured, not adopted); > 0 (needs ki > 0 and basis 2): while the reference moves in the
    # direction d, the integral's force ki int e is handed to that direction's memory f_hat(d) at this rate,
    # bumplessly (docs/controllers.md, "Learning from the integral"; handover.py)
    "integral_to_memory": Param(0.0, "1/s", "Rate at which the integral's force is handed over to the moving "
                                "direction's learned f_hat (0 = off; rate x step >= 1: all of it each step)",
                                "nonneg"),
    # 100 (Table 1: 10): with the direction basis a learning rate per direction lambda = Qf_inv (1 + c_d^2) Kc Q11 /
    # (2 k0^2) = 2.3 /s at c_d = 1, which leaves the y loop mode 70 % of its damping (docs/controllers.md, "The rate")
    "Qf_inv": Param(100.0, "1", "Adaptation gain Qf^-1 (times the identity)", "nonneg"),
    # Table 1: 0.1 (the paper preset); 0.001: docs/controllers.md ("the sigma floor": the leak between moves)
    "sigma_f": Param(0.001, "1/s", "sigma-modification rate of the weights", "nonneg"),
    # Q: the Lyapunov weight, not given by the paper (docs/controllers.md); V = E'PE in N.V
    "Q11": Param(1.5e6, "V.kg/(m.s3)", "Lyapunov weight Q[0,0] (on e^2)", "positive"),
    "Q12": Param(0.0, "V.kg/(m.s2)", "Lyapunov weight Q[0,1] = Q[1,0]", "finite"),
    "Q22": Param(0.0, "V.kg/(m.s)", "Lyapunov weight Q[1,1] (on de^2)", "nonneg"),
    "T_basis": Param(1000.0, "s", "Period T of the Fourier basis (w = 2 pi / T)", "positive"),
    # 2: Z = [1, c_d d], what a scaled Coulomb and static friction leaves (docs/controllers.md, "The direction basis")
    "basis": Param(DIRECTION_BASIS, "", "Basis Z of f_hat = W'Z: 0 paper (Fourier series in t, 17 terms), "
                   "1 directional (the same and the direction term c_d d(t), 18 terms), 2 direction (1 and c_d d(t))",
                   "basis"),
    "v_dir": Param(2.0e-4, "m/s",
                   "Reference speed above which the direction d(t) of the directional basis follows sgn(v_ref)",
                   "nonneg"),
    # 1: no transfer between the directions (rho = (c_d^2 - 1)/(c_d^2 + 1) = 0), a separate memory per direction:
    # the only value that makes the first move back no worse than the frozen law's in every family of
    # per-direction friction change (docs/controllers.md, "The direction basis")
    "c_d": Param(1.0, "1", "Amplitude c_d of the direction term c_d d(t) of the directional basis", "positive"),
    # 0: E = [e, v_ref - v_hat] in the update law; 1: [e, v_ref_hat - v_hat], the reference through the same
    # velocity filter as the encoder, so the filter's lag (14.8 ms times a_ref at f_v = 20 Hz) is not read as a
    # velocity error (docs/controllers.md, "The adaptation's velocity error"); the control law's k1 de is unchanged
    "de_filtered": Param(1, "", "Velocity error in the update law's s = b'P E: 0 v_ref - v_hat, 1 the reference "
                         "through the same velocity filter as the encoder reading, minus v_hat", "flag"),
    # opt-in (c_v = 0, n_norm = 0: off): docs/controllers.md, "Velocity terms and the normalized gradient"
    "c_v": Param(0.0, "1", "Amplitude c_v of the directional basis's two velocity terms c_v max(r, 0) and "
                 "c_v min(r, 0), r = v_ref / v_nom clipped to [-1, 1] (0 = no velocity terms)", "nonneg"),
    "v_nom": Param(5.0e-3, "m/s", "Reference speed at which the velocity terms saturate", "positive"),
    "n_norm": Param(0.0, "1", "Normalized gradient: the update's step is divided by max(1, |Z|^2 / n_norm) "
                    "(0 = plain gradient)", "nonneg"),
    "friction_model": Param(KARNOPP_MODEL, "", "Friction estimate F_hat: 0 none, 1 LuGre, 2 Karnopp-modified LuGre",
                            "model"),
    # the move table (move_gain = 0.5; 0 = off), a feedforward per direction indexed by the time since the move
    # began, learned from the law's feedback after each move (docs/controllers.md, "The move table"; movelearn.py)
    **MOVE_PARAMS,
    **COMMON_PARAMS,
    **DELAY_PARAMS,
}


def lyapunov_P(m, k0, k1, Q11, Q12, Q22):
    """P solving A'P + PA = -Q for A = [[0, 1], [-k0/m, -k1/m]], in closed form; ((P11, P12), (P12, P22)).

    With a0 = k0/m, a1 = k1/m the three distinct entries of A'P + PA + Q = 0 read
        (1,1): -2 a0 P12 + Q11 = 0              ->  P12 = Q11 / (2 a0)
        (2,2): 2 P12 - 2 a1 P22 + Q22 = 0       ->  P22 = (2 P12 + Q22) / (2 a1)
        (1,2): P11 - a1 P12 - a0 P22 + Q12 = 0  ->  P11 = a1 P12 + a0 P22 - Q12
    (no scipy: it is not bundled into the FMUs).  P > 0 whenever Q >= 0, Q11 > 0 and k0, k1, m > 0.
    """
    a0 = k0 / m
    a1 = k1 / m
    P12 = Q11 / (2.0 * a0)
    P22 = (2.0 * P12 + Q22) / (2.0 * a1)
    P11 = a1 * P12 + a0 * P22 - Q12
    return ((P11, P12), (P12, P22))


class FATFeedback:
    """Control law (10) with f_hat = W'Z, and update law (14): the FAT's own part of the composition."""

    CHOICES = (BASIS, VELOCITY_TERMS, GRADIENT, UPDATE_ERROR, INTEGRAL, HANDOVER, ADAPTATION, MOVE_TABLE)

    @staticmethod
    def check(p, require):
        det = p["Q11"] * p["Q22"] - p["Q12"] ** 2
        require(det >= 0.0, "Q12", f"Q positive semi-definite: Q12^2 <= Q11 Q22 = {p['Q11'] * p['Q22']!r}", p["Q12"])
        HANDOVER.part(p).check(p, require)
        move_table(p).check(p, require)

    def __init__(self, p, t0):
        self.t0 = t0
        self.P = lyapunov_P(p["m"], p["k0"], p["k1"], p["Q11"], p["Q12"], p["Q22"])
        (_, P12), (_, P22) = self.P
        self.bP = [p["Kc"] / p["m"] * P12, p["Kc"] / p["m"] * P22]  # b'P: s = bP[0] e + bP[1] de
        self.m, self.k0, self.k1, self.ki = float(p["m"]), float(p["k0"]), float(p["k1"]), float(p["ki"])
        self.integ = IntegralAction(p["u_max"])
        self.handover = HANDOVER.part(p)(p)
        self.move = move_table(p)(p)
        self.gamma = float(p["Qf_inv"])
        self.w_max = float(p["Kc"]) * float(p["u_max"])  # the weights' box |W_i| <= Kc u_max [N]
        self.sigma = float(p["sigma_f"])
        self._decay_h = self._decay = None
        self.basis = BASIS.part(p)(p)
        self.gradient = self.basis.STUCK(GRADIENT.part(p)(p))
        self.error = UPDATE_ERROR.part(p)(p)
        self.n = self.basis.size
        self.W = [0.0] * self.n
        self.d = 0.0  # committed direction of the planned motion (directional basis)
        self.d_k = 0.0  # the direction of the computed sample
        self.Z = None  # the basis at the computed sample
        self.s = 0.0

    def velocity_error(self, read, x_ref, v_hat, de):
        return self.error(read, x_ref, v_hat, de)

    def force(self, t, e, de_d, v_ref, a_ref):
        self.d_k = self.basis.direction(v_ref, self.d)
        Z = self.basis(t - self.t0, self.d_k, v_ref)
        W = self.W
        f_hat = 0.0
        for i in range(self.n):
            f_hat += W[i] * Z[i]
        self.Z = Z
        f_hat -= self.move.feedforward(v_ref, self.k0 * e + self.k1 * de_d + self.ki * self.integ.value)
        return self.m * a_ref + self.k0 * e + self.k1 * de_d + self.ki * self.integ.value, f_hat

    def commit(self, h, s):
        Z = self.Z if self.Z is not None else self.basis(s.t - self.t0, self.d_k, s.v_ref)  # after set_state
        sk = self.bP[0] * s.e + self.bP[1] * s.de
        self.s = sk
        if h != self._decay_h:  # exp(-sigma_f h) kept for the last h (the same float)
            self._decay_h, self._decay = h, math.exp(-self.sigma * h)
        decay = self._decay
        g = self.gradient(h * self.gamma * sk, Z, s.branch)
        W = self.W
        w_max = self.w_max
        for i in range(self.n):
            w = decay * W[i] - g * Z[i]
            W[i] = w if -w_max <= w <= w_max else w_max if w > 0.0 else -w_max
        self.d = self.d_k
        self.error.advance(h)
        self.integ.commit(h, s)
        self.handover.commit(h, s, self.d_k, Z, self.integ, W)
        self.move.commit(h, s)

    def get_state(self):
        return {"law": {"W": list(self.W), "s": self.s, "d": self.d, "d_k": self.d_k,
                        "integral": self.integ.value},
                "filter_r": self.error.get_state(), "move": self.move.get_state()}

    def set_state(self, state):
        s = state["law"]
        self.W = [float(w) for w in s["W"]]
        self.s = s["s"]
        self.d = float(s["d"])
        self.d_k = float(s["d_k"])
        self.integ.value = float(s["integral"])
        self.error.set_state(state["filter_r"])
        self.move.set_state(state.get("move"))
        self.Z = None


class FATLaw(SampledLaw):
    """The adaptive FAT: ``FATFeedback`` over the shared parts (common.py); FATLaw.preset("paper") is Table 1's."""

    PARAMS = FAT_PARAMS
    NAME = "FATController"
    PRESETS = PRESETS
    FEEDBACK = FATFeedback

    # the adaptation's states, read (and set, by tests) as the law's own
    W = property(lambda self: self.feedback.W, lambda self, W: setattr(self.feedback, "W", W))
    d = property(lambda self: self.feedback.d, lambda self, d: setattr(self.feedback, "d", d))
    s = property(lambda self: self.feedback.s)
    P = property(lambda self: self.feedback.P)
