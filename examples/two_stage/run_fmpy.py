"""The two-stage reducer with a plain fmpy master: two FMU2Slave instances, a fixed communication
step, the couplings written out below.

    python examples/two_stage/run_fmpy.py [--stop-time 0.5] [--out two_stage_fmpy.csv]

The stage parameters, the motor and the step come from OspSystemStructure.xml (one source for
all three forms). The master does what libcosim's fixed-step algorithm does, so that the three
forms give the same numbers:

- initialisation: start values set in the instantiated state; in initialisation mode
  N = simulators + functions = 3 Jacobi sweeps (set the coupled inputs, read the outputs,
  compute the coupled inputs from them), then the inputs are set once more before
  fmi2ExitInitializationMode;
- every step: set the coupled inputs (computed from the outputs at the previous communication
  point), fmi2DoStep on both stages over [t, t + h], read the outputs (Jacobi: both stages see
  each other's outputs one step late).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import two_stage as ts  # noqa: E402


class Stage:
    """One SpurGearPair instance addressed by variable names."""

    def __init__(self, unzipdir: str, md, name: str):
        from fmpy.fmi2 import FMU2Slave

        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.real_refs = [self.vars[n].valueReference for n in ts.REAL_VARIABLES]
        self.int_refs = [self.vars[n].valueReference for n in ts.INTEGER_VARIABLES]

    def set(self, values: dict[str, tuple[str, object]]) -> None:
        for name, (kind, value) in values.items():
            vr = [self.vars[name].valueReference]
            if kind == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif kind == "Integer":
                self.fmu.setInteger(vr, [int(value)])
            else:
                self.fmu.setBoolean(vr, [bool(value)])

    def set_inputs(self, inputs: dict[str, float]) -> None:
        # One call with every coupled input: the FMU restarts its integrator once per call.
        names = list(inputs)
        self.fmu.setReal([self.vars[n].valueReference for n in names], [inputs[n] for n in names])

    def read(self) -> dict[str, float]:
        out = dict(zip(ts.REAL_VARIABLES, self.fmu.getReal(self.real_refs)))
        out.update(zip(ts.INTEGER_VARIABLES, self.fmu.getInteger(self.int_refs)))
        return out


def couple(o1: dict, o2: dict, motor: tuple[float, float]) -> tuple[dict, dict]:
    """The coupled inputs of both stages from the outputs of both (OspSystemStructure.xml's
    connections, written out)."""
    offset, factor = motor
    u1 = {
        # the motor's torque-speed line on the pinion's total speed
        "drive_torque": offset + factor * o1["pinion_shaft_speed"],
        # mesh 2's torque on the intermediate shaft loads stage 1's gear
        "load_torque": o2["torque_reaction"],
    }
    u2 = {
        # pinion 2 turns with the shaft, i.e. with stage 1's gear
        "pinion_speed": o1["gear_shaft_speed"],
        # the shaft holds pinion 2 against mesh 2 (its frozen rotation stays at rest)
        "drive_torque": o2["torque_reaction"],
    }
    return u1, u2


def run(
    stop_time: float = 0.5,
    fmu_path: Path = ts.FMU_PATH,
    osp_path: Path = ts.OSP_FILE,
    overrides: dict[str, dict[str, tuple[str, object]]] | None = None,
    step: float | None = None,
) -> dict[str, np.ndarray]:
    """Runs the system; `overrides` replaces start values per stage ({"stage2": {"load_torque":
    ("Real", 25.0)}}), `step` the communication step of the system file."""
    import tempfile

    from fmpy import extract, read_model_description

    system = ts.osp_system(osp_path)
    h = system["step"] if step is None else step
    motor = system["motor"]
    md = read_model_description(str(fmu_path))
    with tempfile.TemporaryDirectory() as tmp:
        unzipdir = extract(str(fmu_path), unzipdir=tmp)
        stages = [Stage(unzipdir, md, name) for name in ts.STAGES]
        try:
            for stage, name in zip(stages, ts.STAGES):
                values = dict(system["simulators"][name])
                values.update((overrides or {}).get(name, {}))
                stage.set(values)
            s1, s2 = stages
            for s in stages:
                s.fmu.setupExperiment(startTime=0.0)
                s.fmu.enterInitializationMode()
            u1 = u2 = None
            for _ in range(len(stages) + 1):  # two simulators + one function (the motor)
                if u1 is not None:
                    s1.set_inputs(u1)
                    s2.set_inputs(u2)
                u1, u2 = couple(s1.read(), s2.read(), motor)
            s1.set_inputs(u1)
            s2.set_inputs(u2)
            for s in stages:
                s.fmu.exitInitializationMode()
            u1, u2 = couple(s1.read(), s2.read(), motor)

            n = round(stop_time / h)
            # libcosim counts time in integer nanoseconds and converts t = ns / 1e9 and
            # h = t_next - t; the same doubles here keep the two masters bit-comparable.
            step_ns = round(h * 1e9)
            rec = {f"{s}.{v}": np.empty(n) for s in ts.STAGES for v in ts.VARIABLES}
            times = np.empty(n)
            for k in range(n):
                s1.set_inputs(u1)
                s2.set_inputs(u2)
                t, t_next = (k * step_ns) / 1e9, ((k + 1) * step_ns) / 1e9
                s1.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
                s2.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
                o1, o2 = s1.read(), s2.read()
                times[k] = t_next
                for name, o in (("stage1", o1), ("stage2", o2)):
                    for v in ts.VARIABLES:
                        rec[f"{name}.{v}"][k] = o[v]
                u1, u2 = couple(o1, o2, motor)
            for s in stages:
                s.fmu.terminate()
        finally:
            for s in stages:
                s.fmu.freeInstance()
    rec["time"] = times
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop-time", type=float, default=0.5, help="s (default 0.5)")
    ap.add_argument("--fmu", type=Path, default=ts.FMU_PATH)
    ap.add_argument("--out", type=Path, default=Path("two_stage_fmpy.csv"))
    a = ap.parse_args(argv)
    if not a.fmu.is_file():
        raise SystemExit(f"{a.fmu} does not exist: build it with `cargo run --release -p fmu-build`")
    result = run(a.stop_time, a.fmu)
    ts.write_csv(result, a.out)
    print(f"wrote {a.out}: {len(result['time'])} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
