"""The [identify] table of an identification file: the plan, its defaults and its checks.

FILE is a TOML file with a ``[plant]`` table (``preset`` and any PZTStage parameter: the plant's truth)
and an optional ``[identify]`` table (the plan, every key optional, SI):

    speeds            list of constant speeds [m/s], each run in both directions
                      (default: DEFAULT_SPEEDS, 16 decimal literals 0.1 .. 20 mm/s, about log-spaced)
    settle            s at each speed before the averaging window opens (default 0.5)
    settle_distance   m the stage must also have covered before the window opens (default 40 um)
    average           s of the averaging window (default 1.5)
    Kp                V/(m/s), proportional gain of the PI velocity loop (default 40 * M / 0.1425 kg)
    Ki                V/m, integral gain of the PI velocity loop (default 1.2e4 * M / 0.1425 kg)
    window            encoder samples of the velocity difference fed back (default 1)
    positions         list of start positions [m] of the sweep over all speeds (default: 4 positions
                      spread over the middle 80 % of the travel); the fit uses each speed's mean over them
    steady_tolerance  relative spread of the command and relative speed error over the window above which a
                      point is "unsteady" and left out of the fit (default 0.005)
    dead_zone_positions   list of positions [m] of the break-away ramps ([] = none; default: 8 positions
                      spread over the middle 80 % of the travel)
    dead_zone_rate    V/s of the slow voltage ramp from 0 (default 0.2)
    dead_zone_criterion   m the encoder must have left the start by (default 10 um, as presets.py argues)
    creep_range       m of the ramp's creep, from its start, fitted with the LuGre presliding law to give
                      the static friction Fs and sigma0 (default 7 um, about two presliding lengths Fs/sigma0 on both presets; at most the
                      dead-zone criterion)

Other tables of a scenario file ([run], [trajectory], [[controller]]) are ignored, so a paper scenario
can be identified as it is.  Every problem raises ScenarioError naming the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fmu_common import paper

from ..checks import Checker
from ..errors import ScenarioError
from ..units import MM, UM

H = paper.SAMPLE_TIME  # 400 Hz, the paper's PC controller
M_REF = paper.FAT_TABLE1["m"]  # kg: the default gains are tuned for this mass and scale with M
# Decimal literals (not np.geomspace): the plan, and so the run, is the same on every CPU and numpy build.
# About 16 log-spaced speeds from 0.1 to 20 mm/s, three significant digits.
DEFAULT_SPEEDS = (0.0001, 0.000142, 0.000203, 0.000289, 0.000411, 0.000585, 0.000833, 0.00119, 0.00169,
                  0.0024, 0.00342, 0.00487, 0.00693, 0.00987, 0.014, 0.02)
TRAVEL_MARGIN = 2.0 * MM  # m kept free at each travel limit
DIRECTIONS = ("pos", "neg")
SIGN = {"pos": 1.0, "neg": -1.0}
MAX_RAMP_S = 600.0  # s: the longest dead-zone ramp (and velocity window) a plan may ask for
MAX_SEGMENT_S = 600.0  # s: the longest constant-speed segment (settle + average); the defaults' is 2 s
MAX_PLAN_S = 7200.0  # s simulated: every constant-speed segment of the plan together; the defaults' 256 s
KEYS = ("speeds", "settle", "settle_distance", "average", "Kp", "Ki", "window", "positions", "steady_tolerance",
        "dead_zone_positions", "dead_zone_rate", "dead_zone_criterion", "creep_range")


@dataclass(frozen=True)
class Plan:
    speeds: tuple  # m/s, magnitudes, ascending
    settle: float  # s
    settle_distance: float  # m
    average: float  # s
    Kp: float  # V/(m/s)
    Ki: float  # V/m
    window: int  # samples
    positions: tuple  # m, where each sweep over all speeds starts
    steady_tolerance: float  # 1
    dead_zone_positions: tuple  # m
    dead_zone_rate: float  # V/s
    dead_zone_criterion: float  # m
    creep_range: float  # m

    def settle_steps(self, speed: float) -> int:
        """Samples before the window opens: settle s, and at least settle_distance m of travel."""
        return int(round(max(self.settle, self.settle_distance / speed) / H))

    @property
    def average_steps(self) -> int:
        return int(round(self.average / H))

    def segment_length(self, speed: float) -> float:
        """m covered by one constant-speed segment (settle + average)."""
        return speed * (self.settle_steps(speed) + self.average_steps) * H

    @property
    def n_tasks(self) -> int:
        """Units of progress: one per ramp and one per constant-speed run."""
        return 2 * len(self.dead_zone_positions) + 2 * len(self.speeds) * len(self.positions)


@dataclass(frozen=True)
class Job:
    """A validated identification request: the file, its name, the plant's truth and the plan."""

    path: Path
    name: str
    preset: str
    plant: dict
    overrides: dict
    plan: Plan


def _spread(lo: float, hi: float, n: int) -> tuple:
    """n positions evenly from lo to hi (n >= 2), as plain floats."""
    return tuple(lo + (hi - lo) * i / (n - 1) for i in range(n))


def load_job(path) -> Job:
    """Read and validate FILE's [plant] and [identify]; raise ScenarioError naming file and key."""
    from pztstage_model.model import ParameterError, validate_parameters

    from ..checks import load_toml
    from ..scenario import plant_parameters

    path = Path(path)
    doc = load_toml(path)
    name = Checker(path).name(doc.get("name", path.stem), "name")
    if "axes" in doc or "path" in doc:  # an X-Y file: its plants are [axes.x.plant] / [axes.y.plant], not [plant]
        raise ScenarioError(f"{path}: expected a one-axis scenario with a [plant] to identify (this one has "
                            "[axes]/[path]: identify each axis from a file of its own, as data/identify/*.toml)")
    preset, plant, overrides = plant_parameters(doc, path)
    try:
        validate_parameters(plant)
    except ParameterError as exc:
        raise ScenarioError(f"{path}: [plant] {exc}") from None
    table = Checker(path).table(doc, "identify")
    Checker(path, "[identify] ").keys(table, KEYS)
    return Job(path, name, preset, plant, overrides, make_plan(path, table, plant))


def make_plan(path, table: dict, plant: dict) -> Plan:
    """The plan of ``table`` with defaults filled in, checked against the plant (ScenarioError)."""
    c = Checker(path, "[identify] ")
    scale = plant["M"] / M_REF
    speeds = c.number_list(table, "speeds", DEFAULT_SPEEDS)
    if len(speeds) < 5:
        c.fail("speeds", "at least 5 speeds (eq 5 has 4 parameters per direction, and the fit needs one point "
               "more)", list(speeds))
    for v in speeds:
        if not v > 0:
            c.fail("speeds", "speeds > 0 m/s (each is run in both directions)", v)
    if len(set(speeds)) != len(speeds):
        c.fail("speeds", "distinct speeds", list(speeds))
    speeds = tuple(sorted(speeds))
    v_max = plant["v_max"]
    if v_max > 0 and speeds[-1] >= 0.5 * v_max:
        c.fail("speeds", f"speeds below half the plant's droop speed v_max = {v_max!r} m/s (the drive force "
               "vanishes at v_max)", speeds[-1])
    for d in DIRECTIONS:  # the command the fastest speed needs, from the plant's steady state
        v = speeds[-1]
        need = (plant[f"Fs_{d}"] * (1 + plant["offset_ripple"]) + (plant[f"sigma2_{d}"] + plant["Kfv"]) * v) \
            / (plant["Kf"] * (1 - v / v_max if v_max > 0 else 1.0))
        if need > 0.9 * plant["u_max"]:
            c.fail("speeds", f"speeds the drive reaches with a margin: {v!r} m/s in direction {d} needs about "
                   f"{need:.3g} V, more than 90 % of u_max = {plant['u_max']!r} V", v)
    q = plant["encoder_resolution"]
    settle = c.optional_number(table, "settle", 0.5, minimum=0.0)
    settle_distance = c.optional_number(table, "settle_distance", 40 * UM, minimum=0.0)
    average = c.optional_number(table, "average", 1.5, positive=True)
    if round(average / H) < 4:
        c.fail("average", f"at least 4 samples of {H} s", average)
    if q > 0 and speeds[0] * average < 20 * q:
        c.fail("average", f"a window in which the slowest speed {speeds[0]!r} m/s crosses at least 20 encoder "
               f"counts of {q!r} m (>= {20 * q / speeds[0]:.3g} s)", average)
    Kp = c.optional_number(table, "Kp", 40.0 * scale, minimum=0.0)
    Ki = c.optional_number(table, "Ki", 1.2e4 * scale, positive=True)
    window = c.whole(table.get("window", 1), "window", minimum=1)
    if window * H > MAX_RAMP_S:
        c.fail("window", f"a window of at most {int(MAX_RAMP_S / H)} samples ({MAX_RAMP_S:g} s)", window)
    lo, hi = plant["x_min"] + TRAVEL_MARGIN, plant["x_max"] - TRAVEL_MARGIN
    tol = c.optional_number(table, "steady_tolerance", 0.005, positive=True)
    probe = Plan(speeds, settle, settle_distance, average, Kp, Ki, window, (), tol, (), 0.2, 10 * UM, 7 * UM)
    seconds = {v: (probe.settle_steps(v) + probe.average_steps) * H for v in speeds}
    slow = max(seconds, key=seconds.get)
    if seconds[slow] > MAX_SEGMENT_S:  # a plan that runs for days (speeds typed in nm/s ran past 54,000 s)
        c.fail("speeds", f"speeds whose segment (settle, at least settle_distance = {settle_distance!r} m, then "
               f"average) lasts at most {MAX_SEGMENT_S:g} s: {slow!r} m/s needs {seconds[slow]:.4g} s", slow)
    reach, v_reach = max((probe.segment_length(v), v) for v in speeds)
    if hi - lo < reach:
        c.fail("speeds", f"speeds that fit the travel: {v_reach!r} m/s for settle + average covers {reach!r} m, "
               f"but the travel [x_min, x_max] less {TRAVEL_MARGIN!r} m at each end is only {hi - lo!r} m "
               "(shorten settle/average or lower the speeds)", v_reach)
    mid = 0.5 * (lo + hi)
    span = hi - lo
    default_positions = _spread(lo + 0.1 * span, hi - 0.1 * span, 4) if reach <= 0.5 * span else (lo,)
    positions = c.number_list(table, "positions", default_positions)
    if not positions:
        c.fail("positions", "at least one sweep start position [m]", [])
    for p in positions:
        if not lo <= p <= hi:
            c.fail("positions", f"positions inside the travel [{lo!r}, {hi!r}] m", p)
        room = hi - p if p <= mid else p - lo  # a sweep starts towards the farther end
        if room < reach:
            c.fail("positions", f"sweep starts with room for the fastest segment: {speeds[-1]!r} m/s for settle + "
                   f"average covers {reach!r} m, but from {p!r} m only {room!r} m are free to the farther travel "
                   "end (move the position, shorten settle/average, or lower the speeds)", p)
    total = 2 * len(positions) * sum(seconds.values())  # each speed both ways from each position
    if total > MAX_PLAN_S:
        c.fail("positions", f"a plan whose constant-speed runs take at most {MAX_PLAN_S:g} s simulated: "
               f"{len(positions)} positions x {len(speeds)} speeds x 2 directions take {total:.4g} s", list(positions))
    travel = plant["x_max"] - plant["x_min"]
    dz = c.number_list(table, "dead_zone_positions",
                       _spread(plant["x_min"] + 0.1 * travel, plant["x_max"] - 0.1 * travel, 8))
    for x in dz:
        if not lo <= x <= hi:
            c.fail("dead_zone_positions", f"positions inside the travel [{lo!r}, {hi!r}] m", x)
    rate = c.optional_number(table, "dead_zone_rate", 0.2, positive=True)
    if plant["u_max"] / rate > MAX_RAMP_S:  # a ramp of every step to u_max, 16 of them: bounded before it starts
        c.fail("dead_zone_rate", f"at least {plant['u_max'] / MAX_RAMP_S:.3g} V/s (a ramp to u_max = "
               f"{plant['u_max']!r} V within {MAX_RAMP_S:g} s)", rate)
    crit = c.optional_number(table, "dead_zone_criterion", 10 * UM, positive=True)
    if q > 0 and crit < 2 * q:
        c.fail("dead_zone_criterion", f"at least 2 encoder counts ({2 * q!r} m)", crit)
    creep = c.optional_number(table, "creep_range", min(7 * UM, crit), positive=True)
    if creep > crit:
        c.fail("creep_range", f"at most the dead_zone_criterion ({crit!r} m): the ramp stops there", creep)
    if q > 0 and creep < 10 * q:
        c.fail("creep_range", f"at least 10 encoder counts ({10 * q!r} m)", creep)
    return Plan(speeds, settle, settle_distance, average, Kp, Ki, window, positions, tol, dz, rate, crit, creep)
