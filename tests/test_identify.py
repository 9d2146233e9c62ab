"""`pztsim.identification` (issues 5 and 11): the paper's friction identification (Section III, eqs 5-6) on the
plant FMU, with the static friction from the break-away ramps' creep and the constrained fit of eq (5).

What is checked against what:
  - the fits alone against noiseless data (exact recovery): eq (5) free and constrained, and the LuGre creep
    law on a quantized trace; the intervals' coverage under known noise;
  - the whole procedure (PI velocity loop at 400 Hz on the quantized encoder, FMU) against the plant's own
    truth, on three plants with Stribeck speeds 0.08 .. 0.25 mm/s and no ripple, drift, droop or driver damping
    (the issue's tolerances: alpha0 1 %, sigma2 3 %, alpha1 10 %, vs 25 %);
  - the full x and y presets (ripple, Kfv, droop on): x gives the paper's table back, y its own steady-state
    curve (alpha1 10 %, vs 30 %, alpha0 1 %, sigma2 3 %);
  - with driver damping and droop on, sigma2 against the steady-state algebra of the plant equation
    (docs/identification.md): Kf u = g(v) + (sigma2 + Kfv + Kf |u| / v_max) v;
  - the dead zone against the LuGre creep bracket Fc < break-away < Fs;
  - the committed x and y files against a fresh run of the documented command, within 0.2 x each parameter's
    95 % interval (the run is chaotic in the last bits of floating point: a 1-ulp change of the speeds moves
    the result by up to 0.03 x ci95, checked in a slow test), the dead zone within one ramp step;
  - refused plans: ScenarioError, one line naming file and key, before anything is built or run, nothing written.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pztsim import identification as ident
from pztsim.errors import ScenarioError, UserError

ROOT = Path(__file__).resolve().parents[1]
MM = 1e-3
IDEAL = {"Kfv": 0.0, "v_max": 0.0, "offset_ripple": 0.0, "offset_drift_rate": 0.0}

# Three truths that differ in every friction number, the mass and the bristle stiffness, with the Stribeck speeds
# of the paper's rig (0.08 .. 0.25 mm/s): the paper's own x table on the x preset's mass and bristles, a heavy
# y-like stage, and a light one with the extremes of vs.  Driver damping, droop, ripple and drift off.
TRUTHS = {
    "x_paper": dict(IDEAL, M=0.1425, sigma0=2.0e5, sigma1=169.0,
                    Fc_pos=0.6113, Fs_pos=0.6812, sigma2_pos=10.8, vs_pos=0.1035e-3,
                    Fc_neg=0.6337, Fs_neg=0.7686, sigma2_neg=19.0, vs_neg=0.1837e-3),
    "y_like": dict(IDEAL, M=0.40, sigma0=5.6e5, sigma1=473.0,
                   Fc_pos=1.80, Fs_pos=2.00, sigma2_pos=25.0, vs_pos=0.15e-3,
                   Fc_neg=1.60, Fs_neg=1.83, sigma2_neg=35.0, vs_neg=0.22e-3),
    "light": dict(IDEAL, M=0.20, sigma0=3.0e5, sigma1=245.0,
                  Fc_pos=1.00, Fs_pos=1.15, sigma2_pos=15.0, vs_pos=0.08e-3,
                  Fc_neg=0.90, Fs_neg=1.05, sigma2_neg=12.0, vs_neg=0.25e-3),
}
# the tolerances (relative); on the full presets (ripple, Kfv, droop) vs to 30 %
TOL = {"alpha0": 0.01, "sigma2": 0.03, "alpha1": 0.10, "vs": 0.25}
TOL_FULL = dict(TOL, vs=0.30)
FAST_PLAN = {"positions": [0.0], "dead_zone_positions": [-0.02, 0.013]}  # default speeds and times


def truth_of(p: dict, d: str) -> dict:
    return {"alpha0": p[f"Fc_{d}"], "alpha1": p[f"Fs_{d}"] - p[f"Fc_{d}"], "sigma2": p[f"sigma2_{d}"],
            "vs": p[f"vs_{d}"]}


def toml_value(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(float(v)) if not isinstance(v, bool) else str(v).lower()


def write_toml(path: Path, plant: dict, identify: dict | None = None, extra: str = "") -> Path:
    lines = [extra, "[plant]"] + [f"{k} = {toml_value(v)}" for k, v in plant.items()]
    if identify is not None:
        lines += ["", "[identify]"] + [f"{k} = {toml_value(v)}" for k, v in identify.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The plant FMU built fresh from the sources, through a subprocess (never imported into this process)."""
    out = tmp_path_factory.mktemp("identify_fmus")
    proc = subprocess.run([sys.executable, "-m", "pztsim.cli", "build", "--out", str(out), "--fmu", "PZTStage"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"pztsim build failed:\n{proc.stdout}\n{proc.stderr}")
    return out


def run_identify(path: Path, out: Path, fmu_dir: Path, plots=False) -> dict:
    result = ident.identify(path, fmu_dir=fmu_dir, out=out, plots=plots)
    assert result.folder == out / result.name
    written = json.loads((result.folder / "identified.json").read_text())
    assert written["pos"] == result.summary["pos"]
    return written


def errors(result: dict, truth: dict, d: str) -> dict:
    return {k: result[d][k] / truth[k] - 1 for k in ("alpha0", "alpha1", "sigma2", "vs")}


def table_row(name, d, result, truth):
    e = errors(result, truth, d)
    return (f"| {name} | {d} | " + " | ".join(f"{truth[k]:.4g} / {result[d][k]:.4g} ({100 * e[k]:+.2f} %)"
                                             for k in ("alpha0", "alpha1", "sigma2")) +
            f" | {truth['vs'] / MM:.4g} / {result[d]['vs'] / MM:.4g} ({100 * e['vs']:+.2f} %) |")


# --- the fits alone (fast) ------------------------------------------------------------------------------------
def test_fit_recovers_noiseless_eq5_exactly():
    true = {"alpha0": 0.6113, "alpha1": 0.0699, "sigma2": 10.8, "vs": 0.1035e-3}
    v = np.geomspace(0.01e-3, 20e-3, 20)
    F = ident.stribeck_curve(v, **true)
    params, ci, rms, status = ident.fit_direction(v, F)
    for k in true:
        assert params[k] == pytest.approx(true[k], rel=1e-6), k
    assert rms < 1e-9
    assert status["success"] and not status["at_bound"]


def test_constrained_fit_recovers_noiseless_eq5_from_the_stribeck_tail():
    """With Fs known, speeds from 1.4 vs up (the tail the 400 Hz loop holds steady) give all four back."""
    true = {"alpha0": 0.6337, "alpha1": 0.1349, "sigma2": 19.0, "vs": 0.1837e-3}
    v = np.array(ident.DEFAULT_SPEEDS[4:])
    F = ident.stribeck_curve(v, **true)
    params, ci, rms, status = ident.fit_constrained(v, F, true["alpha0"] + true["alpha1"])
    for k in true:
        assert params[k] == pytest.approx(true[k], rel=1e-6), k
    assert status["success"] and not status["at_bound"] and rms < 1e-9


def test_fit_intervals_cover_the_truth_under_known_noise():
    """With N(0, 1 mN) on the forces, the 95 % intervals hold the truth in about 95 % of trials."""
    rng = np.random.default_rng(5)
    true = {"alpha0": 1.8, "alpha1": 0.2, "sigma2": 25.0, "vs": 1.0e-3}
    v = np.geomspace(0.1e-3, 20e-3, 16)
    hits, hits_c, n, rms_all = 0, 0, 200, []
    for _ in range(n):
        F = ident.stribeck_curve(v, **true) + rng.normal(0.0, 1e-3, v.size)
        params, ci, rms, _ = ident.fit_direction(v, F)
        hits += abs(params["alpha1"] - true["alpha1"]) <= ci["alpha1"]
        rms_all.append(rms)
        params, ci, _, _ = ident.fit_constrained(v, F, true["alpha0"] + true["alpha1"])
        hits_c += abs(params["vs"] - true["vs"]) <= ci["vs"]
    assert 0.88 <= hits / n <= 0.99
    assert 0.88 <= hits_c / n <= 0.99
    # residual rms = sqrt(SSR / n): on average sigma * sqrt((n - 4) / n) for 4 fitted parameters
    assert np.sqrt(np.mean(np.square(rms_all))) == pytest.approx(1e-3 * math.sqrt(12 / 16), rel=0.05)


def test_fit_refuses_too_few_points():
    with pytest.raises(ident.IdentificationError, match="only 4 steady points"):
        ident.fit_direction([1e-4, 2e-4, 5e-4, 1e-3], [0.7, 0.68, 0.65, 0.66])
    with pytest.raises(ident.IdentificationError, match="only 4 steady speeds"):
        ident.fit_constrained([1e-4, 2e-4, 5e-4, 1e-3], [0.7, 0.68, 0.65, 0.66], 0.75)


def test_creep_fit_recovers_static_friction_and_sigma0_from_a_quantized_trace():
    """x = c - (g/sigma0) ln(1 - F/g) sampled at a 0.5 mV ramp step and rounded to 0.1 um counts."""
    g, sigma0, c = 0.7686, 2.0e5, 0.03e-6
    F = np.arange(1, 1600) * 0.2 * 0.0025
    F = F[F < 0.99 * g]
    x = 1e-7 * np.round((c - (g / sigma0) * np.log1p(-F / g)) / 1e-7)
    creep = ident.fit_creep(F, x, 7e-6)
    assert creep.g == pytest.approx(g, rel=2e-4)
    assert creep.sigma0 == pytest.approx(sigma0, rel=5e-3)
    assert creep.rms < 0.5e-7  # the quantization's q / sqrt(12) = 0.029 um
    assert x[creep.n - 1] <= 7e-6 < x[creep.n]
    with pytest.raises(ident.IdentificationError, match="creep_range"):
        ident.fit_creep(F, x, 0.05e-6)


# --- the procedure on known truths (FMU) -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def truth_runs(tmp_path_factory, fmu_dir):
    """Each truth identified once with the default plan (x_paper also writes its files and figure)."""
    tmp = tmp_path_factory.mktemp("truths")
    runs = {}
    for name, p in TRUTHS.items():
        path = write_toml(tmp / f"{name}.toml", dict({"preset": "x"}, **p))
        runs[name] = run_identify(path, tmp / "out", fmu_dir, plots=(name == "x_paper"))
    return tmp / "out", runs


@pytest.mark.fmu
@pytest.mark.parametrize("truth", sorted(TRUTHS))
def test_identification_recovers_the_truth(truth, truth_runs):
    out, runs = truth_runs
    p, result = TRUTHS[truth], runs[truth]
    for d in ident.DIRECTIONS:
        t = truth_of(p, d)
        print(table_row(truth, d, result, t))
        for k, tol in TOL.items():
            assert result[d][k] == pytest.approx(t[k], rel=tol), f"{truth} {d} {k}"
        assert result["n_points"][d] >= 10
        assert result["residual_rms_N"][d] < 1e-3
        st = result["static_friction"][d]
        assert st["Fs"] == pytest.approx(p[f"Fs_{d}"], rel=1e-3)  # the creep law: within 0.1 %
        assert result["sigma0"][d] == pytest.approx(p["sigma0"], rel=0.01)
        assert result["fit"][d]["success"] and not result["fit"][d]["at_bound"]


@pytest.mark.fmu
def test_identification_files(truth_runs):
    out, runs = truth_runs
    folder = out / "x_paper"
    names = {f.name for f in folder.iterdir()}
    assert names == {"identified.json", "points.csv", "dead_zone.csv", "friction_velocity.png"}
    assert (folder / "friction_velocity.png").stat().st_size > 10_000
    rows = (folder / "points.csv").read_text().splitlines()
    assert rows[0].split(",") == list(ident.POINT_COLUMNS)
    assert len(rows) == 1 + 2 * len(ident.DEFAULT_SPEEDS) * 4
    rows = (folder / "dead_zone.csv").read_text().splitlines()
    assert rows[0].split(",") == list(ident.DEAD_ZONE_COLUMNS)
    assert len(rows) == 1 + 2 * 8
    for row in rows[1:]:
        d, Fs = row.split(",")[0], float(row.split(",")[4])
        assert Fs == pytest.approx(TRUTHS["x_paper"][f"Fs_{d}"], rel=2e-3)
    assert not [f for f in out.iterdir() if f.name.startswith(".")]  # no temp leftovers


@pytest.mark.fmu
def test_dead_zone_lies_between_coulomb_and_static_friction(truth_runs):
    """LuGre creep under a slow ramp: the encoder has left the start by 10 um once Fc < Kf u < Fs."""
    p, result = TRUTHS["x_paper"], truth_runs[1]["x_paper"]
    for d in ident.DIRECTIONS:
        dz = result["dead_zone"][d]
        assert len(dz["voltages_V"]) == 8
        assert p[f"Fc_{d}"] < dz["min_V"] <= dz["max_V"] < p[f"Fs_{d}"]
        assert dz["max_V"] - dz["min_V"] < 0.005  # no ripple: the same everywhere
    assert result["dead_zone"]["criterion_m"] == pytest.approx(10e-6)


@pytest.mark.fmu
def test_identified_sigma2_absorbs_driver_damping_and_droop(tmp_path, fmu_dir):
    """Steady state of M dv/dt = Kf u (1 - v/v_max) - Kfv v - F_ss(v):
        Kf u = F_ss(v) + Kfv v + Kf u v / v_max = g(v) + (sigma2 + Kfv + Kf u / v_max) v,
    so the identified sigma2 is sigma2 + Kfv + Kf |u| / v_max with |u| between the Coulomb level alpha0/Kf and
    the command at the fastest speed (and a little more for the curvature 1/(1 - v/v_max)).  alpha0 is unchanged.
    """
    p = dict(TRUTHS["x_paper"], Kfv=3.0, v_max=0.25)
    result = run_identify(write_toml(tmp_path / "damped.toml", p, FAST_PLAN), tmp_path / "out", fmu_dir)
    speeds = np.array(ident.DEFAULT_SPEEDS)
    for d in ident.DIRECTIONS:
        t = truth_of(p, d)
        base = t["sigma2"] + p["Kfv"]
        v_top = speeds[-1]
        F_top = (ident.stribeck_curve(v_top, **t) + p["Kfv"] * v_top) / (1 - v_top / p["v_max"])
        lower = base + t["alpha0"] / p["v_max"]
        upper = (base + F_top / p["v_max"]) / (1 - v_top / p["v_max"])
        got = result[d]["sigma2"]
        assert lower < got < upper, d
        # and what eq (5) fitted to the plant's steady-state algebra at the speeds kept gives
        kept = np.array(result["speeds_fitted"][d])
        F_exact = (ident.stribeck_curve(kept, **t) + p["Kfv"] * kept) / (1 - kept / p["v_max"])
        ref, _, _, _ = ident.fit_constrained(kept, F_exact, p[f"Fs_{d}"])
        for k, tol in TOL.items():
            assert result[d][k] == pytest.approx(ref[k], rel=tol), f"{d} {k}"
        assert got == pytest.approx(ref["sigma2"], rel=0.01), d
        # alpha0 keeps its meaning (the straight viscous term through a convex curve lowers it a little)
        assert result[d]["alpha0"] == pytest.approx(t["alpha0"], rel=0.01), d
        assert got > t["sigma2"] * 1.3  # visibly more than the friction's own viscous term


@pytest.mark.fmu
def test_a_paper_scenario_file_is_identified_as_it_is(tmp_path, fmu_dir):
    """[run], [trajectory] and [[controller]] are ignored; only [plant] and [identify] count.  Without ramps
    there is no Fs: the free fit of all four parameters is used, and nothing is written without `out`."""
    extra = ('name = "paper_like"\ndescription = "a scenario with every table"\n'
             '[run]\nstep = 0.0025\n[trajectory]\nkind = "sine"\namplitude = 0.001\nfrequency = 0.5\ncycles = 2\n'
             '[[controller]]\nlabel = "fat"\nfmu = "FATController"\n')
    plan = {"positions": [0.0], "speeds": [0.3e-3, 1e-3, 2e-3, 4e-3, 8e-3, 16e-3], "dead_zone_positions": [],
            "average": 0.5, "steady_tolerance": 0.02}
    path = write_toml(tmp_path / "scenario.toml", dict(TRUTHS["x_paper"], vs_pos=0.5e-3, vs_neg=0.8e-3), plan,
                      extra=extra)
    result = ident.identify(path, fmu_dir=fmu_dir)
    assert result.folder is None and list(tmp_path.iterdir()) == [path]
    assert result.name == "paper_like"
    summary = result.summary
    assert set(summary["pos"]) == set(summary["neg"]) == {"alpha0", "alpha1", "sigma2", "vs"}
    assert summary["dead_zone"]["pos"] is None and summary["static_friction"]["pos"] is None
    assert summary["fit"]["pos"]["method"].startswith("free")
    assert "alpha0 N" in ident.format_summary(result)


@pytest.mark.fmu
def test_progress_is_told_of_every_run(tmp_path, fmu_dir):
    plan = {"positions": [0.0], "speeds": [1e-3, 2e-3, 4e-3, 8e-3, 16e-3], "dead_zone_positions": [0.0],
            "average": 0.25, "steady_tolerance": 0.02}
    path = write_toml(tmp_path / "p.toml", TRUTHS["x_paper"], plan)
    ticks = []
    job = ident.load_job(path)
    # five fast speeds (1 to 16 mm/s) cannot pin the Stribeck tail of v < 0 (vs = 0.18 mm/s): refused, after
    # every run was made and told
    with pytest.raises(ident.IdentificationError, match=r"the fit of neg .* has no finite 95 % interval"):
        ident.identify(job, fmu_dir=fmu_dir, progress=ticks.append)
    assert sum(ticks) == job.plan.n_tasks == 2 + 2 * 5


# --- the full presets, and the committed files -------------------------------------------------------------------
COMMITTED = {axis: (ROOT / "data" / "identify" / f"{axis}_axis.toml", ROOT / "data" / "identified" / f"{axis}_axis.json")
             for axis in ("x", "y")}


@pytest.fixture(scope="module")
def preset_runs(fmu_dir):
    """data/identify/{x,y}_axis.toml identified fresh (the default plan on the full presets)."""
    return {axis: ident.identify(src, fmu_dir=fmu_dir).summary for axis, (src, _) in COMMITTED.items()}


def preset_curve(axis: str, d: str) -> dict:
    """The steady-state curve a preset is built to have: x the paper's identified table; y its own Fc, Fs, vs and
    the total viscous slope of presets.py (17.1 / 30.2 N s/m)."""
    from fmu_common import paper
    from pztstage_model.presets import PRESETS

    if axis == "x":
        return dict(paper.X_IDENTIFIED[d])
    p = PRESETS["y"]
    return {"alpha0": p[f"Fc_{d}"], "alpha1": p[f"Fs_{d}"] - p[f"Fc_{d}"], "sigma2": {"pos": 17.1, "neg": 30.2}[d],
            "vs": p[f"vs_{d}"]}


@pytest.mark.fmu
@pytest.mark.parametrize("axis", ["x", "y"])
def test_full_preset_gives_back_its_steady_state_curve(axis, preset_runs):
    """Ripple, driver damping and droop on: the x preset gives the paper's table back (presets.py makes the
    plant's steady-state curve the paper's), the y preset its own."""
    result = preset_runs[axis]
    for d in ident.DIRECTIONS:
        t = preset_curve(axis, d)
        print(table_row(f"{axis} preset", d, result, t))
        for k, tol in TOL_FULL.items():
            assert result[d][k] == pytest.approx(t[k], rel=tol), f"{axis} {d} {k}"


@pytest.mark.fmu
@pytest.mark.parametrize("axis", ["x", "y"])
def test_committed_file_is_what_the_documented_command_gives(axis, preset_runs):
    """docs/identification.md: `pztsim identify data/identify/<axis>_axis.toml --out results` and copy the json.
    The run is chaotic in the last bits of floating point (a 1-ulp change moves the points by up to mN), so the
    comparison is within a fraction of each parameter's own 95 % interval, not to the last digit.  The dead zone
    is read on the encoder: where the true start lies within its quantum q sets the true displacement at the
    10 um criterion to within q, and the creep law F_D = g (1 - exp(-D sigma0 / g)) turns that into
    q sigma0 exp(-D sigma0 / g) of force (y: 3.7 mN; measured 5.5 mV peak to peak over one quantum of start,
    the stage moved by 0.02-0.2 um before a y ramp).  A start moved by a quantum, as a changed float in the
    encoder-fed loops that place the stage does, moves the dead zone by that much: twice it plus a step of the
    ramp is the comparison (the dead zone varies by 85-90 mV across the positions)."""
    from pztstage_model.presets import PRESETS

    src, committed_path = COMMITTED[axis]
    assert f"pztsim identify data/identify/{axis}_axis.toml" in (ROOT / "docs" / "identification.md").read_text()
    fresh, committed = preset_runs[axis], json.loads(committed_path.read_text())
    step = committed["plan"]["dead_zone_rate"] * ident.plan.H
    p = PRESETS[axis]
    D, q, s0 = committed["dead_zone"]["criterion_m"], p["encoder_resolution"], p["sigma0"]
    for d in ident.DIRECTIONS:
        for k in ("alpha0", "alpha1", "sigma2", "vs"):
            assert abs(fresh[d][k] - committed[d][k]) <= 0.2 * committed["ci95"][d][k], f"{d} {k}: regenerate"
        g_max = p[f"Fs_{d}"] * (1.0 + p["offset_ripple"])
        resolution = q * s0 * math.exp(-D * s0 / g_max) / p["Kf"]  # V per quantum of start
        for k in ("min_V", "max_V"):
            assert fresh["dead_zone"][d][k] == pytest.approx(committed["dead_zone"][d][k],
                                                             abs=2.0 * resolution + 1.01 * step), f"{d} {k}"
    assert committed["source"]["preset"] == axis
    assert committed["plan"] == fresh["plan"]


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("axis,towards", [("x", math.inf), ("y", 0.0)], ids=["x-up", "y-down"])
def test_one_ulp_moves_the_result_by_a_small_fraction_of_its_interval(axis, towards, tmp_path, fmu_dir, preset_runs):
    """The measured spread behind the 0.2 x ci95 bound: every speed of the plan one ulp up (x) or down (y)."""
    speeds = [float(np.nextafter(v, towards)) for v in ident.DEFAULT_SPEEDS]
    path = write_toml(tmp_path / "ulp.toml", {"preset": axis}, {"speeds": speeds})
    nudged, base = ident.identify(path, fmu_dir=fmu_dir).summary, preset_runs[axis]
    assert nudged["plan"]["speeds"] != base["plan"]["speeds"]
    worst = max(abs(nudged[d][k] - base[d][k]) / base["ci95"][d][k] for d in ident.DIRECTIONS
                for k in ("alpha0", "alpha1", "sigma2", "vs"))
    print(f"{axis}: 1 ulp on the speeds: largest move {worst:.3f} x ci95")
    assert worst <= 0.1
    for d in ident.DIRECTIONS:
        assert nudged["dead_zone"][d]["voltages_V"] == base["dead_zone"][d]["voltages_V"]


# --- refused plans ---------------------------------------------------------------------------------------------
BAD_PLANS = [
    ("speed_above_v_max", {}, {"speeds": [1e-4, 5e-4, 1e-3, 1e-2, 0.3]}, r"\[identify\] speeds: expected speeds below half"),
    ("beyond_u_max", {"v_max": 0.0, "u_max": 1.0}, {"speeds": [1e-4, 5e-4, 1e-3, 1e-2, 0.05]},
     r"\[identify\] speeds: expected speeds the drive reaches"),
    ("travel_too_short", {"x_min": -0.01, "x_max": 0.01}, {"speeds": [1e-4, 5e-4, 1e-3, 1e-2, 2e-2]},
     r"\[identify\] speeds: expected speeds that fit the travel"),
    ("times_too_long", {}, {"settle": 3.0, "average": 3.0},
     r"\[identify\] speeds: expected speeds that fit the travel"),
    ("position_without_room", {}, {"settle": 1.0, "positions": [0.0]},
     r"\[identify\] positions: expected sweep starts with room"),
    ("zero_average", {}, {"average": 0.0}, r"\[identify\] average: expected a number > 0"),
    ("unknown_key", {}, {"averaging": 1.0}, r"\[identify\] averaging: expected one of the keys"),
    ("negative_speed", {}, {"speeds": [-1e-3, 1e-3, 2e-3, 3e-3, 4e-3]}, r"\[identify\] speeds: expected speeds > 0"),
    ("too_few_speeds", {}, {"speeds": [1e-4, 1e-3, 2e-3, 4e-3]}, r"\[identify\] speeds: expected at least 5 speeds"),
    ("window_not_whole", {}, {"window": 1.5}, r"\[identify\] window: expected a whole number"),
    ("bad_plant_key", {"Fcc_pos": 1.0}, None, r"\[plant\] Fcc_pos: expected a PZTStage parameter"),
    ("creep_beyond_criterion", {}, {"creep_range": 12e-6}, r"\[identify\] creep_range: expected at most the dead_zone"),
    ("creep_too_short", {}, {"creep_range": 0.5e-6}, r"\[identify\] creep_range: expected at least 10 encoder"),
    # speeds typed in nm/s: every check passed and the plan ran past 54,000 s simulated
    ("segments_of_hours", {}, {"speeds": [1e-8, 2e-8, 3e-8, 4e-8, 5e-8], "average": 250.0},
     r"\[identify\] speeds: expected speeds whose segment .* lasts at most 600 s: 1e-08 m/s needs 4250 s"),
    ("a_plan_of_hours", {}, {"positions": [0.0] * 40, "settle": 0.2, "average": 30.0,
                             "speeds": [1e-4, 1.5e-4, 2e-4, 3e-4, 4e-4]},
     r"\[identify\] positions: expected a plan whose constant-speed runs take at most 7200 s simulated"),
]


@pytest.mark.parametrize("case,plant,plan,message", BAD_PLANS, ids=[c[0] for c in BAD_PLANS])
def test_impossible_plans_are_refused_before_anything_runs(case, plant, plan, message, tmp_path):
    path = write_toml(tmp_path / f"{case}.toml", dict({"preset": "x"}, **plant), plan)
    empty_fmu_dir = tmp_path / "fmus"  # refused before any build: it stays empty
    out = tmp_path / "out"
    with pytest.raises(ScenarioError) as info:
        ident.identify(path, fmu_dir=empty_fmu_dir, out=out)
    err = str(info.value)
    assert len(err.splitlines()) == 1
    assert err.startswith(str(path))
    assert re_search(message, err)
    assert not out.exists()
    assert not empty_fmu_dir.exists()


def re_search(pattern, text):
    import re

    return re.search(pattern, text) is not None


@pytest.mark.fmu
def test_a_failed_run_leaves_nothing(tmp_path, fmu_dir):
    """A plant whose friction level grows without bound (offset_drift_rate) never breaks away: the plan looked
    feasible, the run fails half-way with exit 2 and one line, and no result or temporary folder is left."""
    plant = dict(TRUTHS["x_paper"], offset_drift_rate=2.0)
    plan = {"positions": [0.0], "speeds": [1e-4, 2e-4, 5e-4, 1e-3, 2e-3], "dead_zone_positions": [0.0],
            "dead_zone_rate": 2.0}
    path = write_toml(tmp_path / "stuck.toml", plant, plan)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(ident.IdentificationError) as info:
        ident.identify(path, fmu_dir=fmu_dir, out=out, plots=True)
    err = str(info.value).splitlines()
    assert isinstance(info.value, UserError)
    assert len(err) == 1 and "the stage did not move in direction pos" in err[0]
    assert list(out.iterdir()) == []


def test_only_plant_table_gives_the_default_plan(tmp_path):
    path = write_toml(tmp_path / "plain.toml", {"preset": "y"})
    job = ident.load_job(path)
    assert job.name == "plain"
    assert job.plan.speeds == tuple(sorted(ident.DEFAULT_SPEEDS))
    assert job.plan.speeds[0] == pytest.approx(0.1 * MM) and job.plan.speeds[-1] == pytest.approx(20 * MM)
    assert len(job.plan.positions) == 4 and len(job.plan.dead_zone_positions) == 8
    assert job.plan.Kp == pytest.approx(40.0 * 0.40 / 0.1425)  # gains scale with the moving mass
    assert job.plan.dead_zone_criterion == pytest.approx(10e-6)
    assert math.isclose(job.plant["M"], 0.40)


@pytest.mark.fmu
def test_a_drifting_plant_is_not_identified(tmp_path, fmu_dir, capsys):
    """The committed x plan on a plant whose friction level drifts by 0.2 %/s over the 350 s of runs: the points
    do not lie on one eq (5) curve (the fit left 81 mN rms against the data's own 50 mN noise, alpha0 at 0 and
    infinite intervals on v < 0 at the first look), so identify refuses it in one line, exit 2, writes nothing."""
    from pztsim.cli import main

    path = tmp_path / "drifting.toml"
    path.write_text((ROOT / "data" / "identify" / "x_axis.toml").read_text()
                    .replace('preset = "x"', 'preset = "x"\noffset_drift_rate = 0.002', 1))
    out = tmp_path / "out"
    assert main(["identify", str(path), "--out", str(out), "--fmu-dir", str(fmu_dir), "--no-progress",
                 "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0], err
    assert re.search(r"the fit of (pos|neg) .*(residual of .* mN rms, above the data's own noise|no finite 95 % "
                     r"interval|sits at the bound)", err[0]), err
    assert not out.exists() or list(out.iterdir()) == []


def test_the_fit_check_refuses_what_is_not_an_identification():
    """check_fit on constructed summaries: infinite intervals, a parameter at its bound, a residual above the
    points' own noise; an ordinary fit passes."""
    good = {"ci95": {d: {"alpha0": 0.001} for d in ("pos", "neg")}, "fit": {d: {"at_bound": []} for d in ("pos", "neg")},
            "residual_rms_N": {"pos": 0.001, "neg": 0.001}, "pos": {"alpha0": 0.6}, "neg": {"alpha0": 0.6}}
    pts = [ident.Point(d, v, v, 0.6 + 0.01 * (k % 2), 0.0, 0.0, True, 0.0, 0.0, 0.0, 0.0)
           for d in ("pos", "neg") for v in (1e-4, 2e-4, 4e-4) for k in range(4)]
    ident.check_fit(good, pts, "f.toml")  # noise: std(0.60, 0.61, 0.60, 0.61) / sqrt(4) = 2.89 mN > 1 mN
    inf = json.loads(json.dumps(good))
    inf["ci95"]["neg"]["alpha0"] = math.inf
    with pytest.raises(ident.IdentificationError, match=r"^f\.toml: the fit of neg alpha0 has no finite 95 % interval"):
        ident.check_fit(inf, pts, "f.toml")
    bound = json.loads(json.dumps(good))
    bound["fit"]["pos"]["at_bound"] = ["alpha0"]
    with pytest.raises(ident.IdentificationError, match=r"the fit of pos alpha0 = 0\.6 sits at the bound"):
        ident.check_fit(bound, pts, "f.toml")
    loud = json.loads(json.dumps(good))
    loud["residual_rms_N"]["pos"] = 0.02
    with pytest.raises(ident.IdentificationError, match=r"the fit of pos leaves a residual of 20 mN rms, above the "
                                                         r"data's own noise 2\.89 mN"):
        ident.check_fit(loud, pts, "f.toml")


@pytest.mark.fmu
def test_what_the_runs_find_is_named_with_the_file(tmp_path, fmu_dir):
    """A refusal found while the runs go (a drift of 5 %/s leaves the stage unable to move in one direction at
    the plan's speeds) named the key but not the file; the refusals made before the runs always named it."""
    path = tmp_path / "drift.toml"
    path.write_text('name = "drift"\n[plant]\npreset = "x"\noffset_drift_rate = 0.05\n')
    with pytest.raises(ident.IdentificationError, match=rf"^{re.escape(str(path))}: \[identify\] speeds: the stage "
                                                          r"did not move in direction neg"):
        ident.identify(path, fmu_dir=fmu_dir)
