"""Encoder noise: a counter-based Gaussian stream (stdlib only, bundled into PZTStage.fmu).

``gauss(seed, k)`` is the k-th standard normal deviate of the stream ``seed``: a pure function of the two
integers, so the generator's whole state is the counter k (the plant keeps it in its FMU state, and
get/set state restores the noise exactly, whatever the importer does in between).

Uniforms: SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014;
the generator of java.util.SplittableRandom and the seeder recommended for xoshiro): the j-th output of
the stream seeded with s is mix(s + (j + 1) * GAMMA), so any output is reached directly from its index.
Normals: Box-Muller on the outputs 2k and 2k + 1 (the cosine branch; the sine branch is not used, so a
deviate never depends on a neighbour's).  53-bit uniforms; u1 is in (0, 1], so log(u1) is finite.
tests/test_plant_model.py checks the SplitMix64 outputs against the published reference values and the
deviates' mean, variance and lag-1 correlation.
"""

import math

_MASK = (1 << 64) - 1
GAMMA = 0x9E3779B97F4A7C15  # the golden-ratio increment of SplitMix64
_TWO_PI = 2.0 * math.pi
_2_53 = 1.0 / (1 << 53)


def splitmix64(seed, j):
    """The j-th (0-based) 64-bit output of SplitMix64 seeded with ``seed``."""
    z = (seed + (j + 1) * GAMMA) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def gauss(seed, k):
    """The k-th standard normal deviate of the stream ``seed`` (mean 0, variance 1)."""
    u1 = ((splitmix64(seed, 2 * k) >> 11) + 1) * _2_53  # (0, 1]
    u2 = (splitmix64(seed, 2 * k + 1) >> 11) * _2_53  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(_TWO_PI * u2)
