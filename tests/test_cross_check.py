"""The FMI Cross-Check export (pztsim export-cross-check, pztsim/crosscheck/): the layout passes fmpy's
validate_vendor_repo, every FMU passes fmpy's cross-check simulation, the shipped scripts reproduce the
references within their tolerances, the input files mean the same to every interpolation, and (where ecospy
is installed) a second importer reproduces the references too."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pztsim.crosscheck import cases, deviations
from pztsim.crosscheck.export import write_input_csv
from pztsim.registry import FMUS

VERSION_DIR = Path("2.0/cs/linux64/pztsim")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from pztsim.crosscheck import export_cross_check

    repo = tmp_path_factory.mktemp("xc")
    folders = export_cross_check(repo / "fmus")
    return repo, folders


def _model_dir(repo: Path, name: str) -> Path:
    from pztsim import __version__

    return repo / "fmus" / VERSION_DIR / __version__ / name


def test_interpolations_agree_at_every_communication_point(tmp_path):
    """Linear interpolation (the rules) and sample-and-hold give the step's value at every t_k and within
    rounding of it; no two rows share a time (no input events)."""
    from fmpy.util import read_csv

    h = cases.STEP
    times = np.arange(cases.N_STEPS + 1) * h
    rng = np.random.default_rng(1)
    u = np.repeat(rng.normal(size=cases.N_STEPS // 4 + 1), 4)[: cases.N_STEPS + 1]
    u[100:130] = np.linspace(0, 1, 30)  # a ramp: a new value at every step
    write_input_csv(tmp_path / "in.csv", times, {"u": u})
    table = read_csv(str(tmp_path / "in.csv"))
    t, v = table["time"], table["u"]
    assert np.all(np.diff(t) > 0)
    for shift in (0.0, 1e-9, -1e-9):
        tk = times + shift
        tk[0] = max(tk[0], 0.0)
        linear = np.interp(tk, t, v)
        hold = v[np.searchsorted(t, tk, side="right") - 1]
        assert np.array_equal(linear, u) and np.array_equal(hold, u)


def test_deviations_flag_a_result_outside_its_tolerance():
    tol = cases.TOLERANCES["PZTStage"]
    dtype = [("time", float)] + [(n, float) for n in tol]
    ref = np.zeros(5, dtype=dtype)
    ref["time"] = np.arange(5) * cases.STEP
    res = ref.copy()
    res["x_true"][2] += 2 * tol["x_true"][0]
    dev = deviations(res, ref, tol)
    assert dev["x_true"] == pytest.approx(2.0) and dev["x"] == 0.0
    assert deviations(res[:3], ref, tol)["v"] == float("inf")  # a missing row
    assert deviations(res, ref, tol, {"x_true": [2 * cases.STEP]})["x_true"] == 0.0  # a listed jump is skipped


@pytest.mark.fmu
def test_export_passes_validate_vendor_repo(exported):
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    repo, folders = exported
    fmu_count, _, problems = validate_repo(str(repo))
    assert problems == []
    assert fmu_count == len(folders) >= len(FMUS)
    for name in FMUS:
        folder = _model_dir(repo, name)
        expected = {f"{name}.fmu", f"{name}_ref.csv", f"{name}_ref.opt", f"{name}_ref.py", "ReadMe.md"}
        assert expected <= {p.name for p in folder.iterdir()}
        assert (folder / f"{name}_in.csv").is_file() == (name not in ("TrajectoryGenerator", "PathGenerator"))
        with zipfile.ZipFile(folder / f"{name}.fmu") as z:
            assert "documentation/index.html" in z.namelist()
            assert name.encode() in z.read("documentation/index.html")
        for csv in folder.glob("*.csv"):
            assert csv.stat().st_size < 1e6 and len(csv.read_text().splitlines()) <= 1001
    for folder in folders:  # the reference is made on linux64: a win64 folder says what is untested there
        assert ("## On win64" in (folder / "ReadMe.md").read_text()) == (folder.parts[-4] == "win64")


@pytest.mark.fmu
@pytest.mark.slow  # about 20 s: fmpy draws and saves a figure of every result
def test_fmpy_cross_check_passes_every_fmu(exported, tmp_path):
    """python -m fmpy.cross_check --simulate, as an importer runs it: every FMU `passed`, none failed (it draws
    every result with plotly and kaleido: the test extra has both)."""
    repo, folders = exported
    results = tmp_path / "results"
    proc = subprocess.run([sys.executable, "-m", "fmpy.cross_check", "--fmus_dir", str(repo / "fmus"), "--simulate",
                           "--result_dir", str(results), "--report", str(tmp_path / "report.html")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    passed = sorted(p.parent.name for p in results.rglob("passed"))
    assert passed == sorted(f.name for f in folders)
    assert not list(results.rglob("failed")) and not list(results.rglob("rejected"))
    assert "label-danger\"" not in (tmp_path / "report.html").read_text()


@pytest.mark.fmu
@pytest.mark.parametrize("name", list(FMUS))
def test_shipped_script_reproduces_the_reference(exported, name, tmp_path):
    """<Model>_ref.py (fmpy only) simulates the FMU and finds every variable within its tolerance."""
    repo, _ = exported
    script = _model_dir(repo, name) / f"{name}_ref.py"
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip().endswith("passed")


@pytest.mark.fmu
def test_plant_reference_sticks_slips_and_reverses(exported):
    """The staircase does what PZTStage's ReadMe says, 50 ms after each change: stuck (|v| < 1 um/s) at 0.4 V
    after a presliding of micrometres, slipping forward at 0.8 V (v > 10 mm/s), stuck at 0.3 V, slipping
    backward at -1.0 V, stuck at -0.5 V and at rest at 0 V."""
    from fmpy.util import read_csv

    repo, _ = exported
    ref = read_csv(str(_model_dir(repo, "PZTStage") / "PZTStage_ref.csv"))
    t, v = ref["time"], ref["v"]
    bounds = [*(s for s, _ in cases.PLANT_STAIRS[1:]), cases.STOP + cases.STEP]
    expect = {0.0: "stuck", 0.4: "stuck", 0.8: "forward", 0.3: "stuck", -1.0: "backward", -0.5: "stuck"}
    for (start, volts), end in zip(cases.PLANT_STAIRS, bounds):
        m = (t >= start + 0.05) & (t < end)
        kind = expect[volts]
        if kind == "stuck":
            assert np.max(np.abs(v[m])) < 1e-6, volts
        else:
            assert np.min(v[m] * (1 if kind == "forward" else -1)) > 0.01, volts
    presliding = ref["x_true"][(t >= 0.15) & (t < 0.3)]
    assert 1e-6 < presliding[0] < 1e-5 and np.ptp(presliding) < 1e-9  # moved by micrometres, then held


def _ecospy_run(fmu: Path, in_csv: Path | None, names):
    """The FMU alone in ecospy (a Jacobi master that forms time as a running sum): inputs of step k set before
    step k, outputs read after it (the references' order)."""
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure
    from fmpy.util import read_csv

    EcosLib.set_log_level("warn")
    structure = EcosSimulationStructure()
    structure.add_model("m", str(fmu))
    sim = EcosSimulation(structure=structure, step_size=cases.STEP)
    times = np.arange(cases.N_STEPS + 1) * cases.STEP
    inputs = {}
    if in_csv is not None:
        table = read_csv(str(in_csv))
        inputs = {n: np.interp(times, table["time"], table[n]) for n in table.dtype.names[1:]}
    rows = []
    try:
        for n, values in inputs.items():
            sim.set_real(f"m::{n}", float(values[0]))
        assert sim.init(0.0)
        readers = {n: (sim.get_integer if n in ("moving", "substeps") else sim.get_real) for n in names}
        for k in range(cases.N_STEPS + 1):
            if k:
                for n, values in inputs.items():
                    sim.set_real(f"m::{n}", float(values[k - 1]))
                sim.step(1)
            rows.append((sim.get_time(), *[readers[n](f"m::{n}") for n in names]))
        sim.terminate()
    finally:
        sim.free()
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


@pytest.mark.fmu
@pytest.mark.parametrize("name", list(FMUS))
def test_ecospy_reproduces_the_reference(exported, name):
    pytest.importorskip("ecospy")
    from fmpy.util import read_csv

    repo, _ = exported
    folder = _model_dir(repo, name)
    in_csv = folder / f"{name}_in.csv"
    tol = cases.TOLERANCES[name]
    result = _ecospy_run(folder / f"{name}.fmu", in_csv if in_csv.is_file() else None, list(tol))
    events = cases.generator_events(name, np.arange(cases.N_STEPS + 1) * cases.STEP) if not in_csv.is_file() else {}
    dev = deviations(result, read_csv(str(folder / f"{name}_ref.csv")), tol, events)
    assert all(d <= 1.0 for d in dev.values()), dev


# -- the references against runs that are not fmpy's ----------------------------------------------------
def _plain_run(name: str, inputs: dict, names):
    """The FMU's component as a plain class (pztsim's plain back end: no FMI, no pythonfmu, not the FMU's
    bundled copy), inputs of step k set before step k.  Returns (before, after): the outputs read right after
    the inputs of t_k are set (the order of pztsim's closed loop), k = 0..N-1, and those read after the step
    (the references' order) with the initial sample first, k = 0..N."""
    from pztsim.plain import PlainInstance

    inst = PlainInstance(name, "m")
    inst.instantiate(0.0)
    inst.set({n: float(v[0]) for n, v in inputs.items()})
    inst.exit_initialization()
    before, after = [], [inst.get(names)]
    for k in range(cases.N_STEPS):
        inst.set({n: float(v[k]) for n, v in inputs.items()})
        before.append(inst.get(names))
        inst.step(k * cases.STEP, cases.STEP)
        after.append(inst.get(names))
    inst.close()
    table = lambda rows: {n: np.array([r[n] for r in rows]) for n in names}  # noqa: E731
    return table(before), table(after)


def _radau_plant(u):
    """The plant's (x_true, v, z, F_friction) at every communication point from scipy's Radau on the equations
    of docs/plant.md (tests/test_plant_model.py: written from the equations, nothing of pztstage_model's but
    the parameter values), the command of step k held over [t_k, t_k+1)."""
    from test_plant_model import radau_held, reference_rhs
    from pztsim.registry import component_class

    p = component_class("PZTStage")().params
    ys = radau_held(p, u[:-1], cases.STEP)
    F = []
    for k, (x, v, z) in enumerate(ys):
        # at u = 0 (no drive force) M dv/dt = -Kfv v - F: the friction of the state (x, v, z), whatever the command
        dv = reference_rhs(p, 0.0)[0](0.0, (x, v, z))[1]
        F.append(-dv * p["M"] - p["Kfv"] * v)
    return {"x_true": ys[:, 0], "v": ys[:, 1], "z": ys[:, 2], "F_friction": np.array(F),
            "x": p["encoder_resolution"] * np.round(ys[:, 0] / p["encoder_resolution"])}


def _cubic_reference(times):
    """TrajectoryGenerator's default from eqs 16-19 written out: a 0.5 s dwell, 0 -> 5 mm in T = 1 s, at rest."""
    s = np.clip(times - 0.5, 0.0, 1.0)
    moving = (times >= 0.5) & (times < 1.5)
    return {"x_ref": 0.005 * (3 * s ** 2 - 2 * s ** 3), "v_ref": np.where(moving, 0.005 * (6 * s - 6 * s ** 2), 0.0),
            "a_ref": np.where(moving, 0.005 * (6 - 12 * s), 0.0), "moving": moving.astype(float)}


@pytest.mark.fmu
@pytest.mark.parametrize("name", list(FMUS))
def test_references_agree_with_runs_that_are_not_fmpy(exported, name):
    """Every reference within its tolerances of a run without fmpy: the plant against an independent Radau
    integration of its equations; the trajectory against its closed form; the path generator and the
    controllers against their plain classes (the controllers fed from _in.csv, and also checked to see exactly
    what they saw in the committed closed loop of x_cubic_5mms, run by pztsim's master: the replay is that
    run)."""
    from fmpy.util import read_csv

    repo, _ = exported
    folder = _model_dir(repo, name)
    ref = read_csv(str(folder / f"{name}_ref.csv"))
    tol = cases.TOLERANCES[name]
    times = np.arange(cases.N_STEPS + 1) * cases.STEP
    assert np.allclose(ref["time"], times, rtol=0, atol=1e-12)
    events = {}
    if name == "PZTStage":
        other = _radau_plant(cases.plant_inputs()["u"])
    elif name == "TrajectoryGenerator":
        other, events = _cubic_reference(times), cases.generator_events(name, times)
    elif name == "PathGenerator":
        other, events = _plain_run(name, {}, list(tol))[1], cases.generator_events(name, times)
    else:
        table = read_csv(str(folder / f"{name}_in.csv"))
        inputs = {n: np.interp(times, table["time"], table[n]) for n in table.dtype.names[1:]}
        before, other = _plain_run(name, inputs, list(tol))
        loop = cases.closed_loop(name)
        assert np.array_equal(inputs["x_meas"], loop["x"]) and np.array_equal(inputs["x_ref"], loop["x_ref"])
        for n in before:  # the closed loop's controller read at t_k after its inputs of t_k were set
            assert np.max(np.abs(before[n] - loop[n][:-1])) <= 1e-3 * tol[n][0], n
    assert set(other) == set(tol)
    # a move starts and ends on the communication point within 1 ns of it: no jump within a rounding of t_k
    assert events == {}
    for n, (t, _) in tol.items():
        keep = np.array([not any(abs(tk - s) < 0.01 * cases.STEP for s in events.get(n, [])) for tk in times])
        worst = np.max(np.abs(ref[n] - other[n])[keep]) / t
        print(f"{name}.{n}: {worst:.3g} of its tolerance {t:g}")
        assert worst <= 1.0, (n, worst)


def test_cli_refuses_a_file_as_the_folder(tmp_path):
    target = tmp_path / "fmus"
    target.write_text("")
    proc = subprocess.run([sys.executable, "-m", "pztsim.cli", "export-cross-check", str(target)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [f"pztsim export-cross-check: error: {target}: exists and is not a folder"]
