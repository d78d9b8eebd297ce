"""The two-stage reducer of examples/two_stage/ — motor → input shaft → stage 1 → intermediate
shaft → stage 2 → output shaft → fan load, every body its own — in its three forms: OSP system
structure and SSP package in libcosim (subprocesses: an FMU error aborts libcosim's process),
and the plain fmpy master. They must agree to the bit, and the coupled system must behave
physically: power in = power out + dissipation + stored, mean torques and speeds in the tooth
ratios, and a coupling error that falls at first order with the communication step."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "two_stage"
sys.path.insert(0, str(EXAMPLE))

import two_stage as ts  # noqa: E402

STOP_TIME = 0.3  # s: 6000 steps of 5e-5 s; the start transient is over after ~0.08 s
STEADY = (0.1, 0.3)  # s: the window the steady-state figures are taken over
Z = {"stage1": (27, 41), "stage2": (23, 47)}
# Each shaft: (its simulator, end a's body, end b's body) as OspSystemStructure.xml connects it.
SHAFTS = {
    "input_shaft": ("motor.", "stage1.pinion_shaft_"),
    "intermediate_shaft": ("stage1.gear_shaft_", "stage2.pinion_shaft_"),
    "output_shaft": ("stage2.gear_shaft_", "load."),
}


@pytest.fixture(scope="module")
def system() -> ts.System:
    system = ts.osp_system()
    for sim in system.simulators.values():
        if not sim.source.is_file():
            pytest.fail(f"{sim.source} does not exist: build it with `cargo run --release -p fmu-build`",
                        pytrace=False)
    return system


def parameter(system: ts.System, sim: str, name: str) -> float:
    """A simulator's parameter: its start value in the system file, else the FMU's default."""
    from fmpy import read_model_description

    s = system.simulators[sim]
    if name in s.values:
        return float(s.values[name][1])
    (v,) = [v for v in read_model_description(str(s.source)).modelVariables if v.name == name]
    return float(v.start)


def run_libcosim(kind: str, out: Path, extra: list[str]) -> dict[str, np.ndarray]:
    cmd = [sys.executable, str(EXAMPLE / "run_libcosim.py"), kind, "--stop-time", str(STOP_TIME),
           "--out", str(out), *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    # libcosim's FMI Library prints harmless errors about start attributes on stderr: only the
    # exit code counts.
    assert p.returncode == 0, f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-3000:]}"
    return ts.read_csv(out)


@pytest.fixture(scope="module")
def results(system, tmp_path_factory) -> dict[str, dict[str, np.ndarray]]:
    import build_ssp
    import run_fmpy

    tmp = tmp_path_factory.mktemp("two_stage")
    ssp = build_ssp.build(tmp / "TwoStageReducer.ssp")
    return {
        "fmpy": run_fmpy.run(STOP_TIME),
        "osp": run_libcosim("osp", tmp / "osp.csv", []),
        "ssp": run_libcosim("ssp", tmp / "ssp.csv", ["--ssp", str(ssp)]),
    }


def window(r: dict[str, np.ndarray], a: float = STEADY[0], b: float = STEADY[1]) -> np.ndarray:
    return (r["time"] >= a - 1e-12) & (r["time"] <= b + 1e-12)


# ---------------------------------------------------------------------------------------------


def test_the_ssp_package_is_the_osp_system(system, tmp_path):
    """build_ssp.py writes what the system file says: every connection, every start value,
    the step, one FMU per model."""
    import xml.etree.ElementTree as ET

    import build_ssp

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    with zipfile.ZipFile(build_ssp.build(tmp_path / "p.ssp")) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        conns = [(c.attrib["startElement"], c.attrib["startConnector"], c.attrib["endElement"],
                  c.attrib["endConnector"]) for c in root.iter(f"{{{ns['ssd']}}}Connection")]
        assert conns == system.connections
        (fixed,) = root.iter(f"{{{ns['osp']}}}FixedStepAlgorithm")
        assert float(fixed.attrib["baseStepSize"]) == system.step
        for sim in system.simulators.values():
            ps = ET.fromstring(z.read(f"{sim.name}.ssv"))
            values = {}
            for p in ps.iter(f"{{{ns['ssv']}}}Parameter"):
                (typed,) = list(p)
                kind = typed.tag.split("}")[1]
                values[p.attrib["name"]] = (kind, ts.CONVERT[kind](typed.attrib["value"]))
            assert values == sim.values, sim.name
            assert z.read(f"resources/{sim.source.name}") == sim.source.read_bytes()


def test_the_three_forms_agree_to_the_bit(results):
    ref = results["osp"]
    assert len(ref["time"]) == round(STOP_TIME / 5e-5)
    assert len(ref) > 100  # every input and output of the seven simulators
    for form in ("fmpy", "ssp"):
        other = results[form]
        assert set(other) == set(ref)
        # Same algorithm, same doubles passed to the FMUs in the same order: the same bits.
        differ = [name for name, x in ref.items() if not np.array_equal(other[name], x)]
        assert not differ, f"{form} vs osp: {len(differ)} variables differ, e.g. {differ[:5]}"


def test_the_connections_carry_what_the_docs_say(results):
    r = results["osp"]
    # Jacobi: an input over step k is the output at the end of step k-1 ...
    assert np.array_equal(r["stage1.drive_torque"][1:], r["input_shaft.torque_b"][:-1])
    assert np.array_equal(r["stage1.load_torque"][1:], r["intermediate_shaft.torque_b"][:-1])
    assert np.array_equal(r["stage2.drive_torque"][1:], r["intermediate_shaft.torque_b"][:-1])
    assert np.array_equal(r["load.shaft_torque"][1:], r["output_shaft.torque_b"][:-1])
    assert np.array_equal(r["intermediate_shaft.speed_b"][1:], r["stage2.pinion_shaft_speed"][:-1])
    # ... and the shafts' torques are the spring-damper law of those inputs.
    for shaft in SHAFTS:
        s = lambda n: r[f"{shaft}.{n}"]  # noqa: E731
        assert np.array_equal(s("torque_b"), -s("torque_a"))
        assert np.allclose(s("twist"), s("angle_a") - s("angle_b"), rtol=1e-12, atol=1e-15)


def trapezoid(r, x: np.ndarray, m: np.ndarray) -> float:
    return float(np.trapezoid(x[m], r["time"][m]))


def delta(x: np.ndarray, m: np.ndarray) -> float:
    return float(x[m][-1] - x[m][0])


def test_steady_power_balance(results, system):
    """Over the steady window, with mean powers (work / window length):

        P_motor = P_load + D_stage1 + D_stage2 + D_shafts + dE/dt + R

    P_motor = ∫ T_m ω_m (motor `power`), P_load = ∫ T_L ω_L (load `power`), both by the
    trapezoidal rule on the 5e-5 s samples; D_stage = the increase of each gear pair's
    `energy_dissipated` (mesh and bearing damping, integrated by the FMU); D_shafts =
    ∫ c (ω_a − ω_b)² of each shaft on its bodies' speeds; dE = the change of the stored energy:
    ½ J ω² of motor and load, each pair's `energy_kinetic` + `energy_elastic`, ½ k twist² of
    each shaft. The droop motor and the fan are ideal: no losses of their own. R, the residual,
    has two parts: the work the gear pairs' parametric mesh excitation does (their model is not
    conservative with a varying stiffness: docs/model.md §6), which each pair's own outputs
    measure as W_T − ΔE − D, and the Jacobi exchange at the three shafts (the held torques do
    not do the work a continuous shaft would), which falls with the step."""
    r = results["osp"]
    m = window(r)
    span = float(r["time"][m][-1] - r["time"][m][0])
    p_in = trapezoid(r, r["motor.power"], m) / span
    p_out = trapezoid(r, r["load.power"], m) / span
    d_stages = sum(delta(r[f"{s}.energy_dissipated"], m) for s in Z) / span
    d_shafts = 0.0
    stored = 0.0
    for shaft, (a, b) in SHAFTS.items():
        k, c = parameter(system, shaft, "stiffness"), parameter(system, shaft, "damping")
        d_shafts += c * trapezoid(r, (r[a + "speed"] - r[b + "speed"]) ** 2, m) / span
        stored += delta(0.5 * k * (r[a + "angle"] - r[b + "angle"]) ** 2, m)
    for body in ("motor", "load"):
        stored += delta(0.5 * parameter(system, body, "inertia") * r[f"{body}.speed"] ** 2, m)
    stored += sum(delta(r[f"{s}.energy_kinetic"] + r[f"{s}.energy_elastic"], m) for s in Z)
    residual = p_in - p_out - d_stages - d_shafts - stored / span
    parametric = sum(delta(r[f"{s}.work_torques"] - r[f"{s}.energy_kinetic"] - r[f"{s}.energy_elastic"]
                           - r[f"{s}.energy_dissipated"], m) for s in Z) / span
    print(f"\nP_motor {p_in:.4f} W, P_load {p_out:.4f} W, D_stages {d_stages:.4f} W, D_shafts "
          f"{d_shafts:.4f} W, dE/dt {stored / span:+.4f} W, residual {residual:+.4f} W "
          f"({residual / p_in:+.2e} of P_motor), of which parametric {parametric:+.4f} W, "
          f"coupling {residual - parametric:+.4f} W")
    # The operating point: 10 N·m at 1500 rpm.
    assert p_in == pytest.approx(10.0 * 1500 * math.pi / 30, rel=2e-3)
    # The losses are real and small: mesh and bearing damping, shaft damping.
    assert 0 < d_stages < 1e-3 * p_in and 0 < d_shafts < 1e-3 * p_in
    # The balance: within 0.5 % of the input power (measured 2.3e-4 at 5e-5 s) ...
    assert abs(residual) < 5e-3 * p_in
    # ... and, sharper, what is left after the pairs' own parametric work is the shafts' Jacobi
    # exchange: measured -1.6e-1 W at 5e-5 s (-8e-2 W at 2.5e-5 s, first order), i.e. 1.0e-4
    # of P_motor; a torque lost at a connection or a wrong ratio would exceed 2e-4.
    assert abs(residual - parametric) < 2e-4 * p_in


def test_mean_torques_and_speeds_obey_the_gear_ratios(results):
    r = results["osp"]
    m = window(r)
    t_in, t_mid, t_out = (r[f"{s}.torque_b"][m].mean() for s in SHAFTS)
    (zp1, zg1), (zp2, zg2) = Z["stage1"], Z["stage2"]
    print(f"\nmean shaft torques {t_in:.5f}, {t_mid:.5f}, {t_out:.5f} N·m; ratios "
          f"{t_mid / t_in / (zg1 / zp1) - 1:+.2e}, {t_out / t_mid / (zg2 / zp2) - 1:+.2e} from z_g/z_p")
    # Torques: the pair's damping and the transmission error's varying lever (docs/model.md §5)
    # move the mean ratio by 1.8e-4 and -3.0e-4 (measured); a tenth of a tooth's ratio is 2e-3.
    assert t_mid / t_in == pytest.approx(zg1 / zp1, rel=1e-3)
    assert t_out / t_mid == pytest.approx(zg2 / zp2, rel=1e-3)
    # The motor's droop law at the fan's operating point: 10 N·m at 1500 rpm.
    assert t_in == pytest.approx(10.0, rel=2e-3)
    # Speeds: the teeth do not slip; over the window the angles advance in the tooth ratio up
    # to the vibration (measured 4e-7 and 2.6e-6).
    for s, (zp, zg) in Z.items():
        ratio = delta(r[f"{s}.gear_shaft_angle"], m) / delta(r[f"{s}.pinion_shaft_angle"], m)
        assert ratio == pytest.approx(zp / zg, rel=1e-5), s
    # The intermediate shaft turns gear 1 and pinion 2 together: over the window (20.7 rad)
    # their angles advance alike up to the twist's vibration (~2e-4 rad, 0.9 N·m / 6283 N·m/rad
    # and more), and its mean twist is its mean torque over its stiffness.
    a, b = r["stage1.gear_shaft_angle"], r["stage2.pinion_shaft_angle"]
    assert abs(delta(a, m) - delta(b, m)) < 5e-4
    twist = (a - b)[m].mean()
    assert twist * 6283.185307179586 == pytest.approx(t_mid, rel=2e-3)


def test_the_coupling_error_falls_at_first_order_with_the_step():
    """From the same start, 0.01 s (the start transient, with a contact loss of stage 2) at
    5e-5, 2.5e-5 and 1.25e-5 s against 1.25e-6 s. The error of each sampled variable (RMS over
    the common 5e-5 s grid) must halve with the step: Jacobi holds each input over a step, a
    first-order method. With the reference a tenth of the finest step, the observed order of
    an exactly first-order error is log2((4 - 0.1) / (2 - 0.1)) = 1.04 and 1.08."""
    import run_fmpy

    steps = (5e-5, 2.5e-5, 1.25e-5)
    ref_step = 1.25e-6
    names = ("motor.speed", "stage1.pinion_shaft_angle", "input_shaft.torque_b", "intermediate_shaft.torque_b",
             "output_shaft.torque_b", "stage2.gear_shaft_speed", "load.speed", "stage1.dte", "stage2.dte")
    duration = 0.01

    def sampled(h: float) -> dict[str, np.ndarray]:
        r = run_fmpy.run(duration, step=h)
        k = round(5e-5 / h)
        assert r["time"][k - 1] == pytest.approx(5e-5, rel=1e-12)
        return {n: r[n][k - 1::k] for n in names}

    ref = sampled(ref_step)
    errors = {n: [] for n in names}
    for h in steps:
        r = sampled(h)
        for n in names:
            errors[n].append(float(np.sqrt(np.mean((r[n] - ref[n]) ** 2))))
    print("\nRMS coupling error over 0.01 s at 5e-5, 2.5e-5, 1.25e-5 s (orders):")
    for n, e in errors.items():
        orders = [math.log2(e[0] / e[1]), math.log2(e[1] / e[2])]
        print(f"  {n:28s} {e[0]:.3e} {e[1]:.3e} {e[2]:.3e}   {orders[0]:.2f} {orders[1]:.2f}")
        # Measured 1.08-1.46 for the coarse pair (not yet asymptotic), 1.09-1.23 for the fine.
        assert 0.8 < orders[0] < 1.7, (n, e, orders)
        assert 0.8 < orders[1] < 1.4, (n, e, orders)


def pair_inertias(system: ts.System, stage: str, tmp: Path) -> tuple[float, float]:
    """Pinion and gear inertia of a stage (derived from its geometry unless set), from the CLI."""
    import json

    cli = Path(os.environ.get("GEARPAIR_CLI", REPO / "target" / "release" / "gearpair"))
    if not cli.is_file():
        pytest.fail(f"{cli} does not exist: build it with `cargo build --release --bin gearpair`", pytrace=False)
    geometry = {n: v for n, (_, v) in system.simulators[stage].values.items()
                if n in ("teeth_pinion", "teeth_gear", "module", "face_width", "bore_diameter_pinion",
                         "bore_diameter_gear", "inertia_pinion", "inertia_gear")}
    path = tmp / f"{stage}.toml"
    path.write_text("".join(f"{n} = {v!r}\n" for n, v in geometry.items()))
    p = subprocess.run([str(cli), "params", "--params", str(path), "--json"], capture_output=True, text=True,
                       check=True)
    derived = {e["name"]: e["value"] for e in json.loads(p.stdout)["derived"]}
    return derived["inertia_pinion_used"], derived["inertia_gear_used"]


def test_the_step_resolves_the_stiffest_torsional_mode(system, tmp_path):
    """The design rule of docs/workflows.md: the shafts' torques reach their bodies 1 to 2
    steps late, which removes damping ~ ω h, so the communication step must be small against
    the period of the chain's highest torsional mode. Modes of the chain with rigid meshes
    (motor, pair 1 referred to its pinion, pair 2 referred to its pinion, load; the shafts
    between them), from the system file's parameters and the pairs' inertias."""
    (zp1, zg1), (zp2, zg2) = Z["stage1"], Z["stage2"]
    r1, r2 = zp1 / zg1, zp2 / zg2
    (ip1, ig1), (ip2, ig2) = pair_inertias(system, "stage1", tmp_path), pair_inertias(system, "stage2", tmp_path)
    mass = np.diag([parameter(system, "motor", "inertia"), ip1 + ig1 * r1**2, ip2 + ig2 * r2**2,
                    parameter(system, "load", "inertia")])
    stiffness = np.zeros((4, 4))
    for shaft, lever in (("input_shaft", [1, -1, 0, 0]), ("intermediate_shaft", [0, r1, -1, 0]),
                         ("output_shaft", [0, 0, r2, -1])):
        a = np.array(lever, dtype=float)
        stiffness += parameter(system, shaft, "stiffness") * np.outer(a, a)
    omega = np.sort(np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(mass, stiffness)))))
    print(f"\ntorsional modes {', '.join(f'{w / (2 * math.pi):.1f}' for w in omega)} Hz; "
          f"highest: ω h = {omega[-1] * system.step:.3f}")
    assert omega[0] < 1e-3  # the free rigid-body rotation
    assert omega[-1] * system.step < 0.2
