"""`pztsim export-ssp`: one closed loop of a scenario as an SSP 1.0 archive for other FMI tools.

The archive (``FILE.ssp``, a zip):

    SystemStructure.ssd              the system: three components, the closed-loop connections,
                                     units, a DefaultExperiment with the OSP fixed-step annotation
    resources/TrajectoryGenerator.fmu, resources/<controller>.fmu, resources/PZTStage.fmu
    resources/<element>.ssv          one parameter set per component (bound in the .ssd), each named
                                     PARAMETER_SET ("pztsim"): ecospy groups the sets of all components
                                     by that name and applies them at init(parameter_set="pztsim")

Components are named as the master names its instances: ``trajectory``, the controller's label,
``plant``.  Connections: trajectory.x_ref/v_ref/a_ref -> controller.x_ref/v_ref/a_ref,
plant.x -> controller.x_meas, controller.u -> plant.u.  The parameter sets hold exactly what
``pztsim run`` sets: every plant parameter (the preset plus the scenario's overrides, x0 included), the
trajectory generator's parameters, and the controller's ``[controller.parameters]``.

SSP has no feedthrough: a tool that runs the archive couples the FMUs its own way.  OSP libcosim's
fixed-step algorithm is Jacobi-like (docs/other_tools.md says exactly how); ``pztsim run`` with
``[run] coupling = "jacobi"`` reproduces it.  ``[run] delay_steps`` cannot be expressed in SSP and is
refused.  Running an archive in another master: pztsim/ssp/run.py.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ..atomic import atomic_file
from ..errors import UserError

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
NAMESPACES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}
for _prefix, _uri in NAMESPACES.items():
    ET.register_namespace(_prefix, _uri)

PARAMETER_SET = "pztsim"  # the name of every component's ssv:ParameterSet (ecospy applies sets by name)

_SSC_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
              "String": "String"}


def qname(prefix, tag):
    return f"{{{NAMESPACES[prefix]}}}{tag}"


@dataclass
class SspComponent:
    name: str
    fmu: Path
    model_description: object  # fmpy ModelDescription
    parameters: dict = field(default_factory=dict)

    @property
    def resource(self) -> str:
        return f"resources/{self.fmu.name}"

    @property
    def variables(self):
        return {v.name: v for v in self.model_description.modelVariables}


# --- the system ------------------------------------------------------------------------------------------

def closed_loop_components(scenario, label: str, fmu_dir) -> tuple[object, list[SspComponent], list]:
    """(scenario, components, connections) for one controller of a scenario: its system description
    (pztsim/system.py) for a Jacobi master, validated the way ``pztsim run`` validates it (and with the
    project FMUs built when missing or stale).  Connections are (start element, connector, end element,
    connector)."""
    from ..fmi import load_fmu
    from ..runner import prepare

    prep = prepare([scenario], fmu_dir)[0]
    scn = prep.scn
    labels = [c.label for c in scn.controllers]
    if label not in labels:
        raise UserError(f"{scn.path}: --label {label!r}: expected one of the scenario's controllers {labels}")
    if scn.delay_steps:
        raise UserError(f"{scn.path}: [run] delay_steps = {scn.delay_steps}: an SSP archive cannot express a "
                        "computation delay; expected delay_steps = 0 for export-ssp")
    # every SSP master this archive is for couples with one step of delay (Jacobi): the project's
    # controllers compensate it, exactly as `pztsim run` does with coupling = "jacobi"
    system = prep.system(label, coupling="jacobi")
    comps = []
    for c in system.components:
        model = load_fmu(prep.fmu_file(c))
        comps.append(SspComponent(c.name, model.path, model.md, dict(c.parameters)))
    conns = [(c.source, c.output, c.target, c.input) for c in system.connections]
    by_name = {}
    for c in comps:
        if by_name.setdefault(c.fmu.name, c.fmu) != c.fmu:
            raise UserError(f"{scn.path}: [[controller]] {label} fmu: its file name {c.fmu.name!r} collides with "
                            "a project FMU inside the archive's resources/; rename the controller's .fmu")
    return scn, comps, conns


def _typed_value(comp: SspComponent, name, value):
    var = comp.variables.get(name)
    if var is None or var.causality not in ("parameter", "input"):
        raise UserError(f"{comp.fmu.name}: {name!r} is not a parameter of the FMU (element {comp.name!r})")
    kind = _SSC_TYPES.get(var.type)
    if kind == "Real":
        v = float(value)
        if not math.isfinite(v):
            raise UserError(f"{comp.name}.{name}: expected a finite number, got {value!r}")
        return kind, repr(v)
    if kind == "Integer":
        if isinstance(value, bool) or float(value) != int(value):
            raise UserError(f"{comp.name}.{name}: expected a whole number (Integer parameter), got {value!r}")
        return kind, str(int(value))
    if kind == "Boolean":
        return kind, "true" if bool(value) else "false"
    raise UserError(f"{comp.name}.{name}: parameters of type {var.type} are not exported")


def parameter_set_xml(comp: SspComponent) -> bytes:
    root = ET.Element(qname("ssv", "ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
    params = ET.SubElement(root, qname("ssv", "Parameters"))
    for name, value in comp.parameters.items():
        kind, text = _typed_value(comp, name, value)
        p = ET.SubElement(params, qname("ssv", "Parameter"), {"name": name})
        ET.SubElement(p, qname("ssv", kind), {"value": text})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def system_structure_xml(name: str, comps: list[SspComponent], conns: list, step: float, start: float, stop: float,
                         description: str = "") -> bytes:
    connected_inputs = {(b, bc) for _, _, b, bc in conns}
    units = {}
    root = ET.Element(qname("ssd", "SystemStructureDescription"),
                      {"version": "1.0", "name": name, "generationTool": "pztsim export-ssp"})
    system = ET.SubElement(root, qname("ssd", "System"), {"name": name, "description": description})
    elements = ET.SubElement(system, qname("ssd", "Elements"))
    for comp in comps:
        el = ET.SubElement(elements, qname("ssd", "Component"), {"name": comp.name, "source": comp.resource,
                                                              "type": "application/x-fmu-sharedlibrary"})
        cons = ET.SubElement(el, qname("ssd", "Connectors"))
        for var in comp.model_description.modelVariables:
            # every output (observable), and only the inputs that are connected: fmpy.ssp expects a
            # connection for every declared input
            if var.causality == "output" or (var.causality == "input" and (comp.name, var.name) in connected_inputs):
                c = ET.SubElement(cons, qname("ssd", "Connector"), {"name": var.name, "kind": var.causality})
                attrs = {}
                if var.type == "Real" and var.unit:
                    attrs["unit"] = var.unit
                    units[var.unit] = None
                ET.SubElement(c, qname("ssc", _SSC_TYPES[var.type]), attrs)
        if comp.parameters:
            pb = ET.SubElement(el, qname("ssd", "ParameterBindings"))
            ET.SubElement(pb, qname("ssd", "ParameterBinding"), {"type": "application/x-ssp-parameter-set",
                                                             "source": f"resources/{comp.name}.ssv"})
    cs = ET.SubElement(system, qname("ssd", "Connections"))
    for a, ac, b, bc in conns:
        ET.SubElement(cs, qname("ssd", "Connection"), {"startElement": a, "startConnector": ac, "endElement": b,
                                                    "endConnector": bc})
    # units of the connectors, from the FMUs' own UnitDefinitions
    defs = {}
    for comp in comps:
        for u in comp.model_description.unitDefinitions:
            defs.setdefault(u.name, u.baseUnit)
    if units:
        us = ET.SubElement(root, qname("ssd", "Units"))
        for uname in sorted(units):
            u = ET.SubElement(us, qname("ssc", "Unit"), {"name": uname})
            bu = defs.get(uname)
            attrs = {}
            if bu is not None:
                for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                    if getattr(bu, k, 0):
                        attrs[k] = str(getattr(bu, k))
                if getattr(bu, "factor", 1.0) not in (None, 1.0):
                    attrs["factor"] = repr(float(bu.factor))
                if getattr(bu, "offset", 0.0) not in (None, 0.0):
                    attrs["offset"] = repr(float(bu.offset))
            ET.SubElement(u, qname("ssc", "BaseUnit"), attrs)
    de = ET.SubElement(root, qname("ssd", "DefaultExperiment"), {"startTime": repr(float(start)),
                                                              "stopTime": repr(float(stop))})
    ann = ET.SubElement(ET.SubElement(de, qname("ssd", "Annotations")), qname("ssc", "Annotation"),
                        {"type": OSP_ANNOTATION})
    algo = ET.SubElement(ann, qname("osp", "Algorithm"))
    ET.SubElement(algo, qname("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(float(step))})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def check_step(step: float, where: str):
    """libcosim counts time in integer nanoseconds: the step must be a whole number of them."""
    ns = step * 1e9
    if abs(ns - round(ns)) > 1e-6 or round(ns) < 1:
        raise UserError(f"{where}: [run] step = {step!r} s: expected a whole number of nanoseconds (libcosim's "
                        "time resolution)")


def write_ssp(out: Path, name: str, comps: list[SspComponent], conns: list, step: float, start: float, stop: float,
              description: str = "") -> Path:
    """Write the archive atomically: a staged file renamed into place; nothing is left on failure."""
    out = Path(out)
    ssd = system_structure_xml(name, comps, conns, step, start, stop, description)
    ssvs = {f"resources/{c.name}.ssv": parameter_set_xml(c) for c in comps if c.parameters}
    with atomic_file(out) as staged, zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for resource, fmu in {c.resource: c.fmu for c in comps}.items():
            z.write(fmu, resource)
        for arc, data in ssvs.items():
            z.writestr(arc, data)
    return out


def export_ssp(scenario, label: str, out, fmu_dir=None) -> Path:
    """Write the closed loop of ``scenario`` (a path or a Scenario) with controller ``label`` as the SSP
    archive ``out`` (a file name ending in .ssp); FMUs from ``fmu_dir`` (default: the per-user FMU cache, pztsim/fmu/sources.py,
    built when missing or stale).  Two-axis scenarios give the five-component system.  Returns the
    archive's path; raises UserError for the user's mistakes."""
    from .. import apiargs
    from ..scenario import Scenario

    apiargs.path_or("export_ssp", "scenario", scenario, (Scenario,), "a Scenario")
    apiargs.text("export_ssp", "label", label)
    apiargs.path("export_ssp", "out", out)
    apiargs.path("export_ssp", "fmu_dir", fmu_dir, optional=True)
    out = Path(out)
    if out.suffix != ".ssp":
        raise UserError(f"--out {out}: expected a file name ending in .ssp (libcosim opens archives by that suffix)")
    if out.is_dir():
        raise UserError(f"--out {out}: is a directory; expected a file name ending in .ssp")
    scn, comps, conns = closed_loop_components(scenario, label, fmu_dir)
    check_step(scn.step, str(scn.path))
    from ..fmi import check_loads

    for comp in comps:  # an FMU that does not load here would fail in every host; refused before writing
        check_loads(comp.fmu)
    return write_ssp(out, scn.name, comps, conns, scn.step, 0.0, scn.stop, f"closed loop of scenario {scn.name}, {label}")
