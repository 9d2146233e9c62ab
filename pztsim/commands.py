"""The ``pztsim`` subcommands: each maps its arguments onto one library call, prints, and returns an exit code
(pztsim/cli.py registers them and turns the library's errors into one line and an exit code)."""

from __future__ import annotations

import sys
from pathlib import Path

from .checks import SAFE_NAME, is_safe_name, shown
from .errors import UserError


def err(text):
    print(text, file=sys.stderr)


def _progress_bar(enabled: bool, unit: str = "step"):
    """A ``progress(desc=, total=)`` factory for the library (tqdm on stderr, counting ``unit``s), or None."""
    if not enabled:
        return None
    from tqdm import tqdm

    return lambda desc, total: tqdm(total=total, desc=desc, unit=unit, leave=False, disable=None, mininterval=0.5,
                                    file=sys.stderr)


# --- the subcommands ---------------------------------------------------------------------------------------
def cmd_scenarios(args) -> int:
    from .scenario import bundled_scenarios
    from .checks import load_toml

    found = bundled_scenarios()
    width = max(map(len, found), default=0)
    for name, path in found.items():
        description = load_toml(path, "scenario").get("description", "")
        print(f"{name:<{width}}  {' '.join(str(description).split())[:100]}")
    print(f"{len(found)} bundled scenarios (in {next(iter(found.values())).parent}): `pztsim run NAME` runs one")
    return 0


def _value(text: str, key: str):
    """A --set value as TOML reads it (a number, a list, true/false, a quoted string); else the text.  The
    bounds of the input files apply (pztsim/checks.py): UserError naming ``--set key`` and the bound."""
    import tomllib

    from .checks import MAX_DEPTH, bracket_depth, check_document

    name = key if len(key) <= 200 else shown(key)
    if bracket_depth(text)[0] > MAX_DEPTH:
        raise UserError(f"--set: {name}: expected a value nested at most {MAX_DEPTH} deep, got deeper")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    except ValueError:  # Python's limit on int(str): an integer of more than 4300 digits
        raise UserError(f"--set: {name}: expected an integer of TOML's 64 bits (-2^63 .. 2^63 - 1), got one of "
                        f"{len(text.strip())} characters") from None
    check_document({name: value}, "--set")
    return value


def scenario_overrides(scn, items) -> dict:
    """``Scenario.with_overrides`` arguments from ``--set`` items: plant.M=0.2, trajectory.speed=0.004,
    path.radius=0.002, run.stop=2, LABEL.PARAM=VALUE (a controller), axes.y.plant.M=0.5 and
    axes.y.LABEL.PARAM=VALUE or axes.y.controllers.LABEL.PARAM=VALUE (two axes).  UserError naming a bad item."""
    over: dict = {}
    labels = [c.label for c in scn.controllers]
    for item in items or []:
        key, eq, text = item.partition("=")
        parts = key.split(".")
        if not eq or len(parts) < 2 or not all(parts):
            raise UserError(f"--set {shown(item)}: expected KEY=VALUE with KEY plant.<param>, trajectory.<key>, path.<key>, "
                            f"run.<key>, <label>.<param> (labels: {', '.join(labels)}) or axes.<axis>.plant|<label>.<param>")
        value = _value(text, key)
        if parts[0] == "axes" and len(parts) == 5 and parts[2] == "controllers":  # as a sweep key names it
            parts = [*parts[:2], *parts[3:]]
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
            raise UserError(f"--set {shown(item)}: {shown(parts[0])} is not plant, trajectory, path, run, axes or a controller "
                            f"label of {scn.name} ({', '.join(labels)})")
    return over


def cmd_run(args) -> int:
    from contextlib import ExitStack

    from .figure_pool import FigurePool
    from .runner import prepare, run_prepared, writable_dir
    from .scenario import load_scenario

    scenarios = []
    for path in args.scenario:
        scn = load_scenario(path)
        if args.only:
            scn = scn.only(*args.only)
        if args.set:
            scn = scn.with_overrides(**scenario_overrides(scn, args.set))
        scenarios.append(scn)
    plots = not args.no_plots
    with ExitStack() as stack:  # --figure-workers N: the figures drawn by N processes while the runs go on
        pool = stack.enter_context(FigurePool(args.figure_workers)) if plots and args.figure_workers else None
        preps = prepare(scenarios, Path(args.fmu_dir), log=lambda m: err(f"pztsim: {m}"))
        for prep in preps:  # every FMU loads here, or nothing is written (not even --out)
            prep.check_loads()
        out = Path(args.out).absolute()  # now: a user's FMU may change the working folder during the runs
        writable_dir(out, "--out")
        for prep in preps:
            for line in prep.scn.warnings:
                err(f"pztsim run: warning: {line}")
            result = run_prepared(prep, progress=_progress_bar(not args.no_progress),
                                  on_run=pool.add_run if pool else None)
            folder = result.write(out, plots=plots, figures=pool.figures_of(prep.scn) if pool else None)
            for label, r in result.runs.items():
                for line in r.warnings:
                    err(f"pztsim: {prep.scn.name}/{label}: {line}")
            print(result.table())
            print(f"results: {folder}\n")
            if args.show and plots:
                import webbrowser

                for png in sorted(folder.glob("*.png")):
                    webbrowser.open(png.resolve().as_uri())
    return 0


def _benchmarks_on_path():
    """Make the benchmarks/ folder of a source checkout importable (it is not installed with pztsim)."""
    from .fmu.build import ROOT

    if not ((ROOT / "pyproject.toml").is_file() and (ROOT / "benchmarks" / "plant_step.py").is_file()):
        raise UserError("needs a source checkout of pztsim: the benchmarks/ folder is not installed "
                        f"(looked in {ROOT})")
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))


def cmd_bench(args) -> int:
    chosen = [f"--{name}" for name in ("sweep", "studies", "figures") if getattr(args, name)]
    if len(chosen) > 1:  # only the first ran, without a word
        raise UserError(f"{' and '.join(chosen)}: expected one of them (each is a benchmark of its own)")
    _benchmarks_on_path()
    fmu_dir = Path(args.fmu_dir)
    if args.sweep:
        from benchmarks.sweep_throughput import bench_sweep, format_sweep

        print(format_sweep(bench_sweep(fmu_dir, repeat=args.repeat)))
        return 0
    if args.studies:
        from benchmarks.studies import bench_studies, format_studies

        print(format_studies(bench_studies(fmu_dir, repeats=args.repeat)))
        return 0
    if args.figures:
        from benchmarks.figures import bench_figures, format_figures

        print(format_figures(bench_figures(fmu_dir, repeats=args.repeat)))
        return 0
    from benchmarks import closed_loop, fmi_calls, plant_step, two_axes

    loop = closed_loop.bench_closed_loop(fmu_dir)  # measures the floor too: every figure is a ratio to it
    floor = loop["floor_us"]
    print(closed_loop.format_closed_loop(loop))
    print()
    print(plant_step.format_plant(plant_step.bench_plant(fmu_dir, args.steps), floor))
    print()
    print(two_axes.format_two_axes(two_axes.bench_two_axes(fmu_dir), floor))
    print()
    print(fmi_calls.format_fmi_calls(fmi_calls.bench_fmi_calls(fmu_dir), floor))
    return 0


def cmd_compare(args) -> int:
    from .compare import compare, format_comparison

    result = compare(Path(args.before), Path(args.after))
    print(format_comparison(result))
    return 0 if result.identical else 1


def cmd_identify(args) -> int:
    from .identification import format_summary, identify, load_job

    from .runner import writable_dir

    job = load_job(Path(args.scenario))
    writable_dir(Path(args.out), "--out")  # before the experiments, not after them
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
            raise UserError(f"{what} {shown(item)}: expected NAME.PARAMETER=NUMBER (e.g. {what} fat.Qf_inv=20)")
        out.setdefault(head, {})[param] = int(number) if number.is_integer() and "." not in value and "e" not in \
            value.lower() else number
    return out


def cmd_score(args) -> int:
    from .report import marked_block
    from .score import score

    if args.update:  # its markers checked before the cases run, not after
        marked_block(Path(args.update), "<!-- score:begin -->", "<!-- score:end -->")
    if args.scheduler and args.workers:  # --workers was ignored without a word
        raise UserError("--workers: starts local workers; with --scheduler the scheduler's workers run the cases "
                        "(give one of the two)")
    params = _assignments(args.set, "--set")
    controllers = {}
    for item in args.controller or []:
        label, eq, path = item.partition("=")
        if not (eq and label and path):
            raise UserError(f"--controller {shown(item)}: expected LABEL=path/to/Your.fmu")
        if not Path(path).is_file():
            raise UserError(f"--controller {label}: no FMU at {path}")
        if label in controllers:  # the second replaced the first without a word
            raise UserError(f"--controller {shown(label)}: given twice; expected one FMU per label")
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

        update_block(Path(args.update), card.markdown(compact=True), "<!-- score:begin -->", "<!-- score:end -->")
        print(f"updated the scorecard in {args.update}")
    return 0


def cmd_tune(args) -> int:
    from .tune import parse_bound, tune

    params = _assignments(args.set, "--set")
    controller = None
    if args.controller:
        label, eq, path = args.controller.partition("=")
        if not (eq and label and path):
            raise UserError(f"--controller {args.controller!r}: expected LABEL=path/to/Your.fmu")
        if not Path(path).is_file():
            raise UserError(f"--controller {label}: no FMU at {path}")
        if label != args.label:
            raise UserError(f"--controller {label}: expected the --label ({args.label})")
        controller = (Path(path), params.pop(label, {}))
    if params:
        raise UserError(f"--set {next(iter(params))}.*: expected the label of --controller")
    if args.as_label is not None and not is_safe_name(args.as_label):  # before the search, not after it
        raise UserError(f"--as {shown(args.as_label)}: expected a label of {SAFE_NAME}")
    if args.out:  # before the search, not after it
        from .runner import writable_file

        writable_file(Path(args.out), "--out")
    res = tune(args.cases, args.label, [parse_bound(p) for p in args.param], controller=controller, seed=args.seed,
               maxiter=args.maxiter, popsize=args.popsize, fmu_dir=Path(args.fmu_dir),
               progress=_progress_bar(not args.no_progress, "set"))
    for name, c in res.cases.items():
        line = c.get("error") or f"max |e| {c['max_abs_error_m'] * 1e6:.3f} µm, rest {c['rest_m'] * 1e6:.3f} µm"
        print(f"{name}: {line} (cost {c['cost_um']:.3f} µm)")
    command = " ".join(["pztsim tune", *args.cases, "--label", args.label,
                        *(["--controller", args.controller] if args.controller else []),
                        *(f"--set {a}" for a in args.set or []), *(["--as", args.as_label] if args.as_label else []),
                        *(f"--param {p}" for p in args.param), "--seed", str(args.seed), "--maxiter",
                        str(args.maxiter), "--popsize", str(args.popsize)])
    if not res.improved:
        print(f"no set better than the row's own ({res.start_cost_um:.3f} µm): the row's values are kept")
    row = res.row(args.as_label, command)
    print(row, end="")
    if args.out:
        res.write(Path(args.out), args.as_label, command)
        print(f"wrote {args.out}")
    return 0


def cmd_sweep(args) -> int:
    from .report import marked_block
    from .sweep import format_table, markdown_table, sweep

    if args.update:  # its markers checked before the samples run, not after
        marked_block(Path(args.update), "<!-- sweep:begin -->", "<!-- sweep:end -->")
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
        err(f"pztsim sweep: {result.failed} of {result.summary['samples']} samples failed (status in "
             f"{result.folder / 'samples.csv'})")
        return 1
    return 0


def cmd_report(args) -> int:
    from .report import marked_block, table, update_block

    if args.update:
        marked_block(Path(args.update))
    text = table(Path(args.results), paper=args.paper)
    print(text)
    if args.update:
        update_block(Path(args.update), text)
    return 0
