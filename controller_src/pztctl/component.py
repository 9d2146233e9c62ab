"""The controller FMUs as co-simulation components (fmu_common/component.py).

Controllers (FATController.fmu, PIDController.fmu: fat_component.py, pid_component.py) map FMI onto
a plain law (fat.py, pid.py); this module imports neither law, so an FMU loads only its own:
  - an output read calls ``law.compute(t, inputs...)`` with the inputs as set now, so ``u`` at a
    communication point answers the inputs set at that point (direct feedthrough, declared by each
    script's OUTPUT_DEPENDENCIES); computing commits nothing, so any number of reads is harmless;
  - ``step(t, h)`` computes the sample at t from the inputs set at t and calls ``law.advance(h)``;
  - parameters are checked in ``initialize`` (``law.reset``): ControllerParameterError names the bad one;
  - the FMU state is the parameters, the inputs, the time and ``law.get_state()``.
The reference generators are in reference_component.py.
"""

import math

from fmu_common.component import Component, Var, inputs, outputs

from .observer import LUGRE

CONTROLLER_INPUTS = {
    "x_meas": ("m", "Measured position (encoder reading)"),
    "x_ref": ("m", "Reference position"),
    "v_ref": ("m/s", "Reference velocity"),
    "a_ref": ("m/s2", "Reference acceleration"),
}
DIAGNOSTICS = {
    "u": ("V", "Command voltage, clipped to +-u_max"),
    "e": ("m", "Tracking error x_ref - x_meas"),
    "F_hat": ("N", "Friction estimate in use (LuGre or eq (8))"),
    "f_hat": ("N", "Learned model error W'Z(t) (FAT)"),
}
INTEGER_RULES = ("model", "velocity", "basis", "flag")
# Upper bounds on |parameter| checked at exitInitializationMode (ControllerComponent._check_magnitudes):
# 1e6 on the adaptation gain (default 10: beyond, the weights' update overflows within a few steps), and
# 1e12 on everything else (six orders above the largest default, Q11 = 2e6).
PARAMETER_LIMITS = {"Qf_inv": 1e6}
MAGNITUDE_LIMIT = 1e12


# parameters of the component, not of the law (the one-step predictor, docs/controllers.md "Delayed masters")
COMPONENT_PARAMS = {"delay_compensation": 0, "m_delay": 0.1425}


def law_variables(law, output_names):
    own = [Var("delay_compensation", "parameter", "Integer", "", "0: direct feedthrough (u answers the inputs at "
               "the same communication point); 1: the master delays u by one step (a Jacobi master such as OSP "
               "libcosim): u is the command for the coming step, predicted one step ahead, and depends on no input",
               "fixed", 0),
           Var("m_delay", "parameter", "Real", "kg", "Moving mass assumed by the one-step predictor "
               "(delay_compensation = 1)", "fixed", 0.1425)]
    params = [Var(n, "parameter", "Integer" if s.rule in INTEGER_RULES else "Real",
                  "" if s.rule in INTEGER_RULES else s.unit, s.description, "fixed", s.default)
              for n, s in law.PARAMS.items()]
    return [*inputs(CONTROLLER_INPUTS), *outputs({n: DIAGNOSTICS[n] for n in output_names}), *params, *own]


class ControllerComponent(Component):
    """Base of the controller components; a subclass sets LAW and VARIABLES."""

    LAW = None

    def __init__(self, log=None):
        super().__init__(log)
        self._u = None  # u of the current sample, until an input, the time or the state changes
        self._u_next = 0.0  # delay_compensation = 1: the command for the coming step
        self._x_prev = self._N_prev = None
        self.law = self._new_law()
        self.law.reset(self.t0)

    def _new_law(self):
        law = self.LAW(**{k: v for k, v in self.params.items() if k not in COMPONENT_PARAMS})
        law.delay_steps = int(self.params["delay_compensation"])  # eq (8)'s stuck step sees the command late
        return law

    def _changed(self):
        self._u = None

    def _check_magnitudes(self):
        """Refuse Real parameters so large that the law's arithmetic overflows instead of controlling (issue
        12: Qf_inv = 1e300 gave garbage with fmi2OK); ValueError names the parameter."""
        for v in self.VARIABLES:
            if v.causality == "parameter" and v.kind == "Real":
                limit = PARAMETER_LIMITS.get(v.name, MAGNITUDE_LIMIT)
                value = self.params[v.name]
                if math.isfinite(value) and abs(value) > limit:
                    raise ValueError(f"parameter {v.name}: expected |value| <= {limit:g}, got {value!r}")

    def _sample(self):
        """law.compute for the inputs and time as they are now; computed once per sample (it commits
        nothing, so reading several outputs, or reading them again, gives the same values)."""
        if self._u is None:
            i = self.inputs
            self._u = self.law.compute(self.time, i["x_meas"], i["x_ref"], i["v_ref"], i["a_ref"])
        return self._u

    def _get(self, name):
        if self.params["delay_compensation"]:
            return self._u_next if name == "u" else getattr(self.law, name)
        u = self._sample()
        return u if name == "u" else getattr(self.law, name)

    def _initialize(self):
        self._check_magnitudes()
        if self.params["delay_compensation"] not in (0, 1):
            raise ValueError(f"{self.NAME}: parameter delay_compensation: expected 0 or 1, got "
                             f"{self.params['delay_compensation']!r}")
        if not (math.isfinite(self.params["m_delay"]) and self.params["m_delay"] > 0.0):
            raise ValueError(f"{self.NAME}: parameter m_delay: expected > 0 kg, got {self.params['m_delay']!r}")
        law = self._new_law()
        law.reset(self.t0)  # ControllerParameterError (a ValueError) names the parameter
        self.law = law
        self._u = None
        self._u_next = 0.0
        self._x_prev = self._N_prev = None

    def _step(self, t, h):
        if float(t) != self.time:
            self.time = float(t)
            self._u = None
        self._sample()
        law = self.law
        law.advance(h)
        self.time = float(t) + float(h)
        self._u = None
        if self.params["delay_compensation"]:
            self._predict(h)
        return True

    def _predict(self, h):
        """delay_compensation = 1: the command for [t + h, t + 2h] from the inputs at t (docs/controllers.md).

        The sample just committed answered the inputs at t, but the master applies what ``u`` says now over
        the *next* step, so u is computed for the state predicted at t + h.  The position: the exact
        zero-order-hold double integrator, x(t + h) = 2 x(t) - x(t - h) + h^2 / (2 m) (N(t) + N(t - h)), with
        N the net force the controller's model expects over each step, Kc u_applied - (F_hat - f_hat).  The
        reference: x_ref + h v_ref + h^2/2 a_ref.  The velocity estimate is held (a predicted velocity through
        the LuGre observer's bristle damping would feed the force error back with a gain above one)."""
        law, i = self.law, self.inputs
        m = self.params["m_delay"]
        N1 = law.p["Kc"] * self._u_next - (law.F_hat - law.f_hat)  # the force over the step just ended
        law.u_prev = self._u_next  # the command that was applied, for eq (8)'s actuating force
        x1 = i["x_meas"]
        x2 = x1 if self._x_prev is None else self._x_prev
        N2 = N1 if self._N_prev is None else self._N_prev
        if law.branch != LUGRE:
            # eq (8)'s stuck branch at t: the model has the slide held by static friction (net force zero,
            # at rest), so it stays where it is; the free-mass step above would turn each stuck step of the
            # command into motion that does not happen
            N1 = 0.0
            x_hat = x1
        else:
            x_hat = 2.0 * x1 - x2 + h * h / (2.0 * m) * (N1 + N2)
        self.x_predicted = x_hat  # (diagnostic: tests compare it with the plant's position at t + h)
        self._x_prev, self._N_prev = x1, N1
        xr, vr, ar = i["x_ref"], i["v_ref"], i["a_ref"]
        filters = [f for f in (law.vf, law.vfd) if f is not None]
        saved = [(f.x_pred, f.v_pred) for f in filters]
        for f in filters:
            f.x_pred, f.v_pred = x_hat, f.v_corr  # the filters then read x_hat with no innovation
        x_ref_next = xr + h * vr + 0.5 * h * h * ar
        vfr = getattr(law, "vfr", None)  # the reference's filter (FAT de_filtered = 1): held the same way
        saved_r = (vfr.x_pred, vfr.v_pred) if vfr is not None else None
        if vfr is not None:
            vfr.x_pred, vfr.v_pred = x_ref_next, vfr.v_corr
        try:
            self._u_next = law.compute(self.time, x_hat, x_ref_next, vr + h * ar, ar)
        finally:
            for f, (xp, vp) in zip(filters, saved):
                f.x_pred, f.v_pred = xp, vp
            if vfr is not None:
                vfr.x_pred, vfr.v_pred = saved_r
            law.pending = None  # a prediction is never committed

    def _state(self):
        return {"law": self.law.get_state(), "u_next": self._u_next, "x_prev": self._x_prev,
                "N_prev": self._N_prev}

    def _load(self, state):
        law = self._new_law()
        law.set_state(state["law"])
        self.law = law
        self._u = None
        self._u_next, self._x_prev, self._N_prev = state["u_next"], state["x_prev"], state["N_prev"]
