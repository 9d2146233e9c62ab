"""PZTStage.fmu through the project's FMI door (pztsim.fmi.FmuInstance): bad inputs and parameters,
FMU state replay, hard stops.  The FMU is built once per session in a subprocess."""

import math
import subprocess
import sys

import pytest

from pztsim.errors import FmuError
from pztsim.fmi import FmuInstance, FmuModel

pytestmark = pytest.mark.fmu

H = 0.0025
OUTPUTS = ["x", "x_true", "v", "F_friction", "z"]  # Real outputs; substeps is an Integer output


@pytest.fixture(scope="session")
def plant_fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("plant_fmu")
    proc = subprocess.run([sys.executable, "-m", "pztsim.cli", "build", "--out", str(out), "--fmu", "PZTStage"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


@pytest.fixture(scope="session")
def plant_fmu(plant_fmu_dir):
    model = FmuModel(plant_fmu_dir / "PZTStage.fmu")
    yield model
    model.cleanup()


@pytest.fixture
def instance(plant_fmu):
    made = []

    def make(parameters=None, name="plant"):
        inst = FmuInstance(plant_fmu, name)
        inst.instantiate(0.0, parameters)
        made.append(inst)
        return inst

    yield make
    for inst in made:
        inst.close()


def command(k):
    t = k * H
    return 0.95 * math.sin(2 * math.pi * 0.25 * t + 1.0) + 0.1 * math.sin(2 * math.pi * 1.7 * t)


@pytest.mark.parametrize("name", ["u", "F_ext"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")], ids=["nan", "inf", "-inf"])
def test_non_finite_input_fails_the_step_naming_the_variable(instance, name, value):
    inst = instance()
    inst.exit_initialization()
    for k in range(20):
        inst.set({"u": command(k)})
        inst.do_step(k * H, H)
    inst.set({name: value})
    with pytest.raises(FmuError, match=rf"fmi2DoStep failed with status (discard|error).*input {name} is not finite"):
        inst.do_step(20 * H, H)


BAD_PARAMETERS = [
    ({"M": 0.0}, "parameter M: expected > 0"),
    ({"M": -0.1}, "parameter M: expected > 0"),
    ({"sigma0": 0.0}, "parameter sigma0: expected > 0"),
    ({"sigma0": -2e5}, "parameter sigma0: expected > 0"),
    ({"Fs_pos": 0.5}, "parameter Fs_pos: expected >= Fc_pos"),
    ({"Fs_neg": 0.5}, "parameter Fs_neg: expected >= Fc_neg"),
    ({"encoder_resolution": -1e-7}, "parameter encoder_resolution: expected >= 0"),
    ({"x_min": 0.05, "x_max": 0.05}, "parameter x_min: expected < x_max"),
    ({"x_min": 0.01, "x_max": -0.01, "x0": 0.0}, "parameter x_min: expected < x_max"),
    ({"integrator": 3}, "parameter integrator: expected 0 (Dormand-Prince 5(4)), 1 (exponential Rosenbrock exprb43)"),
]


@pytest.mark.parametrize("params,message", BAD_PARAMETERS, ids=[",".join(f"{k}={v}" for k, v in p.items())
                                                                 for p, _ in BAD_PARAMETERS])
def test_nonsensical_parameter_is_refused_at_initialization(instance, params, message):
    inst = instance(params)
    with pytest.raises(FmuError, match="fmi2ExitInitializationMode failed") as info:
        inst.exit_initialization()
    assert any(message in line for line in info.value.log_lines), info.value.log_lines


def test_good_parameters_are_accepted_and_used(instance):
    # the control case of the test above: an FMU that refused everything would pass it
    inst = instance({"M": 0.2, "x0": 0.01})
    inst.exit_initialization()
    assert inst.get(["x_true"])["x_true"] == 0.01


@pytest.mark.parametrize("integrator", [0, 1, 2])
def test_each_integrator_runs_in_the_fmu_as_in_the_model(instance, integrator):
    from pztstage_model.model import PZTStageModel

    inst = instance({"integrator": integrator})
    inst.exit_initialization()
    m = PZTStageModel(integrator=integrator)
    v_max = 0.0
    for k in range(400):  # 1 s: sticks, breaks away and slides past 10 mm/s (the auto mode's exprb43 segments)
        u = 1.5 * math.sin(2 * math.pi * 0.5 * k * H)
        inst.set({"u": u})
        inst.do_step(k * H, H)
        m.u = u
        m.t = k * H
        m.step(H)
        v_max = max(v_max, abs(m.v))
    assert inst.get(["x_true"])["x_true"] == m.x and v_max > 0.03


def _run(inst, k0, k1):
    port_in, port_out = inst.real_port(["u", "F_ext"]), inst.real_port(OUTPUTS)
    out = []
    for k in range(k0, k1):
        inst.set_port(port_in, [command(k), 0.01 * math.sin(k / 7)])
        inst.step(k * H, H)
        out.append((*inst.get_port(port_out), inst.get_integers(["substeps"])["substeps"]))
    return out


def test_fmu_state_get_set_replays_bit_identically(instance):
    inst = instance()
    inst.exit_initialization()
    _run(inst, 0, 300)
    state = inst.get_state()
    first = _run(inst, 300, 700)
    _run(inst, 700, 800)  # move on, then go back
    inst.set_state(state)
    again = _run(inst, 300, 700)
    inst.free_state(state)
    assert again == first
    assert len({row[1] for row in first}) > 100  # the replayed stretch moves (sticks, slips, reverses)
    assert {row[5] for row in first} != {1}  # with real integration work in it


def test_fmu_state_get_set_restores_the_encoder_noise_exactly(instance):
    inst = instance({"encoder_noise": 2e-7, "noise_seed": 99})
    inst.exit_initialization()
    _run(inst, 0, 300)
    state = inst.get_state()
    first = _run(inst, 300, 700)
    _run(inst, 700, 800)
    inst.set_state(state)
    again = _run(inst, 300, 700)
    inst.free_state(state)
    assert again == first
    assert sum(abs(row[0] - row[1]) > 1.5e-7 for row in first) > 50  # reading x against x_true: noisy
    quiet = instance({"noise_seed": 99}, name="quiet")  # noise off: the seed changes nothing
    quiet.exit_initialization()
    plain = instance(name="plain")
    plain.exit_initialization()
    assert _run(quiet, 0, 300) == _run(plain, 0, 300)


def test_hard_stop_holds_the_slide_finite_and_logs_a_warning(instance):
    inst = instance({"x_max": 2e-3})
    inst.exit_initialization()
    port_in, port_out = inst.real_port(["u", "F_ext"]), inst.real_port(OUTPUTS)
    for k in range(400):
        inst.set_port(port_in, [3.0, 0.0])
        inst.step(k * H, H)
        y = inst.get_port(port_out)  # raises on a non-finite output
        assert y[1] <= 2e-3
    x, x_true, v, F, z = y
    assert x_true == 2e-3 and v == 0.0
    assert abs(x - 2e-3) <= 0.05e-6  # the encoder, within half a count
    warnings = [line for line in inst.log_lines if line.startswith("[warning]") and "hard stop" in line]
    assert len(warnings) == 1 and "x_max" in warnings[0], inst.log_lines
    for k in range(400, 440):  # pulling back leaves the stop
        inst.set_port(port_in, [-3.0, 0.0])
        inst.step(k * H, H)
    assert inst.get_port(port_out)[1] < 2e-3 - 1e-4
