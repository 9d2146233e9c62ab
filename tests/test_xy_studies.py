"""Studies of the X-Y table (issue 30): sweep and suite keys that reach either axis, the committed X-Y sweep
spec and suite cases with a per-axis mismatch, and a small sweep of the circle through the FMUs."""

import json
from pathlib import Path

import pytest

import pztsim
from pztsim.errors import ScenarioError
from pztsim.scenario import bundled_scenarios
from pztsim.score import load_suite
from pztsim.sweep import load_spec, relative_bases, sample_scenarios, sweep

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml"
XY_SPEC = ROOT / "scenarios" / "sweeps" / "xy_circle_1mm_0p5hz_plants.toml"


def _spec(tmp_path, vary: str, scenario=CIRCLE, samples=4) -> Path:
    """A spec of ``vary`` on ``scenario``; ``samples`` None for a grid (values = [...] only)."""
    p = tmp_path / "xy.toml"
    count = f"samples = {samples}\n" if samples else ""
    p.write_text(f'name = "xy4"\nscenario = "{scenario.as_posix()}"\n{count}seed = 3\n{vary}')
    return p


FOUR = """
[[vary]]
key = "axes.x.plant.Fc_pos"
uniform = [0.8, 1.2]
relative = true
[[vary]]
key = "axes.y.plant.M"
uniform = [0.7, 1.3]
relative = true
"""


def test_sweep_keys_reach_either_axis(tmp_path):
    """axes.x.plant.Fc_pos changes x's plant only, axes.y.plant.M y's only, by a drawn factor of the
    scenario's own value; axes.y.controllers.fat.Qf_inv y's fat only."""
    vary = FOUR + '[[vary]]\nkey = "axes.y.controllers.fat.Qf_inv"\nvalues = [5.0, 20.0]\n'
    spec = load_spec(_spec(tmp_path, vary, samples=None))
    assert spec.samples == 2
    base = spec.scenario
    bases = {v.key: base.axes[v.axis].plant[v.param] for v in spec.vary if v.relative}  # (no FMU at hand)
    for values, scn in sample_scenarios(spec, bases, None):
        x, y = scn.axes["x"].plant, scn.axes["y"].plant
        assert x["Fc_pos"] == values["axes.x.plant.Fc_pos"] != base.axes["x"].plant["Fc_pos"]
        assert y["M"] == values["axes.y.plant.M"] != base.axes["y"].plant["M"]
        assert 0.8 <= x["Fc_pos"] / base.axes["x"].plant["Fc_pos"] <= 1.2  # relative: a factor of the scenario's
        assert y["Fc_pos"] == base.axes["y"].plant["Fc_pos"] and x["M"] == base.axes["x"].plant["M"]
        fat = scn.controller("fat").parameters
        assert fat["y"]["Qf_inv"] == values["axes.y.controllers.fat.Qf_inv"]
        assert fat["x"].get("Qf_inv") == base.controller("fat").parameters["x"].get("Qf_inv")


@pytest.mark.parametrize("key, expected", [
    ("plant.Fc_pos", r"axes.x.plant.Fc_pos or axes.y.plant.Fc_pos \(a two-axis scenario has a plant per axis\)"),
    ("axes.z.plant.M", r"axes.<an axis of the scenario: x, y>"),
    ("axes.x.plant.nonsense", r"a PZTStage parameter"),
    ("axes.x.controllers.nobody.Qf_inv", r"controller.<label>.<param> with a label of the scenario"),
    ("trajectory.speed", r"path.<key>"),
])
def test_bad_xy_sweep_keys_are_refused_by_name(tmp_path, key, expected):
    with pytest.raises(ScenarioError, match=rf"xy.toml: \[\[vary\]\] #1 key: expected .*{expected}"):
        load_spec(_spec(tmp_path, f'[[vary]]\nkey = "{key}"\nuniform = [0.9, 1.1]\nrelative = true\n'))


def test_a_one_axis_scenario_takes_its_own_axis_key(tmp_path):
    """axes.x.plant.M on the x run is plant.M (one rule for one axis or two); axes.y on it is refused."""
    x5 = ROOT / "scenarios" / "x_cubic_5mms.toml"
    spec = load_spec(_spec(tmp_path, '[[vary]]\nkey = "axes.x.plant.M"\nvalues = [0.2]\n', x5, samples=None))
    assert [s.plant["M"] for _, s in sample_scenarios(spec, {}, None)] == [0.2]
    with pytest.raises(ScenarioError, match=r"axes.<an axis of the scenario: x>"):
        load_spec(_spec(tmp_path, '[[vary]]\nkey = "axes.y.plant.M"\nvalues = [0.2]\n', x5, samples=None))


def test_the_committed_xy_sweep_spec_is_valid():
    spec = load_spec(XY_SPEC)
    assert spec.scenario.two_axes and spec.samples >= 4
    assert {k.split(".")[1] for k in spec.keys} == {"x", "y"}  # it varies both axes
    scns = sample_scenarios(spec, relative_bases(spec, None), None)
    x0, y0 = (spec.scenario.axes[a].plant["Fc_pos"] for a in "xy")
    factors = [(s.axes["x"].plant["Fc_pos"] / x0, s.axes["y"].plant["Fc_pos"] / y0) for _, s in scns]
    assert any(abs(fx - fy) > 0.05 for fx, fy in factors)  # the axes are mismatched independently


def test_xy_suite_cases_mismatch_each_axis_on_its_own():
    suite = load_suite()
    cases = {c.name: c for c in suite.cases}
    case = cases["xy_circle_1mm_0p5hz_friction_x+10%_y-10%"]
    base = pztsim.load_scenario(CIRCLE)
    for axis, factor in (("x", 1.10), ("y", 0.90)):
        for k in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg"):
            assert case.scenario.axes[axis].plant[k] == pytest.approx(factor * base.axes[axis].plant[k])
    assert case.kind == "contour"


def test_a_bad_per_axis_friction_is_refused(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(f'controllers = ["fat"]\n[[case]]\nname = "c"\nscenario = "{CIRCLE.as_posix()}"\nkind = "contour"\n'
                 'friction = { z = 1.1 }\n')
    with pytest.raises(ScenarioError, match=r"\[\[case\]\] c friction: expected a factor, or \{axis: factor\}"):
        load_suite(p)


def test_contour_cases_are_scored(tmp_path):
    """The contour target counts the X-Y cases on their contour error (the plain back end)."""
    p = tmp_path / "s.toml"
    p.write_text(f'controllers = ["fat", "fat-frozen"]\nadaptive = "fat"\nablation = "fat-frozen"\n[[case]]\n'
                 f'name = "c"\nscenario = "{CIRCLE.as_posix()}"\nkind = "contour"\nfriction = {{ x = 1.1, y = 0.9 }}\n')
    card = pztsim.score(p, backend="plain")
    target = next(t for t in card.targets if t.name.startswith("contour:"))
    fat, frozen = (card.rows["c"][k]["max_contour_error_m"] for k in ("fat", "fat-frozen"))
    assert target.count == "1 of 1" and target.met == (fat <= 1.1 * frozen)
    assert "(contour)" in card.markdown(compact=True)


@pytest.mark.fmu
def test_a_four_sample_sweep_of_the_circle_varies_each_axis(tmp_path, project_fmus):
    """Issue 30's target: 4 samples varying axes.x.plant.Fc_pos and axes.y.plant.M of the X-Y circle run
    (one local worker, the FMUs), and samples.csv has the contour error of every run."""
    res = sweep(_spec(tmp_path, FOUR), out=tmp_path / "out", workers=1, fmu_dir=project_fmus, build=False,
                plots=False)
    assert res.failed == 0 and len(res.rows) == 4 * len(pztsim.load_scenario(CIRCLE).controllers)  # every row
    assert all(r["status"] == "ok" and r["max_contour_error_m"] > 0 for r in res.rows)
    summary = json.loads((tmp_path / "out" / "xy4" / "summary.json").read_text())
    assert summary["samples"] == 4 and summary["controllers"]["fat"]["max_contour_error_m"]["max"] > 0


def test_a_users_suite_and_sweep_name_a_bundled_scenario(tmp_path):
    """From an installed package a user's own suite or sweep file, in any folder, names a bundled scenario
    as `pztsim run` does ("xy_circle_1mm_0p5hz"); a name that is neither a file nor bundled is refused."""
    s = tmp_path / "s.toml"
    s.write_text('controllers = ["fat"]\n[[case]]\nname = "c"\nscenario = "xy_circle_1mm_0p5hz"\nkind = "contour"\n')
    assert load_suite(s).cases[0].scenario.path == bundled_scenarios()["xy_circle_1mm_0p5hz"]
    w = tmp_path / "w.toml"
    w.write_text('name = "w"\nscenario = "xy_circle_1mm_0p5hz"\nsamples = 2\nseed = 1\n' + FOUR)
    assert load_spec(w).scenario.two_axes
    s.write_text('controllers = ["fat"]\n[[case]]\nname = "c"\nscenario = "no_such_scenario"\n')
    with pytest.raises(ScenarioError, match=r"\[\[case\]\] c scenario: expected .* or the name of a bundled"):
        load_suite(s)
    w.write_text('name = "w"\nscenario = "no_such_scenario"\nsamples = 2\nseed = 1\n' + FOUR)
    with pytest.raises(ScenarioError, match=r"scenario: expected .* or the name of a bundled"):
        load_spec(w)


def test_the_sweep_table_prints_the_contour_error_on_two_axes_only():
    """The X-Y sweep's point is the contour error under per-axis spread: its printed table has the row; a
    one-axis sweep (the metric None) has none."""
    from pztsim.sweep.tables import format_table

    stats = {"p5": 1e-6, "p50": 2e-6, "p95": 3e-6, "max": 4e-6}
    summary = {"sweep": "s", "scenario": "c", "samples": 2, "failed": 0,
               "controllers": {"fat": {"max_abs_error_m": stats, "max_contour_error_m": stats},
                               "pid": {"max_abs_error_m": stats, "max_contour_error_m": None}}}
    rows = [line for line in format_table(summary).splitlines() if "max contour e [µm]" in line]
    assert len(rows) == 1 and rows[0].startswith("fat ") and rows[0].split()[-1] == "4.00"
