"""`pztsim identify` (issue 5): the paper's friction identification (Section III, eqs 5-6) on the plant FMU.

What is checked against what:
  - the fit alone against noiseless eq (5) data (exact recovery) and against a known cubic-free curve;
  - the whole procedure (PI velocity loop at 400 Hz on the quantized encoder, FMU) against the plant's own
    truth, on two plants with no ripple, drift, droop or driver damping;
  - with driver damping and droop on, sigma2 against the steady-state algebra of the plant equation
    (docs/identification.md): Kf u = g(v) + (sigma2 + Kfv + Kf |u| / v_max) v;
  - the dead zone against the LuGre creep bracket Fc < break-away < Fs;
  - the committed y-axis file against a fresh run of the documented command;
  - refused plans: exit 2, one line naming file and key, before anything is built or run, nothing written.
"""

from __future__ import annotations

import json
import math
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

# Two truths that differ in every friction number, the mass and the bristle stiffness.  vs is chosen where a
# 400 Hz loop on a 0.1 um encoder can hold a steady speed across the Stribeck region (docs/identification.md
# explains why the presets' vs of 0.10-0.18 mm/s is not resolvable that way).
TRUTHS = {
    "x_like": dict(IDEAL, M=0.1425, sigma0=2.0e5, sigma1=169.0,
                   Fc_pos=0.6113, Fs_pos=0.6812, sigma2_pos=10.8, vs_pos=0.5e-3,
                   Fc_neg=0.6337, Fs_neg=0.7686, sigma2_neg=19.0, vs_neg=0.8e-3),
    "y_like": dict(IDEAL, M=0.40, sigma0=5.6e5, sigma1=473.0,
                   Fc_pos=1.80, Fs_pos=2.00, sigma2_pos=25.0, vs_pos=1.0e-3,
                   Fc_neg=1.60, Fs_neg=1.83, sigma2_neg=35.0, vs_neg=0.6e-3),
}
# the tolerances (relative)
TOL = {"alpha0": 0.01, "sigma2": 0.03, "alpha1": 0.10, "vs": 0.25}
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


# --- the fit alone (fast) ------------------------------------------------------------------------------------
def test_fit_recovers_noiseless_eq5_exactly():
    true = {"alpha0": 0.6113, "alpha1": 0.0699, "sigma2": 10.8, "vs": 0.1035e-3}
    v = np.geomspace(0.01e-3, 20e-3, 20)
    F = ident.stribeck_curve(v, **true)
    params, ci, rms, status = ident.fit_direction(v, F)
    for k in true:
        assert params[k] == pytest.approx(true[k], rel=1e-6), k
    assert rms < 1e-9
    assert status["success"] and not status["at_bound"]


def test_fit_intervals_cover_the_truth_under_known_noise():
    """With N(0, 1 mN) on the forces, the 95 % intervals hold the truth in about 95 % of trials."""
    rng = np.random.default_rng(5)
    true = {"alpha0": 1.8, "alpha1": 0.2, "sigma2": 25.0, "vs": 1.0e-3}
    v = np.geomspace(0.1e-3, 20e-3, 16)
    hits, n, rms_all = 0, 200, []
    for _ in range(n):
        F = ident.stribeck_curve(v, **true) + rng.normal(0.0, 1e-3, v.size)
        params, ci, rms, _ = ident.fit_direction(v, F)
        hits += abs(params["alpha1"] - true["alpha1"]) <= ci["alpha1"]
        rms_all.append(rms)
    assert 0.88 <= hits / n <= 0.99
    # residual rms = sqrt(SSR / n): on average sigma * sqrt((n - 4) / n) for 4 fitted parameters
    assert np.sqrt(np.mean(np.square(rms_all))) == pytest.approx(1e-3 * math.sqrt(12 / 16), rel=0.05)


def test_fit_refuses_too_few_points():
    with pytest.raises(ident.IdentificationError, match="only 4 steady points"):
        ident.fit_direction([1e-4, 2e-4, 5e-4, 1e-3], [0.7, 0.68, 0.65, 0.66])


# --- the procedure on known truths (FMU) -----------------------------------------------------------------------
@pytest.mark.fmu
@pytest.mark.parametrize("truth", sorted(TRUTHS))
def test_identification_recovers_the_truth(truth, tmp_path, fmu_dir):
    p = TRUTHS[truth]
    path = write_toml(tmp_path / f"{truth}.toml", dict({"preset": "x"}, **p), FAST_PLAN)
    result = run_identify(path, tmp_path / "out", fmu_dir, plots=(truth == "x_like"))
    for d in ident.DIRECTIONS:
        t = truth_of(p, d)
        for k, tol in TOL.items():
            assert result[d][k] == pytest.approx(t[k], rel=tol), f"{truth} {d} {k}"
        assert result["n_points"][d] >= 10
        assert result["residual_rms_N"][d] < 3e-3
        # the Coulomb level is pinned down far better than the issue asks: the interval is honest and small
        assert abs(result[d]["alpha0"] - t["alpha0"]) <= max(3 * result["ci95"][d]["alpha0"], 1e-3)
    folder = tmp_path / "out" / truth
    names = {f.name for f in folder.iterdir()}
    assert {"identified.json", "points.csv", "dead_zone.csv"} <= names
    if truth == "x_like":
        assert (folder / "friction_velocity.png").stat().st_size > 10_000
    rows = (folder / "points.csv").read_text().splitlines()
    assert rows[0].split(",") == list(ident.POINT_COLUMNS)
    assert len(rows) == 1 + 2 * len(ident.DEFAULT_SPEEDS)
    assert not [f for f in (tmp_path / "out").iterdir() if f.name.startswith(".")]  # no temp leftovers


@pytest.mark.fmu
def test_dead_zone_lies_between_coulomb_and_static_friction(tmp_path, fmu_dir):
    """LuGre creep under a slow ramp: the encoder has left the start by 10 um once Fc < Kf u < Fs."""
    p = TRUTHS["x_like"]
    plan = {"positions": [0.0], "average": 0.5, "dead_zone_positions": [-0.03, 0.0, 0.03]}
    result = run_identify(write_toml(tmp_path / "dz.toml", p, plan), tmp_path / "out", fmu_dir)
    for d in ident.DIRECTIONS:
        dz = result["dead_zone"][d]
        assert len(dz["voltages_V"]) == 3
        assert p[f"Fc_{d}"] < dz["min_V"] * p.get("Kf", 1.0) <= dz["max_V"] * p.get("Kf", 1.0) < p[f"Fs_{d}"]
        assert dz["max_V"] - dz["min_V"] < 0.005  # no ripple: the same everywhere
    assert result["dead_zone"]["criterion_m"] == pytest.approx(10e-6)


@pytest.mark.fmu
def test_identified_sigma2_absorbs_driver_damping_and_droop(tmp_path, fmu_dir):
    """Steady state of M dv/dt = Kf u (1 - v/v_max) - Kfv v - F_ss(v):
        Kf u = F_ss(v) + Kfv v + Kf u v / v_max = g(v) + (sigma2 + Kfv + Kf u / v_max) v,
    so the identified sigma2 is sigma2 + Kfv + Kf |u| / v_max with |u| between the Coulomb level alpha0/Kf and
    the command at the fastest speed (and a little more for the curvature 1/(1 - v/v_max)).  alpha0 is unchanged.
    """
    p = dict(TRUTHS["x_like"], Kfv=3.0, v_max=0.25)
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
        # the first-order formula with Kf |u| the command at the fastest speed, within 5 % (the rest is the
        # curvature of 1 / (1 - v / v_max) that a straight viscous term cannot follow)
        assert got == pytest.approx(base + F_top / p["v_max"], rel=0.05), d
        # and exactly what eq (5) fitted to the plant's steady-state algebra at the same speeds gives
        F_exact = (ident.stribeck_curve(speeds, **t) + p["Kfv"] * speeds) / (1 - speeds / p["v_max"])
        ref, _, _, _ = ident.fit_direction(speeds, F_exact)
        for k, tol in TOL.items():
            assert result[d][k] == pytest.approx(ref[k], rel=tol), f"{d} {k}"
        assert got == pytest.approx(ref["sigma2"], rel=0.01), d
        # alpha0 keeps its meaning (the straight viscous term through a convex curve lowers it a little)
        assert result[d]["alpha0"] == pytest.approx(t["alpha0"], rel=0.02), d
        assert got > t["sigma2"] * 1.3  # visibly more than the friction's own viscous term


@pytest.mark.fmu
def test_a_paper_scenario_file_is_identified_as_it_is(tmp_path, fmu_dir):
    """[run], [trajectory] and [[controller]] are ignored; only [plant] and [identify] count."""
    extra = ('name = "paper_like"\ndescription = "a scenario with every table"\n'
             '[run]\nstep = 0.0025\n[trajectory]\nkind = "sine"\namplitude = 0.001\nfrequency = 0.5\ncycles = 2\n'
             '[[controller]]\nlabel = "fat"\nfmu = "FATController"\n')
    plan = {"positions": [0.0], "speeds": [0.3e-3, 1e-3, 2e-3, 4e-3, 8e-3, 16e-3], "dead_zone_positions": [],
            "average": 0.5}
    path = write_toml(tmp_path / "scenario.toml", TRUTHS["x_like"], plan, extra=extra)
    result = ident.identify(path, fmu_dir=fmu_dir).summary  # out=None: nothing written
    assert not (tmp_path / "out").exists()
    assert set(result["pos"]) == set(result["neg"]) == {"alpha0", "alpha1", "sigma2", "vs"}
    assert result["dead_zone"]["pos"] is None


# --- the committed y-axis identification ---------------------------------------------------------------------
Y_FILE = ROOT / "data" / "identify" / "y_axis.toml"
Y_COMMITTED = ROOT / "data" / "identified" / "y_axis.json"


@pytest.mark.fmu
def test_committed_y_axis_file_is_what_the_documented_command_gives(tmp_path, fmu_dir):
    """docs/identification.md: `pztsim identify data/identify/y_axis.toml --out results` and copy the json.
    The run is deterministic; rtol 1e-6 only absorbs the last digits of floating-point formatting."""
    assert "pztsim identify data/identify/y_axis.toml" in (ROOT / "docs" / "identification.md").read_text()
    fresh = run_identify(Y_FILE, tmp_path / "out", fmu_dir)
    committed = json.loads(Y_COMMITTED.read_text())
    for d in ident.DIRECTIONS:
        for k in ("alpha0", "alpha1", "sigma2", "vs"):
            assert fresh[d][k] == pytest.approx(committed[d][k], rel=1e-6), f"{d} {k}: regenerate the file"
        for k in ("min_V", "max_V"):
            assert fresh["dead_zone"][d][k] == pytest.approx(committed["dead_zone"][d][k], rel=1e-6)
    assert committed["source"]["preset"] == "y"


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
    plant = dict(TRUTHS["x_like"], offset_drift_rate=2.0)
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
