"""Tunable parameters through fmpy: which variables are tunable, a change between
communication steps, refusals, and FMU states that carry the tuned values."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_support import FMI2_ERROR, LOG

TUNABLE = {
    "mesh_damping_ratio",
    "bearing_damping_ratio",
    "transmission_error_amplitude",
    "backlash_nominal",
}
TUNABLE_CALCULATED = {
    "mesh_damping",
    "bearing_damping_pinion_x",
    "bearing_damping_pinion_y",
    "bearing_damping_gear_x",
    "bearing_damping_gear_y",
    "static_dte",
}
H = 1e-4


def test_the_tunable_variables_are_the_documented_ones(variables):
    tunable = {n for n, v in variables.items() if v.variability == "tunable"}
    assert tunable == TUNABLE | TUNABLE_CALCULATED
    for name in TUNABLE:
        assert variables[name].causality == "parameter"
    for name in TUNABLE_CALCULATED:
        assert variables[name].causality == "calculatedParameter"
    fixed = {n for n, v in variables.items() if v.causality == "parameter"} - TUNABLE
    assert fixed and all(variables[n].variability == "fixed" for n in fixed)


def real(slave, name):
    return slave.fmu.getReal([slave.vr(name)])[0]


def test_a_new_damping_changes_the_force_by_the_damping_alone(slave_factory):
    s = slave_factory()
    s.initialize()
    for _ in range(30):
        s.step(H)
    c_old = real(s, "mesh_damping")
    before = {n: real(s, n) for n in ("mesh_force", "dte", "dte_rate", "energy_dissipated")}
    s.set(mesh_damping_ratio=0.05)
    c_new = real(s, "mesh_damping")
    # c_m = 2 ξ_m √(k̄ m_e): proportional to the ratio (default 0.25).
    assert c_new / c_old == pytest.approx(0.05 / 0.25, rel=1e-14)
    after = {n: real(s, n) for n in before}
    for n in ("dte", "dte_rate", "energy_dissipated"):
        assert after[n] == before[n], f"{n} must carry over"
    # Fixed backlash: F = k (δ − b0) + c_m δ̇, so the force moves by Δc_m δ̇.
    change = (c_new - c_old) * before["dte_rate"]
    assert abs(change) > 1e-3
    assert after["mesh_force"] - before["mesh_force"] == pytest.approx(change, rel=1e-7)
    assert real(s, "mesh_damping_ratio") == 0.05
    s.step(H)  # and the run goes on


def test_fixed_parameters_and_bad_values_are_refused_without_a_change(slave_factory):
    s = slave_factory()
    s.initialize()
    s.step(H)
    before = s.outputs()
    with pytest.raises(FMICallException):
        s.set(module=3e-3)
    assert "fixed" in "\n".join(LOG.messages(s.name, min_status=FMI2_ERROR))
    # A bad tunable value and an input in one call: neither is taken.
    speed = s.vr("pinion_speed")
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.vr("mesh_damping_ratio"), speed], [-1.0, 200.0])
    messages = "\n".join(LOG.messages(s.name, min_status=FMI2_ERROR))
    assert "mesh_damping_ratio" in messages
    assert real(s, "mesh_damping_ratio") == 0.25
    assert real(s, "pinion_speed") == pytest.approx(157.07963267948966, rel=0)
    np.testing.assert_array_equal(s.outputs(), before)


def test_a_wider_backlash_opens_the_mesh_and_states_bring_the_tuned_values_back(slave_factory):
    s = slave_factory()
    s.initialize()
    for _ in range(20):
        s.step(H)
    state, saved_at = s.fmu.getFMUstate(), s.time
    reference = s.run(20, H)  # untouched continuation
    s.fmu.setFMUstate(state)
    s.time = saved_at
    dte = real(s, "dte")
    s.set(backlash_nominal=dte + 5e-6)
    assert s.fmu.getInteger([s.vr("contact")])[0] == 0
    assert real(s, "mesh_force") == 0.0
    s.run(5, H)
    # Restoring the state saved before the change brings b0 back, and the run continues
    # bit for bit as if nothing had been tuned.
    s.fmu.setFMUstate(state)
    s.time = saved_at
    assert real(s, "backlash_nominal") == 1e-4
    np.testing.assert_array_equal(s.run(20, H), reference)
    s.fmu.freeFMUstate(state)
