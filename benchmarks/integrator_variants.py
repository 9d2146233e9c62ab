"""The plant integrator's cost against its accuracy: substeps per 2.5 ms and max |x - x_Radau| of variants.

``bench_integrator_variants(seconds)`` runs the accuracy test's stick-slip command (tests/test_plant_model.py:
the x preset, 0.95 sin(2 pi 0.25 t) + 0.1 sin(2 pi 1.7 t) V held for 10 ms, 2.5 ms communication steps) for
``seconds`` with the committed integrator and with variants of it, against that test's Radau reference
(its independent right-hand side, rtol 1e-10): Hairer's PI step-size control (beta 0.04) in the loop's
template (plant_src/pztstage_model/inline.py) instead of the I control, the tolerances rtol, atol_x
loosened 10, 100 and 1000 times, and the other integrators (``integrator`` = 1: exprb43, 2: exprb43 on the
segments where the bristle mode is stiff).  Quoted in docs/performance.md ("Issue 31").  Needs a source checkout
(the reference is the test's) and scipy.

    python -m benchmarks.integrator_variants [--seconds S] [--rounds N]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from pztsim.fmu.build import ROOT

from ._args import parser, positive_float, positive_int

H = 2.5e-3
PI_BETA = 0.04


def _pi_model():
    """PZTStageModel with the loop's step-size control replaced by Hairer's PI control (DOPRI5's beta)."""
    from pztstage_model import inline
    from pztstage_model import model as mm

    loop = inline.LOOP.replace(
        "    h = self.h_next if self.h_next > 0.0 else min(t_end - t, 1e-4)\n",
        "    h = self.h_next if self.h_next > 0.0 else min(t_end - t, 1e-4)\n    errold = self.errold\n")
    loop = loop.replace(
        "        h = hh * (min(_GROW_MAX, _SAFETY * err ** -0.2) if err > 1e-10 else _GROW_MAX)\n",
        "        e_ = max(err, 1e-10)\n"
        f"        h = hh * min(_GROW_MAX, _SAFETY * e_ ** -(0.2 - 0.75 * {PI_BETA}) * errold ** {PI_BETA})\n"
        "        errold = self.errold = max(e_, 1e-4)\n")
    if "errold = self.errold =" not in loop:
        raise RuntimeError("benchmarks.integrator_variants: the loop template changed; update the PI variant")
    namespace = dict(vars(mm), exp=math.exp, sin=math.sin, nan=math.nan)
    exec(compile(inline.expand(loop), "<PI variant>", "exec"), namespace)  # noqa: S102

    class PIStage(mm.PZTStageModel):
        errold = 1e-4
        _integrate = namespace["_integrate"]

    return PIStage


def bench_integrator_variants(seconds: float = 10.0, rounds: int = 1) -> dict:
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        from test_plant_model import H_CMD, radau_held, stick_slip_command
    finally:
        sys.path.remove(str(ROOT / "tests"))
    from pztstage_model.model import PZTStageModel
    from pztstage_model.presets import X_PRESET

    n = int(round(seconds / H_CMD))
    if n < 1:
        raise ValueError(f"bench_integrator_variants: expected seconds >= {H_CMD}, got {seconds}")
    commands = [stick_slip_command(k * H_CMD) for k in range(n)]
    reference = radau_held(dict(X_PRESET), commands, H_CMD)[:, 0]
    per = int(round(H_CMD / H))
    dopri = {"integrator": 0}
    variants = {"Dormand-Prince (integrator 0)": (PZTStageModel, dopri),
                f"PI step-size control (beta {PI_BETA:g})": (_pi_model(), dopri)}
    for f in (10, 100, 1000):
        variants[f"tolerances {f}x looser"] = (PZTStageModel, {"rtol": X_PRESET["rtol"] * f,
                                                               "atol_x": X_PRESET["atol_x"] * f, **dopri})
    variants["exprb43 (integrator 1)"] = (PZTStageModel, {"integrator": 1})
    variants["exprb43 where stiff (integrator 2)"] = (PZTStageModel, {"integrator": 2})
    rows = {name: {"cpu_us": []} for name in variants}
    for turn in range(rounds):  # the variants in turn, ``rounds`` times: a shared machine's load hits all alike
        for name, (cls, params) in variants.items():
            m = _counting(cls)(**params)
            xs = [m.x]
            begin = time.process_time()
            for u in commands:
                m.u = u
                for _ in range(per):
                    m.step(H)
                xs.append(m.x)
            rows[name]["cpu_us"].append((time.process_time() - begin) / (n * per) * 1e6)
            rows[name].update({"max_error_m": float(np.max(np.abs(np.array(xs) - reference))),
                               "substeps_per_step": m.n_substeps / (n * per),
                               "rhs_per_step": (m.dopri_evaluations + m.n_evaluations) / (n * per)})
    for row in rows.values():
        row["cpu_us_min"], row["cpu_us_median"] = min(row["cpu_us"]), float(np.median(row["cpu_us"]))
    return {"seconds": n * H_CMD, "rounds": rounds, "rows": rows}


def _counting(cls):
    """``cls`` counting the Dormand-Prince loop's evaluations (six per substep, one per segment start);
    exprb43 counts its own (``n_evaluations``; a right-hand side with its Jacobian counts as one)."""

    class Counting(cls):
        dopri_evaluations = 0

        def _integrate(self, t_end):
            n0 = self.n_substeps
            cls._integrate(self, t_end)
            self.dopri_evaluations += 1 + 6 * (self.n_substeps - n0)

    return Counting


def format_integrator_variants(r: dict) -> str:
    lines = [f"plant integrator variants, stick-slip {r['seconds']:g} s at {H * 1e3:g} ms steps, against Radau"
             f" (CPU us per step in one process, the variants in turn, {r['rounds']} rounds: min / median):",
             f"  {'variant':36s} {'max |x - x_Radau|':>18s} {'substeps/step':>14s} {'RHS/step':>9s} {'CPU us/step':>15s}"]
    for name, row in r["rows"].items():
        lines.append(f"  {name:36s} {row['max_error_m'] * 1e9:15.3f} nm {row['substeps_per_step']:14.2f}"
                     f" {row['rhs_per_step']:9.1f} {row['cpu_us_min']:7.1f} / {row['cpu_us_median']:5.1f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = parser(__doc__)  # --fmu-dir accepted like every benchmark's, not used: no FMU runs here
    ap.add_argument("--seconds", type=positive_float, default=10.0, metavar="S", help="simulated seconds")
    ap.add_argument("--rounds", type=positive_int, default=1, metavar="N",
                    help="time every variant N times in turn (min and median CPU)")
    args = ap.parse_args(argv)
    print(format_integrator_variants(bench_integrator_variants(args.seconds, args.rounds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
