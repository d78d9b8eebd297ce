"""`gearpair bifurcation` spread over a dask.distributed cluster, chunk by chunk of the speed grid.

    python tools/dask_sweep.py --rpm-min 1000 --rpm-max 6000 --speeds 200 \\
        [--backlash both|fixed|time-varying|consistent|all|LIST] [--params FILE] [--set NAME=VALUE ...]
        [--stiffness MODEL] [--torque NM] [--variable dte] [--transient 300] [--record 100]
        [--tolerance TOL] [--max-sample-step 1e-5] [--lyapunov [--lyapunov-d0 1e-8] [--lyapunov-align 20]]
        [--workers 2 | --scheduler tcp://HOST:8786] [--chunk-size N] [--gearpair PATH]
        [--out sweep.csv] [--summary FILE] [--plot FILE | --no-plot] [--sampling maxima|poincare]
        [--plot-size 1800x1200] [--quiet]

Every Dask task runs the native CLI, `gearpair bifurcation --speed-indices START:END`, on one
chunk of the grid that --rpm-min, --rpm-max and --speeds define, with the model options given
here (--params, every --set, ...) passed through unchanged. The chunks' rows are those of one
run over the whole grid (the CLI computes the rpm values of the whole grid and each speed
independently), so the tool only puts them in the CLI's order. Then it runs the CLI once more,
here, as `gearpair bifurcation --from-csv` on the assembled CSVs with the same options: the CLI
reads them back and writes the summary JSON (rows, parameters, the jumps between neighbouring
speeds) and the figure. So all four outputs are those of

    gearpair bifurcation <the same options> --out sweep.csv

the CSV and the summary CSV byte for byte, the figure byte for byte, and the summary JSON except
its run timing: `timing.wall_seconds` is the time from submitting the chunks to the last one
finished, `timing.cpu_seconds` the sum of the CPU times the chunks' CLIs measured for their
sweeps, `timing.threads` the cluster's worker threads, and `steps_per_cpu_second` is
(steps + lyapunov_steps) / cpu_seconds (the step counts are the rows' sums, as in one run). Nothing is computed here but the
order of the rows. Independent mode only: a continuation sweep is sequential.

Without --scheduler a LocalCluster of --workers processes (one thread each) is started. The
gearpair binary (and the parameter file) are sent to the workers, so they need Python with
dask/distributed and the same OS and architecture, not this repository.

Exit codes as the CLI's: 0 done (speeds that failed are in the summary's `error` column), 2 bad
arguments or an output that cannot be created (checked before any work is submitted), 1 the run
failed (a chunk's gearpair failed, a worker was lost, writing failed); 130 on Ctrl-C, which
cancels the running chunks (or stops the final `--from-csv` run) and writes nothing. The outputs
are written to temporary files beside the targets (the CLI writes the JSON and the figure into
theirs) and renamed together at the end, so an existing file is never truncated.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import signal
import stat
import sys
import tempfile
import time
import uuid
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_GEARPAIR = Path(os.environ.get("GEARPAIR_CLI", REPO / "target" / "release" / "gearpair"))

# Options of `gearpair bifurcation` passed through verbatim (as text, so the CLI parses them
# exactly as in a single run); None = not given, the CLI's default applies.
# --sampling and --plot-size only matter to the figure (the chunks run --no-plot), but the chunks
# get them too, so that the CLI refuses a bad value before the sweep rather than after it.
PASSED = ("rpm_min", "rpm_max", "speeds", "mode", "backlash", "stiffness", "torque", "variable", "transient",
          "record", "tolerance", "max_sample_step", "lyapunov_d0", "lyapunov_align", "sampling", "plot_size")

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


class Failure(Exception):
    """An error with the exit code it maps to; the message is printed as one `error:` line."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


# ---------------------------------------------------------------------------------------------
# On the workers (the functions are shipped by value: workers do not need this file).


def _registry(worker) -> dict:
    """Per worker process: the gearpair processes of each sweep, the cancelled sweeps, and one
    lock (the binary is written and the processes are started under it, so that no process
    inherits the binary's open write handle)."""
    import threading

    return vars(worker).setdefault("_gearpair_dask_sweep", {
        "cond": threading.Condition(), "procs": {}, "cancelled": set()})


def _binary(blob: bytes, digest: str) -> str:
    """The gearpair binary on this machine: written once per content into the temporary
    directory (the name is its hash), shared by the worker processes of the machine."""
    target = Path(tempfile.gettempdir()) / f"gearpair-sweep-{digest}" / "gearpair"
    if not target.is_file():
        target.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".gearpair-")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.chmod(tmp, 0o755)
        os.replace(tmp, target)  # atomic: a racing process writes the same bytes
    return str(target)


def run_chunk(binary: bytes, digest: str, cli_args: list, params: tuple | None, start: int, end: int,
              token: str) -> dict:
    """Runs `gearpair bifurcation ... --speed-indices START:END` in a temporary directory and
    returns its CSV and summary CSV as text and the CPU time its sweep took (the `cpu_seconds`
    of the chunk's summary JSON), or its exit code and stderr."""
    import subprocess

    from distributed import get_worker

    t0 = time.perf_counter()
    reg = _registry(get_worker())
    result = {"start": start, "end": end, "returncode": None, "stderr": "", "long": "", "summary": "",
              "cpu_seconds": None}
    proc = None
    try:
        with tempfile.TemporaryDirectory(prefix="gearpair-chunk-") as tmp:
            args = [*cli_args, "--speed-indices", f"{start}:{end}", "--no-plot", "--threads", "1",
                    "--out", os.path.join(tmp, "chunk.csv"), "--summary", os.path.join(tmp, "chunk_summary.csv")]
            shown = {}
            if params is not None:
                name, text, display = params
                os.mkdir(os.path.join(tmp, "params"))
                path = os.path.join(tmp, "params", name)  # the same name: TOML or JSON by extension
                with open(path, "wb") as f:
                    f.write(text)
                args += ["--params", path]
                shown[path] = display
            with reg["cond"]:
                if token in reg["cancelled"]:
                    result["returncode"] = "cancelled"
                    return result
                exe = _binary(binary, digest)
                # Its own session: a Ctrl-C on the terminal is the client's to handle; the
                # client stops these processes itself (stop_sweep).
                proc = subprocess.Popen([exe, "bifurcation", *args], stdin=subprocess.DEVNULL,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                        start_new_session=True)
                reg["procs"].setdefault(token, set()).add(proc)
            try:
                _, err = proc.communicate()
            except BaseException:
                proc.kill()
                proc.wait()
                raise
            err = err.decode("utf-8", "replace")
            for path, display in shown.items():
                err = err.replace(path, display)
            result.update(returncode=proc.returncode, stderr=err)
            if proc.returncode == 0:
                with open(os.path.join(tmp, "chunk.csv"), encoding="utf-8", newline="") as f:
                    result["long"] = f.read()
                with open(os.path.join(tmp, "chunk_summary.csv"), encoding="utf-8", newline="") as f:
                    result["summary"] = f.read()
                with open(os.path.join(tmp, "chunk_summary.json"), encoding="utf-8") as f:
                    result["cpu_seconds"] = json.load(f)["timing"]["cpu_seconds"]
    finally:
        if proc is not None:
            with reg["cond"]:
                reg["procs"][token].discard(proc)
                reg["cond"].notify_all()
        result["seconds"] = time.perf_counter() - t0
    return result


def stop_sweep(token: str, dask_worker=None) -> int:
    """Run on every worker on Ctrl-C: no new chunk of the sweep starts, the running gearpair
    processes are killed, and it returns once their tasks have removed their files."""
    reg = _registry(dask_worker)
    with reg["cond"]:
        reg["cancelled"].add(token)
        procs = list(reg["procs"].get(token, ()))
        for p in procs:
            p.kill()
        reg["cond"].wait_for(lambda: not reg["procs"].get(token), timeout=30)
    return len(procs)


# ---------------------------------------------------------------------------------------------
# The client side.


def chunks_of(n: int, size: int) -> list[tuple[int, int]]:
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def summary_path(out: Path, summary: str | None) -> Path:
    # The CLI's default: <out stem>_summary.csv beside the CSV.
    return Path(summary) if summary else out.with_name(f"{out.stem or 'bifurcation'}_summary.csv")


def plot_path(out: Path, args) -> Path | None:
    # The CLI's default: <out stem>.png beside the CSV; None with --no-plot.
    if args.no_plot:
        return None
    return Path(args.plot) if args.plot else out.with_name(f"{out.stem or 'bifurcation'}.png")


def json_path(summary: Path) -> Path:
    # The CLI writes the JSON beside the summary CSV: its name with the extension .json.
    return summary.with_suffix(".json")


class Outputs:
    """The output files: a temporary file beside each target, created before any work (that is
    the check that the target can be written), filled, and renamed over the targets together
    at the end. The summary JSON's temporary file is the summary CSV's with the extension .json,
    where `gearpair bifurcation --from-csv` puts it when it reads the CSV's temporary file; the
    figure's ends in .png, as the CLI requires."""

    def __init__(self, targets: list[tuple[Path, str, str]]):
        """`targets`: (path, the option that names it, what it is), the summary JSON right after
        the summary CSV (its temporary file is derived from the CSV's)."""
        self.temps: dict[Path, str] = {}
        distinct(targets)
        try:
            for path, _, what in targets:
                if what == "summary JSON":
                    continue
                self._reserve(path, what, ".png" if what == "figure" else "")
                if what == "summary":
                    json_target = next(p for p, _, w in targets if w == "summary JSON")
                    self._check(json_target, "summary JSON")
                    self.temps[json_target] = self._create(json_path(Path(self.temps[path])), json_target)
        except BaseException:
            self.discard()
            raise

    @staticmethod
    def _check(path: Path, what: str) -> None:
        parent = path.parent
        if not parent.is_dir():
            raise Failure(EXIT_USAGE, f"cannot write the {what} {path}: directory {parent} does not exist")
        if path.is_dir():
            raise Failure(EXIT_USAGE, f"cannot create {path}: it is a directory")
        if path.exists() and not os.access(path, os.W_OK):
            raise Failure(EXIT_USAGE, f"cannot create {path}: permission denied")

    @staticmethod
    def _mode(target: Path) -> int:
        # The mode the CLI's file would have: the existing file's, else 0666 less the umask.
        if target.exists():
            return stat.S_IMODE(target.stat().st_mode)
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask

    def _create(self, tmp: Path, target: Path) -> str:
        """Creates `tmp` (it must not exist) with the target's mode."""
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except OSError as e:
            raise Failure(EXIT_USAGE, f"cannot create {target}: {e.strerror or e}") from None
        os.close(fd)
        os.chmod(tmp, self._mode(target))
        return str(tmp)

    def _reserve(self, path: Path, what: str, suffix: str) -> None:
        self._check(path, what)
        for _ in range(100):
            try:
                fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part" + suffix)
            except OSError as e:
                raise Failure(EXIT_USAGE, f"cannot create {path}: {e.strerror or e}") from None
            os.close(fd)
            if what != "summary" or not json_path(Path(tmp)).exists():
                break
            os.unlink(tmp)  # the JSON's name is taken: another name
        os.chmod(tmp, self._mode(path))
        self.temps[path] = tmp

    def temp(self, path: Path) -> str:
        return self.temps[path]

    def write(self, path: Path, text: str) -> None:
        """Fills the temporary file of `path` and syncs it (so that a crash after the rename
        cannot leave an empty file)."""
        try:
            with open(self.temps[path], "w", encoding="utf-8", newline="") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
        except OSError as e:
            raise Failure(EXIT_FAILED, f"cannot write {path}: {e.strerror or e}") from None

    def commit(self) -> None:
        """Renames every temporary file over its target. A Ctrl-C during these few renames is
        ignored, so that the outputs are replaced together."""
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            for path in list(self.temps):
                try:
                    os.replace(self.temps[path], path)
                except OSError as e:
                    raise Failure(EXIT_FAILED, f"cannot write {path}: {e.strerror or e}") from None
                del self.temps[path]
        finally:
            signal.signal(signal.SIGINT, previous)

    def discard(self) -> None:
        for tmp in self.temps.values():
            try:
                os.unlink(tmp)
            except OSError:
                pass
        self.temps.clear()


def distinct(targets: list[tuple[Path, str, str]]) -> None:
    """Refuses two outputs that are one file (also through `..` or a link), as the CLI does."""
    seen: dict[str, str] = {}
    for path, option, _ in targets:
        real = os.path.realpath(path)
        if real in seen:
            raise Failure(EXIT_USAGE, f"{seen[real]} and {option} name the same file {real}: "
                                      "each output needs its own file")
        seen[real] = option


def records(text: str) -> list[tuple[list[str], str]]:
    """CSV records with their exact text (a quoted field may hold a line break)."""
    lines = [line + "\n" for line in text.split("\n")[:-1]]
    consumed: list[str] = []

    def feed():
        for line in lines:
            consumed.append(line)
            yield line

    out = []
    for row in csv.reader(feed()):
        out.append((row, "".join(consumed)))
        consumed.clear()
    return out


def assemble(chunks: list[dict]) -> tuple[str, str]:
    """The CSV and the summary of one run over the whole grid from the chunks' files, which
    hold, like it, the rows of each backlash model in turn: for each model, the chunks' rows of
    that model in grid order. The rows are the CLI's text; nothing is recomputed."""
    long_header = summary_header = None
    parts = []  # per chunk: per model, (summary records, long lines)
    models = None
    for c in chunks:
        n = c["end"] - c["start"]
        summ = records(c["summary"])
        lines = c["long"].split("\n")
        if lines[-1] != "":
            raise Failure(EXIT_FAILED, f"the CSV of speeds {c['start']}:{c['end']} does not end with a line break")
        if not summ or len(lines) < 2:
            raise Failure(EXIT_FAILED, f"the files of speeds {c['start']}:{c['end']} have no header")
        (header, header_text), rows = summ[0], summ[1:]
        if summary_header is None:
            long_header, summary_header = lines[0], header_text
            col = {name: i for i, name in enumerate(header)}
            missing = {"backlash_model", "direction", "pinion_speed_rpm", "maxima", "poincare_points"} - set(col)
            if missing:
                raise Failure(EXIT_FAILED, f"the summary has no column {', '.join(sorted(missing))}")
        elif (lines[0], header_text) != (long_header, summary_header):
            raise Failure(EXIT_FAILED, f"the chunks' headers differ (speeds {c['start']}:{c['end']})")
        if len(rows) % n or (models is not None and len(rows) // n != models):
            raise Failure(EXIT_FAILED, f"speeds {c['start']}:{c['end']}: {len(rows)} summary rows are not "
                                       f"{models or 'a whole number of'} models x {n} speeds")
        models = len(rows) // n
        # The CSV has, per summary row in the same order, its maxima and then its Poincare points.
        long_lines, at = lines[1:-1], 0
        per_row = []
        for row, _ in rows:
            k = int(row[col["maxima"]]) + int(row[col["poincare_points"]])
            key = f"{row[col['backlash_model']]},{row[col['direction']]},{row[col['pinion_speed_rpm']]},"
            mine = long_lines[at:at + k]
            if len(mine) < k or not all(line.startswith(key) for line in mine):
                raise Failure(EXIT_FAILED, f"speeds {c['start']}:{c['end']}: the CSV rows do not match the summary's "
                                           f"counts at {key.rstrip(',')}")
            per_row.append(mine)
            at += k
        if at != len(long_lines):
            raise Failure(EXIT_FAILED, f"speeds {c['start']}:{c['end']}: the CSV has rows the summary does not count")
        parts.append([(rows[m * n:(m + 1) * n], per_row[m * n:(m + 1) * n]) for m in range(models)])
    long_out = [long_header + "\n"]
    summary_out = [summary_header]
    for m in range(models or 0):
        for chunk in parts:
            rows, per_row = chunk[m]
            summary_out += [text for _, text in rows]
            long_out += [line + "\n" for mine in per_row for line in mine]
    return "".join(long_out), "".join(summary_out)


def cli_message(stderr: str) -> str:
    """The CLI's own message (clap's too): from its `error:` line on, without the prefix."""
    text = stderr.strip()
    at = text.find("error:")
    if at >= 0:
        text = text[at + len("error:"):].strip()
    return text.replace("\n\nFor more information, try '--help'.", "") or "no message"


def passthrough(args) -> list[str]:
    out = []
    for name in PASSED:
        value = getattr(args, name)
        if value is not None:
            out += ["--" + name.replace("_", "-"), value]
    for assignment in args.set or []:
        out += ["--set", assignment]
    if args.lyapunov:
        out.append("--lyapunov")
    return out


def summarise(binary: Path, cli_args: list[str], params: tuple | None, outputs: Outputs, out: Path,
              summary: Path, plot: Path | None, timing: list[str]) -> str:
    """Runs `gearpair bifurcation --from-csv` on the assembled CSVs (in their temporary files):
    the CLI reads them back and writes the summary JSON and the figure into their temporary
    files. Returns its standard output, the temporary names replaced by the targets'."""
    import subprocess

    names = {outputs.temp(p): str(p) for p in outputs.temps}
    with tempfile.TemporaryDirectory(prefix="gearpair-sweep-") as tmp:
        args = ["--from-csv", outputs.temp(out), "--summary", outputs.temp(summary), *cli_args, *timing]
        if params is not None:
            name, text, display = params
            os.mkdir(os.path.join(tmp, "params"))
            path = os.path.join(tmp, "params", name)  # the bytes the chunks got, under the same name
            with open(path, "wb") as f:
                f.write(text)
            args += ["--params", path]
            names[path] = display
        args += ["--plot", outputs.temp(plot)] if plot is not None else ["--no-plot"]
        # Its own session, as the chunks: a Ctrl-C is this process's to handle.
        proc = subprocess.Popen([str(binary), "bifurcation", *args], stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        try:
            stdout, stderr = proc.communicate()
        except BaseException:
            # The CLI's Ctrl-C deletes its temporary files and leaves at once, writing nothing.
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise
    stdout, stderr = stdout.decode("utf-8", "replace"), stderr.decode("utf-8", "replace")
    for temp, target in names.items():
        stdout, stderr = stdout.replace(temp, target), stderr.replace(temp, target)
    if proc.returncode == EXIT_INTERRUPTED:
        raise KeyboardInterrupt
    if proc.returncode != 0:
        code = EXIT_USAGE if proc.returncode == 2 else EXIT_FAILED
        raise Failure(code, f"gearpair bifurcation --from-csv (the summary JSON and the figure, exit code "
                            f"{proc.returncode}): {cli_message(stderr)}")
    # Its first line says which files it read: the CSVs this tool just wrote.
    lines = stdout.splitlines(keepends=True)
    return "".join(lines[1:] if lines and lines[0].startswith("read ") else lines)


class Progress:
    def __init__(self, total: int, chunks: int, quiet: bool):
        self.total, self.chunks, self.quiet = total, chunks, quiet
        self.tty = sys.stderr.isatty()
        self.speeds = self.done = 0

    def update(self, speeds: int) -> None:
        self.speeds += speeds
        self.done += 1
        if self.quiet:
            return
        text = f"{self.speeds} of {self.total} speeds ({self.done} of {self.chunks} chunks)"
        if self.tty:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        """Ends the progress line on a terminal (once)."""
        if self.tty and self.done and not self.quiet:
            print(file=sys.stderr, flush=True)
        self.tty = False


def check_usage(args) -> tuple[int, Path, Path]:
    try:
        speeds = int(args.speeds)
    except ValueError:
        raise Failure(EXIT_USAGE, f"--speeds = {args.speeds} is not a whole number") from None
    if speeds < 1:
        raise Failure(EXIT_USAGE, f"--speeds = {speeds}: at least one speed is needed")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise Failure(EXIT_USAGE, f"--chunk-size = {args.chunk_size}: at least one speed per chunk")
    if args.mode is not None and args.mode.strip().lower() == "continuation":
        raise Failure(EXIT_USAGE, "--mode continuation is one sequential sweep per model and direction: "
                                  "run it with `gearpair bifurcation`; the Dask sweep splits independent speeds")
    if args.workers < 1:
        raise Failure(EXIT_USAGE, f"--workers = {args.workers}: at least one worker")
    if Path(args.out).suffix.lower() not in ("", ".csv", ".txt", ".dat"):
        raise Failure(EXIT_USAGE, f"--out {args.out}: the sweep samples are written as CSV (.csv, .txt, .dat or no "
                                  "extension)")
    if not args.no_plot and args.plot and Path(args.plot).suffix.lower() != ".png":
        raise Failure(EXIT_USAGE, f"--plot {args.plot}: the plot is written as PNG, so the file name must end in .png")
    binary = Path(args.gearpair)
    if not (binary.is_file() and os.access(binary, os.X_OK)):
        raise Failure(EXIT_USAGE, f"the gearpair CLI {binary} does not exist or is not executable: build it with "
                                  "`cargo build --release --bin gearpair`, or pass --gearpair PATH")
    return speeds, binary, Path(args.params) if args.params else None


def run(args) -> int:
    speeds, binary, params_path = check_usage(args)
    params = None
    if params_path is not None:
        try:
            params = (params_path.name, params_path.read_bytes(), str(params_path))
        except OSError as e:
            raise Failure(EXIT_USAGE, f"cannot read the parameter file {params_path}: {e.strerror or e}") from None
    out = Path(args.out)
    summary = summary_path(out, args.summary)
    plot = plot_path(out, args)
    targets = [(out, "--out", "CSV"), (summary, "--summary", "summary"),
               (json_path(summary), "the summary JSON (the --summary name with .json)", "summary JSON")]
    if plot is not None:
        targets.append((plot, "--plot", "figure"))
    # Before any work: the outputs can be created (their temporary files are).
    outputs = Outputs(targets)
    cluster = client = None
    futures: list = []
    token = uuid.uuid4().hex
    progress = None
    try:
        try:
            import cloudpickle
            from dask.distributed import Client, LocalCluster, as_completed
        except ImportError as e:
            raise Failure(EXIT_USAGE, f"{e}: install dask/distributed (requirements-test.txt)") from None

        cloudpickle.register_pickle_by_value(sys.modules[run_chunk.__module__])
        t0 = time.perf_counter()
        if args.scheduler:
            try:
                client = Client(args.scheduler, timeout=args.connect_timeout)
            except (OSError, TimeoutError) as e:
                raise Failure(EXIT_USAGE, f"cannot connect to the scheduler {args.scheduler}: {e}") from None
        else:
            # The workers ignore SIGINT (they inherit it): a Ctrl-C on the terminal reaches the
            # whole process group, and this process stops the sweep in order.
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
            finally:
                signal.signal(signal.SIGINT, previous)
            client = Client(cluster)
        info = client.scheduler_info()["workers"]
        workers = len(info)
        threads = sum(w.get("nthreads", 1) for w in info.values()) or 1
        size = args.chunk_size or max(1, math.ceil(speeds / (4 * threads)))
        grid = chunks_of(speeds, size)
        blob = binary.read_bytes()
        digest = hashlib.sha256(blob).hexdigest()[:20]
        blob_future = client.scatter(blob, broadcast=True)
        cli_args = passthrough(args)
        t_submit = time.perf_counter()
        futures = [client.submit(run_chunk, blob_future, digest, cli_args, params, a, b, token, pure=False,
                                 key=f"gearpair-chunk-{a}-{b}-{token}") for a, b in grid]
        progress = Progress(speeds, len(grid), args.quiet)
        done: dict[int, dict] = {}
        for future in as_completed(futures):
            try:
                r = future.result()
            except Exception as e:  # noqa: BLE001 - a lost worker, a task that raised
                raise Failure(EXIT_FAILED, f"a chunk of the sweep failed on the cluster: {type(e).__name__}: {e}") from None
            if r["returncode"] != 0:
                code = EXIT_USAGE if r["returncode"] == 2 else EXIT_FAILED
                raise Failure(code, f"gearpair bifurcation (speeds {r['start']}:{r['end']}, exit code "
                                    f"{r['returncode']}): {cli_message(r['stderr'])}")
            done[r["start"]] = r
            progress.update(r["end"] - r["start"])
        progress.close()
        t_done = time.perf_counter()
        chunks = [done[a] for a, _ in grid]
        long_text, summary_text = assemble(chunks)
        outputs.write(out, long_text)
        outputs.write(summary, summary_text)
        # The run's timing for the JSON (see the module's docstring).
        timing = ["--timing-wall", repr(t_done - t_submit), "--timing-threads", str(threads)]
        cpu = [c["cpu_seconds"] for c in chunks]
        if all(isinstance(c, (int, float)) for c in cpu):
            timing += ["--timing-cpu", repr(float(sum(cpu)))]
        report = summarise(binary, cli_args, params, outputs, out, summary, plot, timing)
        outputs.commit()
        busy = sum(c["seconds"] for c in chunks)
        print(f"{speeds} speeds in {len(grid)} chunks of up to {size} on {workers} workers ({threads} threads) "
              f"in {t_done - t0:.1f} s (cluster {t_submit - t0:.1f} s, chunks {t_done - t_submit:.1f} s, "
              f"{busy:.1f} s of task time)")
        print(f"wrote {out}\nwrote {summary}")
        print(report, end="")
        return 0
    except KeyboardInterrupt:
        outputs.discard()
        # A second Ctrl-C leaves at once (the outputs are already discarded).
        signal.signal(signal.SIGINT, lambda *_: os._exit(EXIT_INTERRUPTED))
        finished = progress.speeds if progress else 0
        if progress:
            progress.close()
        print(f"interrupted: cancelling the sweep ({finished} of {speeds} speeds had finished); "
              "nothing written", file=sys.stderr, flush=True)
        stopped = stop(client, futures, token)
        if stopped:
            print(f"stopped {stopped} running gearpair processes", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BaseException:
        outputs.discard()
        if progress:
            progress.close()
        stop(client, futures, token)
        raise
    finally:
        outputs.discard()
        for closing in (client, cluster):
            if closing is not None:
                try:
                    closing.close()
                except Exception as e:  # noqa: BLE001 - the results are written (or not) already
                    print(f"warning: closing the {type(closing).__name__}: {type(e).__name__}: {e}", file=sys.stderr)


def stop(client, futures, token) -> int:
    """Cancels the chunks not started and stops the running ones on every worker; returns how
    many gearpair processes were running."""
    if client is None:
        return 0
    try:
        if futures:
            client.cancel(futures, force=True)
        return sum(client.run(stop_sweep, token).values())
    except Exception as e:  # noqa: BLE001 - the cluster may be gone already
        print(f"warning: could not stop every chunk on the cluster: {type(e).__name__}: {e}", file=sys.stderr)
        return 0


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    g = ap.add_argument_group("sweep (passed to gearpair bifurcation; see its --help and docs/cli.md)")
    g.add_argument("--rpm-min", metavar="RPM")
    g.add_argument("--rpm-max", metavar="RPM")
    g.add_argument("--speeds", metavar="N", default="600", help="speeds of the grid (default 600)")
    g.add_argument("--mode", metavar="MODE", help="independent (the default; continuation is sequential)")
    g.add_argument("--backlash", metavar="MODELS")
    g.add_argument("--stiffness", metavar="MODEL")
    g.add_argument("--torque", metavar="NM")
    g.add_argument("--params", metavar="FILE", help="parameter file (TOML or JSON), sent to the workers")
    g.add_argument("--set", metavar="NAME=VALUE", action="append",
                   help="sets a parameter after the file (repeatable), e.g. --set mesh_damping_ratio=0.1")
    g.add_argument("--variable", metavar="NAME")
    g.add_argument("--transient", metavar="PERIODS")
    g.add_argument("--record", metavar="PERIODS")
    g.add_argument("--tolerance", metavar="TOL")
    g.add_argument("--max-sample-step", metavar="S")
    g.add_argument("--lyapunov", action="store_true")
    g.add_argument("--lyapunov-d0", metavar="M")
    g.add_argument("--lyapunov-align", metavar="PERIODS")
    g = ap.add_argument_group("distribution and output")
    g.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    g.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler, e.g. tcp://10.0.0.5:8786")
    g.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                   help="for --scheduler (default 30 s)")
    g.add_argument("--chunk-size", type=int, metavar="N",
                   help="speeds per task (default: about 4 tasks per worker thread)")
    g.add_argument("--gearpair", default=str(DEFAULT_GEARPAIR), metavar="PATH",
                   help="the gearpair binary sent to the workers (default $GEARPAIR_CLI or target/release/gearpair)")
    g.add_argument("--out", default="sweep.csv", help="the long CSV (default sweep.csv)")
    g.add_argument("--summary", metavar="FILE",
                   help="the summary CSV (default <out stem>_summary.csv); the JSON goes beside it (.json)")
    g.add_argument("--plot", metavar="FILE", help="the figure, PNG (default <out stem>.png)")
    g.add_argument("--no-plot", action="store_true", help="no figure")
    g.add_argument("--sampling", metavar="KIND", help="drawn in the figure: maxima (default) or poincare")
    g.add_argument("--plot-size", metavar="WxH", help="of the figure in pixels (default 1800x1200)")
    g.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return run(args)
    except Failure as e:
        print(f"error: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:  # before the sweep started or after it was cancelled
        print("\ninterrupted: nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
