"""Running an SSP archive (e.g. from `pztsim export-ssp`) in another master: OSP libcosim, ecospy or fmpy.ssp.

``run_ssp(archive, tool, observe)`` returns the observed variables at every communication point;
``write_observations(out, times, columns)`` writes them as a CSV atomically.  These are the "second
masters" of the interoperability tests (tests/test_interop.py, docs/other_tools.md).
"""

from __future__ import annotations

import csv
import math
import xml.etree.ElementTree as ET
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ..archive import check_archive, copy_entry, read_document
from ..atomic import atomic_file
from ..checks import shown
from ..errors import FmuError, UserError
from .export import PARAMETER_SET, qname

TOOLS = ("libcosim", "ecospy", "fmpy")


# --- reading an archive back -----------------------------------------------------------------------------

@dataclass
class SspInfo:
    name: str
    start: float
    stop: float
    step: float
    elements: dict  # element name -> FMU resource path in the archive
    parameters: dict  # element name -> {parameter: (type, text)}
    connectors: dict = field(default_factory=dict)  # element name -> {connector name: kind}


SSV_TYPES = {"Real": float, "Integer": int, "Boolean": lambda s: {"true": True, "1": True, "false": False,
                                                                  "0": False}[s], "String": str}
# the FMI 2.0 types a binding of each SSV type sets
FMI_TYPES = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",), "String": ("String",)}


def _parameter(ssp, element: str, p) -> tuple[str, tuple[str, str]]:
    """(name, (SSV type, value text)) of one ssv:Parameter, refused (UserError) unless it has a name and one
    typed value of an SSV type whose text reads as that type (a finite number for a Real)."""
    name = p.get("name")
    typed = list(p)
    kind = typed[0].tag.rpartition("}")[2] if len(typed) == 1 and typed[0].tag.startswith("{") else None
    where = f"{ssp}: element {shown(element)} parameter {shown(name)}"
    if not name or kind not in SSV_TYPES or typed[0].tag != qname("ssv", kind):
        raise UserError(f"{where}: expected a named ssv:Parameter holding one ssv:Real, ssv:Integer, ssv:Boolean or "
                        "ssv:String")
    text = typed[0].get("value")
    try:
        value = SSV_TYPES[kind](text)
        ok = not (kind == "Real" and not math.isfinite(value))
    except (KeyError, TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        reads_as = "a finite number" if kind == "Real" else kind
        raise UserError(f"{where}: expected a value attribute that reads as {reads_as}, got {shown(text)}")
    return name, (kind, text)


def read_ssp_info(ssp: Path) -> SspInfo:
    """The experiment, elements, connectors and parameter bindings of an SSP archive (the archive checked first,
    pztsim/archive.py); UserError for anything a master would misread: a duplicate or unnamed element, a
    parameter that is not one typed value, a connection to an element or connector the .ssd does not declare."""
    ssp = Path(ssp)
    check_archive(ssp, "SSP archive")
    try:
        with zipfile.ZipFile(ssp) as z:
            root = ET.fromstring(read_document(z, "SystemStructure.ssd", ssp, "SSP archive"))
            elements, parameters = {}, {}
            system = root.find(qname("ssd", "System"))  # a connection without an element is to the system's own
            connectors = {None: {c.get("name"): c.get("kind") for c in (system.findall(
                f"{qname('ssd', 'Connectors')}/{qname('ssd', 'Connector')}") if system is not None else ())}}
            for comp in root.iter(qname("ssd", "Component")):
                name = comp.get("name")
                if not name or name in elements:
                    raise UserError(f"{ssp}: ssd:Component {shown(name)}: expected a unique, non-empty name")
                elements[name] = comp.get("source")
                connectors[name] = {c.get("name"): c.get("kind") for c in comp.iter(qname("ssd", "Connector"))}
                params = parameters.setdefault(name, {})
                for pb in comp.iter(qname("ssd", "ParameterBinding")):
                    ps = ET.fromstring(read_document(z, pb.get("source"), ssp, "SSP archive")) if pb.get("source") \
                        else pb.find(f"{qname('ssd', 'ParameterValues')}/{qname('ssv', 'ParameterSet')}")
                    for p in (ps.iter(qname("ssv", "Parameter")) if ps is not None else ()):
                        key, value = _parameter(ssp, name, p)
                        params[key] = value
    except (OSError, zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        raise UserError(f"{ssp}: not a readable SSP archive with SystemStructure.ssd ({exc})") from None
    for conn in root.iter(qname("ssd", "Connection")):
        for end in ("start", "end"):
            element, connector = conn.get(f"{end}Element"), conn.get(f"{end}Connector")
            if element not in connectors or connector not in connectors[element]:
                raise UserError(f"{ssp}: ssd:Connection {end}Element {shown(element)} {end}Connector "
                                f"{shown(connector)}: expected a connector the .ssd declares on that element")
    de = root.find(qname("ssd", "DefaultExperiment"))
    fixed = root.find(f".//{qname('osp', 'FixedStepAlgorithm')}")
    if de is None or de.get("stopTime") is None or fixed is None:
        raise UserError(f"{ssp}: expected a DefaultExperiment with stopTime and an osp:FixedStepAlgorithm")
    try:
        start, stop, step = float(de.get("startTime", 0.0)), float(de.get("stopTime")), float(fixed.get("baseStepSize"))
    except (TypeError, ValueError) as exc:
        raise UserError(f"{ssp}: the DefaultExperiment's times and the baseStepSize: expected numbers ({exc})") from None
    if not (math.isfinite(start) and math.isfinite(stop) and step > 0.0 and 1.0 <= (stop - start) / step <= 1e7):
        raise UserError(f"{ssp}: expected a DefaultExperiment of 1 to 1e7 steps of a baseStepSize > 0, got startTime "
                        f"{start!r}, stopTime {stop!r}, baseStepSize {step!r}")
    return SspInfo(root.get("name"), start, stop, step, elements, parameters, connectors)


# --- second masters --------------------------------------------------------------------------------------

def _split(observe):
    out = []
    for item in observe:
        element, sep, var = item.partition(".")
        if not sep or not element or not var:
            raise UserError(f"--observe {item!r}: expected ELEMENT.VARIABLE, e.g. plant.x_true")
        if (element, var) in out:
            raise UserError(f"--observe {item!r}: given more than once (expected each variable once)")
        out.append((element, var))
    return out


def run_libcosim(ssp: Path, observe, n_steps: int | None = None) -> tuple[list, dict]:
    """Run an SSP archive in OSP libcosim (libcosimpy) with its fixed-step algorithm.

    Returns (times in s, {"element.var": [values]}), one sample per communication point k = 0..n:
    sample k is what libcosim's time-series observer holds at step k (the outputs at t_k; see
    docs/other_tools.md).  The observed variables may be outputs or parameters (Real or Integer).
    """
    try:
        from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy._internal import get_last_error_message, libcosimc, wrap_function
    except ImportError as exc:
        raise UserError(f"libcosimpy is not installed ({exc}); pip install libcosimpy") from None
    info = read_ssp_info(ssp)
    wanted = _split(observe)
    if n_steps is None:
        n_steps = int(round((info.stop - info.start) / info.step))
    log_output_level(CosimLogLevel.WARNING)
    try:
        execution = CosimExecution.from_ssp_file(str(Path(ssp).resolve()))
    except AssertionError:  # libcosimpy asserts on a null execution
        raise UserError(f"{ssp}: libcosim cannot load it: {get_last_error_message()}") from None
    refs = {}
    for element, var in wanted:
        index = execution.slave_index_from_instance_name(element)
        if index is None:
            raise UserError(f"{ssp}: no element {element!r}; expected one of {sorted(info.elements)}")
        found = {v.name.decode(): v for v in execution.slave_variables(index)}
        if var not in found:
            raise UserError(f"{ssp}: element {element!r} has no variable {var!r}")
        v = found[var]
        vtype = CosimVariableType(v.type)
        if vtype not in (CosimVariableType.REAL, CosimVariableType.INTEGER):
            raise UserError(f"{element}.{var}: only Real and Integer variables can be observed over time")
        refs[(element, var)] = (index, v.reference, vtype)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    for index, ref, vtype in refs.values():
        observer.start_time_series(index, ref, vtype)
    if not execution.step(n_steps):
        t = execution.status().current_time * 1e-9
        raise FmuError("libcosim", "cosim_execution_step", t, "error", [get_last_error_message()])
    n = n_steps + 1
    results, times = {}, None
    # libcosimpy 0.0.6's time_series_real_samples trims away the sample of step 0 (it counts step
    # numbers equal to 0 as unfilled), so the samples are read through libcosimc directly
    for (element, var), (index, ref, vtype) in refs.items():
        ctype = c_double if vtype is CosimVariableType.REAL else c_int
        fname = ("cosim_observer_slave_get_real_samples" if vtype is CosimVariableType.REAL
                 else "cosim_observer_slave_get_integer_samples")
        values, steps, tps = (ctype * n)(), (c_int64 * n)(), (c_int64 * n)()
        get = wrap_function(lib=libcosimc(), funcname=fname,
                            argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t, ctype * n,
                                      c_int64 * n, c_int64 * n], restype=c_int64)
        got = get(observer.ptr(), index, ref, 0, n, values, steps, tps)
        if got != n or list(steps) != list(range(n)):
            raise RuntimeError(f"libcosim returned {got} samples of {element}.{var} (steps "
                               f"{list(steps[:3])}...), expected steps 0..{n - 1}")
        results[f"{element}.{var}"] = list(values)
        if times is None:
            times = [t * 1e-9 for t in tps]
    del observer, execution
    return times, results


def run_ecospy(ssp: Path, observe, n_steps: int | None = None) -> tuple[list, dict]:
    """Run an SSP archive in ecospy (the Python package of Ecos, a fixed-step Jacobi master that forms
    time as a running sum of its steps, t += h).

    ecospy reads the archive's parameter sets but applies one only when asked by name: every set of an
    archive from ``export-ssp`` is named ``PARAMETER_SET``, so the one line is
    ``sim.init(0.0, parameter_set="pztsim")``.  Returns (times in s, {"element.var": [values]}), sample k
    read after k steps (k = 0: after init), as libcosim's.
    """
    try:
        from ecospy import EcosLib, EcosSimulation
    except ImportError as exc:
        raise UserError(f"ecospy is not installed or cannot load ({exc}); pip install ecospy (and the system "
                        "library libtbb12)") from None
    info = read_ssp_info(ssp)
    wanted = _split(observe)
    if n_steps is None:
        n_steps = int(round((info.stop - info.start) / info.step))
    for element, _ in wanted:
        if element not in info.elements:
            raise UserError(f"{ssp}: no element {element!r}; expected one of {sorted(info.elements)}")
    EcosLib.set_log_level("warn")
    try:
        sim = EcosSimulation(step_size=info.step, ssp_path=str(Path(ssp).resolve()))
    except Exception as exc:  # ecospy raises a bare Exception with its library's message
        raise UserError(f"{ssp}: ecospy cannot load it: {exc}") from None
    ids = [f"{e}::{v}" for e, v in wanted]
    try:
        if not sim.init(info.start, PARAMETER_SET):
            raise FmuError("ecospy", "init", info.start, "error", [EcosLib.get_last_error()])
        readers = []
        for ident in ids:
            try:
                sim.get_real(ident)
                readers.append(sim.get_real)
            except Exception:
                try:
                    sim.get_integer(ident)
                except Exception:
                    raise UserError(f"{ssp}: ecospy has no Real or Integer variable {ident!r}") from None
                readers.append(sim.get_integer)
        times, rows = [], []
        for k in range(n_steps + 1):
            if k:
                sim.step(1)
            times.append(sim.get_time())
            rows.append([read(ident) for read, ident in zip(readers, ids)])
        sim.terminate()
    finally:
        sim.free()
    return times, {f"{e}.{v}": [row[i] for row in rows] for i, (e, v) in enumerate(wanted)}


def run_fmpy_ssp(ssp: Path, observe, n_steps: int | None = None) -> tuple[list, dict]:
    """Run an SSP archive in fmpy.ssp.simulation.simulate_ssp, with the archive's parameter bindings.

    fmpy.ssp ignores an archive's ParameterBindings, so they are read here and passed as its
    ``parameter_set`` (names prefixed with the element), with Booleans as 1.0/0.0 (fmpy.ssp tests
    ``value != 0.0``).  fmpy.ssp does not propagate initial values (every connected input is 0.0 during
    the first step) and labels each row with the time at the *start* of the step whose outputs it
    holds; the times returned here are the ends of the steps (t_1 .. t_n), so that a row holds the
    outputs at its time as libcosim's do.
    """
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    info = read_ssp_info(ssp)
    wanted = _split(observe)
    if n_steps is None:
        n_steps = int(round((info.stop - info.start) / info.step))
    params = []
    for element, ps in info.parameters.items():
        for name, (kind, text) in ps.items():
            if kind == "String":
                raise UserError(f"{ssp}: element {shown(element)} parameter {shown(name)}: fmpy.ssp sets no String "
                                "parameters (run the archive --with libcosim or ecospy)")
            value = SSV_TYPES[kind](text)  # read_ssp_info checked it
            params.append(Parameter(name=f"{element}.{name}", type=kind,
                                    value=float(value) if kind == "Boolean" else value))
    # stop half a step early of the n-th step's end: fmpy.ssp accumulates time by addition
    stop = info.start + (n_steps - 0.5) * info.step
    with _fmpy_ssp_parameter_names_fixed():
        res = simulate_ssp(str(ssp), start_time=info.start, stop_time=stop, step_size=info.step,
                           parameter_set=ParameterSet(name="bindings", parameters=params))
    missing = [f"{e}.{v}" for e, v in wanted if f"{e}.{v}" not in res.dtype.names]
    if missing:
        raise UserError(f"{ssp}: fmpy.ssp recorded no {missing} (only the connectors of the .ssd are recorded)")
    times = [info.start + (k + 1) * info.step for k in range(len(res))]
    return times, {f"{e}.{v}": [float(x) for x in res[f"{e}.{v}"]] for e, v in wanted}


@contextmanager
def _fmpy_ssp_parameter_names_fixed():
    """fmpy.ssp.simulation.set_parameters matches parameter names by bare prefix ("plant.M" also starts
    with a component named "p"); for the duration of the block it matches them with the dot."""
    from fmpy.ssp import simulation

    def set_parameters(component, parameter_set):
        prefix = component.name + "."
        for parameter in parameter_set.parameters:
            if parameter.name.startswith(prefix):
                simulation.set_value(component, parameter.name[len(prefix):], parameter.value)

    original = simulation.set_parameters
    simulation.set_parameters = set_parameters
    try:
        yield
    finally:
        simulation.set_parameters = original


def run_ssp(ssp, tool: str = "libcosim", observe=("plant.x_true",), n_steps: int | None = None) -> tuple[list, dict]:
    """Run an SSP archive in ``tool`` ("libcosim", "ecospy" or "fmpy"); returns (times [s], {"element.var": values})."""
    if tool not in TOOLS:
        raise UserError(f"--with {tool!r}: expected one of {TOOLS}")
    runner = {"libcosim": run_libcosim, "ecospy": run_ecospy, "fmpy": run_fmpy_ssp}[tool]
    check_archive_fmus(Path(ssp))
    return runner(Path(ssp), list(observe), n_steps)


def check_archive_fmus(ssp: Path) -> None:
    """Refuse (UserError naming the archive and the FMU) an archive with an FMU that cannot be read, whose
    binary does not load or that does not instantiate, before a host sees it: fmpy.ssp raised a traceback
    then, ecospy crashed (a junk binary) or stepped on without an instance (a junk pythonfmu binary)."""
    import tempfile

    from ..fmi import check_loads, load_fmu

    info = read_ssp_info(ssp)
    with tempfile.TemporaryDirectory(prefix="pztsim_ssp_") as tmp, zipfile.ZipFile(ssp) as z:
        for element, source in info.elements.items():
            name = (source or "").split("/")[-1]
            if not source or source not in z.namelist() or not name.endswith(".fmu"):
                raise UserError(f"{ssp}: element {shown(element)}: expected an FMU in the archive, got source "
                                f"{shown(source)}")
            path = copy_entry(z, source, Path(tmp) / f"{len(list(Path(tmp).iterdir()))}_{name}")
            try:
                check_loads(path)
            except UserError as exc:
                raise UserError(f"{ssp}: element {element!r} ({source}): {exc}") from None
            _check_bindings(ssp, element, source, load_fmu(path), info)


def _check_bindings(ssp, element: str, source: str, model, info: SspInfo) -> None:
    """Each connector of ``element`` a variable of its FMU, each parameter binding a parameter of a type its
    value sets (UserError): libcosim and ecospy ignored an unknown or mistyped binding and ran with the FMU's
    start value, exit 0."""
    for name, kind in info.connectors.get(element, {}).items():
        if name not in model.variables:
            raise UserError(f"{ssp}: element {shown(element)} ({source}): connector {shown(name)}: expected a "
                            f"variable of the FMU")
    for name, (kind, _) in info.parameters.get(element, {}).items():
        var = model.variables.get(name)
        if var is None or var.causality != "parameter" or var.type not in FMI_TYPES[kind]:
            got = "no such variable" if var is None else f"a {var.causality} {var.type}"
            raise UserError(f"{ssp}: element {shown(element)} ({source}): parameter binding {shown(name)} "
                            f"(ssv:{kind}): expected a parameter of the FMU of type {' or '.join(FMI_TYPES[kind])}, "
                            f"got {got}")


def write_observations(out, times, columns: dict) -> Path:
    """Write ``time`` and the observed columns as a CSV, atomically (repr: every digit kept)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(out) as staged, open(staged, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *columns])
        for k, t in enumerate(times):
            w.writerow([repr(t), *(repr(float(v[k])) for v in columns.values())])
    return out
