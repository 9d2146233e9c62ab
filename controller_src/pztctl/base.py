"""What the two control laws share: parameter tables, validation, the parameter error, saturation.

A parameter table maps each FMU parameter name to ``Param(default, unit, description, rule)``; the
slaves (FATController.py, PIDController.py) register exactly these, and the plain laws take them as
keyword arguments.  Every value is SI.  ``rule`` says what ``reset()`` accepts:

    "finite"    any finite number          "positive"  > 0          "nonneg"  >= 0
    "model"     Integer 0, 1 or 2 (friction_model)        "velocity"  Integer 0 or 1 (friction_velocity)
    "basis"     Integer 0 or 1 (the FAT's basis)         "flag"      Integer 0 or 1 (a switch)
"""

import math
from collections import namedtuple

Param = namedtuple("Param", "default unit description rule")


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


def validate(table, p, owner):
    """Raise ControllerParameterError naming the first parameter of ``p`` that breaks its rule."""
    for name, spec in table.items():
        value = p[name]
        if spec.rule == "model":
            if value not in (0, 1, 2) or isinstance(value, bool):
                raise ControllerParameterError(
                    f"{owner}: parameter {name}: expected 0 (none), 1 (LuGre) or 2 (Karnopp-modified LuGre), "
                    f"got {value!r}")
            continue
        if spec.rule == "basis":
            if value not in (0, 1) or isinstance(value, bool):
                raise ControllerParameterError(
                    f"{owner}: parameter {name}: expected 0 (paper) or 1 (directional), got {value!r}")
            continue
        if spec.rule == "flag":
            if value not in (0, 1) or isinstance(value, bool):
                raise ControllerParameterError(f"{owner}: parameter {name}: expected 0 or 1, got {value!r}")
            continue
        if spec.rule == "velocity":
            if value not in (0, 1) or isinstance(value, bool):
                raise ControllerParameterError(
                    f"{owner}: parameter {name}: expected 0 (velocity estimate) or 1 (reference-led), got {value!r}")
            continue
        try:
            ok = math.isfinite(value)
        except TypeError:
            ok = False
        if not ok:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected a finite number, got {value!r}")
        if spec.rule == "positive" and not value > 0.0:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected > 0, got {value!r}")
        if spec.rule == "nonneg" and not value >= 0.0:
            raise ControllerParameterError(f"{owner}: parameter {name}: expected >= 0, got {value!r}")


def require(condition, name, expected, value, owner):
    """A cross-parameter rule: raise naming ``name`` unless ``condition``."""
    if not condition:
        raise ControllerParameterError(f"{owner}: parameter {name}: expected {expected}, got {value!r}")


def clip(value, limit):
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value
