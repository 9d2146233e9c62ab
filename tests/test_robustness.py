"""The FMUs in a host process: 200 instantiate/free cycles of each FMU in one process (no crash, no growth of
sys.path, memory within a stated bound), and instances of the same FMU in one process stay independent.

Each check runs in its own subprocess (the scripts below), so that this test process never loads a
pythonfmu slave and a crash shows up as an exit code instead of killing pytest.

Memory bound: RSS may grow by at most RSS_PER_CYCLE_KB per cycle between cycle 20 and cycle 200.
pythonfmu 0.7 leaks a little on every fmi2Instantiate: its C++ ``findClass`` re-executes the slave script
in a fresh namespace and keeps the new class alive through an unreleased reference (about 27 kB for
PZTStage, docs/other_tools.md).  That is the known cost; the bound catches anything larger (a leaked
model, integrator or log per instance).
"""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from pztsim.registry import FMUS

pytestmark = pytest.mark.fmu

CYCLES, WARMUP = 200, 20
RSS_PER_CYCLE_KB = 64.0
H = 0.0025

CYCLE_SCRIPT = textwrap.dedent("""\
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu, cycles, warmup = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    md = read_model_description(fmu)
    where = extract(fmu)

    def rss_kb():
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))

    report = {"path0": len(sys.path)}
    for i in range(cycles):
        s = FMU2Slave(guid=md.guid, unzipDirectory=where, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"cycle{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 0.0025)
        s.getReal([v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"])
        s.terminate()
        s.freeInstance()
        if i == 0:
            report["path1"] = len(sys.path)
        if i == warmup - 1:
            report["rss_warm_kb"] = rss_kb()
    report["path_end"] = len(sys.path)
    report["rss_end_kb"] = rss_kb()
    report["resources_entries"] = sum(str(p).startswith(str(where)) for p in sys.path)
    print(json.dumps(report))
    """)

# Several instances, interleaved step by step in one process: set inputs, doStep, get outputs.
LOOP_SCRIPT = textwrap.dedent("""\
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    cfg = json.loads(sys.argv[1])
    insts = []
    for spec in cfg["instances"]:
        md = read_model_description(spec["fmu"])
        vr = {v.name: v.valueReference for v in md.modelVariables}
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(spec["fmu"]),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec["name"])
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for k, v in spec["params"].items():
            typ = next(x.type for x in md.modelVariables if x.name == k)
            if typ == "Real":
                s.setReal([vr[k]], [float(v)])
            else:
                s.setInteger([vr[k]], [int(v)])
        s.exitInitializationMode()
        outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        insts.append((spec, s, vr, outs))
    h = cfg["h"]
    rec = {spec["name"]: [] for spec, *_ in insts}
    for k in range(cfg["steps"]):
        t = k * h
        for spec, s, vr, outs in insts:
            inputs = {name: eval(expr, {"t": t}) for name, expr in spec["inputs"].items()}
            if inputs:
                s.setReal([vr[n] for n in inputs], list(inputs.values()))
            s.doStep(t, h)
            rec[spec["name"]].append(dict(zip(outs, s.getReal([vr[n] for n in outs]))))
    for spec, s, *_ in insts:
        s.terminate()
        s.freeInstance()
    print(json.dumps(rec))
    """)


def _run(script, *args, timeout=600):
    proc = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", list(FMUS))
def test_200_instantiate_free_cycles(project_fmus, name):
    r = _run(CYCLE_SCRIPT, project_fmus / f"{name}.fmu", CYCLES, WARMUP)
    # the first instance may add its resources/ folder to sys.path once; later ones must not add more
    assert r["path_end"] == r["path1"] <= r["path0"] + 1, r
    assert r["resources_entries"] <= 1, r
    growth = (r["rss_end_kb"] - r["rss_warm_kb"]) / (CYCLES - WARMUP)
    assert growth <= RSS_PER_CYCLE_KB, f"RSS grew {growth:.1f} kB per cycle (bound {RSS_PER_CYCLE_KB} kB): {r}"


def _plant_params():
    from pztstage_model.presets import DEFAULTS

    a = dict(DEFAULTS, x0=0.0)
    b = dict(a, Kf=1.5 * a["Kf"], M=0.8 * a["M"])
    return a, b


def _plant_reference(params, steps):
    """The plain model class stepped directly: the independent answer for one plant."""
    from pztstage_model.model import PZTStageModel

    m = PZTStageModel(**params)
    m.reset(0.0)
    xs = []
    for k in range(steps):
        m.u = 1.0 if k * H >= 0.05 else 0.0
        m.F_ext = 0.0
        m.step(H)
        xs.append(m.x)
    return np.array(xs)


def test_two_plants_in_one_process_stay_independent(project_fmus):
    fmu = str(project_fmus / "PZTStage.fmu")
    a, b = _plant_params()
    steps = 200
    u = {"u": "1.0 if t >= 0.05 else 0.0", "F_ext": "0.0"}
    cfg = {"h": H, "steps": steps, "instances": [{"fmu": fmu, "name": "A", "params": a, "inputs": u},
                                                  {"fmu": fmu, "name": "B", "params": b, "inputs": u}]}
    rec = _run(LOOP_SCRIPT, json.dumps(cfg))
    xa = np.array([r["x_true"] for r in rec["A"]])
    xb = np.array([r["x_true"] for r in rec["B"]])
    np.testing.assert_allclose(xa, _plant_reference(a, steps), rtol=0, atol=1e-15)
    np.testing.assert_allclose(xb, _plant_reference(b, steps), rtol=0, atol=1e-15)
    assert xa[-1] > 1e-4 and abs(xb[-1] - xa[-1]) > 1e-5  # both moved, differently


GAIN_NAMES = ("k0", "Kp", "kp", "K_p", "Kd", "kd")
CONTROLLER_INPUTS = {"x_ref": "1e-3 * t", "v_ref": "1e-3", "a_ref": "0.0", "x_meas": "0.8e-3 * t - 1e-5"}


def _gain(fmu):
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"}
    name = next((n for n in GAIN_NAMES if n in params), None)
    assert name is not None, f"{fmu.name}: no gain parameter among {GAIN_NAMES}: {sorted(params)}"
    return name, float(params[name].start)


@pytest.mark.parametrize("name", [n for n in FMUS if n.endswith("Controller")])
def test_two_controllers_in_one_process_stay_independent(project_fmus, name):
    """Two instances with different gains, interleaved, give what each gives alone in its own process."""
    fmu = project_fmus / f"{name}.fmu"
    gain, default = _gain(fmu)
    steps = 120
    specs = [{"fmu": str(fmu), "name": "A", "params": {gain: default}, "inputs": CONTROLLER_INPUTS},
             {"fmu": str(fmu), "name": "B", "params": {gain: 2.0 * default}, "inputs": CONTROLLER_INPUTS}]
    together = _run(LOOP_SCRIPT, json.dumps({"h": H, "steps": steps, "instances": specs}))
    alone = {s["name"]: _run(LOOP_SCRIPT, json.dumps({"h": H, "steps": steps, "instances": [s]}))[s["name"]]
             for s in specs}
    for label in ("A", "B"):
        for key in together[label][0]:
            np.testing.assert_array_equal([r[key] for r in together[label]], [r[key] for r in alone[label]],
                                          err_msg=f"{label}.{key}")
    ua = np.array([r["u"] for r in together["A"]])
    ub = np.array([r["u"] for r in together["B"]])
    assert np.all(np.isfinite(ua)) and np.abs(ua - ub).max() > 1e-6  # the gain matters: really two laws
