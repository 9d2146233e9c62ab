"""Plausibility of a scenario's numbers: the physical bounds of this stage, and values far off a preset.

Scenario files are SI; the commonest mistake is a value in the paper's units (mm, mm/s, g) typed where SI
is expected (``speed = 5`` meant 5 mm/s).  Two kinds of finding, both naming the file and the key:

- **errors** (ScenarioError, the run does not start): what this stage cannot do or be.  The reference's
  peak speed above the drive's no-load speed v_max (the force droops to zero there: the slide can never
  follow); a friction level the drive can never overcome (Fc or Fs above Kf * u_max); a moving mass
  outside 5 g .. 20 kg (the HR2/HR4 class moves 0.14 / 0.40 kg); a controller's force constant Kc more
  than 10x away from the plant's Kf (its commands would be 10x off); a sine or a circle faster than a tenth
  of the sampling rate (fewer than 10 samples a cycle); a communication step outside 10 us .. 50 ms or a
  run longer than an hour (MAX_STOP_S: 1.44 million samples, ~300 MB of CSV per controller).
- **warnings** (returned; the CLI prints them): a value 100x or more away from the preset's or the law's
  default, with the unit it was probably typed in ("1000 x the preset's 0.1425 kg: a value in g?").
"""

from __future__ import annotations

import math

MAX_STOP_S = 3600.0
STEP_RANGE_S = (1e-5, 0.05)
MASS_RANGE_KG = (0.005, 20.0)
KC_RATIO = 10.0  # the controller's Kc within this factor of the plant's Kf
MIN_SAMPLES_PER_CYCLE = 10
FAR = 100.0  # a value this many times away from its default draws a warning
# defaults that are no scale for a value: the PID's KI = 0.2 V/(m s) is the paper's, no integral action at all;
# a working integral gain is 1e5-1e7 x it (`pztsim tune`, docs/results.md "The tuned PID")
NO_SCALE_DEFAULTS = {("PIDController", "KI")}
PEAK_OVER_AVERAGE = 1.5  # a cubic move with zero end velocities peaks at 1.5 x its average speed

# the unit a value 1000 x too large (k = 1e3) or too small (k = 1e-3) was probably typed in
_TYPED_IN = {
    1e3: {"m": "mm", "m/s": "mm/s", "m/s2": "mm/s2", "kg": "g", "s": "ms", "N": "mN", "V": "mV", "Hz": "mHz"},
    1e-3: {"N/m": "N/mm", "N.s/m": "N.s/mm", "V/m": "V/mm", "V.s/m": "V.s/mm", "V/(m.s)": "V/(mm.s)", "s": "ks",
           "kg": "t", "1/s": "1/ms"},
}


def _log_ratio(value: float, usual: float) -> float | None:
    """log10(value / usual) taken in logs (no underflow for a subnormal value, no overflow for a huge one); None
    when either is 0 or their signs differ."""
    if not (value and usual) or (value < 0) != (usual < 0):
        return None
    return math.log10(abs(value)) - math.log10(abs(usual))


def _hint(log_ratio: float | None, unit: str) -> str:
    """"; a value in mm?" when the value over its usual size (``log_ratio``, its log10) is about 1000 or 1/1000
    and ``unit`` has a milli (or kilo) neighbour that a number is often typed in."""
    if log_ratio is None:
        return ""
    for k, units in _TYPED_IN.items():
        if unit in units and abs(log_ratio - math.log10(k)) < 0.5:
            return f"; a value in {units[unit]}?"
    return ""


def _times(log_ratio: float) -> str:
    """'250 x' or '1/250 of' for a ratio given by its log10 (no float overflow or underflow for any finite pair)."""
    r = 10.0 ** min(abs(log_ratio), 300.0)
    size = f"{r:.0f}" if abs(log_ratio) < 15 else f"1e{abs(log_ratio):.0f}"
    return f"{size} x" if log_ratio >= 0 else f"1/{size} of"


def far_off(where: str, value: float, default: float, unit: str, whose: str) -> str | None:
    """A warning when ``value`` is FAR x or more away from ``default`` (both non-zero, of one sign), else None.
    The ratio is taken in logs, so that a subnormal or huge finite value is compared, not divided into 0 or inf."""
    log_ratio = _log_ratio(value, default)
    if log_ratio is None or abs(log_ratio) < math.log10(FAR):
        return None
    return (f"{where}: {value:g} {unit} is {_times(log_ratio)} {whose} {default:g} {unit}"
            f"{_hint(log_ratio, unit)}").replace("  ", " ")


def check_step(c, step: float):
    lo, hi = STEP_RANGE_S
    if not lo <= step <= hi:
        c.fail("[run] step", f"a communication step of {lo:g} to {hi:g} s (the paper's 400 Hz: 0.0025 s)", step)


def check_run(c, step: float, stop: float):
    """The run's length at its step (the step itself: ``check_step``, which the stop's computation calls first)."""
    if stop > MAX_STOP_S:
        c.fail("[run] stop", f"at most {MAX_STOP_S:g} s of simulated time (pztsim's limit: "
               f"{MAX_STOP_S / step:.3g} samples at this step; split longer studies)", stop)


def check_plant(c, where: str, plant: dict, preset_values: dict, units: dict, preset: str) -> list:
    """Errors (raised through Checker ``c``) and warnings (returned) of one axis's plant parameters."""
    lo, hi = MASS_RANGE_KG
    if not lo <= plant["M"] <= hi:
        c.fail(f"{where} M", f"a moving mass of {lo:g} to {hi:g} kg (preset {preset}: {preset_values['M']:g} kg"
               + _hint(_log_ratio(plant["M"], preset_values["M"]), "kg") + ")", plant["M"])
    drive = plant["Kf"] * plant["u_max"]
    for k in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg"):
        if plant[k] >= drive:
            c.fail(f"{where} {k}", f"a friction force below the drive's maximum Kf * u_max = {drive:g} N (else the "
                   f"slide never moves; preset {preset}: {preset_values[k]:g} N"
                   + _hint(_log_ratio(plant[k], preset_values[k]), "N") + ")", plant[k])
    warnings = []
    for k, v in plant.items():
        w = far_off(f"{where} {k}", v, preset_values[k], units[k], f"preset {preset}'s")
        if w and k not in ("x0",):
            warnings.append(w)
    return warnings


def check_drift(c, where: str, plant: dict, stop: float):
    """The friction level 1 + offset_drift_rate t over the run: above 0 (the plant refuses the step where it reaches
    0) and, for a rising drift, every friction force below the drive's maximum at the run's end (else the slide
    stops moving for good within the run: check_plant's rule, at the drifted level)."""
    rate = plant["offset_drift_rate"]
    level = 1.0 + rate * stop
    if level <= 0.0:
        c.fail(f"{where} offset_drift_rate", f"a drift that keeps the friction level 1 + rate t above 0 over the "
               f"run's {stop:g} s (> {-1.0 / stop:.3g} 1/s)", rate)
    drive = plant["Kf"] * plant["u_max"]
    top = max(plant[k] for k in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg"))
    if rate > 0.0 and top * level >= drive:
        c.fail(f"{where} offset_drift_rate", f"a drift that keeps the friction below the drive's maximum Kf * u_max "
               f"= {drive:g} N over the run's {stop:g} s (< {(drive / top - 1.0) / stop:.3g} 1/s: the largest friction "
               f"force, {top:g} N, times 1 + rate t; the rig's drift is of the order of 0.002 1/s)", rate)


def peak_speed(kind: str, table: dict, ref) -> tuple[float, str, str]:
    """(the reference's peak speed along its path [m/s], the key that sets it, what it is)."""
    if kind == "cubic":
        return PEAK_OVER_AVERAGE * table["speed"], "speed", f"{PEAK_OVER_AVERAGE:g} x the average speed of a move"
    if kind == "polyline":
        return PEAK_OVER_AVERAGE * table["speed"], "speed", f"{PEAK_OVER_AVERAGE:g} x the average speed of a side"
    if kind == "sine":
        return 2 * math.pi * table["frequency"] * table["amplitude"], "frequency", "2 pi frequency amplitude"
    if table["frequency"] > 0:
        return 2 * math.pi * table["frequency"] * table["radius"], "frequency", "2 pi frequency radius"
    return table["speed"], "speed", "the tangential speed"


# what the committed runs use: a reference value 100 x away from these draws a warning
REFERENCE_TYPICAL = {"speed": (0.005, "m/s"), "amplitude": (0.001, "m"), "radius": (0.001, "m"),
                     "frequency": (0.5, "Hz"), "dwell": (0.5, "s")}


def check_reference(c, section: str, kind: str, table: dict, ref, v_max: float, step: float) -> list:
    """The reference within what the drive can do (v_max) and the loop can sample; warnings for values
    far off the committed runs'."""
    peak, key, what = peak_speed(kind, table, ref)
    if v_max > 0 and peak > v_max:
        given = table[key]
        typo = f" (a value in mm/s? {given:g} mm/s = {given / 1e3:g} m/s)" if key == "speed" and peak > 2 * v_max else ""
        c.fail(f"[{section}] {key}", f"a reference the drive can follow: its peak speed ({what}) = {peak:g} m/s is "
               f"above the plant's no-load speed v_max = {v_max:g} m/s{typo}", given)
    f = table.get("frequency", 0.0)
    if kind in ("sine", "circle") and f > 0 and f > 1.0 / (MIN_SAMPLES_PER_CYCLE * step):
        c.fail(f"[{section}] frequency", f"at most {1.0 / (MIN_SAMPLES_PER_CYCLE * step):g} Hz (at least "
               f"{MIN_SAMPLES_PER_CYCLE} samples a cycle at the step {step:g} s)", f)
    warnings = []
    for k, (typical, unit) in REFERENCE_TYPICAL.items():
        v = table.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            w = far_off(f"[{section}] {k}", v, typical, unit, "the committed runs'")
            if w:
                warnings.append(w)
    return warnings


def check_controller(c, where: str, params: dict, defaults: dict, units: dict, plant: dict, fmu: str) -> list:
    """A project controller's parameters against the plant it drives; warnings for values far off the law's
    defaults."""
    kc = params.get("Kc", defaults.get("Kc"))
    if kc is not None and not plant["Kf"] / KC_RATIO <= kc <= plant["Kf"] * KC_RATIO:
        c.fail(f"{where}Kc", f"a force constant within {KC_RATIO:g} x the plant's Kf = {plant['Kf']:g} N/V (the "
               "controller's commands scale with 1/Kc)", kc)
    m = params.get("m")
    if m is not None:
        lo, hi = MASS_RANGE_KG
        if not lo <= m <= hi:
            c.fail(f"{where}m", f"a moving mass of {lo:g} to {hi:g} kg (the plant's: {plant['M']:g} kg"
                   + _hint(_log_ratio(m, plant["M"]), "kg") + ")", m)
    warnings = []
    for k, v in params.items():
        if (fmu, k) in NO_SCALE_DEFAULTS:
            continue
        if k in defaults and isinstance(v, (int, float)) and not isinstance(v, bool):
            w = far_off(f"{where}{k}", v, defaults[k], units.get(k, ""), f"{fmu}'s default")
            if w:
                warnings.append(w)
    return warnings
