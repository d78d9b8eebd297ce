"""A co-simulated run-up through the first mesh resonance and back down: Motor.fmu (droop law,
ramping set-point) → TorsionalShaft.fmu → SpurGearPair.fmu (torque-driven) → TorsionalShaft.fmu
→ Load.fmu (constant torque), in the fmpy master of examples/two_stage (libcosim's fixed-step
Jacobi algorithm); compared with the native `gearpair runup` on the same ramp.

    python examples/runup/run_runup.py [--rpm-low 3000] [--rpm-high 5500] [--ramp-time 4]
        [--out runup_cosim.csv] [--plot runup_cosim.png] [--no-native]

The pinion speed is an output of the coupled system: the master only ramps the motor's
set-point, ω_set(t) = Ω(t) + T_0 / k_d, so that the motor's torque is T_0 + k_d (Ω(t) − ω),
the law the native run-up applies to the pinion directly. `--plot` needs matplotlib.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO / "examples" / "two_stage"))
import run_fmpy  # noqa: E402
import two_stage as ts  # noqa: E402

OSP_FILE = HERE / "OspSystemStructure.xml"
CLI = Path(os.environ.get("GEARPAIR_CLI", REPO / "target" / "release" / "gearpair"))
T0 = 10.0  # N·m: the motor torque at a steady set-point (the pair's default drive torque)
RPM = 30 / math.pi  # rad/s → rpm
# Onset rule of `gearpair runup` (RunUp::first_loss_speed): the first contact loss such that
# at least PERSIST losses, itself included, fall within the next WINDOW_S.
WINDOW_S, PERSIST = 0.01, 5


@dataclass
class Plan:
    """The set-point Ω(t): rpm_low → rpm_high in ramp_time, dwell, and back (as the native)."""
    rpm_low: float = 3000.0
    rpm_high: float = 5500.0
    ramp_time: float = 4.0
    dwell: float = 0.0
    down: bool = True  # False: the ramp up only (the test's short run)

    @property
    def duration(self) -> float:
        return self.ramp_time * (2 if self.down else 1) + self.dwell

    def setpoint(self, t: float) -> tuple[float, int]:
        """(Ω in rad/s, direction: 1 up and dwell, -1 down)."""
        lo, hi = self.rpm_low / RPM, self.rpm_high / RPM
        if t <= self.ramp_time:
            return lo + (hi - lo) * t / self.ramp_time, 1
        if t <= self.ramp_time + self.dwell:
            return hi, 1
        down = min((t - self.ramp_time - self.dwell) / self.ramp_time, 1.0)
        return hi - (hi - lo) * down, -1


def cosim(plan: Plan, step: float | None = None, osp: Path = OSP_FILE) -> dict[str, np.ndarray]:
    """Runs the co-simulation; returns the runners' result plus the run-up columns of the
    native CSV (`direction`, `speed_setpoint_rpm`, `pinion_speed_rpm`,
    `pinion_speed_mean_rpm`, `dte`, `mesh_force`, `contact`, `contact_losses`)."""
    system = ts.osp_system(osp)
    h = system.step if step is None else step
    motor = system.simulators["motor"].values
    k_d = motor["droop_gain"][1]
    w0 = plan.rpm_low / RPM
    ratio = 27 / 41  # the default pair's z_p / z_g
    overrides = {
        "motor": {"speed_setpoint": ("Real", w0 + T0 / k_d), "initial_speed": ("Real", w0)},
        "pair": {"pinion_speed": ("Real", w0)},
        "load": {"initial_speed": ("Real", w0 * ratio)},
    }
    r = run_fmpy.run(plan.duration, osp, overrides, h,
                     driven=lambda t: {"motor": {"speed_setpoint": plan.setpoint(t)[0] + T0 / k_d}})
    starts = r["time"] - h
    angle = r["pair.pinion_shaft_angle"]
    r["direction"] = np.array([plan.setpoint(t)[1] for t in starts], dtype=float)
    r["speed_setpoint_rpm"] = np.array([plan.setpoint(t)[0] for t in starts]) * RPM
    r["pinion_speed_rpm"] = r["pair.pinion_shaft_speed"] * RPM
    r["pinion_speed_mean_rpm"] = np.diff(angle, prepend=angle[0] - w0 * h) / h * RPM
    for name in ("dte", "mesh_force", "contact", "contact_losses"):
        r[name] = r[f"pair.{name}"]
    r["step"] = np.array([h])
    return r


def native(plan: Plan, dt: float, workdir: Path) -> dict[str, np.ndarray]:
    """`gearpair runup` on the same ramp and mesh damping, its default droop (a 100 rad/s loop
    on the pair's own rigid-body inertia) and the balanced load."""
    if not CLI.is_file():
        raise SystemExit(f"{CLI} does not exist: build it with `cargo build --release --bin gearpair`")
    out = workdir / "runup_native.csv"
    cmd = [str(CLI), "runup", "--rpm-low", repr(plan.rpm_low), "--rpm-high", repr(plan.rpm_high),
           "--ramp-time", repr(plan.ramp_time), "--dwell", repr(plan.dwell), "--dt", repr(dt),
           "--set", "mesh_damping_ratio=0.1", "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    return {n: np.array([float(row[i]) for row in rows[1:]]) for i, n in enumerate(rows[0])}


def first_loss_rpm(r: dict[str, np.ndarray], direction: int, dt: float) -> float | None:
    """The mean pinion speed (rpm) at the first contact loss of the ramp in `direction` after
    which the teeth keep separating (the native rule, on either result)."""
    losses, d = r["contact_losses"], r["direction"]
    window = max(1, round(WINDOW_S / dt))
    for i in range(1, len(losses)):
        if d[i] == direction and losses[i] > losses[i - 1]:
            end = min(i + window, len(losses) - 1)
            if losses[end] - losses[i - 1] >= PERSIST:
                return float(r["pinion_speed_mean_rpm"][i])
    return None


def last_loss_rpm(r: dict[str, np.ndarray], direction: int) -> float | None:
    losses, d = r["contact_losses"], r["direction"]
    for i in range(len(losses) - 1, 0, -1):
        if d[i] == direction and losses[i] > losses[i - 1]:
            return float(r["pinion_speed_mean_rpm"][i])
    return None


def plot(cosim_r: dict[str, np.ndarray], native_r: dict[str, np.ndarray] | None, path: Path) -> None:
    """DTE against the step's mean speed, up and down side by side (native in grey behind),
    and the largest mesh force per 10 rpm on both ramps of both runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 8))
    grid = fig.add_gridspec(2, 2)
    ways = ((1, "up", "tab:red"), (-1, "down", "tab:blue"))
    ax_force = fig.add_subplot(grid[1, :])
    for col, (direction, way, colour) in enumerate(ways):
        ax = fig.add_subplot(grid[0, col])
        for r, c, label in ((native_r, "0.75", "native"), (cosim_r, colour, "co-simulation")):
            if r is None:
                continue
            m = r["direction"] == direction
            ax.plot(r["pinion_speed_mean_rpm"][m], r["dte"][m] * 1e6, ",", color=c, label=label)
        ax.set_title(f"run-{way}: DTE")
        ax.set_xlabel("pinion speed (rpm)")
        ax.set_ylabel("DTE (µm)")
        ax.legend(loc="lower left", markerscale=30)
    for r, label, style in ((native_r, "native", ":"), (cosim_r, "co-simulation", "-")):
        if r is None:
            continue
        for direction, way, colour in ways:
            m = r["direction"] == direction
            speed = r["pinion_speed_mean_rpm"][m]
            bins = np.floor(speed / 10) * 10
            keys = np.unique(bins)
            peak = [r["mesh_force"][m][bins == k].max() for k in keys]
            ax_force.plot(keys, peak, style, color=colour, label=f"{label}, {way}")
    ax_force.set_ylabel("largest mesh force per 10 rpm (N)")
    ax_force.set_xlabel("pinion speed, mean over the step (rpm)")
    ax_force.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def write_csv(r: dict[str, np.ndarray], path: Path) -> None:
    names = ["time", "direction", "speed_setpoint_rpm", "pinion_speed_rpm", "pinion_speed_mean_rpm",
             "pair.drive_torque", "dte", "mesh_force", "contact", "contact_losses", "motor.speed",
             "motor.motor_torque", "load.speed"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*(r[n] for n in names)):
            w.writerow([repr(float(x)) for x in row])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rpm-low", type=float, default=3000.0)
    ap.add_argument("--rpm-high", type=float, default=5500.0)
    ap.add_argument("--ramp-time", type=float, default=4.0, help="s, each way")
    ap.add_argument("--dwell", type=float, default=0.0, help="s at the top")
    ap.add_argument("--step", type=float, help="communication step, s (default: the system file's)")
    ap.add_argument("--out", type=Path, default=Path("runup_cosim.csv"))
    ap.add_argument("--plot", type=Path, help="PNG: DTE and peak mesh force against the speed")
    ap.add_argument("--no-native", action="store_true", help="skip the native comparison")
    a = ap.parse_args(argv)
    plan = Plan(a.rpm_low, a.rpm_high, a.ramp_time, a.dwell)
    t0 = time.perf_counter()
    r = cosim(plan, a.step)
    wall = time.perf_counter() - t0
    h = float(r["step"][0])
    write_csv(r, a.out)
    print(f"wrote {a.out} ({len(r['time'])} steps of {h} s) in {wall:.1f} s: "
          f"{wall / plan.duration:.2f} s wall per simulated second")
    n = None
    if not a.no_native:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            n = native(plan, h, Path(tmp))
            print(f"native gearpair runup: {time.perf_counter() - t0:.1f} s wall")

    def fmt(x: float | None) -> str:
        return "none" if x is None else f"{x:.0f} rpm"

    for label, res, dt in (("co-simulation", r, h), ("native", n, h)):
        if res is None:
            continue
        print(f"{label:14s} contact loss: run-up from {fmt(first_loss_rpm(res, 1, dt))} to "
              f"{fmt(last_loss_rpm(res, 1))}; run-down from {fmt(first_loss_rpm(res, -1, dt))} to "
              f"{fmt(last_loss_rpm(res, -1))}")
    if n is not None:
        up_c, up_n = first_loss_rpm(r, 1, h), first_loss_rpm(n, 1, h)
        if up_c is not None and up_n is not None:
            print(f"onset on the way up: co-simulation {up_c - up_n:+.0f} rpm ({up_c / up_n - 1:+.2%}) from native")
    if a.plot:
        plot(r, n, a.plot)
        print(f"wrote {a.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
