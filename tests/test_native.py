"""Issue 23: the FMUs' native part (fmu_common/native/fmi2_status_shim.c, built by pztsim/fmu/native.py) in hosts
that are not Python, in other Pythons, and under misuse.

- a C host in an empty environment (``env -i PATH=/usr/bin:/bin``) loads, steps and frees every FMU: the
  FMU brings up its own Python; PZTSIM_LIBPYTHON picks another CPython 3.10-3.13, which gives the same
  numbers; outside that range, or none at all: NULL and one logged line;
- OSP libcosim's C library, driven from a C program in the same empty environment, runs the exported
  x_cubic_5mms_jacobi FAT loop: every step ok, max |e| <= 10 um;
- every form of resource URI FMI 2.0 allows is decoded; the rest, a missing resources folder and a wrong
  GUID are refused with one logged line; a handle that is not a live instance is fmi2Error, never a crash;
- a non-finite input keeps every step refused; repeated fmpy.simulate_fmu calls stay flat in memory;
- the build needs the shim (a clear error without a compiler, marked FMUs that validate refuses with
  --allow-missing-shim; a compiler for another platform is not taken); the win64 shim loads under wine;
- fmpy hosts on the other CPythons present (slow: virtual environments), valgrind (slow).

The C hosts are in tests/native/.  FMUs are loaded in subprocesses wherever a crash is what is tested.
"""

import json
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
import urllib.parse
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from conftest import ROOT, clean_env, compile_c_host
from pztsim.fmu import native
from pztsim.fmu.build import GUID_RESOURCE
from pztsim.registry import FMUS
from pztsim.errors import FmuError
from pztsim.fmi import FmuInstance, FmuModel

pytestmark = pytest.mark.fmu

NATIVE = ROOT / "tests" / "native"
EMPTY_ENV = {"PATH": "/usr/bin:/bin"}  # env -i PATH=/usr/bin:/bin
PYENV = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
UM = 1e-6


class Unpacked(NamedTuple):
    name: str
    folder: Path
    so: Path
    uri: str
    guid: str
    vr_out: int  # a Real output


def _unpack(fmu: Path, folder: Path) -> Unpacked:
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    md = read_model_description(str(fmu))
    out = next(v for v in md.modelVariables if v.causality == "output" and v.type == "Real")
    name = md.coSimulation.modelIdentifier
    return Unpacked(name, folder, folder / "binaries" / "linux64" / f"{name}.so", (folder / "resources").as_uri(),
                    md.guid, out.valueReference)


@pytest.fixture(scope="module")
def unpacked(project_fmus, tmp_path_factory) -> dict:
    where = tmp_path_factory.mktemp("unpacked")
    return {name: _unpack(project_fmus / f"{name}.fmu", where / name) for name in FMUS}


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_c_host(tmp_path_factory.mktemp("host"), (NATIVE / "host.c").read_text(), "-ldl", "-lm")


def run_host(host, *args, env=None, timeout=120):
    return subprocess.run([str(host), *map(str, args)], capture_output=True, text=True, env=env or EMPTY_ENV,
                          timeout=timeout)


def logged(stderr: str) -> list[str]:
    return re.findall(r"^\[log status=(\d)\] (.*)$", stderr, re.M)


def assert_refused(proc, match):
    """fmi2Instantiate returned NULL and logged exactly one line, an error matching ``match``."""
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "NULL", proc.stdout + proc.stderr
    lines = logged(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0][0] == "3" and re.search(match, lines[0][1]), lines[0]


def _libpython(minor: int) -> Path | None:
    found = sorted(PYENV.glob(f"3.{minor}.*/lib/libpython3.{minor}.so.1.0"))
    return found[-1] if found else None


# --- a host that is not Python ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(FMUS))
def test_c_host_in_an_empty_environment_runs_every_fmu(host, unpacked, name):
    """No libpython preloaded, no PYTHONHOME, no PYTHONPATH: the FMU finds a Python and starts it."""
    u = unpacked[name]
    proc = run_host(host, "run", u.so, u.uri, u.guid, u.vr_out, 40)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().endswith("ok") and not logged(proc.stderr), proc.stderr[-3000:]
    mapped = re.findall(r"^libpython (.*)$", proc.stdout, re.M)
    assert len(mapped) == 1, proc.stdout
    recorded = native.build_libpython()  # the one `pztsim build` ran with comes first
    if recorded:
        assert os.path.realpath(mapped[0]) == os.path.realpath(recorded)


def _last_x(proc):
    return float(re.search(r"^last (\S+)$", proc.stdout, re.M).group(1))


@pytest.mark.parametrize("minor", [10, 11, 12, 13])
def test_pztsim_libpython_selects_the_python_and_the_plant_moves_the_same(host, unpacked, minor):
    lib = _libpython(minor)
    if lib is None:
        pytest.skip(f"no CPython 3.{minor} shared library under {PYENV}")
    u = unpacked["PZTStage"]
    from fmpy import read_model_description

    vr = {v.name: v.valueReference for v in read_model_description(str(u.folder / "modelDescription.xml")).modelVariables}
    args = ["run", u.so, u.uri, u.guid, vr["x_true"], 200, vr["u"], 1.0]  # 1 V: above the break-away voltage
    base = run_host(host, *args)
    proc = run_host(host, *args, env=dict(EMPTY_ENV, PZTSIM_LIBPYTHON=str(lib)))
    assert base.returncode == 0 and proc.returncode == 0, proc.stderr[-3000:] + base.stderr[-3000:]
    assert re.findall(r"^libpython (.*)$", proc.stdout, re.M) == [os.path.realpath(lib)]
    assert _last_x(base) > 1e-5  # it moved
    assert _last_x(proc) == _last_x(base)  # the same IEEE arithmetic in every CPython


@pytest.mark.parametrize("minor", [9, 14])
def test_a_python_outside_3_10_to_3_13_is_refused(host, unpacked, minor):
    lib = _libpython(minor)
    if lib is None:
        pytest.skip(f"no CPython 3.{minor} shared library under {PYENV}")
    u = unpacked["PZTStage"]
    proc = run_host(host, "instantiate", u.so, u.uri, u.guid, env=dict(EMPTY_ENV, PZTSIM_LIBPYTHON=str(lib)))
    assert_refused(proc, rf"no usable Python: .*CPython 3\.{minor}\.\d+, outside the supported 3\.10 to 3\.13")
    # the same library already in the process (preloaded, not started): the FMU does not use it
    proc = run_host(host, "instantiate", u.so, u.uri, u.guid, env=dict(EMPTY_ENV, LD_PRELOAD=str(lib)))
    assert_refused(proc, rf"the Python in this process is CPython 3\.{minor}\.\d+, outside the supported 3\.10 to 3\.13")


@pytest.mark.parametrize("lib, match", [("/nonexistent/libpython3.11.so.1.0", r"PZTSIM_LIBPYTHON=/nonexistent/.*"
                                                                               r"cannot open shared object file"),
                                        ("libm.so.6", r"libm\.so\.6: not a CPython library")],
                         ids=["missing", "not-python"])
def test_no_usable_python_is_refused(host, unpacked, lib, match):
    u = unpacked["PZTStage"]
    proc = run_host(host, "instantiate", u.so, u.uri, u.guid, env=dict(EMPTY_ENV, PZTSIM_LIBPYTHON=lib))
    assert_refused(proc, r"fmi2Instantiate: no usable Python: none in this process, and no CPython 3\.10 to 3\.13 "
                         r"library found .*" + match)


# --- libcosim's C library from a C program ----------------------------------------------------------------
def test_libcosimc_runs_the_exported_fat_loop_from_a_c_program(project_fmus, tmp_path):
    try:
        import libcosimpy
    except ImportError:
        pytest.skip("libcosimpy is not installed (the test extra: pip install -e '.[test]')")
    libcosimc = Path(libcosimpy.__file__).parent / "libcosimc" / "libcosimc.so"
    from pztsim.cli import main
    from pztsim.scenario import load_scenario

    ssp = tmp_path / "F.ssp"
    scenario = ROOT / "scenarios" / "x_cubic_5mms_jacobi.toml"  # the loop with the feedback that holds a step of delay
    assert main(["export-ssp", str(scenario), "--label", "fat", "--out", str(ssp), "--fmu-dir", str(project_fmus)]) == 0
    prog = compile_c_host(tmp_path, (NATIVE / "cosim_fat.c").read_text(), "-ldl", "-lm")
    n = load_scenario(scenario).n_steps
    proc = subprocess.run([str(prog), str(libcosimc), str(ssp), str(n), "fat", "e"], capture_output=True, text=True,
                          env=EMPTY_ENV, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    out = dict(line.split(" ", 1) for line in proc.stdout.split("\n")[:2])
    assert int(out["steps"]) == n and n > 1000
    assert 1 * UM < float(out["max_abs"]) <= 10 * UM  # the loop tracks the 5 mm/s cubic within 10 um


# --- resource URIs, resources, GUID -----------------------------------------------------------------------
def _encode_all(path: str) -> str:
    """Every byte of the path but '/' as %XX (upper and lower case alternating)."""
    out = []
    for i, b in enumerate(path.encode()):
        out.append("/" if b == ord("/") else (f"%{b:02X}" if i % 2 else f"%{b:02x}"))
    return "".join(out)


URI_FORMS = {
    "file-three-slashes": lambda p: "file://" + urllib.parse.quote(p),
    "file-one-slash": lambda p: "file:" + urllib.parse.quote(p),
    "localhost": lambda p: "file://localhost" + urllib.parse.quote(p),
    "upper-case-scheme-and-host": lambda p: "FILE://LocalHost" + urllib.parse.quote(p),
    "every-byte-encoded": lambda p: "file://" + _encode_all(p),
    "trailing-slash": lambda p: "file://" + urllib.parse.quote(p) + "/",
}


@pytest.fixture(scope="module")
def awkward_plant(project_fmus, tmp_path_factory):
    """The plant unpacked into a folder whose name needs percent-encoding (space, non-ASCII, '#', '%')."""
    return _unpack(project_fmus / "PZTStage.fmu", tmp_path_factory.mktemp("uri") / "tmpé dir #1 100%")


@pytest.mark.parametrize("form", list(URI_FORMS))
def test_every_resource_uri_form_of_fmi2_is_decoded(host, awkward_plant, form):
    u = awkward_plant
    uri = URI_FORMS[form](str(u.folder / "resources"))
    proc = run_host(host, "run", u.so, uri, u.guid, u.vr_out, 2)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), (uri, proc.stderr[-3000:])


def _folder_named(parent: Path, name: str, src: Path) -> Path:
    target = parent / name
    if not target.exists():
        shutil.copytree(src, target)
    return target


BAD_URIS = [
    ("http", lambda r, t: "http://localhost" + r.as_posix(), r"expected a file: URI"),
    ("remote-host", lambda r, t: "file://fileserver" + r.as_posix(), r'the host "fileserver" in the URI: only local'),
    ("relative", lambda r, t: "file:resources", r"expected an absolute path"),
    ("bad-escape", lambda r, t: r.as_uri() + "%zz", r"'%' not followed by two hexadecimal digits"),
    ("query", lambda r, t: r.as_uri() + "?version=2", r"a query or fragment \('\?'\)"),
    ("nul", lambda r, t: r.as_uri() + "%00x", r"%00 \(a NUL character\)"),
    ("not-utf8", lambda r, t: r.as_uri() + "%FF", r"the decoded path is not UTF-8"),
    ("missing-folder", lambda r, t: (t / "nowhere" / "resources").as_uri(), r"resources folder .*nowhere/resources .*"
                                                                            r"does not exist"),
    ("not-resources", lambda r, t: (r.parent / "binaries").as_uri(), r"slavemodule\.txt is missing or empty"),
    ("literal-%20", lambda r, t: (_folder_named(t, "a%20b", r) ).as_uri(), r'holds "%20", which pythonfmu'),
]


@pytest.mark.parametrize("make, match", [(m, x) for _, m, x in BAD_URIS], ids=[i for i, _, _ in BAD_URIS])
def test_a_bad_resource_uri_is_refused_with_one_line(host, unpacked, tmp_path, make, match):
    u = unpacked["PZTStage"]
    uri = make(u.folder / "resources", tmp_path)
    proc = run_host(host, "instantiate", u.so, uri, u.guid)
    assert_refused(proc, r"^fmi2Instantiate: .*" + match)


def test_missing_resources_folder_is_refused(host, project_fmus, tmp_path):
    u = _unpack(project_fmus / "PIDController.fmu", tmp_path / "pid")
    shutil.rmtree(u.folder / "resources")
    proc = run_host(host, "instantiate", u.so, u.uri, u.guid)
    assert_refused(proc, r"the resources folder .*/pid/resources .*does not exist: unpack the whole FMU")


def test_a_missing_guid_file_is_refused(host, project_fmus, tmp_path):
    u = _unpack(project_fmus / "PIDController.fmu", tmp_path / "pid")
    (u.folder / GUID_RESOURCE).unlink()
    proc = run_host(host, "instantiate", u.so, u.uri, u.guid)
    assert_refused(proc, r"cannot read .*resources/fmu_guid\.txt: the GUID cannot be checked")


def test_a_wrong_guid_is_refused(host, unpacked):
    u = unpacked["FATController"]
    wrong = "{00000000-0000-0000-0000-000000000000}"
    proc = run_host(host, "instantiate", u.so, u.uri, wrong)
    assert_refused(proc, rf'fmuGUID "{re.escape(wrong)}" is not this FMU\'s GUID "{re.escape(u.guid)}"')
    assert run_host(host, "instantiate", u.so, u.uri, u.guid).stdout.strip() == "instance"


def test_a_non_ascii_tmpdir_runs_in_fmpy(project_fmus, tmp_path):
    """fmpy unpacks into TMPDIR and passes a percent-encoded URI (before the shim: exit 139, no message)."""
    tmp = tmp_path / "tmpé"
    tmp.mkdir()
    code = ("import sys, numpy as np; from fmpy import simulate_fmu; "
            "r = simulate_fmu(sys.argv[1], stop_time=0.05, step_size=0.0025); print(np.isfinite(r['x']).all())")
    proc = subprocess.run([sys.executable, "-c", code, str(project_fmus / "PZTStage.fmu")], capture_output=True,
                          text=True, env=dict(os.environ, TMPDIR=str(tmp)), timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "True", proc.stderr[-3000:]


# --- instance handles -------------------------------------------------------------------------------------
def test_a_handle_that_is_not_a_live_instance_is_an_error_not_a_crash(host, unpacked):
    a, b = unpacked["PZTStage"], unpacked["TrajectoryGenerator"]
    proc = run_host(host, "handles", a.so, a.uri, a.guid, b.so, b.uri, b.guid)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = dict(line.rsplit(" ", 1) for line in proc.stdout.splitlines() if " " in line)
    assert result == {"null": "3", "made-up": "3", "freed": "3", "double-free": "survived", "reused": "0",
                      "stale-while-another-lives": "3", "other-fmus-handle": "3"}, proc.stdout
    assert proc.stdout.splitlines()[-1] == "survived"
    refusals = [line for line in proc.stderr.splitlines() if "refused" in line]
    assert len(refusals) == 6, proc.stderr  # one line per misuse
    assert re.search(r"PZTStage\.so: fmi2DoStep\(NULL\) refused: no instance", refusals[0])
    for line in refusals[1:]:
        assert re.search(r"PZTStage\.so: fmi2(DoStep|FreeInstance)\(0x[0-9a-f]+\) refused: not a live instance of "
                         r"this FMU \(freed, or not returned by its fmi2Instantiate\)", line), line


NULL_ARRAYS_SCRIPT = textwrap.dedent("""\
    import ctypes, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
    from fmpy.logging import addLoggerProxy

    d = extract(sys.argv[1])
    md = read_model_description(d)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="null")
    lines = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: lines.append(msg.decode()))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(cb))
    fmu.instantiate(loggingOn=False, callbacks=cb)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    c, vr, R = fmu.component, (ctypes.c_uint32 * 1)(0), ctypes.c_double
    calls = {
        "getReal vr": lambda: fmu.dll.fmi2GetReal(c, None, 1, (R * 1)()),
        "getReal value": lambda: fmu.dll.fmi2GetReal(c, vr, 1, None),
        "setReal vr": lambda: fmu.dll.fmi2SetReal(c, None, 1, (R * 1)(0.0)),
        "setReal value": lambda: fmu.dll.fmi2SetReal(c, vr, 1, None),
        "getInteger value": lambda: fmu.dll.fmi2GetInteger(c, vr, 1, None),
        "setInteger vr": lambda: fmu.dll.fmi2SetInteger(c, None, 1, (ctypes.c_int * 1)(0)),
        "getBoolean value": lambda: fmu.dll.fmi2GetBoolean(c, vr, 1, None),
        "setBoolean vr": lambda: fmu.dll.fmi2SetBoolean(c, None, 1, (ctypes.c_int * 1)(0)),
        "getString value": lambda: fmu.dll.fmi2GetString(c, vr, 1, None),
        "setString vr": lambda: fmu.dll.fmi2SetString(c, None, 1, (ctypes.c_char_p * 1)(b"")),
        "getRealStatus value": lambda: fmu.dll.fmi2GetRealStatus(c, 0, None),
        "getBooleanStatus value": lambda: fmu.dll.fmi2GetBooleanStatus(c, 0, None),
        "getReal nothing": lambda: fmu.dll.fmi2GetReal(c, None, 0, None),  # nvr = 0: nothing to read, allowed
    }
    for name, call in calls.items():
        n = len(lines)
        print(name, call(), "|".join(lines[n:]), sep="; ", flush=True)
    fmu.doStep(0.0, 0.0025)  # the instance still works
    print("stepped", fmu.getReal([md.modelVariables[0].valueReference]))
    fmu.terminate()
    fmu.freeInstance()
    print("survived")
""")


@pytest.mark.parametrize("name", ["PZTStage", "FATController"])
def test_a_null_array_is_an_error_not_a_crash(project_fmus, tmp_path, name):
    """FMI 2.0 requires vr[] and value[] when nvr > 0; given NULL, pythonfmu's binary wrote through it (exit 139
    in the host, found by a misuse hunt): the shim refuses each with fmi2Error and one line naming the array."""
    script = tmp_path / "null_arrays.py"
    script.write_text(NULL_ARRAYS_SCRIPT)
    proc = subprocess.run([sys.executable, str(script), str(project_fmus / f"{name}.fmu")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stdout, proc.stderr[-3000:])
    out = proc.stdout.splitlines()
    assert out[-1] == "survived" and out[-2].startswith("stepped"), proc.stdout
    for line in out[:-3]:
        call, status, log = line.split("; ", 2)
        array = call.split()[1]
        assert status == "3", line  # fmi2Error
        assert re.fullmatch(rf"fmi2{call.split()[0][0].upper() + call.split()[0][1:]}: refused: {array} is NULL.*",
                            log), line
    assert out[-3].split("; ")[1] == "0", out[-3]  # nvr = 0 with NULL arrays: fmi2OK


FREE_RACE_SCRIPT = textwrap.dedent("""\
    import ctypes, sys, threading, time
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu = sys.argv[1]
    md = read_model_description(fmu)
    unzipped = extract(fmu)
    vr_u = next(v.valueReference for v in md.modelVariables if v.name == "u")
    outcomes = []
    for rep in range(8):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="race")
        s.instantiate(loggingOn=False)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()

        def stepper():
            for k in range(100000):
                try:
                    s.fmi2SetReal(s.component, (ctypes.c_uint * 1)(vr_u), 1, (ctypes.c_double * 1)(1.0))
                    s.fmi2DoStep(s.component, k * 0.0025, 0.0025, 0)
                except Exception:
                    outcomes.append("refused after the free")
                    return
            outcomes.append("never freed")

        thread = threading.Thread(target=stepper)
        thread.start()
        time.sleep(0.01 + 0.003 * rep)
        s.fmi2FreeInstance(s.component)
        thread.join()
    print(sorted(set(outcomes)))
""")


def test_freeing_an_instance_while_another_thread_steps_it_does_not_crash(project_fmus, tmp_path):
    """FMI forbids concurrent calls on one instance, but a host that frees an instance while another thread is
    inside its fmi2DoStep must not crash (the hunt: SIGSEGV in 5 of 8 runs, a malloc abort): the shim counts every
    call busy on its instance, and fmi2FreeInstance waits for it; the stepping thread's next call is refused."""
    script = tmp_path / "free_race.py"
    script.write_text(FREE_RACE_SCRIPT)
    proc = subprocess.run([sys.executable, str(script), str(project_fmus / "PZTStage.fmu")], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, (proc.returncode, proc.stdout[-500:], proc.stderr[-2000:])
    assert proc.stdout.strip().splitlines()[-1] == "['refused after the free']", proc.stdout


# --- non-finite inputs ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, variable", [("PIDController", "x_meas"), ("FATController", "x_ref"),
                                            ("PZTStage", "u")])
def test_a_non_finite_input_keeps_every_step_refused(project_fmus, name, variable):
    inst = FmuInstance(FmuModel(project_fmus / f"{name}.fmu"), "nan")
    inst.instantiate(0.0)
    try:
        inst.exit_initialization()
        inst.set({variable: math.nan})
        for _ in range(3):  # the same step, refused every time while the input stays NaN
            with pytest.raises(FmuError, match=rf"fmi2DoStep failed with status (discard|error).*input {variable} "
                                               r"is not finite \(nan\) at t = 0\.0 s; step refused"):
                inst.do_step(0.0, 0.0025)
        inst.set({variable: 0.0})
        inst.do_step(0.0, 0.0025)
        outputs = inst.get([v for v in inst.names("output") if inst.model.variables[v].type == "Real"])
        assert all(math.isfinite(v) for v in outputs.values()), outputs
    finally:
        inst.close()


# --- misuse found by a hunt (2026-12-25): each was a silently wrong run or a raw exception -------------------------
@contextmanager
def _instance(project_fmus, name, parameters=None, start=0.0):
    """An instantiated project FMU, closed after the block."""
    inst = FmuInstance(FmuModel(project_fmus / f"{name}.fmu"), "misuse")
    inst.instantiate(start, parameters)
    try:
        yield inst
    finally:
        inst.close()


def _refused_at_initialization(project_fmus, name, parameters, match):
    with _instance(project_fmus, name, parameters) as inst, pytest.raises(FmuError, match=match):
        inst.exit_initialization()


@pytest.mark.parametrize("name", ["PZTStage", "PIDController"])
def test_debug_logging_takes_the_fmus_own_categories_only(project_fmus, name):
    """fmi2SetDebugLogging accepted any category, a NULL one and a NULL array (the hunt's finding): the shim refuses
    a name that is not one of modelDescription.xml's LogCategories (resources/log_categories.txt), naming them,
    and keeps loggingOn as it was; the FMU's own names (and none) are fmi2OK."""
    import ctypes

    from fmpy.fmi1 import FMICallException

    with zipfile.ZipFile(project_fmus / f"{name}.fmu") as z:
        listed = re.findall(r'<Category name="([^"]+)"', z.read("modelDescription.xml").decode())
        assert z.read("resources/log_categories.txt").decode().split() == listed and "logAll" in listed
    with _instance(project_fmus, name) as inst:
        def debug(categories, n=None):
            array = (ctypes.c_char_p * len(categories))(*[c and c.encode() for c in categories]) if categories else None
            return inst._fmu.fmi2SetDebugLogging(inst._fmu.component, 1, len(categories) if n is None else n, array)

        assert debug(listed) == 0 and debug([]) == 0 and debug(["logStatusError"]) == 0
        for categories, n, said in [(["logEverything"], None, r'unknown log category "logEverything" \(categories'
                                                             r'\[0\]\); expected one of this FMU\'s LogCategories: '
                                                             + ", ".join(listed)),
                                    (["logAll", None], None, r"categories\[1\] is NULL"),
                                    ([], 2, r"categories is NULL with nCategories = 2")]:
            n_lines = len(inst.log_lines)
            with pytest.raises(FMICallException, match="status 3"):
                debug(categories, n)
            assert re.fullmatch(rf"\[error\] fmi2SetDebugLogging: refused: {said}", inst.log_lines[n_lines]), \
                inst.log_lines[n_lines:]
        inst.exit_initialization()
        inst.do_step(0.0, 0.0025)  # the instance works on


@pytest.mark.parametrize("name", ["PZTStage", "FATController"])
def test_terminate_is_refused_before_initialization_and_a_second_time(project_fmus, name):
    """FMI 2.0's state machine allows fmi2Terminate once, after fmi2ExitInitializationMode; before, both were fmi2OK
    (the hunt's finding), and the instance stepped on after a terminate that came too early."""
    with _instance(project_fmus, name) as inst:
        with pytest.raises(FmuError, match=r"fmi2Terminate: expected after fmi2ExitInitializationMode, once \(now "
                                           r"initialization mode\)"):
            inst._call("terminate")
        inst.exit_initialization()
        inst.do_step(0.0, 0.0025)
        inst._call("terminate")
        with pytest.raises(FmuError, match=r"fmi2Terminate: expected .*\(now terminated\)"):
            inst._call("terminate")
        with pytest.raises(FmuError, match=r"refused: after fmi2Terminate"):
            inst.do_step(0.0025, 0.0025)


@pytest.mark.parametrize("name", ["PIDController", "FATController"])
def test_a_finite_input_whose_sample_is_not_finite_is_refused_and_the_law_steps_on(project_fmus, name):
    """x_meas = 1e308 m: finite, but the error's feedback overflows; before, the step was committed and every later
    u was NaN for good (doStep fmi2OK)."""
    with _instance(project_fmus, name) as inst:
        inst.exit_initialization()
        inst.set({"x_ref": 1e-5, "x_meas": 0.0})
        inst.do_step(0.0, 0.0025)
        inst.set({"x_meas": 1e308})
        with pytest.raises(FmuError, match=r"the law's sample is not finite at t = 0\.0025 s .*x_meas = 1e\+308 m.*"
                                           r"step refused"):
            inst.do_step(0.0025, 0.0025)
        inst.set({"x_meas": 0.0})
        for k in range(1, 5):  # the same step again, then on
            inst.do_step(k * 0.0025, 0.0025)
        assert math.isfinite(inst.get(["u"])["u"])


def test_an_absurd_finite_sample_leaves_the_fat_weights_in_their_box(project_fmus):
    """x_meas = 1e200 m for a few samples: finite, so committed, and before it drove f_hat to 1e202 N, which the
    sigma decay (0.001/s) never forgot.  The weights are projected onto |W_i| <= Kc u_max (10 N here), so f_hat
    stays within the drive's force times the basis' few terms, and the law steps on."""
    with _instance(project_fmus, "FATController") as inst:
        inst.exit_initialization()
        inst.set({"x_ref": 1e-5, "x_meas": 0.0, "v_ref": 0.005})
        for k in range(6):
            inst.set({"x_meas": 1e200 if 1 <= k <= 3 else 1e-5})
            inst.do_step(k * 0.0025, 0.0025)
            out = inst.get(["u", "f_hat"])
            assert abs(out["f_hat"]) <= 10 * 1.0 * 10.0 and abs(out["u"]) <= 10.0, (k, out)
        assert out["f_hat"] != 0.0  # the glitch was learned from, into the box


@pytest.mark.parametrize("name, parameter", [("PZTStage", "M"), ("FATController", "m"), ("PIDController", "sigma0"),
                                             ("PZTStage", "encoder_resolution")])
def test_a_subnormal_parameter_is_refused_at_initialization(project_fmus, name, parameter):
    """5e-324 passed the > 0 (>= 0) checks and made every step NaN (u) or a getReal OverflowError (x)."""
    _refused_at_initialization(project_fmus, name, {parameter: 5e-324},
                               rf"parameter {parameter}: expected 0 or a magnitude of at least "
                               r"2\.2250738585072014e-308 \(a subnormal double")


@pytest.mark.parametrize("parameters", [{"speed": 5e-324}, {"speed": 1e-300}, {"speed": 1e308},
                                        {"waypoints[2]": 1e308}, {"waypoints[2]": -1e308}])
def test_a_cubic_whose_moves_a_double_cannot_hold_is_refused(project_fmus, parameters):
    """Before: a NaN or inf a_ref when the move came (doStep fmi2OK), or a raw ZeroDivisionError / OverflowError."""
    _refused_at_initialization(project_fmus, "TrajectoryGenerator",
                               {"n_waypoints": 3, "waypoints[1]": 0.0, "waypoints[2]": 0.005, "waypoints[3]": 0.0,
                                **parameters},
                               r"speed: the move .* m/s has a time or an acceleration that is not a finite double")


def test_a_start_time_too_large_to_step_is_refused_and_no_step_is_taken_twice(project_fmus):
    """A start time of 1e20 s: t + h == t, and every step was fmi2OK without the time advancing.  At 1e10 s the
    doubles still resolve a 2.5 ms step (to 4e-4 of it), but the host-noise slack of 1e-12 |t| (10 ms) let a host
    repeat two steps: it is capped at 1 % of h."""
    with _instance(project_fmus, "TrajectoryGenerator", start=1e20) as inst:
        inst.exit_initialization()
        with pytest.raises(FmuError, match=r"communicationStepSize = 0\.0025 s refused at t = 1e\+20 s: the doubles "
                                           r"there are 16384\.0 s apart, too coarse to advance by h"):
            inst.do_step(1e20, 0.0025)
    t0, h = 1e10, 0.0025
    with _instance(project_fmus, "TrajectoryGenerator", start=t0) as inst:
        inst.exit_initialization()
        inst.do_step(t0, h)
        inst.do_step(t0 + h, h)
        with pytest.raises(FmuError, match=r"currentCommunicationPoint = 10000000000\.0 s refused: expected "
                                           r"10000000000\.005"):
            inst.do_step(t0, h)


def test_a_negative_drift_ends_the_plant_where_the_friction_level_reaches_0(project_fmus):
    """offset_drift_rate = -1 /s: the level 1 + rate t is 0 at t = 1 s; before, the run failed there with the substep
    budget or a raw ZeroDivisionError in getReal."""
    with _instance(project_fmus, "PZTStage", {"offset_drift_rate": -1.0}) as inst:
        inst.exit_initialization()
        h = 0.0025
        for k in range(399):  # up to t = 0.9975 s the level is positive
            inst.do_step(k * h, h)
        with pytest.raises(FmuError, match=r"the friction level 1 \+ offset_drift_rate t reaches 0 at t = 1\.0 s "
                                           r"\(offset_drift_rate = -1\.0 1/s\): the step to 1\.0 s refused"):
            inst.do_step(399 * h, h)


def test_the_fat_takes_a_step_of_any_positive_size(project_fmus):
    """h = 5e-324 s (legal FMI): the move table's length in samples overflowed, a raw 'cannot convert float infinity
    to integer' that failed the instance."""
    with _instance(project_fmus, "FATController") as inst:
        inst.exit_initialization()
        inst.do_step(0.0, 5e-324)
        inst.do_step(5e-324, 0.0025)
        assert math.isfinite(inst.get(["u"])["u"])


# --- bounded resources ------------------------------------------------------------------------------------------
LEAK_SCRIPT = textwrap.dedent("""\
    import json, sys
    from fmpy import simulate_fmu

    fmu, calls, warmup = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])

    def rss_kb():
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))

    for i in range(calls):
        simulate_fmu(fmu, stop_time=0.01, step_size=0.0025)
        if i == warmup - 1:
            warm, path = rss_kb(), len(sys.path)
    print(json.dumps({"warm": warm, "end": rss_kb(), "path_warm": path, "path_end": len(sys.path)}))
    """)


@pytest.mark.parametrize("name", ["PZTStage"])
def test_repeated_simulate_fmu_calls_stay_flat(project_fmus, name):
    """Each call unpacks the FMU afresh and loads its binary from there.  Before: +380-430 kB per call (a new
    copy of pythonfmu's binary every time, the shim pinned, one more sys.path entry)."""
    calls, warmup = 200, 20
    proc = subprocess.run([sys.executable, "-c", LEAK_SCRIPT, str(project_fmus / f"{name}.fmu"), str(calls),
                           str(warmup)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    per_call = (r["end"] - r["warm"]) / (calls - warmup)
    assert per_call <= 20.0, f"RSS grew {per_call:.1f} kB per simulate_fmu call (bound 20 kB): {r}"
    assert r["path_end"] == r["path_warm"], r


# --- the build needs the shim ------------------------------------------------------------------------------------
def _build(out, *extra, env):
    return subprocess.run([sys.executable, "-m", "pztsim.cli", "build", "--out", str(out), "--fmu",
                           "TrajectoryGenerator", *extra], capture_output=True, text=True, env=env, timeout=300)


def test_a_build_without_a_compiler_fails_or_is_marked_and_refused(tmp_path):
    env = {k: v for k, v in clean_env().items() if k not in ("CC", "PZTSIM_CC_WIN64")}
    env["PATH"] = str(tmp_path / "no-compilers")
    proc = _build(tmp_path / "out", env=env)
    assert proc.returncode == 1 and not (tmp_path / "out" / "TrajectoryGenerator.fmu").exists()
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and re.search(r"pztsim build: failed: cannot build the linux64 status shim: no compiler "
                                       r"found .*--allow-missing-shim", err[0]), proc.stderr
    proc = _build(tmp_path / "marked", "--allow-missing-shim", env=env)
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "pztsim.cli", "validate", str(tmp_path / "marked")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stdout
    assert re.search(r"FAIL .*TrajectoryGenerator\.fmu: .*built without the status shim for linux64 "
                     r"\(pztsim build --allow-missing-shim\)", proc.stdout), proc.stdout
    assert proc.stdout.strip().splitlines()[-1] == "0 of 1 FMUs pass"
    with zipfile.ZipFile(tmp_path / "marked" / "TrajectoryGenerator.fmu") as z:
        assert not [n for n in z.namelist() if n.startswith("binaries/win64/")]  # never pythonfmu's alone


def test_without_the_win64_cross_compiler_the_fmu_has_no_win64_binary(tmp_path):
    """gcc but no MinGW-w64: the FMU carries linux64 only (with its shim), never pythonfmu's win64 binary
    without the shim; it validates."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "cc").symlink_to(cc)
    for tool in ("as", "ld"):  # what gcc runs after its own compiler
        if shutil.which(tool):
            (bin_dir / tool).symlink_to(shutil.which(tool))
    env = {k: v for k, v in clean_env().items() if k not in ("CC", "PZTSIM_CC_WIN64")}
    env["PATH"] = str(bin_dir)  # cc and nothing else: no x86_64-w64-mingw32-gcc
    proc = _build(tmp_path / "out", env=env)
    assert proc.returncode == 0, proc.stderr
    with zipfile.ZipFile(tmp_path / "out" / "TrajectoryGenerator.fmu") as z:
        names = set(z.namelist())
        assert "binaries/linux64/TrajectoryGenerator.so" in names
        assert not [n for n in names if n.startswith("binaries/win64/")]
        assert native.shim_problems(names, z.read, "TrajectoryGenerator") == []


def test_a_compiler_for_another_platform_is_not_used_for_linux64(tmp_path, monkeypatch):
    mingw = shutil.which("x86_64-w64-mingw32-gcc")
    if mingw is None:
        pytest.skip("no MinGW-w64 cross compiler (apt-get install mingw-w64)")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    # a "cc" that compiles for Windows and takes the Linux flags (it drops the Linux-only libraries)
    (bin_dir / "cc").write_text("#!/bin/sh\nfor a; do shift; case $a in -ldl|-lpthread) ;; *) set -- \"$@\" \"$a\";; "
                                f"esac; done\nexec {mingw} \"$@\"\n")
    (bin_dir / "cc").chmod(0o755)
    monkeypatch.setenv("PATH", str(bin_dir))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(native, "_CACHE", {})
    with pytest.raises(native.ShimError, match=r"cannot build the linux64 status shim .*cc made a binary that is "
                                               r"not a 64-bit little-endian ELF file"):
        native.compile_shim("linux64")


def test_check_binary_tells_platforms_apart():
    elf, pe = native.compile_shim("linux64"), None
    assert native.check_binary("linux64", elf) is None
    assert native.check_binary("win64", elf) == "not a PE file"
    if shutil.which("x86_64-w64-mingw32-gcc"):
        pe = native.compile_shim("win64")
        assert native.check_binary("win64", pe) is None
        assert native.check_binary("linux64", pe) == "not a 64-bit little-endian ELF file"
    assert native.check_binary("linux64", elf.replace(native.SHIM_MARK, b"x" * len(native.SHIM_MARK))) == \
        "not the status shim"


def test_every_platform_of_the_project_fmus_has_the_shim(project_fmus):
    for name in FMUS:
        with zipfile.ZipFile(project_fmus / f"{name}.fmu") as z:
            names = set(z.namelist())
            assert {f"binaries/linux64/{name}.so", f"binaries/linux64/{name}.pythonfmu.so"} <= names
            assert native.shim_problems(names, z.read, name) == []
            if shutil.which("x86_64-w64-mingw32-gcc"):  # the cross compiler here: win64 has its shim too
                assert {f"binaries/win64/{name}.dll", f"binaries/win64/{name}.pythonfmu.dll"} <= names
                assert native.check_binary("win64", z.read(f"binaries/win64/{name}.dll")) is None


# --- win64 under wine -------------------------------------------------------------------------------------------
def test_win64_shim_loads_under_wine_and_refuses_without_python(project_fmus, tmp_path):
    mingw, wine = shutil.which("x86_64-w64-mingw32-gcc"), shutil.which("wine")
    if mingw is None or wine is None:
        pytest.skip("needs MinGW-w64 and wine (apt-get install mingw-w64 wine64)")
    exe = tmp_path / "win_host.exe"
    subprocess.run([mingw, "-O1", "-o", str(exe), str(NATIVE / "win_host.c")], check=True, capture_output=True)
    args = []
    for name in FMUS:
        u = _unpack(project_fmus / f"{name}.fmu", tmp_path / name)
        dll = u.folder / "binaries" / "win64" / f"{name}.dll"
        args += ["Z:" + str(dll).replace("/", "\\"), "file:///Z:" + urllib.parse.quote(str(u.folder / "resources")),
                 u.guid]
    env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all", WINEDLLOVERRIDES="mscoree=;mshtml=")
    proc = subprocess.run([wine, str(exe), *args], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    blocks = re.split(r"^dll ", proc.stdout, flags=re.M)[1:]
    assert len(blocks) == len(FMUS) and proc.stdout.strip().endswith("ok"), proc.stdout
    for block in blocks:
        assert "exports 34 of 34" in block and "\nNULL\n" in block, block
        lines = logged(block)
        assert len(lines) == 1 and lines[0][0] == "3", block
        assert re.search(r"fmi2Instantiate: no usable Python: none in this process, and no CPython 3\.10 to 3\.13 "
                         r"library found \(python3NN\.dll on the DLL search path", lines[0][1]), block


# --- other CPythons as fmpy hosts (slow: a virtual environment each) ------------------------------------------
PY_SIMULATE = textwrap.dedent("""\
    import json, sys
    import numpy as np
    from fmpy import read_model_description, simulate_fmu

    out = {}
    for fmu in sys.argv[1:]:
        md = read_model_description(fmu)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        t = np.arange(201) * 0.0025
        sig = {"u": np.where(t >= 0.1, 1.0, 0.0), "x_ref": 1e-3 * t, "v_ref": 1e-3 + 0 * t, "x_meas": 0.5e-3 * t}
        signal = None
        if inputs:
            signal = np.array(list(zip(t, *[sig.get(n, 0 * t) for n in inputs])),
                              dtype=[("time", float)] + [(n, float) for n in inputs])
        res = simulate_fmu(fmu, stop_time=0.5, step_size=0.0025, output_interval=0.0025, input=signal)
        out[md.coSimulation.modelIdentifier] = {n: res[n].tolist() for n in res.dtype.names}
    print(json.dumps({"version": sys.version.split()[0], "results": out}))
    """)


def _other_pythons():
    found = {}
    for minor in (10, 12, 13):
        candidates = sorted(PYENV.glob(f"3.{minor}.*/bin/python3.{minor}"))
        exe = str(candidates[-1]) if candidates else shutil.which(f"python3.{minor}")
        if exe:
            found[minor] = exe
    return found


@pytest.fixture(scope="module")
def fmpy_hosts(tmp_path_factory):
    """A virtual environment with fmpy (this environment's version) for each other CPython present: fmpy and
    what simulate_fmu imports (attrs, lxml, numpy), not its build-time and notebook dependencies (cmake,
    nbformat, ...), which would triple the install time."""
    import importlib.metadata

    pin = f"fmpy=={importlib.metadata.version('fmpy')}"
    hosts = {}
    for minor, exe in _other_pythons().items():
        root = tmp_path_factory.mktemp(f"py3{minor}")
        subprocess.run([exe, "-m", "venv", str(root / "venv")], check=True, env=clean_env(), capture_output=True)
        py = root / "venv" / "bin" / "python"
        proc = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps", pin,
                               "attrs", "lxml", "numpy"],
                              capture_output=True, text=True, env=clean_env(), timeout=1200)
        hosts[minor] = (py, proc)
    return hosts


@pytest.mark.slow
@pytest.mark.parametrize("minor", [10, 12, 13])
def test_an_fmpy_host_on_another_cpython_runs_every_fmu(fmpy_hosts, project_fmus, tmp_path, minor):
    if minor not in fmpy_hosts:
        pytest.skip(f"no CPython 3.{minor} on this machine")
    py, install = fmpy_hosts[minor]
    assert install.returncode == 0, f"pip install fmpy failed for 3.{minor}:\n{install.stderr[-3000:]}"
    fmus = [str(project_fmus / f"{n}.fmu") for n in FMUS]
    theirs = subprocess.run([str(py), "-c", PY_SIMULATE, *fmus], capture_output=True, text=True, cwd=tmp_path,
                            env=clean_env(), timeout=600)
    ours = subprocess.run([sys.executable, "-c", PY_SIMULATE, *fmus], capture_output=True, text=True, cwd=tmp_path,
                          env=clean_env(), timeout=600)
    assert theirs.returncode == 0, theirs.stderr[-3000:]
    assert ours.returncode == 0, ours.stderr[-3000:]
    theirs, ours = (json.loads(p.stdout.strip().splitlines()[-1]) for p in (theirs, ours))
    assert theirs["version"].startswith(f"3.{minor}.")
    assert set(theirs["results"]) == set(FMUS)
    for name, cols in ours["results"].items():
        for col, values in cols.items():
            np.testing.assert_allclose(theirs["results"][name][col], values, rtol=1e-12, atol=1e-15,
                                       err_msg=f"3.{minor}: {name}.{col}")
    assert theirs["results"]["PZTStage"]["x_true"][-1] > 1e-5  # the 1 V step moved it


# --- valgrind ------------------------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", list(FMUS))
def test_valgrind_finds_no_invalid_write_or_free_in_the_fmu(host, unpacked, name):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    u = unpacked[name]
    env = dict(EMPTY_ENV, PYTHONMALLOC="malloc")
    proc = subprocess.run([valgrind, "--error-limit=no", "--num-callers=30", str(host), "run", str(u.so), u.uri,
                           u.guid, str(u.vr_out), "5"], capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr[-4000:]
    assert "ERROR SUMMARY" in proc.stderr
    assert not fmu_memory_errors(proc.stderr), "\n\n".join(fmu_memory_errors(proc.stderr))[:6000]


def fmu_memory_errors(report: str) -> list[str]:
    """valgrind's reports of an invalid write or free with a frame in the FMU's binaries (shim or pythonfmu),
    or of an invalid read made by them (pythonfmu's binary alone gives "Invalid read of size 4 at
    finalizePythonInterpreter (in .../PZTStage.pythonfmu.so)" at exit: the exit-time defect the shim
    avoids).  ld.so's and CPython's own reports are not the FMU's."""
    found = []
    for block in re.split(r"\n==\d+== \n", report):
        kind = re.search(r"Invalid (read|write) of size \d+|Invalid free\(\)|Mismatched free\(\)", block)
        if not kind:
            continue
        stack = re.findall(r"(?:at|by) 0x[0-9A-Fa-f]+: .*", block.split("Address 0x")[0])
        ours = [i for i, frame in enumerate(stack) if "/binaries/linux64/" in frame]
        if ours and (not kind.group(0).startswith("Invalid read") or ours[0] == 0):
            found.append(block)
    return found


def test_the_valgrind_check_finds_pythonfmus_exit_defect():
    """fmu_memory_errors on the report of pythonfmu's binary alone (the excerpt of a run of tests/native/host.c
    with PZTStage.pythonfmu.so, libpython preloaded): it must flag it; ld.so's own report it must not."""
    pythonfmu_alone = textwrap.dedent("""\
        ==24110== Invalid read of size 4
        ==24110==    at 0x550A865: finalizePythonInterpreter (in /tmp/x/binaries/linux64/PZTStage.pythonfmu.so)
        ==24110==    by 0x4001129: _dl_call_fini (dl-call_fini.c:43)
        ==24110==    by 0x4E55699: exit (exit.c:146)
        ==24110==  Address 0x50f1da8 is 8 bytes inside a block of size 128 free'd
        ==24110==    at 0x484499B: operator delete(void*, unsigned long) (in /usr/libexec/valgrind/vgpreload.so)
        ==24110== 
        ==24110== Invalid read of size 8
        ==24110==    at 0x4020F39: strncmp (strcmp.S:170)
        ==24110==    by 0x400668D: is_dst (dl-load.c:216)
        ==24110==    by 0x4E8B1F2: dlopen (dlopen.c:77)
        ==24110==    by 0x5B2A1F0: fmi2Instantiate (in /tmp/x/binaries/linux64/PZTStage.so)
        ==24110== 
        """)
    found = fmu_memory_errors(pythonfmu_alone)
    assert len(found) == 1 and "finalizePythonInterpreter" in found[0]
