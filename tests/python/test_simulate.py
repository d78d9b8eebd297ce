"""fmpy `simulate_fmu` in Co-Simulation: physics at the defaults, an input signal, agreement with
the native library (through the `gearpair` CLI), and independence of the communication step."""

from __future__ import annotations

import csv
import math
import subprocess

import numpy as np
import pytest

from fmu_support import (
    DEFAULT_SPEED,
    DEFAULT_TORQUE,
    MESH_FREQUENCY,
    OUTPUT_NAMES,
    R_BP,
    Z_G,
    Z_P,
    assert_same_outputs,
    common_times,
)


def simulate(fmu_dir, stop_time, step, **kwargs):
    """simulate_fmu in Co-Simulation; fmpy's communication step is its output interval."""
    from fmpy import simulate_fmu

    return simulate_fmu(
        fmu_dir,
        fmi_type="CoSimulation",
        start_time=0.0,
        stop_time=stop_time,
        output_interval=step,
        output=kwargs.pop("output", OUTPUT_NAMES),
        **kwargs,
    )


def test_mean_mesh_force_balances_the_drive_torque(fmu_dir):
    # Steady state: the pinion's angular acceleration averages to zero over a mesh period, so
    # the mean mesh force is T_p / r_bp whatever the stiffness variation and damping do.
    stop, h = 0.2, 2e-5
    res = simulate(fmu_dir, stop, h, output=["mesh_force", "contact"])
    t, f = res["time"], res["mesh_force"]
    assert np.all(np.isfinite(f))
    # Average over a whole number of mesh periods after the transient (last ~0.1 s).
    n_periods = math.floor(0.1 * MESH_FREQUENCY)
    window = t >= stop - n_periods / MESH_FREQUENCY - 1e-12
    mean = float(np.mean(f[window]))
    expected = DEFAULT_TORQUE / R_BP
    assert mean == pytest.approx(expected, rel=5e-3), f"mean mesh force {mean} N, T/r_bp = {expected} N"
    # The force is not a constant (the mesh stiffness varies): the test sees real dynamics.
    assert np.std(f[window]) > 1e-4 * expected


def test_speed_ramp_as_input_signal(fmu_dir):
    rpm = 2 * math.pi / 60
    signal = np.array(
        [(0.0, 1000 * rpm), (0.02, 1000 * rpm), (0.12, 2000 * rpm), (0.2, 2000 * rpm)],
        dtype=[("time", np.float64), ("pinion_speed", np.float64)],
    )
    res = simulate(fmu_dir, 0.2, 1e-4, input=signal, output=["gear_shaft_speed", "mesh_force", "omega_p"])
    t = res["time"]
    assert t[-1] == pytest.approx(0.2)
    for name in ("gear_shaft_speed", "mesh_force", "omega_p"):
        assert np.all(np.isfinite(res[name])), name
    # The gear follows the imposed pinion speed through the ratio z_p / z_g (the vibratory
    # part is small): before, half-way up and after the ramp.
    for time, pinion_rpm in ((0.015, 1000), (0.07, 1500), (0.19, 2000)):
        i = int(np.argmin(np.abs(t - time)))
        expected = pinion_rpm * rpm * Z_P / Z_G
        assert res["gear_shaft_speed"][i] == pytest.approx(expected, rel=1e-2), f"t = {time}"


# FMU output names that the CLI's CSV (one column per field of the core's `Outputs`) spells
# differently.
CLI_NAMES = {"gear_shaft_speed": "gear_speed"}


def _read_cli_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    assert "time" in header, f"CLI CSV has no `time` column: {header}"
    columns = {}
    for j, name in enumerate(header):
        try:
            columns[name] = np.array([float(r[j]) for r in data])
        except ValueError:
            continue  # a text column (e.g. a contact label) is not compared
    for fmu_name, cli_name in CLI_NAMES.items():
        if cli_name in columns and fmu_name not in columns:
            columns[fmu_name] = columns[cli_name]
    return columns


def test_fmu_equals_native_library(fmu_dir, gearpair_cli, tmp_path):
    duration, dt = 0.05, 1e-5
    out = tmp_path / "run.csv"
    cmd = [gearpair_cli, "simulate", "--speed", "1500", "--duration", str(duration),
           "--backlash", "fixed", "--dt", str(dt), "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}"
    native = _read_cli_csv(out)
    t_native = native["time"]
    assert len(t_native) == round(duration / dt) + 1, f"{len(t_native)} CLI samples for {duration} s at {dt} s"
    # Same grid in the FMU run, so that both stop at the same instants. The grid must be the
    # exact one: mesh_force jumps with the stiffness at zone switches (e.g. t = 0.04 s is a
    # whole number of mesh periods), so sampling 1e-15 s early legitimately changes it.
    res = simulate(fmu_dir, duration, dt)
    i_fmu, i_nat = common_times(res["time"], t_native)
    assert len(i_fmu) == len(t_native), f"only {len(i_fmu)} of {len(t_native)} CLI samples fall on the FMU grid"
    names = [n for n in OUTPUT_NAMES if n in native]
    assert {"mesh_force", "dte", "theta_p", "theta_g", "contact", "gear_shaft_speed"} <= set(names), (
        f"the CLI CSV lacks core outputs; columns: {sorted(native)}"
    )
    assert_same_outputs(
        {n: res[n][i_fmu] for n in names},
        {n: native[n][i_nat] for n in names},
        names,
        rtol=1e-9,
        what="FMU (fmpy) vs native CLI at the same times",
    )


def test_communication_step_does_not_change_the_outputs(fmu_dir):
    stop = 0.02
    coarse = simulate(fmu_dir, stop, 1e-3)
    fine = simulate(fmu_dir, stop, 1e-5)
    i_c, i_f = common_times(coarse["time"], fine["time"])
    assert len(i_c) == round(stop / 1e-3) + 1
    assert_same_outputs(
        {n: coarse[n][i_c] for n in OUTPUT_NAMES},
        {n: fine[n][i_f] for n in OUTPUT_NAMES},
        OUTPUT_NAMES,
        rtol=1e-9,
        what="communication step 1e-3 vs 1e-5 at common times",
    )
    # Sanity: the outputs move between the common times (not a frozen model).
    assert np.ptp(fine["theta_p"]) > 0 and np.ptp(fine["mesh_force"]) > 0


def test_start_values_reach_the_model(fmu_dir):
    # Twice the drive torque with the balanced load: the mean mesh force doubles.
    torque = 2 * DEFAULT_TORQUE
    res = simulate(fmu_dir, 0.1, 2e-5, output=["mesh_force"],
                   start_values={"drive_torque": torque, "load_torque": torque * Z_G / Z_P})
    n_periods = math.floor(0.05 * MESH_FREQUENCY)
    window = res["time"] >= 0.1 - n_periods / MESH_FREQUENCY - 1e-12
    assert float(np.mean(res["mesh_force"][window])) == pytest.approx(torque / R_BP, rel=5e-3)


def test_default_speed_is_1500_rpm(fmu_dir):
    res = simulate(fmu_dir, 0.01, 1e-4, output=["gear_shaft_speed"])
    assert float(np.mean(res["gear_shaft_speed"])) == pytest.approx(DEFAULT_SPEED * Z_P / Z_G, rel=1e-2)


def test_npy_output_reads_with_numpy_as_the_csv(gearpair_cli, tmp_path):
    # The same run written both ways: NumPy's own reader gives the CSV's columns, in order,
    # with the same values bit for bit (the CSV numbers round-trip exactly).
    args = [gearpair_cli, "simulate", "--speed", "4000", "--duration", "0.02", "--backlash", "time-varying"]
    csv_path, npy_path, strobe_path = tmp_path / "run.csv", tmp_path / "run.npy", tmp_path / "strobe.npy"
    for extra in (["--out", str(csv_path)], ["--out", str(npy_path), "--poincare", str(strobe_path)]):
        proc = subprocess.run(args + extra, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
    arr = np.load(npy_path)
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    assert arr.ndim == 1 and arr.dtype.names == tuple(header)
    assert arr.shape == (len(data),)
    assert arr.dtype["time"] == np.float64
    assert arr.dtype["contact"] == np.int64
    assert arr.dtype["contact_losses"] == np.uint64
    for j, name in enumerate(header):
        expected = np.array([float(r[j]) for r in data])
        assert np.array_equal(arr[name].astype(np.float64), expected), name
    # The separation near 4000 rpm shows in both: contact code 0 somewhere.
    assert (arr["contact"] == 0).any()
    # A 2-D float view for NumPy users who do not want records.
    table = np.column_stack([arr[n].astype(np.float64) for n in arr.dtype.names])
    assert table.shape == (len(data), len(header))
    strobe = np.load(strobe_path)
    assert strobe.dtype.names == tuple(header) and len(strobe) > 0
