"""What each FMU's FMI Cross-Check test feeds it, what it records, and within what the result must agree.

One case per project FMU (pztsim/registry.py).  Every FMU runs with its default parameters (an importer
in the Cross-Check sets none) from 0 to its DefaultExperiment's stop time (2 s) at its DefaultExperiment's
step (2.5 ms, 800 communication steps; fmpy's cross-check takes the step from the FMU, not from the
``_ref.opt``).

Inputs (``inputs(name)`` -> {variable: values u[k] held over the step [t_k, t_k+1)}):
  - PZTStage: a voltage staircase that sticks (0.4 V < the static friction 0.68 N / Kf), slips (0.8 V),
    stops (0.3 V, below the Coulomb level), reverses (-1.0 V), stops again (-0.5 V) and rests (0 V).
  - FATController, PIDController: what the controller saw in the committed scenario
    scenarios/x_cubic_5mms.toml (labels ``fat`` and ``pid-karnopp``, both at the FMUs' defaults), the first
    move 0 -> 5 mm and its dwell (0 to 2 s), with the controller at its FMU defaults (not the scenario's
    identified friction, which the Cross-Check could not set): the encoder reading x and the reference x_ref,
    v_ref, a_ref at every communication point.
  - TrajectoryGenerator, PathGenerator: none (they have no inputs).

Tolerances (``TOLERANCES``, absolute, SI) come from each quantity's own uncertainty; each entry says why.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..registry import FMUS

STOP = 2.0  # s, the DefaultExperiment's stopTime (pztsim/fmu/model_description.py)
STEP = 0.0025  # s, the DefaultExperiment's stepSize
N_STEPS = 800
Q = 1e-7  # m, the plant's encoder quantum (its default encoder_resolution)

# (start time [s], voltage [V]) of the plant's staircase; every change falls on a communication point
PLANT_STAIRS = ((0.0, 0.0), (0.1, 0.4), (0.3, 0.8), (0.6, 0.3), (0.9, -1.0), (1.4, -0.5), (1.6, 0.0))
CONTROLLER_LABELS = {"FATController": "fat", "PIDController": "pid-karnopp"}
LOOP_SCENARIO = "x_cubic_5mms.toml"

# what the reference records (<= 10 variables, as the rules recommend) and the tolerance of each
_X_TRUE = (5e-9, "5 nm: the plant's own integration error (Dormand-Prince at its default rtol 1e-9): on this "
                 "staircase the reference is 2.4 nm from an independent Radau solution of the equations (rtol 1e-10, "
                 "tests/test_cross_check.py), the largest at the -1.0 V reversal; 1/20 of the encoder quantum "
                 "(docs/plant.md: 0.5 nm on a smooth command, 10 nm required)")
TOLERANCES = {
    "PZTStage": {
        "x": (Q + _X_TRUE[0], "one encoder count (0.1 um, the quantization step) plus x_true's 5 nm: where x_true "
                              "sits within its error of a count's edge, either count is right"),
        "x_true": _X_TRUE,
        "z": (1e-9, "1 nm: the bristle deflection (up to 3.3 um) is integrated with the position; 0.05 nm from "
                    "Radau on this input"),
        "v": (1e-6, "1 um/s: the velocity's integration error (0.13 um/s from Radau on this input); the slide "
                    "slips at 17-20 mm/s and the Stribeck velocity is 0.1 mm/s"),
        "F_friction": (1e-3, "1 mN: sigma0 (2e5 N/m) times z's 1 nm is 0.2 mN, plus sigma1 times v's error "
                             "(12 uN from Radau on this input); 0.16 % of the Coulomb level 0.61 N"),
    },
    "FATController": {
        "u": (1e-3, "1 mV: one encoder count of x_meas moves u by k0 / Kc x 0.1 um = 0.8 mV through the position "
                    "gain and by k1 / Kc x 40 um/s = 0.16 mV through the velocity estimate (a count over a step); "
                    "below that the command cannot be resolved by the measurement it answers"),
        "e": (1e-9, "1 nm: e = x_ref - x_meas of the inputs, exact up to rounding; 1/100 of a count"),
        "F_hat": (1e-3, "1 mN, as the plant's friction force"),
        "f_hat": (1e-3, "1 mN, a force of the same law"),
    },
    "PIDController": {},  # filled below: the same quantities as FATController's
    "TrajectoryGenerator": {
        "x_ref": (1e-9, "1 nm: 1/100 of the encoder quantum; time rounding moves it by 5 mm/s x 1e-15 s"),
        "v_ref": (1e-7, "0.1 um/s: 1/50 000 of the move's 5 mm/s average speed, far above what time rounding "
                        "changes"),
        "a_ref": (1e-5, "1e-5 m/s2: 0.03 % of the move's peak acceleration 0.03 m/s2"),
        "moving": (0.5, "a 0/1 flag: it must be the same value"),
    },
    "PathGenerator": {},  # filled below
}
TOLERANCES["PIDController"] = {k: v for k, v in TOLERANCES["FATController"].items() if k != "f_hat"}
TOLERANCES["PIDController"]["u"] = (2e-3, "2 mV: one encoder count of x_meas moves u by Kp / Kc x 0.1 um = 1 mV "
                                          "through the position gain, and by KD / Kc x 40 um/s = 0.3 mV through "
                                          "the velocity estimate (a count over a step)")
_GEN = TOLERANCES["TrajectoryGenerator"]
TOLERANCES["PathGenerator"] = {"x_ref": _GEN["x_ref"], "vx_ref": _GEN["v_ref"], "ax_ref": _GEN["a_ref"],
                               "y_ref": _GEN["x_ref"], "vy_ref": _GEN["v_ref"], "ay_ref": _GEN["a_ref"],
                               "moving": _GEN["moving"]}

WHAT_IT_SHOWS = {
    "PZTStage": "The plant alone, driven by a voltage staircase: at 0.4 V it sticks (the force stays below the static "
                "friction; the bristles deflect by a few micrometres of presliding), at 0.8 V it breaks away and slips, "
                "at 0.3 V it stops and sticks again (below the Coulomb level), at -1.0 V it reverses, at -0.5 V it "
                "stops, then rests at 0 V.  LuGre friction per direction, the driver's damping and droop, the "
                "position-dependent friction ripple and the 0.1 um encoder (x) are all exercised.",
    "FATController": "The FAT controller (adaptive friction compensation, Lyapunov-based update) in open loop: its "
                     "inputs are what it saw in the closed loop of scenarios/x_cubic_5mms.toml (label fat, with the "
                     "FMU's default parameters) during the first move 0 -> 5 mm and the dwell after it.",
    "PIDController": "The model-based PID with Karnopp-modified LuGre friction compensation (eq 8) in open loop: its "
                     "inputs are what it saw in the closed loop of scenarios/x_cubic_5mms.toml (label pid-karnopp, "
                     "with the FMU's default parameters) during the first move 0 -> 5 mm and the dwell after it.",
    "TrajectoryGenerator": "The reference generator at its defaults: a 0.5 s dwell, a cubic move 0 -> 5 mm at 5 mm/s "
                           "(eqs 16-19, 1 s) and a 0.5 s dwell.  No inputs.",
    "PathGenerator": "The two-axis path generator at its defaults: a 0.5 s dwell, then a circle of 1 mm radius at "
                     "0.5 Hz (started and stopped smoothly), cut at 2 s.  No inputs.",
}


def plant_inputs() -> dict:
    t = np.arange(N_STEPS + 1) * STEP
    k = np.arange(N_STEPS + 1)
    u = np.zeros(N_STEPS + 1)
    for start, volts in PLANT_STAIRS:
        u[k >= round(start / STEP)] = volts
    return {"u": u, "F_ext": np.zeros_like(t)}


def closed_loop(name: str, fmu_dir: Path | None = None):
    """The committed closed loop whose inputs the controller ``name`` replays: scenarios/x_cubic_5mms.toml
    (label fat or pid-karnopp) to STOP, run by pztsim's master with the controller at its FMU defaults:
    {quantity: its N_STEPS + 1 samples} of time, x (the encoder reading), x_ref, v_ref, a_ref and the
    controller's outputs (u, e, F_hat, f_hat where it has them)."""
    from ..fmu.sources import project_file
    from ..registry import component_class
    from ..runner import run
    from ..scenario import load_scenario

    label = CONTROLLER_LABELS[name]
    scn = load_scenario(project_file(f"scenarios/{LOOP_SCENARIO}")).only(label)
    # the scenario gives the controller the identified friction (data/identified/); the Cross-Check runs the
    # FMU at its defaults, so the loop runs the controller at its defaults too
    defaults = component_class(name)().params
    given = {p for axis in scn.controllers[0].parameters.values() for p in axis}
    scn = scn.with_overrides(run={"stop": STOP}, controllers={label: {p: defaults[p] for p in sorted(given)}})
    result = run(scn, fmu_dir=fmu_dir).runs[label]
    axis = result.axes[0]
    data = {"time": result.data["time"]}
    for q in ("x", "x_ref", "v_ref", "a_ref", *TOLERANCES[name]):
        data[q] = result.column(axis, q)
    if len(data["time"]) != N_STEPS + 1 or abs(data["time"][-1] - STOP) > 1e-9:
        raise RuntimeError(f"{LOOP_SCENARIO}/{label}: expected {N_STEPS + 1} samples to {STOP} s, "
                           f"got {len(data['time'])}")
    return data


def controller_inputs(name: str, fmu_dir: Path | None = None) -> dict:
    """The inputs the controller ``name`` saw in the committed closed loop (at its FMU defaults)."""
    data = closed_loop(name, fmu_dir)
    return {"x_meas": data["x"], "x_ref": data["x_ref"], "v_ref": data["v_ref"], "a_ref": data["a_ref"]}


# s: how far an importer's time may be off a communication point by rounding (a running sum of 800 steps of
# 2.5 ms is 2 s - 3.2e-14 s; docs/other_tools.md "The same result in every FMI host"), with margin
ROUNDING = 1e-12


def generator_events(name: str, times: np.ndarray, delta: float = ROUNDING) -> dict:
    """{output: [times]} where the generator's output jumps at a communication point: its value just before
    (t - delta) and just after (t + delta) differ by more than the tolerance.  There an importer whose time is
    off by a rounding could see either side; both are right.  (The generators put a move's start and end on the
    communication point within 1 ns of it, pztctl/trajectory.py EVENT_TOLERANCE: none is expected.)"""
    from ..registry import component_class

    comp = component_class(name)()
    ref = comp._make()
    names = comp.REFERENCE
    events = {}
    for t in times:
        lo, hi = ref(t - delta), ref(t + delta)
        for i, n in enumerate(names):
            if abs(lo[i] - hi[i]) > TOLERANCES[name][n][0]:
                events.setdefault(n, []).append(float(t))
        if ref.moving(t - delta) != ref.moving(t + delta):
            events.setdefault("moving", []).append(float(t))
    return events


# outputs recorded in the reference but not compared within a tolerance (fmpy's cross-check reads every output
# from the reference): the plant's integrator substep count is its work, not a result
UNCOMPARED = {"PZTStage": ("substeps",)}


def outputs(name: str) -> list[str]:
    """The reference's columns: the compared outputs, then the uncompared ones."""
    return [*TOLERANCES[name], *UNCOMPARED.get(name, ())]


assert set(TOLERANCES) == set(FMUS), "a cross-check case for every project FMU"
