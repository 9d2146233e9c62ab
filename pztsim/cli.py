"""The ``pztsim`` command: a thin layer over the library (``pztsim/__init__.py``).

Each subcommand is registered here explicitly with ``set_defaults(execute=...)``; its function maps the
arguments onto one library call, prints, and returns an exit code.  ``main(argv) -> int`` is testable
in-process.  Only this module prints, shows progress bars and exits.

Exit codes: 0 success; 1 a failure of the software, a simulation, a check (validate) or of writing a
result (a full disk, say); 2 a user mistake (a bad scenario file, a missing FMU, an unknown label, a
path that cannot be used), reported in one line that names what was wrong; 130 interrupted (Ctrl-C:
one line, nothing half-written).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import BuildError, FmuError, UserError


def _err(text):
    print(text, file=sys.stderr)


def _progress_bar(enabled: bool, unit: str = "step"):
    """A ``progress(desc=, total=)`` factory for the library (tqdm on stderr, counting ``unit``s), or None."""
    if not enabled:
        return None
    from tqdm import tqdm

    return lambda desc, total: tqdm(total=total, desc=desc, unit=unit, leave=False, disable=None, mininterval=0.5,
                                    file=sys.stderr)


# --- the subcommands ---------------------------------------------------------------------------------------
def _cmd_build(args) -> int:
    from .build import FMUS, build_all, build_script

    if args.scripts:  # a user's own slave scripts
        if args.fmu:
            raise UserError("--fmu: names project FMUs; give either SCRIPT.py files or --fmu, not both")
        for script in args.scripts:
            if not Path(script).is_file():
                raise UserError(f"{script}: no such slave script")
            print(f"built {build_script(Path(script), Path(args.out))}")
        return 0
    names = args.fmu or list(FMUS)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise UserError(f"--fmu {unknown[0]}: expected one of the project's FMUs {list(FMUS)}")
    for path in build_all(Path(args.out), names, allow_missing_shim=args.allow_missing_shim):
        print(f"built {path}")
    return 0


def _cmd_new_controller(args) -> int:
    from .newcontroller import new_controller

    paths = new_controller(args.name, Path(args.out))
    print(f"wrote {paths['script']} (edit the law in command() and do_step())")
    print(f"wrote {paths['scenario']}")
    print(f"built {paths['fmu']}")
    print(f"run it: pztsim run {paths['scenario']}")
    print(f"after an edit: pztsim build {paths['script']} --out {paths['script'].parent}")
    return 0


def _value(text: str):
    """A --set value as TOML reads it (a number, a list, true/false, a quoted string); else the text."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def scenario_overrides(scn, items) -> dict:
    """``Scenario.with_overrides`` arguments from ``--set`` items: plant.M=0.2, trajectory.speed=0.004,
    path.radius=0.002, run.stop=2, LABEL.PARAM=VALUE (a controller), axes.y.plant.M=0.5 and
    axes.y.LABEL.PARAM=VALUE (two axes).  UserError naming a bad item."""
    over: dict = {}
    labels = [c.label for c in scn.controllers]
    for item in items or []:
        key, eq, text = item.partition("=")
        parts = key.split(".")
        if not eq or len(parts) < 2 or not all(parts):
            raise UserError(f"--set {item!r}: expected KEY=VALUE with KEY plant.<param>, trajectory.<key>, path.<key>, "
                            f"run.<key>, <label>.<param> (labels: {', '.join(labels)}) or axes.<axis>.plant|<label>.<param>")
        value = _value(text)
        if parts[0] == "axes" and len(parts) == 4:
            _, axis, what, param = parts
            table = {"plant": {param: value}} if what == "plant" else {"controllers": {what: {param: value}}}
            entry = over.setdefault("axes", {}).setdefault(axis, {})
            for k, v in table.items():
                if k == "controllers":
                    entry.setdefault(k, {}).setdefault(what, {}).update(v[what])
                else:
                    entry.setdefault(k, {}).update(v)
        elif len(parts) == 2 and parts[0] in ("plant", "trajectory", "path", "run"):
            over.setdefault(parts[0], {})[parts[1]] = value
        elif len(parts) == 2 and parts[0] in labels:
            over.setdefault("controllers", {}).setdefault(parts[0], {})[parts[1]] = value
        else:
            raise UserError(f"--set {item!r}: {parts[0]!r} is not plant, trajectory, path, run, axes or a controller "
                            f"label of {scn.name} ({', '.join(labels)})")
    return over


def _cmd_run(args) -> int:
    from .runner import prepare, run_prepared, writable_dir
    from .scenario import load_scenario

    scenarios = []
    for path in args.scenario:
        scn = load_scenario(Path(path))
        if args.only:
            scn = scn.only(*args.only)
        if args.set:
            scn = scn.with_overrides(**scenario_overrides(scn, args.set))
        scenarios.append(scn)
    preps = prepare(scenarios, Path(args.fmu_dir), log=lambda m: _err(f"pztsim: {m}"))
    writable_dir(Path(args.out), "--out")
    for prep in preps:
        for line in prep.scn.warnings:
            _err(f"pztsim run: warning: {line}")
        result = run_prepared(prep, progress=_progress_bar(not args.no_progress))
        folder = result.write(Path(args.out), plots=not args.no_plots)
        for label, r in result.runs.items():
            for line in r.warnings:
                _err(f"pztsim: {prep.scn.name}/{label}: {line}")
        print(result.table())
        print(f"results: {folder}\n")
        if args.show and not args.no_plots:
            import webbrowser

            for png in sorted(folder.glob("*.png")):
                webbrowser.open(png.resolve().as_uri())
    return 0


def _benchmarks_on_path():
    """Make the benchmarks/ folder of a source checkout importable (it is not installed with pztsim)."""
    from .build import ROOT

    if not ((ROOT / "pyproject.toml").is_file() and (ROOT / "benchmarks" / "plant_step.py").is_file()):
        raise UserError("needs a source checkout of pztsim: the benchmarks/ folder is not installed "
                        f"(looked in {ROOT})")
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))


def _cmd_bench(args) -> int:
    _benchmarks_on_path()
    fmu_dir = Path(args.fmu_dir)
    if args.sweep:
        from benchmarks.sweep_throughput import bench_sweep, format_sweep

        print(format_sweep(bench_sweep(fmu_dir, repeat=args.repeat)))
        return 0
    from benchmarks import closed_loop, fmi_calls, plant_step, two_axes

    print(plant_step.format_plant(plant_step.bench_plant(fmu_dir, args.steps)))
    print()
    print(closed_loop.format_closed_loop(closed_loop.bench_closed_loop(fmu_dir)))
    print()
    print(two_axes.format_two_axes(two_axes.bench_two_axes(fmu_dir)))
    print()
    print(fmi_calls.format_fmi_calls(fmi_calls.bench_fmi_calls(fmu_dir)))
    return 0


def _cmd_compare(args) -> int:
    from .compare import compare, format_comparison

    result = compare(Path(args.before), Path(args.after))
    print(format_comparison(result))
    return 0 if result.identical else 1


def _cmd_identify(args) -> int:
    from .identification import format_summary, identify, load_job

    job = load_job(Path(args.scenario))
    make_bar = _progress_bar(not args.no_progress, "run")
    bar = make_bar(desc=f"identify {job.name}", total=job.plan.n_tasks) if make_bar else None
    try:
        result = identify(job, fmu_dir=Path(args.fmu_dir), out=Path(args.out), plots=not args.no_plots,
                          progress=bar.update if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    print(format_summary(result))
    print(f"results: {result.folder}")
    return 0


def _assignments(items, what: str) -> dict:
    """``--set LABEL.PARAM=VALUE`` style arguments: {LABEL: {PARAM: number}} (UserError naming a bad one)."""
    out: dict = {}
    for item in items or []:
        key, eq, value = item.partition("=")
        head, dot, param = key.rpartition(".")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not (eq and dot and head and param) or number is None:
            raise UserError(f"{what} {item!r}: expected NAME.PARAMETER=NUMBER (e.g. {what} fat.Qf_inv=20)")
        out.setdefault(head, {})[param] = int(number) if number.is_integer() and "." not in value and "e" not in \
            value.lower() else number
    return out


def _cmd_score(args) -> int:
    from .score import score

    params = _assignments(args.set, "--set")
    controllers = {}
    for item in args.controller or []:
        label, eq, path = item.partition("=")
        if not (eq and label and path):
            raise UserError(f"--controller {item!r}: expected LABEL=path/to/Your.fmu")
        if not Path(path).is_file():
            raise UserError(f"--controller {label}: no FMU at {path}")
        controllers[label] = (Path(path), params.pop(label, {}))
    if params:
        raise UserError(f"--set {next(iter(params))}.*: expected the label of a --controller "
                        f"({', '.join(controllers) or 'none given'})")
    card = score(args.suite, controllers=controllers, fmu_dir=Path(args.fmu_dir), workers=args.workers,
                 scheduler=args.scheduler, progress=_progress_bar(not args.no_progress, "case"), out=Path(args.out),
                 plots=not args.no_plots)
    print(card.table())
    print(f"results: {card.folder}")
    if args.update:
        from .report import update_block

        update_block(Path(args.update), card.markdown(), "<!-- score:begin -->", "<!-- score:end -->")
        print(f"updated the scorecard in {args.update}")
    return 0


def _cmd_sweep(args) -> int:
    from .sweep import format_table, markdown_table, sweep

    result = sweep(Path(args.spec), out=Path(args.out), scheduler=args.scheduler, workers=args.workers,
                   plots=not args.no_plots, progress=_progress_bar(not args.no_progress, "sample"),
                   fmu_dir=Path(args.fmu_dir))
    print(markdown_table(result.summary) if args.markdown else format_table(result))
    print(f"results: {result.folder}")
    if args.update:
        from .report import update_block

        update_block(Path(args.update), markdown_table(result.summary), "<!-- sweep:begin -->", "<!-- sweep:end -->")
        print(f"updated the sweep table in {args.update}")
    if result.failed:
        _err(f"pztsim sweep: {result.failed} of {result.summary['samples']} samples failed (status in "
             f"{result.folder / 'samples.csv'})")
        return 1
    return 0


def _cmd_validate(args) -> int:
    from .validate import describe, validate

    results = validate(args.paths or None)
    failed = 0
    for fmu, problems in results.items():
        if problems:
            failed += 1
            print(f"FAIL {fmu}: " + "; ".join(problems))
        else:
            print(f"ok   {fmu} ({describe(fmu)})")
    print(f"{len(results) - failed} of {len(results)} FMUs pass")
    return 1 if failed else 0


def _cmd_tables(args) -> int:
    from .atomic import atomic_file
    from .build import DEFAULT_OUT
    from .report import update_block
    from .validate import TABLES_BEGIN, TABLES_END, find_fmus, fmu_tables

    fmus = find_fmus(args.paths or [DEFAULT_OUT])
    text = fmu_tables(fmus)
    if args.update:
        update_block(Path(args.update), text, TABLES_BEGIN, TABLES_END)
        print(f"updated the variable tables in {args.update} ({len(fmus)} FMUs)")
        if not args.out:
            return 0
    out = Path(args.out) if args.out else None
    if args.check:
        if out is None:
            raise UserError("fmu-tables --check: expected --out FILE.md to compare with")
        current = out.read_text() if out.is_file() else None
        if current != text:
            _err(f"{out} is out of date: run pztsim fmu-tables --out {out}")
            return 1
        print(f"{out} is up to date ({len(fmus)} FMUs)")
        return 0
    if out is None:
        sys.stdout.write(text)
        return 0
    with atomic_file(out) as staged:
        staged.write_text(text)
    print(f"wrote {out} ({len(fmus)} FMUs)")
    return 0


def _cmd_report(args) -> int:
    from .report import table, update_block

    text = table(Path(args.results))
    print(text)
    if args.update:
        update_block(Path(args.update), text)
    return 0


def _cmd_export_ssp(args) -> int:
    from .ssp_export import export_ssp

    print(f"wrote {export_ssp(Path(args.scenario), args.label, Path(args.out), Path(args.fmu_dir))}")
    return 0


def _cmd_run_ssp(args) -> int:
    from .ssp_run import run_ssp, write_observations

    times, cols = run_ssp(Path(args.ssp), args.tool, args.observe, args.steps)
    out = write_observations(Path(args.out), times, cols)
    print(f"wrote {out} ({len(times)} samples, {args.tool})")
    return 0


# --- the parser ----------------------------------------------------------------------------------------------
def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def _add(sub, name, func, help_):
    p = sub.add_parser(name, help=help_, description=help_)
    p.set_defaults(execute=func)
    return p


def make_parser() -> argparse.ArgumentParser:
    from .build import DEFAULT_OUT

    fmus = str(DEFAULT_OUT)
    parser = argparse.ArgumentParser(
        prog="pztsim", description="FMI 2.0 co-simulation of a piezoelectric friction-drive stage: build the FMUs, "
        "run scenario files, identify friction, validate and export the FMUs.")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pztsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = _add(sub, "build", _cmd_build, "Build every FMU of the project (fresh) into DIR, or your own slave "
                                       "scripts.")
    p.add_argument("scripts", nargs="*", metavar="SCRIPT.py", help="your own pythonfmu slave scripts to build "
                                                                    "(default: the project's FMUs)")
    p.add_argument("--out", default="fmus", metavar="DIR", help="output folder, relative to the working folder "
                   "(default: fmus/ there)")
    p.add_argument("--fmu", action="append", help="build only this FMU (repeatable)")
    p.add_argument("--allow-missing-shim", action="store_true",
                   help="build even where the status shim cannot be compiled (no compiler for linux64 or win64): "
                        "such FMUs are marked, and pztsim validate refuses them")

    p = _add(sub, "new-controller", _cmd_new_controller, "Write your own controller: a pythonfmu script with the "
                                                          "interface, a scenario that runs it, and its FMU "
                                                          "(docs/your_controller.md).")
    p.add_argument("name", metavar="NAME", help="the controller's class name (the FMU's name), e.g. MyController")
    p.add_argument("--out", default=".", metavar="DIR", help="where NAME/ is written (default: the working folder)")

    p = _add(sub, "run", _cmd_run, "Run scenario files through the fmpy master; write results, metrics, plots.")
    p.add_argument("scenario", nargs="+", help="scenario TOML file(s)")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="where project FMUs are built")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--only", action="append", metavar="LABEL", help="run only this controller (repeatable)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override one value of the scenario: plant.M=0.2, trajectory.speed=0.004, run.stop=2, "
                        "LABEL.PARAM=VALUE, axes.y.plant.M=0.5 (repeatable; SI units)")
    p.add_argument("--show", action="store_true", help="open the figures when they are written")

    p = _add(sub, "bench", _cmd_bench, "Print cost figures of the plant and of the closed loop (the benchmarks/ "
                                       "of a source checkout).")
    p.add_argument("--steps", type=_positive_int, default=4000, help="communication steps per measurement")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR")
    p.add_argument("--sweep", action="store_true", help="sweep throughput instead: 40 samples on 2 local Dask "
                                                        "workers against the same 40 in one process")
    p.add_argument("--repeat", type=_positive_int, default=1, metavar="N",
                   help="with --sweep: N turns of (sequential, sweep), the median turn's figures")

    p = _add(sub, "compare", _cmd_compare, "Compare two results folders of pztsim run: every */*.csv byte for "
                                           "byte, summary.json's metrics but wall_s; exit 1 if any differs.")
    p.add_argument("before", metavar="BEFORE_DIR", help="a results folder of pztsim run")
    p.add_argument("after", metavar="AFTER_DIR", help="the results folder to compare with it")

    p = _add(sub, "sweep", _cmd_sweep, "Monte Carlo / grid robustness study of a scenario on Dask (docs/sweep.md).")
    p.add_argument("spec", help="sweep spec TOML file")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port (default: a "
                                                          "local cluster)")
    p.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                   help="local worker processes (default: the CPU count)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="where project FMUs are built")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip sweep.png")
    p.add_argument("--markdown", action="store_true", help="print the percentile table as Markdown (README)")
    p.add_argument("--update", metavar="FILE", help="rewrite the block between <!-- sweep:begin --> and "
                                                    "<!-- sweep:end --> of FILE (the README) with the table")

    from .score import DEFAULT_SUITE

    p = _add(sub, "score", _cmd_score, "The scorecard: a suite of cases (the paper's runs, model mismatch, repeated "
                                       "moves, sines, the X-Y contours) for every controller, move 1 apart from "
                                       "moves 2+, with the honest comparisons and their targets.")
    p.add_argument("suite", nargs="?", default=str(DEFAULT_SUITE), help="suite TOML file (default: "
                                                                        "scenarios/suites/default.toml)")
    p.add_argument("--controller", action="append", metavar="LABEL=FMU", help="score your own controller FMU too "
                                                                              "(repeatable)")
    p.add_argument("--set", action="append", metavar="LABEL.PARAM=VALUE", help="a parameter of a --controller")
    p.add_argument("--workers", type=_positive_int, default=None, metavar="N", help="run the cases on N local Dask "
                                                                                      "workers")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="where project FMUs are built")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip scorecard.png")
    p.add_argument("--update", metavar="FILE", help="rewrite the block between <!-- score:begin --> and "
                                                    "<!-- score:end --> of FILE (the README) with the scorecard")

    p = _add(sub, "identify", _cmd_identify, "Identify the LuGre friction (eq 5; Fs from the break-away creep) and "
                                              "the dead zone of the plant in SCENARIO's [plant] (Section III).")
    p.add_argument("scenario", metavar="SCENARIO", help="TOML file with [plant] and an optional [identify]")
    p.add_argument("--out", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="where project FMUs are built")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figure")

    p = _add(sub, "validate", _cmd_validate, "Validate FMUs with fmpy plus this project's checks (units, "
                                              "needsExecutionTool, InitialUnknowns, capability flags).")
    p.add_argument("paths", nargs="*", metavar="PATH", help="folders or .fmu files (default: fmus/)")

    p = _add(sub, "fmu-tables", _cmd_tables, "Write the variable tables of the FMUs (Markdown), generated "
                                              "from their modelDescription.xml.")
    p.add_argument("paths", nargs="*", metavar="PATH", help="folders or .fmu files (default: fmus/)")
    p.add_argument("--out", metavar="FILE.md", help="write here (default: standard output)")
    p.add_argument("--update", metavar="FILE", help="rewrite the block between <!-- fmu-tables:begin --> and "
                                                    "<!-- fmu-tables:end --> of FILE (the README)")
    p.add_argument("--check", action="store_true", help="compare with --out instead of writing; exit 1 if it "
                                                        "differs")

    p = _add(sub, "report", _cmd_report, "Print the paper's results beside this project's (Markdown table).")
    p.add_argument("--results", default="results", metavar="DIR", help="results folder (default: results/)")
    p.add_argument("--update", metavar="FILE", help="rewrite the marked results block of FILE (the README)")

    p = _add(sub, "export-ssp", _cmd_export_ssp, "Write one closed loop of a scenario as an SSP 1.0 archive (FMUs, "
                                                  "connections, parameters, OSP fixed-step annotation).")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--label", required=True, help="the [[controller]] label to export")
    p.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    p.add_argument("--fmu-dir", default=fmus, metavar="DIR", help="where project FMUs are built")

    p = _add(sub, "run-ssp", _cmd_run_ssp, "Run an SSP archive in another master (OSP libcosim or fmpy.ssp) and "
                                           "write a CSV of the observed variables.")
    p.add_argument("ssp", help="an .ssp archive (e.g. from export-ssp)")
    p.add_argument("--with", dest="tool", choices=("libcosim", "fmpy"), default="libcosim",
                   help="the master (default: libcosim, via libcosimpy)")
    p.add_argument("--observe", action="append", required=True, metavar="ELEMENT.VAR",
                   help="a variable to record, e.g. plant.x_true (repeatable)")
    p.add_argument("--steps", type=int, default=None, help="communication steps (default: the DefaultExperiment)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV to write")
    return parser


def main(argv=None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.execute(args)
    except KeyboardInterrupt:
        # the master holds Ctrl-C until the FMUs are between two calls (master.deferred_interrupt); result
        # folders are atomic: nothing half-written stays
        _err(f"pztsim {args.command}: interrupted")
        return 130
    except UserError as exc:
        _err(f"pztsim {args.command}: error: {exc}")
        return exc.exit_code
    except (BuildError, FmuError) as exc:
        _err(f"pztsim {args.command}: failed: {exc}")
        return 1
    except OSError as exc:  # not the user's mistake: paths the user gave are checked before (UserError)
        _err(f"pztsim {args.command}: failed: {exc}")
        return 1


def entry():
    """The console script.  After an fmi2Fatal, leave without interpreter shutdown (see fmi.FATAL_SEEN)."""
    try:
        code = main()
    except KeyboardInterrupt:  # before a command started (while parsing or importing)
        _err("pztsim: interrupted")
        code = 130
    from . import fmi

    if fmi.FATAL_SEEN:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
