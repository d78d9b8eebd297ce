"""Session fixtures: the packaged FMU (built by fmu-build), its model description, one extracted
copy, and the native CLI."""

from __future__ import annotations

import shutil
import signal
import subprocess

import pytest

from fmu_support import CLI_BUILD_CMD, CLI_PATH, FMU_BUILD_CMD, FMU_PATH, Slave

# The Ctrl-C tests (test_dask_sweep.py, test_dask_atlas.py) send SIGINT to the tools they start
# and to stand-ins of gearpair, which must take it as a terminal's Ctrl-C. A shell without job
# control starts a background command (`./test.sh &`, nohup) with SIGINT ignored, and an
# ignored signal stays ignored through fork and exec: the tools would then never see the
# Ctrl-C and the stand-ins would wait forever. A handled signal is reset to the default by
# exec, so giving this process (each xdist worker imports this file) Python's own handler
# gives every process the tests start the disposition of a foreground run.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def fmu_path() -> str:
    if not FMU_PATH.is_file():
        pytest.fail(
            f"the FMU {FMU_PATH} does not exist: build it with `{FMU_BUILD_CMD}` "
            "(./test.sh does this), or point SPURGEAR_FMU at a built SpurGearPair.fmu",
            pytrace=False,
        )
    return str(FMU_PATH)


@pytest.fixture(scope="session")
def model_description(fmu_path):
    from fmpy import read_model_description

    return read_model_description(fmu_path)


@pytest.fixture(scope="session")
def variables(model_description):
    return {v.name: v for v in model_description.modelVariables}


@pytest.fixture(scope="session")
def fmu_dir(fmu_path, tmp_path_factory) -> str:
    """One extracted copy for the whole session (simulate_fmu and FMU2Slave accept it)."""
    from fmpy import extract

    return extract(fmu_path, unzipdir=str(tmp_path_factory.mktemp("SpurGearPair")))


@pytest.fixture
def slave_factory(fmu_dir, model_description):
    """make(**kwargs) -> Slave; every instance made is freed at the end of the test."""
    made: list[Slave] = []

    def make(**kwargs) -> Slave:
        s = Slave(fmu_dir, model_description, **kwargs)
        made.append(s)
        return s

    yield make
    for s in made:
        s.free()


@pytest.fixture(scope="session")
def gearpair_cli() -> str:
    if not CLI_PATH.is_file():
        pytest.fail(f"the CLI {CLI_PATH} does not exist: build it with `{CLI_BUILD_CMD}`", pytrace=False)
    probe = subprocess.run([str(CLI_PATH), "simulate", "--help"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.fail(
            f"`{CLI_PATH} simulate --help` failed (exit {probe.returncode}): the CLI has no "
            f"`simulate` subcommand yet.\n{probe.stderr[-2000:]}",
            pytrace=False,
        )
    return str(CLI_PATH)


@pytest.fixture(scope="session")
def fmutool() -> str:
    import sys
    from pathlib import Path

    # The console script sits beside the venv's interpreter; PATH may not include it.
    candidate = Path(sys.executable).with_name("fmutool")
    found = str(candidate) if candidate.is_file() else shutil.which("fmutool")
    if not found:
        pytest.fail("fmutool (fmu-manipulation-toolbox) is not installed in this environment", pytrace=False)
    return found
