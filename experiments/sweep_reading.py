"""The counts that docs/sweep.md and the README quote about a sweep of FAT against the PID.

    python -m experiments.sweep_reading results/x_cubic_5mms_plants/samples.csv

Reads samples.csv of `pztsim sweep` (labels fat and pid-karnopp) and prints: in how many samples FAT has
the smaller max |e|; how many samples exceed 20 um for FAT and the largest plant.sigma2_pos among them;
the correlation of FAT's max |e| with plant.sigma2_pos; FAT's p95 where plant.sigma2_pos > 3 N s/m;
in how many samples each controller ends more than 1 um from rest, and the largest steady-state error.
Quoted in docs/sweep.md ("The committed study") and the README ("Robustness over plants").
"""

import argparse
import csv
import sys

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples_csv", help="samples.csv of `pztsim sweep` (labels fat and pid-karnopp)")
    path = ap.parse_args(argv).samples_csv
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    by = {}
    for r in rows:
        if r["status"] == "ok":
            by.setdefault(r["sample"], {})[r["label"]] = r
    both = [d for d in by.values() if {"fat", "pid-karnopp"} <= set(d)]

    def col(label, key, scale=1.0):
        return np.array([float(d[label][key]) for d in both]) * scale

    fat, pid = col("fat", "max_abs_error_m", 1e6), col("pid-karnopp", "max_abs_error_m", 1e6)
    s2 = col("fat", "plant.sigma2_pos")
    fss, pss = col("fat", "steady_state_error_m", 1e6), col("pid-karnopp", "steady_state_error_m", 1e6)
    print(f"samples with both controllers ok: {len(both)}")
    print(f"FAT's max |e| smaller than the PID's: {int((fat < pid).sum())}")
    big = fat > 20.0
    print(f"FAT above 20 um: {int(big.sum())}" + (f", plant.sigma2_pos at most {s2[big].max():.2f} N s/m" if big.any() else ""))
    print(f"correlation of FAT's max |e| with plant.sigma2_pos: {np.corrcoef(fat, s2)[0, 1]:.2f}")
    if (s2 > 3.0).any():
        print(f"FAT's p95 where plant.sigma2_pos > 3 N s/m: {np.percentile(fat[s2 > 3.0], 95):.1f} um")
    print(f"more than 1 um from rest at the end: FAT {int((fss > 1).sum())}, PID {int((pss > 1).sum())} "
          f"(largest: FAT {fss.max():.2f} um, PID {pss.max():.2f} um)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
