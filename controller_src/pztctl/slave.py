"""The FMI facade shared by FATController.py and PIDController.py: registers variables, forwards calls.

The control law is a plain class (fat.py, pid.py); this only maps FMI onto its API:
  - an output getter calls ``law.compute(t, inputs...)`` with the inputs as set now, so ``u`` at a
    communication point answers the inputs set at that point (direct feedthrough, declared by each
    script's OUTPUT_DEPENDENCIES); computing commits nothing, so any number of reads is harmless;
  - ``do_step(t, h)`` computes the sample at t from the inputs set at t and calls ``law.advance(h)``;
  - a non-finite input is recorded by its setter; the next ``do_step`` logs an error naming it and
    returns False (fmi2Discard) without touching the states;
  - parameters are checked in ``exit_initialization_mode`` (``law.reset``); a bad one is logged with
    Fmi2Status.error, naming it, and the call fails;
  - the FMU state is the parameters, the inputs, the time and ``law.get_state()`` (JSON-able).
Reals end their description in "[unit]" (``pztsim build`` turns it into the unit attribute).
"""

import math
import sys

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from .base import ControllerParameterError

INPUTS = {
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
INTEGER_RULES = ("model", "velocity", "basis")


class ControllerSlave(Fmi2Slave):
    """Base facade; a script subclasses it with LAW (the plain class) and OUTPUT_NAMES."""

    LAW = None
    OUTPUT_NAMES = ("u", "e", "F_hat")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # pythonfmu 0.7 inserts resources/ at sys.path[0] on every fmi2Instantiate and never removes it
        while self.resources and sys.path.count(self.resources) > 1:
            sys.path.remove(self.resources)
        table = self.LAW.PARAMS
        self.params = {name: spec.default for name, spec in table.items()}
        self.inputs = dict.fromkeys(INPUTS, 0.0)
        self.bad_input = None
        self.time = 0.0
        self.t0 = 0.0
        self._u = None  # u of the current sample, until an input, the time or the state changes
        self.law = self._new_law()
        self.law.reset(self.t0)
        for name, (unit, desc) in INPUTS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=f"{desc} [{unit}]", getter=self._input_getter(name),
                                        setter=self._input_setter(name)))
        for name in self.OUTPUT_NAMES:
            unit, desc = DIAGNOSTICS[name]
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        description=f"{desc} [{unit}]", getter=self._output(name)))
        for name, spec in table.items():
            if spec.rule in INTEGER_RULES:
                self.register_variable(Integer(name, causality=Fmi2Causality.parameter,
                                               variability=Fmi2Variability.fixed, description=spec.description,
                                               getter=self._param_getter(name), setter=self._param_setter(name, int)))
            else:
                self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.fixed,
                                            description=f"{spec.description} [{spec.unit}]",
                                            getter=self._param_getter(name), setter=self._param_setter(name, float)))

    def _new_law(self):
        return self.LAW(**self.params)

    # -- variable access ------------------------------------------------------------------------------
    def _input_getter(self, name):
        return lambda: self.inputs[name]

    def _input_setter(self, name):
        def setter(value):
            value = float(value)
            if not math.isfinite(value) and self.bad_input is None:
                self.bad_input = (name, value)
            self.inputs[name] = value
            self._u = None
        return setter

    def _param_getter(self, name):
        return lambda: self.params[name]

    def _param_setter(self, name, kind):
        def setter(value):
            self.params[name] = kind(value)
            self._u = None
        return setter

    def _sample(self):
        """law.compute for the inputs and time as they are now; computed once per sample (it commits
        nothing, so reading several outputs, or reading them again, gives the same values)."""
        if self._u is None:
            i = self.inputs
            self._u = self.law.compute(self.time, i["x_meas"], i["x_ref"], i["v_ref"], i["a_ref"])
        return self._u

    def _output(self, name):
        def getter():
            u = self._sample()
            return u if name == "u" else getattr(self.law, name)
        return getter

    # -- FMI life cycle -------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t0 = float(start_time)
        self.time = self.t0

    def exit_initialization_mode(self):
        try:
            law = self._new_law()
            law.reset(self.t0)
        except ControllerParameterError as exc:
            self.log(f"{type(self).__name__} refused its parameters: {exc}", Fmi2Status.error)
            raise
        self.law = law
        self.time = self.t0
        self._u = None

    def do_step(self, current_time, step_size):
        if self.bad_input is not None:
            name, value = self.bad_input
            self.bad_input = None
            self.log(f"input {name} is not finite ({value!r}) at t = {current_time!r} s; step refused",
                     Fmi2Status.error)
            return False
        if float(current_time) != self.time:
            self.time = float(current_time)
            self._u = None
        self._sample()
        self.law.advance(step_size)
        self.time = float(current_time) + float(step_size)
        self._u = None
        return True

    # -- FMU state ------------------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"params": dict(self.params), "inputs": dict(self.inputs), "time": self.time, "t0": self.t0,
                "bad_input": list(self.bad_input) if self.bad_input is not None else None,
                "law": self.law.get_state()}

    def _set_fmu_state(self, state):
        self.params = dict(state["params"])
        self.inputs = dict(state["inputs"])
        self.time = state["time"]
        self.t0 = state["t0"]
        self.bad_input = tuple(state["bad_input"]) if state["bad_input"] is not None else None
        law = self._new_law()
        law.set_state(state["law"])
        self.law = law
        self._u = None
