"""The closed loop's real-time factor: one scenario through the master on its two back ends, side by side.

``bench_closed_loop`` runs one controller of a scenario (default: FAT on scenarios/x_cubic_5mms.toml)
three ways in one process, in turn, ``repeats`` times (the best of each counts): the three FMUs via fmpy,
the same components as plain classes (pztsim/plain.py), and the floor: the same loop on three empty
pythonfmu FMUs (benchmarks/floor.py).  Timed over the stepping loop only (the run's ``wall_s``); it prints
both real-time factors, the FMI overhead (fmpy / plain) and each figure as a ratio to the floor (target:
the FMI closed loop <= 3x).  Quoted in docs/performance.md.

    python -m benchmarks.closed_loop [--scenario FILE] [--label LABEL] [--repeats N] [--fmu-dir DIR]
"""

from __future__ import annotations

from pathlib import Path

from pztsim.fmu.build import ROOT

from ._args import parser, positive_int
from .floor import Floor

DEFAULT_SCENARIO = ROOT / "scenarios" / "x_cubic_5mms.toml"


TARGET_FLOOR_RATIO = 3.0


def bench_closed_loop(fmu_dir: Path, scenario: Path = DEFAULT_SCENARIO, label: str = "fat", repeats: int = 3) -> dict:
    """The scenario's ``label`` run through the master three ways, in turn, ``repeats`` times: the three
    FMUs via fmpy, the same components as plain classes (pztsim/plain.py) and the same loop on empty FMUs
    (the floor).  Timed over the stepping loop only; the best run of each counts."""
    from pztsim.runner import run
    from pztsim.scenario import load_scenario

    scn = load_scenario(scenario)
    one = scn.only(label)
    floor = Floor(fmu_dir, one, label)
    fmi_s, plain_s, floor_s = [], [], []
    try:
        for _ in range(repeats):
            fmi = run(one, fmu_dir=fmu_dir).runs[label]
            plain = run(one, backend="plain").runs[label]
            fmi_s.append(fmi.metrics["wall_s"])
            plain_s.append(plain.metrics["wall_s"])
            floor_s.append(floor.run() * scn.n_steps)
    finally:
        floor.close()
    sim_time = scn.n_steps * scn.step
    fmi_s, plain_s, floor_s = min(fmi_s), min(plain_s), min(floor_s)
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
        "repeats": repeats,
        "floor_us": floor_s / scn.n_steps * 1e6,
        "fmi_to_floor": fmi_s / floor_s,
        "plain_to_floor": plain_s / floor_s,
        "target_floor_ratio": TARGET_FLOOR_RATIO,
        "final_x_difference_m": abs(fmi.data["x_true"][-1] - plain.data["x_true"][-1]),
    }


def format_closed_loop(r: dict) -> str:
    return "\n".join([
        f"closed loop {r['scenario']} / {r['controller']}: {r['steps']} steps, {r['simulated_s']:.2f} s simulated,"
        f" best of {r['repeats']}",
        f"  floor (3 empty FMUs, same calls): {r['floor_us']:.1f} us/step = 1x",
        f"  co-simulation (3 FMUs via fmpy): {r['fmi_wall_s']:.3f} s  real-time factor {r['rtf_fmi']:.1f}"
        f"  ({r['fmi_wall_s'] / r['steps'] * 1e6:.1f} us/step = {r['fmi_to_floor']:.2f}x floor,"
        f" target <= {r['target_floor_ratio']:g}x)",
        f"  plain classes, no FMI:           {r['direct_wall_s']:.3f} s  real-time factor {r['rtf_direct']:.1f}"
        f"  ({r['direct_wall_s'] / r['steps'] * 1e6:.1f} us/step = {r['plain_to_floor']:.2f}x floor)",
        f"  FMI overhead ratio (fmi / direct): {r['fmi_overhead_ratio']:.2f}",
        f"  |x_true(end) fmi - direct| = {r['final_x_difference_m']:.3g} m (same code both ways)"])


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="a one-axis scenario file")
    ap.add_argument("--label", default="fat", help="the [[controller]] label to run (default: fat)")
    ap.add_argument("--repeats", type=positive_int, default=3, help="runs of each kind, in turn (the best counts)")
    a = ap.parse_args(argv)
    print(format_closed_loop(bench_closed_loop(a.fmu_dir, a.scenario, a.label, a.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
