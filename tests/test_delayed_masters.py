"""Masters that delay every connection by one step (Jacobi, OSP libcosim): the controllers' one-step
predictor (``delay_compensation = 1``, docs/controllers.md "Delayed masters"), checked against an exact
discrete double integrator, and the exported closed loop in libcosim against the paper's claims."""

from pathlib import Path

import numpy as np
import pytest

import pztsim
from pztctl.pid_component import PIDComponent

ROOT = Path(__file__).resolve().parents[1]
# the committed Jacobi case: x_cubic_5mms with Table 1's feedback (the feedthrough files' tuned gains ring under a
# one-step delay, docs/controllers.md 4.13)
X5 = ROOT / "scenarios" / "x_cubic_5mms_jacobi.toml"
UM = 1e-6


def test_the_predictor_is_exact_for_a_frictionless_mass():
    """On M x'' = Kc u under zero-order hold (no friction, no friction compensation, m_delay = M) the
    position predicted from the samples at t_k, x_k-1 and the applied commands is the plant's x_k+1
    to round-off: x_k+1 = 2 x_k - x_k-1 + h^2/(2M) (N_k + N_k-1)."""
    M, h, Kc = 0.3, 0.0025, 1.0
    c = PIDComponent()
    for name, value in {"friction_model": 0, "delay_compensation": 1, "m_delay": M, "Kc": Kc}.items():
        c.set_parameter(name, value)
    c.setup(0.0)
    c.initialize()
    x, v = 0.0, 0.0
    errors = []
    for k in range(400):
        t = k * h
        xr = 1e-3 * (1.0 - np.cos(2 * np.pi * t))  # a smooth reference
        u = c.get_output("u")  # the command for [t_k, t_k+1] (computed at the last step)
        for name, val in (("x_meas", x), ("x_ref", xr), ("v_ref", 0.0), ("a_ref", 0.0)):
            c.set_input(name, val)
        assert c.get_output("u") == u  # no direct feedthrough in this mode
        assert c.step(t, h)
        a = Kc * u / M
        x, v = x + h * v + 0.5 * h * h * a, v + h * a  # the plant over [t_k, t_k+1] with u
        if k >= 2:  # predicted in the step at t_k from x_k, x_k-1 and the commands: x_k+1
            errors.append(abs(c.law.predictor.x_predicted - x))
    assert abs(x) > 1e-4  # it moved
    assert max(errors) <= 1e-15  # round-off of positions of 1e-3 m (a femtometre; the encoder reads 1e-7)


def test_delay_compensation_is_a_checked_parameter(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(X5.read_text().replace('label = "fat"\nfmu = "FATController"',
                                          'label = "fat"\nfmu = "FATController"\n[controller.parameters]\n'
                                          'delay_compensation = 2'))
    with pytest.raises(pztsim.ScenarioError, match=r"delay_compensation: expected 0 \(direct feedthrough\) or 1"):
        pztsim.run(bad, backend="plain")


def _max_error(data):
    return float(np.abs(data["x_ref"] - data["x"]).max())


@pytest.fixture(scope="module")
def jacobi_runs():
    """x cubic 5 mm/s with jacobi coupling, with the compensation (the default there) and without."""
    scn = pztsim.load_scenario(X5).with_overrides(run={"coupling": "jacobi"})
    on = pztsim.run(scn, backend="plain").runs
    off = pztsim.run(scn.with_overrides(controllers={lab: {"delay_compensation": 0} for lab in ("fat", "pid-karnopp")}),
                     backend="plain").runs
    return on, off


def test_the_compensation_tames_the_delayed_loop(jacobi_runs):
    """With a one-step delay the paper's gains ring; the predictor brings the moving error back near the
    undelayed loop's and the PID within its paper figure (mid-move lag 70 um at 5 mm/s)."""
    on, off = jacobi_runs
    fat, pid = on["fat"].metrics, on["pid-karnopp"].metrics
    assert fat["max_moving_error_m"] <= 10 * UM
    assert fat["steady_state_error_m"] <= 0.3 * UM
    assert pid["max_moving_error_m"] <= 70 * UM
    assert off["fat"].metrics["max_moving_error_m"] >= 3 * fat["max_moving_error_m"]


def test_a_jacobi_master_with_the_compensation_keeps_the_paper_claims(jacobi_runs):
    on, off = jacobi_runs
    fat, pid = on["fat"].metrics, on["pid-karnopp"].metrics
    assert fat["max_abs_error_m"] <= 10 * UM  # the paper: FAT lag < 10 um
    assert fat["steady_state_error_m"] <= 0.3 * UM
    assert pid["max_moving_error_m"] <= 70 * UM  # the paper: PID mid-move lag 70 um at 5 mm/s
    # without it the delayed loop rings (a 30 Hz limit cycle of tens of um)
    assert off["fat"].metrics["max_abs_error_m"] >= 3 * fat["max_abs_error_m"]


@pytest.mark.fmu
def test_libcosim_runs_the_exported_loop_as_the_jacobi_master(project_fmus, tmp_path, jacobi_runs):
    """export-ssp switches the compensation on; OSP libcosim then gives the jacobi master's samples."""
    from pztsim.ssp.run import run_ssp

    archive = pztsim.export_ssp(X5, "fat", tmp_path / "x5.ssp", project_fmus)
    times, cols = run_ssp(archive, "libcosim", ["plant.x", "trajectory.x_ref"])
    ours = jacobi_runs[0]["fat"].data
    assert len(times) == len(ours)
    np.testing.assert_allclose(cols["plant.x"], ours["x"], rtol=0, atol=1e-9)
    e = np.abs(np.array(cols["trajectory.x_ref"]) - np.array(cols["plant.x"]))
    assert e[-100:].max() <= 0.3 * UM  # at rest at the end
    assert e.max() == pytest.approx(_max_error(ours), abs=1e-9)
