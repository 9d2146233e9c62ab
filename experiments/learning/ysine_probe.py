"""The nominal y sine's FAT against its frozen twin: where each run's peak is and what the adaptation holds there.

    python -m experiments.learning.ysine_probe [--shared NAME=VALUE ...] [--fat NAME=VALUE ...] [--plant NAME=VALUE ...]
        [--laws fat,fat-frozen] [--detail] [--around T0 T1 [--every N]]

Runs scenarios/y_sine_1mm_0p5hz.toml's rows (experiments.learning.diag.run_committed; ``--shared`` goes on top of
each row, ``--fat`` on the fat row only, ``--plant`` on the plant) and prints, per law: max |e|, its time, the half period
(the committed move) and the phase in it; per move, its peak; with ``--detail``, at each move's peak the weights
W = [common, direction], the move table's feedforward T_d[k], f_hat, F_hat, the plant's friction F and the residual
F_hat - F the loop must cover (all in N, e in um).  Results in experiments/learning/y_sine_nominal.md.
"""

import argparse
import contextlib

import numpy as np
from pztctl import common, friction

import copy

import pztsim
from pztsim.scenario import scenario_from_document

from .diag import ROOT
from .evaluate import parse

STEM = "y_sine_1mm_0p5hz"


@contextlib.contextmanager
def recorded(stick_at=()):
    """Per committed sample: (Sample, W before the commit, table feedforward, table direction, index, eq (8)'s
    stuck-test speed).  ``stick_at``: sample times (s) at which eq (8)'s stuck test is made to read speed 0 (the
    counterfactual: the branch the frozen twin takes there; the law itself is unchanged)."""
    rows = []
    advance = common.SampledLaw.advance
    karnopp = friction.karnopp
    compute = common.SampledLaw.compute
    stuck_speed = [0.0]
    now = [0.0]

    def computing(law, t, *args):
        now[0] = t
        return compute(law, t, *args)

    def karnopp_recorded(F_lugre, u_act, v, *rest):
        stuck_speed[0] = v  # eq (8)'s stuck test's speed max(|v_f|, |v_ref + v_hat - v_ref_hat|)
        if any(abs(now[0] - ts) < 1e-6 for ts in stick_at):
            v = 0.0
        return karnopp(F_lugre, u_act, v, *rest)

    def recording(law, h):
        fb = law.feedback
        mv = getattr(fb, "move", None)
        ff = 0.0
        d_new, k_new = getattr(mv, "d_new", 0), getattr(mv, "k_new", -1)
        if k_new >= 0 and mv is not None:
            tab = mv.tables[d_new]
            ff = tab[k_new] if k_new < len(tab) else 0.0
        rows.append((law.pending, list(getattr(fb, "W", [])), ff, d_new, k_new, stuck_speed[0]))
        advance(law, h)

    common.SampledLaw.advance = recording
    friction.karnopp = karnopp_recorded
    common.SampledLaw.compute = computing
    try:
        yield rows
    finally:
        common.SampledLaw.advance = advance
        common.SampledLaw.compute = compute
        friction.karnopp = karnopp


def one(label, shared, plant=None, stick_at=()):
    """The committed file's row ``label`` alone (a same_as row resolved as diag.run_committed does; that one scales
    a speed, which a sine has not), ``shared`` on top: (run, rows)."""
    path = ROOT / "scenarios" / f"{STEM}.toml"
    doc = copy.deepcopy(pztsim.load_scenario(path).raw)
    rows_ = {r["label"]: r for r in doc["controller"]}
    row = rows_[label]
    if "same_as" in row:
        base = rows_[row.pop("same_as")]
        row = {**base, **row, "parameters": {**base.get("parameters", {}), **row.get("parameters", {})}}
    row.setdefault("parameters", {}).update(shared)
    doc["controller"] = [row]
    doc["plant"].update(plant or {})
    with recorded(stick_at) as rows:
        r = pztsim.run(scenario_from_document(doc, path), backend="plain").runs[label]
    return r, rows


def summary(label, r, rows, detail):
    d = r.data
    t, e = d["time"], d["y_ref"] - d["y"]
    k = int(np.argmax(np.abs(e)))
    moves = r.metrics["moves"]
    j = next(i for i, m in enumerate(moves) if m["start_s"] <= t[k] < m["end_s"])
    mv = moves[j]
    out = [f"{label}: max |e| {abs(e[k]) * 1e6:.2f} um ({e[k] * 1e6:+.2f}) at {t[k]:.4f} s, move {j + 1} "
           f"[{mv['start_s']:.3f}, {mv['end_s']:.3f}), {t[k] - mv['start_s']:.4f} s in; v_ref {d['y_v_ref'][k] * 1e3:+.3f} mm/s",
           "  per move peak [um]: " + " ".join(f"{m['max_abs_error_m'] * 1e6:.2f}" for m in moves)]
    rev = [q + 1 for q in range(1, len(rows) - 1)
           if rows[q][0].v_ref == 0.0 or (abs(rows[q][0].v_ref) <= 1e-9 < abs(rows[q - 1][0].v_ref))]
    out.append("  the sample after each reversal at a sample at rest (t, eq (8)'s branch, stuck-test speed [mm/s]): "
               + " ".join(f"{rows[q][0].t:.4f} br {rows[q][0].branch} {rows[q][5] * 1e3:.3f}" for q in rev
                          if q < len(rows) and 0.6 < rows[q][0].t < 6.4))
    if detail:
        ts = np.array([s.t for s, *_ in rows])
        out.append("  move   t_peak   e[um] v_ref  W_common W_dir  T_d[k]  f_hat   F_hat   F_plant F_hat-F  br")
        for i, m in enumerate(moves):
            sel = (t >= m["start_s"]) & (t < m["end_s"])
            kk = np.flatnonzero(sel)[np.argmax(np.abs(e[sel]))]
            q = min(int(np.searchsorted(ts, t[kk] - 1e-9)), len(rows) - 1)
            s, W, ff, dd, ki, vs = rows[q]
            Wc, Wd = (W + [0.0, 0.0])[:2]
            Fp = d["y_F_friction"][kk]
            out.append(f"  {i + 1:4d} {t[kk]:8.4f} {e[kk] * 1e6:+6.2f} {s.v_ref * 1e3:+6.3f} {Wc:+8.4f} {Wd:+7.4f} "
                       f"{ff:+7.4f} {s.f_hat:+7.4f} {s.F_hat:+7.4f} {Fp:+8.4f} {s.F_hat - Fp:+7.4f} {s.branch:2d}")
    return out


def window(r, rows, t0, t1, every):
    """The samples in [t0, t1]: e, v_ref, the plant's v, u, W, T_d[k], f_hat, F_hat, F_plant, eq (8)'s branch."""
    d = r.data
    t = d["time"]
    out = ["       t   e[um]  v_ref  v_pl[mm/s] v_stk   u[V]  W_common W_dir  T_d[k]  f_hat   F_hat  F_plant br"]
    for q, (s, W, ff, dd, ki, vs) in enumerate(rows):
        if not (t0 <= s.t <= t1) or q % every:
            continue
        i = min(int(np.searchsorted(t, s.t - 1e-9)), len(t) - 1)
        Wc, Wd = (W + [0.0, 0.0])[:2]
        out.append(f"  {s.t:7.4f} {s.e * 1e6:+6.2f} {s.v_ref * 1e3:+6.3f} {d['y_v'][i] * 1e3:+7.3f} {vs * 1e3:6.3f} {s.u:+8.4f} "
                   f"{Wc:+8.4f} {Wd:+7.4f} {ff:+7.4f} {s.f_hat:+7.4f} {s.F_hat:+7.4f} {d['y_F_friction'][i]:+8.4f} "
                   f"{s.branch:2d}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.learning.ysine_probe")
    ap.add_argument("--shared", nargs="*", default=[])
    ap.add_argument("--fat", nargs="*", default=[], help="NAME=VALUE on the fat row only (after --shared)")
    ap.add_argument("--plant", nargs="*", default=[], help="NAME=VALUE on the file's [plant] (an ablation of the truth)")
    ap.add_argument("--stick-at", type=float, nargs="*", default=[],
                    help="sample times at which eq (8)'s stuck test reads speed 0 (a counterfactual, not the law)")
    ap.add_argument("--laws", default="fat,fat-frozen")
    ap.add_argument("--around", type=float, nargs=2, default=None, metavar=("T0", "T1"),
                    help="also print every --every-th sample in [T0, T1]")
    ap.add_argument("--every", type=int, default=4)
    ap.add_argument("--detail", action="store_true")
    a = ap.parse_args(argv)
    res = {}
    for label in a.laws.split(","):
        given = {**parse(a.shared), **(parse(a.fat) if label == "fat" else {})}
        r, rows = one(label, given, parse(a.plant), a.stick_at)
        res[label] = r.metrics["max_abs_error_m"]
        print("\n".join(summary(label, r, rows, a.detail)))
        if a.around:
            print("\n".join(window(r, rows, *a.around, a.every)))
    if {"fat", "fat-frozen"} <= set(res):
        print(f"fat - fat-frozen: {(res['fat'] - res['fat-frozen']) * 1e6:+.2f} um")


if __name__ == "__main__":
    main()
