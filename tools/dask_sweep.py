"""Bifurcation sweeps of SpurGearPair.fmu spread over a dask.distributed cluster.

    python tools/dask_sweep.py --rpm-min 1000 --rpm-max 6000 --speeds 200 \\
        [--backlash both|fixed|time-varying|consistent|all|LIST] [--param NAME=V1,V2,...]... \\
        [--variable dte] [--transient 300] [--record 100] [--max-sample-step 1e-5] \\
        [--workers 2 | --scheduler tcp://HOST:8786] [--out sweep.csv] [--summary FILE]

The grid is speeds x backlash models x every --param list (any FMU parameter, and the inputs
torque_in / torque_load; torque_load defaults to the balanced value). Each grid point is one
task: it simulates the point with the FMU through fmpy and samples the response exactly as
`gearpair bifurcation` (independent mode) does:

- the FMU starts at its static equilibrium; it runs `--transient` mesh periods, then records
  `--record` mesh periods;
- Poincare points: one per mesh period, at mesh phase 0, i.e. at t_rec + k T with
  T = 2 pi / (z_p Omega); the FMU is stepped exactly to each sample time (it integrates exactly to
  every communication point and its steps do not depend on them);
- maxima: every strict local maximum of the samples taken m = max(32, ceil(T / max_sample_step))
  times per mesh period, refined by the parabola through three samples.

It writes the long CSV of `gearpair bifurcation` (backlash_model,direction,speed_rpm,sample,value,
then one column per swept --param) and the per-point summary (its columns, then the --param
columns; `period` is `failed` and `error` says why for a point that failed). A failing point
(e.g. a bad parameter value: the FMU's message is kept) does not stop the others; the tool
lists the missing points on stderr and exits with code 1. Without --scheduler it starts a
LocalCluster of --workers processes (one thread each: an FMU instance is single-threaded work).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FMU = Path(os.environ.get("SPURGEAR_FMU", REPO / "target" / "fmu" / "SpurGearPair.fmu"))

MODELS = {"fixed": 0, "time_varying": 1, "time_varying_consistent": 2}
MODEL_ALIASES = {"fixed": ["fixed"], "time-varying": ["time_varying"], "consistent": ["time_varying_consistent"],
                 "time_varying": ["time_varying"], "time_varying_consistent": ["time_varying_consistent"],
                 "both": ["fixed", "time_varying"], "all": list(MODELS)}
LONG_COLUMNS = ["backlash_model", "direction", "speed_rpm", "sample", "value"]
SUMMARY_COLUMNS = ["backlash_model", "direction", "speed_rpm", "poincare_points", "distinct_poincare",
                   "period", "maxima", "distinct_maxima", "contact_losses_per_period",
                   "back_flank_impacts", "peak_mesh_force", "value_min", "value_max",
                   "samples_per_period", "lyapunov", "error"]
SWEEPABLE_INPUTS = ("torque_in", "torque_load")


# ---------------------------------------------------------------------------------------------
# What one task does (runs on a worker; everything it needs is imported inside).


def _fmu_dir(fmu: bytes) -> str:
    """Extracts the FMU once per machine and content (the directory name is its hash), so a
    worker's later tasks reuse it; safe when several processes race for it."""
    import zipfile

    digest = hashlib.sha256(fmu).hexdigest()[:20]
    target = Path(tempfile.gettempdir()) / f"gearpair-sweep-{digest}"
    if not (target / ".complete").is_file():
        tmp = Path(tempfile.mkdtemp(prefix=f"gearpair-sweep-{digest}-"))
        fmu_file = tmp / "SpurGearPair.fmu"
        fmu_file.write_bytes(fmu)
        with zipfile.ZipFile(fmu_file) as z:
            z.extractall(tmp / "fmu")
        (tmp / "fmu" / ".complete").write_text("")
        try:
            os.rename(tmp / "fmu", target)
        except OSError:
            pass  # another process was first: its copy is identical
    return str(target)


def _refine(t0, v0, t1, v1, t2, v2):
    # The parabola through three samples (non-uniform steps), as gearpair's analysis does.
    h1, h2 = t1 - t0, t2 - t1
    d1, d2 = (v1 - v0) / h1, (v2 - v1) / h2
    a = (d2 - d1) / (h1 + h2)
    slope = (d1 * h2 + d2 * h1) / (h1 + h2)
    if a >= 0.0 or not math.isfinite(a):
        return t1, v1
    dt = min(max(-slope / (2.0 * a), -h1), h2)
    return t1 + dt, v1 + slope * dt + a * dt * dt


def simulate_point(fmu: bytes, point: dict, settings: dict) -> dict:
    """Simulates one grid point; returns its Poincare points and maxima, or the error (with the
    FMU's own messages) instead of raising, so the sweep goes on."""
    started = time.perf_counter()
    result = {"point": point, "poincare": [], "maxima": [], "error": None}
    messages: list[str] = []
    slave = None
    try:
        from ctypes import byref

        from fmpy import calloc, free, read_model_description
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        unzipdir = _fmu_dir(fmu)
        md = read_model_description(unzipdir)
        variables = {v.name: v for v in md.modelVariables}

        def log(env, name, status, category, message):
            if status >= 2:  # warnings and errors
                messages.append(message.decode("utf-8", "replace") if message else "")

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))

        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=f"sweep{point['index']}")
        slave.instantiate(callbacks=callbacks, loggingOn=False)

        def vr(name):
            return [variables[name].valueReference]

        def set_value(name, value):
            kind = variables[name].type
            if kind == "Real":
                slave.setReal(vr(name), [float(value)])
            elif kind == "Integer":
                slave.setInteger(vr(name), [int(value)])
            else:
                slave.setBoolean(vr(name), [bool(value)])

        def get(name):
            return slave.getReal(vr(name))[0]

        params = dict(point["params"])
        params["backlash_model"] = MODELS[point["backlash_model"]]
        speed_rpm = point["speed_rpm"]
        omega = speed_rpm * math.pi / 30.0
        for name, value in params.items():
            if name not in SWEEPABLE_INPUTS:
                set_value(name, value)
        get_param = lambda n: params.get(n, variables[n].start)  # noqa: E731
        torque = float(get_param("torque_in"))
        if "torque_load" in params:
            load = float(params["torque_load"])
        else:
            # Balanced: T_p r_bg / r_bp (what `gearpair` uses when no load torque is given).
            m, alpha = float(get_param("module")), float(get_param("pressure_angle_nominal"))
            r_bp = m * int(get_param("teeth_pinion")) / 2.0 * math.cos(alpha)
            r_bg = m * int(get_param("teeth_gear")) / 2.0 * math.cos(alpha)
            load = torque * r_bg / r_bp
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal(vr("speed_in") + vr("torque_in") + vr("torque_load"), [omega, torque, load])
        slave.exitInitializationMode()

        z_p = int(get_param("teeth_pinion"))
        period = 1.0 / (z_p * omega / (2.0 * math.pi))
        now = 0.0

        def advance(t):
            nonlocal now
            if t > now:
                slave.doStep(currentCommunicationPoint=now, communicationStepSize=t - now)
                now = t

        var = settings["variable"]
        margin = float(get_param("abs_tol"))
        refs = vr(var) + vr("dte") + vr("backlash") + vr("mesh_force")
        ints = vr("contact") + vr("contact_losses") + vr("back_flank_impacts")

        def sample():
            v, d, b, f = slave.getReal(refs)
            contact, losses, back = slave.getInteger(ints)
            gap = {1: b - d, -1: d + b, 0: abs(d) - b}[contact]
            if gap > margin or not math.isfinite(gap):
                raise RuntimeError(f"contact state inconsistent at t = {now} s: contact {contact}, "
                                   f"dte {d} m, backlash {b} m")
            return v, f, losses, back

        phase = get("mesh_phase")
        to_phase_zero = 1.0 - phase if phase > 0.0 else 0.0
        t_rec = (settings["transient"] + to_phase_zero) * period
        advance(t_rec)
        n = settings["record"]
        by_step = math.ceil(period / settings["max_sample_step"])
        m_samples = max(int(min(by_step, 1e7)), settings["min_samples"])
        _, _, losses0, back0 = sample()
        peak = -math.inf
        prev2 = prev = None
        t_end = t_rec + n * period

        def push(t, v):
            nonlocal prev2, prev
            if prev2 is not None and prev2[1] < prev[1] and prev[1] > v:
                te, ve = _refine(*prev2, *prev, t, v)
                if t_rec <= te < t_end:
                    result["maxima"].append(ve)
            prev2, prev = prev, (t, v)

        # Sample times exactly as gearpair computes them: t_rec + (k + j/m) T.
        steps = m_samples if settings["maxima"] else 1
        for k in range(n):
            for j in range(steps):
                t = t_rec + (k + j / m_samples) * period
                advance(t)
                v, f, _, _ = sample()
                if j == 0:
                    result["poincare"].append(v)
                peak = max(peak, f)
                if settings["maxima"]:
                    push(t, v)
        advance(t_end)
        v, f, losses, back = sample()
        if settings["maxima"]:
            push(t_end, v)
        peak = max(peak, f)
        result.update(contact_losses_per_period=(losses - losses0) / n, back_flank_impacts=back - back0,
                      peak_mesh_force=peak, samples_per_period=steps)
    except Exception as e:  # noqa: BLE001 - any failure of one point is reported, not raised
        detail = "; ".join(m for m in messages if m)
        result["error"] = f"{type(e).__name__}: {e}" + (f" (FMU: {detail})" if detail else "")
        result["poincare"], result["maxima"] = [], []
    finally:
        if slave is not None:
            try:
                slave.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        result["task_seconds"] = time.perf_counter() - started
    return result


# ---------------------------------------------------------------------------------------------
# The client side.


def fmt(x) -> str:
    """Numbers as `gearpair` writes them (Rust's shortest round-trip `{:e}`: 1e3, 1.0167e-4)."""
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int):
        return str(x)
    if x is None:
        return ""
    if isinstance(x, float):
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        import numpy as np

        s = np.format_float_scientific(x, unique=True, trim="-")
        mantissa, exp = s.split("e")
        return f"{mantissa}e{int(exp)}"
    return str(x)


def distinct_points(values: list[float], tol: float) -> int:
    """Clusters no wider than tol in the sorted values (gearpair's rule)."""
    count, start = 0, None
    for x in sorted(v for v in values if math.isfinite(v)):
        if start is None or x - start > tol:
            count, start = count + 1, x
    return count


def sequence_period(x: list[float], tol: float, max_period: int = 16) -> int | None:
    """The smallest n <= max_period for which every residue class x[r], x[r+n], ... spans at
    most `tol` (the rule of `gearpair bifurcation`, src/analysis/cluster.rs): comparing whole
    classes, not neighbours, so a slow drift is not taken for a periodic orbit."""
    if any(not math.isfinite(v) for v in x):
        return None
    for n in range(1, max_period + 1):
        if len(x) >= 2 * n and all(max(x[r::n]) - min(x[r::n]) <= tol for r in range(n)):
            return n
    return None


def parse_value(text: str, kind: str):
    if kind == "Integer":
        return int(text)
    if kind == "Boolean":
        if text.lower() not in ("true", "false", "1", "0"):
            raise ValueError(f"{text!r} is not a Boolean")
        return text.lower() in ("true", "1")
    return float(text)


def build_grid(args, variables) -> tuple[list[dict], list[str]]:
    if args.speeds < 1:
        raise SystemExit("--speeds must be at least 1")
    if not (0 < args.rpm_min <= args.rpm_max):
        raise SystemExit("--rpm-min must be > 0 and <= --rpm-max")
    n = args.speeds
    speeds = [args.rpm_min] if n == 1 else [args.rpm_min + (args.rpm_max - args.rpm_min) * i / (n - 1) for i in range(n)]
    models: list[str] = []
    for item in args.backlash.split(","):
        if item not in MODEL_ALIASES:
            raise SystemExit(f"--backlash: unknown model {item!r} (known: {', '.join(MODEL_ALIASES)})")
        models += [m for m in MODEL_ALIASES[item] if m not in models]
    swept: dict[str, list] = {}
    for spec in args.param:
        name, sep, values = spec.partition("=")
        if not sep or not values:
            raise SystemExit(f"--param {spec!r}: write NAME=V1,V2,...")
        v = variables.get(name)
        if v is None or not (v.causality == "parameter" or name in SWEEPABLE_INPUTS):
            raise SystemExit(f"--param: {name!r} is not a parameter of the FMU (nor torque_in/torque_load)")
        if name == "backlash_model":
            raise SystemExit("--param: sweep backlash models with --backlash")
        try:
            swept[name] = [parse_value(x, v.type) for x in values.split(",")]
        except ValueError as e:
            raise SystemExit(f"--param {name}: {e}") from None
    names = list(swept)
    grid = []
    for model in models:
        for combo in itertools.product(*(swept[k] for k in names)):
            for s in speeds:
                grid.append({"index": len(grid), "backlash_model": model, "speed_rpm": s,
                             "params": dict(zip(names, combo))})
    return grid, names


def describe(point: dict) -> str:
    extra = "".join(f", {k} = {v}" for k, v in point["params"].items())
    return f"{point['backlash_model']}, {point['speed_rpm']} rpm{extra}"


def run_sweep(args) -> int:
    from dask.distributed import Client, LocalCluster, as_completed
    from fmpy import read_model_description

    fmu_path = Path(args.fmu)
    if not fmu_path.is_file():
        raise SystemExit(f"{fmu_path} does not exist: build it with `cargo run --release -p fmu-build`")
    variables = {v.name: v for v in read_model_description(str(fmu_path)).modelVariables}
    var = variables.get(args.variable)
    if var is None or var.causality != "output" or var.type != "Real":
        raise SystemExit(f"--variable {args.variable!r} is not a Real output of the FMU")
    is_length = (getattr(var, "unit", None) or getattr(getattr(var, "declaredType", None), "unit", None)) == "m"
    if args.tolerance is None and not is_length:
        raise SystemExit(f"--tolerance is needed for {args.variable} (not a length)")
    if args.transient < 1 or args.record < 2:
        raise SystemExit("--transient must be >= 1 and --record >= 2")
    grid, names = build_grid(args, variables)
    settings = {"variable": args.variable, "transient": args.transient, "record": args.record,
                "max_sample_step": args.max_sample_step, "min_samples": 32, "maxima": not args.poincare_only}

    import cloudpickle

    # Tasks are shipped by value, so workers need fmpy and NumPy but not this file.
    cloudpickle.register_pickle_by_value(sys.modules[simulate_point.__module__])

    t0 = time.perf_counter()
    cluster = None
    t_submit = t0
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    results: dict[int, dict] = {}
    try:
        workers = len(client.scheduler_info()["workers"])
        # The FMU's bytes go to every worker once; no shared file system is needed.
        fmu_future = client.scatter(fmu_path.read_bytes(), broadcast=True)
        t_submit = time.perf_counter()
        futures = {client.submit(simulate_point, fmu_future, p, settings, pure=False): p for p in grid}
        for future in as_completed(futures):
            p = futures[future]
            try:
                r = future.result()
            except Exception as e:  # noqa: BLE001 - a lost worker, a killed task: report the point
                r = {"point": p, "poincare": [], "maxima": [], "error": f"task failed: {type(e).__name__}: {e}"}
            results[p["index"]] = r
            if not args.quiet:
                print(f"\r{len(results)} of {len(grid)} points", end="", file=sys.stderr, flush=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    t_done = time.perf_counter()
    wall = t_done - t0
    if not args.quiet:
        print(file=sys.stderr)

    ordered = [results[p["index"]] for p in grid]
    write_outputs(args, ordered, names, variables, wall, workers)
    missing = [r for r in ordered if r["error"]]
    task_time = sum(r.get("task_seconds", 0.0) for r in ordered)
    print(f"{len(grid) - len(missing)} of {len(grid)} points in {wall:.1f} s on {workers} workers "
          f"(cluster start {t_submit - t0:.1f} s, tasks {t_done - t_submit:.1f} s wall for "
          f"{task_time:.1f} s of task time)", file=sys.stderr)
    if missing:
        print(f"{len(missing)} points missing (no rows in {args.out}; `failed` in the summary):", file=sys.stderr)
        for r in missing:
            print(f"  {describe(r['point'])}: {r['error']}", file=sys.stderr)
        return 1
    return 0


def write_outputs(args, ordered, names, variables, wall, workers) -> None:
    out = Path(args.out)
    summary = Path(args.summary) if args.summary else out.with_name(out.stem + "_summary.csv")
    for path in (out, summary):
        path.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(LONG_COLUMNS + names)
        for r in ordered:
            p = r["point"]
            extra = [fmt(p["params"][k]) for k in names]
            for sample in ("maxima", "poincare"):
                for v in r[sample]:
                    w.writerow([p["backlash_model"], "independent", fmt(p["speed_rpm"]), sample, fmt(v)] + extra)
    rows = []
    with open(summary, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(SUMMARY_COLUMNS + names)
        for r in ordered:
            p = r["point"]
            b0 = float(p["params"].get("backlash_nominal", variables["backlash_nominal"].start))
            tol = args.tolerance if args.tolerance is not None else max(1e-3 * b0, 1e-9)
            allv = r["maxima"] + r["poincare"]
            period = ("failed" if r["error"] else
                      (lambda n: f"period-{n}" if n else "non-periodic")(sequence_period(r["poincare"], tol)))
            row = {
                "backlash_model": p["backlash_model"], "direction": "independent", "speed_rpm": p["speed_rpm"],
                "poincare_points": len(r["poincare"]), "distinct_poincare": distinct_points(r["poincare"], tol),
                "period": period, "maxima": len(r["maxima"]), "distinct_maxima": distinct_points(r["maxima"], tol),
                "contact_losses_per_period": r.get("contact_losses_per_period", math.nan),
                "back_flank_impacts": r.get("back_flank_impacts", 0),
                "peak_mesh_force": r.get("peak_mesh_force", math.nan),
                "value_min": min(allv, default=math.inf), "value_max": max(allv, default=-math.inf),
                "samples_per_period": r.get("samples_per_period", 0), "lyapunov": None, "error": r["error"],
            }
            rows.append({**row, **{k: p["params"][k] for k in names}})
            w.writerow([fmt(row[c]) for c in SUMMARY_COLUMNS] + [fmt(p["params"][k]) for k in names])
    with open(summary.with_suffix(".json"), "w") as f:
        json.dump({"variable": args.variable, "transient_periods": args.transient,
                   "record_periods": args.record, "max_sample_step": args.max_sample_step,
                   "workers": workers, "wall_time_s": wall, "swept_parameters": names,
                   "missing": [{"index": r["point"]["index"], "backlash_model": r["point"]["backlash_model"],
                                "speed_rpm": r["point"]["speed_rpm"], **r["point"]["params"],
                                "error": r["error"]} for r in ordered if r["error"]],
                   "points": rows}, f, indent=1, default=str)
    print(f"wrote {out}, {summary} and {summary.with_suffix('.json')}", file=sys.stderr)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--fmu", default=str(DEFAULT_FMU), help="SpurGearPair.fmu (default target/fmu/)")
    ap.add_argument("--rpm-min", type=float, default=100.0)
    ap.add_argument("--rpm-max", type=float, default=6000.0)
    ap.add_argument("--speeds", type=int, default=600, help="equally spaced speeds, ends included")
    ap.add_argument("--backlash", default="both",
                    help="fixed, time-varying, consistent, both, all, or a comma-separated list")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...",
                    help="sweep an FMU parameter (or torque_in, torque_load) over these values; repeatable")
    ap.add_argument("--variable", default="dte", help="the FMU output sampled (default dte)")
    ap.add_argument("--transient", type=int, default=300, help="mesh periods before recording")
    ap.add_argument("--record", type=int, default=100, help="mesh periods recorded")
    ap.add_argument("--max-sample-step", type=float, default=1e-5, help="s, spacing of the maxima samples")
    ap.add_argument("--poincare-only", action="store_true",
                    help="skip the maxima: one sample per mesh period (peak_mesh_force is then the largest "
                         "force at the Poincare instants, samples_per_period 1)")
    ap.add_argument("--tolerance", type=float, help="for distinct points (default 1e-3 backlash_nominal)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    ap.add_argument("--scheduler", help="address of a running dask scheduler, e.g. tcp://10.0.0.5:8786")
    ap.add_argument("--out", default="sweep.csv")
    ap.add_argument("--summary", help="default <out stem>_summary.csv (and .json next to it)")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return ap


def main(argv: list[str] | None = None) -> int:
    return run_sweep(parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
