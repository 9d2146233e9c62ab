"""One case, one law, one move: the samples around its peak error.

    python -m experiments.learning.diag --set tuning "t y 5mm/s one_pos" fat 2 [--fat NAME=VALUE ...] [--shared ...]
"""

import argparse
import copy

import numpy as np
import pztsim
from pztsim.scenario import scenario_from_document

from .cases import BASE, SETS
from .evaluate import law_entry, parse


def run(case, label, fat, shared):
    base = pztsim.load_scenario(BASE[case.axis])
    doc = copy.deepcopy(base.raw)
    doc["controller"] = [law_entry(label, fat, shared)]
    scn = scenario_from_document(doc, BASE[case.axis])
    scn = scn.with_overrides(plant=case.plant(base.plant), trajectory=case.trajectory())
    return pztsim.run(scn, backend="plain").runs[label]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", default="tuning")
    ap.add_argument("case")
    ap.add_argument("law")
    ap.add_argument("move", type=int)
    ap.add_argument("--fat", nargs="*", default=[])
    ap.add_argument("--shared", nargs="*", default=[])
    ap.add_argument("--every", type=int, default=4)
    ap.add_argument("--window", type=float, default=0.08)
    a = ap.parse_args(argv)
    case = next(c for c in SETS[a.set]() if c.name == a.case)
    r = run(case, a.law, parse(a.fat), parse(a.shared))
    d = r.data
    mv = r.metrics["moves"][a.move - 1]
    t = d["time"]
    cols = d.dtype.names
    print(cols)
    e = d["x_ref"] - d["x"]
    sel = (t >= mv["start_s"]) & (t < mv["end_s"])
    k = np.flatnonzero(sel)[np.argmax(np.abs(e[sel]))]
    print(f"move {a.move} [{mv['start_s']:.3f}, {mv['end_s']:.3f}) peak {e[k] * 1e6:+.2f} um at {t[k]:.4f} s")
    want = [c for c in cols if c in ("v_ref", "v", "u", "F_friction", "F_hat", "f_hat")]
    lo = max(mv["start_s"] - 0.02, t[k] - a.window)
    for j in np.flatnonzero((t >= lo) & (t <= t[k] + a.window))[::a.every]:
        print(f"{t[j]:8.4f} e {e[j] * 1e6:+7.2f}", " ".join(f"{c.split('.')[-1]} {d[c][j] * (1e3 if c.startswith('v') else 1):+.4f}" for c in want))


if __name__ == "__main__":
    main()
