"""sweep.png: the distribution of each controller's max |e| (or max contour error, two axes), and that error
against each varied key, on the key's own unit.

Units of the varied keys: a plant parameter's from pztstage_model.presets.PARAMETERS, a controller
parameter's from its law's parameter table (``Param(default, unit, ...)``, pztsim.registry.law_class), a
reference key's from ``REFERENCE_UNITS``.  Lengths are shown in mm (µm below 0.1 mm), speeds in mm/s,
angles in degrees.  A relative key (the draw multiplies the scenario's value) gets the factor on its top
axis and the scenario's value as a dotted line.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ..units import UM
from .style import controller_colors, grid, save

REFERENCE_UNITS = {"speed": "m/s", "amplitude": "m", "frequency": "Hz", "offset": "m", "dwell": "s",
                   "cycles": "1", "radius": "m", "start_angle": "rad"}
METRICS = (("max_abs_error_m", "max |e|"), ("max_contour_error_m", "max contour error"))


def key_unit(spec, key: str) -> tuple:
    """(description, SI unit) of a varied key; the unit is None when it is not known (a user's FMU)."""
    section, *rest = key.split(".")
    if section == "axes":  # axes.<axis>.plant.<param>, axes.<axis>.controllers.<label>.<param>
        section, *rest = rest[1:]
    if section == "plant":
        from pztstage_model.presets import PARAMETERS

        unit, text = PARAMETERS.get(rest[0], (None, ""))
        return text, unit
    if section in ("trajectory", "path"):
        return {"speed": "average speed of a move", "amplitude": "amplitude", "frequency": "frequency",
                "offset": "offset", "dwell": "dwell", "cycles": "cycles"}.get(rest[0], rest[0]), \
            REFERENCE_UNITS.get(rest[0])
    label, param = rest
    try:
        from ..registry import law_class

        law = law_class(spec.scenario.controller(label).fmu)
        p = law.PARAMS[param]
        return p.description, p.unit
    except Exception:  # a user's FMU, or a parameter the law's table does not list
        return "", None


def display_unit(unit: str | None, values) -> tuple:
    """(factor to multiply SI values by, unit shown) for the values of one key."""
    big = float(np.nanmax(np.abs(values))) if np.size(values) else 0.0
    if unit == "m":
        return (1e3, "mm") if big >= 1e-4 else (1e6, "µm")
    if unit == "m/s":
        return 1e3, "mm/s"
    if unit == "rad":
        return 180.0 / math.pi, "°"
    if unit in (None, ""):
        return 1.0, None
    if unit == "1":
        return 1.0, "1"
    shown = unit.replace(".", "·")
    for digit, sup in (("2", "²"), ("3", "³")):
        shown = shown.replace(f"s{digit}", f"s{sup}")
    return 1.0, shown


def _short(text: str, n: int = 44) -> str:
    return text if len(text) <= n else text[: n - 1].rstrip() + "…"


def _base(spec, rows, key):
    """The scenario's value of a relative key (a sample's value over its draw), or None."""
    v = next((v for v in spec.vary if v.key == key), None)
    if v is None or not v.relative:
        return None
    for r in rows:
        d = spec.draws(r["sample"])[key]
        if d:
            return r[key] / d
    return None


def sweep_figure(result, path=None):
    """The sweep's figure (a ``SweepResult``: spec, rows); saved to ``path`` when given."""
    spec = result.spec
    rows = result.rows
    labels = [ct.label for ct in spec.scenario.controllers]
    labels = [lb for lb in labels if any(r["label"] == lb for r in rows)] or sorted({r["label"] for r in rows})
    metric, mname = next(((k, n) for k, n in METRICS if any(r.get(k) is not None for r in rows)), METRICS[0])
    ok = [r for r in rows if r["status"] == "ok" and isinstance(r.get(metric), (int, float))]
    keys = spec.keys
    n = 1 + len(keys)
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(5.2 * cols + 1.6, 3.6 * nrows + 0.4), layout="constrained")
    axes = fig.subplots(nrows, cols, squeeze=False).ravel()
    failed = len({r["sample"] for r in rows if r["status"] != "ok"})
    fig.suptitle(f"{spec.name}: {spec.samples} samples x {len(labels)} controllers"
                 + (f", {failed} failed samples" if failed else ""))

    colors = controller_colors(labels)
    ax = axes[0]
    allv = np.array([r[metric] for r in ok]) / UM
    bins = np.linspace(allv.min(), allv.max(), 31) if allv.size and allv.max() > allv.min() else 30
    hist = []
    for label in labels:
        v = np.array([r[metric] for r in ok if r["label"] == label]) / UM
        if v.size:
            c = colors[label]
            ax.hist(v, bins=bins, histtype="stepfilled", facecolor=c, edgecolor=c, lw=0, alpha=0.35, gid=label)
            ax.hist(v, bins=bins, color=c, histtype="step", lw=1.2, gid=label)
            p50, p95 = np.percentile(v, (50, 95))
            hist.append(Line2D([], [], color=c, lw=6, alpha=0.5,
                               label=f"{label}: p50 {p50:.2f} · p95 {p95:.2f} · max {v.max():.2f} µm"))
    ax.set_xlabel(f"{mname} [µm]")
    ax.set_ylabel("samples")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    grid(ax)
    ax.legend(handles=hist, loc="lower left", bbox_to_anchor=(0.0, 1.02), fontsize="x-small", borderaxespad=0.0,
              frameon=False, title=f"distribution of {mname} per controller", title_fontsize="small",
              alignment="left")

    for ax, key in zip(axes[1:], keys):
        text, unit = key_unit(spec, key)
        values = np.array([r[key] for r in ok], dtype=float)
        f, shown = display_unit(unit, values)
        for label in labels:
            pts = np.array([(r[key], r[metric]) for r in ok if r["label"] == label], dtype=float)
            if pts.size:
                ax.scatter(pts[:, 0] * f, pts[:, 1] / UM, s=9, alpha=0.6, color=colors[label],
                           edgecolors="none", label=label, gid=label)
        base = _base(spec, ok, key)
        handles = [Line2D([], [], color=colors[lb], ls="none", marker="o", ms=4, label=lb) for lb in labels]
        second = _short(text)
        if base is not None:
            ax.axvline(base * f, color="0.3", lw=0.8, ls=":")
            handles.append(Line2D([], [], color="0.3", lw=0.8, ls=":",
                                  label=f"scenario value {base * f:.4g}{' ' + shown if shown else ''}"))
            v = next(v for v in spec.vary if v.key == key)
            if v.kind == "uniform":
                second += f"{'; ' if second else ''}drawn ×{v.args[0]:g}..{v.args[1]:g}"
        ax.set_xlabel((f"{key} [{shown}]" if shown else key) + (f"\n{second}" if second else ""))
        ax.set_ylabel(f"{mname} [µm]")
        ax.xaxis.set_major_locator(MaxNLocator(6))
        grid(ax)
        ax.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.02), ncol=len(handles),
                  fontsize="x-small", borderaxespad=0.0, handletextpad=0.3, columnspacing=0.8, frameon=False)
    for ax in axes[n:]:
        ax.axis("off")
    save(fig, path)
    return fig
