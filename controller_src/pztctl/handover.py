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
(iterative learning per direction).

The first move into a direction not yet travelled starts from that direction's own memory (zero) and the
integral's remainder: the bet rho = 0 on what the integral found.  A trial (33dcb68, ``handover_carry``, removed)
that started it from the other direction's memory instead (f_hat(-d) := f_hat(d)) is the bet rho = +1: it won the
offsets, lost the levels, and the first move back <= 1.1 x frozen fell to 16/32 (docs/controllers.md 4.10).

Where: only where (10) is the applied law and the reference moves in the memory's direction, i.e. eq (8)'s
LuGre branch (in the stuck branches f_hat is not applied, so a handover would step u), no limited release
(release 2 replaces F_hat - f_hat by the kinetic force), and d v_ref > v_dir (the move under way; not in a
dwell, where the integral holds the static force of the stop, and not across the reversal, where d flips).
Bumpless at the handover, not in what follows: a later stuck branch builds its step from u_fb, which then holds
less integral.
"""

from .base import Choice, positive
from .friction import LIMITED_RELEASE
from .observer import LUGRE

DIRECTION_BASIS = 2


class NoIntegral:
    """ki = 0: no integral, nothing to hand over (integral_to_memory has no effect)."""

    NAME = "no integral"
    USES = ()


class WithIntegral:
    """ki > 0: the integral, and its handover by integral_to_memory."""

    NAME = "integral"
    USES = ("integral_to_memory",)


INTEGRAL = Choice("ki", {False: NoIntegral, True: WithIntegral}, owns=("integral_to_memory",), key=positive)


class NoHandover:
    """integral_to_memory = 0: the integral keeps what it finds (the default)."""

    NAME = "no handover"
    USES = ()

    @staticmethod
    def check(p, require):
        pass

    def __init__(self, p):
        pass

    def commit(self, h, s, d, Z, integ, W):
        """After the sample s (d its direction, Z its basis): the handover, on W and integ in place."""
        return 0.0


class IntegralToMemory(NoHandover):
    """integral_to_memory > 0: the handover at that rate [1/s] (module docstring)."""

    NAME = "handover"

    @staticmethod
    def check(p, require):
        if p["ki"] > 0.0:  # (with ki = 0 integral_to_memory is refused as having no effect)
            require(p["basis"] == DIRECTION_BASIS, "basis",
                    f"{DIRECTION_BASIS} with integral_to_memory > 0 (a memory per direction)", p["basis"])

    def __init__(self, p):
        self.rate = float(p["integral_to_memory"])
        self.ki = float(p["ki"])
        self.v_dir = float(p["v_dir"])

    def commit(self, h, s, d, Z, integ, W):
        if s.branch != LUGRE or s.release >= LIMITED_RELEASE or d * s.v_ref <= self.v_dir:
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


HANDOVER = Choice("integral_to_memory", {False: NoHandover, True: IntegralToMemory}, key=positive)
