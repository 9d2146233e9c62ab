"""Issue #22's targets, counted on a suite's runs (each on the cases of its kind)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..units import UM
from .suite import KINDS, Suite

# Issue #22's targets, written here only (experiments/honest_comparisons/score.py counts them on its results files)
LATER_VS_ABLATION = (0.8, 0.85)   # mismatch, moves 2+: adaptive <= 0.8 x ablation in >= 85 % of the cases
LATER_VS_BASELINE = (0.75, 0.80)  # mismatch, moves 2+: adaptive <= 0.75 x baseline in >= 80 %
WHOLE_RUN_VS_ABLATION = 1.1       # mismatch, whole run (and contour cases): adaptive <= 1.1 x ablation, every case
REPEAT_GOAL = {"x": 0.5, "y": 0.85}  # repeat: mean of the last 3 moves <= goal x move 1 (a suite case sets its own)
NOMINAL_SLACK_UM = 0.5            # nominal: adaptive <= ablation + 0.5 µm (whole run)
REST_UM = 0.3                     # every case: rest error <= 0.3 µm (the true position with encoder noise)


@dataclass
class Target:
    name: str
    goal: str
    met: bool
    count: str  # "17 of 18"
    misses: list = field(default_factory=list)  # "case: value (bound)"


def _ratio_target(name, goal, share, rows, cases, num, den, key, factor):
    ok, misses, n = 0, [], 0
    for case in cases:
        a, b = rows[case.name].get(num), rows[case.name].get(den)
        va, vb = (a.get(key) if isinstance(a, dict) else None), (b.get(key) if isinstance(b, dict) else None)
        if va is None or vb is None:
            continue
        n += 1
        if va <= factor * vb + 1e-12:
            ok += 1
        else:
            misses.append(f"{case.name}: {va / UM:.1f} µm = {va / vb:.2f} x {den} ({vb / UM:.1f} µm)")
    return Target(name, goal, n > 0 and ok >= share * n, f"{ok} of {n}", misses)


def _share(share: float) -> str:
    return f">= {share * 100:.0f} % of the cases"


def targets(suite: Suite, rows: dict) -> list:
    """Issue #22's targets on the suite's results (each on the cases of its kind)."""
    A, F, B = suite.adaptive, suite.ablation, suite.baseline
    by_kind = {k: [c for c in suite.cases if c.kind == k] for k in KINDS}
    out = []
    if A and F:
        factor, share = LATER_VS_ABLATION
        out.append(_ratio_target(f"mismatch, moves 2+: {A} <= {factor:g} x {F}", _share(share), share, rows,
                                 by_kind["mismatch"], A, F, "later_moves_max_error_m", factor))
    if A and B:
        factor, share = LATER_VS_BASELINE
        out.append(_ratio_target(f"mismatch, moves 2+: {A} <= {factor:g} x {B}", _share(share), share, rows,
                                 by_kind["mismatch"], A, B, "later_moves_max_error_m", factor))
    if A and F:
        out.append(_ratio_target(f"mismatch, whole run: {A} <= {WHOLE_RUN_VS_ABLATION:g} x {F}", "every case", 1.0,
                                 rows, by_kind["mismatch"], A, F, "max_abs_error_m", WHOLE_RUN_VS_ABLATION))
    if A:
        ok, misses, n = 0, [], 0
        for case in by_kind["repeat"]:
            m = rows[case.name].get(A)
            if not isinstance(m, dict) or len(m.get("moves", [])) < 4:
                continue
            moves = [mm["max_abs_error_m"] for mm in m["moves"]]
            r = float(np.mean(moves[-3:])) / moves[0]
            n += 1
            ok += r <= case.goal
            if r > case.goal:
                misses.append(f"{case.name}: last 3 moves {r:.2f} x move 1 (goal {case.goal:g})")
        out.append(Target(f"repeat: {A}'s mean of the last 3 moves <= goal x move 1", "every case", n > 0 and ok == n,
                          f"{ok} of {n}", misses))
    if A and F:
        ok, misses, n = 0, [], 0
        for case in by_kind["nominal"]:
            a, f = rows[case.name].get(A), rows[case.name].get(F)
            if not (isinstance(a, dict) and isinstance(f, dict)):
                continue
            n += 1
            good = a["max_abs_error_m"] <= f["max_abs_error_m"] + NOMINAL_SLACK_UM * UM + 1e-12
            ok += good
            if not good:
                misses.append(f"{case.name}: {a['max_abs_error_m'] / UM:.2f} against {f['max_abs_error_m'] / UM:.2f} µm")
        out.append(Target(f"nominal: {A} <= {F} + {NOMINAL_SLACK_UM:g} µm", "every case", n > 0 and ok == n,
                          f"{ok} of {n}", misses))
    if A and F and by_kind["contour"]:
        out.append(_ratio_target(f"contour: {A} <= {WHOLE_RUN_VS_ABLATION:g} x {F} (max contour error)", "every case",
                                 1.0, rows, by_kind["contour"], A, F, "max_contour_error_m", WHOLE_RUN_VS_ABLATION))
    if A:
        ok, misses, n = 0, [], 0
        for case in suite.cases:
            m = rows[case.name].get(A)
            if not isinstance(m, dict):
                continue
            noisy = any(ax.plant.get("encoder_noise", 0.0) > 0 for ax in case.scenario.axes.values())
            rest = _rest(m, noisy)
            n += 1
            ok += rest <= REST_UM * UM + 1e-12
            if rest > REST_UM * UM + 1e-12:
                misses.append(f"{case.name}: {rest / UM:.2f} µm" + (" (true position)" if noisy else ""))
        out.append(Target(f"rest: {A}'s error at rest <= {REST_UM:g} µm (true position with encoder noise)",
                          "every case", n > 0 and ok == n, f"{ok} of {n}", misses))
    return out


def _rest(m: dict, noisy: bool) -> float:
    """The error at rest of a run: the worse axis's (the whole-run key is the largest over the axes)."""
    return m["steady_state_true_error_m" if noisy else "steady_state_error_m"]
