"""The scorecard: a committed suite of cases run for every controller, move 1 apart from moves 2+, and the
honest comparisons (the adaptive law against the same law frozen, and against the fair baseline).

A suite is a TOML file (``scenarios/suites/default.toml``)::

    name = "default"
    description = "..."
    controllers = ["pid-karnopp", "fat", "fat-frozen"]   # the labels scored, in this order
    adaptive = "fat"                 # the adaptive law ...
    ablation = "fat-frozen"          # ... the same law with its adaptation off ...
    baseline = "pid-karnopp"         # ... and the fair baseline with every non-adaptive part

    [[case]]
    name = "x_cubic_5mms+10%"
    scenario = "../x_cubic_5mms.toml"    # relative to the suite file
    kind = "mismatch"                # nominal | mismatch | repeat | contour (what the targets look at)
    friction = 1.10                  # optional: the plant's Coulomb and static friction x this, both directions
    goal = 0.5                       # repeat cases: mean of the last 3 moves <= goal x move 1
    [case.plant]                     # optional overrides, as Scenario.with_overrides takes them
    [case.trajectory]

Every case runs each scored label its scenario has, and every controller the caller adds
(``controllers={label: (fmu_path, {parameter: value})}``: ``pztsim score --controller mine=Mine.fmu``).

Targets (``TARGETS``; issue #22's, checked on the cases of their kind):
    mismatch   moves 2+: adaptive <= 0.8 x ablation in >= 85 % of the cases; <= 0.75 x baseline in >= 80 %;
               whole run: adaptive <= 1.1 x ablation in every case
    repeat     mean max |e| of the last 3 moves <= goal x move 1 (the adaptive law)
    nominal    adaptive <= ablation + 0.5 um (max |e|); every case: the adaptive law's rest error <= 0.3 um
               (on the true position where the plant's encoder is noisy)
Results: ``Scorecard.rows`` ({case: {label: metrics or an error text}}), ``.targets``, ``.table()``,
``.markdown()``, ``.write(out)`` (scorecard.json, scorecard.md, scorecard.png; atomically).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checks import Checker, load_toml
from .errors import ScenarioError
from .sources import project_file
from .units import UM

SUITES = project_file("scenarios/suites")
DEFAULT_SUITE = SUITES / "default.toml"
TOP_KEYS = {"name", "description", "controllers", "adaptive", "ablation", "baseline", "case"}
CASE_KEYS = {"name", "scenario", "kind", "friction", "goal", "plant", "trajectory", "path", "run", "description"}
KINDS = ("nominal", "mismatch", "repeat", "contour")
FRICTION_KEYS = ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg")
REST_UM = 0.3
NOMINAL_SLACK_UM = 0.5


@dataclass(frozen=True)
class Case:
    name: str
    kind: str
    scenario: object  # a pztsim Scenario
    goal: float | None = None
    description: str = ""


@dataclass
class Suite:
    path: Path
    name: str
    description: str
    controllers: list
    adaptive: str
    ablation: str
    baseline: str
    cases: list


def _case(c: Checker, entry: dict, n: int, base: Path) -> Case:
    from .scenario import load_scenario

    where = f"[[case]] #{n}"
    if not isinstance(entry, dict):
        c.fail(where, "a table", entry)
    c.keys(entry, CASE_KEYS, f"{where} ")
    name = entry.get("name")
    if not isinstance(name, str) or not name:
        c.fail(f"{where} name", "a non-empty string", name)
    kind = entry.get("kind", "nominal")
    if kind not in KINDS:
        c.fail(f"[[case]] {name} kind", f"one of {list(KINDS)}", kind)
    sc = entry.get("scenario")
    if not isinstance(sc, str) or not (base / sc).is_file():
        c.fail(f"[[case]] {name} scenario", "the path of a scenario file, relative to the suite", sc)
    scn = load_scenario(base / sc)
    over = {k: dict(entry[k]) for k in ("plant", "trajectory", "path", "run") if k in entry}
    if "friction" in entry:
        f = c.number(entry["friction"], f"[[case]] {name} friction", positive=True)
        if scn.two_axes:
            over["axes"] = {a: {"plant": {k: ax.plant[k] * f for k in FRICTION_KEYS}} for a, ax in scn.axes.items()}
        else:
            over.setdefault("plant", {}).update({k: scn.plant[k] * f for k in FRICTION_KEYS})
    goal = entry.get("goal")
    if kind == "repeat":
        goal = c.number(goal, f"[[case]] {name} goal", positive=True)
    try:
        scn = scn.with_overrides(name=_safe(name), **over) if over or _safe(name) != scn.name else scn
    except ScenarioError as exc:
        raise ScenarioError(f"{c.path}: [[case]] {name}: {exc}") from None
    return Case(name, kind, scn, goal, entry.get("description", ""))


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "_-." else "_" for ch in name)


def load_suite(path=DEFAULT_SUITE) -> Suite:
    """Read and validate a suite file and every case's scenario; ScenarioError names the file and the key."""
    path = Path(path)
    doc = load_toml(path, "suite")
    c = Checker(path)
    c.keys(doc, TOP_KEYS, "")
    labels = doc.get("controllers")
    if not isinstance(labels, list) or not labels or not all(isinstance(x, str) for x in labels):
        c.fail("controllers", "a list of controller labels", labels)
    roles = {}
    for role in ("adaptive", "ablation", "baseline"):
        v = doc.get(role)
        if v is not None and v not in labels:
            c.fail(role, f"one of the controllers {labels}", v)
        roles[role] = v
    entries = doc.get("case")
    if not isinstance(entries, list) or not entries:
        c.fail("[[case]]", "at least one [[case]] table", entries)
    cases = [_case(c, e, i + 1, path.parent) for i, e in enumerate(entries)]
    names = [k.name for k in cases]
    if len(set(names)) != len(names):
        c.fail("[[case]] name", "names used once", sorted({n for n in names if names.count(n) > 1}))
    return Suite(path, doc.get("name", path.stem), doc.get("description", ""), labels, roles["adaptive"],
                 roles["ablation"], roles["baseline"], cases)


def case_scenarios(suite: Suite, extra: dict | None = None) -> list:
    """[(case, the case's scenario with only the scored controllers and the caller's own ones)]."""
    from .scenario import scenario_from_document

    out = []
    for case in suite.cases:
        scn = case.scenario
        have = [lb for lb in suite.controllers if lb in {ct.label for ct in scn.controllers}]
        if extra:
            doc = dict(scn.raw, controller=[*scn.raw["controller"], *({"label": label, "fmu": str(Path(fmu).resolve()),
                                                                       "parameters": dict(params)}
                                                                      for label, (fmu, params) in extra.items())])
            scn = scenario_from_document(doc, scn.path).only(*have, *extra)
        elif have:
            scn = scn.only(*have)
        out.append((case, scn))
    return out


# --- the targets -------------------------------------------------------------------------------------------
@dataclass
class Target:
    name: str
    goal: str
    met: bool
    count: str  # "17 of 18"
    misses: list = field(default_factory=list)  # "case: value (bound)"


def _later(m):
    return m.get("later_moves_max_error_m") if isinstance(m, dict) else None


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
            misses.append(f"{case.name}: {va / UM:.1f} um = {va / vb:.2f} x {den} ({vb / UM:.1f} um)")
    return Target(name, goal, n > 0 and ok >= share * n, f"{ok} of {n}", misses)


def targets(suite: Suite, rows: dict) -> list:
    """Issue #22's targets on the suite's results (each on the cases of its kind)."""
    A, F, B = suite.adaptive, suite.ablation, suite.baseline
    by_kind = {k: [c for c in suite.cases if c.kind == k] for k in KINDS}
    out = []
    if A and F:
        out.append(_ratio_target(f"mismatch, moves 2+: {A} <= 0.8 x {F}", ">= 85 % of the cases", 0.85, rows,
                                 by_kind["mismatch"], A, F, "later_moves_max_error_m", 0.8))
    if A and B:
        out.append(_ratio_target(f"mismatch, moves 2+: {A} <= 0.75 x {B}", ">= 80 % of the cases", 0.80, rows,
                                 by_kind["mismatch"], A, B, "later_moves_max_error_m", 0.75))
    if A and F:
        out.append(_ratio_target(f"mismatch, whole run: {A} <= 1.1 x {F}", "every case", 1.0, rows,
                                 by_kind["mismatch"], A, F, "max_abs_error_m", 1.1))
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
                misses.append(f"{case.name}: {a['max_abs_error_m'] / UM:.2f} against {f['max_abs_error_m'] / UM:.2f} um")
        out.append(Target(f"nominal: {A} <= {F} + {NOMINAL_SLACK_UM:g} um", "every case", n > 0 and ok == n,
                          f"{ok} of {n}", misses))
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
                misses.append(f"{case.name}: {rest / UM:.2f} um" + (" (true position)" if noisy else ""))
        out.append(Target(f"rest: {A}'s error at rest <= {REST_UM:g} um (true position with encoder noise)",
                          "every case", n > 0 and ok == n, f"{ok} of {n}", misses))
    return out


def _rest(m: dict, noisy: bool) -> float:
    key = "steady_state_true_error_m" if noisy else "steady_state_error_m"
    if "axes" in m:  # two axes: the worse axis
        return max(ax[key] for ax in m["axes"].values())
    return m[key]


# --- running it --------------------------------------------------------------------------------------------
@dataclass
class Scorecard:
    suite: Suite
    rows: dict  # case name -> {label: the run's metrics (summary.json's dict), or the error text of a failed run}
    labels: list  # the controllers scored, in order
    targets: list
    folder: Path | None = None

    def summary(self) -> dict:
        """scorecard.json's content."""
        return {"suite": self.suite.name, "file": str(self.suite.path), "controllers": self.labels,
                "roles": {"adaptive": self.suite.adaptive, "ablation": self.suite.ablation,
                          "baseline": self.suite.baseline},
                "cases": {c.name: {"kind": c.kind, "scenario": str(c.scenario.path), "runs": self.rows[c.name]}
                          for c in self.suite.cases},
                "targets": [t.__dict__ for t in self.targets]}

    def table(self) -> str:
        return format_table(self)

    def markdown(self) -> str:
        return markdown_table(self)

    def write(self, out, plots: bool = True) -> Path:
        """``out/<suite name>/``: scorecard.json, scorecard.md and, with ``plots``, scorecard.png (atomically)."""
        from .atomic import atomic_folder

        with atomic_folder(Path(out), f"score_{self.suite.name}") as tmp:
            (tmp / "scorecard.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
            (tmp / "scorecard.md").write_text(self.markdown() + "\n")
            if plots:
                from .plots.score import plot_scorecard

                plot_scorecard(self, tmp / "scorecard.png")
        self.folder = Path(out) / f"score_{self.suite.name}"
        return self.folder


def _one_line(exc) -> str:
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


def score(suite=DEFAULT_SUITE, *, controllers=None, fmu_dir=None, backend="fmu", workers=None, scheduler=None,
          progress=None, out=None, plots=True) -> Scorecard:
    """Run a suite (a path or a Suite) for its controllers and the caller's ``controllers`` ({label: (path of
    an .fmu, {parameter: value})}) and return the scorecard; ``out``: also write it there.  ``workers`` > 1
    or ``scheduler``: the runs go to Dask as the sweep's samples do (docs/sweep.md).  A run that fails is
    recorded with its error (its row shows it); mistakes in the suite raise ScenarioError before anything runs."""
    from .runner import prepare, run_prepared

    suite = suite if isinstance(suite, Suite) else load_suite(suite)
    extra = dict(controllers or {})
    clash = [lb for lb in extra if lb in suite.controllers]
    if clash:
        raise ScenarioError(f"--controller {clash[0]}: the label of one of the suite's controllers; choose another")
    cases = case_scenarios(suite, extra)
    labels = [*suite.controllers, *extra]
    preps = prepare([scn for _, scn in cases], fmu_dir, backend=backend)
    rows: dict = {}
    if (workers and workers > 1) or scheduler:
        from .sweep import run_scenarios

        results = run_scenarios([scn for _, scn in cases], fmu_dir=fmu_dir, workers=workers, scheduler=scheduler,
                                progress=progress)
        for (case, _), res in zip(cases, results):
            rows[case.name] = res
    else:
        bar = progress(desc=f"score {suite.name}", total=len(cases)) if progress else None
        try:
            for (case, scn), prep in zip(cases, preps):
                try:
                    rows[case.name] = {lb: r.metrics for lb, r in run_prepared(prep).runs.items()}
                except Exception as exc:  # noqa: BLE001 - one failed case is a row, not the end of the scorecard
                    if isinstance(exc, ScenarioError):
                        raise
                    rows[case.name] = {ct.label: _one_line(exc) for ct in scn.controllers}
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
    card = Scorecard(suite, rows, labels, targets(suite, rows))
    if out is not None:
        card.write(out, plots=plots)
    return card


# --- tables ------------------------------------------------------------------------------------------------
def _um(v, digits=1):
    return "-" if v is None else f"{v / UM:.{digits}f}"


def _headline(m: dict):
    """(max |e|, move 1, moves 2+, rest) of a run: one axis, or the contour error for two."""
    if "max_contour_error_m" in m:
        rest = max(ax["steady_state_error_m"] for ax in m["axes"].values())
        return m["max_contour_error_m"], None, None, rest
    return m["max_abs_error_m"], m.get("first_move_max_error_m"), m.get("later_moves_max_error_m"), \
        m["steady_state_error_m"]


def _cells(card: Scorecard, case, label):
    m = card.rows[case.name].get(label)
    if m is None:
        return None
    if not isinstance(m, dict):
        return ["failed", "", "", "", ""]
    top, first, later, rest = _headline(m)
    tv = m["control_tv_V_per_s"]
    tv = max(tv.values()) if isinstance(tv, dict) else tv
    return [_um(top), _um(first), _um(later), _um(rest, 2), f"{tv:.1f}"]


def markdown_table(card: Scorecard) -> str:
    """The scorecard as Markdown: one row per case and controller (µm; two-axis cases: the contour error), then
    the targets."""
    lines = ["| case | controller | max \\|e\\| [µm] | move 1 [µm] | moves 2+ [µm] | rest [µm] | TV(u) [V/s] |",
             "|---|---|---|---|---|---|---|"]
    for case in card.suite.cases:
        for label in card.labels:
            cells = _cells(card, case, label)
            if cells is not None:
                lines.append(f"| {case.name} | {label} | " + " | ".join(cells) + " |")
    lines += ["", "| target | goal | met | cases |", "|---|---|---|---|"]
    for t in card.targets:
        lines.append(f"| {t.name} | {t.goal} | {'yes' if t.met else '**no**'} | {t.count} |")
    misses = [f"- {t.name}: " + "; ".join(t.misses) for t in card.targets if t.misses]
    if misses:
        lines += ["", "Where a target is missed:", "", *misses]
    return "\n".join(lines)


def format_table(card: Scorecard) -> str:
    """The scorecard for a terminal: aligned columns (µm, V/s), then the targets."""
    from .results import aligned

    head = ["case", "controller", "max|e| µm", "move 1 µm", "moves 2+ µm", "rest µm", "TV(u) V/s"]
    body = []
    for case in card.suite.cases:
        for label in card.labels:
            cells = _cells(card, case, label)
            if cells is not None:
                body.append([case.name, label, *cells])
    lines = [aligned(head, body), ""]
    for t in card.targets:
        lines.append(f"{'met   ' if t.met else 'MISSED'} {t.count:>9}  {t.name} ({t.goal})")
        lines += [f"         {m}" for m in t.misses]
    return "\n".join(lines)
