"""The FAT's move table: a feedforward per direction indexed by the time since the move began (move_gain,
controller_src/pztctl/movelearn.py; docs/controllers.md, "The move table")."""

import json
import math

import pytest

from pztctl.base import ControllerParameterError
from pztctl.fat import FATLaw
from pztctl.movelearn import NoMoveTable, zero_phase

H = 0.0025  # s, the paper's 400 Hz
M = 0.1425  # kg, x's slide
C = 10.0  # N s/m, the x loop's damping (docs/controllers.md 4.3)
DIST = 2e-3  # m, one move
T_MOVE = 0.5  # s
N_DWELL = 60  # samples at rest between the moves
PULSE = 0.15  # N, a break-away-like force against every move start (decays in 20 ms)


def reference(k):
    """(x_ref, v_ref, a_ref) of a cubic move of DIST in T_MOVE, k samples after it began."""
    s = min(k * H / T_MOVE, 1.0)
    if s >= 1.0:
        return DIST, 0.0, 0.0
    return (DIST * (3 * s * s - 2 * s ** 3), DIST * (6 * s - 6 * s * s) / T_MOVE,
            DIST * (6 - 12 * s) / T_MOVE ** 2)


def run(moves=5, **params):
    """The FAT (no friction estimate, so every sample is in (10)'s branch) on a mass with damping and a force
    PULSE exp(-t/20 ms) against each move from its start, alternating directions.  Returns (commands, max |e|
    per move [m], the law)."""
    law = FATLaw(friction_model=0, **params)
    law.reset(0.0)
    x = v = 0.0
    t = 0.0
    base = 0.0
    us, peaks = [], []
    n_move = int(round(T_MOVE / H))
    for j in range(moves):
        sign = 1.0 if j % 2 == 0 else -1.0
        peak = 0.0
        for k in range(n_move + N_DWELL):
            xr, vr, ar = reference(k)
            x_ref, v_ref, a_ref = base + sign * xr, sign * vr, sign * ar
            u = law.compute(t, x, x_ref, v_ref, a_ref)
            law.advance(H)
            us.append(u)
            peak = max(peak, abs(x_ref - x))
            dist = -sign * PULSE * math.exp(-k * H / 0.02) if k < n_move else 0.0
            for _ in range(10):  # the plant at h/10
                a = (law.p["Kc"] * u + dist - C * v) / M
                v += a * H / 10
                x += v * H / 10
            t += H
        base += sign * DIST
        peaks.append(peak)
    return us, peaks, law


def test_the_table_starts_empty_and_the_first_move_each_way_is_the_law_without_it():
    n = 2 * (int(round(T_MOVE / H)) + N_DWELL)
    u_off, _, _ = run(moves=2, move_gain=0.0)
    u_on, _, law = run(moves=2)
    assert u_on[:n] == u_off[:n]  # sample for sample, exactly
    assert len(law.feedback.move.tables[1]) > 0  # learned after the first move forward


def test_a_repeated_move_learns_its_start_transient():
    """The pulse at every move start is not a constant of the direction: the memory W cannot carry it, the
    table can.  Move 5 (the second repeat forward) with the table against the law without it (measured 18.9
    against 25.5 um; what is left is the pulse's content above Q's 15 Hz, which the table does not learn)."""
    _, off, _ = run(moves=5, move_gain=0.0)
    _, on, _ = run(moves=5)
    assert on[0] == off[0] and on[1] == off[1]
    assert on[4] < 0.8 * off[4]
    assert on[4] < on[2] < off[2]  # and it keeps learning


def test_the_table_is_bounded_by_move_length():
    cap = 0.2  # s, shorter than the move
    _, _, law = run(moves=3, move_length=cap)
    table = law.feedback.move
    assert table.n_cap == round(cap / H)
    assert max(len(table.tables[1]), len(table.tables[-1]), len(table.record)) <= table.n_cap


def test_the_frozen_twin_has_no_table():
    law = FATLaw(Qf_inv=0.0)
    law.reset(0.0)
    assert isinstance(law.feedback.move, NoMoveTable)
    with pytest.raises(ControllerParameterError, match=r"parameter move_gain: has no effect with Qf_inv = 0 "
                       r"\(frozen\)"):
        FATLaw(Qf_inv=0.0, move_gain=0.8).reset(0.0)


@pytest.mark.parametrize("params, message", [
    ({"move_gain": 1.5}, r"parameter move_gain: expected <= 1"),
    ({"move_f_q": 40.0}, r"parameter move_f_q: expected below the loop's mode .* = 37.71 Hz"),
    ({"move_length": 100.0}, r"parameter move_length: expected <= 60 s"),
    ({"move_gain": 0.0, "move_f_q": 5.0}, r"parameter move_f_q: has no effect with move_gain = 0 \(no move table\)"),
    ({"basis": 1, "move_gain": 0.8}, r"parameter move_gain: has no effect with basis = 1 \(no memory per direction\)"),
    ({"move_shape": 2}, r"parameter move_shape: expected 0 or 1"),
    ({"move_gain": -0.1}, r"parameter move_gain: expected >= 0")])
def test_bad_move_table_parameters_are_refused(params, message):
    with pytest.raises(ControllerParameterError, match=message):
        FATLaw(**params).reset(0.0)


def test_the_low_pass_is_zero_phase_and_keeps_a_constant():
    pulse = [math.exp(-((k - 50) / 6.0) ** 2) for k in range(101)]
    y = zero_phase(pulse, 0.2)
    assert max(range(101), key=lambda k: y[k]) == 50  # no delay
    assert all(abs(y[k] - y[100 - k]) < 1e-3 for k in range(101))  # symmetric up to the end samples' starts
    assert zero_phase([0.3] * 20, 0.2) == pytest.approx([0.3] * 20, rel=1e-12)


def test_the_table_survives_get_and_set_state():
    _, _, law = run(moves=3)
    state = json.loads(json.dumps(law.get_state()))
    twin = FATLaw(friction_model=0)
    twin.set_state(state)
    assert twin.feedback.move.tables == law.feedback.move.tables
    assert (twin.feedback.move.dm, twin.feedback.move.k) == (law.feedback.move.dm, law.feedback.move.k)


def test_the_table_is_the_fats_default_and_not_the_papers():
    assert FATLaw().p["move_gain"] == 0.5 and FATLaw().p["move_shape"] == 1
    law = FATLaw.preset("paper")
    law.reset(0.0)
    assert isinstance(law.feedback.move, NoMoveTable)


def test_a_reversal_without_a_rest_begins_no_table_move():
    """A sine's half periods: the move from rest is recorded, the one begun by a sign change of v_ref is not."""
    law = FATLaw(friction_model=0)
    law.reset(0.0)
    table = law.feedback.move
    for k in range(200):
        v = 1e-3 * math.sin(2 * math.pi * (k + 0.5) / 100)  # never 0 at a sample after the start
        law.compute(k * H, 0.0, 0.0, v, 0.0)
        law.advance(H)
        assert table.k == (k if k < 50 else -1)
    assert len(table.tables[1]) == 50 and table.tables[-1] == [] and table.record == []
