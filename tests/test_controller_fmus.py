"""The controller FMUs through fmpy (pztsim.fmi): feedthrough, state save/restore, validation, bad input.

The FMUs are built once per session in a subprocess (`python -m pztsim.cli build`): importing a slave
script into this process would make later instances run that import instead of the packaged copy.
"""

import math
import re
import subprocess
import sys

import pytest

from pztsim.errors import FmuError
from pztsim.fmi import FmuInstance, FmuModel

pytestmark = pytest.mark.fmu

NAMES = ("FATController", "PIDController")
H = 0.0025


@pytest.fixture(scope="session")
def controller_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("controller_fmus")
    cmd = [sys.executable, "-m", "pztsim.cli", "build", "--out", str(out)]
    for name in NAMES:
        cmd += ["--fmu", name]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"pztsim build failed:\n{proc.stdout}\n{proc.stderr}")
    models = {name: FmuModel(out / f"{name}.fmu") for name in NAMES}
    yield models
    for m in models.values():
        m.cleanup()


def start(model, params=None, name="ctl"):
    inst = FmuInstance(model, name)
    inst.instantiate(0.0, params)
    inst.exit_initialization()
    return inst


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problem(controller_fmus, name):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(controller_fmus[name].path)) == []


@pytest.mark.parametrize("name", NAMES)
def test_interface_names_units_and_feedthrough_declared(controller_fmus, name):
    md = controller_fmus[name].md
    v = {sv.name: sv for sv in md.modelVariables}
    for inp, unit in (("x_meas", "m"), ("x_ref", "m"), ("v_ref", "m/s"), ("a_ref", "m/s2")):
        assert v[inp].causality == "input" and v[inp].unit == unit
    outs = {"u": "V", "e": "m", "F_hat": "N"} | ({"f_hat": "N"} if name == "FATController" else {})
    assert {o.variable.name for o in md.outputs} == set(outs)
    for out, unit in outs.items():
        assert v[out].unit == unit
    u_deps = next(o for o in md.outputs if o.variable.name == "u").dependencies
    assert v["x_meas"] in u_deps and v["x_ref"] in u_deps
    assert v["friction_model"].type == "Integer"


@pytest.mark.parametrize("name", NAMES)
def test_direct_feedthrough(controller_fmus, name):
    """u answers a new x_meas before any doStep (at rest with an error: eq (8)'s stuck branch as published,
    stick_gain = 0, where the step is the law's own feedback)."""
    inst = start(controller_fmus[name], {"stick_gain": 0.0})
    try:
        inst.set({"x_meas": 0.0, "x_ref": 10e-6, "v_ref": 0.0, "a_ref": 0.0})
        u1 = inst.get(["u", "e"])
        inst.set({"x_meas": 4e-6})
        u2 = inst.get(["u", "e"])
        assert u1["e"] == pytest.approx(10e-6, abs=1e-15) and u2["e"] == pytest.approx(6e-6, abs=1e-15)
        gain = 8e3 if name == "FATController" else 1e4  # k0 / Kc or Kp, V/m
        assert u1["u"] - u2["u"] == pytest.approx(gain * 4e-6, rel=1e-6)
    finally:
        inst.close()


def _inputs(k):
    t = k * H
    x_ref = 1e-3 * math.sin(2 * math.pi * 0.5 * t)
    v_ref = 1e-3 * math.pi * math.cos(2 * math.pi * 0.5 * t)
    x_meas = 1e-7 * round((x_ref - 2e-6 * math.sin(30 * t)) / 1e-7)
    return {"x_meas": x_meas, "x_ref": x_ref, "v_ref": v_ref, "a_ref": -x_ref * math.pi ** 2}


@pytest.mark.parametrize("name", NAMES)
def test_state_save_restore_replays_bit_identically(controller_fmus, name):
    inst = start(controller_fmus[name])
    outs = ["u", "F_hat", "e"] + (["f_hat"] if name == "FATController" else [])
    try:
        for k in range(300):
            inst.set(_inputs(k))
            inst.get(outs)
            inst.do_step(k * H, H)
        def replay():
            rows = []
            for k in range(300, 500):
                inst.set(_inputs(k))
                rows.append(inst.get(outs))
                inst.do_step(k * H, H)
            return rows

        state = inst.get_state()
        first = replay()
        inst.set_state(state)
        second = replay()
        inst.free_state(state)
        assert first == second
        assert len({r["u"] for r in first}) > 100  # the replay covers a changing command
        if name == "FATController":
            assert any(r["f_hat"] != 0.0 for r in first)  # and learned weights
    finally:
        inst.close()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("variable, value", [("x_meas", math.nan), ("v_ref", math.inf), ("a_ref", -math.inf)])
def test_non_finite_input_is_refused_naming_it(controller_fmus, name, variable, value):
    inst = start(controller_fmus[name])
    try:
        inst.set({"x_meas": 0.0, "x_ref": 0.0, "v_ref": 0.0, "a_ref": 0.0})
        inst.do_step(0.0, H)
        inst.set({variable: value})
        with pytest.raises(FmuError, match=rf"(discard|error).*input {variable} is not finite"):
            inst.do_step(H, H)
    finally:
        inst.close()


_REFUSAL = """
import json, os, sys
from pztsim.errors import FmuError
from pztsim.fmi import FmuInstance, FmuModel
inst = FmuInstance(FmuModel(sys.argv[1]), "bad")
inst.instantiate(0.0, json.loads(sys.argv[2]))
try:
    inst.exit_initialization()
    print("accepted")
except FmuError as exc:
    print(exc)
inst.close()  # fmi2Error, not fmi2Fatal: terminate and free as usual, then a normal interpreter exit
"""


@pytest.mark.parametrize("name, params, message", [
    ("FATController", {"m": 0.0}, r"parameter m: expected > 0"),
    ("FATController", {"m": -0.1425}, r"parameter m: expected > 0"),
    ("FATController", {"T_basis": 0.0}, r"parameter T_basis: expected > 0"),
    ("FATController", {"k1": -4.0}, r"parameter k1: expected > 0"),
    ("FATController", {"Qf_inv": -1.0}, r"parameter Qf_inv: expected >= 0"),
    ("PIDController", {"Kp": -1e4}, r"parameter Kp: expected >= 0"),
    ("PIDController", {"friction_model": 5}, r"parameter friction_model: expected 0 \(none\)"),
])
def test_bad_parameters_refused_at_initialization(controller_fmus, name, params, message):
    """In a subprocess (a crash shows as an exit code): a refusal is fmi2Error with the reason in the log,
    the instance is freed and the process exits normally."""
    import json

    proc = subprocess.run([sys.executable, "-c", _REFUSAL, str(controller_fmus[name].path), json.dumps(params)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert re.search(rf"fmi2ExitInitializationMode failed with status error .*refused its parameters: .*{message}",
                     proc.stdout), \
        proc.stdout


def test_good_parameters_accepted(controller_fmus):
    proc = subprocess.run([sys.executable, "-c", _REFUSAL, str(controller_fmus["FATController"].path),
                           '{"m": 0.4, "basis": 1, "T_basis": 50.0, "friction_model": 1}'], capture_output=True, text=True,
                          timeout=120)
    assert proc.stdout.strip() == "accepted"


def test_fmu_matches_the_plain_law(controller_fmus):
    """The packaged FATController computes what pztctl.fat.FATLaw computes (same code, same order)."""
    from pztctl.fat import FATLaw

    params = {"Q11": 5e6, "friction_model": 1}
    inst = start(controller_fmus["FATController"], params)
    law = FATLaw(**params)
    law.reset(0.0)
    try:
        for k in range(200):
            i = _inputs(k)
            inst.set(i)
            u_fmu = inst.get(["u"])["u"]
            u_law = law.compute(k * H, i["x_meas"], i["x_ref"], i["v_ref"], i["a_ref"])
            assert u_fmu == u_law
            inst.do_step(k * H, H)
            law.advance(H)
    finally:
        inst.close()


@pytest.mark.parametrize("name", NAMES)
def test_reinstantiation_in_one_process(controller_fmus, name):
    """Three instances one after the other in one process (a crash would kill pytest: a subprocess)."""
    code = ("import sys\nfrom pztsim.fmi import FmuInstance, FmuModel\nm = FmuModel(sys.argv[1])\n"
            "for i in range(3):\n    inst = FmuInstance(m, f'c{i}')\n    inst.instantiate(0.0, None)\n"
            "    inst.exit_initialization()\n    inst.set({'x_ref': 1e-6})\n    inst.get(['u'])\n"
            "    inst.do_step(0.0, 0.0025)\n    inst.close()\nprint('ok')\n")
    proc = subprocess.run([sys.executable, "-c", code, str(controller_fmus[name].path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "ok"
