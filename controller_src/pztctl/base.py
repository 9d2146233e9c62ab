"""What the two control laws share: parameter tables, validation, the parameter error, the choice of parts.

A parameter table maps each FMU parameter name to ``Param(default, unit, description, rule)``; the
slaves (FATController.py, PIDController.py) register exactly these, and the plain laws take them as
keyword arguments.  Every value is SI.  ``rule`` says what ``reset()`` accepts:

    "finite"    any finite number          "positive"  > 0          "nonneg"  >= 0
    an Integer choice of ``CHOICES``: "model" (friction_model), "velocity" (friction_velocity), "basis" (the
    FAT's basis), "flag" (a switch), "delay" (delay_compensation)

A Real parameter is also refused beyond a magnitude (issue 12: Qf_inv = 1e300 gave garbage with fmi2OK):
|value| <= 1e6 for the adaptation gain Qf_inv (default 20: beyond, the weights' update overflows within a
few steps), <= 1e12 for everything else (six orders above the largest default, Q11 = 2e6).

A law is a composition of parts (common.py), each chosen once by one parameter through a ``Choice``
(scipy's ``METHODS = {'RK45': RK45}``): the loop that runs them never asks which part it has.  A choice
also says which parameters only some of its parts read, so a parameter that has no effect in the chosen
composition can be refused by name (``refuse_unused``) instead of being ignored.
"""

import math
import sys
from collections import namedtuple

Param = namedtuple("Param", "default unit description rule")

# the Integer rules: value -> what it means (the error names every choice)
CHOICES = {
    "model": {0: "none", 1: "LuGre", 2: "Karnopp-modified LuGre"},
    "velocity": {0: "velocity estimate", 1: "reference-led"},
    "basis": {0: "paper", 1: "directional", 2: "direction"},
    "flag": {0: None, 1: None},
    "delay": {0: "direct feedthrough", 1: "one step of input delay compensated"},
    "stuck": {0: "v_hat", 1: "lag-matched", 2: "lag-matched, a slip past the reference against the plan read as 0"},
}
INTEGER_RULES = tuple(CHOICES)
PARAMETER_LIMITS = {"Qf_inv": 1e6}
MAGNITUDE_LIMIT = 1e12


class ControllerParameterError(ValueError):
    """A nonsensical controller parameter; the message names it and says what was expected."""


def merge_params(table, given, owner):
    """Defaults of ``table`` updated with ``given``; unknown names are refused."""
    unknown = sorted(set(given) - set(table))
    if unknown:
        raise ControllerParameterError(
            f"{owner}: unknown parameter(s) {unknown}; expected names from {list(table)}")
    p = {name: spec.default for name, spec in table.items()}
    p.update(given)
    return p


def _choices(rule):
    named = [f"{k} ({v})" if v else f"{k}" for k, v in CHOICES[rule].items()]
    return named[0] if len(named) == 1 else ", ".join(named[:-1]) + " or " + named[-1]


def validate(table, p, owner):
    """Raise ControllerParameterError naming the first parameter of ``p`` that breaks its rule or its limit."""
    for name, spec in table.items():
        value = p[name]
        if spec.rule in CHOICES:
            if value not in tuple(CHOICES[spec.rule]) or isinstance(value, bool):
                raise ControllerParameterError(
                    f"{owner}: parameter {name}: expected {_choices(spec.rule)}, got {value!r}")
            continue
        try:
            ok = math.isfinite(value)
        except TypeError:
            ok = False
        if not ok:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected a finite number, got {value!r}")
        if spec.rule in ("positive", "nonneg") and value and abs(value) < sys.float_info.min:  # scales, not positions
            raise ControllerParameterError(f"{owner}: parameter {name}: expected 0 or a magnitude of at least "
                                           f"{sys.float_info.min!r} (a subnormal double has lost its precision), "
                                           f"got {value!r}")
        if spec.rule == "positive" and not value > 0.0:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected > 0, got {value!r}")
        if spec.rule == "nonneg" and not value >= 0.0:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected >= 0, got {value!r}")
        limit = PARAMETER_LIMITS.get(name, MAGNITUDE_LIMIT)
        if abs(value) > limit:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected |value| <= {limit:g}, got {value!r}")


def require(condition, name, expected, value, owner):
    """A cross-parameter rule: raise naming ``name`` unless ``condition``."""
    if not condition:
        raise ControllerParameterError(f"{owner}: parameter {name}: expected {expected}, got {value!r}")


def number(value):
    """A parameter value as the messages write it: 0, 1, 0.5, 2.5e-05."""
    return f"{value:.12g}"


def positive(value):
    """The key of a choice made by a Real: whether it is > 0 (0 = that option off)."""
    return value > 0.0


class Choice:
    """One part of a composition, chosen by the value of one parameter.

    ``parts`` maps ``key(value)`` (the Integer itself, or ``positive``: whether a Real is > 0) to the part;
    ``owns`` lists the parameters that only some of these parts read: each part class names those it reads
    in ``USES`` and its meaning in ``NAME``, and with any other part they have no effect (``unused``).
    Adding a part is one entry in ``parts`` (and its USES)."""

    def __init__(self, param, parts, owns=(), key=int):
        self.param, self.parts, self.owns, self.key = param, parts, tuple(owns), key

    def part(self, p):
        return self.parts[self.key(p[self.param])]

    def unused(self, p):
        """{name: why} for the parameters of ``owns`` that the chosen part does not read."""
        if not self.owns:
            return {}
        part = self.part(p)
        why = f"has no effect with {self.param} = {number(p[self.param])} ({part.NAME})"
        return {name: why for name in self.owns if name not in part.USES}


def unused_parameters(choices, p):
    """{name: why} over ``choices`` in order (an outer choice's reason first: v_nom with basis = 0 is the
    basis's, not c_v's)."""
    out = {}
    for choice in choices:
        for name, why in choice.unused(p).items():
            out.setdefault(name, why)
    return out


class NoState:
    """A part that keeps nothing between samples (the choice that switches a behaviour off): built from the
    law's parameters like every part, and its snapshot for FMI's get/setFMUstate is None."""

    def __init__(self, *args):
        pass

    def get_state(self):
        return None

    def set_state(self, s):
        pass


def refuse_unused(unused, table, p, owner):
    """Raise naming the first parameter of ``unused`` whose value is not its default (a default is harmless:
    every FMU parameter always has a value)."""
    for name, why in unused.items():
        default = table[name].default
        if p[name] != default:
            raise ControllerParameterError(f"{owner}: parameter {name}: {why}; expected {number(default)} "
                                           f"(its default), got {p[name]!r}")


def clip(value, limit):
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value
