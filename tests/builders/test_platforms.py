"""The native FMUs on every platform they ship for (cosim build --native --platforms).

Each binary is parsed (lief), above all darwin64's, which nothing here can run: its format
and architecture, its exports (exactly the fmi2 co-simulation set: every other function is
static or hidden), its imports (the platform's C runtime and system libraries only) and,
on Linux, its glibc symbol versions (none newer than 2.17, the floor). Then what can run
here runs: a C host compiled by the same toolchain (tests/fixtures/platform_host.c, via
benchmarks/platforms.py) steps every shipped scenario, full length, on the Windows DLLs
under Wine and on the aarch64 .so files under QEMU, and rigid-30s in a 32-bit static
build of the sources; each record is held to the scenario's [expect] bounds (cosim.score)
and compared with x86_64 Linux's, whose own record must equal cosim's run bit for bit.
"""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim.builders import toolchain
from cosim.builders.native import NATIVE_MODELS, binary_names, build_native
from cosim.builders.toolchain import DEFAULT_PLATFORMS, PLATFORMS
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu
lief = pytest.importorskip("lief")
lief.logging.disable()

# The same record on every platform, bit for bit: the FMUs' own math functions
# (fmus/vendor/musl/fpm_math.h) instead of each platform's libm make it so. With the libms,
# Wine's UCRT and 32-bit musl's x87 routines differed from glibc in the last digit of sin,
# cos, atan2, ..., which the quantised encoders grew (from t = 4 ms; up to 0.07 in a torque).

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("platforms_bench",
                                               REPO / "benchmarks" / "platforms.py")
platforms_bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(platforms_bench)

NATIVE = list(NATIVE_MODELS)
# FMI 2.0 co-simulation: the common functions and the co-simulation ones, nothing else
FMI2_FUNCTIONS = frozenset("""
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate
fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger
fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate
fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus
fmi2GetBooleanStatus fmi2GetStringStatus""".split())
GLIBC_FLOOR = (2, 17)
LINUX_LIBS = {"libc.so.6", "libm.so.6"}


@pytest.fixture(scope="module")
def fmu_dir(native_five, built_fmus, tmp_path_factory):
    """The five native FMUs built with the default platforms: the session's set
    (tests/conftest.py), unless that is built for fewer (then a build of our own)."""
    def complete(d):
        for n in NATIVE:
            with zipfile.ZipFile(d / f"{n}.fmu") as z:
                if not set(binary_names(n, DEFAULT_PLATFORMS)) <= set(z.namelist()):
                    return False
        return True
    if complete(native_five):
        return native_five
    out = tmp_path_factory.mktemp("all_platforms")
    build_native(NATIVE, out, force=True, pythonfmu_dir=built_fmus.path(NATIVE[0]).parent)
    return out


@pytest.fixture(scope="module")
def unzipped(fmu_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("unzipped")
    for n in NATIVE:
        with zipfile.ZipFile(fmu_dir / f"{n}.fmu") as z:
            z.extractall(root / n)
    return root


def _binary(unzipped, ident, platform):
    p = PLATFORMS[platform]
    folder = p.fmi2_folder or p.fmi3_folders[0]
    return unzipped / ident / "binaries" / folder / f"{ident}{p.suffix}"


# --------------------------------------------------------------------------- the build
def test_every_platform_by_default_and_the_rest_unchanged(fmu_dir, built_fmus, tmp_path):
    """One binaries/ folder per platform; the model description and sources/ are those
    of a build for this machine alone."""
    host_dir = tmp_path / "host_only"
    build_native(["RigidEnvironment"], host_dir, force=True, platforms="linux64",
                 pythonfmu_dir=built_fmus.path(NATIVE[0]).parent)
    for n in NATIVE:
        with zipfile.ZipFile(fmu_dir / f"{n}.fmu") as z:
            bins = sorted(m for m in z.namelist() if m.startswith("binaries/"))
        assert bins == sorted([f"binaries/linux64/{n}.so", f"binaries/win64/{n}.dll",
                               f"binaries/darwin64/{n}.dylib",
                               f"binaries/aarch64-linux/{n}.so"])
    with zipfile.ZipFile(fmu_dir / "RigidEnvironment.fmu") as a, \
            zipfile.ZipFile(host_dir / "RigidEnvironment.fmu") as b:
        assert [m for m in b.namelist() if m.startswith("binaries/")] == \
            ["binaries/linux64/RigidEnvironment.so"]
        for m in b.namelist():
            if not m.startswith("binaries/"):
                assert a.read(m) == b.read(m), m


def test_a_host_only_fmu_is_rebuilt_for_more_platforms(fmu_dir, built_fmus, tmp_path):
    py = built_fmus.path(NATIVE[0]).parent
    one = build_native(["RigidEnvironment"], tmp_path, platforms=["linux64"], pythonfmu_dir=py)
    assert one == build_native(["RigidEnvironment"], tmp_path, platforms="linux64",
                               pythonfmu_dir=py)   # reused
    build_native(["RigidEnvironment"], tmp_path, platforms="linux64,win64", pythonfmu_dir=py)
    with zipfile.ZipFile(tmp_path / "RigidEnvironment.fmu") as z:
        assert "binaries/win64/RigidEnvironment.dll" in z.namelist()


def _cosim(*args, env=None):
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, cwd=REPO, env=env, timeout=HANG)


def test_cli_unknown_platform_is_one_line_exit_2(tmp_path):
    r = _cosim("build", "--native", "--platforms", "linux64,win32", "--out", str(tmp_path))
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "unknown platform 'win32'" in r.stderr and "known: linux64, win64" in r.stderr
    assert not list(tmp_path.glob("*.fmu"))


def test_cli_missing_toolchain_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    from cosim import cli
    monkeypatch.setattr(toolchain, "zig_available", lambda: False)
    host = toolchain.host_platform()
    other = "win64" if host != "win64" else "linux64"
    assert cli.main(["build", "--native", "--platforms", other, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert err.startswith(f"cosim build: error: {other}: the cross toolchain is missing (pip "
                          f"install ziglang); without it only this machine's {host} builds"), err


def test_api_build_takes_platforms(tmp_path, built_fmus, monkeypatch):
    from cosim.builders import pyfmu
    monkeypatch.setattr(pyfmu, "ensure_built", lambda names: {
        n: built_fmus.path(n) for n in names})
    got = cosim.build(["HybridController"], native=True, out=tmp_path, platforms="win64")
    with zipfile.ZipFile(got["HybridController"]) as z:
        assert [m for m in z.namelist() if m.startswith("binaries/")] == \
            ["binaries/win64/HybridController.dll"]
    with pytest.raises(cosim.BuildError, match="platforms= is for the native builds"):
        cosim.build(["HybridController"], out=tmp_path, platforms="win64")


# --------------------------------------------------------------------------- the binaries
def _glibc(version: str):
    return tuple(int(x) for x in version.split("_", 1)[1].split("."))


@pytest.mark.parametrize("ident", NATIVE)
@pytest.mark.parametrize("platform,arch", [("linux64", "X86_64"), ("aarch64-linux", "AARCH64")])
def test_linux_binary(unzipped, ident, platform, arch):
    b = lief.ELF.parse(str(_binary(unzipped, ident, platform)))
    assert b is not None
    assert b.header.identity_class == lief.ELF.Header.CLASS.ELF64
    assert b.header.machine_type == getattr(lief.ELF.ARCH, arch)
    assert b.header.file_type == lief.ELF.Header.FILE_TYPE.DYN
    assert {s.name for s in b.dynamic_symbols if s.exported} == FMI2_FUNCTIONS
    assert set(b.libraries) == LINUX_LIBS          # libm named: a host without it loads it
    versions = {a.name for req in b.symbols_version_requirement
                for a in req.get_auxiliary_symbols()}
    glibc = sorted(_glibc(v) for v in versions if v.startswith("GLIBC_"))
    assert glibc and glibc[-1] <= GLIBC_FLOOR, versions
    assert len(glibc) == len(versions), versions    # glibc's versions, nothing else


@pytest.mark.parametrize("ident", NATIVE)
def test_windows_binary(unzipped, ident):
    b = lief.PE.parse(str(_binary(unzipped, ident, "win64")))
    assert b is not None
    assert b.header.machine == lief.PE.Header.MACHINE_TYPES.AMD64
    assert b.header.has_characteristic(lief.PE.Header.CHARACTERISTICS.DLL)
    assert {e.name for e in b.get_export().entries} == FMI2_FUNCTIONS
    imports = [i.name for i in b.imports]
    others = [i for i in imports
              if i.upper() != "KERNEL32.DLL" and not i.lower().startswith("api-ms-win-crt-")]
    assert not others, imports                      # the UCRT and KERNEL32 only
    assert any(i.lower().startswith("api-ms-win-crt-math") for i in imports)


# the linker's own symbols in every dylib (the Mach-O header, the image handle): data, no code
MACHO_LINKER_SYMBOLS = {"__mh_dylib_header", "___dso_handle"}


@pytest.mark.parametrize("ident", NATIVE)
def test_macos_binary_is_universal(unzipped, ident):
    """darwin64 above all: nothing here runs it, so everything a Mac's dyld reads is
    checked: both slices, a dylib each, its own name, only libSystem, the fmi2 exports, a
    deployment target, and the arm64 slice signed (Apple silicon refuses unsigned code)."""
    path = _binary(unzipped, ident, "darwin64")
    assert path.read_bytes()[:4] == b"\xca\xfe\xba\xbe"    # FAT_MAGIC, big-endian
    fat = lief.MachO.parse(str(path))
    assert isinstance(fat, lief.MachO.FatBinary) and fat.size == 2
    cpus = {}
    for s in fat:
        cpu = str(s.header.cpu_type).rsplit(".", 1)[-1]
        cpus[cpu] = s
        assert s.header.file_type == lief.MachO.Header.FILE_TYPE.DYLIB
        libs = [lib.name for lib in s.libraries]
        assert libs == [f"@rpath/{ident}.dylib", "/usr/lib/libSystem.B.dylib"], libs
        trie = s.dyld_exports_trie if s.has_dyld_exports_trie else s.dyld_info
        exports = {e.symbol.name for e in trie.exports}
        assert exports - MACHO_LINKER_SYMBOLS == {"_" + f for f in FMI2_FUNCTIONS}
        # the deployment target: LC_BUILD_VERSION, or before macOS 10.14 LC_VERSION_MIN_MACOSX
        minos = (s.build_version.minos if s.has_build_version
                 else s.version_min.version if s.has_version_min else None)
        assert minos is not None
        assert tuple(minos) <= ((11, 0, 0) if cpu == "ARM64" else (10, 13, 0))
    assert set(cpus) == {"X86_64", "ARM64"}
    assert cpus["ARM64"].has_code_signature


# --------------------------------------------------------------------------- the runs
@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    if not toolchain.zig_available():
        pytest.skip("ziglang is not installed: no cross compiler for the host")
    work = tmp_path_factory.mktemp("hosts")
    return {p: platforms_bench.build_host(p, work) for p in platforms_bench.TARGETS
            if platforms_bench.missing(p) is None}


_REFS: dict = {}


def _reference(name, fmu_dir, hosts, work):
    """The scenario stepped by the host on x86_64 Linux: its record equals cosim's run."""
    if name not in _REFS:
        st = platforms_bench.Stepping(name, fmu_dir, work)
        ref = st.run("linux64", hosts["linux64"])
        assert ref["error"] is None, ref["error"]
        own = cosim.run(st.scenario, system=st.system)
        assert own.completed and own.names == st.names
        assert np.array_equal(ref["record"], own.result.data), \
            f"{name}: the C host on x86_64 Linux differs from cosim's run"
        _REFS[name] = (st, ref["record"])
    return _REFS[name]


SCENARIOS = sorted(cosim.shipped_scenarios())


def _report(name, platform, d, run):
    print(f"\n{name} on {platform}: {d['differ']:,} of {d['cells']:,} cells differ from "
          f"x86_64 Linux (max abs {d['max_abs']:.3g}, first at t = {d['first_t']}); "
          f"{run['seconds']:.1f} s")


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("platform", ["win64", "aarch64-linux"])
def test_scenario_on_platform(name, platform, fmu_dir, hosts, tmp_path_factory):
    why = platforms_bench.missing(platform)
    if why:
        pytest.skip(f"{platform} cannot run here: {why}")
    st, ref = _reference(name, fmu_dir, hosts, tmp_path_factory.mktemp(name))
    run = st.run(platform, hosts[platform])
    assert run["error"] is None, run["error"]
    assert run["record"].shape == ref.shape
    verdict = st.score(run["record"])
    assert verdict.completed and verdict.passed, verdict.failed
    d = platforms_bench.differences(run["record"], ref, st.time)
    _report(name, platform, d, run)
    assert d["differ"] == 0, d


@pytest.mark.slow
def test_32_bit_build_runs_rigid_30s(fmu_dir, hosts, tmp_path_factory):
    """The coupled sources for x86-linux-musl, static, SSE2: a `long` or pointer-size
    assumption (which Windows' LLP64 would hit too) would crash or break the bounds."""
    why = platforms_bench.missing(platforms_bench.X86_32)
    if why:
        pytest.skip(why)
    work = tmp_path_factory.mktemp("x86")
    st, ref = _reference("rigid-30s", fmu_dir, hosts, work)
    exe = platforms_bench.build_static_host32(st.fmus, work / "build")
    head = exe.read_bytes()[:20]
    assert head[:4] == b"\x7fELF" and head[4] == 1 and head[18] == 3   # ELFCLASS32, EM_386
    run = st.run(platforms_bench.X86_32, exe)
    assert run["error"] is None, run["error"]
    verdict = st.score(run["record"])
    assert verdict.passed, verdict.failed
    d = platforms_bench.differences(run["record"], ref, st.time)
    _report("rigid-30s", "x86-linux-musl", d, run)
    # the bar is 1e-9 relative (a long or pointer-size slip would break it); it is
    # the same record
    np.testing.assert_allclose(run["record"], ref, rtol=1e-9, atol=0)
    assert d["differ"] == 0, d
