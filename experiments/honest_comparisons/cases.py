"""The case generator, the laws compared and the runner of the honest comparisons (issue #22).

Generated sets, drawn by ``random.Random`` with fixed seeds from one distribution: "tuning" (seed 22001,
what the choices were tried on), "heldout" (seed 22002, measured once the choices were made; its misses
were looked into, which led to f_max's margin, so it is no longer untouched) and "heldout2" (seed 22003,
run only with the final design and its variants).  ``generate`` draws exactly what research22's
research/cases.py drew (the same calls in the same order): the same seeds give the same cases.  Each set has

- 40 mismatch cases: the plant's Coulomb and static friction (Fc_pos, Fs_pos, Fc_neg, Fs_neg) scaled by
  factors in 0.88-0.92 or 1.08-1.12, stratified over the categories together / same / together / opposite
  ("together": one factor for both directions; "same" and "opposite": one factor per direction, on the same
  or on opposite sides of 1); per axis 12 cubic runs (2-8 mm/s, 1-8 mm, 0 -> d -> 0 or 0 -> d1 -> -d2 -> 0,
  from a start drawn in +-10 mm: the friction ripple's phase) and 8 sines (0.3-1 Hz, 0.5-2 mm, 3 cycles);
- 8 repeat cases: 10 cubic moves back and forth (3-8 mm/s, 2-6 mm) with a mismatch, 4 per axis;
- 12 nominal cases: the plant at its preset friction, cubic and sine, 6 of them with 0.1 um rms encoder noise.

Every plant keeps the committed files' friction drift (0.002 /s) and its preset's ripple; the controllers get
their axis's identified friction model (pztsim/models.py), never the plant's truth.  "committed" is the
committed scenario files as they are (the single-axis nominal files also with 0.1 um rms noise).

Laws (``LAWS``): each names a row of the scenario files to start from ("fat" or "pid-karnopp"), a preset of
its controller and parameters on top of the code's defaults:

    fat             the FAT's defaults (basis 2, de_filtered 1, Qf_inv 20, the shared parts)
    fat-frozen      the same with Qf_inv = 0 (the adaptation off)
    pid-fair        the PID's defaults: every non-adaptive part the FAT has
    fat-paper       FATController preset "paper" (Table 1, eq (8) as published)
    pid-paper       PIDController preset "paper" (eqs (7)-(8) as published)
    fat-old         fb5dd79's FAT defaults: basis 1, Qf_inv 10, de_filtered 0, f_vd 0, f_max 1.0 x
    fat-old-frozen  the same with Qf_inv = 0
    pid-old         fb5dd79's PID defaults: friction_velocity 0, stick_gain 0, f_vd 0, f_max 1.0 x

``f_max_factor`` (a law's or ``--fat``/``--pid``'s) sets eq (8)'s f_max to that multiple of the axis's
identified largest static friction, max(Fs_pos, Fs_neg) of its model; without it f_max is the model's,
F_MAX_MARGIN = 1.2 x that, to 6 digits (pztsim/models.py).  ``--fat``/``--pid`` overrides apply to every
FAT/PID law of a run (the frozen twin gets them too).  On a two-axis file a law also gets the file's
per-axis tables of its row, the law's own values over them, less the values that have no effect in the
law's composition (the contour set's c_v under the paper's basis).

Metrics per run (um): "max" the whole run's max |x_ref - x|, "moves" each move's max (pztsim's moves:
cubic moves, or a sine's stretches between reversals), "steady" / "steady_true" the final 0.25 s on the
reading and on x_true, "moving" the max while the reference moves.  Two-axis files: "max" the max contour
error, "moving" the larger axis's max |e|, "steady" / "steady_true" the larger axis's rest error,
"corner_rest" the larger axis's corner rest.  Each run is ``pztsim.run(scenario, backend="plain")``.
"""

from __future__ import annotations

import copy
import random
from dataclasses import dataclass, field
from pathlib import Path

import pztsim
from pztsim.registry import law_class, law_presets
from pztsim.scenario import scenario_from_document

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
UM = 1e-6
FRICTION = ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg")
DRIFT = 0.002  # 1/s, the committed scenarios' friction drift
BASE = {("x", "cubic"): "x_cubic_5mms", ("y", "cubic"): "y_cubic_5mms",
        ("x", "sine"): "x_sine_1mm_0p5hz", ("y", "sine"): "y_sine_1mm_0p5hz"}
SEEDS = {"tuning": 22001, "heldout": 22002, "heldout2": 22003}
FAT, PID = "FATController", "PIDController"


@dataclass(frozen=True)
class Case:
    name: str
    set: str  # "tuning" | "heldout" | "heldout2" | "committed"
    kind: str  # "mismatch" | "repeat" | "nominal" (committed: also "mismatch15", "repeat15")
    axis: str  # "x" | "y" | "xy"
    trajectory: dict = field(default_factory=dict)  # the scenario's [trajectory] table (SI)
    scale: tuple = (1.0, 1.0)  # plant Fc/Fs factors (v > 0, v < 0)
    category: str = "nominal"  # "nominal" | "together" | "same" | "opposite"
    x0: float = 0.0  # start position [m]
    noise: float = 0.0  # encoder noise [m rms]
    seed: int = 0  # noise seed
    scenario: str = ""  # committed cases: the scenario file's stem

    @property
    def traj_kind(self):
        return self.trajectory.get("kind", "cubic")


# --- the generator (research22's, call for call) ------------------------------------------------------------
def _factor(rng):
    lo = rng.random() < 0.5
    return rng.uniform(0.88, 0.92) if lo else rng.uniform(1.08, 1.12)


# the categories in turn (stratified): half "together"; the other half one factor per direction, as many with
# the same sign as with opposite signs (what independent draws per direction give on average)
CATEGORIES = ("together", "same", "together", "opposite")


def _friction(rng, category):
    if category == "together":
        s = _factor(rng)
        return (s, s), category
    sp = _factor(rng)
    sn = _factor(rng)
    if ((sp - 1.0) * (sn - 1.0) > 0.0) != (category == "same"):
        sn = 2.0 - sn  # the other band, the same distance from 1
    return (sp, sn), category


def _cubic(rng, x0, moves=None, speed=None, dist=None):
    v = speed if speed is not None else rng.uniform(2.0, 8.0)
    if moves is None:
        if rng.random() < 0.5:
            d = dist if dist is not None else rng.uniform(1.0, 8.0)
            sign = rng.choice((1.0, -1.0))
            wp = [0.0, sign * d, 0.0]
        else:
            d1, d2 = rng.uniform(1.0, 6.0), rng.uniform(1.0, 6.0)
            wp = [0.0, d1, -d2, 0.0]
    else:
        d = dist if dist is not None else rng.uniform(2.0, 6.0)
        wp = [0.0] + [d, 0.0] * (moves // 2)
    return {"kind": "cubic", "waypoints": [x0 + w * 1e-3 for w in wp], "speed": v * 1e-3, "dwell": 0.5}


def _sine(rng, x0):
    return {"kind": "sine", "amplitude": rng.uniform(0.5, 2.0) * 1e-3, "frequency": rng.uniform(0.3, 1.0),
            "cycles": 3, "offset": x0, "dwell": 0.5}


def _describe(traj):
    if traj["kind"] == "cubic":
        wp = "/".join(f"{(w - traj['waypoints'][0]) * 1e3:.1f}" for w in traj["waypoints"][1:])
        return f"cubic {traj['speed'] * 1e3:.1f}mm/s {wp}mm"
    return f"sine {traj['amplitude'] * 1e3:.2f}mm {traj['frequency']:.2f}Hz"


def generate(set_name: str) -> list[Case]:
    """The cases of one generated set (deterministic: the set's seed)."""
    rng = random.Random(SEEDS[set_name])
    out = []

    def add(kind, axis, traj, scale=(1.0, 1.0), category="nominal", x0=0.0, noise=0.0):
        sc = f"{scale[0]:.3f}/{scale[1]:.3f}" if category != "nominal" else "nominal"
        seed = rng.randrange(1, 2**31 - 1) if noise else 0
        name = f"{set_name[:1]}{len(out):03d} {axis} {_describe(traj)} {sc}" + (f" noise{noise * 1e6:g}um" if noise else "")
        out.append(Case(name, set_name, kind, axis, traj, scale, category, x0, noise, seed))

    for axis in ("x", "y"):
        for i in range(12):
            x0 = rng.uniform(-10.0, 10.0) * 1e-3
            scale, cat = _friction(rng, CATEGORIES[i % 4])
            add("mismatch", axis, _cubic(rng, x0), scale, cat, x0)
        for i in range(8):
            x0 = rng.uniform(-10.0, 10.0) * 1e-3
            scale, cat = _friction(rng, CATEGORIES[i % 4])
            add("mismatch", axis, _sine(rng, x0), scale, cat, x0)
        for i in range(4):
            x0 = rng.uniform(-10.0, 10.0) * 1e-3
            scale, cat = _friction(rng, CATEGORIES[i % 4])
            add("repeat", axis, _cubic(rng, x0, moves=10, speed=rng.uniform(3.0, 8.0)), scale, cat, x0)
        for i in range(6):
            x0 = rng.uniform(-10.0, 10.0) * 1e-3
            traj = _cubic(rng, x0) if i % 2 == 0 else _sine(rng, x0)
            add("nominal", axis, traj, x0=x0, noise=1e-7 if i >= 3 else 0.0)
    return out


# The committed scenario files, run as they are (their own plants and trajectories); the kind says which
# targets apply ("nominal": the nominal-run targets; "mismatch15"/"repeat15": 15 % off, outside the 8-12 % band)
COMMITTED_FILES = {"x_cubic_2mms": "nominal", "x_cubic_5mms": "nominal", "x_sine_1mm_0p5hz": "nominal",
                   "y_cubic_5mms": "nominal", "y_sine_1mm_0p5hz": "nominal", "x_cubic_5mms_jacobi": "nominal",
                   "x_cubic_5mms_friction_high": "mismatch15", "x_cubic_5mms_friction_low": "mismatch15",
                   "x_sine_1mm_0p5hz_friction_low": "mismatch15", "x_repeat_5mm_friction_high": "repeat15"}
XY_FILES = ("xy_square_5mm_5mms", "xy_circle_1mm_0p5hz")


def committed() -> list[Case]:
    out = [Case(stem, "committed", "nominal", "xy", scenario=stem) for stem in XY_FILES]
    for stem, kind in COMMITTED_FILES.items():
        axis = stem[0]
        out.append(Case(stem, "committed", kind, axis, scenario=stem))
        if kind == "nominal" and "jacobi" not in stem:  # the same with 0.1 um rms encoder noise
            out.append(Case(f"{stem} noise0.1um", "committed", kind, axis, noise=1e-7, seed=22, scenario=stem))
    return out


SETS = {"tuning": lambda: generate("tuning"), "heldout": lambda: generate("heldout"),
        "heldout2": lambda: generate("heldout2"), "committed": committed}


# --- the laws -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Law:
    row: str  # the scenario files' row it starts from: "fat" or "pid-karnopp"
    fmu: str
    preset: str | None = None
    parameters: dict = field(default_factory=dict)

    @property
    def kind(self):
        return "fat" if self.fmu == FAT else "pid"


# fb5dd79's defaults of the parameters issue #22 changed, so that "fat-old" / "pid-old" stay that law
OLD_FAT = {"basis": 1, "c_d": 3.0, "Qf_inv": 10.0, "de_filtered": 0, "f_vd": 0.0, "f_max_factor": 1.0}
OLD_PID = {"friction_velocity": 0, "stick_gain": 0.0, "f_vd": 0.0, "f_max_factor": 1.0}
LAWS = {
    "fat": Law("fat", FAT),
    "fat-frozen": Law("fat", FAT, parameters={"Qf_inv": 0.0}),
    "pid-fair": Law("pid-karnopp", PID),
    "fat-paper": Law("fat", FAT, preset="paper"),
    "pid-paper": Law("pid-karnopp", PID, preset="paper"),
    "fat-old": Law("fat", FAT, parameters=dict(OLD_FAT)),
    "fat-old-frozen": Law("fat", FAT, parameters=dict(OLD_FAT, Qf_inv=0.0)),
    "pid-old": Law("pid-karnopp", PID, parameters=dict(OLD_PID)),
}
DEFAULT_LAWS = ("fat", "fat-frozen", "pid-fair")
INTEGER_PARAMETERS = ("basis", "friction_model", "friction_velocity", "de_filtered", "breakaway_release",
                      "delay_compensation")


def law_parameters(name: str, fat_over=None, pid_over=None) -> tuple[Law, dict]:
    """The law and its parameters with the run's overrides (a frozen law stays frozen)."""
    law = LAWS[name]
    params = dict(law.parameters, **((fat_over if law.kind == "fat" else pid_over) or {}))
    if name.endswith("frozen"):
        params["Qf_inv"] = 0.0
    return law, params


def _law_document(base, law: Law, params: dict) -> dict:
    """The scenario document of ``base`` (a Scenario) with one controller: the law on the file's row."""
    doc = copy.deepcopy(base.raw)
    params = dict(params)
    factor = params.pop("f_max_factor", None)
    row = next(c for c in doc["controller"] if c["label"] == law.row)
    entry = {"label": law.row, "fmu": law.fmu, "parameters": {**row.get("parameters", {}), **params}}
    if law.preset:
        entry["preset"] = law.preset
    doc["controller"] = [entry]
    f_max = {a: factor * max(ax.model["Fs_pos"], ax.model["Fs_neg"]) for a, ax in base.axes.items()} \
        if factor is not None else {}
    if not base.two_axes:
        if factor is not None:
            entry["parameters"]["f_max"] = f_max[next(iter(base.axes))]
        return doc
    given = {**(law_presets(law.fmu)[law.preset] if law.preset else {}), **entry["parameters"]}
    for a in base.axes:
        tables = doc["axes"][a].get("controllers", {})
        table = dict(tables.get(law.row, {}))
        table.update({k: v for k, v in params.items() if k in table})  # the law's values over the file's
        if a in f_max:
            table["f_max"] = f_max[a]
        idle = law_class(law.fmu).unused_parameters({**given, **table})
        table = {k: v for k, v in table.items() if k not in idle or k in params}
        doc["axes"][a]["controllers"] = {law.row: table} if table else {}
    return doc


def scenario(case: Case, name: str, fat_over=None, pid_over=None):
    """(the case as a one-controller Scenario for the law ``name``, the label of its run)."""
    law, params = law_parameters(name, fat_over, pid_over)
    stem = case.scenario or BASE[(case.axis, case.traj_kind)]
    path = SCENARIOS / f"{stem}.toml"
    base = pztsim.load_scenario(path)
    scn = scenario_from_document(_law_document(base, law, params), path)
    plant = {}
    if not case.scenario:
        full = base.plant
        plant = {n: full[n] * (case.scale[0] if n.endswith("pos") else case.scale[1]) for n in FRICTION}
        plant.update(offset_drift_rate=DRIFT, x0=case.x0)
    if case.noise:
        plant.update(encoder_noise=case.noise, noise_seed=case.seed)
    trajectory = case.trajectory if not case.scenario else None
    if plant or trajectory:
        scn = scn.with_overrides(plant=plant or None, trajectory=trajectory or None)
    return scn, law.row


def _record(m: dict, two_axes: bool) -> dict:
    """The record of one run (µm): the whole-run metrics are the largest axis's (pztsim/metrics.py); the
    headline of a two-axis run is its contour error."""
    return {"max": (m["max_contour_error_m"] if two_axes else m["max_abs_error_m"]) / UM,
            "moves": [mv["max_abs_error_m"] / UM for mv in m["moves"]] if not two_axes else [0.0, 0.0],
            "steady": m["steady_state_error_m"] / UM, "steady_true": m["steady_state_true_error_m"] / UM,
            "moving": m["max_moving_error_m"] / UM if not two_axes else m["max_abs_error_m"] / UM,
            **({"corner_rest": m["corner_steady_state_m"] / UM if m["corner_steady_state_m"] is not None else None}
               if two_axes else {})}


def run_one(case: Case, name: str, fat_over=None, pid_over=None) -> dict:
    """One case, one law: the record of the module docstring (um)."""
    scn, label = scenario(case, name, fat_over, pid_over)
    r = pztsim.run(scn, backend="plain").runs[label]
    return _record(r.metrics, scn.two_axes)


def _work(args):
    case, name, fat_over, pid_over = args
    try:
        return case.name, name, run_one(case, name, fat_over, pid_over)
    except Exception as exc:  # noqa: BLE001 - a failed run is a cell of the table, recorded with its error
        return case.name, name, {"error": f"{type(exc).__name__}: {exc}"}


def parse_overrides(items) -> dict:
    """["NAME=VALUE", ...] -> {name: value} (Integer parameters as int)."""
    out = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep:
            raise ValueError(f"expected NAME=VALUE, got {item!r}")
        out[k] = int(v) if k in INTEGER_PARAMETERS else float(v)
    return out


def run_set(cases, laws, fat_over=None, pid_over=None, jobs=1) -> dict:
    """{case name: {law: record}} over every case and law; ``jobs`` processes."""
    work = [(c, law, fat_over or {}, pid_over or {}) for c in cases for law in laws]
    if jobs > 1:
        from multiprocessing import Pool

        with Pool(jobs) as pool:
            done = pool.map(_work, work, chunksize=1)
    else:
        done = list(map(_work, work))
    results = {c.name: {} for c in cases}
    for name, law, r in done:
        results[name][law] = r
    return results


def describe_laws(laws) -> dict:
    """The laws of a results file as it records them: {name: [row, preset, parameters]}."""
    return {k: [LAWS[k].row, LAWS[k].preset, dict(LAWS[k].parameters)] for k in laws}


def _rounded(value, digits=4):
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    return value


def results_document(set_name, cases, laws, fat_over, pid_over, results, with_cases=True) -> dict:
    """A results file's content: the set, the laws, the overrides, every case as drawn (``with_cases``; else
    only their names, in "results": ``fill_cases`` draws them again from the set's seed) and the records (um,
    to 1e-4 um: far below the encoder's 0.1 um, and small files)."""
    from dataclasses import asdict

    doc = {"set": set_name, "laws": describe_laws(laws), "fat_overrides": fat_over, "pid_overrides": pid_over}
    if with_cases:
        doc["cases"] = {c.name: asdict(c) for c in cases}
    doc["results"] = _rounded(results)
    return doc


def fill_cases(doc: dict) -> dict:
    """A results document without its "cases": the set's cases drawn again (ValueError if the names differ)."""
    if "cases" not in doc:
        from dataclasses import asdict
        import json

        drawn = {c.name: json.loads(json.dumps(asdict(c))) for c in SETS[doc["set"]]()}
        missing = [n for n in doc["results"] if n not in drawn]
        if missing:
            raise ValueError(f"results of set {doc['set']!r}: cases the generator does not draw: {missing[:3]}")
        doc["cases"] = {n: drawn[n] for n in doc["results"]}
    return doc


def write_results(path: Path, doc: dict) -> None:
    """The document as JSON, one line per case in "cases" and in "results" (small diffs between runs)."""
    import json

    def block(key):
        rows = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v, separators=(',', ':'))}" for k, v in doc[key].items())
        return f" {json.dumps(key)}: {{\n{rows}\n }}"

    head = [f" {json.dumps(k)}: {json.dumps(doc[k])}" for k in ("set", "laws", "fat_overrides", "pid_overrides")]
    blocks = [block(k) for k in ("cases", "results") if k in doc]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("{\n" + ",\n".join([*head, *blocks]) + "\n}\n")
