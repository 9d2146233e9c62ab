"""What a sweep's LocalCluster costs while it waits: the CPU its own event loops use, per second of wall.

    python tools/sweep_idle.py                # 2 workers, 3 rounds of 10 s per setting
    python tools/sweep_idle.py --rounds 5 --seconds 20

Starts a LocalCluster as ``pztsim.sweep`` does (``_start_client``), once with Dask's default monitor
intervals and once with those of ``LOCAL_CLUSTER_CONFIG`` (event-loop health tick, system monitor, memory
monitor), alternating, lets it sit idle, and prints the CPU time (user + system) that the client process
(scheduler, nannies, client) and each worker process used per second.  While the sweep computes, this
is taken from the cores the samples run on and, inside a worker, from the GIL the task thread holds
(docs/sweep.md).  CPU times, not wall times: much less sensitive than a throughput figure to a host whose
speed varies, but still a benchmark: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import time

import psutil

sw = importlib.import_module("pztsim.sweep")  # the module (pztsim.sweep is also the function)
MONITORS = ("distributed.admin.tick.interval", "distributed.admin.system-monitor.interval",
            "distributed.worker.memory.monitor-interval")


def _cpu(proc: psutil.Process) -> float:
    t = proc.cpu_times()
    return t.user + t.system


def idle_cpu(config: dict, workers: int, seconds: float) -> tuple[float, list]:
    """(client %, [worker %, ...]) of one core while a LocalCluster started with ``config`` sits idle."""
    base = sw.LOCAL_CLUSTER_CONFIG
    sw.LOCAL_CLUSTER_CONFIG = config
    try:
        client, cluster, _ = sw._start_client(None, workers)
    finally:
        sw.LOCAL_CLUSTER_CONFIG = base
    try:
        time.sleep(1.0)  # past the start
        me = psutil.Process()
        pids = set(client.run(os.getpid).values())
        procs = [p for p in me.children(recursive=True) if p.pid in pids]
        c0, w0 = _cpu(me), [_cpu(p) for p in procs]
        time.sleep(seconds)
        c1, w1 = _cpu(me), [_cpu(p) for p in procs]
    finally:
        client.close()
        cluster.close()
    return 100 * (c1 - c0) / seconds, [100 * (b - a) / seconds for a, b in zip(w0, w1)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args(argv)
    ours = dict(sw.LOCAL_CLUSTER_CONFIG)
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
