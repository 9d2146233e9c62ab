"""The FAT's learned feedforward indexed by time since the move began, per direction (``move_gain``; docs/
controllers.md, "The move table").

A move begins at the first sample at which the reference moves (|v_ref| > V_REST) after a sample at rest; its
direction is sgn(v_ref), and it ends at the next sample at rest or with the other sign.  A reversal without a
sample at rest begins no move: the table is off until the next rest (measured on the scorecard's sines, where
a table per half period made y_sine_1mm_0p5hz_friction-10%'s repeats 12.2 um against 9.5 without a table).
Each direction d = +-1 has a table T_d; at the k-th sample of a move in d the law applies

    Kc u = u_fb + F_hat - (f_hat - T_d[k])        (T_d[k] = 0 beyond the table's length)

i.e. T_d[k] is subtracted from f_hat, so eq (8)'s stuck branches, which replace F_hat - f_hat by the held
force, replace it too (the FAT's f_hat output includes it).  During the move the law records r[k], its own
feedback force k0 e + k1 de_d + ki int e (the force the loop had to add; not m a_ref), in the samples where (10)
is the applied law (eq (8)'s LuGre branch without a limited release); elsewhere r[k] = 0 (the stuck branches
apply the held force, not the law's, so there is nothing to learn from).  When the move ends, once:

    T_d <- Q( T_d + gamma r[. + n_lead] )         (move_shape = 1: r less its mean over the recorded samples)

Q: a first-order low-pass of cutoff move_f_q run forward and backward twice over the stored record (zero phase,
|Q| = (1 + (w/w_q)^2)^-2 in continuous time; allowed, the record is in the past); n_lead = round(move_lead / h)
samples; gamma = move_gain.  Linear, with the loop's complementary sensitivity T(s) = (k0 + k1 s)/(M s^2 +
(k1 + c) s + k0) from the residual force D to r: r_j = T (D - T_d,j), so the table's error D - T_d obeys
delta_j+1 = Q (1 - gamma T e^(s n_lead h)) delta_j + (1 - Q) D, convergent where |Q (1 - gamma T)| < 1 at
every frequency.  The tables are capped at move_length / h samples (memory: two tables and one record of at
most that length; a longer move is learned and compensated over its first move_length only).

The first move in a direction finds its table empty: it is the law without the table, sample for sample.  The
frozen twin (Qf_inv = 0) has no table, nor has a law without the memory per direction (basis 0, the paper's, or
1): ``ADAPTATION`` makes every move_* parameter one of no effect there.
"""

import math

from .base import Choice, NoState, Param, number, positive
from .friction import LIMITED_RELEASE
from .observer import LUGRE


def _samples(ratio):
    """A duration over the step as a whole number of samples, at most 2**53 (a ratio that overflows included)."""
    return int(round(ratio)) if ratio < 2.0 ** 53 else 2 ** 53


V_REST = 1e-9  # m/s: the reference at rest (a cubic's dwell has v_ref = 0 exactly)
DIRECTION_BASIS = 2
PASSES = 2  # forward-backward passes of Q
MAX_LENGTH = 60.0  # s, the cap's own bound (memory: 24000 samples per table at 400 Hz)

MOVE_PARAMS = {
    # 0.5: the table's error halves per move below Q's cutoff, and |Q (1 - gain T)| < 1 on both axes' loops with
    # a margin (docs/controllers.md 4.11); 0 = off (the ablation)
    "move_gain": Param(0.5, "1", "Learning gain of the move table (the feedforward indexed by the time since the "
                       "move began, per direction): T_d <- Q(T_d + gain x the law's feedback force) after each move "
                       "(0 = off)", "nonneg"),
    # 15 Hz: 0.6 x the highest cutoff at which |Q (1 - 0.5 T)| < 1 on y's loop (25 Hz; x's: 32 Hz)
    "move_f_q": Param(15.0, "Hz", "Cutoff of the move table's zero-phase low-pass Q (first order, forward and "
                      "backward twice)", "positive"),
    # 0: T's phase below 15 Hz is under 16 degrees on both axes, so no lead is needed (measured: 2.5 and 7.5 ms no
    # better)
    "move_lead": Param(0.0, "s", "Lead of the move table's update: T_d[k] learns from the feedback at k + "
                       "lead / step", "nonneg"),
    # 5 s: the longest move of the committed files and the learning cases is 2.5 s (x_cubic_2mms)
    "move_length": Param(5.0, "s", "Cap of the move table: a move is learned and compensated over its first "
                         "move_length only", "positive"),
    # 1: the memory W keeps the move's constant, the table its shape; 0 (both learn the constant) overshoots
    "move_shape": Param(1, "", "What the move table learns: 0 the law's whole feedback force, 1 its shape (less its "
                        "mean over the move's learned samples; the memory W keeps the constant)", "flag"),
}
MOVE_NAMES = tuple(MOVE_PARAMS)


class NoMoveTable(NoState):
    """move_gain = 0 (or Qf_inv = 0): no table; f_hat is W'Z alone (no state: base.NoState's snapshot)."""

    NAME = "no move table"
    USES = ()

    @staticmethod
    def check(p, require):
        pass

    def feedforward(self, v_ref, fb):
        return 0.0

    def commit(self, h, s):
        pass


def zero_phase(x, a, passes=PASSES):
    """x through y[k] = y[k-1] + a (x[k] - y[k-1]) forward then backward, ``passes`` times (each pass starts
    from its end sample: no start-up transient)."""
    y = list(x)
    n = len(y)
    for _ in range(passes):
        for order in (range(n), range(n - 1, -1, -1)):
            acc = None
            for i in order:
                acc = y[i] if acc is None else acc + a * (y[i] - acc)
                y[i] = acc
    return y


class MoveTable(NoMoveTable):
    """move_gain > 0 (and Qf_inv > 0): the tables, their record and the move's index (module docstring)."""

    NAME = "move table"
    USES = MOVE_NAMES[1:]

    @staticmethod
    def check(p, require):
        require(p["move_gain"] <= 1.0, "move_gain", "<= 1 (the table's error shrinks by |1 - gain| per move at "
                "low frequency; above 1 it overshoots)", p["move_gain"])
        f_mode = math.sqrt(p["k0"] / p["m"]) / (2.0 * math.pi)
        require(p["move_f_q"] < f_mode, "move_f_q", f"below the loop's mode sqrt(k0/m)/(2 pi) = {f_mode:.4g} Hz "
                "(|Q (1 - gain T)| < 1 fails there)", p["move_f_q"])
        require(p["move_length"] <= MAX_LENGTH, "move_length", f"<= {MAX_LENGTH:g} s (the table's memory)",
                p["move_length"])

    def __init__(self, p):
        self.gain, self.f_q = float(p["move_gain"]), float(p["move_f_q"])
        self.lead, self.length = float(p["move_lead"]), float(p["move_length"])
        self.shape = int(p["move_shape"])
        self.tables = {1: [], -1: []}
        self.record, self.valid = [], []
        self.dm, self.k = 0, -1  # the committed sample's move: direction (0 at rest) and index
        self.n_cap = 0  # samples; set by the first step (the step h is known only then)
        self.k_new, self.d_new, self.fb = -1, 0, 0.0  # the computed sample's

    def _index(self, v_ref):
        """(direction, index) of the sample with reference velocity v_ref: (0, -1) at rest; index 0 at the first
        sample that moves after a rest, -1 (no table) through a move begun by a reversal without a rest."""
        if abs(v_ref) <= V_REST:
            return 0, -1
        d = 1 if v_ref > 0.0 else -1
        if self.dm == 0:
            return d, 0
        return d, (self.k + 1 if d == self.dm and self.k >= 0 else -1)

    def feedforward(self, v_ref, fb):
        """T_d[k] at the computed sample (v_ref its reference velocity, fb the law's feedback force): commits
        nothing."""
        self.d_new, self.k_new = self._index(v_ref)
        self.fb = fb
        if self.k_new < 0:
            return 0.0
        table = self.tables[self.d_new]
        return table[self.k_new] if self.k_new < len(table) else 0.0

    def commit(self, h, s):
        if not self.n_cap:
            # in samples, bounded: a step h of 5e-324 s (legal FMI, meaningless here) makes the ratios overflow
            self.n_cap = max(1, _samples(self.length / h))
            self.n_lead = _samples(self.lead / h)
            self.a = 1.0 - math.exp(-2.0 * math.pi * self.f_q * h)
        d, k = self._index(s.v_ref)  # the committed sample's (as in feedforward, unless set_state came between)
        if self.k >= 0 and not (d == self.dm and k == self.k + 1):
            self.learn()
        if 0 <= k < self.n_cap:
            ok = s.branch == LUGRE and s.release < LIMITED_RELEASE
            self.record.append(self.fb if ok else 0.0)
            self.valid.append(ok)
        self.dm, self.k = d, k

    def learn(self):
        """The move in self.dm has ended: its table learns from the record, once."""
        r, ok = self.record, self.valid
        self.record, self.valid = [], []
        n = len(r)
        if not any(ok):
            return
        if self.shape:  # the shape only: the memory W keeps the move's constant
            mean = sum(x for x, v in zip(r, ok) if v) / sum(ok)
            r = [x - mean if v else 0.0 for x, v in zip(r, ok)]
        old = self.tables[self.dm]
        size = max(len(old), n)
        new = [0.0] * size
        g, lead = self.gain, self.n_lead
        for i in range(size):
            j = i + lead
            new[i] = (old[i] if i < len(old) else 0.0) + (g * r[j] if j < n else 0.0)
        self.tables[self.dm] = zero_phase(new, self.a)

    def get_state(self):
        return {"tables": {"pos": list(self.tables[1]), "neg": list(self.tables[-1])}, "record": list(self.record),
                "valid": list(self.valid), "dm": self.dm, "k": self.k, "fb": self.fb}

    def set_state(self, s):
        self.tables = {1: [float(x) for x in s["tables"]["pos"]], -1: [float(x) for x in s["tables"]["neg"]]}
        self.record = [float(x) for x in s["record"]]
        self.valid = [bool(x) for x in s["valid"]]
        self.dm, self.k, self.fb = int(s["dm"]), int(s["k"]), float(s["fb"])


class Adaptive:
    """Qf_inv > 0 with the direction basis: the law learns per direction (the update law, and the move table by
    move_gain)."""

    NAME = "adaptive"
    USES = MOVE_NAMES


class Frozen:
    """Qf_inv = 0: the frozen twin learns nothing: no move table."""

    NAME = "frozen"
    USES = ()


class NotPerDirection(Frozen):
    """basis 0 or 1 (the paper's Fourier series, the directional basis): no memory per direction for the table
    to leave the move's constant to (move_shape), and the paper's law as published has none."""

    NAME = "no memory per direction"


class Learning(Choice):
    """Whether the law learns per direction: Qf_inv > 0 and basis = 2 (a Choice of two parameters)."""

    def part(self, p):
        if p["basis"] != DIRECTION_BASIS:
            return NotPerDirection
        return Adaptive if p["Qf_inv"] > 0.0 else Frozen

    def unused(self, p):
        part = self.part(p)
        why = (f"has no effect with basis = {number(p['basis'])} ({part.NAME})" if part is NotPerDirection else
               f"has no effect with Qf_inv = {number(p['Qf_inv'])} ({part.NAME})")
        return {name: why for name in self.owns if name not in part.USES}


ADAPTATION = Learning("Qf_inv", {}, owns=MOVE_NAMES)
MOVE_TABLE = Choice("move_gain", {False: NoMoveTable, True: MoveTable}, owns=MOVE_NAMES[1:], key=positive)


def move_table(p):
    """The part for the parameters p: the table only where the law learns per direction and move_gain > 0."""
    return MOVE_TABLE.part(p) if ADAPTATION.part(p) is Adaptive else NoMoveTable
