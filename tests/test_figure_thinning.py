"""Figures at the speed of the data (pztsim/plots/style.py): lines thinned to the figure's pixel columns with
every extreme kept, each error panel spanning every trace it draws (an outlier law in a panel of its own),
controller colours distinct for any number of rows.  Plain back end, no FMUs."""

from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

import pztsim
from pztsim.plots import CONTROLLER_COLORS, controller_color, controller_colors, plot_run
from pztsim.plots.axis import OUTLIER_RATIO, outliers
from pztsim.plots.style import COLUMNS, color_distance, thin
from pztsim.units import UM

SCN = Path(__file__).resolve().parents[1] / "scenarios"


def test_thin_keeps_every_slice_s_extremes_in_time_order():
    rng = np.random.default_rng(3)
    n = 100_003
    t = np.arange(n) * 2.5e-3
    y = rng.standard_normal(n)
    y[[5, 777, 50_001, n - 1]] = [40.0, -55.0, 61.0, -70.0]  # single-sample peaks, one in the short last slice
    z = np.cumsum(rng.standard_normal(n))
    tt, yy, zz = thin(t, y, z)
    assert len(tt) <= 2 + 4 * 2 * (COLUMNS + 1) and len(tt) < n / 10
    assert np.all(np.diff(tt) > 0) and tt[0] == t[0] and tt[-1] == t[-1]
    for full, kept in ((y, yy), (z, zz)):
        assert kept.max() == full.max() and kept.min() == full.min()
        # per slice of the thinning, the slice's own extremes survive (no peak lost at any pixel column)
        k = -(-n // COLUMNS)
        edges = np.arange(0, n, k)
        at = np.searchsorted(t, tt)
        assert np.array_equal(full[at], kept)
        for lo in edges[::97]:
            sl = slice(lo, min(lo + k, n))
            inside = (at >= sl.start) & (at < sl.stop)
            assert kept[inside].max() == full[sl].max() and kept[inside].min() == full[sl].min()


def test_a_short_series_is_drawn_as_it_is():
    t = np.arange(4 * COLUMNS) * 1.0
    y = np.sin(t)
    tt, yy = thin(t, y)
    assert tt is not None and np.array_equal(tt, t) and np.array_equal(yy, y)


@pytest.fixture(scope="module")
def long_sine():
    """A sine run long enough to be thinned (12,001 samples)."""
    scn = pztsim.load_scenario(SCN / "x_sine_1mm_0p5hz.toml").only("pid-karnopp", "fat")
    return pztsim.run(scn.with_overrides(run={"stop": 30.0}), backend="plain")


def test_the_drawn_extremes_equal_the_data_s(long_sine):
    """Every controller line of the run and comparison figures: fewer points than samples, the same extremes."""
    figures = [long_sine.plot(), *(plot_run(r, k) for k, r in long_sine.runs.items())]
    checked = 0
    for label, r in long_sine.runs.items():
        tr = r.trace
        data = {"e": (tr.column("x_ref") - tr.column("x")) / UM, "u": tr.column("x_u")}  # axis x: x_u
        for fig in figures:
            for line in fig.findobj(lambda a: a.get_gid() == label and hasattr(a, "get_ydata")):
                y = np.asarray(line.get_ydata())
                # thinned: at most the first, last, smallest and largest sample of each of the 1500 slices per
                # series thinned together (u with u_plant: 6 per slice of 9 samples; the count itself is checked on
                # synthetic series above)
                assert len(y) <= 6 * -(-len(tr.column("time")) // 9) < len(tr.column("time"))
                which = "e" if line.axes.get_ylabel().startswith(("tracking error", "e [")) else \
                    "u" if "command" in line.axes.get_ylabel() else None
                if which is None:
                    continue
                assert y.max() == data[which].max() and y.min() == data[which].min(), (label, which)
                checked += 1
    assert checked >= 2 * len(long_sine.runs) + 2  # e and u in the comparison, e and u in each run's figure


@pytest.fixture(scope="module")
def cubic():
    scn = pztsim.load_scenario(SCN / "x_cubic_5mms.toml")
    return pztsim.run(scn.with_overrides(run={"stop": 2.0}), backend="plain")


def test_an_outlier_law_gets_its_own_error_panel_and_each_panel_spans_its_traces(cubic):
    peaks = {k: r.metrics["max_abs_error_m"] for k, r in cubic.runs.items()}
    apart = outliers(peaks)
    median = sorted(peaks.values())[(len(peaks) - 1) // 2]
    assert apart == [k for k, v in peaks.items() if v > OUTLIER_RATIO * median]
    assert apart == ["pid-paper"]  # its oscillation (docs/controllers.md) is >3x the median of the others
    fig = cubic.plot()
    panels = [a for a in fig.axes if a.get_ylabel().startswith(("tracking error", "e ["))]
    assert len(panels) == 2
    drawn = {a: {ln.get_gid() for ln in a.get_lines() if ln.get_gid()} for a in panels}
    assert drawn[panels[0]] == set(peaks) - {"pid-paper"} and drawn[panels[1]] == {"pid-paper"}
    for a in panels:
        lo, hi = a.get_ylim()
        for ln in a.get_lines():
            if ln.get_gid():
                y = np.asarray(ln.get_ydata())
                assert lo <= y.min() and y.max() <= hi, ln.get_gid()
    assert outliers({"a": 1.0, "b": 1.1, "c": 2.9}) == [] and outliers({"a": 0.0, "b": 0.0}) == []


def test_colours_stay_distinct_for_any_number_of_rows():
    project = list(CONTROLLER_COLORS)
    users = [f"my-law-{i}" for i in range(30)] + ["pid-mine", "template"]  # none of them a project label
    for n in (1, 3, 6, 12, len(users)):
        colours = controller_colors(project + users[:n])
        assert all(colours[k] == CONTROLLER_COLORS[k] for k in project)
        values = list(colours.values())
        assert len(set(values)) == len(values)
        worst = min(color_distance(a, b) for a, b in combinations(values, 2))
        assert worst >= (27.0 if n <= 5 else 20.0), (n, worst)
    # a user's row alone keeps its own colour, far from every project colour (fat-frozen's brown among them)
    for label in users:
        assert controller_colors([label])[label] == controller_color(label)
        assert min(color_distance(controller_color(label), c) for c in CONTROLLER_COLORS.values()) >= 27.0
    assert controller_colors(["x", "x", "fat"]) == {"x": controller_color("x"), "fat": CONTROLLER_COLORS["fat"]}
