"""The packaged FMU passes third-party validators and has the required interface."""

from __future__ import annotations

import math
import re
import subprocess
import zipfile

import pytest

from fmu_support import DEFAULT_SPEED, DEFAULT_TORQUE, INPUTS, MODEL_IDENTIFIER, OUTPUTS, REPO, Z_G, Z_P


def test_fmpy_validate_fmu_finds_no_problems(fmu_path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(fmu_path)
    assert problems == [], "fmpy validate_fmu:\n" + "\n".join(problems)


def test_fmutool_check_is_clean(fmu_path, fmutool):
    proc = subprocess.run([fmutool, "-input", fmu_path, "-check"], capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"fmutool -check exited {proc.returncode}:\n{log[-4000:]}"
    # The XSD checker's closing line: absent when the schema check did not run or failed.
    assert "compliant with FMI-2.0" in log, log[-4000:]
    errors = [line for line in log.splitlines() if line.startswith(("ERROR", "FATAL", "CRITICAL"))]
    assert not errors, "\n".join(errors)


def test_archive_layout(fmu_path):
    names = set(zipfile.ZipFile(fmu_path).namelist())
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{MODEL_IDENTIFIER}.so" in names
    assert "documentation/index.html" in names


def test_model_is_cosimulation_with_the_required_identifier(model_description):
    md = model_description
    assert md.fmiVersion == "2.0"
    assert md.coSimulation is not None, "no CoSimulation element"
    assert md.coSimulation.modelIdentifier == MODEL_IDENTIFIER
    # fmi2DoStep always integrates exactly to t + h, so masters may vary the step.
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate
    assert md.defaultExperiment is not None and md.defaultExperiment.stopTime is not None


def test_inputs_and_outputs_match_the_required_interface(variables):
    problems = []
    for names, causality in ((INPUTS, "input"), (OUTPUTS, "output")):
        for name, type_ in names.items():
            v = variables.get(name)
            if v is None:
                problems.append(f"{name}: missing")
            elif v.causality != causality or v.type != type_:
                problems.append(f"{name}: {v.causality} {v.type}, expected {causality} {type_}")
    assert not problems, "\n".join(problems)


def test_input_start_values(variables):
    def start(name):
        return float(variables[name].start)

    assert start("speed_in") == pytest.approx(DEFAULT_SPEED, rel=1e-12)
    assert start("torque_in") == pytest.approx(DEFAULT_TORQUE, rel=1e-12)
    # Balanced load: T_g = T_p r_bg / r_bp = T_p z_g / z_p for the default geometry.
    assert start("torque_load") == pytest.approx(DEFAULT_TORQUE * Z_G / Z_P, rel=1e-12)


def _params_fields() -> list[str]:
    """Field names of `pub struct Params` in crates/core/src/params.rs (the FMU's parameter names)."""
    text = (REPO / "crates" / "core" / "src" / "params.rs").read_text()
    body = re.search(r"pub struct Params \{(.*?)\n\}", text, re.S)
    assert body, "could not find `pub struct Params` in crates/core/src/params.rs"
    return re.findall(r"^\s*pub (\w+):", body.group(1), re.M)


# Params fields that the FMU exposes under another name, and why. Everything else keeps its
# name. A rename not listed here fails the test, so the mapping stays documented.
RENAMED = {
    # The output `backlash` is b_t(t); the parameter is the nominal half backlash b0 [m].
    "backlash": ("backlash_nominal", "parameter"),
    # SI in the XML: alpha0 in rad (display unit deg) instead of the core's degrees.
    "pressure_angle_deg": ("pressure_angle_nominal", "parameter"),
    # The operating point is driven by the inputs (start = the core's defaults).
    "drive_torque": ("torque_in", "input"),
    "load_torque": ("torque_load", "input"),
    "speed_rpm": ("speed_in", "input"),
}


def test_every_model_parameter_is_an_fmu_variable(variables):
    fields = _params_fields()
    assert len(fields) > 20, fields  # the parser found the struct, not a fragment of it
    problems = []
    for field in fields:
        name, causality = RENAMED.get(field, (field, "parameter"))
        v = variables.get(name)
        if v is None:
            problems.append(f"{field}: no FMU variable `{name}`")
        elif v.causality != causality:
            problems.append(f"{field}: `{name}` is {v.causality}, expected {causality}")
    assert not problems, "Params fields vs FMU variables:\n" + "\n".join(problems)
    # The model switches are Integer parameters (libcosim ignores Enumeration variables).
    for switch in ("backlash_model", "stiffness_model"):
        v = variables[switch]
        assert v.type == "Integer" and v.causality == "parameter", f"{switch}: {v.causality} {v.type}"


def test_nominal_pressure_angle_is_si(variables):
    v = variables["pressure_angle_nominal"]
    assert v.unit == "rad"
    assert float(v.start) == pytest.approx(math.radians(20.0), rel=1e-12)
