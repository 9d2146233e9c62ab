"""Figures like the paper's Figs 4-9.

Plain ``matplotlib.figure.Figure`` objects (no pyplot state, no screen needed): each function returns
its figure and saves it when given a path; in a notebook the returned figure displays itself.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from .units import MM, UM


_COLORS = {"pid-karnopp": "C0", "pid-lugre": "C2", "pid-paper": "C9", "fat": "C3", "fat-frozen": "C1",
           "fat-paper": "C4"}


def controller_color(label: str) -> str:
    """One colour per controller label, everywhere (a fixed one for the project's labels)."""
    if label in _COLORS:
        return _COLORS[label]
    import zlib

    return f"C{5 + zlib.crc32(label.encode()) % 3}"


def plot_run(result, title: str, path: Path | None = None) -> Figure:
    """Reference and response, tracking error, control voltage, friction and its estimate."""
    t = result.column("time")
    fig = Figure(figsize=(9, 10), layout="constrained")
    ax = fig.subplots(4, 1, sharex=True)
    ax[0].plot(t, result.column("x_ref") / MM, "k--", lw=1, label="reference x_ref")
    ax[0].plot(t, result.column("x") / MM, "C0", lw=1, label="encoder x")
    ax[0].set_ylabel("position [mm]")
    ax[0].legend(loc="best")
    ax[1].plot(t, (result.column("x_ref") - result.column("x")) / UM, "C3", lw=0.8)
    ax[1].set_ylabel("tracking error [um]")
    ax[1].axhline(0, color="k", lw=0.5)
    ax[2].plot(t, result.column("u"), "C2", lw=0.8, label="controller u")
    if (result.column("u_plant") != result.column("u")).any():
        ax[2].plot(t, result.column("u_plant"), "C8", lw=0.8, label="plant input (delayed)")
        ax[2].legend(loc="best")
    ax[2].set_ylabel("control voltage [V]")
    ax[3].plot(t, result.column("F_friction"), "C1", lw=0.8, label="plant friction F_friction")
    for name, style in (("F_hat", "C0"), ("f_hat", "C4")):
        if name in result.columns:
            ax[3].plot(t, result.column(name), style, lw=0.8, label=f"controller {name}")
    ax[3].set_ylabel("force [N]")
    ax[3].set_xlabel("time [s]")
    ax[3].legend(loc="best")
    fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_comparison(results: dict, title: str, path: Path | None = None) -> Figure:
    """All controllers of one scenario overlaid: response, error, control voltage."""
    fig = Figure(figsize=(9, 8), layout="constrained")
    ax = fig.subplots(3, 1, sharex=True)
    first = next(iter(results.values()))
    t = first.column("time")
    ax[0].plot(t, first.column("x_ref") / MM, "k--", lw=1, label="reference")
    for i, (label, r) in enumerate(results.items()):
        c = f"C{i}"
        ax[0].plot(t, r.column("x") / MM, c, lw=0.8, label=label)
        ax[1].plot(t, (r.column("x_ref") - r.column("x")) / UM, c, lw=0.8, label=label)
        ax[2].plot(t, r.column("u"), c, lw=0.8, label=label)
    ax[0].set_ylabel("position [mm]")
    ax[1].set_ylabel("tracking error [um]")
    ax[2].set_ylabel("control voltage [V]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.legend(loc="best")
    fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_learning(moves: dict, title: str, path: Path | None = None) -> Figure:
    """Each controller's max |e| per move (summary.json "moves") against the move number: an adaptive
    controller that learns gets better from move to move."""
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    for i, (label, ms) in enumerate(moves.items()):
        n = list(range(1, len(ms) + 1))
        ax.plot(n, [m["max_abs_error_m"] / UM for m in ms], "o-", color=f"C{i}", lw=1, label=f"{label} max")
        ax.plot(n, [m["rms_error_m"] / UM for m in ms], ".--", color=f"C{i}", lw=0.8, label=f"{label} rms")
    ax.set_xlabel("move (a cubic move, or a sine's stretch between two reversals)")
    ax.set_ylabel("tracking error in the move [um]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


# --- the X-Y table ---------------------------------------------------------------------------------------
def contour_scale(path, results) -> float:
    """A round magnification (1, 2, 5 x 10^n) that draws the largest contour error at about 15 % of the
    path's size."""
    import math

    import numpy as np

    size = max(np.ptp([p[0] for p in path.points]) if hasattr(path, "points") else 2 * path.R,
               np.ptp([p[1] for p in path.points]) if hasattr(path, "points") else 2 * path.R)
    worst = max(float(r.column("contour_error").max()) for r in results.values())
    if worst <= 0.0:
        return 1.0
    raw = 0.15 * size / worst
    exp = math.floor(math.log10(raw))
    return max(1.0, max(m * 10 ** exp for m in (1, 2, 5) if m * 10 ** exp <= raw))


def _magnified(path, r, scale):
    x, y = r.column("x"), r.column("y")
    nx, ny = path.nearest(x, y)
    return nx + scale * (x - nx), ny + scale * (y - ny)


def plot_xy(results: dict, path, title: str, file: Path | None = None) -> Figure:
    """The X-Y path with each controller's contour error magnified (scale printed), the contour error
    against time, and both axes' commands."""
    import numpy as np

    fig = Figure(figsize=(11, 9), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(1.1, 1.0))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_c = fig.add_subplot(grid[0, 1])
    ax_ux = fig.add_subplot(grid[1, 1], sharex=ax_c)
    ax_uy = fig.add_subplot(grid[2, 1], sharex=ax_c)
    first = next(iter(results.values()))
    t = first.column("time")
    ts = np.linspace(0.0, path.duration, 4000)
    ref = np.array([path(tk) for tk in ts])
    ax_xy.plot(ref[:, 0] / MM, ref[:, 3] / MM, "k--", lw=1, label="commanded path")
    scale = contour_scale(path, results)
    for i, (label, r) in enumerate(results.items()):
        c = f"C{i}"
        mx, my = _magnified(path, r, scale)
        ax_xy.plot(mx / MM, my / MM, c, lw=0.8, label=f"{label} (error x{scale:g})")
        ax_c.plot(t, r.column("contour_error") / UM, c, lw=0.8, label=label)
        ax_ux.plot(t, r.column("x_u"), c, lw=0.8, label=label)
        ax_uy.plot(t, r.column("y_u"), c, lw=0.8, label=label)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x [mm]")
    ax_xy.set_ylabel("y [mm]")
    ax_xy.set_title(f"contour error magnified x{scale:g}")
    ax_xy.legend(loc="best", fontsize="small")
    ax_c.set_ylabel("contour error [um]")
    ax_ux.set_ylabel("x command [V]")
    ax_uy.set_ylabel("y command [V]")
    ax_uy.set_xlabel("time [s]")
    for a in (ax_c, ax_ux, ax_uy):
        a.legend(loc="best", fontsize="small")
    fig.suptitle(title)
    if file is not None:
        fig.savefig(file, dpi=110)
    return fig
