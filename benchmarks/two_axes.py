"""Two axes against one: what a step of the X-Y table costs against a one-axis step, through the FMUs.

``bench_two_axes`` runs, side by side in one process, the circle of scenarios/xy_circle_1mm_0p5hz.toml
(PathGenerator + 2 controllers + 2 plants) and the 1 mm, 0.5 Hz sine of scenarios/x_sine_1mm_0p5hz.toml
(TrajectoryGenerator + controller + plant: the circle's x projection) with one controller, and prints the
cost per step of each (best of ``repeats`` stepping loops) and their ratio (target <= 2.2).  Quoted in the
README ("Performance").

    python -m benchmarks.two_axes [--label LABEL] [--repeats N] [--fmu-dir DIR]
"""

from __future__ import annotations

from pathlib import Path

from pztsim.fmu.build import ROOT

from ._args import parser, positive_int

XY_SCENARIO = ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml"
ONE_AXIS_SCENARIO = ROOT / "scenarios" / "x_sine_1mm_0p5hz.toml"


def bench_two_axes(fmu_dir: Path, label: str = "fat", repeats: int = 3) -> dict:
    """Cost of a two-axis step (PathGenerator + 2 controllers + 2 plants) against a one-axis step
    (TrajectoryGenerator + controller + plant), through the FMUs, side by side in one process: the
    circle of xy_circle_1mm_0p5hz against the 1 mm, 0.5 Hz sine of x_sine_1mm_0p5hz (the circle's x
    projection).  Best of ``repeats`` per stepping loop."""
    from pztsim.runner import run
    from pztsim.scenario import load_scenario

    one, two = load_scenario(ONE_AXIS_SCENARIO).only(label), load_scenario(XY_SCENARIO).only(label)
    per_one, per_two = [], []
    for _ in range(repeats):
        r1 = run(one, fmu_dir=fmu_dir).runs[label].metrics
        per_one.append(r1["wall_s"] / r1["steps"])
        r2 = run(two, fmu_dir=fmu_dir).runs[label].metrics
        per_two.append(r2["wall_s"] / r2["steps"])
    a, b = min(per_one), min(per_two)
    return {"controller": label, "one_axis_us": a * 1e6, "two_axes_us": b * 1e6, "ratio": b / a, "target": 2.2}


def format_two_axes(r: dict, floor_us: float | None = None) -> str:
    """The figures; with ``floor_us`` (benchmarks/floor.py) each step also as a ratio to the floor."""
    def fl(x):
        return f" ({x / floor_us:.2f}x floor)" if floor_us else ""

    return (f"two axes ({XY_SCENARIO.stem}) against one ({ONE_AXIS_SCENARIO.stem}), {r['controller']}, via fmpy:\n"
            f"  one-axis step {r['one_axis_us']:.1f} us{fl(r['one_axis_us'])}, two-axis step {r['two_axes_us']:.1f} us"
            f"{fl(r['two_axes_us'])}: ratio {r['ratio']:.2f} (target <= {r['target']:g})")


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--label", default="fat", help="the controller label of both scenarios (default: fat)")
    ap.add_argument("--repeats", type=positive_int, default=3, help="stepping loops per scenario (the best counts)")
    a = ap.parse_args(argv)
    print(format_two_axes(bench_two_axes(a.fmu_dir, a.label, a.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
