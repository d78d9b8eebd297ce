"""The two-stage reducer of examples/two_stage/ in its three forms: OSP system structure and SSP
package in libcosim (subprocesses: an FMU error aborts libcosim's process), and the plain fmpy
master. They must agree, and the coupled system must behave physically: stage 2 turns with
stage 1's gear, power is conserved up to the damping losses, and a constant load gives a steady
state at the motor's operating point."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "two_stage"
sys.path.insert(0, str(EXAMPLE))

import two_stage as ts  # noqa: E402

STOP_TIME = 0.5  # s: 5000 steps of 1e-4 s; the transient is over after ~0.05 s
STEADY = (0.1, 0.5)  # s: the window the steady-state figures are taken over
Z = {"stage1": (27, 41), "stage2": (23, 47)}
CLI = Path(os.environ.get("GEARPAIR_CLI", REPO / "target" / "release" / "gearpair"))


def need(path: Path, how: str) -> Path:
    if not path.is_file():
        pytest.fail(f"{path} does not exist: {how}", pytrace=False)
    return path


@pytest.fixture(scope="module")
def fmu() -> Path:
    return need(ts.FMU_PATH, "build it with `cargo run --release -p fmu-build`")


def run_libcosim(kind: str, out: Path, extra: list[str]) -> dict[str, np.ndarray]:
    cmd = [sys.executable, str(EXAMPLE / "run_libcosim.py"), kind, "--stop-time", str(STOP_TIME),
           "--out", str(out), *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    # libcosim's FMI Library prints harmless errors about start attributes on stderr: only the
    # exit code counts.
    assert p.returncode == 0, f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-3000:]}"
    return ts.read_csv(out)


@pytest.fixture(scope="module")
def results(fmu, tmp_path_factory) -> dict[str, dict[str, np.ndarray]]:
    import build_ssp
    import run_fmpy

    tmp = tmp_path_factory.mktemp("two_stage")
    ssp = build_ssp.build(fmu, tmp / "TwoStageReducer.ssp")
    return {
        "fmpy": run_fmpy.run(STOP_TIME, fmu),
        "osp": run_libcosim("osp", tmp / "osp.csv", []),
        "ssp": run_libcosim("ssp", tmp / "ssp.csv", ["--ssp", str(ssp)]),
    }


@pytest.fixture(scope="module")
def derived(tmp_path_factory) -> dict[str, dict[str, float]]:
    """Derived quantities (damping coefficients, masses, inertias) of both stages from the CLI,
    for the stage parameters of the system file."""
    need(CLI, "build it with `cargo build --release --bin gearpair`")
    system = ts.osp_system()
    names = {"teeth_pinion", "teeth_gear", "module", "face_width", "bore_diameter_pinion",
             "bore_diameter_gear", "inertia_pinion", "inertia_gear"}
    out = {}
    for stage, values in system["simulators"].items():
        toml = "".join(f"{n} = {v!r}\n" for n, (_, v) in values.items() if n in names)
        path = tmp_path_factory.mktemp("params") / f"{stage}.toml"
        path.write_text(toml)
        p = subprocess.run([str(CLI), "params", "--params", str(path), "--json"],
                           capture_output=True, text=True, check=True)
        out[stage] = {e["name"]: e["value"] for e in json.loads(p.stdout)["derived"]}
    return out


def window(r: dict[str, np.ndarray], a: float = STEADY[0], b: float = STEADY[1]) -> np.ndarray:
    return (r["time"] > a + 1e-12) & (r["time"] <= b + 1e-12)


# ---------------------------------------------------------------------------------------------


def test_osp_and_ssp_files_describe_the_same_system():
    osp = ts.osp_system()
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    for stage, values in osp["simulators"].items():
        root = ET.parse(ts.SSP_SOURCES / f"{stage}.ssv").getroot()
        ssv = {}
        for p in root.findall("ssv:Parameters/ssv:Parameter", ns):
            (typed,) = list(p)
            kind = typed.tag.split("}")[1]
            conv = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}[kind]
            ssv[p.attrib["name"]] = (kind, conv(typed.attrib["value"]))
        assert ssv == values, stage

    ssd = ET.parse(ts.SSP_SOURCES / "SystemStructure.ssd").getroot()
    conns = set()
    for c in ssd.findall("ssd:System/ssd:Connections/ssd:Connection", ns):
        lt = c.find("ssc:LinearTransformation", ns)
        key = (c.attrib["startElement"], c.attrib["startConnector"], c.attrib["endElement"],
               c.attrib["endConnector"])
        conns.add(key + ((float(lt.attrib["offset"]), float(lt.attrib["factor"])) if lt is not None
                         else ()))
    oroot = ET.parse(ts.OSP_FILE).getroot()
    expected = set()
    for vc in oroot.findall("osp:Connections/osp:VariableConnection", ts.OSP_NS):
        a, b = vc.findall("osp:Variable", ts.OSP_NS)
        expected.add((a.attrib["simulator"], a.attrib["name"], b.attrib["simulator"], b.attrib["name"]))
    # The OSP motor function from stage1.pinion_shaft_speed to stage1.drive_torque is the SSD's
    # connection with a linear transformation.
    expected.add(("stage1", "pinion_shaft_speed", "stage1", "drive_torque") + osp["motor"])
    assert conns == expected


def test_the_three_forms_agree(results):
    ref = results["osp"]
    assert len(ref["time"]) == round(STOP_TIME / 1e-4)
    for form in ("fmpy", "ssp"):
        other = results[form]
        for name, x in ref.items():
            scale = max(float(np.abs(x).max()), 1e-300)
            diff = float(np.abs(other[name] - x).max())
            # Same algorithm, same doubles passed to the FMU: agreement to rounding.
            assert diff <= 1e-12 * scale, f"{form} vs osp: {name} differs by {diff:g} (scale {scale:g})"


def test_stage2_turns_with_the_gear_of_stage1(results):
    r = results["osp"]
    # Jacobi coupling: stage 2's input over step k is stage 1's output at the end of step k-1.
    assert np.array_equal(r["stage2.pinion_speed"][1:], r["stage1.gear_shaft_speed"][:-1])
    m = window(r)
    # Pinion 2 rides on the shaft: its own vibratory speed is frozen (measured < 1e-5 rad/s,
    # 1e-7 of the speed, against 0.5 rad/s of vibration of gear 1) ...
    assert np.abs(r["stage2.pinion_shaft_speed"] - r["stage2.pinion_speed"]).max() < 1e-6 * r["stage2.pinion_speed"].mean()
    # ... and the mean speeds follow the tooth ratios (to 1e-4: the vibratory speeds average
    # out over the window only to ~1e-5 of the speed).
    w1 = r["stage1.pinion_shaft_speed"][m].mean()
    (zp1, zg1), (zp2, zg2) = Z["stage1"], Z["stage2"]
    assert r["stage1.gear_shaft_speed"][m].mean() == pytest.approx(w1 * zp1 / zg1, rel=1e-4)
    assert r["stage2.gear_shaft_speed"][m].mean() == pytest.approx(w1 * zp1 / zg1 * zp2 / zg2, rel=1e-4)
    # The gear vibrates, and so does the speed stage 2 receives: the coupling is dynamic.
    assert r["stage2.pinion_speed"][m].std() > 1e-3 * r["stage2.pinion_speed"][m].mean()


def step_work(r, stage: str, torque: str, body: str) -> np.ndarray:
    """Work of an input torque over each communication step: the torque is held over the step,
    so the work is exactly torque x (nominal + vibratory) rotation of its body."""
    zp, zg = Z[stage]
    nominal = r[f"{stage}.pinion_speed"] * (1.0 if body == "p" else zp / zg)
    h = np.diff(np.concatenate([[0.0], r["time"]]))
    theta = r[f"{stage}.theta_{body}"]
    dtheta = np.diff(np.concatenate([[np.nan], theta]))
    return r[f"{stage}.{torque}"] * (nominal * h + dtheta)


def damping_power(r, stage: str, d: dict[str, float]) -> np.ndarray:
    """Power dissipated by mesh damping (in contact only, c_m f1^2) and bearing damping."""
    s = lambda n: r[f"{stage}.{n}"]  # noqa: E731
    contact = s("contact")
    f1 = s("dte_rate") - np.sign(contact) * s("backlash_rate")
    mesh = d["mesh_damping"] * f1**2 * (contact != 0)
    bearings = (d["bearing_damping_pinion_x"] * s("vx_p") ** 2 + d["bearing_damping_pinion_y"] * s("vy_p") ** 2
                + d["bearing_damping_gear_x"] * s("vx_g") ** 2 + d["bearing_damping_gear_y"] * s("vy_g") ** 2)
    return mesh + bearings


def test_steady_power_balance(results, derived):
    r = results["osp"]
    m = window(r)
    span = STEADY[1] - STEADY[0]
    p_drive = step_work(r, "stage1", "drive_torque", "p")[m].sum() / span  # motor on pinion 1
    p_load = step_work(r, "stage2", "load_torque", "g")[m].sum() / span  # load on gear 2
    # Mean damping power: the samples are 1e-4 s apart; the mean of a stationary signal's
    # samples over many mesh periods is its time mean (no harmonic of 675 or 379 Hz aliases
    # to zero frequency at 10 kHz).
    losses = sum(damping_power(r, s, derived[s])[m].mean() for s in ts.STAGES)
    print(f"drive {p_drive:.4f} W, load {p_load:.4f} W, damping {losses:.4f} W, "
          f"drive - load - damping {p_drive - p_load - losses:+.4f} W")
    assert p_drive == pytest.approx(10.0 * 1500 * math.pi / 30, rel=1e-3)  # 1571 W
    assert 0 < losses < 1e-3 * p_drive
    # Tolerance 1e-3 of the drive power (1.6 W). What the balance does not count is measured
    # at 0.1-0.6 W (docs/workflows.md): the work that the kinematic speed inputs do (they impose
    # the rotation without an inertial torque and drive the parametric excitation, which feeds
    # the damping), and the Jacobi delay at the shaft (0.10 W at 1e-4 s, halving with the step).
    # A coupling that lost 0.1 % of the torque or used a wrong ratio would exceed it.
    assert abs(p_drive - p_load - losses) < 1e-3 * p_drive


def test_steady_state_at_constant_load(fmu):
    import run_fmpy

    system = ts.osp_system()
    offset, factor = system["motor"]
    balanced = system["simulators"]["stage2"]["load_torque"][1]
    (zp1, zg1), (zp2, zg2) = Z["stage1"], Z["stage2"]
    ratio = (zg1 / zp1) * (zg2 / zp2)
    for load in (balanced, 0.9 * balanced):
        r = run_fmpy.run(0.6, fmu, overrides={"stage2": {"load_torque": ("Real", load)}})
        # The motor's operating point: its torque equals the load reflected to the pinion.
        torque = load / ratio
        speed = (offset - torque) / -factor
        # The mean over the steady window 0.1-0.6 s, and over its two 0.25 s halves (steady:
        # no drift left from the start-up). The coupled reducer does not settle to a
        # periodic motion: its torques carry the two mesh frequencies and combination tones
        # down to tens of Hz (motor torque std 3.5 % of its mean), and a window's mean
        # scatters. Measured at 0.9 of the balanced load, at rel_tol 1e-6 ... 1e-9 and two
        # step caps: the whole window +5e-4 ... +2.9e-3 from the prediction (mean 1.9e-3,
        # std 7.5e-4), the halves -1e-4 ... +3.4e-3, not converging with the tolerance (the
        # motion is sensitive to small perturbations); at the balanced load the mean
        # converges (-3.4e-4, halves -6.5e-4 and -3e-5). Hence 5e-3 on the torque and the
        # force over the whole window (a twentieth of the 10 % load step between the two
        # cases) and 1e-3 on the speeds (through the motor's slope, 5e-3 of torque is 9e-4
        # of speed; the two loads' speeds differ by 2.1 %); 1.5 times that on the halves.
        # test_steady_power_balance holds the coupling itself to 1e-3 of the power.
        windows = [(window(r, 0.1, 0.6), 1.0), (window(r, 0.1, 0.35), 1.5), (window(r, 0.35, 0.6), 1.5)]
        for name, expected, rel in (("stage1.pinion_shaft_speed", speed, 1e-3),
                                    ("stage1.drive_torque", torque, 5e-3),
                                    ("stage2.gear_shaft_speed", speed / ratio, 1e-3),
                                    ("stage2.mesh_force", load / (zg2 * 3e-3 / 2 * math.cos(math.radians(20))), 5e-3)):
            means = [r[name][w].mean() for w, _ in windows]
            for x, (_, widen) in zip(means, windows):
                assert x == pytest.approx(expected, rel=widen * rel), f"{name} at load {load:.3f} N m: {means}"
        assert r["stage1.contact_losses"][-1] == 0 and r["stage2.contact_losses"][-1] == 0
