"""How often each controller ends away from rest over the committed plant spread, per stick_gain.

    python -m experiments.stuck_step_plants                    # first 100 plants, stick_gain 0, 0.25, 0.5
    python -m experiments.stuck_step_plants --samples 200 --gains 0 0.5

Draws the plants of scenarios/sweeps/x_cubic_5mms_plants.toml (the same seed and draws as `pztsim sweep`),
runs each controller of the x cubic 5 mm/s scenario on the master's plain back end with eq (8)'s
``stick_gain`` overridden, and prints, per controller and gain, in how many plants the final 0.25 s are
more than 1 um from the target and the 95th percentile of that steady-state error (docs/controllers.md,
"The stuck step of eq (8)": the gain both laws share).  Quoted in docs/controllers.md there.
``--jobs 1`` runs in this process, more in a multiprocessing pool.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np

import pztsim
from pztsim.sweep import load_spec, relative_bases, sample_scenarios

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "scenarios" / "sweeps" / "x_cubic_5mms_plants.toml"


def _steady(args):
    scn, label, gain = args
    run = pztsim.run(scn.only(label).with_overrides(controllers={label: {"stick_gain": gain}}), backend="plain")
    return run.runs[label].metrics["steady_state_error_m"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--gains", type=float, nargs="+", default=[0.0, 0.25, 0.5])
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    spec = load_spec(SPEC)
    spec = dataclasses.replace(spec, samples=a.samples)
    scenarios = [scn for _, scn in sample_scenarios(spec, relative_bases(spec, None))]
    labels = [c.label for c in spec.scenario.controllers]
    print(f"{a.samples} plants of {SPEC.name}: plants ending more than 1 um from rest, p95 of the steady-state error")
    with Pool(a.jobs) if a.jobs > 1 else contextlib.nullcontext() as pool:
        for label in labels:
            for gain in a.gains:
                work = [(s, label, gain) for s in scenarios]
                ss = np.array(pool.map(_steady, work) if pool else list(map(_steady, work))) * 1e6
                print(f"  {label:12s} stick_gain {gain:<5g} {int((ss > 1.0).sum()):4d} of {len(ss)}   "
                      f"p95 {np.percentile(ss, 95):.2f} um")
    return 0


if __name__ == "__main__":
    sys.exit(main())
