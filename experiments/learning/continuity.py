"""Issue #29's continuity: max |e| of committed cubic runs with the speed scaled by 0.998 .. 1.003.

    python -m experiments.learning.continuity [--files x_cubic_5mms,...] [--laws fat,fat-frozen,pid-karnopp]
        [--set LABEL.PARAM=VALUE ...] [--scales 0.998,...] [--jobs 2]

Per file and law: max |e| (um) at each scale and the spread max/min (target <= 1.15).  Plain back end.
"""

import argparse
from multiprocessing import Pool

import pztsim

from .cases import ROOT

FILES = ("x_cubic_5mms", "x_cubic_2mms", "y_cubic_5mms", "x_cubic_5mms_jacobi")
SCALES = (0.998, 0.999, 0.9995, 1.0, 1.0005, 1.001, 1.002, 1.003)


def one(args):
    stem, label, scale, sets = args
    scn = pztsim.load_scenario(ROOT / "scenarios" / f"{stem}.toml")
    speed = scn.raw["trajectory"]["speed"]
    ctl = {}
    for key, value in sets.items():
        lab, _, name = key.partition(".")
        ctl.setdefault(lab, {})[name] = value
    scn = scn.only(label).with_overrides(trajectory={"speed": speed * scale}, controllers=ctl or None)
    r = pztsim.run(scn, backend="plain").runs[label]
    return stem, label, scale, r.metrics["max_abs_error_m"] * 1e6


def spread(files, laws, sets, jobs, scales=SCALES):
    work = [(f, law, s, sets) for f in files for law in laws for s in scales]
    with Pool(jobs) as pool:
        done = pool.map(one, work, chunksize=1)
    out = {}
    for f, law, s, v in done:
        out.setdefault((f, law), {})[s] = v
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.learning.continuity")
    ap.add_argument("--files", default=",".join(FILES))
    ap.add_argument("--laws", default="fat,fat-frozen,pid-karnopp")
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--scales", default=",".join(map(str, SCALES)),
                    help="the speed scales (comma-separated; default the eight of issue #29's table)")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    scales = tuple(float(s) for s in a.scales.split(","))
    sets = {}
    for item in a.set:
        k, _, v = item.partition("=")
        sets[k] = float(v)
    out = spread(a.files.split(","), a.laws.split(","), sets, a.jobs, scales)
    print(f"{'file':28s} {'law':12s} " + " ".join(f"{s:7.4f}" for s in scales) + "  max/min")
    for (f, law), row in out.items():
        vals = [row[s] for s in scales]
        print(f"{f:28s} {law:12s} " + " ".join(f"{v:7.2f}" for v in vals) + f"  {max(vals) / min(vals):6.3f}")


if __name__ == "__main__":
    main()
