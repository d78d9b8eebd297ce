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

    assert start("pinion_speed") == pytest.approx(DEFAULT_SPEED, rel=1e-12)
    assert start("drive_torque") == pytest.approx(DEFAULT_TORQUE, rel=1e-12)
    # Balanced load: T_g = T_p r_bg / r_bp = T_p z_g / z_p for the default geometry.
    assert start("load_torque") == pytest.approx(DEFAULT_TORQUE * Z_G / Z_P, rel=1e-12)


def test_every_parameter_of_the_cli_is_an_fmu_variable_of_the_same_name(variables, gearpair_cli):
    """One spelling: what `gearpair params --json` lists (the core's parameter table) is what
    the FMU calls its variables; the operating point is the FMU's inputs."""
    import json

    listed = json.loads(subprocess.run([gearpair_cli, "params", "--json"], check=True,
                                       capture_output=True, text=True).stdout)["parameters"]
    assert len(listed) > 30, listed
    problems = []
    for p in listed:
        causality = "input" if p["role"] == "operating_point" else "parameter"
        v = variables.get(p["name"])
        if v is None:
            problems.append(f"{p['name']}: no FMU variable of that name")
        elif v.causality != causality:
            problems.append(f"{p['name']}: {v.causality}, expected {causality}")
        elif v.type == "Real" and p["unit"] and v.unit is None:
            problems.append(f"{p['name']}: no unit in the FMU")
    assert not problems, "CLI parameters vs FMU variables:\n" + "\n".join(problems)
    # The model switches are Integer parameters (libcosim ignores Enumeration variables).
    for switch in ("backlash_model", "stiffness_model"):
        v = variables[switch]
        assert v.type == "Integer" and v.causality == "parameter", f"{switch}: {v.causality} {v.type}"


def test_nominal_pressure_angle_is_si(variables):
    v = variables["pressure_angle_nominal"]
    assert v.unit == "rad"
    assert float(v.start) == pytest.approx(math.radians(20.0), rel=1e-12)
