"""The one FMI layer: a pythonfmu ``Fmi2Slave`` that serves any ``component.Component``.

Each FMU's script is a few lines: ``keep_namespace(globals())``, its OUTPUT_DEPENDENCIES literal (read
by ``pztsim build``), and a subclass of ``Facade`` naming its COMPONENT class.

Strict FMI, and never fmi2Fatal for what a host can recover from.  pythonfmu 0.7 turns every Python
exception into fmi2Fatal (and then releases the slave's Python objects once too often: after a few
fatals the process crashes) and offers no way to return fmi2Error (docs/other_tools.md, "pythonfmu 0.7
defects").  So no method here raises: every misuse and every refusal is logged with status *error*,
naming the FMI function, the variable and the time, and the method returns normally (do_step returns
False).  The FMU's binary is a small shim in front of pythonfmu's (fmu_common/native/fmi2_status_shim.c,
compiled by ``pztsim build``): it returns fmi2Error for a call during which an error was logged.
Checked here:
  - the life cycle: setupExperiment only when instantiated, enterInitializationMode after it,
    exitInitializationMode only in initialization mode (refused parameters: fmi2Error, the instance stays
    in initialization mode so that the host can correct them and try again), doStep only after it and
    before terminate;
  - doStep: h finite and > 0, currentCommunicationPoint finite and equal to the end of the last step (or
    the start time) within a host's float noise (1e-6 h + 1e-12 |t|, never more than 1 % of h: a step is
    never taken twice), and t + h representable (a time so large that the doubles there cannot resolve h
    to 0.1 % of it, e.g. a start time of 1e20 s, where t + h == t, is refused, not stepped without
    advancing; an epoch-style 1.7e9 s with h = 1 ms is resolved to 0.02 %); after a step that failed with an
    exception, further steps are refused until an FMU state is restored;
  - setReal/setInteger: the value reference exists and has that type; outputs cannot be set; parameters
    (all fixed) only before exitInitializationMode (a later set is refused and not applied); a parameter
    value that is not finite is refused; a non-finite input is latched: the next doStep fails naming it;
  - getReal: an output that is not finite is returned, with fmi2Error naming it;
  - FMU states: a state of another shape is refused.

pythonfmu 0.7 workarounds kept here (docs/other_tools.md):
  - pythonfmu inserts the FMU's resources/ folder at sys.path[0] on every fmi2Instantiate and never
    removes it: the extra copies are removed here, and the last one when the folder's last instance is
    freed (a host that unpacks the FMU afresh for every run, as fmpy.simulate_fmu does, would otherwise
    add one entry per run);
  - pythonfmu re-executes the slave script on every fmi2Instantiate and releases one reference to its
    namespace too many: ``keep_namespace`` keeps one extra reference per execution;
  - a slave class that defines no function of its own crashes (segfault in fmi2Instantiate) the second
    time it is instantiated in one process: every script's class defines ``do_step`` (calling this one).

Variables are registered from the component's VARIABLES table: Reals end their description in
"[unit]", parameters are fixed, outputs continuous or discrete as the table says.
"""

import math
import sys
import weakref
from math import isfinite

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

_LEVELS = {"ok": Fmi2Status.ok, "info": Fmi2Status.ok, "warning": Fmi2Status.warning, "error": Fmi2Status.error}
_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
                "fixed": Fmi2Variability.fixed}
INSTANTIATED, INITIALIZATION, STEP, FAILED, TERMINATED = ("instantiated", "initialization mode", "step mode",
                                                           "failed", "terminated")


_ON_PATH = {}  # resources folder -> the live instances of this FMU that use it


def _hold_path(folder):
    """Exactly one sys.path entry for ``folder`` while an instance of it lives."""
    while sys.path.count(folder) > 1:
        sys.path.remove(folder)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    _ON_PATH[folder] = _ON_PATH.get(folder, 0) + 1


def _release_path(folder):
    """An instance of ``folder`` was freed: its sys.path entry goes with the last one."""
    left = _ON_PATH.get(folder, 0) - 1
    if left > 0:
        _ON_PATH[folder] = left
        return
    _ON_PATH.pop(folder, None)
    while folder in sys.path:
        sys.path.remove(folder)


def _weak_log(slave):
    """``slave._log`` without a reference to the slave (so that freeing the instance frees it at once)."""
    ref = weakref.ref(slave)

    def log(message, level="info"):
        s = ref()
        if s is not None:
            s._log(message, level)
    return log


def keep_namespace(namespace):
    """Call as ``keep_namespace(globals())`` at the top of every slave script (see the module docstring)."""
    sys.modules[namespace["__name__"]].__dict__.setdefault("_pythonfmu_refs", []).append(namespace)


def _guarded(function, default):
    """Decorator: an unexpected exception inside ``function`` is logged as an error (never raised: that
    would be fmi2Fatal); ``default(self, *args)`` is returned then."""
    def decorate(method):
        def wrapper(self, *args):
            try:
                return method(self, *args)
            except BaseException as exc:  # noqa: BLE001 - anything raised here would be fmi2Fatal
                what = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}"
                self._error(f"{function}: {what}")
                return default(self, *args)
        wrapper.__name__ = method.__name__
        wrapper.__doc__ = method.__doc__
        return wrapper
    return decorate


def _none(self, *args):
    return None


def _false(self, *args):
    return False


class Facade(Fmi2Slave):
    """Forwards FMI calls to ``self.component`` (an instance of COMPONENT), checking them first."""

    COMPONENT = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if self.resources:
            _hold_path(self.resources)
            weakref.finalize(self, _release_path, self.resources).atexit = False
        self.component = self.COMPONENT(log=_weak_log(self))
        self._table = []  # value reference -> Var (pythonfmu numbers variables in registration order)
        for var in self.COMPONENT.VARIABLES:
            self._register(var)
        # The fast paths of fmi2GetReal / fmi2SetReal (a step's calls): value reference -> the Real variable's
        # getter, and -> the name of a Real input; anything else (an unknown reference, another type, a
        # parameter to set, a non-finite output, a terminated instance) takes the checked path below.
        c = self.component
        self._real_getters = {vr: (lambda n=v.name, get={"input": c.get_input, "output": c.get_output,
                                                         "parameter": c.get_parameter}[v.causality]: get(n))
                              for vr, v in enumerate(self._table) if v.kind == "Real"}
        self._real_inputs = {vr: v.name for vr, v in enumerate(self._table)
                             if v.kind == "Real" and v.causality == "input"}
        self._phase = INSTANTIATED
        self._setup_done = False
        self._t_next = 0.0  # the communication point the next doStep must start at
        self._failure = None

    def _log(self, message, level="info"):
        self.log(message, _LEVELS[level])

    def _error(self, message):
        self.log(message, Fmi2Status.error)

    def _register(self, var):
        c = self.component
        if var.causality == "input":
            getter, setter = (lambda n=var.name: c.get_input(n)), (lambda value, n=var.name: c.set_input(n, value))
        elif var.causality == "output":
            getter, setter = (lambda n=var.name: c.get_output(n)), None
        else:
            getter, setter = (lambda n=var.name: c.get_parameter(n)), (lambda value, n=var.name: c.set_parameter(n, value))
        kind = Real if var.kind == "Real" else Integer
        description = f"{var.description} [{var.unit}]" if var.kind == "Real" else var.description
        variability = "fixed" if var.causality == "parameter" else var.variability
        self.register_variable(kind(var.name, causality=_CAUSALITY[var.causality],
                                    variability=_VARIABILITY[variability], description=description,
                                    getter=getter, setter=setter), nested=False)
        self._table.append(var)

    def _var(self, vr, kind, function):
        """The Var of value reference ``vr`` if it exists and is of ``kind``; else log why and None."""
        if not (isinstance(vr, int) and 0 <= vr < len(self._table)):
            self._error(f"{function}: no variable has value reference {vr!r}")
            return None
        var = self._table[vr]
        if var.kind != kind:
            self._error(f"{function}: {var.name} (value reference {vr}) is {var.kind}, not {kind}")
            return None
        return var

    def _time(self):
        return f"t = {self._t_next!r} s" if self._phase in (STEP, FAILED) else f"in {self._phase}"

    # -- values ---------------------------------------------------------------------------------------
    def _set(self, vrs, values, kind, function):
        c = self.component
        for vr, value in zip(vrs, values):
            var = self._var(vr, kind, function)
            if var is None:
                continue
            if var.causality == "output":
                self._error(f"{function}: {var.name} is an output and cannot be set")
                continue
            if self._phase == TERMINATED:
                self._error(f"{function}: {var.name} cannot be set after fmi2Terminate")
                continue
            if var.causality == "parameter":
                if self._phase not in (INSTANTIATED, INITIALIZATION):
                    self._error(f"{function}: parameter {var.name} is fixed: it can be set only before "
                                f"fmi2ExitInitializationMode; {value!r} refused, it stays {c.get_parameter(var.name)!r}")
                    continue
                if kind == "Real" and not math.isfinite(value):
                    self._error(f"{function}: parameter {var.name} = {value!r} refused: expected a finite number")
                    continue
                c.set_parameter(var.name, value)
            else:  # a non-finite input is latched by the component: the next fmi2DoStep fails naming it
                c.set_input(var.name, value)

    def _get(self, vrs, kind, function, convert, missing):
        out = []
        for vr in vrs:
            var = self._var(vr, kind, function)
            if var is None:
                out.append(missing)
                continue
            if var.causality == "input":
                value = self.component.get_input(var.name)
            elif var.causality == "output":
                value = self.component.get_output(var.name)
            else:
                value = self.component.get_parameter(var.name)
            value = convert(value)
            if kind == "Real" and var.causality == "output" and not math.isfinite(value):
                inputs = ", ".join(f"{k} = {v!r}" for k, v in self.component.inputs.items())
                self._error(f"{function}: output {var.name} is not finite ({value!r}, {self._time()}"
                            + (f"; inputs {inputs})" if inputs else ")"))
            out.append(value)
        return out

    @_guarded("fmi2SetReal", _none)
    def set_real(self, vrs, values):
        names = self._real_inputs
        if self._phase != TERMINATED and all(vr in names for vr in vrs):
            set_input = self.component.set_input  # inputs only: what _set does for them, without its checks
            for vr, value in zip(vrs, values):
                set_input(names[vr], value)
            return
        self._set(vrs, values, "Real", "fmi2SetReal")

    @_guarded("fmi2SetInteger", _none)
    def set_integer(self, vrs, values):
        self._set(vrs, values, "Integer", "fmi2SetInteger")

    @_guarded("fmi2GetReal", lambda self, vrs: [math.nan] * len(vrs))
    def get_real(self, vrs):
        getters = self._real_getters
        try:
            out = [float(getters[vr]()) for vr in vrs]
        except (KeyError, TypeError):  # a reference that is not a Real: the checked path names it
            return self._get(vrs, "Real", "fmi2GetReal", float, math.nan)
        for value in out:
            if not isfinite(value):  # the checked path logs it (the values depend on the state only)
                return self._get(vrs, "Real", "fmi2GetReal", float, math.nan)
        return out

    @_guarded("fmi2GetInteger", lambda self, vrs: [0] * len(vrs))
    def get_integer(self, vrs):
        return self._get(vrs, "Integer", "fmi2GetInteger", int, 0)

    def get_boolean(self, vrs):
        for vr in vrs:
            self._var(vr, "Boolean", "fmi2GetBoolean")
        return [False] * len(vrs)

    def get_string(self, vrs):
        for vr in vrs:
            self._var(vr, "String", "fmi2GetString")
        return [""] * len(vrs)

    def set_boolean(self, vrs, values):
        for vr in vrs:
            self._var(vr, "Boolean", "fmi2SetBoolean")

    def set_string(self, vrs, values):
        for vr in vrs:
            self._var(vr, "String", "fmi2SetString")

    # -- FMI life cycle -------------------------------------------------------------------------------
    @_guarded("fmi2SetupExperiment", _none)
    def setup_experiment(self, start_time, stop_time, tolerance):
        if self._phase != INSTANTIATED:
            self._error(f"fmi2SetupExperiment: allowed only before fmi2EnterInitializationMode (now {self._phase})")
            return
        if not math.isfinite(start_time):
            self._error(f"fmi2SetupExperiment: startTime = {start_time!r}: expected a finite number")
            return
        if stop_time is not None and not (math.isfinite(stop_time) and stop_time >= start_time):
            self._error(f"fmi2SetupExperiment: stopTime = {stop_time!r}: expected a finite number >= startTime "
                        f"= {start_time!r}")
            return
        if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0.0):
            self._error(f"fmi2SetupExperiment: tolerance = {tolerance!r}: expected a finite number > 0")
            return
        self.component.setup(start_time)
        self._t_next = float(start_time)
        self._setup_done = True

    @_guarded("fmi2EnterInitializationMode", _none)
    def enter_initialization_mode(self):
        if self._phase != INSTANTIATED or not self._setup_done:
            self._error("fmi2EnterInitializationMode: expected after fmi2SetupExperiment, once "
                        f"(now {self._phase}{'' if self._setup_done else ', no fmi2SetupExperiment yet'})")
            return
        self._phase = INITIALIZATION

    @_guarded("fmi2ExitInitializationMode", _none)
    def exit_initialization_mode(self):
        if self._phase != INITIALIZATION:
            self._error(f"fmi2ExitInitializationMode: expected in initialization mode (now {self._phase})")
            return
        try:
            self.component.initialize()
        except ValueError as exc:
            self._error(f"fmi2ExitInitializationMode: {type(self).__name__} refused its parameters: {exc}; "
                        "still in initialization mode")
            return
        self._phase = STEP
        self._failure = None

    @_guarded("fmi2DoStep", _false)
    def do_step(self, current_time, step_size):
        t, h = current_time, step_size
        if self._phase != STEP:
            why = {FAILED: f"an earlier step failed ({self._failure}); restore an FMU state or reset the instance",
                   TERMINATED: "after fmi2Terminate"}.get(self._phase, f"before fmi2ExitInitializationMode (now "
                                                                    f"{self._phase})")
            self._error(f"fmi2DoStep(t = {t!r} s, h = {h!r} s) refused: {why}")
            return False
        if not (math.isfinite(h) and h > 0.0):
            self._error(f"fmi2DoStep: communicationStepSize = {h!r} s refused: expected a finite number > 0")
            return False
        expected = self._t_next
        # a host's float noise: a running sum t += h, or t0 + k h, differs from t + h by a few ulp(t); the |t| part
        # is capped at 1 % of h, so that at large t no step can be repeated or skipped within it
        noise = 1e-12 * abs(expected)
        if not (math.isfinite(t) and abs(t - expected) <= 1e-6 * h + (noise if noise < 0.01 * h else 0.01 * h)):
            self._error(f"fmi2DoStep: currentCommunicationPoint = {t!r} s refused: expected {expected!r} s (the "
                        "start time or the end of the last step)")
            return False
        if abs(((t + h) - t) - h) > 1e-3 * h:
            self._error(f"fmi2DoStep: communicationStepSize = {h!r} s refused at t = {t!r} s: the doubles there are "
                        f"{math.ulp(t)!r} s apart, too coarse to advance by h to 0.1 % (start the experiment nearer "
                        "t = 0)")
            return False
        try:
            ok = self.component.step(t, h)
        except Exception as exc:  # noqa: BLE001 - a model that cannot step: fmi2Error, the instance stops
            self._phase = FAILED
            self._failure = f"at t = {t!r} s: {exc}"
            self._error(f"fmi2DoStep(t = {t!r} s, h = {h!r} s) failed: {exc}")
            return False
        if ok:
            self._t_next = t + h
        return bool(ok)

    @_guarded("fmi2Terminate", _none)
    def terminate(self):
        # FMI 2.0's state machine: after fmi2ExitInitializationMode (a step that failed included), once
        if self._phase not in (STEP, FAILED):
            self._error(f"fmi2Terminate: expected after fmi2ExitInitializationMode, once (now {self._phase}); "
                        "fmi2Reset or fmi2FreeInstance end an instance in any state")
            return
        self._phase = TERMINATED

    # -- FMU state ------------------------------------------------------------------------------------
    @_guarded("fmi2GetFMUstate", _none)
    def _get_fmu_state(self):
        return {"facade": {"phase": self._phase, "setup": self._setup_done, "t_next": self._t_next,
                           "failure": self._failure},
                "component": self.component.get_state()}

    @_guarded("fmi2SetFMUstate", _none)
    def _set_fmu_state(self, state):
        if not (isinstance(state, dict) and set(state) == {"facade", "component"}):
            self._error("fmi2SetFMUstate: not a state of this FMU")
            return
        self.component.set_state(state["component"])
        f = state["facade"]
        self._phase, self._setup_done, self._t_next, self._failure = f["phase"], f["setup"], f["t_next"], f["failure"]
