"""The co-simulation master: the one stepping loop of pztsim, for the trajectory generator, one controller
and the plant at a fixed step.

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


def run_closed_loop(*, traj, ctrl, plant, plant_params: dict, traj_params: dict, ctrl_params: dict, step: float,
                    n_steps: int, coupling: str = "feedthrough", delay_steps: int = 0, progress=None,
                    t0: float = 0.0, sink=None, keep_data: bool = True) -> RunResult:
    """Step the three instances ``traj``, ``ctrl``, ``plant`` (not yet instantiated) over n_steps of ``step`` s.

    ``progress(n)``, when given, is called with the number of steps done since its last call.
    ``sink(columns, block)``, when given, receives the samples as they are made, in blocks of rows (a 2-D
    array, valid only during the call).  ``keep_data=False`` keeps only KEPT_COLUMNS in memory
    (``RunResult.data`` is None, ``column()`` still works for those): a long run then needs memory for
    a few columns, not for all of them.  Ctrl-C raises KeyboardInterrupt between two steps (see
    ``deferred_interrupt``)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling: expected one of {COUPLINGS}, got {coupling!r}")
    diag = controller_interface(ctrl.names, ctrl.where)
    columns = ["time", *TRAJ_OUTPUTS, *PLANT_OUTPUTS, "u", "u_plant", *diag]
    n_rows = n_steps + 1
    if keep_data:
        data = np.empty((n_rows, len(columns)))
        kept = None
    else:
        data = None
        kept = {c: np.empty(n_rows) for c in KEPT_COLUMNS if c in columns}
    block = np.empty((min(BLOCK_ROWS, n_rows), len(columns))) if not keep_data else None
    stop = t0 + n_steps * step
    instances = (traj, ctrl, plant)
    with deferred_interrupt() as interrupted:
        return _loop(traj, ctrl, plant, instances, plant_params, traj_params, ctrl_params, step, n_steps, coupling,
                     delay_steps, progress, t0, sink, columns, data, kept, block, stop, interrupted)


def _loop(traj, ctrl, plant, instances, plant_params, traj_params, ctrl_params, step, n_steps, coupling, delay_steps,
          progress, t0, sink, columns, data, kept, block, stop, interrupted):
    diag = columns[11:]
    n_rows = n_steps + 1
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
        ctrl.instantiate(t0, ctrl_params, stop)
        plant.instantiate(t0, plant_params, stop)
        p_traj = traj.real_port(TRAJ_OUTPUTS)
        p_plant_out = plant.real_port(PLANT_OUTPUTS)
        p_plant_u = plant.real_port(["u"])
        p_ctrl_in = ctrl.real_port(CONTROLLER_INPUTS)
        p_ctrl_out = ctrl.real_port(["u", *diag])
        fifo = deque([0.0] * delay_steps)
        h = step
        every = max(1, n_steps // 200)

        def delayed(u):
            """The computation delay line: the plant gets u(t_{k-d}), 0 V before the first command."""
            if not delay_steps:
                return u
            fifo.append(u)
            return fifo.popleft()

        def exchange():
            """Feedthrough: u answers the inputs just set.  Jacobi: every output is read before any input
            is set (the controller's u is the one it held over the last step)."""
            ref = traj.get_port(p_traj)
            y = plant.get_port(p_plant_out)
            if jacobi:
                c = ctrl.get_port(p_ctrl_out)
            ctrl.set_port(p_ctrl_in, (y[0], ref[0], ref[1], ref[2]))
            if not jacobi:
                c = ctrl.get_port(p_ctrl_out)
            u_plant = delayed(c[0])
            plant.set_port(p_plant_u, (u_plant,))
            return ref, y, c, u_plant

        jacobi = coupling == "jacobi"
        if jacobi:
            # libcosim's initialization: N rounds of exchange in initialization mode before exiting it
            for _ in instances:
                exchange()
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
            ref, y, c, u_plant = exchange()
            row = block[k - buf_start] if streamed else data[k]
            row[0] = t
            row[1:4] = ref
            row[4:9] = y
            row[9] = c[0]
            row[10] = u_plant
            row[11:] = c[1:]
            if k + 1 - buf_start == rows_per_block and (streamed or sink is not None):
                flush(k + 1)
            if k == n_steps:
                break
            traj.step(t, h)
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
    return RunResult(columns, data, n_steps, wall, plant.log_lines, ctrl.log_lines, kept)
