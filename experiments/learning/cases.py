"""Alternating 8-move cases with per-direction friction changes, for the FAT adaptation's design (issue #28).

Each case is a committed single-axis file (x_cubic_5mms or y_cubic_5mms: their plant, models and rows) with
the trajectory replaced by 8 cubic moves back and forth (0 -> d -> 0 -> ...) from a start x0, and the
plant's friction changed per direction in one family:

    level_up / level_down     Fc, Fs of both directions x (1 + m) / x (1 - m)
    offset_pos / offset_neg   x (1 + m) forward and x (1 - m) backward / the other way round
    one_pos / one_neg         one direction only x (1 + s m), s = +1 (tuning) or -1 (held-out: a drop)
    viscous                   sigma2 of both directions x (1 + 4 m) (tuning) / of one direction (held-out)
    drift                     the friction level drifting by m per 10 s (offset_drift_rate = m / 10 per s)
    nominal                   the preset plant

"tuning" (what choices were tried on): m = 0.10, x at 5 and 2.5 mm/s, y at 5 mm/s, 5 mm moves from 0, the
first move forward.  "heldout" (measured once, with the final design): m in {0.07, 0.13}, x at 3.5 and
7 mm/s and y at 3 and 6 mm/s, moves of 2-7 mm from starts in +-8 mm, half of them beginning backward; drawn
by random.Random(28003).  Every plant keeps the committed drift (0.002 /s, the drift family its own) and the
preset's ripple; the controllers keep their axis's identified model.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BASE = {"x": ROOT / "scenarios" / "x_cubic_5mms.toml", "y": ROOT / "scenarios" / "y_cubic_5mms.toml"}
FAMILIES = ("level_up", "level_down", "offset_pos", "offset_neg", "one_pos", "one_neg", "viscous", "drift")
DRIFT = 0.002


@dataclass(frozen=True)
class Case:
    name: str
    axis: str
    family: str
    m: float
    speed: float  # m/s
    dist: float   # m, signed: the first move's direction
    x0: float     # m
    moves: int = 8
    held_out: bool = False
    extra: dict = field(default_factory=dict)

    def trajectory(self):
        wp = [self.x0 + (self.dist if i % 2 else 0.0) for i in range(self.moves + 1)]
        return {"kind": "cubic", "waypoints": wp, "speed": self.speed, "dwell": 0.5}

    def plant(self, base_plant):
        m, f = self.m, self.family
        up = {"Fc_pos", "Fs_pos"}
        scale = {"level_up": (1 + m, 1 + m), "level_down": (1 - m, 1 - m), "offset_pos": (1 + m, 1 - m),
                 "offset_neg": (1 - m, 1 + m)}
        out = {"offset_drift_rate": DRIFT, "x0": self.x0}
        if f in scale:
            sp, sn = scale[f]
        elif f == "one_pos":
            sp, sn = 1 + self.extra.get("sign", 1) * m, 1.0
        elif f == "one_neg":
            sp, sn = 1.0, 1 + self.extra.get("sign", 1) * m
        else:
            sp = sn = 1.0
        for n in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg"):
            out[n] = base_plant[n] * (sp if n in up else sn)
        if f == "viscous":
            which = self.extra.get("which", ("pos", "neg"))
            for d in which:
                out[f"sigma2_{d}"] = base_plant[f"sigma2_{d}"] * (1 + 4 * m)
        if f == "drift":
            out["offset_drift_rate"] = m / 10.0
        return out


def tuning():
    out = []
    for axis, speed in (("x", 5e-3), ("x", 2.5e-3), ("y", 5e-3)):
        for fam in FAMILIES + ("nominal",):
            out.append(Case(f"t {axis} {speed * 1e3:g}mm/s {fam}", axis, fam, 0.10 if fam != "nominal" else 0.0,
                            speed, 5e-3, 0.0))
    return out


def heldout():
    rng = random.Random(28003)
    out = []
    for axis, speeds in (("x", (3.5e-3, 7e-3)), ("y", (3e-3, 6e-3))):
        for speed in speeds:
            for fam in FAMILIES + ("nominal",):
                m = 0.0 if fam == "nominal" else rng.choice((0.07, 0.13))
                dist = rng.uniform(2e-3, 7e-3) * rng.choice((1.0, -1.0))
                x0 = rng.uniform(-8e-3, 8e-3)
                extra = {}
                if fam.startswith("one"):
                    extra["sign"] = rng.choice((1, -1))
                if fam == "viscous":
                    extra["which"] = (rng.choice(("pos", "neg")),)
                out.append(Case(f"h {axis} {speed * 1e3:g}mm/s {fam} m{m:g} d{dist * 1e3:+.1f} x0{x0 * 1e3:+.1f}",
                                axis, fam, m, speed, dist, x0, held_out=True, extra=extra))
    return out


SETS = {"tuning": tuning, "heldout": heldout}
