"""The scorecard's targets (issue #28's on the transfer and the repeats, issue #22's on repeated moves, nominal
runs, contours and rest), counted on a suite's runs (each on the cases of its kind; pztsim/move_classes.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..units import UM
from .families import REPEAT_KEY, TRANSFER_KEY, ratios, value
from .suite import KINDS, Suite

# Issue #22's targets, written here only (experiments/honest_comparisons/score.py counts them on its results files)
LATER_VS_ABLATION = (0.8, 0.85)   # mismatch, moves 2+: adaptive <= 0.8 x ablation in >= 85 % of the cases
LATER_VS_BASELINE = (0.75, 0.80)  # mismatch, moves 2+: adaptive <= 0.75 x baseline in >= 80 %
WHOLE_RUN_VS_ABLATION = 1.1       # mismatch, whole run (and contour cases): adaptive <= 1.1 x ablation, every case
REPEAT_GOAL = {"x": 0.5, "y": 0.85}  # repeat: mean of the last 3 moves <= goal x move 1 (a suite case sets its own)
NOMINAL_SLACK_UM = 0.5            # nominal: adaptive <= ablation + 0.5 µm (whole run)
REST_UM = 0.3                     # every case: rest error <= 0.3 µm (the true position with encoder noise)

# Issue #28's, which the scorecard checks in place of #22's mismatch and nominal targets
TRANSFER_VS_ABLATION = ((1.1, 0.90), 1.3)  # the transfer: <= 1.1 x ablation in >= 90 %, <= 1.3 x in every case
REPEATS_VS_ABLATION = (0.5, 0.90)          # the repeats: <= 0.5 x ablation in >= 90 % of the cases ...
REPEATS_MEDIAN = 0.35                      # ... with a median ratio <= 0.35
REPEATS_VS_COMPARE = (0.75, 0.90)          # the repeats: <= 0.75 x each ``compare`` controller in >= 90 %
REPEATS_VS_BASELINE = (0.75, 0.80)         # ... and <= 0.75 x the baseline (the tuned PID) in >= 80 %
NOMINAL_SLACK_28_UM = 0.3                  # nominal: adaptive <= ablation + 0.3 µm (whole run), every case
NOMINAL_VS_BASELINE = 1.1                  # nominal: adaptive <= 1.1 x baseline (whole run), every case


@dataclass
class Target:
    name: str
    goal: str
    met: bool
    count: str  # "17 of 18"
    misses: list = field(default_factory=list)  # "case: value (bound)"


def _ratio_target(name, goal, share, rows, cases, num, den, key, factor):
    r = ratios(rows, cases, num, den, key)
    misses = [f"{c}: {value(rows[c][num], key) / UM:.1f} µm = {q:.2f} x {den} ({value(rows[c][den], key) / UM:.1f} µm)"
              for c, q in r.items() if q > factor + 1e-12]
    ok = len(r) - len(misses)
    return Target(name, goal, bool(r) and ok >= share * len(r) - 1e-9, f"{ok} of {len(r)}", misses)


def _median_target(name, rows, cases, num, den, key, bound):
    r = list(ratios(rows, cases, num, den, key).values())
    med = float(np.median(r)) if r else None
    return Target(name, f"<= {bound:g}", med is not None and med <= bound,
                  "-" if med is None else f"{med:.2f} over {len(r)}",
                  [] if med is None or med <= bound else [f"median {med:.2f} (bound {bound:g})"])


def _share(share: float) -> str:
    return f">= {share * 100:.0f} % of the cases"


def targets(suite: Suite, rows: dict) -> list:
    """The targets on the suite's results (each on the cases of its kind; the mismatch cases' transfer and
    repeats from pztsim/move_classes.py)."""
    A, F, B = suite.adaptive, suite.ablation, suite.baseline
    by_kind = {k: [c for c in suite.cases if c.kind == k] for k in KINDS}
    mis = by_kind["mismatch"]
    out = []
    if A and F:
        (factor, share), bound = TRANSFER_VS_ABLATION
        out.append(_ratio_target(f"mismatch, transfer: {A} <= {factor:g} x {F}", _share(share), share, rows, mis,
                                 A, F, TRANSFER_KEY, factor))
        out.append(_ratio_target(f"mismatch, transfer: {A} <= {bound:g} x {F}", "every case", 1.0, rows, mis, A, F,
                                 TRANSFER_KEY, bound))
        factor, share = REPEATS_VS_ABLATION
        out.append(_ratio_target(f"mismatch, repeats: {A} <= {factor:g} x {F}", _share(share), share, rows, mis,
                                 A, F, REPEAT_KEY, factor))
        out.append(_median_target(f"mismatch, repeats: median of {A} / {F}", rows, mis, A, F, REPEAT_KEY,
                                  REPEATS_MEDIAN))
    for other in dict.fromkeys([*suite.compare, B]):
        if A and other and other != A:
            factor, share = REPEATS_VS_BASELINE if other == B else REPEATS_VS_COMPARE
            out.append(_ratio_target(f"mismatch, repeats: {A} <= {factor:g} x {other}", _share(share), share, rows,
                                     mis, A, other, REPEAT_KEY, factor))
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
            good = a["max_abs_error_m"] <= f["max_abs_error_m"] + NOMINAL_SLACK_28_UM * UM + 1e-12
            ok += good
            if not good:
                misses.append(f"{case.name}: {a['max_abs_error_m'] / UM:.2f} against {f['max_abs_error_m'] / UM:.2f} µm")
        out.append(Target(f"nominal: {A} <= {F} + {NOMINAL_SLACK_28_UM:g} µm", "every case", n > 0 and ok == n,
                          f"{ok} of {n}", misses))
    if A and B:
        out.append(_ratio_target(f"nominal: {A} <= {NOMINAL_VS_BASELINE:g} x {B}", "every case", 1.0, rows,
                                 by_kind["nominal"], A, B, "max_abs_error_m", NOMINAL_VS_BASELINE))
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
    # a target without a case of its kind does not apply (as the contour target): not listed, never "MISSED"
    return [t for t in out if t.count not in ("0 of 0", "-")]


def _rest(m: dict, noisy: bool) -> float:
    """The error at rest of a run: the worse axis's (the whole-run key is the largest over the axes)."""
    return m["steady_state_true_error_m" if noisy else "steady_state_error_m"]
