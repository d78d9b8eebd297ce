"""Shared helpers for the FMU tests: paths, the FMU's required interface, a logger that
records what the FMU says, a thin driver around fmpy's FMU2Slave, and result comparison."""

from __future__ import annotations

import math
import os
from ctypes import byref
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
FMU_PATH = Path(os.environ.get("SPURGEAR_FMU", REPO / "target" / "fmu" / "SpurGearPair.fmu"))
FMU_BUILD_CMD = "cargo run --release -p fmu-build"
CLI_PATH = Path(os.environ.get("GEARPAIR_CLI", REPO / "target" / "release" / "gearpair"))
CLI_BUILD_CMD = "cargo build --release --bin gearpair"
MODEL_IDENTIFIER = "SpurGearPair"

# Default geometry (paper Table 1): z_p = 27, z_g = 41, m = 2.5 mm, alpha0 = 20 deg.
Z_P, Z_G = 27, 41
MODULE = 2.5e-3
ALPHA0 = math.radians(20.0)
R_BP = MODULE * Z_P / 2 * math.cos(ALPHA0)  # pinion base radius [m]
DEFAULT_SPEED = 1500 * 2 * math.pi / 60  # pinion_speed start value [rad/s]
DEFAULT_TORQUE = 10.0  # drive_torque start value [N m]
MESH_FREQUENCY = 1500 / 60 * Z_P  # [Hz] at the default speed

INPUTS = {"pinion_speed": "Real", "drive_torque": "Real", "load_torque": "Real"}
OUTPUTS = {
    **{
        name: "Real"
        for name in (
            "mesh_force", "dte", "dte_rate",
            "x_p", "y_p", "theta_p", "x_g", "y_g", "theta_g",
            "vx_p", "vy_p", "omega_p", "vx_g", "vy_g", "omega_g",
            "backlash", "pressure_angle", "center_distance", "mesh_stiffness",
            "gear_shaft_speed", "torque_reaction", "bearing_force_p", "bearing_force_g",
        )
    },
    "contact": "Integer",
    "contact_losses": "Integer",
}
OUTPUT_NAMES = list(OUTPUTS)


# ---------------------------------------------------------------------------------------------
# Logging: fmpy's C proxy formats the FMU's printf-style message and forwards it to ONE Python
# function for the whole process (a static in fmpy's logging library), so a single recorder
# sees every instance's messages; tests filter by instance name.


class LogRecorder:
    def __init__(self) -> None:
        self.records: list[tuple[str, int, str, str]] = []
        self._callbacks = None  # keeps the ctypes objects alive while the FMU may call them

    def _log(self, env, instance_name, status, category, message) -> None:
        def text(b):
            return b.decode("utf-8", "replace") if b else ""

        self.records.append((text(instance_name), int(status), text(category), text(message)))

    def callbacks(self):
        """An fmi2CallbackFunctions struct whose logger records into this object."""
        if self._callbacks is None:
            from fmpy import calloc, free
            from fmpy.fmi2 import (
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
            )
            from fmpy.logging import addLoggerProxy

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(cb))
            self._callbacks = cb
        return self._callbacks

    def messages(self, instance: str | None = None, min_status: int = 0) -> list[str]:
        return [
            m
            for (name, status, _cat, m) in self.records
            if (instance is None or name == instance) and status >= min_status
        ]


LOG = LogRecorder()
FMI2_ERROR = 3


# ---------------------------------------------------------------------------------------------
# A small co-simulation driver around fmpy's FMU2Slave.


class Slave:
    """One instance of the FMU, instantiated with the recording logger."""

    _count = 0

    def __init__(self, unzipdir: str, md, instance_name: str | None = None, guid: str | None = None,
                 logging_on: bool = True):
        from fmpy.fmi2 import FMU2Slave

        Slave._count += 1
        self.name = instance_name or f"gear{Slave._count}"
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=guid or md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        self._freed = False
        self.fmu.instantiate(callbacks=LOG.callbacks(), loggingOn=logging_on)
        self.time = 0.0

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, **values) -> None:
        for name, value in values.items():
            var = self.vars[name]
            if var.type == "Real":
                self.fmu.setReal([var.valueReference], [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([var.valueReference], [int(value)])
            elif var.type == "Boolean":
                self.fmu.setBoolean([var.valueReference], [bool(value)])
            else:
                raise TypeError(f"cannot set {name} of type {var.type}")

    def initialize(self, start_time: float = 0.0, **start_values) -> None:
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**start_values)
        self.fmu.exitInitializationMode()
        self.time = start_time

    def step(self, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def outputs(self) -> np.ndarray:
        """All outputs of the required interface as one float64 vector (integers converted)."""
        reals = [n for n in OUTPUT_NAMES if OUTPUTS[n] == "Real"]
        ints = [n for n in OUTPUT_NAMES if OUTPUTS[n] == "Integer"]
        r = self.fmu.getReal([self.vr(n) for n in reals])
        i = self.fmu.getInteger([self.vr(n) for n in ints])
        values = dict(zip(reals, r)) | dict(zip(ints, i))
        return np.array([values[n] for n in OUTPUT_NAMES], dtype=np.float64)

    def run(self, n_steps: int, h: float) -> np.ndarray:
        """Steps n times; returns the outputs after every step, shape (n_steps, n_outputs)."""
        rows = []
        for _ in range(n_steps):
            self.step(h)
            rows.append(self.outputs())
        return np.array(rows)

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            self.fmu.freeInstance()


def b0_parameter(variables) -> str:
    """Name of the half-backlash parameter b0 [m]. The required interface has both the
    parameter (Params field `backlash`) and an output `backlash` (b_t); one FMU cannot have two
    variables of one name, so accept the Real parameter whose name starts with `backlash`."""
    names = [n for n, v in variables.items()
             if n.startswith("backlash") and v.causality == "parameter" and v.type == "Real"]
    assert len(names) == 1, f"expected one Real backlash parameter, found {names}"
    return names[0]


# ---------------------------------------------------------------------------------------------
# Comparing results.


def max_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|a|, |b|) over one signal, where the denominator is the signal's peak
    magnitude over the run: a plain pointwise ratio would blow up where a signal crosses zero
    (x_p, dte_rate, ...), which says nothing about the agreement of the two runs."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, f"shapes differ: {a.shape} vs {b.shape}"
    diff = np.max(np.abs(a - b)) if a.size else 0.0
    if diff == 0.0:
        return 0.0
    peak = max(np.max(np.abs(a)), np.max(np.abs(b)))
    return float(diff / peak)


def assert_same_outputs(a, b, names, rtol: float, what: str) -> None:
    """a, b: mappings name -> array at the same times. Reals within rtol (see above), integers
    exactly."""
    bad = []
    for name in names:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        if OUTPUTS.get(name) == "Integer":
            if not np.array_equal(x, y):
                first = int(np.argmax(x != y))
                bad.append(f"{name}: integer outputs differ first at sample {first}: {x[first]} vs {y[first]}")
        else:
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
                bad.append(f"{name}: non-finite values")
                continue
            rel = max_relative_difference(x, y)
            if rel > rtol:
                bad.append(f"{name}: max relative difference {rel:.3e} > {rtol:.0e}")
    assert not bad, f"{what}:\n  " + "\n  ".join(bad)


def common_times(t1: np.ndarray, t2: np.ndarray, decimals: int = 9):
    """Indices (i1, i2) of the samples whose times agree to `decimals` digits: both grids are
    k*h computed in floating point, so equal times may differ in the last bit."""
    k1 = {round(float(t), decimals): i for i, t in enumerate(t1)}
    pairs = [(k1[round(float(t), decimals)], j) for j, t in enumerate(t2) if round(float(t), decimals) in k1]
    i1 = np.array([p[0] for p in pairs], dtype=int)
    i2 = np.array([p[1] for p in pairs], dtype=int)
    return i1, i2
