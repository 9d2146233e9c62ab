"""``pztsim export-cross-check DIR``: the project's FMUs in the FMI Cross-Check layout (FMI-CROSS-CHECK-RULES.md
of modelica/fmi-cross-check, version 4.1, and fmpy.cross_check, which checks both sides):

    DIR/2.0/cs/<platform>/pztsim/<version>/<Model>/
        <Model>.fmu          the FMU (with documentation/index.html)
        <Model>_in.csv       its inputs (models with inputs)
        <Model>_ref.csv      the reference outputs, one row per communication point
        <Model>_ref.opt      StartTime, StopTime, StepSize, RelTol (+ OutputIntervalLength)
        <Model>_ref.py       the script that made _ref.csv from the FMU, _in.csv and _ref.opt, and checks a
                             result against it within the tolerances (fmpy only, no pztsim)
        ReadMe.md            what the test shows, how the files were made, the tolerances and why

``<platform>`` is linux64, and win64 too when the FMU carries the win64 shim (built with MinGW-w64).

Inputs that no importer's interpolation can change: each input is constant over every communication step;
the file holds, for every run of equal values from step a to step b, the rows (t_a - h/4, u) and
(t_b + h/4, u) (t_0 itself for the first).  At any communication point t_k (and within h/4 of it: an
importer whose time is off by rounding) linear interpolation, which the rules ask for, and sample-and-hold
both give u_k, and no two rows share a time, so an event-aware importer sees no event either.

The reference is made the way fmpy's cross-check simulates (``fmpy.simulate_fmu`` of the FMU with the input
file as read back, the stop time of _ref.opt, the FMU's defaults).  It is checked not to be chaotic: the
same simulation with every input scaled by 1 +- 1e-12 (more than any rounding of the CSV or of an
interpolation) must agree with it within a tenth of every tolerance; for the generators (no inputs) the
instants where an output jumps exactly at a communication point are found and listed (there either
side is right).
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..registry import FMUS, PLANT
from . import cases
from .readme import platform_note, readme, script

TOOL = "pztsim"
PERTURBATION = 1e-12
CHAOS_FRACTION = 0.1  # a perturbed run must agree within this fraction of every tolerance


def _version() -> str:
    from .. import __version__

    return __version__


def write_input_csv(path: Path, times: np.ndarray, columns: dict) -> None:
    """The input file: per run of equal rows [a, b], rows at t_a - h/4 (t_0 for a = 0) and t_b + h/4 (t_N for
    the last run), so that linear interpolation and sample-and-hold agree at every communication point."""
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    n = len(times)
    h = float(times[1] - times[0])
    rows = []
    a = 0
    for k in range(1, n + 1):
        if k == n or not np.array_equal(table[k], table[a]):
            b = k - 1
            t_a = float(times[0]) if a == 0 else (a - 0.25) * h + float(times[0])
            t_b = float(times[-1]) if b == n - 1 else (b + 0.25) * h + float(times[0])
            rows.append((t_a, table[a]))
            if t_b > t_a:
                rows.append((t_b, table[a]))
            a = k
    with path.open("w", newline="\n") as f:
        f.write(",".join(f'"{c}"' for c in ["time", *names]) + "\n")
        for t, values in rows:
            f.write(",".join(repr(float(v)) for v in (t, *values)) + "\n")


def write_csv(path: Path, result, names) -> None:
    with path.open("w", newline="\n") as f:
        f.write(",".join(f'"{c}"' for c in ["time", *names]) + "\n")
        for row in result:
            f.write(",".join(repr(float(row[c])) for c in ["time", *names]) + "\n")


def write_opt(path: Path, rel_tol: float) -> None:
    path.write_text(f"StartTime, 0.0\nStopTime, {cases.STOP!r}\nStepSize, {cases.STEP!r}\nRelTol, {rel_tol!r}\n"
                    f"OutputIntervalLength, {cases.STEP!r}\n")


def simulate(fmu: Path, in_csv: Path | None, names, scale: float = 1.0):
    """What fmpy's cross-check runs (fmpy/cross_check/__main__.py: simulate), the inputs scaled by ``scale``."""
    import fmpy
    from fmpy.util import read_csv

    signals = None
    if in_csv is not None:
        signals = read_csv(str(in_csv))
        for n in signals.dtype.names[1:]:
            signals[n] = signals[n] * scale
    return fmpy.simulate_fmu(str(fmu), validate=False, step_size=cases.STEP, stop_time=cases.STOP, input=signals,
                             output=list(names))


def deviations(result, reference, tolerances: dict, events: dict | None = None) -> dict:
    """{variable: largest |result - reference| / tolerance} over the reference's rows, matched by time (within
    1 % of a step); a jump listed in ``events`` is skipped at its instant.  A missing row or variable: inf."""
    events = events or {}
    t_res = np.asarray(result["time"], dtype=float)
    out = {}
    for name, (tol, _) in tolerances.items():
        if name not in (result.dtype.names or ()):
            out[name] = float("inf")
            continue
        worst = 0.0
        skip = events.get(name, [])
        for row in reference:
            t = float(row["time"])
            if any(abs(t - s) < 0.01 * cases.STEP for s in skip):
                continue
            i = int(np.argmin(np.abs(t_res - t)))
            if abs(t_res[i] - t) > 0.01 * cases.STEP:
                worst = float("inf")
                break
            worst = max(worst, abs(float(result[name][i]) - float(row[name])) / tol)
        out[name] = worst
    return out


def _platforms(fmu: Path, name: str) -> list[str]:
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
    return [p for p, so in (("linux64", f"binaries/linux64/{name}.so"), ("win64", f"binaries/win64/{name}.dll"))
            if so in names]


def export_cross_check(out, fmu_dir=None, names=None) -> list[Path]:
    """Write the Cross-Check folders of the project's FMUs (all, or ``names``) under ``out``; return the model
    folders written.  Builds the FMUs that are missing or stale in ``fmu_dir`` (default: the per-user cache).
    Raises UserError for an unusable ``out`` or an unknown name, RuntimeError when a reference is chaotic."""
    from ..fmu.build import ensure_built

    names = list(names or FMUS)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise UserError(f"{unknown[0]}: not a project FMU (expected one of {', '.join(FMUS)})")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder")
    fmus = ensure_built(names, fmu_dir)
    folders = []
    for name in names:
        folders += export_model(out, name, fmus[name], fmu_dir)
    return folders


def export_model(out: Path, name: str, fmu: Path, fmu_dir=None) -> list[Path]:
    """The folders of one model (one per platform its FMU runs on), made in a staging folder first."""
    tolerances = cases.TOLERANCES[name]
    ref_names = cases.outputs(name)
    version = _version()
    from fmpy import platform as fmpy_platform

    stage = out / f".staging_{name}"
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    try:
        shutil.copyfile(fmu, stage / f"{name}.fmu")
        fmu = stage / f"{name}.fmu"
        times = np.arange(cases.N_STEPS + 1) * cases.STEP
        in_csv, events = None, {}
        if name == PLANT:
            inputs = cases.plant_inputs()
        elif name in cases.CONTROLLER_LABELS:
            inputs = cases.controller_inputs(name, fmu_dir)
        else:
            inputs = None
            events = cases.generator_events(name, times)
        if inputs is not None:
            in_csv = stage / f"{name}_in.csv"
            write_input_csv(in_csv, times, inputs)
        result = simulate(fmu, in_csv, ref_names)
        if len(result) != cases.N_STEPS + 1 or not np.allclose(result["time"], times, rtol=0, atol=1e-9):
            raise RuntimeError(f"{name}: fmpy gave {len(result)} samples, expected {cases.N_STEPS + 1} at {cases.STEP} s")
        write_csv(stage / f"{name}_ref.csv", result, ref_names)
        facts = {"events": events, "perturbed": {}}
        if in_csv is not None:
            for scale in (1 + PERTURBATION, 1 - PERTURBATION):
                dev = deviations(simulate(fmu, in_csv, ref_names, scale), result, tolerances)
                for n, d in dev.items():
                    facts["perturbed"][n] = max(facts["perturbed"].get(n, 0.0), d)
            chaotic = {n: d for n, d in facts["perturbed"].items() if not d <= CHAOS_FRACTION}
            if chaotic:
                raise RuntimeError(f"{name}: the reference is chaotic: inputs scaled by 1 +- {PERTURBATION:g} move "
                                   f"{', '.join(f'{n} by {d:.3g} tolerances' for n, d in chaotic.items())}")
        write_opt(stage / f"{name}_ref.opt", 1e-9)
        (stage / f"{name}_ref.py").write_text(script(name, tolerances, events), newline="\n")
        (stage / "ReadMe.md").write_text(readme(name, tolerances, facts, in_csv is not None), newline="\n")
        folders = []
        for platform in _platforms(fmu, name):
            folder = out / "2.0" / "cs" / platform / TOOL / version / name
            if folder.exists():
                shutil.rmtree(folder)
            shutil.copytree(stage, folder)
            if platform != fmpy_platform:  # the reference was made by this platform's binary
                with (folder / "ReadMe.md").open("a", newline="\n") as f:
                    f.write(platform_note(platform, fmpy_platform))
            folders.append(folder)
        return folders
    finally:
        shutil.rmtree(stage, ignore_errors=True)
