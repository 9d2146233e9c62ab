"""`pztsim tune` and pztsim.tune: a seeded search over bounded parameters on the plain back end, its cost
exactly the training runs' own numbers, the row it writes a scenario row that loads, and the scorecard's
mismatch cases refused as training cases."""

import re
import tomllib

import pytest

import pztsim
from conftest import ROOT
from pztsim.cli import main
from pztsim.tune import FAILED_UM, REST_WEIGHT, tune
from pztsim.units import UM

X5 = ROOT / "scenarios" / "x_cubic_5mms.toml"


def _short():
    """x_cubic_5mms cut to one 1 mm move (1.4 s): a cheap training case."""
    return pztsim.load_scenario(X5).with_overrides(name="x_short", trajectory={"waypoints": [0.0, 0.001]})


def test_tune_searches_within_the_bounds_and_reports_the_runs_own_cost(tmp_path):
    calls = []

    class Bar:
        def __init__(self, desc, total):
            calls.append(total)

        def update(self, n):
            calls.append("u")

        def close(self):
            pass

    res = tune([_short()], "pid-karnopp", {"KI": (1e3, 1e6, "log")}, maxiter=1, popsize=2, seed=3, progress=Bar)
    assert 1e3 <= res.parameters["KI"] <= 1e6 and res.evaluations == calls.count("u") == calls[0] == 16
    # the reported cost is that of the written (rounded) parameters, run again through pztsim.run
    again = pztsim.run(_short().with_overrides(controllers={"pid-karnopp": res.parameters}).only("pid-karnopp"),
                       backend="plain").runs["pid-karnopp"].metrics
    assert res.cost_um == pytest.approx((again["max_abs_error_m"] + REST_WEIGHT * again["steady_state_error_m"]) / UM,
                                        rel=1e-12)
    assert res.cost_um < 0.9 * res.start_cost_um  # the paper's KI = 0.2 leaves the integral idle
    row = tomllib.loads(res.row("pid-tuned"))["controller"][0]
    assert row == {"label": "pid-tuned", "fmu": "PIDController",
                   "parameters": {"friction_model": 2, "KI": res.parameters["KI"]}}
    same = tune([_short()], "pid-karnopp", {"KI": (1e3, 1e6, "log")}, maxiter=1, popsize=2, seed=3)
    assert same.parameters == res.parameters  # seeded
    assert res.improved


def test_tune_never_returns_a_row_worse_than_the_one_it_started_from():
    """pid-tuned's integral searched only where it does nothing (KI 1e-3 .. 1e-2 V/(m s)): every candidate costs more
    than the row as it is, so the row's own KI is kept, with its own cost, and the result says so."""
    res = tune([_short()], "pid-tuned", {"KI": (1e-3, 1e-2, "log")}, maxiter=1, popsize=2, seed=3)
    assert not res.improved
    assert res.parameters == {"KI": 479500.0}
    assert res.cost_um == pytest.approx(res.start_cost_um, rel=1e-12)


def test_tune_refuses_the_scorecards_mismatch_cases_and_bad_bounds(tmp_path, capsys):
    with pytest.raises(pztsim.ScenarioError, match=r"training case x_cubic_5mms_friction\+10%: the scorecard's "
                                                   r"mismatch case x_cubic_5mms_friction\+10%"):
        tune(["x_cubic_5mms_friction+10%"], "pid-karnopp", {"KI": (1e3, 1e6)})
    # the same plant and reference under another name (a file of its own) is refused too
    from pztsim.score import DEFAULT_SUITE, load_suite

    case = next(c for c in load_suite(DEFAULT_SUITE).cases if c.name == "x_alternate_5mms_offset+10%-10%")
    copy = case.scenario.with_overrides(name="my_run")
    with pytest.raises(pztsim.ScenarioError, match=r"training case my_run: the scorecard's mismatch case "
                                                   r"x_alternate_5mms_offset\+10%-10%"):
        tune([copy], "pid-karnopp", {"KI": (1e3, 1e6)})
    with pytest.raises(pztsim.ScenarioError, match=r"unknown parameter\(s\) \['KII'\]"):
        tune([_short()], "pid-karnopp", {"KII": (1e3, 1e6)})
    for argv, text in [
        (["tune", "x_cubic_5mms_friction-10%", "--label", "pid-karnopp", "--param", "KI=1e3:1e6"],
         "the scorecard's mismatch case x_cubic_5mms_friction-10%"),
        (["tune", str(X5), "--label", "pid-karnopp", "--param", "KI=1e6:1e3"], "expected finite bounds LOW < HIGH"),
        (["tune", str(X5), "--label", "pid-karnopp", "--param", "KI=0:1e3:log"], "log bounds must be > 0"),
        (["tune", str(X5), "--label", "pid-karnopp", "--param", "KI=1:2:lin"], "expected NAME=LOW:HIGH"),
        (["tune", str(X5), "--label", "nobody", "--param", "KI=1:2"], "[[controller]] nobody: no controller"),
        # a quote or a newline in --as wrote invalid TOML, or a [run] table of its own into the row (exit 0)
        (["tune", str(X5), "--label", "pid-karnopp", "--param", "KI=1:2", "--as", 'a"b'],
         "--as 'a\"b': expected a label of 1 to 120 letters"),
        (["tune", str(X5), "--label", "pid-karnopp", "--param", "KI=1:2", "--as", 'x"\n[run]\nstop = 1e9\n#'],
         "expected a label of 1 to 120 letters"),
    ]:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert text in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_tune_searches_an_integer_parameter_over_its_whole_numbers(capsys):
    """friction_model (an Integer choice) searched with KI: every candidate a whole number the law accepts (a
    fractional one would fail validation and cost FAILED_UM), the row writing an integer; log or fractional
    bounds on it, a Boolean, or one name given twice are refused before any run."""
    res = tune([_short()], "pid-karnopp", {"friction_model": (0, 2), "KI": (1e3, 1e6, "log")}, maxiter=1, popsize=2,
               seed=3)
    assert isinstance(res.parameters["friction_model"], int) and res.parameters["friction_model"] in (0, 1, 2)
    assert res.cost_um < 0.5 * FAILED_UM and all(c["cost_um"] < FAILED_UM for c in res.cases.values())
    row = tomllib.loads(res.row())["controller"][0]["parameters"]
    assert type(row["friction_model"]) is int
    from pztsim.tune import Bound, _typed

    with pytest.raises(pztsim.UserError, match="a Boolean parameter cannot be searched"):
        _typed([Bound("on", 0.0, 1.0)], {"on": "Boolean"})
    for argv, text in [
        (["--param", "friction_model=0:2:log"], "log bounds must be > 0"),
        (["--param", "friction_model=1:2:log"], "an Integer parameter: expected whole-number bounds"),
        (["--param", "friction_model=0.5:2"], "an Integer parameter: expected whole-number bounds"),
        (["--param", "KI=1:2", "--param", "KI=3:4"], "--param KI: given more than once"),
    ]:
        assert main(["tune", str(X5), "--label", "pid-karnopp", *argv]) == 2
        err = capsys.readouterr().err
        assert text in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.fmu
def test_tune_cli_tunes_a_users_fmu_and_writes_a_row_that_loads(project_fmus, tmp_path, capsys):
    """`--controller LABEL=FMU --set LABEL.PARAM=VALUE`: a user's FMU (here the project's PID file, run as any
    user FMU is, through fmpy) tuned on a short case; the row written names the command and loads in a scenario."""
    short = tmp_path / "x_short.toml"
    short.write_text(X5.read_text().replace('name = "x_cubic_5mms"', 'name = "x_short"')
                     .replace("waypoints = [0.0, 0.005, 0.0]", "waypoints = [0.0, 0.001]"))
    fmu = project_fmus / "PIDController.fmu"
    out = tmp_path / "row.toml"
    assert main(["tune", str(short), "--label", "mine", "--controller", f"mine={fmu}", "--set", "mine.friction_model=2",
                 "--param", "KI=1e3:1e6:log", "--maxiter", "1", "--popsize", "2", "--fmu-dir", str(project_fmus),
                 "--no-progress", "--out", str(out)]) == 0
    text = out.read_text()
    assert f"--controller mine={fmu} --set mine.friction_model=2" in text.splitlines()[0]
    before, after = (float(v) for v in
                     re.search(r"cost ([0-9.]+) µm .*; ([0-9.]+) µm before", text).groups()[::-1])
    assert after < 0.9 * before  # the FMU's default KI (the paper's 0.2) leaves the integral idle
    row = tomllib.loads(text)["controller"][0]
    assert row["fmu"] == str(fmu) and row["parameters"]["friction_model"] == 2 and 1e3 <= row["parameters"]["KI"] <= 1e6
    scn = tmp_path / "with_row.toml"
    scn.write_text(short.read_text().split("[[controller]]")[0] + text)
    res = pztsim.run(scn, fmu_dir=project_fmus).runs["mine"].metrics
    assert (res["max_abs_error_m"] + REST_WEIGHT * res["steady_state_error_m"]) / UM == pytest.approx(after, abs=1e-3)


@pytest.mark.fmu
def test_tune_keeps_a_users_fmu_at_its_own_start_values_and_refuses_one_that_always_fails(pgain_fmu, tmp_path):
    """A user's FMU's parameters have their start values in its model description: tune compared the search's best
    with them only for the project's laws, so a worse row was written for a user's FMU (13.6 -> 14.0 um in the
    hunt).  And an FMU whose every run fails gave a 'tuned' row at the failure cost, exit 0."""
    short = _short().only("pid-karnopp")
    res = tune([short], "mine", {"Kp": (1.0, 10.0, "log")}, controller=(pgain_fmu, {}), maxiter=1, popsize=2)
    assert not res.improved and res.parameters == {"Kp": 1000.0}  # PGainController's start value
    with pytest.raises(pztsim.UserError, match=r"tune: every training run of mine as it is failed \(x_short: .*"
                                               r"fmi2DoStep failed with status discard"):
        tune([short], "mine", {"Kp": (1e3, 1e4, "log")}, controller=(pgain_fmu, {"fail_at": 0.5}), maxiter=1,
             popsize=2)
