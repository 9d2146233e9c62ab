"""The ReadMe.md and the ``<Model>_ref.py`` script of each Cross-Check folder (pztsim/crosscheck/export.py)."""

from __future__ import annotations

import json

from . import cases

_SCRIPT = '''"""{name}_ref.py: how {name}_ref.csv was made, and a check of any result against it.

Written by `pztsim export-cross-check`; needs only Python 3 and fmpy (pip install fmpy), not pztsim.

    python {name}_ref.py                 simulate {name}.fmu as fmpy's cross-check does (fmpy.simulate_fmu with
                                         {inputs}the StopTime of {name}_ref.opt and the FMU's own
                                         communication step), write {name}_out.csv, compare with {name}_ref.csv
    python {name}_ref.py OUT.csv         compare another importer's result OUT.csv with {name}_ref.csv

Passing: every variable of {name}_ref.csv at every reference time (matched within 1 % of a step) within
its tolerance below (absolute, SI units; ReadMe.md says why each), except at the instants listed in
EVENTS, where the output jumps exactly at a communication point and either side is right.
Exit status 0 when it passes, 1 otherwise.
"""

import os
import sys

import numpy as np

TOLERANCES = {tolerances}
EVENTS = {events}
STEP = {step!r}
STOP = {stop!r}
HERE = os.path.dirname(os.path.abspath(__file__))


def read(path):
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="")


def simulate():
    import fmpy
    from fmpy.util import read_csv, write_csv

    in_csv = os.path.join(HERE, "{name}_in.csv")
    signals = read_csv(in_csv) if os.path.isfile(in_csv) else None
    result = fmpy.simulate_fmu(os.path.join(HERE, "{name}.fmu"), validate=False, step_size=STEP, stop_time=STOP,
                               input=signals, output=list(TOLERANCES))
    write_csv("{name}_out.csv", result)
    return read("{name}_out.csv")


def main(argv):
    result = read(argv[1]) if len(argv) > 1 else simulate()
    reference = read(os.path.join(HERE, "{name}_ref.csv"))
    failed = False
    for name, tol in TOLERANCES.items():
        if name not in result.dtype.names:
            print(f"{{name}}: missing from the result")
            failed = True
            continue
        worst, at = 0.0, None
        for row in reference:
            t = float(row["time"])
            if any(abs(t - s) < 0.01 * STEP for s in EVENTS.get(name, [])):
                continue
            i = int(np.argmin(np.abs(result["time"] - t)))
            if abs(result["time"][i] - t) > 0.01 * STEP:
                worst, at = float("inf"), t
                break
            d = abs(float(result[name][i]) - float(row[name])) / tol
            if d > worst:
                worst, at = d, t
        ok = worst <= 1.0
        failed |= not ok
        print(f"{{'ok  ' if ok else 'FAIL'}} {{name}}: largest deviation {{worst:.3g}} x its tolerance {{tol:g}}"
              + (f" (at t = {{at:g}} s)" if at is not None else ""))
    print("passed" if not failed else "failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
'''


def script(name: str, tolerances: dict, events: dict) -> str:
    return _SCRIPT.format(name=name, tolerances=json.dumps({k: v[0] for k, v in tolerances.items()}),
                          events=json.dumps(events), step=cases.STEP, stop=cases.STOP,
                          inputs=f"{name}_in.csv, " if name not in _NO_INPUTS else "")


_NO_INPUTS = ("TrajectoryGenerator", "PathGenerator")


def readme(name: str, tolerances: dict, facts: dict, has_inputs: bool) -> str:
    from .. import __version__

    lines = [f"# {name}", "", f"Exported by pztsim {__version__} (`pztsim export-cross-check DIR`), FMI 2.0 "
             "co-simulation.  The FMU needs a CPython 3.10 to 3.13 on the machine (its model is Python source run "
             "by PythonFMU's binary behind a shim that finds the Python); it needs nothing else, not pztsim.", "",
             "## What the test shows", "", cases.WHAT_IT_SHOWS[name], "",
             "## How it runs", "",
             f"From 0 to {cases.STOP:g} s at the FMU's default communication step {cases.STEP:g} s "
             f"({cases.N_STEPS} steps; fmpy's cross-check takes the step from the FMU's DefaultExperiment, which "
             f"is the StepSize of `{name}_ref.opt`), every parameter at its default.  `{name}_ref.csv` holds "
             "the outputs at every communication point, as `fmpy.simulate_fmu` gave them; "
             f"`{name}_ref.py` is the script that made it (and checks a result, below).  RelTol (1e-9) is the "
             "FMU's DefaultExperiment tolerance, the relative tolerance of the plant's internal integrator "
             "(the controllers and generators are discrete-time and integrate nothing).", "",
             "The sample at t_k+1 is read after fmi2DoStep(t_k, h), before the inputs of t_k+1 are set (fmpy's "
             "order).  Outputs that depend directly on the inputs (the controllers' u, e, F_hat, f_hat; declared "
             "in ModelStructure) are therefore recorded with the inputs of the step just taken; an importer that "
             "sets the next inputs before it reads the outputs records other values for them."]
    if has_inputs:
        lines += ["", f"`{name}_in.csv`: every input is constant over each communication step [t_k, t_k+1).  For "
                  "each run of equal values from step a to step b the file holds the rows t_a - h/4 and "
                  "t_b + h/4, so at every communication point (and within h/4 of it) linear interpolation, "
                  "which the rules ask for, and sample-and-hold both give the step's value, and no two rows share a "
                  "time (no input events).  An importer that reads the inputs at its communication points feeds "
                  "the FMU exactly what made the reference."]
    lines += ["", "## Passing", "",
              "fmpy's cross-check passes a result whose every signal stays, for at least 90 % of its samples, "
              "within a band of 10 % of the signal's range around the reference (fmpy.util.validate_result).  "
              "These references hold to far tighter bounds: every variable at every reference time within the "
              "absolute tolerance below, set from the quantity's own uncertainty.  "
              f"`python {name}_ref.py` simulates with fmpy and checks; `python {name}_ref.py OUT.csv` checks "
              "another importer's result.", "",
              "| variable | tolerance (SI) | why |", "|---|---|---|"]
    lines += [f"| `{n}` | {tol:g} | {why} |" for n, (tol, why) in tolerances.items()]
    lines += [f"| `{n}` | not compared | the internal integrator's substep count of the step: its work, not a "
              "result (in the reference because fmpy's cross-check reads every output from it) |"
              for n in cases.UNCOMPARED.get(name, ())]
    lines += ["", "## Checked when exported", ""]
    if has_inputs:
        worst = max(facts["perturbed"].values()) if facts["perturbed"] else 0.0
        lines.append(f"- Not chaotic: the same simulation with every input scaled by 1 + 1e-12 and by 1 - 1e-12 "
                     f"(more than the rounding of this file or of an interpolation) stays within {worst:.2g} of a "
                     "tolerance of the reference at every sample (the export refuses more than 0.1): no threshold "
                     "of the model sits within rounding of a communication point.")
    events = facts.get("events") or {}
    if events:
        jumps = "; ".join(f"`{n}` at t = {', '.join(f'{t:g}' for t in ts)} s" for n, ts in events.items())
        lines.append(f"- Jumps at communication points: {jumps}.  There the output's values just before and just "
                     "after the instant differ (the move starts or ends exactly at a communication point); an "
                     "importer whose time is off by a rounding sees either, and both are right, so the check "
                     "skips that one sample of that variable (the script's EVENTS).")
    elif not has_inputs:
        lines.append(f"- No output jumps at a communication point (checked {cases.ROUNDING:g} s either side of every "
                     "one, more than a rounding of the time): an importer whose time is off by a rounding gets the "
                     "same outputs.")
    return "\n".join(lines) + "\n"


def platform_note(platform: str, made_on: str) -> str:
    """The section appended to the ReadMe.md of a folder for a platform the reference was not made on."""
    text = f"\n## On {platform}\n\nThe reference was made on {made_on}, by the same FMU through its {made_on} binary."
    if platform == "win64":
        text += ("  The win64 binary (the status shim, cross-compiled with MinGW-w64, in front of PythonFMU's) has "
                 "only been loaded under wine, where it exports every FMI function; it has not simulated on Windows "
                 "with a CPython (docs/other_tools.md, \"What has not been tried\").  A Windows importer's result is its "
                 "first test there.")
    return text + "\n"
