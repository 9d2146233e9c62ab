"""A minimal user controller for tests: u = Kp (x_ref - x_meas), clipped, with direct feedthrough.

It stands for "any FMU with the controller interface" that a user drops into a scenario by path,
and gives the coupling tests a law whose every output is known exactly from its inputs.
"""

import os
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

OUTPUT_DEPENDENCIES = {"u": ["x_meas", "x_ref"], "e": ["x_meas", "x_ref"]}


class PGainController(Fmi2Slave):
    author = "pztsim tests"
    description = "Proportional position controller (test fixture)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x_meas = self.x_ref = self.v_ref = self.a_ref = 0.0
        self.Kp = 1000.0
        self.u_max = 10.0
        self.fail_at = 0.0
        self.hang_at = 0.0
        self.exit_at = 0.0
        for name, unit in (("x_meas", "m"), ("x_ref", "m"), ("v_ref", "m/s"), ("a_ref", "m/s2")):
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=f"{name} [{unit}]"))
        self.register_variable(Real("u", causality=Fmi2Causality.output, description="Command [V]",
                                    getter=lambda: max(-self.u_max, min(self.u_max, self.Kp * (self.x_ref - self.x_meas)))))
        self.register_variable(Real("e", causality=Fmi2Causality.output, description="Error [m]",
                                    getter=lambda: self.x_ref - self.x_meas))
        for name, unit in (("Kp", "V/m"), ("u_max", "V"), ("fail_at", "s"), ("hang_at", "s"),
                           ("exit_at", "s")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=f"{name} [{unit}]"))

    def do_step(self, current_time, step_size):
        # fail_at > 0: refuse the step at that time (a controller that breaks mid-run, for tests); hang_at > 0: never
        # return from the step at that time (a controller stuck in a loop); exit_at > 0: os._exit(0) there (a
        # controller that ends its host's process)
        if 0.0 < self.exit_at <= current_time:
            os._exit(0)
        while 0.0 < self.hang_at <= current_time:
            time.sleep(0.5)
        return not (0.0 < self.fail_at <= current_time)
