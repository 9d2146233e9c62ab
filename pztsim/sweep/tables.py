"""A sweep's result and its tables: the rows of samples.csv, summary.json's percentiles, the printed table.

``SweepResult`` is what ``sweep`` returns; ``result.write(out)`` writes ``out/<name>/`` (samples.csv,
summary.json and, with ``plots``, sweep.png) atomically (pztsim/atomic.py).  Floats are written with repr
(shortest round trip): identical runs give identical files.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checks import is_number
from .spec import SweepSpec

TIMING_METRICS = {"wall_s"}  # measured, not simulated: kept out of samples.csv and the percentiles
PERCENTILES = (("p5", 5.0), ("p50", 50.0), ("p95", 95.0))


@dataclass
class SweepResult:
    """What ``sweep`` returns.

    rows     samples.csv as dicts, ordered by (sample, label): sample, label, each varied key, the
             metrics (None when the run failed), status ("ok" or the error)
    summary  the content of summary.json
    folder   the folder written, or None
    timing   seconds: cluster (start or connect, FMUs onto the workers), compute (first submit to last
             result), total; run (sum of the samples' own run times, measured in the workers), run_cpu
             (the CPU time of those runs: below run when the machine's cores are shared); workers
    run_s    sample -> its own run time in the worker [s]
    metrics  the metric columns of samples.csv, in order
    """

    spec: SweepSpec
    rows: list
    summary: dict
    folder: Path | None = None
    timing: dict = field(default_factory=dict)
    run_s: dict = field(default_factory=dict)
    metrics: list = field(default_factory=list)

    @property
    def failed(self) -> int:
        return self.summary["failed"]

    def write(self, out, plots: bool = True) -> Path:
        """Write ``out/<name>/`` (samples.csv, summary.json, with ``plots`` sweep.png) atomically; set and
        return ``folder``.  Raises OSError for a failed write."""
        from ..atomic import atomic_folder

        with atomic_folder(Path(out), self.spec.name) as tmp:
            (tmp / "samples.csv").write_text(samples_csv(self.rows, self.spec.keys, self.metrics))
            (tmp / "summary.json").write_text(json.dumps(self.summary, indent=2) + "\n")
            if plots:
                from .plots import plot_sweep

                plot_sweep(self, tmp / "sweep.png")
        self.folder = Path(out) / self.spec.name
        return self.folder


def metric_names(results: dict) -> list:
    """The metric names of the runs in ``results`` {sample: {label: metrics or error text}}, in the order
    of their first appearance, without the timing metrics."""
    names = []
    for per_label in results.values():
        for m in per_label.values():
            if isinstance(m, dict):
                for k in m:
                    if k not in TIMING_METRICS and k not in names:
                        names.append(k)
    return names


def sample_rows(spec: SweepSpec, values: list, results: dict, metrics: list) -> list:
    """samples.csv's rows: one per sample and controller, ordered by (sample, label); ``values`` each
    sample's {key: value}, ``results`` {sample: {label: metrics or error text}}."""
    labels = sorted(ct.label for ct in spec.scenario.controllers)
    rows = []
    for i, vals in enumerate(values):
        for label in labels:
            r = results[i][label]
            row = {"sample": i, "label": label, **vals}
            ok = isinstance(r, dict)
            for m in metrics:
                row[m] = r.get(m) if ok else None
            row["status"] = "ok" if ok else r
            rows.append(row)
    return rows


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def samples_csv(rows: list, keys: list, metrics: list) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = ["sample", "label", *keys, *metrics, "status"]
    w.writerow(cols)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in cols])
    return buf.getvalue()


def summarize(spec: SweepSpec, rows: list, metrics: list) -> dict:
    """summary.json: the number of samples and of failed ones, and per controller and metric the p5, p50,
    p95 and max over the samples that ran."""
    labels = [ct.label for ct in spec.scenario.controllers]
    failed = len({r["sample"] for r in rows if r["status"] != "ok"})
    ctrls = {}
    for label in sorted(labels):
        ok = [r for r in rows if r["label"] == label and r["status"] == "ok"]
        ctrls[label] = {}
        for m in metrics:
            vals = np.array([r[m] for r in ok if is_number(r.get(m))], dtype=float)
            if vals.size == 0:
                ctrls[label][m] = None
                continue
            stats = {k: float(np.percentile(vals, q)) for k, q in PERCENTILES}
            stats["max"] = float(vals.max())
            ctrls[label][m] = stats
    return {"sweep": spec.name, "scenario": spec.scenario.name, "samples": spec.samples, "failed": failed,
            "controllers": ctrls}


# --- the printed tables ------------------------------------------------------------------------------------
TABLE_METRICS = (("max_abs_error_m", "max abs e", "µm"), ("max_moving_error_m", "max moving e", "µm"),
                 ("rms_error_m", "rms e", "µm"), ("steady_state_error_m", "steady-state e", "µm"),
                 ("reversal_peak_m", "reversal peak", "µm"), ("max_contour_error_m", "max contour e", "µm"),
                 ("control_tv_V_per_s", "TV(u)", "V/s"))  # the contour row on two axes only (None on one)


def _table_rows(summary: dict):
    for label, per in summary["controllers"].items():
        for key, title, unit in TABLE_METRICS:
            stats = per.get(key)
            if not stats:
                continue
            scale = 1e6 if unit == "µm" else 1.0
            yield label, f"{title} [{unit}]", [stats[k] * scale for k in ("p5", "p50", "p95", "max")]


def format_table(result) -> str:
    """The percentile table printed by ``pztsim sweep`` (a SweepResult or a summary dict)."""
    s = result.summary if isinstance(result, SweepResult) else result
    head = f"{'controller':<14} {'metric':<18} {'p5':>9} {'p50':>9} {'p95':>9} {'max':>9}"
    lines = [f"sweep {s['sweep']} of {s['scenario']}: {s['samples']} samples, {s['failed']} failed", head,
             "-" * len(head)]
    for label, title, vals in _table_rows(s):
        lines.append(f"{label:<14} {title:<18} " + " ".join(f"{v:9.2f}" for v in vals))
    return "\n".join(lines)


def markdown_table(summary: dict) -> str:
    """The percentile table as Markdown (for the README block), from summary.json's dict."""
    lines = [f"{summary['samples']} samples of `{summary['scenario']}` ({summary['failed']} failed):", "",
             "| controller | metric | p5 | p50 | p95 | max |", "|---|---|---|---|---|---|"]
    for label, title, vals in _table_rows(summary):
        lines.append(f"| {label} | {title} | " + " | ".join(f"{v:.1f}" if abs(v) >= 1 else f"{v:.2f}"
                                                              for v in vals) + " |")
    return "\n".join(lines)
