"""`pztsim new-controller`: the script, the scenario and the FMU it writes build, validate and run with no
edits, with u answering the inputs of the same communication point (no one-step delay); the same law
computed inside do_step shows the delay the docs warn of."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pztsim
from pztsim.cli import main

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def made(tmp_path_factory, project_fmus):
    out = tmp_path_factory.mktemp("mine")
    proc = subprocess.run([sys.executable, "-m", "pztsim", "new-controller", "MyController", "--out", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=out)
    assert proc.returncode == 0, proc.stderr
    return out / "MyController"


def test_it_writes_a_script_a_scenario_and_an_fmu_that_validates(made, capsys):
    assert sorted(p.name for p in made.iterdir()) == ["MyController.fmu", "MyController.py", "MyController.toml"]
    assert main(["validate", str(made / "MyController.fmu")]) == 0
    assert "1 of 1 FMUs pass" in capsys.readouterr().out
    assert main(["validate", "--fmu-dir", str(made)]) == 0  # the folder rule of every command: --fmu-dir
    assert "1 of 1 FMUs pass" in capsys.readouterr().out


def test_its_scenario_runs_with_no_edits(made, project_fmus, tmp_path):
    res = pztsim.run(made / "MyController.toml", fmu_dir=project_fmus)
    assert set(res.runs) == {"mycontroller", "pid-karnopp"}
    mine = res.runs["mycontroller"].metrics
    assert mine["max_abs_error_m"] < 30e-6  # it tracks the move
    assert mine["steady_state_true_error_m"] <= 1e-6 and mine["steady_state_error_m"] <= 1e-6  # and rests


Y_PARAMETERS = {"Fc_pos": 1.80, "Fc_neg": 1.60, "sigma2_pos": 17.0, "sigma2_neg": 30.3, "M": 0.40}  # its docstring's


def _docstring_y_values(made):
    """The y values the template's docstring tells the user to set (so that the test checks what it says)."""
    import re

    doc = (made / "MyController.py").read_text().split('"""')[1]
    line = doc.split("for the\n    y axis", 1)[1].split("(data/identified/y_axis.json)", 1)[0]
    return {k: float(v) for k, v in re.findall(r"(\w+) = ([0-9.]+)", line)}


@pytest.mark.parametrize("stem", ["y_cubic_5mms", "xy_circle_1mm_0p5hz", "xy_square_5mm_5mms"])
def test_the_template_rests_within_1_um_on_every_committed_axis(made, project_fmus, stem):
    """The template law on the y axis and the X-Y table (x's values as written, y's as its docstring says):
    every axis at rest within 1 um of its target, on the true position and on the reading."""
    import tomllib

    from pztsim.scenario import scenario_from_document

    assert _docstring_y_values(made) == Y_PARAMETERS
    path = ROOT / "scenarios" / f"{stem}.toml"
    doc = tomllib.loads(path.read_text())
    mine = {"label": "mine", "fmu": str(made / "MyController.fmu"), "parameters": {}}
    doc["controller"] = [mine]
    if "axes" in doc:
        for axis, a in doc["axes"].items():
            a["controllers"] = {"mine": dict(Y_PARAMETERS)} if axis == "y" else {}
    else:
        mine["parameters"] = dict(Y_PARAMETERS)
    m = pztsim.run(scenario_from_document(doc, path), fmu_dir=project_fmus).runs["mine"].metrics
    for axis, am in m["axes"].items():
        assert am["steady_state_true_error_m"] <= 1e-6 and am["steady_state_error_m"] <= 1e-6, (axis, am)


def _p_only(made, tmp_path, script=None):
    """The scenario with the law reduced to u = Kp e (Kd = Kff = Ki = 0), its FMU built from ``script``."""
    text = (made / "MyController.toml").read_text().replace("Kp = 10000.0", "Kp = 2000.0\nKd = 0.0\nKff = 0.0\nKi = 0.0")
    (tmp_path / "p.toml").write_text(text.replace('fmu = "MyController.fmu"', f'fmu = "{tmp_path / "MyController.fmu"}"'))
    src = script or (made / "MyController.py").read_text()
    (tmp_path / "MyController.py").write_text(src)
    assert main(["build", str(tmp_path / "MyController.py"), "--out", str(tmp_path)]) == 0
    return tmp_path / "p.toml"


def test_u_answers_the_inputs_of_the_same_point(made, project_fmus, tmp_path):
    scn = _p_only(made, tmp_path)
    d = pztsim.run(pztsim.load_scenario(scn).only("mycontroller"), fmu_dir=project_fmus).runs["mycontroller"].data
    expected = np.clip(2000.0 * (d["x_ref"] - d["x"]), -10.0, 10.0)
    np.testing.assert_allclose(d["x_u"], expected, rtol=0, atol=1e-12)
    assert np.abs(d["x_u"]).max() > 0.5  # it commanded something


def test_u_computed_in_do_step_acts_one_step_late(made, project_fmus, tmp_path):
    src = (made / "MyController.py").read_text()
    late = src.replace("getter=self.command))", "getter=lambda: self._late))").replace(
        "        self._x_last = self.x_meas\n", "        self._x_last = self.x_meas\n        self._late = self.command()\n").replace(
        "        self._v_hat = 0.0\n", "        self._v_hat = 0.0\n        self._late = 0.0\n")
    assert late.count("_late") == 3
    scn = _p_only(made, tmp_path, late)
    d = pztsim.run(pztsim.load_scenario(scn).only("mycontroller"), fmu_dir=project_fmus).runs["mycontroller"].data
    lagged = np.clip(2000.0 * (d["x_ref"] - d["x"]), -10.0, 10.0)
    np.testing.assert_allclose(d["x_u"][1:], lagged[:-1], rtol=0, atol=1e-12)  # the command of the sample before
    assert np.abs(d["x_u"][1:] - lagged[1:]).max() > 1e-3


def test_bad_names_are_refused(tmp_path, capsys):
    assert main(["new-controller", "lower", "--out", str(tmp_path)]) == 2
    assert main(["new-controller", "FATController", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "capital letter" in err[0] and "project FMU" in err[1]
    # a name the template binds or reads (an import, a table, a built-in) made a script that does not build
    # (`Real`: a TypeError from inside pythonfmu) and left its folder behind
    for name in ("Real", "INPUTS", "Fmi2Causality", "Exception"):
        assert main(["new-controller", name, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "a name the template itself uses" in err[0], err
    assert list(tmp_path.iterdir()) == []
