"""`pztsim new-controller NAME`: your own controller FMU in minutes (docs/your_controller.md).

Writes, into ``DIR/NAME/`` (default: the working folder):

    NAME.py      a pythonfmu slave script with the controller interface the master expects (inputs x_meas,
                 x_ref, v_ref, a_ref; output u), units on every variable, the output dependencies, and a
                 PD law with friction feedforward whose ``u`` is computed when it is read (from the inputs of
                 this communication point: no one-step delay) while ``do_step`` only advances its state
    NAME.toml    a scenario that runs it beside the project's fair PID on the paper's x cubic 5 mm/s move
    NAME.fmu     the FMU, built from NAME.py (``pztsim build NAME.py`` rebuilds it after you edit the script)

so that ``pztsim run DIR/NAME/NAME.toml`` runs with no edits.  Library rules: returns the paths, raises
UserError for a bad name or an existing folder, BuildError for a failed build.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path

from ..errors import UserError

TEMPLATE = '''"""{name}: my position controller for the pztsim stage, an FMI 2.0 co-simulation slave (pythonfmu).

The interface the pztsim master expects (docs/your_controller.md):
    inputs   x_meas [m] (the encoder), x_ref [m], v_ref [m/s], a_ref [m/s2]: the reference at this point
    output   u [V]: the command, applied by the plant over the coming step
Timing: at each communication point t_k the master sets the inputs, reads u, then calls do_step(t_k, h).
So u must answer the inputs *as they are now*: it is computed in its getter (below), and do_step only
advances the controller's own state (the velocity estimate) over [t_k, t_k + h].  A u computed inside
do_step would act one step late.  OUTPUT_DEPENDENCIES declares that u depends directly on the inputs.

The law: u = Kp e + Kd (v_ref - v_hat) + Kff sgn(v_ref) Fc / Kf, e = x_ref - x_meas, v_hat a first-order
filtered backward difference of the encoder.  Every value is SI.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

# output -> the inputs it depends on directly (read by `pztsim build`)
OUTPUT_DEPENDENCIES = {{"u": ["x_meas", "x_ref", "v_ref"], "e": ["x_meas", "x_ref"]}}


class {name}(Fmi2Slave):
    author = "me"
    description = "My position controller for the pztsim stage"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # inputs, set by the master at every communication point
        self.x_meas = self.x_ref = self.v_ref = self.a_ref = 0.0
        # parameters (SI): gains, the friction to feed forward, the command limit, the velocity filter
        self.Kp = 1.0e4        # V/m      (the paper's PID: 10 V/mm)
        self.Kd = 7.0          # V.s/m
        self.Fc = 0.62         # N        (about the x axis's Coulomb friction)
        self.Kf = 1.0          # N/V      (the driver's force per volt)
        self.Kff = 1.0         # 1        (0: no friction feedforward)
        self.u_max = 10.0      # V
        self.f_v = 20.0        # Hz       (bandwidth of the velocity estimate)
        # state, advanced by do_step
        self._x_last = None
        self._v_hat = 0.0
        for name, unit, text in (("x_meas", "m", "Measured position (encoder)"), ("x_ref", "m", "Reference position"),
                                 ("v_ref", "m/s", "Reference velocity"), ("a_ref", "m/s2", "Reference acceleration")):
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=f"{{text}} [{{unit}}]"))
        self.register_variable(Real("u", causality=Fmi2Causality.output, description="Command voltage [V]",
                                    getter=self.command))
        self.register_variable(Real("e", causality=Fmi2Causality.output, description="Tracking error [m]",
                                    getter=lambda: self.x_ref - self.x_meas))
        for name, unit, text in (("Kp", "V/m", "Proportional gain"), ("Kd", "V.s/m", "Derivative gain"),
                                 ("Fc", "N", "Friction fed forward"), ("Kf", "N/V", "Driver force per volt"),
                                 ("Kff", "1", "Share of the friction fed forward"), ("u_max", "V", "Command limit"),
                                 ("f_v", "Hz", "Bandwidth of the velocity estimate")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=f"{{text}} [{{unit}}]"))

    def command(self):
        """u for the inputs as they are now (called when the master reads u)."""
        e = self.x_ref - self.x_meas
        feedforward = self.Kff * math.copysign(self.Fc, self.v_ref) / self.Kf if self.v_ref != 0.0 else 0.0
        u = self.Kp * e + self.Kd * (self.v_ref - self._v_hat) + feedforward
        return max(-self.u_max, min(self.u_max, u))

    def do_step(self, current_time, step_size):
        """Advance the state over [t, t + h] with the inputs of t held: the velocity estimate."""
        if self._x_last is not None and step_size > 0.0:
            a = 1.0 - math.exp(-2.0 * math.pi * self.f_v * step_size)
            self._v_hat += a * ((self.x_meas - self._x_last) / step_size - self._v_hat)
        self._x_last = self.x_meas
        return True
'''

SCENARIO = '''name = "{name}"
description = "{name} against the project's fair PID (Karnopp-modified LuGre) on the paper's x cubic move at 5 mm/s"

[run]
step = 0.0025                   # s, the paper's 400 Hz

[plant]
preset = "x"

[trajectory]
kind = "cubic"
waypoints = [0.0, 0.005, 0.0]   # m
speed = 0.005                   # m/s, the average speed of each move
dwell = 0.5                     # s

[[controller]]
label = "{label}"
fmu = "{name}.fmu"              # built from {name}.py: pztsim build {name}.py --out .
[controller.parameters]         # any parameter of your FMU, SI
Kp = 10000.0

[[controller]]
label = "pid-karnopp"
fmu = "PIDController"
[controller.parameters]
friction_model = 2
'''


def new_controller(name: str, out=".", build: bool = True) -> dict:
    """Write ``out/name/`` (the module docstring) and return {"script", "scenario", "fmu"} paths."""
    if not (re.fullmatch(r"[A-Z][A-Za-z0-9_]*", name or "") and not keyword.iskeyword(name)):
        raise UserError(f"new-controller {name!r}: expected a Python class name starting with a capital letter "
                        "(letters, digits, _): it names the FMU and its slave class")
    from ..registry import FMUS

    if name in FMUS:
        raise UserError(f"new-controller {name}: the name of a project FMU; choose another")
    folder = Path(out) / name
    if folder.exists():
        raise UserError(f"new-controller {name}: {folder} exists already; choose another name or --out")
    folder.mkdir(parents=True)
    script = folder / f"{name}.py"
    script.write_text(TEMPLATE.format(name=name))
    scenario = folder / f"{name}.toml"
    scenario.write_text(SCENARIO.format(name=name, label=name.lower()))
    paths = {"script": script, "scenario": scenario, "fmu": folder / f"{name}.fmu"}
    if build:
        from .build import build_script

        paths["fmu"] = build_script(script, folder)
    return paths
