"""scorecard.png: per case, each controller's max |e| in move 1 (what the model gives), the transfer (the first
move in a new direction: what a prior gives) and the repeats' mean (what learning gives; pztsim/move_classes.py);
two-axis cases show the contour error.  A plain matplotlib Figure (no pyplot state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..units import UM


def plot_scorecard(card, path: Path | None = None) -> Figure:
    from .style import controller_colors

    cases = card.suite.cases
    labels = card.labels
    fig = Figure(figsize=(max(8.0, 0.9 * len(cases) + 3), 5.5), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / max(1, len(labels))
    colors = controller_colors(labels)
    x = np.arange(len(cases))
    keys = ("first_move_max_error_m", "transfer_max_error_m", "repeat_mean_error_m")
    for j, label in enumerate(labels):
        bars = {k: [] for k in keys}
        for case in cases:
            m = card.rows[case.name].get(label)
            contour = m.get("max_contour_error_m") if isinstance(m, dict) else None
            for k in keys:
                v = None
                if isinstance(m, dict):
                    v = (contour if k == keys[0] else None) if contour is not None else m.get(k)
                bars[k].append(np.nan if v is None else v / UM)
        pos = x - 0.4 + (j + 0.5) * width
        color = colors[label]
        ax.bar(pos, bars[keys[0]], width * 0.95, color=color, alpha=0.35, edgecolor=color, label=f"{label}: move 1")
        ax.bar(pos, bars[keys[1]], width * 0.6, color=color, alpha=0.7, label=f"{label}: transfer")
        ax.bar(pos, bars[keys[2]], width * 0.3, color=color, edgecolor="k", linewidth=0.4, label=f"{label}: repeats")
    ax.set_xticks(x, [c.name for c in cases], rotation=35, ha="right", fontsize="small")
    ax.set_ylabel("max |e| [µm] (two-axis cases: max contour error)")
    ax.set_yscale("log")
    ax.grid(True, axis="y", which="both", lw=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    fig.suptitle(f"scorecard {card.suite.name}: move 1 (wide, light), the transfer (middle) and the repeats' mean "
                 "(narrow, dark) per controller")
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
