"""The FAT with tuned feedback and the move table: the summary of evaluate runs, and the table's bound per gain set.

    python -m experiments.learning.tuned_table summary FILE.json [FILE.json ...]
    python -m experiments.learning.tuned_table bound [--k0 N/m] [--k1 N s/m] [--ki N/(m s)]
    python -m experiments.learning.tuned_table moves --set heldout "CASE NAME PREFIX" [--fat NAME=VALUE ...]

``summary`` merges the ``--out`` files of ``python -m experiments.learning.evaluate`` (for example the x cases run
with x's gains and the y cases with y's, each with ``--only``) and counts issue #28's targets over the mismatch
cases: repeats (the max over moves 3+) <= 0.75 x pid-tuned (count, median), repeats <= 0.5 x fat-frozen (count,
median), first move back <= 1.1 x fat-frozen (count, worst), and the FAT's own rest error (last 0.25 s) above
0.3 um over all cases, nominal included.  ``bound`` is experiments/move_table_bound.py's cutoff bound (the highest
f_q with max |Q (1 - gamma T)| < 1) with the law's feedback C = k0 + k1 s/(1 + s/(2 pi f_vd)) + ki/s.
``moves``: one case, the FAT and its frozen twin, per move (the samples with the reference moving): the f_hat
output (it includes the move table) at the first sample and its mean, the command u [V] at the first sample, and the
peak |e| with its time since the move began.
Quoted in experiments/learning/tuned_table.md.
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np

from experiments.move_table_bound import F_VD, LOOPS, W, H, q_gain

from .cases import SETS
from .diag import run as run_case
from .evaluate import parse


def complementary(M, c, k0, k1, ki):
    s = 1j * W
    zoh = (1 - np.exp(-s * H)) / (s * H)
    P = zoh / (M * s ** 2 + c * s)
    C = k0 + k1 * s / (1 + s / (2 * np.pi * F_VD)) + ki / s
    return C * P / (1 + C * P)


def bound(T, gamma, lead=0):
    """The highest f_q (0.5 Hz grid) with max |Q (1 - gamma T e^(j w lead h))| < 1 (0 if none)."""
    A = np.abs(1 - gamma * T * np.exp(1j * W * H * lead))
    ok = [f for f in np.arange(0.5, 100.0, 0.5) if np.max(q_gain(f) * A) < 1.0]
    return max(ok, default=0.0)


def summarize(files):
    res, set_ = {}, None
    for name in files:
        with open(name) as fh:
            doc = json.load(fh)
        set_ = doc["set"]
        res.update(doc["results"])
    family = {c.name: c.family for c in SETS[set_]()}
    rp, rf, bk, rest, n = [], [], [], [], 0
    for case, x in res.items():
        if any("error" in v for v in x.values()):
            raise ValueError(f"{case}: a run failed: {x}")
        f = x["fat"]
        rest.append(f["rest"])
        if family[case] == "nominal":
            continue
        n += 1
        rp.append(f["rep"] / x["pid-tuned"]["rep"])
        rf.append(f["rep"] / x["fat-frozen"]["rep"])
        bk.append(f["back"] / x["fat-frozen"]["back"])
    return {"set": set_, "n": n, "cases": len(res),
            "rep_pid": (sum(v <= 0.75 for v in rp), statistics.median(rp)),
            "rep_frozen": (sum(v <= 0.5 for v in rf), statistics.median(rf)),
            "back": (sum(v <= 1.1 for v in bk), max(bk), sum(v > 1.3 for v in bk)),
            "rest": (sum(v > 0.3 for v in rest), max(rest))}


def per_move(case, fat):
    """[(label, move, f_hat first N, f_hat mean N, u first, peak |e| um, its time s, move duration s)]."""
    out, ax = [], case.axis
    for label in ("fat", "fat-frozen"):
        r = run_case(case, label, fat, {})
        d = r.to_pandas()
        t = d.time.values
        for i, m in enumerate(r.metrics["moves"]):
            sel = (t >= m["start_s"]) & (t <= m["end_s"]) & (np.abs(d[ax + "_v_ref"].values) > 1e-9)
            fh, u, e, ts = (d[ax + "_f_hat"].values[sel], d[ax + "_u"].values[sel],
                            np.abs(d[ax + "_e"].values[sel]) / 1e-6, t[sel])
            j = int(np.argmax(e))
            out.append((label, i + 1, fh[0], fh.mean(), u[0], e[j], ts[j] - ts[0], ts[-1] - ts[0]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.learning.tuned_table",
                                 description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("summary")
    s.add_argument("files", nargs="+")
    b = sub.add_parser("bound")
    b.add_argument("--k0", type=float, default=8000.0)
    b.add_argument("--k1", type=float, default=4.0)
    b.add_argument("--ki", type=float, default=0.0)
    mv = sub.add_parser("moves")
    mv.add_argument("--set", default="heldout", choices=tuple(SETS))
    mv.add_argument("case", help="a prefix of the case name")
    mv.add_argument("--fat", nargs="*", default=[])
    a = ap.parse_args(argv)
    if a.cmd == "moves":
        case = next((c for c in SETS[a.set]() if c.name.startswith(a.case)), None)
        if case is None:
            ap.error(f"--set {a.set}: no case name starts with {a.case!r}")
        for lab, i, f0, fm, u0, e, te, dur in per_move(case, parse(a.fat)):
            print(f"{lab:10s} move {i}: f_hat first {f0:7.3f} mean {fm:7.3f} N, u first {u0:7.3f} V, "
                  f"max |e| {e:5.2f} um at {te:.3f} of {dur:.3f} s")
        return 0
    if a.cmd == "summary":
        r = summarize(a.files)
        n = r["n"]
        print(f"{r['set']}: {n} mismatch cases ({r['cases']} with nominal)")
        print(f"repeats <= 0.75 x pid-tuned {r['rep_pid'][0]}/{n} (median {r['rep_pid'][1]:.2f})")
        print(f"repeats <= 0.5 x fat-frozen {r['rep_frozen'][0]}/{n} (median {r['rep_frozen'][1]:.2f})")
        print(f"back <= 1.1 x fat-frozen {r['back'][0]}/{n} (worst {r['back'][1]:.2f}, above 1.3: {r['back'][2]})")
        print(f"rest > 0.3 um {r['rest'][0]}/{r['cases']} (max {r['rest'][1]:.2f} um)")
        return 0
    print(f"k0 {a.k0:g} k1 {a.k1:g} ki {a.ki:g}: f_q bound [Hz] at lead 0, gamma 0.25 / 0.5 / 1; max |T|")
    for name, M, c in LOOPS:
        T = complementary(M, c, a.k0, a.k1, a.ki)
        cells = " / ".join(f"{bound(T, g):g}" for g in (0.25, 0.5, 1.0))
        print(f"{name:12s} {cells}   max |T| {np.max(np.abs(T)):.2f} at {W[np.argmax(np.abs(T))] / 2 / np.pi:.1f} Hz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
