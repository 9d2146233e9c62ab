"""The adaptive FAT controller, eqs (9)-(15) and Table 1, in the sign convention e = x_ref - x.

Plant model (9):  m x'' = Kc u - F_hat + f,   f = the lumped friction-model error and disturbance.
Control law (10): u = (1/Kc) [ m a_ref + F_hat - f_hat + k0 e + k1 de ],  e = x_ref - x_meas, de = v_ref - v_hat
Error dynamics:   e'' + (k1/m) e' + (k0/m) e = (f_hat - f)/m,  i.e.  E' = A E + b (f_hat - f)/Kc,
                  E = [e, de],  A = [[0, 1], [-k0/m, -k1/m]],  b = [0, Kc/m]
Approximation:    f_hat = W' Z,  Z a known function of the time and of the reference (``basis``):
    basis 0 "paper":       Z = F(t) = [1, sin(w t), cos(w t), ..., sin(8 w t), cos(8 w t)]  (17 terms),
                           w = 2 pi / T_basis, t counted from reset(t0): Table 1's law as published
    basis 1 "directional": Z = [F(t), c_d d(t)]  (18 terms), d(t) = the direction of the planned motion:
                           sgn(v_ref) once |v_ref| > v_dir, held through dwells and reversals until the
                           reference moves the other way faster than v_dir (0 before the first move);
                           the default (Q11 = 1.5e6, T_basis = 1000 s, c_d = 3, v_dir = 0.2 mm/s,
                           sigma_f = 0.001 1/s; Table 1's 0.1 is PAPER_PRESET's)
    velocity terms (directional basis, c_v > 0, opt-in): Z = [F(t), c_d d(t), c_v r+, c_v r-] (20 terms),
                           r = v_ref / v_nom clipped to [-1, 1], r+ = max(r, 0), r- = min(r, 0): one term per
                           direction, so a speed-dependent model error (the y driver's droop) is learned as
                           such and its share of f_hat vanishes when the reference stops
Update law (14):  W' = -Qf_inv Z b'P E - sigma_f W,    A'P + PA = -Q  (closed form, ``lyapunov_P``);
                  with n_norm > 0 the gradient is normalized, W' = -Qf_inv Z b'P E / max(1, |Z|^2 / n_norm)
                  - sigma_f W, so the adaptation's gain along Z, Qf_inv |Z|^2, never exceeds Qf_inv n_norm
                  (the velocity terms add up to c_v^2 to |Z|^2; docs/controllers.md);
                  directional basis: while eq (8)'s stuck branch replaces F_hat - f_hat (the slide at rest,
                  f_hat not applied, (10) not the applied law) only W' = -sigma_f W (no gradient step)

The minus sign in the update is the paper's (14) with E = x - x_d (its Table 1 writes -K'E in the control
law, which is that convention); docs/controllers.md derives it from V = E'PE + W~'W~/(Kc Qf_inv) and says
what each basis can represent.  F_hat is the Karnopp-modified LuGre estimate by default (friction_model
= 2, as the paper's FAT runs: "the LuGre friction model, eq. (8) is employed"), driven by the
reference-led velocity (friction_velocity = 1, common.py); in eq (8)'s stuck branches the whole friction
compensation F_hat - f_hat of (10) becomes the stuck friction (the actuating force), so f_hat does not
bias the rest position.

Sampled: f_hat(t_k) = W_k' Z_k uses the weights committed at t_k and Z_k = Z(t_k, d_k), d_k from v_ref(t_k)
and d_k-1 (so f_hat depends directly on the input v_ref); ``advance(h)`` integrates the update law over
[t_k, t_k + h] with Z and E held at t_k: W_k+1 = exp(-sigma_f h) W_k - h Qf_inv Z_k s_k, s_k = b'P E_k
(the sigma-decay exactly, the driving term by the rectangle rule), and commits d_k.
"""

import math

from fmu_common import paper
from .base import Param
from .common import COMMON_PARAMS, KARNOPP_MODEL, V_REFERENCE, SampledLaw
from .observer import LUGRE

N_BASIS = paper.FAT_TABLE1["n_basis"]  # 17 = 1 + 2 * 8: the time basis F(t)
N_HARMONICS = (N_BASIS - 1) // 2
PAPER_BASIS, DIRECTIONAL_BASIS = 0, 1
BASIS_NAMES = {PAPER_BASIS: "paper", DIRECTIONAL_BASIS: "directional"}
BASIS_SIZE = {PAPER_BASIS: N_BASIS, DIRECTIONAL_BASIS: N_BASIS + 1}
_T1 = paper.FAT_TABLE1

# The paper's law exactly as Table 1, eq (8) as published and the old defaults had it: FATLaw(**PAPER_PRESET)
PAPER_PRESET = {"basis": PAPER_BASIS, "Q11": 2.0e6, "T_basis": 100.0, "sigma_f": _T1["sigma_f"], "stick_gain": 0.0}

FAT_PARAMS = {
    "m": Param(_T1["m"], "kg", "Moving mass assumed by the controller", "positive"),
    "k0": Param(_T1["k0"], "N/m", "Position error gain k0 (A = [[0, 1], [-k0/m, -k1/m]])", "positive"),
    "k1": Param(_T1["k1"], "N.s/m", "Velocity error gain k1", "positive"),
    "Qf_inv": Param(_T1["Qf_inv"], "1", "Adaptation gain Qf^-1 (times the identity)", "nonneg"),
    # Table 1: 0.1 (the paper preset); 0.001: docs/controllers.md ("the sigma floor": the leak between moves)
    "sigma_f": Param(0.001, "1/s", "sigma-modification rate of the weights", "nonneg"),
    # Q: the Lyapunov weight, not given by the paper (docs/controllers.md); V = E'PE in N.V
    "Q11": Param(1.5e6, "V.kg/(m.s3)", "Lyapunov weight Q[0,0] (on e^2)", "positive"),
    "Q12": Param(0.0, "V.kg/(m.s2)", "Lyapunov weight Q[0,1] = Q[1,0]", "finite"),
    "Q22": Param(0.0, "V.kg/(m.s)", "Lyapunov weight Q[1,1] (on de^2)", "nonneg"),
    "T_basis": Param(1000.0, "s", "Period T of the Fourier basis (w = 2 pi / T)", "positive"),
    "basis": Param(DIRECTIONAL_BASIS, "", "Basis Z of f_hat = W'Z: 0 paper (Fourier series in t, 17 terms), "
                   "1 directional (the same and the direction term c_d d(t), 18 terms)", "basis"),
    "v_dir": Param(2.0e-4, "m/s",
                   "Reference speed above which the direction d(t) of the directional basis follows sgn(v_ref)",
                   "nonneg"),
    "c_d": Param(3.0, "1", "Amplitude c_d of the direction term c_d d(t) of the directional basis", "positive"),
    # 0: E = [e, v_ref - v_hat] in the update law; 1: [e, v_ref_hat - v_hat], the reference through the same
    # velocity filter as the encoder, so the filter's lag (14.8 ms times a_ref at f_v = 20 Hz) is not read as a
    # velocity error (docs/controllers.md, "The adaptation's velocity error"); the control law's k1 de is unchanged
    "de_filtered": Param(0, "", "Velocity error in the update law's s = b'P E: 0 v_ref - v_hat, 1 the reference "
                         "through the same velocity filter as the encoder reading, minus v_hat", "flag"),
    # opt-in (c_v = 0, n_norm = 0: off): docs/controllers.md, "Velocity terms and the normalized gradient"
    "c_v": Param(0.0, "1", "Amplitude c_v of the directional basis's two velocity terms c_v max(r, 0) and "
                 "c_v min(r, 0), r = v_ref / v_nom clipped to [-1, 1] (0 = no velocity terms)", "nonneg"),
    "v_nom": Param(5.0e-3, "m/s", "Reference speed at which the velocity terms saturate", "positive"),
    "n_norm": Param(0.0, "1", "Normalized gradient: the update's step is divided by max(1, |Z|^2 / n_norm) "
                    "(0 = plain gradient)", "nonneg"),
    "friction_model": Param(KARNOPP_MODEL, "", "Friction estimate F_hat: 0 none, 1 LuGre, 2 Karnopp-modified LuGre",
                            "model"),
    "friction_velocity": Param(V_REFERENCE, "", "Velocity driving the friction estimate: 0 v_hat, 1 reference-led",
                               "velocity"),
    **COMMON_PARAMS,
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


def fourier_basis(t, w):
    """Z(t) = [1, sin(w t), cos(w t), ..., sin(8 w t), cos(8 w t)] as a list (angle-addition recurrence)."""
    s1 = math.sin(w * t)
    c1 = math.cos(w * t)
    Z = [1.0, s1, c1]
    s, c = s1, c1
    for _ in range(N_HARMONICS - 1):
        s, c = s * c1 + c * s1, c * c1 - s * s1
        Z.append(s)
        Z.append(c)
    return Z


def direction(v_ref, d_prev, v_dir):
    """d(t): sgn(v_ref) once |v_ref| > v_dir, else the previous direction (held through dwells)."""
    if v_ref > v_dir:
        return 1.0
    if v_ref < -v_dir:
        return -1.0
    return d_prev


def directional_basis(t, w, d, c_d):
    """Z = [F(t), c_d d] (18 terms), F = fourier_basis(t, w), d the direction of the planned motion."""
    Z = fourier_basis(t, w)
    Z.append(c_d * d)
    return Z


def velocity_terms(v_ref, v_nom, c_v):
    """[c_v max(r, 0), c_v min(r, 0)], r = v_ref / v_nom clipped to [-1, 1]: one bounded term per direction."""
    r = v_ref / v_nom
    r = 1.0 if r > 1.0 else -1.0 if r < -1.0 else r
    return [c_v * r, 0.0] if r > 0.0 else [0.0, c_v * r]


class FATLaw(SampledLaw):
    PARAMS = FAT_PARAMS
    NAME = "FATController"

    def _check(self):
        p = self.p
        det = p["Q11"] * p["Q22"] - p["Q12"] ** 2
        self._require(det >= 0.0, "Q12", f"Q positive semi-definite: Q12^2 <= Q11 Q22 = {p['Q11'] * p['Q22']!r}",
                      p["Q12"])

    def _bind(self):
        p = self.p
        self.P = lyapunov_P(p["m"], p["k0"], p["k1"], p["Q11"], p["Q12"], p["Q22"])
        (_, P12), (_, P22) = self.P
        self._bP = [p["Kc"] / p["m"] * P12, p["Kc"] / p["m"] * P22]  # b'P: s = bP[0] e + bP[1] de
        self._m, self._k0, self._k1 = float(p["m"]), float(p["k0"]), float(p["k1"])
        self._gamma = float(p["Qf_inv"])
        self._sigma = float(p["sigma_f"])
        self._w = 2.0 * math.pi / float(p["T_basis"])
        self._basis = int(p["basis"])
        self._v_dir = float(p["v_dir"])
        self._c_d = float(p["c_d"])
        # the velocity terms: only with the directional basis (the paper's basis stays Table 1's)
        self._c_v = float(p["c_v"]) if self._basis != PAPER_BASIS else 0.0
        self._v_nom = float(p["v_nom"])
        self._n_norm = float(p["n_norm"])
        self._n = BASIS_SIZE[self._basis] + (2 if self._c_v > 0.0 else 0)
        self.W = [0.0] * self._n
        self.d = 0.0  # committed direction of the planned motion (directional basis)
        self._Z = None
        self._d_k = 0.0
        self._v_ref = 0.0
        self.s = 0.0

    def compute(self, t, x_meas, x_ref, v_ref, a_ref):
        self._v_ref = v_ref  # the directional basis reads it in _feedback
        return super().compute(t, x_meas, x_ref, v_ref, a_ref)

    def _basis_at(self, t, d):
        if self._basis == PAPER_BASIS:
            return fourier_basis(t - self.t0, self._w)
        Z = directional_basis(t - self.t0, self._w, d, self._c_d)
        if self._c_v > 0.0:
            Z.extend(velocity_terms(self._v_ref, self._v_nom, self._c_v))
        return Z

    def _feedback(self, t, e, de, a_ref):
        self._d_k = direction(self._v_ref, self.d, self._v_dir) if self._basis != PAPER_BASIS else self.d
        Z = self._basis_at(t, self._d_k)
        W = self.W
        f_hat = 0.0
        for i in range(self._n):
            f_hat += W[i] * Z[i]
        self._Z = Z
        return self._m * a_ref + self._k0 * e + self._k1 * self.de_d, f_hat

    def _commit(self, h, t, e, de, u):
        Z = self._Z if self._Z is not None else self._basis_at(t, self._d_k)  # after set_state
        s = self._bP[0] * e + self._bP[1] * de
        self.s = s
        decay = math.exp(-self._sigma * h)
        g = h * self._gamma * s
        if self._n_norm > 0.0:
            zz = 0.0
            for z in Z:
                zz += z * z
            if zz > self._n_norm:
                g *= self._n_norm / zz  # the normalized gradient: gain along Z at most Qf_inv n_norm
        if self._basis != PAPER_BASIS and self.pending is not None and self.pending[6] != LUGRE:
            # eq (8)'s stuck branches: the applied command is not (10) (F_hat - f_hat is replaced by the
            # stuck friction C, so f_hat has no effect on the slide) and the error equation the gradient
            # is derived from does not hold there: no gradient step, only the sigma decay
            g = 0.0
        W = self.W
        for i in range(self._n):
            W[i] = decay * W[i] - g * Z[i]
        self.d = self._d_k

    def _state(self):
        return {"W": list(self.W), "s": self.s, "d": self.d, "d_k": self._d_k, "v_ref": self._v_ref}

    def _load(self, s):
        self.W = [float(w) for w in s["W"]]
        self.s = s["s"]
        self.d = float(s["d"])
        self._d_k = float(s["d_k"])
        self._v_ref = float(s.get("v_ref", 0.0))
        self._Z = None
