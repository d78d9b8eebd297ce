"""The two-stage reducer with a plain fmpy master: one FMU2Slave per simulator of
OspSystemStructure.xml, a fixed communication step, the system file's connections.

    python examples/two_stage/run_fmpy.py [--stop-time 0.5] [--step 5e-5] [--out two_stage_fmpy.csv]

Simulators, start values, connections and the step come from OspSystemStructure.xml (one
source for all three forms). The master does what libcosim's fixed-step algorithm does, so
that the three forms give the same numbers:

- initialisation: start values set in the instantiated state; in initialisation mode
  N = number of simulators Jacobi sweeps (set the connected inputs, read the outputs,
  compute the connected inputs from them; the first sweep has nothing to set yet), then the
  inputs are set once more before fmi2ExitInitializationMode;
- every step: set the connected inputs (from the outputs at the previous communication
  point, one fmi2SetReal call per simulator), fmi2DoStep on every simulator over [t, t + h],
  read the outputs (Jacobi: every simulator sees the others' outputs one step late — the
  shafts, which have no state, pass the bodies' angles on as torques one step later still).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import two_stage as ts  # noqa: E402


class Instance:
    """One FMU instance addressed by variable names."""

    def __init__(self, unzipdir: str, md, name: str):
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        recorded = [v for v in md.modelVariables
                    if v.causality in ("input", "output") and v.type in ("Real", "Integer")]
        self.real_names = [v.name for v in recorded if v.type == "Real"]
        self.int_names = [v.name for v in recorded if v.type == "Integer"]
        self.real_refs = [v.valueReference for v in recorded if v.type == "Real"]
        self.int_refs = [v.valueReference for v in recorded if v.type == "Integer"]

    def set_start(self, values: dict[str, tuple[str, object]]) -> None:
        for name, (kind, value) in values.items():
            vr = [self.vars[name].valueReference]
            if kind == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif kind == "Integer":
                self.fmu.setInteger(vr, [int(value)])
            else:
                self.fmu.setBoolean(vr, [bool(value)])

    def set_inputs(self, inputs: dict[str, float]) -> None:
        # One call with every connected input, as libcosim makes (the gear pair restarts its
        # integrator once per call).
        if inputs:
            names = list(inputs)
            self.fmu.setReal([self.vars[n].valueReference for n in names], [inputs[n] for n in names])

    def read(self) -> dict[str, float]:
        out = dict(zip(self.real_names, self.fmu.getReal(self.real_refs)))
        if self.int_refs:
            out.update(zip(self.int_names, self.fmu.getInteger(self.int_refs)))
        return out


def couple(system: ts.System, outputs: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """The connected inputs of every simulator from the outputs of all."""
    inputs: dict[str, dict[str, float]] = {name: {} for name in system.simulators}
    for src, out, dst, inp in system.connections:
        inputs[dst][inp] = outputs[src][out]
    return inputs


def run(stop_time: float = 0.5, osp_path: Path = ts.OSP_FILE,
        overrides: dict[str, dict[str, tuple[str, object]]] | None = None,
        step: float | None = None,
        driven: Callable[[float], dict[str, dict[str, float]]] | None = None) -> dict[str, np.ndarray]:
    """Runs the system; `overrides` replaces start values per simulator ({"load":
    {"quadratic_coefficient": ("Real", 0.01)}}), `step` the communication step of the file.
    `driven(t)` gives inputs that no connection feeds ({"motor": {"speed_setpoint": w}}), set
    with the connected ones before the step from t (the run-up's ramp; libcosim would need a
    scenario for it)."""
    from fmpy import extract, read_model_description

    system = ts.osp_system(osp_path)
    h = system.step if step is None else step
    with tempfile.TemporaryDirectory() as tmp:
        unpacked = {}  # each FMU is extracted once and instantiated per simulator
        for sim in system.simulators.values():
            if sim.source not in unpacked:
                unpacked[sim.source] = (extract(str(sim.source), unzipdir=f"{tmp}/{len(unpacked)}"),
                                        read_model_description(str(sim.source)))
        instances: dict[str, Instance] = {}
        try:
            for sim in system.simulators.values():
                instances[sim.name] = Instance(*unpacked[sim.source], sim.name)
                values = dict(sim.values)
                values.update((overrides or {}).get(sim.name, {}))
                instances[sim.name].set_start(values)
            every = list(instances.values())
            for s in every:
                s.fmu.setupExperiment(startTime=0.0)
                s.fmu.enterInitializationMode()
            u = None
            for _ in range(len(every)):
                if u is not None:
                    for s in every:
                        s.set_inputs(u[s.name])
                u = couple(system, {s.name: s.read() for s in every})
            for s in every:
                s.set_inputs(u[s.name])
            for s in every:
                s.fmu.exitInitializationMode()
            u = couple(system, {s.name: s.read() for s in every})

            n = round(stop_time / h)
            # libcosim counts time in integer nanoseconds and converts t = ns / 1e9 and
            # h = t_next - t; the same doubles here keep the two masters bit-comparable.
            step_ns = round(h * 1e9)
            rec = {name: np.empty(n) for name in ts.recorded(system)}
            for k in range(n):
                t, t_next = (k * step_ns) / 1e9, ((k + 1) * step_ns) / 1e9
                if driven is not None:
                    for name, values in driven(t).items():
                        u[name].update(values)
                for s in every:
                    s.set_inputs(u[s.name])
                for s in every:
                    s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
                outputs = {s.name: s.read() for s in every}
                rec["time"][k] = t_next
                for name, o in outputs.items():
                    for v, x in o.items():
                        rec[f"{name}.{v}"][k] = x
                u = couple(system, outputs)
            for s in every:
                s.fmu.terminate()
        finally:
            for s in instances.values():
                s.fmu.freeInstance()
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop-time", type=float, default=0.5, help="s (default 0.5)")
    ap.add_argument("--step", type=float, help="communication step, s (default: the system file's)")
    ap.add_argument("--osp", type=Path, default=ts.OSP_FILE, help="OspSystemStructure.xml")
    ap.add_argument("--out", type=Path, default=Path("two_stage_fmpy.csv"))
    a = ap.parse_args(argv)
    for sim in ts.osp_system(a.osp).simulators.values():
        if not sim.source.is_file():
            raise SystemExit(f"{sim.source} does not exist: build it with `cargo run --release -p fmu-build`")
    result = run(a.stop_time, a.osp, step=a.step)
    ts.write_csv(result, a.out)
    print(f"wrote {a.out}: {len(result['time'])} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
