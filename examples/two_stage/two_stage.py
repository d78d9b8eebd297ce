"""What the three runners of the two-stage example share: paths, the recorded variables, the
system file's parameters, and the result file format.

A result is a dict of NumPy arrays: "time" (the communication points after each step, s) and
"<stage>.<variable>" for every recorded variable of both stages. Inputs are recorded too: read
after a step, an input holds the value the master set before that step, i.e. the value that
acted during it (libcosim transfers connected values only before the next step).
"""

from __future__ import annotations

import csv
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
OSP_FILE = HERE / "OspSystemStructure.xml"
SSP_SOURCES = HERE / "ssp"
FMU_PATH = Path(os.environ.get("SPURGEAR_FMU", REPO / "target" / "fmu" / "SpurGearPair.fmu"))
SSP_PATH = REPO / "target" / "two_stage" / "TwoStageReducer.ssp"
STAGES = ("stage1", "stage2")

OSP_NS = {"osp": "http://opensimulationplatform.com/MSMI/OSPSystemStructure"}

# Recorded per stage: the three inputs and the outputs the tests and the power balance need.
REAL_VARIABLES = (
    "pinion_speed", "drive_torque", "load_torque",
    "mesh_force", "dte", "dte_rate", "backlash", "backlash_rate", "mesh_stiffness", "mesh_phase",
    "x_p", "y_p", "theta_p", "x_g", "y_g", "theta_g",
    "vx_p", "vy_p", "omega_p", "vx_g", "vy_g", "omega_g",
    "gear_shaft_speed", "pinion_shaft_speed", "torque_reaction",
)
INTEGER_VARIABLES = ("contact", "contact_losses")
VARIABLES = REAL_VARIABLES + INTEGER_VARIABLES


def osp_system(path: Path = OSP_FILE) -> dict:
    """The system file's contents the fmpy master needs: per simulator its start values
    ({name: (type, value)}), the motor's linear transformation (offset, factor), the base step.
    """
    root = ET.parse(path).getroot()
    sims: dict[str, dict[str, tuple[str, float | int | bool]]] = {}
    for sim in root.findall("osp:Simulators/osp:Simulator", OSP_NS):
        values = {}
        for iv in sim.findall("osp:InitialValues/osp:InitialValue", OSP_NS):
            (typed,) = list(iv)
            kind = typed.tag.split("}")[1]
            text = typed.attrib["value"]
            value = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}[kind](text)
            values[iv.attrib["variable"]] = (kind, value)
        sims[sim.attrib["name"]] = values
    motor = root.find("osp:Functions/osp:LinearTransformation[@name='motor']", OSP_NS)
    step = float(root.findtext("osp:BaseStepSize", namespaces=OSP_NS))
    return {
        "simulators": sims,
        "motor": (float(motor.attrib.get("offset", 0.0)), float(motor.attrib.get("factor", 1.0))),
        "step": step,
    }


def write_csv(result: dict[str, np.ndarray], path: Path) -> None:
    names = ["time"] + [f"{s}.{v}" for s in STAGES for v in VARIABLES]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*(result[n] for n in names)):
            w.writerow([repr(float(x)) for x in row])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        r = csv.reader(f)
        names = next(r)
        data = np.array([[float(x) for x in row] for row in r])
    return {n: data[:, i] for i, n in enumerate(names)}
