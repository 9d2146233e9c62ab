"""Learning from the integral: the FAT's integral force handed over to the moving direction's memory
(``integral_to_memory``, opt-in; docs/controllers.md, "Learning from the integral").

The command (common.py) in eq (8)'s LuGre branch is  Kc u = m a_ref + k0 e + k1 de + ki I + F_hat - f_hat,
I = int e dt, f_hat = W'Z, Z = [1, c_d d] (basis 2).  Only the difference  q = ki I - f_hat  enters u.  A
handover of a force D from the integral to the memory,

    I -> I - D / ki,     W -> W - D Z / |Z|^2     (so f_hat(d) = W'Z -> f_hat(d) - D),

leaves q, and so u, unchanged at the next sample (if it is still in the LuGre branch and d has not changed):
bumpless.  At c_d = 1 the step along Z / |Z|^2 = [1, d] / 2 moves f_hat(-d) = W0 - W1 by -D (1 - c_d^2) /
(1 + c_d^2) = 0: the other direction's memory is untouched (the same rho as the gradient step, 4.1).

As a rate beta: D = min(1, beta h) ki I per step.  Within a move (d fixed) the sum q obeys q' = ki e exactly
as without the handover, so the loop inside a move is the integral law's; what changes is where q is kept:
f_hat(d) keeps what the integral found in direction d when the move ends, and the integral, which is carried
through dwells and reversals into the next move whatever its direction, holds only the part found since the last
handover (exp(-beta t) of it).  The next move in direction d starts from the friction its predecessor found
(iterative learning per direction); a move in the other direction starts from its own memory instead of the
previous direction's held force.

Where: only where (10) is the applied law and the reference moves in the memory's direction, i.e. eq (8)'s
LuGre branch (in the stuck branches f_hat is not applied, so a handover would step u), no limited release
(release 2 replaces F_hat - f_hat by the kinetic force), and d v_ref > v_dir (the move under way; not in a
dwell, where the integral holds the static force of the stop, and not across the reversal, where d flips).
"""

from .observer import LUGRE

DIRECTION_BASIS = 2
LIMITED_RELEASE = 2


class IntegralToMemory:
    """The handover at the rate ``integral_to_memory`` [1/s] (0: off)."""

    @staticmethod
    def check(p, require):
        if p["integral_to_memory"] > 0.0:
            require(p["ki"] > 0.0, "ki", "> 0 with integral_to_memory > 0 (an integral to hand over)", p["ki"])
            require(p["basis"] == DIRECTION_BASIS, "basis",
                    f"{DIRECTION_BASIS} with integral_to_memory > 0 (a memory per direction)", p["basis"])

    def __init__(self, p):
        self.rate = float(p["integral_to_memory"])
        self.ki = float(p["ki"])
        self.v_dir = float(p["v_dir"])

    def __call__(self, h, s, d, Z, integ, W):
        """Hand min(1, rate h) of ki I over to f_hat(d) after the sample s (d its direction, Z its basis)."""
        if self.rate <= 0.0 or s.branch != LUGRE or s.release == LIMITED_RELEASE or d * s.v_ref <= self.v_dir:
            return 0.0
        share = min(1.0, self.rate * h)
        D = share * self.ki * integ.value
        integ.value = 0.0 if share == 1.0 else integ.value - D / self.ki
        zz = 0.0
        for z in Z:
            zz += z * z
        for i in range(len(W)):
            W[i] -= D * Z[i] / zz
        return D
