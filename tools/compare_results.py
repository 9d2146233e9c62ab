"""Compare two results folders of `pztsim run` CSV by CSV, byte for byte.

    python tools/compare_results.py BEFORE_DIR AFTER_DIR

Used to show that a change of structure changed no result: run the committed scenarios before and after
(`pztsim run scenarios/*.toml --out DIR --no-plots`) and compare.  Prints one line per CSV; exit 1 when
any differs or is missing.
"""

import sys
from pathlib import Path


def main(before: str, after: str) -> int:
    a, b = Path(before), Path(after)
    csvs = sorted(a.glob("*/*.csv"))
    if not csvs:
        print(f"{a}: no */*.csv", file=sys.stderr)
        return 2
    bad = 0
    for f in csvs:
        g = b / f.relative_to(a)
        same = g.is_file() and f.read_bytes() == g.read_bytes()
        bad += not same
        print(f"{'same' if same else 'DIFF'} {f.relative_to(a)}")
    print(f"{len(csvs) - bad} of {len(csvs)} CSV files identical")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]) if len(sys.argv) == 3 else (print(__doc__), 2)[1])
