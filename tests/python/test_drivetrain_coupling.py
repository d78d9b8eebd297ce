"""Motor.fmu — TorsionalShaft.fmu — Load.fmu coupled by a Jacobi fmpy master: the twist must
oscillate at the two-inertia natural frequency with the closed-form damping, and the coupling
error must fall with the communication step at the order the held inputs give.

The motor (droop with k_d = 0) and the load (linear law with c_1 = 0) are free inertias J1,
J2, so the continuous system is the closed form

    twist'' + c μ twist' + k μ twist = 0,   μ = 1/J1 + 1/J2,
    ω_n = sqrt(k μ) = sqrt(k (J1 + J2) / (J1 J2)),   ζ = c μ / (2 ω_n),
    f_d = ω_n sqrt(1 − ζ²) / 2π,   log decrement δ = 2π ζ / sqrt(1 − ζ²).

The master samples the outputs at each communication point, sets them as the other FMUs'
inputs and steps all three (Jacobi). With the shaft torque T held over a step and each
inertia integrated exactly, one step maps the twist x and its rate v by

    x ← x + h v + h² μ T / 2,   v ← v + h μ T,   T = −k x − c v,

a linear map M whose eigenvalues z give the co-simulated frequency arg(z) / 2πh and decrement
−2π ln|z| / arg(z). That prediction does not come from the FMUs' code, so the simulated twist
must match it to rounding, and its distance from the closed form is the coupling error: its
leading term in the damping is −h ω_n / 4 (the held torque lags half a step), first order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from components import Component, component_path

J1, J2, K = 0.01, 0.05, 5000.0
MU = 1 / J1 + 1 / J2
OMEGA_N = math.sqrt(K * MU)  # 774.6 rad/s, 123.3 Hz
ZETA = 0.05
C = 2 * ZETA * OMEGA_N / MU  # 0.6455 N·m·s/rad
F_D = OMEGA_N * math.sqrt(1 - ZETA**2) / (2 * math.pi)
DELTA = 2 * math.pi * ZETA / math.sqrt(1 - ZETA**2)
STEPS = (4e-5, 2e-5, 1e-5)
DURATION = 0.1  # about 12 periods; the amplitude falls to e^-3.9


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    from fmpy import extract

    out = {}
    for name in ("Motor", "TorsionalShaft", "Load"):
        path = component_path(name)
        out[name] = (path, extract(path, unzipdir=str(tmp_path_factory.mktemp(name))))
    return out


def simulate(dirs, h: float):
    """The Jacobi loop; returns the twist and the total angular momentum at each point."""
    motor = Component(*dirs["Motor"], f"motor-{h}", {"torque_law": 0, "droop_gain": 0.0, "inertia": J1,
                                                     "initial_angle": 0.01})
    shaft = Component(*dirs["TorsionalShaft"], f"shaft-{h}", {"stiffness": K, "damping": C})
    load = Component(*dirs["Load"], f"load-{h}", {"load_law": 1, "linear_coefficient": 0.0, "inertia": J2})
    n = round(DURATION / h)
    twist = np.empty(n + 1)
    momentum = np.empty(n + 1)
    for i in range(n + 1):
        a_m, w_m = motor.get("angle", "speed")
        a_l, w_l = load.get("angle", "speed")
        shaft.set(angle_a=a_m, speed_a=w_m, angle_b=a_l, speed_b=w_l)
        t_a, t_b = shaft.get("torque_a", "torque_b")
        motor.set(shaft_torque=t_a)
        load.set(shaft_torque=t_b)
        twist[i] = a_m - a_l
        momentum[i] = J1 * w_m + J2 * w_l
        if i < n:
            for c in (motor, shaft, load):
                c.step(h)
    for c in (motor, shaft, load):
        c.free()
    return twist, momentum


def identified(x: np.ndarray, h: float) -> tuple[float, float]:
    """Frequency (Hz) and log decrement of a sampled damped oscillation, from the
    second-order linear recurrence x[n+2] = p x[n+1] + q x[n] fitted by least squares (Prony's
    method; exact for the output of a 2 × 2 linear map)."""
    a = np.column_stack([x[1:-1], x[:-2]])
    p, q = np.linalg.lstsq(a, x[2:], rcond=None)[0]
    z = np.roots([1.0, -p, -q])[0]
    phase = abs(np.angle(z))
    return phase / (2 * math.pi * h), -2 * math.pi * math.log(abs(z)) / phase


def zero_crossing_frequency(x: np.ndarray, h: float) -> float:
    ups = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    times = (ups + (-x[ups] / (x[ups + 1] - x[ups]))) * h
    return (len(times) - 1) / (times[-1] - times[0])


def predicted(h: float) -> tuple[float, float]:
    m = np.array([[1 - h * h / 2 * MU * K, h - h * h / 2 * MU * C], [-h * MU * K, 1 - h * MU * C]])
    z = np.linalg.eigvals(m)[0]
    phase = abs(np.angle(z))
    return phase / (2 * math.pi * h), -2 * math.pi * math.log(abs(z)) / phase


def test_shaft_between_motor_and_load_oscillates_at_the_closed_form_and_converges(dirs):
    errors = []
    for h in STEPS:
        twist, momentum = simulate(dirs, h)
        f, delta = identified(twist, h)
        f_pred, delta_pred = predicted(h)
        # 1. The FMUs integrate exactly with held inputs: the twist is the map's, to rounding
        #    (measured 2e-12; the load's integrator, tolerance 1e-10, is exact for the
        #    constant acceleration of a held torque).
        assert f == pytest.approx(f_pred, rel=1e-10), (h, f, f_pred)
        assert delta == pytest.approx(delta_pred, rel=1e-10), (h, delta, delta_pred)
        # The plain zero-crossing count agrees (a decaying cosine's crossings are spaced at
        # its damped period; the linear interpolation between samples errs by ~1e-8).
        assert zero_crossing_frequency(twist, h) == pytest.approx(f, rel=1e-6)
        # Equal and opposite shaft torques: the total angular momentum stays at 0.
        assert np.max(np.abs(momentum)) < 1e-14
        # 2. Against the closed form, within the leading-order coupling error: damping short
        #    by h ω_n / 4 (relative h ω_n / 4ζ, 3.9 % at 1e-5 s), frequency high by < 0.11 %.
        e_f, e_d = f / F_D - 1, delta / DELTA - 1
        lead = h * OMEGA_N / (4 * ZETA)
        assert abs(e_d + lead) < 0.05 * lead, (h, e_d, -lead)
        assert 0 < e_f < 0.0011, (h, e_f)
        errors.append((h, e_f, e_d))
    # 3. First order: halving the step halves both errors.
    for (h1, f1, d1), (h2, f2, d2) in zip(errors, errors[1:]):
        order_f = math.log(f1 / f2) / math.log(h1 / h2)
        order_d = math.log(d1 / d2) / math.log(h1 / h2)
        assert 0.9 < order_f < 1.1 and 0.95 < order_d < 1.05, (h1, h2, order_f, order_d)
    print("\ncoupling error vs communication step (f_d = %.4f Hz, delta = %.5f):" % (F_D, DELTA))
    for h, e_f, e_d in errors:
        print(f"  h = {h:.0e} s: frequency {e_f:+.3e}, log decrement {e_d:+.3e}")


@pytest.mark.parametrize("law", ["droop", "dc_motor"])
def test_motor_drives_a_fan_through_the_shaft_to_the_closed_form_operating_point(dirs, law):
    """Motor → shaft → fan load, connected as docs/fmu-motor.md and docs/fmu-load.md say
    (motor.angle/speed → shaft end a, shaft.torque_a → motor, load.angle/speed → end b,
    shaft.torque_b → load). From rest the drivetrain must settle where the motor torque
    equals the fan's c2 ω²: droop k_d (ω_set − ω) = c2 ω², DC k_t (V − k_e ω) / R = c2 ω².
    At a steady state the held inputs are exact, so the operating point has no coupling
    error: speeds, torques, twist T / k and power balance to 1e-9."""
    c2, k = 1.5e-3, 5000.0
    if law == "droop":
        k_d, w_set = 1.0, 50 * math.pi
        motor_params = {"torque_law": 0, "droop_gain": k_d, "speed_setpoint": w_set}
        a, b, cc = c2, k_d, -k_d * w_set  # c2 ω² + k_d ω − k_d ω_set = 0
    else:
        r, k_t, k_e, v = 1.0, 0.5, 0.5, 80.0
        motor_params = {"torque_law": 1, "resistance": r, "torque_constant": k_t, "back_emf_constant": k_e,
                        "voltage": v}
        a, b, cc = c2, k_t * k_e / r, -k_t * v / r  # c2 ω² + (k_t k_e / R) ω − k_t V / R = 0
    w = (-b + math.sqrt(b * b - 4 * a * cc)) / (2 * a)
    torque = c2 * w * w
    motor = Component(*dirs["Motor"], f"motor-{law}", motor_params)
    shaft = Component(*dirs["TorsionalShaft"], f"shaft-{law}", {"stiffness": k, "damping": 1.0})
    load = Component(*dirs["Load"], f"load-{law}", {"load_law": 2, "quadratic_coefficient": c2})
    h = 1e-4
    # 3 s: the slowest transient, the rigid-body speed with rate (motor slope + 2 c2 ω) / (J1 + J2)
    # — 24 1/s for droop, 9.2 1/s for the DC motor — has decayed by e^-27, the shaft mode sooner.
    for _ in range(30_000):
        a_m, w_m = motor.get("angle", "speed")
        a_l, w_l = load.get("angle", "speed")
        shaft.set(angle_a=a_m, speed_a=w_m, angle_b=a_l, speed_b=w_l)
        t_a, t_b = shaft.get("torque_a", "torque_b")
        motor.set(shaft_torque=t_a)
        load.set(shaft_torque=t_b)
        for c in (motor, shaft, load):
            c.step(h)
    w_m, t_m, p_m = motor.get("speed", "motor_torque", "power")
    w_l, t_l, p_l = load.get("speed", "load_torque", "power")
    twist = shaft.get("twist")[0]
    for c in (motor, shaft, load):
        c.free()
    assert w_m == pytest.approx(w, rel=1e-9) and w_l == pytest.approx(w, rel=1e-9), (w_m, w_l, w)
    assert t_m == pytest.approx(torque, rel=1e-9) and t_l == pytest.approx(torque, rel=1e-9)
    assert twist == pytest.approx(torque / k, rel=1e-9)  # the shaft winds up by T / k
    assert p_m == pytest.approx(p_l, rel=1e-9)  # power in = power out
