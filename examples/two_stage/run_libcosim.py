"""Runs the two-stage reducer in libcosim (libcosimpy) from the OSP system structure or from the
SSP package, and writes every input and output of every simulator to a CSV file.

    python examples/two_stage/run_libcosim.py osp [--stop-time 0.5] [--out two_stage_osp.csv]
    python examples/two_stage/run_libcosim.py ssp [--ssp target/two_stage/TwoStageReducer.ssp]

The SSP package is made by `python examples/two_stage/build_ssp.py`. libcosim aborts the whole
process when an FMU returns an error, so scripts and tests run this in a subprocess. libcosim's
FMI Library may print a harmless error about missing start attributes of some variables.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import two_stage as ts  # noqa: E402


def run(kind: str, path: Path, stop_time: float, system: ts.System) -> dict[str, np.ndarray]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    if kind == "osp":
        execution = CosimExecution.from_osp_config_file(str(path))
    else:
        # The SSD's DefaultExperiment carries the OSP fixed-step annotation (the base step).
        execution = CosimExecution.from_ssp_file(str(path))
    if execution is None:
        raise SystemExit(f"libcosim could not load {path}")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)

    plan = []  # per simulator: index, (names, refs) of its Reals and of its Integers
    for sim in system.simulators.values():
        index = execution.slave_index_from_instance_name(sim.name)
        by_name = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        iface = ts.interface(sim.source)
        reals = [n for n, kind, _ in iface if kind == "Real"]
        ints = [n for n, kind, _ in iface if kind == "Integer"]
        plan.append((sim.name, index, reals, [by_name[n] for n in reals], ints, [by_name[n] for n in ints]))
    steps = round(stop_time / system.step)
    out = {name: np.empty(steps) for name in ts.recorded(system)}
    for k in range(steps):
        if not execution.step():
            raise SystemExit(f"libcosim step failed at t = {execution.status().current_time} ns")
        # ns / 1e9 is the double libcosim itself passes to fmi2DoStep
        out["time"][k] = execution.status().current_time / 1e9
        for name, index, reals, real_refs, ints, int_refs in plan:
            for n, v in zip(reals, observer.last_real_values(index, real_refs)):
                out[f"{name}.{n}"][k] = v
            if ints:
                for n, v in zip(ints, observer.last_integer_values(index, int_refs)):
                    out[f"{name}.{n}"][k] = v
    # The base step is checked: a result on another grid would not be comparable.
    if not np.allclose(np.diff(out["time"]), system.step, rtol=1e-9, atol=0):
        raise SystemExit(f"libcosim did not step with {system.step} s")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("kind", choices=("osp", "ssp"))
    ap.add_argument("--osp", type=Path, default=ts.OSP_FILE, help="OspSystemStructure.xml")
    ap.add_argument("--ssp", type=Path, default=ts.SSP_PATH, help="the .ssp package")
    ap.add_argument("--stop-time", type=float, default=0.5, help="s (default 0.5)")
    ap.add_argument("--out", type=Path, help="CSV to write (default two_stage_<kind>.csv)")
    a = ap.parse_args(argv)
    path = a.osp if a.kind == "osp" else a.ssp
    if not path.is_file():
        hint = " (build it: python examples/two_stage/build_ssp.py)" if a.kind == "ssp" else ""
        raise SystemExit(f"{path} does not exist{hint}")
    # The SSP package is generated from the system file: its simulators and step are these.
    system = ts.osp_system(a.osp)
    result = run(a.kind, path, a.stop_time, system)
    out = a.out or Path(f"two_stage_{a.kind}.csv")
    ts.write_csv(result, out)
    print(f"wrote {out}: {len(result['time'])} steps of {system.step} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
