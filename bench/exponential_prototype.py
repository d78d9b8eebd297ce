"""Research, not part of the product: how many steps an exponential integrator would need
for the core's benchmark case (1500 rpm, time-varying backlash, rectangular stiffness,
teeth in contact throughout), as evidence for the exponential integrator bench/README.md proposes.

    .venv/bin/python bench/exponential_prototype.py [--duration 0.05]

Method: the transmission error and the torques are made part of a linear system by
augmenting the state with (sin 2πφ, cos 2πφ, 1); per stiffness zone the linear part L is
the Jacobian at the static equilibrium plus those forcing columns, and the remainder
N = f − L z (only the geometric terms of the time-varying backlash) goes to the explicit
stages of Cox–Matthews ETDRK4, with φ-functions from one matrix exponential of a block
matrix. n equal steps per zone; the DTE at the step ends is compared with the same DOP853
rtol 1e-12 reference as bench/scipy_baseline.py. Contact switches, dense output and step
control are not handled here: those are what a real implementation has to add.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.linalg import expm

import scipy_baseline as sb


def rhs(model, t, y, seg):
    return np.array(model.rhs(t, y, seg))


def linear_part(model, y_eq, k):
    """L (15 x 15): Jacobian at y_eq by central differences, forcing columns for
    sin 2πφ, cos 2πφ and 1, and the oscillator that generates sin and cos."""
    seg = sb.Segment(0.0, 0.0, 1, k)
    jac = np.zeros((12, 12))
    for j in range(12):
        h = 1e-9 if j < 6 else 1e-5
        if j in (2, 5, 8, 11):
            h /= 0.03  # angles: metres over a base radius
        yp, ym = y_eq.copy(), y_eq.copy()
        yp[j] += h
        ym[j] -= h
        jac[:, j] = (rhs(model, 0, yp, seg) - rhs(model, 0, ym, seg)) / (2 * h)

    def forcing(phase):
        return rhs(model, 0.0, y_eq, sb.Segment(0.0, phase, 1, k)) - jac @ y_eq

    g0, g25, g5 = forcing(0.0), forcing(0.25), forcing(0.5)
    b_const, b_cos = (g0 + g5) / 2, (g0 - g5) / 2
    b_sin = g25 - b_const
    omega = 2 * math.pi * model.fm
    lin = np.zeros((15, 15))
    lin[:12, :12] = jac
    lin[:12, 12], lin[:12, 13], lin[:12, 14] = b_sin, b_cos, b_const
    lin[12, 13], lin[13, 12] = omega, -omega
    return lin


def phi_functions(lin, h):
    """e^{hL}, φ1(hL), φ2(hL), φ3(hL) from the exponential of one block matrix."""
    n = lin.shape[0]
    big = np.zeros((4 * n, 4 * n))
    big[:n, :n] = h * lin
    for i in range(3):
        big[i * n:(i + 1) * n, (i + 1) * n:(i + 2) * n] = np.eye(n)
    e = expm(big)
    return tuple(e[:n, i * n:(i + 1) * n] for i in range(4))


def run(model, steps_per_zone, duration):
    y_eq = np.array(model.equilibrium())
    zone_len = {0: model.boundary / model.fm, 1: (1 - model.boundary) / model.fm}
    stiffness = {0: model.k_double, 1: model.k_single}
    setup = {}
    for zone in (0, 1):
        lin = linear_part(model, y_eq, stiffness[zone])
        h = zone_len[zone] / steps_per_zone
        full = phi_functions(lin, h)
        half = phi_functions(lin, h / 2)
        setup[zone] = (lin, h, full, half)
    t, phase, zone = 0.0, 0.0, 0
    z = np.concatenate([y_eq, [0.0, 1.0, 1.0]])
    times, dte = [], []
    while t < duration - 1e-12:
        lin, h, (e1, p1, p2, p3), (e_half, p1_half, _, _) = setup[zone]
        seg = sb.Segment(t, phase, 1, stiffness[zone])

        def remainder(tt, zz):
            return np.concatenate([rhs(model, tt, zz[:12], seg) - (lin @ zz)[:12], [0.0, 0.0, 0.0]])

        for i in range(steps_per_zone):
            ti = t + i * h
            n_y = remainder(ti, z)
            a = e_half @ z + (h / 2) * (p1_half @ n_y)
            n_a = remainder(ti + h / 2, a)
            b = e_half @ z + (h / 2) * (p1_half @ n_a)
            n_b = remainder(ti + h / 2, b)
            c = e_half @ a + (h / 2) * (p1_half @ (2 * n_b - n_y))
            n_c = remainder(ti + h, c)
            z = e1 @ z + h * ((p1 - 3 * p2 + 4 * p3) @ n_y + 2 * (p2 - 2 * p3) @ (n_a + n_b)
                              + (4 * p3 - p2) @ n_c)
            times.append(ti + h)
            dte.append(model.kinematics(z[:12], phase + model.fm * (ti + h - t))[0])
        t += zone_len[zone]
        phase = model.boundary if zone == 0 else 0.0
        zone = 1 - zone
    return np.array(times), np.array(dte)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=0.05)
    args = ap.parse_args()
    model = sb.Model()
    for n in (1, 2, 4):
        times, dte = run(model, n, args.duration)
        ref, _ = sb.simulate(model, times[-1] + 1e-9, "DOP853", 1e-12, 1e-16, times)
        err = float(np.nanmax(np.abs(dte - ref)))
        print(f"{n} ETDRK4 step(s) per stiffness zone = {len(times) / times[-1]:,.0f} steps per simulated "
              f"second: max |DTE - ref| at the step ends {err:.2e} m ({err / model.b0:.1e} b0)")


if __name__ == "__main__":
    main()
