"""The co-simulation master: the one stepping loop of pztsim, for the trajectory generator and, per axis,
one controller and one plant (one axis, or the X-Y table's two), at a fixed step.

It drives three *instances* with one small interface (instantiate, real_port, get_port, set_port, step,
exit_initialization, close, names, log_lines), served by two back ends: ``pztsim.fmi.FmuInstance`` (the
FMUs through fmpy) and ``pztsim.plain.PlainInstance`` (the same components as plain Python classes, no
FMI).  ``pztsim run`` uses the first; the benchmark and the tests use both.

Time is integer: t_k = t0 + k h.  Life cycle: instantiate, parameters (in initialization mode),
exitInitializationMode, the loop, then terminate/freeInstance in ``finally``.  Every failure is an
FmuError naming the instance, function, time and log.

Couplings (``[run] coupling``):

``"feedthrough"`` (default): at each t_k, read the plant's x(t_k) and the reference at t_k, set the
    controller's inputs, read u(t_k) (the controller's output depends directly on its inputs), set the
    plant's u, record the sample, then step every FMU over [t_k, t_k + h].  The command computed from
    the sample at t_k acts over [t_k, t_k + h]: the paper's 400 Hz loop with no computation delay.

``"jacobi"``: every FMU steps over [t_k, t_k + h] with the inputs it holds; then all outputs are read,
    and only then copied to the inputs (a one-step delay on every connection), exactly as OSP libcosim's
    fixed-step algorithm does (docs/other_tools.md).  Initialization as libcosim: in initialization
    mode, N rounds (N = 3 FMUs) of read-all-outputs-then-copy, then exitInitializationMode and one more
    exchange.  The sample recorded at t_k holds every FMU's outputs at t_k and the inputs it steps
    with over [t_k, t_k + h] (libcosim's observer convention).

``[run] delay_steps = d`` (default 0) adds a computation delay of d whole samples between the
    controller's u and the plant's input (the plant sees u(t_{k-d}); 0 V before the first command).

Recorded columns per sample: time, x_ref, v_ref, a_ref, x, x_true, v, F_friction, z, u (controller
output at t_k), u_plant (the plant's input over [t_k, t_k + h]), and the controller's diagnostics
F_hat, f_hat, e when it has them.
"""

from __future__ import annotations

import signal
import threading
import time as _time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .errors import UserError

CONTROLLER_INPUTS = ("x_meas", "x_ref", "v_ref", "a_ref")
CONTROLLER_DIAGNOSTICS = ("F_hat", "f_hat", "e")
PLANT_OUTPUTS = ("x", "x_true", "v", "F_friction", "z")
TRAJ_OUTPUTS = ("x_ref", "v_ref", "a_ref")
COUPLINGS = ("feedthrough", "jacobi")


@dataclass
class RunResult:
    """One closed-loop run: ``data[k, j]`` is column ``columns[j]`` at sample k (SI units)."""

    columns: list
    data: np.ndarray  # (steps + 1, len(columns))
    steps: int
    wall_s: float
    plant_log: list
    controller_log: list

    kept: dict | None = None  # with keep_data=False: only these columns, {name: 1-D array}; data is None

    def column(self, name):
        if self.data is None:
            if name not in self.kept:
                raise KeyError(f"column {name!r} was not kept (the run streamed its samples; kept: {list(self.kept)})")
            return self.kept[name]
        return self.data[:, self.columns.index(name)]

    def structured(self) -> np.ndarray:
        """The samples as a numpy structured array with one float field per column (the CSV's columns): a
        view of ``data``, not a copy."""
        if self.data is None:
            raise ValueError("the run streamed its samples and kept no data (keep_data=False)")
        dtype = np.dtype([(c, np.float64) for c in self.columns])
        return np.ascontiguousarray(self.data).view(dtype).reshape(-1)


# streaming: samples are handed to ``sink`` in blocks of this many rows
BLOCK_ROWS = 4096
# the columns a run keeps with keep_data=False: what the metrics and the figures need
KEPT_COLUMNS = ("time", "x_ref", "v_ref", "x", "u", "u_plant", "F_friction", "F_hat", "f_hat")


@contextmanager
def deferred_interrupt():
    """Ctrl-C (SIGINT) during the stepping loop is held until the FMUs are between two calls.

    Python raises KeyboardInterrupt in whatever Python code runs when the signal arrives, and inside an
    FMU (its slave is Python code in this interpreter) that is an exception in the FMU: fmi2Fatal (or
    fmi2Error), reported as a failed simulation.  Here the signal only sets a flag; the loop checks it
    after every step and raises KeyboardInterrupt itself.  Only in the main thread (where Python runs
    signal handlers); elsewhere the flag never rises."""
    hit = []
    if threading.current_thread() is not threading.main_thread():
        yield hit
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        hit.append(signum)

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main interpreter's main thread
        yield hit
        return
    try:
        yield hit
    finally:
        signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)


def trajectory_parameters(kind: str, traj: dict) -> dict:
    """The TrajectoryGenerator FMU's parameters for a scenario's [trajectory] table."""
    if kind == "cubic":
        p = {"kind": 0, "n_waypoints": len(traj["waypoints"]), "speed": traj["speed"], "dwell": traj["dwell"]}
        p.update({f"waypoints[{i + 1}]": w for i, w in enumerate(traj["waypoints"])})
        return p
    return {"kind": 1, "amplitude": traj["amplitude"], "frequency": traj["frequency"], "cycles": traj["cycles"],
            "offset": traj["offset"], "dwell": traj["dwell"]}


def controller_interface(names, where) -> list:
    """The diagnostic outputs a controller has, after checking its interface (UserError naming ``where``).

    ``names(causality)`` lists the controller's variables of that causality."""
    inputs = set(names("input"))
    outputs = set(names("output"))
    missing = [n for n in CONTROLLER_INPUTS if n not in inputs] + (["u"] if "u" not in outputs else [])
    if missing:
        raise UserError(f"{where}: not a controller FMU: missing {missing}; expected inputs "
                        f"{list(CONTROLLER_INPUTS)} and output u")
    return [n for n in CONTROLLER_DIAGNOSTICS if n in outputs]


@dataclass
class Axis:
    """One axis of a multi-axis loop: its controller and plant instances and their parameters.

    ``refs`` names the trajectory outputs that are this axis's (x_ref, v_ref, a_ref); ``prefix`` is put
    before this axis's column names (None: the single-axis names)."""

    name: str
    ctrl: object
    plant: object
    ctrl_params: dict
    plant_params: dict
    refs: tuple = TRAJ_OUTPUTS
    prefix: str | None = None


def axis_columns(prefix, diag) -> list:
    """The column names of one axis: the single-axis names, or with ``prefix`` "x": x_ref, x_v_ref, x_a_ref,
    x (the encoder), x_true, x_v, x_F_friction, x_z, x_u, x_u_plant, x_F_hat, ..."""
    names = [*TRAJ_OUTPUTS, *PLANT_OUTPUTS, "u", "u_plant", *diag]
    if prefix is None:
        return names
    rename = {"x_ref": f"{prefix}_ref", "x": prefix, "x_true": f"{prefix}_true"}
    return [rename.get(n, f"{prefix}_{n}") for n in names]


def run_closed_loop(*, traj, ctrl, plant, plant_params: dict, traj_params: dict, ctrl_params: dict, step: float,
                    n_steps: int, coupling: str = "feedthrough", delay_steps: int = 0, progress=None,
                    t0: float = 0.0, sink=None, keep_data: bool = True) -> RunResult:
    """Step the three instances ``traj``, ``ctrl``, ``plant`` (not yet instantiated) over n_steps of ``step`` s:
    ``run_axes`` with one axis (the single-axis column names)."""
    return run_axes(traj=traj, traj_params=traj_params, axes=[Axis("x", ctrl, plant, ctrl_params, plant_params)],
                    step=step, n_steps=n_steps, coupling=coupling, delay_steps=delay_steps, progress=progress, t0=t0,
                    sink=sink, keep_data=keep_data)


def run_axes(*, traj, traj_params: dict, axes: list, step: float, n_steps: int, coupling: str = "feedthrough",
             delay_steps: int = 0, progress=None, t0: float = 0.0, sink=None, keep_data: bool = True) -> RunResult:
    """The one stepping loop: one trajectory instance and, per ``Axis``, a controller and a plant.

    Every axis is coupled as the module docstring says; the axes share the trajectory and the time grid.
    Columns: time, then each axis's block (``axis_columns``).
    ``progress(n)``, when given, is called with the number of steps done since its last call.
    ``sink(columns, block)``, when given, receives the samples as they are made, in blocks of rows (a 2-D
    array, valid only during the call).  ``keep_data=False`` keeps only KEPT_COLUMNS in memory
    (``RunResult.data`` is None, ``column()`` still works for those): a long run then needs memory for
    a few columns, not for all of them.  Ctrl-C raises KeyboardInterrupt between two steps (see
    ``deferred_interrupt``)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling: expected one of {COUPLINGS}, got {coupling!r}")
    diags = [controller_interface(a.ctrl.names, a.ctrl.where) for a in axes]
    columns = ["time"]
    for a, diag in zip(axes, diags):
        columns += axis_columns(a.prefix, diag)
    n_rows = n_steps + 1
    if keep_data:
        data = np.empty((n_rows, len(columns)))
        kept = None
    else:
        data = None
        kept = {c: np.empty(n_rows) for c in KEPT_COLUMNS if c in columns}
    block = np.empty((min(BLOCK_ROWS, n_rows), len(columns))) if not keep_data else None
    with deferred_interrupt() as interrupted:
        return _loop(traj, traj_params, axes, diags, step, n_steps, coupling, delay_steps, progress, t0, sink,
                     columns, data, kept, block, interrupted)


def _loop(traj, traj_params, axes, diags, step, n_steps, coupling, delay_steps, progress, t0, sink, columns, data,
          kept, block, interrupted):
    n_rows = n_steps + 1
    stop = t0 + n_steps * step
    instances = [traj] + [inst for a in axes for inst in (a.ctrl, a.plant)]
    kept_idx = [(columns.index(c), arr) for c, arr in kept.items()] if kept is not None else []
    buf_start = 0  # first row held in the current block

    def flush(upto):
        """Hand rows [buf_start, upto) to the sink (and to the kept columns)."""
        nonlocal buf_start
        if upto <= buf_start:
            return
        rows = data[buf_start:upto] if data is not None else block[:upto - buf_start]
        for j, arr in kept_idx:
            arr[buf_start:upto] = rows[:, j]
        if sink is not None:
            sink(columns, rows)
        buf_start = upto

    try:
        if interrupted:
            raise KeyboardInterrupt
        traj.instantiate(t0, traj_params, stop)
        for a in axes:
            a.ctrl.instantiate(t0, a.ctrl_params, stop)
            a.plant.instantiate(t0, a.plant_params, stop)
        p_traj = traj.real_port([n for a in axes for n in a.refs])
        loops = []  # per axis: (ctrl, plant, ports, first reference, first column, delay line)
        col = 1
        for i, (a, diag) in enumerate(zip(axes, diags)):
            ports = (a.plant.real_port(PLANT_OUTPUTS), a.plant.real_port(["u"]), a.ctrl.real_port(CONTROLLER_INPUTS),
                     a.ctrl.real_port(["u", *diag]))
            loops.append((a.ctrl, a.plant, ports, 3 * i, col, deque([0.0] * delay_steps)))
            col += 10 + len(diag)
        h = step
        every = max(1, n_steps // 200)
        jacobi = coupling == "jacobi"

        def exchange(row):
            """Feedthrough: u answers the inputs just set.  Jacobi: every output is read before any input
            is set (the controller's u is the one it held over the last step).  Records into ``row``."""
            ref = traj.get_port(p_traj)
            for ctrl, plant, (p_out, p_u, p_in, p_c), r0, c0, fifo in loops:
                y = plant.get_port(p_out)
                if jacobi:
                    c = ctrl.get_port(p_c)
                ctrl.set_port(p_in, (y[0], ref[r0], ref[r0 + 1], ref[r0 + 2]))
                if not jacobi:
                    c = ctrl.get_port(p_c)
                u_plant = c[0]
                if delay_steps:  # the computation delay line: u(t_{k-d}), 0 V before the first command
                    fifo.append(u_plant)
                    u_plant = fifo.popleft()
                plant.set_port(p_u, (u_plant,))
                row[c0:c0 + 3] = ref[r0:r0 + 3]
                row[c0 + 3:c0 + 8] = y
                row[c0 + 8] = c[0]
                row[c0 + 9] = u_plant
                row[c0 + 10:c0 + 9 + len(c)] = c[1:]

        if jacobi:
            # libcosim's initialization: N rounds of exchange in initialization mode before exiting it
            scratch = np.empty(len(columns))
            for _ in instances:
                exchange(scratch)
            for *_, fifo in loops:
                fifo.clear()
                fifo.extend([0.0] * delay_steps)  # the initialization rounds are not commands
        for inst in instances:
            inst.exit_initialization()
        begin = _time.perf_counter()
        streamed = data is None
        rows_per_block = len(block) if streamed else BLOCK_ROWS
        for k in range(n_rows):
            t = t0 + k * h
            # feedthrough: the sample at t_k; jacobi: the copy after the step that ended at t_k (k = 0: the
            # one after exitInitializationMode)
            row = block[k - buf_start] if streamed else data[k]
            exchange(row)
            row[0] = t
            if k + 1 - buf_start == rows_per_block and (streamed or sink is not None):
                flush(k + 1)
            if k == n_steps:
                break
            traj.step(t, h)
            for ctrl, plant, *_ in loops:
                ctrl.step(t, h)
                plant.step(t, h)
            if interrupted:
                raise KeyboardInterrupt
            if progress and k % every == 0:
                progress(every)
        if streamed or sink is not None:
            flush(n_rows)
        wall = _time.perf_counter() - begin
        for inst in instances:
            inst.close()
    finally:
        for inst in instances:
            inst.close()
    if len(axes) == 1:
        return RunResult(columns, data, n_steps, wall, axes[0].plant.log_lines, axes[0].ctrl.log_lines, kept)
    logs_p = [f"{a.name}: {line}" for a in axes for line in a.plant.log_lines]
    logs_c = [f"{a.name}: {line}" for a in axes for line in a.ctrl.log_lines]
    return RunResult(columns, data, n_steps, wall, logs_p, logs_c, kept)
