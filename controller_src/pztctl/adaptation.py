"""The FAT's function approximation f_hat = W'Z and update law (14), as parts (fat.py composes them).

Basis (``BASIS``, by ``basis``; ``VELOCITY_TERMS`` by c_v inside the directional one): Z, a known function of
the time and of the reference:
    basis 0 "paper" ``FourierBasis``:  Z = F(t) = [1, sin(w t), cos(w t), ..., sin(8 w t), cos(8 w t)]  (17 terms),
                           w = 2 pi / T_basis, t counted from reset(t0): Table 1's law as published
    basis 1 "directional" ``DirectionalBasis``: Z = [F(t), c_d d(t)]  (18 terms), d(t) = the direction of the
                           planned motion: sgn(v_ref) once |v_ref| > v_dir, held through dwells and reversals
                           until the reference moves the other way faster than v_dir (0 before the first move)
    basis 2 "direction" ``DirectionBasis``, the default: Z = [1, c_d d(t)] (2 terms): a common mode and the
                           direction term, constant within a move (c_d = 1: a memory per direction, v_dir = 0.2 mm/s)
    velocity terms (directional basis, c_v > 0, opt-in) ``VelocityTerms``: Z = [F(t), c_d d(t), c_v r+, c_v r-]
                           (20 terms), r = v_ref / v_nom clipped to [-1, 1], r+ = max(r, 0), r- = min(r, 0): one
                           term per direction, so a speed-dependent model error (the y driver's droop) is learned
                           as such and its share of f_hat vanishes when the reference stops
Update law (14):  W' = -Qf_inv Z b'P E - sigma_f W,    A'P + PA = -Q  (closed form: fat.lyapunov_P);
    gradient rule (``GRADIENT``, by n_norm): ``PlainGradient`` (n_norm = 0), or ``NormalizedGradient``,
                  W' = -Qf_inv Z b'P E / max(1, |Z|^2 / n_norm) - sigma_f W, so the adaptation's gain along Z,
                  Qf_inv |Z|^2, never exceeds Qf_inv n_norm (the velocity terms add up to c_v^2 to |Z|^2;
                  docs/controllers.md);
    in eq (8)'s stuck branches (the basis's ``STUCK``): the paper's basis keeps Table 1's update in every
                  branch (``EveryBranch``); the directional bases, while eq (8)'s stuck branch replaces
                  F_hat - f_hat (the slide at rest, f_hat not applied, (10) not the applied law), take only
                  W' = -sigma_f W (no gradient step: ``FrozenWhenStuck``)
    E = [e, de]: de by ``UPDATE_ERROR`` (de_filtered): 0 ``ControlVelocityError``, v_ref - v_hat as the control
                  law's; 1 ``FilteredReferenceError``, v_ref_hat - v_hat, v_ref_hat = x_ref through a velocity
                  filter like the encoder's (bandwidth f_v), so the filter's lag (14.8 ms times a_ref at
                  f_v = 20 Hz) is not read as a velocity error (docs/controllers.md, "The adaptation's velocity
                  error"); the control law's k1 de is unchanged.
"""

import math

from fmu_common import paper
from .base import Choice, NoState, positive
from .observer import LUGRE
from .velocity import OwnFilter

N_BASIS = paper.FAT_TABLE1["n_basis"]  # 17 = 1 + 2 * 8: the time basis F(t)
N_HARMONICS = (N_BASIS - 1) // 2
PAPER_BASIS, DIRECTIONAL_BASIS, DIRECTION_BASIS = 0, 1, 2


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


# -- the update law's behaviour in eq (8)'s stuck branches ----------------------------------------------------
class EveryBranch:
    """Table 1's update in every branch of eq (8) (the paper's basis)."""

    def __init__(self, rule):
        self.rule = rule

    def __call__(self, g, Z, branch):
        return self.rule(g, Z)


class FrozenWhenStuck(EveryBranch):
    """Eq (8)'s stuck branches: the applied command is not (10) (F_hat - f_hat is replaced by the stuck
    friction C, so f_hat has no effect on the slide) and the error equation the gradient is derived from
    does not hold there: no gradient step, only the sigma decay (the directional bases)."""

    def __call__(self, g, Z, branch):
        return self.rule(g, Z) if branch == LUGRE else 0.0


# -- the basis ---------------------------------------------------------------------------------------------
class NoVelocityTerms:
    """c_v = 0: no velocity terms."""

    NAME = "no velocity terms"
    USES = ()
    SIZE = 0

    def __init__(self, p):
        pass

    def extend(self, Z, v_ref):
        pass


class VelocityTerms(NoVelocityTerms):
    """c_v > 0: [c_v r+, c_v r-] appended to the directional basis (``velocity_terms``)."""

    NAME = "velocity terms"
    USES = ("v_nom",)
    SIZE = 2

    def __init__(self, p):
        self.v_nom, self.c_v = float(p["v_nom"]), float(p["c_v"])

    def extend(self, Z, v_ref):
        Z.extend(velocity_terms(v_ref, self.v_nom, self.c_v))


VELOCITY_TERMS = Choice("c_v", {False: NoVelocityTerms, True: VelocityTerms}, owns=("v_nom",), key=positive)


class FourierBasis:
    """basis = 0: F(t), Table 1's.  ``direction(v_ref, d)`` the sample's d_k (none here: d stays 0);
    ``__call__(t, d, v_ref)`` Z at t (counted from t0) for the direction d."""

    NAME = "paper"
    USES = ("T_basis",)
    STUCK = EveryBranch

    def __init__(self, p):
        self.w = 2.0 * math.pi / float(p["T_basis"])
        self.size = N_BASIS

    def direction(self, v_ref, d):
        return d

    def __call__(self, t, d, v_ref):
        return fourier_basis(t, self.w)


class DirectionalBasis(FourierBasis):
    """basis = 1: [F(t), c_d d(t)] and, with c_v > 0, the two velocity terms."""

    NAME = "directional"
    USES = ("T_basis", "v_dir", "c_d", "c_v", "v_nom")
    STUCK = FrozenWhenStuck

    def __init__(self, p):
        super().__init__(p)
        self.v_dir, self.c_d = float(p["v_dir"]), float(p["c_d"])
        self.terms = VELOCITY_TERMS.part(p)(p)
        self.size = N_BASIS + 1 + self.terms.SIZE

    def direction(self, v_ref, d):
        return direction(v_ref, d, self.v_dir)

    def __call__(self, t, d, v_ref):
        Z = directional_basis(t, self.w, d, self.c_d)
        self.terms.extend(Z, v_ref)
        return Z


class DirectionBasis(DirectionalBasis):
    """basis = 2, the default: Z = [1, c_d d(t)] and, with c_v > 0, the two velocity terms.

    What a scaled Coulomb and static friction leaves, f = F_hat - F = -(s_d - 1) g_d d, is a function of the
    direction of motion alone, constant over a move (speed-independent above vs), and {1, d} spans every such
    function.  A Fourier series in t adds nothing over a run but common-mode gain (with T_basis = 1000 s it is a
    constant vector, |F|^2 = 9), which takes half of a lesson learned in one direction into the common mode, so
    the opposite move starts at f_hat = 0.  With Z = [1, c_d d] a lesson L at d = +1 goes L/(1 + c_d^2) into the
    common weight and c_d^2 L/(1 + c_d^2) into the direction's: at d = -1 the weights predict -rho L, rho =
    (c_d^2 - 1)/(c_d^2 + 1): 0 at the default c_d = 1, each direction its own memory (0.8 at c_d = 3;
    docs/controllers.md, "The direction basis")."""

    NAME = "direction"
    USES = ("v_dir", "c_d", "c_v", "v_nom")

    def __init__(self, p):
        self.v_dir, self.c_d = float(p["v_dir"]), float(p["c_d"])
        self.terms = VELOCITY_TERMS.part(p)(p)
        self.size = 2 + self.terms.SIZE

    def __call__(self, t, d, v_ref):
        Z = [1.0, self.c_d * d]
        self.terms.extend(Z, v_ref)
        return Z


BASIS = Choice("basis", {PAPER_BASIS: FourierBasis, DIRECTIONAL_BASIS: DirectionalBasis,
                         DIRECTION_BASIS: DirectionBasis},
               owns=("T_basis", "v_dir", "c_d", "c_v", "v_nom"))


# -- the gradient rule --------------------------------------------------------------------------------------
class PlainGradient:
    """n_norm = 0: the gradient step g = h Qf_inv s as it is."""

    def __init__(self, p):
        pass

    def __call__(self, g, Z):
        return g


class NormalizedGradient(PlainGradient):
    """n_norm > 0: g divided by max(1, |Z|^2 / n_norm), so the gain along Z is at most Qf_inv n_norm."""

    def __init__(self, p):
        self.n_norm = float(p["n_norm"])

    def __call__(self, g, Z):
        zz = 0.0
        for z in Z:
            zz += z * z
        if zz > self.n_norm:
            g *= self.n_norm / zz
        return g


GRADIENT = Choice("n_norm", {False: PlainGradient, True: NormalizedGradient}, key=positive)


# -- the update law's velocity error -------------------------------------------------------------------------
class ControlVelocityError(NoState):
    """de_filtered = 0: E = [e, v_ref - v_hat], the control law's de."""

    def __call__(self, read, x_ref, v_hat, de):
        return de

    def advance(self, h):
        pass


class FilteredReferenceError(OwnFilter):
    """de_filtered = 1: E = [e, v_ref_hat - v_hat], the reference through the shared filter's bandwidth f_v:
    lag against lag."""

    def __init__(self, p):
        super().__init__(p["f_v"])

    def __call__(self, read, x_ref, v_hat, de):
        return read(self.filter, x_ref)[1] - v_hat  # the error's velocity as the filter sees it


UPDATE_ERROR = Choice("de_filtered", {0: ControlVelocityError, 1: FilteredReferenceError})
