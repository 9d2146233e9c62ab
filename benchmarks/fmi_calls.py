"""Single FMI calls: what one getReal, setReal and doStep into PZTStage.fmu (pythonfmu) cost, in us.

``bench_fmi_calls`` calls each ``n`` times through the master's fast path (pztsim.fmi.FmuInstance:
get_port, set_port, step) and prints the mean per call: the floor under every closed-loop step, which
makes eight such calls.  Quoted in the README ("Performance", where the time goes).

    python -m benchmarks.fmi_calls [--calls N] [--fmu-dir DIR]
"""

from __future__ import annotations

import time
from pathlib import Path

from pztsim.fmu.build import ensure_built
from pztsim.fmi import FmuInstance, FmuModel

from ._args import parser, positive_int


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


def format_fmi_calls(r: dict, floor_us: float | None = None) -> str:
    """The table; with ``floor_us`` (benchmarks/floor.py) each call also as a fraction of the floor's step."""
    return "\n".join(["single FMI calls into PZTStage.fmu (pythonfmu), us per call"
                      + (f" (and as a ratio to the floor's {floor_us:.1f} us step):" if floor_us else ":")]
                     + [f"  {name:<20} {us:6.1f}" + (f"  {us / floor_us:5.2f}x" if floor_us else "")
                        for name, us in r.items()])


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--calls", type=positive_int, default=3000, help="calls per measurement")
    a = ap.parse_args(argv)
    print(format_fmi_calls(bench_fmi_calls(a.fmu_dir, a.calls)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
