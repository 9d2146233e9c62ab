"""Tracking metrics of one closed-loop run (the summary.json keys, exactly).

e = x_ref - x, with x the encoder reading the controller sees (the paper's measured error).

max_abs_error_m       max |e| over the run
rms_error_m           sqrt(mean(e^2)) over the run
steady_state_error_m  max |e| over the final 0.25 s (every trajectory ends with >= 0.25 s at rest)
max_moving_error_m    max |e| while the reference moves (the paper's "middle lag")
reversal_peak_m       max |e| within 50 ms of a velocity reversal of the reference (v_ref changes sign
                      between consecutive samples); None when the reference never reverses
control_tv_V_per_s    total variation of u per second, sum |u_k+1 - u_k| / duration (chattering)
steps, wall_s         communication steps, seconds spent in the stepping loop
moves                 per move (a cubic move, or a sine's stretch between two reversals), in order:
                      {"start_s", "end_s", "max_abs_error_m", "rms_error_m"} over [start, end): whether
                      the error falls from move to move shows whether an adaptive controller learns
"""

from __future__ import annotations

import numpy as np

FINAL_REST_S = 0.25
REVERSAL_WINDOW_S = 0.050


def compute_metrics(t, x_ref, v_ref, x, u, moving, steps, wall_s) -> dict:
    t = np.asarray(t)
    e = np.asarray(x_ref) - np.asarray(x)
    ae = np.abs(e)
    u = np.asarray(u)
    moving = np.asarray(moving, dtype=bool)
    duration = t[-1] - t[0]
    final = t >= t[-1] - FINAL_REST_S - 1e-12
    v_ref = np.asarray(v_ref)
    flips = np.nonzero(v_ref[:-1] * v_ref[1:] < 0.0)[0]
    if flips.size:
        near = np.zeros_like(moving)
        for i in flips:
            tr = 0.5 * (t[i] + t[i + 1])
            near |= np.abs(t - tr) <= REVERSAL_WINDOW_S
        reversal = float(ae[near].max())
    else:
        reversal = None
    return {
        "max_abs_error_m": float(ae.max()),
        "rms_error_m": float(np.sqrt(np.mean(e * e))),
        "steady_state_error_m": float(ae[final].max()),
        "max_moving_error_m": float(ae[moving].max()) if moving.any() else 0.0,
        "reversal_peak_m": reversal,
        "control_tv_V_per_s": float(np.abs(np.diff(u)).sum() / duration) if duration > 0 else 0.0,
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
