"""The modelDescription.xml that pythonfmu writes, completed (pztsim/fmu/build.py calls these).

pythonfmu writes no units, no InitialUnknowns and no output dependencies.  Here
  - each variable's unit is read from the "[unit]" that ends its description, and written as the ``unit``
    attribute plus UnitDefinitions (SI base-unit exponents);
  - ModelStructure is rebuilt: Outputs and InitialUnknowns, with the direct dependencies that the slave
    script declares in its module-level literal ``OUTPUT_DEPENDENCIES = {output: [inputs...]}``;
  - needsExecutionTool="false", canHandleVariableCommunicationStepSize="true",
    canGetAndSetFMUstate="true" and a DefaultExperiment at the paper's 400 Hz are set;
  - ``VendorAnnotations/Tool[@name="pztsim"]/Build`` records what the build knows (annotate).
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import BuildError

# --- units ----------------------------------------------------------------------------------------------
_BASE = ("kg", "m", "s", "A")
_SYMBOLS = {  # symbol -> exponents of (kg, m, s, A)
    "kg": (1, 0, 0, 0), "m": (0, 1, 0, 0), "s": (0, 0, 1, 0), "A": (0, 0, 0, 1),
    "N": (1, 1, -2, 0), "V": (1, 2, -3, -1), "Hz": (0, 0, -1, 0), "J": (1, 2, -2, 0), "W": (1, 2, -3, 0),
    "rad": (0, 0, 0, 0), "1": (0, 0, 0, 0),
}
_UNIT_RE = re.compile(r"\[([^\[\]]+)\]\s*$")
DISPLAY_UNITS = {"m": (("mm", "1000"), ("um", "1000000"))}  # factor: display value = factor * SI value
DISPLAY_UM = {"e", "z", "phi", "encoder_resolution", "atol_x"}  # lengths shown in um; other lengths in mm
# the paper's 400 Hz step; stop: the default trajectory (0.5 s dwell, 5 mm at 5 mm/s, 0.5 s dwell); the
# tolerance is the plant integrator's default rtol (the plant's `rtol` parameter sets it; FMI's is not used)
DEFAULT_EXPERIMENT = {"startTime": "0.0", "stopTime": "2.0", "tolerance": "1e-09", "stepSize": "0.0025"}


def unit_exponents(unit: str) -> tuple[int, ...]:
    """Exponents of kg, m, s, A for a unit string like "N.s/m", "V/(m.s)", "m/s2", "1/s", "1"."""
    num, _, den = unit.partition("/")
    den = den.strip("()")
    total = [0, 0, 0, 0]
    for part, sign in ((num, 1), (den, -1)):
        if not part:
            continue
        for token in part.split("."):
            m = re.fullmatch(r"([A-Za-z]+|1)(-?\d*)", token)
            if not m or m.group(1) not in _SYMBOLS:
                raise BuildError(f"unit {unit!r}: unknown symbol {token!r}; expected products of {sorted(_SYMBOLS)}")
            power = int(m.group(2)) if m.group(2) else 1
            for i, e in enumerate(_SYMBOLS[m.group(1)]):
                total[i] += sign * power * e
    return tuple(total)


def output_dependencies(script: Path) -> dict[str, list[str]]:
    """The literal OUTPUT_DEPENDENCIES of a slave script, read without importing it."""
    tree = ast.parse(script.read_text(), filename=str(script))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "OUTPUT_DEPENDENCIES" for t in node.targets):
            return ast.literal_eval(node.value)
    raise BuildError(f"{script}: no module-level OUTPUT_DEPENDENCIES = {{output: [inputs]}} literal")


def complete_model_description(xml_bytes: bytes, deps: dict[str, list[str]], source: str) -> bytes:
    root = ET.fromstring(xml_bytes)
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    cs.set("canHandleVariableCommunicationStepSize", "true")
    cs.set("canGetAndSetFMUstate", "true")
    cs.set("canBeInstantiatedOnlyOncePerProcess", "false")

    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    units = {}
    for v in variables:
        name = v.get("name")
        desc = v.get("description") or ""
        m = _UNIT_RE.search(desc)
        typ = v[0]
        if typ.tag != "Real":
            continue
        if not m:
            raise BuildError(f"{source}: variable {name!r} has no unit; expected its description to end in [unit]")
        unit = m.group(1)
        units[unit] = unit_exponents(unit)
        typ.set("unit", unit)
        v.set("description", desc[: m.start()].rstrip())

    # positions are shown in mm (travel) or um (errors, deflections, resolutions) by tools that can
    for v in variables:
        typ = v[0]
        if typ.tag == "Real" and typ.get("unit") == "m":
            typ.set("displayUnit", "um" if v.get("name") in DISPLAY_UM else "mm")

    # UnitDefinitions go right after the CoSimulation element (schema order)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    ud = ET.Element("UnitDefinitions")
    for unit, exps in sorted(units.items()):
        u = ET.SubElement(ud, "Unit", name=unit)
        attrs = {b: str(e) for b, e in zip(_BASE, exps) if e}
        ET.SubElement(u, "BaseUnit", attrs)
        for dname, factor in DISPLAY_UNITS.get(unit, ()):
            ET.SubElement(u, "DisplayUnit", name=dname, factor=factor)
    root.insert(list(root).index(cs) + 1, ud)

    # no build time in the description (reproducible builds); the GUID is set from the contents later
    root.attrib.pop("generationDateAndTime", None)
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    de = ET.Element("DefaultExperiment", DEFAULT_EXPERIMENT)
    root.insert(list(root).index(root.find("ModelVariables")), de)

    outputs = [v.get("name") for v in variables if v.get("causality") == "output"]
    if sorted(outputs) != sorted(deps):
        raise BuildError(f"{source}: OUTPUT_DEPENDENCIES names {sorted(deps)}, but the outputs are {sorted(outputs)}")
    inputs = {v.get("name") for v in variables if v.get("causality") == "input"}
    for out, ins in deps.items():
        bad = [i for i in ins if i not in inputs]
        if bad:
            raise BuildError(f"{source}: OUTPUT_DEPENDENCIES[{out!r}] names {bad}, which are not inputs")
    old = root.find("ModelStructure")
    if old is not None:
        root.remove(old)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    init = ET.SubElement(ms, "InitialUnknowns")
    for name in outputs:
        dep = " ".join(str(index[i]) for i in sorted(deps[name], key=index.get))
        kinds = " ".join("dependent" for _ in deps[name])
        for parent in (outs, init):
            attrs = {"index": str(index[name]), "dependencies": dep}
            if kinds:
                attrs["dependenciesKind"] = kinds
            ET.SubElement(parent, "Unknown", attrs)
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


# --- the archive: isolated packages, the status shim, reproducible bytes -----------------------------------


TOOL_NAME = "pztsim"  # VendorAnnotations/Tool[@name="pztsim"]/Build: what pztsim build records in an FMU


def annotate(md: bytes, **attrs) -> bytes:
    """modelDescription.xml with these attributes set on ``VendorAnnotations/Tool[@name="pztsim"]/Build``, the
    one element the schema allows a Tool (``sources``: the digest of the sources; ``missingShim``: the
    platforms built without the status shim)."""
    root = ET.fromstring(md)
    va = root.find("VendorAnnotations")
    if va is None:
        va = ET.Element("VendorAnnotations")
        # schema order: ... DefaultExperiment, VendorAnnotations, ModelVariables
        root.insert(list(root).index(root.find("ModelVariables")), va)
    tool = va.find(f"Tool[@name='{TOOL_NAME}']")
    if tool is None:
        tool = ET.SubElement(va, "Tool", name=TOOL_NAME)
    build = tool.find("Build")
    if build is None:
        build = ET.SubElement(tool, "Build")
    for k, v in attrs.items():
        build.set(k, v)
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def mark_missing_shim(md: bytes, platforms) -> bytes:
    """modelDescription.xml marked ``VendorAnnotations/Tool[@name="pztsim"]/Build missingShim="..."``."""
    return annotate(md, missingShim=" ".join(platforms),
                    reason="built with --allow-missing-shim: pythonfmu's binary alone, without the status shim")
