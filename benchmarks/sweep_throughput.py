"""Sweep throughput (`pztsim bench --sweep [--repeat N]`): a sweep on local Dask workers against the same
samples one after another in one process.

``bench_sweep`` runs the first ``n`` samples of scenarios/sweeps/x_cubic_5mms_plants.toml in turns:
one after another through pztsim.run, then through one ``pztsim.sweep`` call that starts a LocalCluster,
sends the FMUs, runs the samples and stops the cluster; then one sweep on a cluster kept running across
calls, and the machine's bound (plain processes, no Dask).  It prints the walls, their ratios (target
<= 0.65) and the overhead per sample (target <= 15 %).  Quoted in the README ("Performance") and
docs/sweep.md ("Throughput").

    python -m benchmarks.sweep_throughput [--samples N] [--workers N] [--repeat N] [--fmu-dir DIR]
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from pztsim.fmu.build import ROOT

from ._args import parser, positive_int

SWEEP_SPEC = ROOT / "scenarios" / "sweeps" / "x_cubic_5mms_plants.toml"
SWEEP_TARGET_RATIO = 0.65  # sweep wall on 2 workers / the same samples one after another in one process
SWEEP_TARGET_OVERHEAD = 0.15  # overhead per sample / a sample's own run time


def _import_distributed_s() -> float:
    """Seconds to import dask.distributed in a fresh interpreter that has numpy and fmpy imported, as a
    pztsim process has when it starts a sweep (median of three)."""
    code = ("import time, numpy, fmpy; t = time.perf_counter(); import distributed; "
            "print(time.perf_counter() - t)")
    out = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
           for _ in range(3)]
    return sorted(out)[1]


def bench_samples(spec: Path, n: int, fmu_dir: Path):
    """(the spec with ``n`` samples, their scenarios, the controller labels) of a sweep benchmark, with
    every controller's FMUs loaded once, so that no clock started afterwards includes loading them."""
    import dataclasses

    from pztsim.sweep import load_spec, relative_bases, sample_scenarios

    s = dataclasses.replace(load_spec(spec), samples=n)
    scenarios = [scn for _, scn in sample_scenarios(s, relative_bases(s, Path(fmu_dir)))]
    labels = [c.label for c in s.scenario.controllers]
    run_samples(scenarios[:1], labels, fmu_dir)
    return s, scenarios, labels


def run_samples(scenarios: list, labels: list, fmu_dir: Path, backend: str = "auto") -> list:
    """The samples one after another through pztsim.run, one run per controller, as a sweep worker does (back
    end "auto", pztsim/sweep/worker.py): [{label: metrics}] in the order of ``scenarios``."""
    from pztsim.runner import run

    return [{lb: run(scn.only(lb), fmu_dir=fmu_dir, build=False, backend=backend).runs[lb].metrics for lb in labels}
            for scn in scenarios]


def _bench_share(fmu_dir: str, spec: str, n: int, share: list, go, done):
    """One process of the no-Dask bound: load the FMUs, wait for ``go``, run the samples ``share``."""
    _, scenarios, labels = bench_samples(Path(spec), n, Path(fmu_dir))
    done.put(None)
    go.wait()
    cpu0 = time.process_time()
    run_samples([scenarios[i] for i in share], labels, Path(fmu_dir))
    done.put((time.perf_counter(), time.process_time() - cpu0))


def _no_dask_bound(fmu_dir: Path, spec: Path, n: int, workers: int) -> tuple[float, float]:
    """(wall, CPU seconds summed over the processes) of ``workers`` plain processes (multiprocessing, no
    Dask) running the ``n`` samples between them (sample i in process i mod workers), the wall from a
    common start to the last one done: what the machine's cores give without any engine."""
    import multiprocessing
    import queue

    ctx = multiprocessing.get_context("spawn")
    go, done = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_bench_share, args=(str(fmu_dir), str(spec), n, list(range(k, n, workers)), go, done))
             for k in range(workers)]
    for pr in procs:
        pr.start()

    def report(timeout):
        try:
            return done.get(timeout=timeout)
        except queue.Empty:
            codes = [pr.exitcode for pr in procs]
            raise RuntimeError(f"bench --sweep: a plain process did not report within {timeout} s "
                               f"(exit codes {codes})") from None

    try:
        for _ in procs:
            report(300)
        begin = time.perf_counter()
        go.set()
        ends = [report(600) for _ in procs]
    finally:
        for pr in procs:
            pr.join(timeout=30)
            if pr.is_alive():
                pr.kill()
    return max(end for end, _ in ends) - begin, sum(cpu for _, cpu in ends)


def bench_sweep(fmu_dir: Path | None = None, n: int = 40, workers: int = 2, spec: Path = SWEEP_SPEC,
                repeat: int = 1) -> dict:
    """The first ``n`` samples of ``spec``, ``repeat`` times in turn: (a) one after another in this process
    through pztsim.run (libraries imported and FMUs loaded before the clock starts), (b) one
    ``pztsim.sweep`` call that starts a LocalCluster of ``workers`` processes, sends them the FMUs, runs
    the samples and stops the cluster (dask.distributed imported before the clock, as fmpy is for (a); its
    import time is measured apart, in a fresh interpreter).  Then (c) one more sweep on a cluster kept
    running across calls (``client=``, after one untimed sweep on it).  Overhead per sample = (sweep wall
    x workers - the samples' own run times measured inside the workers) / n, with the wall taken from
    first submit to last result ("compute": scheduling, transfer, results, idle tail) and over the whole
    call.  Last, (d) the machine's bound: ``workers`` plain processes without Dask running the samples
between them.  Ratios are per turn (a, b side by side), those of (c) and (d) against the median turn's
sequential wall; the figures returned are those of the median turn."""
    import distributed  # noqa: F401  (imported before the clock: see above)

    from pztsim.fmu.build import DEFAULT_OUT
    from pztsim.runner import prepare
    from pztsim.sweep import load_spec, start_client, sweep

    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"repeat: expected a whole number >= 1, got {repeat!r}")
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    prepare([load_spec(spec).scenario], fmu_dir)  # builds what is missing
    s, scenarios, labels = bench_samples(spec, n, fmu_dir)

    def same(res, seq):
        return all(r["status"] == "ok" and r["max_abs_error_m"] == seq[r["sample"]][r["label"]]["max_abs_error_m"]
                   for r in res.rows)

    turns = []
    for _ in range(repeat):
        begin, cpu0 = time.perf_counter(), time.process_time()
        seq = run_samples(scenarios, labels, fmu_dir)
        seq_s, seq_cpu = time.perf_counter() - begin, time.process_time() - cpu0
        begin = time.perf_counter()
        res = sweep(s, workers=workers, fmu_dir=fmu_dir, build=False, plots=False)
        call_s = time.perf_counter() - begin
        t = res.timing
        turns.append({
            "workers": t["workers"], "sequential_s": seq_s, "sequential_per_sample_s": seq_s / n,
            "sweep_s": call_s, "cluster_s": t["cluster"], "compute_s": t["compute"], "run_sum_s": t["run"],
            "mean_run_s": t["run"] / n, "sequential_cpu_s": seq_cpu, "run_cpu_sum_s": t["run_cpu"],
            "ratio_total": call_s / seq_s, "ratio_compute": t["compute"] / seq_s,
            "overhead_compute_s": (t["compute"] * t["workers"] - t["run"]) / n,
            "overhead_total_s": (call_s * t["workers"] - t["run"]) / n,
            "same_metrics": same(res, seq), "failed": res.failed,
        })
    median = sorted(turns, key=lambda tr: tr["ratio_total"])[(len(turns) - 1) // 2]
    bound_s, bound_cpu = _no_dask_bound(fmu_dir, Path(spec), n, workers)
    client, cluster, _ = start_client(None, workers)
    try:
        sweep(s, client=client, fmu_dir=fmu_dir, build=False, plots=False)  # FMUs onto the workers, untimed
        begin = time.perf_counter()
        warm = sweep(s, client=client, fmu_dir=fmu_dir, build=False, plots=False)
        warm_s = time.perf_counter() - begin
    finally:
        client.close()
        cluster.close()
    return {**median, "n": n, "repeat": repeat, "turns": turns, "import_s": _import_distributed_s(),
            "warm_s": warm_s, "ratio_warm": warm_s / median["sequential_s"],
            "bound_s": bound_s, "ratio_bound": bound_s / median["sequential_s"], "bound_cpu_s": bound_cpu,
            "same_metrics": all(tr["same_metrics"] for tr in turns) and same(warm, seq),
            "failed": max(tr["failed"] for tr in turns) + warm.failed}


def format_sweep(r: dict) -> str:
    oc, ot = r["overhead_compute_s"] / r["mean_run_s"], r["overhead_total_s"] / r["mean_run_s"]
    ok = lambda good: "meets" if good else "MISSES"  # noqa: E731
    with_import = (r["sweep_s"] + r["import_s"]) / r["sequential_s"]
    lines = [
        f"sweep throughput: {r['n']} samples of x_cubic_5mms_plants, {r['workers']} local worker processes"
        + (f", median of {r['repeat']} turns (sequential, then sweep):" if r["repeat"] > 1 else ":"),
        f"  one after another in one process  {r['sequential_s']:7.2f} s  ({r['sequential_per_sample_s']:.3f} s "
        f"per sample)",
        f"  pztsim.sweep, whole call          {r['sweep_s']:7.2f} s  (cluster start + FMUs onto the workers "
        f"{r['cluster_s']:.2f} s, first submit to last result {r['compute_s']:.2f} s)",
        f"  wall ratio sweep/sequential: whole call {r['ratio_total']:.2f}, compute phase {r['ratio_compute']:.2f} "
        f"(target <= {SWEEP_TARGET_RATIO}: whole call {ok(r['ratio_total'] <= SWEEP_TARGET_RATIO)}, compute "
        f"{ok(r['ratio_compute'] <= SWEEP_TARGET_RATIO)})",
    ]
    if r["repeat"] > 1:
        lines.append("  every turn's whole-call ratio: " + ", ".join(f"{tr['ratio_total']:.2f}" for tr in r["turns"]))
    lines += [
        f"  importing dask.distributed, once per process (in neither figure, as fmpy's import and the FMU "
        f"loading are not in the sequential one): {r['import_s']:.2f} s; with it the whole call's ratio is "
        f"{with_import:.2f}",
        f"  a sweep on a cluster kept running across calls (client=): {r['warm_s']:.2f} s, ratio "
        f"{r['ratio_warm']:.2f}",
        f"  the machine's bound: {r['workers']} plain processes (no Dask) running the samples between them: "
        f"{r['bound_s']:.2f} s, ratio {r['ratio_bound']:.2f}",
        f"  a sample's own run time in a worker {r['mean_run_s']:.3f} s; overhead per sample "
        f"(wall x workers - run times) / n: compute phase {r['overhead_compute_s'] * 1e3:.1f} ms = {oc:.1%}, "
        f"whole call {r['overhead_total_s'] * 1e3:.1f} ms = {ot:.1%} (target <= {SWEEP_TARGET_OVERHEAD:.0%}: "
        f"compute {ok(oc <= SWEEP_TARGET_OVERHEAD)}, whole call {ok(ot <= SWEEP_TARGET_OVERHEAD)})",
        f"  CPU time per sample: one process {r['sequential_cpu_s'] / r['n']:.3f} s, in the workers "
        f"{r['run_cpu_sum_s'] / r['n']:.3f} s (wall in the workers {r['mean_run_s']:.3f} s: the rest is waiting for "
        f"a core), in the plain processes {r['bound_cpu_s'] / r['n']:.3f} s",
        f"  same metrics as the sequential runs: {r['same_metrics']}; failed samples: {r['failed']}",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--samples", type=positive_int, default=40, help="the first N samples of the study (default: 40)")
    ap.add_argument("--workers", type=positive_int, default=2, help="local Dask worker processes (default: 2)")
    ap.add_argument("--repeat", type=positive_int, default=1, metavar="N",
                    help="N turns of (sequential, sweep), the median turn's figures")
    a = ap.parse_args(argv)
    print(format_sweep(bench_sweep(a.fmu_dir, n=a.samples, workers=a.workers, repeat=a.repeat)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
