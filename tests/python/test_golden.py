"""The golden set (tests/golden): every case re-run against the packaged FMU and the CLI and
compared bit for bit with the recorded outputs (commit 37a8779; see tests/golden/README.md),
after the rename map tests/golden/renames.json. A difference that is meant goes
into renames.json's "intentional" (or the set is re-recorded): see tests/golden/README.md."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
sys.path.insert(0, str(GOLDEN))

import golden_cases as gc  # noqa: E402

DATA = GOLDEN / "data"
CASES = gc.case_names(DATA)


@pytest.fixture(scope="module")
def golden_fmu(fmu_path):
    fmu = gc.FmuUnderTest(fmu_path)
    yield fmu
    fmu.close()


@pytest.fixture(scope="module")
def renames():
    return gc.Renames.load(gc.DEFAULT_RENAMES)


@pytest.fixture(scope="module")
def manifest():
    return gc.load_manifest(DATA)


@pytest.mark.parametrize("case", CASES)
def test_golden_case(case, golden_fmu, gearpair_cli, renames, manifest):
    entry = next(c for c in manifest["cases"] if c["name"] == case)
    report = gc.Report()
    gc.compare_case(report, renames, entry, DATA, golden_fmu, gearpair_cli)
    text = report.render()
    intentional = [f for f in report.findings if f.status == "INTENTIONAL"]
    if intentional:
        print(text)  # shown with -rA / on failure; intentional differences do not fail
    assert report.ok, (
        f"golden case {case} differs from the recording at commit {manifest.get('commit_short')}:\n{text}\n"
        "If the change is intended, mark it in tests/golden/renames.json (\"intentional\") or "
        "re-record the set (tests/golden/README.md)."
    )
    assert report.compared.get(case, 0) > 0, f"golden case {case} compared no values"


def test_golden_set_covers_every_defined_case(manifest):
    """A case added to golden_cases.CASES but never recorded would be silently skipped."""
    recorded = {c["name"] for c in manifest["cases"]}
    defined = {c["name"] for c in gc.CASES}
    assert defined <= recorded, f"cases defined but not recorded (run record.py): {sorted(defined - recorded)}"


def test_golden_manifest_matches_the_stored_files(manifest):
    """The data files are the ones recorded (sizes and SHA-256 in the manifest): a stored value
    edited by hand, or a file lost in a merge, is caught here and not mistaken for a change of
    the code."""
    import hashlib

    bad = []
    for c in manifest["cases"]:
        for name, e in c["artefacts"].items():
            p = DATA / c["name"] / name
            if not p.is_file():
                bad.append(f"{c['name']}/{name}: missing")
            elif hashlib.sha256(p.read_bytes()).hexdigest() != e["sha256"]:
                bad.append(f"{c['name']}/{name}: content differs from the manifest's sha256")
    assert not bad, "golden data files do not match manifest.json:\n  " + "\n  ".join(bad)
