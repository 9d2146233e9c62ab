"""benchmarks/: each benchmark runs at tiny sizes and prints its headings (its figures are not judged: they
belong to the benchmark); each is runnable as ``python -m benchmarks.<name>`` from the repository root;
``pztsim bench`` dispatches to them from a source checkout and is a clear user error without one.
(The sweep throughput's end-to-end check is in tests/test_sweep.py.)"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py") if not p.stem.startswith("_"))

pytestmark = pytest.mark.fmu


def test_every_benchmark_is_listed():
    assert BENCHMARKS == ["closed_loop", "figures", "floor", "fmi_calls", "integrator_variants", "plant_step", "studies", "sweep_idle",
                          "sweep_profiler", "sweep_throughput", "two_axes", "vector_ceiling"]


@pytest.mark.parametrize("name", BENCHMARKS)
def test_runs_as_a_module_from_the_repository_root(name):
    """``python -m benchmarks.<name> --help`` from the root: the module's own parser, described by the first
    line of its docstring."""
    doc = ast.get_docstring(ast.parse((ROOT / "benchmarks" / f"{name}.py").read_text()))
    proc = subprocess.run([sys.executable, "-m", f"benchmarks.{name}", "--help"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: ") and " ".join(doc.splitlines()[0].split()[:4]) in " ".join(
        proc.stdout.split()), proc.stdout


def test_plant_step_against_an_empty_fmu(project_fmus):
    from benchmarks.plant_step import bench_plant

    r = bench_plant(project_fmus, steps=200)
    assert set(r["runs"]) == {"closed_loop", "stick_slip"}
    for run in r["runs"].values():
        # timings only > 0: which is faster is the benchmark's figure, not a test's (a loaded CI machine
        # once timed the FMU below the plain class, 30.5 against 40.4 us)
        assert run["fmu_us"] > 0 and run["direct_us"] > 0 and run["empty_fmu_us"] > 0
        assert run["ratio_fmu_to_empty"] == pytest.approx(run["fmu_us"] / run["empty_fmu_us"])
        assert run["final_x_true_difference_m"] == 0.0  # the FMU runs the same code as the plain class
        assert run["substeps_per_step"] >= 1.0
        assert run["rhs_per_step"] >= 6 * run["substeps_per_step"]  # six per substep, and the segments' first
    with pytest.raises(ValueError, match="expected steps >= 1, got 0"):
        bench_plant(project_fmus, steps=0)


@pytest.mark.parametrize("name,argv,headings", [
    ("plant_step", ["--steps", "20"], ["plant PZTStage, 20 steps", "via fmpy", "empty FMU", "closed_loop",
                                       "stick_slip", "RHS/step", "|x_true(end) fmpy - direct|"]),
    ("closed_loop", ["--repeats", "1"], ["closed loop x_cubic_5mms / fat", "floor (3 empty FMUs, same calls)",
                                         "co-simulation (3 FMUs via fmpy)", "x floor, target <= 3x",
                                         "plain classes, no FMI", "FMI overhead ratio"]),
    ("floor", ["--repeats", "1"], ["floor: 3 empty pythonfmu FMUs with the calls of x_cubic_5mms / fat"]),
    ("two_axes", ["--repeats", "1"], ["two axes (xy_circle_1mm_0p5hz) against one (x_sine_1mm_0p5hz), fat",
                                      "one-axis step", "two-axis step"]),
    ("fmi_calls", ["--calls", "10"], ["single FMI calls into PZTStage.fmu", "getReal 1 output", "getReal 5 outputs",
                                      "setReal 1 input", "doStep, step 1 ns"]),
    ("studies", ["--samples", "1", "--repeats", "1"], ["studies per core: 1 samples of x_cubic_5mms_plants.toml",
                                                       "back end fmu", "back end auto", "the same metrics on both: yes"]),
    ("vector_ceiling", ["--samples", "50"], ["scalar Python (a study today)", "numpy over     50 samples at once",
                                              "ceiling of a vectorized back end"]),
    ("integrator_variants", ["--seconds", "0.5"], ["plant integrator variants, stick-slip 0.5 s", "Dormand-Prince (integrator 0)",
                                                   "PI step-size control (beta 0.04)", "tolerances 1000x looser",
                                                   "exprb43 (integrator 1)", "exprb43 where stiff (integrator 2)"]),
], ids=["plant_step", "closed_loop", "floor", "two_axes", "fmi_calls", "studies", "vector_ceiling",
        "integrator_variants"])
def test_a_benchmark_prints_its_headings(name, argv, headings, project_fmus, capsys):
    import importlib

    module = importlib.import_module(f"benchmarks.{name}")
    assert module.main([*argv, "--fmu-dir", str(project_fmus)]) == 0
    out = capsys.readouterr().out
    for heading in headings:
        assert heading in out, out


def test_sweep_profiler_prints_its_headings(project_fmus, capsys):
    from benchmarks import sweep_profiler

    argv = ["--samples", "2", "--pairs", "1", "--workers", "1", "--fmu-dir", str(project_fmus)]
    assert sweep_profiler.main(argv) == 0
    out = capsys.readouterr().out
    for heading in ("one after another in one process", "profiler on : whole call", "profiler off: whole call",
                    "CPU per sample in the workers", "median whole-call ratio: profiler on"):
        assert heading in out, out


def test_sweep_idle_prints_its_headings(capsys):
    from benchmarks import sweep_idle

    assert sweep_idle.main(["--rounds", "1", "--seconds", "0.5", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    for heading in ("monitor intervals of pztsim.sweep: distributed.admin.tick.interval = 1s",
                    "Dask's monitor intervals   client process", "pztsim.sweep's             client process",
                    "median, all processes together, pztsim.sweep's"):
        assert heading in out, out


def test_sweep_idle_reads_cpu_times_of_a_process():
    from benchmarks.sweep_idle import own_cpu, process_cpu

    spent = own_cpu()
    assert spent > 0 and process_cpu(os.getpid()) == pytest.approx(spent, abs=0.05)


def test_the_floor_runs_the_loops_calls_on_empty_fmus(project_fmus):
    """The floor's system is the closed loop's (same components, connections, columns), its FMUs have the real
    FMUs' inputs and outputs and nothing behind them, and ``pztsim bench`` prints figures as ratios to it."""
    from benchmarks.floor import Floor

    from pztsim.fmi import load_fmu
    from pztsim.runner import prepare
    from pztsim.scenario import load_scenario

    scn = load_scenario(ROOT / "scenarios" / "x_cubic_5mms.toml").only("fat")
    real = prepare([scn], project_fmus)[0].system("fat")
    floor = Floor(project_fmus, scn, "fat", steps=20)
    try:
        assert [c.name for c in floor.system.components] == [c.name for c in real.components]
        assert floor.system.connections == real.connections and floor.system.columns == real.columns
        for c in real.components:
            empty = load_fmu(floor.paths[floor.classes[c.name]])
            actual = load_fmu(project_fmus / f"{c.fmu}.fmu")
            for causality in ("input", "output"):
                assert empty.names(causality) == actual.names(causality)
        assert floor.run() > 0
    finally:
        floor.close()


def test_pztsim_bench_prints_ratios_to_the_floor(project_fmus, monkeypatch, capsys):
    """`pztsim bench` measures the floor with the closed loop and hands it to every other table."""
    from benchmarks import closed_loop, fmi_calls, plant_step, two_axes

    from pztsim.cli import main

    loop = {"scenario": "s", "controller": "c", "steps": 10, "simulated_s": 1.0, "repeats": 1, "floor_us": 20.0,
            "fmi_wall_s": 6e-4, "rtf_fmi": 1.0, "fmi_to_floor": 3.0, "target_floor_ratio": 3.0,
            "direct_wall_s": 4e-4, "rtf_direct": 1.0, "plain_to_floor": 2.0, "fmi_overhead_ratio": 1.5,
            "final_x_difference_m": 0.0}
    monkeypatch.setattr(closed_loop, "bench_closed_loop", lambda fmu_dir: loop)
    monkeypatch.setattr(plant_step, "bench_plant", lambda fmu_dir, steps: {
        "steps": steps, "step_s": 0.0025, "repeats": 1, "target_ratio": 4.0, "runs": {"stick_slip": {
            "fmu_us": 50.0, "direct_us": 30.0, "empty_fmu_us": 10.0, "ratio_fmu_to_empty": 5.0,
            "substeps_per_step": 2.0, "rhs_per_step": 13.0, "final_x_true_difference_m": 0.0}}})
    monkeypatch.setattr(two_axes, "bench_two_axes", lambda fmu_dir: {"controller": "c", "one_axis_us": 40.0,
                                                                     "two_axes_us": 80.0, "ratio": 2.0, "target": 2.2})
    monkeypatch.setattr(fmi_calls, "bench_fmi_calls", lambda fmu_dir: {"doStep, step 1 ns": 5.0})
    assert main(["bench", "--steps", "10", "--fmu-dir", str(project_fmus)]) == 0
    out = capsys.readouterr().out
    for figure in ("20.0 us/step = 1x", "= 3.00x floor", "= 2.00x floor", "50.0us  2.50x", "10.0us  0.50x",
                   "40.0 us (2.00x floor)", "80.0 us (4.00x floor)", "5.0   0.25x"):
        assert figure in out, out


def test_pztsim_bench_dispatches_the_sweep_throughput(project_fmus, monkeypatch, capsys):
    """`pztsim bench --sweep --repeat N` is benchmarks.sweep_throughput with N turns (the run itself: see
    tests/test_sweep.py)."""
    from benchmarks import sweep_throughput

    from pztsim.cli import main

    calls = []
    monkeypatch.setattr(sweep_throughput, "bench_sweep", lambda fmu_dir, repeat: calls.append((fmu_dir, repeat)) or {})
    monkeypatch.setattr(sweep_throughput, "format_sweep", lambda r: "sweep throughput: (stub)")
    assert main(["bench", "--sweep", "--repeat", "3", "--fmu-dir", str(project_fmus)]) == 0
    assert calls == [(project_fmus, 3)] and "sweep throughput: (stub)" in capsys.readouterr().out


def test_pztsim_bench_needs_a_source_checkout(tmp_path, monkeypatch, capsys):
    """An installed pztsim has no benchmarks/ next to it: one line, exit 2."""
    import pztsim.cli

    monkeypatch.setattr(sys.modules["pztsim.fmu.build"], "ROOT", tmp_path)
    assert pztsim.cli.main(["bench"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pztsim bench: error: needs a source checkout of pztsim") and err.count("\n") == 1, err


def test_the_figures_benchmark_times_both_runs_alternately(project_fmus, monkeypatch, capsys):
    """benchmarks.figures: a warm-up of each, then turns of (with figures, --no-plots), the best of each; the
    processes themselves are stubbed here (each is a whole pztsim run)."""
    from benchmarks import figures

    calls = []
    monkeypatch.setattr(figures, "_run_once", lambda scn, d, plots, workers=None: calls.append((plots, workers)) or
                        (2.0 if not plots else 3.0 if workers is None else 5.0))
    assert figures.main(["--repeats", "2", "--fmu-dir", str(project_fmus)]) == 0
    assert calls == [(True, None), (False, None)] + [(True, None), (True, 2), (False, None)] * 2
    out = capsys.readouterr().out
    for text in ("figures: pztsim run x_cubic_5mms.toml", "with figures         3.00 s", "--no-plots           2.00 s",
                 "ratio                1.50x   (target <= 1.5x: met)",
                 "medians              3.00 s / 2.00 s; median turn's ratio 1.50x",
                 "figures drawn by 2 workers (--figure-workers 2): 5.00 s, 2.50x; median 5.00 s, median turn's ratio 2.50x"):
        assert text in out, out
