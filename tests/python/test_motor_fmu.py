"""Motor.fmu, a drivetrain component on the FMI layer: validated like SpurGearPair.fmu (fmpy
validate_fmu, fmutool -check), its steady states against the closed forms of both torque
laws in fmpy and libcosim, state round trips, reset and refused bad values through the
real binary."""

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
def motor_path() -> str:
    return component_path("Motor")


@pytest.fixture(scope="module")
def motor_dir(motor_path, tmp_path_factory) -> str:
    from fmpy import extract

    return extract(motor_path, unzipdir=str(tmp_path_factory.mktemp("Motor")))


def test_fmpy_validate_fmu_finds_no_problems(motor_path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(motor_path)
    assert problems == [], "fmpy validate_fmu:\n" + "\n".join(problems)


def test_fmutool_check_is_clean(motor_path, fmutool):
    proc = subprocess.run([fmutool, "-input", motor_path, "-check"], capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"fmutool -check exited {proc.returncode}:\n{log[-4000:]}"
    assert "seems to be compliant with FMI-2.0" in log and "No semantic error" in log, log[-4000:]


def test_droop_steady_speed_is_the_set_point_less_load_over_gain(motor_path):
    """fmpy simulate_fmu from rest: ω → ω_set − T_L / k_d (1500 rpm − 10 N·m / 0.5 N·m·s/rad)
    with the torque at T_L, and the transient starts at the torque limit."""
    from fmpy import simulate_fmu

    w_set, t_load, k_d, t_max = 50 * math.pi, 10.0, 0.5, 40.0
    start = {"torque_law": 0, "droop_gain": k_d, "torque_limit": t_max, "inertia": 0.01,
             "speed_setpoint": w_set, "shaft_torque": -t_load}
    res = simulate_fmu(motor_path, fmi_type="CoSimulation", stop_time=1.0, output_interval=1e-3,
                       start_values=start, output=["speed", "motor_torque", "acceleration", "power"])
    # τ = J / k_d = 20 ms: after 1 s the transient is far below rounding.
    w_ss = w_set - t_load / k_d
    assert res["speed"][-1] == pytest.approx(w_ss, rel=1e-12)
    assert res["motor_torque"][-1] == pytest.approx(t_load, rel=1e-9)
    assert res["power"][-1] == pytest.approx(t_load * w_ss, rel=1e-9)
    assert res["motor_torque"][0] == t_max  # far below the set-point: at the limit
    # Saturated: constant acceleration (T_max − T_L) / J until ω = ω_set − T_max / k_d.
    assert res["acceleration"][0] == pytest.approx((t_max - t_load) / 0.01, rel=1e-12)


@pytest.mark.parametrize("inductance", [5e-3, 0.0])
def test_dc_motor_steady_speed_and_current_are_the_closed_form(motor_path, inductance):
    """ω → (V − R T_L / k_t) / k_e, i → T_L / k_t, T_m = k_t i."""
    from fmpy import simulate_fmu

    r, k_t, k_e, v, t_load = 0.8, 0.6, 0.55, 90.0, 7.5
    start = {"torque_law": 1, "resistance": r, "inductance": inductance, "torque_constant": k_t,
             "back_emf_constant": k_e, "voltage": v, "shaft_torque": -t_load}
    res = simulate_fmu(motor_path, fmi_type="CoSimulation", stop_time=2.0, output_interval=2e-3,
                       start_values=start, output=["speed", "current", "motor_torque"])
    assert res["speed"][-1] == pytest.approx((v - r * t_load / k_t) / k_e, rel=1e-10)
    assert res["current"][-1] == pytest.approx(t_load / k_t, rel=1e-9)
    assert np.allclose(res["motor_torque"], k_t * res["current"], rtol=1e-15, atol=0)
    if inductance == 0.0:
        # The current follows the voltage at once: at rest, V / R (the stall current).
        assert res["current"][0] == pytest.approx(v / r, rel=1e-15)
    else:
        assert res["current"][0] == 0.0  # initial_current


def test_libcosim_run_reaches_the_droop_steady_speed(motor_path, tmp_path):
    start = {"droop_gain": 2.0, "speed_setpoint": 100.0, "shaft_torque": -8.0, "initial_speed": 100.0}
    out = tmp_path / "motor.json"
    config = {"start_values": start, "step_ns": 1_000_000, "steps": 500, "outputs": ["speed", "motor_torque"]}
    proc = subprocess.run([sys.executable, str(RUNNER), motor_path, str(out), json.dumps(config)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"libcosim failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    res = json.loads(out.read_text())
    # From the set-point, the 8 N·m load pulls 4 rad/s off with τ = 5 ms: ω(t) = 96 + 4 e^(−t/τ).
    t = np.array(res["time_ns"]) * 1e-9
    assert np.allclose(res["outputs"]["speed"], 96.0 + 4.0 * np.exp(-t / 5e-3), rtol=1e-12, atol=0)


def test_results_do_not_depend_on_the_communication_step(motor_path, motor_dir):
    """Exact integration with held inputs: 1 step of 0.2 s equals 2000 steps of 1e-4 s."""
    params = {"torque_law": 1, "voltage": 60.0, "shaft_torque": -2.0}
    runs = []
    for h, n in [(0.2, 1), (1e-4, 2000)]:
        m = Component(motor_path, motor_dir, "motor", params)
        for _ in range(n):
            m.step(h)
        runs.append(m.get("angle", "speed", "current"))
        m.free()
    assert np.allclose(runs[0], runs[1], rtol=1e-11, atol=0), runs


def test_state_round_trip_and_reset_through_the_binary(motor_path, motor_dir):
    m = Component(motor_path, motor_dir, "motor", {"torque_law": 1, "voltage": 40.0, "initial_speed": 5.0})
    for _ in range(50):
        m.step(1e-3)
    state = m.slave.getFMUState()
    blob = m.slave.serializeFMUState(state)
    t_saved = m.time
    for _ in range(30):
        m.step(1e-3)
    first = m.get("angle", "speed", "current")
    # Restore the live state and the deserialised copy: both continue bit for bit.
    for restored in [state, m.slave.deserializeFMUState(blob)]:
        m.slave.setFMUState(restored)
        m.time = t_saved
        for _ in range(30):
            m.step(1e-3)
        assert m.get("angle", "speed", "current") == first
    m.slave.reset()
    m.slave.setupExperiment(startTime=0.0)
    m.slave.enterInitializationMode()
    assert m.get("speed", "current") == [0.0, 0.0]  # the start values again
    m.slave.exitInitializationMode()
    m.free()


def test_bad_values_are_refused_with_a_message_naming_them(motor_path, motor_dir):
    from fmpy.fmi1 import FMICallException

    m = Component(motor_path, motor_dir, "motor-bad", initialize=False)
    for name, value, text in [("torque_law", 5, "`torque_law` = 5"), ("resistance", -1.0, "`resistance`"),
                              ("inductance", -1e-3, "`inductance`"), ("inertia", 0.0, "`inertia`")]:
        with pytest.raises(FMICallException):
            m.set(**{name: value})
        assert text in m.errors()[-1], m.errors()[-1:]
    m.slave.enterInitializationMode()
    m.slave.exitInitializationMode()
    assert m.slave.getInteger([m.vr("torque_law")]) == [0], "nothing changed"
    assert m.get("inertia", "resistance") == [0.01, 1.0]
    with pytest.raises(FMICallException):
        m.set(inertia=1.0)
    assert "`inertia` is fixed" in m.errors()[-1]
    # An input that would overflow the state: the step is refused and nothing moves.
    m.set(shaft_torque=1e306)
    with pytest.raises(FMICallException):
        m.step(100.0)
    assert "shaft_torque" in m.errors()[-1]
    m.time = 0.0
    assert m.get("angle", "speed") == [0.0, 0.0]
    m.set(shaft_torque=1.0)
    m.step(0.1)  # the instance goes on: droop to ω_set = 0 with τ = J / k_d = 10 ms
    assert m.get("speed")[0] == pytest.approx(1.0 * (1 - math.exp(-10.0)), rel=1e-12)
    m.free()
