"""Cost of one fmi2DoStep of Motor.fmu and Load.fmu through fmpy's FMU2Slave (the real binaries,
h = 1e-4 s, the input set before every step as a master does), and of one communication step
of the Jacobi loop Motor - TorsionalShaft - Load of tests/python/test_drivetrain_coupling.py.
Prints the median over repeated batches; the in-process cost of the models alone is
`cargo bench --bench components`.

    .venv/bin/python bench/component_dostep.py [--batches 11] [--steps 5000]
"""
import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

REPO = Path(__file__).resolve().parent.parent
H = 1e-4


class Slave:
    def __init__(self, name: str, unzip_root: str, start: dict):
        path = str(REPO / "target" / "fmu" / f"{name}.fmu")
        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=f"{unzip_root}/{name}"),
                             modelIdentifier=name, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        for n, x in start.items():
            if types[n] == "Integer":
                self.fmu.setInteger([self.vr[n]], [int(x)])
            else:
                self.fmu.setReal([self.vr[n]], [float(x)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def per_step(run, batches: int, steps: int) -> float:
    """Median over batches of the wall time per step (µs)."""
    times = []
    for _ in range(batches):
        t0 = time.perf_counter()
        run(steps)
        times.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(times)


def single(name: str, start: dict, torque: float, root: str, batches: int, steps: int) -> float:
    s = Slave(name, root, start)
    vr = [s.vr["shaft_torque"]]

    def run(n):
        for _ in range(n):
            s.fmu.setReal(vr, [torque])
            s.fmu.doStep(currentCommunicationPoint=s.t, communicationStepSize=H)
            s.t += H

    try:
        return per_step(run, batches, steps)
    finally:
        s.free()


def coupled(root: str, batches: int, steps: int) -> float:
    m = Slave("Motor", root, {"droop_gain": 0.0, "inertia": 0.01, "initial_angle": 0.01})
    sh = Slave("TorsionalShaft", root, {"stiffness": 5000.0, "damping": 0.65})
    ld = Slave("Load", root, {"load_law": 1, "linear_coefficient": 0.0, "inertia": 0.05})
    ends = [sh.vr[n] for n in ("angle_a", "speed_a", "angle_b", "speed_b")]
    torques = [sh.vr["torque_a"], sh.vr["torque_b"]]
    m_motion = [m.vr["angle"], m.vr["speed"]]
    ld_motion = [ld.vr["angle"], ld.vr["speed"]]

    def run(n):
        for _ in range(n):
            sh.fmu.setReal(ends, m.fmu.getReal(m_motion) + ld.fmu.getReal(ld_motion))
            ta, tb = sh.fmu.getReal(torques)
            m.fmu.setReal([m.vr["shaft_torque"]], [ta])
            ld.fmu.setReal([ld.vr["shaft_torque"]], [tb])
            for s in (m, sh, ld):
                s.fmu.doStep(currentCommunicationPoint=s.t, communicationStepSize=H)
                s.t += H

    try:
        return per_step(run, batches, steps)
    finally:
        for s in (m, sh, ld):
            s.free()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", type=int, default=11)
    ap.add_argument("--steps", type=int, default=5000)
    args = ap.parse_args()
    root = tempfile.mkdtemp()
    try:
        cases = [
            ("Motor", "droop", {"torque_law": 0, "speed_setpoint": 157.0, "initial_speed": 147.0}, -10.0),
            ("Motor", "dc_motor, L = 5 mH", {"torque_law": 1, "initial_speed": 150.0, "initial_current": 20.0}, -10.0),
            ("Load", "fan, spinning", {"load_law": 2, "initial_speed": 100.0}, 15.0),
        ]
        for name, what, start, torque in cases:
            us = single(name, start, torque, f"{root}/{name}-{len(what)}", args.batches, args.steps)
            print(f"{name} ({what}): setReal + doStep {us:.2f} us (median of {args.batches} x {args.steps})")
        us = coupled(f"{root}/coupled", args.batches, args.steps)
        print(f"Jacobi loop Motor - TorsionalShaft - Load: {us:.2f} us per communication step "
              f"(3 doStep, 3 getReal, 3 setReal)")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
