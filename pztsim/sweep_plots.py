"""sweep.png: the distribution of max_abs_error_m per controller, and that error against each varied key."""

from __future__ import annotations


def plot_sweep(result, path=None):
    """The sweep's figure (a SweepResult): each controller's max |e| (max contour error on two axes) as a
    histogram and against each varied key on the key's unit (pztsim/plots/sweep.py); saved to ``path``
    when given.  A plain matplotlib Figure."""
    from pztsim.plots.sweep import sweep_figure

    return sweep_figure(result, path)
