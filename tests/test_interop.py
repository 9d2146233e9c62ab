"""The FMUs as other FMI tools see them: validation, `pztsim validate`, the SSP export, and a second
master (OSP libcosim through libcosimpy) that must agree with `pztsim run` in coupling = "jacobi".

libcosim runs in a subprocess (`pztsim run-ssp`): it loads the pythonfmu FMUs into its own process,
whose Python modules must not mix with this test process's.
"""

import re
import shutil
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from conftest import ROOT, run_ssp_cli as run_ssp  # the CLI run-ssp in a subprocess
from pztsim.registry import FMUS
from pztsim.cli import main
from pztsim.references import KINDS
from pztsim.scenario import load_scenario
from pztsim.ssp.export import NAMESPACES
from pztsim.ssp.run import read_ssp_info
from pztsim.fmu.validate import own_checks

pytestmark = pytest.mark.fmu

SCN_5MMS = ROOT / "scenarios" / "x_cubic_5mms.toml"
SCN_JACOBI = ROOT / "scenarios" / "x_cubic_5mms_jacobi.toml"
NM = 1e-9
NS = NAMESPACES


# --- helpers ---------------------------------------------------------------------------------------------

def read_results_csv(path):
    header = path.read_text().splitlines()[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


PGAIN_CASE = """\
name = "pgain_loop"
[run]
step = 0.0025
coupling = "jacobi"
[plant]
preset = "x"
[trajectory]
kind = "cubic"
waypoints = [0.002, 0.004, 0.001]
speed = 0.005
dwell = 0.25
[[controller]]
label = "p"
fmu = "{fmu}"
[controller.parameters]
Kp = 2000.0
"""


@pytest.fixture()
def pgain_case(tmp_path, pgain_fmu):
    """A closed loop with a user controller that starts away from the FMU defaults (x0 = 2 mm)."""
    path = tmp_path / "pgain_loop.toml"
    path.write_text(PGAIN_CASE.format(fmu=pgain_fmu))
    return path


# --- validation ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(FMUS))
def test_every_built_fmu_validates(project_fmus, name):
    fmu = project_fmus / f"{name}.fmu"
    assert fmu.is_file(), f"{name}.fmu was not built"
    from fmpy.validation import validate_fmu as fmpy_validate

    assert fmpy_validate(str(fmu)) == []
    assert own_checks(fmu) == []


def test_validate_command_passes_the_project_fmus(project_fmus, capsys):
    assert main(["validate", str(project_fmus)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out[:-1]] == ["ok"] * len(FMUS)
    assert out[-1] == f"{len(FMUS)} of {len(FMUS)} FMUs pass"


def _broken_copy(src, dst, edit):
    """A copy of an FMU whose modelDescription.xml went through edit(root)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                root = ET.fromstring(data)
                edit(root)
                data = ET.tostring(root, encoding="utf-8", xml_declaration=True)
            zout.writestr(item, data)


def _drop_unit(root):
    for sv in root.iter("ScalarVariable"):
        if sv.get("name") == "x_true":
            sv.find("Real").attrib.pop("unit")


def _needs_tool(root):
    root.find("CoSimulation").set("needsExecutionTool", "true")


def _no_state(root):
    root.find("CoSimulation").set("canGetAndSetFMUstate", "false")


def _drop_initial_unknown(root):
    init = root.find("ModelStructure/InitialUnknowns")
    init.remove(init[0])


BROKEN = [(_drop_unit, r"Real variables without a unit: \['x_true'\]"),
          (_needs_tool, r"needsExecutionTool='true', expected 'false'"),
          (_no_state, r"canGetAndSetFMUstate='false', expected 'true'"),
          (_drop_initial_unknown, r"InitialUnknowns is missing \['x'\]")]


@pytest.mark.parametrize("edit, message", BROKEN, ids=[e.__name__.strip("_") for e, _ in BROKEN])
def test_validate_fails_a_broken_copy(project_fmus, tmp_path, capsys, edit, message):
    bad = tmp_path / "bad"
    bad.mkdir()
    shutil.copy(project_fmus / "TrajectoryGenerator.fmu", bad)
    _broken_copy(project_fmus / "PZTStage.fmu", bad / "PZTStage.fmu", edit)
    assert main(["validate", str(bad)]) == 1
    out = capsys.readouterr().out.splitlines()
    fail = [line for line in out if line.startswith("FAIL")]
    assert len(fail) == 1 and "PZTStage.fmu" in fail[0]
    assert re.search(message, fail[0]), fail[0]
    assert any(line.startswith("ok") and "TrajectoryGenerator.fmu" in line for line in out)
    assert out[-1] == "1 of 2 FMUs pass"


NAMES = ["a.b[1,2].c", "der(x)", "der(a.b[3],2)", "'quoted name!'", "_x9", "9bad", "a b", "a..b", "x[]", "der(x",
         "a.b[1,]", "x[-1]"]


@pytest.mark.parametrize("naming", ["structured", "flat"])
def test_validate_reports_what_fmpy_reports_on_names(project_fmus, tmp_path, naming):
    """pztsim validate parses only the names outside the structured grammar's plain subset (fmpy's parse of every
    name took 64 s for 50,000 variables); legal and illegal names, and other problems, give fmpy's problems."""
    from fmpy.validation import validate_fmu as fmpy_validate

    from pztsim.fmu.validate import fmpy_problems

    def rename(root):
        root.set("variableNamingConvention", naming)
        for sv, name in zip(root.iter("ScalarVariable"), NAMES):
            sv.set("name", name)
        _drop_initial_unknown(root)

    bad = tmp_path / "Names.fmu"
    _broken_copy(project_fmus / "PZTStage.fmu", bad, rename)
    theirs = fmpy_validate(str(bad))
    assert len(theirs) >= (8 if naming == "structured" else 1)  # the seven illegal names, the structure
    assert fmpy_problems(bad) == theirs
    assert fmpy_problems(project_fmus / "PZTStage.fmu") == [] == fmpy_validate(str(project_fmus / "PZTStage.fmu"))


def test_validate_fails_a_file_that_is_not_an_fmu(tmp_path, capsys):
    (tmp_path / "Junk.fmu").write_bytes(b"not a zip")
    assert main(["validate", str(tmp_path)]) == 1
    assert "FAIL" in capsys.readouterr().out


@pytest.mark.parametrize("where", ["missing", "empty"])
def test_validate_without_fmus_is_a_user_error(tmp_path, capsys, where):
    path = tmp_path / "nowhere" if where == "missing" else tmp_path
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0]


def test_fmu_variable_tables_doc_is_generated_from_the_fmus(project_fmus, tmp_path):
    """docs/fmu_variables.md is what `pztsim fmu-tables` writes from freshly built FMUs (never typed)."""
    out = tmp_path / "tables.md"
    assert main(["fmu-tables", str(project_fmus), "--out", str(out)]) == 0
    text = out.read_text()
    for name in FMUS:
        assert f"\n## {name}.fmu\n" in text
    assert "| `x_true` | output | continuous | Real | m |" in text
    assert (ROOT / "docs" / "fmu_variables.md").read_text() == text, \
        "docs/fmu_variables.md is stale: run pztsim fmu-tables --out docs/fmu_variables.md"


def test_fmu_tables_builds_a_partial_cache_and_check_never_writes(project_fmus, tmp_path, capsys):
    """With no PATH, fmu-tables builds the project's FMUs missing from --fmu-dir first (a partial cache gave
    partial tables); --check with --update compares the file's block and writes nothing (it rewrote it)."""
    cache = tmp_path / "cache"
    shutil.copytree(project_fmus, cache)
    (cache / "PathGenerator.fmu").unlink()
    out = tmp_path / "tables.md"
    assert main(["fmu-tables", "--fmu-dir", str(cache), "--out", str(out)]) == 0
    assert "building PathGenerator.fmu" in capsys.readouterr().err
    assert out.read_text() == (ROOT / "docs" / "fmu_variables.md").read_text()
    readme = tmp_path / "README.md"
    stale = "intro\n<!-- fmu-tables:begin -->\nold tables\n<!-- fmu-tables:end -->\nrest\n"
    readme.write_text(stale)
    assert main(["fmu-tables", "--fmu-dir", str(cache), "--update", str(readme), "--check"]) == 1
    assert "README.md's block is out of date" in capsys.readouterr().err and readme.read_text() == stale
    assert main(["fmu-tables", "--fmu-dir", str(cache), "--update", str(readme)]) == 0
    updated = readme.read_text()
    assert main(["fmu-tables", "--fmu-dir", str(cache), "--update", str(readme), "--out", str(out), "--check"]) == 0
    assert "up to date (5 FMUs)" in capsys.readouterr().out and readme.read_text() == updated
    assert main(["fmu-tables", "--fmu-dir", str(cache), "--check"]) == 2
    assert "expected --out FILE.md or --update FILE" in capsys.readouterr().err


# --- the SSP archive -------------------------------------------------------------------------------------

def _export_fat(scenario, project_fmus, tmp_path_factory):
    """The scenario's fat loop as an SSP archive (`pztsim export-ssp --label fat`)."""
    out = tmp_path_factory.mktemp("ssp") / f"{scenario.stem}_fat.ssp"
    assert main(["export-ssp", str(scenario), "--label", "fat", "--out", str(out),
                 "--fmu-dir", str(project_fmus)]) == 0
    return out


@pytest.fixture(scope="module")
def ssp_5mms_fat(project_fmus, tmp_path_factory):
    return _export_fat(SCN_5MMS, project_fmus, tmp_path_factory)


def test_ssp_archive_holds_the_closed_loop_and_the_scenario(ssp_5mms_fat):
    scn = load_scenario(SCN_5MMS)
    with zipfile.ZipFile(ssp_5mms_fat) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert "SystemStructure.ssd" in names
    assert {"resources/TrajectoryGenerator.fmu", "resources/FATController.fmu", "resources/PZTStage.fmu"} <= names
    assert root.tag == f"{{{NS['ssd']}}}SystemStructureDescription" and root.get("version") == "1.0"
    comps = {c.get("name"): c.get("source") for c in root.iter(f"{{{NS['ssd']}}}Component")}
    assert comps == {"trajectory": "resources/TrajectoryGenerator.fmu", "fat": "resources/FATController.fmu",
                     "plant": "resources/PZTStage.fmu"}
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(f"{{{NS['ssd']}}}Connection")}
    assert conns == {("trajectory", "x_ref", "fat", "x_ref"), ("trajectory", "v_ref", "fat", "v_ref"),
                     ("trajectory", "a_ref", "fat", "a_ref"), ("plant", "x", "fat", "x_meas"),
                     ("fat", "u", "plant", "u")}
    de = root.find(f"{{{NS['ssd']}}}DefaultExperiment")
    assert float(de.get("startTime")) == 0.0 and float(de.get("stopTime")) == pytest.approx(scn.stop, abs=1e-12)
    algo = de.find(f".//{{{NS['osp']}}}FixedStepAlgorithm")
    assert float(algo.get("baseStepSize")) == scn.step
    info = read_ssp_info(ssp_5mms_fat)
    plant = {k: float(v) for k, (t, v) in info.parameters["plant"].items()}
    assert plant == scn.plant  # every plant parameter, the preset's and the scenario's, x0 included
    traj = KINDS[scn.reference_kind].parameters(scn.reference)
    assert {k: (int(v) if t == "Integer" else float(v)) for k, (t, v) in info.parameters["trajectory"].items()} == traj
    fat = next(c for c in scn.controllers if c.label == "fat")
    # the scenario's controller parameters, and the one-step delay compensation every SSP master needs
    assert set(info.parameters["fat"]) == set(fat.parameters[scn.axis.name]) | {"delay_compensation"}
    assert info.parameters["fat"]["delay_compensation"] == ("Integer", "1")


def test_fmpy_ssp_reads_and_runs_the_archive(ssp_5mms_fat, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_5mms_fat))  # validates SystemStructure.ssd and each .ssv against the SSP 1.0 schemas
    assert {c.name for c in ssd.system.elements} == {"trajectory", "fat", "plant"}
    assert all(b.parameterValues for c in ssd.system.elements for b in c.parameterBindings)
    scn = load_scenario(SCN_5MMS)
    got = run_ssp(ssp_5mms_fat, ["plant.x_true", "fat.u", "trajectory.x_ref"], tmp_path / "fmpy.csv", tool="fmpy")
    n = int(round(scn.stop / scn.step))
    assert len(got["time"]) == n
    np.testing.assert_allclose(got["time"], scn.step * np.arange(1, n + 1), rtol=0, atol=1e-9)
    assert np.all(np.isfinite(got["plant.x_true"]))
    assert got["plant.x_true"][0] == pytest.approx(scn.plant["x0"], abs=1e-9)  # at rest at x0 over the first step
    # the loop closes: at the end it has settled at the last waypoint
    assert got["plant.x_true"][-1] == pytest.approx(got["trajectory.x_ref"][-1], abs=1e-6)


def test_fmpy_ssp_applies_the_parameter_bindings(pgain_case, project_fmus, tmp_path):
    ssp = tmp_path / "p.ssp"
    assert main(["export-ssp", str(pgain_case), "--label", "p", "--out", str(ssp),
                 "--fmu-dir", str(project_fmus)]) == 0
    got = run_ssp(ssp, ["plant.x_true", "trajectory.x_ref"], tmp_path / "fmpy.csv", tool="fmpy")
    assert got["plant.x_true"][0] == 0.002  # x0 from the binding (the FMU's default is 0)
    assert got["trajectory.x_ref"][-1] == pytest.approx(0.001, abs=1e-15)  # the bound waypoints


# --- export-ssp: bad input -------------------------------------------------------------------------------

def _assert_one_line_error(capsys, *needles):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert re.search(n, err[0]), err[0]


def test_export_ssp_unknown_label_exits_2_and_writes_nothing(pgain_case, project_fmus, tmp_path, capsys):
    out = tmp_path / "x.ssp"
    assert main(["export-ssp", str(pgain_case), "--label", "fat", "--out", str(out),
                 "--fmu-dir", str(project_fmus)]) == 2
    _assert_one_line_error(capsys, re.escape(str(pgain_case)), r"--label 'fat'", r"\['p'\]")
    assert not out.exists()
    assert list(tmp_path.glob("*.part")) == [] and list(tmp_path.glob(".*.part")) == []


@pytest.mark.parametrize("broken, message", [
    ("[run]\nstep = 0.0025\nfast = true\n", r"\[run\] fast"),
    ("[run]\nstep = 0.0025\ndelay_steps = 2\n", r"delay_steps = 2: an SSP archive cannot express"),
    ("this is not toml = = \n", "not valid TOML"),
], ids=["unknown key", "delay", "not toml"])
def test_export_ssp_broken_scenario_exits_2_and_keeps_the_old_file(pgain_case, project_fmus, tmp_path, capsys,
                                                                   broken, message):
    text = pgain_case.read_text()
    text = text.replace('[run]\nstep = 0.0025\ncoupling = "jacobi"\n', broken) if "[run]" in broken else broken + text
    pgain_case.write_text(text)
    out = tmp_path / "x.ssp"
    out.write_bytes(b"an older archive")
    assert main(["export-ssp", str(pgain_case), "--label", "p", "--out", str(out),
                 "--fmu-dir", str(project_fmus)]) == 2
    _assert_one_line_error(capsys, re.escape(str(pgain_case)), message)
    assert out.read_bytes() == b"an older archive"
    assert list(tmp_path.glob(".*.part")) == []


def test_export_ssp_needs_an_ssp_file_name(pgain_case, project_fmus, tmp_path, capsys):
    out = tmp_path / "x.zip"
    assert main(["export-ssp", str(pgain_case), "--label", "p", "--out", str(out),
                 "--fmu-dir", str(project_fmus)]) == 2
    _assert_one_line_error(capsys, r"expected a file name ending in \.ssp")
    assert not out.exists()


def test_export_ssp_missing_scenario_exits_2(project_fmus, tmp_path, capsys):
    out = tmp_path / "x.ssp"
    assert main(["export-ssp", str(tmp_path / "none.toml"), "--label", "p", "--out", str(out),
                 "--fmu-dir", str(project_fmus)]) == 2
    _assert_one_line_error(capsys, "no such scenario file")
    assert not out.exists()


# --- a second master: OSP libcosim -----------------------------------------------------------------------

def test_libcosim_applies_the_bound_parameters(ssp_5mms_fat, tmp_path):
    """libcosim only warns when it cannot apply a parameter binding: read every value back."""
    scn = load_scenario(SCN_5MMS)
    info = read_ssp_info(ssp_5mms_fat)
    plant = [f"plant.{k}" for k in scn.plant]
    traj = [f"trajectory.{k}" for k in info.parameters["trajectory"]]
    fat = [f"fat.{k}" for k, (t, _) in info.parameters["fat"].items() if t != "Boolean"]
    got = run_ssp(ssp_5mms_fat, plant + traj + fat, tmp_path / "params.csv")
    for name in plant + traj + fat:
        element, var = name.split(".", 1)
        expected = float(info.parameters[element][var][1])
        assert got[name][0] == expected, name


@pytest.fixture(scope="module")
def ssp_jacobi_fat(project_fmus, tmp_path_factory):
    return _export_fat(SCN_JACOBI, project_fmus, tmp_path_factory)


def test_libcosim_agrees_with_the_jacobi_master_to_1_nm(ssp_jacobi_fat, project_fmus, tmp_path):
    """x_cubic_5mms_jacobi with fat: the plant's position in libcosim (which delays every connection by a step)
    and in `pztsim run` (coupling = "jacobi").  The delayed host runs the file made for it (docs/other_tools.md):
    the feedthrough files' tuned feedback rings under a step of delay, and a ringing loop amplifies the hosts'
    different time roundings beyond any bound of 1 nm."""
    results = tmp_path / "results"
    assert main(["run", str(SCN_JACOBI), "--out", str(results), "--fmu-dir", str(project_fmus), "--no-progress",
                 "--no-plots", "--only", "fat"]) == 0
    ours = read_results_csv(results / SCN_JACOBI.stem / "fat.csv")
    theirs = run_ssp(ssp_jacobi_fat, ["plant.x_true", "plant.x", "fat.u"], tmp_path / "libcosim.csv")
    assert len(theirs["time"]) == len(ours["time"])
    np.testing.assert_allclose(theirs["time"], ours["time"], rtol=0, atol=1e-12)
    assert np.ptp(ours["x_true"]) > 1e-3  # it moved
    np.testing.assert_allclose(theirs["plant.x_true"], ours["x_true"], rtol=0, atol=1 * NM)
    np.testing.assert_allclose(theirs["plant.x"], ours["x"], rtol=0, atol=1 * NM)


def test_libcosim_conventions_with_a_feedthrough_controller(pgain_case, pgain_fmu, project_fmus, tmp_path):
    """The conventions that matter at t0 (docs/other_tools.md): a controller whose u depends directly on its
    inputs, and a start away from the FMU defaults.  libcosim propagates outputs to inputs in N = 3
    rounds inside initialization mode before exitInitializationMode; the jacobi master must do the same."""
    ssp = tmp_path / "p.ssp"
    assert main(["export-ssp", str(pgain_case), "--label", "p", "--out", str(ssp),
                 "--fmu-dir", str(project_fmus)]) == 0
    theirs = run_ssp(ssp, ["plant.x_true", "plant.u", "p.u"], tmp_path / "libcosim.csv")
    import pztsim

    scn = load_scenario(pgain_case)
    assert scn.coupling == "jacobi"
    res = pztsim.run(scn, fmu_dir=project_fmus).runs["p"].trace
    assert len(theirs["time"]) == scn.n_steps + 1
    np.testing.assert_allclose(theirs["time"], res.column("time"), rtol=0, atol=1e-12)
    # an input observed at sample k holds what the FMU stepped with over [t_(k-1), t_k]; the master's
    # u_plant at row k is the plant's input over [t_k, t_(k+1)]
    np.testing.assert_allclose(theirs["plant.u"][1:], res.column("x_u_plant")[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(theirs["plant.x_true"], res.column("x_true"), rtol=0, atol=1 * NM)
