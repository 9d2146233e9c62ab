"""The ceiling of a back end vectorized over samples: the plant's right-hand side per sample, scalar and numpy.

``bench_vector_ceiling(samples)`` evaluates the body of ``PZTStageModel._fast_rhs`` (x preset's constants,
the sliding branch) as scalar Python floats, as a study runs it today, and on numpy arrays of ``samples``
states at once, as a back end vectorized over Monte Carlo samples would; best of ``REPEATS`` timings each.
Only the right-hand side: the step-size control (adaptive per sample today) and the controllers would have
to be written over arrays too.  Quoted in docs/performance.md ("Issue 31").

    python -m benchmarks.vector_ceiling [--samples N]
"""

from __future__ import annotations

import math
import time

import numpy as np

from ._args import parser, positive_int

REPEATS = 5
CONSTANTS = dict(Fc=0.6, dF=0.1, inv_vs=333.0, rip=0.035, kr=628.0, s0d=2e5, czd=1186.0, c0=5.0, cv=90.0, cz=1.4e6)


def _scalar(t, x, v, z, Fc, dF, inv_vs, rip, kr, s0d, czd, c0, cv, cz, exp=math.exp, sin=math.sin):
    r = v * inv_vs
    g = (Fc + dF * exp(-r * r)) * (1.0 + rip * sin(kr * x))
    zd = v - s0d * v * z / g
    return v, c0 - cv * v - cz * z - czd * zd, zd


def _vector(t, x, v, z, Fc, dF, inv_vs, rip, kr, s0d, czd, c0, cv, cz, exp=np.exp, sin=np.sin):
    r = v * inv_vs
    g = (Fc + dF * exp(-r * r)) * (1.0 + rip * sin(kr * x))
    zd = v - s0d * v * z / g
    return v, c0 - cv * v - cz * z - czd * zd, zd


def _best(f, *args, calls):
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(calls):
            f(*args, **CONSTANTS)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def bench_vector_ceiling(samples: int = 1000) -> dict:
    if samples < 1:
        raise ValueError(f"bench_vector_ceiling: expected samples >= 1, got {samples}")
    rng = np.random.default_rng(0)
    x, v, z = rng.normal(size=samples) * 1e-3, rng.normal(size=samples) * 1e-3, rng.normal(size=samples) * 1e-7
    scalar_us = _best(_scalar, 0.0, 1e-3, 1e-3, 1e-7, calls=5000) * 1e6
    vector_us = _best(_vector, 0.0, x, v, z, calls=max(10, 200_000 // samples)) * 1e6 / samples
    return {"samples": samples, "scalar_us": scalar_us, "vector_us": vector_us, "ratio": scalar_us / vector_us}


def format_vector_ceiling(r: dict) -> str:
    return "\n".join([
        f"the plant's right-hand side per sample and evaluation, best of {REPEATS}:",
        f"  scalar Python (a study today)            {r['scalar_us']:8.4f} us",
        f"  numpy over {r['samples']:>6} samples at once      {r['vector_us']:8.4f} us",
        f"  ceiling of a vectorized back end: {r['ratio']:.1f}x (right-hand side only)",
    ])


def main(argv=None) -> int:
    ap = parser(__doc__)  # --fmu-dir accepted like every benchmark's, not used: no FMU runs here
    ap.add_argument("--samples", type=positive_int, default=1000, metavar="N")
    args = ap.parse_args(argv)
    print(format_vector_ceiling(bench_vector_ceiling(args.samples)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
