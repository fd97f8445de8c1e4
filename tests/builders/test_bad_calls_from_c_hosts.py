"""Bad get/set calls from C hosts: an Error with a message, never a crash, and the instance
goes on working.

- the native FMUs, FMI 2.0 and FMI 3.0 glue (fmus/glue/fmu2.c, fmu3.c, fmu_core.c): a C
  driver linked with each FMU's own sources under ASan/UBSan (tests/fixtures/
  glue_abuse_driver.c) makes every bad call (counts past the model's variables, repeated
  references, NULL arrays, unknown and wrong-type references, nValues mismatches) and a
  valid one after each;
- the PythonFMU builds (fmus/glue/pyshim.c in front of pythonfmu), loaded by a C host
  (tests/fixtures/pyshim_abuse_host.c): resource locations other than the FMU's folder,
  unknown and wrong-type references;
- the one FMU of `cosim export NAME --fmu` (the container runtime behind
  fmus/glue/container_front.c), loaded by the same host.

Every host runs as a subprocess: a crash is a failed test, not a crashed pytest.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim.builders import toolchain
from cosim.builders.native import NATIVE_MODELS, build_native, fmi_headers
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
# the controller has String parameters, the plant the most variables, an environment a
# Boolean output
MODELS = ["HybridController", "FlexibleManipulator", "RigidEnvironment"]


def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("needs a C compiler on Linux")
    return cc


@pytest.fixture(scope="module")
def native_sets(built_fmus, tmp_path_factory):
    """{2: {name: FMI 2.0 FMU}, 3: {name: FMI 3.0 FMU}}, this machine's binaries only."""
    py_dir = built_fmus.path(MODELS[0]).parent
    return {fmi: build_native(MODELS, tmp_path_factory.mktemp(f"native{fmi}"), force=True,
                              pythonfmu_dir=py_dir, fmi=fmi,
                              platforms=(toolchain.host_platform(),))
            for fmi in (2, 3)}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", MODELS)
def test_native_glue_refuses_every_bad_get_and_set_under_sanitizers(name, fmi, native_sets,
                                                                     tmp_path):
    """Today's main: fmi3SetString with a String reference repeated past N_VARS overflows
    fmu3.c's stack array (UBSan: index 67 out of bounds), and fmi2SetString with one
    reference twice, the value being the FMU's own string, reads freed memory (ASan)."""
    cc = _cc()
    with zipfile.ZipFile(native_sets[fmi][name]) as z:
        for f in z.namelist():
            if f.startswith("sources/"):
                z.extract(f, tmp_path)
    src = tmp_path / "sources"
    model_c = src / Path(NATIVE_MODELS[name][0]).name
    exe = tmp_path / "driver"
    flags = ["-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined"]
    cmd = [cc, "-ffp-contract=off", "-std=c99", "-D_DEFAULT_SOURCE", f"-DABUSE_FMI={fmi}",
           "-I", str(src), "-I", str(fmi_headers()), "-o", str(exe),
           str(FIXTURES / "glue_abuse_driver.c"), str(model_c), "-lm"]
    r = subprocess.run([cmd[0]] + flags + cmd[1:], capture_output=True, text=True)
    if r.returncode != 0 and "sanitize" in r.stderr:  # no sanitizers here: plain build
        r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=HANG, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.startswith("ok "), r.stdout
    assert "runtime error" not in r.stderr and "Sanitizer" not in r.stderr, r.stderr[-3000:]


# ---------------------------------------------------------------------------- C hosts
def python_host_env():
    """The README's recipe for a non-Python host of a PythonFMU build (test_build.py)."""
    import site
    import sysconfig
    lib = os.path.join(sysconfig.get_config_var("LIBDIR") or "",
                       sysconfig.get_config_var("INSTSONAME") or "")
    if not os.path.isfile(lib):
        pytest.skip(f"no shared libpython ({lib}): a static Python cannot host pythonfmu FMUs")
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LD_PRELOAD": lib,
            "PYTHONHOME": sys.base_prefix, "PYTHONPATH": os.pathsep.join(site.getsitepackages())}


@pytest.fixture(scope="module")
def bad_calls_host(tmp_path_factory):
    from cosim.builders.pyfmu import fmi_headers as fmi2_headers
    exe = tmp_path_factory.mktemp("host") / "bad_calls_host"
    subprocess.run([_cc(), "-O1", "-I", str(fmi2_headers()), "-o", str(exe),
                    str(FIXTURES / "bad_calls_host.c"), "-ldl"], check=True,
                   capture_output=True)
    return exe


def _refs(md):
    """(model identifier, guid, a Real output's value reference, a Boolean's, one past the
    largest)"""
    from xml.etree import ElementTree as ET
    root = ET.fromstring(md)
    svs = list(root.iter("ScalarVariable"))
    real_out = next(sv for sv in svs if sv.find("Real") is not None
                    and sv.get("causality") == "output")
    boolean = next(sv for sv in svs if sv.find("Boolean") is not None)
    return (root.find("CoSimulation").get("modelIdentifier"), root.get("guid"),
            real_out.get("valueReference"), boolean.get("valueReference"),
            str(max(int(sv.get("valueReference")) for sv in svs) + 1))


def _host_run(host, fmu, tmp_path, resources, env=None):
    unz = tmp_path / "unz"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unz)
        args = _refs(z.read("modelDescription.xml"))
    return subprocess.run([str(host), str(unz), args[0], args[1], resources, *args[2:]],
                          capture_output=True, text=True, timeout=HANG, env=env)


@pytest.mark.parametrize("resources", ["own", "file:///tmp", "", "not a uri", "null"])
def test_pythonfmu_build_in_a_c_host_any_resource_location_and_bad_refs(
        resources, built_fmus, bad_calls_host, tmp_path):
    """Today's main: file:///tmp, "" and "not a uri" segfault, NULL aborts
    (std::logic_error); an unknown reference is fmi2Fatal, then the next valid get
    segfaults. Wanted: an instance that works (pythonfmu gets the FMU's own resources) and
    fmi2Error for every bad get and set, as the native build."""
    if not sys.platform.startswith("linux"):
        pytest.skip("the front pyshim.c is the linux64 binary")
    r = _host_run(bad_calls_host, built_fmus.path("RigidEnvironment"), tmp_path, resources,
                  python_host_env())
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.startswith("ok "), (r.stdout, r.stderr[-2000:])
    assert "is not a Real variable of RigidEnvironment" in r.stderr
    assert "is not a Boolean variable of RigidEnvironment" in r.stderr


def test_one_fmu_of_export_refuses_bad_refs_and_resource_locations(native_sets, bad_calls_host,
                                                                     tmp_path):
    """Today's main: the container runtime checks nothing, fmi2GetReal with an unknown
    reference segfaults the host. Wanted: fmi2Error from the checking front
    (fmus/glue/container_front.c) and the container going on; a resource location that is
    no file URI refused with a message; the runtime's own records unchanged (it is
    forwarded to as it is, renamed beside the front)."""
    from cosim import cli
    if not sys.platform.startswith("linux"):
        pytest.skip("runs the linux64 binary")
    fmu_dir = native_sets[2]["HybridController"].parent
    assert cli.main(["export", "rigid-15s", "--fmu", "--fmus", str(fmu_dir), "--out",
                     str(tmp_path / "out")]) == 0
    fmu = tmp_path / "out" / "rigid-15s.fmu"
    r = _host_run(bad_calls_host, fmu, tmp_path / "own", "own")
    assert r.returncode == 0, (r.returncode, r.stderr[-3000:])
    assert r.stdout.startswith("ok "), (r.stdout, r.stderr[-2000:])
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
    assert {"binaries/linux64/rigid_15s.so", "binaries/linux64/rigid_15s_container.so",
            "resources/cosim-refs.txt"} <= names
    assert "is not a Real variable of the container" in r.stderr
    assert "is not a Boolean variable of the container" in r.stderr
    for bad in ("", "not a uri", "null"):
        r = _host_run(bad_calls_host, fmu, tmp_path / f"bad{len(bad)}", bad)
        assert r.returncode == 0 and r.stdout.strip() == "refused", (bad, r.stderr[-2000:])
        assert "is not a file URI" in r.stderr


def test_win64_front_and_native_build_refuse_bad_refs_under_wine(native_five, tmp_path):
    """The native FMUs of every platform inside: each platform's binary of the one FMU is
    the front, the runtime beside it. Under Wine (where installed) the win64 front refuses
    the bad calls that make today's win64 runtime fault (page fault at 0xffffffffffffffff),
    and so does the native win64 FMU."""
    from cosim import cli
    from cosim.builders.pyfmu import fmi_headers as fmi2_headers
    assert cli.main(["export", "rigid-15s", "--fmu", "--fmus", str(native_five), "--out",
                     str(tmp_path / "out")]) == 0
    fmu = tmp_path / "out" / "rigid-15s.fmu"
    with zipfile.ZipFile(fmu) as z:
        binaries = [n for n in z.namelist() if n.startswith("binaries/")]
    fronts = {n.split("/")[1] for n in binaries if Path(n).stem == "rigid_15s"}
    runtimes = {n.split("/")[1] for n in binaries if Path(n).stem == "rigid_15s_container"}
    assert fronts == runtimes and {"linux64", "win64"} <= fronts, binaries
    wine = shutil.which("wine")
    if wine is None or not toolchain.zig_available():
        pytest.skip("no Wine (or no zig) to run the win64 binary")
    exe = tmp_path / "host.exe"
    subprocess.run(toolchain.zig_cc("x86_64-windows-gnu") + [
        "-O1", "-I", str(fmi2_headers()), "-o", str(exe), str(FIXTURES / "bad_calls_host.c")],
        check=True, capture_output=True, timeout=HANG)
    # and the native win64 FMU itself: today's fmi2GetReal takes 0xffffffff for the FMI 3.0
    # layer's extra time reference ((long)0xffffffff is -1 where long has 32 bits) and
    # reads v[0xffffffff]: a page fault
    for what, path, message in (
            ("container", fmu, "is not a Real variable of the container"),
            ("native", native_five / "RigidEnvironment.fmu",
             "value reference 4294967295 is not a Real variable of RigidEnvironment")):
        unz = tmp_path / what
        with zipfile.ZipFile(path) as z:
            z.extractall(unz)
            args = _refs(z.read("modelDescription.xml"))
        win = "Z:" + unz.as_posix()  # Wine's drive for the Unix root
        r = subprocess.run([wine, str(exe), win, args[0], args[1], f"file:///{win}/resources",
                            *args[2:]], capture_output=True, text=True, timeout=HANG,
                           env=dict(os.environ, WINEDEBUG="-all"))
        assert r.returncode == 0, (what, r.stderr[-3000:])
        assert r.stdout.strip().startswith("ok "), (what, r.stdout, r.stderr[-2000:])
        assert message in r.stderr, what
