"""The ``pztsim`` command: a thin layer over the library (``pztsim/__init__.py``).

Each subcommand is registered here explicitly with ``set_defaults(execute=...)``; its function (in
pztsim/commands.py, or pztsim/commands_fmu.py for the commands on the FMUs themselves) maps the arguments onto
one library call, prints, and returns an exit code.  ``main(argv) -> int`` is testable in-process.  Only the
command line (this module and those two) prints, shows progress bars and exits.

Exit codes: 0 success; 1 a failure of the software, a simulation, a check (validate) or of writing a
result (a full disk, say); 2 a user mistake (a bad scenario file, a missing FMU, an unknown label, a
path that cannot be used), reported in one line that names what was wrong; 130 interrupted (Ctrl-C:
one line, nothing half-written).
"""

import argparse
import errno
import os
import signal
import sys
import threading

from .argtypes import OneLineParser, bounded_int, positive_int
from .commands import (cmd_bench, cmd_compare, cmd_identify, cmd_report, cmd_run, cmd_scenarios, cmd_score, cmd_sweep,
                       cmd_tune, err)
from .commands_fmu import (cmd_build, cmd_export_cross_check, cmd_export_ssp, cmd_new_controller, cmd_run_ssp,
                           cmd_tables, cmd_validate)
from .errors import BuildError, FmuError, MachineError, UserError


# upper bounds of the counts the command line takes: what one machine can start or a run can hold, so that a typo
# (an extra zero, a number pasted twice) is refused in one line instead of starting processes or running for ever
WORKERS = bounded_int(1, 256, " (local Dask worker processes)")
FIGURE_WORKERS = bounded_int(0, 64, " (spawned drawing processes)")
STEPS = bounded_int(1, 10**7, " (communication steps: 7 hours at 400 Hz)")
SEED = bounded_int(0, 2**32 - 1)
GENERATIONS = bounded_int(1, 1000)


def _add(sub, name, func, help_):
    p = sub.add_parser(name, help=help_, description=help_)
    p.set_defaults(execute=func)
    return p


def make_parser() -> argparse.ArgumentParser:
    from .fmu.build import DEFAULT_OUT

    fmus = str(DEFAULT_OUT)
    fmu_help = ("where the project FMUs are, built there when missing or stale (default: the per-user cache, "
                "%(default)s)")
    parser = OneLineParser(
        prog="pztsim", description="FMI 2.0 co-simulation of a piezoelectric friction-drive stage: build the FMUs, "
        "run scenario files, identify friction, validate and export the FMUs.")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pztsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = _add(sub, "build", cmd_build, "Build every FMU of the project (fresh) into DIR, or your own slave "
                                       "scripts.")
    p.add_argument("scripts", nargs="*", metavar="SCRIPT.py", help="your own pythonfmu slave scripts to build "
                                                                    "(default: the project's FMUs)")
    p.add_argument("--out", "--fmu-dir", dest="out", default=None, metavar="DIR", help="output folder, relative to "
                   f"the working folder (default: the project's FMUs into the per-user cache, {fmus}, where run, "
                   "validate, score and sweep look for them unless given --fmu-dir; your own scripts into the "
                   "working folder)")
    p.add_argument("--fmu", action="append", help="build only this FMU (repeatable)")
    p.add_argument("--allow-missing-shim", action="store_true",
                   help="build even where the status shim cannot be compiled (no compiler for linux64 or win64): "
                        "such FMUs are marked, and pztsim validate refuses them")

    p = _add(sub, "new-controller", cmd_new_controller, "Write your own controller: a pythonfmu script with the "
                                                          "interface, a scenario that runs it, and its FMU "
                                                          "(docs/your_controller.md).")
    p.add_argument("name", metavar="NAME", help="the controller's class name (the FMU's name), e.g. MyController")
    p.add_argument("--out", default=".", metavar="DIR", help="where NAME/ is written (default: the working folder)")

    p = _add(sub, "run", cmd_run, "Run scenario files through the fmpy master; write results, metrics, plots.")
    p.add_argument("scenario", nargs="+", help="scenario TOML file(s), or the names of bundled scenarios "
                                               "(`pztsim scenarios` lists them)")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--only", action="append", metavar="LABEL", help="run only this controller (repeatable)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override one value of the scenario: plant.M=0.2, trajectory.speed=0.004, run.stop=2, "
                        "LABEL.PARAM=VALUE, axes.y.plant.M=0.5 (repeatable; SI units)")
    p.add_argument("--show", action="store_true", help="open the figures when they are written")
    p.add_argument("--figure-workers", type=FIGURE_WORKERS, default=0, metavar="N",
                   help="processes that draw the figures while the runs go on (default 0: drawn in this process "
                        "after the runs; workers pay only where cores are idle)")

    _add(sub, "scenarios", cmd_scenarios, "List the bundled scenarios: `pztsim run NAME` runs one from any folder.")

    p = _add(sub, "bench", cmd_bench, "Print cost figures of the plant and of the closed loop, each as a ratio to "
                                       "the floor (three empty FMUs stepped with the loop's calls), from the "
                                       "benchmarks/ of a source checkout.")
    p.add_argument("--steps", type=STEPS, default=4000, help="communication steps per measurement")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)
    p.add_argument("--sweep", action="store_true", help="sweep throughput instead: 40 samples on 2 local Dask "
                                                        "workers against the same 40 in one process")
    p.add_argument("--repeat", type=positive_int, default=1, metavar="N",
                   help="with --sweep: N turns of (sequential, sweep), the median turn's figures; with --figures: N "
                        "alternating turns, the best of each")
    p.add_argument("--studies", action="store_true", help="studies per core instead: a sweep's samples one after "
                                                          "another on the back ends fmu and auto")
    p.add_argument("--figures", action="store_true", help="the figures' cost instead: pztsim run "
                                                          "scenarios/x_cubic_5mms.toml with figures against "
                                                          "--no-plots, as fresh processes, alternately")

    p = _add(sub, "compare", cmd_compare, "Compare two results folders of pztsim run: every */*.csv byte for "
                                           "byte, summary.json's metrics but wall_s; exit 1 if any differs.")
    p.add_argument("before", metavar="BEFORE_DIR", help="a results folder of pztsim run")
    p.add_argument("after", metavar="AFTER_DIR", help="the results folder to compare with it")

    p = _add(sub, "sweep", cmd_sweep, "Monte Carlo / grid robustness study of a scenario on Dask (docs/sweep.md).")
    p.add_argument("spec", help="sweep spec TOML file")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port (default: a "
                                                          "local cluster)")
    p.add_argument("--workers", type=WORKERS, default=None, metavar="N",
                   help="local worker processes (default: the CPU count)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip sweep.png")
    p.add_argument("--markdown", action="store_true", help="print the percentile table as Markdown (README)")
    p.add_argument("--update", metavar="FILE", help="rewrite the block between <!-- sweep:begin --> and "
                                                    "<!-- sweep:end --> of FILE (the README) with the table")

    from .score import DEFAULT_SUITE

    p = _add(sub, "score", cmd_score, "The scorecard: a suite of cases (the paper's runs, model mismatch, repeated "
                                       "moves, sines, the X-Y contours) for every controller, move 1 apart from "
                                       "moves 2+, with the honest comparisons and their targets.")
    p.add_argument("suite", nargs="?", default=str(DEFAULT_SUITE), help="suite TOML file (default: "
                                                                        "scenarios/suites/default.toml)")
    p.add_argument("--controller", action="append", metavar="LABEL=FMU", help="score your own controller FMU too "
                                                                              "(repeatable)")
    p.add_argument("--set", action="append", metavar="LABEL.PARAM=VALUE", help="a parameter of a --controller")
    p.add_argument("--workers", type=WORKERS, default=None, metavar="N", help="run the cases on N local Dask "
                                                                                      "workers")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip scorecard.png")
    p.add_argument("--update", metavar="FILE", help="rewrite the block between <!-- score:begin --> and "
                                                    "<!-- score:end --> of FILE (the README) with the scorecard")

    p = _add(sub, "tune", cmd_tune, "Tune named parameters of a controller (a row of the training scenarios or "
                                     "your FMU) on nominal training cases; write the tuned row (docs/usage.md).")
    p.add_argument("cases", nargs="+", metavar="CASE", help="training cases: scenario files or the names of the "
                                                            "default suite's nominal cases")
    p.add_argument("--label", required=True, help="the row to tune (a [[controller]] label of the training "
                                                  "scenarios, or the LABEL of --controller)")
    p.add_argument("--controller", metavar="LABEL=FMU", help="tune your own controller FMU instead")
    p.add_argument("--set", action="append", metavar="LABEL.PARAM=VALUE", help="a fixed parameter of --controller")
    p.add_argument("--param", action="append", required=True, metavar="NAME=LOW:HIGH[:log]",
                   help="a parameter to tune and its bounds (SI; :log searches log10) (repeatable)")
    p.add_argument("--as", dest="as_label", metavar="LABEL", help="the label of the written row (default: --label)")
    p.add_argument("--seed", type=SEED, default=0, help="the search's seed (default 0)")
    p.add_argument("--maxiter", type=GENERATIONS, default=8, help="generations of the search (default 8)")
    p.add_argument("--popsize", type=GENERATIONS, default=6, help="candidates per generation and parameter "
                                                                   "(default 6)")
    p.add_argument("--out", metavar="FILE.toml", help="write the tuned row here (default: only print it)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = _add(sub, "identify", cmd_identify, "Identify the LuGre friction (eq 5; Fs from the break-away creep) and "
                                              "the dead zone of the plant in SCENARIO's [plant] (Section III).")
    p.add_argument("scenario", metavar="SCENARIO", help="TOML file with [plant] and an optional [identify]")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figure")

    p = _add(sub, "validate", cmd_validate, "Validate FMUs with fmpy plus this project's checks (units, "
                                              "needsExecutionTool, InitialUnknowns, capability flags).")
    p.add_argument("paths", nargs="*", metavar="PATH", help="folders or .fmu files (default: --fmu-dir)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="the FMUs to validate when no PATH is given "
                                                                   "(default: the per-user cache, %(default)s, where "
                                                                   "`pztsim build` writes)")

    p = _add(sub, "fmu-tables", cmd_tables, "Write the variable tables of the FMUs (Markdown), generated "
                                              "from their modelDescription.xml.")
    p.add_argument("paths", nargs="*", metavar="PATH", help="folders or .fmu files (default: --fmu-dir)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="when no PATH is given: the project's FMUs here, "
                                                                   "built first if missing or stale (default: the "
                                                                   "per-user cache, %(default)s)")
    p.add_argument("--out", metavar="FILE.md", help="write here (default: standard output)")
    p.add_argument("--update", metavar="FILE", help="rewrite the block between <!-- fmu-tables:begin --> and "
                                                    "<!-- fmu-tables:end --> of FILE (the README)")
    p.add_argument("--check", action="store_true", help="compare with --out FILE.md and/or the --update FILE's "
                                                        "block instead of writing; exit 1 if one differs")

    p = _add(sub, "report", cmd_report, "Print the paper's results beside this project's (Markdown table).")
    p.add_argument("--results", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--paper", action="store_true", help="only the paper's runs and laws (pid-lugre, pid-paper, "
                                                       "fat-paper): the reproduction table")
    p.add_argument("--update", metavar="FILE", help="rewrite the marked results block of FILE (the README)")

    p = _add(sub, "export-ssp", cmd_export_ssp, "Write one closed loop of a scenario as an SSP 1.0 archive (FMUs, "
                                                  "connections, parameters, OSP fixed-step annotation).")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--label", required=True, help="the [[controller]] label to export")
    p.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)

    p = _add(sub, "export-cross-check", cmd_export_cross_check, "Write the FMUs in the FMI Cross-Check layout "
             "(DIR/2.0/cs/<platform>/pztsim/<version>/<Model>/: the FMU, input, reference, options, ReadMe, "
             "script).")
    p.add_argument("dir", metavar="DIR", help="the Cross-Check fmus/ folder to write into")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help=fmu_help)

    p = _add(sub, "run-ssp", cmd_run_ssp, "Run an SSP archive in another master (OSP libcosim, ecospy or fmpy.ssp) and "
                                           "write a CSV of the observed variables.")
    p.add_argument("ssp", help="an .ssp archive (e.g. from export-ssp)")
    p.add_argument("--with", dest="tool", choices=("libcosim", "ecospy", "fmpy"), default="libcosim",
                   help="the master (default: libcosim, via libcosimpy)")
    p.add_argument("--observe", action="append", required=True, metavar="ELEMENT.VAR",
                   help="a variable to record, e.g. plant.x_true (repeatable)")
    p.add_argument("--steps", type=STEPS, default=None, help="communication steps (default: the DefaultExperiment)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV to write")
    return parser


LONG_WORD = 300  # a word (a path) of an error line longer than this is shown by its ends
LONG_LINE = 1900  # an error line stays under 2 kB


def _printable(text: str) -> str:
    """The control characters of what the user gave (a name, a path) escaped, as repr does: the error stays one
    line and cannot drive the terminal (an ESC sequence, a right-to-left override); a word longer than LONG_WORD
    (a path of 30 folders) shown by its ends, and the line cut at LONG_LINE characters."""
    text = "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in text)
    words = [w if len(w) <= LONG_WORD else f"{w[:120]}...{w[-120:]} ({len(w)} characters)" for w in text.split(" ")]
    text = " ".join(words)
    return text if len(text) <= LONG_LINE else f"{text[:LONG_LINE]}... ({len(text)} characters)"


def _terminated(signum, frame):
    from .master import Terminated

    raise Terminated(signum)


class ExitRefused(BaseException):
    """os._exit called in pztsim's own process while a command runs: by a user's FMU (its Python runs in this
    process), which would end pztsim with that code, no result and no word. Raised instead, inside the FMU's
    call, which pythonfmu turns into the call's failure; the FmuError then names it."""


_EXITS_REFUSED: list = []  # the codes of the os._exit calls refused during the command


def _guard_exit(real_exit):
    """os._exit for the command's duration: refused in this process, the real one in a forked child (a
    multiprocessing child ends through os._exit)."""
    pid = os.getpid()

    def refused_exit(code=0, *args):
        if os.getpid() != pid:
            real_exit(code, *args)
        _EXITS_REFUSED.append(code)
        raise ExitRefused(f"os._exit({code!r}) called in pztsim's process (by an FMU): refused, it would "
                          "end pztsim with no result")

    return refused_exit


def main(argv=None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        # SIGTERM and SIGHUP as Ctrl-C: the same clean-up (staging folders, unpacked FMUs, workers), exit 128 + N
        from .master import TERMINATING

        previous = {sig: signal.signal(sig, _terminated) for sig in TERMINATING}
    real_exit = os._exit
    os._exit = _guard_exit(real_exit)
    _EXITS_REFUSED.clear()
    try:
        return args.execute(args)
    except KeyboardInterrupt as exc:
        # the master holds Ctrl-C and SIGTERM until the FMUs are between two calls (master.deferred_interrupt);
        # result folders are atomic: nothing half-written stays
        from .master import Terminated

        if isinstance(exc, Terminated):
            err(f"pztsim {args.command}: terminated ({signal.Signals(exc.signum).name})")
            return 128 + exc.signum
        err(f"pztsim {args.command}: interrupted")
        return 130
    except UserError as exc:
        err(f"pztsim {args.command}: error: {_printable(str(exc))}")
        return exc.exit_code
    except (BuildError, FmuError, MachineError, ExitRefused) as exc:
        called = (f" (an FMU called os._exit({_EXITS_REFUSED[0]!r}), which would have ended pztsim with no "
                  "result; refused)") if _EXITS_REFUSED and "os._exit" not in str(exc) else ""
        err(f"pztsim {args.command}: failed: {_printable(str(exc))}{called}")
        return 1
    except MemoryError:
        err(f"pztsim {args.command}: failed: out of memory (a limit such as ulimit -v, or the machine's)")
        return 1
    except OSError as exc:  # paths the user gave are checked before (UserError); what is left is named here
        text = _printable(_os_error(exc))
        if exc.filename is None and exc.errno == errno.ENOSPC:  # a full disk names no file: say where it wrote
            import tempfile

            out = getattr(args, "out", None)
            text += (f" (writing to {'--out ' + _printable(str(out)) + ' or ' if out else ''}"
                     f"the temporary folder {_printable(tempfile.gettempdir())})")
        if exc.errno in _PATH_ERRNOS:  # a path the user gave that cannot be used: their mistake
            err(f"pztsim {args.command}: error: {text}")
            return 2
        err(f"pztsim {args.command}: failed: {text}")
        return 1
    finally:
        os._exit = real_exit
        for sig, before in previous.items():
            signal.signal(sig, before)


# OSErrors of a path given (too long, missing, not a folder, a loop of links, no permission, read-only)
_PATH_ERRNOS = {errno.ENAMETOOLONG, errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.ELOOP, errno.EACCES,
                errno.EPERM, errno.EROFS}


def _os_error(exc: OSError) -> str:
    """'path: reason' of an OSError (a long path is shortened by ``_printable``, as every word of an error line)."""
    if exc.filename is None:
        return str(exc)
    names = str(exc.filename) + (f" -> {exc.filename2}" if exc.filename2 is not None else "")
    return f"{names}: {exc.strerror or type(exc).__name__}"


def _usable_streams():
    """stdout and stderr that take any text: a closed one (``2>&-``: None, and tqdm's AttributeError failed the
    run with no word) writes to os.devnull; one whose encoding cannot hold a character (PYTHONIOENCODING=ascii
    and the tables' µ: a UnicodeEncodeError after the results were written) writes it escaped."""
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None:
            setattr(sys, name, open(os.devnull, "w", encoding="utf-8"))
        elif hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # a stream that cannot be reconfigured: left as it is
                pass


def entry():
    """The console script.  After an fmi2Fatal, leave without interpreter shutdown (see fmi.FATAL_SEEN)."""
    _usable_streams()
    try:
        code = main()
    except KeyboardInterrupt:  # before a command started (while parsing or importing)
        err("pztsim: interrupted")
        code = 130
    from . import fmi

    if fmi.FATAL_SEEN:
        sys.stdout.flush()
        sys.stderr.flush()
        try:  # what atexit would remove: the folders the FMUs were unpacked into (files only, no FMU call)
            fmi.release_all()
        except Exception:  # noqa: BLE001 - leaving matters more than tidying
            pass
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
