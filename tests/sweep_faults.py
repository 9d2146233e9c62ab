"""A Dask worker preload for tests/test_sweep.py: faults injected into a sweep's workers, by the tests only.

The fixture ``inject_faults`` (tests/test_sweep.py) sets the Dask configuration of the sweeps that follow
in its test: ``distributed.worker.preload`` = this file and ``pztsim-tests.faults`` = a JSON text

    {"samples": {fingerprint of a sample's scenario: its index},
     "raise": [indices], "kill": [indices], "kill_once": [marker file, index]}

Dask runs ``dask_setup`` in every worker process it starts, also in one that replaces a killed worker.  It
wraps pztsim.sweep.worker.run_one, the one place where a worker runs a simulation, so that a run of a
listed sample raises ("raise"), kills its worker process at every attempt ("kill"), or kills it once: the
first process to create the marker file dies ("kill_once").  The library knows nothing of this.
"""

import json
import os
import signal
from pathlib import Path

import dask

CONFIG_KEY = "pztsim-tests.faults"


def fingerprint(scn) -> str:
    """What tells the samples of a sweep apart: the plant and the reference that the draws set."""
    return repr((sorted(scn.plant.items()), sorted(scn.reference.items())))


def _kill_this_process():
    os.kill(os.getpid(), signal.SIGKILL)  # the worker process dies, as it would of a crash


def dask_setup(worker):
    from pztsim.sweep import worker as sweep_worker

    faults = json.loads(dask.config.get(CONFIG_KEY))
    real_run_one = sweep_worker.run_one
    calls: dict = {}

    def run_one(scn, label, fmu_dir):
        index = faults["samples"][fingerprint(scn)]
        calls[index, label] = calls.get((index, label), 0) + 1
        attempt = (calls[index, label] - 1) % 2 + 1  # run_batch tries each run at most twice
        if index in faults.get("raise", ()):
            raise RuntimeError(f"injected fault in sample {index} (attempt {attempt})")
        if index in faults.get("kill", ()):
            _kill_this_process()
        kill = faults.get("kill_once")
        if kill and index == kill[1]:
            try:
                fd = os.open(Path(kill[0]), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                pass
            else:
                os.write(fd, str(os.getpid()).encode())
                os.close(fd)
                _kill_this_process()
        return real_run_one(scn, label, fmu_dir)

    sweep_worker.run_one = run_one
