"""X-Y figures: one controller's contour (<label>.png) and the controllers compared (comparison.png).

The contour error (the distance of the measured point from the commanded path, metrics.contour_error) is
drawn against the position along the path of the measured point: the arc length from the first point
(polylines, mm) or the angle turned from the start (circles, degrees), from the point of the path nearest
to it.  The encoder quantizes x and y to 0.1 µm, so the contour error of a run that tracks well takes a
few values: its samples are drawn as dots, with their moving maximum over 50 ms as the line.  The path
view draws the measured path with its deviation from the path averaged over 50 ms and magnified by a
round factor (written in the title, with the length one encoder count then draws): averaged, a one-count
flicker does not draw a comb, and the factor is capped so that one count draws at most 1 % of the path's
size (a one-count offset stays a detail, not a second square).

Moves: the sides of a polyline, the turns of a circle (side/turn 1 in the tint of move 1).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..metrics import REVERSAL_WINDOW_S
from ..units import MM, UM
from . import style
from .style import controller_colors, grid, legend_below, legend_right, thin

WINDOW_S = 0.050  # s: the moving maximum of the contour error, the mean of the drawn deviation
PATH_SIZE_SHARE = 0.08  # the largest (averaged) deviation draws at about this share of the path's size
COUNT_SHARE = 0.01  # and one encoder count at most at this share (a one-count offset stays a detail)


def is_circle(path) -> bool:
    return hasattr(path, "R")


# --- positions along the path ---------------------------------------------------------------------------------
def _polyline(path):
    pts = np.asarray(path.points, dtype=float)
    lengths = np.hypot(*np.diff(pts, axis=0).T)
    return pts, lengths, np.concatenate([[0.0], np.cumsum(lengths)])


def reference_position(path, t) -> np.ndarray:
    """The position along the path of the commanded point at the times ``t``: degrees turned (circle) or
    the arc length [m] (polyline)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if is_circle(path):
        return np.degrees(np.array([path.angle(tk)[0] for tk in t]) - path.theta0)
    _, _, cum = _polyline(path)
    out = np.zeros_like(t)
    for k, (ts, T, _, _, (a0, a1, a2, a3), _) in enumerate(path.segments):
        s = np.clip(t - ts, 0.0, T)
        out = np.where(t >= ts, cum[k] + a0 + s * (a1 + s * (a2 + s * a3)), out)
    return out


def path_position(path, t, x, y) -> np.ndarray:
    """The position along the path of each measured point (x, y): of the path's point nearest to it,
    degrees turned from the start (circle) or arc length [m] (polyline).  Where a path passes a point twice
    (a closed polyline's first and last corner, a circle's turns) the position is the one near the
    commanded point of the same sample."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ref = reference_position(path, t)
    if is_circle(path):
        theta = np.degrees(np.unwrap(np.arctan2(y - path.cy, x - path.cx)) - path.theta0)
        return theta + 360.0 * np.round((ref - theta) / 360.0)
    pts, lengths, cum = _polyline(path)
    k_ref = np.clip(np.searchsorted(cum, ref, side="right") - 1, 0, len(lengths) - 1)
    best, pos = np.full(x.shape, np.inf), np.zeros(x.shape)
    for j, (a, b) in enumerate(zip(pts[:-1], pts[1:])):
        d = b - a
        u = np.clip(((x - a[0]) * d[0] + (y - a[1]) * d[1]) / (lengths[j] ** 2), 0.0, 1.0)
        dist = np.hypot(x - a[0] - u * d[0], y - a[1] - u * d[1])
        dist = np.where(np.abs(j - k_ref) <= 1, dist, np.inf)  # the segments next to the commanded one
        closer = dist < best
        best, pos = np.where(closer, dist, best), np.where(closer, cum[j] + u * lengths[j], pos)
    return pos


def position_unit(path) -> tuple:
    """(factor, axis label) of the path position: degrees as they are, arc lengths in mm."""
    if is_circle(path):
        return 1.0, "position along the circle: angle turned from the start [°]"
    return 1.0 / MM, "position along the path: arc length from the first point [mm]"


def moves(path) -> tuple:
    """([(start, end)] times of the moves, their name): the sides of a polyline, the turns of a circle."""
    if not is_circle(path):
        return [(ts, ts + T) for ts, T, *_ in path.segments], "side"
    t0, t1 = path.dwell, path.dwell + path.T_motion
    cuts = [t0]
    for k in range(1, int(math.ceil(path.cycles - 1e-9))):
        lo, hi, goal = t0, t1, path.theta0 + 2.0 * math.pi * k
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if path.angle(mid)[0] < goal else (lo, mid)
        cuts.append(0.5 * (lo + hi))
    cuts.append(t1)
    return list(zip(cuts[:-1], cuts[1:])), "turn"


def _size(path) -> float:
    if is_circle(path):
        return 2.0 * path.R
    pts = np.asarray(path.points)
    return float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1])))


def round_scale(raw: float) -> float:
    """The largest of 1, 2, 5 x 10^n not above ``raw`` (at least 1)."""
    if not raw > 1.0:
        return 1.0
    exp = math.floor(math.log10(raw))
    return max(m * 10 ** exp for m in (1, 2, 5) if m * 10 ** exp <= raw)


def _deviation(path, trace, n):
    """(nearest point x, y, deviation x, y averaged over n samples) of the measured points [m]."""
    from scipy.ndimage import uniform_filter1d  # here: one-axis figures do not pay scipy.ndimage's import

    x, y = trace.column("x"), trace.column("y")
    nx, ny = path.nearest(x, y)
    return nx, ny, uniform_filter1d(x - nx, n, mode="nearest"), uniform_filter1d(y - ny, n, mode="nearest")


def _split(t, e, mv):
    """(max of e in move 1, max of e in the moves 2+) over their [start, end)."""
    def mx(a, b):
        sel = (t >= a - 1e-12) & (t < b - 1e-12)
        return float(e[sel].max()) if sel.any() else None

    first = mx(*mv[0]) if mv else None
    rest = [v for v in (mx(a, b) for a, b in mv[1:]) if v is not None]
    return first, (max(rest) if rest else None)


# --- the figure -----------------------------------------------------------------------------------------------
def _mark_path_positions(ax, path, sched, pf, ends):
    """Tints of the moves along the path; the axes' reversals (circle) or the corners (polyline) on top."""
    for i, (a, b) in enumerate(zip(ends[:-1], ends[1:])):
        ax.axvspan(a, b, color=style.move_tint(i), lw=0, zorder=0)
    top = ax.secondary_xaxis("top")
    top.tick_params(labelsize="small", length=2)
    if is_circle(path):
        for tr, _ in sched.reversals:
            lo, hi = reference_position(path, [tr - REVERSAL_WINDOW_S, tr + REVERSAL_WINDOW_S]) * pf
            ax.axvspan(lo, hi, color=style.REVERSAL_COLOR, alpha=0.35, lw=0, zorder=0.5)
        rev = [(float(reference_position(path, tr)[0]) * pf, axis) for tr, axis in sched.reversals]
        top.set_xticks([p for p, _ in rev], labels=[f"{a} rev" for _, a in rev])
        top.set_xlabel("where an axis reverses", fontsize="small")
        return [Patch(facecolor=style.REVERSAL_COLOR, alpha=0.35,
                      label=f"axis reversal ±{REVERSAL_WINDOW_S * 1e3:.0f} ms")]
    _, _, cum = _polyline(path)
    top.set_xticks(cum * pf, labels=[f"P{i}" for i in range(len(cum))])
    top.set_xlabel("points of the polyline (the rests at the corners stack on them)", fontsize="small")
    for c in cum[1:-1]:
        ax.axvline(c * pf, color="0.5", lw=0.6, ls="--", zorder=0.5)
    return []


def _errors(ax, x, e, c, n, z, gid, label=None):
    """The contour error samples as dots and their moving maximum as a line."""
    from scipy.ndimage import maximum_filter1d

    ax.plot(x, e / UM, ".", color=c, ms=1.8, alpha=0.35, mec="none", zorder=3 + z, gid=gid)
    return ax.plot(*thin(x, maximum_filter1d(e, n, mode="nearest") / UM), color=c, lw=1.1, zorder=4 + z, gid=gid,
                   label=label)[0]


def plot_xy(runs: dict, path, title: str, file=None, *, colors=None):
    """Contours of the X-Y runs ({label: run with .trace and .metrics (the contour metrics with "axes")}):
    the path view (deviation averaged and magnified), the contour error [µm] against the position along the
    path and against time, both axes' commands against time [V]."""
    first = next(iter(runs.values())).trace
    t = first.column("time")
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    n = max(1, int(round(WINDOW_S / dt)))
    mv, word = moves(path)
    sched = style.schedule(t, {a: first.column(f"{a}_v_ref") for a in ("x", "y")}, mv, word)
    fig = Figure(figsize=(15, 12), layout="constrained")
    gs = fig.add_gridspec(4, 2, width_ratios=(1.0, 1.5), height_ratios=(2.5, 1.1, 0.9, 0.9))
    ax_xy = fig.add_subplot(gs[0, 0])
    ax_s = fig.add_subplot(gs[0, 1])
    ax_t = fig.add_subplot(gs[1, :])
    ax_ux = fig.add_subplot(gs[2, :], sharex=ax_t)
    ax_uy = fig.add_subplot(gs[3, :], sharex=ax_t)

    ts = np.linspace(0.0, path.duration, 4000)
    ref = np.array([path(tk) for tk in ts])
    ax_xy.plot(ref[:, 0] / MM, ref[:, 3] / MM, color=style.REFERENCE_COLOR, lw=0.8, label="commanded path")
    sx, sy = path.start
    ax_xy.plot(sx / MM, sy / MM, "k>", ms=7, label="start")
    pf, plabel = position_unit(path)
    deviations = {label: _deviation(path, r.trace, n) for label, r in runs.items()}
    worst = max(float(np.hypot(d[2], d[3]).max()) for d in deviations.values())
    q = style.encoder_quantum(first.column("x"))
    raw = PATH_SIZE_SHARE * _size(path) / worst if worst > 0.0 else 1.0
    scale = round_scale(min(raw, COUNT_SHARE * _size(path) / q) if q else raw)
    legend_lines = {}
    for z, (label, r) in enumerate(sorted(runs.items(), key=lambda kv: -kv[1].metrics["max_contour_error_m"])):
        c = (colors or controller_colors(runs))[label]
        nx, ny, dx, dy = deviations[label]
        ax_xy.plot((nx + scale * dx) / MM, (ny + scale * dy) / MM, color=c, lw=1.0, zorder=3 + z, gid=label,
                   label=label)
        e = r.trace.column("contour_error")
        s = path_position(path, t, r.trace.column("x"), r.trace.column("y")) * pf
        lab = "\n".join([label, *style.contour_metric_lines(r.metrics, _split(t, e, mv), word)])
        legend_lines[label] = _errors(ax_s, s, e, c, n, z, label, lab)
        _errors(ax_t, t, e, c, n, z, label, label)
        for a, col in ((ax_ux, "x_u"), (ax_uy, "y_u")):
            a.plot(*thin(t, r.trace.column(col)), color=c, lw=0.8, zorder=3 + z, gid=label, label=label)

    # the contour error against the position along the path
    ends = [0.0, *(float(reference_position(path, b)[0]) * pf for _, b in mv)]
    marks = _mark_path_positions(ax_s, path, sched, pf, ends)
    if q is not None:
        for a in (ax_s, ax_t):
            a.axhline(q / UM, color="0.3", lw=0.7, ls=":", zorder=1)
        marks.append(Line2D([], [], color="0.3", lw=0.7, ls=":", label=f"1 encoder count ({q / UM:g} µm)"))
    key = [Line2D([], [], color="0.3", ls="none", marker=".", ms=5, label="samples"),
           Line2D([], [], color="0.3", lw=1.1, label=f"moving max over {WINDOW_S * 1e3:.0f} ms")]
    legend_right(ax_s, [*(legend_lines[k] for k in runs), *key, *marks], labelspacing=0.9)
    pad = 0.01 * (ends[-1] - ends[0])
    ax_s.set_xlim(ends[0] - pad, ends[-1] + pad)
    ax_s.set_xlabel(plabel)
    ax_s.set_ylabel("contour error [µm]")

    # the contour error and the commands against time
    style.shade_moves(ax_t, sched)
    style.mark_windows(ax_t, sched)
    ax_t.set_ylabel("contour error [µm]")
    legend_right(ax_t, [*style.move_handles(sched), *style.window_handles(sched)])
    style.number_moves(ax_t, sched)
    for a, axis in ((ax_ux, "x"), (ax_uy, "y")):
        style.shade_moves(a, sched)
        style.mark_windows(a, sched, axis)
        a.set_ylabel(f"{axis} command [V]")
        by_label = {h.get_label(): h for h in a.get_lines()}
        legend_right(a, [*(by_label[k] for k in runs), *style.window_handles(sched, axis)[:-1]])
    for a in (ax_s, ax_t):
        a.set_ylim(bottom=0.0)
    for a in (ax_s, ax_t, ax_ux, ax_uy):
        grid(a)
    for a in (ax_t, ax_ux):
        a.tick_params(labelbottom=False)
    ax_uy.set_xlabel("time [s]")

    ax_xy.set_aspect("equal", adjustable="box")
    ax_xy.set_xlabel("x [mm]")
    ax_xy.set_ylabel("y [mm]")
    grid(ax_xy)
    drawn = q * scale if q else 0.0
    count = "" if not q else (f": 1 encoder count draws {drawn / MM:.2g} mm" if drawn >= 10 * UM
                              else f": 1 encoder count draws {drawn / UM:.2g} µm")
    ax_xy.set_title(f"measured path: its deviation from the path (mean over {WINDOW_S * 1e3:.0f} ms)\n"
                    f"magnified ×{scale:g}{count}", fontsize="medium")
    legend_below(ax_xy, ncol=2, bbox_to_anchor=(0.5, -0.13))
    fig.suptitle(title)
    style.save(fig, file)
    return fig
