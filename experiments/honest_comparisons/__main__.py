"""Honest comparisons (issue #22): held-out cases, the laws compared, the targets and the tables.

python -m experiments.honest_comparisons COMMAND ...; the package docstring lists the commands and where the
docs quote them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import adapt_loop, cases as C, diag, score as S, tables as T, variants as V


def _list(a):
    cs = C.SETS[a.set]()
    for c in cs:
        print(f"{c.name:60s} {c.kind:10s} {c.category:9s}")
    print(f"{len(cs)} cases")
    return 0


def _run_into(set_name, laws, fat_over, pid_over, out, jobs, only=(), with_cases=True):
    cases = [c for c in C.SETS[set_name]() if not only or any(s in c.name for s in only)]
    results = C.run_set(cases, laws, fat_over, pid_over, jobs)
    doc = C.results_document(set_name, cases, laws, fat_over, pid_over, results, with_cases)
    C.write_results(out, doc)
    bad = [(n, law) for n, r in results.items() for law, v in r.items() if "error" in v]
    print(f"{len(cases)} cases x {len(laws)} laws -> {out}" + (f"; {len(bad)} failed: {bad[:3]}" if bad else ""))
    return doc, bad


def _run(a):
    laws = a.law or list(C.DEFAULT_LAWS)
    _, bad = _run_into(a.set, laws, C.parse_overrides(a.fat), C.parse_overrides(a.pid), a.out, a.jobs, a.only)
    return 1 if bad else 0


def _variants(a):
    failed = 0
    tags = a.tag or list(V.VARIANTS)
    for tag in tags:
        _, laws, fat_over, pid_over = V.VARIANTS[tag]
        if a.set == "committed" and tag != "final":
            continue
        # the final run carries the cases as drawn; the variants only their names (the same cases)
        _, bad = _run_into(a.set, list(laws), dict(fat_over), dict(pid_over), a.results / f"{a.set}_{tag}.json", a.jobs,
                           with_cases=tag == "final")
        failed += len(bad)
    return 1 if failed else 0


def _score(a):
    doc = C.fill_cases(json.loads(a.results.read_text()))
    if a.base:
        base = json.loads(a.base.read_text())
        for name, r in doc["results"].items():
            for law, v in base["results"].get(name, {}).items():
                r.setdefault(law, v)
    out = S.score(doc, a.fat, a.frozen, a.pid)
    print(S.brief(a.results.name, out, a.fat) if a.brief else S.show(out))
    return 0


def _tables(a):
    print(T.tables(a.set, a.results))
    return 0


def _loop(a):
    if a.fvd:
        print(adapt_loop.fvd_table())
    elif a.noise:
        print(adapt_loop.noise_table())
    else:
        print(adapt_loop.rate_table(150.0))
        print(adapt_loop.rate_table(20.0))
    return 0


def _diag(a):
    print(diag.diagnose(a.set, a.case, a.law, a.overrides))
    return 0


def parser():
    ap = argparse.ArgumentParser(prog="python -m experiments.honest_comparisons",
                                 description="Honest comparisons (issue #22): held-out cases, the laws compared, "
                                             "the targets and the tables (docs/controllers.md, docs/results.md)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("list", help="the cases of a set")
    p.add_argument("--set", default="heldout2", choices=sorted(C.SETS))
    p.set_defaults(execute=_list)
    p = sub.add_parser("run", help="run some laws on a set into a results file")
    p.add_argument("--set", default="heldout2", choices=sorted(C.SETS))
    p.add_argument("--law", action="append", default=[], choices=sorted(C.LAWS))
    p.add_argument("--fat", action="append", default=[], help="NAME=VALUE on every FAT law of this run")
    p.add_argument("--pid", action="append", default=[], help="NAME=VALUE on every PID law of this run")
    p.add_argument("--only", action="append", default=[], help="cases whose name contains this")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    p.set_defaults(execute=_run)
    p = sub.add_parser("variants", help="the runs the docs quote (variants.VARIANTS) into results/<set>_<tag>.json")
    p.add_argument("--set", default="heldout2", choices=sorted(C.SETS))
    p.add_argument("--tag", action="append", default=[], choices=sorted(V.VARIANTS))
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--results", type=Path, default=T.RESULTS)
    p.set_defaults(execute=_variants)
    p = sub.add_parser("score", help="the targets of a results file")
    p.add_argument("results", type=Path)
    p.add_argument("--fat", default="fat")
    p.add_argument("--frozen", default="fat-frozen")
    p.add_argument("--pid", default="pid-fair")
    p.add_argument("--base", type=Path, help="take the laws the results file lacks from this file (same cases)")
    p.add_argument("--brief", action="store_true", help="one line: the target counts")
    p.set_defaults(execute=_score)
    p = sub.add_parser("tables", help="every table the docs quote, from the results files")
    p.add_argument("--set", default="heldout2", choices=sorted(C.SETS))
    p.add_argument("--results", type=Path, default=T.RESULTS)
    p.set_defaults(execute=_tables)
    p = sub.add_parser("loop", help="the sampled loop with the adaptation, linearised")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fvd", action="store_true", help="the damping term's estimate f_vd, both laws")
    g.add_argument("--noise", action="store_true", help="the velocity noise of the alpha-beta filter")
    p.set_defaults(execute=_loop)
    p = sub.add_parser("diag", help="one case, one law: the moves' peaks and the rest")
    p.add_argument("set", choices=sorted(C.SETS))
    p.add_argument("case", help="the start of the case's name")
    p.add_argument("law", choices=sorted(C.LAWS))
    p.add_argument("overrides", nargs="*", help="NAME=VALUE")
    p.set_defaults(execute=_diag)
    return ap


def main(argv=None) -> int:
    a = parser().parse_args(argv)
    return a.execute(a)


if __name__ == "__main__":
    sys.exit(main())
