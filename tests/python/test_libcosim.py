"""libcosim (Open Simulation Platform) through libcosimpy: the FMU loads, takes parameters, runs
0.1 s with a 1e-4 s step and gives the same outputs as fmpy. libcosim runs in a subprocess
(libcosim_runner.py) because an FMU error aborts its process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from fmu_support import OUTPUT_NAMES, Z_G, Z_P, assert_same_outputs, b0_parameter, common_times

RUNNER = Path(__file__).with_name("libcosim_runner.py")
STEP_NS = 100_000  # 1e-4 s
STEPS = 1000  # 0.1 s


def test_libcosim_run_equals_fmpy(fmu_path, fmu_dir, variables, tmp_path):
    from fmpy import simulate_fmu

    torque = 12.0
    start_values = {
        "backlash_model": 1,
        b0_parameter(variables): 8e-5,
        "drive_torque": torque,
        "load_torque": torque * Z_G / Z_P,
    }
    out = tmp_path / "libcosim.json"
    config = {"start_values": start_values, "step_ns": STEP_NS, "steps": STEPS, "outputs": OUTPUT_NAMES}
    proc = subprocess.run(
        [sys.executable, str(RUNNER), fmu_path, str(out), json.dumps(config)],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, (
        f"libcosim run failed with exit code {proc.returncode}\n--- stdout\n{proc.stdout[-3000:]}"
        f"\n--- stderr\n{proc.stderr[-3000:]}"
    )
    # FMI Library checks the model description when libcosim loads it; it printed "Start
    # attribute is required" twice per load for the explicit `time` variable the FMU had.
    complaint = "Start attribute is required"
    assert complaint not in proc.stdout + proc.stderr, (
        f"FMI Library complains about the model description:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    cosim = json.loads(out.read_text())
    t_cosim = np.array(cosim["time_ns"], dtype=np.int64) * 1e-9
    assert len(t_cosim) == STEPS
    assert t_cosim[-1] == STEPS * STEP_NS * 1e-9

    ref = simulate_fmu(
        fmu_dir, fmi_type="CoSimulation", start_time=0.0, stop_time=STEPS * STEP_NS * 1e-9,
        output_interval=STEP_NS * 1e-9, start_values=start_values, output=OUTPUT_NAMES,
    )
    i_ref, i_cosim = common_times(ref["time"], t_cosim)
    assert len(i_cosim) == STEPS, f"only {len(i_cosim)} of {STEPS} libcosim times match fmpy's grid"
    assert_same_outputs(
        {n: ref[n][i_ref] for n in OUTPUT_NAMES},
        {n: np.asarray(cosim["outputs"][n])[i_cosim] for n in OUTPUT_NAMES},
        OUTPUT_NAMES,
        rtol=1e-9,
        what="libcosim vs fmpy at the same times",
    )
    # The parameters reached the model in libcosim: time-varying backlash, so b_t moves.
    assert np.ptp(cosim["outputs"]["backlash"]) > 0
