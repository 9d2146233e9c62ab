"""sweep.png: the distribution of max_abs_error_m per controller, and that error against each varied key.

A plain ``matplotlib.figure.Figure`` (no pyplot state, no backend chosen here: a notebook keeps its own),
as pztsim/plots.py.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

METRIC = "max_abs_error_m"


def plot_sweep(result, path=None) -> Figure:
    """The figure of a SweepResult; saved to ``path`` when given."""
    spec = result.spec
    labels = sorted({r["label"] for r in result.rows})
    ok = [r for r in result.rows if r["status"] == "ok" and r.get(METRIC) is not None]
    keys = spec.keys
    n = 1 + len(keys)
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(4.6 * cols, 3.4 * nrows))
    axes = fig.subplots(nrows, cols, squeeze=False)
    flat = axes.ravel()
    ax = flat[0]
    allv = np.array([r[METRIC] for r in ok]) * 1e6
    bins = np.linspace(allv.min(), allv.max(), 31) if allv.size and allv.max() > allv.min() else 30
    for label in labels:
        v = np.array([r[METRIC] for r in ok if r["label"] == label]) * 1e6
        if v.size:
            ax.hist(v, bins=bins, alpha=0.55, label=f"{label} (p95 {np.percentile(v, 95):.1f} um)")
    ax.set_xlabel("max |e| [um]")
    ax.set_ylabel("samples")
    ax.set_title(f"{spec.name}: {spec.samples} samples")
    ax.legend(fontsize=8)
    for ax, key in zip(flat[1:], keys):
        for label in labels:
            pts = [(r[key], r[METRIC] * 1e6) for r in ok if r["label"] == label]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, s=8, alpha=0.6, label=label)
        ax.set_xlabel(key + (" (SI)"))
        ax.set_ylabel("max |e| [um]")
        ax.grid(alpha=0.3)
    for ax in flat[n:]:
        ax.axis("off")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
