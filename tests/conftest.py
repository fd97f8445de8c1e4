"""Shared fixtures: FMUs built once per test session, and a small FMI 2.0 driver over FMPy.

A built FMU runs its Python code inside this process (pythonfmu imports the slave module by
bare name), and a module imported once stays imported: a rebuilt FMU loaded again in the
same process would run the OLD code. So every test that runs a built FMU takes it from the
session-scoped `built_fmus` fixture, which builds each FMU exactly once per session.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cosim.builders.pyfmu import BuildError, available, build_fmu
from fixtures.native_sets import shared_native

# Never unload an FMU's shared library in the test process (FMPy's freeInstance and
# simulate_fmu call dlclose). A PythonFMU binary leaves objects in the interpreter (its
# imported modules, their references into the library) that outlive the instance; unloading
# the code they point to corrupts the process later, typically at interpreter exit, which
# would turn a green test run into a crashed one (cosim/engine/fmu_host.py does the same for the master).
import fmpy.fmi1 as _fmpy_fmi1  # noqa: E402

_fmpy_fmi1._FMU.freeLibrary = lambda self: None
_EXTRACTED: list[str] = []

# Even with no library unloaded, the interpreter's teardown of the objects a PythonFMU left
# behind can abort the process after the last test ("corrupted double-linked list", exit
# 134), a green run reported as a crash: the test process leaves with the session's status
# once its exit handlers have run (this one is registered first, so it runs last), as the
# cosim command does (cosim.cli.entry).
_SESSION: dict = {}


def pytest_sessionfinish(session, exitstatus):
    _SESSION["status"] = int(exitstatus)


def _leave_without_teardown():
    import os
    import sys
    if "status" not in _SESSION:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - leaving anyway
            pass
    os._exit(_SESSION["status"])


import atexit  # noqa: E402

atexit.register(_leave_without_teardown)


class BuiltFMUs(dict):
    """model identifier -> FMU path for the FMUs that built; `.errors` for those that did not."""

    def __init__(self):
        super().__init__()
        self.errors: dict[str, str] = {}

    def path(self, name: str) -> Path:
        """The FMU `name`: fail with the build message if it did not build, skip if its
        slave script does not exist yet."""
        if name in self:
            return self[name]
        if name in self.errors:
            pytest.fail(f"{name} did not build:\n{self.errors[name]}", pytrace=False)
        pytest.skip(f"no slave script for {name} yet")

    def folder(self) -> Path:
        """The folder of the five project FMUs, each as path() gives it."""
        from cosim.builders.pyfmu import SLAVES
        return [self.path(n) for n in SLAVES][0].parent


@pytest.fixture(scope="module")
def unpack_cache(tmp_path_factory):
    """Unpacked FMUs go to a temporary cache, for this process and the drivers it starts."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> BuiltFMUs:
    """Build every FMU whose slave script exists, once per session, into a temp folder."""
    out = tmp_path_factory.mktemp("fmus")
    result = BuiltFMUs()
    for name, script in available().items():
        try:
            result[name] = build_fmu(script, out)
        except BuildError as e:
            result.errors[name] = str(e)
    return result


@pytest.fixture(scope="session")
def native_five(built_fmus, tmp_path_factory) -> Path:
    """The folder of the five native FMUs (every default platform), built once per session
    and shared with the other xdist workers (shared_native)."""
    return shared_native(built_fmus, tmp_path_factory)


@pytest.fixture(scope="session")
def native_five_fmi3(built_fmus, tmp_path_factory) -> Path:
    """The same as FMI 3.0 FMUs."""
    return shared_native(built_fmus, tmp_path_factory, fmi=3)


# ---------------------------------------------------------------------------- FMPy driver
class Slave:
    """One FMI 2.0 co-simulation instance through FMPy, with its log captured.

    `messages` holds (status, text) of every log message; status 3 is fmi2Error.
    """

    def __init__(self, path: Path, instance_name: str = "test", unzip_dir: Path | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self._dir = extract(str(path), unzipdir=str(unzip_dir) if unzip_dir else None)

        def log(_env, _name, status, _category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        # keep references: ctypes callbacks must outlive the instance
        self._log = fmi2CallbackLoggerTYPE(log)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._log
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        try:
            from ctypes import byref

            from fmpy.logging import addLoggerProxy  # formats printf-style messages
            addLoggerProxy(byref(self._callbacks))
        except Exception:  # pragma: no cover - older FMPy
            pass
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)

    def init(self, start: float = 0.0, **values) -> "Slave":
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        self.set(**values)
        from fmpy.fmi1 import FMICallException
        try:  # a failed setup is fmi2Error here (init_status), logged in errors()
            self.fmu.exitInitializationMode()
            self.init_status = 0
        except FMICallException as e:
            self.init_status = e.status
        return self

    def set(self, **values) -> None:
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                raise TypeError(f"{name}: unsupported type {v.type}")

    def get(self, name: str):
        v = self.vars[name]
        fn = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
              "Boolean": self.fmu.getBoolean}[v.type]
        return fn([v.valueReference])[0]

    def outputs(self) -> dict:
        return {n: self.get(n) for n, v in self.vars.items() if v.causality == "output"}

    def step(self, t: float, h: float) -> int:
        """doStep; return the FMI status (0 ok, 2 discard, 3 error) instead of raising."""
        from fmpy.fmi1 import FMICallException
        try:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except FMICallException as e:
            return e.status
        return 0

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s >= 3]

    def close(self) -> None:
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            # the folder stays until the session ends: the FMU's modules, imported from it by
            # bare name, stay imported and may still load files (or lazy imports) from it
            _EXTRACTED.append(self._dir)


@pytest.fixture(scope="session", autouse=True)
def _remove_extracted_fmus():
    yield
    for d in _EXTRACTED:
        shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def fmu_slave():
    """Factory: fmu_slave(path) -> Slave, closed at teardown."""
    made = []

    def make(path, instance_name="test"):
        s = Slave(path, instance_name)
        made.append(s)
        return s

    yield make
    for s in made:
        try:
            s.close()
        except Exception:
            pass
