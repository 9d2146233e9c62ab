"""What Dask's statistical profiler costs a sweep: the same sweep with the workers' profiler on and off.

    python -m benchmarks.sweep_profiler              # 40 samples, 4 pairs of turns
    python -m benchmarks.sweep_profiler --pairs 6 --samples 40

Runs the first ``--samples`` samples of scenarios/sweeps/x_cubic_5mms_plants.toml once one after another
in this process (the FMUs loaded before the clock starts), then ``--pairs`` times in turn through
``pztsim.sweep`` on a ``--workers`` LocalCluster (default 2) with ``distributed.worker.profile.enabled``
True (Dask's default) and False (what pztsim.sweep sets), and prints each turn's whole-call and
compute-phase ratios to the sequential wall, the CPU time per sample in the workers, and the medians.
Each turn's cluster is started by ``pztsim.sweep.start_client`` with the sweep's settings but the
profiler's, and stopped after one ``sweep(client=...)``: the whole call is that start, the sweep and the
stop.  Quoted in docs/sweep.md and the README ("Performance").  A benchmark, like `pztsim bench --sweep`:
run it on an otherwise idle machine.
"""

from __future__ import annotations

import statistics
import time

import distributed  # noqa: F401  (imported before any clock, as in pztsim bench --sweep)

from pztsim.runner import prepare
from pztsim.sweep import LOCAL_CLUSTER_CONFIG, load_spec, start_client, sweep

from ._args import parser, positive_int
from .sweep_throughput import SWEEP_SPEC as SPEC, bench_samples, run_samples

KEY = "distributed.worker.profile.enabled"


def timed_sweep(spec, fmu_dir, workers: int, profiler: bool):
    """(seconds of the whole call, SweepResult): a LocalCluster with the profiler on or off, one sweep on
    it, the cluster stopped."""
    begin = time.perf_counter()
    client, cluster, _ = start_client(None, workers, config={**LOCAL_CLUSTER_CONFIG, KEY: profiler})
    try:
        res = sweep(spec, client=client, fmu_dir=fmu_dir, build=False, plots=False)
    finally:
        client.close()
        cluster.close()
    return time.perf_counter() - begin, res


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--samples", type=positive_int, default=40)
    ap.add_argument("--pairs", type=positive_int, default=4)
    ap.add_argument("--workers", type=positive_int, default=2)
    args = ap.parse_args(argv)
    prepare([load_spec(SPEC).scenario], args.fmu_dir)
    spec, scenarios, labels = bench_samples(SPEC, args.samples, args.fmu_dir)
    begin = time.perf_counter()
    run_samples(scenarios, labels, args.fmu_dir)
    seq = time.perf_counter() - begin
    print(f"one after another in one process: {seq:.2f} s")
    ratios = {True: [], False: []}
    for _ in range(args.pairs):
        for profiler in (True, False):
            call, res = timed_sweep(spec, args.fmu_dir, args.workers, profiler)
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
