"""The control laws as compositions of parts (pztctl/common.py): parameters that have no effect in the chosen
composition are refused by name, every FMU parameter is validated by the law, the named presets, the one-step
predictor as the law's part, and the pending sample as a named record."""

import json
import math
import re
from pathlib import Path

import pytest

from pztctl.base import ControllerParameterError
from pztctl.fat import FAT_PARAMS, PAPER_PRESET, FATLaw
from pztctl.fat import PRESETS as FAT_PRESETS
from pztctl.observer import KARNOPP_PARAMS, OBSERVER_PARAMS
from pztctl.pid import PID_PARAMS, PIDLaw
from pztctl.pid import PRESETS as PID_PRESETS

ROOT = Path(__file__).resolve().parents[1]
H = 0.0025
LAWS = {"FAT": FATLaw, "PID": PIDLaw}


def _other(Law, name):
    """A valid value of ``name`` that is not its default."""
    default = Law.PARAMS[name].default
    if Law.PARAMS[name].rule in ("flag", "velocity", "delay"):
        return 1 - default
    if Law.PARAMS[name].rule == "stuck":  # {0, 1, 2}
        return (default + 1) % 3
    if name == "stick_gain":
        return 0.25
    return 1.01 * default if default else 0.5


# --- the refusal of parameters with no effect --------------------------------------------------------------------
REFUSALS = [
    # the FAT's basis
    *[("FAT", {"basis": 0, name: value}, rf"parameter {name}: has no effect with basis = 0 \(paper\); "
      rf"expected {expected} \(its default\), got {value!r}")
      for name, value, expected in (("c_v", 6.0, "0"), ("v_dir", 1e-4, "0.0002"), ("c_d", 2.0, "1"),
                                    ("v_nom", 1e-3, "0.005"))],
    ("FAT", {"c_v": 0.0, "v_nom": 1e-3}, r"parameter v_nom: has no effect with c_v = 0 \(no velocity terms\); "
     r"expected 0.005 \(its default\), got 0.001"),
    # eq (8)'s parameters without eq (8), both laws, friction_model 0 and 1
    *[(law, {"friction_model": fm, name: _other(LAWS[law], name)},
       rf"parameter {name}: has no effect with friction_model = {fm} \({what}\); expected .* \(its default\)")
      for law in LAWS for fm, what in ((0, "none"), (1, "LuGre")) for name in KARNOPP_PARAMS],
    # the observer's parameters and its velocity without an observer
    *[(law, {"friction_model": 0, name: _other(LAWS[law], name)},
       rf"parameter {name}: has no effect with friction_model = 0 \(none\); expected .* \(its default\)")
      for law in LAWS for name in ("friction_velocity", *OBSERVER_PARAMS)],
    # the predictor's mass without the predictor
    *[(law, {"m_delay": 0.2}, r"parameter m_delay: has no effect with delay_compensation = 0 \(direct feedthrough\); "
       r"expected 0.1425 \(its default\), got 0.2") for law in LAWS],
]


@pytest.mark.parametrize("law, params, message", REFUSALS,
                         ids=[f"{law}-{'-'.join(f'{k}={v}' for k, v in p.items())}" for law, p, _ in REFUSALS])
def test_a_parameter_with_no_effect_is_refused_naming_it(law, params, message):
    with pytest.raises(ControllerParameterError, match=rf"^{LAWS[law].NAME}: {message}"):
        LAWS[law](**params).reset(0.0)


@pytest.mark.parametrize("law, params", [
    ("FAT", {"Qf_inv": 0.0, "c_v": 6.0, "v_nom": 4e-3, "n_norm": 18.0, "de_filtered": 1}),  # frozen: the same FAT
    ("FAT", {"basis": 0, "c_v": 0.0, "v_dir": FAT_PARAMS["v_dir"].default}),  # defaults are harmless
    ("PID", {"friction_model": 1, "f_max": PID_PARAMS["f_max"].default, "stick_gain": PID_PARAMS["stick_gain"].default}),
    ("PID", {"friction_model": 2, "f_max": 0.5, "stick_gain": 0.3, "breakaway_release": 1}),
    ("FAT", {"friction_model": 1, "friction_velocity": 0, "sigma0": 3e5}),
    ("PID", {"delay_compensation": 1, "m_delay": 0.3}),
])
def test_parameters_that_act_are_accepted(law, params):
    LAWS[law](**params).reset(0.0)


@pytest.mark.parametrize("law, params", [
    ("FAT", {}), ("FAT", {"basis": 0}), ("FAT", {"c_v": 6.0}), ("FAT", {"friction_model": 0}),
    ("FAT", {"friction_model": 1, "delay_compensation": 1}), ("PID", {}), ("PID", {"friction_model": 0}),
    ("PID", {"friction_model": 1}), ("PID", {"delay_compensation": 1}),
])
def test_unused_parameters_are_exactly_what_reset_refuses(law, params):
    """unused_parameters(params) names the parameters the composition does not read, each with its reason;
    every one of them is refused by reset() at any value but its default, every other one is read."""
    Law = LAWS[law]
    full = {name: spec.default for name, spec in Law.PARAMS.items()} | params
    unused = Law.unused_parameters(full)
    assert all(why.startswith("has no effect with ") for why in unused.values())
    for name, why in unused.items():
        with pytest.raises(ControllerParameterError, match=rf"parameter {name}: {re.escape(why)};"):
            Law(**full | {name: _other(Law, name)}).reset(0.0)
    # (friction_model and basis choose other parts; Q12 alone would make Q indefinite)
    for name in sorted(set(Law.PARAMS) - set(unused) - {"friction_model", "basis", "Q12"}):
        Law(**full | {name: _other(Law, name)}).reset(0.0)


def test_unused_parameters_of_the_default_compositions():
    fat = FATLaw.unused_parameters({name: spec.default for name, spec in FAT_PARAMS.items()})
    assert fat == {"T_basis": "has no effect with basis = 2 (direction)",
                   "v_nom": "has no effect with c_v = 0 (no velocity terms)",
                   "integral_to_memory": "has no effect with ki = 0 (no integral)",
                   "m_delay": "has no effect with delay_compensation = 0 (direct feedthrough)"}
    pid = PIDLaw.unused_parameters({"friction_model": 1})  # missing names take their defaults
    assert set(pid) == {*KARNOPP_PARAMS, "m_delay"}
    assert pid["f_max"] == "has no effect with friction_model = 1 (LuGre)"
    basis = FATLaw.unused_parameters({"basis": 0})
    assert basis["v_nom"] == "has no effect with basis = 0 (paper)"  # the outer choice's reason
    with pytest.raises(ControllerParameterError, match=r"parameter friction_model: expected 0 \(none\)"):
        PIDLaw.unused_parameters({"friction_model": 3})


# --- one validation place: every FMU parameter is the law's ------------------------------------------------------
@pytest.mark.parametrize("law, params, message", [
    ("FAT", {"delay_compensation": 2}, r"parameter delay_compensation: expected 0 \(direct feedthrough\) or 1 "
     r"\(one step of input delay compensated\), got 2"),
    ("PID", {"delay_compensation": True}, r"parameter delay_compensation: expected 0 \(direct feedthrough\)"),
    ("PID", {"delay_compensation": 1, "m_delay": 0.0}, r"parameter m_delay: expected > 0, got 0.0"),
    ("FAT", {"delay_compensation": 1, "m_delay": math.inf}, r"parameter m_delay: expected a finite number"),
    ("FAT", {"Qf_inv": 2e6}, r"parameter Qf_inv: expected \|value\| <= 1e\+06, got 2000000.0"),
    ("FAT", {"Q12": -1e13}, r"parameter Q12: expected \|value\| <= 1e\+12"),
    ("PID", {"Kp": 1e300}, r"parameter Kp: expected \|value\| <= 1e\+12"),
    ("PID", {"delay_compensation": 1, "m_delay": 2e12}, r"parameter m_delay: expected \|value\| <= 1e\+12"),
])
def test_the_law_validates_the_component_parameters_and_magnitudes(law, params, message):
    with pytest.raises(ControllerParameterError, match=message):
        LAWS[law](**params).reset(0.0)


def test_every_fmu_parameter_is_a_law_parameter():
    from pztctl.fat_component import FATComponent
    from pztctl.pid_component import PIDComponent

    for component, table in ((FATComponent, FAT_PARAMS), (PIDComponent, PID_PARAMS)):
        assert [v.name for v in component.VARIABLES if v.causality == "parameter"] == list(table)


def test_the_component_refuses_what_the_law_refuses():
    from pztctl.pid_component import PIDComponent

    c = PIDComponent()
    c.set_parameter("friction_model", 1)
    c.set_parameter("f_max", 0.5)
    c.setup(0.0)
    with pytest.raises(ValueError, match=r"PIDController: parameter f_max: has no effect with friction_model = 1"):
        c.initialize()


def test_the_scenario_check_is_the_laws(tmp_path):
    import pztsim

    text = (ROOT / "scenarios" / "x_sine_1mm_0p5hz.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(re.sub(r"(?m)^friction_model = 1\b.*$", "friction_model = 1\nf_max = 0.768719", text, count=1))
    with pytest.raises(pztsim.ScenarioError, match=rf"^{re.escape(str(bad))}: \[\[controller\]\] pid-lugre parameters: "
                       r"PIDController: parameter f_max: has no effect with friction_model = 1 \(LuGre\)"):
        pztsim.run(bad, backend="plain")
    # a jacobi run switches the predictor on (scenario_controllers.instance_parameters): its mass is then a parameter in use
    jacobi = (ROOT / "scenarios" / "x_cubic_5mms_jacobi.toml").read_text()
    mass = jacobi.replace('label = "fat"\nfmu = "FATController"',
                          'label = "fat"\nfmu = "FATController"\n[controller.parameters]\nm_delay = 0.2', 1)
    assert "m_delay = 0.2" in mass
    ok = tmp_path / "ok.toml"
    ok.write_text(mass)
    assert pztsim.load_scenario(ok).controller("fat").parameters["x"]["m_delay"] == 0.2
    off = tmp_path / "off.toml"
    off.write_text(mass.replace("m_delay = 0.2", "m_delay = 0.2\ndelay_compensation = 0"))
    with pytest.raises(pztsim.ScenarioError, match=r"parameter m_delay: has no effect with delay_compensation = 0"):
        pztsim.load_scenario(off)


# --- presets ----------------------------------------------------------------------------------------------------
def _run(law, n=300):
    law.reset(0.0)
    out = []
    for k in range(n):
        t = k * H
        xr, vr = 1e-3 * math.sin(2 * math.pi * t), 2e-3 * math.pi * math.cos(2 * math.pi * t)
        out.append(law.compute(t, 1e-7 * round(0.97 * xr / 1e-7), xr, vr, 0.0))
        law.advance(H)
    return out


@pytest.mark.parametrize("Law, presets", [(FATLaw, FAT_PRESETS), (PIDLaw, PID_PRESETS)])
def test_every_preset_is_a_valid_composition(Law, presets):
    assert Law.PRESETS is presets and "paper" in presets
    for name, params in presets.items():
        law = Law.preset(name)
        law.reset(0.0)
        assert law.p == Law(**params).p
    with pytest.raises(ControllerParameterError, match=rf"{Law.NAME}: preset 'nope': expected one of \['paper'"):
        Law.preset("nope")


def test_the_fat_paper_preset_is_table_1():
    assert FAT_PRESETS["paper"] is PAPER_PRESET
    law = FATLaw.preset("paper")
    law.reset(0.0)
    assert len(law.W) == 17 and law.p["sigma_f"] == 0.1 and law.p["Q11"] == 2e6 and law.p["stick_gain"] == 0.0
    assert _run(FATLaw.preset("paper")) == _run(FATLaw(**PAPER_PRESET))
    assert _run(FATLaw.preset("paper", Qf_inv=0.0)) != _run(FATLaw.preset("paper"))  # overrides on top


def test_the_pid_paper_preset_is_eqs_7_8_as_published():
    """Eq (7) with eq (8) as written: the LuGre estimate of v_hat, eq (8)'s own integration and stuck test |v_hat|,
    the shared velocity estimate in the damping term; the default (the fair baseline) differs from it in exactly
    these parts."""
    p = PIDLaw.preset("paper").p
    assert (p["friction_model"], p["friction_velocity"], p["stick_gain"], p["breakaway_release"], p["f_vd"],
            p["stuck_velocity"], p["hold_release"]) == (2, 0, 0.0, 0, 0.0, 0, 0)
    fair = PIDLaw().p
    assert {k for k in p if p[k] != fair[k]} == {"friction_velocity", "stick_gain", "f_vd", "stuck_velocity",
                                                  "breakaway_release", "hold_release"}
    assert _run(PIDLaw.preset("paper")) == _run(PIDLaw(friction_velocity=0, stick_gain=0.0, f_vd=0.0,
                                                       stuck_velocity=0, breakaway_release=0, hold_release=0))
    assert _run(PIDLaw.preset("paper")) != _run(PIDLaw())


# --- the predictor and the pending sample -----------------------------------------------------------------------
def test_the_delayed_output_is_the_predicted_command_and_reads_no_input():
    law = PIDLaw(delay_compensation=1)
    law.reset(0.0)
    assert law.output(lambda: pytest.fail("a delayed output computes no sample")) == 0.0
    law.compute(0.0, 0.0, 1e-5, 0.0, 0.0)
    law.advance(H)
    predicted = law.output(lambda: pytest.fail("a delayed output computes no sample"))
    assert predicted != 0.0 and predicted == law.predictor.u_next
    direct = PIDLaw()
    direct.reset(0.0)
    assert direct.output(lambda: 1.25) == 1.25  # direct feedthrough: the sample's command


def test_the_pending_sample_is_a_named_record_and_survives_json():
    law = FATLaw(de_filtered=1)
    law.reset(0.0)
    u = law.compute(0.0, 0.0, 1e-6, 1e-3, 0.0)
    s = law.pending
    assert (s.t, s.e, s.u, s.F_hat, s.f_hat, s.branch) == (0.0, 1e-6, u, law.F_hat, law.f_hat, law.branch)
    saved = json.loads(json.dumps(law.get_state()))
    assert saved["pending"]["u"] == u and set(saved["pending"]) == set(type(s)._fields)
    replay = FATLaw(de_filtered=1)
    replay.set_state(saved)
    assert replay.pending == s


def test_before_initialization_a_delayed_controller_outputs_no_command():
    """A Jacobi master reads u in initialization mode (pztsim's jacobi, OSP libcosim): with delay_compensation = 1
    there is no command yet, 0 V, as right after exitInitializationMode; without, u answers the inputs."""
    from pztctl.pid_component import PIDComponent

    delayed, direct = PIDComponent(), PIDComponent()
    delayed.set_parameter("delay_compensation", 1)
    for c in (delayed, direct):
        c.setup(0.0)
        c.set_input("x_ref", 1e-5)
    assert delayed.get_output("u") == 0.0 and delayed.get_output("e") == 0.0
    law = PIDLaw()  # the default law answers the inputs as they are
    law.reset(0.0)
    assert direct.get_output("u") == law.compute(0.0, 0.0, 1e-5, 0.0, 0.0) != 0.0 and direct.get_output("e") == 1e-5
    delayed.initialize()
    assert delayed.get_output("u") == 0.0
