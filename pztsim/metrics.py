"""Tracking metrics of a closed-loop run (the summary.json keys, exactly); docs/metrics.md defines each.

Per axis, e = x_ref - x with x the encoder reading the controller sees (the paper's measured error):

max_abs_error_m       max |e| over the run
rms_error_m           sqrt(mean(e^2)) over the run
steady_state_error_m  max |e| over the final 0.25 s (every reference ends with >= 0.25 s at rest)
steady_state_true_error_m  the same for the true position, x_ref - x_true (what the encoder's quantum and
                      its noise hide)
max_moving_error_m    max |e| while the reference moves (the paper's "middle lag")
reversal_peak_m       max |e| within 50 ms of a velocity reversal of the reference (``reversal_times``);
                      None when the reference never reverses
control_tv_V_per_s    total variation of u per second, sum |u_k+1 - u_k| / duration (chattering)
moves                 per move (a cubic move, or a sine's stretch between two reversals), in order:
                      {"start_s", "end_s", "max_abs_error_m", "rms_error_m"} over [start, end): whether
                      the error falls from move to move shows whether an adaptive controller learns
first_move_max_error_m   max |e| in move 1 (what the model gives; None without moves)
later_moves_max_error_m  max |e| over moves 2, 3, ... (what learning gives; None with fewer than 2 moves)
steps, wall_s         communication steps, seconds spent in the stepping loop

Two axes (the X-Y table), with the contour error = the distance of the measured point (x, y) from the
commanded path (exact for circles and polylines), not from the current reference point:

max_contour_error_m, rms_contour_error_m
max_axis_error_m      {"x": .., "y": ..}: max |x_ref - x| per axis
steady_state_error_m  {"x": .., "y": ..}: max |e| per axis over the final 0.25 s (at rest)
quadrant_glitch_m     the largest contour error within 50 ms of any axis reversal while moving; None when
                      no axis reverses while moving
corner_error_m        polylines: the largest contour error within 50 ms of arriving at or leaving a corner
corner_steady_state_m polylines: {"x": .., "y": ..}: max |e| per axis over the last 0.1 s of every corner dwell
control_tv_V_per_s    {"x": .., "y": ..}
"""

from __future__ import annotations

import numpy as np

FINAL_REST_S = 0.25
REVERSAL_WINDOW_S = 0.050
CORNER_REST_S = 0.1


def reversal_times(t, v, *, max_gap_samples=1) -> list:
    """Times where v changes sign while moving: between consecutive nonzero samples of opposite sign that are
    at most ``max_gap_samples`` zero samples apart (a reversal through a sample of exactly 0 is a reversal; a
    stop-and-go through a longer rest is not)."""
    t, v = np.asarray(t), np.asarray(v)
    nz = np.nonzero(v != 0.0)[0]
    if nz.size < 2:
        return []
    flips = np.nonzero((np.sign(v[nz[:-1]]) != np.sign(v[nz[1:]])) & (nz[1:] - nz[:-1] <= max_gap_samples + 1))[0]
    return [0.5 * (t[nz[j]] + t[nz[j + 1]]) for j in flips]


def window_max(t, values, centres, half_width):
    """max of ``values`` within ``half_width`` of any of ``centres`` (None when there is no centre)."""
    if not len(centres):
        return None
    t = np.asarray(t)
    near = np.zeros(t.shape, dtype=bool)
    for c in centres:
        near |= np.abs(t - c) <= half_width + 1e-12
    return float(np.asarray(values)[near].max())


def total_variation_rate(t, u) -> float:
    duration = t[-1] - t[0]
    return float(np.abs(np.diff(np.asarray(u))).sum() / duration) if duration > 0 else 0.0


def compute_metrics(t, x_ref, v_ref, x, u, moving, steps, wall_s, x_true=None) -> dict:
    """The metrics of one axis (the module docstring), without ``moves``; with ``x_true`` also the
    steady-state error of the true position."""
    t = np.asarray(t)
    e = np.asarray(x_ref) - np.asarray(x)
    ae = np.abs(e)
    moving = np.asarray(moving, dtype=bool)
    final = t >= t[-1] - FINAL_REST_S - 1e-12
    extra = {} if x_true is None else \
        {"steady_state_true_error_m": float(np.abs(np.asarray(x_ref) - np.asarray(x_true))[final].max())}
    return {
        "max_abs_error_m": float(ae.max()),
        "rms_error_m": float(np.sqrt(np.mean(e * e))),
        "steady_state_error_m": float(ae[final].max()),
        "max_moving_error_m": float(ae[moving].max()) if moving.any() else 0.0,
        "reversal_peak_m": window_max(t, ae, reversal_times(t, v_ref), REVERSAL_WINDOW_S),
        **extra,
        "control_tv_V_per_s": total_variation_rate(t, u),
        "steps": int(steps),
        "wall_s": float(wall_s),
    }


def move_metrics(t, x_ref, x, moves) -> list:
    """The ``moves`` entry: for each (start, end) the max and rms of e = x_ref - x over [start, end)."""
    t = np.asarray(t)
    e = np.asarray(x_ref) - np.asarray(x)
    out = []
    for start, end in moves:
        sel = (t >= start - 1e-12) & (t < end - 1e-12)
        if not sel.any():
            continue
        out.append({"start_s": float(start), "end_s": float(end), "max_abs_error_m": float(np.abs(e[sel]).max()),
                    "rms_error_m": float(np.sqrt(np.mean(e[sel] ** 2)))})
    return out


def move_summary(moves: list) -> dict:
    """Move 1 (what the model gives, before any lesson) apart from moves 2+ (what learning gives): the max
    |e| of the first move, and over every later one (None without such moves)."""
    return {"first_move_max_error_m": moves[0]["max_abs_error_m"] if moves else None,
            "later_moves_max_error_m": max(m["max_abs_error_m"] for m in moves[1:]) if len(moves) > 1 else None}


def contour_error(path, x, y) -> np.ndarray:
    """The distance of each measured point (x, y) from the commanded path [m]."""
    return np.asarray(path.distance(np.asarray(x), np.asarray(y)), dtype=float)


def contour_metrics(t, axes: dict, contour, path, steps, wall_s) -> dict:
    """The two-axis metrics of the module docstring.  ``axes`` {axis: (x_ref, v_ref, x, u)} per axis, in order;
    ``contour`` the contour error of every sample; ``path`` the path object (its corners, for polylines)."""
    t = np.asarray(t)
    contour = np.asarray(contour)
    errors = {a: np.asarray(x_ref) - np.asarray(x) for a, (x_ref, _, x, _) in axes.items()}
    final = t >= t[-1] - FINAL_REST_S - 1e-12
    revs = [tr for (_, v_ref, _, _) in axes.values() for tr in reversal_times(t, v_ref)]
    m = {
        "max_contour_error_m": float(contour.max()),
        "rms_contour_error_m": float(np.sqrt(np.mean(contour ** 2))),
        "max_axis_error_m": {a: float(np.abs(e).max()) for a, e in errors.items()},
        "steady_state_error_m": {a: float(np.abs(e[final]).max()) for a, e in errors.items()},
        "quadrant_glitch_m": window_max(t, contour, revs, REVERSAL_WINDOW_S),
        "corner_error_m": None,
        "corner_steady_state_m": None,
        "control_tv_V_per_s": {a: total_variation_rate(t, u) for a, (_, _, _, u) in axes.items()},
        "steps": int(steps),
        "wall_s": float(wall_s),
    }
    corners = getattr(path, "corner_times", None)
    if corners:
        ends = corners + [ts for ts, *_ in path.segments[1:]]
        m["corner_error_m"] = window_max(t, contour, ends, REVERSAL_WINDOW_S)
        rest = np.zeros(t.shape, dtype=bool)
        for tc in corners:
            end = tc + path.dwell
            rest |= (t >= end - CORNER_REST_S - 1e-12) & (t < end)
        m["corner_steady_state_m"] = {a: float(np.abs(e[rest]).max()) for a, e in errors.items()}
    return m
