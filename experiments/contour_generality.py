"""The X-Y contours that are not in the repository: FAT against PID-Karnopp (issue #14).

    python -m experiments.contour_generality              # every case, a markdown table on stdout
    python -m experiments.contour_generality --only rect  # cases whose name contains "rect"
    python -m experiments.contour_generality --backend fmu
    python -m experiments.contour_generality --pid breakaway_release=1   # the PID column, PID parameters changed

Each case is one of the two committed X-Y files (scenarios/xy_square_5mm_5mms.toml,
scenarios/xy_circle_1mm_0p5hz.toml) with its [path] changed: other sizes, speeds, dwells, directions,
start points, rectangles and circles.  Every case is run with

- PID-Karnopp, as in the files;
- "FAT defaults": the FATController defaults (the files' contour set taken off again);
- "no release": the files' contour set without ``breakaway_release`` (docs/controllers.md, "The X-Y
  contour set");
- "contour set": the FAT exactly as the files give it (docs/controllers.md, "Release after a break-away at
  rest").

Cells: the max contour error in um, and the worst corner rest (corner_steady_state_m, the larger axis) for
polylines.  The last column is the contour set's ratio to the PID (issue #14's target on the committed
files: <= 0.5).  Each run is ``pztsim.run(scenario, backend=...)``; "plain" (default) gives the numbers
of the FMUs.  Quoted in the README (the X-Y table's contours not in the repository) and in
docs/controllers.md ("Release after a break-away at rest", "Measured").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pztsim

ROOT = Path(__file__).resolve().parents[1]

MM = 1e-3
SQUARE = ROOT / "scenarios" / "xy_square_5mm_5mms.toml"
CIRCLE = ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml"


def _square(side, x0=0.0, y0=0.0, ccw=False):
    pts = [(0, 0), (side, 0), (side, side), (0, side), (0, 0)]
    if ccw:
        pts = [(y, x) for x, y in pts]
    return [[x0 + x, y0 + y] for x, y in pts]


def _rect(w, h, ccw=False):
    pts = [(0, 0), (w, 0), (w, h), (0, h), (0, 0)]
    if ccw:
        pts = [(0, 0), (0, h), (w, h), (w, 0), (0, 0)]
    return [[x, y] for x, y in pts]


CASES = [
    ("square 5 mm 5 mm/s (committed)", SQUARE, {}),
    ("square 3 mm 3 mm/s", SQUARE, {"points": _square(3 * MM), "speed": 3 * MM}),
    ("square 3 mm 5 mm/s", SQUARE, {"points": _square(3 * MM)}),
    ("square 5 mm 2 mm/s", SQUARE, {"speed": 2 * MM}),
    ("square 5 mm 3 mm/s", SQUARE, {"speed": 3 * MM}),
    ("square 5 mm 4 mm/s", SQUARE, {"speed": 4 * MM}),
    ("square 5 mm 6 mm/s", SQUARE, {"speed": 6 * MM}),
    ("square 5 mm 8 mm/s", SQUARE, {"speed": 8 * MM}),
    ("square 5 mm counter-clockwise", SQUARE, {"points": _square(5 * MM, ccw=True)}),
    ("square 5 mm from (1, 1) mm", SQUARE, {"points": _square(5 * MM, 1 * MM, 1 * MM)}),
    ("square 5 mm from (2.5, 2.5) mm", SQUARE, {"points": _square(5 * MM, 2.5 * MM, 2.5 * MM)}),
    ("square 5 mm, 0.25 s dwells", SQUARE, {"dwell": 0.25}),
    ("square 5 mm, 1 s dwells", SQUARE, {"dwell": 1.0}),
    ("rectangle 4 x 2 mm", SQUARE, {"points": _rect(4 * MM, 2 * MM)}),
    ("rectangle 4 x 2 mm counter-clockwise", SQUARE, {"points": _rect(4 * MM, 2 * MM, ccw=True)}),
    ("rectangle 2 x 4 mm", SQUARE, {"points": _rect(2 * MM, 4 * MM)}),
    ("triangle 4 x 3 mm", SQUARE, {"points": [[0, 0], [4 * MM, 0], [2 * MM, 3 * MM], [0, 0]]}),
    ("diamond 4 mm", SQUARE, {"points": [[0, 0], [2 * MM, 2 * MM], [0, 4 * MM], [-2 * MM, 2 * MM], [0, 0]]}),
    ("raster 4 mm, 1 mm pitch", SQUARE, {"points": [[0, 0], [4 * MM, 0], [4 * MM, 1 * MM], [0, 1 * MM],
                                                     [0, 2 * MM], [4 * MM, 2 * MM]]}),
    ("circle 1 mm 0.5 Hz (committed)", CIRCLE, {}),
    ("circle 2 mm 0.25 Hz", CIRCLE, {"radius": 2 * MM, "frequency": 0.25}),
    ("circle 1 mm 1 Hz", CIRCLE, {"frequency": 1.0}),
]


def _on_both_axes(scn, label: str, params: dict) -> dict:
    """Scenario.with_overrides(axes=...) of ``params`` for controller ``label`` on every axis of ``scn``."""
    return {a: {"controllers": {label: dict(params)}} for a in scn.axes}


def _contour_set_off(scn) -> dict:
    """Scenario.with_overrides(axes=...) that puts every FAT parameter a file's per-axis table sets beyond the
    identified friction (its contour set) back to the FATController default."""
    from pztctl.fat import FAT_PARAMS

    from pztsim.identification import FRICTION_PARAMETERS

    tables = {a: t.get("controllers", {}).get("fat", {}) for a, t in scn.raw["axes"].items()}
    return {a: {"controllers": {"fat": {k: FAT_PARAMS[k].default for k in t if k not in FRICTION_PARAMETERS}}}
            for a, t in tables.items()}


def _variants(scn, pid=None):
    """(name, scenario with only the controllers of that column)."""
    pid_scn = scn.with_overrides(axes=_on_both_axes(scn, "pid-karnopp", pid)) if pid else scn
    yield "pid", pid_scn.only("pid-karnopp")
    yield "defaults", scn.with_overrides(axes=_contour_set_off(scn)).only("fat")
    yield "no release", scn.with_overrides(axes=_on_both_axes(scn, "fat", {"breakaway_release": 0})).only("fat")
    yield "contour set", scn.only("fat")


def _cell(m) -> str:
    s = f"{m['max_contour_error_m'] * 1e6:.2f}"
    rest = m["corner_steady_state_m"]  # the worse axis's
    if rest is not None:
        s += f" (rest {rest * 1e6:.1f})"
    return s


def measure(cases=CASES, backend="plain", pid=None):
    """[(case name, {column: metrics})] for ``cases``; ``pid``: PID parameters to change in its column."""
    out = []
    for name, path, over in cases:
        scn = pztsim.load_scenario(path)
        if over:
            scn = scn.with_overrides(path=over)
        cols = {}
        for col, s in _variants(scn, pid):
            (metrics,) = (r.metrics for r in pztsim.run(s, backend=backend).runs.values())
            cols[col] = metrics
        out.append((name, cols))
    return out


def table(rows) -> str:
    lines = ["| contour | PID-Karnopp | FAT defaults | contour set, no release | contour set (the files) | "
             "contour set / PID |", "|---|---|---|---|---|---|"]
    for name, c in rows:
        ratio = c["contour set"]["max_contour_error_m"] / c["pid"]["max_contour_error_m"]
        lines.append(f"| {name} | " + " | ".join(_cell(c[k]) for k in ("pid", "defaults", "no release",
                                                                         "contour set")) + f" | {ratio:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="cases whose name contains this text")
    ap.add_argument("--backend", choices=("plain", "fmu"), default="plain")
    ap.add_argument("--pid", action="append", default=[], metavar="NAME=VALUE",
                    help="a PID-Karnopp parameter for the PID column, both axes (repeatable)")
    a = ap.parse_args(argv)
    pid = {}
    for item in a.pid:
        name, eq, value = item.partition("=")
        try:
            pid[name] = float(value) if eq else None
        except ValueError:
            pid[name] = None
        if pid[name] is None:
            print(f"--pid {item!r}: expected NAME=NUMBER", file=sys.stderr)
            return 2
    cases = [c for c in CASES if a.only in c[0]]
    if not cases:
        print(f"--only {a.only!r}: no case matches", file=sys.stderr)
        return 2
    try:
        rows = measure(cases, a.backend, pid)
    except pztsim.ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(table(rows))
    new = [c for name, c in rows if "(committed)" not in name]
    e = lambda c, k: c[k]["max_contour_error_m"]  # noqa: E731
    print(f"\non the {len(new)} contours not in the repository: the contour set below the PID on "
          f"{sum(e(c, 'contour set') < e(c, 'pid') for c in new)}, at most half of it on "
          f"{sum(e(c, 'contour set') <= 0.5 * e(c, 'pid') for c in new)}; the FAT defaults below the PID on "
          f"{sum(e(c, 'defaults') < e(c, 'pid') for c in new)}, at most half of it on "
          f"{sum(e(c, 'defaults') <= 0.5 * e(c, 'pid') for c in new)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
