"""Robustness studies: Monte Carlo and grid sweeps of a scenario on Dask (the library behind ``pztsim sweep``).

A sweep spec (TOML, SI units)::

    name = "x_cubic_5mms_plants"          # optional, default: the file's stem
    description = "..."                    # optional
    scenario = "../x_cubic_5mms.toml"      # relative to the spec file
    samples = 200                          # Monte Carlo: number of samples (not allowed with values = [...])
    seed = 1                               # required when any key has uniform/normal draws

    [[vary]]
    key = "plant.Fc_pos"                   # plant.<param> | trajectory.<key> | controller.<label>.<param>
    uniform = [0.85, 1.15]                 # exactly one of uniform = [lo, hi], normal = [mean, sd], values = [...]
    relative = true                        # optional: the draw multiplies the scenario's value
    group = "friction_pos"                 # optional: keys of one group share one draw

Sampling.  Keys of one group share one draw: a uniform group one u in [0, 1) (each key lo + u (hi - lo)),
a normal group one z ~ N(0, 1) (each key mean + sd z), a values group one index (its lists have equal
lengths and are zipped).  A key without group is its own group.  With values entries the sweep is the
full factorial of the values groups (the last group varies fastest) and ``samples`` is not allowed;
random groups are then drawn once per grid point.  Sample i's draws come from
``numpy.random.default_rng([seed, i])``, one draw per random group in the order of the groups' first
appearance in the file: a pure function of (seed, i), whatever the number of workers or the cluster.

Every sample's scenario is built and validated on the client before anything is submitted: a range that
makes an impossible scenario for some draw fails up front (ScenarioError naming the spec file, the
[[vary]] key and the sample), nothing is run or written.

Execution.  Dask distributed: by default a LocalCluster of ``workers`` single-threaded worker processes
(default: the CPU count), an existing cluster at ``scheduler``, or a running ``client`` that the caller
keeps open across sweeps (one cluster start for many sweeps).  The client builds the FMUs once and
registers them as a worker plugin (the bytes are sent once per worker process, also to workers that join
or restart later); each worker process unpacks them once into a temporary folder keyed by their content
hash and loads them once (pztsim.runner.load_model).  Tasks are batches of samples.  Inside a batch
every (sample, controller) run that raises is retried once, then recorded with its error in ``status``;
a batch whose worker process dies is rescheduled by Dask, and a batch that Dask gives up on is split and
its samples submitted once more one by one before they are recorded as failed.

Results (only when ``out`` is given), in ``out/<name>/``, written atomically (pztsim/atomic.py):
samples.csv (one row per sample and controller, ordered by (sample, label): sample, label, each varied
key, every metric of summary.json's runs except the timing ``wall_s``, status), summary.json and, with
``plots``, sweep.png.  Floats are written with repr (shortest round trip): identical runs give identical
files.

Library rules as pztsim.runner: raise (ScenarioError/UserError for the user's mistakes), never print.
"""

from __future__ import annotations

import atexit
import csv
import hashlib
import io
import json
import math
import os
import signal
import shutil
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .checks import Checker, is_number
from .errors import ScenarioError, UserError
from .checks import load_toml
from .references import KINDS
from .scenario import Scenario, load_scenario

TOP_KEYS = {"name", "description", "scenario", "samples", "seed", "vary"}
VARY_KEYS = {"key", "uniform", "normal", "values", "relative", "group"}
DISTRIBUTIONS = ("uniform", "normal", "values")
TIMING_METRICS = {"wall_s"}  # measured, not simulated: kept out of samples.csv and the percentiles
PERCENTILES = (("p5", 5.0), ("p50", 50.0), ("p95", 95.0))
FAULTS_ENV = "PZTSIM_SWEEP_FAULTS"  # testing only: JSON {"raise": [samples], "kill": [samples],
#                                                         "kill_once": [marker, sample]}


# --- the spec --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Vary:
    key: str  # as written: plant.Fc_pos, trajectory.speed, controller.fat.Q11
    section: str  # plant | trajectory | controller
    label: str | None  # the controller label (section controller)
    param: str
    kind: str  # uniform | normal | values
    args: tuple  # (lo, hi) | (mean, sd) | (v0, v1, ...)
    relative: bool
    group: str
    where: str  # "[[vary]] #n" for messages


@dataclass
class SweepSpec:
    path: Path
    name: str
    description: str
    scenario: Scenario
    samples: int  # the number of samples (Monte Carlo: as given; grid: the product of the values groups)
    seed: int | None
    vary: list

    @property
    def groups(self) -> list[list[Vary]]:
        """The groups in the order of their first appearance."""
        order: dict = {}
        for v in self.vary:
            order.setdefault(v.group, []).append(v)
        return list(order.values())

    @property
    def grid(self) -> bool:
        return any(v.kind == "values" for v in self.vary)

    @property
    def keys(self) -> list[str]:
        return [v.key for v in self.vary]

    def draws(self, index: int) -> dict:
        """{key: drawn value} of sample ``index`` before ``relative`` is applied: a pure function of
        (seed, index)."""
        if not 0 <= index < self.samples:
            raise IndexError(f"sample {index} not in 0..{self.samples - 1}")
        groups = self.groups
        out = {}
        grid = [g for g in groups if g[0].kind == "values"]
        rest = index
        for g in reversed(grid):  # last group fastest, like itertools.product
            n = len(g[0].args)
            rest, j = divmod(rest, n)
            for v in g:
                out[v.key] = v.args[j]
        rng = np.random.default_rng([self.seed, index]) if self.seed is not None else None
        for g in groups:
            kind = g[0].kind
            if kind == "uniform":
                u = float(rng.random())
                for v in g:
                    lo, hi = v.args
                    out[v.key] = lo + u * (hi - lo)
            elif kind == "normal":
                z = float(rng.standard_normal())
                for v in g:
                    mean, sd = v.args
                    out[v.key] = mean + sd * z
        return {v.key: out[v.key] for v in self.vary}

    def values(self, index: int, bases: dict) -> dict:
        """{key: the value set in the scenario} of sample ``index``; ``bases`` {key: scenario value} for
        the relative keys (see ``relative_bases``)."""
        d = self.draws(index)
        return {v.key: (bases[v.key] * d[v.key] if v.relative else d[v.key]) for v in self.vary}

    def overrides(self, values: dict) -> dict:
        """The keyword arguments of Scenario.with_overrides for one sample's values."""
        plant, traj, ctrls = {}, {}, {}
        for v in self.vary:
            if v.section == "plant":
                plant[v.param] = values[v.key]
            elif v.section == "trajectory":
                traj[v.param] = values[v.key]
            else:
                ctrls.setdefault(v.label, {})[v.param] = values[v.key]
        return {"plant": plant, "trajectory": traj, "controllers": ctrls}


def _number_pair(c: Checker, entry, kind, where, what):
    v = entry[kind]
    if not isinstance(v, list) or len(v) != 2 or not all(is_number(x) for x in v):
        c.fail(f"{where} {kind}", what, v)
    return float(v[0]), float(v[1])


def _vary(c: Checker, entry, n: int, scn: Scenario) -> Vary:
    where = f"[[vary]] #{n}"
    if not isinstance(entry, dict):
        c.fail(where, "a table", entry)
    c.keys(entry, VARY_KEYS, f"{where} ")
    key = entry.get("key")
    if not isinstance(key, str) or not key:
        c.fail(f"{where} key", "plant.<param>, trajectory.<key> or controller.<label>.<param>", key)
    parts = key.split(".")
    labels = [ct.label for ct in scn.controllers]
    if parts[0] == "plant" and len(parts) == 2:
        from pztstage_model.presets import PARAMETERS

        section, label, param = "plant", None, parts[1]
        if param not in PARAMETERS:
            c.fail(f"{where} key", f"plant.<a PZTStage parameter: one of {', '.join(PARAMETERS)}>", key)
    elif parts[0] == "trajectory" and len(parts) == 2:
        section, label, param = "trajectory", None, parts[1]
        allowed = [k for k in KINDS[scn.reference_kind].keys if k not in ("kind", "waypoints")]
        if param not in allowed:
            c.fail(f"{where} key", f"trajectory.<a number of the scenario's {scn.reference_kind} trajectory: one "
                   f"of {', '.join(allowed)}>", key)
    elif parts[0] == "controller" and len(parts) == 3:
        section, label, param = "controller", parts[1], parts[2]
        if label not in labels:
            c.fail(f"{where} key", f"controller.<label>.<param> with a label of the scenario ({', '.join(labels)})",
                   key)
    else:
        c.fail(f"{where} key", "plant.<param>, trajectory.<key> or controller.<label>.<param>", key)
    given = [k for k in DISTRIBUTIONS if k in entry]
    if len(given) != 1:
        c.fail(where, "exactly one of uniform = [lo, hi], normal = [mean, sd], values = [...]",
               {k: entry[k] for k in given} or None)
    kind = given[0]
    if kind == "uniform":
        lo, hi = _number_pair(c, entry, kind, where, "[lo, hi]: two finite numbers with lo < hi")
        if not lo < hi:
            c.fail(f"{where} uniform", "[lo, hi]: two finite numbers with lo < hi", entry[kind])
        args = (lo, hi)
    elif kind == "normal":
        mean, sd = _number_pair(c, entry, kind, where, "[mean, sd]: two finite numbers with sd > 0")
        if not sd > 0:
            c.fail(f"{where} normal", "[mean, sd]: two finite numbers with sd > 0", entry[kind])
        args = (mean, sd)
    else:
        vals = entry[kind]
        if not isinstance(vals, list) or not vals or not all(is_number(x) for x in vals):
            c.fail(f"{where} values", "a non-empty list of finite numbers", vals)
        args = tuple(vals)  # ints stay ints (e.g. trajectory.cycles)
    relative = entry.get("relative", False)
    if not isinstance(relative, bool):
        c.fail(f"{where} relative", "true or false", relative)
    if relative and section == "plant" and not is_number(scn.plant.get(param)):
        c.fail(f"{where} relative", f"a key with a number in the scenario (plant.{param})", scn.plant.get(param))
    if relative and section == "trajectory" and not is_number(scn.reference.get(param)):
        c.fail(f"{where} relative", f"a key with a number in the scenario (trajectory.{param})",
               scn.reference.get(param))
    group = entry.get("group", key)
    if "group" in entry:
        c.name(group, f"{where} group", "a group name: letters, digits, '_', '-', '.'")
        group = f"group:{group}"
    return Vary(key, section, label, param, kind, args, relative, group, where)


def load_spec(path) -> SweepSpec:
    """Read and validate a sweep spec (and its scenario); raise ScenarioError naming the file and the key."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: expected a sweep spec .toml file, got a folder")
    if not path.is_file():
        raise ScenarioError(f"{path}: no such sweep spec file")
    doc = load_toml(path)
    c = Checker(path)
    c.keys(doc, TOP_KEYS, "")
    name = c.name(doc.get("name", path.stem), "name")
    description = doc.get("description", "")
    if not isinstance(description, str):
        c.fail("description", "a string", description)
    sc = doc.get("scenario")
    if not isinstance(sc, str) or not sc:
        c.fail("scenario", "the path of a scenario file, relative to the spec", sc)
    scn_path = Path(sc) if Path(sc).is_absolute() else path.parent / sc
    if not scn_path.is_file():
        c.fail("scenario", f"the path of an existing scenario file, relative to the spec ({scn_path})", sc)
    scn = load_scenario(scn_path)
    entries = doc.get("vary")
    if not isinstance(entries, list) or not entries:
        c.fail("[[vary]]", "at least one [[vary]] table", entries)
    vary = [_vary(c, e, i + 1, scn) for i, e in enumerate(entries)]
    seen = set()
    for v in vary:
        if v.key in seen:
            c.fail(f"{v.where} key", "a key not varied by another [[vary]] table", v.key)
        seen.add(v.key)
    groups: dict = {}
    for v in vary:
        groups.setdefault(v.group, []).append(v)
    for members in groups.values():
        first = members[0]
        for v in members[1:]:
            if v.kind != first.kind:
                c.fail(f"{v.where} group", f"keys of one distribution in a group ({first.key} has {first.kind})",
                       v.group.removeprefix("group:"))
            if v.kind == "values" and len(v.args) != len(first.args):
                c.fail(f"{v.where} values", f"{len(first.args)} values, as {first.key} of the same group",
                       list(v.args))
    is_grid = any(v.kind == "values" for v in vary)
    random = any(v.kind != "values" for v in vary)
    if is_grid:
        if "samples" in doc:
            c.fail("samples", "no samples with values = [...] (the sweep is their full factorial)", doc["samples"])
        samples = math.prod(len(g[0].args) for g in groups.values() if g[0].kind == "values")
    else:
        if "samples" not in doc:
            c.fail("samples", "a whole number >= 1 (Monte Carlo)", None)
        samples = c.whole(doc["samples"], "samples", minimum=1)
    seed = doc.get("seed")
    if random or "seed" in doc:
        if seed is None:
            c.fail("seed", "a whole number >= 0 (required with uniform or normal draws)", None)
        seed = c.whole(seed, "seed", minimum=0)
    return SweepSpec(path=path, name=name, description=description, scenario=scn, samples=samples, seed=seed,
                     vary=vary)


def relative_bases(spec: SweepSpec, fmu_dir) -> dict:
    """{key: the scenario's value} of every relative key.  A controller parameter that the scenario does
    not set has its FMU's start value (so the FMU must be there).  Also checks that a varied controller
    parameter is a parameter of its FMU."""
    from .fmi import load_fmu as load_model
    from .runner import resolve_controller_fmu

    scn = spec.scenario
    c = Checker(spec.path)
    bases = {}
    for v in spec.vary:
        if v.section == "plant":
            base = scn.plant[v.param]
        elif v.section == "trajectory":
            base = scn.reference.get(v.param)
        else:
            ctrl = next(ct for ct in scn.controllers if ct.label == v.label)
            model = load_model(resolve_controller_fmu(scn, ctrl.fmu, fmu_dir))
            var = model.variables.get(v.param)
            if var is None or var.causality != "parameter":
                c.fail(f"{v.where} key", f"a parameter of {model.path.name} (one of "
                       f"{', '.join(model.names('parameter'))})", v.key)
            base = ctrl.parameters[scn.axis.name].get(v.param, var.start)
            if isinstance(base, str):
                try:
                    base = float(base)
                except ValueError:
                    pass
            if v.relative and not is_number(base):
                c.fail(f"{v.where} relative", "a parameter with a number in the scenario or the FMU", base)
        if v.relative:
            bases[v.key] = float(base)
    return bases


def sample_scenarios(spec: SweepSpec, bases: dict, fmu_dir=None) -> list[tuple[dict, Scenario]]:
    """(values, validated Scenario) of every sample; ScenarioError naming the spec key and the sample when
    a draw makes an impossible scenario.  With ``fmu_dir``, controller parameters are checked against the
    FMUs as ``pztsim run`` does (runner.prepare, without building)."""
    from .runner import prepare

    check_ctrl = fmu_dir is not None and any(v.section == "controller" for v in spec.vary)
    out = []
    for i in range(spec.samples):
        values = spec.values(i, bases)
        try:
            scn = spec.scenario.with_overrides(**spec.overrides(values))
            if check_ctrl or (fmu_dir is not None and i == 0):
                prepare([scn], fmu_dir, build=False)
        except ScenarioError as exc:
            msg = str(exc).removeprefix(f"{spec.scenario.path}: ")
            named = [v for v in spec.vary if f"[plant] {v.param}:" in msg or f"[trajectory] {v.param}" in msg
                     or f"{v.label} parameters" in msg] or spec.vary
            where = ", ".join(f"{v.where} key {v.key}" for v in named)
            raise ScenarioError(f"{spec.path}: {where}: expected draws that make a valid scenario, got "
                                f"{values!r} at sample {i}: {msg}") from None
        out.append((values, scn))
    return out


# --- the worker side -------------------------------------------------------------------------------------
_FMU_DIRS: dict = {}  # content digest -> folder with the unpacked FMUs (one per worker process and digest)


def _unpack(digest: str, blobs: dict) -> Path:
    d = _FMU_DIRS.get(digest)
    if d is not None and d.is_dir():
        return d
    d = Path(tempfile.mkdtemp(prefix=f"pztsim-fmus-{digest[:12]}-"))
    for name, data in blobs.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    atexit.register(shutil.rmtree, d, True)
    _FMU_DIRS[digest] = d
    return d


def _make_plugin_class():
    from distributed.diagnostics.plugin import WorkerPlugin

    class FmuPlugin(WorkerPlugin):
        """Carries the FMU bytes to every worker process (also to workers started later); unpacks them
        once per process and loads them once."""

        idempotent = True

        def __init__(self, digest: str, blobs: dict):
            self.digest = digest
            self.blobs = blobs

        def setup(self, worker=None):
            from .fmi import load_fmu as load_model

            d = _unpack(self.digest, self.blobs)
            for name in self.blobs:
                load_model(d / name).unzip_dir  # noqa: B018 (extracted now, not in the first sample)

        # No teardown: the unpacked folder stays for the life of the worker process (removed at its exit);
        # removing it when the plugin is unregistered crashed the worker process (free(): corrupted
        # unsorted chunks) on its exit.

    FmuPlugin.__module__ = __name__
    FmuPlugin.__qualname__ = "FmuPlugin"
    return FmuPlugin


_PLUGIN_CLASS = None


def __getattr__(name):  # the plugin class is made on first use: importing pztsim.sweep does not import dask
    global _PLUGIN_CLASS
    if name == "FmuPlugin":
        if _PLUGIN_CLASS is None:
            _PLUGIN_CLASS = _make_plugin_class()
        return _PLUGIN_CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _one_line(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return " | ".join(line.strip() for line in text.splitlines() if line.strip())


def _apply_faults(index: int, faults: dict | None, attempt: int):
    """Testing only (FAULTS_ENV): raise for the listed samples; kill this worker process at every attempt
    of the samples in "kill", once for "kill_once"."""
    if not faults:
        return
    if index in faults.get("raise", ()):
        raise RuntimeError(f"injected fault in sample {index} (attempt {attempt})")
    if index in faults.get("kill", ()):
        os.kill(os.getpid(), signal.SIGKILL)  # the worker process dies, as it would of a crash
    kill = faults.get("kill_once")
    if kill and index == kill[1]:
        marker = Path(kill[0])
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)  # the worker process dies, as it would of a crash


def run_batch(digest: str, user_fmus: dict, items: list, faults: dict | None = None) -> list:
    """Run samples on a worker: ``items`` [(index, Scenario)]; return [(index, {label: metrics or error
    text}, run seconds, CPU seconds of this thread)].  Each controller run that raises is retried once, then its error is recorded."""
    from .runner import run

    d = _FMU_DIRS.get(digest)
    if d is None:
        raise RuntimeError(f"pztsim sweep: the FMUs {digest[:12]} are not on this worker (plugin not set up)")
    out = []
    for index, scn in items:
        if user_fmus:
            scn = replace(scn, controllers=[replace(ct, fmu=str(d / user_fmus[ct.label])) if ct.label in user_fmus
                                            else ct for ct in scn.controllers])
        t0, c0 = time.perf_counter(), time.thread_time()
        results = {}
        for ct in scn.controllers:
            for attempt in (1, 2):
                try:
                    _apply_faults(index, faults, attempt)
                    res = run(scn.only(ct.label), fmu_dir=d, build=False)
                    results[ct.label] = res.runs[ct.label].metrics
                    break
                except Exception as exc:  # recorded in status after the retry
                    results[ct.label] = _one_line(exc)
        out.append((index, results, time.perf_counter() - t0, time.thread_time() - c0))
    return out


# --- the client side -------------------------------------------------------------------------------------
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
    """

    spec: SweepSpec
    rows: list
    summary: dict
    folder: Path | None = None
    timing: dict = field(default_factory=dict)
    run_s: dict = field(default_factory=dict)  # sample -> its own run time in the worker [s]

    @property
    def failed(self) -> int:
        return self.summary["failed"]


def _fmu_blobs(scn: Scenario, fmu_dir: Path) -> tuple[str, dict, dict]:
    """(digest, {file name: bytes}, {label: file name of a user FMU})."""
    from .build import FMUS
    from .runner import resolve_controller_fmu

    files = {"PZTStage.fmu": fmu_dir / "PZTStage.fmu", "TrajectoryGenerator.fmu": fmu_dir / "TrajectoryGenerator.fmu"}
    user = {}
    for ct in scn.controllers:
        if ct.fmu in FMUS:
            files[f"{ct.fmu}.fmu"] = fmu_dir / f"{ct.fmu}.fmu"
        else:
            name = f"user/{ct.label}/{resolve_controller_fmu(scn, ct.fmu, fmu_dir).name}"
            files[name] = resolve_controller_fmu(scn, ct.fmu, fmu_dir)
            user[ct.label] = name
    blobs = {name: Path(p).read_bytes() for name, p in sorted(files.items())}
    h = hashlib.sha256()
    for name, data in blobs.items():
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest(), blobs, user


def _faults():
    text = os.environ.get(FAULTS_ENV)
    return json.loads(text) if text else None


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


def _metric_names(results: dict) -> list:
    names = []
    for per_label in results.values():
        for m in per_label.values():
            if isinstance(m, dict):
                for k in m:
                    if k not in TIMING_METRICS and k not in names:
                        names.append(k)
    return names


# The Dask settings of the LocalCluster a sweep starts.  One retry after a worker death; one task at a
# time per worker thread (worker-saturation 1.0, not Dask's 1.1, which sends a second task ahead): a dying
# worker then takes only the running batch down, and the blame of a worker death falls on the sample that
# caused it, not on one queued behind it.  No statistical profiler in the workers (it samples the task
# thread's stack every 10 ms for the dashboard, which a sweep does not start): with it, 5-10 % more
# wall time per sample on 2 cores (python tools/sweep_profiler.py).  The event-loop health tick (20 ms),
# the system monitor (500 ms, for the dashboard) and the memory monitor (100 ms; pause at 80 %, the
# nanny's kill at 95 %) every 1 s: in the client process (scheduler, one nanny per worker) and in each
# worker these wake-ups took 8.0 % of a core together while idle, 2.3 % at 1 s (medians of
# python tools/sweep_idle.py): CPU and GIL turns taken from the samples.
LOCAL_CLUSTER_CONFIG = {"distributed.scheduler.allowed-failures": 1,
                        "distributed.scheduler.worker-saturation": 1.0,
                        "distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.admin.system-monitor.interval": "1s",
                        "distributed.worker.memory.monitor-interval": "1s"}


def _check_client(client, scheduler, workers):
    from distributed import Client

    if not isinstance(client, Client):
        raise UserError(f"client: expected a distributed.Client, got {type(client).__name__}")
    if scheduler is not None or workers is not None:
        raise UserError("client: give a client, or scheduler/workers to make one, not both")
    if client.status != "running":
        raise UserError(f"client: expected a running distributed.Client, its status is {client.status!r}")


def _start_client(scheduler, workers, client=None):
    """(client, cluster, owned): the given client (left open), one connected to ``scheduler``, or one on a
    new LocalCluster of ``workers`` processes; ``owned``: closed by the caller."""
    import dask
    from distributed import Client, LocalCluster

    if client is not None:
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            raise UserError(f"client: no Dask worker joined its scheduler {client.scheduler.address} "
                            "within 60 s") from None
        return client, None, False
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"scheduler {scheduler}: expected the address of a running Dask scheduler "
                            f"(tcp://host:port), cannot connect ({exc})") from None
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise UserError(f"scheduler {scheduler}: no Dask worker joined within 60 s") from None
        return client, None, True
    n = workers or os.cpu_count() or 1
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_port=0, silence_logs=50)
        client = Client(cluster)
    return client, cluster, True


def sweep(spec_or_path, *, out=None, scheduler=None, workers=None, plots=True, progress=None, fmu_dir=None,
          build=True, batch_size=None, client=None) -> SweepResult:
    """Run a sweep (a spec file or a SweepSpec) and return its rows and summary.

    out         results folder: when given, ``out/<name>/`` gets samples.csv, summary.json and, with
                ``plots``, sweep.png (atomically); when None nothing is written
    scheduler   address of an existing Dask scheduler (tcp://host:port); default: a LocalCluster
    workers     LocalCluster worker processes (default: the CPU count)
    progress    ``progress(desc=str, total=int)`` returning an object with update(n) and close() (tqdm fits)
    fmu_dir     where the project FMUs are (default: the project's fmus/); built there when missing or
                stale unless ``build=False``
    batch_size  samples per task (default: about four tasks per worker, at most 10 samples)
    client      a running ``distributed.Client`` to submit to instead (not with scheduler/workers); it is
                left open, so that several sweeps share one cluster and pay its start once (the FMUs are
                registered for each call and unpacked once per worker process and content)

    Raises ScenarioError/UserError for mistakes in the spec (before anything runs or is written),
    BuildError, OSError for a failed write.  Failed samples do not raise: see ``result.failed``.
    """
    from .build import DEFAULT_OUT
    from .runner import prepare, writable_dir

    t_start = time.perf_counter()
    spec = spec_or_path if isinstance(spec_or_path, SweepSpec) else load_spec(spec_or_path)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise UserError(f"workers: expected a whole number >= 1, got {workers!r}")
    if client is not None:
        _check_client(client, scheduler, workers)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    prepare([spec.scenario], fmu_dir, build=build)  # builds what is missing, checks the base scenario
    bases = relative_bases(spec, fmu_dir)
    scenarios = sample_scenarios(spec, bases, fmu_dir)
    if out is not None:
        writable_dir(out, "out")
    digest, blobs, user = _fmu_blobs(spec.scenario, fmu_dir)
    faults = _faults()

    t0 = time.perf_counter()
    client, cluster, owned = _start_client(scheduler, workers, client)
    results: dict = {}
    run_s: dict = {}
    run_cpu: dict = {}
    futures = []
    plugin_name = f"pztsim-fmus-{digest[:16]}"
    bar = None
    try:
        from distributed import as_completed

        client.register_plugin(__getattr__("FmuPlugin")(digest, blobs), name=plugin_name)
        n_workers = len(client.scheduler_info()["workers"]) or 1
        t1 = time.perf_counter()
        size = batch_size or max(1, min(10, math.ceil(spec.samples / (4 * n_workers))))
        items = list(enumerate(scn for _, scn in scenarios))
        batches = [items[k:k + size] for k in range(0, len(items), size)]
        token = hashlib.sha256(f"{digest}{time.time_ns()}{os.getpid()}".encode()).hexdigest()[:12]
        bar = progress(desc=f"sweep {spec.name}", total=spec.samples) if progress else None

        def submit(batch, key, retries):
            f = client.submit(run_batch, digest, user, batch, faults, key=key, retries=retries, pure=False)
            pending[f.key] = batch
            return f

        pending: dict = {}
        futures = [submit(b, f"pztsim-sweep-{token}-{k}", 1) for k, b in enumerate(batches)]
        ac = as_completed(futures)
        split = 0
        for fut in ac:
            batch = pending.pop(fut.key)
            if fut.status == "finished":
                for index, res, secs, cpu in fut.result():
                    results[index] = res
                    run_s[index] = secs
                    run_cpu[index] = cpu
                if bar is not None:
                    bar.update(len(batch))
            elif len(batch) > 1 or not fut.key.startswith(f"pztsim-sweep-{token}-s"):
                for item in batch:  # Dask gave up on the batch: each sample once more, alone
                    split += 1
                    ac.add(submit([item], f"pztsim-sweep-{token}-s{split}", 0))
            else:
                err = _one_line(fut.exception())
                for index, _ in batch:
                    results[index] = {ct.label: f"worker lost: {err}" for ct in spec.scenario.controllers}
                if bar is not None:
                    bar.update(len(batch))
            fut.release()
        t2 = time.perf_counter()
    finally:
        if bar is not None:
            bar.close()
        for f in futures:
            f.cancel()
        try:
            client.unregister_worker_plugin(plugin_name)
        except Exception:
            pass
        if owned:
            client.close()
            if cluster is not None:
                cluster.close()

    metrics = _metric_names(results)
    labels = sorted(ct.label for ct in spec.scenario.controllers)
    rows = []
    for i, (values, _) in enumerate(scenarios):
        for label in labels:
            r = results[i][label]
            row = {"sample": i, "label": label, **values}
            ok = isinstance(r, dict)
            for m in metrics:
                row[m] = r.get(m) if ok else None
            row["status"] = "ok" if ok else r
            rows.append(row)
    summary = summarize(spec, rows, metrics)
    result = SweepResult(spec, rows, summary, None, run_s=run_s)
    if out is not None:
        from .atomic import atomic_folder

        with atomic_folder(Path(out), spec.name) as tmp:
            (tmp / "samples.csv").write_text(samples_csv(rows, spec.keys, metrics))
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            if plots:
                from .sweep_plots import plot_sweep

                plot_sweep(result, tmp / "sweep.png")
        result.folder = Path(out) / spec.name
    result.timing = {"cluster": t1 - t0, "compute": t2 - t1, "total": time.perf_counter() - t_start,
                     "run": float(sum(run_s.values())), "run_cpu": float(sum(run_cpu.values())),
                     "workers": n_workers}
    return result


# --- tables ----------------------------------------------------------------------------------------------
TABLE_METRICS = (("max_abs_error_m", "max abs e", "um"), ("max_moving_error_m", "max moving e", "um"),
                 ("rms_error_m", "rms e", "um"), ("steady_state_error_m", "steady-state e", "um"),
                 ("reversal_peak_m", "reversal peak", "um"), ("control_tv_V_per_s", "TV(u)", "V/s"))


def _table_rows(summary: dict):
    for label, per in summary["controllers"].items():
        for key, title, unit in TABLE_METRICS:
            stats = per.get(key)
            if not stats:
                continue
            scale = 1e6 if unit == "um" else 1.0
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
