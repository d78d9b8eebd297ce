"""Runs an FMU (SpurGearPair.fmu, TorsionalShaft.fmu, Motor.fmu, Load.fmu) in libcosim (through libcosimpy) and writes the outputs to JSON.

Run by test_libcosim.py in a separate process: an FMU error makes libcosim abort the whole
process, which must not take pytest down with it.

    python libcosim_runner.py FMU OUT.json '{"start_values": {...}, "step_ns": 100000,
                                             "steps": 1000, "outputs": [...]}'
"""

from __future__ import annotations

import json
import sys


def main() -> int:
    fmu_path, out_path, config = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])

    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    step_ns = int(config["step_ns"])
    execution = CosimExecution.from_step_size(step_size=step_ns)  # integer nanoseconds
    slave = CosimLocalSlave(fmu_path=fmu_path, instance_name="gearpair")
    index = execution.add_local_slave(local_slave=slave)
    if index < 0:
        print(f"libcosim could not load {fmu_path}", file=sys.stderr)
        return 2

    variables = {
        v.name.decode(): (v.reference, CosimVariableType(v.type))
        for v in execution.slave_variables(index)
    }

    for name, value in config["start_values"].items():
        ref, type_ = variables[name]
        if type_ is CosimVariableType.REAL:
            ok = execution.real_initial_value(index, ref, float(value))
        elif type_ is CosimVariableType.INTEGER:
            ok = execution.integer_initial_value(index, ref, int(value))
        elif type_ is CosimVariableType.BOOLEAN:
            ok = execution.boolean_initial_value(index, ref, bool(value))
        else:
            raise TypeError(f"{name}: unsupported type {type_}")
        if not ok:
            print(f"libcosim refused the initial value {name} = {value}", file=sys.stderr)
            return 2

    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)

    names = config["outputs"]
    reals = [n for n in names if variables[n][1] is CosimVariableType.REAL]
    ints = [n for n in names if variables[n][1] is CosimVariableType.INTEGER]
    real_refs = [variables[n][0] for n in reals]
    int_refs = [variables[n][0] for n in ints]

    times: list[int] = []
    series: dict[str, list] = {n: [] for n in names}
    for _ in range(int(config["steps"])):
        if not execution.step():
            status = execution.status()
            print(f"libcosim step failed at t = {status.current_time} ns: {status}", file=sys.stderr)
            return 3
        times.append(execution.status().current_time)
        # libcosimpy refuses an empty list of references (a model without Integer outputs).
        if real_refs:
            for n, v in zip(reals, observer.last_real_values(index, real_refs)):
                series[n].append(v)
        if int_refs:
            for n, v in zip(ints, observer.last_integer_values(index, int_refs)):
                series[n].append(v)

    with open(out_path, "w") as f:
        json.dump({"time_ns": times, "outputs": series}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
