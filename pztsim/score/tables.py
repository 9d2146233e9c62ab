"""The scorecard as text: Markdown (a row per case and controller, or a row per case) and a terminal table."""

from __future__ import annotations

from ..units import UM, fixed
from .families import REPEAT_KEY, TRANSFER_KEY, family_markdown, family_text


def _um(v, digits=1):
    return "-" if v is None else f"{v / UM:.{digits}f}"


def _headline(m: dict):
    """(max |e|, move 1, the transfer, the repeats' mean, rest, contour) of a run (pztsim/metrics.py and
    pztsim/move_classes.py keys: the largest axis's; the contour error None on one axis)."""
    return m["max_abs_error_m"], m["first_move_max_error_m"], m.get(TRANSFER_KEY), m.get(REPEAT_KEY), \
        m["steady_state_error_m"], m["max_contour_error_m"]


def _cells(card, case, label):
    m = card.rows[case.name].get(label)
    if m is None:
        return None
    if not isinstance(m, dict):
        return ["failed", "", "", "", "", "", ""]
    top, first, transfer, repeats, rest, contour = _headline(m)
    return [_um(top), _um(first), _um(transfer), _um(repeats), _um(rest, 2), _um(contour),
            fixed(m['control_tv_V_per_s'], 1)]


def _targets_markdown(card, limit: int | None = None) -> list:
    """The targets' table, then each missed target's misses (``limit``: at most that many per target, then how
    many more scorecard.md names)."""
    lines = ["| target | goal | met | cases |", "|---|---|---|---|"]
    for t in card.targets:
        lines.append(f"| {t.name} | {t.goal} | {'yes' if t.met else '**no**'} | {t.count} |")
    misses = [f"- {t.name}: " + "; ".join(t.misses[:limit])
              + (f"; and {len(t.misses) - limit} more (scorecard.md)" if limit and len(t.misses) > limit else "")
              for t in card.targets if t.misses]
    if misses:
        lines += ["", "Where a target is missed:", "", *misses]
    return lines


def markdown_table(card) -> str:
    """The scorecard as Markdown: one row per case and controller (µm; the largest axis's error, and the contour
    error of the two-axis cases), then the family table and the targets."""
    lines = ["| case | controller | max \\|e\\| [µm] | move 1 [µm] | transfer [µm] | repeats [µm] | rest [µm] "
             "| contour [µm] | TV(u) [V/s] |", "|---|---|---|---|---|---|---|---|---|"]
    for case in card.suite.cases:
        for label in card.labels:
            cells = _cells(card, case, label)
            if cells is not None:
                lines.append(f"| {case.name} | {label} | " + " | ".join(cells) + " |")
    fam = family_markdown(card)
    return "\n".join([*lines, "", *(fam + [""] if fam else []), *_targets_markdown(card)])


def compact_markdown(card) -> str:
    """The scorecard in one row per case without a family (the README's block, `pztsim score --update`): each
    controller's max |e| in move 1 / the transfer (the first move back) / the repeats' mean (µm; where the run
    has them), the contour error on the X-Y cases; then the family table and the targets."""
    head = "| case | kind | " + " | ".join(card.labels) + " |"
    lines = [head, "|---|---|" + "---|" * len(card.labels)]
    for case in card.suite.cases:
        if case.family:
            continue
        cells = []
        for label in card.labels:
            m = card.rows[case.name].get(label)
            if m is None:
                cells.append("")
            elif not isinstance(m, dict):
                cells.append("failed")
            else:
                _, first, transfer, repeats, _, contour = _headline(m)
                cells.append(f"{_um(contour)} (contour)" if contour is not None else f"{_um(first)} / {_um(transfer)}"
                             + ("" if repeats is None else f" / {_um(repeats)}"))
        lines.append(f"| {case.name} | {case.kind} | " + " | ".join(cells) + " |")
    fam = family_markdown(card)
    return "\n".join([*lines, "", *(fam + [""] if fam else []), *_targets_markdown(card, limit=3)])


def format_table(card) -> str:
    """The scorecard for a terminal: aligned columns (µm, V/s), then the targets."""
    from ..results import aligned

    head = ["case", "controller", "max|e| µm", "move 1 µm", "transfer µm", "repeats µm", "rest µm", "contour µm",
            "TV(u) V/s"]
    body = []
    for case in card.suite.cases:
        for label in card.labels:
            cells = _cells(card, case, label)
            if cells is not None:
                body.append([case.name, label, *cells])
    fam = family_text(card)
    lines = [aligned(head, body), "", *(fam + [""] if fam else [])]
    for t in card.targets:
        lines.append(f"{'met   ' if t.met else 'MISSED'} {t.count:>9}  {t.name} ({t.goal})")
        lines += [f"         {m}" for m in t.misses]
    return "\n".join(lines)
