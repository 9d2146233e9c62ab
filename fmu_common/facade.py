"""The one FMI layer: a pythonfmu ``Fmi2Slave`` that serves any ``component.Component``.

Each FMU's script is a few lines: ``keep_namespace(globals())``, its OUTPUT_DEPENDENCIES literal (read
by ``pztsim build``), and a subclass of ``Facade`` naming its COMPONENT class.  This module holds the
pythonfmu 0.7 workarounds once (docs/other_tools.md):

  - pythonfmu inserts the FMU's resources/ folder at sys.path[0] on every fmi2Instantiate and never
    removes it: the extra copies are removed here;
  - pythonfmu re-executes the slave script on every fmi2Instantiate and releases one reference to its
    namespace too many: ``keep_namespace`` keeps one extra reference per execution;
  - a slave class that defines no function of its own crashes (segfault in fmi2Instantiate) the second
    time it is instantiated in one process: every script's class defines ``do_step`` (calling this one).

Variables are registered from the component's VARIABLES table: Reals end their description in
"[unit]", parameters are fixed, outputs continuous or discrete as the table says.
"""

import sys

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

_LEVELS = {"ok": Fmi2Status.ok, "info": Fmi2Status.ok, "warning": Fmi2Status.warning, "error": Fmi2Status.error}
_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
                "fixed": Fmi2Variability.fixed}


def keep_namespace(namespace):
    """Call as ``keep_namespace(globals())`` at the top of every slave script (see the module docstring)."""
    sys.modules[namespace["__name__"]].__dict__.setdefault("_pythonfmu_refs", []).append(namespace)


class Facade(Fmi2Slave):
    """Forwards FMI calls to ``self.component`` (an instance of COMPONENT)."""

    COMPONENT = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        while self.resources and sys.path.count(self.resources) > 1:
            sys.path.remove(self.resources)
        self.component = self.COMPONENT(log=self._log)
        for var in self.COMPONENT.VARIABLES:
            self._register(var)

    def _log(self, message, level="info"):
        self.log(message, _LEVELS[level])

    def _register(self, var):
        c = self.component
        if var.causality == "input":
            getter, setter = (lambda n=var.name: c.get_input(n)), (lambda value, n=var.name: c.set_input(n, value))
        elif var.causality == "output":
            getter, setter = (lambda n=var.name: c.get_output(n)), None
        else:
            getter, setter = (lambda n=var.name: c.get_parameter(n)), (lambda value, n=var.name: c.set_parameter(n, value))
        kind = Real if var.kind == "Real" else Integer
        description = f"{var.description} [{var.unit}]" if var.kind == "Real" else var.description
        variability = "fixed" if var.causality == "parameter" else var.variability
        self.register_variable(kind(var.name, causality=_CAUSALITY[var.causality],
                                    variability=_VARIABILITY[variability], description=description,
                                    getter=getter, setter=setter), nested=False)

    # -- FMI life cycle -------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.component.setup(start_time)

    def exit_initialization_mode(self):
        try:
            self.component.initialize()
        except ValueError as exc:
            self.log(f"{type(self).__name__} refused its parameters: {exc}", Fmi2Status.error)
            raise

    def do_step(self, current_time, step_size):
        return self.component.step(current_time, step_size)

    # -- FMU state ------------------------------------------------------------------------------------
    def _get_fmu_state(self):
        return self.component.get_state()

    def _set_fmu_state(self, state):
        self.component.set_state(state)
