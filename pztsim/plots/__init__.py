"""The figures of a run, of a scenario's controllers compared, of the X-Y contours and of a sweep.

Plain ``matplotlib.figure.Figure`` objects (no pyplot state, no backend chosen, no screen needed): each
function returns its figure and saves it when given a path; in a notebook the returned figure displays
itself.  What they share (style.py): one colour per controller in every figure, distinct for any number of them (``controller_colors``),
µm / mm / V / N / s on the axes, grids, legends outside the data area with the headline metrics in them,
the moves shaded (move 1 apart from the moves 2+), the rests white, the reversal windows grey.

    axis.py    plot_run (<label>.png), plot_comparison (comparison.png), plot_learning (learning.png)
    xy.py      plot_xy (<label>.png and comparison.png of two-axis scenarios)
    sweep.py   sweep_figure (sweep.png; pztsim's plot_sweep calls it)
    score.py   plot_scorecard (scorecard.png)
"""

from .axis import plot_comparison, plot_learning, plot_run
from .style import CONTROLLER_COLORS, controller_color, controller_colors
from .sweep import sweep_figure
from .xy import plot_xy

__all__ = ["CONTROLLER_COLORS", "controller_color", "controller_colors", "plot_comparison", "plot_learning", "plot_run", "plot_xy",
           "sweep_figure"]
