"""Issue 12: FMUs that behave in every host, and a master that survives faults.

- no crash at exit in any host: a C host loads, steps and frees every FMU 20 times and exits 0; 50 Python
  processes (a bare environment without pztsim) load all four FMUs and exit 0; 10 refused
  configurations in a row in one process do not crash it (fmi2Error, never fmi2Fatal);
- independent FMUs: a sequence of fmpy.simulate_fmu calls over every ordered pair of FMUs in one process
  (bare environment) gives what each FMU gives alone;
- strict FMI: every misuse of issue 12 is fmi2Error with a logged reason; absurd parameters fail a step
  quickly (the plant's substep budget) instead of hanging; reproducible builds;
- fmu-manipulation-toolbox's ``fmutool -check`` passes on every FMU.

FMUs are loaded in subprocesses where a crash is what is tested (the exit code shows it); the misuse
checks run in this process through pztsim.fmi (every one of them must leave the process healthy).
"""

import json
import math
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import clean_env, compile_c_host
from pztsim.fmu.build import content_guid
from pztsim.registry import FMUS
from pztsim.errors import FmuError
from pztsim.fmi import FmuInstance, FmuModel

pytestmark = pytest.mark.fmu
H = 0.0025


def _model(project_fmus, name):
    return FmuModel(project_fmus / f"{name}.fmu")


@pytest.fixture
def make(project_fmus):
    made = []

    def make(name, parameters=None, instance="i"):
        inst = FmuInstance(_model(project_fmus, name), instance)
        inst.instantiate(0.0, parameters)
        made.append(inst)
        return inst

    yield make
    for inst in made:
        inst.close()


def _error(call, match):
    """``call()`` fails with fmi2Error (not fatal, not a crash) and a log line matching ``match``."""
    with pytest.raises(FmuError) as info:
        call()
    assert info.value.status == "error", str(info.value)
    assert any(re.search(match, line) for line in info.value.log_lines), info.value.log_lines
    return info.value


# --- strict FMI -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("h", [0.0, -H, math.nan, math.inf], ids=["zero", "negative", "nan", "inf"])
@pytest.mark.parametrize("name", ["PZTStage", "FATController"])
def test_do_step_with_a_bad_step_size_is_an_error(make, name, h):
    inst = make(name)
    inst.exit_initialization()
    _error(lambda: inst.do_step(0.0, h), r"communicationStepSize = .* refused: expected a finite number > 0")


@pytest.mark.parametrize("name", list(FMUS))
def test_do_step_at_the_wrong_communication_point_is_an_error(make, name):
    inst = make(name)
    inst.exit_initialization()
    inst.do_step(0.0, H)
    _error(lambda: inst.do_step(5 * H, H), r"currentCommunicationPoint = 0\.0125 s refused: expected 0\.0025 s")


@pytest.mark.parametrize("name", list(FMUS))
def test_do_step_before_exit_initialization_mode_is_an_error(make, name):
    inst = make(name)
    _error(lambda: inst.do_step(0.0, H), r"refused: before fmi2ExitInitializationMode")


@pytest.mark.parametrize("name, parameter, value", [("PZTStage", "M", 0.3), ("FATController", "k0", 1.0),
                                                     ("PIDController", "Kp", 1.0)])
def test_a_fixed_parameter_cannot_be_changed_after_initialization(make, name, parameter, value):
    inst = make(name)
    inst.exit_initialization()
    before = inst.get([parameter])[parameter]
    _error(lambda: inst.set({parameter: value}), rf"parameter {parameter} is fixed: .* refused")
    assert inst.get([parameter])[parameter] == before  # not applied, and not reported as applied


@pytest.mark.parametrize("name", ["FATController", "PIDController"])
def test_reading_u_with_a_nan_input_is_an_error_naming_it(make, name):
    inst = make(name)
    inst.exit_initialization()
    inst.set({"x_meas": math.nan, "x_ref": 1e-3})
    _error(lambda: inst.get(["u"]), r"output u is not finite .*x_meas = nan")


def test_setting_an_output_or_an_unknown_reference_is_an_error(make):
    inst = make("PZTStage")
    _error(lambda: inst.set_real([inst.vrs(["x"])[0]], [1.0]), r"x is an output and cannot be set")
    _error(lambda: inst.set_real([9999], [1.0]), r"no variable has value reference 9999")


def test_set_state_after_free_state_is_an_error_not_a_crash(project_fmus):
    code = textwrap.dedent("""\
        import sys
        from pztsim.errors import FmuError
        from pztsim.fmi import FmuInstance, FmuModel
        inst = FmuInstance(FmuModel(sys.argv[1]), "p")
        inst.instantiate(0.0)
        inst.exit_initialization()
        s = inst.get_state()
        inst._fmu.freeFMUstate(s)          # fmpy keeps the (dangling) pointer in s
        try:
            inst._fmu.setFMUstate(s)
            print("accepted")
        except Exception as exc:
            print("refused", exc)
        inst.close()
        """)
    proc = subprocess.run([sys.executable, "-c", code, str(project_fmus / "PZTStage.fmu")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("refused"), proc.stdout


@pytest.mark.parametrize("u", [0.0, 2.0])
@pytest.mark.parametrize("params", [{"sigma0": 1e12}, {"M": 1e-12}], ids=["sigma0=1e12", "M=1e-12"])
def test_absurd_plant_parameters_fail_a_step_quickly(make, params, u):
    """Before issue 12 one step took 60 s (sigma0 = 1e12) or never ended (M = 1e-12).  Now a step either
    completes or fails with fmi2Error (the substep budget, or a step-size underflow) within seconds."""
    inst = make("PZTStage", params)
    inst.exit_initialization()
    begin = time.perf_counter()
    try:
        for k in range(100):
            inst.set({"u": u})
            inst.do_step(k * H, H)
            assert time.perf_counter() - begin < 30.0
    except FmuError as exc:
        assert exc.status == "error"
        assert any(re.search(r"integrator (substeps|step underflow)", line) for line in exc.log_lines), exc.log_lines
    assert time.perf_counter() - begin < 30.0


def test_absurd_adaptation_gain_is_refused(make):
    inst = make("FATController", {"Qf_inv": 1e300})
    _error(inst.exit_initialization, r"refused its parameters: .*Qf_inv")


def test_every_project_fmu_has_no_scipy_in_its_own_imports(project_fmus):
    """The exit crash of issue 12 was triggered by scipy imported inside fmi2Instantiate (FATController's
    scipy.linalg; the FAT's Lyapunov equation now has a closed form)."""
    code = textwrap.dedent("""\
        import sys
        from pztsim.fmi import FmuInstance, FmuModel
        inst = FmuInstance(FmuModel(sys.argv[1]), "i")
        inst.instantiate(0.0)
        inst.exit_initialization()
        inst.close()
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("scipy", "numpy")))
        """)
    found = {}
    for name in FMUS:
        proc = subprocess.run([sys.executable, "-c", code, str(project_fmus / f"{name}.fmu")], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        if "scipy" in proc.stdout:
            found[name] = True
    assert not found, found


# --- refusals never crash -----------------------------------------------------------------------------------
REFUSALS = textwrap.dedent("""\
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    cases = json.loads(sys.argv[1])
    statuses = []
    for i, (fmu, params) in enumerate(cases):
        md = read_model_description(fmu)
        vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"bad{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for k, v in params.items():
            ref, typ = vr[k]
            (s.setReal if typ == "Real" else s.setInteger)([ref], [v])
        try:
            s.exitInitializationMode()
            statuses.append("ok")
        except Exception as exc:
            statuses.append(getattr(exc, "status", repr(exc)))
        s.freeInstance()
    print(json.dumps(statuses))
    """)


def test_ten_refused_configurations_in_a_row_do_not_crash_the_process(project_fmus):
    bad = [("PZTStage", {"M": -1.0}), ("FATController", {"m": 0.0}), ("PIDController", {"friction_model": 7}),
           ("TrajectoryGenerator", {"n_waypoints": 40}), ("PZTStage", {"Fs_pos": 0.1}),
           ("FATController", {"T_basis": -1.0}), ("PIDController", {"Kp": -1.0}), ("TrajectoryGenerator", {"kind": 9}),
           ("PZTStage", {"x0": 1.0}), ("FATController", {"Qf_inv": 1e300})]
    cases = [(str(project_fmus / f"{n}.fmu"), p) for n, p in bad]
    proc = subprocess.run([sys.executable, "-c", REFUSALS, json.dumps(cases)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [3] * 10  # fmi2Error, ten times


# --- a C host ---------------------------------------------------------------------------------------------
C_HOST = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...)
{
    if (status > 1) fprintf(stderr, "[%s status=%d] %s\n", name, status, msg);
}

/* usage: host CYCLES STEPS (SO URI GUID VR_OUT)... : every FMU, CYCLES times: dlopen, instantiate, step,
   read an output, terminate, free, dlclose */
int main(int argc, char **argv)
{
    int cycles = atoi(argv[1]), steps = atoi(argv[2]);
    for (int cyc = 0; cyc < cycles; ++cyc)
        for (int a = 3; a + 3 < argc; a += 4) {
            void *so = dlopen(argv[a], RTLD_NOW | RTLD_LOCAL);
            if (!so) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
            void *(*inst)(const char *, int, const char *, const char *, const Callbacks *, int, int) = dlsym(so, "fmi2Instantiate");
            int (*setup)(void *, int, double, double, int, double) = dlsym(so, "fmi2SetupExperiment");
            int (*enter)(void *) = dlsym(so, "fmi2EnterInitializationMode");
            int (*leave)(void *) = dlsym(so, "fmi2ExitInitializationMode");
            int (*getReal)(void *, const unsigned *, size_t, double *) = dlsym(so, "fmi2GetReal");
            int (*doStep)(void *, double, double, int) = dlsym(so, "fmi2DoStep");
            int (*term)(void *) = dlsym(so, "fmi2Terminate");
            void (*freeInst)(void *) = dlsym(so, "fmi2FreeInstance");
            Callbacks cb = {logger, calloc, free, NULL, NULL};
            void *c = inst("host", 1, argv[a + 2], argv[a + 1], &cb, 0, 0);
            if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
            unsigned vr = (unsigned)atoi(argv[a + 3]);
            double h = 0.0025, y;
            if (setup(c, 0, 0.0, 0, 0, 0.0) || enter(c) || leave(c)) { fprintf(stderr, "init failed\n"); return 5; }
            for (int k = 0; k < steps; ++k)
                if (doStep(c, k * h, h, 1) || getReal(c, &vr, 1, &y) || !isfinite(y)) {
                    fprintf(stderr, "step %d failed\n", k); return 6;
                }
            if (term(c)) return 7;
            freeInst(c);
            dlclose(so);
        }
    printf("done\n");
    return 0;
}
"""


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    return compile_c_host(tmp_path_factory.mktemp("c_host20"), C_HOST, "-ldl", "-lm")


def _host_args(project_fmus, where):
    from fmpy import read_model_description

    args = []
    for name in FMUS:
        fmu = project_fmus / f"{name}.fmu"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(where / name)
        md = read_model_description(str(fmu))
        out = next(v for v in md.modelVariables if v.causality == "output" and v.type == "Real")
        args += [str(where / name / "binaries" / "linux64" / f"{name}.so"), (where / name / "resources").as_uri(),
                 md.guid, str(out.valueReference)]
    return args


def test_c_host_loads_steps_and_frees_every_fmu_20_times_and_exits_cleanly(c_host, project_fmus, tmp_path):
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip("this Python has no shared libpython")
    libpython = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    site = sysconfig.get_paths()["purelib"]  # numpy (and scipy until the closed-form FAT law) for the FMUs
    env = dict(clean_env(), LD_PRELOAD=libpython, PYTHONHOME=sys.base_prefix, PYTHONPATH=site)
    proc = subprocess.run([str(c_host), "20", "40", *_host_args(project_fmus, tmp_path)], capture_output=True,
                          text=True, env=env, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-3000:]}"
    assert proc.stdout.strip() == "done" and "status=" not in proc.stderr, proc.stderr[-3000:]


# --- many processes, and sequences, in a bare environment -----------------------------------------------------
LOAD_ALL = textwrap.dedent("""\
    import sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    slaves = []
    for i, fmu in enumerate(sys.argv[1:]):
        md = read_model_description(fmu)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"i{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append((s, [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]))
    for k in range(20):
        for s, outs in slaves:
            s.doStep(k * 0.0025, 0.0025)
            s.getReal(outs)
    for s, _ in slaves:
        s.terminate()
        s.freeInstance()
    print("ok")
    """)


@pytest.mark.slow
def test_fifty_processes_load_all_four_fmus_and_exit_cleanly(bare_python, project_fmus, tmp_path):
    script = tmp_path / "load_all.py"
    script.write_text(LOAD_ALL)
    fmus = [str(project_fmus / f"{n}.fmu") for n in FMUS]
    codes = []
    running = []
    for i in range(50):
        running.append(subprocess.Popen([str(bare_python), str(script), *fmus], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=clean_env()))
        if len(running) == 2 or i == 49:
            for p in running:
                out, err = p.communicate(timeout=300)
                codes.append((p.returncode, out.strip(), err[-500:]))
            running = []
    bad = [c for c in codes if c[0] != 0 or c[1] != "ok"]
    assert not bad, f"{len(bad)} of 50 processes failed: {bad[:3]}"


SEQUENCE = textwrap.dedent("""\
    import json, sys
    import numpy as np
    from fmpy import read_model_description, simulate_fmu

    def signal(fmu):
        md = read_model_description(fmu)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        if not inputs:
            return None
        t = np.arange(401) * 0.0025
        sig = {"u": np.where(t >= 0.1, 1.0, 0.0), "x_ref": 1e-3 * t, "v_ref": 1e-3 + 0 * t, "x_meas": 0.5e-3 * t}
        return np.array(list(zip(t, *[sig.get(n, 0 * t) for n in inputs])),
                        dtype=[("time", float)] + [(n, float) for n in inputs])

    out = []
    for fmu in sys.argv[1:]:
        res = simulate_fmu(fmu, stop_time=1.0, step_size=0.0025, output_interval=0.0025, input=signal(fmu))
        out.append({n: res[n].tolist() for n in res.dtype.names})
    print(json.dumps(out))
    """)


@pytest.mark.slow
def test_any_sequence_of_simulate_fmu_calls_works_without_pztsim(bare_python, project_fmus, tmp_path):
    """Every ordered pair of FMUs (and each FMU after itself) follows once in one process; each result equals
    that FMU's result alone.  fmpy deletes each FMU's unpacked folder after its run."""
    names = list(FMUS)
    order = [0, 0, 1, 1, 2, 2, 3, 3, 0, 2, 0, 3, 1, 3, 2, 1, 0]  # holds every ordered pair (a, b) once
    pairs = {(order[i], order[i + 1]) for i in range(len(order) - 1)}
    assert len(pairs) == 16
    script = tmp_path / "sequence.py"
    script.write_text(SEQUENCE)
    fmus = [str(project_fmus / f"{names[i]}.fmu") for i in order]
    proc = subprocess.run([str(bare_python), str(script), *fmus], capture_output=True, text=True, cwd=tmp_path,
                          env=clean_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    first = {}
    for i, res in zip(order, results):
        if i not in first:
            first[i] = res
        for col, values in res.items():
            np.testing.assert_array_equal(values, first[i][col], err_msg=f"{names[i]}.{col}")
            assert np.all(np.isfinite(values))


# --- reproducible builds and what validate checks ----------------------------------------------------------------
def test_two_builds_give_identical_bytes_and_a_content_guid(project_fmus, tmp_path):
    from conftest import build_fmus

    again = build_fmus(tmp_path / "again")
    for name in FMUS:
        a = (project_fmus / f"{name}.fmu").read_bytes()
        b = (again / f"{name}.fmu").read_bytes()
        assert a == b, name
        with zipfile.ZipFile(project_fmus / f"{name}.fmu") as z:
            infos = z.infolist()
            entries = {i.filename: z.read(i.filename) for i in infos}
        assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
        assert {(i.external_attr >> 16) & 0o777 for i in infos} == {0o644}
        from fmpy import read_model_description

        md = read_model_description(str(project_fmus / f"{name}.fmu"))
        assert md.guid == content_guid(entries)
        assert md.defaultExperiment.stopTime and md.defaultExperiment.tolerance
        assert not any(n.endswith((".pyc", ".c")) or "__pycache__" in n for n in entries)


def test_model_descriptions_have_display_units_and_integer_counts(project_fmus):
    from fmpy import read_model_description

    md = read_model_description(str(project_fmus / "PZTStage.fmu"))
    m = next(u for u in md.unitDefinitions if u.name == "m")
    assert {d.name: d.factor for d in m.displayUnits} == {"mm": 1000.0, "um": 1e6}
    var = {v.name: v for v in md.modelVariables}
    assert var["substeps"].type == "Integer" and var["x"].displayUnit == "mm" and var["z"].displayUnit == "um"
    traj = {v.name: v for v in read_model_description(str(project_fmus / "TrajectoryGenerator.fmu")).modelVariables}
    assert traj["moving"].type == "Integer"


def test_validate_checks_reproducibility_and_the_new_rules(project_fmus, tmp_path):
    from pztsim.fmu.validate import validate

    assert all(p == [] for p in validate([project_fmus]).values())
    src = project_fmus / "PZTStage.fmu"
    bad = tmp_path / "PZTStage.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = data.replace(b' stopTime="2.0"', b"")
            zout.writestr(info.filename, data)  # today's date, the mode zipfile gives
    problems = " | ".join(validate([bad])[bad])
    for expected in ("GUID", "date", "stopTime"):
        assert expected in problems, problems


# --- fmu-manipulation-toolbox ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(FMUS))
def test_fmutool_check_passes(project_fmus, name, tmp_path):
    fmutool = Path(sys.executable).with_name("fmutool")
    if not fmutool.exists():
        pytest.skip("fmu-manipulation-toolbox is not installed (pip install fmu-manipulation-toolbox)")
    proc = subprocess.run([str(fmutool), "-input", str(project_fmus / f"{name}.fmu"), "-check"], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text[-3000:]
    assert "seems to be compliant with FMI-2.0" in text and "No semantic error" in text, text[-3000:]
    assert not re.search(r"^(ERROR|WARNING)", text, re.M), text[-3000:]


def test_readme_fmpy_recipe_runs_as_written(project_fmus, tmp_path):
    """README "In fmpy, step by step": the CLI recipe, with an activated virtual environment (``python`` is
    this environment's)."""
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    shutil.copy(project_fmus / "PZTStage.fmu", fmus)
    (tmp_path / "u.csv").write_text("time,u\n0,0\n0.1,0\n0.1,1\n1,1\n")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run(["python", "-m", "fmpy", "simulate", "fmus/PZTStage.fmu", "--stop-time", "1",
                           "--input-file", "u.csv", "--start-values", "x0", "0.001", "--output-file", "plant.csv"],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = np.genfromtxt(tmp_path / "plant.csv", delimiter=",", names=True)
    assert data["x_true"][0] == pytest.approx(0.001) and data["x_true"][-1] > 0.0011
