"""`pztsim bench`: what the plant costs per communication step, and against what.

``bench_plant(fmu_dir, steps)`` steps three things the same way, at the paper's 400 Hz, on the same
command, in one process:

- ``PZTStage.fmu`` through fmpy (the master's fast path: fmi2SetReal u, F_ext; fmi2DoStep;
  fmi2GetReal x, x_true, v, F_friction, z: ``FmuInstance.set_port/step/get_port``);
- the plain model class ``PZTStageModel`` called directly (the same reads);
- an *empty* pythonfmu FMU with the same interface (u, F_ext in; x, x_true, v, F_friction, z out)
  whose do_step does nothing: the floor that any pythonfmu FMU stepped by fmpy pays.  It is written
  and built by the bench, in a temporary folder, with ``pythonfmu build --no-external-tool``.

Two commands (``RUNS``): ``closed_loop``, a PI position loop with Coulomb feed-forward closed in the
bench on the encoder reading, tracking the paper's 1 mm, 0.5 Hz sine (the project's typical run:
slow sliding with reversals); and ``stick_slip``, the open-loop command of the accuracy test
(0.95 sin(2 pi 0.25 t) + 0.1 sin(2 pi 1.7 t) V: sticks, breaks away, slips and reverses; the costly
case).  Each figure is the best of ``REPEATS`` fresh runs (the least disturbed by other load).
The issue's target: the plant through fmpy at most 4x the empty FMU.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from .build import ROOT, ensure_built
from .errors import BuildError
from .fmi import FmuInstance, FmuModel

STEP = 0.0025  # s, the paper's 400 Hz
REPEATS = 3
TARGET_RATIO = 4.0
INPUTS = ("u", "F_ext")
OUTPUTS = ("x", "x_true", "v", "F_friction", "z")

EMPTY_SLAVE = textwrap.dedent('''
    """Same interface as PZTStage, no physics: the cost floor of a pythonfmu FMU stepped by fmpy."""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class EmptyStage(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for name in ("u", "F_ext"):
                setattr(self, name, 0.0)
                self.register_variable(Real(name, causality=Fmi2Causality.input))
            for name in ("x", "x_true", "v", "F_friction", "z"):
                setattr(self, name, 0.0)
                self.register_variable(Real(name, causality=Fmi2Causality.output,
                                            variability=Fmi2Variability.continuous))

        def do_step(self, current_time, step_size):
            return True
''')


# -- the commands --------------------------------------------------------------------------------------
class PiTracking:
    """PI position loop with Coulomb feed-forward on the encoder reading, tracking 1 mm, 0.5 Hz.

    Gains for a loop crossover of about 100 rad/s on the x preset (0.07 m/s per V past the dead zone).
    """

    KP, KI, FF = 2.0e3, 4.0e4, 0.62  # V/m, V/(m s), V

    def __init__(self):
        self.integral = 0.0

    def __call__(self, k, x_meas):
        t = k * STEP
        w = 2.0 * math.pi * 0.5
        e = 1e-3 * math.sin(w * t) - x_meas
        self.integral += e * STEP
        return self.KP * e + self.KI * self.integral + math.copysign(self.FF, math.cos(w * t))


class StickSlip:
    """The accuracy test's open-loop command (tests/test_plant_model.py)."""

    def __call__(self, k, x_meas):
        t = k * STEP
        return 0.95 * math.sin(2.0 * math.pi * 0.25 * t) + 0.1 * math.sin(2.0 * math.pi * 1.7 * t)


RUNS = {"closed_loop": PiTracking, "stick_slip": StickSlip}


# -- the three ways to step ------------------------------------------------------------------------------
def _run_fmu(model: FmuModel, command, steps: int):
    """Step an FMU through the master's fast path; returns (seconds, last outputs)."""
    inst = FmuInstance(model, "bench")
    try:
        inst.instantiate(0.0)
        inst.exit_initialization()
        port_in, port_out = inst.real_port(list(INPUTS)), inst.real_port(list(OUTPUTS))
        y = inst.get_port(port_out)
        begin = time.perf_counter()
        for k in range(steps):
            inst.set_port(port_in, (command(k, y[0]), 0.0))
            inst.step(k * STEP, STEP)
            y = inst.get_port(port_out)
        return time.perf_counter() - begin, y
    finally:
        inst.close()


def _run_direct(command, steps: int):
    """Step the plain model class with the same reads; returns (seconds, last outputs, substeps)."""
    from pztstage_model.model import PZTStageModel

    m = PZTStageModel()
    m.reset(0.0)
    y = (m.x_meas(), m.x, m.v, m.friction_now(), m.z)
    begin = time.perf_counter()
    for k in range(steps):
        m.u = command(k, y[0])
        m.F_ext = 0.0
        m.t = k * STEP  # as the FMU facade does: the master's time, not a sum of steps
        m.step(STEP)
        y = (m.x_meas(), m.x, m.v, m.friction_now(), m.z)
    return time.perf_counter() - begin, y, m.n_substeps


def build_empty_fmu(out_dir: Path) -> Path:
    """Write the empty slave script into out_dir and build EmptyStage.fmu there (pythonfmu, subprocess)."""
    script = Path(out_dir) / "EmptyStage.py"
    script.write_text(EMPTY_SLAVE)
    cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out_dir), "--no-external-tool"]
    proc = subprocess.run(cmd, cwd=out_dir, capture_output=True, text=True)
    fmu = Path(out_dir) / "EmptyStage.fmu"
    if proc.returncode != 0 or not fmu.exists():
        raise BuildError(f"EmptyStage: pythonfmu build failed:\n{proc.stdout}{proc.stderr}".rstrip())
    return fmu


def bench_plant(fmu_dir: Path, steps: int) -> dict:
    """Cost per 2.5 ms step of the plant via fmpy, called directly, and of the empty FMU, per command."""
    if steps < 1:
        raise ValueError(f"bench: expected steps >= 1, got {steps}")
    plant = FmuModel(ensure_built(["PZTStage"], Path(fmu_dir))["PZTStage"])
    result = {"step_s": STEP, "steps": steps, "repeats": REPEATS, "target_ratio": TARGET_RATIO, "runs": {}}
    with tempfile.TemporaryDirectory(prefix="pztsim_bench_") as tmp:
        empty = FmuModel(build_empty_fmu(Path(tmp)))
        try:
            for name, make_command in RUNS.items():
                fmu_s, direct_s, empty_s = [], [], []
                for _ in range(REPEATS):
                    s, y_fmu = _run_fmu(plant, make_command(), steps)
                    fmu_s.append(s)
                    s, y_direct, substeps = _run_direct(make_command(), steps)
                    direct_s.append(s)
                    s, _ = _run_fmu(empty, make_command(), steps)
                    empty_s.append(s)
                per = 1e6 / steps
                r = {"fmu_us": min(fmu_s) * per, "direct_us": min(direct_s) * per, "empty_fmu_us": min(empty_s) * per,
                     "substeps_per_step": substeps / steps,
                     "final_x_true_difference_m": abs(y_fmu[1] - y_direct[1])}
                r["ratio_fmu_to_empty"] = r["fmu_us"] / r["empty_fmu_us"]
                result["runs"][name] = r
        finally:
            empty.cleanup()
            plant.cleanup()
    return result


def format_plant(r: dict) -> str:
    lines = [f"plant PZTStage, {r['steps']} steps of {r['step_s'] * 1e3:g} ms per run, best of {r['repeats']}"
             f" (target: via fmpy <= {r['target_ratio']:g}x the empty FMU)",
             f"  {'run':12s} {'via fmpy':>10s} {'direct':>10s} {'empty FMU':>10s} {'ratio':>7s} {'substeps':>9s}"]
    for name, s in r["runs"].items():
        lines.append(f"  {name:12s} {s['fmu_us']:8.1f}us {s['direct_us']:8.1f}us {s['empty_fmu_us']:8.1f}us"
                     f" {s['ratio_fmu_to_empty']:6.2f}x {s['substeps_per_step']:9.2f}")
    worst = max(s["final_x_true_difference_m"] for s in r["runs"].values())
    lines.append(f"  |x_true(end) fmpy - direct| <= {worst:.3g} m (the same code both ways)")
    return "\n".join(lines)


# -- the closed loop: the master with its two back ends ----------------------------------------------------
DEFAULT_SCENARIO = ROOT / "scenarios" / "x_cubic_5mms.toml"


def bench_closed_loop(fmu_dir: Path, scenario: Path = DEFAULT_SCENARIO, label: str = "fat") -> dict:
    """The scenario's ``label`` run through the master twice, side by side: the three FMUs via fmpy, and
    the same components as plain classes (pztsim/plain.py).  Timed over the stepping loop only."""
    from .runner import run
    from .scenario import load_scenario

    scn = load_scenario(scenario)
    one = scn.only(label)
    fmi = run(one, fmu_dir=fmu_dir).runs[label]
    plain = run(one, backend="plain").runs[label]
    sim_time = scn.n_steps * scn.step
    fmi_s, plain_s = fmi.metrics["wall_s"], plain.metrics["wall_s"]
    return {
        "scenario": scn.name,
        "controller": label,
        "steps": scn.n_steps,
        "simulated_s": sim_time,
        "fmi_wall_s": fmi_s,
        "direct_wall_s": plain_s,
        "rtf_fmi": sim_time / fmi_s,
        "rtf_direct": sim_time / plain_s,
        "fmi_overhead_ratio": fmi_s / plain_s,
        "final_x_difference_m": abs(fmi.data["x_true"][-1] - plain.data["x_true"][-1]),
    }


def format_closed_loop(r: dict) -> str:
    return "\n".join([
        f"closed loop {r['scenario']} / {r['controller']}: {r['steps']} steps, {r['simulated_s']:.2f} s simulated",
        f"  co-simulation (3 FMUs via fmpy): {r['fmi_wall_s']:.3f} s  real-time factor {r['rtf_fmi']:.1f}"
        f"  ({r['fmi_wall_s'] / r['steps'] * 1e6:.1f} us/step)",
        f"  plain classes, no FMI:           {r['direct_wall_s']:.3f} s  real-time factor {r['rtf_direct']:.1f}"
        f"  ({r['direct_wall_s'] / r['steps'] * 1e6:.1f} us/step)",
        f"  FMI overhead ratio (fmi / direct): {r['fmi_overhead_ratio']:.2f}",
        f"  |x_true(end) fmi - direct| = {r['final_x_difference_m']:.3g} m (same code both ways)"])


XY_SCENARIO = ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml"
ONE_AXIS_SCENARIO = ROOT / "scenarios" / "x_sine_1mm_0p5hz.toml"


def bench_two_axes(fmu_dir: Path, label: str = "fat", repeats: int = 3) -> dict:
    """Cost of a two-axis step (PathGenerator + 2 controllers + 2 plants) against a one-axis step
    (TrajectoryGenerator + controller + plant), through the FMUs, side by side in one process: the
    circle of xy_circle_1mm_0p5hz against the 1 mm, 0.5 Hz sine of x_sine_1mm_0p5hz (the circle's x
    projection).  Best of ``repeats`` per stepping loop."""
    from .runner import run
    from .scenario import load_scenario

    one, two = load_scenario(ONE_AXIS_SCENARIO).only(label), load_scenario(XY_SCENARIO).only(label)
    per_one, per_two = [], []
    for _ in range(repeats):
        r1 = run(one, fmu_dir=fmu_dir).runs[label].metrics
        per_one.append(r1["wall_s"] / r1["steps"])
        r2 = run(two, fmu_dir=fmu_dir).runs[label].metrics
        per_two.append(r2["wall_s"] / r2["steps"])
    a, b = min(per_one), min(per_two)
    return {"controller": label, "one_axis_us": a * 1e6, "two_axes_us": b * 1e6, "ratio": b / a, "target": 2.2}


def format_two_axes(r: dict) -> str:
    return (f"two axes ({XY_SCENARIO.stem}) against one ({ONE_AXIS_SCENARIO.stem}), {r['controller']}, via fmpy:\n"
            f"  one-axis step {r['one_axis_us']:.1f} us, two-axis step {r['two_axes_us']:.1f} us: ratio "
            f"{r['ratio']:.2f} (target <= {r['target']:g})")


def bench_fmi_calls(fmu_dir: Path, n: int = 3000) -> dict:
    """Cost of single FMI calls into the plant FMU through the master's fast path (us per call)."""
    paths = ensure_built(["PZTStage"], fmu_dir)
    inst = FmuInstance(FmuModel(paths["PZTStage"]), "plant")
    try:
        inst.instantiate(0.0, {})
        inst.exit_initialization()
        five = inst.real_port(["x", "x_true", "v", "F_friction", "z"])
        one = inst.real_port(["x"])
        u = inst.real_port(["u"])

        def per_call(f):
            begin = time.perf_counter()
            for k in range(n):
                f(k)
            return (time.perf_counter() - begin) / n * 1e6

        return {
            "getReal 1 output": per_call(lambda k: inst.get_port(one)),
            "getReal 5 outputs": per_call(lambda k: inst.get_port(five)),
            "setReal 1 input": per_call(lambda k: inst.set_port(u, (0.0,))),
            # the shortest step a strict FMU accepts, on its own time grid (doStep checks both)
            "doStep, step 1 ns": per_call(lambda k: inst.step(k * 1e-9, 1e-9)),
        }
    finally:
        inst.close()


def format_fmi_calls(r: dict) -> str:
    return "\n".join(["single FMI calls into PZTStage.fmu (pythonfmu), us per call:"]
                     + [f"  {name:<20} {us:6.1f}" for name, us in r.items()])


# --- pztsim bench --sweep (issue 13) ----------------------------------------------------------------------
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

    from .sweep import load_spec, relative_bases, sample_scenarios

    s = dataclasses.replace(load_spec(spec), samples=n)
    scenarios = [scn for _, scn in sample_scenarios(s, relative_bases(s, Path(fmu_dir)))]
    labels = [c.label for c in s.scenario.controllers]
    run_samples(scenarios[:1], labels, fmu_dir)
    return s, scenarios, labels


def run_samples(scenarios: list, labels: list, fmu_dir: Path) -> list:
    """The samples one after another through pztsim.run, one run per controller, as a sweep worker does:
    [{label: metrics}] in the order of ``scenarios``."""
    from .runner import run

    return [{lb: run(scn.only(lb), fmu_dir=fmu_dir, build=False).runs[lb].metrics for lb in labels}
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

    from .build import DEFAULT_OUT
    from .runner import prepare
    from .sweep import load_spec, start_client, sweep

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
