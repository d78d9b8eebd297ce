"""A SciPy baseline for the Rust core: the same equations (docs/model.md), integrated with
`scipy.integrate.solve_ivp` (RK45, contact switches |δ| = b_t located as events), at 1500 rpm
with time-varying backlash.

    .venv/bin/python bench/scipy_baseline.py [--duration 1.0] [--check-window 0.05]
                                             [--rtol 1e-4 1e-5 1e-6 1e-7] [--cli PATH]

What it prints:
1. accuracy: for each RK45 tolerance, the largest DTE error against a tight reference
   (DOP853, rtol 1e-12) over the first `--check-window` seconds, and whether it is within
   1e-3·b0;
2. cost: for the loosest tolerance that meets that bound, and for the core's default
   tolerances (rtol 1e-7, atol 1e-11 m), accepted steps per second of wall time and the
   wall time for `--duration` (default one) simulated second;
3. if the `gearpair` CLI is built (target/release/gearpair), the same for the Rust core run
   on the same parameters: its DTE error against the same reference, and its wall time for
   the same simulated time (a whole process, CSV writing included: an upper bound).

The model is the documented one with one simplification that keeps it exactly reproducible
in Python: the rectangular mesh-stiffness model with explicit single/double levels (the
potential-energy zone means of stiffness.md, rounded) instead of the tabulated
potential-energy curve. Both sides run with exactly these parameters (written to a TOML file
for the CLI), so the comparison is like for like.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------------------------------------
# Parameters: Params::default() (docs/model.md §1) with the rectangular stiffness and the
# time-varying backlash selected.

PARAMS = dict(
    teeth_pinion=27, teeth_gear=41, module=2.5e-3, face_width=10e-3, pressure_angle_deg=20.0,
    bore_diameter_pinion=30e-3, bore_diameter_gear=45e-3,
    density=7850.0,
    bearing_stiffness=1e8, bearing_damping_ratio=0.02,
    mesh_stiffness_single=1.23e8, mesh_stiffness_double=2.11e8, mesh_damping_ratio=0.25,
    backlash=1e-4, transmission_error_amplitude=10e-6,
    drive_torque=10.0, speed_rpm=1500.0,
)


def inv(x: float) -> float:
    return math.tan(x) - x


@dataclass
class Model:
    """Derived constants (docs/model.md §2, §5)."""

    p: dict = field(default_factory=lambda: dict(PARAMS))

    def __post_init__(self):
        p = self.p
        m, zp, zg = p["module"], p["teeth_pinion"], p["teeth_gear"]
        self.alpha0 = math.radians(p["pressure_angle_deg"])
        self.rp, self.rg = m * zp / 2, m * zg / 2
        self.rbp, self.rbg = self.rp * math.cos(self.alpha0), self.rg * math.cos(self.alpha0)
        rap, rag = self.rp + m, self.rg + m
        self.a0 = self.rp + self.rg
        self.L0 = self.rbp + self.rbg
        pb = math.pi * m * math.cos(self.alpha0)
        self.eps = (math.sqrt(rap**2 - self.rbp**2) + math.sqrt(rag**2 - self.rbg**2)
                    - self.a0 * math.sin(self.alpha0)) / pb
        self.inv_alpha0 = inv(self.alpha0)

        def disc(r_in, r_out):
            mass = p["density"] * p["face_width"] * math.pi * (r_out**2 - r_in**2)
            return mass, 0.5 * mass * (r_out**2 + r_in**2)

        self.mp, self.Ip = disc(p["bore_diameter_pinion"] / 2, self.rp)
        self.mg, self.Ig = disc(p["bore_diameter_gear"] / 2, self.rg)
        kb, zeta = p["bearing_stiffness"], p["bearing_damping_ratio"]
        self.kb = kb
        self.cbp = 2 * zeta * math.sqrt(kb * self.mp)
        self.cbg = 2 * zeta * math.sqrt(kb * self.mg)
        self.k_double, self.k_single = p["mesh_stiffness_double"], p["mesh_stiffness_single"]
        self.boundary = self.eps - 1.0  # double contact for φ in [0, ε−1)
        self.k_mean = self.boundary * self.k_double + (1 - self.boundary) * self.k_single
        self.me = self.Ip * self.Ig / (self.Ip * self.rbg**2 + self.Ig * self.rbp**2)
        self.cm = 2 * p["mesh_damping_ratio"] * math.sqrt(self.k_mean * self.me)
        self.b0, self.ea = p["backlash"], p["transmission_error_amplitude"]
        self.Tp = p["drive_torque"]
        self.Tg = self.Tp * self.rbg / self.rbp  # balanced load
        self.omega = p["speed_rpm"] * 2 * math.pi / 60
        self.fm = zp * self.omega / (2 * math.pi)

    # --- kinematics, time-varying backlash (§4) ---------------------------------------------

    def kinematics(self, y, phase):
        xp, yp, thp, xg, yg, thg, vxp, vyp, wp, vxg, vyg, wg = y[:12]
        dx, dy = xp - xg, yp - yg
        dvx, dvy = vxp - vxg, vyp - vyg
        tau = self.rbp * thp - self.rbg * thg
        dtau = self.rbp * wp - self.rbg * wg
        X, Y = self.a0 - dx, -dy
        Xd, Yd = -dvx, -dvy
        a = math.hypot(X, Y)
        ad = (X * Xd + Y * Yd) / a
        cos_a = min(self.L0 / a, 1.0)
        alpha = math.acos(cos_a)
        sin_a = math.sin(alpha)
        beta = math.atan2(Y, X)
        psi = alpha - beta
        b = self.b0 + self.L0 * (inv(alpha) - self.inv_alpha0)
        bd = sin_a * ad
        if b < 0:  # never reached with physical parameters (documented clamp)
            b, bd = 0.0, 0.0
        alpha_d = cos_a * ad / (a * sin_a) if sin_a > 0 else 0.0
        beta_d = (X * Yd - Y * Xd) / (a * a)
        psi_d = alpha_d - beta_d
        s_psi, c_psi = math.sin(psi), math.cos(psi)
        two_pi_phi = 2 * math.pi * phase
        e = self.ea * math.sin(two_pi_phi)
        ed = 2 * math.pi * self.fm * self.ea * math.cos(two_pi_phi)
        delta = dx * s_psi + dy * c_psi + tau - e
        delta_d = dvx * s_psi + dvy * c_psi + psi_d * (dx * c_psi - dy * s_psi) + dtau - ed
        return delta, delta_d, b, bd, s_psi, c_psi

    def rhs(self, t, y, seg):
        phase = seg.phase0 + self.fm * (t - seg.t0)
        delta, delta_d, b, bd, s, c = self.kinematics(y, phase)
        mode = seg.mode
        if mode == 0:
            F = 0.0
        else:
            F = seg.k * (delta - mode * b) + self.cm * (delta_d - mode * bd)
        xp, yp, _, xg, yg, _, vxp, vyp, wp, vxg, vyg, wg = y
        return [
            vxp, vyp, wp, vxg, vyg, wg,
            (-F * s - self.kb * xp - self.cbp * vxp) / self.mp,
            (-F * c - self.kb * yp - self.cbp * vyp) / self.mp,
            (-F * self.rbp + self.Tp) / self.Ip,
            (F * s - self.kb * xg - self.cbg * vxg) / self.mg,
            (F * c - self.kb * yg - self.cbg * vyg) / self.mg,
            (F * self.rbg - self.Tg) / self.Ig,
        ]

    def equilibrium(self):
        """Static equilibrium under the mean stiffness at φ = 0 (§7), by the same
        fixed-point iteration as the core, with the torsional velocities of §7."""
        F = self.Tp / self.rbp
        y = [0.0] * 12
        for _ in range(100):
            _, _, b, _, s, c = self.kinematics(y, 0.0)
            nxt = [0.0] * 12
            nxt[0], nxt[1] = -F * s / self.kb, -F * c / self.kb
            nxt[3], nxt[4] = F * s / self.kb, F * c / self.kb
            delta = b + F / self.k_mean
            d0 = self.kinematics(nxt, 0.0)[0]
            nxt[2] = (delta - d0) / self.rbp
            change = max(abs(nxt[i] - y[i]) for i in range(6))
            y = nxt
            if change < 1e-18:
                break
        # Torsional velocities that make dδ/dt = 0 against the transmission error without
        # moving the rigid-body rotation (§7): θ̇_p = ė m_e r_bp / I_p, θ̇_g = −ė m_e r_bg / I_g.
        ed0 = 2 * math.pi * self.fm * self.ea
        y[8] = ed0 * self.me * self.rbp / self.Ip
        y[11] = -ed0 * self.me * self.rbg / self.Ig
        return y


@dataclass
class Segment:
    t0: float
    phase0: float
    mode: int  # 1 drive, 0 separated, -1 back
    k: float


def simulate(model: Model, duration: float, method: str, rtol: float, atol_m: float,
             grid: np.ndarray | None = None):
    """Integrates from the equilibrium; returns (dte on `grid`, stats)."""
    # Tolerances scaled as in the core (§8): metres for x, y; θ by the base radius; the
    # velocities by the lowest natural angular frequency (here the pinion bearing mode).
    w_low = math.sqrt(model.kb / model.mg)
    atol = np.array([atol_m, atol_m, atol_m / model.rbp, atol_m, atol_m, atol_m / model.rbg] * 2)
    atol[6:] *= w_low
    y = np.array(model.equilibrium())
    t, phase, zone = 0.0, 0.0, 0  # zone 0: double contact [0, ε−1); zone 1: single [ε−1, 1)
    mode = 1
    steps = nfev = switches = losses = 0
    dte = np.full(len(grid), np.nan) if grid is not None else None
    gi = 0

    def switch_functions(seg):
        def upper(t_, y_):  # δ − b_t
            ph = seg.phase0 + model.fm * (t_ - seg.t0)
            d, _, b, *_ = model.kinematics(y_, ph)
            return d - b

        def lower(t_, y_):  # δ + b_t
            ph = seg.phase0 + model.fm * (t_ - seg.t0)
            d, _, b, *_ = model.kinematics(y_, ph)
            return d + b

        for f in (upper, lower):
            f.terminal = True
        if seg.mode == 1:
            upper.direction = -1
            return [upper], [0]
        if seg.mode == -1:
            lower.direction = 1
            return [lower], [0]
        upper.direction, lower.direction = 1, -1
        return [upper, lower], [1, -1]

    while t < duration:
        zone_end = model.boundary if zone == 0 else 1.0
        t_zone = t + (zone_end - phase) / model.fm
        t_stop = min(t_zone, duration)
        seg = Segment(t, phase, mode, model.k_double if zone == 0 else model.k_single)
        events, new_modes = switch_functions(seg)
        sol = solve_ivp(lambda t_, y_, seg=seg: model.rhs(t_, y_, seg), (t, t_stop), y,
                        method=method, rtol=rtol, atol=atol, events=events,
                        dense_output=grid is not None)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        steps += len(sol.t) - 1
        nfev += sol.nfev
        t_end = sol.t[-1]
        if grid is not None:
            while gi < len(grid) and grid[gi] <= t_end + 1e-15:
                tg = grid[gi]
                ph = seg.phase0 + model.fm * (tg - seg.t0)
                dte[gi] = model.kinematics(sol.sol(tg), ph)[0]
                gi += 1
        y = sol.y[:, -1]
        if sol.status == 1:  # a contact switch
            k = next(i for i, te in enumerate(sol.t_events) if len(te))
            t_ev = sol.t_events[k][0]
            y = sol.y_events[k][0]
            new = new_modes[k]
            if mode == 1 and new == 0:
                losses += 1
            mode = new
            switches += 1
            phase = seg.phase0 + model.fm * (t_ev - seg.t0)
            t = t_ev
        else:
            t = t_end
            if t_end >= t_zone:  # zone boundary reached exactly
                phase = zone_end
                if zone == 1:
                    phase = 0.0
                zone = 1 - zone
            else:
                phase = seg.phase0 + model.fm * (t - seg.t0)
    return dte, dict(steps=steps, nfev=nfev, switches=switches, contact_losses=losses)


# Extra `name = value` lines for the Rust side's parameter file (`--core-set`).
CORE_SET: list = []


def write_toml(path: Path, p: dict, tolerances: tuple | None = None):
    """The parameters for the Rust side; `tolerances` = (rel_tol, abs_tol) or the defaults."""
    extra = [] if tolerances is None else [f"rel_tol = {tolerances[0]!r}", f"abs_tol = {tolerances[1]!r}"]
    extra += list(CORE_SET)
    text = "\n".join(extra + [
        'stiffness_model = "rectangular"',
        f"mesh_stiffness_single = {p['mesh_stiffness_single']!r}",
        f"mesh_stiffness_double = {p['mesh_stiffness_double']!r}",
        'backlash_model = "time_varying"',
        'initial_state = "equilibrium"',
        f"transmission_error_amplitude = {p['transmission_error_amplitude']!r}",
        f'pinion_speed = "{p["speed_rpm"]!r} rpm"',
    ])
    path.write_text(text + "\n")


def run_cli(cli: Path, params: Path, duration: float, dt: float, out: Path) -> float:
    cmd = [str(cli), "simulate", "--params", str(params),
           "--duration", repr(duration), "--dt", repr(dt), "--out", str(out)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0


def time_core(example: Path, params: Path, duration: float, repeat: int = 5) -> float:
    """Median wall time of `advance_to(duration)` in the core alone (no process start-up,
    no CSV), from `cargo build --release --example onesec`."""
    out = subprocess.run([str(example), "--params", str(params), "--duration", repr(duration),
                          "--repeat", str(repeat)], check=True, capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def interleaved(rounds: int, scipy_run, core_run):
    """Wall times of SciPy and the core measured alternately in one loop (on a loaded machine
    two measurements at different moments are not comparable): the medians of each and the
    median of the per-round ratios."""
    scipy_walls, core_walls, ratios = [], [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        scipy_run()
        scipy_walls.append(time.perf_counter() - t0)
        core_walls.append(core_run())
        ratios.append(scipy_walls[-1] / core_walls[-1])
    return float(np.median(scipy_walls)), float(np.median(core_walls)), float(np.median(ratios))


def sweep_ratio(model_params: dict, cli: Path, rpms: list, periods: int) -> None:
    """The bifurcation sweep at a subset of speeds: SciPy integrating `periods` mesh periods
    at each speed (RK45 at the core's default tolerances, events on) against
    `gearpair bifurcation` for the same speeds, periods and parameters (one thread, the
    whole command including its sampling and files), in the same run."""
    t0 = time.perf_counter()
    for rpm in rpms:
        m = Model(dict(model_params, speed_rpm=rpm))
        simulate(m, periods / m.fm, "RK45", 1e-6, 1e-9)
    wall_scipy = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        params = tmp / "params.toml"
        write_toml(params, model_params)
        cmd = [str(cli), "bifurcation", "--params", str(params), "--backlash", "time-varying",
               "--rpm-min", repr(min(rpms)), "--rpm-max", repr(max(rpms)), "--speeds", str(len(rpms)),
               "--transient", str(periods - 100), "--record", "100", "--threads", "1",
               "--no-plot", "--out", str(tmp / "sweep.csv")]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        wall_rust = time.perf_counter() - t0
    print(f"sweep of {len(rpms)} speeds ({min(rpms):g}-{max(rpms):g} rpm), {periods} mesh periods each, "
          f"time-varying backlash: scipy RK45 {wall_scipy:.2f} s, gearpair bifurcation (1 thread, whole "
          f"command) {wall_rust:.2f} s: speed ratio {wall_scipy / wall_rust:.0f}x")


def equal_accuracy(args, p: dict, model, grid, ref, bound: float, scipy_rtol: float) -> None:
    """The equal-accuracy comparison: each integrator at the loosest tolerance of a comparable grid
    (factors 2-2.5 apart) whose DTE stays within 1e-3 b0 of the common DOP853 reference. The
    core's grid reaches abs_tol 1e-4 m (rel_tol 0.1, the largest the parameter allows); a grid
    on which every tolerance passes says only that the loosest one passes, and is reported as
    such. The two wall times are then measured alternately (`interleaved`)."""
    chosen = None
    failed = []
    print(f"\naccuracy of the Rust core over {args.check_window} s (rel_tol = 1000 abs_tol):")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for abs_tol in sorted(args.rust_abs_tol, reverse=True):
            params = tmp / f"params_{abs_tol:g}.toml"
            write_toml(params, p, (1e3 * abs_tol, abs_tol))
            run_cli(args.cli, params, args.check_window, float(grid[1] - grid[0]), tmp / "check.csv")
            _, dte = read_cli_dte(tmp / "check.csv")
            n = min(len(dte), len(grid))
            err = float(np.max(np.abs(dte[:n] - ref[:n])))
            ok = err <= bound
            print(f"  abs_tol {abs_tol:.0e} m: max |DTE - ref| = {err:.2e} m ({err / p['backlash']:.1e} b0) "
                  f"-> {'ok' if ok else 'too inaccurate'}")
            if not ok:
                failed.append(abs_tol)
            if ok and chosen is None:
                chosen = abs_tol
        if chosen is None:
            print("  no Rust tolerance met the bound")
            return
        if not failed:
            print(f"  every tolerance of the grid passes: abs_tol {chosen:.0e} m is the loosest tried, "
                  "not the loosest that passes (the ratio below is a lower bound)")
        params = tmp / "chosen.toml"
        write_toml(params, p, (1e3 * chosen, chosen))
        scipy_atol = scipy_rtol * args.atol_scale
        wall_scipy, wall_core, ratio = interleaved(
            args.rounds,
            lambda: simulate(model, args.duration, "RK45", scipy_rtol, scipy_atol),
            lambda: time_core(args.core_timer, params, args.duration, 3))
    print(f"equal accuracy (each at its loosest passing tolerance, {args.rounds} interleaved rounds, "
          f"medians): scipy RK45 rtol {scipy_rtol:.0e} {wall_scipy:.2f} s, Rust core abs_tol "
          f"{chosen:.0e} m {wall_core * 1e3:.2f} ms: speed ratio {ratio:.0f}x")


def read_cli_dte(path: Path):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return data["time"], data["dte"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time of the cost run [s]")
    ap.add_argument("--check-window", type=float, default=0.05, help="accuracy window [s]")
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-3, 5e-4, 2e-4, 1e-4, 1e-5, 1e-6, 1e-7],
                    help="RK45 relative tolerances tried (loosest passing one is timed)")
    ap.add_argument("--rust-abs-tol", type=float, nargs="+",
                    default=[1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6, 5e-7, 2e-7, 1e-7, 1e-8, 1e-9],
                    help="Rust abs_tol values tried, each with rel_tol = 1000 abs_tol (the default pairing)")
    ap.add_argument("--atol-scale", type=float, default=1e-5,
                    help="absolute tolerance = rtol x this length [m] (vibration scale)")
    ap.add_argument("--speed", type=float, default=PARAMS["speed_rpm"], help="pinion speed [rpm]")
    ap.add_argument("--transmission-error", type=float, default=PARAMS["transmission_error_amplitude"],
                    help="amplitude e_a of the static transmission error [m]")
    ap.add_argument("--cli", type=Path, default=REPO / "target" / "release" / "gearpair")
    ap.add_argument("--sweep", type=float, nargs="*", default=None, metavar="RPM",
                    help="also time a bifurcation sweep at these speeds against gearpair bifurcation")
    ap.add_argument("--sweep-periods", type=int, default=400, help="mesh periods per sweep speed")
    ap.add_argument("--core-timer", type=Path, default=REPO / "target" / "release" / "examples" / "onesec",
                    help="built by `cargo build --release --example onesec`")
    ap.add_argument("--rounds", type=int, default=5,
                    help="interleaved SciPy/core timing rounds (medians are reported)")
    ap.add_argument("--core-set", action="append", default=[], metavar="NAME=VALUE",
                    help="extra parameter for the Rust side, e.g. integrator=exponential (repeatable)")
    args = ap.parse_args()
    for item in args.core_set:
        name, _, value = item.partition("=")
        CORE_SET.append(f'{name.strip()} = "{value.strip()}"')

    p = dict(PARAMS, speed_rpm=args.speed, transmission_error_amplitude=args.transmission_error)
    model = Model(p)
    bound = 1e-3 * model.b0
    print(f"model: {p['speed_rpm']:g} rpm, e_a = {p['transmission_error_amplitude']:g} m, time-varying backlash, rectangular stiffness "
          f"k_s = {model.k_single:.3g}, k_d = {model.k_double:.3g} N/m, eps = {model.eps:.4f}, "
          f"mesh frequency {model.fm:.1f} Hz")

    dt = 1e-5
    grid = np.arange(0.0, args.check_window + dt / 2, dt)
    t0 = time.perf_counter()
    ref, ref_stats = simulate(model, args.check_window, "DOP853", 1e-12, 1e-16, grid)
    print(f"reference: DOP853 rtol 1e-12 over {args.check_window} s: {ref_stats['steps']} steps, "
          f"{ref_stats['switches']} contact switches ({ref_stats['contact_losses']} losses), "
          f"{time.perf_counter() - t0:.1f} s")
    if not np.all(np.isfinite(ref)):
        print("reference run did not cover the grid", file=sys.stderr)
        return 1

    print(f"\naccuracy of RK45 over {args.check_window} s (bound 1e-3 b0 = {bound:.1e} m):")
    chosen = None
    for rtol in sorted(args.rtol, reverse=True):
        dte, st = simulate(model, args.check_window, "RK45", rtol, rtol * args.atol_scale, grid)
        err = float(np.max(np.abs(dte - ref)))
        ok = err <= bound
        print(f"  rtol {rtol:.0e}, atol {rtol * args.atol_scale:.0e} m: max |DTE - ref| = {err:.2e} m ({err / model.b0:.1e} b0), "
              f"{st['steps']} steps -> {'ok' if ok else 'too inaccurate'}")
        if ok and chosen is None:
            chosen = rtol
    if chosen is None:
        print("no RK45 tolerance met the bound; add tighter ones with --rtol", file=sys.stderr)
        return 1

    print()
    walls = []
    for label, rtol, atol in (("loosest RK45 tolerance within the bound", chosen, chosen * args.atol_scale),
                              ("the core's default tolerances", 1e-6, 1e-9)):
        t0 = time.perf_counter()
        _, st = simulate(model, args.duration, "RK45", rtol, atol)
        w = time.perf_counter() - t0
        walls.append(w)
        print(f"scipy RK45 at {label} (rtol {rtol:.0e}, atol {atol:.0e} m): "
              f"{args.duration} s simulated in {w:.2f} s wall, {st['steps']} steps "
              f"({st['steps'] / w:,.0f} steps/s), {st['nfev']} RHS calls, "
              f"{st['switches']} contact switches")

    if args.cli.is_file():
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            params = tmp / "params.toml"
            write_toml(params, p)
            run_cli(args.cli, params, args.check_window, dt, tmp / "check.csv")
            t_cli, dte_cli = read_cli_dte(tmp / "check.csv")
            n = min(len(t_cli), len(grid))
            assert np.allclose(t_cli[:n], grid[:n], rtol=0, atol=1e-12), "CLI grid differs"
            err = float(np.max(np.abs(dte_cli[:n] - ref[:n])))
            wall_cli = run_cli(args.cli, params, args.duration, 1e-4, tmp / "cost.csv")
            wall_core = time_core(args.core_timer, params, args.duration) if args.core_timer.is_file() else None
        print(f"Rust core (default tolerances): max |DTE - ref| = {err:.2e} m ({err / model.b0:.1e} b0)")
        print(f"  gearpair CLI, whole process incl. CSV at 1e-4 s: {args.duration} s simulated in "
              f"{wall_cli:.3f} s wall: {walls[0] / wall_cli:.0f}x less than scipy at its loosest "
              f"passing tolerance, {walls[1] / wall_cli:.0f}x at the same tolerances")
        if wall_core is not None:
            with tempfile.TemporaryDirectory() as tmp:
                params = Path(tmp) / "params.toml"
                write_toml(params, p)
                for label, rtol in (("its loosest passing tolerance", chosen), ("the same tolerances", 1e-6)):
                    atol = rtol * args.atol_scale if rtol == chosen else 1e-9
                    ws, wc, ratio = interleaved(
                        args.rounds, lambda: simulate(model, args.duration, "RK45", rtol, atol),
                        lambda: time_core(args.core_timer, params, args.duration, 3))
                    print(f"  core alone, defaults, against scipy at {label} ({args.rounds} interleaved "
                          f"rounds, medians): scipy {ws:.2f} s, core {wc * 1e3:.2f} ms: speed ratio {ratio:.0f}x")
            equal_accuracy(args, p, model, grid, ref, bound, chosen)
        else:
            print(f"  (build {args.core_timer} with `cargo build --release --example onesec` "
                  "for the core-alone ratio)")
        if args.sweep:
            sweep_ratio(p, args.cli, args.sweep, args.sweep_periods)
    else:
        print(f"(no CLI at {args.cli}: build it with `cargo build --release --bin gearpair` "
              "for the Rust comparison)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
