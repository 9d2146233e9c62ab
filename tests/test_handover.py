"""The FAT's opt-in handover of the integral's force to the moving direction's memory (integral_to_memory,
controller_src/pztctl/handover.py; docs/controllers.md, "Learning from the integral")."""

import math

import pytest

from pztctl.base import ControllerParameterError
from pztctl.fat import FATLaw

H = 0.0025  # s
KI = 2.0e5  # N/(m s)
V = 5e-3  # m/s


def f_hat(law, d):
    W = law.W
    return W[0] + law.p["c_d"] * d * W[1]


def step(law, t, x_ref, v_ref, e):
    u = law.compute(t, x_ref - e, x_ref, v_ref, 0.0)
    law.advance(H)
    return u


def run_pair(rate, n_out=120, n_dwell=40, n_back=1):
    """The same open-loop inputs into the FAT with ki and without / with the handover: a move out at +V with an
    error of 2-3 um, a dwell, and the first samples of the move back.  Without friction compensation, so every
    sample is in the LuGre branch; sigma_f = 0, as the memory's sigma leak (0.001 /s) is not the integral's.
    Yields (phase, u_plain, u_handover, law_plain, law_handover) per sample."""
    laws = [FATLaw(friction_model=0, sigma_f=0.0, ki=KI),
            FATLaw(friction_model=0, sigma_f=0.0, ki=KI, integral_to_memory=rate)]
    for law in laws:
        law.reset(0.0)
    t, x = 0.0, 0.0
    phases = [("out", V)] * n_out + [("dwell", 0.0)] * n_dwell + [("back", -V)] * n_back
    for k, (phase, v) in enumerate(phases):
        e = 2e-6 + 1e-6 * math.sin(0.1 * k)
        u = [step(law, t, x, v, e) for law in laws]
        yield phase, u[0], u[1], laws[0], laws[1]
        t += H
        x += v * H


def test_the_handover_keeps_the_command_and_fills_only_the_moving_directions_memory():
    """Within a move the handover moves force from ki int e into f_hat(+1) and leaves u as it is (the sum
    ki I - f_hat is the same at every sample); f_hat(-1) is untouched (c_d = 1); in the dwell nothing is handed
    over; the move back starts with the integral's remainder instead of the whole held force."""
    moved = None
    for phase, u0, u1, a, b in run_pair(rate=20.0):
        held_a = KI * a.feedback.integ.value - f_hat(a, +1)
        held_b = KI * b.feedback.integ.value - f_hat(b, +1)
        if phase == "out":
            assert u1 == pytest.approx(u0, rel=1e-9, abs=1e-12)  # bumpless
            assert held_b == pytest.approx(held_a, rel=1e-9)
            assert f_hat(b, -1) == pytest.approx(f_hat(a, -1), rel=1e-9, abs=1e-15)  # the other memory
            moved = KI * (a.feedback.integ.value - b.feedback.integ.value)
        elif phase == "dwell":
            assert KI * (a.feedback.integ.value - b.feedback.integ.value) == pytest.approx(moved, rel=1e-9)
        else:  # the first sample back: direction -1, its memory as without the handover
            Kc = a.p["Kc"]
            assert moved > 0.5 * KI * a.feedback.integ.value  # most of the integral went to f_hat(+1)
            assert (u1 - u0) * Kc == pytest.approx(-moved, rel=1e-9)


def test_a_rate_of_one_per_step_empties_the_integral_each_moving_step():
    for phase, u0, u1, a, b in run_pair(rate=1.0 / H, n_out=20, n_dwell=0, n_back=0):
        assert b.feedback.integ.value == 0.0
        assert u1 == pytest.approx(u0, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("params, message", [
    ({"integral_to_memory": 10.0}, r"parameter integral_to_memory: has no effect with ki = 0 \(no integral\)"),
    ({"integral_to_memory": 10.0, "ki": KI, "basis": 1}, r"parameter basis: expected 2 with integral_to_memory")])
def test_the_handover_needs_an_integral_and_the_memory_per_direction(params, message):
    law = FATLaw(**params)
    with pytest.raises(ControllerParameterError, match=message):
        law.reset(0.0)


def test_the_handover_is_off_by_default():
    assert FATLaw().p["integral_to_memory"] == 0.0
