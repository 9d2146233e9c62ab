"""The controller FMUs as co-simulation components (fmu_common/component.py).

Controllers (FATController.fmu, PIDController.fmu: fat_component.py, pid_component.py) map FMI onto
a plain law (fat.py, pid.py); this module imports neither law, so an FMU loads only its own:
  - an output read asks ``law.output``: with direct feedthrough (delay_compensation = 0) that is
    ``law.compute(t, inputs...)`` with the inputs as set now, so ``u`` at a communication point answers
    the inputs set at that point (declared by each script's OUTPUT_DEPENDENCIES); computing commits
    nothing, so any number of reads is harmless; with delay_compensation = 1 it is the command the law
    predicted for the coming step (delay.py), and depends on no input;
  - ``step(t, h)`` computes the sample at t from the inputs set at t and calls ``law.advance(h)``;
  - every parameter of the FMU is the law's, and is checked in ``initialize`` (``law.reset``, the one
    validation place: rules, magnitude limits, parameters with no effect): ControllerParameterError
    (a ValueError) names the bad one;
  - the FMU state is the parameters, the inputs, the time and ``law.get_state()``.
The reference generators are in reference_component.py.
"""

from math import isfinite
from operator import attrgetter

from fmu_common.component import Component, Var, inputs, outputs

from .base import INTEGER_RULES

# The controllers' ports, written here only: the master (pztsim/system.py) connects and records these, and
# `pztsim new-controller` writes them into its template (pztsim/fmu/newcontroller.py).
CONTROLLER_INPUTS = {
    "x_meas": ("m", "Measured position (encoder reading)"),
    "x_ref": ("m", "Reference position"),
    "v_ref": ("m/s", "Reference velocity"),
    "a_ref": ("m/s2", "Reference acceleration"),
}
DIAGNOSTICS = {  # the outputs: u, then the diagnostics in the order the master records them
    "u": ("V", "Command voltage, clipped to +-u_max"),
    "F_hat": ("N", "Friction estimate in use (LuGre or eq (8))"),
    "f_hat": ("N", "Learned model error W'Z(t) (FAT)"),
    "e": ("m", "Tracking error x_ref - x_meas"),
}


def law_variables(law, output_names):
    params = [Var(n, "parameter", "Integer" if s.rule in INTEGER_RULES else "Real",
                  "" if s.rule in INTEGER_RULES else s.unit, s.description, "fixed", s.default)
              for n, s in law.PARAMS.items()]
    return [*inputs(CONTROLLER_INPUTS), *outputs({n: DIAGNOSTICS[n] for n in output_names}), *params]


class ControllerComponent(Component):
    """Base of the controller components; a subclass sets LAW and VARIABLES."""

    LAW = None

    def __init__(self, log=None):
        super().__init__(log)
        self._u = None  # u of the current sample, until an input, the time or the state changes
        self.law = self.LAW(**self.params)
        self.law.reset(self.t0)

    def set_parameter(self, name, value):
        super().set_parameter(name, value)
        if name == "delay_compensation" and self.params[name] in (0, 1):
            # before exitInitializationMode the outputs are a law's of the default parameters with the output
            # timing as set: a Jacobi master's initial exchange (OSP libcosim, pztsim's jacobi) reads u, and with
            # delay_compensation = 1 there is no command yet (0 V), as after exitInitializationMode
            self.law = self.LAW(delay_compensation=self.params[name])
            self.law.reset(self.t0)

    def _changed(self):
        self._u = None

    def _sample(self):
        """law.compute for the inputs and time as they are now; computed once per sample (it commits
        nothing, so reading several outputs, or reading them again, gives the same values)."""
        if self._u is None:
            i = self.inputs
            self._u = self.law.compute(self.time, i["x_meas"], i["x_ref"], i["v_ref"], i["a_ref"])
        return self._u

    def _get(self, name):
        u = self.law.output(self._sample)
        return u if name == "u" else getattr(self.law, name)

    def reader(self, names):
        """The outputs ``names`` as ``_get`` gives them, the law's output asked once per read (it computes the
        sample once and commits nothing: asking it again gives the same u)."""
        names = tuple(names)
        diagnostics = [n for n in names if n != "u"]
        if names != ("u", *diagnostics):
            return super().reader(names)
        sample = self._sample
        if not diagnostics:
            return lambda: [self.law.output(sample)]
        diagnostic = attrgetter(*diagnostics)
        if len(diagnostics) == 1:
            return lambda: [self.law.output(sample), diagnostic(self.law)]

        def read():
            u = self.law.output(sample)  # self.law, not bound once: initialize and set_state replace it
            return [u, *diagnostic(self.law)]

        return read

    def _initialize(self):
        law = self.LAW(**self.params)
        law.reset(self.t0)  # ControllerParameterError (a ValueError) names the parameter
        self.law = law
        self._u = None

    def _step(self, t, h):
        if float(t) != self.time:
            self.time = float(t)
            self._u = None
        self._sample()
        s = self.law.pending  # the sample computed (law.compute commits nothing)
        if not (isfinite(s.u) and isfinite(s.F_hat) and isfinite(s.f_hat) and isfinite(s.de)):
            # finite inputs whose sample is not (x_meas = 1e308: the error's feedback overflows): committed, the
            # law's states would stay non-finite for good; refused, the law is as before and steps again once the
            # inputs are back in range
            i = self.inputs
            self.log(f"the law's sample is not finite at t = {t!r} s (u = {s.u!r}, F_hat = {s.F_hat!r} N, f_hat = "
                     f"{s.f_hat!r} N, de = {s.de!r} m/s) for the inputs x_meas = {i['x_meas']!r} m, x_ref = "
                     f"{i['x_ref']!r} m, v_ref = {i['v_ref']!r} m/s, a_ref = {i['a_ref']!r} m/s2; step refused",
                     "error")
            return False
        self.law.advance(h)  # with delay_compensation = 1 it also predicts the command for the coming step
        self.time = float(t) + float(h)
        self._u = None
        return True

    def _state(self):
        return {"law": self.law.get_state()}

    def _load(self, state):
        law = self.LAW(**self.params)
        law.set_state(state["law"])
        self.law = law
        self._u = None
