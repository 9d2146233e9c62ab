"""What runs in a Dask worker process: the FMU plugin and the batches of samples.

The client packs the FMUs a sweep needs (``fmu_blobs``: their bytes and a digest of their content) into a
worker plugin, ``FmuPlugin``; Dask sends it once to every worker process, also to those that join or
restart later, and each process unpacks the FMUs once per digest into a temporary folder
(``FMU_DIRS``, removed when the process exits) and loads them once (pztsim.fmi.load_fmu).

A task is ``run_batch``: samples one after another, each controller's run through ``run_one``; a run
that raises is retried once, then its error is recorded as the sample's status for that controller.
Importing this module does not import dask: the plugin class is made on first use.
"""

from __future__ import annotations

import atexit
import hashlib
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path


FMU_DIRS: dict = {}  # content digest -> folder with the unpacked FMUs (one per worker process and digest)


def fmu_blobs(scenarios, fmu_dir: Path) -> tuple[str, dict, dict]:
    """(digest, {file name: bytes}, {label: file name of a user FMU}) of the FMUs that ``scenarios`` (one
    Scenario or a list) run: the plant, the reference generator of each one's reference kind (the registry,
    pztsim/references.py) and the controllers."""
    from ..references import KINDS
    from ..registry import FMUS, PLANT
    from ..runner import resolve_controller_fmu

    files, user = {}, {}
    for scn in scenarios if isinstance(scenarios, (list, tuple)) else [scenarios]:
        for name in (PLANT, KINDS[scn.reference_kind].fmu):
            files[f"{name}.fmu"] = Path(fmu_dir) / f"{name}.fmu"
        for ct in scn.controllers:
            if ct.fmu in FMUS:
                files[f"{ct.fmu}.fmu"] = Path(fmu_dir) / f"{ct.fmu}.fmu"
            else:
                path = resolve_controller_fmu(scn, ct.fmu, fmu_dir)
                files[f"user/{ct.label}/{path.name}"] = path
                user[ct.label] = f"user/{ct.label}/{path.name}"
    blobs = {name: Path(p).read_bytes() for name, p in sorted(files.items())}
    h = hashlib.sha256()
    for name, data in blobs.items():
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest(), blobs, user


def unpack(digest: str, blobs: dict) -> Path:
    """The folder of the FMUs ``digest`` in this process, written on the first call."""
    d = FMU_DIRS.get(digest)
    if d is not None and d.is_dir():
        return d
    d = Path(tempfile.mkdtemp(prefix=f"pztsim-fmus-{digest[:12]}-"))
    for name, data in blobs.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    atexit.register(shutil.rmtree, d, True)
    FMU_DIRS[digest] = d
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
            from ..fmi import load_fmu as load_model

            d = unpack(self.digest, self.blobs)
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


def one_line(exc: BaseException) -> str:
    """An exception as one line of text (its type and message), as samples.csv's status holds it."""
    text = f"{type(exc).__name__}: {exc}"
    return " | ".join(line.strip() for line in text.splitlines() if line.strip())


def run_one(scn, label: str, fmu_dir: Path) -> dict:
    """One run of controller ``label`` of one sample's scenario: its metrics.  The project's components run as
    plain classes (back end "auto": bit-identical to their FMUs, without the FMI calls), a user's controller
    FMU through fmpy from ``fmu_dir``.  Raises what the run raises (``run_batch`` retries once, then records
    the error)."""
    from ..runner import run

    return run(scn.only(label), fmu_dir=fmu_dir, build=False, backend="auto").runs[label].metrics


def run_batch(digest: str, user_fmus: dict, items: list) -> list:
    """Run samples on a worker: ``items`` [(index, Scenario)]; return [(index, {label: metrics or error
    text}, run seconds, CPU seconds of this thread)].  Each controller run that raises is retried once, then
    its error is recorded."""
    d = FMU_DIRS.get(digest)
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
            for _attempt in (1, 2):
                try:
                    results[ct.label] = run_one(scn, ct.label, d)
                    break
                except Exception as exc:  # recorded in status after the retry
                    results[ct.label] = one_line(exc)
        out.append((index, results, time.perf_counter() - t0, time.thread_time() - c0))
    return out
