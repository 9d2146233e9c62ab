"""Every committed scenario runs end to end through `pztsim run`, and the paper's claims hold.

The paper's numbers (real hardware) are upper bounds here; the simulated rig should do at least as well.
"""

import json
import math
import tomllib

import numpy as np
import pytest

from conftest import FAT_FEEDBACK, SCENARIOS
from pztsim.cli import main

pytestmark = [pytest.mark.fmu, pytest.mark.scenario]
UM = 1e-6
# every paper run compares the tuned PID (the baseline), the fair PID, the FAT and its ablation, and keeps the
# paper's published laws
_ROWS = {"pid-tuned", "pid-karnopp", "fat", "fat-frozen", "pid-paper", "fat-paper"}
PAPER_RUNS = {
    "x_cubic_2mms": _ROWS,
    "x_cubic_5mms": _ROWS,
    "y_cubic_5mms": _ROWS,
    "x_sine_1mm_0p5hz": _ROWS | {"pid-lugre"},
    "y_sine_1mm_0p5hz": _ROWS | {"pid-lugre"},
}


@pytest.fixture(scope="session")
def scenario_results(tmp_path_factory, project_fmus):
    """Run every committed scenario once per session; {stem: summary dict}."""
    out = tmp_path_factory.mktemp("scenario_results")
    code = main(["run", *map(str, SCENARIOS), "--out", str(out), "--fmu-dir", str(project_fmus), "--no-progress",
                 "--no-plots"])
    assert code == 0
    return {p.stem: json.loads((out / tomllib.loads(p.read_text()).get("name", p.stem) / "summary.json").read_text())
            for p in SCENARIOS}


def test_the_paper_runs_are_committed():
    assert {p.stem for p in SCENARIOS} >= set(PAPER_RUNS)
    for p in SCENARIOS:
        doc = tomllib.loads(p.read_text())
        if p.stem in PAPER_RUNS:
            assert doc.get("name", p.stem) == p.stem
            assert {c["label"] for c in doc["controller"]} == PAPER_RUNS[p.stem]


KNOWN_MISS = {}  # committed scenarios whose claims are not met yet: stem -> reason (strict xfail)


def _known(stems):
    return [pytest.param(s, marks=pytest.mark.xfail(strict=True, reason=KNOWN_MISS[s.stem if hasattr(s, "stem") else s]))
            if (s.stem if hasattr(s, "stem") else s) in KNOWN_MISS else s for s in stems]


@pytest.mark.parametrize("path", _known(SCENARIOS), ids=[p.stem for p in SCENARIOS])
def test_scenario_runs_and_fat_settles(path, scenario_results):
    runs = scenario_results[path.stem]["runs"]
    doc = tomllib.loads(path.read_text())
    assert set(runs) == {c["label"] for c in doc["controller"]}
    if "fat" in runs:
        # on the true position where the encoder is noisy (its reading jitters by a count or two at rest)
        noisy = any(a.get("plant", {}).get("encoder_noise", 0) for a in [doc, *doc.get("axes", {}).values()])
        fat = runs["fat"]
        steady = fat["steady_state_true_error_m"] if noisy else fat["steady_state_error_m"]  # the worse axis's
        assert steady == max(ax["steady_state_true_error_m" if noisy else "steady_state_error_m"]
                             for ax in fat["axes"].values())
        assert steady <= 0.3 * UM


# --- the paper's claims, with the paper's laws (the rows pid-paper and fat-paper: eqs 7-8 and Table 1) --------
@pytest.mark.parametrize("stem", [s for s in PAPER_RUNS if "cubic" in s])
def test_the_papers_fat_beats_the_papers_pid_on_the_cubic_moves(stem, scenario_results):
    runs = scenario_results[stem]["runs"]
    assert runs["fat-paper"]["max_moving_error_m"] < runs["pid-paper"]["max_moving_error_m"]
    assert runs["fat-paper"]["steady_state_error_m"] <= 0.3 * UM


@pytest.mark.parametrize("stem", ["x_cubic_2mms", "x_cubic_5mms"])
def test_the_papers_fat_meets_the_papers_x_claims(stem, scenario_results):
    """Section 5 on x: mid-move lag under 10 um, under 20 um while it learns (move 1), at rest within 0.3 um."""
    fat = scenario_results[stem]["runs"]["fat-paper"]
    assert fat["max_moving_error_m"] <= 10 * UM
    assert fat["first_move_max_error_m"] <= 20 * UM
    assert fat["steady_state_error_m"] <= 0.3 * UM


def test_x_sine_karnopp_reduces_reversal_peaks_and_the_papers_fat_is_best(scenario_results):
    """Fig. 9's claims: the Karnopp modification takes the LuGre PID's peaks at the reversals down, and
    Table 1's FAT tracks the sine better than either of the paper's PIDs."""
    runs = scenario_results["x_sine_1mm_0p5hz"]["runs"]
    assert runs["pid-karnopp"]["reversal_peak_m"] < runs["pid-lugre"]["reversal_peak_m"]
    assert runs["pid-paper"]["reversal_peak_m"] < runs["pid-lugre"]["reversal_peak_m"]
    assert runs["fat-paper"]["max_abs_error_m"] < min(runs["pid-lugre"]["max_abs_error_m"],
                                                      runs["pid-paper"]["max_abs_error_m"])


def test_y_sine_fat_within_35um(scenario_results):
    for label in ("fat", "fat-paper"):
        assert scenario_results["y_sine_1mm_0p5hz"]["runs"][label]["max_abs_error_m"] <= 35 * UM, label


# --- the fair comparison: what the learning adds over the same FAT with adaptation off ----------------------
NOMINAL = [p for p in SCENARIOS if "friction" not in p.stem and "repeat" not in p.stem]

def _peak(metrics):
    return metrics["max_contour_error_m"] if metrics["max_contour_error_m"] is not None else metrics["max_moving_error_m"]


@pytest.mark.parametrize("path", _known(NOMINAL), ids=[p.stem for p in NOMINAL])
def test_on_nominal_runs_learning_costs_at_most_half_a_micron(path, scenario_results):
    """Issue #22's nominal target: with the identified model right, adaptation has little to learn and must not
    hurt: fat <= fat-frozen + 0.5 um over the whole run (contour error on the X-Y files).  A single-axis sine's
    peak is a reversal's threshold event (docs/controllers.md section 5, "The nominal y sine", and 4.14): over
    frequency scales of 0.998-1.003 either law's max |e| spreads 1.4-3.7 x, so one run is one draw of it; there
    the medians over five scales are compared (x: 1.47 against 1.50 um over eight scales, the committed draw
    2.01 against 1.48)."""
    runs = scenario_results[path.stem]["runs"]
    doc = tomllib.loads(path.read_text())
    if doc.get("trajectory", {}).get("kind") != "sine":
        assert _peak(runs["fat"]) <= _peak(runs["fat-frozen"]) + 0.5 * UM
        return
    import statistics

    import pztsim

    scn = pztsim.load_scenario(path).only("fat", "fat-frozen")
    f = doc["trajectory"]["frequency"]
    peaks = {"fat": [], "fat-frozen": []}
    for k in (0.998, 0.999, 1.0, 1.001, 1.002):
        r = pztsim.run(scn.with_overrides(trajectory={"frequency": f * k}), backend="plain").runs
        for lb in peaks:
            peaks[lb].append(_peak(r[lb].metrics))
    fat, frozen = (statistics.median(peaks[lb]) for lb in ("fat", "fat-frozen"))
    assert fat <= frozen + 0.5 * UM, peaks


def _docs():
    return {p.stem: tomllib.loads(p.read_text()) for p in SCENARIOS if p.stem in PAPER_RUNS}


def test_fat_parameters_are_the_same_on_each_axis():
    by_axis = {}
    for stem, doc in _docs().items():
        fat = next(c for c in doc["controller"] if c["label"] == "fat")
        by_axis.setdefault(doc["plant"].get("preset", "x"), []).append((stem, fat["fmu"], fat.get("parameters", {})))
    assert set(by_axis) == {"x", "y"}
    for axis, entries in by_axis.items():
        first = entries[0]
        for other in entries[1:]:
            assert other[1:] == first[1:], f"{axis} axis: {other[0]} re-tunes FAT relative to {first[0]}"


def test_plant_truth_differs_from_the_controllers_model_like_the_rig():
    from pztctl.observer import OBSERVER_PARAMS

    import pztsim

    for path in SCENARIOS:
        scn = pztsim.load_scenario(path)
        for axis in scn.axes.values():
            plant = axis.plant
            assert plant["offset_ripple"] > 0, path.stem  # the dead zone varies with position
            assert plant["Kfv"] > 0 and plant["v_max"] > 0, path.stem  # driver damping and droop on
            assert plant["encoder_resolution"] == pytest.approx(1e-7), path.stem
            for c in scn.controllers:
                model = {name: spec.default for name, spec in OBSERVER_PARAMS.items()} | c.parameters[axis.name]
                # the bristle dynamics are never the plant's (not identifiable from steady-state runs)
                for name in ("sigma0", "sigma1"):
                    assert model[name] != pytest.approx(plant[name], rel=0.05), (path.stem, c.label, name)
                # the identified model, never the plant's own numbers: sigma2 holds the driver's damping and
                # droop too; Fc and Fs come out of the identification close to the truth (within 1 % and 0.1 %)
                # but are not copied from it
                for name in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg"):
                    assert model[name] != pytest.approx(plant[name], rel=1e-9), (path.stem, c.label, name)
                for name in ("sigma2_pos", "sigma2_neg"):
                    assert model[name] != pytest.approx(plant[name], rel=0.1), (path.stem, c.label, name)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_controllers_use_the_identified_model_of_their_axis(path):
    """Every project controller of every scenario file (those added later too) gets its friction model from
    `pztsim identify data/identify/<preset>_axis.toml` (the committed data/identified/<preset>_axis.json)
    for every friction parameter its law's composition uses (the others are refused: f_max, eq (8)'s, with
    friction_model = 1): no scenario hands a controller the plant's truth or an FMU default, and a y axis
    gets the y model without a line in the file."""
    from pztctl.fat import FATLaw
    from pztctl.pid import PIDLaw
    from pztsim.identification import FRICTION_PARAMETERS
    from pztsim.models import F_MAX_MARGIN

    import pztsim

    scn = pztsim.load_scenario(path)
    checked = 0
    for axis in scn.axes.values():
        ident = json.loads((path.parents[1] / "data" / "identified" / f"{axis.preset}_axis.json").read_text())
        assert ident["source"]["preset"] == axis.preset
        expected = {}
        for d in ("pos", "neg"):
            p = ident[d]
            expected.update({f"Fc_{d}": p["alpha0"], f"Fs_{d}": p["alpha0"] + p["alpha1"], f"vs_{d}": p["vs"],
                             f"sigma2_{d}": p["sigma2"]})
        fs = max(expected["Fs_pos"], expected["Fs_neg"])
        # the observer's bristles: a presliding range Fs/sigma0 of 3.1 um at the larger Fs (2 digits), sigma1 =
        # sqrt(sigma0 m) with Table 1's m (3 digits): x's nominal 2.5e5 / 189, y's 6.5e5 / 304
        expected["sigma0"] = float(f"{fs / 3.1e-6:.2g}")
        expected["sigma1"] = float(f"{math.sqrt(expected['sigma0'] * 0.1425):.3g}")
        paper = {ct["label"] for ct in scn.raw["controller"] if ct.get("preset") == "paper"}
        for c in scn.controllers:
            if c.fmu not in ("PIDController", "FATController"):
                continue
            # eq (8)'s bound: F_MAX_MARGIN x the larger Fs; the paper's laws as written, 1.0 x
            expected["f_max"] = (1.0 if c.label in paper else F_MAX_MARGIN) * fs
            params = c.parameters[axis.name]
            law = {"PIDController": PIDLaw, "FATController": FATLaw}[c.fmu]
            unused = law.unused_parameters({**{n: p.default for n, p in law.PARAMS.items()}, **params})
            for name in FRICTION_PARAMETERS:
                if name in unused:
                    assert name not in params, (path.stem, c.label, name)
                    continue
                assert params[name] == pytest.approx(expected[name], rel=1e-5), (path.stem, c.label, name)
                checked += 1
    assert checked > 0


def test_a_y_file_without_model_lines_gets_the_y_model_and_a_file_can_name_another(tmp_path):
    """The y model by default (the x model gave a y plant's controllers 126 um, issue of the copies), and
    ``model = "..."`` names another identification (relative to the file or the project folder)."""
    import pztsim

    y = pztsim.load_scenario(ROOT_SCN / "y_cubic_5mms.toml")
    ident = json.loads((ROOT_SCN.parent / "data" / "identified" / "y_axis.json").read_text())
    assert y.controller("fat").parameters["y"]["Fc_pos"] == pytest.approx(ident["pos"]["alpha0"], rel=1e-5)
    text = (ROOT_SCN / "y_cubic_5mms.toml").read_text()
    other = tmp_path / "y_with_x_model.toml"
    other.write_text('model = "data/identified/x_axis.json"\n' + text)
    fat = pztsim.load_scenario(other).controller("fat").parameters["y"]
    assert fat["Fc_pos"] == pytest.approx(json.loads((ROOT_SCN.parent / "data" / "identified" / "x_axis.json")
                                                     .read_text())["pos"]["alpha0"], rel=1e-5)
    single = tmp_path / "single.toml"
    single.write_text('model = "data/identified/x_axis.json"\n' + text.replace("[controller.parameters]\nfriction_model = 2",
                                                                            "[controller.parameters]\nfriction_model = 2\nFc_pos = 0.65"))
    assert pztsim.load_scenario(single).controller("pid-karnopp").parameters["y"]["Fc_pos"] == 0.65  # one value wins
    bad = tmp_path / "bad.toml"
    bad.write_text('model = "nowhere.json"\n' + text)
    with pytest.raises(pztsim.ScenarioError, match=r"bad\.toml: model: expected the path of an identified\.json"):
        pztsim.load_scenario(bad)


# --- a FAT that learns when its model is wrong ----------------------------------------------------------
MISMATCH = ("x_cubic_5mms_friction_high", "x_cubic_5mms_friction_low", "x_sine_1mm_0p5hz_friction_low")


def _learns(fat, frozen):
    """Issue #28's targets for these 2-move runs.  Move 2 is the first move in the other direction: with a memory
    per direction (c_d = 1, docs/controllers.md 4.1) nothing of move 1 carries over, so it must be no worse than
    the ablation's (<= 1.1 x, issue #28: the transfer), not better (what issue #22's "<= 0.8 x" measured was the
    former c_d = 3 prior, which loses when the directions change apart).  Learning from repeats is held by
    test_fat_learns_from_move_to_move (12 moves) and experiments/learning (8-move runs, every family).  Over the
    whole run never above 1.1 x the ablation; at rest within 0.3 um."""
    assert fat["later_moves_max_error_m"] <= 1.1 * frozen["later_moves_max_error_m"]
    assert fat["max_moving_error_m"] <= 1.1 * frozen["max_moving_error_m"]
    assert fat["steady_state_error_m"] <= 0.3 * UM


@pytest.mark.parametrize("stem", MISMATCH)
def test_fat_learns_when_the_friction_model_is_15_percent_off(stem, scenario_results):
    runs = scenario_results[stem]["runs"]
    _learns(runs["fat"], runs["fat-frozen"])


def test_fat_learns_from_move_to_move(scenario_results):
    """12 moves with the friction 15 % above the model: the last three average at most half of move 1 (x)."""
    moves = scenario_results["x_repeat_5mm_friction_high"]["runs"]["fat"]["moves"]
    assert len(moves) == 12
    errors = [m["max_abs_error_m"] for m in moves]
    assert np.mean(errors[-3:]) <= 0.5 * errors[0]
    frozen = scenario_results["x_repeat_5mm_friction_high"]["runs"]["fat-frozen"]["moves"]
    assert np.mean(errors[-3:]) <= 0.5 * np.mean([m["max_abs_error_m"] for m in frozen[-3:]])


def _plain(path, *, plant=None, trajectory=None, fat=None):
    """{label: metrics} of a committed scenario with overrides, on the master's plain back end."""
    import pztsim

    scn = pztsim.load_scenario(path)
    over = {}
    if plant:
        over["plant"] = plant
    if trajectory:
        over["trajectory"] = trajectory
    if fat:
        over["controllers"] = {"fat": fat}
    return {k: r.metrics for k, r in pztsim.run(scn.with_overrides(**over) if over else scn,
                                                backend="plain").runs.items()}


def _scaled(path, factor):
    import pztsim

    p = pztsim.load_scenario(path).plant
    return {k: p[k] * factor for k in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg")}


ROOT_SCN = SCENARIOS[0].parent


@pytest.mark.parametrize("factor", [1.15, 0.85])
def test_at_2mms_fat_learns_a_15_percent_friction_error(factor):
    path = ROOT_SCN / "x_cubic_2mms.toml"
    runs = _plain(path, plant=_scaled(path, factor))
    _learns(runs["fat"], runs["fat-frozen"])


@pytest.mark.parametrize("factor", [1.05, 0.95])
def test_y_axis_fat_learns_a_5_percent_friction_error(factor):
    """y: the same targets against the ablation."""
    path = ROOT_SCN / "y_cubic_5mms.toml"
    runs = _plain(path, plant=_scaled(path, factor))
    _learns(runs["fat"], runs["fat-frozen"])


@pytest.mark.parametrize("case", ["viscous x2", "mass x1.5", "drift 0.02/s"])
def test_fat_learns_other_model_errors(case):
    """Errors that are not the Coulomb level: twice the viscous friction, 1.5 x the mass, a dead zone drifting
    by 0.02 V/s."""
    import pztsim

    path = ROOT_SCN / "x_cubic_5mms.toml"
    p = pztsim.load_scenario(path).plant
    plant = {"viscous x2": {"sigma2_pos": 2 * p["sigma2_pos"], "sigma2_neg": 2 * p["sigma2_neg"]},
             "mass x1.5": {"M": 1.5 * p["M"]}, "drift 0.02/s": {"offset_drift_rate": 0.02}}[case]
    runs = _plain(path, plant=plant)
    _learns(runs["fat"], runs["fat-frozen"])


# the X-Y contour set (docs/controllers.md "The X-Y contour set", issue #14): only in the two X-Y files' per-axis
# tables; and the axis's feedback (docs/controllers.md 4.13: pid-tuned's Kp and KD as k0 and k1, Q11 ~ k0^2, y's
# mass), the same in every file with a feedthrough coupling, none in the Jacobi file (Table 1's feedback)
CONTOUR_SET = {"c_v", "n_norm", "breakaway_release"}
FEEDBACK = FAT_FEEDBACK


def test_one_fat_parameter_set_everywhere():
    """Both axes, one controller structure: the FAT's row on an axis is the FMU's defaults, the axis's identified
    friction model and the axis's feedback (the same values in every file), and on the X-Y files the contour
    set; the Jacobi file keeps Table 1's feedback (the tuned one rings under a step of delay)."""
    from pztsim.identification import FRICTION_PARAMETERS

    for p in SCENARIOS:
        doc = tomllib.loads(p.read_text())
        if "axes" in doc:
            tables = [(name, axis.get("controllers", {}).get("fat", {})) for name, axis in doc["axes"].items()]
        else:
            tables = [(doc["plant"].get("preset", "x"), c.get("parameters", {})) for c in doc["controller"]
                      if c["label"] == "fat"]
        jacobi = doc["run"].get("coupling") == "jacobi"
        for axis, params in tables:
            feedback = {} if jacobi else FEEDBACK[axis]
            assert {k: params[k] for k in FEEDBACK[axis] if k in params} == feedback, (p.stem, axis)
            allowed = set(FRICTION_PARAMETERS) | set(feedback) | (CONTOUR_SET if p.stem.startswith("xy_") else set())
            assert set(params) <= allowed, (p.stem, axis, sorted(set(params) - allowed))


def test_the_tuned_rows_share_one_feedback():
    """docs/controllers.md 4.13-4.14: in every feedthrough file the `fat` row's k0, k1 and f_vd are `pid-tuned`'s
    Kp, KD and f_vd on each axis (Kc = 1 N/V: the same stiffness, damping and damping estimate)."""
    checked = 0
    for p in SCENARIOS:
        doc = tomllib.loads(p.read_text())
        if doc["run"].get("coupling") == "jacobi":
            continue
        if "axes" in doc:
            pairs = [(a.get("controllers", {}).get("fat", {}), a.get("controllers", {}).get("pid-tuned", {}))
                     for a in doc["axes"].values()]
        else:
            rows = {c["label"]: c.get("parameters", {}) for c in doc["controller"]}
            pairs = [(rows["fat"], rows["pid-tuned"])] if {"fat", "pid-tuned"} <= set(rows) else []
        for fat, pid in pairs:
            assert (fat["k0"], fat["k1"], fat["f_vd"]) == (pid["Kp"], pid["KD"], pid["f_vd"]), p.stem
            checked += 1
    assert checked >= 15


def _volts_per_count(spec, axis, h, q):
    """What one encoder count q of error moves the command by through the law's feedback: q (P + D g) with g =
    (1 - exp(-2 pi f_vd h)) / h the damping estimate's first-sample response to a step of one count."""
    from pztsim.registry import law_class

    p = {k: v.default for k, v in law_class(spec.fmu).PARAMS.items()}
    p.update(spec.parameters[axis])
    g = (1.0 - np.exp(-2.0 * np.pi * p["f_vd"] * h)) / h
    P, D = (p["k0"] / p["Kc"], p["k1"] / p["Kc"]) if "k0" in p else (p["Kp"], p["KD"])
    return q * (P + D * g)


@pytest.mark.parametrize("stem", ["x_cubic_5mms", "y_cubic_5mms"])
def test_the_stuck_step_neither_hunts_nor_chatters_on_a_long_dwell(stem):
    """The end of the last move held for 2.5 s: every controller stays within one encoder count of the target
    over the final 2 s, and its command moves by at most what two counts of error give through its feedback
    (0.95 mV per count at Table 1's gains, 3.3 on x and 8.4 on y at the rows' tuned ones; eq (8)'s stuck step
    with stick_gain; at d = e it chattered by 8.4 mV every sample at Table 1's gains, nine counts' worth:
    docs/controllers.md)."""
    import pztsim

    scn = pztsim.load_scenario(ROOT_SCN / f"{stem}.toml").with_overrides(trajectory={"dwell": 2.5})
    specs = {c.label: c for c in scn.controllers}
    q = 0.1 * UM  # the encoder's count
    for label, run in pztsim.run(scn, backend="plain").runs.items():
        t, (axis,) = run.data["time"], run.axes
        final = t >= t[-1] - 2.0
        assert np.abs(run.column(axis, "x_ref") - run.column(axis, "x"))[final].max() <= q + 1e-12, label
        bound = 2.0 * _volts_per_count(specs[label], axis, scn.step, q)
        assert np.abs(np.diff(run.column(axis, "u")[final])).max() <= bound, (label, bound)  # V


@pytest.mark.parametrize("factor", [1.10, 1.12])
def test_eq8s_bound_over_the_identified_static_friction_lets_a_stronger_plant_come_to_rest(factor):
    """f_max = F_MAX_MARGIN x the identified Fs (pztsim/models.py): with the plant's friction 10-12 % above the
    model, the y sine's FAT ends at rest within 0.3 um.  (At f_max = Fs it rested a micron or more off while y's
    observer had x's sigma0; with its own (docs/controllers.md 3.7) it rests at 0.0 um there too, factors
    1.10-1.15, plain back end, so that contrast is no longer asserted.)"""
    import pztsim
    from pztsim.models import F_MAX_MARGIN

    scn = pztsim.load_scenario(ROOT_SCN / "y_sine_1mm_0p5hz.toml").only("fat")
    fs = max(scn.controller("fat").parameters["y"][k] for k in ("Fs_pos", "Fs_neg"))
    assert scn.controller("fat").parameters["y"]["f_max"] == pytest.approx(F_MAX_MARGIN * fs, rel=1e-5)
    run = scn.with_overrides(plant=_scaled(ROOT_SCN / "y_sine_1mm_0p5hz.toml", factor))
    assert pztsim.run(run, backend="plain").runs["fat"].metrics["steady_state_error_m"] <= 0.3 * UM
