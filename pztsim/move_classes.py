"""The three kinds of move of a run (issue #28): what the model gives, what transfers, what is learned.

Each move (pztsim/metrics.py ``moves``) goes one way along the axis; its direction is the sign of the
reference's travel over it, x_ref(end) - x_ref(start) (0 where the axis stays, e.g. the other axis's sides of
an X-Y square).  In order:

model     move 1 (the first move of the axis): what the model gives, before any lesson
transfer  the first move in each direction not travelled before (in an alternating run, move 2): what
          the lessons of the other direction are worth here (a prior, not learning)
repeat    a move in a direction already travelled: what learning from that direction gives

The keys ``move_classes`` adds to an axis's metrics (SI units):

move_directions       per move: +1, -1, or 0 (the axis stays)
move_classes          per move: "model", "transfer", "repeat", or None (the axis stays)
transfer_max_error_m  max |e| over the transfer moves (None without one)
repeat_max_error_m    max |e| over the repeats (None without one)
repeat_mean_error_m   the mean over the repeats of each one's max |e| (None without one): the scorecard's
                      "repeats", what the repeats give on average, learning curve included
"""

from __future__ import annotations

import numpy as np

MODEL, TRANSFER, REPEAT = "model", "transfer", "repeat"
STILL_M = 1e-9  # a move whose reference travels less than this does not move the axis


def move_directions(t, x_ref, moves: list) -> list:
    """+1 / -1 / 0 per move (``moves``: dicts with "start_s" and "end_s"): the sign of the reference's travel
    from the move's first sample to its last."""
    t, x_ref = np.asarray(t), np.asarray(x_ref)
    out = []
    for m in moves:
        sel = np.nonzero((t >= m["start_s"] - 1e-12) & (t < m["end_s"] - 1e-12))[0]
        travel = float(x_ref[sel[-1]] - x_ref[sel[0]]) if sel.size else 0.0
        out.append(0 if abs(travel) < STILL_M else int(np.sign(travel)))
    return out


def classify(directions: list) -> list:
    """The class of each move from the directions in order: the first moving one "model", then the first in
    each new direction "transfer", every later one in a direction already travelled "repeat"; None where the
    axis stays."""
    seen: set = set()
    out = []
    for d in directions:
        if d == 0:
            out.append(None)
            continue
        out.append(MODEL if not seen else REPEAT if d in seen else TRANSFER)
        seen.add(d)
    return out


def move_classes(t, x_ref, moves: list) -> dict:
    """The keys of the module docstring for one axis: ``moves`` is the axis's ``moves`` list (each with
    "start_s", "end_s", "max_abs_error_m")."""
    directions = move_directions(t, x_ref, moves)
    classes = classify(directions)
    err = {c: [m["max_abs_error_m"] for m, k in zip(moves, classes) if k == c] for c in (TRANSFER, REPEAT)}
    return {"move_directions": directions, "move_classes": classes,
            "transfer_max_error_m": max(err[TRANSFER]) if err[TRANSFER] else None,
            "repeat_max_error_m": max(err[REPEAT]) if err[REPEAT] else None,
            "repeat_mean_error_m": float(np.mean(err[REPEAT])) if err[REPEAT] else None}
