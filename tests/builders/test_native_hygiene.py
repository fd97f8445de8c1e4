"""The native FMUs as a C library: symbols, linking, floating point, states, step sizes and
file modes.

- Only the 34 fmi2 functions are exported, by the native binaries and by the PythonFMU
  builds' C front; nothing inside a binary is called through its PLT but libc and libm.
- All five native FMUs loaded RTLD_GLOBAL in one process, behind five others loaded
  RTLD_GLOBAL first (plant first), give the records they give RTLD_LOCAL, also built with
  AddressSanitizer and UBSan.
- The plant's and the controller's sources, as shipped, link into one program with
  FMI2_FUNCTION_PREFIX (FMPy's FMI headers and FMI 2.0's own), and run as the binaries do.
- A build from sources/ with -O3 -march=native and no -ffp-contract flag gives the shipped
  binaries' records bit for bit (the sources turn contraction off themselves); -ffast-math
  is refused at compile time.
- FMPy's build_platform_binary, as docs/fmus.md gives it, links libm: the binary runs in a
  C host under env -i (and the route without the option does not).
- A state no instance makes (a NaN or negative sample counter, sizes that disagree, a
  wrong model, a byte string cut short or extended) is fmi2Error with a message, and
  changes nothing; an infinite or overflowing step is fmi2Error in both builds.
- Written FMUs have mode 0666 & ~umask.
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import stat
import struct
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fixtures.processes import HANG  # a hang guard, never a speed limit

from cosim.builders.native import NATIVE_MODELS, fmi_headers

pytestmark = pytest.mark.fmu

REPO = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
NATIVE = list(NATIVE_MODELS)
H = 0.002
# FMI 2.0's own headers (the Reference FMUs' copy), beside FMPy's, which drop the prefix
STANDARD_HEADERS = Path(os.environ.get("FMI2_STANDARD_HEADERS", "/work/tools/src/refmu/include"))

FMI2_CS = {  # every fmi2 function a co-simulation FMU has (FMI 2.0 sections 2.1, 4.2)
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
    "fmi2GetStringStatus"}


def _tool(name):
    path = shutil.which(name)
    if path is None or not sys.platform.startswith("linux"):
        pytest.skip(f"needs {name} on Linux")
    return path


def _unzip(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def _md(unz: Path):
    return ET.parse(unz / "modelDescription.xml").getroot()


def _zip(unz: Path, dest: Path) -> Path:
    with zipfile.ZipFile(dest, "w") as z:
        for f in sorted(unz.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(unz).as_posix())
    return dest


def _dynamic_symbols(lib: Path, defined: bool):
    nm = _tool("nm")
    flag = "--defined-only" if defined else "--undefined-only"
    r = subprocess.run([nm, "-D", flag, str(lib)], capture_output=True, text=True, check=True)
    return {ln.split()[-1].split("@")[0] for ln in r.stdout.splitlines() if ln.strip()}


# ---------------------------------------------------------------------------- symbols
@pytest.mark.parametrize("name", NATIVE)
def test_a_native_binary_exports_the_fmi2_functions_and_nothing_else(name, native_five,
                                                                     tmp_path):
    unz = _unzip(native_five / f"{name}.fmu", tmp_path / name)
    lib = unz / "binaries" / "linux64" / f"{name}.so"
    assert _dynamic_symbols(lib, defined=True) == FMI2_CS
    # what it calls through its PLT is libc's and libm's, never a function of its own
    undefined = _dynamic_symbols(lib, defined=False)
    assert not undefined & FMI2_CS
    assert not [s for s in undefined
                if s.startswith(("model_", "fmu_", "py_", "first_nonfinite", "contact_",
                                 "fpm_", "hc_"))], undefined


def test_the_pythonfmu_front_exports_the_fmi2_functions_and_nothing_else(built_fmus,
                                                                         tmp_path):
    for name in NATIVE:
        unz = _unzip(built_fmus.path(name), tmp_path / name)
        lib = unz / "binaries" / "linux64" / f"{name}.so"
        assert _dynamic_symbols(lib, defined=True) == FMI2_CS, name


_RUN = r"""
import ctypes, json, os, sys, zipfile, tempfile
import numpy as np
import fmpy.fmi1
from cosim.formats import scenario
from cosim.engine.master import run_system
from cosim.engine.system import build_system
fmu_dir, mode, out = sys.argv[1], sys.argv[2], sys.argv[3]
order = ["FlexibleManipulator", "HybridController", "RigidEnvironment",
         "DeformableEnvironment", "NonuniformEnvironment"]
loaded = []
if mode == "global":
    # another host's copies of all five first, RTLD_GLOBAL, the plant first: their symbols
    # come before any later library's own in the global scope
    tmp = tempfile.mkdtemp()
    for n in order:
        with zipfile.ZipFile(os.path.join(fmu_dir, n + ".fmu")) as z:
            z.extractall(os.path.join(tmp, n))
        ctypes.CDLL(os.path.join(tmp, n, "binaries", "linux64", n + ".so"),
                    mode=ctypes.RTLD_GLOBAL)

    class Global:  # FMPy's loader, with RTLD_GLOBAL
        @staticmethod
        def LoadLibrary(path):
            loaded.append(os.path.basename(path))
            return ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
    fmpy.fmi1.cdll = Global
for name in ("rigid-15s", "deformable-15s", "nonuniform-24s"):
    sc = scenario.resolve(name).with_simulation(stop=float(sys.argv[4]))
    r = run_system(build_system(sc, fmu_dir=__import__("pathlib").Path(fmu_dir)),
                   progress=False)
    np.save(os.path.join(out, f"{name}.{mode}.npy"), r.data)
    print(name, r.status, flush=True)
print(json.dumps(loaded))
"""


def _sanitizer_runtime():
    """LD_PRELOAD for a Python that loads ASan/UBSan-built FMUs, or None."""
    cc = shutil.which("gcc")
    if cc is None:
        return None
    libs = [subprocess.run([cc, f"-print-file-name={lib}"], capture_output=True,
                           text=True).stdout.strip() for lib in ("libasan.so", "libubsan.so")]
    return " ".join(libs) if all(os.path.isabs(x) and os.path.isfile(x) for x in libs) else None


@pytest.mark.parametrize("build", ["shipped", "asan"])
def test_five_fmus_loaded_rtld_global_give_the_records_of_rtld_local(build, native_five,
                                                                     tmp_path):
    """A host that loads every FMU RTLD_GLOBAL, after another five loaded RTLD_GLOBAL
    (plant first): each controller, environment and plant still runs its own code. Before
    the symbols were hidden the controller's model_new was the plant's: "Geometry.L10 must
    be a positive finite number, got -0.0", then a segfault. `asan`: the five built from
    their sources with AddressSanitizer and UBSan (1 s runs), which find nothing."""
    env, stop, fmu_dir = dict(os.environ), "1.5", native_five
    if build == "asan":
        preload = _sanitizer_runtime()
        if preload is None:
            pytest.skip("gcc has no ASan/UBSan runtime")
        fmu_dir = _rebuild(native_five, tmp_path / "asan", ["gcc"],
                           ["-g", "-O1", "-fsanitize=address,undefined",
                            "-fno-sanitize-recover=undefined"], names=NATIVE)
        env.update(LD_PRELOAD=preload, ASAN_OPTIONS="detect_leaks=0",
                   UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
        stop = "1.0"
    for mode in ("local", "global"):
        r = subprocess.run([sys.executable, "-c", _RUN, str(fmu_dir), mode, str(tmp_path),
                            stop], capture_output=True, text=True, timeout=HANG, cwd=REPO,
                           env=env)
        assert r.returncode == 0, r.stderr[-3000:]
        assert "Sanitizer" not in r.stderr and "runtime error" not in r.stderr, r.stderr
        assert r.stdout.count(" completed") == 3, r.stdout
        if mode == "global":
            assert set(json.loads(r.stdout.splitlines()[-1])) == {
                f"{n}.so" for n in ("FlexibleManipulator", "HybridController",
                                    "RigidEnvironment", "DeformableEnvironment",
                                    "NonuniformEnvironment")}
    for name in ("rigid-15s", "deformable-15s", "nonuniform-24s"):
        a = np.load(tmp_path / f"{name}.local.npy")
        b = np.load(tmp_path / f"{name}.global.npy")
        assert a.shape == b.shape and a.shape[0] > 400
        assert np.array_equal(a, b, equal_nan=True), name


# ---------------------------------------------------------------------------- one program
def _connections(plant_md, ctrl_md):
    def vrs(root, causality):
        return {sv.get("name"): int(sv.get("valueReference"))
                for sv in root.iter("ScalarVariable")
                if sv.get("causality") == causality and sv.find("Real") is not None}
    c_out, p_in = vrs(ctrl_md, "output"), vrs(plant_md, "input")
    p_out, c_in = vrs(plant_md, "output"), vrs(ctrl_md, "input")
    c2p = sorted(n for n in c_out if n in p_in)
    p2c = sorted(n for n in p_out if n in c_in)
    assert c2p == ["tau1", "tau2", "tau3", "tau4"], c2p
    assert {"theta1", "theta4", "ft_mx"} <= set(p2c), p2c
    return ([c_out[n] for n in c2p], [p_in[n] for n in c2p],
            [p_out[n] for n in p2c], [c_in[n] for n in p2c])


def _loop_with_fmpy(plant_dir, ctrl_dir, guids, conn, steps):
    """The fixture's loop through FMPy and the shipped binaries: its lines."""
    from fmpy.fmi2 import FMU2Slave
    c_from, p_to, p_from, c_to = conn
    slaves = []
    for unz, ident, guid in ((plant_dir, "FlexibleManipulator", guids[0]),
                             (ctrl_dir, "HybridController", guids[1])):
        s = FMU2Slave(guid=guid, unzipDirectory=str(unz), modelIdentifier=ident,
                      instanceName=ident)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append(s)
    plant, ctrl = slaves
    lines, t = [], 0.0
    for k in range(steps):
        cv = ctrl.getReal(c_from)
        pv = plant.getReal(p_from)
        plant.setReal(p_to, cv)
        ctrl.setReal(c_to, pv)
        plant.doStep(t, H)
        ctrl.doStep(t, H)
        t = (k + 1) * H
        lines.append([*cv, *pv])
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return lines


@pytest.mark.parametrize("headers", ["fmpy", "fmi2-standard"])
def test_the_plant_and_controller_sources_link_into_one_program(headers, native_five,
                                                                tmp_path):
    """FMI2_FUNCTION_PREFIX: the plant's and the controller's sources/, as shipped, compile
    into one executable (every other symbol is static: no duplicate), and the closed loop
    there gives the shipped binaries' values bit for bit."""
    cc = _tool("cc")
    inc = fmi_headers() if headers == "fmpy" else STANDARD_HEADERS
    if not (inc / "fmi2Functions.h").is_file():
        pytest.skip(f"no FMI 2.0 headers at {inc} (set FMI2_STANDARD_HEADERS)")
    dirs, objs, guids = {}, [], []
    for ident in ("FlexibleManipulator", "HybridController"):
        unz = dirs[ident] = _unzip(native_five / f"{ident}.fmu", tmp_path / ident)
        guids.append(_md(unz).get("guid"))
        obj = tmp_path / f"{ident}.o"
        src = unz / "sources" / Path(NATIVE_MODELS[ident][0]).name
        subprocess.run([cc, "-c", "-O2", "-std=c99", "-D_DEFAULT_SOURCE",
                        f"-DFMI2_FUNCTION_PREFIX={ident}_", "-I", str(unz / "sources"),
                        "-I", str(inc), "-o", str(obj), str(src)], check=True)
        objs.append(str(obj))
    exe = tmp_path / "two_fmus"
    r = subprocess.run([cc, "-O1", "-I", str(inc), "-o", str(exe),
                        str(FIXTURES / "two_fmus_linked.c"), *objs, "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    conn = _connections(_md(dirs["FlexibleManipulator"]), _md(dirs["HybridController"]))
    steps = 300
    r = subprocess.run([str(exe), *guids, str(steps), repr(H),
                        *(",".join(map(str, v)) for v in conn)],
                       capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stderr
    got = [[float(x) for x in ln.split()] for ln in r.stdout.splitlines()]
    want = _loop_with_fmpy(dirs["FlexibleManipulator"], dirs["HybridController"], guids,
                           conn, steps)
    assert len(got) == steps
    assert any(abs(v) > 1e-3 for v in got[-1][:4])  # torques: the loop is closed
    assert got == want


# ---------------------------------------------------------------------------- floating point
def _rebuild(native_five, out: Path, cc, flags, names=("FlexibleManipulator",
                                                        "HybridController",
                                                        "RigidEnvironment")):
    out.mkdir()
    for name in names:
        unz = _unzip(native_five / f"{name}.fmu", out / f"_{name}")
        lib = unz / "binaries" / "linux64" / f"{name}.so"
        lib.unlink()
        r = subprocess.run([*cc, *flags, "-shared", "-fPIC", "-I", str(unz / "sources"),
                            "-I", str(fmi_headers()), "-o", str(lib),
                            str(unz / "sources" / Path(NATIVE_MODELS[name][0]).name), "-lm"],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        _zip(unz, out / f"{name}.fmu")
    return out


def _compilers():
    found = [("gcc", ["gcc"])] if shutil.which("gcc") else []
    if shutil.which("clang"):
        found.append(("clang", ["clang"]))
    else:
        try:  # the ziglang wheel's clang, where it is installed
            import ziglang  # noqa: F401
            found.append(("zig-cc", [sys.executable, "-m", "ziglang", "cc"]))
        except ImportError:
            pass
    return found


@pytest.mark.parametrize("compiler", _compilers(), ids=lambda c: c[0])
def test_an_o3_march_native_build_from_sources_gives_the_shipped_records(compiler,
                                                                         native_five,
                                                                         tmp_path):
    """-O3 -march=native, the compiler's default language mode and no -ffp-contract flag:
    GCC's default (gnu modes) would fuse a*b + c across statements on this FMA machine
    (the records then differ from the first row); the sources' pragmas forbid it. Rigid
    coupled run, 3 s (contact from 1.2 s)."""
    from cosim.engine.master import run_system
    from cosim.engine.system import build_system
    from cosim.formats import scenario
    if "fma" not in Path("/proc/cpuinfo").read_text().split():
        pytest.skip("the CPU has no FMA: nothing would be contracted")
    rebuilt = _rebuild(native_five, tmp_path / "o3", compiler[1], ["-O3", "-march=native"])
    sc = scenario.resolve("rigid-15s").with_simulation(stop=3.0)
    a, b = [run_system(build_system(sc, fmu_dir=d), progress=False)
            for d in (native_five, rebuilt)]
    assert a.completed and b.completed
    assert a.column("environment.force_normal").max() > 0.05
    assert np.array_equal(a.data, b.data)


def test_fast_math_is_refused_at_compile_time(native_five, tmp_path):
    cc = _tool("cc")
    unz = _unzip(native_five / "HybridController.fmu", tmp_path / "c")
    for flag in ("-ffast-math", "-Ofast", "-funsafe-math-optimizations"):
        r = subprocess.run([cc, flag, "-fsyntax-only", "-I", str(unz / "sources"), "-I",
                            str(fmi_headers()), str(unz / "sources" / "controller.c")],
                           capture_output=True, text=True)
        assert r.returncode != 0 and "without -ffast-math" in r.stderr, (flag, r.stderr)


# ---------------------------------------------------------------------------- libm
def _host(tmp_path):
    host = tmp_path / "fmi2_host"
    subprocess.run([_tool("cc"), "-O1", "-o", str(host), str(FIXTURES / "fmi2_host.c"),
                    "-ldl"], check=True, capture_output=True)
    return host


def test_fmpy_build_route_links_libm_and_runs_under_env_i(native_five, tmp_path):
    """docs/fmus.md's FMPy route (build_platform_binary with CMAKE_C_STANDARD_LIBRARIES
    -lm: FMPy's CMake project links nothing else and reads no library from an FMI 2.0 FMU)
    gives a binary that needs libm explicitly, so a host not linked to libm loads it in an
    empty environment; without the option it does not ("undefined symbol")."""
    from fmpy.build import build_platform_binary
    _tool("cmake")
    readelf = _tool("readelf")
    host = _host(tmp_path)
    for name in ("HybridController", "FlexibleManipulator"):
        for with_libm in (True, False):
            unz = _unzip(native_five / f"{name}.fmu", tmp_path / f"{name}-{with_libm}")
            lib = unz / "binaries" / "linux64" / f"{name}.so"
            lib.unlink()
            build = tmp_path / f"cmake-{name}-{with_libm}"
            build.mkdir()
            options = {"CMAKE_C_STANDARD_LIBRARIES": "-lm"} if with_libm else None
            build_platform_binary(unz, build_dir=build, cmake_options=options)
            needed = subprocess.run([readelf, "-d", str(lib)], capture_output=True,
                                    text=True, check=True).stdout
            root = _md(unz)
            vr = next(sv.get("valueReference") for sv in root.iter("ScalarVariable")
                      if sv.get("name") in ("tau1", "tip_y"))
            r = subprocess.run(["env", "-i", str(host), str(unz), name, root.get("guid"),
                                "0.1", repr(H), vr], capture_output=True, text=True,
                               timeout=HANG)
            if with_libm:
                assert "libm.so" in needed
                assert r.returncode == 0 and r.stdout.startswith("t=0.1 "), r.stderr
            else:
                assert "libm.so" not in needed
                assert r.returncode != 0 and "undefined symbol" in r.stderr, r.stderr


# ---------------------------------------------------------------------------- FMU state
class _Fmu:
    """A native FMU through FMPy's low-level calls: statuses, not exceptions."""

    def __init__(self, path: Path, tmp: Path):
        from fmpy import read_model_description
        from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy  # formats the printf-style messages
        self.md = read_model_description(str(path))
        self.unz = _unzip(path, tmp)
        self.ident = self.md.coSimulation.modelIdentifier
        self.messages = []

        def log(_env, _name, status, _category, message):
            self.messages.append((status, message.decode()))
        self._log = fmi2CallbackLoggerTYPE(log)
        self._cb = cb = fmi2CallbackFunctions()
        cb.logger = self._log
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(ctypes.byref(cb))
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unz),
                           modelIdentifier=self.ident, instanceName="x")
        self.s.instantiate(loggingOn=True, callbacks=cb)
        self.raw = {n: getattr(self.s.dll, n) for n in FMI2_CS}
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()
        self.outs = [v.valueReference for v in self.md.modelVariables
                     if v.causality == "output" and v.type == "Real"]

    def step(self, t, h):
        return self.raw["fmi2DoStep"](self.s.component, ctypes.c_double(t),
                                      ctypes.c_double(h), 1)

    def values(self):
        return list(self.s.getReal(self.outs))

    def serialize(self):
        state = self.s.getFMUstate()
        data = bytes(self.s.serializeFMUstate(state))
        self.s.freeFMUstate(state)
        return data

    def load(self, data: bytes) -> int:
        """fmi2DeSerializeFMUstate, then fmi2SetFMUstate: the first non-OK status."""
        state = ctypes.c_void_p()
        buf = (ctypes.c_char * len(data)).from_buffer_copy(data)
        st = self.raw["fmi2DeSerializeFMUstate"](self.s.component, buf,
                                                 ctypes.c_size_t(len(data)),
                                                 ctypes.byref(state))
        if st == 0:
            st = self.raw["fmi2SetFMUstate"](self.s.component, state)
            self.raw["fmi2FreeFMUstate"](self.s.component, ctypes.byref(state))
        return st

    def errors(self):
        out = [m for s, m in self.messages if s >= 3]
        self.messages.clear()
        return out

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def _patch(data: bytes, offset: int, fmt: str, *values) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, offset, *values)
    return bytes(b)


# the state's header (fmu2.c StateHeader): magic, n_vars, size, identifier[32], phase,
# initialised, time, init_error[512], v[N_VARS]
_N_VARS, _SIZE, _IDENT, _PHASE, _INIT, _TIME = 4, 8, 16, 48, 52, 56
# the controller's part, at the end (controller.c Core, then the set-up flag)
_CORE = 8 + 8 + 8 + 10 * 8 + 12 * 8
_STARTED, _T_FIRST, _K, _X = 0, 8, 16, 8 + 8 + 8 + 80


def _controller_cases(good: bytes):
    core = len(good) - 4 - _CORE
    done = len(good) - 4
    return {
        "sample counter NaN": _patch(good, core + _K, "<d", math.nan),
        "sample counter negative": _patch(good, core + _K, "<d", -1.0),
        "sample counter not whole": _patch(good, core + _K, "<d", 2.5),
        "sample counter huge": _patch(good, core + _K, "<d", 1e300),
        "first sample time NaN": _patch(good, core + _T_FIRST, "<d", math.nan),
        "sampling flag 7": _patch(good, core + _STARTED, "<i", 7),
        "estimate inf": _patch(good, core + _X + 8, "<d", math.inf),
        "set-up flag 2": _patch(good, done, "<i", 2),
        "initialised but not set up": _patch(good, done, "<i", 0),
    }


def _common_cases(good: bytes, other: bytes):
    return {
        "truncated by one byte": good[:-1],
        "extended by one byte": good + b"\0",
        "truncated to the header": good[:600],
        "empty": b"",
        "size field disagrees": _patch(good, _SIZE, "<Q", len(good) + 8),
        "size field and length both longer": _patch(good + b"\0" * 8, _SIZE, "<Q",
                                                    len(good) + 8),
        "variable count disagrees": _patch(good, _N_VARS, "<I", 3),
        "another model's state": other,
        "another model's name": _patch(good, _IDENT, "32s", b"NoSuchModel"),
        "phase 9": _patch(good, _PHASE, "<i", 9),
        "initialised 5": _patch(good, _INIT, "<i", 5),
        "time NaN": _patch(good, _TIME, "<d", math.nan),
        "initialised before initialisation": _patch(good, _PHASE, "<i", 0),
    }


@pytest.mark.parametrize("name", NATIVE)
def test_a_corrupt_state_is_refused_with_a_message_and_changes_nothing(name, native_five,
                                                                       tmp_path):
    # one instance at a time: FMPy's logger proxy formats for the last one made
    other_name = "HybridController" if name != "HybridController" else "RigidEnvironment"
    other = _Fmu(native_five / f"{other_name}.fmu", tmp_path / "b")
    for k in range(20):
        assert other.step(k * H, H) == 0
    other_state = other.serialize()
    other.close()
    f = _Fmu(native_five / f"{name}.fmu", tmp_path / "a")
    if name == "HybridController":
        f.s.setReal([next(v.valueReference for v in f.md.modelVariables
                          if v.name == "theta1")], [1.9])
    for k in range(20):
        assert f.step(k * H, H) == 0
    good = f.serialize()
    assert f.load(good) == 0 and not f.errors()  # the untouched state loads
    before = f.values()
    cases = _common_cases(good, other_state)
    if name == "HybridController":
        cases.update(_controller_cases(good))
    for what, data in cases.items():
        assert f.load(data) == 3, what  # fmi2Error
        msgs = f.errors()
        assert len(msgs) == 1 and "state" in msgs[0], (what, msgs)
        assert f.values() == before, what
    # it goes on as if nothing was tried, and as a fresh load of the good state does
    assert f.step(20 * H, H) == 0
    after = f.values()
    assert f.load(good) == 0 and f.step(20 * H, H) == 0 and f.values() == after
    f.close()


def test_a_nan_sample_counter_reads_nothing_out_of_bounds_under_asan(native_five, tmp_path):
    """The controller's sources with AddressSanitizer, in the project's sanitizer driver
    (tests/fixtures/native_fmu_driver.c) that also loads corrupted states: a NaN counter
    used to read 8 bytes past the parameter block in hybrid_law.c profile()."""
    cc = _tool("cc")
    unz = _unzip(native_five / "HybridController.fmu", tmp_path / "c")
    src = unz / "sources"
    exe = tmp_path / "driver"
    r = subprocess.run([cc, "-g", "-O1", "-fsanitize=address,undefined",
                        "-fno-sanitize-recover=undefined", "-std=c99", "-D_DEFAULT_SOURCE",
                        "-I", str(src), "-I", str(fmi_headers()), "-o", str(exe),
                        str(FIXTURES / "native_fmu_driver.c"), str(src / "controller.c"),
                        "-lm"], capture_output=True, text=True)
    if r.returncode != 0 and "sanitize" in r.stderr:
        pytest.skip(f"the compiler has no sanitizers: {r.stderr.strip()[:200]}")
    assert r.returncode == 0, r.stderr
    from fmus.controller.fpm_controller_slave import HybridController
    py = HybridController(instance_name="x", resources=None)
    theta0 = [py.theta1, py.theta2, py.theta3, py.theta4]
    rows = [theta0 + [0.0] * 6 + [0.28, 0.1] for _ in range(200)]
    inputs = tmp_path / "in.txt"
    np.savetxt(inputs, np.array(rows), fmt="%.17g")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="halt_on_error=1")
    r = subprocess.run([str(exe), str(inputs), "2", "corrupt-states"], capture_output=True,
                       text=True, timeout=HANG, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.startswith("ok ") and "corrupt states refused" in r.stdout, r.stdout
    assert "Sanitizer" not in r.stderr and "runtime error" not in r.stderr, r.stderr


# ---------------------------------------------------------------------------- step sizes
_STEPS = r"""
import json, os, sys, ctypes
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
out = {}
for path in sys.argv[1:]:
    md = read_model_description(path)
    ident = md.coSimulation.modelIdentifier
    unz = extract(path)
    res = []
    for t, h in ((0.0, 1e300), (0.0, 1.7e308), (1.7e308, 1.7e308), (0.0, float("inf")),
                 (0.0, float("-inf")), (0.0, float("nan")), (float("inf"), 0.002)):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=ident, instanceName="p")
        s.instantiate(loggingOn=False)
        s.setupExperiment(startTime=0.0); s.enterInitializationMode(); s.exitInitializationMode()
        st = s.dll.fmi2DoStep(s.component, ctypes.c_double(t), ctypes.c_double(h), 1)
        ok = s.dll.fmi2DoStep(s.component, ctypes.c_double(0.0), ctypes.c_double(0.002), 1)
        res.append([repr(t), repr(h), st, ok])
        s.terminate(); s.freeInstance()
    out[ident] = res
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)  # PythonFMU binaries: no teardown in dlclose
"""


def test_infinite_and_overflowing_steps_are_errors_in_both_builds(native_five, built_fmus):
    """A step of inf (or NaN, -inf) is fmi2Error, and so are one that ends past the
    largest double (t + h = inf) and a finite one too long for the plant or the controller
    (1e300 s once overflowed to inf in snapped_step: Discard); an environment (no dynamics
    of its own) takes any other finite step. The two builds agree, and the instance steps
    on after the refusal."""
    results = {}
    for label, paths in (("native", [native_five / f"{n}.fmu" for n in NATIVE]),
                         ("pythonfmu", [built_fmus.path(n) for n in NATIVE])):
        r = subprocess.run([sys.executable, "-c", _STEPS, *map(str, paths)],
                           capture_output=True, text=True, timeout=HANG, cwd=REPO)
        assert r.returncode == 0, r.stderr[-3000:]
        results[label] = json.loads(r.stdout.strip().splitlines()[-1])
    assert results["native"] == results["pythonfmu"]
    for ident, res in results["native"].items():
        for t, h, status, after in res:
            finite = t == "0.0" and h not in ("inf", "-inf", "nan")
            if finite and ident.endswith("Environment"):
                assert status == 0, (ident, h)
            else:
                assert status == 3, (ident, h, status)  # fmi2Error, never Discard
            assert after == 0, (ident, h)


# ---------------------------------------------------------------------------- file modes
@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_written_fmus_have_the_mode_of_any_file_the_user_writes(umask, built_fmus,
                                                                tmp_path):
    from cosim import api
    from cosim.builders.native import build_native_fmu
    from cosim.builders.pyfmu import available, build_fmu
    want = 0o666 & ~umask
    old = os.umask(umask)
    try:
        native = build_native_fmu("RigidEnvironment", built_fmus.path("RigidEnvironment"),
                                  tmp_path / "native")
        python = build_fmu(available()["RigidEnvironment"], tmp_path / "python")
        fmu_dir = built_fmus.path("RigidEnvironment").parent
        ssp = api.export("rigid-15s", tmp_path / "export", fmus=fmu_dir)
    finally:
        os.umask(old)
    for path in (native, python, ssp):
        assert stat.S_IMODE(path.stat().st_mode) == want, (path, oct(path.stat().st_mode))
