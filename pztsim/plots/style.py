"""What every figure shares: one colour per controller, the units shown, the marks of the time axis, legends.

Colours.  ``controller_color(label)`` is the colour of a controller in every figure (per-controller,
comparison, learning, X-Y, sweep): a fixed colour for the project's labels, and for any other label one
of a second palette picked by a CRC-32 of the label (stable across runs and processes, unlike ``hash``).

Units.  Samples are SI; figures show e in µm, positions in mm, speeds in mm/s, commands in V, forces in N,
time in s (pztsim/units.py).

The time axis.  ``Schedule`` holds what a run's time panels are marked with: the moves (move 1 in its own
tint, the moves 2+ in alternating tints, the rests white), the reversals of the reference (a grey band of
±metrics.REVERSAL_WINDOW_S, where reversal_peak_m is measured) and the final rest of the steady-state
metric (hatched, metrics.FINAL_REST_S).

Legends go outside the data area (right of the axes: ``legend_right``; below: ``legend_below``); the
metrics of a run are written into its legend entry (``axis_metric_lines``, ``contour_metric_lines``).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np
from matplotlib.patches import Patch

from ..metrics import FINAL_REST_S, REVERSAL_WINDOW_S, reversal_times
from ..units import UM

# --- one colour per controller ---------------------------------------------------------------------------
CONTROLLER_COLORS = {
    "pid-karnopp": "#1f77b4",  # blue
    "pid-tuned": "#17becf",  # cyan
    "pid-lugre": "#2ca02c",  # green
    "pid-paper": "#9467bd",  # purple
    "fat": "#ff7f0e",  # orange
    "fat-frozen": "#8c564b",  # brown
    "fat-paper": "#e377c2",  # pink
}
FALLBACK_COLORS = ("#d62728", "#17becf", "#bcbd22", "#7f7f7f", "#393b79", "#637939", "#8c6d31", "#843c39",
                   "#7b4173", "#3182bd", "#31a354", "#e6550d")


def controller_color(label: str) -> str:
    """The colour of controller ``label`` in every figure (a hex string)."""
    if label in CONTROLLER_COLORS:
        return CONTROLLER_COLORS[label]
    return FALLBACK_COLORS[zlib.crc32(label.encode("utf-8")) % len(FALLBACK_COLORS)]


# --- marks of the time axis --------------------------------------------------------------------------------
MOVE1_COLOR = "#fff1b8"  # pale yellow: move 1, what the model gives
MOVES_COLORS = ("#dde8f4", "#ebf1f9")  # pale blues, alternating: moves 2+, what learning gives
REVERSAL_COLOR = "0.55"
FINAL_HATCH = "////"
REFERENCE_COLOR = "k"
DPI = 110


@dataclass
class Schedule:
    """What a run's time axis is marked with (seconds)."""

    moves: list = field(default_factory=list)  # [(start, end)] in order
    reversals: list = field(default_factory=list)  # [(time, axis name or None)]
    final: tuple | None = None  # (start, end) of the final rest (steady-state metric)
    move_word: str = "move"  # "move", "stretch", "side", "turn": what a move is called


def moves_of(reference=None, metrics=None) -> list:
    """[(start, end)] of the moves: ``reference.moves()`` when given, else the metrics' "moves"."""
    if reference is not None and hasattr(reference, "moves"):
        return [(float(a), float(b)) for a, b in reference.moves()]
    return [(m["start_s"], m["end_s"]) for m in (metrics or {}).get("moves", [])]


def schedule(t, v_refs: dict, moves: list, move_word: str = "move") -> Schedule:
    """The Schedule of a run: ``v_refs`` {axis: reference velocity column} for the reversals."""
    t = np.asarray(t)
    revs = [(tr, axis) for axis, v in v_refs.items() for tr in reversal_times(t, v)]
    final = (float(t[-1]) - FINAL_REST_S, float(t[-1])) if len(t) else None
    end = float(t[-1]) if len(t) else 0.0
    return Schedule([(a, b) for a, b in moves if a < end], sorted(revs, key=lambda r: r[0]), final, move_word)


def plural(word: str) -> str:
    return word + ("es" if word.endswith("ch") else "s")


def move_tint(i: int) -> str:
    return MOVE1_COLOR if i == 0 else MOVES_COLORS[i % 2]


def shade_moves(ax, sched: Schedule) -> None:
    """Move 1 and the moves 2+ as tinted spans behind the data; the rests stay white."""
    for i, (a, b) in enumerate(sched.moves):
        ax.axvspan(a, b, color=move_tint(i), lw=0, zorder=0)


def mark_windows(ax, sched: Schedule, axis: str | None = None) -> None:
    """The reversal windows (of ``axis`` only, when given) and the final rest, behind the data."""
    for tr, a in sched.reversals:
        if axis is None or a == axis:
            ax.axvspan(tr - REVERSAL_WINDOW_S, tr + REVERSAL_WINDOW_S, color=REVERSAL_COLOR, alpha=0.35, lw=0,
                       zorder=0.5)
    if sched.final is not None:
        ax.axvspan(*sched.final, facecolor="none", edgecolor="0.6", hatch=FINAL_HATCH, lw=0, zorder=0.5)


def number_moves(ax, sched: Schedule) -> None:
    """The move numbers as ticks on top of ``ax`` (outside the data area)."""
    if not sched.moves:
        return
    top = ax.secondary_xaxis("top")
    centres = [0.5 * (a + b) for a, b in sched.moves]
    step = max(1, int(np.ceil(len(centres) / 24)))
    top.set_xticks(centres[::step], labels=[str(i + 1) for i in range(0, len(centres), step)])
    top.tick_params(length=0, labelsize="small", pad=1)
    top.set_xlabel(f"{sched.move_word} number", fontsize="small", labelpad=2)


def move_handles(sched: Schedule) -> list:
    """Legend entries explaining the tints of the moves and the rests."""
    w = sched.move_word
    if not sched.moves:
        return []
    out = [Patch(facecolor=MOVE1_COLOR, edgecolor="0.8", label=f"{w} 1 (the model)")]
    if len(sched.moves) > 1:
        out.append(Patch(facecolor=MOVES_COLORS[0], edgecolor="0.8", label=f"{plural(w)} 2+ (learning)"))
    out.append(Patch(facecolor="white", edgecolor="0.8", label="at rest"))
    return out


def window_handles(sched: Schedule, axis: str | None = None) -> list:
    """Legend entries of the reversal windows (of ``axis`` only, when given) and the final rest."""
    out = []
    if any(axis is None or a == axis for _, a in sched.reversals):
        who = f"{axis} " if axis else ""
        out.append(Patch(facecolor=REVERSAL_COLOR, alpha=0.35,
                         label=f"{who}reversal ±{REVERSAL_WINDOW_S * 1e3:.0f} ms"))
    if sched.final is not None:
        out.append(Patch(facecolor="white", edgecolor="0.6", hatch=FINAL_HATCH,
                         label=f"final {FINAL_REST_S:g} s (steady state)"))
    return out


# --- legends outside the data area --------------------------------------------------------------------------
def legend_right(ax, handles=None, **kw):
    """A legend right of ``ax``, top-aligned with it (constrained layout makes room for it)."""
    kw = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0, "fontsize": "small",
          "handlelength": 1.6, **kw}
    return ax.legend(handles=handles, **kw) if handles is not None else ax.legend(**kw)


def legend_below(ax, handles=None, ncol=2, **kw):
    """A legend below ``ax`` (under its x label)."""
    kw = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.12), "borderaxespad": 0.0, "fontsize": "small",
          "ncol": ncol, **kw}
    return ax.legend(handles=handles, **kw) if handles is not None else ax.legend(**kw)


def grid(ax) -> None:
    ax.grid(True, lw=0.4, color="0.85")
    ax.set_axisbelow(True)


# --- the headline metrics, written into the legend -----------------------------------------------------------
def um(v, digits=2) -> str:
    return "-" if v is None else f"{v / UM:.{digits}f}"


def split_moves(moves: list) -> tuple:
    """(max |e| of move 1, max |e| of the moves 2+) from a metrics "moves" list (None where there is none)."""
    first = moves[0]["max_abs_error_m"] if moves else None
    rest = max((m["max_abs_error_m"] for m in moves[1:]), default=None)
    return first, rest


def axis_metric_lines(m: dict, move_word: str = "move", brief: bool = False) -> list:
    """The headline metrics of one axis (pztsim/metrics.py keys) as short lines; ``brief``: max |e| and the
    moves only (a comparison of many controllers; each one's own figure has the rest)."""
    first, rest = split_moves(m.get("moves") or [])
    lines = [f"max |e| {um(m['max_abs_error_m'])} µm"]
    if first is not None:
        lines.append(f"  moving: {move_word} 1 {um(first)} · {plural(move_word)} 2+ {um(rest)} µm")
    if brief:
        return lines
    if m.get("reversal_peak_m") is not None:
        lines.append(f"reversal peak {um(m['reversal_peak_m'])} µm")
    lines.append(f"steady-state e {um(m['steady_state_error_m'])} µm")
    lines.append(f"TV(u) {m['control_tv_V_per_s']:.2f} V/s")
    return lines


def contour_metric_lines(m: dict, split=None, move_word: str = "move") -> list:
    """The headline contour metrics (pztsim/metrics.py contour keys, the axes' from "axes"); ``split`` (move 1, moves 2+) max
    contour error when known."""
    xy = lambda key, f=um: "/".join(f(ax[key]) for ax in m["axes"].values())  # noqa: E731
    lines = [f"max contour {um(m['max_contour_error_m'])} µm, rms {um(m['rms_contour_error_m'])}"]
    if split is not None and split[0] is not None:
        lines.append(f"  moving: {move_word} 1 {um(split[0])} · {plural(move_word)} 2+ {um(split[1])} µm")
    if m.get("quadrant_glitch_m") is not None:
        lines.append(f"quadrant glitch {um(m['quadrant_glitch_m'])} µm")
    if m.get("corner_error_m") is not None:
        lines.append(f"corner error {um(m['corner_error_m'])} µm")
    lines.append(f"axis max |e| x/y {xy('max_abs_error_m')} µm")
    lines.append(f"steady-state x/y {xy('steady_state_error_m')} µm")
    lines.append(f"TV(u) x/y {xy('control_tv_V_per_s', lambda v: f'{v:.2f}')} V/s")
    return lines


def encoder_quantum(x) -> float | None:
    """The encoder quantum [m] of a column of encoder readings (the smallest step between the values it
    takes, when every value is a whole multiple of it); None for an ideal encoder or a run at rest."""
    vals = np.unique(np.asarray(x, dtype=float))
    if vals.size < 2:
        return None
    q = float(np.min(np.diff(vals)))
    if q < 1e-10:
        return None
    q = float(f"{q:.3g}")
    k = vals / q
    return q if np.allclose(k, np.round(k), atol=1e-3) else None


def save(fig, path) -> None:
    if path is not None:
        fig.savefig(path, dpi=DPI)
