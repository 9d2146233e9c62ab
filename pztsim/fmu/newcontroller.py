"""`pztsim new-controller NAME`: your own controller FMU in minutes (docs/your_controller.md).

Writes, into ``DIR/NAME/`` (default: the working folder):

    NAME.py      a pythonfmu slave script with the controller interface the master expects (the inputs of
                 pztctl/component.py's CONTROLLER_INPUTS, x_meas, x_ref, v_ref, a_ref; output u), units on every
                 variable, the output dependencies, and a PD law with the identified friction and the inertia
                 fed forward and an integral at rest (every committed axis rests within 1 um), whose ``u``
                 is computed when it is read (from the inputs of this communication point: no one-step
                 delay) while ``do_step`` only advances its state; its docstring says what to change
    NAME.toml    a scenario that runs it beside the project's fair PID on the paper's x cubic 5 mm/s move
    NAME.fmu     the FMU, built from NAME.py (``pztsim build NAME.py`` rebuilds it after you edit the script)

so that ``pztsim run DIR/NAME/NAME.toml`` runs with no edits.  Library rules: returns the paths, raises
UserError for a bad name or an existing folder, BuildError for a failed build.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path

from pztctl.component import CONTROLLER_INPUTS

from ..checks import shown
from ..errors import UserError

TEMPLATE = '''"""{name}: my position controller for the pztsim stage, an FMI 2.0 co-simulation slave (pythonfmu).

The interface the pztsim master expects (docs/your_controller.md):
    inputs   {input_list}: the encoder and the reference at this point
    output   u [V]: the command, applied by the plant over the coming step
Timing: at each communication point t_k the master sets the inputs, reads u, then calls do_step(t_k, h).
So u must answer the inputs *as they are now*: it is computed in its getter (below), and do_step only
advances the controller's own state (the velocity estimate, the integral at rest) over [t_k, t_k + h].  A u
computed inside do_step would act one step late.  OUTPUT_DEPENDENCIES declares that u depends directly on the
inputs.

The law (every value SI), e = x_ref - x_meas, v_hat a first-order filtered backward difference of the encoder:

    u = Kp e + Kd (v_ref - v_hat) + Kff (F_ff + M a_ref) / Kf + Ki I
    F_ff = Fc_pos + sigma2_pos v_ref while v_ref > 0,  -Fc_neg + sigma2_neg v_ref while v_ref < 0,  0 at rest

the PD plus the identified friction (Coulomb level and viscous slope per direction: the LuGre fit of
data/identified/<axis>_axis.json, alpha0 and sigma2) and the inertia fed forward; and, while the reference
rests, I = the integral of e (beyond a dead band of 3 encoder counts, reset when e changes sign, held to the
Coulomb level once the slide breaks away), which pushes the slide through its stuck friction to within a
count or two of the target.

What to change:
  - the friction and the mass are the x axis's (HR2, data/identified/x_axis.json and the x preset); for the
    y axis (HR4) set Fc_pos = 1.80, Fc_neg = 1.60, sigma2_pos = 17.0, sigma2_neg = 30.3, M = 0.40
    (data/identified/y_axis.json), in the scenario's [controller.parameters] or [axes.y.controllers.<label>];
  - Kp, Kd: the tracking; Kff = 0 drops the feedforward, Ki = 0 the rest action;
  - the law itself: command() (what u is now) and do_step() (the state); then `pztsim build {name}.py --out .`.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

INPUTS = {inputs!r}
# output -> the inputs it depends on directly (read by `pztsim build`)
OUTPUT_DEPENDENCIES = {{"u": {u_deps!r}, "e": ["x_meas", "x_ref"]}}


class {name}(Fmi2Slave):
    author = "me"
    description = "My position controller for the pztsim stage"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # inputs, set by the master at every communication point
        self.x_meas = self.x_ref = self.v_ref = self.a_ref = 0.0
        # parameters (SI): gains, the identified friction and mass to feed forward, the command limit, the filter
        self.Kp = 1.0e4        # V/m      (the paper's PID: 10 V/mm)
        self.Kd = 7.0          # V.s/m
        self.Ki = 1.0e7        # V/(m.s)  at rest: 1 um of error adds 10 V/s (the break-away force within 0.1 s)
        self.Fc_pos = 0.610    # N        Coulomb level moving +, the x axis's (alpha0)
        self.Fc_neg = 0.630    # N        Coulomb level moving -
        self.sigma2_pos = 10.8  # N.s/m   viscous slope moving + (sigma2)
        self.sigma2_neg = 19.1  # N.s/m   viscous slope moving -
        self.M = 0.1425        # kg       the slide's mass (x preset)
        self.Kf = 1.0          # N/V      the driver's force per volt
        self.Kff = 1.0         # 1        share of the feedforward (0: none)
        self.u_max = 10.0      # V
        self.f_v = 150.0       # Hz       bandwidth of the velocity estimate
        self.e_band = 0.3e-6   # m        no rest action within this error (3 counts of the 0.1 um encoder)
        self.v_release = 1e-4  # m/s      at rest, a slide faster than this has broken away
        # state, advanced by do_step
        self._x_last = None
        self._v_hat = 0.0
        self._integral = 0.0
        for name, (unit, text) in INPUTS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=f"{{text}} [{{unit}}]"))
        self.register_variable(Real("u", causality=Fmi2Causality.output, description="Command voltage [V]",
                                    getter=self.command))
        self.register_variable(Real("e", causality=Fmi2Causality.output, description="Tracking error [m]",
                                    getter=lambda: self.x_ref - self.x_meas))
        for name, unit, text in (("Kp", "V/m", "Proportional gain"), ("Kd", "V.s/m", "Derivative gain"),
                                 ("Ki", "V/(m.s)", "Integral gain at rest"), ("Fc_pos", "N", "Coulomb level moving +"),
                                 ("Fc_neg", "N", "Coulomb level moving -"), ("sigma2_pos", "N.s/m", "Viscous slope +"),
                                 ("sigma2_neg", "N.s/m", "Viscous slope -"), ("M", "kg", "Mass fed forward"),
                                 ("Kf", "N/V", "Driver force per volt"), ("Kff", "1", "Share of the feedforward"),
                                 ("u_max", "V", "Command limit"), ("f_v", "Hz", "Bandwidth of the velocity estimate"),
                                 ("e_band", "m", "Dead band of the rest action"),
                                 ("v_release", "m/s", "Speed of a break-away at rest")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=f"{{text}} [{{unit}}]"))

    def friction(self, v):
        """The identified friction at the reference velocity v [N] (0 at rest)."""
        if v > 0.0:
            return self.Fc_pos + self.sigma2_pos * v
        if v < 0.0:
            return -self.Fc_neg + self.sigma2_neg * v
        return 0.0

    def command(self):
        """u for the inputs as they are now (called when the master reads u)."""
        e = self.x_ref - self.x_meas
        feedforward = self.Kff * (self.friction(self.v_ref) + self.M * self.a_ref) / self.Kf
        u = self.Kp * e + self.Kd * (self.v_ref - self._v_hat) + feedforward + self.Ki * self._integral
        return max(-self.u_max, min(self.u_max, u))

    def do_step(self, current_time, step_size):
        """Advance the state over [t, t + h] with the inputs of t held: the velocity estimate, the rest action."""
        if self._x_last is not None and step_size > 0.0:
            a = 1.0 - math.exp(-2.0 * math.pi * self.f_v * step_size)
            self._v_hat += a * ((self.x_meas - self._x_last) / step_size - self._v_hat)
        self._rest_action(self.x_ref - self.x_meas, step_size)
        self._x_last = self.x_meas
        return True

    def _rest_action(self, e, h):
        """The integral of e while the reference rests (the module docstring); zero while it moves."""
        if self.v_ref != 0.0 or self.Ki <= 0.0:
            self._integral = 0.0
            return
        if abs(e) <= self.e_band:
            return
        if e * self._integral < 0.0:  # crossed the target: start again from zero
            self._integral = 0.0
        new = self._integral + e * h
        if abs(self._v_hat) > self.v_release:  # broke away: no more than the Coulomb level, or it would slip on
            level = (self.Fc_pos if new > 0.0 else self.Fc_neg) / (self.Kf * self.Ki)
            new = max(-level, min(level, new))
        if abs(self.command()) < self.u_max or abs(new) < abs(self._integral):  # no wind-up at the limit
            self._integral = new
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


def _template_names() -> set:
    """The names the slave script binds or reads at module level besides its class (``Real``, ``INPUTS``, ...) and
    Python's built-ins: a class of one of these names would shadow it (``Real`` made a script that cannot build)."""
    import ast
    import builtins

    tree = ast.parse(TEMPLATE.format(name="NameOfTheClass", inputs={}, u_deps=[], input_list=""))
    names = set(dir(builtins))
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name != "NameOfTheClass":
            names.add(node.name)
    return names


def new_controller(name: str, out=".", build: bool = True) -> dict:
    """Write ``out/name/`` (the module docstring) and return {"script", "scenario", "fmu"} paths."""
    if not (re.fullmatch(r"[A-Z][A-Za-z0-9_]{0,99}", name or "") and not keyword.iskeyword(name)):
        raise UserError(f"new-controller {shown(name)}: expected a Python class name of 1 to 100 characters starting "
                        "with a capital letter (letters, digits, _): it names the FMU and its slave class")
    from ..registry import FMUS

    if name in FMUS:
        raise UserError(f"new-controller {name}: the name of a project FMU; choose another")
    if name in _template_names():
        raise UserError(f"new-controller {name}: a name the template itself uses (an import, a table or a Python "
                        "built-in); choose another")
    from ..runner import writable_dir

    folder = writable_dir(Path(out), "--out") / name
    if folder.exists():
        raise UserError(f"new-controller {name}: {folder} exists already; choose another name or --out")
    folder.mkdir(parents=True)
    script = folder / f"{name}.py"
    input_list = ", ".join(f"{n} [{unit}]" for n, (unit, _) in CONTROLLER_INPUTS.items())
    script.write_text(TEMPLATE.format(name=name, inputs=dict(CONTROLLER_INPUTS), u_deps=list(CONTROLLER_INPUTS),
                                      input_list=input_list))
    scenario = folder / f"{name}.toml"
    scenario.write_text(SCENARIO.format(name=name, label=name.lower()))
    paths = {"script": script, "scenario": scenario, "fmu": folder / f"{name}.fmu"}
    if build:
        from .build import build_script

        paths["fmu"] = build_script(script, folder)
    return paths
