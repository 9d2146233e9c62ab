"""The Markdown tables that docs/controllers.md and docs/results.md quote, from the results files.

Each table names the files it reads (``results/<set>_<tag>.json``, tags of ``variants.VARIANTS``); a missing
file leaves its row out.  Ratios are geometric means over the cases of a metric against the final run.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

from .cases import fill_cases
from .score import after1, score
from .variants import ADAPT_VARIANTS, SHARED_VARIANTS, VARIANTS

RESULTS = Path(__file__).resolve().parent / "results"
SUMMARY_LAWS = ("fat", "fat-frozen", "pid-fair", "fat-old", "fat-old-frozen", "pid-old", "fat-paper", "pid-paper")
COMMITTED_LAWS = ("fat", "fat-frozen", "pid-fair", "fat-paper", "pid-paper", "fat-old", "fat-old-frozen", "pid-old")
HEAD = ("| {first} | T1a fat <= 0.8 frozen (together, same, opposite) | median fat/frozen | T1b fat <= 0.75 pid | "
        "T1c whole run <= 1.1 frozen (worst) | T2 repeat | T3a nominal (worst) | rest > 0.3 um (fat) |\n"
        "|---|---|---|---|---|---|---|---|")


def load(path: Path, base: dict | None = None):
    """A results document (None if the file is missing); laws it lacks are taken from ``base``."""
    if not path.exists():
        return None
    doc = fill_cases(json.loads(path.read_text()))
    if base is not None:
        for case, r in doc["results"].items():
            for law, v in base["results"].get(case, {}).items():
                r.setdefault(law, v)
    return doc


def _ok(r):
    return bool(r) and "error" not in r


def rest_misses(doc, law) -> int:
    """Runs of ``law`` whose rest error is above 0.3 um (x_true with noise)."""
    return sum(1 for name, c in doc["cases"].items() if _ok(doc["results"][name].get(law))
               and (doc["results"][name][law]["steady_true" if c["noise"] else "steady"]) > 0.3 + 1e-9)


def compare(ref, other, law, metric="max", kinds=None):
    """(geometric mean of other/ref, cases > 5 % better, > 5 % worse, worst ratio, n) of one law; ``metric``
    "after1" is the max from move 2 on; ``kinds`` the case kinds compared (default: all)."""
    ratios = []
    for case, c in ref["cases"].items():
        if kinds and c["kind"] not in kinds:
            continue
        a, b = ref["results"][case].get(law), other["results"].get(case, {}).get(law)
        if _ok(a) and _ok(b):
            ratios.append((after1(b) / after1(a)) if metric == "after1" else b[metric] / a[metric])
    if not ratios:
        return None
    g = math.exp(statistics.mean(math.log(x) for x in ratios))
    return g, sum(x < 0.95 for x in ratios), sum(x > 1.05 for x in ratios), max(ratios), len(ratios)


def targets_row(doc, fat="fat", frozen="fat-frozen", pid="pid-fair") -> str:
    o = score(doc, fat, frozen, pid)
    if not all(k in o for k in ("T1a", "T2", "T3a")):  # a run without the frozen twin, or a partial set
        return " | ".join(["-"] * 7)
    c = o["T1a_cat"]
    return (f"{o['T1a'][0]}/{o['T1a'][1]} ({c['together'][0]}/{c['together'][1]}, {c['same'][0]}/{c['same'][1]}, "
            f"{c['opposite'][0]}/{c['opposite'][1]}) | {o['T1a'][2]:.2f} | {o['T1b'][0]}/{o['T1b'][1]} | "
            f"{o['T1c'][0]}/{o['T1c'][1]} ({o['T1c'][2]:.2f}) | {o['T2'][0]}/{o['T2'][1]} | "
            f"{o['T3a'][0]}/{o['T3a'][1]} (+{o['T3a'][2]:.2f}) | {o['T3b'][fat][1] - o['T3b'][fat][0]}")


def final_targets(final, name) -> list:
    out = [f"\n{name}: the targets\n", HEAD.format(first="laws (fat / frozen / pid)")]
    for trio in (("fat", "fat-frozen", "pid-fair"), ("fat-old", "fat-old-frozen", "pid-fair"),
                 ("fat-old", "fat-old-frozen", "pid-old")):
        if all(any(law in r for r in final["results"].values()) for law in trio):
            out.append(f"| {' / '.join(trio)} | {targets_row(final, *trio)} |")
    return out


def summary_by_law(doc, name, laws=SUMMARY_LAWS) -> list:
    """Geometric mean of the max from move 2 on, per law, over the mismatch and repeat cases."""
    out = [f"\n{name}: geometric mean over the mismatch and repeat cases of the max from move 2 on (um)\n",
           "| law | all | together | same | opposite | x | y |", "|---|---|---|---|---|---|---|"]
    for law in laws:
        groups = {"all": [], "together": [], "same": [], "opposite": [], "x": [], "y": []}
        for case, c in doc["cases"].items():
            v = doc["results"][case].get(law)
            if c["kind"] not in ("mismatch", "repeat") or not _ok(v):
                continue
            for g in ("all", c["category"], c["axis"]):
                groups[g].append(after1(v))
        if not groups["all"]:
            continue
        gm = {g: math.exp(statistics.mean(math.log(x) for x in xs)) if xs else float("nan") for g, xs in groups.items()}
        out.append(f"| {law} | " + " | ".join(f"{gm[g]:.2f}" for g in groups) + " |")
    return out


def shared_table(final, set_name, results) -> list:
    out = [f"\n{set_name}: the shared parts on both laws, one change at a time: whole run's max |e| against "
           f"{set_name}_final.json, geometric mean (cases > 5 % better / worse, worst ratio); rest errors > 0.3 um; "
           "then the max from move 2 on over the mismatch and repeat cases, geometric mean (worst)\n",
           "| variant | fat | fat-frozen | pid-fair | moves 2+: fat / frozen / pid | T1a | T1b | T1c |",
           "|---|---|---|---|---|---|---|---|"]
    rows = [("final (the defaults)", final)] + [(VARIANTS[t][0], load(results / f"{set_name}_{t}.json"))
                                                 for t in SHARED_VARIANTS]
    for label, doc in rows:
        if doc is None:
            continue
        cells = []
        for law in ("fat", "fat-frozen", "pid-fair"):
            r = compare(final, doc, law)
            cells.append(f"{r[0]:.3f} ({r[1]}/{r[2]}, {r[3]:.2f}); rest {rest_misses(doc, law)}" if r else "-")
        later = [compare(final, doc, law, "after1", ("mismatch", "repeat")) for law in ("fat", "fat-frozen", "pid-fair")]
        cells.append(" / ".join(f"{r[0]:.3f} ({r[3]:.2f})" if r else "-" for r in later))
        o = score(doc)
        counts = [f"{o[k][0]}/{o[k][1]}" if k in o else "-" for k in ("T1a", "T1b", "T1c")]
        out.append(f"| {label} | " + " | ".join(cells + counts) + " |")
    return out


def adapt_table(final, set_name, results) -> list:
    out = [f"\n{set_name}: the adaptation, one change at a time (fat; frozen and PID from {set_name}_final.json)\n",
           HEAD.format(first="variant")]
    rows = [("final (the defaults)", final)] + [(VARIANTS[t][0], load(results / f"{set_name}_{t}.json", final))
                                                 for t in ADAPT_VARIANTS]
    for label, doc in rows:
        if doc is not None:
            out.append(f"| {label} | {targets_row(doc)} |")
    return out


def law_table(doc, name, laws=COMMITTED_LAWS) -> list:
    laws = [law for law in laws if any(law in r for r in doc["results"].values())]
    out = [f"\n{name}: every law on every case, whole-run max |e| / rest (um; with noise the rest on x_true; "
           "two axes: the contour error)\n", "| case | " + " | ".join(laws) + " |", "|---|" + "---|" * len(laws)]
    for case, r in doc["results"].items():
        noisy = doc["cases"][case]["noise"] > 0
        cells = ["-" if not _ok(r.get(law)) else f"{r[law]['max']:.2f} / {r[law]['steady_true' if noisy else 'steady']:.2f}"
                 for law in laws]
        out.append(f"| {case} | " + " | ".join(cells) + " |")
    return out


def tables(set_name="heldout2", results=RESULTS) -> str:
    """Every table of the set's final run and its variants, then the committed files'."""
    results = Path(results)
    out = []
    final = load(results / f"{set_name}_final.json")
    if final is not None:
        out += final_targets(final, f"{set_name}_final.json")
        out += summary_by_law(final, f"{set_name}_final.json")
        out += shared_table(final, set_name, results)
        out += adapt_table(final, set_name, results)
    committed = load(results / "committed_final.json")
    if committed is not None:
        out += final_targets(committed, "committed_final.json") if any(
            c["kind"] in ("mismatch", "repeat") for c in committed["cases"].values()) else []
        out += law_table(committed, "committed_final.json")
    return "\n".join(out).lstrip("\n")
