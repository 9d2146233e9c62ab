"""The three kinds of move (pztsim/move_classes.py) on a synthetic trace whose answer is known: move 1 is the
model's, the first move in a new direction the transfer, a move in a direction already travelled a repeat."""

import numpy as np
import pytest

from pztsim.metrics import move_metrics
from pztsim.move_classes import classify, move_classes


def _trace(waypoints, errors, step=0.01, move_s=1.0, dwell_s=0.5):
    """A reference through ``waypoints`` (linear moves of ``move_s``, ``dwell_s`` at rest before each) and a
    measured position off it by a constant ``errors[i]`` during move i (0 at rest): (t, x_ref, x, moves)."""
    t = np.arange(0.0, dwell_s + len(errors) * (move_s + dwell_s) + step / 2, step)
    x_ref, x = np.full(t.shape, float(waypoints[0])), np.full(t.shape, float(waypoints[0]))
    moves = []
    for i, e in enumerate(errors):
        start = dwell_s + i * (move_s + dwell_s)
        end = start + move_s
        moves.append((start, end))
        sel = (t >= start - 1e-12) & (t < end - 1e-12)
        frac = (t[sel] - start) / move_s
        x_ref[sel] = waypoints[i] + frac * (waypoints[i + 1] - waypoints[i])
        x[sel] = x_ref[sel] - e
        after = t >= end - 1e-12
        x_ref[after] = x[after] = waypoints[i + 1]
    return t, x_ref, x, moves


def test_an_alternating_run_is_model_transfer_then_repeats():
    errors = [8e-6, 6e-6, 4e-6, 3e-6, 2e-6, 1e-6]
    t, x_ref, x, moves = _trace([0, 5e-3, 0, 5e-3, 0, 5e-3, 0], errors)
    m = move_metrics(t, x_ref, x, moves)
    got = move_classes(t, x_ref, m)
    assert got["move_directions"] == [1, -1, 1, -1, 1, -1]
    assert got["move_classes"] == ["model", "transfer", "repeat", "repeat", "repeat", "repeat"]
    assert got["transfer_max_error_m"] == pytest.approx(6e-6, rel=1e-9)
    assert got["repeat_max_error_m"] == pytest.approx(4e-6, rel=1e-9)
    assert got["repeat_mean_error_m"] == pytest.approx(np.mean([4e-6, 3e-6, 2e-6, 1e-6]), rel=1e-9)


def test_repeats_in_one_direction_and_a_still_axis():
    """Three moves the same way are model, repeat, repeat (no transfer); a move of the other axis (this one
    stays) has no class; the first move back after them is the transfer."""
    t, x_ref, x, moves = _trace([0, 1e-3, 2e-3, 3e-3, 3e-3, 0], [5e-6, 4e-6, 3e-6, 9e-6, 7e-6])
    got = move_classes(t, x_ref, move_metrics(t, x_ref, x, moves))
    assert got["move_directions"] == [1, 1, 1, 0, -1]
    assert got["move_classes"] == ["model", "repeat", "repeat", None, "transfer"]
    assert got["transfer_max_error_m"] == pytest.approx(7e-6, rel=1e-9)
    assert got["repeat_max_error_m"] == pytest.approx(4e-6, rel=1e-9)


def test_a_run_without_repeats_or_moves():
    assert classify([]) == [] and classify([-1]) == ["model"] and classify([0, -1, 1]) == [None, "model", "transfer"]
    t, x_ref, x, moves = _trace([0, 5e-3, 0], [2e-6, 3e-6])
    got = move_classes(t, x_ref, move_metrics(t, x_ref, x, moves))
    assert got["repeat_max_error_m"] is None and got["repeat_mean_error_m"] is None
    assert got["transfer_max_error_m"] == pytest.approx(3e-6, rel=1e-9)
    assert move_classes(t, x_ref, [])["transfer_max_error_m"] is None
