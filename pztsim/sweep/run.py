"""The client side of a sweep: connect to a cluster, send the FMUs, submit the batches, collect the results.

``sweep`` reads as its steps: load and check the spec, build every sample's scenario and the FMU bundle
(``_prepare``), connect (``start_client``), send the FMUs (``_register_fmus``), cut the samples into
batches (``_batches``), submit them and collect what comes back (``_collect``), disconnect
(``_disconnect``), then assemble the rows and the summary (pztsim/sweep/tables.py) and write them.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import shutil
import tempfile
import time
import weakref
from pathlib import Path
from typing import NamedTuple

from ..errors import UserError
from .samples import relative_bases, sample_scenarios
from .spec import SweepSpec, load_spec
from .tables import SweepResult, metric_names, sample_rows, summarize
from .worker import fmu_blobs, one_line, run_batch

# The Dask settings of the LocalCluster a sweep starts.  One retry after a worker death; one task at a
# time per worker thread (worker-saturation 1.0, not Dask's 1.1, which sends a second task ahead): a dying
# worker then takes only the running batch down, and the blame of a worker death falls on the sample that
# caused it, not on one queued behind it.  No statistical profiler in the workers (it samples the task
# thread's stack every 10 ms for the dashboard, which a sweep does not start): with it, 5-10 % more
# wall time per sample on 2 cores (python -m benchmarks.sweep_profiler).  The event-loop health tick
# (20 ms), the system monitor (500 ms, for the dashboard) and the memory monitor (100 ms; pause at 80 %,
# the nanny's kill at 95 %) every 1 s: in the client process (scheduler, one nanny per worker) and in each
# worker these wake-ups took 8.0 % of a core together while idle, 2.3 % at 1 s (medians of
# python -m benchmarks.sweep_idle): CPU and GIL turns taken from the samples.
LOCAL_CLUSTER_CONFIG = {"distributed.scheduler.allowed-failures": 1,
                        "distributed.scheduler.worker-saturation": 1.0,
                        "distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.admin.system-monitor.interval": "1s",
                        "distributed.worker.memory.monitor-interval": "1s"}
# No dashboard, and the scheduler's own HTTP server (health and metrics routes, which distributed always
# starts, dashboard or not) on a free port of 127.0.0.1: on its default, 8787, it warns "Port 8787 is
# already in use" whenever another cluster on the machine has that port.
SCHEDULER_HTTP_ADDRESS = "127.0.0.1:0"


class Connection(NamedTuple):
    """A client to submit to; ``cluster`` the LocalCluster started for it (or None); ``owned``: the
    client (and the cluster) are to be closed by whoever asked for the connection."""

    client: object
    cluster: object
    owned: bool


class _Work(NamedTuple):
    values: list  # each sample's {key: value}
    scenarios: list  # each sample's validated Scenario
    digest: str  # of the FMU bundle
    blobs: dict  # {file name: bytes}
    user: dict  # {label: file name of a user FMU in the bundle}


class _Collected(NamedTuple):
    results: dict  # sample -> {label: metrics or error text}
    run_s: dict  # sample -> its own run time in the worker [s]
    run_cpu: dict  # sample -> the CPU time of that run [s]


def check_client(client, scheduler, workers):
    """A ``client=`` argument: a running distributed.Client, not given with scheduler/workers (UserError)."""
    from distributed import Client

    if not isinstance(client, Client):
        raise UserError(f"client: expected a distributed.Client, got {type(client).__name__}")
    if scheduler is not None or workers is not None:
        raise UserError("client: give a client, or scheduler/workers to make one, not both")
    if client.status != "running":
        raise UserError(f"client: expected a running distributed.Client, its status is {client.status!r}")


def start_client(scheduler=None, workers=None, client=None, *, config=None) -> Connection:
    """The given ``client`` (left open), one connected to ``scheduler``, or one on a new LocalCluster of
    ``workers`` single-threaded processes (default: the CPU count) started with the Dask settings
    ``config`` (default: LOCAL_CLUSTER_CONFIG; the caller's own configuration is left as it was).
    Raises UserError when no worker joins within 60 s or the scheduler cannot be reached."""
    import dask
    from distributed import Client, LocalCluster

    if client is not None:
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            raise UserError(f"client: no Dask worker joined its scheduler {client.scheduler.address} "
                            "within 60 s") from None
        return Connection(client, None, False)
    if scheduler is not None:
        client = _connect(scheduler)
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            client.close()
            raise UserError(f"scheduler {scheduler}: no Dask worker joined within {WORKER_WAIT_S:g} s") from None
        return Connection(client, None, True)
    n = workers or os.cpu_count() or 1
    scratch = tempfile.mkdtemp(prefix="pztsim-dask-")
    try:
        with dask.config.set({**(LOCAL_CLUSTER_CONFIG if config is None else config), "temporary-directory": scratch}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   scheduler_port=0, silence_logs=50, local_directory=scratch,
                                   scheduler_kwargs={"dashboard_address": SCHEDULER_HTTP_ADDRESS})
            client = Client(cluster)
    except BaseException as exc:
        shutil.rmtree(scratch, ignore_errors=True)
        if isinstance(exc, (RuntimeError, OSError, TimeoutError)):  # Dask's "Nanny failed to start", EMFILE, ...
            cause = " ".join(str(exc).split())[:200] or type(exc).__name__
            raise WorkersNotStarted(f"--workers {n}: could not start {n} Dask worker process(es) ({cause}); the "
                                    f"limits on processes or open files (ulimit -u, ulimit -n) may be too low "
                                    f"for them") from None
        raise
    # the cluster's own scratch folder (Dask leaves its dask-scratch-space/ in TMPDIR): removed by _disconnect,
    # or at the latest when the cluster is collected or the process ends (a caller that closes it itself)
    _SCRATCH[id(cluster)] = weakref.finalize(cluster, shutil.rmtree, scratch, True)
    return Connection(client, cluster, True)


_SCRATCH: dict = {}  # id(LocalCluster) -> the finalizer that removes its scratch folder


class WorkersNotStarted(UserError):
    """The machine would not start the local workers (a process or file limit): not the user's mistake, exit 1."""

    exit_code = 1


# A scheduler's address: the connection within CONNECT_S (distributed's own timeout bounds the TCP connect, not the
# handshake: a port that accepts and never speaks Dask held Client() for ever), a worker within WORKER_WAIT_S
# after it (both within a minute); during a study, a scheduler without a worker for NO_WORKER_S fails it (a sweep
# whose only worker died waited for ever).
CONNECT_S = 20.0
WORKER_WAIT_S = 35.0
NO_WORKER_S = 60.0


def _connect(scheduler: str):
    """A distributed.Client of ``scheduler`` within CONNECT_S, or UserError naming the address (any failure of
    distributed's, a TypeError for a tls:// address without its context included, is the address's)."""
    import threading

    from distributed import Client

    made: dict = {}

    def connect():
        try:
            made["client"] = Client(scheduler, timeout=f"{CONNECT_S:g}s")
        except BaseException as exc:  # noqa: BLE001 - reported below as the address's problem
            made["error"] = exc

    thread = threading.Thread(target=connect, name="pztsim-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_S + 5.0)
    if thread.is_alive():
        raise UserError(f"scheduler {scheduler}: no Dask scheduler answered within {CONNECT_S + 5.0:g} s (expected the "
                        "address of a running Dask scheduler, tcp://host:port)")
    if "error" in made:
        why = " ".join(f"{type(made['error']).__name__}: {made['error']}".split())[:300]
        raise UserError(f"scheduler {scheduler}: expected the address of a running Dask scheduler (tcp://host:port), "
                        f"cannot connect ({why})") from None
    return made["client"]


class _Watchdog:
    """Cancels ``futures`` once the scheduler has had no worker (or has not answered) for NO_WORKER_S: the tasks
    would wait for ever.  ``tripped`` says why, for the loop that then meets the cancelled futures."""

    def __init__(self, client, futures, limit: float = NO_WORKER_S, every: float = 2.0):
        import threading

        self.client, self.futures, self.limit, self.every = client, futures, limit, every
        self.tripped = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="pztsim-watchdog", daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _watch(self):
        alone_since = None
        while not self._stop.wait(self.every):
            try:
                n = len(self.client.nthreads())
            except Exception:  # noqa: BLE001 - a scheduler that does not answer has no worker for us
                n = 0
            if n:
                alone_since = None
                continue
            alone_since = alone_since if alone_since is not None else time.monotonic()
            if time.monotonic() - alone_since >= self.limit:
                self.tripped = (f"the Dask scheduler {self.client.scheduler.address} had no worker for "
                                f"{self.limit:g} s; the study was stopped")
                for f in list(self.futures):
                    f.cancel()
                return

    def check(self):
        """Raise UserError when the watchdog stopped the study."""
        if self.tripped:
            raise UserError(self.tripped)


def _check_arguments(workers, scheduler, client):
    from .. import apiargs

    apiargs.workers("sweep", workers)  # the CLI's 1 .. 256 (10**6 went straight to a LocalCluster)
    apiargs.text("sweep", "scheduler", scheduler, optional=True)
    if client is not None:
        check_client(client, scheduler, workers)


def _prepare(spec: SweepSpec, fmu_dir: Path, build: bool, out) -> _Work:
    """Everything checked and made before a cluster is touched: the FMUs (built when missing or stale
    unless not ``build``), every sample's scenario, a writable ``out``, the FMU bundle."""
    from ..runner import prepare, writable_dir

    prepare([spec.scenario], fmu_dir, build=build)[0].check_loads()  # builds what is missing, checks the base
    samples = sample_scenarios(spec, relative_bases(spec, fmu_dir), fmu_dir)
    if out is not None:
        writable_dir(out, "out")
    digest, blobs, user = fmu_blobs(spec.scenario, fmu_dir)
    return _Work([v for v, _ in samples], [s for _, s in samples], digest, blobs, user)


def _plugin_name(work: _Work) -> str:
    return f"pztsim-fmus-{work.digest[:16]}"


def _register_fmus(client, work: _Work):
    """The FMUs onto every worker process (and those that join or restart later)."""
    from . import worker

    client.register_plugin(worker.FmuPlugin(work.digest, work.blobs), name=_plugin_name(work))


def _batches(work: _Work, n_workers: int, batch_size, counted: bool = False) -> list:
    """[(index, Scenario), ...] per task: ``batch_size`` samples (default: one sample when a progress bar
    counts them, so that it moves sample by sample; else about four tasks per worker, at most 10 samples)."""
    n = len(work.scenarios)
    size = batch_size or (1 if counted else max(1, min(10, math.ceil(n / (4 * n_workers)))))
    items = list(enumerate(work.scenarios))
    return [items[k:k + size] for k in range(0, len(items), size)]


def _collect(client, spec: SweepSpec, work: _Work, batches: list, bar) -> _Collected:
    """Submit the batches and gather every sample's results.  A batch that Dask gives up on (its worker
    died more often than allowed) is split: each of its samples is submitted once more, alone, without
    retries; a sample that then fails again is recorded as "worker lost: ...".  Unfinished tasks are
    cancelled on the way out (also on Ctrl-C)."""
    from distributed import as_completed

    token = hashlib.sha256(f"{work.digest}{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:12]
    pending: dict = {}
    got = _Collected({}, {}, {})

    futures = []

    def submit(batch, key, retries):
        f = client.submit(run_batch, work.digest, work.user, batch, key=key, retries=retries, pure=False)
        pending[f.key] = batch
        futures.append(f)
        return f

    for k, b in enumerate(batches):
        submit(b, f"pztsim-sweep-{token}-{k}", 1)
    try:
        ac = as_completed(list(futures))
        split = 0
        with _Watchdog(client, futures) as dog:
            for fut in ac:
                dog.check()
                batch = pending.pop(fut.key)
                if fut.status == "finished":
                    for index, res, secs, cpu in fut.result():
                        got.results[index] = res
                        got.run_s[index] = secs
                        got.run_cpu[index] = cpu
                    if bar is not None:
                        bar.update(len(batch))
                elif len(batch) > 1 or not fut.key.startswith(f"pztsim-sweep-{token}-s"):
                    for item in batch:  # Dask gave up on the batch: each sample once more, alone
                        split += 1
                        ac.add(submit([item], f"pztsim-sweep-{token}-s{split}", 0))
                else:
                    err = one_line(fut.exception())
                    for index, _ in batch:
                        got.results[index] = {ct.label: f"worker lost: {err}" for ct in spec.scenario.controllers}
                    if bar is not None:
                        bar.update(len(batch))
                fut.release()
    finally:
        for f in futures:
            f.cancel()
    return got


def _disconnect(conn: Connection, work: _Work):
    """Take the FMU plugin off the workers; close the client and the cluster when they are ours."""
    try:
        conn.client.unregister_worker_plugin(_plugin_name(work))
    except Exception:
        pass
    if conn.owned:
        conn.client.close()
        if conn.cluster is not None:
            conn.cluster.close()
            _SCRATCH.pop(id(conn.cluster), lambda: None)()


def sweep(spec_or_path, *, out=None, scheduler=None, workers=None, plots=True, progress=None, fmu_dir=None,
          build=True, batch_size=None, client=None) -> SweepResult:
    """Run a sweep (a spec file or a SweepSpec) and return its rows and summary.

    out         results folder: when given, ``out/<name>/`` gets samples.csv, summary.json and, with
                ``plots``, sweep.png (atomically); when None nothing is written
    scheduler   address of an existing Dask scheduler (tcp://host:port); default: a LocalCluster
    workers     LocalCluster worker processes (default: the CPU count)
    progress    ``progress(desc=str, total=int)`` returning an object with update(n) and close() (tqdm fits)
    fmu_dir     where the project FMUs are (default: the per-user FMU cache, pztsim/fmu/sources.py); built there when missing or
                stale unless ``build=False``
    batch_size  samples per task (default: 1 with a progress bar, which then counts samples one by one;
                else about four tasks per worker, at most 10 samples)
    client      a running ``distributed.Client`` to submit to instead (not with scheduler/workers); it is
                left open, so that several sweeps share one cluster and pay its start once (the FMUs are
                registered for each call and unpacked once per worker process and content)

    Raises ScenarioError/UserError for mistakes in the spec (before anything runs or is written),
    BuildError, OSError for a failed write.  Failed samples do not raise: see ``result.failed``.
    """
    from ..fmu.build import DEFAULT_OUT

    from .. import apiargs

    t_start = time.perf_counter()
    apiargs.path_or("sweep", "spec_or_path", spec_or_path, (SweepSpec,), "a SweepSpec (load_spec)")
    apiargs.path("sweep", "out", out, optional=True)
    apiargs.path("sweep", "fmu_dir", fmu_dir, optional=True)
    _check_arguments(workers, scheduler, client)
    spec = spec_or_path if isinstance(spec_or_path, SweepSpec) else load_spec(spec_or_path)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    created = out is not None and not Path(out).exists()  # made by the writability check: removed on a refusal
    work = _prepare(spec, fmu_dir, build, out)

    t0 = time.perf_counter()
    try:
        conn = start_client(scheduler, workers, client)
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                Path(out).rmdir()  # only when still empty
        raise
    bar = None
    try:
        _register_fmus(conn.client, work)
        n_workers = len(conn.client.scheduler_info()["workers"]) or 1
        t1 = time.perf_counter()
        batches = _batches(work, n_workers, batch_size, counted=progress is not None)
        bar = progress(desc=f"sweep {spec.name}", total=spec.samples) if progress else None
        got = _collect(conn.client, spec, work, batches, bar)
        t2 = time.perf_counter()
    finally:
        if bar is not None:
            bar.close()
        _disconnect(conn, work)

    metrics = metric_names(got.results)
    rows = sample_rows(spec, work.values, got.results, metrics)
    result = SweepResult(spec, rows, summarize(spec, rows, metrics), None, run_s=got.run_s, metrics=metrics)
    if out is not None:
        result.write(out, plots=plots)
    result.timing = {"cluster": t1 - t0, "compute": t2 - t1, "total": time.perf_counter() - t_start,
                     "run": float(sum(got.run_s.values())), "run_cpu": float(sum(got.run_cpu.values())),
                     "workers": n_workers}
    return result


def run_scenarios(scenarios: list, *, fmu_dir=None, workers=None, scheduler=None, client=None, progress=None) -> list:
    """Run several (different) scenarios on Dask, as a sweep runs its samples (the FMUs sent once per worker,
    each run retried once, then its error recorded): [{label: metrics or the error text}] in their order.
    For ``pztsim score --workers N``."""
    from distributed import as_completed

    from ..fmu.build import DEFAULT_OUT

    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    digest, blobs, user = fmu_blobs(list(scenarios), fmu_dir)
    work = _Work([], list(scenarios), digest, blobs, user)
    conn = start_client(scheduler, workers, client)
    results: dict = {}
    bar = progress(desc="scenarios", total=len(scenarios)) if progress else None
    try:
        _register_fmus(conn.client, work)
        token = hashlib.sha256(f"{work.digest}{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:12]
        futures = {conn.client.submit(run_batch, work.digest, work.user, [(i, s)], key=f"pztsim-run-{token}-{i}",
                                      retries=1, pure=False): i for i, s in enumerate(scenarios)}
        with _Watchdog(conn.client, list(futures)) as dog:
            for fut in as_completed(list(futures)):
                dog.check()
                i = futures[fut]
                if fut.status == "finished":
                    (_, res, _, _), = fut.result()
                    results[i] = res
                else:
                    results[i] = {ct.label: f"worker lost: {one_line(fut.exception())}"
                                  for ct in scenarios[i].controllers}
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        _disconnect(conn, work)
    return [results[i] for i in range(len(scenarios))]
