"""Figures like the paper's Figs 4-9.

Plain ``matplotlib.figure.Figure`` objects (no pyplot state, no screen needed): each function returns
its figure and saves it when given a path; in a notebook the returned figure displays itself.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from .units import MM, UM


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
