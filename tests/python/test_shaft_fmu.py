"""TorsionalShaft.fmu, the second model on the FMI layer: validated like SpurGearPair.fmu
(fmpy validate_fmu, fmutool -check), run in fmpy and libcosim against its closed form, and
coupled between two inertias by a small fmpy master whose oscillation frequency must be the
two-inertia natural frequency."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SHAFT_FMU = Path(os.environ.get("SHAFT_FMU", REPO / "target" / "fmu" / "TorsionalShaft.fmu"))
RUNNER = Path(__file__).with_name("libcosim_runner.py")
OUTPUTS = ["torque_a", "torque_b", "twist", "energy_elastic"]


@pytest.fixture(scope="module")
def shaft_path() -> str:
    if not SHAFT_FMU.is_file():
        pytest.fail(
            f"{SHAFT_FMU} does not exist: build it with `cargo run --release -p fmu-build`",
            pytrace=False,
        )
    return str(SHAFT_FMU)


def closed_form(k, c, angle_a, speed_a, angle_b, speed_b):
    torque_a = -(k * (angle_a - angle_b) + c * (speed_a - speed_b))
    twist = angle_a - angle_b
    return {"torque_a": torque_a, "torque_b": -torque_a, "twist": twist, "energy_elastic": 0.5 * k * twist**2}


def test_fmpy_validate_fmu_finds_no_problems(shaft_path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(shaft_path)
    assert problems == [], "fmpy validate_fmu:\n" + "\n".join(problems)


def test_fmutool_check_is_clean(shaft_path, fmutool):
    proc = subprocess.run([fmutool, "-input", shaft_path, "-check"], capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"fmutool -check exited {proc.returncode}:\n{log[-4000:]}"
    assert "seems to be compliant with FMI-2.0" in log and "No semantic error" in log, log[-4000:]


def test_fmpy_run_gives_the_spring_damper_law(shaft_path):
    from fmpy import simulate_fmu

    start = {"stiffness": 2500.0, "damping": 2.0, "angle_a": 0.03, "speed_a": 12.0, "angle_b": -0.01, "speed_b": 10.0}
    res = simulate_fmu(shaft_path, fmi_type="CoSimulation", stop_time=0.01, output_interval=1e-3,
                       start_values=start, output=OUTPUTS)
    expected = closed_form(2500.0, 2.0, 0.03, 12.0, -0.01, 10.0)
    for name in OUTPUTS:
        assert np.allclose(res[name], expected[name], rtol=1e-14, atol=0), (name, res[name][:3], expected[name])
    assert expected["torque_a"] == pytest.approx(-104.0)


def test_libcosim_run_gives_the_spring_damper_law(shaft_path, tmp_path):
    start = {"stiffness": 4000.0, "damping": 0.5, "angle_a": 0.02, "speed_a": 3.0, "angle_b": 0.0, "speed_b": 1.0}
    out = tmp_path / "shaft.json"
    config = {"start_values": start, "step_ns": 100_000, "steps": 50, "outputs": OUTPUTS}
    proc = subprocess.run([sys.executable, str(RUNNER), shaft_path, str(out), json.dumps(config)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"libcosim failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    res = json.loads(out.read_text())
    assert len(res["time_ns"]) == 50 and res["time_ns"][-1] == 50 * 100_000
    expected = closed_form(4000.0, 0.5, 0.02, 3.0, 0.0, 1.0)
    for name in OUTPUTS:
        assert np.allclose(res["outputs"][name], expected[name], rtol=1e-14, atol=0), name


def test_two_inertias_coupled_by_the_fmu_oscillate_at_the_natural_frequency(shaft_path, tmp_path):
    """A master integrates two free inertias J1, J2 (symplectic Euler, step 1e-5 s) and
    exchanges angles, speeds and torques with the FMU every step: the twist must oscillate at
    f = sqrt(k (1/J1 + 1/J2)) / 2π (undamped), and the total angular momentum must stay at
    its initial value (the torques are equal and opposite)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    k, j1, j2 = 5000.0, 0.02, 0.05
    md = read_model_description(shaft_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(shaft_path, unzipdir=str(tmp_path / "shaft"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="shaft")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["stiffness"], vr["damping"]], [k, 0.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h, n = 1e-5, 20_000  # 0.2 s: about 18 periods
    th = [0.01, 0.0]
    om = [0.0, 0.0]
    twist = np.empty(n)
    momentum0 = j1 * om[0] + j2 * om[1]
    momentum_error = 0.0
    t = 0.0
    for i in range(n):
        fmu.setReal([vr["angle_a"], vr["speed_a"], vr["angle_b"], vr["speed_b"]], [th[0], om[0], th[1], om[1]])
        ta, tb = fmu.getReal([vr["torque_a"], vr["torque_b"]])
        om[0] += h * ta / j1
        om[1] += h * tb / j2
        th[0] += h * om[0]
        th[1] += h * om[1]
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        twist[i] = th[0] - th[1]
        momentum_error = max(momentum_error, abs(j1 * om[0] + j2 * om[1] - momentum0))
    fmu.terminate()
    fmu.freeInstance()

    f_expected = math.sqrt(k * (1 / j1 + 1 / j2)) / (2 * math.pi)
    # Frequency from the upward zero crossings of the twist about its mean.
    x = twist - twist.mean()
    ups = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    times = (ups + (-x[ups] / (x[ups + 1] - x[ups]))) * h
    f_measured = (len(times) - 1) / (times[-1] - times[0])
    assert f_measured == pytest.approx(f_expected, rel=2e-3), (f_measured, f_expected)
    assert momentum_error < 1e-12
