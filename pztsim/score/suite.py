"""A suite file: its controllers and roles, and each case's scenario with the case's overrides."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..checks import Checker, load_toml
from ..errors import ScenarioError
from ..fmu.sources import project_file

SUITES = project_file("scenarios/suites")
DEFAULT_SUITE = SUITES / "default.toml"
TOP_KEYS = {"name", "description", "controllers", "adaptive", "ablation", "baseline", "compare", "case"}
# a suite is typed case by case and each case is a whole scenario run (0.5-3 s of wall time per controller):
# 1000 cases are already hours; a study over many plants or paths is a sweep (samples drawn, not typed)
MAX_CASES = 1000
CASE_KEYS = {"name", "scenario", "kind", "friction", "scale", "family", "goal", "plant", "trajectory", "path", "run",
             "axes", "description"}
KINDS = ("nominal", "mismatch", "repeat", "contour")
FRICTION_KEYS = ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg")


@dataclass(frozen=True)
class Case:
    name: str
    kind: str
    scenario: object  # a pztsim Scenario
    goal: float | None = None
    description: str = ""
    family: str | None = None  # the kind of friction change (the scorecard's family table groups by it)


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
    compare: list = field(default_factory=list)  # more controllers the adaptive law is compared with


def _case(c: Checker, entry: dict, n: int, base: Path) -> Case:
    from ..scenario import load_scenario, referenced_scenario

    where = f"[[case]] #{n}"
    if not isinstance(entry, dict):
        c.fail(where, "a table", entry)
    c.keys(entry, CASE_KEYS, f"{where} ")
    name = c.case_name(entry.get("name"), f"{where} name")
    kind = entry.get("kind", "nominal")
    if not isinstance(kind, str) or kind not in KINDS:
        c.fail(f"[[case]] {name} kind", f"one of {list(KINDS)}", kind)
    sc = entry.get("scenario")
    sc_path = referenced_scenario(base, sc)
    if sc_path is None:
        c.fail(f"[[case]] {name} scenario", "the path of a scenario file, relative to the suite, or the name of a "
               "bundled scenario (`pztsim scenarios`)", sc)
    scn = load_scenario(sc_path)
    over = {}
    for k in ("plant", "trajectory", "path", "run"):
        if k in entry:
            if not isinstance(entry[k], dict):
                c.fail(f"[[case]] {name} {k}", "a table of the scenario's [" + k + "] keys to override", entry[k])
            over[k] = dict(entry[k])
    if "axes" in entry:  # two axes: per-axis overrides, as Scenario.with_overrides(axes=...) takes them
        axes = entry["axes"]
        if not (isinstance(axes, dict) and scn.two_axes and all(
                isinstance(t, dict) and all(isinstance(v, dict) for v in t.values()) for t in axes.values())):
            c.fail(f"[[case]] {name} axes", "{axis: {plant = {...}, controllers = {...}}} of a two-axis scenario",
                   axes)
        over["axes"] = {a: {k: dict(v) for k, v in t.items()} for a, t in axes.items()}
    if "friction" in entry:  # a factor on every axis's friction, or {axis: factor} (a per-axis mismatch)
        given = entry["friction"]
        factors = given if isinstance(given, dict) else {a: given for a in scn.axes}
        if set(factors) - set(scn.axes) or not factors:
            c.fail(f"[[case]] {name} friction", f"a factor, or {{axis: factor}} with axes of {list(scn.axes)}", given)
        for a, f in factors.items():
            f = c.number(f, f"[[case]] {name} friction" + (f".{a}" if isinstance(given, dict) else ""), positive=True)
            plant = {k: scn.axes[a].plant[k] * f for k in FRICTION_KEYS}
            if scn.two_axes:
                over.setdefault("axes", {}).setdefault(a, {}).setdefault("plant", {}).update(plant)
            else:
                over.setdefault("plant", {}).update(plant)
    if "scale" in entry:
        _scale(c, f"[[case]] {name} scale", entry["scale"], scn, over)
    family = entry.get("family")
    if family is not None and (not isinstance(family, str) or not family):
        c.fail(f"[[case]] {name} family", "a non-empty string (the kind of friction change)", family)
    goal = entry.get("goal")
    if kind == "repeat":
        goal = c.number(goal, f"[[case]] {name} goal", positive=True)
    try:
        scn = scn.with_overrides(name=_safe(name), **over) if over or _safe(name) != scn.name else scn
    except ScenarioError as exc:
        raise ScenarioError(f"{c.path}: [[case]] {name}: {exc}") from None
    return Case(name, kind, scn, goal, entry.get("description", ""), family)


def _factors(c: Checker, where: str, table, plant: dict, set_already: dict) -> dict:
    """{parameter: the scenario's value x the factor} of one ``scale...plant`` table."""
    if not isinstance(table, dict) or not table:
        c.fail(where, "a table {plant parameter: factor}", table)
    out = {}
    for k, f in table.items():
        if k not in plant:
            c.fail(f"{where}.{k}", f"a parameter of the plant ({', '.join(sorted(plant))})", k)
        f = c.number(f, f"{where}.{k}")
        if k in set_already:
            c.fail(f"{where}.{k}", "a parameter that friction or [case.plant] does not set as well", k)
        if plant[k] == 0.0 and f != 1.0:
            c.fail(f"{where}.{k}", f"a parameter whose value in the scenario is not 0 (a factor leaves 0 as it is; "
                   f"set it with [case.plant] {k} = ...)", k)
        out[k] = plant[k] * f
    return out


def _scale(c: Checker, where: str, scale, scn, over: dict):
    """The case key ``scale``: multiplicative factors on the scenario's own values, in the scenario's layout:
    ``scale.plant.<param>`` (one axis), ``scale.axes.<axis>.plant.<param>`` (two axes).  Merged into ``over``."""
    top = "axes" if scn.two_axes else "plant"
    if not isinstance(scale, dict) or set(scale) != {top}:
        c.fail(where, f"a table with one key, {top} (scale.{top}" + (".<axis>.plant" if scn.two_axes else "")
               + ".<param> = factor)", scale)
    if not scn.two_axes:
        over.setdefault("plant", {}).update(_factors(c, f"{where}.plant", scale["plant"], scn.plant,
                                                     over.get("plant", {})))
        return
    axes = scale["axes"]
    if not isinstance(axes, dict) or not axes:
        c.fail(f"{where}.axes", f"a table of axes ({', '.join(scn.axes)})", axes)
    for a, tables in axes.items():
        if a not in scn.axes:
            c.fail(f"{where}.axes.{a}", f"an axis of the scenario ({', '.join(scn.axes)})", a)
        if not isinstance(tables, dict) or set(tables) != {"plant"}:
            c.fail(f"{where}.axes.{a}", "a table with one key, plant", tables)
        plant = over.setdefault("axes", {}).setdefault(a, {}).setdefault("plant", {})
        plant.update(_factors(c, f"{where}.axes.{a}.plant", tables["plant"], scn.axes[a].plant, plant))


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "_-." else "_" for ch in name)


def load_suite(path=DEFAULT_SUITE) -> Suite:
    """Read and validate a suite file and every case's scenario; ScenarioError names the file and the key."""
    path = Path(path)
    doc = load_toml(path, "suite")
    c = Checker(path)
    c.keys(doc, TOP_KEYS, "")
    name = c.name(doc.get("name", path.stem), "name")  # the results folder is score_<name>
    labels = doc.get("controllers")
    if not isinstance(labels, list) or not labels or not all(isinstance(x, str) for x in labels):
        c.fail("controllers", "a list of controller labels", labels)
    compare = doc.get("compare", [])
    if not isinstance(compare, list) or not all(x in labels for x in compare):
        c.fail("compare", f"a list of the controllers {labels}", compare)
    roles = {}
    for role in ("adaptive", "ablation", "baseline"):
        v = doc.get(role)
        if v is not None and v not in labels:
            c.fail(role, f"one of the controllers {labels}", v)
        roles[role] = v
    entries = doc.get("case")
    if not isinstance(entries, list) or not entries:
        c.fail("[[case]]", "at least one [[case]] table", entries)
    if len(entries) > MAX_CASES:
        c.fail("[[case]]", f"at most {MAX_CASES} [[case]] tables (a larger study: a sweep, or several suites)",
               f"{len(entries)} tables")
    cases = [_case(c, e, i + 1, path.parent) for i, e in enumerate(entries)]
    names = [k.name for k in cases]
    if len(set(names)) != len(names):
        c.fail("[[case]] name", "names used once", sorted({n for n in names if names.count(n) > 1}))
    return Suite(path, name, doc.get("description", ""), labels, roles["adaptive"],
                 roles["ablation"], roles["baseline"], cases, list(compare))


def case_scenarios(suite: Suite, extra: dict | None = None) -> list:
    """[(case, the case's scenario with only the scored controllers and the caller's own ones)]."""
    from ..scenario import scenario_from_document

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
