"""fmpy's low-level FMU2Slave: FMU state get/set and (de)serialisation, reset, independent
instances, the backlash model switch, and errors reported as exceptions carrying the FMU's own
log message (never a crash of the Python process)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_support import (
    b0_parameter,
    DEFAULT_TORQUE,
    FMI2_ERROR,
    LOG,
    OUTPUT_NAMES,
    R_BP,
    Z_G,
    Z_P,
    max_relative_difference,
)

H = 1e-4  # communication step of these tests [s]
COL = {name: j for j, name in enumerate(OUTPUT_NAMES)}


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def errors_of(slave_name: str) -> str:
    return "\n".join(LOG.messages(slave_name, min_status=FMI2_ERROR))


# --- FMU state ------------------------------------------------------------------------------


def test_get_state_step_set_state_step_is_bit_identical(slave_factory):
    s = slave_factory()
    s.initialize()
    s.run(50, H)
    t0, at_snapshot = s.time, s.outputs()
    state = s.fmu.getFMUstate()
    first = s.run(30, H)
    assert max_relative_difference(first[0], first[-1]) > 0, "outputs did not change over 30 steps"
    s.fmu.setFMUstate(state)
    s.time = t0
    assert bits(s.outputs()) == bits(at_snapshot), "setFMUstate did not restore the outputs"
    second = s.run(30, H)
    assert bits(second) == bits(first)
    s.fmu.freeFMUstate(state)


def test_serialize_deserialize_round_trip(slave_factory):
    s = slave_factory()
    s.initialize()
    s.run(50, H)
    t0, at_snapshot = s.time, s.outputs()
    state = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(state)
    s.fmu.freeFMUstate(state)
    assert len(blob) > 12 * 8, f"serialised state of {len(blob)} bytes cannot hold 12 state variables"
    reference = s.run(30, H)

    # Back into the same instance.
    restored = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(restored)
    s.time = t0
    assert bits(s.outputs()) == bits(at_snapshot)
    assert bits(s.run(30, H)) == bits(reference)
    # Serialising the restored state gives the same bytes (a stable, complete layout).
    assert s.fmu.serializeFMUstate(restored) == blob
    s.fmu.freeFMUstate(restored)

    # Into another, freshly initialised instance of the same model.
    other = slave_factory()
    other.initialize()
    st = other.fmu.deSerializeFMUstate(blob)
    other.fmu.setFMUstate(st)
    other.time = t0
    assert bits(other.run(30, H)) == bits(reference)
    other.fmu.freeFMUstate(st)


@pytest.mark.parametrize("damage", ["flip_byte", "truncate", "truncate_to_header", "empty"])
def test_damaged_serialized_state_is_an_error(slave_factory, damage):
    s = slave_factory()
    s.initialize()
    s.run(10, H)
    state = s.fmu.getFMUstate()
    blob = bytearray(s.fmu.serializeFMUstate(state))
    s.fmu.freeFMUstate(state)
    if damage == "flip_byte":
        blob[len(blob) // 2] ^= 0x5A
    elif damage == "truncate":
        blob = blob[:-1]
    elif damage == "truncate_to_header":
        blob = blob[:8]
    else:
        blob = bytearray()
    with pytest.raises(FMICallException) as exc:
        bad = s.fmu.deSerializeFMUstate(bytes(blob))
        # An FMU may defer the check to setFMUstate; either call must refuse the buffer.
        s.fmu.setFMUstate(bad)
    assert exc.value.status == FMI2_ERROR
    assert errors_of(s.name), "the FMU returned an error without logging why"


# --- reset and instances --------------------------------------------------------------------


def test_reset_then_rerun_equals_fresh_run(slave_factory, variables):
    fresh = slave_factory()
    fresh.initialize()
    reference = fresh.run(100, H)

    s = slave_factory()
    # First run with other parameters and inputs, so that the reset has something to undo.
    s.initialize(**{b0_parameter(variables): 5e-5, "drive_torque": 15.0, "load_torque": 15.0 * Z_G / Z_P})
    changed = s.run(100, H)
    assert max_relative_difference(changed[:, COL["mesh_force"]], reference[:, COL["mesh_force"]]) > 1e-3
    s.fmu.reset()
    s.time = 0.0
    s.initialize()  # start values only: fmi2Reset must have restored them
    assert bits(s.run(100, H)) == bits(reference)


def test_two_instances_in_one_process_are_independent(slave_factory):
    solo = slave_factory()
    solo.initialize()
    reference = solo.run(100, H)

    a, b = slave_factory(), slave_factory()
    a.initialize()
    torque = 2 * DEFAULT_TORQUE
    b.initialize(drive_torque=torque, load_torque=torque * Z_G / Z_P)
    rows_a, rows_b = [], []
    for _ in range(100):  # interleaved steps
        a.step(H)
        b.step(H)
        rows_a.append(a.outputs())
        rows_b.append(b.outputs())
    assert bits(np.array(rows_a)) == bits(reference), "instance a was disturbed by instance b"
    # b really runs its own model: twice the load gives about twice the mesh force.
    ratio = np.mean(np.array(rows_b)[:, COL["mesh_force"]]) / np.mean(reference[:, COL["mesh_force"]])
    assert ratio == pytest.approx(2.0, rel=0.05)


def test_instances_on_two_threads_match_a_serial_run(slave_factory):
    # Real masters drive one instance per thread; ctypes releases the GIL during the FMI calls,
    # so the two instances really run concurrently in the library.
    solo = slave_factory()
    solo.initialize()
    reference = solo.run(200, H)
    slaves = [slave_factory(), slave_factory()]
    for s in slaves:
        s.initialize()
    results, failures = [None, None], []

    def work(i):
        try:
            results[i] = slaves[i].run(200, H)
        except Exception as e:  # reported below: an exception in a thread would be lost
            failures.append(repr(e))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures, failures
    for r in results:
        assert bits(r) == bits(reference)


# --- model switch ---------------------------------------------------------------------------


def test_time_varying_backlash_changes_the_outputs(slave_factory, variables):
    b0_name = b0_parameter(variables)
    b0 = float(variables[b0_name].start)
    fixed = slave_factory()
    fixed.initialize(backlash_model=0)
    rf = fixed.run(300, H)
    tv = slave_factory()
    tv.initialize(backlash_model=1)
    rt = tv.run(300, H)

    bf, bt = rf[:, COL["backlash"]], rt[:, COL["backlash"]]
    assert np.all(bf == b0), "fixed model: b_t must equal the parameter b0"
    assert np.ptp(bt) > 0, "time-varying model: b_t does not vary"
    # The mesh force pushes the centres apart (x along the line of centres), which opens the
    # operating pressure angle and so the backlash: b_t > b0 on average.
    assert np.mean(bt) > b0
    assert np.mean(rt[:, COL["center_distance"]]) > np.mean(rf[:, COL["center_distance"]]) - 1e-12
    assert max_relative_difference(rf[:, COL["dte"]], rt[:, COL["dte"]]) > 1e-9
    # The model switch changes the dynamics, not the load path: both carry T_p / r_bp.
    for r in (rf, rt):
        assert np.mean(r[100:, COL["mesh_force"]]) == pytest.approx(DEFAULT_TORQUE / R_BP, rel=0.05)


# --- errors ---------------------------------------------------------------------------------


def test_do_step_before_initialisation_is_an_illegal_call(slave_factory):
    s = slave_factory()
    with pytest.raises(FMICallException) as exc:
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)
    assert exc.value.status == FMI2_ERROR
    assert "illegal call sequence" in errors_of(s.name).lower(), errors_of(s.name)


def test_wrong_guid_fails_to_instantiate_with_a_message(fmu_dir, model_description, slave_factory):
    from fmu_support import Slave

    name = "wrong_guid"
    with pytest.raises(Exception, match="instantiate"):
        Slave(fmu_dir, model_description, instance_name=name, guid="{00000000-0000-0000-0000-000000000000}")
    assert "guid" in errors_of(name).lower(), f"no GUID message logged: {LOG.messages(name)}"
    # The failure leaves nothing broken behind: a correct instantiation still works.
    s = slave_factory()
    s.initialize()
    assert np.all(np.isfinite(s.run(5, H)))


@pytest.mark.parametrize("name,value", [("pinion_speed", math.nan), ("drive_torque", math.nan),
                                        ("load_torque", math.inf)])
def test_non_finite_input_is_an_error_naming_the_input(slave_factory, name, value):
    s = slave_factory()
    s.initialize()
    s.run(5, H)
    with pytest.raises(FMICallException) as exc:
        s.set(**{name: value})
        s.step(H)  # an FMU may reject the value at the next doStep instead of in setReal
    assert exc.value.status == FMI2_ERROR
    assert name in errors_of(s.name), errors_of(s.name)


def test_negative_backlash_is_an_error_naming_the_parameter(slave_factory, variables):
    b0_name = b0_parameter(variables)
    s = slave_factory()
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as exc:
        s.set(**{b0_name: -1e-6})
        s.fmu.exitInitializationMode()  # where the parameter set is validated as a whole
    assert exc.value.status == FMI2_ERROR
    assert b0_name in errors_of(s.name), errors_of(s.name)


def test_unsupported_derivative_functions_return_an_error(slave_factory):
    s = slave_factory()
    s.initialize()
    with pytest.raises(FMICallException):
        s.fmu.getRealOutputDerivatives([s.vr("mesh_force")], [1])
    with pytest.raises(FMICallException):
        s.fmu.setRealInputDerivatives([s.vr("pinion_speed")], [1], [0.0])
    assert errors_of(s.name)
