"""cosim/builders/toolchain.py: the platforms, --platforms, the compilers and the universal
Mach-O writer, on a small C library (the FMUs' own binaries: tests/builders/test_platforms.py)."""
from __future__ import annotations

import struct

import pytest

from cosim.builders import toolchain
from cosim.builders.toolchain import (DEFAULT_PLATFORMS, PLATFORMS, compile_binaries,
                                      fat_macho, host_platform, parse_platforms)
from cosim.errors import BuildError

LIB_C = "double twice(double x) { return 2.0 * x; }\n" \
        "__attribute__((visibility(\"default\"))) double api(double x) { return twice(x); }\n"


def test_the_platforms_and_their_folders():
    assert DEFAULT_PLATFORMS == ("linux64", "win64", "darwin64", "aarch64-linux")
    assert PLATFORMS["darwin64"].fmi3_folders == ("x86_64-darwin", "aarch64-darwin")
    assert PLATFORMS["aarch64-linux"].fmi2_folder is None
    assert [p.suffix for p in PLATFORMS.values()] == [".so", ".dll", ".dylib", ".so"]
    assert host_platform() in PLATFORMS


def test_parse_platforms():
    assert parse_platforms("linux64, win64") == ("linux64", "win64")
    assert parse_platforms("win64,win64") == ("win64",)
    assert parse_platforms("all") == DEFAULT_PLATFORMS
    with pytest.raises(BuildError, match=r"unknown platform 'win32'.*known: linux64"):
        parse_platforms("linux64,win32")


def test_without_zig_only_the_host_builds(tmp_path, monkeypatch):
    monkeypatch.setattr(toolchain, "zig_available", lambda: False)
    src = tmp_path / "lib.c"
    src.write_text(LIB_C)
    other = next(p for p in PLATFORMS if p != host_platform())
    with pytest.raises(BuildError, match=f"^{other}: the cross toolchain is missing"):
        compile_binaries(other, [src], [], {}, tmp_path / "w", "lib")
    out = compile_binaries(host_platform(), [src], [], {}, tmp_path / "w", "lib")
    folder = PLATFORMS[host_platform()].fmi2_folder or PLATFORMS[host_platform()].fmi3_folders[0]
    assert list(out) == [folder] and out[folder].stat().st_size > 0


def test_fat_macho_layout():
    """The header lipo writes: big-endian magic and count, each slice at its alignment."""
    x86 = struct.pack("<IIi", 0xFEEDFACF, 0x01000007, 3) + b"x" * 100
    arm = struct.pack("<IIi", 0xFEEDFACF, 0x0100000C, 0) + b"a" * 50
    fat = fat_macho([x86, arm])
    magic, n = struct.unpack_from(">II", fat)
    assert (magic, n) == (0xCAFEBABE, 2)
    rows = [struct.unpack_from(">IIIII", fat, 8 + 20 * i) for i in range(2)]
    assert rows[0] == (0x01000007, 3, 4096, len(x86), 12)
    assert rows[1] == (0x0100000C, 0, 16384, len(arm), 14)
    assert fat[4096:4096 + len(x86)] == x86 and fat[16384:] == arm
    with pytest.raises(BuildError, match="two slices of CPU type"):
        fat_macho([x86, x86])
    with pytest.raises(BuildError, match="slice 1 .* not a 64-bit"):
        fat_macho([x86, b"\x7fELF" + b"\0" * 40])


@pytest.mark.skipif(not toolchain.zig_available(), reason="ziglang is not installed")
def test_universal_dylib_parses_with_both_slices(tmp_path):
    lief = pytest.importorskip("lief")
    src = tmp_path / "lib.c"
    src.write_text(LIB_C)
    two = compile_binaries("darwin64", [src], [], {}, tmp_path / "w", "lib", fmi=3)
    assert set(two) == {"x86_64-darwin", "aarch64-darwin"}
    one = compile_binaries("darwin64", [src], [], {}, tmp_path / "w", "lib")
    fat = lief.MachO.parse(str(one["darwin64"]))
    assert isinstance(fat, lief.MachO.FatBinary) and fat.size == 2
    cpus = {str(s.header.cpu_type).rsplit(".", 1)[-1] for s in fat}
    assert cpus == {"X86_64", "ARM64"}
    for s in fat:
        exports = {sym.name for sym in s.symbols if sym.has_export_info}
        assert "_api" in exports and "_twice" not in exports   # -fvisibility=hidden


# ---------------------------------------------------------------- a busy machine
def test_the_compile_limit_is_a_hang_guard_not_a_speed_limit(monkeypatch):
    """600 s cut 71 honest cross-compiles on a loaded machine with a cold zig cache: the
    default is an hour, and only a set limit ends a compiler call early."""
    monkeypatch.delenv("COSIM_COMPILE_TIMEOUT", raising=False)
    assert toolchain.compile_timeout() == 3600.0
    monkeypatch.setenv("COSIM_COMPILE_TIMEOUT", "7200")
    assert toolchain.compile_timeout() == 7200.0
    for bad in ("soon", "0", "-5", "nan"):
        monkeypatch.setenv("COSIM_COMPILE_TIMEOUT", bad)
        with pytest.raises(BuildError, match="COSIM_COMPILE_TIMEOUT"):
            toolchain.compile_timeout()


def test_a_compiler_that_hangs_past_the_guard_is_one_error(monkeypatch):
    monkeypatch.setenv("COSIM_COMPILE_TIMEOUT", "0.5")
    with pytest.raises(BuildError) as e:
        toolchain._run(["sleep", "30"], "a hanging compiler")
    assert str(e.value) == ("compiling a hanging compiler did not finish in 0.5 s (a hang "
                            "guard: COSIM_COMPILE_TIMEOUT)")
