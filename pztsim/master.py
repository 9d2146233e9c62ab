"""The co-simulation master: the one stepping loop of pztsim, for any ``System`` (pztsim/system.py).

It drives one *instance* per component through a small interface (instantiate, real_port, get_port,
set_port, step, exit_initialization, close, names, log_lines), served by two back ends:
``pztsim.fmi.FmuInstance`` (the FMUs through fmpy) and ``pztsim.plain.PlainInstance`` (the same components
as plain Python classes, no FMI).  ``pztsim run`` uses the first; the benchmark and the tests use both.

Time is integer: t_k = t0 + k h.  ``clock="summed"`` forms it instead as a running sum of the steps
(t += h), as OMSimulator and ecospy do: the FMUs must give the same result either way (issue 29; the
test is tests/test_hosts.py).  Life cycle: instantiate, parameters (in initialization mode),
exitInitializationMode, the loop, then terminate/freeInstance in ``finally``.  Every failure is an
FmuError naming the instance, function, time and log.

Couplings (``System.coupling``):

``"feedthrough"`` (default): at each t_k the outputs of the components without direct feedthrough are
    read (the plant's x(t_k), the reference at t_k); a component with feedthrough gets its inputs and is
    read only then (the controller's u answers x(t_k)); the plant gets u; the sample is recorded; every
    component steps over [t_k, t_k + h].  The command computed from the sample at t_k acts over
    [t_k, t_k + h]: the paper's 400 Hz loop with no computation delay.

``"jacobi"``: every component steps over [t_k, t_k + h] with the inputs it holds; then all outputs are
    read, and only then copied to the inputs (a one-step delay on every connection), exactly as OSP
    libcosim's fixed-step algorithm does (docs/other_tools.md).  Initialization as libcosim: in
    initialization mode, N rounds (N = the number of components) of read-all-outputs-then-copy, then
    exitInitializationMode and one more exchange.  The sample recorded at t_k holds every output at t_k
    and the inputs each component steps with over [t_k, t_k + h] (libcosim's observer convention).

A connection's ``delay = d`` adds d whole samples between its source and its target (``[run]
delay_steps``, a computation delay on u: the plant sees u(t_{k-d}); 0 before the first command).

The samples go to a ``Trace`` (pztsim/trace.py) in blocks of rows as they are made: memory does not
grow with the run's length.
"""

from __future__ import annotations

import signal
import threading
import time as _time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from operator import itemgetter

import numpy as np

from .errors import FmuError, UserError
from .trace import BLOCK_ROWS, Trace


@dataclass
class Stepped:
    """What a run of the loop gives besides its samples: steps, seconds in the loop, each instance's log."""

    steps: int
    wall_s: float
    logs: dict  # component name -> its log lines ("[status] message")


@contextmanager
def deferred_interrupt():
    """Ctrl-C (SIGINT) during the stepping loop is held until the FMUs are between two calls.

    Python raises KeyboardInterrupt in whatever Python code runs when the signal arrives, and inside an
    FMU (its slave is Python code in this interpreter) that is an exception in the FMU: fmi2Fatal (or
    fmi2Error), reported as a failed simulation.  Here the first signal (SIGINT or SIGTERM) only sets a flag;
    the loop checks it after every step and raises KeyboardInterrupt itself.  A second one raises at once,
    wherever Python runs: a user's FMU whose doStep never returns is stopped so (the loop reports the failed
    call as the interrupt).  Only in the main thread (where Python runs
    signal handlers); elsewhere the flag never rises."""
    hit = []
    if threading.current_thread() is not threading.main_thread():
        yield hit
        return
    previous = {sig: signal.getsignal(sig) for sig in HELD}

    def handler(signum, frame):
        hit.append(signum)
        if len(hit) > 1:  # a second signal: an FMU that does not return (a user's doStep in a loop) is stopped
            raise _interrupt(hit)  # inside the FMU's Python code: the call fails, the loop re-raises it

    try:
        for sig in HELD:  # SIGTERM and SIGHUP are held too, and raised as Terminated
            signal.signal(sig, handler)
    except ValueError:  # not the main interpreter's main thread
        yield hit
        return
    try:
        yield hit
    finally:
        for sig, before in previous.items():
            signal.signal(sig, before if before is not None else
                          signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (a closed terminal, a dropped ssh session), raised where a KeyboardInterrupt would be
    (the same clean-up: nothing half-written stays); ``signum`` is the signal's number."""

    def __init__(self, signum=signal.SIGTERM):
        super().__init__(signum)
        self.signum = int(signum)


TERMINATING = (signal.SIGTERM, signal.SIGHUP)  # raised as Terminated
HELD = (signal.SIGINT, *TERMINATING)  # held by deferred_interrupt


def _interrupt(hit):
    """The interrupt that ``hit`` (the signals held) asks for."""
    first = next((sig for sig in hit if sig in TERMINATING), None)
    return Terminated(first) if first is not None else KeyboardInterrupt()


class _Plan:
    """The exchange of one system, compiled once: which values each instance reads and gets, in which order,
    and where each recorded column comes from.  Values live in one flat list (``values``)."""

    def __init__(self, system, instances):
        comps = system.components
        targets = {(c.target, c.input): c for c in system.connections}
        slots: dict = {}  # (component, variable) -> index into values

        def slot(key):
            return slots.setdefault(key, len(slots))

        reads: dict = {c.name: [] for c in comps}  # the outputs read from each component, in order
        for col in system.columns:
            if (col.component, col.variable) not in targets:
                reads[col.component].append(col.variable)
        for con in system.connections:
            if con.output not in reads[con.source]:
                reads[con.source].append(con.output)
        self.gets = {}
        for c in comps:
            if reads[c.name]:
                inst = instances[c.name]
                self.gets[c.name] = (inst, inst.real_port(reads[c.name]), [slot((c.name, v)) for v in reads[c.name]])
        self.sets = {}
        self.delays = []
        for c in comps:
            cons = [con for con in system.connections if con.target == c.name]
            if cons:
                inst = instances[c.name]
                lines = [deque([0.0] * con.delay) if con.delay else None for con in cons]
                self.delays += [(line, con.delay) for line in lines if line is not None]
                self.sets[c.name] = (inst, inst.real_port([con.input for con in cons]),
                                     [slots[(con.source, con.output)] for con in cons],
                                     [slot((c.name, con.input)) for con in cons], lines)
        self.columns = [slots[(col.component, col.variable)] for col in system.columns]
        self.values = [0.0] * len(slots)
        self.order = self._order(system) if system.coupling == "feedthrough" else \
            [("get", c.name) for c in comps if c.name in self.gets] + [("set", c.name) for c in comps if c.name in self.sets]

    def _order(self, system):
        """Feedthrough: read a component once its outputs are settled (at once without feedthrough, after its
        inputs are set with it), set a component's inputs once their sources have been read."""
        done_get, done_set, order = set(), set(), []
        comps = list(system.components)
        for c in comps:
            if not c.feedthrough and c.name in self.gets:
                order.append(("get", c.name))
                done_get.add(c.name)
        while len(done_set) < len(self.sets) or len(done_get) < len(self.gets):
            progressed = False
            for c in comps:
                sources = {con.source for con in system.connections if con.target == c.name}
                if c.name in self.sets and c.name not in done_set and sources <= done_get:
                    order.append(("set", c.name))
                    done_set.add(c.name)
                    progressed = True
                if c.name in self.gets and c.name not in done_get and (c.name not in self.sets or c.name in done_set):
                    order.append(("get", c.name))
                    done_get.add(c.name)
                    progressed = True
            if not progressed:
                raise UserError(f"system {system.name}: an algebraic loop between components with direct feedthrough")
        return order

    def compile(self):
        """The exchange as one function per get or set, made once: each instance's ``reader(port)`` and
        ``writer(port)`` where it has them (the plain back end: the component's own, no per-call lookups),
        else its get_port / set_port; contiguous slots are copied as slices.  ``record(values)`` gives the
        recorded columns.  The same values in the same order as ``exchange`` (which runs these)."""
        values = self.values
        self.ops = []
        for what, name in self.order:
            if what == "get":
                inst, port, idx = self.gets[name]
                read = inst.reader(port) if hasattr(inst, "reader") else partial(inst.get_port, port)
                self.ops.append(_get_op(values, read, idx))
            else:
                inst, port, src, dst, lines = self.sets[name]
                write = inst.writer(port) if hasattr(inst, "writer") else partial(inst.set_port, port)
                self.ops.append(_set_op(values, write, src, dst, lines))
        cols = self.columns
        self.record = itemgetter(*cols) if len(cols) > 1 else (lambda v: (v[cols[0]],)) if cols else (lambda v: ())

    def exchange(self, row=None):
        """One exchange (the order above); records the columns into ``row`` (after its time column)."""
        for op in self.ops:
            op()
        if row is not None:
            row[1:] = self.record(self.values)

    def reset_delays(self):
        for line, d in self.delays:
            line.clear()
            line.extend([0.0] * d)


def _slice(idx):
    """(a, b) when the slots ``idx`` are a, a + 1, ..., b - 1, else None."""
    return (idx[0], idx[0] + len(idx)) if list(idx) == list(range(idx[0], idx[0] + len(idx))) else None


def _get_op(values, read, idx):
    """Read one instance's outputs into their slots."""
    span = _slice(idx)
    if span is not None:
        a, b = span

        def get():
            values[a:b] = read()
    else:
        def get():
            for i, v in zip(idx, read()):
                values[i] = v
    return get


def _set_op(values, write, src, dst, lines):
    """Set one instance's inputs from their sources' slots (through the connections' delay lines) and keep
    them in their own slots (the recorded inputs)."""
    span = _slice(dst)
    if span is None or any(line is not None for line in lines):
        def set_delayed():
            vals = [values[i] for i in src]
            for j, line in enumerate(lines):
                if line is not None:  # the delay line: the value of d samples ago, 0 before the first
                    line.append(vals[j])
                    vals[j] = line.popleft()
            write(vals)
            for i, v in zip(dst, vals):
                values[i] = v
        return set_delayed
    a, b = span
    if len(src) == 1:
        s0 = src[0]

        def set_one():
            vals = (values[s0],)
            write(vals)
            values[a] = vals[0]
        return set_one
    pick = itemgetter(*src)

    def set_many():
        vals = pick(values)
        write(vals)
        values[a:b] = vals
    return set_many


CLOCKS = ("grid", "summed")


def run_system(system, instances: dict, *, trace: Trace | None = None, progress=None, t0: float = 0.0,
               clock: str = "grid"):
    """Step ``system`` with ``instances`` ({component name: a not yet instantiated instance}) over its
    n_steps of its step, recording every sample into ``trace`` (a new Trace of its columns when None).

    ``progress(n)``, when given, is called with the number of steps done since its last call.  Ctrl-C
    raises KeyboardInterrupt between two steps (``deferred_interrupt``).  ``clock``: "grid" (t_k = t0 + k h)
    or "summed" (t_(k+1) = t_k + h, another host's rounding).  Returns (trace, Stepped)."""
    if clock not in CLOCKS:
        raise ValueError(f"clock: expected one of {CLOCKS}, got {clock!r}")
    trace = trace if trace is not None else Trace(system.column_names)
    with deferred_interrupt() as interrupted:
        stepped = _loop(system, instances, trace, progress, t0, interrupted, clock == "summed")
    return trace, stepped


def _loop(system, instances, trace, progress, t0, interrupted, summed=False):
    n_steps, h = system.n_steps, system.step
    stop = t0 + n_steps * h
    order = [instances[c.name] for c in system.components]
    block = np.empty((min(BLOCK_ROWS, n_steps + 1), len(system.columns) + 1))
    filled = 0
    try:
        if interrupted:
            raise _interrupt(interrupted)
        for c, inst in zip(system.components, order):
            inst.instantiate(t0, c.parameters, stop)
        plan = _Plan(system, instances)
        plan.compile()
        if system.coupling == "jacobi":
            # libcosim's initialization: N rounds of exchange in initialization mode before exiting it
            for _ in order:
                plan.exchange()
            plan.reset_delays()  # the initialization rounds are not commands
        for inst in order:
            inst.exit_initialization()
        every = max(1, n_steps // 200)
        ops, record, values, rows = plan.ops, plan.record, plan.values, len(block)
        steps = [inst.step for inst in order]
        begin = _time.perf_counter()
        t = t0
        for k in range(n_steps + 1):
            t = t + h if summed and k else t0 + k * h
            # feedthrough: the sample at t_k; jacobi: the copy after the step that ended at t_k (k = 0: the
            # one after exitInitializationMode): plan.exchange written out
            for op in ops:
                op()
            block[filled] = (t, *record(values))
            filled += 1
            if filled == rows:
                trace.append(block)
                filled = 0
            if k == n_steps:
                break
            for step in steps:
                step(t, h)
            if interrupted:
                raise _interrupt(interrupted)
            if progress and k % every == 0:
                progress(every)
        if filled:
            trace.append(block[:filled])
        wall = _time.perf_counter() - begin
        for inst in order:
            inst.close()
    except FmuError:
        if interrupted:  # the second signal's interrupt, raised inside an FMU's call: the call failed because of it
            raise _interrupt(interrupted) from None
        raise
    finally:
        for inst in order:
            inst.close()
    return Stepped(n_steps, wall, {c.name: list(inst.log_lines) for c, inst in zip(system.components, order)})
