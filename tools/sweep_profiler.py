"""What Dask's statistical profiler costs a sweep: the same sweep with the workers' profiler on and off.

    python tools/sweep_profiler.py              # 40 samples, 4 pairs of turns
    python tools/sweep_profiler.py --pairs 6 --samples 40

Runs the first ``--samples`` samples of scenarios/sweeps/x_cubic_5mms_plants.toml once one after another
in this process (the FMUs loaded before the clock starts), then ``--pairs`` times in turn through
``pztsim.sweep`` on a 2-worker LocalCluster with ``distributed.worker.profile.enabled`` True (Dask's
default) and False (what pztsim.sweep sets), and prints each turn's whole-call and compute-phase ratios
to the sequential wall, the CPU time per sample in the workers, and the medians (docs/sweep.md).  A
benchmark, like `pztsim bench --sweep`: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from pathlib import Path

import distributed  # noqa: F401  (imported before any clock, as in pztsim bench --sweep)

from pztsim.bench import bench_samples, run_samples
from pztsim.build import DEFAULT_OUT
from pztsim.runner import prepare

sw = importlib.import_module("pztsim.sweep")  # the module (pztsim.sweep is also the function)
ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "scenarios" / "sweeps" / "x_cubic_5mms_plants.toml"
KEY = "distributed.worker.profile.enabled"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=40)
    ap.add_argument("--pairs", type=int, default=4)
    args = ap.parse_args(argv)
    prepare([sw.load_spec(SPEC).scenario], DEFAULT_OUT)
    spec, scenarios, labels = bench_samples(SPEC, args.samples, DEFAULT_OUT)
    begin = time.perf_counter()
    run_samples(scenarios, labels, DEFAULT_OUT)
    seq = time.perf_counter() - begin
    print(f"one after another in one process: {seq:.2f} s")
    base = dict(sw.LOCAL_CLUSTER_CONFIG)
    ratios = {True: [], False: []}
    for _ in range(args.pairs):
        for profiler in (True, False):
            sw.LOCAL_CLUSTER_CONFIG = {**base, KEY: profiler}
            try:
                begin = time.perf_counter()
                res = sw.sweep(spec, workers=2, fmu_dir=DEFAULT_OUT, build=False, plots=False)
                call = time.perf_counter() - begin
            finally:
                sw.LOCAL_CLUSTER_CONFIG = base
            t = res.timing
            ratios[profiler].append(call / seq)
            print(f"profiler {'on ' if profiler else 'off'}: whole call {call / seq:.3f}, compute phase "
                  f"{t['compute'] / seq:.3f}, CPU per sample in the workers {t['run_cpu'] / args.samples:.4f} s "
                  f"(sequential {seq / args.samples:.4f} s wall)")
    print(f"median whole-call ratio: profiler on {statistics.median(ratios[True]):.3f}, off "
          f"{statistics.median(ratios[False]):.3f}; off faster in "
          f"{sum(a > b for a, b in zip(ratios[True], ratios[False]))} of {args.pairs} pairs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
