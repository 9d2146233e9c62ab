"""The master: trajectory generator vs eqs (16)-(19), coupling semantics on a case with a known answer,
broken scenario files, atomic results."""

import json
import math
import re
import shutil

import numpy as np
import pytest

from pztctl.trajectory import CubicTrajectory, SineTrajectory, cubic_coefficients
from pztsim.cli import main
from pztsim.fmi import FmuInstance, FmuModel
from pztsim.references import KINDS


# --- trajectories, analytically -------------------------------------------------------------------------

def smoothstep_move(Li, Lf, T, s):
    """The cubic with zero end velocities written independently: Li + (Lf - Li)(3 r^2 - 2 r^3), r = s/T."""
    r = s / T
    D = Lf - Li
    return Li + D * (3 * r**2 - 2 * r**3), D * (6 * r - 6 * r**2) / T, D * (6 - 12 * r) / T**2


@pytest.mark.parametrize("Li, Lf, dLi, dLf, T", [(0.0, 5e-3, 0.0, 0.0, 1.0), (2e-3, -1e-3, 1e-3, -2e-3, 0.7)])
def test_cubic_coefficients_meet_boundary_conditions(Li, Lf, dLi, dLf, T):
    a0, a1, a2, a3 = cubic_coefficients(Li, Lf, dLi, dLf, T)
    L = lambda t: a0 + a1 * t + a2 * t**2 + a3 * t**3  # noqa: E731
    dL = lambda t: a1 + 2 * a2 * t + 3 * a3 * t**2  # noqa: E731
    assert L(0) == pytest.approx(Li, abs=1e-15)
    assert dL(0) == pytest.approx(dLi, abs=1e-15)
    assert L(T) == pytest.approx(Lf, abs=1e-14)
    assert dL(T) == pytest.approx(dLf, abs=1e-14)


def test_cubic_schedule_matches_smoothstep():
    traj = CubicTrajectory([0.0, 5e-3, -1e-3], speed=5e-3, dwell=0.5)
    assert traj.duration == pytest.approx(0.5 + 1.0 + 0.5 + 1.2 + 0.5)
    for t in np.linspace(0, traj.duration, 997):
        if t < 0.5:
            expected = (0.0, 0.0, 0.0)
        elif t < 1.5:
            expected = smoothstep_move(0.0, 5e-3, 1.0, t - 0.5)
        elif t < 2.0:
            expected = (5e-3, 0.0, 0.0)
        elif t < 3.2:
            expected = smoothstep_move(5e-3, -1e-3, 1.2, t - 2.0)
        else:
            expected = (-1e-3, 0.0, 0.0)
        np.testing.assert_allclose(traj(t), expected, rtol=1e-9, atol=1e-15)


def test_sine_starts_and_ends_at_rest_and_is_consistent():
    traj = SineTrajectory(amplitude=1e-3, frequency=0.5, cycles=3, offset=2e-3, dwell=0.5)
    assert traj(0.0) == (2e-3, 0.0, 0.0)
    assert traj(traj.duration) == (2e-3, 0.0, 0.0)
    # full amplitude in the middle cycle: x = offset + A sin(w s)
    for s in np.linspace(1.0, 5.0, 50):
        x, v, a = traj(0.5 + s)
        w = 2 * math.pi * 0.5
        np.testing.assert_allclose([x, v, a], [2e-3 + 1e-3 * math.sin(w * s), 1e-3 * w * math.cos(w * s),
                                               -1e-3 * w * w * math.sin(w * s)], rtol=1e-9, atol=1e-15)
    # v and a are the derivatives of x everywhere (central differences), x, v continuous at the joins
    t = np.linspace(0.01, traj.duration - 0.01, 4001)
    dt = 1e-6
    xs = np.array([traj(tk)[0] for tk in t])
    vs = np.array([traj(tk)[1] for tk in t])
    v_fd = np.array([(traj(tk + dt)[0] - traj(tk - dt)[0]) / (2 * dt) for tk in t])
    a_fd = np.array([(traj(tk + dt)[1] - traj(tk - dt)[1]) / (2 * dt) for tk in t])
    np.testing.assert_allclose(vs, v_fd, atol=1e-9)
    a = np.array([traj(tk)[2] for tk in t])
    ok = np.abs(a - a_fd) < 1e-6
    assert ok.mean() > 0.995  # the acceleration may jump only at the envelope's joins
    assert np.abs(np.diff(xs)).max() < 2e-5


@pytest.mark.fmu
def test_trajectory_fmu_outputs_the_analytic_cubic(project_fmus):
    model = FmuModel(project_fmus / "TrajectoryGenerator.fmu")
    traj = CubicTrajectory([0.0, 4e-3, 1e-3], speed=2e-3, dwell=0.3)
    inst = FmuInstance(model, "traj")
    try:
        inst.instantiate(0.0, KINDS["cubic"].parameters({"waypoints": [0.0, 4e-3, 1e-3], "speed": 2e-3,
                                                           "dwell": 0.3}))
        inst.exit_initialization()
        h = 0.0025
        for k in range(int(traj.duration / h)):
            t = k * h
            got = inst.get(["x_ref", "v_ref", "a_ref"])
            r = t - 0.3
            if 0 <= r < 2.0:
                expected = smoothstep_move(0.0, 4e-3, 2.0, r)
            elif 2.3 <= r < 3.8:
                expected = smoothstep_move(4e-3, 1e-3, 1.5, r - 2.3)
            elif r >= 3.8:
                expected = (1e-3, 0, 0)
            elif r >= 2.0:
                expected = (4e-3, 0, 0)
            else:
                expected = (0, 0, 0)
            if min(abs(r), abs(r - 2.0), abs(r - 2.3), abs(r - 3.8)) < 1e-9:
                np.testing.assert_allclose(got["x_ref"], expected[0], atol=1e-12)
            else:
                np.testing.assert_allclose([got["x_ref"], got["v_ref"], got["a_ref"]], expected, rtol=1e-9, atol=1e-12)
            inst.do_step(t, h)
    finally:
        inst.close()


# --- coupling semantics: a frictionless double integrator under u = Kp (x_ref - x) ----------------------

FRICTIONLESS = dict(Kfv=0.0, v_max=0.0, sigma0=1.0, sigma1=0.0, Fc_pos=1e-7, Fs_pos=1e-7, sigma2_pos=0.0,
                    Fc_neg=1e-7, Fs_neg=1e-7, sigma2_neg=0.0, encoder_resolution=0.0, offset_ripple=0.0,
                    u_max=100.0, x0=0.0)


def double_integrator_reference(coupling, delay, Kp, M, h, n, ref):
    """x_k of M x'' = u under zero-order hold, with u from the coupling's definition (independent)."""
    x = v = 0.0
    xs, us = [], []
    fifo = [0.0] * delay
    u_prev = 0.0  # jacobi: the controller's output read at the previous exchange
    for k in range(n + 1):
        r = ref(k * h)[0]
        if coupling == "feedthrough":
            u_ctrl = Kp * (r - x)
            fifo.append(u_ctrl)
            u = fifo.pop(0)
        else:  # jacobi: the plant steps with u computed from the samples of the previous exchange
            u = u_prev
            u_prev = Kp * (r - x)
        xs.append(x)
        us.append(u)
        a = u / M
        x, v = x + h * v + 0.5 * h * h * a, v + h * a
    return np.array(xs), np.array(us)


def loop_scenario(tmp_path, controller_fmu, *, coupling="feedthrough", delay=0, plant=None, stop=None, **params):
    """A one-axis scenario file: a 1 mm cubic move at 5 mm/s, the x plant with ``plant`` over it, one
    controller "controller" of ``controller_fmu`` with ``params``."""
    lines = [f'[run]\nstep = 0.0025\ncoupling = "{coupling}"\ndelay_steps = {delay}\n' + (f"stop = {stop}\n" if stop else ""),
             "[plant]\n" + "".join(f"{k} = {v!r}\n" for k, v in (plant or {}).items()),
             '[trajectory]\nkind = "cubic"\nwaypoints = [0.0, 0.001]\nspeed = 0.005\ndwell = 0.25\n',
             f'[[controller]]\nlabel = "controller"\nfmu = "{controller_fmu}"\n[controller.parameters]\n'
             + "".join(f"{k} = {v!r}\n" for k, v in params.items())]
    path = tmp_path / f"loop_{coupling}_{delay}.toml"
    path.write_text("\n".join(lines))
    return path


@pytest.mark.fmu
@pytest.mark.parametrize("coupling, delay", [("feedthrough", 0), ("feedthrough", 2), ("jacobi", 0)])
def test_coupling_semantics_known_answer(tmp_path, project_fmus, pgain_fmu, coupling, delay):
    import pztsim

    Kp, M, h, n = 200.0, 0.1425, 0.0025, 160
    ref = CubicTrajectory([0.0, 1e-3], speed=5e-3, dwell=0.25)
    scn = loop_scenario(tmp_path, pgain_fmu, coupling=coupling, delay=delay, plant=dict(FRICTIONLESS, M=M),
                        stop=n * h, Kp=Kp)
    res = pztsim.run(scn, fmu_dir=project_fmus).runs["controller"].trace
    x_exp, u_exp = double_integrator_reference(coupling, delay, Kp, M, h, n, ref)
    assert np.abs(res.column("x_true")).max() > 5e-4  # it moved
    np.testing.assert_allclose(res.column("x_u_plant"), u_exp, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(res.column("x_true"), x_exp, rtol=0, atol=2e-9)
    if delay:
        np.testing.assert_array_equal(res.column("x_u_plant")[delay:], res.column("x_u")[:-delay])
        np.testing.assert_array_equal(res.column("x_u_plant")[:delay], 0.0)


# --- broken files and atomic results --------------------------------------------------------------------

GOOD = {
    "top": 'name = "ok"\n',
    "run": "[run]\nstep = 0.0025\n",
    "plant": '[plant]\npreset = "x"\n',
    "trajectory": '[trajectory]\nkind = "cubic"\nwaypoints = [0.0, 0.001]\nspeed = 0.005\ndwell = 0.25\n',
    "controller": '[[controller]]\nlabel = "p"\nfmu = "{fmu}"\n[controller.parameters]\nKp = 1000.0\n',
}

# (section replaced, its new text, what the one-line error must say)
BROKEN = [
    ("top", 'name = "ok"\ncolour = 1\n', "colour"),
    ("run", "[run]\nstep = 0.0025\nfast = true\n", r"\[run\] fast"),
    ("run", '[run]\ncoupling = "gauss-seidel"\n', r"\[run\] coupling: expected one of"),
    ("run", "[run]\nstep = -1.0\n", r"\[run\] step: expected a number > 0"),
    ("run", "[run]\ndelay_steps = 1.5\n", r"\[run\] delay_steps"),
    ("plant", '[plant]\npreset = "z"\n', r"\[plant\] preset"),
    ("plant", "[plant]\nmass = 1.0\n", r"\[plant\] mass: expected a PZTStage parameter"),
    ("plant", "[plant]\nM = -1.0\n", r"\[plant\] M: expected > 0"),
    ("plant", "[plant]\nx_min = 0.1\n", r"\[plant\] x_min: expected < x_max"),
    ("trajectory", '[trajectory]\nkind = "cubic"\nwaypoints = [0.0, 0.001]\nspeed = 0.005\ndwell = 0.1\n',
     r"dwell: expected >= 0.25"),
    ("trajectory", '[trajectory]\nkind = "cubic"\nwaypoints = [0.0, 0.2]\nspeed = 0.005\n', r"waypoints\[1\]"),
    ("trajectory", '[trajectory]\nkind = "spline"\n', r"\[trajectory\] kind"),
    ("trajectory", '[trajectory]\nkind = "sine"\namplitude = 0.001\nfrequency = 0.5\n', r"\[trajectory\] cycles"),
    ("controller", '[[controller]]\nlabel = "p"\nfmu = "nowhere.fmu"\n', "fmu: expected a project FMU name"),
    ("controller", '[[controller]]\nlabel = "p"\nfmu = "PZTStage"\n',
     r"\[\[controller\]\] p fmu: expected a controller FMU .* \(PZTStage is the project's plant\)"),
    ("controller", '[[controller]]\nlabel = "p"\nfmu = "{fmu}"\n[controller.parameters]\nKi = 1.0\n',
     r"parameters\.Ki: expected a parameter of PGainController.fmu"),
    ("top", "this is not toml = = \n", "not valid TOML"),
    ("top", 'name = ".."\n', "name: expected a folder-safe name"),
    ("trajectory", '[trajectory]\nkind = "cubic"\nwaypoints = [' + ", ".join(["0.0, 0.001"] * 9) + ']\nspeed = 0.005\n',
     r"waypoints: expected a list of 2 to 16"),
    ("trajectory", '[trajectory]\nkind = "sine"\namplitude = 0.2\nfrequency = 0.5\ncycles = 1\n',
     r"\[trajectory\] amplitude: expected offset \+- amplitude inside the travel"),
    ("controller", '[[controller]]\nlabel = "p"\nfmu = "{fmu}"\n[controller.parameters]\nKp = true\n',
     r"parameters\.Kp: expected a number \(a Real parameter\)"),
    ("controller", '[[controller]]\nlabel = "fat"\nfmu = "FATController"\n[controller.parameters]\nm = -1.0\n',
     r"fat parameters: FATController: parameter m: expected > 0"),
    ("controller", '[[controller]]\nlabel = "pid"\nfmu = "PIDController"\n[controller.parameters]\n'
     'friction_model = 1.5\n', r"pid parameters: PIDController: parameter friction_model: expected 0 \(none\), 1"),
]


def _write(tmp_path, fmu, **replace):
    sections = dict(GOOD, **replace)
    path = tmp_path / "case.toml"
    path.write_text("".join(sections.values()).replace("{fmu}", str(fmu)))
    return path


@pytest.mark.fmu
@pytest.mark.parametrize("section, text, message", BROKEN, ids=[m for _, _, m in BROKEN])
def test_broken_scenario_exits_2_naming_the_key(tmp_path, capsys, project_fmus, pgain_fmu, section, text, message):
    path = _write(tmp_path, pgain_fmu, **{section: text})
    out = tmp_path / "results"
    code = main(["run", str(path), "--out", str(out), "--fmu-dir", str(project_fmus), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert str(path) in err[0]
    assert re.search(message, err[0]), err[0]
    assert not out.exists()


@pytest.mark.fmu
def test_unwritable_output_folder_is_a_user_error_before_anything_runs(tmp_path, capsys, project_fmus, pgain_fmu):
    path = _write(tmp_path, pgain_fmu)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    code = main(["run", str(path), "--out", str(blocker), "--fmu-dir", str(project_fmus), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "--out" in err[0] and str(blocker) in err[0], err


def test_default_stop_is_the_trajectory_rounded_up_to_whole_steps(tmp_path):
    from pztsim.scenario import load_scenario

    # 0 -> 5 mm at 3 mm/s: 1.6667 s of motion, 0.25 s dwells: 2.1667 s, not a whole number of 2.5 ms steps
    path = tmp_path / "s.toml"
    path.write_text("".join(dict(GOOD, trajectory='[trajectory]\nkind = "cubic"\nwaypoints = [0.0, 0.005]\n'
                                              'speed = 0.003\ndwell = 0.25\n').values()).replace("{fmu}", "x.fmu"))
    scn = load_scenario(path)
    assert scn.n_steps == 867  # ceil(2.16667 / 0.0025)
    assert scn.stop == pytest.approx(867 * 0.0025)
    assert scn.stop >= scn.make_reference().duration


def test_metrics_against_hand_computed_values():
    from pztsim.metrics import compute_metrics

    t = np.arange(0, 1.0001, 0.01)  # 101 samples over 1 s
    v_ref = np.where(t < 0.5, 1.0, -1.0)  # one reversal between t = 0.49 and 0.50
    x_ref = np.zeros_like(t)
    x = np.zeros_like(t)
    x[10] = 3e-6  # an error far from the reversal
    x[52] = -2e-6  # 0.025 s after the reversal (at 0.495 s): inside the 50 ms window
    x[60] = 5e-6  # 0.105 s after: outside
    x[-20:] = 1e-7  # the final 0.25 s hold 1e-7, except x[-5]
    x[-5] = 4e-7
    u = np.zeros_like(t)
    u[30] = 1.0  # one pulse: total variation 2 V over 1 s
    moving = t < 0.75
    m = compute_metrics(t, x_ref, v_ref, x, u, moving, steps=100, wall_s=0.5)
    assert m["max_abs_error_m"] == pytest.approx(5e-6)
    assert m["rms_error_m"] == pytest.approx(np.sqrt((9 + 4 + 25 + 19 * 0.01 + 0.16) * 1e-12 / 101))
    assert m["steady_state_error_m"] == pytest.approx(4e-7)
    assert m["max_moving_error_m"] == pytest.approx(5e-6)
    assert m["reversal_peak_m"] == pytest.approx(2e-6)
    assert m["control_tv_V_per_s"] == pytest.approx(2.0)
    assert (m["steps"], m["wall_s"]) == (100, 0.5)
    assert compute_metrics(t, x_ref, np.ones_like(t), x, u, moving, 100, 0.5)["reversal_peak_m"] is None
    assert "steady_state_true_error_m" not in m
    x_true = np.zeros_like(t)
    x_true[-3] = -6e-7  # within the final 0.25 s
    x_true[-40] = 9e-7  # before it
    m = compute_metrics(t, x_ref, v_ref, x, u, moving, 100, 0.5, x_true=x_true)
    assert m["steady_state_true_error_m"] == pytest.approx(6e-7)
    assert m["steady_state_error_m"] == pytest.approx(4e-7)  # the reading's, unchanged


@pytest.mark.fmu
def test_missing_fmu_dir_entry_is_a_user_error(tmp_path, capsys, pgain_fmu, project_fmus):
    gone = tmp_path / "gone.fmu"
    shutil.copy(pgain_fmu, gone)
    path = _write(tmp_path, gone)
    gone.unlink()
    code = main(["run", str(path), "--out", str(tmp_path / "r"), "--fmu-dir", str(project_fmus), "--no-progress"])
    assert code == 2
    assert "gone.fmu" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


@pytest.mark.fmu
def test_failed_run_leaves_no_partial_results(tmp_path, capsys, project_fmus, pgain_fmu):
    path = _write(tmp_path, pgain_fmu, controller=GOOD["controller"] + "fail_at = 0.5\n")
    out = tmp_path / "results"
    code = main(["run", str(path), "--out", str(out), "--fmu-dir", str(project_fmus), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1
    assert "p: fmi2DoStep failed with status discard at t = 0.5 s" in err
    assert not out.exists() or list(out.iterdir()) == []


@pytest.mark.fmu
def test_good_run_writes_csv_summary_and_figures(tmp_path, capsys, project_fmus, pgain_fmu):
    path = _write(tmp_path, pgain_fmu)
    out = tmp_path / "results"
    assert main(["run", str(path), "--out", str(out), "--fmu-dir", str(project_fmus), "--no-progress"]) == 0
    folder = out / "ok"
    assert sorted(p.name for p in folder.iterdir()) == ["comparison.png", "p.csv", "p.png", "summary.json"]
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["scenario"] == "ok"
    from pztsim.metrics import AXIS_KEYS, CONTOUR_KEYS

    assert set(summary["runs"]["p"]) == {*AXIS_KEYS, *CONTOUR_KEYS, "moves", "steps", "wall_s", "axes"}
    assert set(AXIS_KEYS) >= {"max_abs_error_m", "rms_error_m", "steady_state_error_m", "max_moving_error_m",
                              "reversal_peak_m", "control_tv_V_per_s", "first_move_max_error_m",
                              "later_moves_max_error_m", "steady_state_true_error_m"}
    assert set(summary["runs"]["p"]["axes"]["x"]) == {*AXIS_KEYS, "moves"}
    assert all(summary["runs"]["p"][k] is None for k in CONTOUR_KEYS)  # one axis: no contour
    header = (folder / "p.csv").read_text().splitlines()[0].split(",")
    for col in ["time", "x_ref", "x_v_ref", "x_a_ref", "x", "x_true", "x_v", "x_u", "x_F_friction"]:
        assert col in header
    data = np.loadtxt(folder / "p.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == summary["runs"]["p"]["steps"] + 1
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.0025, rtol=1e-9)
    e = data[:, header.index("x_ref")] - data[:, header.index("x")]
    assert summary["runs"]["p"]["max_abs_error_m"] == pytest.approx(np.abs(e).max(), rel=1e-9)


@pytest.mark.slow
def test_the_benchmark_command_runs(project_fmus, capsys):
    """`pztsim bench` end to end (figures are printed, not judged: they belong to the benchmark)."""
    assert main(["bench", "--steps", "40", "--fmu-dir", str(project_fmus)]) == 0
    out = capsys.readouterr().out
    for heading in ("plant PZTStage", "closed loop", "two axes", "single FMI calls"):
        assert heading in out


def test_report_skips_a_sweep_study_in_the_results_folder_and_names_a_foreign_summary(tmp_path):
    """`pztsim sweep --out results` writes its study next to the runs: `pztsim report` leaves it to the sweep's
    own block, and a summary.json that is neither is refused by name (no KeyError traceback)."""
    from pztsim.errors import UserError
    from pztsim.report import table

    from pztsim.metrics import run_metrics

    axis = {"max_abs_error_m": 8.8e-6, "max_moving_error_m": 4.0e-6, "reversal_peak_m": None,
            "steady_state_error_m": 0.0, "control_tv_V_per_s": 2.1, "moves": []}
    run = {"scenario": "x_cubic_5mms", "runs": {"fat": run_metrics({"x": axis}, None, 0, 0.0)}}
    for name, doc in (("x_cubic_5mms", run), ("x_cubic_5mms_plants", {"sweep": "x_cubic_5mms_plants", "samples": 2})):
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps(doc))
    text = table(tmp_path)
    assert "| x_cubic_5mms | fat |" in text and "8.8" in text and "plants" not in text
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "summary.json").write_text("{}")
    with pytest.raises(UserError, match=r"other/summary.json.*runs"):
        table(tmp_path)
