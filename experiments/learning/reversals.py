"""Eq (8) at reversals without a rest (docs/controllers.md 3.8): stuck_velocity = 2 against its ablation 1.

    python -m experiments.learning.reversals [--only SUBSTRING] [--table1]

Runs every case of scenarios/suites/reversals.toml (the committed sine and circle files with the plant's friction
scaled 0.9-1.15; the suite's friction factor applied as `pztsim score` applies it) on the plain back end, once
with the shared parts' default and once with `stuck_velocity = 1` on the four rows, and prints per case and law
max |e| (the circle: the max contour error) in um, ablation -> default.  Quoted in docs/controllers.md 3.8, which
was measured with Table 1's feedback on the FAT rows (`--table1`: the rows before docs/controllers.md 4.13).
"""

import argparse
import sys

import pztsim
from pztctl.fat import FAT_PARAMS
from pztsim.score.suite import case_scenarios, load_suite

from .diag import ROOT

SUITE = ROOT / "scenarios" / "suites" / "reversals.toml"
UM = 1e-6


def ablation(scn, labels):
    """The scenario with stuck_velocity = 1 on the rows ``labels`` (per axis on a two-axis file)."""
    rows = {label: {"stuck_velocity": 1} for label in labels}
    if scn.two_axes:
        return scn.with_overrides(axes={axis: {"controllers": rows} for axis in scn.axes})
    return scn.with_overrides(controllers=rows)


# the FAT rows' feedback before docs/controllers.md 4.13: the law's defaults, Table 1's gains (the X-Y files' y had its
# own mass and Q11 scaled by x's mass over y's)
TABLE1 = {k: FAT_PARAMS[k].default for k in ("k0", "k1", "Q11", "m", "f_vd")}
TABLE1_XY_Y = {**TABLE1, "m": 0.40, "Q11": 534375.0}  # 1.5e6 x 0.1425 / 0.40, as the files wrote it


def table1(scn, labels=("fat", "fat-frozen")):
    """The scenario with Table 1's feedback on the FAT rows ``labels``."""
    if scn.two_axes:
        return scn.with_overrides(axes={axis: {"controllers": {lb: TABLE1_XY_Y if axis == "y" else TABLE1
                                                               for lb in labels}} for axis in scn.axes})
    return scn.with_overrides(controllers={lb: TABLE1 for lb in labels})


def metric(result, label, two_axes):
    m = result.runs[label].metrics
    return m["max_contour_error_m" if two_axes else "max_abs_error_m"] / UM


def measure(only="", with_table1=False):
    """{case: {label: (ablation, default)}} in um."""
    suite = load_suite(SUITE)
    out = {}
    for case, scn in case_scenarios(suite):
        if only not in case.name:
            continue
        if with_table1:
            scn = table1(scn, [lb for lb in suite.controllers if lb.startswith("fat")])
        new = pztsim.run(scn, backend="plain")
        old = pztsim.run(ablation(scn, suite.controllers), backend="plain")
        out[case.name] = {lb: (metric(old, lb, scn.two_axes), metric(new, lb, scn.two_axes)) for lb in suite.controllers}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.learning.reversals",
                                 description="Eq (8) at reversals without a rest: stuck_velocity = 2 against 1.")
    ap.add_argument("--only", default="", help="a substring of the case names")
    ap.add_argument("--table1", action="store_true", help="Table 1's feedback on the FAT rows (docs/controllers.md 3.8)")
    a = ap.parse_args(argv)
    res = measure(a.only, a.table1)
    for name, rows in res.items():
        print(f"{name:24s} " + " | ".join(f"{lb} {a:6.2f} -> {b:6.2f}" for lb, (a, b) in rows.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
