"""One-axis figures: a controller's run (<label>.png), the controllers compared (comparison.png) and the
error per move (learning.png).

A run is anything with ``.trace`` (pztsim/trace.py) and ``.metrics`` (pztsim/metrics.py keys with "moves"
and "axes", one axis here), i.e. a ``RunData``; its columns are named by pztsim/system.py's rule.  The tracking error e = x_ref - x (x the encoder) comes first, in µm; the position
panel shows the reference in mm (the measured x differs from it by e: at mm scale the two lines would
cover each other); the moves, the rests, the reversal windows and the final rest are marked
(style.Schedule), move 1 apart from the moves 2+; each run's headline metrics are written in its legend.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import FixedLocator

from ..system import column_name
from ..units import MM, UM
from . import style
from .style import controller_colors, grid, legend_right, thin


def _col(run, quantity):
    """One column of a one-axis run by its quantity's single-axis name (x_ref, x, u, ...)."""
    return run.trace.column(column_name(next(iter(run.metrics["axes"])), quantity))


def _schedule(run, reference):
    return style.schedule(run.trace.column("time"), {None: _col(run, "v_ref")}, style.moves_of(reference, run.metrics))


def _time_panels(ax, sched, *, windows_on=0):
    for i, a in enumerate(ax):
        style.shade_moves(a, sched)
        if i == windows_on:
            style.mark_windows(a, sched)
        grid(a)
    style.number_moves(ax[0], sched)
    ax[-1].set_xlabel("time [s]")


def _reference_panel(a, t, x_ref, sched):
    a.plot(*thin(t, x_ref / MM), color=style.REFERENCE_COLOR, lw=1.0, label="reference x_ref")
    a.set_ylabel("reference\nposition [mm]")
    legend_right(a, [a.get_lines()[0], *style.move_handles(sched)])


BRIEF_ABOVE = 3  # a comparison of more controllers than this writes only max |e| and the moves in its legend


def _error_label(label, m, brief=False):
    return "\n".join([label, *style.axis_metric_lines(m, brief=brief)])


def plot_run(run, title: str, path=None, *, reference=None, colors=None):
    """One controller's run: tracking error [µm], reference position [mm], command [V], friction [N].
    ``colors``: {label: colour} of the scenario's controllers (style.controller_colors), so that the run
    keeps its colour of the comparison."""
    return RunFigures(reference, colors).plot(run, title, path)


class RunFigures:
    """``plot_run`` for every run of one scenario on one Figure: the panels, the reference, the marks of the
    time axis and their ticks are made once (they are the same for every run of a scenario); each run's
    lines, legends and title replace the last run's, added in the state a fresh figure adds them in (its
    data limits and layout), so that each PNG has a fresh ``plot_run``'s bytes (tests/test_figure_pool.py)
    at about half its cost (no Axes, ticks or spans made again).  A run of another time axis, reference or
    schedule gets a fresh Figure.  ``plot`` returns the Figure, which the next ``plot`` changes."""

    def __init__(self, reference=None, colors=None):
        self.reference, self.colors = reference, colors
        self._fig, self._key, self._ax, self._drawn = None, None, None, []

    def _panels(self, run, t, sched):
        fig = Figure(figsize=(11, 10))
        ax = fig.subplots(4, 1, sharex=True, gridspec_kw={"height_ratios": (2.4, 1.0, 1.3, 1.3)})
        ax[0].set_ylabel("tracking error e = x_ref - x [µm]")
        _reference_panel(ax[1], t, _col(run, "x_ref"), sched)
        ax[2].set_ylabel("command [V]")
        ax[3].set_ylabel("force [N]")
        _time_panels(ax, sched)
        self._fig, self._ax = fig, ax
        self._static = [(a.dataLim.frozen(), a.ignore_existing_data_limits) for a in ax]
        self._pars = {k: getattr(fig.subplotpars, k) for k in ("left", "right", "bottom", "top", "wspace", "hspace")}

    def plot(self, run, title: str, path=None):
        tr, m = run.trace, run.metrics
        t = tr.column("time")
        label = run.label
        c = (self.colors or controller_colors([label]))[label]
        sched = _schedule(run, self.reference)
        x_ref = _col(run, "x_ref")
        key = (t.tobytes(), x_ref.tobytes(), repr(sched))
        fresh = key != self._key
        if fresh:
            self._panels(run, t, sched)
            self._key, self._drawn = key, []
        fig, ax = self._fig, self._ax
        for artist in self._drawn:
            artist.remove()
        # The state a fresh figure adds its lines in: the data limits of the panels' own artists only, the
        # default layout (axhline's data limit goes through the transforms; so do the spans': not relim)
        for a, (lim, ignore) in zip(ax, self._static):
            a.dataLim.set(lim.frozen())  # a copy: the limits are updated in place
            a.ignore_existing_data_limits = ignore
        fig.subplots_adjust(**self._pars)
        e = x_ref - _col(run, "x")
        drawn = [*ax[0].plot(*thin(t, e / UM), color=c, lw=0.7, gid=label, label=_error_label(label, m)),
                 ax[0].axhline(0.0, color="k", lw=0.5)]
        legend_right(ax[0], [drawn[0], *style.window_handles(sched)], labelspacing=0.9)
        u, u_plant = _col(run, "u"), _col(run, "u_plant")
        tu, u_thin, u_plant_thin = thin(t, u, u_plant)
        drawn += ax[2].plot(tu, u_thin, color=c, lw=0.8, gid=label, label="controller command u")
        if np.any(u_plant != u):
            drawn += ax[2].plot(tu, u_plant_thin, color="0.35", lw=0.8, ls="--", label="plant input (delayed)")
        legend_right(ax[2])
        names = {"F_hat": ("friction estimate F_hat", "-"), "f_hat": ("learned term f_hat", ":")}
        names = {k: v for k, v in names.items() if column_name(next(iter(m["axes"])), k) in tr.columns}
        tf, friction, *estimates = thin(t, _col(run, "F_friction"), *(_col(run, k) for k in names))
        drawn += ax[3].plot(tf, friction, color="k", lw=0.9, label="plant friction F (truth)")
        for (text, ls), y in zip(names.values(), estimates):
            drawn += ax[3].plot(tf, y, color=c, lw=0.9, ls=ls, gid=label, label=f"controller {text}")
        legend_right(ax[3])
        self._drawn = drawn
        for a in ax:
            a.autoscale()
        fig.suptitle(title)
        style.column_layout(fig, ax)
        style.save(fig, path)
        return fig


OUTLIER_RATIO = 3.0  # a controller whose max |e| is this many times the others' median gets a panel of its own


def outliers(peaks: dict) -> list:
    """The labels whose max |e| exceeds OUTLIER_RATIO times the median (the lower one) of all: drawn in their
    own error panel, so that one law's oscillation does not flatten the others' traces."""
    vals = sorted(peaks.values())
    median = vals[(len(vals) - 1) // 2] if vals else 0.0
    out = [k for k, v in peaks.items() if median > 0.0 and v > OUTLIER_RATIO * median]
    return out if len(out) < len(peaks) else []


def plot_comparison(runs: dict, title: str, path=None, *, reference=None):
    """Every controller of a one-axis scenario ({label: run}) overlaid: error [µm] (the largest drawn first,
    so that the smaller ones stay visible), the reference [mm], the commands [V].  The error panel spans
    every trace it shows; controllers whose max |e| is OUTLIER_RATIO times the median are drawn in a second
    error panel of their own scale (``outliers``)."""
    first = next(iter(runs.values()))
    t = first.trace.column("time")
    sched = _schedule(first, reference)
    colors = controller_colors(runs)
    peaks = {k: r.metrics["max_abs_error_m"] for k, r in runs.items()}
    apart = outliers(peaks)
    ratios = (2.4, 1.3, 0.9, 1.3) if apart else (2.6, 1.0, 1.5)
    fig = Figure(figsize=(11, 10.5 if apart else 9))
    ax = fig.subplots(len(ratios), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    ax_ref, ax_u = ax[-2], ax[-1]
    lines = {}
    for z, label in enumerate(sorted(runs, key=lambda k: -peaks[k])):
        r = runs[label]
        c = colors[label]
        te, e = thin(t, (_col(r, "x_ref") - _col(r, "x")) / UM)
        a = ax[1] if label in apart else ax[0]
        lines[label], = a.plot(te, e, color=c, lw=0.7, zorder=2 + z, gid=label,
                               label=_error_label(label, r.metrics, brief=len(runs) > BRIEF_ABOVE))
        ax_u.plot(*thin(t, _col(r, "u")), color=c, lw=0.8, zorder=2 + z, gid=label, label=label)
    for a in ax[:2] if apart else ax[:1]:
        a.axhline(0.0, color="k", lw=0.5)
    ax[0].set_ylabel("tracking error e = x_ref - x [µm]")
    legend_right(ax[0], [*(lines[k] for k in runs if k not in apart), *style.window_handles(sched)],
                 labelspacing=0.9)
    if apart:
        ax[1].set_ylabel(f"e [µm] of the laws with\nmax |e| > {OUTLIER_RATIO:g}x the median")
        legend_right(ax[1], [lines[k] for k in runs if k in apart], labelspacing=0.9)
        style.mark_windows(ax[1], sched)
    _reference_panel(ax_ref, t, _col(first, "x_ref"), sched)
    ax_u.set_ylabel("command u [V]")
    legend_right(ax_u, [h for k in runs for h in ax_u.get_lines() if h.get_label() == k])
    _time_panels(ax, sched)
    fig.suptitle(title)
    style.column_layout(fig, ax)
    style.save(fig, path)
    return fig


def plot_learning(moves: dict, title: str, path=None, *, kind: str = "cubic"):
    """Each controller's max |e| and rms e per move ({label: metrics "moves"}) as grouped bars against the
    move number: move 1 (what the model gives) hatched on its own tint, the moves 2+ (what learning gives)
    solid; integer ticks."""
    n = max(len(ms) for ms in moves.values())
    fig = Figure(figsize=(11, 6.5))
    ax = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (1.6, 1.0)})
    width = 0.8 / max(1, len(moves))
    summary = []
    colors = controller_colors(moves)
    for j, (label, ms) in enumerate(moves.items()):
        c = colors[label]
        k = np.arange(1, len(ms) + 1) + (j - 0.5 * (len(moves) - 1)) * width
        for a, key in zip(ax, ("max_abs_error_m", "rms_error_m")):
            v = np.array([mm[key] for mm in ms]) / UM
            a.bar(k[1:], v[1:], width, color=c, edgecolor=c, lw=0.5, zorder=3, gid=label)
            a.bar(k[:1], v[:1], width, color="white", edgecolor=c, hatch="////", lw=1.0, zorder=3, gid=label)
        first, rest = style.split_moves(ms)
        last = ms[-1]["max_abs_error_m"] if len(ms) > 1 else None
        summary.append(Patch(facecolor=c, edgecolor=c, label=f"{label}\n  move 1 {style.um(first)} µm · moves 2+ max "
                             f"{style.um(rest)} µm\n  last move {style.um(last)} µm"))
    for a in ax:
        a.axvspan(0.5, 1.5, color=style.MOVE1_COLOR, lw=0, zorder=0)
        a.set_ylim(bottom=0.0)
        a.set_xlim(0.5, n + 0.5)
        grid(a)
        a.grid(False, axis="x")
    ax[1].xaxis.set_major_locator(FixedLocator(np.arange(1, n + 1)))
    ax[0].set_ylabel("max |e| in the move [µm]")
    ax[1].set_ylabel("rms e in the move [µm]")
    what = "a stretch of the sine between two reversals" if kind == "sine" else "a point-to-point move"
    ax[1].set_xlabel(f"move number ({what})")
    key = [Patch(facecolor="white", edgecolor="0.3", hatch="////", label="move 1 (hatched): the model alone"),
           Patch(facecolor="0.4", edgecolor="0.4", label="moves 2+ (solid): the model and what was learned")]
    legend_right(ax[0], summary + key, labelspacing=0.9)
    fig.suptitle(title)
    style.column_layout(fig, ax, top_in=0.5)
    style.save(fig, path)
    return fig
