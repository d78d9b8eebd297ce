"""What the runners of the two-stage reducer share: paths, the system file read once, the
recorded variables, and the result file format.

The OSP system structure (OspSystemStructure.xml) is the one description of the system: the
fmpy master reads its simulators, start values, connections and step from it, and
build_ssp.py generates the SSP package's SystemStructure.ssd and parameter sets from it, so
the three forms cannot drift apart.

A result is a dict of NumPy arrays: "time" (the communication points after each step, s) and
"<simulator>.<variable>" for every input and output of every simulator. Read after a step, an
input holds the value the master set before that step, i.e. the value that acted during it
(libcosim transfers connected values only before the next step).
"""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
OSP_FILE = HERE / "OspSystemStructure.xml"
SSP_PATH = REPO / "target" / "two_stage" / "TwoStageReducer.ssp"

OSP_NS = {"osp": "http://opensimulationplatform.com/MSMI/OSPSystemStructure"}
CONVERT = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}


@dataclass
class Simulator:
    name: str
    source: Path  # the FMU, resolved against the system file's directory
    values: dict[str, tuple[str, object]] = field(default_factory=dict)  # {var: (type, value)}


@dataclass
class System:
    step: float
    simulators: dict[str, Simulator]
    # (output simulator, output variable, input simulator, input variable)
    connections: list[tuple[str, str, str, str]]


def osp_system(path: Path = OSP_FILE) -> System:
    """The system file: simulators with their start values, connections, base step. In each
    VariableConnection the first Variable is the output, the second the input."""
    root = ET.parse(path).getroot()
    sims = {}
    for sim in root.findall("osp:Simulators/osp:Simulator", OSP_NS):
        values = {}
        for iv in sim.findall("osp:InitialValues/osp:InitialValue", OSP_NS):
            (typed,) = list(iv)
            kind = typed.tag.split("}")[1]
            values[iv.attrib["variable"]] = (kind, CONVERT[kind](typed.attrib["value"]))
        name = sim.attrib["name"]
        sims[name] = Simulator(name, (path.parent / sim.attrib["source"]).resolve(), values)
    connections = []
    for vc in root.findall("osp:Connections/osp:VariableConnection", OSP_NS):
        a, b = vc.findall("osp:Variable", OSP_NS)
        connections.append((a.attrib["simulator"], a.attrib["name"], b.attrib["simulator"], b.attrib["name"]))
    if root.find("osp:Functions", OSP_NS) is not None:
        raise SystemExit(f"{path}: functions are not supported by the fmpy master")
    step = float(root.findtext("osp:BaseStepSize", namespaces=OSP_NS))
    return System(step, sims, connections)


def interface(fmu: Path) -> list[tuple[str, str, str]]:
    """(name, type, causality) of every Real or Integer input and output of an FMU, in
    value-reference order: what the runners record."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    out = [(v.name, v.type, v.causality) for v in md.modelVariables
           if v.causality in ("input", "output") and v.type in ("Real", "Integer")]
    return out


def recorded(system: System) -> list[str]:
    """The result's column names, "time" first."""
    names = ["time"]
    for sim in system.simulators.values():
        names += [f"{sim.name}.{n}" for n, _, _ in interface(sim.source)]
    return names


def write_csv(result: dict[str, np.ndarray], path: Path) -> None:
    names = list(result)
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
