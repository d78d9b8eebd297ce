"""tools/dask_sweep.py: the distributed sweep writes exactly what one `gearpair bifurcation` run
writes (the CSV, the summary CSV and the figure byte for byte, the summary JSON but for the run's
timing), passes every model option (--params, --set) to the chunks, refuses outputs it cannot
create before any work, and leaves existing files alone when it is interrupted or fails."""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TOOL = REPO / "tools" / "dask_sweep.py"

# 7 speeds over a range where the teeth separate at the upper end, both backlash models, the
# Lyapunov exponent, a parameter file and a torque: every option kind is passed through.
# Short transient and record keep it small (14 speed runs).
GRID = ["--rpm-min", "1500", "--rpm-max", "6000", "--speeds", "7", "--backlash", "both",
        "--transient", "100", "--record", "30", "--max-sample-step", "2e-5", "--lyapunov", "--torque", "12"]


def tool(args: list[str], gearpair: str, **kw) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(TOOL), "--gearpair", gearpair, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def params_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("params") / "damped.toml"
    path.write_text("mesh_damping_ratio = 0.05\ntransmission_error_amplitude = 2e-5\n")
    return path


@pytest.fixture(scope="module")
def native(gearpair_cli, params_file, tmp_path_factory) -> Path:
    """One CLI run with all four outputs: native.csv, native_summary.csv, .json, native.png."""
    out = tmp_path_factory.mktemp("native") / "native.csv"
    p = subprocess.run([gearpair_cli, "bifurcation", *GRID, "--params", str(params_file), "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    summary = out.with_name("native_summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 2 * 7 and len(summary[0].split(",")) == 20
    assert all(row.split(",")[14] != "" for row in summary[1:]), "every speed has a Lyapunov exponent"
    assert len(out.read_text().splitlines()) > 2 * 7 * 30
    return out


# The members of the JSON's `timing` that describe the run rather than its results: the tool's
# are the time from submitting the chunks to the last one finished, the chunks' summed CPU
# time, the cluster's threads, and the rate that follows (tools/dask_sweep.py, docs/cli.md).
RUN_TIMING = ("wall_seconds", "cpu_seconds", "threads", "steps_per_cpu_second")


def summary_json(path: Path) -> dict:
    """The summary JSON without the run's timing members (checked to be there first)."""
    data = json.loads(path.read_text())
    timing = data["timing"]
    run = {key: timing.pop(key) for key in RUN_TIMING}
    assert all(isinstance(run[key], (int, float)) for key in RUN_TIMING[:3]), f"{path}: {run}"
    # No rate when the CPU time is too short to measure (the CLI's clock ticks are 10 ms).
    assert isinstance(run["steps_per_cpu_second"], float) or run["cpu_seconds"] == 0, f"{path}: {run}"
    assert timing["steps"] > 0
    return data


def assert_same_files(native: Path, out: Path, summary: Path, plot: bool = True) -> None:
    assert out.read_bytes() == native.read_bytes()
    assert summary.read_bytes() == native.with_name("native_summary.csv").read_bytes()
    assert summary_json(summary.with_suffix(".json")) == summary_json(native.with_name("native_summary.json"))
    png = out.with_suffix(".png")
    if plot:
        assert png.read_bytes() == native.with_suffix(".png").read_bytes(), "the figures differ"
    else:
        assert not png.exists()


def test_chunks_on_a_local_cluster_give_the_cli_files_byte_for_byte(native, gearpair_cli, params_file, tmp_path):
    out, summary = tmp_path / "sweep.csv", tmp_path / "sweep_summary.csv"
    # 7 speeds in chunks of 3: 3 + 3 + 1.
    p = tool([*GRID, "--params", str(params_file), "--workers", "2", "--chunk-size", "3", "--out", str(out)],
             gearpair_cli)
    assert p.returncode == 0, p.stderr
    assert "7 speeds in 3 chunks of up to 3 on 2 workers" in p.stdout, p.stdout
    assert "7 of 7 speeds (3 of 3 chunks)" in p.stderr, p.stderr
    assert f"wrote {out}\nwrote {summary}\nwrote {tmp_path / 'sweep_summary.json'}\nwrote {tmp_path / 'sweep.png'}" \
        in p.stdout, p.stdout
    assert "jumps" in p.stdout or "no jumps detected" in p.stdout, p.stdout
    assert_same_files(native, out, summary)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["sweep.csv", "sweep.png", "sweep_summary.csv",
                                                         "sweep_summary.json"]
    timing = json.loads((tmp_path / "sweep_summary.json").read_text())["timing"]
    assert timing["threads"] == 2 and 0 < timing["cpu_seconds"] and 0 < timing["wall_seconds"]
    steps = timing["steps"] + timing["lyapunov_steps"]
    assert timing["steps_per_cpu_second"] == steps / timing["cpu_seconds"]


def test_an_existing_scheduler_with_the_default_chunks_gives_the_same_files(native, gearpair_cli, params_file,
                                                                             tmp_path):
    from dask.distributed import LocalCluster

    out, summary = tmp_path / "remote.csv", tmp_path / "remote_summary.csv"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        # One worker thread: about 4 chunks of ceil(7 / 4) = 2 speeds, 2 + 2 + 2 + 1.
        p = tool([*GRID, "--params", str(params_file), "--scheduler", cluster.scheduler_address,
                  "--quiet", "--no-plot", "--out", str(out)], gearpair_cli)
    assert p.returncode == 0, p.stderr
    assert "7 speeds in 4 chunks of up to 2 on 1 workers" in p.stdout, p.stdout
    assert p.stderr == ""  # --quiet
    assert_same_files(native, out, summary, plot=False)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["remote.csv", "remote_summary.csv", "remote_summary.json"]


def test_set_reaches_the_chunks_as_in_the_cli(gearpair_cli, params_file, tmp_path):
    # The parameter file sets mesh_damping_ratio = 0.05; --set, applied after it, makes it 0.1.
    grid = ["--rpm-min", "3700", "--rpm-max", "4300", "--speeds", "4", "--backlash", "time-varying",
            "--transient", "60", "--record", "20", "--max-sample-step", "2e-5", "--params", str(params_file)]
    changed = ["--set", "mesh_damping_ratio=0.1", "--set", "transmission_error_amplitude=15 um"]
    runs = {}
    for name, extra in (("file", []), ("set", changed)):
        out = tmp_path / f"{name}.csv"
        p = subprocess.run([gearpair_cli, "bifurcation", *grid, *extra, "--plot-size", "600x400", "--out", str(out)],
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        runs[name] = out
    # The option changes the results...
    assert runs["file"].read_bytes() != runs["set"].read_bytes()
    # ...and the tool's chunks get it: its files are those of the CLI run with the same --set.
    out = tmp_path / "tool.csv"
    p = tool([*grid, *changed, "--plot-size", "600x400", "--workers", "2", "--chunk-size", "1", "--quiet",
              "--out", str(out)], gearpair_cli)
    assert p.returncode == 0, p.stderr
    native = runs["set"]
    assert out.read_bytes() == native.read_bytes()
    assert (tmp_path / "tool_summary.csv").read_bytes() == (tmp_path / "set_summary.csv").read_bytes()
    assert (tmp_path / "tool.png").read_bytes() == (tmp_path / "set.png").read_bytes()
    tool_json = summary_json(tmp_path / "tool_summary.json")
    assert tool_json == summary_json(tmp_path / "set_summary.json")
    assert tool_json["params"]["mesh_damping_ratio"] == 0.1
    assert tool_json["params"]["transmission_error_amplitude"] == 1.5e-5
    # A --set the CLI does not accept is refused with its message, before any file is written.
    p = tool([*grid, "--set", "mesh_damping_ration=0.1", "--workers", "1", "--quiet", "--out",
              str(tmp_path / "bad.csv")], gearpair_cli)
    assert p.returncode == 2 and "did you mean `mesh_damping_ratio`?" in p.stderr, p.stderr
    assert not list(tmp_path.glob("bad*")) and not list(tmp_path.glob(".bad*"))


def cli_code(gearpair_cli: str, out: str, extra: list[str]) -> int:
    """The CLI's exit code for an output it cannot create (a one-speed run)."""
    plot = extra if "--plot" in extra else ["--no-plot"]
    p = subprocess.run([gearpair_cli, "bifurcation", "--speeds", "1", "--transient", "1", "--record", "2",
                        *plot, "--out", out], capture_output=True, text=True, timeout=600)
    assert p.returncode != 0 and "error:" in p.stderr
    return p.returncode


def test_outputs_that_cannot_be_created_are_refused_before_any_work(gearpair_cli, tmp_path):
    # Nothing listens at this address: had the tool connected before checking the outputs, it
    # would report the scheduler instead.
    nowhere = ["--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "5", "--speeds", "3"]
    missing = tmp_path / "no" / "such" / "dir" / "x.csv"
    a_dir = tmp_path / "adir"
    a_dir.mkdir()
    kept = tmp_path / "kept.csv"
    kept.write_text("an earlier run\n")
    json_dir = tmp_path / "kept_summary.json"  # where the summary JSON of --out kept.csv goes
    json_dir.mkdir()
    elsewhere = tmp_path / "other.csv"  # its summary JSON could be written, its figure not
    for out, extra, needle in ((missing, [], f"directory {missing.parent} does not exist"),
                               (a_dir, [], f"cannot create {a_dir}: it is a directory"),
                               (kept, ["--summary", str(missing)], f"directory {missing.parent} does not exist"),
                               (kept, [], f"cannot create {json_dir}: it is a directory"),
                               (elsewhere, ["--plot", str(missing.with_suffix(".png"))],
                                f"directory {missing.parent} does not exist")):
        p = tool([*nowhere, "--out", str(out), *extra], gearpair_cli)
        assert needle in p.stderr, p.stderr
        assert p.stderr.startswith("error:") and "scheduler" not in p.stderr and "Traceback" not in p.stderr
        cli_out = missing if "--summary" in extra else out
        assert p.returncode == cli_code(gearpair_cli, str(cli_out), extra) == 2, p.stderr
    # The temporary files created before the failing one are gone; the file is intact.
    assert sorted(f.name for f in tmp_path.iterdir()) == ["adir", "kept.csv", "kept_summary.json"]
    assert kept.read_text() == "an earlier run\n"
    assert list(a_dir.iterdir()) == [] and list(json_dir.iterdir()) == []


def test_bad_options_are_refused_with_the_cli_message(gearpair_cli, tmp_path):
    out = tmp_path / "x.csv"
    p = tool(["--mode", "continuation", "--out", str(out)], gearpair_cli)
    assert p.returncode == 2 and "continuation" in p.stderr, p.stderr
    p = tool(["--speeds", "0", "--out", str(out)], gearpair_cli)
    assert p.returncode == 2 and "--speeds" in p.stderr, p.stderr
    p = tool(["--out", str(tmp_path / "x.npy")], gearpair_cli)
    assert p.returncode == 2 and "written as CSV" in p.stderr, p.stderr
    p = tool(["--plot", str(tmp_path / "f.jpg"), "--out", str(out)], gearpair_cli)
    assert p.returncode == 2 and "must end in .png" in p.stderr, p.stderr
    p = tool(["--summary", str(out), "--out", str(out)], gearpair_cli)
    assert p.returncode == 2 and "--out and --summary name the same file" in p.stderr, p.stderr
    # The CLI's own validation, reported from the first chunk.
    p = tool(["--speeds", "2", "--backlash", "sideways", "--workers", "1", "--quiet", "--out", str(out)],
             gearpair_cli)
    assert p.returncode == 2, p.stderr
    assert "unknown backlash model `sideways`" in p.stderr and "Traceback" not in p.stderr, p.stderr
    # An option only the figure uses is refused by the first chunk too, not after the sweep.
    p = tool(["--speeds", "2", "--sampling", "minima", "--workers", "1", "--quiet", "--out", str(out)], gearpair_cli)
    assert p.returncode == 2 and "unknown sampling `minima`" in p.stderr, p.stderr
    assert list(tmp_path.iterdir()) == []


# Stands in for gearpair on the workers: the first chunk runs the real sweep; every other chunk
# runs until it is stopped, as a long chunk would, so that stopping them is what ends the run.
STANDIN = """#!{python}
import os, signal, sys
if sys.argv[sys.argv.index("--speed-indices") + 1] == "0:2":
    os.execv({real!r}, [{real!r}, *sys.argv[1:]])
signal.pause()
"""


def test_ctrl_c_stops_the_chunks_and_keeps_the_existing_file(gearpair_cli, tmp_path):
    import psutil

    standin = tmp_path / "gearpair-standin"
    standin.write_text(STANDIN.format(python=sys.executable, real=gearpair_cli))
    standin.chmod(0o755)
    out = tmp_path / "out" / "sweep.csv"
    out.parent.mkdir()
    out.write_text("an earlier run\n")
    scratch = tmp_path / "tmp"  # the workers' temporary directory: the chunks' files go here
    scratch.mkdir()
    args = ["--rpm-min", "3000", "--rpm-max", "6000", "--speeds", "8", "--chunk-size", "2", "--transient", "20",
            "--record", "4", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, str(TOOL), "--gearpair", str(standin), *args], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "TMPDIR": str(scratch)})
    lines: queue.Queue = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(line) for line in proc.stderr] + [lines.put(None)])
    reader.start()
    try:
        seen = []
        while True:
            line = lines.get(timeout=300)
            assert line is not None, f"the tool ended before reporting progress: {''.join(seen)}"
            seen.append(line)
            if line.startswith("2 of 8 speeds (1 of 4 chunks)"):
                break
        # The other worker is running a chunk (the second was submitted to an idle worker).
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
        reader.join(timeout=60)
    # Any chunk process left behind (the stand-ins never end by themselves) is listed, then ended.
    left = [p for p in psutil.process_iter(["cmdline"]) if any(str(scratch) in a for a in p.info["cmdline"] or [])]
    running = [p.info["cmdline"] for p in left]
    for p in left:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    err = "".join(seen) + "".join(iter(lines.get_nowait, None))
    assert "interrupted: cancelling the sweep (2 of 8 speeds had finished); nothing written" in err, err
    assert re.search(r"stopped [12] running gearpair processes", err), err
    assert "Traceback" not in err, err
    assert proc.stdout.read() == ""
    # The existing file is untouched; no summary, no temporary file beside it.
    assert out.read_text() == "an earlier run\n"
    assert [f.name for f in out.parent.iterdir()] == ["sweep.csv"]
    # No chunk is left running, nor its directory.
    assert running == []
    assert not list(scratch.glob("gearpair-chunk-*"))


# Stands in for gearpair: the chunks run the real sweep; the final `--from-csv` run either writes
# into the figure's temporary file and then has the tool interrupted (a Ctrl-C while the CLI
# writes the JSON and the figure), or fails.
FINAL_STANDIN = """#!{python}
import os, signal, sys
if "--from-csv" not in sys.argv:
    os.execv({real!r}, [{real!r}, *sys.argv[1:]])
if {mode!r} == "interrupt":
    with open(sys.argv[sys.argv.index("--plot") + 1], "w") as f:
        f.write("half a figure")
    os.kill(os.getppid(), signal.SIGINT)
    signal.pause()
sys.stderr.write(f"error: --summary {{sys.argv[sys.argv.index('--summary') + 1]}}: the stand-in refuses\\n")
sys.exit(1)
"""


@pytest.mark.parametrize("mode", ["interrupt", "fail"])
def test_the_final_from_csv_run_interrupted_or_failing_writes_nothing(gearpair_cli, tmp_path, mode):
    standin = tmp_path / "gearpair-standin"
    standin.write_text(FINAL_STANDIN.format(python=sys.executable, real=gearpair_cli, mode=mode))
    standin.chmod(0o755)
    out = tmp_path / "out" / "sweep.csv"
    out.parent.mkdir()
    names = ["sweep.csv", "sweep.png", "sweep_summary.csv", "sweep_summary.json"]
    for name in names:
        (out.parent / name).write_text(f"an earlier {name}\n")
    p = tool(["--rpm-min", "3000", "--rpm-max", "6000", "--speeds", "2", "--backlash", "fixed", "--transient", "20",
              "--record", "4", "--workers", "1", "--quiet", "--out", str(out)], str(standin))
    if mode == "interrupt":
        assert p.returncode == 130, p.stderr
        assert "interrupted: cancelling the sweep (2 of 2 speeds had finished); nothing written" in p.stderr
    else:
        assert p.returncode == 1, p.stderr
        # The CLI's message, with the temporary file it was given named as the target it stands for.
        assert p.stderr == ("error: gearpair bifurcation --from-csv (the summary JSON and the figure, exit code 1): "
                            f"--summary {out.with_name('sweep_summary.csv')}: the stand-in refuses\n"), p.stderr
    assert "Traceback" not in p.stderr, p.stderr
    assert p.stdout == ""
    assert sorted(f.name for f in out.parent.iterdir()) == names
    for name in names:
        assert (out.parent / name).read_text() == f"an earlier {name}\n", name
