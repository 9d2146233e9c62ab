"""What a sweep's LocalCluster costs while it waits: the CPU its own event loops use, per second of wall.

    python -m benchmarks.sweep_idle                # 2 workers, 3 rounds of 10 s per setting
    python -m benchmarks.sweep_idle --rounds 5 --seconds 20

Starts a LocalCluster as ``pztsim.sweep`` does (``pztsim.sweep.start_client``), once with Dask's default
monitor intervals and once with those of ``LOCAL_CLUSTER_CONFIG`` (event-loop health tick, system
monitor, memory monitor), alternating, lets it sit idle, and prints the CPU time (user + system) that the
client process (scheduler, nannies, client) and each worker process used per second.  While the sweep
computes, this is taken from the cores the samples run on and, inside a worker, from the GIL the task
thread holds.  CPU times, not wall times: much less sensitive than a throughput figure to a host whose
speed varies, but still a benchmark: run it on an otherwise idle machine.  The CPU times are read from
``os.times()`` (this process) and /proc/<pid>/stat (the workers): Linux only.  Quoted in docs/sweep.md and
the README ("Performance").
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

from pztsim.sweep import LOCAL_CLUSTER_CONFIG, start_client

from ._args import parser, positive_float, positive_int

MONITORS = ("distributed.admin.tick.interval", "distributed.admin.system-monitor.interval",
            "distributed.worker.memory.monitor-interval")
CLOCK_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def own_cpu() -> float:
    """User + system CPU seconds of this process (all its threads)."""
    t = os.times()
    return t.user + t.system


def process_cpu(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (Linux: /proc/<pid>/stat, fields utime and stime)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": field 3 (state) onwards
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # fields 14 and 15 of proc(5)


def idle_cpu(config: dict, workers: int, seconds: float) -> tuple[float, list]:
    """(client %, [worker %, ...]) of one core while a LocalCluster started with ``config`` sits idle."""
    client, cluster, _ = start_client(None, workers, config=config)
    try:
        time.sleep(1.0)  # past the start
        pids = sorted(set(client.run(os.getpid).values()))
        c0, w0 = own_cpu(), [process_cpu(p) for p in pids]
        time.sleep(seconds)
        c1, w1 = own_cpu(), [process_cpu(p) for p in pids]
    finally:
        client.close()
        cluster.close()
    return 100 * (c1 - c0) / seconds, [100 * (b - a) / seconds for a, b in zip(w0, w1)]


def main(argv=None) -> int:
    ap = parser(__doc__, fmu_dir=False)
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--rounds", type=positive_int, default=3)
    ap.add_argument("--seconds", type=positive_float, default=10.0)
    args = ap.parse_args(argv)
    ours = dict(LOCAL_CLUSTER_CONFIG)
    dask_defaults = {k: v for k, v in ours.items() if k not in MONITORS}
    settings = {"Dask's monitor intervals": dask_defaults, "pztsim.sweep's": ours}
    print("monitor intervals of pztsim.sweep: " + ", ".join(f"{k} = {ours.get(k)}" for k in MONITORS), flush=True)
    totals: dict = {name: [] for name in settings}
    for r in range(args.rounds):
        for name in (list(settings) if r % 2 == 0 else list(settings)[::-1]):
            client_pct, worker_pct = idle_cpu(settings[name], args.workers, args.seconds)
            totals[name].append(client_pct + sum(worker_pct))
            print(f"{name:26s} client process {client_pct:5.2f} %, workers "
                  + ", ".join(f"{w:5.2f} %" for w in worker_pct) + " of a core", flush=True)
    for name, vals in totals.items():
        print(f"median, all processes together, {name}: {statistics.median(vals):.2f} % of a core")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
