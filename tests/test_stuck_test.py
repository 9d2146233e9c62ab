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



def test_the_nominal_y_sine_keeps_the_reversal_slip_only_with_the_ablation():
    """experiments.learning.reversals's ablation on the nominal y sine of scenarios/suites/reversals.toml: with
    stuck_velocity = 1 the FAT overshoots after the bottom reversal (8.37 um), with 2 it does not (6.69 um,
    below its frozen twin's 7.02); a change of a micron and more, where a run's rounding is 0.1 um."""
    import pztsim
    from experiments.learning import reversals
    from pztsim.score.suite import case_scenarios, load_suite

    suite = load_suite(reversals.SUITE)
    scn = next(s for c, s in case_scenarios(suite) if c.name == "y_sine_friction1").only("fat", "fat-frozen")
    scn = reversals.table1(scn)  # 3.8 was measured with Table 1's feedback (the tuned rows' sine: 1.37 um either way)
    new = pztsim.run(scn, backend="plain")
    old = pztsim.run(reversals.ablation(scn, ["fat", "fat-frozen"]), backend="plain")
    fat_old, fat_new = (reversals.metric(r, "fat", False) for r in (old, new))
    assert fat_old - fat_new > 1.0 and fat_new < reversals.metric(new, "fat-frozen", False)
