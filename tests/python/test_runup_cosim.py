"""The co-simulated run-up of examples/runup/: Motor.fmu (droop, ramping set-point) →
TorsionalShaft.fmu → SpurGearPair.fmu (torque-driven) → TorsionalShaft.fmu → Load.fmu in the
Jacobi fmpy master. The pinion speed is an output of the coupled system; on the way up through
the first mesh resonance the teeth must start to separate where the native `gearpair runup`
says (same ramp, same droop law, same onset rule), within 5 %.

Kept short (a 0.5 s ramp up, ~5 s of wall time): the full run-up and down is the example's
(docs/workflows.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples" / "runup"))

import run_runup as rr  # noqa: E402

PLAN = rr.Plan(rpm_low=3700.0, rpm_high=4200.0, ramp_time=0.5, down=False)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    import two_stage as ts

    for sim in ts.osp_system(rr.OSP_FILE).simulators.values():
        if not sim.source.is_file():
            pytest.fail(f"{sim.source} does not exist: build it with `cargo run --release -p fmu-build`",
                        pytrace=False)
    if not rr.CLI.is_file():
        pytest.fail(f"{rr.CLI} does not exist: build it with `cargo build --release --bin gearpair`", pytrace=False)
    co = rr.cosim(PLAN)
    h = float(co["step"][0])
    # The CLI always ramps back down; its up ramp is the same plan.
    native = rr.native(rr.Plan(PLAN.rpm_low, PLAN.rpm_high, PLAN.ramp_time), h, tmp_path_factory.mktemp("native"))
    return co, native, h


def test_the_coupled_pinion_follows_the_ramp(runs):
    co, _, h = runs
    # The master sets only the motor's set-point; the pinion's speed comes out of the chain.
    # Over each 0.1 s its mean follows the set-point up to the droop's lag (ramp rate / loop
    # rate = 105 rad/s² / 100 1/s = 10 rpm) and the vibration's remainder.
    t = co["time"]
    for a in np.arange(0.05, PLAN.ramp_time - 0.05, 0.1):
        m = (t > a) & (t <= a + 0.1)
        speed = co["pinion_speed_mean_rpm"][m].mean()
        assert speed == pytest.approx(co["speed_setpoint_rpm"][m].mean() - 10, abs=15), a
    # The motor speed too (it is a separate body behind a soft coupling).
    m = t > PLAN.ramp_time - 0.1
    assert co["motor.speed"][m].mean() * rr.RPM == pytest.approx(co["pinion_speed_mean_rpm"][m].mean(), rel=5e-3)


def test_contact_loss_starts_on_the_way_up_where_the_native_run_up_says(runs):
    co, native, h = runs
    up_co = rr.first_loss_rpm(co, 1, h)
    up_native = rr.first_loss_rpm(native, 1, h)
    print(f"\nonset of contact loss on the way up: co-simulation {up_co} rpm, native {up_native} rpm")
    assert up_native is not None and PLAN.rpm_low < up_native < PLAN.rpm_high
    assert up_co is not None, "the co-simulated run-up never lost contact"
    # Measured +0.2 % (3956 against 3949 rpm on the 3600-4300 rpm ramp in 0.7 s).
    assert up_co == pytest.approx(up_native, rel=0.05)
    # Below the onset the teeth stay in contact once the start transient is over (0.05 s).
    below = (co["time"] > 0.05) & (co["pinion_speed_mean_rpm"] < 0.97 * up_native)
    assert below.sum() > 1000
    losses = co["contact_losses"][below]
    assert losses[-1] == losses[0]
    # Above it they keep separating: a jump, not an isolated rattle.
    assert co["contact_losses"][-1] - co["contact_losses"][below][-1] >= 10
