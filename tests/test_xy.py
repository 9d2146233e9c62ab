"""The X-Y table (pztsim/metrics.py, pztctl/path.py, PathGenerator.fmu): exact contour distances, the metrics on
constructed traces, the paths' kinematics, the FMU against the plain path, two-axis scenario files, and
the two committed contours."""

import math
from pathlib import Path

import numpy as np
import pytest

import pztsim
from pztsim.references import KINDS
from pztctl.path import CirclePath, PolylinePath
from pztctl.trajectory import TrajectoryError
from pztsim.metrics import contour_error, contour_metrics, corner_rest_error, reversal_times
from experiments.learning import reversals
from conftest import FAT_FEEDBACK

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml"
SQUARE = ROOT / "scenarios" / "xy_square_5mm_5mms.toml"
UM = 1e-6
SQUARE_PTS = [(0.0, 0.0), (5e-3, 0.0), (5e-3, 5e-3), (0.0, 5e-3), (0.0, 0.0)]


# --- exact contour distances ------------------------------------------------------------------------------
def test_circle_distance_is_the_radial_offset():
    c = CirclePath((1e-3, -2e-3), 1e-3, 2, frequency=0.5)
    th = np.linspace(0.0, 2 * np.pi, 37)
    for d in (-3e-6, 0.0, 5e-6):
        px, py = 1e-3 + (1e-3 + d) * np.cos(th), -2e-3 + (1e-3 + d) * np.sin(th)
        np.testing.assert_allclose(c.distance(px, py), abs(d), rtol=0, atol=1e-15)
        nx, ny = c.nearest(px, py)
        np.testing.assert_allclose(np.hypot(nx - 1e-3, ny + 2e-3), 1e-3, rtol=1e-12)


def test_polyline_distance_inside_along_and_beyond_corners():
    p = PolylinePath(SQUARE_PTS, 5e-3)
    # on a side, offset perpendicular by d: d (inside or outside the square)
    assert p.distance(2.5e-3, 4e-6) == pytest.approx(4e-6, abs=1e-15)
    assert p.distance(2.5e-3, -4e-6) == pytest.approx(4e-6, abs=1e-15)
    # beyond a corner, outside on the diagonal: the distance to the corner point
    assert p.distance(5e-3 + 3e-6, -4e-6) == pytest.approx(5e-6, abs=1e-15)
    # just inside a corner: the nearer side
    assert p.distance(5e-3 - 1e-6, 3e-6) == pytest.approx(1e-6, abs=1e-15)
    # a point far in the square's middle: 2.5 mm from every side
    assert p.distance(2.5e-3, 2.5e-3) == pytest.approx(2.5e-3, rel=1e-12)


# --- the metrics on constructed traces --------------------------------------------------------------------
def _trace(path, h=0.0025):
    t = np.arange(0.0, path.duration + h / 2, h)
    ref = np.array([path(tk) for tk in t])
    return t, ref


def _contour(t, ref, x, y, path):
    """(the two-axis metrics, the contour error) of measured (x, y) against the reference samples ``ref``."""
    e = contour_error(path, x, y)
    axes = {"x": (ref[:, 0], ref[:, 1], x, 0 * t), "y": (ref[:, 3], ref[:, 4], y, 0 * t)}
    return contour_metrics(t, axes, e, path), e


def test_contour_metrics_of_a_known_offset_path():
    """The measured point on a circle of radius R + d (same angle): contour error d everywhere, though the
    axis errors are up to d; the glitch is d at any reversal."""
    path = CirclePath((0.0, 0.0), 1e-3, 1, frequency=0.5)
    t, ref = _trace(path)
    d = 2e-6
    k = (1e-3 + d) / 1e-3
    x, y = ref[:, 0] * k, ref[:, 3] * k
    m, contour = _contour(t, ref, x, y, path)
    assert m["max_contour_error_m"] == pytest.approx(d, rel=1e-9)
    assert m["rms_contour_error_m"] == pytest.approx(d, rel=1e-9)
    assert np.abs(ref[:, 0] - x).max() == pytest.approx(d, rel=1e-6)
    assert m["quadrant_glitch_m"] == pytest.approx(d, rel=1e-9)
    assert m["corner_error_m"] is None
    np.testing.assert_allclose(contour, d, rtol=1e-9)


def test_glitch_metric_counts_only_errors_near_an_axis_reversal():
    """A constructed case: a 7 um contour spike 30 ms after the x axis reverses is the glitch; a 9 um spike
    200 ms from every reversal is not (it is the max contour error)."""
    path = CirclePath((0.0, 0.0), 1e-3, 1, frequency=0.5)
    t, ref = _trace(path)
    x, y = ref[:, 0].copy(), ref[:, 3].copy()
    revs = reversal_times(t, ref[:, 1]) + reversal_times(t, ref[:, 4])
    tr = min(revs)
    i_near = int(np.argmin(np.abs(t - (tr + 0.030))))
    far = [tk for tk in t if all(abs(tk - r) > 0.2 for r in revs) and path.moving(tk)]
    i_far = int(np.argmin(np.abs(t - far[len(far) // 2])))
    for i, spike in ((i_near, 7e-6), (i_far, 9e-6)):
        r = math.hypot(x[i], y[i])
        x[i], y[i] = x[i] * (r + spike) / r, y[i] * (r + spike) / r
    m, _ = _contour(t, ref, x, y, path)
    assert m["quadrant_glitch_m"] == pytest.approx(7e-6, rel=1e-6)
    assert m["max_contour_error_m"] == pytest.approx(9e-6, rel=1e-6)


def test_a_stop_and_go_is_not_a_reversal():
    t = np.arange(10) * 0.01
    assert reversal_times(t, [1, 1, 1, 0, 0, 0, 0, -1, -1, -1]) == []  # at rest in between: a corner
    assert reversal_times(t, [1, 1, 1, 0, -1, -1, -1, -1, -1, -1]) == [pytest.approx(0.03)]  # through zero
    assert reversal_times(t, [1, 1, 1, -1, -1, 1, 1, 1, 1, 1]) == [pytest.approx(0.025), pytest.approx(0.045)]


def test_corner_metrics_of_the_square():
    """Measured = reference, but 1 um past the first corner in x while the reference rests there: the
    corner error is that 1 um (the distance from the corner point), and so is the x corner rest error."""
    path = PolylinePath(SQUARE_PTS, 5e-3)
    t, ref = _trace(path)
    first = (t >= path.corner_times[0]) & (t < path.corner_times[0] + path.dwell)
    x = ref[:, 0] + np.where(first, 1e-6, 0.0)
    y = ref[:, 3].copy()
    m, _ = _contour(t, ref, x, y, path)
    assert m["corner_error_m"] == pytest.approx(1e-6, rel=1e-9)
    assert m["max_contour_error_m"] == pytest.approx(1e-6, rel=1e-9)
    assert corner_rest_error(t, ref[:, 0], x, path) == pytest.approx(1e-6, rel=1e-9)
    assert corner_rest_error(t, ref[:, 3], y, path) == 0.0
    assert corner_rest_error(t, ref[:, 0], x, CirclePath((0.0, 0.0), 1e-3, 1, frequency=0.5)) is None
    assert m["quadrant_glitch_m"] is None  # no axis reverses while moving


# --- the paths --------------------------------------------------------------------------------------------
def test_circle_kinematics_are_consistent_and_start_and_end_at_rest():
    c = CirclePath((0.0, 0.0), 1e-3, 2, frequency=0.5, dwell=0.5)
    t = np.linspace(0.0, c.duration, 20001)
    h = t[1] - t[0]
    r = np.array([c(tk) for tk in t])
    np.testing.assert_allclose(np.hypot(r[:, 0], r[:, 3]), 1e-3, rtol=1e-12)  # always on the circle
    for pos, vel, acc in ((0, 1, 2), (3, 4, 5)):
        np.testing.assert_allclose(np.gradient(r[:, pos], h), r[:, vel], atol=2e-3 * np.abs(r[:, vel]).max())
        np.testing.assert_allclose(np.gradient(r[:, vel], h), r[:, acc], atol=2e-3 * np.abs(r[:, acc]).max())
    assert r[0, 1] == r[0, 4] == r[-1, 1] == r[-1, 4] == 0.0
    np.testing.assert_allclose(r[-1, [0, 3]], r[0, [0, 3]], atol=1e-15)  # two whole turns
    full = np.hypot(r[:, 1], r[:, 4]).max()
    assert full == pytest.approx(2 * np.pi * 0.5 * 1e-3, rel=1e-6)  # the tangential speed at 0.5 Hz


def test_polyline_sides_are_cubics_in_arc_length():
    p = PolylinePath(SQUARE_PTS, 5e-3, dwell=0.5)
    ts, T, *_ = p.segments[0]
    assert T == pytest.approx(1.0)
    x, vx, ax, y, vy, ay = p(ts + T / 2)
    assert (x, y) == (pytest.approx(2.5e-3), 0.0)
    assert vx == pytest.approx(1.5 * 5e-3)  # a cubic with zero end velocities peaks at 1.5 x the average
    assert p.corner_times == pytest.approx([1.5, 3.0, 4.5, 6.0])
    assert p.duration == pytest.approx(6.5)


@pytest.mark.parametrize("kwargs, match", [
    (dict(radius=-1e-3, cycles=2, frequency=0.5), "radius: expected > 0"),
    (dict(radius=1e-3, cycles=2), "exactly one of them"),
    (dict(radius=1e-3, cycles=2, frequency=0.5, speed=1e-3), "exactly one of them"),
    (dict(radius=1e-3, cycles=2, frequency=0.5, dwell=0.1), "dwell: expected >= 0.25"),
])
def test_bad_circles_are_refused(kwargs, match):
    with pytest.raises(TrajectoryError, match=match):
        CirclePath((0.0, 0.0), **kwargs)


# --- the FMU -----------------------------------------------------------------------------------------------
@pytest.mark.fmu
@pytest.mark.parametrize("scenario", [CIRCLE, SQUARE], ids=["circle", "square"])
def test_path_generator_fmu_gives_the_plain_path_on_the_exact_time_grid(project_fmus, scenario):
    from pztsim.fmi import FmuInstance, FmuModel

    scn = pztsim.load_scenario(scenario)
    path = scn.make_reference()
    inst = FmuInstance(FmuModel(project_fmus / "PathGenerator.fmu"), "path")
    names = ["x_ref", "vx_ref", "ax_ref", "y_ref", "vy_ref", "ay_ref"]
    try:
        inst.instantiate(0.0, KINDS[scn.reference_kind].parameters(scn.reference))
        inst.exit_initialization()
        port = inst.real_port(names)
        h = scn.step
        for k in range(scn.n_steps + 1):
            assert inst.get_port(port) == list(path(k * h)), f"sample {k}"
            inst.step(k * h, h)
        state = inst.get_state()
        after = inst.get_port(port)
        inst.step(scn.n_steps * h + h, h)
        inst.set_state(state)
        assert inst.get_port(port) == after  # state replay
    finally:
        inst.close()


# --- scenario files --------------------------------------------------------------------------------------
@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace("[axes.y.plant]", "[axes.z.plant]"), r"\[axes\] z: expected one of the keys"),
    (lambda s: s.replace("frequency = 0.5", "frequency = 0.5\nspeed = 0.003"), r"\[path\] frequency: expected exactly one"),
    (lambda s: s.replace("radius = 0.001 ", "radius = 0.2 "), r"\[path\]: expected a path inside the x travel"),
    (lambda s: s.replace("[axes.y.controllers.fat]", "[axes.y.controllers.fast]"),
     r"\[axes.y.controllers.fast\]: expected the label of a \[\[controller\]\]"),
    (lambda s: s.replace('offset_drift_rate = 0.002\n\n[axes.y', 'offset_drift_rate = "a lot"\n\n[axes.y'),
     r"\[axes.x.plant\] offset_drift_rate: expected a finite number"),
])
def test_bad_two_axis_files_name_file_and_key(tmp_path, edit, match):
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(CIRCLE.read_text()))
    with pytest.raises(pztsim.ScenarioError, match=r"bad\.toml: " + match):
        pztsim.load_scenario(bad)


def test_per_axis_controller_parameters_override_the_common_ones(tmp_path):
    """Each axis's own table over [controller.parameters], which goes over the axis's identified model."""
    text = CIRCLE.read_text().replace('[[controller]]\nlabel = "fat"\nfmu = "FATController"',
                                      '[[controller]]\nlabel = "fat"\nfmu = "FATController"\n[controller.parameters]\n'
                                      'Fc_pos = 0.5\nsigma_f = 0.002')
    text = text.replace("[axes.y.controllers.fat]\n", "[axes.y.controllers.fat]\nsigma_f = 0.003\n")
    p = tmp_path / "c.toml"
    p.write_text(text)
    scn = pztsim.load_scenario(p)
    fat = scn.controller("fat")
    assert fat.parameters["x"]["sigma_f"] == 0.002 and fat.parameters["y"]["sigma_f"] == 0.003  # the axis's own wins
    assert fat.parameters["x"]["Fc_pos"] == fat.parameters["y"]["Fc_pos"] == 0.5  # the file's value over the model
    assert fat.parameters["y"]["Fc_neg"] > 2 * fat.parameters["x"]["Fc_neg"]  # each axis's model: y's is 2.5 x x's
    assert scn.axes["x"].plant["x0"] == pytest.approx(1e-3) and scn.axes["y"].plant["x0"] == 0.0  # the path's start


# --- the committed contours ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def contours(project_fmus):
    return {p.stem: pztsim.run(p, fmu_dir=project_fmus).runs for p in (CIRCLE, SQUARE)}


@pytest.mark.fmu
@pytest.mark.scenario
def test_on_the_nominal_circle_learning_costs_at_most_half_a_micron(contours):
    """The identified model is right on the committed circle: learning has little to add, and issue #22's nominal
    target holds (fat <= fat-frozen + 0.5 um, contour error and quadrant glitch).  The fair PID, which shares the
    release and every other non-adaptive part, is as good here (docs/results.md)."""
    runs = contours["xy_circle_1mm_0p5hz"]
    fat, frozen = runs["fat"].metrics, runs["fat-frozen"].metrics
    assert fat["max_contour_error_m"] <= frozen["max_contour_error_m"] + 0.5 * UM
    assert fat["quadrant_glitch_m"] <= frozen["quadrant_glitch_m"] + 0.5 * UM


@pytest.mark.fmu
@pytest.mark.scenario
def test_the_square_is_tracked_within_a_micron_with_every_corner_at_rest(contours):
    """Issue #14's target on the committed square, with the contour set the files carry (docs/controllers.md
    "The X-Y contour set"): contour error within 1 um, no worse than the same FAT without learning, and at rest
    at every corner and at the end both axes within 0.3 um.  Met again since the tuned rows' damping estimate is
    at 4 x their loop's mode (4.14: 0.6 against the frozen twin's 1.1 um); with the 150 Hz estimate y stopped two
    encoder counts short at the last corner (1.10 against 0.90)."""
    runs = contours["xy_square_5mm_5mms"]
    fat, frozen = runs["fat"].metrics, runs["fat-frozen"].metrics
    assert fat["max_contour_error_m"] <= 1 * UM
    assert fat["max_contour_error_m"] <= frozen["max_contour_error_m"]
    assert fat["corner_steady_state_m"] <= 0.3 * UM  # the worse axis's (whole-run key)
    assert fat["steady_state_error_m"] <= 0.3 * UM


CONTOUR_SET = {"c_v": 6.0, "n_norm": 3.6, "breakaway_release": 1}  # both axes (docs/controllers.md)
# each axis's feedback, as in its single-axis files (docs/controllers.md 4.13)
FEEDBACK = FAT_FEEDBACK


def test_the_contour_files_carry_the_contour_set_and_each_axis_its_feedback():
    for path in (CIRCLE, SQUARE):
        fat = next(c for c in pztsim.load_scenario(path).controllers if c.label == "fat")
        for axis in "xy":
            want = {**CONTOUR_SET, **FEEDBACK[axis]}
            assert {k: fat.parameters[axis][k] for k in want} == want
        assert "m" not in fat.parameters["x"]  # x: Table 1's mass


RELEASE_OFF = {"breakaway_release": 0}
HOLD_OFF = {"hold_release": 0}  # the release at a hold (docs/controllers.md 3.9) catches the same slip
# Table 1's feedback on each axis as the X-Y files had it before docs/controllers.md 4.13 (y: its slide's mass, Q11
# scaled by x's mass over y's)
TABLE1 = {"x": reversals.TABLE1, "y": reversals.TABLE1_XY_Y}


def _fat_plain(scenario, **over):
    scn = pztsim.load_scenario(scenario).with_overrides(**over)
    return pztsim.run(scn.only("fat"), backend="plain").runs["fat"]


def test_the_release_leaves_the_committed_square_as_it_was():
    """No axis breaks away from eq (8)'s stuck branch at a corner of the committed square: with and without
    breakaway_release every sample is the same (plain back end)."""
    on = _fat_plain(SQUARE).data
    off = _fat_plain(SQUARE, axes={a: {"controllers": {"fat": RELEASE_OFF}} for a in "xy"}).data
    assert all(np.array_equal(on[n], off[n]) for n in on.dtype.names)


@pytest.mark.parametrize("points, without_um", [
    ([(0.0, 0.0), (4e-3, 0.0), (4e-3, 2e-3), (0.0, 2e-3), (0.0, 0.0)], 13.7),          # 4 x 2 mm rectangle
    ([(0.0, 0.0), (3e-3, 0.0), (3e-3, 3e-3), (0.0, 3e-3), (0.0, 0.0)], 13.3),          # 3 mm square, 5 mm/s
])
def test_the_release_removes_the_slip_after_a_break_away_at_a_corner(points, without_um):
    """Contours not in the repository where an axis stops short of a corner, eq (8) breaks it away and, without the
    release, the break-away force carries it 10-16 um past (docs/controllers.md "Release after a break-away at
    rest"): with it the slip is gone (the contour error at most 0.3 x without it, 3.0 and 1.9 um here) and every
    corner at rest within 0.3 um.  Both measured with the release at a hold off (3.9); that one alone, with the
    break-away release off, catches the slip too once the axis is past the corner (2.6 and 3.6 um)."""
    path = {"path": {"points": [list(p) for p in points]}}
    # with Table 1's feedback, the files' before docs/controllers.md 4.13 (with the tuned one the slide is held at the
    # corner and the slip is under a micron with or without the release: 0.61 and 0.81 um on the 4 x 2 rectangle)
    off = _fat_plain(SQUARE, **path, axes={a: {"controllers": {"fat": {**TABLE1[a], **RELEASE_OFF, **HOLD_OFF}}}
                                           for a in "xy"})
    on = _fat_plain(SQUARE, **path, axes={a: {"controllers": {"fat": {**TABLE1[a], **HOLD_OFF}}} for a in "xy"})
    hold = _fat_plain(SQUARE, **path, axes={a: {"controllers": {"fat": {**TABLE1[a], **RELEASE_OFF}}} for a in "xy"})
    off, on, hold = off.metrics, on.metrics, hold.metrics
    assert hold["max_contour_error_m"] <= 0.35 * off["max_contour_error_m"]
    # the slip, measured here as without_um; a stick-slip event, so bounded well below it, not to the count
    assert off["max_contour_error_m"] > 0.6 * without_um * UM
    assert on["max_contour_error_m"] <= 0.3 * off["max_contour_error_m"]
    assert on["corner_steady_state_m"] <= 0.3 * UM  # the worse axis's


def test_the_contour_generality_tool_runs_its_columns():
    """experiments/contour_generality.py (the docs' table of contours not in the repository): one case, every column
    from its own run, the contour set's column equal to the file's FAT, and a bad --pid a clear exit 2."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("contour_generality", ROOT / "experiments" / "contour_generality.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    case = next(c for c in tool.CASES if c[0] == "rectangle 4 x 2 mm")
    ((name, cols),) = tool.measure([case])
    assert set(cols) == {"pid", "defaults", "no release", "contour set"}
    files = _fat_plain(SQUARE, path={"points": case[2]["points"]}).metrics
    assert cols["contour set"]["max_contour_error_m"] == files["max_contour_error_m"]
    assert cols["contour set"]["max_contour_error_m"] < cols["pid"]["max_contour_error_m"]
    # the release never costs (with the files' tuned feedback the break-away slip is under a micron either way; the
    # slip it removes under Table 1's feedback: the test above)
    assert cols["no release"]["max_contour_error_m"] >= cols["contour set"]["max_contour_error_m"]
    assert "| rectangle 4 x 2 mm |" in tool.table([(name, cols)])
    assert tool.main(["--pid", "Kp"]) == 2 and tool.main(["--only", "no such contour"]) == 2


@pytest.mark.fmu
def test_the_two_axis_system_exports_and_runs_in_libcosim_as_the_jacobi_master(project_fmus, tmp_path):
    from pztsim.ssp.run import run_ssp

    scn = pztsim.load_scenario(CIRCLE).only("fat").with_overrides(run={"coupling": "jacobi", "stop": 1.5})
    archive = pztsim.export_ssp(scn, "fat", tmp_path / "xy.ssp", project_fmus)
    times, cols = run_ssp(archive, "libcosim", ["plant_x.x_true", "plant_y.x_true", "path.y_ref"])
    ours = pztsim.run(scn, fmu_dir=project_fmus).runs["fat"].data
    assert len(times) == len(ours)
    np.testing.assert_allclose(cols["path.y_ref"], ours["y_ref"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(cols["plant_x.x_true"], ours["x_true"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cols["plant_y.x_true"], ours["y_true"], rtol=0, atol=1e-9)
    assert np.ptp(ours["y_true"]) > 5e-4  # it moved
