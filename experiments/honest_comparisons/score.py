"""The targets of issue #22 on a results file of the experiment (``cases.run_set``'s records); the numbers are
pztsim's (pztsim/score/targets.py, which ``pztsim score`` checks on the committed suite):

    T1a  mismatch and repeat cases, from move 2 on (max over moves 2..): fat <= 0.8 x fat-frozen in >= 85 %
    T1b  ... and fat <= 0.75 x pid-fair in >= 80 %
    T1c  whole run (max |e| of the run): fat <= 1.1 x fat-frozen in every mismatch and repeat case
    T2   10 repeated moves: mean of the last 3 moves' max <= 0.5 x move 1 on x, <= 0.85 x on y
    T3a  nominal runs: fat <= fat-frozen + 0.5 um (whole run)
    T3b  rest error (final 0.25 s) <= 0.3 um, on the reading without noise and on x_true with noise, every case

"Mismatch cases" are the kinds "mismatch" and "repeat" (both have the plant's friction 8-12 % off); T1a and
T1b are also counted per category (together / same / opposite) and per axis.
"""

from __future__ import annotations

import statistics

from pztsim.score.targets import (LATER_VS_ABLATION, LATER_VS_BASELINE, NOMINAL_SLACK_UM, REPEAT_GOAL, REST_UM,
                                  WHOLE_RUN_VS_ABLATION)

CATEGORIES = ("together", "same", "opposite")


def after1(r):
    """The max from move 2 on."""
    return max(r["moves"][1:])


def _ok(r):
    return bool(r) and "error" not in r


def score(doc, fat="fat", frozen="fat-frozen", pid="pid-fair") -> dict:
    """The targets (a dict of counts and misses) of a results document."""
    cases, res = doc["cases"], doc["results"]
    (k1a, _), (k1b, _), k1c = LATER_VS_ABLATION, LATER_VS_BASELINE, WHOLE_RUN_VS_ABLATION
    out = {}
    rows = []
    for n, c in cases.items():
        if c["kind"] not in ("mismatch", "repeat"):
            continue
        r = res[n]
        if not (_ok(r.get(fat)) and _ok(r.get(frozen))):
            continue
        a_f, a_z = after1(r[fat]), after1(r[frozen])
        a_p = after1(r[pid]) if _ok(r.get(pid)) else float("nan")
        rows.append((n, c["category"], c["axis"], a_f / a_z, a_f / a_p, r[fat]["max"] / r[frozen]["max"]))
    if rows:
        out["T1a"] = (sum(x[3] <= k1a for x in rows), len(rows), statistics.median(x[3] for x in rows))
        out["T1b"] = (sum(x[4] <= k1b for x in rows), len(rows), statistics.median(x[4] for x in rows))
        out["T1c"] = (sum(x[5] <= k1c for x in rows), len(rows), max(x[5] for x in rows))
        out["T1a_cat"] = {cat: (sum(1 for x in rows if x[1] == cat and x[3] <= k1a), sum(1 for x in rows if x[1] == cat),
                                statistics.median([x[3] for x in rows if x[1] == cat] or [float("nan")]))
                          for cat in CATEGORIES}
        out["T1b_cat"] = {cat: (sum(1 for x in rows if x[1] == cat and x[4] <= k1b), sum(1 for x in rows if x[1] == cat))
                          for cat in CATEGORIES}
        out["T1c_cat"] = {cat: (sum(1 for x in rows if x[1] == cat and x[5] <= k1c), sum(1 for x in rows if x[1] == cat),
                                max([x[5] for x in rows if x[1] == cat] or [float("nan")]))
                          for cat in CATEGORIES}
        out["T1_axis"] = {ax: (sum(1 for x in rows if x[2] == ax and x[3] <= k1a), sum(1 for x in rows if x[2] == ax),
                               sum(1 for x in rows if x[2] == ax and x[4] <= k1b))
                          for ax in ("x", "y")}
        out["T1_fail"] = sorted([(x[0], round(x[3], 2), round(x[4], 2), round(x[5], 2)) for x in rows
                                 if x[3] > k1a or x[4] > k1b or x[5] > k1c], key=lambda t: -t[1])
    t2 = []
    for n, c in cases.items():
        if c["kind"] not in ("repeat", "repeat15") or not _ok(res[n].get(fat)):
            continue
        mv = res[n][fat]["moves"]
        ratio = statistics.mean(mv[-3:]) / mv[0]
        limit = REPEAT_GOAL[c["axis"]]
        t2.append((n, round(ratio, 2), limit, ratio <= limit, round(mv[0], 2), round(statistics.mean(mv[-3:]), 2)))
    if t2:
        out["T2"] = (sum(x[3] for x in t2), len(t2))
        out["T2_rows"] = t2
    t3a = []
    for n, c in cases.items():
        r = res[n]
        if c["kind"] == "nominal" and _ok(r.get(fat)) and _ok(r.get(frozen)):
            d = r[fat]["max"] - r[frozen]["max"]
            t3a.append((n, round(r[fat]["max"], 2), round(r[frozen]["max"], 2), round(d, 2), d <= NOMINAL_SLACK_UM))
    if t3a:
        out["T3a"] = (sum(x[4] for x in t3a), len(t3a), max(x[3] for x in t3a))
        out["T3a_rows"] = t3a
    rest = []
    for n, c in cases.items():
        for law in (fat, frozen, pid):
            r = res[n].get(law)
            if not _ok(r):
                continue
            v = r["steady_true"] if c["noise"] else r["steady"]
            rest.append((n, law, round(v, 3), v <= REST_UM + 1e-9))
    out["T3b"] = {law: (sum(1 for x in rest if x[1] == law and x[3]), sum(1 for x in rest if x[1] == law),
                        max([x[2] for x in rest if x[1] == law] or [0.0])) for law in (fat, frozen, pid)}
    out["T3b_fail"] = [x for x in rest if not x[3]]
    return out


def show(out) -> str:
    """The targets as the lines ``score`` prints (each miss named)."""
    lines = []
    if "T1a" in out:
        a, b, c = out["T1a"], out["T1b"], out["T1c"]
        lines.append(f"T1a fat <= {LATER_VS_ABLATION[0]:g} frozen (from move 2): {a[0]}/{a[1]} = {a[0] / a[1]:.0%} (median ratio {a[2]:.2f})")
        lines.append("     by category: " + ", ".join(f"{k} {v[0]}/{v[1]} (median {v[2]:.2f})"
                                                       for k, v in out["T1a_cat"].items()))
        lines.append(f"T1b fat <= {LATER_VS_BASELINE[0]:g} pid (from move 2):   {b[0]}/{b[1]} = {b[0] / b[1]:.0%} (median ratio {b[2]:.2f})")
        lines.append("     by category: " + ", ".join(f"{k} {v[0]}/{v[1]}" for k, v in out["T1b_cat"].items()))
        lines.append("     by axis (T1a, n, T1b): " + ", ".join(f"{k} {v[0]}/{v[1]}, {v[2]}/{v[1]}"
                                                                 for k, v in out["T1_axis"].items()))
        lines.append(f"T1c whole run fat <= {WHOLE_RUN_VS_ABLATION:g} frozen:     {c[0]}/{c[1]} (worst ratio {c[2]:.2f})")
        lines.append("     by category: " + ", ".join(f"{k} {v[0]}/{v[1]} (worst {v[2]:.2f})"
                                                       for k, v in out["T1c_cat"].items()))
        for row in out["T1_fail"]:
            lines.append(f"     miss: {row[0]:58s} after1 fat/frozen {row[1]:.2f}  fat/pid {row[2]:.2f}  "
                         f"run fat/frozen {row[3]:.2f}")
    if "T2" in out:
        lines.append(f"T2  repeat, mean(last 3) / move 1:   {out['T2'][0]}/{out['T2'][1]}")
        for row in out["T2_rows"]:
            lines.append(f"     {row[0]:58s} {row[4]:6.2f} -> {row[5]:5.2f} um  ratio {row[1]:.2f} (<= {row[2]}) "
                         f"{'ok' if row[3] else 'MISS'}")
    if "T3a" in out:
        lines.append(f"T3a nominal fat <= frozen + {NOMINAL_SLACK_UM:g} um:  {out['T3a'][0]}/{out['T3a'][1]} (worst +{out['T3a'][2]:.2f} um)")
        for row in out["T3a_rows"]:
            lines.append(f"     {row[0]:58s} fat {row[1]:6.2f}  frozen {row[2]:6.2f}  {'ok' if row[4] else 'MISS'}")
    lines.append(f"T3b rest <= {REST_UM:g} um (reading; x_true with noise): " +
                 ", ".join(f"{k} {v[0]}/{v[1]} (worst {v[2]:.2f})" for k, v in out["T3b"].items()))
    for row in out["T3b_fail"][:12]:
        lines.append(f"     miss: {row[0]:58s} {row[1]:12s} {row[2]:.2f} um")
    return "\n".join(lines)


def brief(name, out, fat="fat") -> str:
    """One line: the target counts."""
    c = out["T1a_cat"]
    return (f"{name:28s} T1a {out['T1a'][0]}/{out['T1a'][1]} (med {out['T1a'][2]:.2f}; tog {c['together'][0]}/"
            f"{c['together'][1]} same {c['same'][0]}/{c['same'][1]} opp {c['opposite'][0]}/{c['opposite'][1]} med "
            f"{c['opposite'][2]:.2f}) T1b {out['T1b'][0]}/{out['T1b'][1]} T1c {out['T1c'][0]}/{out['T1c'][1]} "
            f"(worst {out['T1c'][2]:.2f}) T2 {out['T2'][0]}/{out['T2'][1]} T3a {out['T3a'][0]}/{out['T3a'][1]} "
            f"(+{out['T3a'][2]:.2f}) rest {out['T3b'][fat][1] - out['T3b'][fat][0]}")
