"""The system description: one closed loop of a scenario as data, stepped by the master, written by the SSP
export, and the source of the result columns' names.

A ``System`` is its components (instances of FMUs, each with its parameters), the connections between their
variables and the recorded columns.  ``compile_system(scenario, label)`` makes it for one controller of a
scenario: the reference generator (``trajectory`` for one axis, ``path`` for the X-Y table) and, per axis,
the controller and a PZTStage, wired

    reference.<position, velocity, acceleration of the axis>  ->  controller.x_ref, v_ref, a_ref
    plant.x (the encoder)                                      ->  controller.x_meas
    controller.u                                               ->  plant.u      (delay = [run] delay_steps)

Instance names: one axis ``trajectory``, ``<label>``, ``plant``; two axes ``path``, ``<label>_x``,
``plant_x``, ``<label>_y``, ``plant_y``.  Columns: ``time``, then each axis's block, one naming rule for one
axis or two (``column_name``): every column of an axis begins with the axis's name; the position (the
encoder reading) is the axis's name itself, its reference ``<axis>_ref``, the true position ``<axis>_true``,
every other quantity ``<axis>_<quantity>``::

    x_ref, x_v_ref, x_a_ref, x, x_true, x_v, x_F_friction, x_z, x_u, x_u_plant, and the controller's x_F_hat,
    x_f_hat, x_e (those it has); likewise y_ref, y_v_ref, ..., y_u for the y axis (one axis or two)

where ``u`` is the controller's output at t_k and ``u_plant`` the plant's input over [t_k, t_k + h].

The coupling rule of the project's controllers lives here too: under ``coupling = "jacobi"`` (a master
that delays every connection by one step, as OSP libcosim does) they get ``delay_compensation = 1``
unless the scenario sets it (docs/controllers.md, "Delayed masters").
"""

from __future__ import annotations

from dataclasses import dataclass

from pztctl.component import CONTROLLER_INPUTS as _CONTROLLER_INPUTS, DIAGNOSTICS as _CONTROLLER_OUTPUTS

from .errors import UserError
from .references import KINDS
from .registry import PLANT
from .scenario_controllers import instance_parameters

# the controllers' ports: the FMU side's table (controller_src/pztctl/component.py), which the FMUs bundle
CONTROLLER_INPUTS = tuple(_CONTROLLER_INPUTS)
CONTROLLER_DIAGNOSTICS = tuple(n for n in _CONTROLLER_OUTPUTS if n != "u")
PLANT_OUTPUTS = ("x", "x_true", "v", "F_friction", "z")
REFERENCE_COLUMNS = ("x_ref", "v_ref", "a_ref")


@dataclass(frozen=True)
class Component:
    """One FMU instance: ``fmu`` a project FMU name or the path of a user's .fmu.  ``feedthrough``: its
    outputs answer the inputs set at the same communication point (read after setting them)."""

    name: str
    fmu: str
    parameters: dict
    role: str  # "reference" | "controller" | "plant"
    axis: str | None = None
    feedthrough: bool = False


@dataclass(frozen=True)
class Connection:
    source: str  # component name
    output: str  # its output variable
    target: str
    input: str
    delay: int = 0  # whole steps between the source's value and the target's input (0 before the first)


@dataclass(frozen=True)
class Column:
    name: str
    component: str
    variable: str  # an output of the component, or an input (then the value it is given)
    axis: str
    base: str  # the single-axis name of the column (x_ref, v_ref, ..., u, u_plant, F_hat)


@dataclass(frozen=True)
class System:
    name: str
    components: tuple
    connections: tuple
    columns: tuple  # after "time"
    step: float
    n_steps: int
    coupling: str

    @property
    def column_names(self) -> list:
        return ["time", *(c.name for c in self.columns)]

    @property
    def axes(self) -> list:
        return [c.axis for c in self.components if c.role == "plant"]

    def component(self, name: str) -> Component:
        return next(c for c in self.components if c.name == name)

    def axis_columns(self, axis: str) -> dict:
        """{single-axis column name (x_ref, v_ref, x, u, ...): this system's column name} of one axis."""
        return {c.base: c.name for c in self.columns if c.axis == axis}


def column_name(axis: str, quantity: str) -> str:
    """The column of ``quantity`` (its single-axis name: x_ref, v_ref, x, x_true, u, F_hat, ...) of ``axis``:
    the module docstring's rule, e.g. ("y", "x") -> "y", ("y", "x_ref") -> "y_ref", ("x", "u") -> "x_u"."""
    return {"x_ref": f"{axis}_ref", "x": axis, "x_true": f"{axis}_true"}.get(quantity, f"{axis}_{quantity}")


def axis_column_names(axis: str | None, diagnostics) -> list:
    """The column names of one axis's block (``axis`` None: the single-axis quantity names x_ref, v_ref,
    ..., u, u_plant, F_hat, ...; else by ``column_name``: x_ref, x_v_ref, x_a_ref, x, x_true, x_v, ...)."""
    names = [*REFERENCE_COLUMNS, *PLANT_OUTPUTS, "u", "u_plant", *diagnostics]
    return names if axis is None else [column_name(axis, n) for n in names]


def controller_diagnostics(outputs, where, inputs) -> list:
    """The diagnostic outputs (F_hat, f_hat, e) a controller has, after checking that it is one: the inputs
    x_meas, x_ref, v_ref, a_ref and the output u (UserError naming ``where`` otherwise)."""
    outputs, inputs = set(outputs), set(inputs)
    missing = [n for n in CONTROLLER_INPUTS if n not in inputs] + (["u"] if "u" not in outputs else [])
    if missing:
        raise UserError(f"{where}: not a controller FMU: missing {missing}; expected inputs "
                        f"{list(CONTROLLER_INPUTS)} and output u")
    return [n for n in CONTROLLER_DIAGNOSTICS if n in outputs]


def compile_system(scenario, label: str, diagnostics=CONTROLLER_DIAGNOSTICS, *, coupling: str | None = None,
                   fmu: str | None = None) -> System:
    """The closed loop of ``scenario`` with its controller ``label``.

    diagnostics  the controller's diagnostic outputs to record (those among F_hat, f_hat, e its FMU has)
    coupling     the master's coupling, if not the scenario's (the SSP export writes a Jacobi loop)
    fmu          the controller's FMU, if not the scenario's name for it (a resolved path)"""
    spec = scenario.controller(label)
    kind = KINDS[scenario.reference_kind]
    coupling = coupling or scenario.coupling
    two = scenario.two_axes
    ref = "path" if two else "trajectory"
    components = [Component(ref, kind.fmu, kind.parameters(scenario.reference), "reference")]
    connections, columns = [], []
    diag = [d for d in CONTROLLER_DIAGNOSTICS if d in diagnostics]
    for axis, a in scenario.axes.items():
        ctrl, plant = (f"{label}_{axis}", f"plant_{axis}") if two else (label, "plant")
        components += [Component(ctrl, fmu or spec.fmu, instance_parameters(coupling, spec.fmu, spec.parameters[axis]),
                                 "controller", axis, feedthrough=True),
                       Component(plant, PLANT, dict(a.plant), "plant", axis)]
        pos, vel, acc = kind.signals(axis)
        connections += [Connection(ref, pos, ctrl, "x_ref"), Connection(ref, vel, ctrl, "v_ref"),
                        Connection(ref, acc, ctrl, "a_ref"), Connection(plant, "x", ctrl, "x_meas"),
                        Connection(ctrl, "u", plant, "u", scenario.delay_steps)]
        sources = [(ref, pos), (ref, vel), (ref, acc), *((plant, v) for v in PLANT_OUTPUTS), (ctrl, "u"),
                   (plant, "u"), *((ctrl, d) for d in diag)]
        columns += [Column(n, comp, var, axis, base) for n, base, (comp, var) in
                    zip(axis_column_names(axis, diag), axis_column_names(None, diag), sources)]
    return System(scenario.name, tuple(components), tuple(connections), tuple(columns), scenario.step,
                  scenario.n_steps, coupling)
