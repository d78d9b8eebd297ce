"""The drivetrain component FMUs (Motor.fmu, Load.fmu, TorsionalShaft.fmu) for the tests: their
paths, and a small by-name wrapper of fmpy's FMU2Slave for hand-written master loops, logging
into fmu_support's recorder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from fmu_support import FMI2_ERROR, LOG

REPO = Path(__file__).resolve().parents[2]
BUILD = "cargo run --release -p fmu-build"


def component_path(identifier: str) -> str:
    """target/fmu/<identifier>.fmu (or $<IDENTIFIER>_FMU); fails the test when it is missing."""
    path = Path(os.environ.get(f"{identifier.upper()}_FMU", REPO / "target" / "fmu" / f"{identifier}.fmu"))
    if not path.is_file():
        pytest.fail(f"{path} does not exist: build it with `{BUILD}`", pytrace=False)
    return str(path)


class Component:
    """One instance of an FMU, addressed by variable names; parameters given to the
    constructor are set before initialisation."""

    def __init__(self, fmu_path: str, unzipdir: str, name: str, parameters: dict | None = None,
                 start_time: float = 0.0, initialize: bool = True):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(fmu_path)
        self.variables = {v.name: v for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.name = name
        self.slave.instantiate(callbacks=LOG.callbacks(), loggingOn=True)
        self.slave.setupExperiment(startTime=start_time)
        self.time = start_time
        self.set(**(parameters or {}))
        if initialize:
            self.slave.enterInitializationMode()
            self.slave.exitInitializationMode()

    def errors(self) -> list[str]:
        """The messages this instance logged with status fmi2Error or worse."""
        return LOG.messages(instance=self.name, min_status=FMI2_ERROR)

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def set(self, **values) -> None:
        for name, x in values.items():
            if self.variables[name].type == "Integer":
                self.slave.setInteger([self.vr(name)], [int(x)])
            else:
                self.slave.setReal([self.vr(name)], [float(x)])

    def get(self, *names: str) -> list[float]:
        return self.slave.getReal([self.vr(n) for n in names])

    def step(self, h: float) -> None:
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
