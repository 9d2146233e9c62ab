"""scorecard.png: per case, each controller's max |e| in move 1 (what the model gives) beside moves 2+ (what
learning gives); two-axis cases show the contour error.  A plain matplotlib Figure (no pyplot state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..units import UM


def plot_scorecard(card, path: Path | None = None) -> Figure:
    from .style import controller_color

    cases = card.suite.cases
    labels = card.labels
    fig = Figure(figsize=(max(8.0, 0.9 * len(cases) + 3), 5.5), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / max(1, len(labels))
    x = np.arange(len(cases))
    for j, label in enumerate(labels):
        first, later = [], []
        for case in cases:
            m = card.rows[case.name].get(label)
            if not isinstance(m, dict):
                first.append(np.nan)
                later.append(np.nan)
            elif m["max_contour_error_m"] is not None:
                first.append(m["max_contour_error_m"] / UM)
                later.append(np.nan)
            else:
                f, lt = m.get("first_move_max_error_m"), m.get("later_moves_max_error_m")
                first.append(np.nan if f is None else f / UM)
                later.append(np.nan if lt is None else lt / UM)
        pos = x - 0.4 + (j + 0.5) * width
        color = controller_color(label)
        ax.bar(pos, first, width * 0.95, color=color, alpha=0.45, edgecolor=color, label=f"{label}: move 1")
        ax.bar(pos, later, width * 0.5, color=color, edgecolor="k", linewidth=0.4, label=f"{label}: moves 2+")
    ax.set_xticks(x, [c.name for c in cases], rotation=35, ha="right", fontsize="small")
    ax.set_ylabel("max |e| [µm] (two-axis cases: max contour error)")
    ax.set_yscale("log")
    ax.grid(True, axis="y", which="both", lw=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    fig.suptitle(f"scorecard {card.suite.name}: move 1 (wide, light) and moves 2+ (narrow, dark) per controller")
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
