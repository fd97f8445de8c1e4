"""The host side of FMI (the master's, not the FMUs' own slave code): the one wrapper around
FMPy's low-level FMI 2.0 and FMI 3.0 co-simulation calls.

An FMI 3.0 FMU (fmiVersion 3.0 in its model description) is loaded with FMPy's FMU3Slave
and driven through the same methods, with the same status handling (Discard, Error and
Fatal are FmuErrors, Fatal ends every call; a Warning is kept): fmi3SetFloat64,
fmi3DoStep and fmi3GetFloat64 on the hot path, fmi3EnterInitializationMode with the
experiment that FMI 2.0 sets with fmi2SetupExperiment. The master speaks FMI 2.0's type
names: an FMI 3.0 FMU's Float64 and Int32 variables are listed as Real and Integer. The
FMU is instantiated without event mode and without early return; a step that still
returns early, or asks to terminate the simulation, is an FmuError naming the time it
reached.

Every FMI call of the master goes through :class:`Fmu`; every status is checked here, in
:meth:`Fmu._fail`, and an error, discard or fatal status becomes an :class:`FmuError` that
carries the FMU's own log messages (captured by a logger callback per instance), so the
user reads *why* the FMU stopped, not only that a call returned 3.

The hot path (one macro step) is three calls per FMU: ``fmi2SetReal`` of all its connected
inputs at once, ``fmi2DoStep``, ``fmi2GetReal`` of all its needed outputs at once, on ctypes
arrays of value references and values allocated once (:meth:`Fmu.bind_real_inputs`,
:meth:`Fmu.bind_real_outputs`), the values living directly in the master's numpy buffers.
These three call the FMU's own fmi2 functions (the library FMPy loaded) through function
pointers without ctypes argument types, every argument converted once at binding: FMPy's
wrapper adds two Python frames and a pointer-type check per argument, about 0.9 us per
call, which was a third of a native FMU's time per step. fmi2SetReal and fmi2GetReal of an
FMU that runs no Python in this process (needsExecutionTool="false") are called without
releasing the GIL (ctypes' PYFUNCTYPE): releasing and taking it back costs about 0.1 us,
more than the copy itself. fmi2DoStep always releases it. The status check stays here.
"""
from __future__ import annotations

import atexit
import collections
import ctypes
import functools
import itertools
import math
import os
import shutil
import weakref
import tempfile
import zipfile
from ctypes import CFUNCTYPE, PYFUNCTYPE, byref, c_double, c_int, c_size_t, c_void_p
from pathlib import Path
from typing import Deque, List, Optional, Sequence, Tuple

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
    fmi2Integer,
    fmi2Real,
    fmi2String,
    fmi2True,
    fmi2False,
    fmi2ValueReference,
)
from fmpy import calloc, free

from cosim.errors import STATUS_LABELS, FmuError, _label  # noqa: E402,F401 - re-exported
from cosim.formats import archives

__all__ = ["FmuError", "Fmu", "STATUS_LABELS"]



# FMU file -> its extraction folder, kept for the life of the process: pythonfmu imports an
# FMU's modules once per process from the folder of its FIRST instance, and those modules may
# read their data files later (e.g. a default geometry file beside the code); deleting that
# folder when the first instance is freed would silently change every later instance.
_UNZIPPED: dict = {}


def _check_archive(path: Path, name: str) -> None:
    """Refuse an FMU whose zip could not be extracted safely (a member name outside the
    folder, a member or the whole beyond cosim.formats.archives' limit): FmuError."""
    def fail(member, message):
        return FmuError(name, "load", None, detail=f"{path}: {member}: {message}")

    try:
        with zipfile.ZipFile(path) as zf:
            archives.check(zf, fail)
            for info in zf.infolist():
                problem = archives.member_name_problem(info.filename)
                if problem:
                    raise fail(info.filename, f"the member name {problem}")
    except (zipfile.BadZipFile, OSError) as exc:
        raise FmuError(name, "load", None, detail=f"{path}: not an FMU (a zip file): "
                       f"{exc}") from None


def _unzip_dir(path: Path, name: str = "fmu") -> str:
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    d = _UNZIPPED.get(key)
    if d is None or not Path(d).is_dir():
        _check_archive(path, name)
        d = tempfile.mkdtemp(prefix=f"cosim_{path.stem}_")
        try:
            with zipfile.ZipFile(path) as zf:
                archives.extract_all(zf, Path(d), lambda member, message: FmuError(
                    name, "load", None, detail=f"{path}: {member}: {message}"))
        except BaseException:
            shutil.rmtree(d, ignore_errors=True)
            raise
        _UNZIPPED[key] = d
    return d


@atexit.register
def _remove_unzipped() -> None:
    for d in _UNZIPPED.values():
        shutil.rmtree(d, ignore_errors=True)


# FMPy's logger proxy (fmpy.logging.addLoggerProxy, which formats the variadic message in C)
# keeps ONE Python logger for the whole process: the last one registered. So every instance
# registers the same dispatcher, and tells it apart by its componentEnvironment (a number
# per instance), so that each FMU's messages reach that FMU's log and no other.
_INSTANCES: "dict[int, weakref.ref]" = {}
_IDS = itertools.count(1)


def _dispatch(env, instance, status, category, message):
    ref = _INSTANCES.get(env or 0)
    fmu = ref() if ref is not None else None
    if fmu is None:  # an FMU that ignores componentEnvironment: find it by instance name
        name = instance.decode("utf-8", "replace") if instance else ""
        fmu = next((f for f in (r() for r in list(_INSTANCES.values()))
                    if f is not None and f.name == name), None)
    if fmu is not None:
        fmu._logger(env, instance, status, category, message)


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


def _dispatch3(env, status, category, message):
    """FMI 3.0's logger: no instance name, the environment is the instance's number."""
    ref = _INSTANCES.get(env or 0)
    fmu = ref() if ref is not None else None
    if fmu is not None:
        fmu._logger(env, None, status, category, message)


_DISPATCH3 = fmi3LogMessageCallback(_dispatch3)

# each standard's functions for the wrapper's roles (messages name the standard's own)
FUNCTIONS = {
    2: {"set_real": "fmi2SetReal", "get_real": "fmi2GetReal", "do_step": "fmi2DoStep",
        "get_state": "fmi2GetFMUstate", "set_state": "fmi2SetFMUstate",
        "free_state": "fmi2FreeFMUstate", "instantiate": "fmi2Instantiate",
        "set_integer": "fmi2SetInteger", "get_integer": "fmi2GetInteger",
        "set_boolean": "fmi2SetBoolean", "get_boolean": "fmi2GetBoolean",
        "set_string": "fmi2SetString", "terminate": "fmi2Terminate",
        "free": "fmi2FreeInstance", "enter_init": "fmi2EnterInitializationMode",
        "exit_init": "fmi2ExitInitializationMode"},
    3: {"set_real": "fmi3SetFloat64", "get_real": "fmi3GetFloat64", "do_step": "fmi3DoStep",
        "get_state": "fmi3GetFMUState", "set_state": "fmi3SetFMUState",
        "free_state": "fmi3FreeFMUState", "instantiate": "fmi3InstantiateCoSimulation",
        "set_integer": "fmi3SetInt32", "get_integer": "fmi3GetInt32",
        "set_boolean": "fmi3SetBoolean", "get_boolean": "fmi3GetBoolean",
        "set_string": "fmi3SetString", "terminate": "fmi3Terminate",
        "free": "fmi3FreeInstance", "enter_init": "fmi3EnterInitializationMode",
        "exit_init": "fmi3ExitInitializationMode"},
}
# FMI 3.0 type names as the master (FMI 2.0's names) knows them
_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer"}


class _Step3(ctypes.Structure):
    """fmi3DoStep's outputs, where the C kernel writes them too (master_kernel.c)."""
    _fields_ = [("event", ctypes.c_bool), ("terminate", ctypes.c_bool),
                ("early", ctypes.c_bool), ("last", c_double)]


# An fmi2 function as a bare pointer: no argtypes, so ctypes passes the (preconverted) ctypes
# arguments as they are; fmi2Status is an int. _RAW_GIL keeps the GIL over the call.
_RAW = CFUNCTYPE(c_int)
_RAW_GIL = PYFUNCTYPE(c_int)


def _raw(slave, function: str, keep_gil: bool = False):
    """The FMU's `function` from the library FMPy loaded for `slave`, with no argtypes."""
    return (_RAW_GIL if keep_gil else _RAW)(ctypes.cast(getattr(slave.dll, function),
                                                        c_void_p).value)




class Fmu:
    """One instance of an FMI 2.0 or 3.0 co-simulation FMU, loaded in this process through
    FMPy.

    ``path``: the .fmu file; ``name``: the instance name (used in every message).
    The model description is available as ``md`` and ``variables`` (name -> ModelVariable)
    before :meth:`instantiate`, so connections can be checked without loading any binary.
    """

    # Keep this many log lines per instance (the last ones explain a failure).
    LOG_LINES = 50

    def __init__(self, path, name: str):
        self.path = Path(path)
        self.name = name
        _check_archive(self.path, name)  # before FMPy reads any member whole
        self.md = read_model_description(str(self.path), validate=False)
        if self.md.coSimulation is None:
            raise FmuError(name, "load", None,
                           detail=f"{self.path} is not a co-simulation FMU")
        self.model_identifier = self.md.coSimulation.modelIdentifier
        self.fmi = 3 if str(self.md.fmiVersion).startswith("3") else 2
        self.functions = FUNCTIONS[self.fmi]
        if self.fmi == 3:
            for v in self.md.modelVariables:
                v.type = _FMI3_TYPES.get(v.type, v.type)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._experiment = (0.0, None, None)  # FMI 3.0: given at fmi3EnterInitializationMode
        self.log: Deque[Tuple[int, str, str]] = collections.deque(maxlen=self.LOG_LINES)
        self.warnings: List[str] = []
        self.time: Optional[float] = None  # current communication point (for messages)
        self._slave: Optional[FMU2Slave] = None
        self._c = None
        self._unzip: Optional[str] = None
        self._unzip_dir: Optional[str] = None   # where it was extracted (kept, see _UNZIPPED)
        self._callbacks = None
        self._instantiated = False
        self._initialised = False
        self._n_errors = 0  # log lines at Error or Fatal so far
        self._n_warnings = 0  # log lines at Warning so far
        self._n_lines = 0
        # the same counts (lines, error lines, warning lines) where C can read them
        self._log_counts = (ctypes.c_int64 * 3)()
        self._fatal = False

    # ------------------------------------------------------------------ the one check
    def _messages(self, since: int = 0) -> List[str]:
        return [m for (_s, _c, m) in list(self.log)[since:]]

    def _fail(self, function: str, status: int) -> FmuError:
        """The FmuError for a failed call, with the FMU's last error-level log lines (all
        lines if it logged none at error level)."""
        if status == 4:  # fmi2Fatal: no FMI call may follow, not even terminate or free
            self._fatal = True
        errors = [m for (s, _c, m) in self.log if s >= 2]
        return FmuError(self.name, function, status, errors or self._messages(), self.time)

    def _checked(self, function: str, *args) -> int:
        """Call an FMPy low-level function on this instance and check its status. An FMU
        that logs an error but returns OK (pythonfmu ignores the result of
        exit_initialization_mode, for one) is taken at its word: the call failed."""
        errors, warned, lines = self._n_errors, self._n_warnings, self._n_lines
        try:
            status = getattr(self._slave, function)(self._c, *args)
        except FMICallException as exc:
            raise self._fail(function, exc.status) from None
        return self._checked_after(function, status, errors, warned, lines)

    def _checked_after(self, function: str, status: int, errors: int, warned: int,
                       lines: int) -> int:
        """The rest of :meth:`_checked`, once the call returned `status` (OK or Warning)
        with the log counts (error lines, warning lines, all lines) it had before. The C
        kernel calls fmi2GetFMUstate and fmi2SetFMUstate itself and comes here when one
        returned non-OK or logged (``_log_counts``)."""
        if status > 1:
            raise self._fail(function, status)
        if self._n_errors != errors:
            raise FmuError(self.name, function, None,
                           [m for (s, _c, m) in self.log if s >= 3], self.time)
        if self._n_warnings != warned:  # logged at warning level, whatever the status
            since = min(self._n_lines - lines, len(self.log))
            new = [m for (s, _c, m) in list(self.log)[-since:] if s == 1]
            self.warnings.extend(f"{self.name}: {function}: {m}" for m in new)
        elif status == 1:
            self.warnings.append(f"{function}: " + ("; ".join(self._messages()[-1:]) or "warning"))
        return status

    # ------------------------------------------------------------------ logger
    def _logger(self, _env, instance, status, category, message):
        try:
            text = message.decode("utf-8", "replace") if message else ""
            cat = category.decode("utf-8", "replace") if category else ""
        except Exception:  # noqa: BLE001 - never raise into C
            text, cat = repr(message), ""
        self.log.append((int(status), cat, text))
        self._n_lines += 1
        counts = self._log_counts
        counts[0] += 1
        if status >= 3:
            self._n_errors += 1
            counts[1] += 1
        elif status == 1:
            self._n_warnings += 1
            counts[2] += 1

    # ------------------------------------------------------------------ life cycle
    def instantiate(self, logging_on: bool = True) -> None:
        self._unzip = self._unzip_dir = _unzip_dir(self.path, self.name)
        slave_class = FMU3Slave if self.fmi == 3 else FMU2Slave
        # FMPy changes into the binary's folder to load it and changes back only if the
        # load succeeds: a failed load would leave the process in the unpacked folder, and
        # every later os.getcwd() would fail once that folder is removed
        cwd = os.getcwd()
        try:  # loads the binary: missing, or not a library for this platform
            self._slave = slave_class(guid=self.md.guid, unzipDirectory=self._unzip,
                                      modelIdentifier=self.model_identifier,
                                      instanceName=self.name)
        except Exception as exc:  # noqa: BLE001 - FMPy raises OSError or a plain Exception
            os.chdir(cwd)
            why = " ".join(str(exc).replace(str(self._unzip), "").split())
            raise FmuError(self.name, "load", None,
                           detail=f"cannot load the binary of {self.path} "
                                  f"({self.model_identifier}): {why}") from None
        self._id = next(_IDS)
        _INSTANCES[self._id] = weakref.ref(self)
        if self.fmi == 3:
            self._instantiate3(logging_on)
        else:
            self._instantiate2(logging_on)
        self._c = self._slave.component
        self._instantiated = True
        # the hot path's raw functions (module docstring), and no bound values until
        # bind_real_*()
        f = self.functions
        self._comp = c_void_p(self._c)
        self._raw_do_step = functools.partial(_raw(self._slave, f["do_step"]), self._comp)
        # a PythonFMU binary takes the GIL itself inside every call: let it
        no_python = self.md.coSimulation.needsExecutionTool is not True
        self._raw_set_real = _raw(self._slave, f["set_real"], keep_gil=no_python)
        self._raw_get_real = _raw(self._slave, f["get_real"], keep_gil=no_python)
        self._set_bound = self._get_bound = None
        self._h, self._c_h = math.nan, None
        self._in_n = self._out_n = 0
        if self.fmi == 3:  # fmi3DoStep's four outputs, by reference, converted once
            self._step3 = _Step3()
            self._step3_refs = (ctypes.c_bool(True), byref(self._step3, _Step3.event.offset),
                                byref(self._step3, _Step3.terminate.offset),
                                byref(self._step3, _Step3.early.offset),
                                byref(self._step3, _Step3.last.offset))

    def _instantiate2(self, logging_on: bool) -> None:
        cb = fmi2CallbackFunctions()
        cb.logger = _DISPATCH
        cb.componentEnvironment = self._id
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # formats the variadic message in C, then calls _dispatch (see above)
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(cb))
        except Exception:  # noqa: BLE001 - without the proxy messages arrive unformatted
            pass
        self._callbacks = cb  # keep alive as long as the instance
        try:
            self._slave.instantiate(callbacks=cb, loggingOn=logging_on)
        except Exception as exc:  # FMPy raises a plain Exception on a NULL instance
            raise FmuError(self.name, "fmi2Instantiate", None, self._messages(),
                           detail=f"{exc}; " + "; ".join(self._messages())) from None

    def _instantiate3(self, logging_on: bool) -> None:
        """fmi3InstantiateCoSimulation, this instance's number as its environment (FMPy's
        instantiate() passes none), no event mode, no early return."""
        sl = self._slave
        self._callbacks = _DISPATCH3
        resources = str(Path(self._unzip) / "resources") + "/"
        sl.component = sl.fmi3InstantiateCoSimulation(
            self.name.encode("utf-8"), self.md.guid.encode("utf-8"), resources.encode("utf-8"),
            False, bool(logging_on), False, False, None, 0, self._id, _DISPATCH3,
            fmi3IntermediateUpdateCallback())  # NULL: providesIntermediateUpdate is false
        if not sl.component:
            raise FmuError(self.name, "fmi3InstantiateCoSimulation", None, self._messages(),
                           detail="the FMU returned no instance; " + "; ".join(self._messages()))

    def setup_experiment(self, start: float, stop: Optional[float] = None,
                         tolerance: Optional[float] = None) -> None:
        if self.fmi == 3:  # FMI 3.0 takes the experiment at fmi3EnterInitializationMode
            self._experiment = (start, stop, tolerance)
            return
        self._checked("fmi2SetupExperiment", fmi2False if tolerance is None else fmi2True,
                      tolerance or 0.0, start, fmi2False if stop is None else fmi2True,
                      stop if stop is not None else 0.0)

    def enter_initialization_mode(self) -> None:
        if self.fmi == 3:
            start, stop, tol = self._experiment
            self._checked("fmi3EnterInitializationMode", tol is not None, tol or 0.0, start,
                          stop is not None, stop if stop is not None else 0.0)
            return
        self._checked("fmi2EnterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self._checked(self.functions["exit_init"])
        self._initialised = True

    def terminate(self) -> None:
        if self._initialised:
            self._initialised = False
            self._checked(self.functions["terminate"])

    def free(self) -> None:
        """Free the instance (safe to call twice, never raises); its library stays loaded."""
        if self._instantiated:
            self._instantiated = False
            try:
                getattr(self._slave, self.functions["free"])(self._c)
            except Exception:  # noqa: BLE001 - a dying FMU must not mask the real error
                pass
            # The library is NOT unloaded (no dlclose): a PythonFMU binary leaves objects
            # in the interpreter (its imported modules, their references into the library)
            # that outlive the instance, and unloading code they point to corrupts the
            # process at some later point, typically at exit. Loading it again later
            # (a new instance) just reuses the loaded library.
            _INSTANCES.pop(getattr(self, "_id", None), None)
        self._unzip = None  # the folder stays for later instances (see _UNZIPPED)

    def close(self) -> None:
        """Terminate (if initialised) and free; errors at terminate are kept as warnings.
        After a Fatal status nothing is called (the instance is beyond use)."""
        if self._fatal:
            self._instantiated = self._initialised = False
            return
        try:
            self.terminate()
        except FmuError as exc:
            self.warnings.append(str(exc))
        finally:
            self.free()

    # ------------------------------------------------------------------ values (slow path)
    @staticmethod
    def _vrs(vrs: Sequence[int]):
        return (fmi2ValueReference * len(vrs))(*vrs)

    def _values(self, role: str, vrs: Sequence[int], array) -> None:
        """The standard's get or set of `role` over `vrs` (FMI 3.0 adds nValues)."""
        extra = (len(vrs),) if self.fmi == 3 else ()
        self._checked(self.functions[role], self._vrs(vrs), len(vrs), array, *extra)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        self._values("set_real", vrs, (fmi2Real * len(vrs))(*values))

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        self._values("set_integer", vrs, (fmi2Integer * len(vrs))(*values))

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        if self.fmi == 3:
            self._values("set_boolean", vrs, (ctypes.c_bool * len(vrs))(*map(bool, values)))
            return
        self._values("set_boolean", vrs, (fmi2Boolean * len(vrs))(
            *[fmi2True if v else fmi2False for v in values]))

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        self._values("set_string", vrs,
                     (fmi2String * len(vrs))(*[v.encode("utf-8") for v in values]))

    def get_real(self, vrs: Sequence[int]) -> List[float]:
        out = (fmi2Real * len(vrs))()
        self._values("get_real", vrs, out)
        return list(out)

    def get_integer(self, vrs: Sequence[int]) -> List[int]:
        out = (fmi2Integer * len(vrs))()
        self._values("get_integer", vrs, out)
        return list(out)

    def get_boolean(self, vrs: Sequence[int]) -> List[bool]:
        out = (ctypes.c_bool if self.fmi == 3 else fmi2Boolean) * len(vrs)
        out = out()
        self._values("get_boolean", vrs, out)
        return [bool(v) for v in out]

    def set_value(self, variable, value) -> None:
        """Set one variable (a fmpy ModelVariable) from a Python value of its type."""
        t = variable.type
        vr = [variable.valueReference]
        if t == "Real":
            self.set_real(vr, [float(value)])
        elif t in ("Integer", "Enumeration"):
            self.set_integer(vr, [int(value)])
        elif t == "Boolean":
            self.set_boolean(vr, [bool(value)])
        elif t == "String":
            self.set_string(vr, [str(value)])
        else:
            raise FmuError(self.name, self.functions["set_real"][:7], None,
                           detail=f"variable {variable.name} has unsupported type {t}")

    # ------------------------------------------------------------------ hot path
    def bind_real_inputs(self, vrs: Sequence[int], values: np.ndarray) -> None:
        """Bind the Real inputs set at each step: ``values`` (float64, contiguous, kept by
        the caller) is read by fmi2SetReal in place."""
        assert values.dtype == np.float64 and values.flags.c_contiguous and len(values) == len(vrs)
        self._in_vr = self._vrs(vrs)
        self._in_n = len(vrs)
        self._in_buf = values  # keep the memory alive
        # fmi2SetReal(c, vr, n, value) (fmi3SetFloat64: and nValues), every argument
        # converted once
        extra = (c_size_t(len(vrs)),) if self.fmi == 3 else ()
        self._set_bound = functools.partial(self._raw_set_real, self._comp, self._in_vr,
                                            c_size_t(len(vrs)), c_void_p(values.ctypes.data),
                                            *extra)

    def bind_real_outputs(self, vrs: Sequence[int], values: np.ndarray) -> None:
        """Bind the Real outputs read at each step: fmi2GetReal writes into ``values`` (a
        contiguous float64 view, e.g. this FMU's slice of the master's output buffer)."""
        assert values.dtype == np.float64 and values.flags.c_contiguous and len(values) == len(vrs)
        self._out_vr = self._vrs(vrs)
        self._out_n = len(vrs)
        self._out_buf = values
        extra = (c_size_t(len(vrs)),) if self.fmi == 3 else ()
        self._get_bound = functools.partial(self._raw_get_real, self._comp, self._out_vr,
                                            c_size_t(len(vrs)), c_void_p(values.ctypes.data),
                                            *extra)

    def kernel_binding(self) -> dict:
        """What the C stepping kernel (cosim/engine/kernel.py) calls instead of the bound
        hot path: the component, the addresses of the FMU's own fmi2SetReal, fmi2GetReal,
        fmi2DoStep, fmi2GetFMUstate and fmi2SetFMUstate (FMI 3.0: their fmi3 twins, and
        where fmi3DoStep writes its outputs), and the bound value references and buffers
        (bind_real_inputs/outputs first). The kernel reports a non-OK status back here
        (:meth:`_status`), so the check stays in this class."""
        def address(function):
            return ctypes.cast(getattr(self._slave.dll, function), c_void_p).value
        f = self.functions
        return {
            "component": self._c, "fmi": self.fmi,
            "step3": ctypes.addressof(self._step3) if self.fmi == 3 else None,
            "set_real": address(f["set_real"]), "get_real": address(f["get_real"]),
            "do_step": address(f["do_step"]),
            "get_state": address(f["get_state"]) if self.can_get_set_state else None,
            "set_state": address(f["set_state"]) if self.can_get_set_state else None,
            "in_vr": ctypes.addressof(self._in_vr) if self._in_n else None,
            "n_in": self._in_n, "in_buf": self._in_buf if self._in_n else None,
            "out_vr": ctypes.addressof(self._out_vr) if self._out_n else None,
            "n_out": self._out_n, "out_buf": self._out_buf if self._out_n else None,
            "log_counts": ctypes.addressof(self._log_counts),
        }

    def set_inputs(self) -> None:
        """fmi2SetReal (fmi3SetFloat64) of all bound inputs at once."""
        if self._in_n:
            status = self._set_bound()
            if status:
                self._status(self.functions["set_real"], status)

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep (fmi3DoStep) from communication point t over h."""
        self.time = t
        if h != self._h:  # the step size is converted once per run, not per step
            self._h, self._c_h = h, c_double(h)
        if self.fmi == 3:
            status = self._raw_do_step(c_double(t), self._c_h, *self._step3_refs)
            if status:
                self._status("fmi3DoStep", status)
            if self._step3.early or self._step3.terminate:
                self.step_cut_short(t, h)
            return
        status = self._raw_do_step(c_double(t), self._c_h, fmi2True)
        if status:
            self._status("fmi2DoStep", status)

    def step_cut_short(self, t: float, h: float) -> None:
        """An FMI 3.0 step that returned early or asked to terminate: an FmuError (the
        master steps whole communication steps; early return was not allowed)."""
        o = self._step3
        what = ("returned early" if o.early else "asked to terminate the simulation")
        raise FmuError(self.name, "fmi3DoStep", None, self._messages()[-3:], t,
                       detail=f"the step from t = {t:.9g} s over {h:.9g} s {what} at "
                              f"lastSuccessfulTime = {o.last:.9g} s; the master steps whole "
                              f"communication steps")

    def get_outputs(self) -> None:
        """fmi2GetReal (fmi3GetFloat64) of all bound outputs at once, into the bound
        buffer."""
        if self._out_n:
            status = self._get_bound()
            if status:
                self._status(self.functions["get_real"], status)

    def _status(self, function: str, status: int) -> None:
        # as FMPy's check: a Warning is kept, anything worse is an FmuError
        if status == 1:
            self._warned(function)
        else:
            raise self._fail(function, status)

    def _warned(self, function: str) -> None:
        # a Warning is not a stop; keep it (with the FMU's message) for the run's report
        if len(self.warnings) < 100:
            last = self._messages()[-1:]
            where = f" at t = {self.time:.6g} s" if self.time is not None else ""
            self.warnings.append(f"{self.name}: {function} warning{where}: "
                                 + ("; ".join(last) or "no message"))

    # ------------------------------------------------------------------ FMU state
    @property
    def can_get_set_state(self) -> bool:
        return bool(self.md.coSimulation.canGetAndSetFMUstate)

    def get_state(self, state=None):
        """fmi2GetFMUstate (fmi3GetFMUState); pass a previous state to overwrite it in
        place."""
        if state is None:
            state = fmi2FMUstate()  # a void pointer, as fmi3FMUState
        self._checked(self.functions["get_state"], byref(state))
        return state

    def set_state(self, state) -> None:
        self._checked(self.functions["set_state"], state)

    def free_state(self, state) -> None:
        self._checked(self.functions["free_state"], byref(state))
