"""The FAT variant KEY=VALUE ... against the default FAT, their frozen twins (Qf_inv = 0) and pid-tuned on the
committed nominal runs, plain back end: max |e| of the run and of each move, and the rest error, in um.

    python -m experiments.fat_nominal ki=4.795e5 k0=17480 k1=43.6

Each file keeps its plant, reference and pid-tuned row; the rows are replaced.  Quoted in docs/controllers.md
("The integral action", the nominal columns).
"""

from __future__ import annotations

import argparse
import copy

import pztsim
from pztsim.scenario import scenario_from_document

from experiments.honest_comparisons.cases import parse_overrides

from pztctl.movelearn import MOVE_NAMES

from .learning.cases import ROOT

CASES = ("x_cubic_5mms", "x_cubic_2mms", "x_sine_1mm_0p5hz", "y_cubic_5mms")
UM = 1e-6


def rows(variant: dict, pid: dict) -> list:
    fat = {"fmu": "FATController"}
    return [pid, {**fat, "label": "fat"}, {**fat, "label": "fat-frozen", "parameters": {"Qf_inv": 0.0}},
            {**fat, "label": "variant", "parameters": dict(variant)},
            {**fat, "label": "variant-frozen", "parameters": {**frozen(variant)}}]


def frozen(variant: dict) -> dict:
    """The frozen twin: no learning, neither the update law, the integral's handover (integral_to_memory) nor the
    move table (move_*)."""
    return {k: v for k, v in {**variant, "Qf_inv": 0.0}.items() if k not in ("integral_to_memory", *MOVE_NAMES)}


def measure(variant: dict) -> dict:
    """{case: {label: {"max": um, "moves": [um], "rest": um}}}."""
    out = {}
    for name in CASES:
        path = ROOT / "scenarios" / f"{name}.toml"
        base = pztsim.load_scenario(path)
        doc = copy.deepcopy(base.raw)
        doc["controller"] = rows(variant, next(c for c in doc["controller"] if c["label"] == "pid-tuned"))
        res = pztsim.run(scenario_from_document(doc, path), backend="plain")
        out[name] = {lab: {"max": r.metrics["max_abs_error_m"] / UM,
                           "moves": [m["max_abs_error_m"] / UM for m in r.metrics["moves"]],
                           "rest": r.metrics["steady_state_error_m"] / UM} for lab, r in res.runs.items()}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.fat_nominal", description=__doc__.splitlines()[0])
    ap.add_argument("params", nargs="*", metavar="KEY=VALUE", help="the variant's FAT parameters (SI)")
    res = measure(parse_overrides(ap.parse_args(argv).params))
    for name, runs in res.items():
        for lab, r in runs.items():
            print(f"{name:18s} {lab:15s} max {r['max']:6.2f} moves " + " ".join(f"{v:5.2f}" for v in r["moves"])
                  + f"  rest {r['rest']:5.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
