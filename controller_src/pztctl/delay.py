"""The law's output timing, a part chosen by ``delay_compensation`` (``PREDICTOR``; docs/controllers.md,
"Delayed masters").

    0 ``DirectFeedthrough``   u answers the inputs of the same communication point: the command of the
                              sample just computed (the master applies it over [t_k, t_k + h])
    1 ``OneStepPredictor``    the master delays u by one step (a Jacobi master such as OSP libcosim): u is
                              the command for the coming step, predicted one step ahead in the last
                              ``advance``, and depends on no input

``output(sample)`` is what the FMU's ``u`` says (``sample()`` computes the sample at t from the inputs at t);
``applied(u)`` the command the plant got over the step just committed (eq (8)'s actuating force);
``advance(s, h, evaluate)`` runs after the law has committed the sample ``s``.  ``LATE`` = 1 + the steps by
which the command acts late, for eq (8)'s stuck step (friction.py halves it).

The prediction (delay_compensation = 1): the sample just committed answered the inputs at t, but the
master applies what ``u`` says now over the *next* step, so u is computed for the state predicted at
t + h.  The position: the exact zero-order-hold double integrator, x(t + h) = 2 x(t) - x(t - h) +
h^2 / (2 m) (N(t) + N(t - h)), with m = m_delay [kg] and N the net force [N] the controller's model
expects over each step, Kc u_applied - (F_hat - f_hat).  The reference: x_ref + h v_ref + h^2/2 a_ref.
The velocity estimates are held (``VelocityFilter.estimate_held``: a predicted velocity through the LuGre
observer's bristle damping would feed the force error back with a gain above one).  A prediction is
never committed.
"""

from .base import Choice, NoState, Param
from .observer import LUGRE

DELAY_PARAMS = {
    "delay_compensation": Param(0, "", "0: direct feedthrough (u answers the inputs at the same communication "
                                "point); 1: the master delays u by one step (a Jacobi master such as OSP libcosim): "
                                "u is the command for the coming step, predicted one step ahead, and depends on "
                                "no input", "delay"),
    "m_delay": Param(0.1425, "kg", "Moving mass assumed by the one-step predictor (delay_compensation = 1)",
                     "positive"),
}


class DirectFeedthrough(NoState):
    """delay_compensation = 0: u is this sample's command."""

    NAME = "direct feedthrough"
    USES = ()
    LATE = 1

    def output(self, sample):
        return sample()

    def applied(self, u):
        return u

    def advance(self, s, h, evaluate):
        pass


class OneStepPredictor(DirectFeedthrough):
    """delay_compensation = 1: u is the command for [t + h, t + 2h], computed at the state predicted for t + h."""

    NAME = "one step of input delay compensated"
    USES = ("m_delay",)
    LATE = 2

    def __init__(self, p):
        self.m = p["m_delay"]
        self.Kc = p["Kc"]
        self.u_next = 0.0  # the command for the coming step
        self.x_prev = self.N_prev = None  # x(t - h), N(t - h)
        self.x_predicted = None  # (diagnostic: tests compare it with the plant's position at t + h)

    def output(self, sample):
        return self.u_next

    def applied(self, u):
        return self.u_next  # the command that was applied, for eq (8)'s actuating force

    def advance(self, s, h, evaluate):
        """The command for the coming step from the committed sample ``s``; ``evaluate(t, x_meas, x_ref, v_ref,
        a_ref)`` is the law's sample with the velocity estimates held (it commits nothing)."""
        m = self.m
        N1 = self.Kc * self.u_next - (s.F_hat - s.f_hat)  # the force over the step just ended
        x1 = s.x_meas
        x2 = x1 if self.x_prev is None else self.x_prev
        N2 = N1 if self.N_prev is None else self.N_prev
        if s.branch != LUGRE:
            # eq (8)'s stuck branch at t: the model has the slide held by static friction (net force zero,
            # at rest), so it stays where it is; the free-mass step above would turn each stuck step of the
            # command into motion that does not happen
            N1 = 0.0
            x_hat = x1
        else:
            x_hat = 2.0 * x1 - x2 + h * h / (2.0 * m) * (N1 + N2)
        self.x_predicted = x_hat
        self.x_prev, self.N_prev = x1, N1
        xr, vr, ar = s.x_ref, s.v_ref, s.a_ref
        x_ref_next = xr + h * vr + 0.5 * h * h * ar
        self.u_next = evaluate(float(s.t) + float(h), x_hat, x_ref_next, vr + h * ar, ar).u

    def get_state(self):
        return {"u_next": self.u_next, "x_prev": self.x_prev, "N_prev": self.N_prev}

    def set_state(self, state):
        self.u_next, self.x_prev, self.N_prev = state["u_next"], state["x_prev"], state["N_prev"]


PREDICTOR = Choice("delay_compensation", {0: DirectFeedthrough, 1: OneStepPredictor}, owns=("m_delay",))
