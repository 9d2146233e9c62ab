"""The plant's parameter check: ``validate_parameters`` raises ParameterError naming the first nonsensical one."""

import math
import sys

from .presets import INTEGER_PARAMETERS, PARAMETERS

MAX_SEED = 2**31 - 1  # noise_seed is an FMI Integer (32-bit signed)
# the values of `integrator` (docs/plant.md, "Integrator")
INTEGRATORS = {0: "Dormand-Prince 5(4)", 1: "exponential Rosenbrock exprb43",
               2: "exprb43 where the bristle mode is stiff, Dormand-Prince elsewhere"}


class ParameterError(ValueError):
    """A nonsensical plant parameter; the message names it and says what was expected."""


def validate_parameters(p):
    """Raise ParameterError naming the first nonsensical parameter of dict ``p``."""
    for name in PARAMETERS:
        value = p[name]
        if not math.isfinite(value):
            raise ParameterError(f"parameter {name}: expected a finite number, got {value!r}")
    if p["integrator"] not in INTEGRATORS:
        choices = ", ".join(f"{k} ({name})" for k, name in INTEGRATORS.items())
        raise ParameterError(f"parameter integrator: expected {choices}, got {p['integrator']!r}")
    positive = ("M", "Kf", "sigma0", "u_max", "vs_pos", "vs_neg", "Fc_pos", "Fc_neg", "rtol", "atol_x")
    for name in positive:
        if p[name] <= 0.0:
            raise ParameterError(f"parameter {name}: expected > 0, got {p[name]!r}")
    nonneg = ("Kfv", "v_max", "sigma1", "sigma1_vd", "sigma2_pos", "sigma2_neg", "encoder_resolution",
              "offset_ripple_period", "encoder_noise")
    for name in (*positive, *nonneg):  # scales divided by or quantized with (positions may be any double)
        if p[name] and abs(p[name]) < sys.float_info.min:
            raise ParameterError(f"parameter {name}: expected 0 or a magnitude of at least {sys.float_info.min!r} "
                                 f"(a subnormal double has lost its precision), got {p[name]!r}")
    for name in nonneg:
        if p[name] < 0.0:
            raise ParameterError(f"parameter {name}: expected >= 0, got {p[name]!r}")
    for name in INTEGER_PARAMETERS:
        if not (p[name] == int(p[name]) and 0 <= p[name] <= MAX_SEED):
            raise ParameterError(f"parameter {name}: expected a whole number in 0 .. {MAX_SEED}, got {p[name]!r}")
    for d in ("pos", "neg"):
        if p[f"Fs_{d}"] < p[f"Fc_{d}"]:
            raise ParameterError(
                f"parameter Fs_{d}: expected >= Fc_{d} = {p[f'Fc_{d}']!r}, got {p[f'Fs_{d}']!r}")
    if not 0.0 <= p["offset_ripple"] < 1.0:
        raise ParameterError(f"parameter offset_ripple: expected 0 <= value < 1, got {p['offset_ripple']!r}")
    if p["offset_ripple"] > 0.0 and p["offset_ripple_period"] <= 0.0:
        raise ParameterError("parameter offset_ripple_period: expected > 0 when offset_ripple > 0, "
                             f"got {p['offset_ripple_period']!r}")
    if p["x_min"] >= p["x_max"]:
        raise ParameterError(f"parameter x_min: expected < x_max = {p['x_max']!r}, got {p['x_min']!r}")
    if not p["x_min"] <= p["x0"] <= p["x_max"]:
        raise ParameterError(f"parameter x0: expected within [x_min, x_max] = [{p['x_min']!r}, "
                             f"{p['x_max']!r}], got {p['x0']!r}")
