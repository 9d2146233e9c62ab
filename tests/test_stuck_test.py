"""Eq (8)'s stuck test at a reversal (stuck_velocity = 2, docs/controllers.md 3.8): a slide moving against the
planned direction past the reference reads as not moving; one still catching up with a reference that turned,
or moving along the plan, reads its lag-matched speed."""

import pytest

from pztctl.friction import lag_matched_speed, past_reference_speed

V_REF = 2e-5   # m/s: the reference just after it turned to +
SLIP = -8e-5   # m/s: the slide's lag-matched speed, still in the old direction (-)


@pytest.mark.parametrize("e, v_ref, dv, expected", [
    (+1e-6, V_REF, SLIP - V_REF, 0.0),                 # past the reference (x < x_ref for a + plan), moving -: a slip
    (-1e-6, V_REF, SLIP - V_REF, abs(SLIP)),            # behind it, still moving - to reach the turning point
    (+1e-6, V_REF, 3e-5, V_REF + 3e-5),                 # moving along the plan
    (-1e-6, -V_REF, -SLIP + V_REF, 0.0),                # the mirror image: plan -, slide moving + past the reference
    (+1e-6, 0.0, SLIP, abs(SLIP)),                      # the reference at rest: no planned direction, as stuck_velocity 1
])
def test_a_slip_past_the_reference_against_the_plan_reads_zero(e, v_ref, dv, expected):
    assert past_reference_speed(0.0, v_ref, dv, e) == pytest.approx(expected, abs=1e-15)
    if expected:
        assert past_reference_speed(0.0, v_ref, dv, e) == lag_matched_speed(0.0, v_ref, dv, e)
