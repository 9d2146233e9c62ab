"""`pztsim report`: the paper's reported results beside this project's, from results/*/summary.json.

    pztsim report [--results DIR] [--paper] [--update FILE]

prints a Markdown table, move 1 apart from moves 2+ (what the model gives, what learning adds); ``--paper``:
only the paper's runs and the paper's laws (pid-lugre, pid-paper, fat-paper), the reproduction table.  With
--update it also rewrites the block between the markers ``<!-- results:begin -->`` and ``<!-- results:end -->``
of FILE (the README), so the README's table is produced by a command and never typed.
"""

from __future__ import annotations

from pathlib import Path

from .paper_results import PAPER_LAWS, PAPER_RESULTS
from .atomic import atomic_file
from .checks import SAFE_NAME, is_number, is_safe_name, shown
from .errors import UserError
from .jsonfile import load_json
from .units import UM, fixed

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


def _um(v, digits=1):
    return "-" if v is None else fixed(v / UM, digits)


# the metrics a row reads: numbers (None where a metric does not apply: "-")
ROW_KEYS = ("max_abs_error_m", "first_move_max_error_m", "later_moves_max_error_m", "reversal_peak_m",
            "steady_state_error_m", "control_tv_V_per_s")
CONTOUR_KEYS = ("max_contour_error_m", "rms_contour_error_m", "quadrant_glitch_m", "corner_error_m")
AXIS_KEYS = ("max_abs_error_m", "steady_state_error_m", "corner_steady_state_m")


def _checked(path: Path, where: str, m: dict, keys, none: bool = True) -> None:
    """Refuse (UserError naming the key) a metric of ``keys`` that is missing or not a finite number >= 0 (or
    None): every metric the table reads is a magnitude (an edited -1 m printed -1000000.0 in the table)."""
    for key in keys:
        v = m.get(key, ...)
        ok = (v is None and none) or (is_number(v) and v >= 0)
        if not ok:
            got = "nothing" if v is ... else shown(v)
            raise UserError(f"{path}: {where}{key}: expected a finite number >= 0{' or null' if none else ''} (a "
                            f"summary written by `pztsim run`), got {got}")


def _summaries(results_dir: Path) -> list:
    """``*/summary.json`` under ``results_dir``, without the hidden staging folders of a run being written."""
    return sorted(p for p in Path(results_dir).glob("*/summary.json") if not p.parent.name.startswith("."))


def table(results_dir: Path, paper: bool = False) -> str:
    """The Markdown results table of every ``*/summary.json`` under ``results_dir``: the single-axis runs
    beside the paper's results, then the two-axis contours (if any).  ``paper``: only the rows of the paper's
    laws on the paper's runs."""
    summaries = _summaries(results_dir)
    if not summaries:
        raise UserError(f"{results_dir}: no */summary.json; run `pztsim run scenarios/*.toml` first")
    lines = ["| scenario | controller | paper (real rig) | max abs e [µm] | move 1 [µm] | moves 2+ [µm] "
             "| reversal peak [µm] | steady-state e [µm] | TV(u) [V/s] |", "|---|---|---|---|---|---|---|---|---|"]
    xy = ["| scenario | controller | max contour e [µm] | rms contour e [µm] | quadrant glitch [µm] | corner e [µm] "
          "| max x / y e [µm] | steady x / y [µm] | corner rest x / y [µm] |", "|---|---|---|---|---|---|---|---|---|"]
    for path in summaries:
        s = load_json(path, "the summary.json of `pztsim run`")
        if "sweep" in s:  # a `pztsim sweep` study in the same folder: its own block (`sweep --update`)
            continue
        if not (isinstance(s.get("runs"), dict) and isinstance(s.get("scenario"), str)
                and all(isinstance(m, dict) for m in s["runs"].values())):
            raise UserError(f"{path}: not a `pztsim run` summary (expected 'scenario' and a table 'runs' of "
                            "{label: metrics})")
        if s["scenario"] != path.parent.name:  # the paper's claims are attached by the scenario's name
            raise UserError(f"{path}: the summary of scenario {shown(s['scenario'])} in the folder "
                            f"{shown(path.parent.name)}; expected the folder `pztsim run` names after it")
        for label, m in s["runs"].items():
            if not is_safe_name(label):  # a newline and a marker in a label wrote a second end marker in the README
                raise UserError(f"{path}: runs: expected labels of {SAFE_NAME} (a summary written by `pztsim run`), "
                                f"got {shown(label)}")
            if paper and (s["scenario"] not in PAPER_RESULTS or label not in PAPER_LAWS):
                continue
            if not isinstance(m.get("axes"), dict) or "max_contour_error_m" not in m:
                raise UserError(f"{path}: runs.{label}: a summary of an older pztsim (no 'axes' metrics); "
                                "expected one written by this version: run `pztsim run` again")
            _checked(path, f"runs.{label}.", m, ("max_contour_error_m",))
            if m["max_contour_error_m"] is not None:
                _checked(path, f"runs.{label}.", m, CONTOUR_KEYS)
                for ax, am in m["axes"].items():
                    if not isinstance(am, dict):
                        raise UserError(f"{path}: runs.{label}.axes.{ax}: expected a table of metrics")
                    _checked(path, f"runs.{label}.axes.{ax}.", am, AXIS_KEYS)  # the contour's own table: its metrics are the contour's
                per = lambda key, digits=1: " / ".join(_um(ax[key], digits) for ax in m["axes"].values())  # noqa: E731
                xy.append(f"| {s['scenario']} | {label} | {_um(m['max_contour_error_m'])} | "
                          f"{_um(m['rms_contour_error_m'], 2)} | {_um(m['quadrant_glitch_m'])} | "
                          f"{_um(m['corner_error_m'])} | {per('max_abs_error_m')} | "
                          f"{per('steady_state_error_m', 2)} | {per('corner_steady_state_m', 2)} |")
                continue
            _checked(path, f"runs.{label}.", m, ROW_KEYS)
            _checked(path, f"runs.{label}.", m, ("control_tv_V_per_s",), none=False)
            claim = PAPER_RESULTS.get(s["scenario"], {}).get(label, "")
            lines.append(f"| {s['scenario']} | {label} | {claim} | {_um(m['max_abs_error_m'])} | "
                         f"{_um(m['first_move_max_error_m'])} | {_um(m['later_moves_max_error_m'])} | "
                         f"{_um(m['reversal_peak_m'])} | "
                         f"{_um(m['steady_state_error_m'], 2)} | {fixed(m['control_tv_V_per_s'], 1)} |")
    if len(xy) > 2:
        lines += ["", "Two axes together (X-Y contours; the paper tests each axis alone):", "", *xy]
    return "\n".join(lines)


def _marked(path: Path, begin: str, end: str) -> str:
    """FILE's text, a UserError unless it is a readable UTF-8 file with ``begin`` and, after it, ``end``."""
    from .checks import bounded_text

    content = bounded_text(path, f"a text file with the markers {begin} and {end}", UserError)
    if begin not in content or end not in content.split(begin, 1)[1]:
        raise UserError(f"{path}: expected the markers {begin} and then {end}")
    return content


def marked_block(path: Path, begin: str = BEGIN, end: str = END) -> str:
    """The text between the markers of FILE (without the marker lines' newlines)."""
    return _marked(path, begin, end).split(begin, 1)[1].split(end, 1)[0].strip("\n")


def update_block(path: Path, text: str, begin: str = BEGIN, end: str = END):
    """Rewrite the block between the markers of FILE with text (written atomically; a FILE that is a symbolic
    link is rewritten where it points, the link kept: it was replaced by a regular file)."""
    path = Path(path).resolve()
    content = _marked(path, begin, end)
    head, rest = content.split(begin, 1)
    _, tail = rest.split(end, 1)
    with atomic_file(path) as staged:
        staged.write_text(f"{head}{begin}\n{text.strip(chr(10))}\n{end}{tail}")
