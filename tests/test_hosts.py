"""Time as the host gives it (issue 29): no output of any FMU depends on how a host rounds its
communication points.  A master that forms time as a running sum of its steps (t += h, as OMSimulator and
ecospy do) must give pztsim's result; before the reference generators evaluated on the step grid, the
exported x_cubic_5mms FAT loop gave 6.70 um there against 1.97 um.

The loops are the exported ones (coupling = "jacobi", the SSP masters' coupling), on the plain back end:
the same component classes the FMUs run.  The FMUs themselves in a summed-time host: tests/test_ecospy.py.
"""

import numpy as np
import pytest

from conftest import ROOT
from fmu_common.component import GRID_TOLERANCE, Clock
from pztctl.trajectory import EVENT_TOLERANCE, CubicTrajectory
from pztsim.master import run_system
from pztsim.runner import prepare


def max_error(prep, label, clock):
    system = prep.system(label, coupling="jacobi")
    trace, _ = run_system(system, prep.instances(system), clock=clock)
    return float(np.max(np.abs(trace.column("x_ref") - trace.column("x_true")))), trace


@pytest.mark.parametrize("case, label", [("x_cubic_5mms", "fat"), ("x_cubic_5mms", "pid-karnopp"),
                                         ("x_cubic_5mms", "fat-frozen"), ("x_cubic_2mms", "fat"),
                                         ("x_sine_1mm_0p5hz", "fat"), ("x_sine_1mm_0p5hz", "pid-karnopp")])
def test_a_summed_time_master_gives_the_grid_masters_result(case, label):
    prep = prepare([ROOT / "scenarios" / f"{case}.toml"], backend="plain")[0]
    grid, tg = max_error(prep, label, "grid")
    summed, ts = max_error(prep, label, "summed")
    t = ts.column("time")
    assert np.max(np.abs(t - tg.column("time"))) > 0.0  # the summed master's times are off the grid
    assert np.max(np.abs(t - tg.column("time"))) < 1e-9
    assert summed == pytest.approx(grid, rel=0.02)
    # the reference itself is the same sample for sample
    np.testing.assert_array_equal(ts.column("x_ref"), tg.column("x_ref"))


def test_the_clock_snaps_a_running_sum_to_the_grid():
    h = 0.0025
    c, t = Clock(0.0), 0.0
    for k in range(1, 100001):
        got = c.advance(t, h)
        assert got == k * h
        t += h
    assert t != 100000 * h  # the running sum did drift


def test_the_clock_follows_a_host_that_changes_its_step_or_jumps():
    c = Clock(1.0)
    assert c.advance(1.0, 0.5) == 1.5
    assert c.advance(1.5, 0.25) == 1.75  # a new step size: a grid from the current time
    assert c.advance(1.75 + 0.1, 0.25) == pytest.approx(2.1)  # off the grid: a new one from t
    assert c.advance(2.1 + 1e-3 * GRID_TOLERANCE * 0.25, 0.25) == c.base + 2 * 0.25


def test_a_move_starts_at_the_grid_point_nominally_at_its_start():
    """The second move of 0 -> 5 mm -> 0 at 5 mm/s starts at 0.5 + 1 + 0.5 = 2 s: a sample within the event
    tolerance either side of it is the move's first sample (a_ref jumps there), not the rest's last."""
    traj = CubicTrajectory([0.0, 0.005, 0.0], 0.005, 0.5)
    start = traj.moves()[1][0]
    first = traj(start)
    assert first[2] != 0.0
    for noise in (-0.5 * EVENT_TOLERANCE, 0.5 * EVENT_TOLERANCE, -1e-14, 1e-14):
        assert traj(start + noise) == pytest.approx(first, abs=1e-9)
        assert traj.moving(start + noise)
    assert traj(start - 10 * EVENT_TOLERANCE)[2] == 0.0
