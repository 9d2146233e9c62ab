"""The plant per step: what PZTStage costs per communication step, and against what (`pztsim bench`, first table).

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
The issue's target: the plant through fmpy at most 4x the empty FMU.  Quoted in docs/plant.md ("Cost").

    python -m benchmarks.plant_step [--steps N] [--fmu-dir DIR]
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from pztsim.fmu.build import ensure_built
from pztsim.errors import BuildError
from pztsim.fmi import FmuInstance, FmuModel

from ._args import parser, positive_int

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


def rhs_evaluations_per_step(command, steps: int) -> float:
    """Right-hand-side evaluations per communication step of the plain model on ``command`` (an untimed pass).
    Dormand-Prince: six per substep tried (stages 2-7; the 7th is the next substep's first, FSAL) and one per
    start of a segment (its first stage); exprb43 (the default integrator's stiff segments): its own count
    ``n_evaluations`` (two per substep tried, and one with the Jacobian per accepted substep and segment start);
    and those of the readable ``rhs`` (the direction at rest, a stop)."""
    from pztstage_model.model import PZTStageModel

    class Counting(PZTStageModel):
        evaluations = 0

        def _integrate(self, t_end):
            n0 = self.n_substeps
            PZTStageModel._integrate(self, t_end)
            self.evaluations += 1 + 6 * (self.n_substeps - n0)

        def rhs(self, t, x, v, z, direction):
            self.evaluations += 1
            return PZTStageModel.rhs(self, t, x, v, z, direction)

    m = Counting()
    y0 = m.x_meas()
    for k in range(steps):
        m.u = command(k, y0)
        m.t = k * STEP
        m.step(STEP)
        y0 = m.x_meas()
    return (m.evaluations + m.n_evaluations) / steps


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
                     "rhs_per_step": rhs_evaluations_per_step(make_command(), steps),
                     "final_x_true_difference_m": abs(y_fmu[1] - y_direct[1])}
                r["ratio_fmu_to_empty"] = r["fmu_us"] / r["empty_fmu_us"]
                result["runs"][name] = r
        finally:
            empty.cleanup()
            plant.cleanup()
    return result


def format_plant(r: dict, floor_us: float | None = None) -> str:
    """The table; with ``floor_us`` (the closed loop's floor, benchmarks/floor.py) each time also as a ratio to it."""
    def us(x):
        return f"{x:8.1f}us" + (f" {x / floor_us:5.2f}x" if floor_us else "")

    w = 16 if floor_us else 10
    lines = [f"plant PZTStage, {r['steps']} steps of {r['step_s'] * 1e3:g} ms per run, best of {r['repeats']}"
             f" (target: via fmpy <= {r['target_ratio']:g}x the empty FMU)"
             + (f"; x floor: per {floor_us:.1f} us, the floor of a closed-loop step" if floor_us else ""),
             f"  {'run':12s} {'via fmpy':>{w}s} {'direct':>{w}s} {'empty FMU':>{w}s} {'ratio':>7s} {'substeps':>9s}"
             f" {'RHS/step':>9s}"]
    for name, s in r["runs"].items():
        lines.append(f"  {name:12s} {us(s['fmu_us'])} {us(s['direct_us'])} {us(s['empty_fmu_us'])}"
                     f" {s['ratio_fmu_to_empty']:6.2f}x {s['substeps_per_step']:9.2f} {s['rhs_per_step']:9.1f}")
    worst = max(s["final_x_true_difference_m"] for s in r["runs"].values())
    lines.append(f"  |x_true(end) fmpy - direct| <= {worst:.3g} m (the same code both ways)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--steps", type=positive_int, default=4000, help="communication steps per measurement")
    a = ap.parse_args(argv)
    print(format_plant(bench_plant(a.fmu_dir, a.steps)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
