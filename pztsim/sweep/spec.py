"""The sweep spec file: its [[vary]] entries (``Vary``), the validated ``SweepSpec`` and its draws.

The format, the sampling rules and the reproducibility contract are in the package docstring
(pztsim/sweep/__init__.py).  ``load_spec`` raises ScenarioError naming the file and the key; nothing here
runs a simulation or needs an FMU (pztsim/sweep/samples.py turns draws into validated scenarios).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pztstage_model.presets import PARAMETERS as PLANT_PARAMETERS

from ..checks import Checker, is_number, load_toml
from ..errors import ScenarioError
from ..references import KINDS
from ..scenario import Scenario, load_scenario, referenced_scenario

TOP_KEYS = {"name", "description", "scenario", "samples", "seed", "vary"}
VARY_KEYS = {"key", "uniform", "normal", "values", "relative", "group"}
DISTRIBUTIONS = ("uniform", "normal", "values")
# the samples are cut into batches and samples.csv holds a row per sample and controller, so a count is
# bounded before anything is drawn; a larger study is several sweeps with different seeds
MAX_SAMPLES = 100_000


@dataclass(frozen=True)
class Vary:
    key: str  # as written: plant.Fc_pos, trajectory.speed, controller.fat.Q11, axes.y.plant.M, ...
    section: str  # plant | trajectory | path | controller
    label: str | None  # the controller label (section controller)
    param: str
    kind: str  # uniform | normal | values
    args: tuple  # (lo, hi) | (mean, sd) | (v0, v1, ...)
    relative: bool
    group: str
    where: str  # "[[vary]] #n" for messages
    axis: str | None = None  # plant: its axis; controller: the axis (axes.<axis>.controllers...), None for every axis


@dataclass
class SweepSpec:
    path: Path
    name: str
    description: str
    scenario: Scenario
    samples: int  # the number of samples (Monte Carlo: as given; grid: the product of the values groups)
    seed: int | None
    vary: list

    @property
    def groups(self) -> list[list[Vary]]:
        """The groups in the order of their first appearance."""
        order: dict = {}
        for v in self.vary:
            order.setdefault(v.group, []).append(v)
        return list(order.values())

    @property
    def grid(self) -> bool:
        return any(v.kind == "values" for v in self.vary)

    @property
    def keys(self) -> list[str]:
        return [v.key for v in self.vary]

    def draws(self, index: int) -> dict:
        """{key: drawn value} of sample ``index`` before ``relative`` is applied: a pure function of
        (seed, index)."""
        if not 0 <= index < self.samples:
            raise IndexError(f"sample {index} not in 0..{self.samples - 1}")
        groups = self.groups
        out = {}
        grid = [g for g in groups if g[0].kind == "values"]
        rest = index
        for g in reversed(grid):  # last group fastest, like itertools.product
            n = len(g[0].args)
            rest, j = divmod(rest, n)
            for v in g:
                out[v.key] = v.args[j]
        rng = np.random.default_rng([self.seed, index]) if self.seed is not None else None
        for g in groups:
            kind = g[0].kind
            if kind == "uniform":
                u = float(rng.random())
                for v in g:
                    lo, hi = v.args
                    out[v.key] = lo + u * (hi - lo)
            elif kind == "normal":
                z = float(rng.standard_normal())
                for v in g:
                    mean, sd = v.args
                    out[v.key] = mean + sd * z
        return {v.key: out[v.key] for v in self.vary}

    def values(self, index: int, bases: dict) -> dict:
        """{key: the value set in the scenario} of sample ``index``; ``bases`` {key: scenario value} for
        the relative keys (see ``relative_bases``)."""
        d = self.draws(index)
        return {v.key: (bases[v.key] * d[v.key] if v.relative else d[v.key]) for v in self.vary}

    def overrides(self, values: dict) -> dict:
        """The keyword arguments of Scenario.with_overrides for one sample's values ({key: value} of some or
        all of the varied keys; a key left out keeps the scenario's value)."""
        two = self.scenario.two_axes
        plant, ref, ctrls, axes = {}, {}, {}, {}
        for v in self.vary:
            if v.key not in values:
                continue
            value = values[v.key]
            if v.section == "plant":
                (axes.setdefault(v.axis, {}).setdefault("plant", {}) if two else plant)[v.param] = value
            elif v.section in ("trajectory", "path"):
                ref[v.param] = value
            elif v.axis is not None and two:
                axes.setdefault(v.axis, {}).setdefault("controllers", {}).setdefault(v.label, {})[v.param] = value
            else:
                ctrls.setdefault(v.label, {})[v.param] = value
        return {"plant": plant, self.scenario.reference_section: ref, "controllers": ctrls, "axes": axes}


def _number_pair(c: Checker, entry, kind, where, what):
    v = entry[kind]
    if not isinstance(v, list) or len(v) != 2 or not all(is_number(x) for x in v):
        c.fail(f"{where} {kind}", what, v)
    return float(v[0]), float(v[1])


def _vary(c: Checker, entry, n: int, scn: Scenario) -> Vary:
    where = f"[[vary]] #{n}"
    if not isinstance(entry, dict):
        c.fail(where, "a table", entry)
    c.keys(entry, VARY_KEYS, f"{where} ")
    ref = scn.reference_section  # trajectory (one axis) or path (two)
    forms = (f"plant.<param>, {ref}.<key>, controller.<label>.<param>, axes.<axis>.plant.<param> or "
             f"axes.<axis>.controllers.<label>.<param> (axes: {', '.join(scn.axes)})")
    key = entry.get("key")
    if not isinstance(key, str) or not key:
        c.fail(f"{where} key", forms, key)
    parts = key.split(".")
    labels = [ct.label for ct in scn.controllers]
    axis = None
    if parts[0] == "axes" and len(parts) >= 4:
        axis, parts = parts[1], parts[2:]
        if axis not in scn.axes:
            c.fail(f"{where} key", f"axes.<an axis of the scenario: {', '.join(scn.axes)}>...", key)
        if parts[0] == "controllers" and len(parts) == 3:
            parts = ["controller", *parts[1:]]
        elif parts[0] != "plant" or len(parts) != 2:
            c.fail(f"{where} key", forms, key)
    elif parts[0] == "plant" and len(parts) == 2:
        if scn.two_axes:
            c.fail(f"{where} key", f"axes.x.plant.{parts[1]} or axes.y.plant.{parts[1]} (a two-axis scenario has "
                   "a plant per axis)", key)
        axis = next(iter(scn.axes))
    if parts[0] == "plant" and len(parts) == 2:
        section, label, param = "plant", None, parts[1]
        if param not in PLANT_PARAMETERS:
            c.fail(f"{where} key", f"plant.<a PZTStage parameter: one of {', '.join(PLANT_PARAMETERS)}>", key)
    elif parts[0] == ref and len(parts) == 2:
        section, label, param = ref, None, parts[1]
        allowed = [k for k in KINDS[scn.reference_kind].keys if k not in ("kind", "waypoints", "points", "centre")]
        if param not in allowed:
            c.fail(f"{where} key", f"{ref}.<a number of the scenario's {scn.reference_kind} {ref}: one "
                   f"of {', '.join(allowed)}>", key)
    elif parts[0] == "controller" and len(parts) == 3:
        section, label, param = "controller", parts[1], parts[2]
        if label not in labels:
            c.fail(f"{where} key", f"controller.<label>.<param> with a label of the scenario ({', '.join(labels)})",
                   key)
    else:
        c.fail(f"{where} key", forms, key)
    given = [k for k in DISTRIBUTIONS if k in entry]
    if len(given) != 1:
        c.fail(where, "exactly one of uniform = [lo, hi], normal = [mean, sd], values = [...]",
               {k: entry[k] for k in given} or None)
    kind = given[0]
    if kind == "uniform":
        lo, hi = _number_pair(c, entry, kind, where, "[lo, hi]: two finite numbers with lo < hi")
        if not lo < hi:
            c.fail(f"{where} uniform", "[lo, hi]: two finite numbers with lo < hi", entry[kind])
        args = (lo, hi)
    elif kind == "normal":
        mean, sd = _number_pair(c, entry, kind, where, "[mean, sd]: two finite numbers with sd > 0")
        if not sd > 0:
            c.fail(f"{where} normal", "[mean, sd]: two finite numbers with sd > 0", entry[kind])
        args = (mean, sd)
    else:
        vals = entry[kind]
        if not isinstance(vals, list) or not vals or not all(is_number(x) for x in vals):
            c.fail(f"{where} values", "a non-empty list of finite numbers", vals)
        args = tuple(vals)  # ints stay ints (e.g. trajectory.cycles)
    relative = entry.get("relative", False)
    if not isinstance(relative, bool):
        c.fail(f"{where} relative", "true or false", relative)
    if relative and section == "plant" and not is_number(scn.axes[axis].plant.get(param)):
        c.fail(f"{where} relative", f"a key with a number in the scenario ({key})", scn.axes[axis].plant.get(param))
    if relative and section == ref and not is_number(scn.reference.get(param)):
        c.fail(f"{where} relative", f"a key with a number in the scenario ({key})", scn.reference.get(param))
    group = entry.get("group", key)
    if "group" in entry:
        c.name(group, f"{where} group", "a group name: 1 to 120 letters, digits, '_', '-', '.'")
        group = f"group:{group}"
    return Vary(key, section, label, param, kind, args, relative, group, where, axis)


def load_spec(path) -> SweepSpec:
    """Read and validate a sweep spec (and its scenario); raise ScenarioError naming the file and the key."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: expected a sweep spec .toml file, got a folder")
    if not path.is_file():
        raise ScenarioError(f"{path}: no such sweep spec file")
    doc = load_toml(path)
    c = Checker(path)
    c.keys(doc, TOP_KEYS, "")
    name = c.name(doc.get("name", path.stem), "name")
    description = doc.get("description", "")
    if not isinstance(description, str):
        c.fail("description", "a string", description)
    sc = doc.get("scenario")
    if not isinstance(sc, str) or not sc:
        c.fail("scenario", "the path of a scenario file, relative to the spec", sc)
    scn_path = referenced_scenario(path.parent, sc)
    if scn_path is None:
        c.fail("scenario", "the path of an existing scenario file, relative to the spec, or the name of a bundled "
               "scenario (`pztsim scenarios`)", sc)
    scn = load_scenario(scn_path)
    entries = doc.get("vary")
    if not isinstance(entries, list) or not entries:
        c.fail("[[vary]]", "at least one [[vary]] table", entries)
    vary = [_vary(c, e, i + 1, scn) for i, e in enumerate(entries)]
    seen = set()
    for v in vary:
        if v.key in seen:
            c.fail(f"{v.where} key", "a key not varied by another [[vary]] table", v.key)
        seen.add(v.key)
    groups: dict = {}
    for v in vary:
        groups.setdefault(v.group, []).append(v)
    for members in groups.values():
        first = members[0]
        for v in members[1:]:
            if v.kind != first.kind:
                c.fail(f"{v.where} group", f"keys of one distribution in a group ({first.key} has {first.kind})",
                       v.group.removeprefix("group:"))
            if v.kind == "values" and len(v.args) != len(first.args):
                c.fail(f"{v.where} values", f"{len(first.args)} values, as {first.key} of the same group",
                       list(v.args))
    is_grid = any(v.kind == "values" for v in vary)
    random = any(v.kind != "values" for v in vary)
    if is_grid:
        if "samples" in doc:
            c.fail("samples", "no samples with values = [...] (the sweep is their full factorial)", doc["samples"])
        samples = math.prod(len(g[0].args) for g in groups.values() if g[0].kind == "values")
        if samples > MAX_SAMPLES:
            c.fail("[[vary]] values", f"a grid of at most {MAX_SAMPLES} points (split the study)",
                   f"{samples:.3g} points")
    else:
        if "samples" not in doc:
            c.fail("samples", "a whole number >= 1 (Monte Carlo)", None)
        samples = c.whole(doc["samples"], "samples", minimum=1)
        if samples > MAX_SAMPLES:
            c.fail("samples", f"at most {MAX_SAMPLES} (a larger study: several sweeps with different seeds)", samples)
    seed = doc.get("seed")
    if random or "seed" in doc:
        if seed is None:
            c.fail("seed", "a whole number >= 0 (required with uniform or normal draws)", None)
        seed = c.whole(seed, "seed", minimum=0)
    return SweepSpec(path=path, name=name, description=description, scenario=scn, samples=samples, seed=seed,
                     vary=vary)


