"""Tracking metrics of a closed-loop run (the summary.json keys, exactly); docs/metrics.md defines each.

Every run's metrics have the same keys, one axis or two: the whole run's (``run_metrics``) and, under
``"axes"``, one dict per axis ({"x": ...} for an x run, {"y": ...} for a y run, both for the X-Y table).

Per axis (``axes[axis]``), e = x_ref - x with x the encoder reading the controller sees (the paper's
measured error):

max_abs_error_m       max |e| over the run
rms_error_m           sqrt(mean(e^2)) over the run
steady_state_error_m  max |e| over the final 0.25 s (every reference ends with >= 0.25 s at rest)
steady_state_true_error_m  the same for the true position, x_ref - x_true (what the encoder's quantum and
                      its noise hide)
max_moving_error_m    max |e| while the reference moves (the paper's "middle lag")
reversal_peak_m       max |e| within 50 ms of a velocity reversal of the axis's reference (``reversal_times``);
                      None when it never reverses
control_tv_V_per_s    total variation of u per second, sum |u_k+1 - u_k| / duration (chattering)
moves                 per move (a cubic move, a sine's stretch between two reversals, a polyline side), in
                      order: {"start_s", "end_s", "max_abs_error_m", "rms_error_m"} over [start, end): whether
                      the error falls from move to move shows whether an adaptive controller learns
first_move_max_error_m   max |e| in move 1 (what the model gives; None without moves)
later_moves_max_error_m  max |e| over moves 2, 3, ... (what learning gives; None with fewer than 2 moves)
transfer_max_error_m  max |e| over the first move in each direction not travelled before (pztsim/move_classes.py;
                      None without one); each move also gets "direction" (+1, -1, 0) and "class" ("model",
                      "transfer", "repeat", None where the axis stays)
repeat_max_error_m    max |e| over the moves in a direction already travelled (None without one)
repeat_mean_error_m   the mean over those repeats of each one's max |e|: what learning gives (None without one)
corner_steady_state_m polylines: max |e| over the last 0.1 s of every corner dwell; None for other references
saturated_s           the longest stretch of consecutive samples with the command at the drive's limit,
                      |u| >= u_max [s]
regulates             False when the loop does not regulate: steady_state_error_m over 10 um (REST_LIMIT_M) or
                      saturated_s over 1 s (SATURATION_LIMIT_S); ``pztsim run``'s table says so (Kp = 0 on
                      x_cubic_5mms: 717 um, and never a word before)

The whole run: each of the per-axis keys above is the largest value over the axes (so on one axis it is
that axis's value; ``max_abs_error_m`` is the largest axis error; "moves" per move the largest over the
axes; None where every axis has None; ``regulates`` False when any axis does not regulate), and beside them

max_contour_error_m   two axes: max of the contour error, the distance of the measured point (x, y) from
                      the commanded path (exact for circles and polylines), not from the current reference
                      point; None on one axis (so are the three below)
rms_contour_error_m   sqrt(mean(contour error^2))
quadrant_glitch_m     the largest contour error within 50 ms of any axis reversal while moving; None when
                      no axis reverses while moving
corner_error_m        polylines: the largest contour error within 50 ms of arriving at or leaving a corner
steps, wall_s         communication steps, seconds spent in the stepping loop
axes                  {axis: that axis's metrics}
"""

from __future__ import annotations

import numpy as np

from .move_classes import move_classes

FINAL_REST_S = 0.25
REVERSAL_WINDOW_S = 0.050
CORNER_REST_S = 0.1
REST_LIMIT_M = 10e-6  # 100 encoder counts at rest: the paper's worst steady error is ~1 um
SATURATION_LIMIT_S = 1.0  # a cubic move of the paper's runs lasts 0.4-2.5 s; a loop pinned at u_max that long
                          # is not tracking


def regulation(t, steady_state_error_m, u, u_max) -> dict:
    """{"saturated_s", "regulates"} of one axis (the module docstring); ``u_max`` is the plant's limit [V]."""
    t, sat = np.asarray(t), np.abs(np.asarray(u)) >= u_max * (1.0 - 1e-9)
    longest = 0
    if sat.any():  # the longest run of consecutive saturated samples
        edges = np.flatnonzero(np.diff(np.concatenate(([0], sat.astype(np.int8), [0]))))
        longest = int(np.max(edges[1::2] - edges[0::2]))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    saturated = longest * dt
    return {"saturated_s": saturated,
            "regulates": bool(steady_state_error_m <= REST_LIMIT_M and saturated <= SATURATION_LIMIT_S)}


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


def contour_metrics(t, axes: dict, contour, path) -> dict:
    """The contour keys of the module docstring (two axes).  ``axes`` {axis: (x_ref, v_ref, x, u)} per axis, in
    order; ``contour`` the contour error of every sample; ``path`` the path object (its corners, for polylines)."""
    t = np.asarray(t)
    contour = np.asarray(contour)
    revs = [tr for (_, v_ref, _, _) in axes.values() for tr in reversal_times(t, v_ref)]
    m = {
        "max_contour_error_m": float(contour.max()),
        "rms_contour_error_m": float(np.sqrt(np.mean(contour ** 2))),
        "quadrant_glitch_m": window_max(t, contour, revs, REVERSAL_WINDOW_S),
        "corner_error_m": None,
    }
    corners = getattr(path, "corner_times", None)
    if corners:
        ends = corners + [ts for ts, *_ in path.segments[1:]]
        m["corner_error_m"] = window_max(t, contour, ends, REVERSAL_WINDOW_S)
    return m


def corner_rest_error(t, x_ref, x, path):
    """max |x_ref - x| over the last 0.1 s of every corner dwell of a polyline ``path``; None for a reference
    without corners."""
    corners = getattr(path, "corner_times", None)
    if not corners:
        return None
    t = np.asarray(t)
    rest = np.zeros(t.shape, dtype=bool)
    for tc in corners:
        end = tc + path.dwell
        rest |= (t >= end - CORNER_REST_S - 1e-12) & (t < end)
    return float(np.abs(np.asarray(x_ref) - np.asarray(x))[rest].max())


AXIS_KEYS = ("max_abs_error_m", "rms_error_m", "steady_state_error_m", "steady_state_true_error_m",
             "max_moving_error_m", "reversal_peak_m", "control_tv_V_per_s", "first_move_max_error_m",
             "later_moves_max_error_m", "transfer_max_error_m", "repeat_max_error_m", "repeat_mean_error_m",
             "corner_steady_state_m", "saturated_s", "regulates")  # the run's
# regulates: False when any axis's is (run_metrics), not the largest
CONTOUR_KEYS = ("max_contour_error_m", "rms_contour_error_m", "quadrant_glitch_m", "corner_error_m")


def axis_metrics(t, x_ref, v_ref, x, u, moving, moves, x_true=None, path=None, u_max=None) -> dict:
    """One axis's metrics (``AXIS_KEYS`` and "moves"): ``moves`` [(start, end)] of the reference,
    ``path`` the reference object (its corners, for polylines), ``u_max`` the plant's command limit [V] (None:
    no saturated_s and regulates)."""
    m = compute_metrics(t, x_ref, v_ref, x, u, moving, 0, 0.0, x_true)
    del m["steps"], m["wall_s"]
    m["moves"] = move_metrics(t, x_ref, x, moves)
    m.update(move_summary(m["moves"]))
    kinds = move_classes(t, x_ref, m["moves"])  # each move's direction and class, the transfer and the repeats
    for mv, d, k in zip(m["moves"], kinds.pop("move_directions"), kinds.pop("move_classes")):
        mv["direction"], mv["class"] = d, k
    m.update(kinds)
    m["corner_steady_state_m"] = corner_rest_error(t, x_ref, x, path)
    if u_max is not None:
        m.update(regulation(t, m["steady_state_error_m"], u, u_max))
    return m


def _largest(values):
    values = [v for v in values if v is not None]
    return max(values) if values else None


def run_metrics(axes: dict, contour: dict | None, steps, wall_s) -> dict:
    """The whole run's metrics (the module docstring), the same keys for one axis or two: each per-axis key
    the largest over ``axes`` {axis: axis_metrics}, the contour keys (None without ``contour``), steps,
    wall_s and "axes"."""
    out = {k: _largest(a.get(k) for a in axes.values()) for k in AXIS_KEYS}
    per_axis = [a.get("moves") or [] for a in axes.values()]
    out["moves"] = [{"start_s": ms[0]["start_s"], "end_s": ms[0]["end_s"],
                     "max_abs_error_m": max(m["max_abs_error_m"] for m in ms),
                     "rms_error_m": max(m["rms_error_m"] for m in ms)}
                    for ms in zip(*per_axis)] if per_axis else []
    regulates = [a["regulates"] for a in axes.values() if a.get("regulates") is not None]
    out["regulates"] = all(regulates) if regulates else None
    out.update(contour if contour is not None else dict.fromkeys(CONTOUR_KEYS))
    out.update(steps=int(steps), wall_s=float(wall_s), axes=axes)
    return out
