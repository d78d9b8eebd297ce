#!/usr/bin/env python3
"""Records the golden set: runs every case of golden_cases.CASES against an FMU and the CLI
and writes the results, bit-exact, into a directory (default tests/golden/data).

    .venv/bin/python tests/golden/record.py --fmu target/fmu/SpurGearPair.fmu \\
        --cli target/release/gearpair --out tests/golden/data [--force]

Every case is run twice and recorded only if both runs agree bit for bit (a result that
depends on timing or threads cannot be a golden value), the cases that claim a physical
regime (contact losses, back-flank impacts) are checked to be in it, and the three traces of
the FMU state round trip must be identical. Nothing is written unless all cases pass.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import golden_cases as gc  # noqa: E402


def git_info(path: Path) -> dict:
    def git(*args):
        r = subprocess.run(["git", "-C", str(path), *args], capture_output=True, text=True)
        return r.stdout.strip() if r.returncode == 0 else None

    head = git("rev-parse", "HEAD")
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": head, "commit_short": head[:7] if head else None,
            "tracked_files_modified": bool(dirty) if dirty is not None else None}


def _relative(path: str) -> str:
    """`path` relative to the working directory where it lies below it (for the manifest)."""
    try:
        return str(Path(path).absolute().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", required=True, help="SpurGearPair.fmu to record from")
    ap.add_argument("--cli", required=True, help="the gearpair executable to record from")
    ap.add_argument("--out", default=str(gc.DEFAULT_DATA), help="directory for the golden files")
    ap.add_argument("--commit", help="commit the FMU and CLI were built from (default: HEAD of the "
                    "git checkout that holds the FMU)")
    ap.add_argument("--force", action="store_true", help="replace an existing golden set in --out")
    args = ap.parse_args(argv)

    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        if not args.force:
            print(f"record: {out} is not empty; pass --force to replace the golden set in it", file=sys.stderr)
            return 2
        if not (out / "manifest.json").is_file():
            print(f"record: {out} holds no manifest.json; refusing to empty a directory that is not a golden set",
                  file=sys.stderr)
            return 2

    import fmpy
    import numpy

    git = git_info(Path(args.fmu).resolve().parent)
    if args.commit:
        git["commit"] = args.commit
        git["commit_short"] = args.commit[:7]
    fmu = gc.FmuUnderTest(args.fmu)
    results = {}
    problems = []
    t_all = time.perf_counter()
    try:
        for case in gc.CASES:
            t0 = time.perf_counter()
            a = gc.run_case(case, fmu, args.cli)
            b = gc.run_case(case, fmu, args.cli)
            secs = (time.perf_counter() - t0) / 2
            rep = gc.Report()
            rep.compared[case["name"]] = gc.compare_artefacts(rep, gc.IDENTITY, case["name"], a, b)
            if case["kind"] == "fmu_state_round_trip":
                gc.compare_round_trip_traces(rep, gc.IDENTITY, case["name"], a)
            for f in rep.failures:
                problems.append(f"{case['name']}: two runs differ (not deterministic): {f.line()}")
            for p in gc.check_expectations(case, a):
                problems.append(f"{case['name']}: {p}")
            results[case["name"]] = (a, secs)
            print(f"  {case['name']:<32} {secs:6.2f} s  {', '.join(a)}")
    finally:
        fmu_md = fmu.md
        fmu.close()
    if problems:
        print("record: nothing written:\n  " + "\n  ".join(problems), file=sys.stderr)
        return 1

    if out.exists() and args.force:
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)

    cli_version = subprocess.run([args.cli, "--version"], capture_output=True, text=True).stdout.strip()
    manifest = {
        "format_version": gc.FORMAT_VERSION,
        "what": "golden outputs of the SpurGearPair FMU and the gearpair CLI; compare with tests/golden/compare.py",
        **git,
        "recorded_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "record_command": " ".join(shlex.quote(a) for a in [
            _relative(sys.executable), _relative(__file__), *(sys.argv[1:] if argv is None else argv)]),
        "environment": {"python": platform.python_version(), "fmpy": fmpy.__version__,
                        "numpy": numpy.__version__, "platform": platform.platform(),
                        "machine": platform.machine()},
        "fmu": {"file": str(args.fmu), "sha256": sha256(args.fmu), "guid": fmu_md.guid,
                "model_name": fmu_md.modelName, "generation_tool": fmu_md.generationTool,
                "variables": [{"name": v.name, "causality": v.causality, "type": v.type,
                               "value_reference": v.valueReference} for v in fmu_md.modelVariables]},
        "cli": {"file": str(args.cli), "sha256": sha256(args.cli), "version": cli_version},
        "cases": [],
    }
    total = 0
    for case in gc.CASES:
        arts, secs = results[case["name"]]
        d = out / case["name"]
        d.mkdir()
        entry = {"name": case["name"], "case": case, "record_seconds": round(secs, 3), "artefacts": {}}
        for name, art in arts.items():
            data = gc.artefact_bytes(art)
            (d / name).write_bytes(data)
            entry["artefacts"][name] = gc.artefact_entry(art, data)
            total += len(data)
        manifest["cases"].append(entry)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    total += (out / "manifest.json").stat().st_size
    print(f"record: {len(gc.CASES)} cases, {total / 1e6:.2f} MB in {out} "
          f"({time.perf_counter() - t_all:.1f} s, commit {git['commit_short']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
