"""sweep.png: the figure of a sweep (a SweepResult), drawn by pztsim/plots/sweep.py: each controller's max |e|
(max contour error on two axes) as a histogram and against each varied key on the key's unit.  A plain
matplotlib Figure, no backend chosen at import."""

from __future__ import annotations


def plot_sweep(result, path=None):
    """The sweep's figure; saved to ``path`` when given."""
    from ..plots.sweep import sweep_figure

    return sweep_figure(result, path)
