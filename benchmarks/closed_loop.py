"""The closed loop's real-time factor: one scenario through the master on its two back ends, side by side.

``bench_closed_loop`` runs one controller of a scenario (default: FAT on scenarios/x_cubic_5mms.toml)
twice in one process: the three FMUs via fmpy, and the same components as plain classes
(pztsim/plain.py).  Timed over the stepping loop only (the run's ``wall_s``); it prints both real-time
factors and their ratio, the FMI overhead.  Quoted in the README ("Performance").

    python -m benchmarks.closed_loop [--scenario FILE] [--label LABEL] [--fmu-dir DIR]
"""

from __future__ import annotations

from pathlib import Path

from pztsim.fmu.build import ROOT

from ._args import parser

DEFAULT_SCENARIO = ROOT / "scenarios" / "x_cubic_5mms.toml"


def bench_closed_loop(fmu_dir: Path, scenario: Path = DEFAULT_SCENARIO, label: str = "fat") -> dict:
    """The scenario's ``label`` run through the master twice, side by side: the three FMUs via fmpy, and
    the same components as plain classes (pztsim/plain.py).  Timed over the stepping loop only."""
    from pztsim.runner import run
    from pztsim.scenario import load_scenario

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


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="a one-axis scenario file")
    ap.add_argument("--label", default="fat", help="the [[controller]] label to run (default: fat)")
    a = ap.parse_args(argv)
    print(format_closed_loop(bench_closed_loop(a.fmu_dir, a.scenario, a.label)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
