"""Score FAT variants against their frozen twins and the fair PID on the alternating 8-move cases (cases.py).

    python -m experiments.learning.evaluate --set tuning --jobs 2 [--fat NAME=VALUE ...] [--shared NAME=VALUE ...]
        [--laws fat,fat-frozen,pid-karnopp[,pid-tuned]] [--out FILE.json]

``--fat`` goes to the FAT and its frozen twin (which also gets Qf_inv = 0), ``--shared`` to every law (the shared
parts).  Per case and law: move 1, the first move back (move 2), the repeats (the max over moves 3+), the whole
run's max and the rest error (the last 0.25 s), in um.  The tables: per family the ratios fat/fat-frozen of the
first move back and of the repeats (median, worst, and the counts against issue #28's targets: back <= 1.1x,
repeats <= 0.5x), repeats fat/pid-tuned (the base file's row, when among --laws; else fat/pid-karnopp), and the nominal runs' fat - fat-frozen.  Each run is
``pztsim.run(scenario, backend="plain")``.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import sys
from multiprocessing import Pool

import pztsim
from pztsim.scenario import scenario_from_document

from experiments.honest_comparisons.cases import parse_overrides as parse

from pztctl.movelearn import MOVE_NAMES

from .cases import BASE, SETS

UM = 1e-6
PID = "pid-tuned"  # the baseline of the rep/pid column when it is among --laws (else pid-karnopp)


def law_entry(label, fat, shared, rows=()):
    if label == "pid-karnopp":
        return {"label": label, "fmu": "PIDController", "parameters": {"friction_model": 2, **shared}}
    if label == "pid-tuned":  # the base file's row: its axis's tuned gains
        row = copy.deepcopy(next(r for r in rows if r["label"] == label))
        row["parameters"] = {**row.get("parameters", {}), **shared}
        return row
    params = {**shared, **fat}
    if label == "fat-frozen":  # no learning: neither the update law, the integral's handover nor the move table
        params["Qf_inv"] = 0.0
        for name in ("integral_to_memory", *MOVE_NAMES):
            params.pop(name, None)
    return {"label": label, "fmu": "FATController", "parameters": params}


def run_case(args):
    case, label, fat, shared = args
    base = pztsim.load_scenario(BASE[case.axis])
    doc = copy.deepcopy(base.raw)
    doc["controller"] = [law_entry(label, fat, shared, base.raw["controller"])]
    scn = scenario_from_document(doc, BASE[case.axis])
    scn = scn.with_overrides(plant=case.plant(base.plant), trajectory=case.trajectory())
    try:
        r = pztsim.run(scn, backend="plain").runs[label]
    except Exception as exc:  # noqa: BLE001 - a failed run is a cell of the table
        return case.name, label, {"error": f"{type(exc).__name__}: {exc}"}
    m = r.metrics
    mv = [x["max_abs_error_m"] / UM for x in m["moves"]]
    return case.name, label, {"moves": mv, "m1": mv[0], "back": mv[1], "rep": max(mv[2:]),
                              "max": m["max_abs_error_m"] / UM, "rest": m["steady_state_error_m"] / UM}


def run_set(cases, laws, fat, shared, jobs):
    work = [(c, law, fat, shared) for c in cases for law in laws]
    if jobs > 1:
        with Pool(jobs) as pool:
            done = pool.map(run_case, work, chunksize=1)
    else:
        done = list(map(run_case, work))
    out = {c.name: {} for c in cases}
    for name, law, rec in done:
        out[name][law] = rec
    return out


def _med(xs):
    return statistics.median(xs) if xs else float("nan")


def report(cases, res, file=sys.stdout):
    fams = {}
    for c in cases:
        fams.setdefault(c.family, []).append(c)
    p = lambda *a: print(*a, file=file)  # noqa: E731
    p(f"{'family':12s} {'n':>2s} | {'back/frozen med worst <=1.1':>28s} | {'rep/frozen med worst <=0.5':>27s} | "
      f"{'rep/pid med <=0.75':>18s} | {'m1 fat/frozen/pid':>17s} | rest max")
    allb, allr, allp = [], [], []
    for fam, cs in fams.items():
        b, r, q, m1, rest = [], [], [], [], []
        for c in cs:
            x = res[c.name]
            if any("error" in v for v in x.values()):
                p(f"  {c.name}: {x}")
                continue
            f, z = x["fat"], x.get("fat-frozen")
            k = x.get(PID) or x.get("pid-karnopp")
            rest.append(max(v["rest"] for v in x.values()))
            if z:
                b.append(f["back"] / z["back"])
                r.append(f["rep"] / z["rep"])
            if k:
                q.append(f["rep"] / k["rep"])
            m1.append((f["m1"], z["m1"] if z else float("nan"), k["m1"] if k else float("nan")))
        if fam != "nominal":
            allb += b
            allr += r
            allp += q
        n = len(cs)
        p(f"{fam:12s} {n:2d} | {_med(b):8.2f} {max(b, default=0):6.2f} {sum(v <= 1.1 for v in b):3d}/{len(b):<3d}"
          f"       | {_med(r):8.2f} {max(r, default=0):6.2f} {sum(v <= 0.5 for v in r):3d}/{len(r):<3d}     | "
          f"{_med(q):6.2f} {sum(v <= 0.75 for v in q):3d}/{len(q):<3d}    | "
          f"{_med([a for a, _, _ in m1]):5.2f} {_med([a for _, a, _ in m1]):5.2f} {_med([a for _, _, a in m1]):5.2f} |"
          f" {max(rest, default=0):.2f}")
    if allb:
        p(f"{'mismatch':12s} {len(allb):2d} | {_med(allb):8.2f} {max(allb):6.2f} "
          f"{sum(v <= 1.1 for v in allb):3d}/{len(allb):<3d} ({100 * sum(v <= 1.1 for v in allb) / len(allb):3.0f} %)"
          f" | {_med(allr):8.2f} {max(allr):6.2f} {sum(v <= 0.5 for v in allr):3d}/{len(allr):<3d}"
          f" ({100 * sum(v <= 0.5 for v in allr) / len(allr):3.0f} %) | {_med(allp):6.2f} "
          f"{sum(v <= 0.75 for v in allp):3d}/{len(allp):<3d}")
    p("per case: move1 / back / repeats (um), " + " | ".join(next(iter(res.values()), {})))
    for c in cases:
        x = res[c.name]
        cells = " | ".join(f"{v['m1']:5.2f} {v['back']:5.2f} {v['rep']:5.2f}" if "m1" in v else "error"
                           for v in x.values())
        p(f"  {c.name:48s} {cells}")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.learning.evaluate")
    ap.add_argument("--set", default="tuning", choices=tuple(SETS))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--fat", nargs="*", default=[])
    ap.add_argument("--shared", nargs="*", default=[])
    ap.add_argument("--laws", default="fat,fat-frozen,pid-karnopp")
    ap.add_argument("--only", default="", help="a substring of the case names")
    ap.add_argument("--out", default="")
    a = ap.parse_args(argv)
    cases = [c for c in SETS[a.set]() if a.only in c.name]
    laws = a.laws.split(",")
    res = run_set(cases, laws, parse(a.fat), parse(a.shared), a.jobs)
    report(cases, res)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"set": a.set, "fat": parse(a.fat), "shared": parse(a.shared), "results": res}, fh, indent=1)


if __name__ == "__main__":
    main()
