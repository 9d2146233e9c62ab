"""Measure the FAT targets of issue #10 on the plain classes (the master's feedthrough loop).

    python -m experiments.fat_targets                 # every case, table on stdout
    python -m experiments.fat_targets --only repeat   # cases whose name contains "repeat"
    python -m experiments.fat_targets --fat Q11=3e6   # override FAT parameters of the new design (experiments)
    python -m experiments.fat_targets --fat stick_gain=0.1 --pid stick_gain=0.1   # ... and of the PID
    python -m experiments.fat_targets --jobs 2 --json out.json

Each case is run with the Karnopp PID ("pid"), the FAT with the paper's basis ("paper": basis = 0, Table 1
and the old defaults) and the FAT with the default basis ("new": the FATLaw defaults), every controller
with its axis's identified friction model (the committed scenarios' parameters).  Each run is
``pztsim.run(scenario, backend="plain")``: the master's one loop over the FMUs' own components, which
gives the same numbers as the co-simulation through the FMUs; the metrics are pztsim.metrics'
(e = x_ref - encoder reading).  "moving" is the max |e| while the reference moves; for the repeated
moves it is given for the first and the last move ("m1 > m12"); "steady" is the max |e| over the final
0.25 s.

Cases: the committed scenarios (loaded from scenarios/*.toml, so the numbers are theirs) and cases that
are not in the repository: other mismatches (+-10 %, +-15 %, one direction high and the other low),
speeds, waypoints, a faster sine, the y axis at +-5 %, viscous x2, mass x1.5, drift 0.02/s, and the
plant without driver damping and droop (Kfv = 0, v_max = 0, sigma2 = the paper's total 10.8 / 19 N s/m:
the same steady-state curve, other dynamics).  The "target" column says which of the
issue's targets the case carries and whether the new FAT meets it.  Quoted in docs/controllers.md (the
FAT's cases and their targets, the sensitivity of each parameter, stick_gain, the single-axis cost).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import pztsim
from pztctl.trajectory import CubicTrajectory, SineTrajectory
from pztsim.registry import law_presets
from pztsim.scenario import load_toml, scenario_from_document
from pztstage_model.presets import PRESETS

ROOT = Path(__file__).resolve().parents[1]

UM = 1e-6
STEP = 0.0025
DRIFT = 0.002  # the committed scenarios' friction drift (1/s)
FRICTION = ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg")
PAPER_FAT = law_presets("FATController")["paper"]  # Table 1's law, the preset of the rows fat-paper


def _axis_models():
    """Controller parameters per axis: the committed cubic scenarios' (each axis's identified model)."""
    out = {}
    for axis in ("x", "y"):
        doc = tomllib.loads((ROOT / "scenarios" / f"{axis}_cubic_5mms.toml").read_text())
        by = {c["label"]: dict(c.get("parameters", {})) for c in doc["controller"]}
        out[axis] = {"pid": by["pid-karnopp"], "fat": by["fat"]}
    return out


AXIS_MODELS = _axis_models()


@dataclass
class Case:
    name: str
    axis: str
    traj: tuple  # ("cubic", waypoints, speed, dwell) or ("sine", amplitude, frequency, cycles, dwell)
    scale: tuple = (1.0, 1.0)  # plant friction Fc/Fs multipliers (v > 0, v < 0)
    plant: dict = field(default_factory=dict)  # further plant overrides
    target: str = ""  # "moving:<max um>:<max ratio to PID>", "repeat", "nominal:<max um>", "" (none)
    scenario: str = ""  # a committed scenario file this case reproduces

    def plant_parameters(self):
        if self.scenario:  # a committed scenario: its own plant table, exactly
            from pztsim.scenario import load_scenario

            return dict(load_scenario(ROOT / "scenarios" / f"{self.scenario}.toml").plant)
        p = dict(PRESETS[self.axis])
        p["offset_drift_rate"] = DRIFT
        for name in FRICTION:
            p[name] = p[name] * (self.scale[0] if name.endswith("pos") else self.scale[1])
        p.update(self.plant)
        return p

    def trajectory(self):
        if self.traj[0] == "cubic":
            return CubicTrajectory(*self.traj[1:])
        return SineTrajectory(self.traj[1], self.traj[2], self.traj[3], 0.0, self.traj[4])


def cubic(waypoints_mm, speed_mms, dwell=0.5):
    return ("cubic", [w * 1e-3 for w in waypoints_mm], speed_mms * 1e-3, dwell)


def sine(amp_mm, freq, cycles=3, dwell=0.5):
    return ("sine", amp_mm * 1e-3, freq, cycles, dwell)


REPEAT = cubic([0.0] + [5.0, 0.0] * 6, 5.0)  # 12 moves 0 -> 5 mm -> 0 -> ... at 5 mm/s
# the same steady-state friction curve without the driver's damping and droop: all of it in sigma2 (the
# paper's identified sigma2 is the total, Section III); x only (the cases that use it are x cases)
NO_DROOP = {"Kfv": 0.0, "v_max": 0.0, "sigma2_pos": 10.8, "sigma2_neg": 19.0}
COMMITTED = {("x cubic 5mm/s", "x1.15"): "x_cubic_5mms_friction_high",
             ("x cubic 5mm/s", "x0.85"): "x_cubic_5mms_friction_low",
             ("x sine 1mm 0.5Hz", "x0.85"): "x_sine_1mm_0p5hz_friction_low",
             ("x repeat 12x5mm", "x1.15"): "x_repeat_5mm_friction_high"}


def cases():
    c = []
    # committed nominal scenarios: no worse than the paper's law to the encoder's 0.1 um (x, as tests/test_scenarios.py),
    # no more than 1 um worse (y)
    c += [Case("x_cubic_2mms", "x", cubic([0, 5, 0], 2), target="nominal:0.1", scenario="x_cubic_2mms"),
          Case("x_cubic_5mms", "x", cubic([0, 5, 0], 5), target="nominal:0.1", scenario="x_cubic_5mms"),
          Case("x_sine_1mm_0p5hz", "x", sine(1, 0.5), target="nominal:0.1", scenario="x_sine_1mm_0p5hz"),
          Case("y_cubic_5mms", "y", cubic([0, 5, 0], 5), target="nominal:1", scenario="y_cubic_5mms"),
          Case("y_sine_1mm_0p5hz", "y", sine(1, 0.5), target="nominal:1", scenario="y_sine_1mm_0p5hz")]
    # x axis, Coulomb/static mismatch (committed: x1.15 / x0.85 cubic 5 mm/s, x0.85 sine; the rest unseen)
    for variant, extra in (("", {}), (" nodroop", NO_DROOP)):
        for label, scale in (("x1.15", (1.15, 1.15)), ("x0.85", (0.85, 0.85)), ("x1.10", (1.10, 1.10)),
                             ("x0.90", (0.90, 0.90)), ("+15/-15", (1.15, 0.85)), ("-15/+15", (0.85, 1.15))):
            strict = abs(scale[0] - 1.0) >= 0.149 and abs(scale[1] - 1.0) >= 0.149
            for tname, traj, target in (("x cubic 5mm/s", cubic([0, 5, 0], 5), "moving:18:0.75"),
                                        ("x cubic 2mm/s", cubic([0, 5, 0], 2), "moving::1.0"),
                                        ("x cubic 3mm/s", cubic([0, 5, 0], 3), "moving:18:1.0"),
                                        ("x cubic 8mm/s", cubic([0, 5, 0], 8), "moving:18:0.75"),
                                        ("x wp 0>2>-3>0 5mm/s", cubic([0, 2, -3, 0], 5), "moving:18:0.75"),
                                        ("x sine 1mm 0.5Hz", sine(1, 0.5), "moving:18:0.75"),
                                        ("x sine 0.5mm 1Hz", sine(0.5, 1.0), "moving:18:0.75")):
                if variant and tname not in ("x cubic 5mm/s", "x sine 1mm 0.5Hz", "x cubic 2mm/s"):
                    continue
                if not strict:
                    target = "moving:18:" + target.split(":")[2]
                committed = "" if variant else COMMITTED.get((tname, label), "")
                c.append(Case(f"{tname} {label}{variant}", "x", traj, scale, dict(extra), target, committed))
    # y axis, +-5 %
    for label, scale in (("x1.05", (1.05, 1.05)), ("x0.95", (0.95, 0.95)), ("+5/-5", (1.05, 0.95))):
        for tname, traj in (("y cubic 5mm/s", cubic([0, 5, 0], 5)), ("y sine 1mm 0.5Hz", sine(1, 0.5)),
                            ("y cubic 2mm/s", cubic([0, 5, 0], 2))):
            c.append(Case(f"{tname} {label}", "y", traj, scale, {}, "moving::0.75"))
    # other model errors (x axis): FAT <= 12 um and <= 0.6 x PID
    x = PRESETS["x"]
    others = (("viscous x2", {"sigma2_pos": 2 * x["sigma2_pos"], "sigma2_neg": 2 * x["sigma2_neg"]}),
              ("mass x1.5", {"M": 1.5 * x["M"]}),
              ("drift 0.02/s", {"offset_drift_rate": 0.02}))
    for variant, extra in (("", {}), (" nodroop", NO_DROOP)):
        for label, over in others:
            for tname, traj in (("x cubic 5mm/s", cubic([0, 5, 0], 5)), ("x sine 1mm 0.5Hz", sine(1, 0.5))):
                c.append(Case(f"{tname} {label}{variant}", "x", traj, (1.0, 1.0), dict(over, **extra),
                              "moving:12:0.6"))
    # 12 repeated moves: move 12 <= 0.5 x move 1 and <= 6 um
    for variant, extra in (("", {}), (" nodroop", NO_DROOP)):
        for label, scale in (("x1.15", (1.15, 1.15)), ("x0.85", (0.85, 0.85)), ("+15/-15", (1.15, 0.85))):
            committed = "" if variant else COMMITTED.get(("x repeat 12x5mm", label), "")
            c.append(Case(f"x repeat 12x5mm {label}{variant}", "x", REPEAT, scale, dict(extra), "repeat", committed))
    return c


def scenario(case: Case, label: str, params: dict):
    """The case as a validated one-controller scenario (PIDController for "pid", else FATController)."""
    if case.scenario:
        doc = load_toml(ROOT / "scenarios" / f"{case.scenario}.toml")
        path = ROOT / "scenarios" / f"{case.scenario}.toml"
    else:
        path = ROOT / "scenarios" / f"{case.axis}_cubic_5mms.toml"
        doc = {"name": "case", "run": {"step": STEP}}
    doc = dict(doc, plant=dict(case.plant_parameters(), preset=case.axis))
    if not case.scenario:
        if case.traj[0] == "cubic":
            doc["trajectory"] = {"kind": "cubic", "waypoints": case.traj[1], "speed": case.traj[2],
                                 "dwell": case.traj[3]}
        else:
            doc["trajectory"] = {"kind": "sine", "amplitude": case.traj[1], "frequency": case.traj[2],
                                 "cycles": case.traj[3], "dwell": case.traj[4]}
    doc["controller"] = [{"label": label, "fmu": "PIDController" if label == "pid" else "FATController",
                          "parameters": params}]
    return scenario_from_document(doc, path)


def run(case: Case, label: str, params: dict):
    """One controller on the case, through the master's plain back end; what the verdicts need."""
    r = pztsim.run(scenario(case, label, params), backend="plain").runs[label]
    m = r.metrics
    out = {"moving_um": m["max_moving_error_m"] / UM, "steady_um": m["steady_state_error_m"] / UM}
    if case.traj[0] == "cubic":
        (axis,) = r.axes
        t, e = r.data["time"], np.abs(r.column(axis, "x_ref") - r.column(axis, "x"))
        out["moves_um"] = [float(e[(t >= ts) & (t < ts + T)].max()) / UM for ts, T, _, _ in
                           case.trajectory().segments]
    return out


def laws(axis, fat_overrides, pid_overrides=None):
    models = AXIS_MODELS[axis]
    return {"pid": models["pid"] | (pid_overrides or {}), "paper": models["fat"] | PAPER_FAT,
            "new": models["fat"] | fat_overrides}


def measure(args):
    case, fat_overrides, pid_overrides = args
    return case.name, {k: run(case, k, params) for k, params in laws(case.axis, fat_overrides, pid_overrides).items()}


def _overrides(items):
    out = {}
    for item in items:
        k, v = item.split("=", 1)
        out[k] = int(v) if k in ("basis", "friction_model", "friction_velocity", "de_filtered") else float(v)
    return out


def verdict(case, r):
    """(text, ok) for the case's target, judged on the new FAT."""
    new, pid = r["new"], r["pid"]
    ok_ss = new["steady_um"] <= 0.3
    if case.target.startswith("nominal"):  # against the paper preset (today's law), measured here
        slack = float(case.target.split(":")[1])
        limit = r["paper"]["moving_um"] + slack
        ok = new["moving_um"] <= limit + 1e-9 and ok_ss
        return f"<= paper + {slack:g}", ok
    if case.target.startswith("moving"):
        _, um, ratio = case.target.split(":")
        ok = new["moving_um"] <= float(ratio) * pid["moving_um"] + 1e-12 and ok_ss
        text = f"<= {float(ratio):g} pid"
        if um:
            ok = ok and new["moving_um"] <= float(um)
            text = f"<= {um}, " + text
        return text, ok
    if case.target == "repeat":
        m1, m12 = new["moves_um"][0], new["moves_um"][-1]
        return "m12 <= 0.5 m1, 6", (m12 <= 0.5 * m1 and m12 <= 6.0 and ok_ss)
    return "", True


def fmt(r, repeat):
    if repeat:
        return f"{r['moves_um'][0]:5.1f} > {r['moves_um'][-1]:4.1f}"
    return f"{r['moving_um']:6.2f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", default=[], help="run the cases whose name contains this")
    ap.add_argument("--fat", action="append", default=[], help="NAME=VALUE override of the new FAT (experiments)")
    ap.add_argument("--pid", action="append", default=[],
                    help="NAME=VALUE override of the Karnopp PID (e.g. the shared friction-estimate parameters)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--summary", action="store_true", help="print only the count and the cases that miss")
    a = ap.parse_args(argv)
    over, pid_over = _overrides(a.fat), _overrides(a.pid)
    todo = [c for c in cases() if not a.only or any(s in c.name for s in a.only)]
    work = [(c, over, pid_over) for c in todo]
    if a.jobs > 1:
        from multiprocessing import Pool

        with Pool(a.jobs) as pool:
            results = dict(pool.map(measure, work))
    else:
        results = dict(map(measure, work))
    out = [] if a.summary else None
    if not a.summary:
        print("| case | PID-Karnopp um | FAT paper um | FAT new um | steady um (pid / paper / new) | target | met |")
        print("|---|---|---|---|---|---|---|")
    failed = 0
    for c in todo:
        r = results[c.name]
        rep = c.target == "repeat"
        text, ok = verdict(c, r)
        failed += not ok
        ss = " / ".join(f"{r[k]['steady_um']:.2f}" for k in ("pid", "paper", "new"))
        name = f"{c.name} (`{c.scenario}`)" if c.scenario and c.scenario != c.name else c.name
        if a.summary:
            if not ok:
                out.append(f"{c.name}: {fmt(r['new'], rep).strip()} (pid {fmt(r['pid'], rep).strip()}, "
                           f"steady {r['new']['steady_um']:.1f})")
            continue
        print(f"| {name} | {fmt(r['pid'], rep)} | {fmt(r['paper'], rep)} | {fmt(r['new'], rep)} | {ss} | "
              f"{text} | {'yes' if ok else '**no**'} |")
    print(f"{'' if a.summary else chr(10)}{len(todo) - failed} of {len(todo)} cases meet their target (new FAT); "
          f"FAT overrides: {over or 'none (defaults)'}" + (f"; PID overrides: {pid_over}" if pid_over else ""))
    if a.summary:
        print("  misses: " + "; ".join(out))
    if a.json:
        a.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
