"""tools/dask_sweep.py: the distributed sweep gives what `gearpair bifurcation` gives, reports a
failing grid point without losing the others, and runs on an existing scheduler."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TOOL = REPO / "tools" / "dask_sweep.py"
FMU = Path(os.environ.get("SPURGEAR_FMU", REPO / "target" / "fmu" / "SpurGearPair.fmu"))
CLI = Path(os.environ.get("GEARPAIR_CLI", REPO / "target" / "release" / "gearpair"))

# 10 speeds over a range with contact loss and back-flank impacts at its upper end, both
# backlash models; short transient and record keep the test small (20 tasks, ~10 s on 2 cores).
SWEEP = ["--rpm-min", "1500", "--rpm-max", "6000", "--speeds", "10", "--backlash", "both",
         "--transient", "100", "--record", "30"]


@pytest.fixture(scope="module")
def fmu() -> Path:
    if not FMU.is_file():
        pytest.fail(f"{FMU} does not exist: build it with `cargo run --release -p fmu-build`", pytrace=False)
    return FMU


def sweep(args: list[str], fmu: Path, out: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(TOOL), "--fmu", str(fmu), "--quiet", "--out", str(out), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def long_rows(path: Path) -> dict[tuple, list[float]]:
    rows: dict[tuple, list[float]] = {}
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        assert header[:5] == ["backlash_model", "direction", "speed_rpm", "sample", "value"]
        for row in r:
            key = (row[0], row[1], float(row[2]), row[3], *row[5:])
            rows.setdefault(key, []).append(float(row[4]))
    return rows


def summary_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def native(tmp_path_factory) -> Path:
    if not CLI.is_file():
        pytest.fail(f"{CLI} does not exist: build it with `cargo build --release --bin gearpair`", pytrace=False)
    out = tmp_path_factory.mktemp("native") / "native.csv"
    p = subprocess.run([str(CLI), "bifurcation", *SWEEP, "--out", str(out), "--no-plot"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def distributed_2(fmu, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("dask") / "sweep.csv"
    p = sweep([*SWEEP, "--workers", "2"], fmu, out)
    assert p.returncode == 0, p.stderr
    return out, p


def test_two_worker_sweep_equals_native_bifurcation(native, distributed_2):
    out, p = distributed_2
    assert "on 2 workers" in p.stderr
    a, b = long_rows(native), long_rows(out)
    assert sorted(a) == sorted(b)  # same models, speeds and samples
    poincare = 0
    for key, values in a.items():
        other = b[key]
        # Same number of points, each within 1e-6 relative (the sample instants are the native
        # ones, t_rec + (k + j/m) T, and the FMU is the native library).
        assert len(other) == len(values), key
        for x, y in zip(values, other):
            assert abs(y - x) <= 1e-6 * abs(x), f"{key}: {y} vs native {x}"
        poincare += len(values) if key[3] == "poincare" else 0
    assert poincare == 2 * 10 * 30
    # The per-speed summary agrees too (periods, distinct points, contact losses, ...).
    na, da = summary_rows(native.with_name("native_summary.csv")), summary_rows(out.with_name("sweep_summary.csv"))
    cols = ["backlash_model", "speed_rpm", "poincare_points", "distinct_poincare", "period", "maxima",
            "distinct_maxima", "contact_losses_per_period", "back_flank_impacts", "samples_per_period"]
    assert [[r[c] for c in cols] for r in na] == [[r[c] for c in cols] for r in da]
    # The range is not trivial: some speeds lose contact.
    assert any(float(r["contact_losses_per_period"]) > 0 for r in da)


def test_one_worker_gives_the_same_file(fmu, distributed_2, tmp_path):
    out2, _ = distributed_2
    out1 = tmp_path / "one.csv"
    p = sweep([*SWEEP, "--workers", "1"], fmu, out1)
    assert p.returncode == 0, p.stderr
    assert out1.read_bytes() == out2.read_bytes()


def test_failing_point_is_reported_and_the_rest_completes(fmu, tmp_path):
    out = tmp_path / "bad.csv"
    args = ["--rpm-min", "2000", "--rpm-max", "4000", "--speeds", "3", "--backlash", "fixed",
            "--param", "backlash_nominal=1e-4,-1e-6", "--transient", "20", "--record", "5",
            "--poincare-only", "--workers", "2"]
    p = sweep(args, fmu, out)
    assert p.returncode == 1, p.stderr
    assert "3 points missing" in p.stderr
    # Every missing point is named with its grid values and the FMU's reason.
    for rpm in ("2000.0", "3000.0", "4000.0"):
        assert f"fixed, {rpm} rpm, backlash_nominal = -1e-06" in p.stderr
    assert "backlash_nominal" in p.stderr.split("points missing")[1]
    rows = long_rows(out)
    assert {k[4] for k in rows} == {"1e-4"}  # only the valid points have rows
    assert sum(len(v) for k, v in rows.items() if k[3] == "poincare") == 3 * 5
    summary = summary_rows(out.with_name("bad_summary.csv"))
    assert len(summary) == 6
    failed = [r for r in summary if r["period"] == "failed"]
    assert [r["backlash_nominal"] for r in failed] == ["-1e-6"] * 3
    assert all("backlash_nominal" in r["error"] for r in failed)
    assert all(r["error"] == "" for r in summary if r["period"] != "failed")
    missing = json.loads(out.with_name("bad_summary.json").read_text())["missing"]
    assert [(m["speed_rpm"], m["backlash_nominal"]) for m in missing] == [(2000.0, -1e-6), (3000.0, -1e-6), (4000.0, -1e-6)]


def test_runs_on_an_existing_scheduler(fmu, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = tmp_path / "remote.csv"
        args = ["--rpm-min", "3000", "--rpm-max", "3000", "--speeds", "1", "--backlash", "fixed",
                "--transient", "20", "--record", "4", "--poincare-only", "--scheduler", cluster.scheduler_address]
        p = sweep(args, fmu, out)
        assert p.returncode == 0, p.stderr
        assert "on 1 workers" in p.stderr
    rows = long_rows(out)
    assert len(rows[("fixed", "independent", 3000.0, "poincare")]) == 4


def test_bad_options_are_named(fmu, tmp_path):
    for args, word in ((["--param", "no_such_thing=1"], "no_such_thing"),
                       (["--param", "teeth_pinion=27.5"], "teeth_pinion"),
                       (["--backlash", "sideways"], "sideways"),
                       (["--variable", "nothing"], "nothing"),
                       (["--speeds", "0"], "--speeds")):
        p = sweep(args, fmu, tmp_path / "x.csv")
        assert p.returncode != 0 and word in p.stderr, (args, p.stderr)


def test_period_rule_compares_whole_residue_classes():
    sys.path.insert(0, str(TOOL.parent))
    try:
        import dask_sweep
    finally:
        sys.path.pop(0)
    tol = 1e-3
    assert dask_sweep.sequence_period([1.0, 2.0] * 10, tol) == 2
    assert dask_sweep.sequence_period([5.0] * 12, tol) == 1
    # A drift of 0.6 tol per period passes a neighbour test but is not periodic.
    drift = [0.6 * tol * k for k in range(40)]
    assert dask_sweep.sequence_period(drift, tol) is None
    assert dask_sweep.sequence_period([1.0, float("nan")] * 4, tol) is None
