"""Every sample's values and validated scenario, built on the client before anything is submitted.

``relative_bases`` reads the scenario's (or the controller FMU's) value of each relative key;
``sample_scenarios`` applies each sample's draws and validates the result exactly as ``pztsim run`` would.
A draw that makes an impossible scenario raises ScenarioError naming the spec file, the [[vary]] entries
to blame and the sample.  The entries to blame are found by validating again: with the sample's value of
one varied key alone (every other key at the scenario's value), the keys that fail alone; when none does
(a combination fails), the keys without whose value the others pass; else every varied key.  Nothing
reads the text of an error to find them.
"""

from __future__ import annotations

from ..checks import Checker, is_number
from ..errors import ScenarioError
from ..scenario import Scenario
from .spec import SweepSpec, Vary


def relative_bases(spec: SweepSpec, fmu_dir) -> dict:
    """{key: the scenario's value} of every relative key.  A controller parameter that the scenario does
    not set has its FMU's start value (so the FMU must be there).  Also checks that a varied controller
    parameter is a parameter of its FMU."""
    from ..fmi import load_fmu as load_model
    from ..runner import resolve_controller_fmu

    scn = spec.scenario
    c = Checker(spec.path)
    bases = {}
    for v in spec.vary:
        if v.section == "plant":
            base = scn.axes[v.axis].plant[v.param]
        elif v.section in ("trajectory", "path"):
            base = scn.reference.get(v.param)
        else:
            ctrl = next(ct for ct in scn.controllers if ct.label == v.label)
            model = load_model(resolve_controller_fmu(scn, ctrl.fmu, fmu_dir))
            var = model.variables.get(v.param)
            if var is None or var.causality != "parameter":
                c.fail(f"{v.where} key", f"a parameter of {model.path.name} (one of "
                       f"{', '.join(model.names('parameter'))})", v.key)
            base = ctrl.parameters[v.axis or next(iter(scn.axes))].get(v.param, var.start)
            if isinstance(base, str):
                try:
                    base = float(base)
                except ValueError:
                    pass
            if v.relative and not is_number(base):
                c.fail(f"{v.where} relative", "a parameter with a number in the scenario or the FMU", base)
        if v.relative:
            bases[v.key] = float(base)
    return bases


def _scenario(spec: SweepSpec, values: dict, fmu_dir, check: bool) -> Scenario:
    """The base scenario with ``values`` ({key: value} of some varied keys), validated; with ``check`` also
    against the FMUs in ``fmu_dir`` (runner.prepare, without building).  Raises ScenarioError."""
    from ..runner import prepare

    scn = spec.scenario.with_overrides(**spec.overrides(values))
    if check:
        prepare([scn], fmu_dir, build=False)
    return scn


def _to_blame(spec: SweepSpec, values: dict, fmu_dir, check: bool) -> list[Vary]:
    """The [[vary]] entries to blame for the invalid sample ``values``: those whose value alone (every other
    key at the scenario's value) makes an invalid scenario; else, a combination, those without whose value
    the others make a valid one; else all."""
    def valid(vals: dict) -> bool:
        try:
            _scenario(spec, vals, fmu_dir, check)
        except ScenarioError:
            return False
        return True

    alone = [v for v in spec.vary if not valid({v.key: values[v.key]})]
    if alone:
        return alone
    needed = [v for v in spec.vary if valid({k: x for k, x in values.items() if k != v.key})]
    return needed or list(spec.vary)


def sample_scenarios(spec: SweepSpec, bases: dict, fmu_dir=None) -> list[tuple[dict, Scenario]]:
    """(values, validated Scenario) of every sample; ScenarioError naming the spec key and the sample when
    a draw makes an impossible scenario.  With ``fmu_dir``, controller parameters are checked against the
    FMUs as ``pztsim run`` does (runner.prepare, without building)."""
    check_ctrl = fmu_dir is not None and any(v.section == "controller" for v in spec.vary)
    out = []
    for i in range(spec.samples):
        values = spec.values(i, bases)
        check = check_ctrl or (fmu_dir is not None and i == 0)
        try:
            scn = _scenario(spec, values, fmu_dir, check)
        except ScenarioError as exc:
            msg = str(exc).removeprefix(f"{spec.scenario.path}: ")
            blamed = _to_blame(spec, values, fmu_dir, check)
            # the blamed keys and their values only, at most 8 of them: one line under 2 kB however many keys vary
            where = ", ".join(f"{v.where} key {v.key}" for v in blamed[:8]) + (
                f" (and {len(blamed) - 8} more)" if len(blamed) > 8 else "")
            got = {v.key: values[v.key] for v in blamed[:8]}
            raise ScenarioError(f"{spec.path}: {where}: expected draws that make a valid scenario, got "
                                f"{got!r} at sample {i}: {msg[:600]}") from None
        out.append((values, scn))
    return out
