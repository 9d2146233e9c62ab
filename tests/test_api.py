"""The Python API (README "Python API"): pztsim.run returns the data, writes only when asked, and runs
the same code on its two back ends; library modules never print or exit."""

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pztsim
from pztsim.cli import main
from pztsim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
X5 = ROOT / "scenarios" / "x_cubic_5mms.toml"


@pytest.mark.fmu
def test_run_returns_the_data_and_writes_nothing(project_fmus, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    res = pztsim.run(X5, fmu_dir=project_fmus)
    assert list(tmp_path.iterdir()) == []  # nothing written (no results/ folder either)
    assert capsys.readouterr() == ("", "")  # and nothing printed
    assert res.folder is None
    assert set(res.runs) == {c.label for c in res.scenario.controllers} >= {"pid-karnopp", "fat", "fat-frozen"}
    fat = res.runs["fat"]
    assert fat.data.dtype.names[:4] == ("time", "x_ref", "x_v_ref", "x_a_ref")
    assert len(fat.data) == res.scenario.n_steps + 1
    # the samples are the run's: the reference the analytic cubic of the file, on the exact time grid
    ref = res.scenario.make_reference()
    np.testing.assert_array_equal(fat.data["time"], np.arange(len(fat.data)) * res.scenario.step)
    np.testing.assert_allclose(fat.data["x_ref"], [ref(t)[0] for t in fat.data["time"]], rtol=0, atol=1e-15)
    assert fat.metrics["max_abs_error_m"] == pytest.approx(np.abs(fat.data["x_ref"] - fat.data["x"]).max(),
                                                          rel=0, abs=0)


@pytest.mark.fmu
def test_run_with_out_writes_exactly_what_the_cli_writes(project_fmus, tmp_path):
    api = pztsim.run(X5, fmu_dir=project_fmus, out=tmp_path / "api", plots=True)
    assert api.folder == tmp_path / "api" / "x_cubic_5mms"
    assert main(["run", str(X5), "--out", str(tmp_path / "cli"), "--fmu-dir", str(project_fmus),
                 "--no-progress"]) == 0
    a, c = tmp_path / "api" / "x_cubic_5mms", tmp_path / "cli" / "x_cubic_5mms"
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in c.iterdir())
    for label in ("fat", "pid-karnopp"):
        assert (a / f"{label}.csv").read_bytes() == (c / f"{label}.csv").read_bytes()
        header = (a / f"{label}.csv").read_text().splitlines()[0].split(",")
        assert header == list(api.runs[label].data.dtype.names)
    summary_api, summary_cli = (json.loads((d / "summary.json").read_text()) for d in (a, c))
    for label, m in summary_api["runs"].items():
        assert {k: v for k, v in m.items() if k != "wall_s"} == \
               {k: v for k, v in summary_cli["runs"][label].items() if k != "wall_s"}
        assert {k: v for k, v in m.items() if k != "wall_s"} == \
               {k: v for k, v in api.runs[label].metrics.items() if k != "wall_s"}


@pytest.mark.fmu
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_the_plain_back_end_runs_the_same_code_as_the_fmus(project_fmus, path):
    """One stepping loop, two back ends: the components as plain classes give the FMUs' samples exactly
    (same code, same operations, same process)."""
    fmu = pztsim.run(path, fmu_dir=project_fmus)
    plain = pztsim.run(path, backend="plain")
    for label, r in fmu.runs.items():
        np.testing.assert_array_equal(plain.runs[label].trace.data, r.trace.data, err_msg=label)


def test_a_bad_scenario_raises_the_project_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(X5.read_text().replace("speed = 0.005", "speed = -1.0"))
    with pytest.raises(pztsim.ScenarioError, match=r"bad\.toml: \[trajectory\] speed: expected > 0"):
        pztsim.run(bad, backend="plain")
    with pytest.raises(pztsim.ScenarioError, match=r"no such scenario file"):
        pztsim.load_scenario(tmp_path / "missing.toml")


def test_with_overrides_revalidates_and_names_the_key():
    scn = pztsim.load_scenario(X5)
    s2 = scn.with_overrides(plant={"Fc_pos": 0.6}, trajectory={"speed": 0.004}, controllers={"fat": {"Q11": 1e6}})
    assert s2.plant["Fc_pos"] == 0.6 and scn.plant["Fc_pos"] != 0.6
    assert s2.reference["speed"] == 0.004 and s2.stop > scn.stop  # a slower move lasts longer
    assert s2.controller("fat").parameters["x"]["Q11"] == 1e6
    with pytest.raises(pztsim.ScenarioError, match=r"\[plant\] M: expected > 0"):
        scn.with_overrides(plant={"M": -1.0})
    with pytest.raises(pztsim.ScenarioError, match=r"\[\[controller\]\] nope: no controller"):
        scn.with_overrides(controllers={"nope": {}})
    with pytest.raises(pztsim.ScenarioError, match=r"a one-axis scenario has no \[axes\] tables; expected plant="):
        scn.with_overrides(axes={"x": {"plant": {"M": 0.2}}})
    with pytest.raises(pztsim.ScenarioError, match=r"path=: not a table of this 1-axis scenario"):
        scn.with_overrides(path={"radius": 0.001})
    assert [c.label for c in scn.only("fat").controllers] == ["fat"]


def test_an_unknown_run_label_names_the_labels_there_are():
    res = pztsim.run(pztsim.load_scenario(X5).only("fat").with_overrides(run={"stop": 0.05}), backend="plain")
    with pytest.raises(KeyError, match=r"no run labelled 'pid'; the runs are \['fat'\]"):
        res.runs["pid"]


def test_a_result_writes_itself_and_only_when_asked(tmp_path, monkeypatch):
    """run() computes; ScenarioResult.write(out) writes out/<name>/ (the CSV of every run, summary.json): the
    CSV holds exactly the samples of .data, summary.json exactly .summary()."""
    monkeypatch.chdir(tmp_path)
    res = pztsim.run(pztsim.load_scenario(X5).only("fat", "pid-karnopp").with_overrides(run={"stop": 0.5}),
                     backend="plain")
    assert list(tmp_path.iterdir()) == []
    folder = res.write(tmp_path / "out", plots=False)
    assert folder == res.folder == tmp_path / "out" / "x_cubic_5mms"
    assert sorted(p.name for p in folder.iterdir()) == ["fat.csv", "pid-karnopp.csv", "summary.json"]
    assert json.loads((folder / "summary.json").read_text()) == json.loads(json.dumps(res.summary()))
    for label, r in res.runs.items():
        csv = np.genfromtxt(folder / f"{label}.csv", delimiter=",", names=True)
        assert csv.dtype.names == r.data.dtype.names
        for name in csv.dtype.names:  # "%.12g": 12 significant digits
            np.testing.assert_allclose(csv[name], r.data[name], rtol=1e-11, atol=1e-300)


def test_library_modules_neither_print_nor_exit():
    """Only the command line (cli.py and its commands.py, commands_fmu.py) prints and exits (README "Python API")."""
    import ast

    offenders = []
    for path in sorted((ROOT / "pztsim").rglob("*.py")):
        if path.relative_to(ROOT).as_posix() in ("pztsim/cli.py", "pztsim/commands.py", "pztsim/commands_fmu.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else f"{getattr(f.value, 'id', '')}.{f.attr}" \
                    if isinstance(f, ast.Attribute) else ""
                if name in ("print", "exit", "quit", "__import__", "sys.exit", "os._exit"):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}: {name}()")
    assert offenders == []


def test_move_metrics_on_a_constructed_run():
    from pztsim.metrics import move_metrics

    t = np.arange(0.0, 3.0, 0.0025)
    x_ref = np.zeros_like(t)
    x = np.where(t < 1.0, 2e-6, np.where(t < 2.0, -1e-6, 0.5e-6))  # e = -2, +1, -0.5 um in three moves
    m = move_metrics(t, x_ref, x, [(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)])
    assert [mm["max_abs_error_m"] for mm in m] == pytest.approx([2e-6, 1e-6, 0.5e-6], rel=1e-12)
    assert [mm["rms_error_m"] for mm in m] == pytest.approx([2e-6, 1e-6, 0.5e-6], rel=1e-12)
    assert [(mm["start_s"], mm["end_s"]) for mm in m] == [(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]


def test_a_sine_moves_from_reversal_to_reversal():
    """Each stretch of SineTrajectory.moves() is one direction: v_ref keeps its sign inside and reverses
    at the boundaries."""
    from pztctl.trajectory import SineTrajectory

    s = SineTrajectory(1e-3, 0.5, 3, 0.0, 0.5)
    moves = s.moves()
    assert len(moves) == 7 and moves[0][0] == 0.5 and moves[-1][1] == pytest.approx(0.5 + 6.0)
    for (_, b), (c, _) in zip(moves[:-1], moves[1:]):
        assert b == c and abs(s(b)[1]) < 1e-12
    signs = []
    for a, b in moves:
        v = np.array([s(tk)[1] for tk in np.linspace(a, b, 202)[1:-1]])
        assert (v > 0).all() or (v < 0).all()
        signs.append(np.sign(v[0]))
    assert all(p != q for p, q in zip(signs[:-1], signs[1:]))


@pytest.mark.fmu
def test_a_run_with_more_than_two_moves_reports_each_and_draws_the_learning_figure(project_fmus, tmp_path):
    scn = pztsim.load_scenario(X5).with_overrides(trajectory={"waypoints": [0.0, 1e-3, 0.0, 1e-3]})
    res = pztsim.run(scn, fmu_dir=project_fmus, out=tmp_path, plots=True)
    summary = json.loads((res.folder / "summary.json").read_text())
    for label, m in summary["runs"].items():
        assert len(m["moves"]) == 3
        assert max(mm["max_abs_error_m"] for mm in m["moves"]) <= m["max_abs_error_m"]
    assert (res.folder / "learning.png").stat().st_size > 10_000
    two = pztsim.run(X5, fmu_dir=project_fmus, out=tmp_path / "two", plots=True)
    assert not (two.folder / "learning.png").exists()  # two moves: no learning figure


def test_a_run_with_encoder_noise_is_reproducible_and_reports_the_true_rest_error():
    """[plant] encoder_noise and noise_seed: the same seed gives the same samples, another seed others; the
    steady state is reported on the reading and on the true position (x_true)."""
    scn = pztsim.load_scenario(X5).only("pid-karnopp")
    noisy = {"encoder_noise": 1e-7, "noise_seed": 3}
    a = pztsim.run(scn.with_overrides(plant=noisy), backend="plain").runs["pid-karnopp"]
    b = pztsim.run(scn.with_overrides(plant=noisy), backend="plain").runs["pid-karnopp"]
    c = pztsim.run(scn.with_overrides(plant=dict(noisy, noise_seed=4)), backend="plain").runs["pid-karnopp"]
    np.testing.assert_array_equal(a.trace.data, b.trace.data)
    assert not np.array_equal(a.data["x"], c.data["x"])
    m = a.metrics
    final = a.data["time"] >= a.data["time"][-1] - 0.25 - 1e-12
    assert m["steady_state_true_error_m"] == pytest.approx(np.abs(a.data["x_ref"] - a.data["x_true"])[final].max())
    assert m["steady_state_error_m"] == pytest.approx(np.abs(a.data["x_ref"] - a.data["x"])[final].max())
    with pytest.raises(pztsim.ScenarioError, match=r"\[plant\] noise_seed: expected a whole number"):
        scn.with_overrides(plant={"noise_seed": 2.5})


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    block = text.split("## In Python\n", 1)[1].lstrip("\n").split("\n\n", 1)[0]
    return textwrap.dedent(block)


@pytest.mark.scenario
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_the_readme_python_example_works_on_every_committed_scenario(path, tmp_path, capsys):
    """The README's "In Python" lines, as written, on each committed file (the plain back end: the same
    components without FMI); the keys it reads are there for one axis and two."""
    code = _readme_example()
    assert 'pztsim.run("x_cubic_5mms")' in code and 'res.write("results")' in code
    code = code.replace('pztsim.run("x_cubic_5mms")', f'pztsim.run({str(path)!r}, backend="plain")')
    code = code.replace('res.write("results")', f'res.write({str(tmp_path)!r}, plots=False)')
    scope = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - the README's own example
    fat, df = scope["fat"], scope["df"]
    assert (tmp_path / scope["res"].scenario.name / "summary.json").is_file()
    axes = list(load_scenario(path).axes)
    assert fat.axes == axes and list(fat.metrics["axes"]) == axes
    assert fat.metrics["max_abs_error_m"] == max(fat.metrics["axes"][a]["max_abs_error_m"] for a in axes)
    assert (fat.metrics["max_contour_error_m"] is None) == (len(axes) == 1)
    assert list(df.columns) == list(fat.data.dtype.names) and len(df) == len(fat.data)
    np.testing.assert_array_equal(df[f"{axes[-1]}_u"].to_numpy(), fat.data[f"{axes[-1]}_u"])
    assert str(fat.metrics["max_abs_error_m"]) in capsys.readouterr().out


def test_one_axis_and_two_give_the_same_metric_keys():
    """x_cubic_5mms and xy_circle_1mm_0p5hz (issue 30's target): the same keys, the run's and each axis's."""
    one = pztsim.run(X5, backend="plain").runs["fat"].metrics
    two = pztsim.run(ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml", backend="plain").runs["fat"].metrics
    assert set(one) == set(two) and "max_abs_error_m" in one
    assert set(one["axes"]["x"]) == set(two["axes"]["x"]) == set(two["axes"]["y"])
    assert two["max_abs_error_m"] == max(two["axes"]["x"]["max_abs_error_m"], two["axes"]["y"]["max_abs_error_m"])
    # the distance from the path is at most the distance from the reference point, hypot(e_x, e_y)
    assert two["max_contour_error_m"] <= np.sqrt(2.0) * two["max_abs_error_m"]


def test_a_complete_fmu_folder_is_only_read(project_fmus, monkeypatch):
    """A read-only FMU cache that holds current FMUs (a shared install) was refused as "expected a writable
    folder": the write check is for a build.  (As root no folder is read-only, so the check itself is watched.)"""
    import pztsim.runner as runner

    asked = []
    monkeypatch.setattr(runner, "writable_dir", lambda path, what: asked.append(path))
    scn = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "x_cubic_5mms.toml").only("fat")
    runner.prepare([scn], project_fmus)
    assert asked == []  # (a folder that needs a build is still checked: tests/test_hostile.py)


X5 = Path(__file__).resolve().parents[1] / "scenarios" / "x_cubic_5mms.toml"
WRONG = {
    "identify(None)": (lambda: pztsim.identify(None), r"identify\(scenario_or_path=\.\.\.\): expected a file path"),
    "sweep(None)": (lambda: pztsim.sweep(None), r"sweep\(spec_or_path=\.\.\.\): expected a file path"),
    "sweep(workers=10**6)": (lambda: pztsim.sweep(X5, workers=10 ** 6), r"sweep\(workers=\.\.\.\): expected a whole "
                                                                       r"number in 1 \.\. 256 or None, got 1000000"),
    "score(None)": (lambda: pztsim.score(None), r"score\(suite=\.\.\.\): expected a file path"),
    "score(workers=0)": (lambda: pztsim.score(workers=0), r"score\(workers=\.\.\.\): expected a whole number"),
    "score(controllers='x')": (lambda: pztsim.score(controllers="x"), r"score\(controllers=\.\.\.\): expected "),
    "score(controllers={me: (x, None)})": (lambda: pztsim.score(controllers={"me": ("x.fmu", None)}),
                                           r"score\(controllers=\.\.\.\): me: expected \(path of an \.fmu"),
    "export_ssp(out=None)": (lambda: pztsim.export_ssp(X5, "fat", None), r"export_ssp\(out=\.\.\.\): expected"),
    "validate([None])": (lambda: pztsim.validate([None]), r"validate\(paths\[0\]=\.\.\.\): expected"),
    "validate('nope')": (lambda: pztsim.validate("nope"), r"^nope: no such folder or \.fmu file"),  # not 'n: ...'
    "tune(None)": (lambda: pztsim.tune(None, "fat", {"k0": (1, 2)}), r"tune\(cases=\.\.\.\): expected a list"),
    "tune(bounds={Kp: 5})": (lambda: pztsim.tune([X5], "pid-karnopp", {"Kp": 5}), r"tune\(bounds=\.\.\.\): expected"),
    "tune(bounds={Kp: (1,)})": (lambda: pztsim.tune([X5], "pid-karnopp", {"Kp": (1,)}), r"got 'Kp': \(1,\)"),
    "tune(bounds=[(Kp, 1, 2)])": (lambda: pztsim.tune([X5], "pid-karnopp", [("Kp", 1, 2)]), r"got \('Kp', 1, 2\)"),
    "tune(seed='a')": (lambda: pztsim.tune([X5], "pid-karnopp", {"Kp": (1, 2)}, seed="a"), r"tune\(seed=\.\.\.\)"),
    "tune(maxiter=0)": (lambda: pztsim.tune([X5], "pid-karnopp", {"Kp": (1, 2)}, maxiter=0),
                        r"tune\(maxiter=\.\.\.\): expected a whole number in 1 \.\. 1000, got 0"),
    "tune(popsize=1.5)": (lambda: pztsim.tune([X5], "pid-karnopp", {"Kp": (1, 2)}, popsize=1.5), r"got 1\.5"),
    "build(names=['Nope'])": (lambda: pztsim.build(names=["Nope"]), r"build\(names=\.\.\.\): expected names of the "
                                                                    r"project's FMUs"),
}


@pytest.mark.parametrize("call", list(WRONG))
def test_a_wrong_argument_to_the_api_is_a_user_error_naming_it(call):
    """Found by a hunt: each was a raw TypeError, ValueError, IndexError, KeyError or AttributeError, a str iterated
    character by character, or the CLI's bound skipped (sweep(workers=10**6) went straight to a LocalCluster)."""
    f, message = WRONG[call]
    with pytest.raises(pztsim.UserError, match=message):
        f()


def test_a_result_refuses_to_write_nowhere():
    res = pztsim.run(load_scenario(X5).with_overrides(run={"stop": 0.1}).only("fat"), backend="plain")
    for out in (None, 5, ""):
        with pytest.raises(pztsim.UserError, match=r"ScenarioResult\.write\(out=\.\.\.\): expected a file or folder"):
            res.write(out)
