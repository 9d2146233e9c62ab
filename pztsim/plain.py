"""The plain back end of the master: the FMUs' own components, driven as Python classes (no FMI).

Each project FMU runs a ``fmu_common.component.Component`` behind the pythonfmu facade of
fmu_common/facade.py.  ``PlainInstance`` offers the master (pztsim/master.py) the same interface as
``pztsim.fmi.FmuInstance`` over the same component class, so a run on this back end executes the same
model code, in the same order, as the run through the FMUs, without the FMI calls: the benchmark's
"plain classes" figure and the tests' closed loops.
"""

from __future__ import annotations

import math
from functools import partial
from math import isfinite

from .errors import FmuError, UserError
from .registry import component_class


def component_variables(fmu_name: str, causality=None) -> list:
    """The variable names of the project FMU ``fmu_name``'s component (of one causality, or all)."""
    return [v.name for v in component_class(fmu_name).VARIABLES if causality is None or v.causality == causality]


class PlainInstance:
    """One component instance with FmuInstance's interface (failures raise FmuError likewise)."""

    def __init__(self, fmu_name: str, instance_name: str):
        self.cls = component_class(fmu_name)
        self.name = instance_name
        self.where = fmu_name
        self.log_lines: list[str] = []
        self.time = 0.0
        self.c = None
        self._vars = {v.name: v for v in self.cls.VARIABLES}

    def _log(self, message, level="info"):
        self.log_lines.append(f"[{'ok' if level == 'info' else level}] {message}")

    def names(self, causality=None):
        return [v.name for v in self.cls.VARIABLES if causality is None or v.causality == causality]

    def _fail(self, function, status, extra=()):
        raise FmuError(self.name, function, self.time, status, self.log_lines + list(extra))

    # -- life cycle -------------------------------------------------------------------------------------
    def instantiate(self, start_time: float, parameters: dict | None = None, stop_time=None):
        self.c = self.cls(log=self._log)
        self.time = start_time
        self.c.setup(start_time)
        if parameters:
            self.set(parameters)

    def exit_initialization(self):
        try:
            self.c.initialize()
        except ValueError as exc:
            self._log(f"{self.cls.NAME} refused its parameters: {exc}", "error")
            self._fail("fmi2ExitInitializationMode", "error")

    def close(self):
        self.c = None

    # -- values -----------------------------------------------------------------------------------------
    def set(self, values: dict):
        for name, value in values.items():
            var = self._vars.get(name)
            if var is None:
                raise UserError(f"{self.name} ({self.where}) has no variable {name!r}")
            if var.causality == "parameter":
                self.c.set_parameter(name, value)
            elif var.causality == "input":
                self.c.set_input(name, value)
            else:
                raise UserError(f"{self.name} ({self.where}): {name!r} is an output; it cannot be set")

    def real_port(self, names):
        for n in names:
            if n not in self._vars:
                raise UserError(f"{self.name} ({self.where}) has no variable {n!r}")
        return tuple(names)

    def set_port(self, port, values):
        c = self.c
        for n, v in zip(port, values):
            c.set_input(n, v)

    def get_port(self, port):
        c = self.c
        values = [float(c.get_output(n)) if self._vars[n].causality == "output" else c.get_input(n) for n in port]
        for v in values:
            if not math.isfinite(v):
                self._fail("fmi2GetReal", "non-finite output", [f"non-finite value among {list(port)}: {values}"])
        return values

    def reader(self, port):
        """``get_port(port)`` as a function of no argument, made once for the stepping loop (pztsim/master.py):
        the component's own reader (fmu_common/component.py), its Integers as floats, the same check."""
        kinds = [self._vars[n] for n in port]
        if any(v.causality != "output" for v in kinds):
            return partial(self.get_port, port)
        read = self.c.reader(port)
        integers = [i for i, v in enumerate(kinds) if v.kind == "Integer"]

        def get():
            values = read()
            for i in integers:
                values[i] = float(values[i])
            for v in values:
                if not isfinite(v):
                    self._fail("fmi2GetReal", "non-finite output", [f"non-finite value among {list(port)}: {values}"])
            return values

        return get

    def writer(self, port):
        """``set_port(port, values)`` as a function of the values, made once for the stepping loop."""
        if any(self._vars[n].causality != "input" for n in port):
            return partial(self.set_port, port)
        return self.c.writer(port)

    def get(self, names):
        return dict(zip(names, self.get_port(self.real_port(names))))

    def step(self, t: float, h: float):
        self.time = t
        if not self.c.step(t, h):
            self._fail("fmi2DoStep", "discard")
