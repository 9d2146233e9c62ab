"""The controllers' friction estimate: a LuGre observer and the Karnopp modification of eq (8).

LuGre observer (the canonical model, lugre.py, driven by the controller's velocity estimate v):

    dz/dt = v - sigma0 |v| z / g(v),   F_hat = sigma0 z + sigma1 dz/dt + sigma2 v,
    g(v)  = Fc + (Fs - Fc) exp(-(v / vs)^2),  with Fc, Fs, vs, sigma2 of the direction sgn(v).

Between samples v is held (zero-order hold, like everything a sampled controller sees), and with v
constant the bristle equation is linear with the constant rate a = sigma0 |v| / g(v), so ``advance``
uses its exact solution z(t + h) = z_ss + (z - z_ss) exp(-a h), z_ss = sgn(v) g(v) / sigma0.  That is
unconditionally stable (a h reaches ~10 at 10 mm/s: explicit Euler would explode) and keeps the
known invariant |z| <= Fs / sigma0.

Karnopp modification, eq (8), in this project's sign convention (F_hat opposes the motion and is
*added* to the command, see docs/controllers.md):

    |v| < delta and |e| > phi:  C = u_act                   if |u_act| <  f_max   (branch STICK)
                                C = f_max sgn(u_act)        if |u_act| >= f_max   (branch SATURATED)
    otherwise                   F_hat = the LuGre estimate                       (branch LUGRE)

u_act = Kc u(t_k-1) is the actuating force applied over the last step (the paper's "u = Kc u_hat"):
while the slide sticks, static friction balances the applied force up to f_max (Karnopp's stick
model), so that is the friction to compensate.  C replaces the controller's whole friction
compensation (for the FAT F_hat - f_hat, for the PID F_hat).  Because u_act contains the previous C,
the stuck branch integrates the rest of the control law sample by sample until the slide breaks away:
the integral action that takes the slide the last micrometres.  The paper's third case says
"|e| < phi"; the case it leaves out (|v| >= delta with |e| > phi: the slide is moving) is LuGre too.
While a stuck branch is active the observer's bristles are set to carry F_hat (``hold``), so the
return to the LuGre branch is bumpless.

The stuck step (``stick_gain``, friction.py).  Eq (8) adds the law's feedback to C every sample (k0 e for
the FAT): against a slide in presliding, whose stiffness runs from about sigma0 (unloading) to nearly
zero (close to break-away), that is far too slow one way and enough the other.  The observer's own
model says which force holds the slide at the reference: the presliding force after the displacement
e from a slide at rest carrying C (``presliding_force``, the bristle equation at |v| << vs).  The step
is the larger of the law's feedback and stick_gain times the distance to that force; it never asks for
more than the model's static friction, beyond which eq (8)'s own integration takes over.
"""

import math

from fmu_common import lugre, paper
from .base import Param

LUGRE = 0
STICK = 1
SATURATED = 2
BRANCHES = {LUGRE: "LuGre", STICK: "stick (-u)", SATURATED: "saturated (-f_max sgn u)"}

_X = paper.X_IDENTIFIED

# sigma0, sigma1: not identified by the paper (a steady-state fit cannot see them).  The controller's own
# nominal values: a presliding range of about 3 um at the larger static friction (0.77 N / 3.1 um),
# sigma1 = sqrt(sigma0 m) with Table 1's m.  They are deliberately not the plant's (2e5 N/m, 169 N s/m):
# docs/controllers.md says what they do in the loop and what else was tried.
SIGMA0_DEFAULT = 2.5e5  # N/m
SIGMA1_DEFAULT = 189.0  # N s/m

OBSERVER_PARAMS = {
    "sigma0": Param(SIGMA0_DEFAULT, "N/m", "Observer LuGre bristle stiffness", "positive"),
    "sigma1": Param(SIGMA1_DEFAULT, "N.s/m", "Observer LuGre bristle damping", "nonneg"),
    "Fc_pos": Param(_X["pos"]["alpha0"], "N", "Observer Coulomb friction, v > 0", "positive"),
    "Fs_pos": Param(_X["pos"]["alpha0"] + _X["pos"]["alpha1"], "N", "Observer static friction, v > 0", "positive"),
    "vs_pos": Param(_X["pos"]["vs"], "m/s", "Observer Stribeck velocity, v > 0", "positive"),
    "sigma2_pos": Param(_X["pos"]["sigma2"], "N.s/m", "Observer viscous friction, v > 0", "nonneg"),
    "Fc_neg": Param(_X["neg"]["alpha0"], "N", "Observer Coulomb friction magnitude, v < 0", "positive"),
    "Fs_neg": Param(_X["neg"]["alpha0"] + _X["neg"]["alpha1"], "N", "Observer static friction magnitude, v < 0",
                    "positive"),
    "vs_neg": Param(_X["neg"]["vs"], "m/s", "Observer Stribeck velocity, v < 0", "positive"),
    "sigma2_neg": Param(_X["neg"]["sigma2"], "N.s/m", "Observer viscous friction, v < 0", "nonneg"),
}

# Karnopp window: delta = 2 encoder quanta per sample (0.08 mm/s, below both Stribeck velocities);
# phi = half an encoder quantum (acts on any non-zero encoder error); f_max = the larger identified
# static friction.  docs/controllers.md.
KARNOPP_PARAMS = {
    "delta": Param(2.0 * paper.ENCODER_RESOLUTION * paper.SAMPLE_RATE, "m/s",
                   "Karnopp velocity window: |v| below it counts as stuck (eq 8)", "nonneg"),
    "phi": Param(0.5 * paper.ENCODER_RESOLUTION, "m", "Karnopp error threshold (eq 8)", "nonneg"),
    "f_max": Param(max(_X["pos"]["alpha0"] + _X["pos"]["alpha1"], _X["neg"]["alpha0"] + _X["neg"]["alpha1"]), "N",
                   "Karnopp maximum static friction (eq 8)", "nonneg"),
    # 0.5: the middle of the range 0.25-0.75 that settles every case of experiments/fat_targets.py; both laws share
    # it (docs/controllers.md, "The stuck step of eq (8)"); the paper's presets keep eq (8) as published (0)
    "stick_gain": Param(0.5, "1", "Stuck branch of eq (8): fraction of the way to the observer's presliding force "
                        "for the error e taken per sample (0 = eq (8) as published)", "nonneg"),
    # 1: eq (8)'s |v| < delta reads the slide's speed as v_ref + v_hat - v_ref_hat, v_ref_hat the reference
    # through the same filter as the encoder, so the filter's lag after a stop is not read as motion
    # (docs/controllers.md, "Eq (8)'s stuck test, lag against lag"); 0: |v_hat| (eq (8) as published)
    # 2 (the default, both laws): the same, and a slide moving against the planned direction past the reference (the old
    # direction's slip out of a reversal) reads 0, so eq (8) holds the force instead of keeping the old direction's
    # LuGre compensation (docs/controllers.md, "Eq (8) at a reversal: a slip past the reference")
    "stuck_velocity": Param(2, "", "Eq (8)'s stuck test |v| < delta: 0 v = v_hat; 1 v = v_ref + v_hat - v_ref_hat, "
                            "v_ref_hat the reference through the same velocity filter as the encoder; 2 the same, "
                            "read as 0 while the slide moves against sgn(v_ref) past the reference", "stuck"),
    # 1, both laws, since eq (8)'s stuck test reads the slide's speed lag against lag (stuck_velocity = 1): the stuck
    # branch now takes a slide that stops short at once and integrates its force past the kinetic level before it
    # breaks away (docs/controllers.md, 3.5); the paper presets keep 0
    "breakaway_release": Param(1, "", "Eq (8): when the slide breaks away from the stuck branch while the reference "
                               "is at rest, limit the held friction compensation to the kinetic friction Fc of the "
                               "direction of motion (0 = off)", "flag"),
    # 1, both laws: while the reference holds still (v_ref = a_ref = 0: after a move), a compensation that pushes
    # the slide away from the reference it has passed is released (docs/controllers.md 3.9, the end-of-move slip
    # into the dwell); the paper presets keep 0
    "hold_release": Param(1, "", "Eq (8): while the reference holds still (v_ref = a_ref = 0), release a friction "
                          "compensation that pushes the slide away from the reference it has passed by more than "
                          "phi (0 = off)", "flag"),
}


def check_observer(p, require):
    """Cross-parameter rules of the observer; ``require(condition, name, expected, value)`` raises."""
    for d in ("pos", "neg"):
        require(p[f"Fs_{d}"] >= p[f"Fc_{d}"], f"Fs_{d}", f">= Fc_{d} = {p[f'Fc_{d}']!r}", p[f"Fs_{d}"])
    require(p["stick_gain"] <= 1.0, "stick_gain", "<= 1 (1 = the whole way in one sample)", p["stick_gain"])


class LuGreObserver:
    """z-state LuGre friction estimate with per-direction parameters (names as the plant's)."""

    def __init__(self, p):
        self.s0 = float(p["sigma0"])
        self.s1 = float(p["sigma1"])
        self._pos = (float(p["Fc_pos"]), float(p["Fs_pos"]), float(p["vs_pos"]), float(p["sigma2_pos"]))
        self._neg = (float(p["Fc_neg"]), float(p["Fs_neg"]), float(p["vs_neg"]), float(p["sigma2_neg"]))
        self.z = 0.0

    def reset(self):
        self.z = 0.0

    def _params(self, v):
        return self._pos if v >= 0.0 else self._neg

    def force(self, v):
        """(F_hat, dz/dt) at the current z for the velocity v  [N, m/s]."""
        Fc, Fs, vs, s2 = self._params(v)
        g = lugre.stribeck(v, Fc, Fs, vs)
        zdot = lugre.bristle_rate(v, self.z, g, self.s0)
        return lugre.friction_force(self.z, zdot, v, self.s0, self.s1, s2), zdot

    def advance(self, v, h):
        """Advance z over h with v held: the exact solution of the (then linear) bristle equation."""
        if v == 0.0 or h <= 0.0:
            return
        Fc, Fs, vs, _ = self._params(v)
        g = lugre.stribeck(v, Fc, Fs, vs)
        rate = self.s0 * abs(v) / g
        z_ss = math.copysign(g / self.s0, v)
        self.z = z_ss + (self.z - z_ss) * math.exp(-rate * h)

    def hold(self, F):
        """Stuck slide carrying friction F: the bristles sit at z = F / sigma0 (|z| <= Fs / sigma0)."""
        zmax = max(self._pos[1], self._neg[1]) / self.s0
        z = F / self.s0
        self.z = zmax if z > zmax else (-zmax if z < -zmax else z)

    def kinetic_force(self, v):
        """The Coulomb (kinetic) friction of the direction of v."""
        return math.copysign(self._params(v)[0], v)

    def presliding_force(self, F, dx):
        """Friction after a quasi-static presliding displacement dx [m] from a slide at rest carrying F [N].

        At rest (|v| << vs, g = Fs) the bristle equation in the displacement reads dz/dx = 1 - sgn(dx) sigma0 z / Fs,
        whose solution from sigma0 z = F is
            dx > 0:  Fs+ - (Fs+ - F) exp(-sigma0 dx / Fs+)        dx < 0:  -Fs- + (Fs- + F) exp(sigma0 dx / Fs-)
        (it tends to the static friction of the direction: beyond the presliding range the slide slides).
        """
        if dx > 0.0:
            Fs = self._pos[1]
            return Fs - (Fs - F) * math.exp(-self.s0 * dx / Fs)
        if dx < 0.0:
            Fs = self._neg[1]
            return -Fs + (Fs + F) * math.exp(self.s0 * dx / Fs)
        return F

    def get_state(self):
        return {"z": self.z}

    def set_state(self, s):
        self.z = s["z"]


def karnopp(F_lugre, u_act, v, e, delta, phi, f_max):
    """Eq (8): (estimate, branch) from the LuGre estimate, the actuating force u_act [N], |v| and e."""
    if abs(v) < delta and abs(e) > phi:
        if abs(u_act) < f_max:
            return u_act, STICK
        return math.copysign(f_max, u_act), SATURATED
    return F_lugre, LUGRE
