"""One case, one law, one move: the samples around its peak error.

    python -m experiments.learning.diag --set tuning "t y 5mm/s one_pos" fat 2 [--fat NAME=VALUE ...] [--shared ...]
    python -m experiments.learning.diag --set committed x_cubic_2mms fat 2 [--scale 1.003] [--shared NAME=VALUE ...]

``--set committed`` runs a committed scenario file (scenarios/<case>.toml) with its own row of the law (its
speed scaled by ``--scale``, as experiments/learning/continuity does) and adds the law's internals of each
sample (common.Sample, recorded as the law commits it): eq (8)'s branch (0 LuGre, 1 stick, 2 saturated), the
friction velocity v_f, the shared estimate v_hat, the command u, F_hat and f_hat, beside the plant's velocity
and friction.  Velocities in mm/s, forces in N, e in um.
"""

import argparse
import contextlib
import copy

import numpy as np
import pztsim
from pztctl import common
from pztsim.scenario import scenario_from_document

from .cases import BASE, ROOT, SETS
from .evaluate import law_entry, parse


def run(case, label, fat, shared):
    base = pztsim.load_scenario(BASE[case.axis])
    doc = copy.deepcopy(base.raw)
    doc["controller"] = [law_entry(label, fat, shared)]
    scn = scenario_from_document(doc, BASE[case.axis])
    scn = scn.with_overrides(plant=case.plant(base.plant), trajectory=case.trajectory())
    return pztsim.run(scn, backend="plain").runs[label]


@contextlib.contextmanager
def recorded_samples():
    """Every Sample a law commits while the block runs, with the law's v_hat: a list of (Sample, v_hat)."""
    samples = []
    advance = common.SampledLaw.advance

    def recording(law, h):
        samples.append((law.pending, law.v_hat))
        advance(law, h)

    common.SampledLaw.advance = recording
    try:
        yield samples
    finally:
        common.SampledLaw.advance = advance


def run_committed(stem, label, scale, shared):
    """The committed file's row ``label`` alone (a same_as row resolved), speed x scale: (run, [(Sample, v_hat)])."""
    path = ROOT / "scenarios" / f"{stem}.toml"
    scn = pztsim.load_scenario(path)
    doc = copy.deepcopy(scn.raw)
    rows = {r["label"]: r for r in doc["controller"]}
    row = rows[label]
    if "same_as" in row:  # the twin: its base row's entry with its own parameters on top
        base = rows[row.pop("same_as")]
        row = {**base, **row, "parameters": {**base.get("parameters", {}), **row.get("parameters", {})}}
    row.setdefault("parameters", {}).update(shared)
    doc["controller"] = [row]
    doc["trajectory"]["speed"] = doc["trajectory"]["speed"] * scale
    with recorded_samples() as samples:
        r = pztsim.run(scenario_from_document(doc, path), backend="plain").runs[label]
    return r, samples


def committed_table(r, samples, move, window, every):
    """Lines: the move's peak and the samples within +-window of it (internals and plant side by side)."""
    d = r.data
    ax = next(c[:-len("_v_ref")] for c in d.dtype.names if c.endswith("_v_ref"))
    t, e = d["time"], d["x_ref"] - d["x"]
    mv = r.metrics["moves"][move - 1]
    sel = (t >= mv["start_s"]) & (t < mv["end_s"])
    k = np.flatnonzero(sel)[np.argmax(np.abs(e[sel]))]
    out = [f"move {move} [{mv['start_s']:.3f}, {mv['end_s']:.3f}) peak {e[k] * 1e6:+.2f} um at {t[k]:.4f} s "
           f"({t[k] - mv['start_s']:.3f} s into the move); max |e| of the run {r.metrics['max_abs_error_m'] * 1e6:.2f} um",
           "     t   e[um]  v_ref  v_hat v_plant     u[V]   F_hat   f_hat br    v_f  F_plant"]
    ts = np.array([s.t for s, _ in samples])
    for j in np.flatnonzero((ts >= t[k] - window) & (ts <= t[k] + window))[::every]:
        s, v_hat = samples[j]
        i = min(np.searchsorted(t, s.t - 1e-9), len(t) - 1)
        out.append(f"{s.t:8.4f} {s.e * 1e6:+6.2f} {s.v_ref * 1e3:+6.3f} {v_hat * 1e3:+6.3f} {d[ax + '_v'][i] * 1e3:+7.3f} "
                   f"{s.u:+8.4f} {s.F_hat:+7.4f} {s.f_hat:+7.4f} {s.branch:2d} {s.v_f * 1e3:+6.3f} "
                   f"{d[ax + '_F_friction'][i]:+8.4f}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.learning.diag")
    ap.add_argument("--set", default="tuning")
    ap.add_argument("case")
    ap.add_argument("law")
    ap.add_argument("move", type=int)
    ap.add_argument("--fat", nargs="*", default=[])
    ap.add_argument("--shared", nargs="*", default=[])
    ap.add_argument("--every", type=int, default=4)
    ap.add_argument("--window", type=float, default=0.08)
    ap.add_argument("--scale", type=float, default=1.0, help="--set committed: the speed's factor")
    a = ap.parse_args(argv)
    if a.set == "committed":
        r, samples = run_committed(a.case, a.law, a.scale, parse(a.shared))
        print("\n".join(committed_table(r, samples, a.move, a.window, a.every)))
        return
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
