"""What every figure shares: one colour per controller, the units shown, the marks of the time axis, legends.

Colours.  ``controller_colors(labels)`` gives the controllers of a figure (a scenario's figures share one
call: per-controller, comparison, learning, X-Y) distinct colours for any number of labels: a fixed colour
for the project's labels, for any other label one of a second palette (far from the fixed ones) picked by
a CRC-32 of the label (stable across runs and processes, unlike ``hash``) or the next free one, and beyond
the palette the colour farthest from those given (CIE76 delta E).  ``controller_color(label)`` is a label's
colour alone.

Units.  Samples are SI; figures show e in µm, positions in mm, speeds in mm/s, commands in V, forces in N,
time in s (pztsim/units.py).

The time axis.  ``Schedule`` holds what a run's time panels are marked with: the moves (move 1 in its own
tint, the moves 2+ in alternating tints, the rests white), the reversals of the reference (a grey band of
±metrics.REVERSAL_WINDOW_S, where reversal_peak_m is measured) and the final rest of the steady-state
metric (hatched, metrics.FINAL_REST_S).

Thinning.  ``thin(t, *ys)`` keeps, of a time series, what a figure can resolve: per pixel column
(``COLUMNS`` equal slices of the samples) the first, the last, the smallest and the largest sample, in time
order (the M4 decimation).  The drawn line covers the same pixels as the full one, every peak included;
a run of 16x the main job draws about 4 x COLUMNS points per line instead of 22,400.

Legends go outside the data area (right of the axes: ``legend_right``; below: ``legend_below``); the
metrics of a run are written into its legend entry (``axis_metric_lines``, ``contour_metric_lines``).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np
from matplotlib.patches import Patch

from ..metrics import FINAL_REST_S, REVERSAL_WINDOW_S, reversal_times
from ..units import UM, fixed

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
# far from the fixed ones and from each other (CIE76 delta E >= 27, as far as the fixed purple and pink), and
# none brown or orange (the old palette's #8c6d31 looked like fat-frozen's brown) nor black (the reference)
FALLBACK_COLORS = ("#d62728", "#1616d9", "#bcbd22", "#7f7f7f", "#393b79")  # not pid-tuned's cyan #17becf


def _lab(colors) -> np.ndarray:
    """CIE L*a*b* (D65) of hex colours, rows."""
    rgb = np.array([[int(c[i:i + 2], 16) / 255.0 for i in (1, 3, 5)] for c in colors])
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = lin @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]).T
    xyz /= np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.column_stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])])


def color_distance(a: str, b: str) -> float:
    """CIE76 delta E between two hex colours (about 2.3: just noticeable; 25 and more: clearly different)."""
    la, lb = _lab([a, b])
    return float(np.linalg.norm(la - lb))


def _candidates() -> list:
    import colorsys

    out = []
    for h in range(36):
        for s_, v in ((0.9, 0.85), (0.6, 0.95), (0.9, 0.55), (0.45, 0.7)):
            r, g, b = colorsys.hsv_to_rgb(h / 36, s_, v)
            out.append(f"#{round(r * 255):02x}{round(g * 255):02x}{round(b * 255):02x}")
    return out


def controller_color(label: str) -> str:
    """The colour of controller ``label`` when it is the only one in a figure (a hex string): the project's
    labels a fixed one, any other label one of FALLBACK_COLORS picked by a CRC-32 of the label (stable
    across runs and processes, unlike ``hash``)."""
    if label in CONTROLLER_COLORS:
        return CONTROLLER_COLORS[label]
    return FALLBACK_COLORS[zlib.crc32(label.encode("utf-8")) % len(FALLBACK_COLORS)]


def controller_colors(labels) -> dict:
    """{label: colour} for the controllers of one figure (or of one scenario's figures), distinct for any
    number of labels: the project's labels keep theirs; any other its ``controller_color`` unless taken, else
    the next free FALLBACK_COLORS entry, and beyond those the candidate colour farthest (CIE76) from every
    colour already given.  The same labels give the same colours in every process."""
    labels = list(dict.fromkeys(labels))
    out = {lb: CONTROLLER_COLORS[lb] for lb in labels if lb in CONTROLLER_COLORS}
    used = set(out.values())
    spill = []
    for lb in labels:
        if lb in out:
            continue
        start = FALLBACK_COLORS.index(controller_color(lb))
        free = [FALLBACK_COLORS[(start + i) % len(FALLBACK_COLORS)] for i in range(len(FALLBACK_COLORS))]
        pick = next((c for c in free if c not in used), None)
        if pick is None:
            spill.append(lb)
            continue
        out[lb] = pick
        used.add(pick)
    if spill:
        cands = _candidates()
        lab_c = _lab(cands)
        dist = np.min(np.linalg.norm(lab_c[:, None, :] - _lab(sorted(used))[None, :, :], axis=2), axis=1)
        for lb in spill:
            i = int(np.argmax(dist))
            out[lb] = cands[i]
            dist = np.minimum(dist, np.linalg.norm(lab_c - lab_c[i], axis=1))
    return {lb: out[lb] for lb in labels}


# --- thinning a time series to the figure's resolution ------------------------------------------------------
COLUMNS = 1500  # pixel columns: a figure of 11-15 in at 110 dpi is 1210-1650 px wide, a panel less


def thin(t, *ys, columns: int = COLUMNS):
    """(t, y1, y2, ...) reduced to the first, last, smallest and largest sample of each of ``columns`` equal
    slices, in time order (the union over the ys, so that they share one t).  Series of at most 4 x columns
    samples come back as they are.  The extremes of every y, and of every slice of it, are kept."""
    t = np.asarray(t)
    ys = [np.asarray(y) for y in ys]
    n = len(t)
    if n <= 4 * columns:
        return (t, *ys)
    k = -(-n // columns)  # samples per slice
    m = n // k  # whole slices; the rest (< k samples) is one more
    base = np.arange(m) * k
    keep = [base, base + k - 1, np.arange(m * k, n)]
    for y in ys:
        block = y[:m * k].reshape(m, k)
        keep += [base + np.argmin(block, axis=1), base + np.argmax(block, axis=1)]
        if m * k < n:
            rest = y[m * k:]
            keep += [np.array([m * k + np.argmin(rest), m * k + np.argmax(rest)])]
    idx = np.unique(np.concatenate(keep))
    return (t[idx], *(y[idx] for y in ys))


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


def column_layout(fig, axes, *, left_in: float = 0.85, top_in: float = 0.75, bottom_in: float = 0.55,
                  hspace: float = 0.12) -> None:
    """Place a column of panels (``axes``, sharing x, legends right of them) without a layout engine: the
    margins are fixed except the right one, which is the widest legend's width measured on a renderer.
    Constrained layout computes every tick and text twice more per save (40 % of a figure's time); this
    measures only the legends."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_layout_engine("none")
    renderer = FigureCanvasAgg(fig).get_renderer()
    width = max((a.get_legend().get_window_extent(renderer).width / fig.dpi for a in axes if a.get_legend()),
                default=0.0)
    w_in, h_in = fig.get_size_inches()
    right = 1.0 - (width + 0.1 + 0.01 * w_in) / w_in
    fig.subplots_adjust(left=left_in / w_in, right=right, top=1.0 - top_in / h_in, bottom=bottom_in / h_in,
                        hspace=hspace)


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
    lines.append(f"TV(u) {fixed(m['control_tv_V_per_s'], 2)} V/s")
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
    lines.append(f"TV(u) x/y {xy('control_tv_V_per_s', lambda v: fixed(v, 2))} V/s")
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
