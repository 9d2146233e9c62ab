"""The family table: per kind of friction change (a case's ``family``), how the adaptive law's first move back
(the transfer) and its repeats compare with the ablation and the baselines (pztsim/move_classes.py).

Per case the ratio adaptive / other of ``transfer_max_error_m`` (the transfer) and of ``repeat_mean_error_m``
(the repeats); per family the number of cases with such a ratio and the median ratio (with the range).  Two
axes: the worse axis of each key.
"""

from __future__ import annotations

import numpy as np

TRANSFER_KEY = "transfer_max_error_m"
REPEAT_KEY = "repeat_mean_error_m"


def value(m, key):
    """``key`` of a run's metrics (the whole run's: the worse axis of a two-axis run, pztsim/metrics.py); None
    when the run has no such move."""
    if not isinstance(m, dict):
        return None
    if key in m:
        return m[key]
    vals = [ax.get(key) for ax in m.get("axes", {}).values()]
    vals = [v for v in vals if v is not None]
    return max(vals) if vals else None


def ratios(card, cases, num, den, key) -> dict:
    """{case name: num / den of ``key``} over the cases where both runs have it."""
    out = {}
    for case in cases:
        row = card.rows[case.name] if hasattr(card, "rows") else card[case.name]
        a, b = value(row.get(num), key), value(row.get(den), key)
        if a is not None and b is not None and b > 0:
            out[case.name] = a / b
    return out


def others(suite) -> list:
    """The labels the adaptive law is compared with: the ablation, the baseline, then ``compare``."""
    return list(dict.fromkeys(x for x in [suite.ablation, suite.baseline, *suite.compare]
                              if x and x != suite.adaptive))


def family_table(card) -> list:
    """[{"family", "cases", "transfer": {other: (n, median, lo, hi)}, "repeats": {...}}] in the suite's order."""
    suite = card.suite
    if not suite.adaptive:
        return []
    fams: dict = {}
    for case in suite.cases:
        if case.family:
            fams.setdefault(case.family, []).append(case)
    out = []
    for fam, cases in fams.items():
        entry = {"family": fam, "cases": len(cases), "transfer": {}, "repeats": {}}
        for part, key in (("transfer", TRANSFER_KEY), ("repeats", REPEAT_KEY)):
            for other in others(suite):
                r = list(ratios(card, cases, suite.adaptive, other, key).values())
                entry[part][other] = (len(r), float(np.median(r)), min(r), max(r)) if r else (0, None, None, None)
        out.append(entry)
    return out


def _cell(stat) -> str:
    n, med, lo, hi = stat
    return "-" if not n else f"{med:.2f} ({lo:.2f}-{hi:.2f}, {n})"


def family_markdown(card) -> list:
    """The family table as Markdown lines (empty without families)."""
    rows = family_table(card)
    if not rows:
        return []
    A, cols = card.suite.adaptive, others(card.suite)
    head = ["family", "cases", *(f"transfer: {A} / {o}" for o in cols), *(f"repeats: {A} / {o}" for o in cols)]
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---|" * (2 * len(cols))]
    for r in rows:
        cells = [r["family"], str(r["cases"]), *(_cell(r["transfer"][o]) for o in cols),
                 *(_cell(r["repeats"][o]) for o in cols)]
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, "", "Each cell: the median ratio of max |e| (the transfer: the first move back; the repeats: the "
            "mean over the moves in a direction already travelled), its range and the number of cases."]


def family_text(card) -> list:
    """The family table for a terminal (aligned columns)."""
    from ..results import aligned

    rows = family_table(card)
    if not rows:
        return []
    A, cols = card.suite.adaptive, others(card.suite)
    head = ["family", "cases", *(f"T {A}/{o}" for o in cols), *(f"R {A}/{o}" for o in cols)]
    body = [[r["family"], str(r["cases"]), *(_cell(r["transfer"][o]) for o in cols),
             *(_cell(r["repeats"][o]) for o in cols)] for r in rows]
    return [aligned(head, body), "T: the transfer (the first move back), R: the repeats; median (range, cases)"]
