"""The ``pztsim`` subcommands on the FMUs themselves: build, new-controller, validate, fmu-tables, export-ssp,
export-cross-check, run-ssp.  Each maps its arguments onto one library call, prints, and returns an exit code
(pztsim/cli.py registers them; the simulation commands are in commands.py)."""

from __future__ import annotations

import sys
from pathlib import Path

from .commands import err
from .errors import UserError


def cmd_build(args) -> int:
    from .fmu.build import DEFAULT_OUT, build_all, build_script
    from .registry import FMUS

    from .runner import writable_dir

    writable_dir(Path(args.out or (DEFAULT_OUT if not args.scripts else ".")), "--out")
    if args.scripts:  # a user's own slave scripts
        if args.fmu:
            raise UserError("--fmu: names project FMUs; give either SCRIPT.py files or --fmu, not both")
        for script in args.scripts:
            if not Path(script).is_file():
                raise UserError(f"{script}: no such slave script")
            print(f"built {build_script(Path(script), Path(args.out or '.'))}")
        return 0
    names = args.fmu or list(FMUS)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise UserError(f"--fmu {unknown[0]}: expected one of the project's FMUs {list(FMUS)}")
    for path in build_all(Path(args.out or DEFAULT_OUT), names, allow_missing_shim=args.allow_missing_shim):
        print(f"built {path}")
    return 0


def cmd_new_controller(args) -> int:
    from .fmu.newcontroller import new_controller

    paths = new_controller(args.name, Path(args.out))
    print(f"wrote {paths['script']} (edit the law in command() and do_step())")
    print(f"wrote {paths['scenario']}")
    print(f"built {paths['fmu']}")
    print(f"run it: pztsim run {paths['scenario']}")
    print(f"after an edit: pztsim build {paths['script']} --out {paths['script'].parent}")
    return 0


def cmd_validate(args) -> int:
    from .fmu.validate import describe, validate

    results = validate(args.paths or [args.fmu_dir])
    failed = 0
    for fmu, problems in results.items():
        if problems:
            failed += 1
            print(f"FAIL {fmu}: " + "; ".join(problems))
        else:
            print(f"ok   {fmu} ({describe(fmu)})")
    print(f"{len(results) - failed} of {len(results)} FMUs pass")
    return 1 if failed else 0


def cmd_tables(args) -> int:
    from .atomic import atomic_file
    from .report import marked_block, update_block
    from .fmu.validate import TABLES_BEGIN, TABLES_END, find_fmus, fmu_tables

    if not args.paths:  # the project's FMUs in --fmu-dir: built there first if missing or stale, as `run` does
        from .registry import FMUS
        from .runner import build_stale

        build_stale(list(FMUS), Path(args.fmu_dir), log=lambda line: print(line, file=sys.stderr))
    fmus = find_fmus(args.paths or [args.fmu_dir])
    text = fmu_tables(fmus)
    out = Path(args.out) if args.out else None
    if args.check:  # compares, writes nothing: the --update FILE's block and/or the --out FILE
        if out is None and not args.update:
            raise UserError("fmu-tables --check: expected --out FILE.md or --update FILE to compare with")
        stale = []
        if args.update and marked_block(Path(args.update), TABLES_BEGIN, TABLES_END) != text.strip("\n"):
            stale.append(f"{args.update}'s block is out of date: run pztsim fmu-tables --update {args.update}")
        if out is not None and (out.read_text() if out.is_file() else None) != text:
            stale.append(f"{out} is out of date: run pztsim fmu-tables --out {out}")
        for line in stale:
            err(line)
        if stale:
            return 1
        print(f"{' and '.join(str(p) for p in (args.update, out) if p)} up to date ({len(fmus)} FMUs)")
        return 0
    if out is not None:
        from .runner import writable_file

        writable_file(out, "--out")
    if args.update:
        update_block(Path(args.update), text, TABLES_BEGIN, TABLES_END)
        print(f"updated the variable tables in {args.update} ({len(fmus)} FMUs)")
        if out is None:
            return 0
    if out is None:
        sys.stdout.write(text)
        return 0
    with atomic_file(out) as staged:
        staged.write_text(text)
    print(f"wrote {out} ({len(fmus)} FMUs)")
    return 0


def cmd_export_ssp(args) -> int:
    from .ssp.export import export_ssp

    from .runner import writable_file

    writable_file(Path(args.out), "--out")
    print(f"wrote {export_ssp(Path(args.scenario), args.label, Path(args.out), Path(args.fmu_dir))}")
    return 0


def cmd_export_cross_check(args) -> int:
    from .crosscheck import export_cross_check

    folders = export_cross_check(Path(args.dir), Path(args.fmu_dir))
    for folder in folders:
        print(f"wrote {folder}")
    print(f"{len(folders)} model folders; check them with: python -m fmpy.cross_check --fmus_dir {args.dir} "
          "--simulate --result_dir RESULTS")
    return 0


def cmd_run_ssp(args) -> int:
    from .ssp.run import run_ssp, write_observations

    from .runner import writable_file

    out = Path(args.out)
    if args.out.endswith(("/", "\\")):
        raise UserError(f"--out {args.out}: expected a file name for the CSV, got a folder's")
    if out.exists() and out.resolve() == Path(args.ssp).resolve():
        raise UserError(f"--out {args.out}: is the archive given to run; expected another file for the CSV")
    writable_file(out, "--out")  # before the run, not after it
    times, cols = run_ssp(Path(args.ssp), args.tool, args.observe, args.steps)
    out = write_observations(Path(args.out), times, cols)
    print(f"wrote {out} ({len(times)} samples, {args.tool})")
    return 0
