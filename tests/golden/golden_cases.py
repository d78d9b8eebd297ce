"""The golden set: its cases, how each is run against an FMU and a CLI, how results are stored,
and how two results are compared bit for bit. Shared by record.py, compare.py and
tests/python/test_golden.py.

A case produces artefacts (one per file in tests/golden/data/<case>/):

- Table:   rows of FMU values (fmpy results, values read through FMU2Slave). Stored as CSV
           with Python's repr() of every float (shortest text that round-trips exactly) and
           str() of every integer; the column types are in manifest.json.
- CliFile: a file the CLI wrote (CSV, JSON), kept byte for byte. Compared byte for byte
           first; if the bytes differ it is parsed and compared cell by cell (so a renamed
           column, a moved column or another spelling of the same float is not a failure,
           another value is).
- Text:    the CLI's standard output, with wall-clock timings masked, compared line by line.
- Scalars: a few numbers (the serialised FMU state's length), as JSON.

The case list is defined here (CASES) and copied into manifest.json when recording;
compare.py re-runs the cases as the manifest describes them, so the stored data and the way
it was produced always travel together.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
import shutil
import struct
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

FORMAT_VERSION = 1
HERE = Path(__file__).resolve().parent
DEFAULT_DATA = HERE / "data"
DEFAULT_RENAMES = HERE / "renames.json"

# Wall-clock timings in the CLI's standard output: masked before comparing.
TIMING_MASKS = [
    [r"\bin \d+(?:\.\d+)? s\b", "in <time> s"],
    [r"\d+(?:\.\d+)? s CPU: \d+(?:\.\d+)? M steps/s per core", "<cpu time and rate>"],
]
# Machine-dependent members of `gearpair bifurcation --summary`'s JSON.
BIFURCATION_JSON_IGNORE = ["timing.wall_seconds", "timing.cpu_seconds", "timing.steps_per_cpu_second"]

# ---------------------------------------------------------------------------------------------
# The cases.

CASES: list[dict[str, Any]] = [
    # Every output of the FMU through fmpy's simulate_fmu (Co-Simulation, one doStep per
    # output interval) at the default operating point (1500 rpm, 10 N m), one case per
    # backlash model, plus all variables read back right after initialisation.
    {
        "name": "fmu_backlash_fixed",
        "kind": "fmu_simulate",
        "description": "default model, backlash_model 0 (fixed)",
        "start_values": {"backlash_model": 0},
        "stop_time": 0.05,
        "output_interval": 1e-4,
    },
    {
        "name": "fmu_backlash_time_varying",
        "kind": "fmu_simulate",
        "description": "default model, backlash_model 1 (time-varying, paper)",
        "start_values": {"backlash_model": 1},
        "stop_time": 0.05,
        "output_interval": 1e-4,
    },
    {
        "name": "fmu_backlash_consistent",
        "kind": "fmu_simulate",
        "description": "default model, backlash_model 2 (time-varying, consistent projection)",
        "start_values": {"backlash_model": 2},
        "stop_time": 0.05,
        "output_interval": 1e-4,
    },
    # 4200 rpm: the teeth separate (contact 0) about 90 times in 0.05 s; single-sided impacts.
    {
        "name": "fmu_contact_loss",
        "kind": "fmu_simulate",
        "description": "4200 rpm (440 rad/s), backlash_model 1: contact losses, no back-flank impacts",
        "start_values": {"backlash_model": 1, "pinion_speed": 440.0},
        "stop_time": 0.05,
        "output_interval": 1e-4,
        "expect": {"contact_losses_min": 1, "contact_values": [0, 1]},
    },
    # The same with a 10 um half backlash: double-sided impacts (contact -1, 0, 1).
    {
        "name": "fmu_back_flank_impacts",
        "kind": "fmu_simulate",
        "description": "4200 rpm, backlash_model 1, backlash_nominal 10 um: back-flank impacts",
        "start_values": {"backlash_model": 1, "pinion_speed": 440.0, "backlash_nominal": 1e-5},
        "stop_time": 0.05,
        "output_interval": 1e-4,
        "expect": {"contact_losses_min": 1, "back_flank_impacts_min": 1, "contact_values": [-1, 0, 1]},
    },
    # FMU state through the raw FMU2Slave API: run to t1 = steps_to_t1 * h, get and serialise
    # the state, run to t2 recording (first.csv); deserialise + set the state, run to t2 again
    # (restored.csv); a second, fresh instance (never initialised) deserialises the same bytes
    # and runs to t2 (fresh_instance.csv). All three must be identical, and equal the golden.
    {
        "name": "fmu_state_round_trip",
        "kind": "fmu_state_round_trip",
        "description": "4200 rpm, backlash_model 2, backlash_nominal 10 um; state at t1 = 0.01 s, traces to t2 = 0.02 s",
        "start_values": {"backlash_model": 2, "pinion_speed": 440.0, "backlash_nominal": 1e-5},
        "step": 1e-4,
        "steps_to_t1": 100,
        "steps_t1_to_t2": 100,
    },
    # The CLI. Files are written into an empty working directory (relative paths), kept byte
    # for byte; standard output is kept with its timings masked.
    {
        "name": "cli_bifurcation",
        "kind": "cli",
        "description": "independent sweep, 6 speeds 1000..6000 rpm, all three backlash models",
        "argv": ["bifurcation", "--rpm-min", "1000", "--rpm-max", "6000", "--speeds", "6",
                 "--backlash", "fixed,time-varying,consistent", "--transient", "60", "--record", "20",
                 "--threads", "2", "--out", "bifurcation.csv", "--summary", "bifurcation_summary.csv",
                 "--no-plot"],
        "files": {"bifurcation.csv": "csv", "bifurcation_summary.csv": "csv", "bifurcation_summary.json": "json"},
        "json_ignore": BIFURCATION_JSON_IGNORE,
        "stdout": True,
    },
    {
        "name": "cli_bifurcation_continuation",
        "kind": "cli",
        "description": "continuation sweep (up and down) with the largest Lyapunov exponent, 5 speeds 3000..5000 rpm, time-varying backlash",
        "argv": ["bifurcation", "--rpm-min", "3000", "--rpm-max", "5000", "--speeds", "5",
                 "--backlash", "time-varying", "--mode", "continuation", "--lyapunov",
                 "--transient", "40", "--record", "15", "--threads", "2",
                 "--out", "continuation.csv", "--summary", "continuation_summary.csv", "--no-plot"],
        "files": {"continuation.csv": "csv", "continuation_summary.csv": "csv", "continuation_summary.json": "json"},
        "json_ignore": BIFURCATION_JSON_IGNORE,
        "stdout": True,
    },
    {
        "name": "cli_simulate",
        "kind": "cli",
        "description": "default model, 0.01 s, output step 1e-4 s",
        "argv": ["simulate", "--duration", "0.01", "--dt", "1e-4", "--out", "simulate.csv"],
        "files": {"simulate.csv": "csv"},
        "stdout": True,
    },
    {
        "name": "cli_simulate_contact_loss",
        "kind": "cli",
        "description": "4200 rpm, consistent backlash, 0.02 s, output step 2e-4 s, Poincare samples after 0.01 s",
        "argv": ["simulate", "--speed", "4200", "--backlash", "consistent", "--duration", "0.02",
                 "--dt", "2e-4", "--transient", "0.01", "--out", "simulate.csv", "--poincare", "poincare.csv"],
        "files": {"simulate.csv": "csv", "poincare.csv": "csv"},
        "stdout": True,
    },
]


# ---------------------------------------------------------------------------------------------
# Artefacts.


@dataclass
class Table:
    """Rows of values with named, typed columns (Real -> float, Integer/Boolean -> int)."""

    columns: list[str]
    types: list[str]
    rows: list[list[Any]]

    def column(self, name: str) -> list[Any]:
        j = self.columns.index(name)
        return [r[j] for r in self.rows]

    def to_bytes(self) -> bytes:
        out = io.StringIO()
        out.write(",".join(self.columns) + "\n")
        for r in self.rows:
            out.write(",".join(format_value(v, t) for v, t in zip(r, self.types)) + "\n")
        return out.getvalue().encode()

    @staticmethod
    def from_bytes(data: bytes, types: list[str]) -> "Table":
        lines = data.decode().splitlines()
        columns = lines[0].split(",")
        if len(columns) != len(types):
            raise ValueError(f"{len(columns)} columns but {len(types)} types in the manifest")
        rows = []
        for line in lines[1:]:
            cells = line.split(",")
            rows.append([parse_value(c, t) for c, t in zip(cells, types)])
        return Table(columns, list(types), rows)


@dataclass
class CliFile:
    fmt: str  # "csv" or "json"
    data: bytes
    json_ignore: list[str] = field(default_factory=list)


@dataclass
class Text:
    text: str


@dataclass
class Scalars:
    values: dict[str, Any]


def format_value(v: Any, typ: str) -> str:
    if typ == "Real":
        return repr(float(v))
    return str(int(v))


def parse_value(s: str, typ: str) -> Any:
    if typ == "Real":
        return float(s)
    return int(s)


def bits(x: float) -> bytes:
    return struct.pack("<d", float(x))


def same_number(a: Any, b: Any) -> bool:
    """Bit-identical as IEEE doubles (so -0.0 != 0.0 and NaN == NaN of the same payload);
    integers exactly."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, int) and isinstance(b, int):
        return a == b
    return bits(a) == bits(b)


# ---------------------------------------------------------------------------------------------
# Renames and intentional changes.


class Renames:
    """tests/golden/renames.json: {"fmu": {old: new}, "cli_columns": {old: new},
    "cli_args": {old_token: new_token}, "intentional": {key: reason}}.

    - fmu: FMU variable names (outputs, parameters, inputs), also used for the start values a
      case sets. A new name of null means the variable was removed on purpose.
    - cli_columns: CSV column names and JSON keys of the CLI's files (null: removed).
    - cli_args: whole command-line tokens of the CLI cases (subcommands, flags, values).
    - intentional: a difference in an item whose key is listed is reported, not failed.
      A key is a variable/column/JSON key name (old or new), "<case>/<name>",
      "<case>/<file>", "<case>/<file>/<name>", or a case name (everything in that case).
    """

    def __init__(self, data: dict | None = None):
        data = data or {}
        self.fmu: dict[str, str | None] = dict(data.get("fmu", {}))
        self.cli_columns: dict[str, str | None] = dict(data.get("cli_columns", {}))
        self.cli_args: dict[str, str] = dict(data.get("cli_args", {}))
        self.intentional: dict[str, str] = dict(data.get("intentional", {}))

    @staticmethod
    def load(path: Path | str | None) -> "Renames":
        if path is None or not Path(path).is_file():
            return Renames()
        with open(path, encoding="utf-8") as f:
            return Renames(json.load(f))

    def fmu_name(self, old: str) -> str | None:
        return self.fmu.get(old, old)

    def cli_column(self, old: str) -> str | None:
        return self.cli_columns.get(old, old)

    def reason(self, case: str, artefact: str, *names: str | None) -> str | None:
        keys = [case, f"{case}/{artefact}"]
        for n in names:
            if n:
                keys += [n, f"{case}/{n}", f"{case}/{artefact}/{n}"]
        for k in keys:
            if k in self.intentional:
                return self.intentional[k]
        return None


IDENTITY = Renames()

# ---------------------------------------------------------------------------------------------
# Running the cases.


class FmuUnderTest:
    """One FMU: its model description and one extracted copy (removed by close())."""

    def __init__(self, fmu_path: str | os.PathLike):
        from fmpy import extract, read_model_description

        self.path = str(fmu_path)
        self.md = read_model_description(self.path)
        self.unzipdir = extract(self.path)
        self.vars = {v.name: v for v in self.md.modelVariables}

    def close(self) -> None:
        if self.unzipdir and os.path.isdir(self.unzipdir):
            shutil.rmtree(self.unzipdir, ignore_errors=True)
        self.unzipdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def output_names(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def readable_names(self) -> list[str]:
        return [v.name for v in self.md.modelVariables
                if v.name != "time" and v.type in ("Real", "Integer", "Enumeration", "Boolean")]

    def typed_start_values(self, start_values: dict[str, Any], renames: Renames) -> dict[str, Any]:
        out = {}
        for old, value in start_values.items():
            new = renames.fmu_name(old)
            if new is None:
                raise ValueError(f"start value {old!r} of a case names a variable renamed to null (removed)")
            var = self.vars.get(new)
            if var is None:
                raise ValueError(f"start value {old!r} (-> {new!r}): no such variable in {self.path}")
            out[new] = float(value) if var.type == "Real" else (bool(value) if var.type == "Boolean" else int(value))
        return out

    def new_slave(self, instance_name: str):
        from fmpy.fmi2 import FMU2Slave

        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        s.instantiate(loggingOn=False)
        return s

    def set_values(self, slave, values: dict[str, Any]) -> None:
        for name, value in values.items():
            var = self.vars[name]
            if var.type == "Real":
                slave.setReal([var.valueReference], [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                slave.setInteger([var.valueReference], [int(value)])
            elif var.type == "Boolean":
                slave.setBoolean([var.valueReference], [bool(value)])
            else:
                raise TypeError(f"cannot set {name} of type {var.type}")

    def read(self, slave, names: list[str]) -> tuple[list[str], list[Any]]:
        """Values of `names`, grouped by type in one get call each; returns (types, values)."""
        by_type: dict[str, list[str]] = {}
        for n in names:
            t = self.vars[n].type
            by_type.setdefault("Integer" if t == "Enumeration" else t, []).append(n)
        got: dict[str, Any] = {}
        for t, ns in by_type.items():
            vrs = [self.vars[n].valueReference for n in ns]
            if t == "Real":
                vals = [float(x) for x in slave.getReal(vrs)]
            elif t == "Integer":
                vals = [int(x) for x in slave.getInteger(vrs)]
            else:
                vals = [int(bool(x)) for x in slave.getBoolean(vrs)]
            got.update(zip(ns, vals))
        types = [column_type(self.vars[n].type) for n in names]
        return types, [got[n] for n in names]


def column_type(fmi_type: str) -> str:
    return {"Enumeration": "Integer"}.get(fmi_type, fmi_type)


def _names_to_record(fmu: FmuUnderTest, golden_columns: list[str] | None, renames: Renames,
                     base: list[str]) -> list[str]:
    """`base` (the FMU's own list) plus the new names of the golden columns, where they exist,
    in the FMU's declaration order."""
    wanted = set(base)
    for old in golden_columns or []:
        new = renames.fmu_name(old)
        if new is not None and new in fmu.vars:
            wanted.add(new)
    wanted.discard("time")
    return [n for n in fmu.vars if n in wanted]


def run_fmu_simulate(case: dict, fmu: FmuUnderTest, renames: Renames,
                     golden: dict[str, Table] | None = None) -> dict[str, Any]:
    from fmpy import simulate_fmu

    sv = fmu.typed_start_values(case["start_values"], renames)
    g_trace = golden.get("trace.csv") if golden else None
    g_init = golden.get("after_init.csv") if golden else None
    names = _names_to_record(fmu, g_trace.columns if g_trace else None, renames, fmu.output_names())
    res = simulate_fmu(fmu.unzipdir, model_description=fmu.md, fmi_type="CoSimulation",
                       start_time=0.0, stop_time=case["stop_time"], output_interval=case["output_interval"],
                       start_values=sv, output=names, validate=True)
    cols = list(res.dtype.names)
    types = ["Real" if c == "time" else column_type(fmu.vars[c].type) for c in cols]
    rows = [[(float(r[c]) if t == "Real" else int(r[c])) for c, t in zip(cols, types)] for r in res]
    trace = Table(cols, types, rows)

    # Every readable variable right after fmi2ExitInitializationMode (parameters as the FMU
    # holds them, inputs, outputs at t = 0).
    init_names = _names_to_record(fmu, g_init.columns if g_init else None, renames, fmu.readable_names())
    s = fmu.new_slave("golden_init")
    try:
        fmu.set_values(s, sv)
        s.setupExperiment(startTime=0.0, stopTime=case["stop_time"])
        s.enterInitializationMode()
        s.exitInitializationMode()
        t, v = fmu.read(s, init_names)
        s.terminate()
    finally:
        s.freeInstance()
    return {"trace.csv": trace, "after_init.csv": Table(init_names, t, [v])}


def check_expectations(case: dict, arts: dict[str, Any], renames: Renames = IDENTITY) -> list[str]:
    """The physical premise of a case (e.g. that contact is lost), so that a golden set that
    no longer exercises what it claims to is noticed when recording."""
    exp = case.get("expect")
    if not exp:
        return []
    trace: Table = arts["trace.csv"]
    problems = []

    def col(old):
        new = renames.fmu_name(old)
        return trace.column(new) if new in trace.columns else None

    losses, impacts, contact = col("contact_losses"), col("back_flank_impacts"), col("contact")
    if "contact_losses_min" in exp and (losses is None or losses[-1] < exp["contact_losses_min"]):
        problems.append(f"contact_losses = {losses and losses[-1]}, expected >= {exp['contact_losses_min']}")
    if "back_flank_impacts_min" in exp and (impacts is None or impacts[-1] < exp["back_flank_impacts_min"]):
        problems.append(f"back_flank_impacts = {impacts and impacts[-1]}, expected >= {exp['back_flank_impacts_min']}")
    if "contact_values" in exp and (contact is None or sorted(set(contact)) != exp["contact_values"]):
        problems.append(f"contact takes {contact and sorted(set(contact))}, expected {exp['contact_values']}")
    return problems


def run_fmu_state_round_trip(case: dict, fmu: FmuUnderTest, renames: Renames,
                             golden: dict[str, Table] | None = None) -> dict[str, Any]:
    sv = fmu.typed_start_values(case["start_values"], renames)
    h, n1, n2 = case["step"], case["steps_to_t1"], case["steps_t1_to_t2"]
    g_first = golden.get("first.csv") if golden else None
    names = _names_to_record(fmu, g_first.columns if g_first else None, renames, fmu.output_names())

    def trace(slave) -> Table:
        rows, types = [], None
        for k in range(n1, n1 + n2 + 1):
            if k > n1:
                slave.doStep(currentCommunicationPoint=(k - 1) * h, communicationStepSize=h)
            types, values = fmu.read(slave, names)
            rows.append([k * h] + values)
        return Table(["time"] + names, ["Real"] + types, rows)

    s = fmu.new_slave("golden_state")
    fresh = None
    try:
        fmu.set_values(s, sv)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for k in range(n1):
            s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        s.freeFMUstate(state)
        first = trace(s)
        restored_state = s.deSerializeFMUstate(blob)
        s.setFMUstate(restored_state)
        s.freeFMUstate(restored_state)
        restored = trace(s)

        fresh = fmu.new_slave("golden_state_fresh")
        st = fresh.deSerializeFMUstate(blob)
        fresh.setFMUstate(st)
        fresh.freeFMUstate(st)
        fresh_trace = trace(fresh)
    finally:
        s.freeInstance()
        if fresh is not None:
            fresh.freeInstance()
    return {
        "first.csv": first,
        "restored.csv": restored,
        "fresh_instance.csv": fresh_trace,
        "scalars.json": Scalars({"serialized_state_length": len(blob)}),
    }


def mask_timings(text: str) -> str:
    for pattern, repl in TIMING_MASKS:
        text = re.sub(pattern, repl, text)
    return text


def run_cli(case: dict, cli: str, renames: Renames, timeout: float = 600.0) -> dict[str, Any]:
    argv = [renames.cli_args.get(a, a) for a in case["argv"]]
    cli = os.path.abspath(cli)  # the CLI runs in a temporary working directory
    with tempfile.TemporaryDirectory(prefix="golden_cli_") as work:
        proc = subprocess.run([cli] + argv, cwd=work, capture_output=True, timeout=timeout)
        if proc.returncode != 0:
            raise RuntimeError(f"`gearpair {' '.join(argv)}` exited with {proc.returncode}:\n"
                               f"{proc.stderr.decode(errors='replace')[-3000:]}")
        arts: dict[str, Any] = {}
        for name, fmt in case["files"].items():
            p = Path(work) / name
            if not p.is_file():
                raise RuntimeError(f"`gearpair {' '.join(argv)}` did not write {name}")
            arts[name] = CliFile(fmt, p.read_bytes(), list(case.get("json_ignore", [])))
        if case.get("stdout"):
            arts["stdout.txt"] = Text(mask_timings(proc.stdout.decode()))
    return arts


def run_case(case: dict, fmu: FmuUnderTest | None, cli: str | None, renames: Renames = IDENTITY,
             golden: dict[str, Any] | None = None) -> dict[str, Any]:
    kind = case["kind"]
    if kind == "fmu_simulate":
        return run_fmu_simulate(case, fmu, renames, golden)
    if kind == "fmu_state_round_trip":
        return run_fmu_state_round_trip(case, fmu, renames, golden)
    if kind == "cli":
        return run_cli(case, cli, renames)
    raise ValueError(f"unknown case kind {kind!r}")


# ---------------------------------------------------------------------------------------------
# Storing and loading.


def artefact_bytes(a: Any) -> bytes:
    if isinstance(a, Table):
        return a.to_bytes()
    if isinstance(a, CliFile):
        return a.data
    if isinstance(a, Text):
        return a.text.encode()
    if isinstance(a, Scalars):
        return (json.dumps(a.values, indent=2, sort_keys=True) + "\n").encode()
    raise TypeError(type(a))


def artefact_entry(a: Any, data: bytes) -> dict[str, Any]:
    e: dict[str, Any] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    if isinstance(a, Table):
        e.update(type="table", columns=a.columns, types=a.types, rows=len(a.rows))
    elif isinstance(a, CliFile):
        e.update(type="cli_file", format=a.fmt)
        if a.fmt == "csv":
            e["columns"] = data.decode().split("\n", 1)[0].split(",")
            e["rows"] = data.count(b"\n") - 1
        if a.json_ignore and a.fmt == "json":
            e["json_ignore"] = a.json_ignore
    elif isinstance(a, Text):
        e.update(type="text", masks=TIMING_MASKS)
    elif isinstance(a, Scalars):
        e.update(type="scalars", names=sorted(a.values))
    return e


def load_artefacts(data_dir: Path, case_entry: dict) -> dict[str, Any]:
    out = {}
    for name, e in case_entry["artefacts"].items():
        raw = (data_dir / case_entry["name"] / name).read_bytes()
        t = e["type"]
        if t == "table":
            out[name] = Table.from_bytes(raw, e["types"])
        elif t == "cli_file":
            out[name] = CliFile(e["format"], raw, list(e.get("json_ignore", [])))
        elif t == "text":
            out[name] = Text(raw.decode())
        elif t == "scalars":
            out[name] = Scalars(json.loads(raw))
        else:
            raise ValueError(f"unknown artefact type {t!r} for {case_entry['name']}/{name}")
    return out


def load_manifest(data_dir: Path | str) -> dict:
    with open(Path(data_dir) / "manifest.json", encoding="utf-8") as f:
        m = json.load(f)
    if m.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"manifest format_version {m.get('format_version')} (this code reads {FORMAT_VERSION})")
    return m


# ---------------------------------------------------------------------------------------------
# Comparing.


@dataclass
class Finding:
    status: str  # "FAIL", "INTENTIONAL", "INFO"
    case: str
    artefact: str
    item: str
    message: str

    def line(self) -> str:
        where = "/".join(x for x in (self.case, self.artefact, self.item) if x)
        return f"[{self.status}] {where}: {self.message}"


@dataclass
class Report:
    findings: list[Finding] = field(default_factory=list)
    compared: dict[str, int] = field(default_factory=dict)  # case -> number of values compared
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def failures(self) -> list[Finding]:
        return [f for f in self.findings if f.status == "FAIL"]

    @property
    def ok(self) -> bool:
        return not self.failures

    def add(self, renames: Renames, case: str, artefact: str, item: str, message: str,
            names: tuple = (), status: str | None = None) -> None:
        if status is None:
            reason = renames.reason(case, artefact, item, *names)
            status = "FAIL" if reason is None else "INTENTIONAL"
            if reason is not None:
                message = f"{message} (marked intentional: {reason})"
        self.findings.append(Finding(status, case, artefact, item, message))

    def render(self, verbose: bool = False) -> str:
        lines = []
        for case, n in self.compared.items():
            fs = [f for f in self.findings if f.case == case]
            fails = sum(f.status == "FAIL" for f in fs)
            state = "FAIL" if fails else "ok"
            secs = self.seconds.get(case)
            lines.append(f"{state:>4}  {case:<32} {n:>9} values compared"
                         + (f"  ({secs:.2f} s)" if secs is not None else "")
                         + (f"  {fails} differences" if fails else ""))
            for f in fs:
                if verbose or f.status != "INFO":
                    lines.append("      " + f.line())
        total = sum(self.compared.values())
        n_int = sum(f.status == "INTENTIONAL" for f in self.findings)
        n_info = sum(f.status == "INFO" for f in self.findings)
        lines.append(f"golden set: {len(self.compared)} cases, {total} values, "
                     f"{len(self.failures)} failures, {n_int} intentional differences, {n_info} notes"
                     + ("" if verbose or not n_info else " (--verbose shows the notes)"))
        if not self.ok:
            lines.append("RESULT: FAIL")
        elif n_int:
            lines.append(f"RESULT: PASS (bit-identical except {n_int} differences marked intentional)")
        else:
            lines.append("RESULT: PASS (bit-identical)")
        return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v!r} ({v.hex()})"
    if isinstance(v, str) and _num(v) is not None and not v.lstrip("+-").isdigit():
        return f"{v!r} (= {float(v).hex()})"
    return repr(v)


def _num(s: str) -> float | None:
    try:
        return float(s)
    except ValueError:
        return None


def _abs_diff(a: Any, b: Any) -> float | None:
    try:
        fa, fb = float(a), float(b)
    except (TypeError, ValueError):
        return None
    if math.isfinite(fa) and math.isfinite(fb):
        return abs(fa - fb)
    return None


def compare_columns(report: Report, renames: Renames, case: str, artefact: str, name_map,
                    g_cols: list[str], g_rows: list[list[Any]], n_cols: list[str], n_rows: list[list[Any]],
                    equal, time_col: str | None = "time") -> int:
    """Column-wise comparison of two tables. name_map(old) -> new name (None = removed).
    Returns the number of values compared."""
    compared = 0
    if len(g_rows) != len(n_rows):
        report.add(renames, case, artefact, "<rows>",
                   f"{len(n_rows)} rows, golden has {len(g_rows)} (the common first {min(len(g_rows), len(n_rows))} are compared)")
    n_index = {c: j for j, c in enumerate(n_cols)}
    g_time = None
    if time_col and time_col in g_cols:
        g_time = [r[g_cols.index(time_col)] for r in g_rows]
    used = set()
    for gj, old in enumerate(g_cols):
        new = name_map(old)
        if new is None:
            report.add(renames, case, artefact, old, "removed on purpose (renamed to null)", status="INFO")
            continue
        if new not in n_index:
            report.add(renames, case, artefact, old,
                       "missing from the new results" + (f" (looked for {new!r})" if new != old else ""), names=(new,))
            continue
        used.add(new)
        nj = n_index[new]
        n = min(len(g_rows), len(n_rows))
        bad = [i for i in range(n) if not equal(g_rows[i][gj], n_rows[i][nj])]
        compared += n
        if bad:
            i = bad[0]
            diffs = [d for d in (_abs_diff(g_rows[k][gj], n_rows[k][nj]) for k in bad) if d is not None]
            if g_time is not None and time_col != old:
                at = f" (time {g_time[i]!r})"
            else:  # no time column (the CLI's long-format and summary CSVs): the row's first cells
                at = " (" + ",".join(str(x) for x in g_rows[i][:3]) + ", ...)" if len(g_rows[i]) > 3 else ""
            label = old if new == old else f"{old} -> {new}"
            report.add(renames, case, artefact, label,
                       f"{len(bad)} of {n} rows differ; first at row {i}{at}: golden {_fmt(g_rows[i][gj])}, "
                       f"new {_fmt(n_rows[i][nj])}"
                       + (f"; max |diff| = {max(diffs):.6g}" if diffs else ""),
                       names=(old, new))
    for c in n_cols:
        if c not in used:
            report.add(renames, case, artefact, c, "new column, not in the golden set", status="INFO")
    return compared


def compare_table(report, renames, case, artefact, g: Table, n: Table, name_map) -> int:
    return compare_columns(report, renames, case, artefact, name_map, g.columns, g.rows, n.columns, n.rows,
                           same_number)


def _csv_cell_equal(a: str, b: str) -> bool:
    if a == b:
        return True
    fa, fb = _num(a), _num(b)
    return fa is not None and fb is not None and same_number(fa, fb)


def compare_cli_csv(report, renames, case, artefact, g: bytes, n: bytes) -> int:
    g_rows = list(csv.reader(io.StringIO(g.decode())))
    n_rows = list(csv.reader(io.StringIO(n.decode())))
    if not g_rows or not n_rows:
        report.add(renames, case, artefact, "", "empty file")
        return 0
    return compare_columns(report, renames, case, artefact, renames.cli_column, g_rows[0], g_rows[1:],
                           n_rows[0], n_rows[1:], _csv_cell_equal, time_col="time")


def _drop(obj: Any, path: list[str]) -> None:
    if not path or not isinstance(obj, dict):
        return
    if len(path) == 1:
        obj.pop(path[0], None)
    else:
        _drop(obj.get(path[0]), path[1:])


def compare_json(report, renames, case, artefact, g: Any, n: Any, path: str = "") -> int:
    """Recursive; object keys through the cli_columns map; numbers bit for bit."""
    here = path or "<root>"
    leaf = path.rsplit(".", 1)[-1].split("[", 1)[0] if path else ""
    if isinstance(g, dict) and isinstance(n, dict):
        count = 0
        used = set()
        for k, gv in g.items():
            nk = renames.cli_column(k)
            p = f"{path}.{k}" if path else k
            if nk is None:
                report.add(renames, case, artefact, p, "removed on purpose (renamed to null)", status="INFO")
                continue
            if nk not in n:
                report.add(renames, case, artefact, p, "missing from the new file", names=(k, nk))
                continue
            used.add(nk)
            count += compare_json(report, renames, case, artefact, gv, n[nk], p)
        for k in n:
            if k not in used:
                report.add(renames, case, artefact, f"{path}.{k}" if path else k, "new key, not in the golden set",
                           status="INFO")
        return count
    if isinstance(g, list) and isinstance(n, list):
        if len(g) != len(n):
            report.add(renames, case, artefact, here, f"{len(n)} elements, golden has {len(g)}", names=(leaf,))
        count = 0
        # Report at most the first differing element of a list, not one line per element.
        before = len(report.findings)
        for i, (a, b) in enumerate(zip(g, n)):
            count += compare_json(report, renames, case, artefact, a, b, f"{path}[{i}]")
            if len(report.findings) > before + 5:
                report.add(renames, case, artefact, here, "further differences in this list not shown", names=(leaf,))
                break
        return count
    numeric = (int, float)
    if isinstance(g, numeric) and isinstance(n, numeric) and not isinstance(g, bool) and not isinstance(n, bool):
        if not same_number(g, n):
            d = _abs_diff(g, n)
            report.add(renames, case, artefact, here, f"golden {_fmt(g)}, new {_fmt(n)}"
                       + (f"; |diff| = {d:.6g}" if d is not None else ""), names=(leaf,))
        return 1
    if g != n:
        report.add(renames, case, artefact, here, f"golden {g!r}, new {n!r}", names=(leaf,))
    return 1


def compare_text(report, renames, case, artefact, g: str, n: str) -> int:
    gl, nl = g.splitlines(), n.splitlines()
    for i, (a, b) in enumerate(zip(gl, nl)):
        if a != b:
            report.add(renames, case, artefact, f"line {i + 1}", f"golden {a!r}, new {b!r}")
            return len(gl)
    if len(gl) != len(nl):
        report.add(renames, case, artefact, "<lines>", f"{len(nl)} lines, golden has {len(gl)}")
    return len(gl)


def compare_artefacts(report: Report, renames: Renames, case: str, golden: dict[str, Any],
                      new: dict[str, Any]) -> int:
    count = 0
    for name, g in golden.items():
        if name not in new:
            report.add(renames, case, name, "", "not produced by the new run")
            continue
        n = new[name]
        if isinstance(g, Table):
            count += compare_table(report, renames, case, name, g, n, renames.fmu_name)
        elif isinstance(g, CliFile):
            if g.fmt == "json":
                gj, nj = json.loads(g.data), json.loads(n.data)
                for p in g.json_ignore:
                    _drop(gj, p.split("."))
                    _drop(nj, p.split("."))
                count += compare_json(report, renames, case, name, gj, nj)
            elif g.data == n.data:
                count += max(g.data.count(b"\n") - 1, 0) * (g.data.split(b"\n", 1)[0].count(b",") + 1)
            else:
                count += compare_cli_csv(report, renames, case, name, g.data, n.data)
        elif isinstance(g, Text):
            count += compare_text(report, renames, case, name, g.text, n.text)
        elif isinstance(g, Scalars):
            for k, gv in g.values.items():
                nv = n.values.get(k)
                if nv is None or not same_number(gv, nv):
                    report.add(renames, case, name, k, f"golden {gv!r}, new {nv!r}")
                count += 1
    for name in new:
        if name not in golden:
            report.add(renames, case, name, "", "new file, not in the golden set", status="INFO")
    return count


def compare_round_trip_traces(report: Report, renames: Renames, case: str, new: dict[str, Any]) -> None:
    """The three traces of a state round trip must be identical among themselves."""
    first = new.get("first.csv")
    for other in ("restored.csv", "fresh_instance.csv"):
        o = new.get(other)
        if first is None or o is None:
            continue
        sub = Report()
        compare_table(sub, IDENTITY, case, other, first, o, lambda c: c)
        for f in sub.failures:
            report.add(renames, case, other, f.item, "differs from first.csv in the same run: " + f.message)


def compare_all(fmu_path: str | None, cli: str | None, data_dir: Path | str = DEFAULT_DATA,
                renames_path: Path | str | None = DEFAULT_RENAMES, only: list[str] | None = None,
                progress=None) -> Report:
    data_dir = Path(data_dir)
    manifest = load_manifest(data_dir)
    renames = Renames.load(renames_path)
    report = Report()
    cases = [c for c in manifest["cases"] if not only or c["name"] in only]
    if only:
        unknown = set(only) - {c["name"] for c in manifest["cases"]}
        if unknown:
            raise ValueError(f"no such case(s) in the golden set: {', '.join(sorted(unknown))}")
    fmu = FmuUnderTest(fmu_path) if any(c["case"]["kind"].startswith("fmu") for c in cases) else None
    try:
        for entry in cases:
            compare_case(report, renames, entry, data_dir, fmu, cli)
            if progress:
                progress(entry["name"], report)
    finally:
        if fmu is not None:
            fmu.close()
    return report


def compare_case(report: Report, renames: Renames, entry: dict, data_dir: Path, fmu: FmuUnderTest | None,
                 cli: str | None) -> None:
    name = entry["name"]
    golden = load_artefacts(data_dir, entry)
    t0 = time.perf_counter()
    try:
        new = run_case(entry["case"], fmu, cli, renames, golden)
    except Exception as e:  # a case that cannot run is a difference too
        report.compared[name] = 0
        report.add(renames, name, "", "", f"the case did not run: {type(e).__name__}: {e}")
        report.seconds[name] = time.perf_counter() - t0
        return
    report.seconds[name] = time.perf_counter() - t0
    report.compared[name] = compare_artefacts(report, renames, name, golden, new)
    if entry["case"]["kind"] == "fmu_state_round_trip":
        compare_round_trip_traces(report, renames, name, new)


def case_names(data_dir: Path | str = DEFAULT_DATA) -> list[str]:
    return [c["name"] for c in load_manifest(data_dir)["cases"]]
