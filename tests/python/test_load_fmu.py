"""Load.fmu, a drivetrain component on the FMI layer: validated like SpurGearPair.fmu (fmpy
validate_fmu, fmutool -check), its spin-down against the closed forms of the fan, viscous and
constant laws in fmpy and libcosim, state round trips, reset and refused bad values through
the real binary."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from components import Component, component_path

RUNNER = Path(__file__).with_name("libcosim_runner.py")


@pytest.fixture(scope="module")
def load_path() -> str:
    return component_path("Load")


@pytest.fixture(scope="module")
def load_dir(load_path, tmp_path_factory) -> str:
    from fmpy import extract

    return extract(load_path, unzipdir=str(tmp_path_factory.mktemp("Load")))


def crossing_time(t: np.ndarray, w: np.ndarray, level: float) -> float:
    """First time the decreasing speed w falls to `level`, by linear interpolation."""
    k = int(np.nonzero(w <= level)[0][0])
    return float(t[k - 1] + (w[k - 1] - level) / (w[k - 1] - w[k]) * (t[k] - t[k - 1]))


def test_fmpy_validate_fmu_finds_no_problems(load_path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(load_path)
    assert problems == [], "fmpy validate_fmu:\n" + "\n".join(problems)


def test_fmutool_check_is_clean(load_path, fmutool):
    proc = subprocess.run([fmutool, "-input", load_path, "-check"], capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"fmutool -check exited {proc.returncode}:\n{log[-4000:]}"
    assert "seems to be compliant with FMI-2.0" in log and "No semantic error" in log, log[-4000:]


def test_fan_spin_down_time_is_the_closed_form(load_path):
    """ω(t) = ω0 / (1 + c2 ω0 t / J): half speed after J / (c2 ω0), a quarter after 3 J / (c2 ω0);
    the angle (J / c2) ln(1 + c2 ω0 t / J). Linear interpolation between samples 1e-4 s apart
    errs by ~h² ω'' / (8 ω') ≈ 1e-9 s here, far inside the 1e-7 relative asked."""
    from fmpy import simulate_fmu

    j, c2, w0 = 0.05, 1.5e-3, 200.0
    res = simulate_fmu(load_path, fmi_type="CoSimulation", stop_time=1.0, output_interval=1e-4,
                       start_values={"load_law": 2, "inertia": j, "quadratic_coefficient": c2, "initial_speed": w0},
                       output=["speed", "angle", "load_torque", "power"])
    t, w = res["time"], res["speed"]
    t_half = j / (c2 * w0)
    assert crossing_time(t, w, w0 / 2) == pytest.approx(t_half, rel=1e-7)
    assert crossing_time(t, w, w0 / 4) == pytest.approx(3 * t_half, rel=1e-7)
    exact = w0 / (1 + c2 * w0 * t / j)
    assert np.allclose(w, exact, rtol=1e-9, atol=0)
    assert np.allclose(res["angle"], j / c2 * np.log1p(c2 * w0 * t / j), rtol=1e-9, atol=1e-12)
    assert np.allclose(res["load_torque"], c2 * w**2, rtol=1e-14, atol=0)
    assert np.allclose(res["power"], c2 * w**3, rtol=1e-14, atol=0)


def test_linear_spin_down_is_exponential(load_path):
    from fmpy import simulate_fmu

    j, c1, w0 = 0.05, 0.1, 120.0
    res = simulate_fmu(load_path, fmi_type="CoSimulation", stop_time=2.0, output_interval=1e-4,
                       start_values={"load_law": 1, "inertia": j, "linear_coefficient": c1, "initial_speed": w0},
                       output=["speed", "angle"])
    t, w = res["time"], res["speed"]
    assert crossing_time(t, w, w0 / 2) == pytest.approx(j * math.log(2) / c1, rel=1e-7)
    assert np.allclose(w, w0 * np.exp(-c1 * t / j), rtol=1e-9, atol=1e-12)
    assert np.allclose(res["angle"], w0 * j / c1 * -np.expm1(-c1 * t / j), rtol=1e-9, atol=1e-12)


def test_constant_law_stops_at_the_closed_form_time_and_holds(load_path, load_dir):
    """From ω0 with T_s = 0: ω = ω0 − T0 t / J until J ω0 / T0 = 0.25 s, then 0 (a step of
    0.1 s spans the stop; the load is held, not reversed)."""
    ld = Component(load_path, load_dir, "load-const",
                   {"load_law": 0, "inertia": 0.05, "constant_torque": 2.0, "initial_speed": 10.0})
    speeds = []
    for _ in range(5):
        ld.step(0.1)
        speeds.append(ld.get("speed")[0])
    assert speeds[0] == pytest.approx(10.0 - 40.0 * 0.1, rel=1e-13)
    assert speeds[1] == pytest.approx(10.0 - 40.0 * 0.2, rel=1e-13)
    assert speeds[2:] == [0.0, 0.0, 0.0]
    assert ld.get("angle")[0] == pytest.approx(10.0 * 0.25 / 2, rel=1e-12)
    # Held against 1.5 N·m < T0; breaks away at 3 N·m with (3 − 2) / J = 20 rad/s².
    ld.set(shaft_torque=1.5)
    ld.step(0.1)
    assert ld.get("speed", "load_torque", "acceleration") == [0.0, 1.5, 0.0]
    ld.set(shaft_torque=3.0)
    assert ld.get("acceleration")[0] == pytest.approx(20.0, rel=1e-14)
    ld.step(0.1)
    assert ld.get("speed")[0] == pytest.approx(2.0, rel=1e-12)
    ld.free()


def test_libcosim_run_gives_the_fan_spin_down(load_path, tmp_path):
    j, c2, w0 = 0.05, 1.5e-3, 200.0
    start = {"load_law": 2, "inertia": j, "quadratic_coefficient": c2, "initial_speed": w0}
    out = tmp_path / "load.json"
    config = {"start_values": start, "step_ns": 1_000_000, "steps": 400, "outputs": ["speed"]}
    proc = subprocess.run([sys.executable, str(RUNNER), load_path, str(out), json.dumps(config)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"libcosim failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    res = json.loads(out.read_text())
    t = np.array(res["time_ns"]) * 1e-9
    assert np.allclose(res["outputs"]["speed"], w0 / (1 + c2 * w0 * t / j), rtol=1e-9, atol=0)


def test_results_do_not_depend_on_the_communication_step(load_path, load_dir):
    """One step of 1 s against 10,000 of 1e-4 s, through the stop of the combined law (within
    that second): equal to the integrator's tolerance."""
    params = {"load_law": 3, "initial_speed": 60.0, "shaft_torque": -0.5}
    runs = []
    for h, n in [(1.0, 1), (1e-4, 10_000)]:
        ld = Component(load_path, load_dir, f"load-{n}", params)
        for _ in range(n):
            ld.step(h)
        runs.append(ld.get("angle", "speed"))
        ld.free()
    assert runs[0][1] == runs[1][1] == 0.0, runs  # stopped and held (|T_s| < T0)
    assert runs[0][0] == pytest.approx(runs[1][0], rel=1e-9)


def test_state_round_trip_and_reset_through_the_binary(load_path, load_dir):
    ld = Component(load_path, load_dir, "load-state", {"load_law": 3, "initial_speed": 50.0, "shaft_torque": 2.0})
    for _ in range(40):
        ld.step(1e-3)
    state = ld.slave.getFMUState()
    blob = ld.slave.serializeFMUState(state)
    t_saved = ld.time
    for _ in range(30):
        ld.step(1e-3)
    first = ld.get("angle", "speed")
    for restored in [state, ld.slave.deserializeFMUState(blob)]:
        ld.slave.setFMUState(restored)
        ld.time = t_saved
        for _ in range(30):
            ld.step(1e-3)
        assert ld.get("angle", "speed") == first
    ld.slave.reset()
    ld.slave.setupExperiment(startTime=0.0)
    ld.slave.enterInitializationMode()
    assert ld.get("speed", "shaft_torque") == [0.0, 0.0]
    assert ld.slave.getInteger([ld.vr("load_law")]) == [2]
    ld.slave.exitInitializationMode()
    ld.free()


def test_bad_values_are_refused_with_a_message_naming_them(load_path, load_dir):
    from fmpy.fmi1 import FMICallException

    ld = Component(load_path, load_dir, "load-bad", initialize=False)
    for name, value, text in [("load_law", -1, "`load_law` = -1"), ("inertia", -0.1, "`inertia`"),
                              ("constant_torque", -1.0, "`constant_torque`"),
                              ("quadratic_coefficient", -1e-3, "`quadratic_coefficient`")]:
        with pytest.raises(FMICallException):
            ld.set(**{name: value})
        assert text in ld.errors()[-1], ld.errors()[-1:]
    ld.slave.enterInitializationMode()
    ld.slave.exitInitializationMode()
    assert ld.get("inertia", "constant_torque") == [0.05, 1.0], "nothing changed"
    ld.set(shaft_torque=1e307)
    with pytest.raises(FMICallException):
        ld.step(1e3)
    assert "shaft_torque" in ld.errors()[-1]
    ld.time = 0.0
    assert ld.get("angle", "speed") == [0.0, 0.0]
    ld.free()
