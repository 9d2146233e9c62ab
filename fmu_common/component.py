"""The small contract every pztsim FMU implements, and what all of them share.

A ``Component`` is a plain Python co-simulation unit: no pythonfmu, no FMI.  ``facade.Facade`` turns any
subclass into an FMI 2.0 co-simulation slave; ``pztsim``'s plain back end drives the same class directly,
so the FMU and the plain run execute the same code.  A subclass declares its variables in tables and
implements four methods:

    VARIABLES       list of ``Var`` in the order of the FMU's value references
    _initialize()   build the model from ``self.params`` (exitInitializationMode); raise ValueError
                    naming the parameter to refuse them
    _get(name)      the value of an output
    _step(t, h)     advance over [t, t + h] with the inputs held; True, or False after logging why
    _state()/_load(state)  the internal state, as a JSON-able dict (FMU get/set state)

What the base class does for every FMU:
  - parameters and inputs are stored in ``self.params`` / ``self.inputs`` by the tables, with the
    table's type (float or int);
  - non-finite inputs: every ``step`` while an input is not finite logs an error naming it and returns
    False (fmi2Discard) without touching the states; a non-finite value set and then overwritten before
    the step (the latch, recorded by the setter) refuses that one step too;
  - ``log(message, level)`` with level "ok", "info", "warning", "error": the facade maps it onto the
    FMU's logger; the plain back end keeps the lines;
  - ``reader(names)`` / ``writer(names)``: a block of outputs read, of inputs set, as functions made once
    for the plain back end's stepping loop (the values get_output / set_input give and take).
Units: every Real carries one; the facade writes it into the description as "[unit]", which
``pztsim build`` turns into the unit attribute and UnitDefinitions of modelDescription.xml.
"""

import math
from collections import namedtuple
from math import isfinite

# causality: "input" | "output" | "parameter"; kind: "Real" | "Integer"; variability: "continuous" |
# "discrete" | "fixed"; unit: "" for an Integer
Var = namedtuple("Var", "name causality kind unit description variability default")


def inputs(table):
    """``Var``s of continuous Real inputs from {name: (unit, description)} (default 0)."""
    return [Var(n, "input", "Real", u, d, "continuous", 0.0) for n, (u, d) in table.items()]


def outputs(table, discrete=(), integer=()):
    """``Var``s of outputs from {name: (unit, description)}: Real, except the names in ``integer`` (discrete
    Integer outputs, no unit); names in ``discrete`` are discrete."""
    return [Var(n, "output", "Integer", "", d, "discrete", None) if n in integer else
            Var(n, "output", "Real", u, d, "discrete" if n in discrete else "continuous", None)
            for n, (u, d) in table.items()]


GRID_TOLERANCE = 1e-4  # of a step: a running sum of N steps drifts off the grid by at most ~N^2 ulp(h)/2,
                       # under 1e-4 h up to ~1e6 steps; a host that means another time is further off


class Clock:
    """Communication-point time on the step grid t = base + n h counted from an integer n, whatever the
    host's rounding of its own t (issue 29).

    ``advance(t, h)`` after a step over [t, t + h]: while the step size stays h, the end t + h is snapped to
    the nearest grid point base + n h when it is within ``GRID_TOLERANCE`` h of it, so a master that forms
    t_k = t0 + k h (pztsim's) and one that sums its steps (t += h: OMSimulator, ecospy) give the same
    time bit for bit; a new step size, or a t off the grid (a host that means another time), starts a new
    grid at t.  The base is the experiment's start time t0 (``reset``)."""

    def __init__(self, t0=0.0):
        self.reset(t0)

    def reset(self, t0):
        self.base = float(t0)
        self.h = None
        self.n = 0
        self.time = self.base

    def advance(self, t, h):
        t, h = float(t), float(h)
        if not (math.isfinite(t) and math.isfinite(h) and h > 0.0):
            self.time = t + h
            return self.time
        if h != self.h:  # a new step size: its grid starts at the current (grid) time
            start = self.time if abs(t - self.time) <= GRID_TOLERANCE * h else t
            self.base, self.h, self.n = start, h, 0
        end = t + h
        n = round((end - self.base) / h)
        if n >= 1 and abs(end - (self.base + n * h)) <= GRID_TOLERANCE * h:
            self.n = n
        else:  # off this grid: a new one from t
            self.base, self.n = t, 1
        self.time = self.base + self.n * self.h
        return self.time

    def get_state(self):
        return [self.base, self.h, self.n, self.time]

    def set_state(self, s):
        self.base, self.h, self.n, self.time = s


class Component:
    """Base class of the plain co-simulation units (see the module docstring)."""

    NAME = "Component"
    VARIABLES = []

    def __init__(self, log=None):
        self.log = log or (lambda message, level="info": None)
        self.params = {v.name: v.default for v in self.VARIABLES if v.causality == "parameter"}
        self.inputs = {v.name: float(v.default) for v in self.VARIABLES if v.causality == "input"}
        self._kinds = {v.name: (int if v.kind == "Integer" else float) for v in self.VARIABLES}
        self.bad_input = None
        self.t0 = 0.0
        self.time = 0.0

    # -- variables --------------------------------------------------------------------------------------
    def set_parameter(self, name, value):
        self.params[name] = self._kinds[name](value)
        self._changed()

    def get_parameter(self, name):
        return self.params[name]

    def set_input(self, name, value):
        value = float(value)
        if not math.isfinite(value) and self.bad_input is None:
            self.bad_input = (name, value)
        self.inputs[name] = value
        self._changed()

    def get_input(self, name):
        return self.inputs[name]

    def get_output(self, name):
        return self._get(name)

    def reader(self, names):
        """A function of no argument giving the outputs ``names`` as a list: what ``get_output`` gives for each,
        in that order, made once for a master's stepping loop (pztsim/plain.py).  A subclass may return a
        faster one that gives the same values (ControllerComponent, ReferenceComponent)."""
        names = tuple(names)
        get = self._get if type(self).get_output is Component.get_output else self.get_output
        return lambda: [get(n) for n in names]

    def writer(self, names):
        """A function setting the inputs ``names`` from a sequence of values, as ``set_input`` sets each (the
        ``_changed`` hook once after all of them), made once for a master's stepping loop."""
        names = tuple(names)
        if type(self).set_input is not Component.set_input:
            set_input = self.set_input
            return lambda values: [set_input(n, v) for n, v in zip(names, values)]

        def write(values):
            inputs = self.inputs  # not bound once: set_state replaces the dict
            for name, value in zip(names, values):
                value = float(value)
                if not isfinite(value) and self.bad_input is None:
                    self.bad_input = (name, value)
                inputs[name] = value
            self._changed()

        return write

    def _changed(self):
        """Hook: an input or a parameter changed (a component caching its outputs drops the cache)."""

    # -- life cycle -------------------------------------------------------------------------------------
    def setup(self, start_time):
        self.t0 = float(start_time)
        self.time = self.t0

    def initialize(self):
        """Check the parameters and build the model (exitInitializationMode); ValueError refuses them."""
        self._initialize()
        self.time = self.t0

    def step(self, t, h):
        """Advance over [t, t + h]; False (after logging the reason) refuses the step."""
        bad = None
        for name, value in self.inputs.items():  # a loop, not a generator: no allocation per step
            if not isfinite(value):
                bad = (name, value)
                break
        if bad is None:
            bad = self.bad_input
        if bad is not None:
            name, value = bad
            self.bad_input = None
            self.log(f"input {name} is not finite ({value!r}) at t = {t!r} s; step refused", "error")
            return False
        return self._step(t, h)

    def get_state(self):
        return {"params": dict(self.params), "inputs": dict(self.inputs), "t0": self.t0, "time": self.time,
                "bad_input": list(self.bad_input) if self.bad_input is not None else None, "own": self._state()}

    def set_state(self, state):
        self.params = dict(state["params"])
        self.inputs = dict(state["inputs"])
        self.t0 = state["t0"]
        self.time = state["time"]
        self.bad_input = tuple(state["bad_input"]) if state["bad_input"] is not None else None
        self._load(state["own"])

    # -- the contract -----------------------------------------------------------------------------------
    def _initialize(self):
        raise NotImplementedError

    def _get(self, name):
        raise NotImplementedError

    def _step(self, t, h):
        raise NotImplementedError

    def _state(self):
        return {}

    def _load(self, state):
        pass
