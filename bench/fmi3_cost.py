"""Cost of SpurGearPair-fmi3.fmu in fmpy against SpurGearPair.fmu, and of event mode with
early return at every contact switch against plain steps (A/B in one process, the runs
interleaved; medians of the repeats and their ratios).

    .venv/bin/python bench/fmi3_cost.py [--repeats 7] [--stop-time 0.1]

Runs at 4000 rpm (contact loss: a few hundred switches in 0.1 s) and at the defaults
(1500 rpm, none), output interval 1e-4 s.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

from fmpy import extract, read_model_description, simulate_fmu

REPO = Path(__file__).resolve().parents[1]
FMU2 = REPO / "target" / "fmu" / "SpurGearPair.fmu"
FMU3 = REPO / "target" / "fmu" / "SpurGearPair-fmi3.fmu"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--stop-time", type=float, default=0.1)
    args = ap.parse_args()
    dirs = {p: extract(str(p)) for p in (FMU2, FMU3)}
    mds = {p: read_model_description(str(p)) for p in (FMU2, FMU3)}
    variants = {
        "fmi2": (FMU2, {}),
        "fmi3": (FMU3, {}),
        "fmi3 event mode": (FMU3, {"use_event_mode": True, "early_return_allowed": True}),
    }
    for label, start in [("4000 rpm (contact loss)", {"pinion_speed": 4000 * math.pi / 30}),
                         ("1500 rpm (defaults)", {})]:
        times: dict[str, list[float]] = {k: [] for k in variants}
        rows = {}
        for _ in range(args.repeats):
            for name, (fmu, extra) in variants.items():
                t0 = time.perf_counter()
                r = simulate_fmu(dirs[fmu], model_description=mds[fmu], stop_time=args.stop_time,
                                 output_interval=1e-4, output=["mesh_force"],
                                 start_values=start, **extra)
                times[name].append(time.perf_counter() - t0)
                rows[name] = len(r)
        base = statistics.median(times["fmi2"])
        print(f"{label}, {args.stop_time} s simulated, {args.repeats} repeats:")
        for name, ts in times.items():
            m = statistics.median(ts)
            print(f"  {name:16s} median {m * 1e3:8.1f} ms  ({m / base:5.2f}x fmi2)  "
                  f"{rows[name]} result rows")


if __name__ == "__main__":
    main()
