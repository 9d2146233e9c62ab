"""The one door for every FMI call the master makes.

``FmuInstance`` wraps fmpy's FMU2Slave.  Every call goes through ``_call``, which checks the status and
turns a failure into ``FmuError`` naming the instance, the FMI function, the simulation time and the
FMU's own log messages (logging is always on and captured per instance).  After a failure only
terminate/freeInstance are attempted (``close`` is safe to call in ``finally``).
"""

from __future__ import annotations

import atexit
import ctypes
import errno
import math
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE

from .errors import FmuError, MachineError, UserError

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
# Set once any instance in this process has returned fmi2Fatal: pythonfmu 0.7 may then corrupt the heap
# at interpreter shutdown, so the console entry point leaves with os._exit (cli.entry).
FATAL_SEEN = False
_CALLBACKS_KEPT = []  # every fmi2CallbackFunctions handed to an FMU (a few hundred bytes each)
_libc = None


def _c_alloc():
    global _libc
    if _libc is None:
        from fmpy import calloc, free

        _libc = (calloc, free)
    return _libc


def binary_path(identifier: str) -> str:
    """The path inside an FMU of its binary for this platform (fmpy's platform name)."""
    from fmpy import platform, sharedLibraryExtension

    return f"binaries/{platform}/{identifier}{sharedLibraryExtension}"


# an instance's log kept for the messages that name it: its last LOG_LINES_KEPT .. 2x lines, each cut at
# LOG_LINE_BYTES (a user's FMU logging 10 kB a step grew a 150 s run to 890 MB)
LOG_LINES_KEPT = 1000
LOG_LINE_BYTES = 4096


class FmuModel:
    """A loaded FMU file: model description, variable table, extracted folder (shared by instances)."""

    def __init__(self, path: Path):
        path = Path(path)
        if not path.exists():
            raise UserError(f"FMU {path} does not exist")
        from .archive import check_archive, check_document

        for info in check_archive(path, "FMU"):  # before fmpy reads or unpacks it
            if info.filename == "modelDescription.xml":
                check_document(info, path, "FMU")
        try:
            self.md = read_model_description(str(path))
        except Exception as exc:  # fmpy raises many kinds for a broken file
            raise UserError(f"FMU {path}: cannot read modelDescription.xml ({' '.join(str(exc).split())[:300]})") \
                from None
        if self.md.coSimulation is None:
            raise UserError(f"FMU {path}: not a co-simulation FMU")
        self.path = path
        self.identifier = self.md.coSimulation.modelIdentifier
        wanted = binary_path(self.identifier)
        try:
            with zipfile.ZipFile(path) as z:
                names = z.namelist()
        except (OSError, zipfile.BadZipFile) as exc:
            raise UserError(f"FMU {path}: not a readable zip archive ({exc})") from None
        if wanted not in names:
            have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
            raise UserError(f"FMU {path}: no binary for this platform ({wanted}); it has binaries for "
                            f"{', '.join(have) or 'no platform'}")
        self.variables = {v.name: v for v in self.md.modelVariables}
        _check_inputs_distinct(path, self.md.modelVariables)
        self._dir = None
        self.loads = False  # check_loads made and freed an instance

    @property
    def unzip_dir(self) -> str:
        if self._dir is None:
            folder = tempfile.mkdtemp()
            try:  # a failed extraction (a full TMPDIR) leaves no half-unpacked folder
                self._dir = extract(str(self.path), unzipdir=folder)
            except BaseException:
                shutil.rmtree(folder, ignore_errors=True)
                raise
        return str(self._dir)

    def names(self, causality=None):
        return [v.name for v in self.md.modelVariables if causality is None or v.causality == causality]

    def cleanup(self):
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


def _check_inputs_distinct(path, variables):
    """Two inputs of one type may not share a value reference: setting one would set the other (an alias set
    holds at most one input; an FMU whose every variable is value reference 0 ran, and regulated on nothing)."""
    seen = {}
    for v in variables:
        if v.causality != "input":
            continue
        other = seen.setdefault((v.type, v.valueReference), v.name)
        if other != v.name:
            raise UserError(f"FMU {path}: inputs {other} and {v.name} share the {v.type} value reference "
                            f"{v.valueReference}; expected each input its own (setting one would set the other)")


# what the machine lacks, not the FMU: (errno, words of its message, what to say)
_MACHINE = ((errno.ENOSPC, "No space left on device", "the temporary folder {tmp} is full"),
            (errno.EMFILE, "Too many open files", "too many open files (ulimit -n)"),
            (errno.ENFILE, "Too many open files in system", "too many open files in the system"),
            (errno.ENOMEM, "Cannot allocate memory", "out of memory (ulimit -v)"),
            (errno.EAGAIN, "Resource temporarily unavailable", "out of processes, threads or memory "
                                                                "(ulimit -u, ulimit -v)"))


def _raise_if_the_machine(path, exc, text: str) -> None:
    """An FMU that cannot be loaded because of the machine (a full TMPDIR, the file or process limits, a
    working folder deleted under the process: fmpy asks for it) is not "a binary that does not load; rebuild
    it": MachineError (exit 1) naming the cause."""
    if not _cwd_exists():
        cause = "the working folder no longer exists"
    else:
        number = getattr(exc, "errno", None)
        cause = next((say for err, words, say in _MACHINE if number == err or words in text), None)
    if cause is not None:
        raise MachineError(f"{path}: cannot be loaded on this machine now: "
                           f"{cause.format(tmp=tempfile.gettempdir())} ({' '.join(text.split())[-200:]})") from None


def _cwd_exists() -> bool:
    try:
        os.getcwd()
        return True
    except OSError:
        return False


_LOADED: dict = {}  # (resolved path, mtime, size) -> FmuModel: each FMU file loaded (extracted) once per process


def load_fmu(path: Path) -> FmuModel:
    """The FmuModel of ``path``, loaded once per process (a rebuilt file is loaded again); every folder it
    extracts is removed when the process ends (``release_all``)."""
    path = Path(path).resolve()
    try:
        st = path.stat()
    except OSError:
        raise UserError(f"FMU {path} does not exist") from None
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _LOADED:
        if not _LOADED:
            atexit.register(release_all)
        _LOADED[key] = FmuModel(path)
    return _LOADED[key]


def check_loads(fmu) -> None:
    """Refuse (UserError naming the file) an FMU (a path or an FmuModel) that cannot be read, whose binary
    does not load or that does not instantiate: one instance is made and freed, once per process and file,
    before a run depends on it."""
    model = fmu if isinstance(fmu, FmuModel) else load_fmu(fmu)
    if model.loads:
        return
    inst = FmuInstance(model, "check")
    try:
        inst.instantiate(0.0)
    finally:
        inst.close()
    model.loads = True


def release_all() -> None:
    """Remove the folders every loaded FMU was extracted into (at exit; the instances are freed by then)."""
    for model in _LOADED.values():
        model.cleanup()
    _LOADED.clear()


class FmuInstance:
    """One instance of an FMU, stepped by the master.  Values are addressed by variable name."""

    def __init__(self, model: FmuModel, instance_name: str):
        self.model = model
        self.name = instance_name
        self.log_lines: list[str] = []
        self.time = 0.0
        self._fmu = None
        self._alive = False
        self._vr = {n: v.valueReference for n, v in model.variables.items()}
        self._types = {n: v.type for n, v in model.variables.items()}
        self.where = model.path

    def names(self, causality=None):
        """The FMU's variable names of that causality (all when None)."""
        return self.model.names(causality)

    # -- the door ---------------------------------------------------------------------------------------
    def _call(self, function: str, *args):
        try:
            return getattr(self._fmu, function)(*args)
        except FMICallException as exc:
            global FATAL_SEEN
            self._failed = True
            self._fatal = exc.status == 4
            FATAL_SEEN = FATAL_SEEN or self._fatal
            raise FmuError(self.name, exc.function, self.time, _STATUS[exc.status] if exc.status < 6 else exc.status,
                           self.log_lines) from None
        except OSError as exc:  # an access violation inside the binary
            self._failed = True
            raise FmuError(self.name, function, self.time, "crash", self.log_lines + [str(exc)]) from None

    @staticmethod
    def _make_logger(lines: list):
        """The fmi2 logger callback: appends "[status] message" to ``lines`` (not to self, see instantiate)."""
        def logger(component, instance_name, status, category, message):
            text = message[:LOG_LINE_BYTES].decode("utf-8", "replace") if message else ""
            label = _STATUS[status] if 0 <= status < 6 else str(status)
            lines.append(f"[{label}] {text}")
            if len(lines) > 2 * LOG_LINES_KEPT:  # the last ones are what an error names: memory stays bounded
                del lines[:LOG_LINES_KEPT]
        return logger

    # -- life cycle -------------------------------------------------------------------------------------
    def instantiate(self, start_time: float, parameters: dict | None = None, stop_time=None):
        md = self.model.md
        try:
            self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.model.unzip_dir,
                                  modelIdentifier=self.model.identifier, instanceName=self.name)
        except Exception as exc:  # fmpy raises a bare Exception when the shared library does not load
            reason = str(exc).splitlines()[-1][-300:] if str(exc) else type(exc).__name__
            _raise_if_the_machine(self.model.path, exc, reason)
            raise UserError(f"{self.model.path}: its binary for this platform does not load ({reason}); "
                            "expected an FMU built for this machine (pztsim build)") from None
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._make_logger(self.log_lines))
        calloc, free = _c_alloc()
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._failed = False
        self._fatal = False
        self._initialized = False  # fmi2Terminate is for an instance past fmi2ExitInitializationMode (FMI 2.0)
        self.time = start_time
        # The callbacks live as long as the process: a binary may keep the pointers past freeInstance (and
        # after fmi2Fatal no freeInstance is made at all); a freed ctypes callback would be called then.
        _CALLBACKS_KEPT.append(self._callbacks)
        try:
            self._call("instantiate", False, self._callbacks, True)
        except FmuError:
            raise
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception when fmi2Instantiate returns NULL
            said = next((line for line in reversed(self.log_lines) if line.strip()), "nothing logged")
            _raise_if_the_machine(self.model.path, None, said)
            raise UserError(f"{self.model.path}: fmi2Instantiate failed, its binary for this platform does not "
                            f"load ({' '.join(said.split())[-300:]}); expected an FMU built for this machine "
                            "(pztsim build)") from None
        self._alive = True
        # the raw ctypes functions (status returned, not raised) for the fast path below
        self._raw = self._fmu._functions
        self._call("setupExperiment", None, start_time, stop_time)
        self._call("enterInitializationMode")
        if parameters:
            self.set(parameters)

    def exit_initialization(self):
        self._call("exitInitializationMode")
        self._initialized = True

    def close(self):
        """terminate (when the instance is healthy and initialized) and freeInstance; never raises.

        After fmi2Fatal nothing is called: FMI allows only freeInstance then, but pythonfmu 0.7 crashes
        the process in it (and the instance's memory is the lesser loss).
        """
        if not self._alive:
            return
        self._alive = False
        if self._fatal:
            return
        try:
            if self._initialized and not self._failed:
                self._fmu.terminate()
        except Exception:
            pass
        try:
            self._fmu.freeInstance()
        except Exception:
            pass

    # -- values -----------------------------------------------------------------------------------------
    def vrs(self, names):
        try:
            return [self._vr[n] for n in names]
        except KeyError as exc:
            raise UserError(f"{self.name} ({self.model.path.name}) has no variable {exc.args[0]!r}") from None

    def set(self, values: dict):
        reals, ints, bools = {}, {}, {}
        for name, value in values.items():
            typ = self._types.get(name)
            if typ is None:
                raise UserError(f"{self.name} ({self.model.path.name}) has no variable {name!r}")
            {"Real": reals, "Integer": ints, "Enumeration": ints, "Boolean": bools}.get(typ, reals)[name] = value
        if reals:
            self._call("setReal", self.vrs(reals), [float(v) for v in reals.values()])
        if ints:
            self._call("setInteger", self.vrs(ints), [int(v) for v in ints.values()])
        if bools:
            self._call("setBoolean", self.vrs(bools), [bool(v) for v in bools.values()])

    def set_real(self, vrs, values):
        self._call("setReal", vrs, values)

    def get_real(self, vrs):
        values = self._call("getReal", vrs)
        for v in values:
            if not math.isfinite(v):
                names = [n for n, r in self._vr.items() if r in vrs]
                raise FmuError(self.name, "fmi2GetReal", self.time, "non-finite output",
                               self.log_lines + [f"non-finite value among {names}: {values}"])
        return values

    def real_port(self, names):
        """A prepared block of Real variables for the stepping loop: (vr array, value array, n).

        ``set_port``/``get_port`` then call fmi2SetReal/fmi2GetReal on preallocated ctypes arrays, still
        through ``_check`` (the same status handling as every other call), without fmpy's per-call
        array construction.
        """
        vrs = self.vrs(names)
        return ((ctypes.c_uint * len(vrs))(*vrs), (ctypes.c_double * len(vrs))(), len(vrs), tuple(names))

    def set_port(self, port, values):
        vr, buf, n, _ = port
        for i, v in enumerate(values):
            buf[i] = v
        status = self._raw["fmi2SetReal"](self._fmu.component, vr, n, buf)
        if status > 1:
            self._raise("fmi2SetReal", status)

    def get_port(self, port):
        vr, buf, n, names = port
        status = self._raw["fmi2GetReal"](self._fmu.component, vr, n, buf)
        if status > 1:
            self._raise("fmi2GetReal", status)
        values = buf[:n]
        for v in values:
            if not math.isfinite(v):
                raise FmuError(self.name, "fmi2GetReal", self.time, "non-finite output",
                               self.log_lines + [f"non-finite value among {list(names)}: {values}"])
        return values

    def step(self, t: float, h: float):
        """fmi2DoStep on the fast path (same checks as do_step)."""
        self.time = t
        status = self._raw["fmi2DoStep"](self._fmu.component, t, h, 1)
        if status > 1:
            self._raise("fmi2DoStep", status)

    def _raise(self, function, status):
        global FATAL_SEEN
        self._failed = True
        self._fatal = status == 4
        FATAL_SEEN = FATAL_SEEN or self._fatal
        raise FmuError(self.name, function, self.time, _STATUS[status] if 0 <= status < 6 else status,
                       self.log_lines)

    def get(self, names):
        return dict(zip(names, self.get_real(self.vrs(names))))

    def get_integers(self, names):
        """{name: value} of Integer variables (fmi2GetInteger)."""
        return dict(zip(names, self._call("getInteger", self.vrs(names))))

    def do_step(self, t: float, h: float):
        self.time = t
        self._call("doStep", t, h, True)
        self.time = t + h

    # -- FMU state --------------------------------------------------------------------------------------
    def get_state(self):
        return self._call("getFMUstate")

    def set_state(self, state):
        self._call("setFMUstate", state)

    def free_state(self, state):
        self._call("freeFMUstate", state)
