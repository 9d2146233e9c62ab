"""The figures (pztsim/plots/): made and saved for one- and two-axis runs, one colour per controller label in
every figure, integer move ticks, µm on the error axes, legends outside the data area, the X-Y contour error
drawn against the position along the path, the sweep figure's units and legends.

Short runs on the plain back end (no FMUs); the sweep figure from rows made here (no Dask)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

import pztsim
from pztsim.plots import controller_color, plot_learning, plot_xy
from pztsim.plots.sweep import display_unit, key_unit, sweep_figure
from pztsim.plots.xy import path_position
from pztsim.units import MM, UM

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios"


def _run(name, stop, *labels):
    scn = pztsim.load_scenario(SCN / f"{name}.toml")
    if labels:
        scn = scn.only(*labels)
    return pztsim.run(scn.with_overrides(run={"stop": stop}), backend="plain")


@pytest.fixture(scope="module")
def sine():
    """x sine, three controllers, the first 2.2 s: the rest, stretch 1, the first reversals, 3 stretches."""
    return _run("x_sine_1mm_0p5hz", 2.2, "pid-lugre", "pid-karnopp", "fat")


@pytest.fixture(scope="module")
def circle():
    return _run("xy_circle_1mm_0p5hz", 2.0)


@pytest.fixture(scope="module")
def square():
    return _run("xy_square_5mm_5mms", 2.2, "fat")


@pytest.fixture(scope="module")
def figs(sine, circle):
    """The figures drawn once for the module's tests."""
    moves = {k: r.metrics["moves"] for k, r in sine.runs.items()}
    return {"comparison": sine.plot(), "fat": sine.runs["fat"].plot(),
            "learning": plot_learning(moves, "t", kind="sine"), "xy": circle.plot()}


def _drawn(fig):
    FigureCanvasAgg(fig).draw()
    return fig


def _texts(fig):
    """Every piece of text the figure shows (titles, labels, tick labels, legends, secondary axes)."""
    _drawn(fig)
    out = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    return [t for t in out if t]


def _rgb(artist):
    if isinstance(artist, Line2D):
        return to_hex(artist.get_color(), keep_alpha=False)
    if isinstance(artist, Patch):  # the edge (a hatched bar's face is white), or the face of an edgeless patch
        edge = artist.get_edgecolor()
        return to_hex(edge if edge[3] > 0 else artist.get_facecolor(), keep_alpha=False)
    if isinstance(artist, Collection):
        return to_hex(artist.get_facecolor()[0], keep_alpha=False)
    raise TypeError(type(artist))


def _colours(fig, label):
    """The colours of the artists that draw controller ``label``'s data (their gid is the label)."""
    return {_rgb(a) for a in fig.findobj(lambda a: a.get_gid() == label)}


def _ax(fig, ylabel_start):
    return next(a for a in fig.axes if a.get_ylabel().startswith(ylabel_start))


# --- made and saved ---------------------------------------------------------------------------------------
def test_one_axis_figures_are_made_and_saved(sine, tmp_path):
    folder = sine.write(tmp_path, plots=True)
    labels = list(sine.runs)
    assert labels == ["pid-lugre", "pid-karnopp", "fat"]
    for name in [*labels, "comparison", "learning"]:
        png = folder / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000, name
    assert isinstance(sine.plot(), Figure)
    fig = sine.runs["fat"].plot(path=tmp_path / "fat.png")
    assert isinstance(fig, Figure) and (tmp_path / "fat.png").stat().st_size > 20_000
    assert fig.axes[0].get_ylabel() == "tracking error e = x_ref - x [µm]"  # the error panel first


def test_two_axis_figures_are_made_and_saved(circle, tmp_path):
    folder = circle.write(tmp_path, plots=True)
    for name in [*circle.runs, "comparison"]:
        assert (folder / f"{name}.png").stat().st_size > 20_000, name
    assert not (folder / "learning.png").exists()
    assert isinstance(circle.plot(), Figure)
    with pytest.raises(ValueError, match="two-axis run: its figure needs the path; expected ScenarioResult.plot"):
        circle.runs["fat"].plot()


# --- one colour per controller ------------------------------------------------------------------------------
def test_one_colour_per_label_in_every_figure(sine, circle, figs):
    """Per-controller, comparison (also with the controllers in another order), learning and X-Y figures."""
    reordered = type(sine.runs)({k: sine.runs[k] for k in reversed(list(sine.runs))})
    figures = [*figs.values(), type(sine)(sine.scenario, reordered).plot(),
               plot_learning({k: r.metrics["moves"] for k, r in reordered.items()}, "learning")]
    figures += [r.plot() for k, r in sine.runs.items() if k != "fat"]
    figures += [plot_xy({k: r}, circle.scenario.make_reference(), k) for k, r in circle.runs.items() if k == "fat"]
    seen = {}
    for label in ["pid-lugre", "pid-karnopp", "fat"]:
        colours = set()
        for fig in figures:
            colours |= _colours(fig, label)
        assert colours == {controller_color(label)}, label
        seen[label] = colours.pop()
    assert len(set(seen.values())) == len(seen)  # and the labels' colours differ


def test_a_label_outside_the_fixed_map_gets_the_same_colour_in_every_process():
    code = "from pztsim.plots import controller_color as c; print(c('my-law'), c('p'), c('fat'))"
    outs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2", "3")}
    assert len(outs) == 1
    my, p, fat = outs.pop().split()
    assert fat == "#ff7f0e" and re.fullmatch(r"#[0-9a-f]{6}", my) and my != fat


# --- ticks, units, legends ----------------------------------------------------------------------------------
def test_learning_figure_ticks_at_whole_moves_with_move_1_apart(sine, figs):
    assert max(len(r.metrics["moves"]) for r in sine.runs.values()) == 3
    fig = _drawn(figs["learning"])
    bottom = fig.axes[1]
    ticks = bottom.get_xticks()
    lo, hi = bottom.get_xlim()
    shown = [v for v in ticks if lo <= v <= hi]
    assert shown == [1.0, 2.0, 3.0]
    assert [t.get_text() for t in bottom.get_xticklabels() if t.get_text()] == ["1", "2", "3"]
    bars = [p for p in fig.axes[0].patches if p.get_gid() == "fat"]
    first = [b for b in bars if b.get_x() < 1.5]
    assert len(first) == 1 and first[0].get_hatch() and to_hex(first[0].get_facecolor()) == "#ffffff"
    assert all(not b.get_hatch() for b in bars if b.get_x() > 1.5)


def test_move_numbers_on_top_of_the_run_figures_are_whole(figs):
    for name in ("comparison", "fat"):
        top = _drawn(figs[name]).axes[0].child_axes[0]
        assert [t.get_text() for t in top.get_xticklabels()] == ["1", "2", "3"]
        assert top.get_xlabel() == "move number"


def test_error_axes_are_in_micrometres_and_no_figure_says_um(figs):
    for fig in figs.values():
        assert not [t for t in _texts(fig) if re.search(r"\bum\b", t)]
    for name in ("comparison", "fat", "learning"):  # one axis: the error panel first
        assert "[µm]" in figs[name].axes[0].get_ylabel()
    assert _ax(figs["xy"], "contour error").get_ylabel() == "contour error [µm]"


def _overlap(a, b):
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return w > 0.5 and h > 0.5  # pixels


def _assert_legends_outside(fig):
    _drawn(fig)
    r = fig.canvas.get_renderer()
    legends = [a.get_legend() for a in fig.axes if a.get_legend() is not None] + list(fig.legends)
    assert legends
    for leg in legends:
        box = leg.get_window_extent(r)
        for ax in fig.axes:
            if ax.axison:
                assert not _overlap(box, ax.get_window_extent(r)), (ax.get_ylabel(), leg.get_texts()[0].get_text())


def test_legends_are_outside_every_data_area(figs, square):
    x_repeat = _run("x_repeat_5mm_friction_high", 5.0)
    for fig in (*figs.values(), square.plot(), x_repeat.plot()):
        _assert_legends_outside(fig)


def test_headline_metrics_are_written_on_the_figure(sine, figs):
    m = sine.runs["fat"].metrics
    texts = "\n".join(_texts(figs["fat"]))
    assert f"max |e| {m['max_abs_error_m'] / UM:.2f} µm" in texts
    assert f"move 1 {m['moves'][0]['max_abs_error_m'] / UM:.2f}" in texts
    assert f"moves 2+ {max(x['max_abs_error_m'] for x in m['moves'][1:]) / UM:.2f} µm" in texts
    assert f"reversal peak {m['reversal_peak_m'] / UM:.2f} µm" in texts
    assert f"steady-state e {m['steady_state_error_m'] / UM:.2f} µm" in texts
    assert f"TV(u) {m['control_tv_V_per_s']:.2f} V/s" in texts


# --- X-Y: the contour error against the position along the path ---------------------------------------------
def _position_axes(fig):
    return next(a for a in fig.axes if a.get_xlabel().startswith("position along"))


def test_circle_contour_error_is_drawn_against_the_angle_turned(circle, figs):
    r = circle.runs["fat"]
    ax = _position_axes(figs["xy"])
    assert ax.get_xlabel().endswith("[°]")
    x, y = r.trace.column("x"), r.trace.column("y")
    angle = np.degrees(np.unwrap(np.arctan2(y, x)))  # centre (0, 0), start angle 0
    dots, envelope = [a for a in ax.get_lines() if a.get_gid() == "fat"]
    np.testing.assert_allclose(dots.get_xdata(), angle, atol=1e-9)
    np.testing.assert_allclose(dots.get_ydata(), r.trace.column("contour_error") / UM, atol=1e-12)
    assert dots.get_linestyle() == "None"  # samples as dots, not a line joining quantization steps
    assert (envelope.get_ydata() >= dots.get_ydata() - 1e-12).all()  # the line is their upper envelope
    assert angle.max() > 180.0


def test_polyline_contour_error_is_drawn_against_the_arc_length(square):
    r = square.runs["fat"]
    fig = square.plot()
    ax = _position_axes(fig)
    assert ax.get_xlabel().endswith("[mm]")
    dots = next(a for a in ax.get_lines() if a.get_gid() == "fat")
    s = np.asarray(dots.get_xdata())
    t, x, y = (r.trace.column(c) for c in ("time", "x", "y"))
    side1 = (t > 0.6) & (t < 1.4)  # along x from (0, 0) to (5 mm, 0): the arc length is x
    side2 = (t > 2.05) & (t < 2.2)  # up from (5 mm, 0): the arc length is 5 mm + y
    assert side1.any() and side2.any()
    np.testing.assert_allclose(s[side1], np.clip(x[side1], 0.0, 5e-3) / MM, atol=1e-9)
    np.testing.assert_allclose(s[side2], (5e-3 + np.clip(y[side2], 0.0, 5e-3)) / MM, atol=1e-9)


def test_path_position_of_a_closed_polyline_follows_the_commanded_side():
    """The square's first and last point coincide: at the start the position is 0, at the end 20 mm."""
    scn = pztsim.load_scenario(SCN / "xy_square_5mm_5mms.toml")
    path = scn.make_reference()
    t = np.array([0.1, path.duration - 0.1])
    pos = path_position(path, t, np.array([1e-7, 1e-7]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(pos, [1e-7, 20e-3], atol=1e-9)


def test_path_view_does_not_magnify_a_one_count_flicker_into_a_comb():
    """A measured point that flickers by one encoder count (0.1 µm) across a circle of radius 1 mm: the drawn
    deviation is the mean over 50 ms, so the drawn path stays within a fraction of the flicker times the
    magnification of the path."""
    from types import SimpleNamespace

    from pztctl.path import CirclePath
    from pztsim.metrics import axis_metrics, contour_error, contour_metrics, run_metrics
    from pztsim.trace import Trace

    path = CirclePath((0.0, 0.0), 1e-3, 1, frequency=0.5, dwell=0.5)
    t = np.arange(0.0, path.duration, 0.0025)
    ref = np.array([path(tk) for tk in t])
    flick = np.where(np.arange(len(t)) % 2 == 0, 0.1e-6, 0.0)  # every other sample one count outward
    c, s = np.cos(np.arctan2(ref[:, 3], ref[:, 0])), np.sin(np.arctan2(ref[:, 3], ref[:, 0]))
    x, y = ref[:, 0] + flick * c, ref[:, 3] + flick * s
    cols = ["time", "x_ref", "x_v_ref", "x", "x_u", "y_ref", "y_v_ref", "y", "y_u"]
    tr = Trace(cols)
    tr.append(np.column_stack([t, ref[:, 0], ref[:, 1], x, 0 * t, ref[:, 3], ref[:, 4], y, 0 * t]))
    e = contour_error(path, x, y)
    tr.add_column("contour_error", e)
    axes = {"x": (ref[:, 0], ref[:, 1], x, 0 * t), "y": (ref[:, 3], ref[:, 4], y, 0 * t)}
    per = {a: axis_metrics(t, xr, vr, xm, u, np.ones_like(t, dtype=bool), [], xm, path)
           for a, (xr, vr, xm, u) in axes.items()}
    m = run_metrics(per, contour_metrics(t, axes, e, path), 0, 0.0)
    fig = plot_xy({"fat": SimpleNamespace(trace=tr, metrics=m)}, path, "flicker")
    ax = next(a for a in fig.axes if a.get_xlabel() == "x [mm]")
    scale = float(re.search(r"×(\d+)", ax.get_title()).group(1))
    line = next(a for a in ax.get_lines() if a.get_gid() == "fat")
    r = np.hypot(line.get_xdata(), line.get_ydata()) * MM - 1e-3
    assert scale >= 100.0
    assert np.ptp(r[20:-20]) < 0.2 * 0.1e-6 * scale  # a comb would span one count x scale


# --- the sweep figure ---------------------------------------------------------------------------------------
def test_sweep_figure_has_real_units_legends_and_the_controllers_colours():
    from pztsim.sweep import SweepResult, load_spec, relative_bases

    spec = load_spec(SCN / "sweeps" / "x_cubic_5mms_plants.toml")
    bases = relative_bases(spec, None)  # plant keys only: no FMU needed
    rng = np.random.default_rng(0)
    rows = []
    for i in range(12):
        values = spec.values(i, bases)
        for label in ("fat", "pid-karnopp"):
            rows.append({"sample": i, "label": label, **values, "max_abs_error_m": float(rng.uniform(5e-6, 4e-5)),
                         "status": "ok"})
    fig = _drawn(sweep_figure(SweepResult(spec, rows, {})))
    xlabels = [a.get_xlabel() for a in fig.axes if a.axison]
    assert xlabels[0] == "max |e| [µm]"
    assert not [t for t in _texts(fig) if "(SI)" in t or re.search(r"\bum\b", t)]
    units = {lb.split("\n")[0] for lb in xlabels[1:]}
    assert units == {"plant.Fc_pos [N]", "plant.Fs_pos [N]", "plant.Fc_neg [N]", "plant.Fs_neg [N]",
                     "plant.sigma2_pos [N·s/m]", "plant.sigma2_neg [N·s/m]", "plant.M [kg]",
                     "plant.offset_drift_rate [1/s]"}
    for ax in [a for a in fig.axes if a.axison][1:]:
        leg = ax.get_legend()
        assert leg is not None and [t.get_text() for t in leg.get_texts()][:2] == ["pid-karnopp", "fat"]
    for label in ("fat", "pid-karnopp"):
        assert _colours(fig, label) == {controller_color(label)}
    _assert_legends_outside(fig)


def test_units_of_reference_and_controller_keys(tmp_path):
    from pztsim.sweep import load_spec

    spec_file = tmp_path / "s.toml"
    spec_file.write_text(f'scenario = "{(SCN / "x_cubic_5mms.toml").as_posix()}"\nsamples = 2\nseed = 1\n'
                         '[[vary]]\nkey = "trajectory.speed"\nuniform = [0.002, 0.008]\n'
                         '[[vary]]\nkey = "controller.fat.Q11"\nuniform = [0.5, 1.5]\nrelative = true\n'
                         '[[vary]]\nkey = "controller.pid-karnopp.Kp"\nuniform = [0.5, 1.5]\nrelative = true\n')
    spec = load_spec(spec_file)
    assert key_unit(spec, "trajectory.speed")[1] == "m/s"
    assert key_unit(spec, "controller.fat.Q11")[1] == "V.kg/(m.s3)"
    assert key_unit(spec, "controller.pid-karnopp.Kp")[1] == "V/m"
    assert display_unit("m/s", [0.002, 0.008]) == (1e3, "mm/s")
    assert display_unit("m", [0.001, 0.005]) == (1e3, "mm")
    assert display_unit("m", [2e-6, 5e-6]) == (1e6, "µm")
    assert display_unit("V.kg/(m.s3)", [1.0]) == (1.0, "V·kg/(m·s³)")
