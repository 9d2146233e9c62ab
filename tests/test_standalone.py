"""Every FMU runs without pztsim: through plain fmpy (its CLI and ``fmpy.simulate_fmu`` with an input signal)
in a fresh virtual environment that has only fmpy, pythonfmu, numpy and scipy (and their own
dependencies), and the plant runs in a C host that is not Python at all (tests/test_native.py has more
of those).

The fresh environment is created once per test session (``python -m venv`` + pip, the same versions as
this environment's).  Its interpreter is run from a temporary folder with PYTHONPATH removed, and the
tests prove that neither pztsim nor the FMUs' helper packages are importable there: whatever the FMUs
run, they bring in their resources/.
"""

import json
import os
import re
import subprocess
import sys
import sysconfig
import textwrap
import zipfile

import numpy as np
import pytest

from conftest import HOST_PACKAGES, clean_env as _clean_env, compile_c_host  # noqa: F401 (bare_python: conftest)
from pztsim.registry import FMUS

# a fresh virtual environment (~20 s) and a compiled C host
pytestmark = [pytest.mark.fmu, pytest.mark.slow]

T_END, H = 1.0, 0.0025

# One input signal per input name of the project's FMUs (anything else: 0).  The plant gets a step of
# 1 V at 0.1 s (above its break-away voltage), a controller a ramp reference and a lagging measurement.
SIGNALS = textwrap.dedent("""\
    import numpy as np

    def signals(t):
        return {"u": np.where(t >= 0.1, 1.0, 0.0), "F_ext": 0.0 * t, "x_ref": 1e-3 * t, "v_ref": 1e-3 + 0.0 * t,
                "a_ref": 0.0 * t, "x_meas": 0.5e-3 * t}
    """)

SIMULATE = SIGNALS + textwrap.dedent("""\
    import json, sys
    from fmpy import read_model_description, simulate_fmu

    fmu, out, t_end, h = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    md = read_model_description(fmu)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    t = np.arange(int(round(t_end / h)) + 1) * h
    sig = signals(t)
    signal = None
    if inputs:
        signal = np.array(list(zip(t, *[sig.get(n, 0.0 * t) for n in inputs])),
                          dtype=[("time", np.float64)] + [(n, np.float64) for n in inputs])
    res = simulate_fmu(fmu, stop_time=t_end, step_size=h, output_interval=h, input=signal)
    np.save(out, res)
    # where the slave's Python came from: the FMU's resources/, never this environment's site-packages
    # (the FMUs' own packages have names of their own: pztctl_<FMU>_<hash>, pztsim/fmu/build.py isolate_packages)
    mods = {m: next((getattr(mod, "__file__", None) for name, mod in list(sys.modules.items())
                     if name == m or (name.startswith(m + "_") and "." not in name)), None)
            for m in ("pythonfmu", "pztstage_model", "pztctl")}
    print(json.dumps(mods))
    """)


def run_bare(py, args, cwd, **kw):
    return subprocess.run([str(py), *map(str, args)], capture_output=True, text=True, cwd=cwd, env=_clean_env(),
                          timeout=600, **kw)


def test_bare_environment_has_no_pztsim(bare_python, tmp_path):
    for module in ("pztsim", "pztstage_model", "pztctl"):
        proc = run_bare(bare_python, ["-c", f"import {module}"], tmp_path)
        assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr, (module, proc.stderr)
    proc = run_bare(bare_python, ["-m", "pip", "list", "--format=json"], tmp_path)
    installed = {p["name"].lower() for p in json.loads(proc.stdout)}
    assert set(HOST_PACKAGES) <= installed
    assert "pztsim" not in installed and "libcosimpy" not in installed


@pytest.mark.parametrize("name", list(FMUS))
def test_fmpy_cli_simulates_the_fmu_in_the_bare_environment(bare_python, project_fmus, tmp_path, name):
    fmu = project_fmus / f"{name}.fmu"
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    args = ["-m", "fmpy", "simulate", fmu, "--stop-time", T_END, "--output-interval", H,
            "--output-file", tmp_path / "out.csv"]
    if inputs:
        t = np.arange(int(round(T_END / H)) + 1) * H
        ns = {}
        exec(SIGNALS, ns)
        sig = ns["signals"](t)
        table = np.column_stack([t] + [sig.get(n, 0.0 * t) for n in inputs])
        np.savetxt(tmp_path / "in.csv", table, delimiter=",", header=",".join(["time", *inputs]), comments="")
        args += ["--input-file", tmp_path / "in.csv"]
    proc = run_bare(bare_python, args, tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    header = (tmp_path / "out.csv").read_text().splitlines()[0].replace('"', "").split(",")
    data = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert header[0] == "time" and set(outputs) <= set(header)
    assert data.shape[0] == int(round(T_END / H)) + 1
    assert np.all(np.isfinite(data))


def _simulate(py, fmu, out, cwd):
    script = cwd / "simulate.py"
    script.write_text(SIMULATE)
    proc = subprocess.run([str(py), str(script), str(fmu), str(out), str(T_END), str(H)], capture_output=True,
                          text=True, cwd=cwd, env=_clean_env(), timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return np.load(out), json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", list(FMUS))
def test_simulate_fmu_with_an_input_signal_matches_the_project_environment(bare_python, project_fmus, tmp_path,
                                                                           name):
    """fmpy.simulate_fmu in the bare environment gives exactly what it gives here, using the FMU's own
    bundled Python (pythonfmu and the helper package from its resources/)."""
    fmu = project_fmus / f"{name}.fmu"
    bare, where = _simulate(bare_python, fmu, tmp_path / "bare.npy", tmp_path)
    here, _ = _simulate(sys.executable, fmu, tmp_path / "here.npy", tmp_path)
    assert bare.dtype.names == here.dtype.names and len(bare) == int(round(T_END / H)) + 1
    for col in bare.dtype.names:
        np.testing.assert_allclose(bare[col], here[col], rtol=1e-12, atol=1e-15, err_msg=col)
    assert where["pythonfmu"] and "/resources/pythonfmu/" in where["pythonfmu"], where
    helper = "pztstage_model" if name == "PZTStage" else "pztctl"
    assert where[helper] and re.search(rf"/resources/{helper}_{name}_[0-9a-f]+/", where[helper]), where
    if name == "PZTStage":  # the step of 1 V moves the slide forward; before it, at rest at x0 = 0
        assert np.all(bare["x_true"][bare["time"] < 0.1] == 0.0)
        assert bare["x_true"][-1] > 1e-4


# --- a host that is not Python ---------------------------------------------------------------------------

C_HOST = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *Comp;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} Callbacks;

static void logger(void *env, const char *name, int status, const char *cat, const char *msg, ...)
{
    fprintf(stderr, "[%s status=%d] %s\n", name, status, msg);
}

/* usage: host BINARY.so RESOURCE_URI GUID VR_U VR_X_TRUE STEPS */
int main(int argc, char **argv)
{
    void *so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!so) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    Comp (*inst)(const char *, int, const char *, const char *, const Callbacks *, int, int) = dlsym(so, "fmi2Instantiate");
    int (*setup)(Comp, int, double, double, int, double) = dlsym(so, "fmi2SetupExperiment");
    int (*enter)(Comp) = dlsym(so, "fmi2EnterInitializationMode");
    int (*leave)(Comp) = dlsym(so, "fmi2ExitInitializationMode");
    int (*setReal)(Comp, const unsigned *, size_t, const double *) = dlsym(so, "fmi2SetReal");
    int (*getReal)(Comp, const unsigned *, size_t, double *) = dlsym(so, "fmi2GetReal");
    int (*doStep)(Comp, double, double, int) = dlsym(so, "fmi2DoStep");
    int (*term)(Comp) = dlsym(so, "fmi2Terminate");
    void (*freeInst)(Comp) = dlsym(so, "fmi2FreeInstance");
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Comp c = inst("plant", 1, argv[3], argv[2], &cb, 0, 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
    unsigned vr_u = (unsigned)atoi(argv[4]), vr_x = (unsigned)atoi(argv[5]);
    int n = atoi(argv[6]);
    double h = 0.0025, u = 1.0, x;
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || leave(c)) { fprintf(stderr, "initialization failed\n"); return 5; }
    for (int k = 0; k < n; ++k) {
        if (setReal(c, &vr_u, 1, &u) || doStep(c, k * h, h, 1) || getReal(c, &vr_x, 1, &x)) {
            fprintf(stderr, "step %d failed\n", k); return 6;
        }
        printf("%.17g\n", x);
    }
    term(c);
    freeInst(c);
    return 0;
}
"""


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    return compile_c_host(tmp_path_factory.mktemp("c_host"), C_HOST, "-ldl")


def _plant_binary(project_fmus, tmp_path):
    from fmpy import read_model_description

    fmu = project_fmus / "PZTStage.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "PZTStage")
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    so = tmp_path / "PZTStage" / "binaries" / "linux64" / "PZTStage.so"
    uri = (tmp_path / "PZTStage" / "resources").as_uri()
    return so, uri, md.guid, vr


@pytest.mark.parametrize("python", ["its-own", "preloaded"])
def test_c_host_runs_the_plant_like_its_plain_model(c_host, project_fmus, tmp_path, python):
    """A host that is not Python: the FMU brings up a Python of its own (pythonfmu's binary links none), or
    uses the libpython a host put into the process (LD_PRELOAD, not started: the FMU sets its home and
    starts it); the result equals the plain model class stepped directly."""
    env = {"PATH": "/usr/bin:/bin"}
    if python == "preloaded":
        if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
            pytest.skip("this Python has no shared libpython")
        env["LD_PRELOAD"] = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    so, uri, guid, vr = _plant_binary(project_fmus, tmp_path)
    n = 200
    proc = subprocess.run([str(c_host), str(so), uri, guid, str(vr["u"]), str(vr["x_true"]), str(n)],
                          capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    x = np.array([float(s) for s in proc.stdout.split()])
    from pztstage_model.model import PZTStageModel
    from pztstage_model.presets import DEFAULTS

    model = PZTStageModel(**DEFAULTS)
    model.reset(0.0)
    expected = []
    for _ in range(n):
        model.u = 1.0
        model.step(H)
        expected.append(model.x)
    assert x[-1] > 1e-4
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-15)
