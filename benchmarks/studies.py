"""Studies per core: simulated seconds per wall second of one process for both back ends (`pztsim bench --studies`).

``bench_studies`` runs the first ``samples`` samples of scenarios/sweeps/x_cubic_5mms_plants.toml one after
another in this process, as a sweep worker runs them (pztsim/sweep/worker.py: one ``pztsim.run`` per sample
and controller), once on the back end "fmu" (every component an FMU through fmpy, what studies ran on before)
and once on "auto" (the project's components as plain classes, a user's FMU through fmpy: what they run on
now), in alternating turns, best of ``repeats``.  It prints simulated seconds per wall second per core for
each and checks that both give the same metrics (everything but wall_s).  The issue's target: >= 2.5x the
simulated seconds per wall second per core of before (24 s/s on this machine, issue 31).

    python -m benchmarks.studies [--samples N] [--repeats N] [--fmu-dir DIR]
"""

from __future__ import annotations

import time
from pathlib import Path

from ._args import parser, positive_int
from .sweep_throughput import SWEEP_SPEC, bench_samples, run_samples


def _strip(rows):
    return [{lb: {k: v for k, v in m.items() if k != "wall_s"} for lb, m in row.items()} for row in rows]


def bench_studies(fmu_dir: Path, samples: int = 6, repeats: int = 2, spec: Path = SWEEP_SPEC) -> dict:
    if samples < 1 or repeats < 1:
        raise ValueError(f"bench_studies: expected samples >= 1 and repeats >= 1, got {samples}, {repeats}")
    _, scenarios, labels = bench_samples(spec, samples, Path(fmu_dir))  # loads the FMUs (not timed)
    run_samples(scenarios[:1], labels, Path(fmu_dir), "auto")  # imports the plain components (not timed)
    simulated = sum(scn.stop for scn in scenarios) * len(labels)
    walls = {"fmu": [], "auto": []}
    rows = {}
    for _ in range(repeats):
        for backend in walls:
            t0 = time.perf_counter()
            rows[backend] = run_samples(scenarios, labels, Path(fmu_dir), backend)
            walls[backend].append(time.perf_counter() - t0)
    best = {b: min(w) for b, w in walls.items()}
    return {"spec": Path(spec).name, "samples": samples, "controllers": labels, "repeats": repeats,
            "simulated_s": simulated, "wall_s": best, "per_core": {b: simulated / w for b, w in best.items()},
            "same_metrics": _strip(rows["fmu"]) == _strip(rows["auto"])}


def format_studies(r: dict) -> str:
    pc = r["per_core"]
    return "\n".join([
        f"studies per core: {r['samples']} samples of {r['spec']} x {len(r['controllers'])} controllers "
        f"({r['simulated_s']:.1f} s simulated) one after another in one process, best of {r['repeats']}",
        f"  back end fmu  (3 FMUs via fmpy)      {r['wall_s']['fmu']:6.2f} s wall  {pc['fmu']:6.1f} simulated s per wall s",
        f"  back end auto (plain project parts)  {r['wall_s']['auto']:6.2f} s wall  {pc['auto']:6.1f} simulated s per wall s",
        f"  auto / fmu: {pc['auto'] / pc['fmu']:.2f}x; the same metrics on both: {'yes' if r['same_metrics'] else 'NO'}",
    ])


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--samples", type=positive_int, default=6, metavar="N")
    ap.add_argument("--repeats", type=positive_int, default=2, metavar="N")
    args = ap.parse_args(argv)
    print(format_studies(bench_studies(args.fmu_dir, args.samples, args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
