"""pztsim sweep (issue 13): spec validation, seeded sampling, reproducibility on 1 and 2 local workers and on
an external Dask cluster, a killed worker, failed samples, atomic results.  Faults are injected into the
workers by a Dask worker preload of the tests (tests/sweep_faults.py, the fixture ``inject_faults``)."""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from pztsim.errors import ScenarioError, UserError
from pztsim.sweep import format_table, load_spec, markdown_table, relative_bases, sample_scenarios, sweep
from sweep_faults import CONFIG_KEY as FAULTS_KEY, fingerprint

pytestmark = pytest.mark.fmu
ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """
name = "short"
[run]
step = 0.0025
[plant]
preset = "x"
[trajectory]
kind = "cubic"
waypoints = [0.0, 0.001]
speed = 0.005
dwell = 0.25
[[controller]]
label = "pid"
fmu = "PIDController"
[controller.parameters]
friction_model = 2
[[controller]]
label = "fat"
fmu = "FATController"
"""

SPEC = """
name = "mc"
scenario = "short.toml"
samples = 6
seed = 7
[[vary]]
key = "plant.Fc_pos"
uniform = [0.85, 1.15]
relative = true
group = "pos"
[[vary]]
key = "plant.Fs_pos"
uniform = [0.85, 1.15]
relative = true
group = "pos"
[[vary]]
key = "plant.M"
normal = [0.1425, 0.01]
[[vary]]
key = "trajectory.speed"
uniform = [0.004, 0.006]
"""


def write(tmp_path, spec=SPEC, name="spec.toml"):
    (tmp_path / "short.toml").write_text(SCENARIO)
    p = tmp_path / name
    p.write_text(spec)
    return p


# --- the spec --------------------------------------------------------------------------------------------
BAD = [
    ('', SPEC.replace('name = "mc"', 'name = "a b"'), "name"),
    ('', SPEC.replace('scenario = "short.toml"', 'scenario = "missing.toml"'), "scenario"),
    ('', SPEC.replace('scenario = "short.toml"', 'scenario = 3'), "scenario"),
    ('', SPEC.replace("samples = 6", "samples = 0"), "samples"),
    ('', SPEC.replace("samples = 6", ""), "samples"),
    ('', SPEC.replace("seed = 7", ""), "seed"),
    ('', SPEC.replace("seed = 7", "seed = -1"), "seed"),
    ('bogus = 1', SPEC, "bogus"),
    ('', SPEC.split("[[vary]]")[0], "[[vary]]"),
    ('', SPEC.replace('key = "plant.M"', 'key = "plant.nope"'), "[[vary]] #3 key"),
    ('', SPEC.replace('key = "plant.M"', 'key = "trajectory.waypoints"'), "[[vary]] #3 key"),
    ('', SPEC.replace('key = "plant.M"', 'key = "controller.nolabel.Q11"'), "[[vary]] #3 key"),
    ('', SPEC.replace('key = "plant.M"', 'key = "M"'), "[[vary]] #3 key"),
    ('', SPEC.replace('key = "plant.M"', 'key = "plant.Fc_pos"'), "[[vary]] #3 key"),
    ('', SPEC.replace("normal = [0.1425, 0.01]", "normal = [0.1425, 0.0]"), "[[vary]] #3 normal"),
    ('', SPEC.replace("normal = [0.1425, 0.01]", "normal = [0.1425, 0.01]\nuniform = [1, 2]"), "[[vary]] #3"),
    ('', SPEC.replace("normal = [0.1425, 0.01]", ""), "[[vary]] #3"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", "uniform = [0.006, 0.004]"), "[[vary]] #4 uniform"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", "uniform = [0.004]"), "[[vary]] #4 uniform"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", "values = []"), "[[vary]] #4 values"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", 'uniform = [0.004, 0.006]\nrelative = "yes"'),
     "[[vary]] #4 relative"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", 'uniform = [0.004, 0.006]\ngroup = "a b"'), "[[vary]] #4 group"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", 'uniform = [0.004, 0.006]\nbad = 1'), "[[vary]] #4 bad"),
    ('', SPEC.replace("normal = [0.1425, 0.01]", 'normal = [0.1425, 0.01]\ngroup = "pos"'), "[[vary]] #3 group"),
    ('', SPEC.replace("uniform = [0.004, 0.006]", "values = [0.004, 0.006]"), "samples"),
    ('', SPEC.replace("samples = 6\n", "").replace("normal = [0.1425, 0.01]", 'values = [0.1, 0.2]\ngroup = "g"')
     .replace("uniform = [0.004, 0.006]", 'values = [0.004, 0.005, 0.006]\ngroup = "g"'), "[[vary]] #4 values"),
]


@pytest.mark.parametrize("extra,spec,key", BAD)
def test_spec_errors_name_file_and_key(tmp_path, extra, spec, key):
    p = write(tmp_path, extra + "\n" + spec)
    with pytest.raises(ScenarioError) as exc:
        load_spec(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: {key}"), msg
    assert "expected" in msg


def test_spec_file_missing_or_folder(tmp_path):
    with pytest.raises(ScenarioError, match="no such sweep spec file"):
        load_spec(tmp_path / "none.toml")
    with pytest.raises(ScenarioError, match="got a folder"):
        load_spec(tmp_path)


def test_draws_are_a_function_of_seed_and_index_with_groups_and_relative(tmp_path):
    spec = load_spec(write(tmp_path))
    again = load_spec(write(tmp_path))
    assert [spec.draws(i) for i in range(6)] == [again.draws(i) for i in range(6)]
    assert spec.draws(3) == spec.draws(3) and spec.draws(3) != spec.draws(4)
    for i in range(6):  # one group, one draw: both at the same point of their range
        d = spec.draws(i)
        assert d["plant.Fc_pos"] == d["plant.Fs_pos"]
        assert 0.85 <= d["plant.Fc_pos"] < 1.15 and 0.004 <= d["trajectory.speed"] < 0.006
    scn = spec.scenario
    bases = relative_bases(spec, None)
    assert bases == {"plant.Fc_pos": scn.plant["Fc_pos"], "plant.Fs_pos": scn.plant["Fs_pos"]}
    for i, (values, s) in enumerate(sample_scenarios(spec, bases)):
        d = spec.draws(i)
        assert s.plant["Fc_pos"] == values["plant.Fc_pos"] == scn.plant["Fc_pos"] * d["plant.Fc_pos"]
        assert s.plant["M"] == d["plant.M"] and s.reference["speed"] == d["trajectory.speed"]
    other = load_spec(write(tmp_path, SPEC.replace("seed = 7", "seed = 8")))
    assert other.draws(0) != spec.draws(0)


def test_grid_is_the_full_factorial(tmp_path):
    grid = SPEC.replace("samples = 6\n", "").replace("seed = 7\n", "").replace(
        "uniform = [0.85, 1.15]", "values = [0.9, 1.0, 1.1]").replace(
        "normal = [0.1425, 0.01]", "values = [0.12, 0.14]").replace(
        "uniform = [0.004, 0.006]", "values = [0.004, 0.005, 0.006, 0.007]")
    spec = load_spec(write(tmp_path, grid))
    assert spec.samples == 3 * 2 * 4 and spec.seed is None
    points = {tuple(spec.draws(i).values()) for i in range(spec.samples)}
    assert len(points) == 24
    assert all(p[0] == p[1] for p in points)  # the group is zipped, not crossed
    assert spec.draws(0) == {"plant.Fc_pos": 0.9, "plant.Fs_pos": 0.9, "plant.M": 0.12, "trajectory.speed": 0.004}
    assert spec.draws(1)["trajectory.speed"] == 0.005  # the last group varies fastest


def test_controller_keys_relative_to_the_fmu_default_and_checked_against_the_fmu(tmp_path, project_fmus):
    ctrl = SPEC + '[[vary]]\nkey = "controller.fat.Q11"\nvalues = [0.5, 2.0]\nrelative = true\n'
    grid = ctrl.replace("samples = 6\n", "")
    spec = load_spec(write(tmp_path, grid))
    bases = relative_bases(spec, project_fmus)
    from pztctl.fat import FAT_PARAMS

    q11 = FAT_PARAMS["Q11"].default
    assert bases["controller.fat.Q11"] == q11  # FATController's start value: the scenario does not set it
    samples = sample_scenarios(spec, bases, project_fmus)
    assert spec.samples == 2
    assert [s.controllers[1].parameters["x"]["Q11"] for _, s in samples] == [0.5 * q11, 2.0 * q11]
    bad = load_spec(write(tmp_path, grid.replace("controller.fat.Q11", "controller.fat.nope")))
    with pytest.raises(ScenarioError) as exc:
        relative_bases(bad, project_fmus)
    assert str(exc.value).startswith(f"{bad.path}: [[vary]] #5 key: expected a parameter of FATController.fmu")


def test_a_draw_that_breaks_the_scenario_fails_up_front_and_writes_nothing(tmp_path, project_fmus):
    bad = SPEC.replace('group = "pos"\n[[vary]]\nkey = "plant.Fs_pos"', '[[vary]]\nkey = "plant.Fs_pos"', 1)
    p = write(tmp_path, bad.replace("uniform = [0.85, 1.15]", "uniform = [0.5, 1.5]", 1))
    with pytest.raises(ScenarioError) as exc:
        sweep(p, out=tmp_path / "out", fmu_dir=project_fmus, build=False, workers=1)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: [[vary]] #") and "plant.Fs_pos" in msg and "sample" in msg, msg
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_keys_blamed_for_a_broken_draw_are_found_by_validating_not_by_reading_the_error(tmp_path):
    """One key that breaks the scenario alone is named alone; two keys that break it only together (Fc_pos
    above Fs_pos: each of their ranges is valid with the other at the preset's value) are named both."""
    alone = write(tmp_path, SPEC.replace("normal = [0.1425, 0.01]", "normal = [0.0, 0.01]"))
    with pytest.raises(ScenarioError) as exc:
        sample_scenarios(load_spec(alone), relative_bases(load_spec(alone), None))
    assert str(exc.value).startswith(f"{alone}: [[vary]] #3 key plant.M: expected draws that make a valid "
                                     "scenario, got {"), str(exc.value)
    both = write(tmp_path, SPEC.replace("uniform = [0.85, 1.15]", "uniform = [1.05, 1.10]", 1)
                 .replace("uniform = [0.85, 1.15]", "uniform = [0.91, 0.94]", 1))
    with pytest.raises(ScenarioError) as exc:
        sample_scenarios(load_spec(both), relative_bases(load_spec(both), None))
    msg = str(exc.value)
    assert msg.startswith(f"{both}: [[vary]] #1 key plant.Fc_pos, [[vary]] #2 key plant.Fs_pos: expected draws "
                          "that make a valid scenario, got {") and " at sample 0: " in msg, msg


# --- running ---------------------------------------------------------------------------------------------
def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the group of the process this test started
            proc.wait(timeout=10)


@pytest.fixture
def external_cluster(tmp_path):
    """`dask scheduler` and `dask worker` (2 processes) on 127.0.0.1, started here and stopped by pid."""
    dask = Path(sys.executable).parent / "dask"
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard", "--dashboard-address", "127.0.0.1:0"], stdout=log,
                                      stderr=subprocess.STDOUT,
                                      start_new_session=True))
        procs.append(subprocess.Popen([str(dask), "worker", addr, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"], stdout=log,
                                      stderr=subprocess.STDOUT, start_new_session=True, cwd=tmp_path))
        from distributed import Client

        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield addr
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory, project_fmus):
    """The sweep on 1 local worker: (folder, result)."""
    tmp = tmp_path_factory.mktemp("sweep_ref")
    p = write(tmp)
    res = sweep(p, out=tmp / "out", workers=1, fmu_dir=project_fmus, build=False, plots=True)
    return tmp, res


def test_one_worker_result_folder(reference):
    tmp, res = reference
    folder = tmp / "out" / "mc"
    assert res.folder == folder
    assert sorted(f.name for f in folder.iterdir()) == ["samples.csv", "summary.json", "sweep.png"]
    assert not [f for f in (tmp / "out").iterdir() if f.name.startswith(".")]
    lines = (folder / "samples.csv").read_text().splitlines()
    head = lines[0].split(",")
    assert head[:6] == ["sample", "label", "plant.Fc_pos", "plant.Fs_pos", "plant.M", "trajectory.speed"]
    assert "max_abs_error_m" in head and head[-1] == "status" and "wall_s" not in head
    assert len(lines) == 1 + 6 * 2 and len(res.rows) == 12
    assert [(r["sample"], r["label"]) for r in res.rows] == [(i, lb) for i in range(6) for lb in ("fat", "pid")]
    assert all(r["status"] == "ok" for r in res.rows)
    s = json.loads((folder / "summary.json").read_text())
    assert s == res.summary
    assert set(s) == {"sweep", "scenario", "samples", "failed", "controllers"}
    assert s["samples"] == 6 and s["failed"] == 0 and set(s["controllers"]) == {"fat", "pid"}
    st = s["controllers"]["fat"]["max_abs_error_m"]
    errs = [r["max_abs_error_m"] for r in res.rows if r["label"] == "fat"]
    assert st["max"] == max(errs) and st["p50"] == pytest.approx(float(np.median(errs)))
    assert st["p5"] <= st["p50"] <= st["p95"] <= st["max"]
    assert "fat" in format_table(res) and markdown_table(s).count("\n| fat |") >= 4
    assert res.timing["workers"] == 1 and len(res.run_s) == 6


def test_the_sweep_figure_leaves_the_matplotlib_backend_alone():
    """Importing the figure module (and pztsim) keeps a notebook's backend: no matplotlib.use at import."""
    code = ("import matplotlib; matplotlib.use('svg'); import pztsim, pztsim.sweep.plots; "
            "print(matplotlib.get_backend())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "svg"


def test_two_local_workers_give_identical_samples_csv(reference, tmp_path, project_fmus, monkeypatch):
    """... and leave TMPDIR as they found it (Dask left its dask-scratch-space/ there, locks included)."""
    ref, _ = reference
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))  # the workers' (spawned: they read it) and this process's
    monkeypatch.setattr(tempfile, "tempdir", None)
    res = sweep(write(tmp_path), out=tmp_path / "out", workers=2, fmu_dir=project_fmus, build=False, plots=False,
                batch_size=2)
    assert res.timing["workers"] == 2
    assert [p.name for p in tmp.iterdir() if "dask" in p.name] == []  # (FMUs this process unpacks stay till exit)
    assert (tmp_path / "out/mc/samples.csv").read_bytes() == (ref / "out/mc/samples.csv").read_bytes()


def test_external_scheduler_gives_identical_samples_csv(reference, tmp_path, project_fmus, external_cluster):
    ref, _ = reference
    res = sweep(write(tmp_path), out=tmp_path / "out", scheduler=external_cluster, fmu_dir=project_fmus,
                build=False, plots=False, batch_size=1)
    assert res.timing["workers"] == 2
    assert (tmp_path / "out/mc/samples.csv").read_bytes() == (ref / "out/mc/samples.csv").read_bytes()


def test_sweeps_on_one_open_client_give_identical_samples_csv(reference, tmp_path, project_fmus, external_cluster):
    """``client=``: two sweeps share one cluster, each gives the reference's samples.csv, and the caller's
    client stays open (the second call finds the FMUs unpacked on the workers)."""
    from distributed import Client

    ref, _ = reference
    with Client(external_cluster, timeout="30s") as client:
        for k in (1, 2):
            out = tmp_path / f"out{k}"
            res = sweep(write(tmp_path), out=out, client=client, fmu_dir=project_fmus, build=False, plots=False,
                        batch_size=3)
            assert (out / "mc/samples.csv").read_bytes() == (ref / "out/mc/samples.csv").read_bytes()
            assert client.status == "running" and res.timing["workers"] == 2
        assert client.submit(sum, [1, 2]).result() == 3  # still usable
        # the samples ran on this client's workers: each has the FMUs unpacked, once
        unpacked = client.run(lambda: sorted(__import__("pztsim.sweep.worker", fromlist=["FMU_DIRS"]).FMU_DIRS))
        assert len(unpacked) == 2 and all(len(v) == 1 for v in unpacked.values())


def test_the_local_cluster_settings():
    """The LocalCluster a sweep starts: one retry after a worker death, one task at a time per worker, no
    statistical profiler in the workers, and their monitors (health tick, system, memory) every second in
    the worker, its nanny and the scheduler (docs/sweep.md)."""
    import dask

    from pztsim.sweep import start_client

    client, cluster, owned = start_client(None, 1)
    try:
        assert owned and len(client.scheduler_info()["workers"]) == 1
        settings = client.run_on_scheduler(lambda dask_scheduler: (dask_scheduler.allowed_failures,
                                                                   dask_scheduler.WORKER_SATURATION))
        assert settings == (1, 1.0)
        key = "distributed.worker.profile.enabled"
        assert list(client.run(lambda: dask.config.get(key)).values()) == [False]

        def every(server, names=("tick", "monitor", "memory_monitor")):
            return {n: server.periodic_callbacks[n].callback_time for n in names if n in server.periodic_callbacks}

        worker = list(client.run(lambda dask_worker: every(dask_worker)).values())
        nanny = [every(n) for n in cluster.workers.values()]
        scheduler = client.run_on_scheduler(lambda dask_scheduler: every(dask_scheduler))
        one_second = {"tick": 1000, "monitor": 1000, "memory_monitor": 1000}
        assert worker == [one_second] and nanny == [one_second]
        assert scheduler == {"tick": 1000, "monitor": 1000}
    finally:
        client.close()
        cluster.close()
    assert dask.config.get(key) is True  # the caller's configuration is left as it was


def test_the_local_cluster_takes_no_dashboard_port():
    """The scheduler's HTTP server (no dashboard routes) is not on Dask's 8787: with 8787 taken by another
    cluster on the machine (held here if it is free), starting one says nothing about it."""
    import warnings

    from pztsim.sweep import start_client

    with socket.socket() as holder:
        try:
            holder.bind(("127.0.0.1", 8787))
            holder.listen()
        except OSError:
            pass  # another process has it: as good
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            client, cluster, _ = start_client(None, 1)
        try:
            port = client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.http_server.port)
        finally:
            client.close()
            cluster.close()
    assert not [w for w in caught if "8787" in str(w.message)], [str(w.message) for w in caught]
    assert port != 8787


def test_bad_client_is_a_user_error(tmp_path, project_fmus, external_cluster):
    from distributed import Client

    with Client(external_cluster, timeout="30s") as live:
        closed = Client(external_cluster, timeout="30s")
        closed.close()
        for kwargs, message in [
            ({"client": "tcp://127.0.0.1:1"}, "client: expected a distributed.Client, got str"),
            ({"client": live, "workers": 2}, "client: give a client, or scheduler/workers to make one, not both"),
            ({"client": live, "scheduler": external_cluster}, "client: give a client, or scheduler/workers"),
            ({"client": closed}, "client: expected a running distributed.Client, its status is 'closed'"),
        ]:
            with pytest.raises(UserError, match=message):
                sweep(write(tmp_path), fmu_dir=project_fmus, build=False, out=tmp_path / "out", **kwargs)
            assert live.status == "running"
    assert not (tmp_path / "out").exists()


def test_a_scheduler_address_that_never_answers_is_refused_in_bounded_time(monkeypatch):
    """A port that accepts and never speaks Dask (an HTTP server, a silent listener) held Client() for ever: the
    connection has CONNECT_S (here 1 s) plus 5 s; a tls:// or ucx:// address without its set-up was a
    TypeError traceback."""
    import importlib

    run = importlib.import_module("pztsim.sweep.run")
    monkeypatch.setattr(run, "CONNECT_S", 1.0)
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(4)
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        t0 = time.monotonic()
        with pytest.raises(UserError, match=rf"scheduler {address}: no Dask scheduler answered within 6 s"):
            run._connect(address)
        assert time.monotonic() - t0 < 20
    for address in ("tls://127.0.0.1:1", "ucx://127.0.0.1:1"):
        with pytest.raises(UserError, match=rf"scheduler {address}: expected the address of a running Dask "
                                            r"scheduler \(tcp://host:port\), cannot connect \(TypeError"):
            run._connect(address)


def test_workers_the_machine_will_not_start_are_one_line(tmp_path, project_fmus, monkeypatch, capsys):
    """`ulimit -n 64` and --workers 8: distributed's "Nanny failed to start" was a 5.9 kB traceback (exit 1).
    Now one line naming --workers and the limits, exit 1, and the cluster's scratch folder removed."""
    import distributed

    from pztsim.cli import main

    def refuse(*args, **kwargs):
        raise RuntimeError("Nanny failed to start.")

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setattr(distributed, "LocalCluster", refuse)
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path)), "--workers", "8", "--out", str(out), "--fmu-dir", str(project_fmus),
                 "--no-progress", "--no-plots"]) == 1
    err = capsys.readouterr().err
    assert err == ("pztsim sweep: error: --workers 8: could not start 8 Dask worker process(es) (Nanny failed to "
                   "start.); the limits on processes or open files (ulimit -u, ulimit -n) may be too low for them\n")
    assert not out.exists() and list(tmp.glob("pztsim-dask-*")) == []  # (the FMUs unpacked here stay till exit)


def test_a_refused_scheduler_leaves_no_out_folder(tmp_path, project_fmus):
    out = tmp_path / "results"
    with pytest.raises(UserError, match=r"scheduler tls://127.0.0.1:1: expected the address"):
        sweep(write(tmp_path), fmu_dir=project_fmus, build=False, out=out, scheduler="tls://127.0.0.1:1")
    assert not out.exists()


def test_a_study_whose_scheduler_has_no_worker_left_is_stopped():
    """A sweep on an external scheduler whose only worker died waited for ever (its tasks wait for a worker):
    the watchdog cancels the study's futures once the scheduler has had no worker for NO_WORKER_S (here 0.3 s)
    and says so; while workers come and go within the limit, nothing happens."""
    import importlib

    run = importlib.import_module("pztsim.sweep.run")

    class Future:
        cancelled = False

        def cancel(self):
            self.cancelled = True

    class Client:
        class scheduler:
            address = "tcp://127.0.0.1:8786"

        def __init__(self, workers):
            self.workers = list(workers)

        def nthreads(self):
            return self.workers.pop(0) if len(self.workers) > 1 else self.workers[0]

    futures = [Future(), Future()]
    with run._Watchdog(Client([{"w": 1}, {}, {"w": 1}, {}]), futures, limit=0.3, every=0.05) as dog:
        time.sleep(1.0)
    with pytest.raises(UserError, match=r"the Dask scheduler tcp://127.0.0.1:8786 had no worker for 0.3 s; the "
                                        r"study was stopped"):
        dog.check()
    assert all(f.cancelled for f in futures)
    kept = [Future()]
    with run._Watchdog(Client([{}, {"w": 1}, {}, {"w": 1}, {"w": 1}]), kept, limit=0.3, every=0.05) as dog:
        time.sleep(0.6)
    dog.check()
    assert not kept[0].cancelled


@pytest.fixture
def inject_faults():
    """``inject_faults(spec_path, {"raise": [i], "kill": [i], "kill_once": [marker, i]})``: the sweeps that
    follow in the test run tests/sweep_faults.py in each worker process, which makes the runs of the listed
    samples of that spec raise, kill their worker at every attempt, or kill it once."""
    import dask
    import distributed  # noqa: F401 - its defaults in dask.config before the set below: were the set to insert
    # the key "distributed" (not imported yet in this test process), leaving it would remove the whole
    # "distributed" table with distributed's defaults, and every later LocalCluster here fails (KeyError 'comm')

    FAULTS = Path(__file__).with_name("sweep_faults.py")
    with contextlib.ExitStack() as stack:
        def inject(spec_path, faults):
            spec = load_spec(spec_path)
            scenarios = sample_scenarios(spec, relative_bases(spec, None))
            samples = {fingerprint(scn): i for i, (_, scn) in enumerate(scenarios)}
            assert len(samples) == spec.samples  # each sample's scenario tells it apart
            stack.enter_context(dask.config.set({"distributed.worker.preload": [str(FAULTS)],
                                                 FAULTS_KEY: json.dumps({"samples": samples, **faults})}))

        yield inject


def test_killed_worker_and_failing_sample(reference, tmp_path, project_fmus, inject_faults):
    """A worker process that dies mid-sweep costs a retry (nothing lost); a sample that raises twice is
    recorded with its error and the rest of its batch is kept."""
    _, ref = reference
    marker = tmp_path / "killed"
    p = write(tmp_path)
    inject_faults(p, {"raise": [1], "kill_once": [str(marker), 4]})
    res = sweep(p, workers=2, fmu_dir=project_fmus, build=False, batch_size=2)
    assert marker.exists()  # a worker process did die
    assert len(res.rows) == 12 and res.failed == 1 and res.folder is None
    for r, r0 in zip(res.rows, ref.rows):
        if r["sample"] == 1:
            assert r["status"].startswith("RuntimeError: injected fault in sample 1 (attempt 2)")
            assert r["max_abs_error_m"] is None
        else:
            assert r == r0


@pytest.mark.slow
def test_a_sample_that_always_kills_its_worker_is_recorded(reference, tmp_path, project_fmus, inject_faults):
    """Dask retries the batch once, then its samples one by one; the poison sample is recorded."""
    _, ref = reference
    p = write(tmp_path)
    inject_faults(p, {"kill": [2]})
    res = sweep(p, workers=2, fmu_dir=project_fmus, build=False, batch_size=2)
    assert len(res.rows) == 12 and res.failed == 1
    for r, r0 in zip(res.rows, ref.rows):
        if r["sample"] == 2:
            assert r["status"].startswith("worker lost: KilledWorker"), r["status"]
        else:
            assert r == r0


def test_failed_sample_exits_1_from_the_cli_path(tmp_path, project_fmus, inject_faults, capsys):
    p = write(tmp_path, SPEC.replace("samples = 6", "samples = 2"))
    inject_faults(p, {"raise": [0]})
    code = cli_main([str(p), "--out", str(tmp_path / "out"), "--workers", "1", "--no-plots", "--fmu-dir",
                     str(project_fmus)])
    out, err = capsys.readouterr()
    assert code == 1
    assert "1 of 2 samples failed" in err
    assert "p95" in out and "| controller | metric |" not in out
    rows = (tmp_path / "out/mc/samples.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and sum("injected fault" in r for r in rows) == 2


def test_bad_spec_exits_2_from_the_cli_path_and_writes_nothing(tmp_path, capsys):
    p = write(tmp_path, SPEC.replace("seed = 7", "seed = 1.5"))
    assert cli_main([str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{p}: seed: expected" in err
    assert not (tmp_path / "out").exists()


CTRL_C = """
import signal
import sys
from pathlib import Path
from pztsim.sweep import sweep

# a job started in the background by a non-interactive shell inherits SIGINT ignored: take the user's Ctrl-C back
signal.signal(signal.SIGINT, signal.default_int_handler)

class Bar:
    def update(self, n):
        pass
    def close(self):
        pass

def progress(desc, total):
    Path(sys.argv[3]).write_text("started")
    return Bar()

if __name__ == "__main__":
    sweep(sys.argv[1], out=sys.argv[2], workers=1, fmu_dir=sys.argv[4], build=False, progress=progress,
          batch_size=1)
"""


def test_ctrl_c_leaves_no_result_folder(tmp_path, project_fmus):
    p = write(tmp_path, SPEC.replace("samples = 6", "samples = 40"))
    (tmp_path / "ctrl_c.py").write_text(CTRL_C)
    started, out = tmp_path / "started", tmp_path / "out"
    proc = subprocess.Popen([sys.executable, str(tmp_path / "ctrl_c.py"), str(p), str(out), str(started),
                             str(project_fmus)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while not started.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        assert started.exists(), proc.stdout.read().decode()
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode != 0
    assert "KeyboardInterrupt" in proc.stdout.read().decode()
    assert not out.exists() or not list(out.iterdir())


def test_committed_study_is_valid():
    spec = load_spec(ROOT / "scenarios/sweeps/x_cubic_5mms_plants.toml")
    assert spec.samples == 200 and spec.scenario.name == "x_cubic_5mms"
    d = spec.draws(0)
    assert d["plant.Fc_pos"] == d["plant.Fs_pos"] and d["plant.Fc_neg"] == d["plant.Fs_neg"]
    sample_scenarios(spec, relative_bases(spec, None))  # every sample's scenario is valid


# --- the CLI ------------------------------------------------------------------------------------------------
def cli_main(argv) -> int:
    """`pztsim sweep ...` in-process."""
    from pztsim.cli import main

    return main(["sweep", *argv])


def test_bad_scheduler_address_is_a_user_error(tmp_path, project_fmus):
    with pytest.raises(UserError, match="scheduler nonsense://x: expected the address of a running Dask"):
        sweep(write(tmp_path), scheduler="nonsense://x", fmu_dir=project_fmus, build=False, out=tmp_path / "out")
    assert not (tmp_path / "out" / "mc").exists()


def test_the_throughput_benchmark_runs_the_same_samples(project_fmus):
    """`pztsim bench --sweep`'s measurement end to end on a few samples: the sequential runs, the sweep
    on a new cluster and the sweep on a kept cluster give the same metrics (figures are printed, not
    judged: they belong to the benchmark)."""
    from benchmarks.sweep_throughput import bench_sweep, format_sweep

    r = bench_sweep(project_fmus, n=3, workers=1, repeat=2)
    assert r["same_metrics"] is True and r["failed"] == 0 and len(r["turns"]) == 2 and r["workers"] == 1
    assert r["ratio_total"] == min(tr["ratio_total"] for tr in r["turns"])  # the lower median of two
    assert r["import_s"] > 0 and r["warm_s"] > 0 and r["bound_s"] > 0
    text = format_sweep(r)
    assert "median of 2 turns" in text and "cluster kept running across calls (client=)" in text
    assert "plain processes (no Dask)" in text
    with pytest.raises(ValueError, match="repeat: expected a whole number >= 1, got 0"):
        bench_sweep(project_fmus, n=3, repeat=0)
