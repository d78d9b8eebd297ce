"""Generates the SSP package of the two-stage reducer from OspSystemStructure.xml.

    python examples/two_stage/build_ssp.py [--out target/two_stage/TwoStageReducer.ssp]

The archive holds SystemStructure.ssd (components, connectors, connections and the fixed step
as the OSP annotation of DefaultExperiment), one parameter set <simulator>.ssv per simulator
(its start values) and resources/<Model>.fmu for every FMU the system uses, as the SSP
standard lays it out. Everything is generated from the OSP system structure, so the two forms
describe the same system by construction; the tests check that libcosim runs them to the same
bits. Build the FMUs first with `cargo run --release -p fmu-build`.
"""

from __future__ import annotations

import argparse
import sys
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

sys.path.insert(0, str(Path(__file__).resolve().parent))
import two_stage as ts  # noqa: E402

SSD_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')
SSV_NS = 'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'


def value_text(kind: str, value: object) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    return repr(value)  # repr of a float round-trips: the same double as the OSP file's


def ssv(sim: ts.Simulator) -> str:
    rows = "".join(f'    <ssv:Parameter name={quoteattr(n)}><ssv:{k} value="{value_text(k, v)}"/></ssv:Parameter>\n'
                   for n, (k, v) in sim.values.items())
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<!-- Generated from OspSystemStructure.xml by build_ssp.py: the start values of {sim.name}. -->\n'
            f'<ssv:ParameterSet {SSV_NS} version="1.0" name={quoteattr(sim.name)}>\n'
            f'  <ssv:Parameters>\n{rows}  </ssv:Parameters>\n</ssv:ParameterSet>\n')


def resource(sim: ts.Simulator) -> str:
    return f"resources/{sim.source.name}"


def ssd(system: ts.System) -> str:
    connected: dict[str, dict[str, str]] = {name: {} for name in system.simulators}
    for src, out, dst, inp in system.connections:
        connected[src][out] = "output"
        connected[dst][inp] = "input"
    elements = []
    for sim in system.simulators.values():
        kinds = {n: kind for n, kind, _ in ts.interface(sim.source)}
        connectors = "".join(f'          <ssd:Connector name={quoteattr(n)} kind="{c}"><ssc:{kinds[n]}/></ssd:Connector>\n'
                             for n, c in connected[sim.name].items())
        elements.append(
            f'      <ssd:Component name={quoteattr(sim.name)} type="application/x-fmu-sharedlibrary" '
            f'source={quoteattr(resource(sim))}>\n'
            f'        <ssd:Connectors>\n{connectors}        </ssd:Connectors>\n'
            f'        <ssd:ParameterBindings>\n'
            f'          <ssd:ParameterBinding source={quoteattr(sim.name + ".ssv")}/>\n'
            f'        </ssd:ParameterBindings>\n'
            f'      </ssd:Component>\n')
    connections = "".join(f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>\n'
                          for a, b, c, d in system.connections)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<!-- Generated from OspSystemStructure.xml by build_ssp.py (docs/workflows.md). -->\n'
            f'<ssd:SystemStructureDescription name="TwoStageReducer" version="1.0" {SSD_NS}>\n'
            f'  <ssd:System name="TwoStageReducer" description="Motor, two gear stages, three shafts and a fan load">\n'
            f'    <ssd:Elements>\n{"".join(elements)}    </ssd:Elements>\n'
            f'    <ssd:Connections>\n{connections}    </ssd:Connections>\n'
            f'  </ssd:System>\n'
            f'  <ssd:DefaultExperiment startTime="0.0">\n'
            f'    <ssd:Annotations>\n'
            f'      <ssc:Annotation type="com.opensimulationplatform">\n'
            f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{system.step!r}"/></osp:Algorithm>\n'
            f'      </ssc:Annotation>\n'
            f'    </ssd:Annotations>\n'
            f'  </ssd:DefaultExperiment>\n'
            f'</ssd:SystemStructureDescription>\n')


def build(out: Path = ts.SSP_PATH, osp_path: Path = ts.OSP_FILE) -> Path:
    system = ts.osp_system(osp_path)
    for sim in system.simulators.values():
        if not sim.source.is_file():
            raise SystemExit(f"{sim.source} does not exist: build it with `cargo run --release -p fmu-build`")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".ssp.tmp")
    # Fixed timestamps: the same sources and FMUs give the same archive bytes.
    stamp = (2020, 1, 1, 0, 0, 0)
    with zipfile.ZipFile(tmp, "w") as z:
        def add(name: str, data: bytes, compress: int) -> None:
            z.writestr(zipfile.ZipInfo(name, stamp), data, compress_type=compress)

        add("SystemStructure.ssd", ssd(system).encode(), zipfile.ZIP_DEFLATED)
        for sim in system.simulators.values():
            add(f"{sim.name}.ssv", ssv(sim).encode(), zipfile.ZIP_DEFLATED)
        for source in dict.fromkeys(sim.source for sim in system.simulators.values()):
            add(f"resources/{source.name}", source.read_bytes(), zipfile.ZIP_STORED)  # an FMU is a zip already
    tmp.replace(out)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--osp", type=Path, default=ts.OSP_FILE)
    ap.add_argument("--out", type=Path, default=ts.SSP_PATH)
    a = ap.parse_args(argv)
    print(f"wrote {build(a.out, a.osp)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
