"""Implausible input is refused before anything runs, with one line naming the file, the key, the value and the
plausible range; a value far off its preset is a warning that names the unit it was probably typed in."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import pztsim
from pztsim.cli import main

ROOT = Path(__file__).resolve().parents[1]
X5 = ROOT / "scenarios" / "x_cubic_5mms.toml"
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def _edit(tmp_path, old, new, source=X5):
    text = source.read_text()
    assert old in text, old
    path = tmp_path / "case.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, key, expected", [
    ("speed = 0.005  ", "speed = 5  ", r"\[trajectory\] speed",
     r"expected a reference the drive can follow: its peak speed .* = 7\.5 m/s is above the plant's no-load speed v_max = 0\.25 m/s \(a value in mm/s\? 5 mm/s = 0\.005 m/s\), got 5"),
    ("offset_drift_rate = 0.002 ", "M = 142.5\noffset_drift_rate = 0.002 ", r"\[plant\] M",
     r"expected a moving mass of 0\.005 to 20 kg \(preset x: 0\.1425 kg; a value in g\?\), got 142\.5"),
    ("offset_drift_rate = 0.002 ", "Fc_pos = 610.0\nFs_pos = 690.0\noffset_drift_rate = 0.002 ", r"\[plant\] Fc_pos",
     r"expected a friction force below the drive's maximum Kf \* u_max = 10 N .*a value in mN\?\), got 610"),
    ("friction_model = 2", "friction_model = 2\nKc = 1000.0", r"\[\[controller\]\] pid-karnopp parameters\.Kc",
     r"expected a force constant within 10 x the plant's Kf = 1 N/V .*got 1000"),
    ("offset_drift_rate = 0.002 ", "offset_drift_rate = 1e308 ", r"\[plant\] offset_drift_rate",
     r"expected a drift that keeps the friction below the drive's maximum Kf \* u_max = 10 N over the run's 3\.5 s "
     r"\(< 3\.43 1/s: .*\), got 1e\+308"),
    ("offset_drift_rate = 0.002 ", "offset_drift_rate = -0.5 ", r"\[plant\] offset_drift_rate",
     r"expected a drift that keeps the friction level 1 \+ rate t above 0 over the run's 3\.5 s \(> -0\.286 1/s\), "
     r"got -0\.5"),
    ("step = 0.0025  ", "step = 1e-300  ", r"\[run\] step", r"expected a communication step of 1e-05 to 0\.05 s"),
    ('coupling = "feedthrough"', 'coupling = "feedthrough"\nstop = 1e6', r"\[run\] stop",
     r"expected at most 3600 s of simulated time"),
])
def test_implausible_values_are_refused_in_one_line(tmp_path, capsys, old, new, key, expected):
    path = _edit(tmp_path, old, new)
    with pytest.raises(pztsim.ScenarioError, match=rf"^{re.escape(str(path))}: {key}: {expected}"):
        pztsim.load_scenario(path)
    out = tmp_path / "results"
    assert main(["run", str(path), "--out", str(out), "--no-progress", "--fmu-dir", str(tmp_path / "fmus")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(key, err[0]), err
    assert not out.exists()


def test_a_sine_the_loop_cannot_sample_is_refused(tmp_path):
    sine = ROOT / "scenarios" / "x_sine_1mm_0p5hz.toml"
    path = _edit(tmp_path, "amplitude = 0.001", "amplitude = 0.00001", sine)
    path.write_text(path.read_text().replace("frequency = 0.5", "frequency = 50.0", 1))
    with pytest.raises(pztsim.ScenarioError, match=r"\[trajectory\] frequency: expected at most 40 Hz"):
        pztsim.load_scenario(path)


def test_a_value_far_off_its_preset_is_a_warning_naming_the_likely_unit(tmp_path, capsys):
    path = _edit(tmp_path, "offset_drift_rate = 0.002 ", "sigma0 = 200.0\noffset_drift_rate = 0.002 ")
    scn = pztsim.load_scenario(path)
    assert scn.warnings == (f"{path}: [plant] sigma0: 200 N/m is 1/1000 of preset x's 200000 N/m; a value in N/mm?",)
    dwell = _edit(tmp_path, "dwell = 0.5  ", "dwell = 500.0  ")
    assert any("[trajectory] dwell: 500 s is 1000 x the committed runs' 0.5 s; a value in ms?" in w
               for w in pztsim.load_scenario(dwell).warnings)
    gain = _edit(tmp_path, "friction_model = 2", "friction_model = 2\nKp = 10.0")
    assert any("[[controller]] pid-karnopp parameters.Kp: 10 V/m is 1/1000 of PIDController's default 10000 V/m; "
               "a value in V/mm?" in w for w in pztsim.load_scenario(gain).warnings)


def test_a_subnormal_or_huge_value_is_compared_not_divided(tmp_path):
    """Found by tests/test_hostile.py's fuzzer: f_vd = 1e-320 over its default 150 Hz underflowed to a ratio of 0
    (ZeroDivisionError, math domain error).  The warning takes the ratio in logs, for any finite pair."""
    from pztsim.plausibility import far_off

    assert far_off("f_vd", 1e-310, 150.0, "Hz", "the default") == "f_vd: 1e-310 Hz is 1/1e312 of the default 150 Hz"
    assert far_off("f_vd", 1e308, 150.0, "Hz", "the default") == "f_vd: 1e+308 Hz is 1e306 x the default 150 Hz"
    assert far_off("f_vd", 150e3, 150.0, "Hz", "the default") == \
        "f_vd: 150000 Hz is 1000 x the default 150 Hz; a value in mHz?"
    assert far_off("f_vd", -1e-310, 150.0, "Hz", "the default") is None  # another sign: the range checks' job
    tiny = _edit(tmp_path, "friction_model = 2", "friction_model = 2\nKp = 1e-300")
    assert any("Kp: 1e-300 V/m is 1/1e304 of PIDController's default 10000 V/m" in w
               for w in pztsim.load_scenario(tiny).warnings)
    # a subnormal one is refused by the law's own check (as the FMU refuses it at exitInitializationMode)
    subnormal = _edit(tmp_path, "friction_model = 2", "friction_model = 2\nKp = 1e-310")
    with pytest.raises(pztsim.ScenarioError, match=r"pid-karnopp parameters: PIDController: parameter Kp: expected 0 "
                                                   r"or a magnitude of at least 2\.2250738585072014e-308"):
        pztsim.load_scenario(subnormal)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_committed_scenario_loads_without_a_warning(path):
    assert pztsim.load_scenario(path).warnings == ()


def test_every_committed_sweep_and_suite_loads():
    from pztsim.score import load_suite

    for spec in sorted((ROOT / "scenarios" / "sweeps").glob("*.toml")):
        pztsim.load_spec(spec)
    for suite in sorted((ROOT / "scenarios" / "suites").glob("*.toml")):
        load_suite(suite)


def test_misspelled_controller_parameters_are_caught_by_with_overrides():
    scn = pztsim.load_scenario(X5)
    with pytest.raises(pztsim.ScenarioError, match=r"\[\[controller\]\] fat parameters: FATController: unknown "
                                                   r"parameter\(s\) \['Qf_invv'\]"):
        scn.with_overrides(controllers={"fat": {"Qf_invv": 20.0}})


def test_python_dash_m_and_version():
    proc = subprocess.run([sys.executable, "-m", "pztsim", "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == f"pztsim {pztsim.__version__}"
