#!/usr/bin/env python3
"""Re-runs the golden set's cases (as tests/golden/data/manifest.json describes them) against
an FMU and a CLI and compares every value bit for bit with the stored one, after applying the
rename map tests/golden/renames.json.

    .venv/bin/python tests/golden/compare.py --fmu target/fmu/SpurGearPair.fmu \\
        --cli target/release/gearpair [--data DIR] [--renames FILE] [--case NAME ...] [--verbose]

Prints one line per case and one per difference (case / file / variable, the first differing
row with its time, both values with their hex form, the largest absolute difference) and
exits 1 on any difference not marked intentional in renames.json, 0 otherwise (2: usage).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import golden_cases as gc  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", required=True, help="SpurGearPair.fmu to check")
    ap.add_argument("--cli", required=True, help="the gearpair executable to check")
    ap.add_argument("--data", default=str(gc.DEFAULT_DATA), help="golden set directory (default: %(default)s)")
    ap.add_argument("--renames", default=str(gc.DEFAULT_RENAMES),
                    help="rename map and intentional changes (default: %(default)s)")
    ap.add_argument("--case", action="append", help="compare only this case (repeatable)")
    ap.add_argument("--verbose", action="store_true", help="also print notes (new variables, removed ones)")
    args = ap.parse_args(argv)

    for what, p in (("FMU", args.fmu), ("CLI", args.cli)):
        if not Path(p).is_file():
            print(f"compare: the {what} {p} does not exist", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    manifest = gc.load_manifest(args.data)
    print(f"golden set recorded at commit {manifest.get('commit_short')} ({manifest.get('recorded_at')}); "
          f"checking {args.fmu} and {args.cli}")
    try:
        report = gc.compare_all(args.fmu, args.cli, args.data, args.renames, only=args.case)
    except ValueError as e:
        print(f"compare: {e}", file=sys.stderr)
        return 2
    print(report.render(verbose=args.verbose))
    print(f"compare took {time.perf_counter() - t0:.1f} s")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
