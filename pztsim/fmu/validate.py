"""`pztsim validate [PATH...]` and `pztsim fmu-tables`: the FMUs as other FMI tools see them.

``validate`` runs fmpy's validation (schema and model-description rules) on every FMU in the given
folders or files (default: the FMU cache, pztsim/fmu/sources.py) and the FMI rules any importing tool relies on
(``fmi_checks``: the model structure, the units it uses defined, a binary for this platform).  On the FMUs
``pztsim build`` made (the project's and your own scripts', marked ``VendorAnnotations/Tool[@name="pztsim"]``)
it also checks this project's build rules (``build_checks``):

- every Real variable has a unit, declared in UnitDefinitions;
- ``needsExecutionTool="false"`` (the FMU runs in the importing process; it needs a Python there, see
  docs/other_tools.md, but no separate tool);
- ``canHandleVariableCommunicationStepSize="true"`` and ``canGetAndSetFMUstate="true"`` are declared;
- ModelStructure: ``Outputs`` lists every output, ``InitialUnknowns`` lists exactly the outputs whose
  initial is approx/calculated plus the calculated parameters (FMI 2.0 section 2.2.8), and the
  dependencies of outputs name inputs only;
- a binary for this platform is in the archive, and every platform's binary is the status shim built for
  that platform (pztsim/fmu/native.py) with pythonfmu's binary next to it; an FMU built with
  ``--allow-missing-shim`` (marked ``VendorAnnotations/Tool[@name="pztsim"]/Build missingShim``) fails;
- resources/fmu_guid.txt holds the GUID (the shim checks fmi2Instantiate's fmuGUID against it);
- a reproducible archive: the GUID is a hash of the contents, every zip entry has the fixed date
  1980-01-01 00:00 and mode 0644, no byte-code caches (two builds of the same sources: identical bytes);
- a DefaultExperiment with startTime, stopTime, tolerance and stepSize; the unit m with display units mm
  and um; no discrete dimensionless Real outputs (counts and flags are Integer).

One line per FMU (``ok`` or ``FAIL`` with every problem); exit 0 only when all pass, 1 when one fails,
2 for a path that does not exist or holds no FMU.

``fmu-tables [PATH...] --out FILE.md`` writes the variable tables of every FMU (name, causality,
variability, type, unit, start, description), generated from modelDescription.xml, for the README's
"Using the FMUs in other tools" section (docs/fmu_variables.md); ``--check`` compares instead of writing.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from types import SimpleNamespace
from pathlib import Path

from ..errors import UserError


def find_fmus(paths) -> list[Path]:
    """The .fmu files named by PATHs (folders are searched, not recursively), sorted by name."""
    found = []
    for p in map(Path, paths):
        if p.is_dir():
            found += sorted(p.glob("*.fmu"))
        elif p.is_file() and p.suffix == ".fmu":
            found.append(p)
        else:
            raise UserError(f"{p}: no such folder or .fmu file")
    if not found:
        raise UserError(f"no .fmu file in {', '.join(map(str, paths))}; build them first (pztsim build)")
    return found


def _platform_binary() -> str:
    from fmpy import platform

    return platform


def _read(fmu: Path):
    """(archive names, modelDescription root, fmpy's ModelDescription) or a problem text."""
    from fmpy import read_model_description

    from ..archive import check_archive, read_document

    try:
        check_archive(fmu, "FMU")
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            root = ET.fromstring(read_document(z, "modelDescription.xml", fmu))
    except UserError as exc:
        return str(exc).removeprefix(f"FMU {fmu}: ")
    except (OSError, zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        return f"not an FMU archive with a readable modelDescription.xml ({exc})"
    try:
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:  # fmpy raises many kinds for a malformed description
        return f"modelDescription.xml cannot be read ({exc})"
    if md.coSimulation is None:
        return "no CoSimulation element: not a co-simulation FMU"
    return names, root, md


def fmi_checks(fmu: Path) -> list[str]:
    """The FMI 2.0 rules an importing tool relies on, for any FMU (besides fmpy's validation): the model
    structure (every output in Outputs, InitialUnknowns exactly the outputs with initial approx/calculated
    and the calculated parameters, dependencies on inputs only), the units it uses defined, a binary for this
    platform."""
    read = _read(fmu)
    if isinstance(read, str):
        return [read]
    names, root, md = read
    problems = []
    units = {u.name for u in md.unitDefinitions}
    undefined = sorted({v.unit for v in md.modelVariables if v.type == "Real" and v.unit and v.unit not in units})
    if undefined:
        problems.append(f"units used but not in UnitDefinitions: {undefined}")
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    listed_out = [u.variable.name for u in md.outputs]
    if sorted(listed_out) != sorted(v.name for v in outputs):
        problems.append(f"ModelStructure/Outputs lists {sorted(listed_out)}, expected every output "
                        f"{sorted(v.name for v in outputs)}")
    required = sorted([v.name for v in outputs if (v.initial or "calculated") in ("approx", "calculated")] +
                      [v.name for v in md.modelVariables if v.causality == "calculatedParameter"])
    listed_init = sorted(u.variable.name for u in md.initialUnknowns)
    missing = [n for n in required if n not in listed_init]
    extra = [n for n in listed_init if n not in required]
    if missing:
        problems.append(f"InitialUnknowns is missing {missing}")
    if extra:
        problems.append(f"InitialUnknowns lists {extra}, which must not be there (initial='exact' or not an output)")
    for u in md.outputs:
        bad = [d.name for d in (u.dependencies or []) if d.causality != "input"]
        if bad:
            problems.append(f"output {u.variable.name!r} depends on {bad}, which are not inputs")
    lib = {"linux64": ".so", "win64": ".dll", "darwin64": ".dylib"}
    plat = _platform_binary()
    wanted = f"binaries/{plat}/{md.coSimulation.modelIdentifier}{lib.get(plat, '')}"
    if wanted not in names:
        problems.append(f"no binary for this platform ({wanted})")
    return problems


def built_by_pztsim(fmu: Path) -> bool:
    """An FMU ``pztsim build`` made (it carries ``VendorAnnotations/Tool[@name="pztsim"]``): this project's
    build rules apply to it."""
    from .model_description import TOOL_NAME

    read = _read(fmu)
    return not isinstance(read, str) and read[1].find(f"VendorAnnotations/Tool[@name='{TOOL_NAME}']") is not None


def build_checks(fmu: Path) -> list[str]:
    """This project's build rules (the module docstring), for the FMUs ``pztsim build`` makes: a unit on every
    Real, the capability flags, a reproducible archive, the DefaultExperiment, the display units, Integer
    counts, and the status shim on every platform."""
    read = _read(fmu)
    if isinstance(read, str):
        return [read]
    names, root, md = read
    problems = []
    cs_el = root.find("CoSimulation")
    if cs_el.get("needsExecutionTool", "false") != "false":
        problems.append(f"needsExecutionTool={cs_el.get('needsExecutionTool')!r}, expected 'false'")
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate"):
        if cs_el.get(flag) != "true":
            problems.append(f"{flag}={cs_el.get(flag)!r}, expected 'true'")
    no_unit = [v.name for v in md.modelVariables if v.type == "Real" and not v.unit and not
               (v.declaredType is not None and v.declaredType.unit)]
    if no_unit:
        problems.append(f"Real variables without a unit: {no_unit}")
    problems += reproducibility_checks(fmu, root)
    de = root.find("DefaultExperiment")
    missing_de = [a for a in ("startTime", "stopTime", "tolerance", "stepSize") if de is None or de.get(a) is None]
    if missing_de:
        problems.append(f"DefaultExperiment lacks {missing_de}")
    for u in md.unitDefinitions:
        if u.name == "m":
            shown = {d.name for d in u.displayUnits}
            if not {"mm", "um"} <= shown:
                problems.append(f"unit m has display units {sorted(shown)}, expected mm and um")
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    counts = [v.name for v in outputs if v.type == "Real" and v.variability == "discrete" and
              (v.unit or "") in ("", "1")]
    if counts:
        problems.append(f"discrete dimensionless Real outputs {counts}: counts and flags should be Integer")
    problems += shim_checks(fmu, root, md.coSimulation.modelIdentifier)
    from .documentation import DOC_ENTRY

    with zipfile.ZipFile(fmu) as z:
        if DOC_ENTRY not in z.namelist():
            problems.append(f"no {DOC_ENTRY} (FMI 2.0's documentation entry page; the FMI Cross-Check asks for it)")
    return problems


def own_checks(fmu: Path) -> list[str]:
    """Every check of a project FMU: the FMI rules and this project's build rules; [] when it passes."""
    return fmi_checks(fmu) + build_checks(fmu)


def shim_checks(fmu: Path, root, identifier: str) -> list[str]:
    """The status shim in front of pythonfmu's binary on every platform, and the GUID it checks."""
    from .build import GUID_RESOURCE
    from .model_description import TOOL_NAME
    from .native import shim_problems

    problems = []
    for tool in root.findall("VendorAnnotations/Tool"):
        mark = tool.find("Build")
        if tool.get("name") == TOOL_NAME and mark is not None and mark.get("missingShim"):
            problems.append(f"built without the status shim for {mark.get('missingShim')} (pztsim build "
                            "--allow-missing-shim): it would return OK for misuse and crash on a freed state")
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        problems += shim_problems(names, z.read, identifier)
        if GUID_RESOURCE not in names:
            problems.append(f"no {GUID_RESOURCE}: the status shim cannot check fmi2Instantiate's GUID")
        elif z.read(GUID_RESOURCE).decode("utf-8", "replace").strip() != root.get("guid"):
            problems.append(f"{GUID_RESOURCE} holds {z.read(GUID_RESOURCE)[:60]!r}, not the GUID {root.get('guid')}")
    return problems


def reproducibility_checks(fmu: Path, root) -> list[str]:
    """A reproducible archive (pztsim build): the GUID is the hash of the contents (pztsim.fmu.build.content_guid),
    every entry has the fixed zip date 1980-01-01 and mode 0644, no byte-code caches."""
    from .build import ZIP_DATE, content_guid

    problems = []
    with zipfile.ZipFile(fmu) as z:
        infos = [i for i in z.infolist() if not i.is_dir()]
        entries = {i.filename: z.read(i.filename) for i in infos}
    if root.get("guid") != content_guid(entries):
        problems.append(f"GUID {root.get('guid')} is not the hash of the archive's contents (pztsim.fmu.build."
                        "content_guid): not a reproducible build")
    dated = sorted({i.date_time for i in infos} - {ZIP_DATE})
    if dated:
        problems.append(f"zip entries carry a build date ({dated[0]}...), expected {ZIP_DATE}")
    modes = sorted({oct((i.external_attr >> 16) & 0o777) for i in infos} - {oct(0o644)})
    if modes:
        problems.append(f"zip entries have modes {modes}, expected 0o644")
    caches = [n for n in entries if n.endswith(".pyc") or "__pycache__" in n.split("/")]
    if caches:
        problems.append(f"byte-code caches in the archive: {caches[:3]}")
    return problems


# a structured name of the grammar's plain subset (no quoted part): 'a.b[1,2].c', 'der(x)', 'der(a.b,2)'
_IDENT = r"[A-Za-z_][A-Za-z0-9_]*(?:\[[0-9]+(?:,[0-9]+)*\])?(?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[[0-9]+(?:,[0-9]+)*\])?)*"
_PLAIN_NAME = re.compile(rf"{_IDENT}|der\({_IDENT}(?:,[0-9]+)?\)")


def fmpy_problems(fmu: Path) -> list[str]:
    """What fmpy.validation.validate_fmu reports, with its structured-name check (an Earley parse, about 1.3 ms
    a name: 64 s for an FMU of 50,000 variables) run only on the names outside the grammar's plain subset,
    which a regular expression accepts; the same problems, in the same order."""
    from fmpy import read_model_description, validation
    from fmpy.model_description import ValidationError

    with zipfile.ZipFile(fmu) as zf:
        problems = [f'The file path "{f.orig_filename}" contains a backslash.' for f in zf.filelist
                    if "\\" in f.orig_filename]
    try:
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a broken file
        return [str(exc)]
    if md.variableNamingConvention != "flat":
        md = SimpleNamespace(variableNamingConvention=md.variableNamingConvention,
                             modelVariables=[v for v in md.modelVariables if not _PLAIN_NAME.fullmatch(v.name)])
    problems += validation._validate_variable_names(md)
    try:
        read_model_description(str(fmu), validate=True, validate_variable_names=False, validate_model_structure=True)
    except ValidationError as exc:
        problems += exc.problems
    except Exception as exc:  # noqa: BLE001
        problems.append(str(exc))
    return problems


def validate_fmu(fmu: Path) -> list[str]:
    """fmpy's validation and the FMI rules for any FMU, and this project's build rules for the FMUs
    ``pztsim build`` made (``built_by_pztsim``); [] when the FMU passes."""
    read = _read(fmu)  # the archive's own checks first: fmpy reads (and a host unpacks) whatever it holds
    if isinstance(read, str):
        return [read]
    try:
        problems = [f"fmpy: {p}" for p in fmpy_problems(fmu)]
    except Exception as exc:  # a file fmpy cannot open at all
        problems = [f"fmpy: cannot validate ({exc})"]
    problems += fmi_checks(fmu)
    if built_by_pztsim(fmu):
        problems += [f"pztsim build: {p}" for p in build_checks(fmu)]
    return problems


def describe(fmu: Path) -> str:
    """One line: how many parameters, inputs and outputs the FMU has."""
    from fmpy import read_model_description

    from ..archive import check_archive

    check_archive(fmu, "FMU")
    md = read_model_description(str(fmu), validate=False)
    count = {c: sum(v.causality == c for v in md.modelVariables) for c in ("parameter", "input", "output")}
    return f"{count['parameter']} parameters, {count['input']} inputs, {count['output']} outputs"


def validate(paths=None) -> dict:
    """Validate FMUs: ``{fmu path: [problems]}`` for every .fmu in ``paths`` (folders or files; default
    the per-user FMU cache, pztsim/fmu/sources.py); an empty list means that FMU passes.  Raises UserError when a path holds no FMU."""
    from .build import DEFAULT_OUT

    from ..apiargs import paths as paths_argument

    paths = paths_argument("validate", "paths", paths, optional=True)  # one path alone is a list of one
    return {fmu: validate_fmu(fmu) for fmu in find_fmus(paths or [DEFAULT_OUT])}


# --- variable tables -------------------------------------------------------------------------------------

def _cell(text) -> str:
    return "" if text is None else str(text).replace("|", "\\|").replace("\n", " ")


def variable_table(fmu: Path) -> str:
    """A Markdown section for one FMU: what it is, then one row per variable (inputs, outputs, parameters)."""
    from fmpy import read_model_description

    from ..archive import check_archive

    check_archive(fmu, "FMU")
    try:
        md = read_model_description(str(fmu), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a broken file
        raise UserError(f"FMU {fmu}: cannot read modelDescription.xml ({' '.join(str(exc).split())[:300]})") from None
    cs = md.coSimulation
    if cs is None:
        raise UserError(f"FMU {fmu}: not a co-simulation FMU")
    order = {"input": 0, "output": 1, "parameter": 2, "calculatedParameter": 3, "local": 4, "independent": 5}
    rows = sorted(md.modelVariables, key=lambda v: (order.get(v.causality, 9), v.valueReference))
    step = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
    lines = [f"## {cs.modelIdentifier}.fmu", "",
             f"{md.description or ''}".strip(), "",
             f"FMI {md.fmiVersion} co-simulation, model identifier `{cs.modelIdentifier}`, generated by "
             f"{md.generationTool}; default communication step {step} s; "
             f"needsExecutionTool={str(cs.needsExecutionTool).lower()}, "
             f"canGetAndSetFMUstate={str(cs.canGetAndSetFMUstate).lower()}.", "",
             "| name | causality | variability | type | unit | start | description |",
             "|---|---|---|---|---|---|---|"]
    for v in rows:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        lines.append("| " + " | ".join(_cell(x) for x in (f"`{v.name}`", v.causality, v.variability, v.type, unit,
                                                          v.start, v.description)) + " |")
    return "\n".join(lines) + "\n"


def fmu_tables(fmus) -> str:
    head = ("<!-- generated by `pztsim fmu-tables --out docs/fmu_variables.md` from each "
            "FMU's modelDescription.xml; do not edit by hand -->\n\n# Variables of the FMUs\n\n"
            "Units are SI; `start` is the FMU's default (empty: computed by the FMU).  Inputs and parameters "
            "can be set by any importing tool; outputs are read after each communication step.\n\n")
    return head + "\n".join(variable_table(f) for f in fmus)


TABLES_BEGIN, TABLES_END = "<!-- fmu-tables:begin -->", "<!-- fmu-tables:end -->"
