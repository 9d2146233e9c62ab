"""The figures' cost: the main job with figures against the same job with ``--no-plots`` (`pztsim bench --figures`).

``bench_figures(fmu_dir, scenario, repeats)`` runs ``pztsim run SCENARIO --no-progress`` as a fresh process
three times per turn, with the PNG figures (drawn in the process itself, the default, and by two worker
processes, --figure-workers 2) and with ``--no-plots``, alternating (so a change of the
machine's load hits both alike), into temporary folders, after one untimed warm-up run of each (FMU build,
matplotlib's font cache, the OS file cache).  Each figure is the best of ``repeats`` turns, wall time of the
whole process (imports included: that is what a user waits for); the medians, and the median of the turns'
own ratios (each turn's runs a few seconds apart: the least hit by the shared machine's load), below.  The
issue's target: with figures at most 1.5x the ``--no-plots`` run.

    python -m benchmarks.figures [--scenario FILE] [--repeats N] [--fmu-dir DIR]
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pztsim.fmu.build import ROOT

from ._args import parser, positive_int

DEFAULT_SCENARIO = ROOT / "scenarios" / "x_cubic_5mms.toml"
TARGET_RATIO = 1.5


def _run_once(scenario: Path, fmu_dir: Path, plots: bool, workers: int | None = None) -> float:
    """Wall seconds of one ``pztsim run`` process (raises RuntimeError naming the run if it fails);
    ``workers``: its --figure-workers (None: the default)."""
    with tempfile.TemporaryDirectory(prefix="pztsim-bench-figures-") as out:
        cmd = [sys.executable, "-m", "pztsim.cli", "run", str(scenario), "--out", out, "--fmu-dir", str(fmu_dir),
               "--no-progress", *([] if plots else ["--no-plots"]),
               *([] if workers is None else ["--figure-workers", str(workers)])]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
        begin = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - begin
        if proc.returncode != 0:
            raise RuntimeError(f"benchmarks.figures: {' '.join(cmd[2:])} failed (exit {proc.returncode}): "
                               f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''}")
        if plots and not list(Path(out).glob("*/*.png")):
            raise RuntimeError(f"benchmarks.figures: {scenario.name} wrote no PNG figure")
        return wall


def bench_figures(fmu_dir: Path, scenario: Path = DEFAULT_SCENARIO, repeats: int = 3) -> dict:
    """Best-of-``repeats`` wall seconds of the run with figures and without, measured alternately."""
    if repeats < 1:
        raise ValueError(f"bench_figures: expected repeats >= 1, got {repeats}")
    scenario, fmu_dir = Path(scenario).resolve(), Path(fmu_dir).resolve()
    _run_once(scenario, fmu_dir, True), _run_once(scenario, fmu_dir, False)  # warm-up, not timed
    with_plots, pooled, without = [], [], []
    for _ in range(repeats):
        with_plots.append(_run_once(scenario, fmu_dir, True))
        pooled.append(_run_once(scenario, fmu_dir, True, 2))
        without.append(_run_once(scenario, fmu_dir, False))
    best_with, best_without = min(with_plots), min(without)
    turns = sorted(a / b for a, b in zip(with_plots, without))
    return {"scenario": scenario.name, "repeats": repeats, "with_plots_s": best_with, "no_plots_s": best_without,
            "ratio": best_with / best_without, "target_ratio": TARGET_RATIO,
            "median_with_plots_s": statistics.median(with_plots), "median_no_plots_s": statistics.median(without),
            "median_turn_ratio": statistics.median(turns), "pooled_s": min(pooled), "median_pooled_s": statistics.median(pooled),
            "median_turn_ratio_pooled": statistics.median(a / b for a, b in zip(pooled, without))}


def format_figures(r: dict) -> str:
    verdict = "met" if r["ratio"] <= r["target_ratio"] else "missed"
    return "\n".join([
        f"figures: pztsim run {r['scenario']}, whole process, best of {r['repeats']} alternating turns",
        f"  with figures      {r['with_plots_s']:7.2f} s",
        f"  --no-plots        {r['no_plots_s']:7.2f} s",
        f"  ratio             {r['ratio']:7.2f}x   (target <= {r['target_ratio']:g}x: {verdict})",
        f"  medians           {r['median_with_plots_s']:7.2f} s / {r['median_no_plots_s']:.2f} s; "
        f"median turn's ratio {r['median_turn_ratio']:.2f}x",
        f"  figures drawn by 2 workers (--figure-workers 2): {r['pooled_s']:.2f} s, "
        f"{r['pooled_s'] / r['no_plots_s']:.2f}x; median {r['median_pooled_s']:.2f} s, "
        f"median turn's ratio {r['median_turn_ratio_pooled']:.2f}x",
    ])


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, metavar="FILE")
    ap.add_argument("--repeats", type=positive_int, default=3, metavar="N")
    args = ap.parse_args(argv)
    print(format_figures(bench_figures(args.fmu_dir, args.scenario, args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
