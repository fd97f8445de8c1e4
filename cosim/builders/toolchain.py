"""The C toolchain of the native FMUs: one compile per platform, one home for the flags.

Every platform is built by ``zig cc`` from the ``ziglang`` wheel (PyPI; a pip dependency,
so ``pip install`` sets up the cross toolchain too), run as ``python -m ziglang cc``:

- ``linux64``: FMI 2.0 ``binaries/linux64``, FMI 3.0 ``x86_64-linux``; x86_64-linux-gnu.2.17
- ``win64``: ``win64``, ``x86_64-windows``; x86_64-windows-gnu (MinGW-w64 on the UCRT)
- ``darwin64``: ``darwin64`` (one universal binary), ``x86_64-darwin`` and
  ``aarch64-darwin``; x86_64-macos.10.13 and aarch64-macos.11.0
- ``aarch64-linux``: ``aarch64-linux`` (FMI 2.0 names none), ``aarch64-linux``;
  aarch64-linux-gnu.2.17

Linux targets name glibc 2.17, so the binaries load on any glibc since 2012 (RHEL 7).
FMI 2.0 names no folder for aarch64 Linux; its binaries go in ``aarch64-linux`` (FMI 3.0's
name). FMPy 0.3 itself looks in ``linux64`` on aarch64 for an FMI 2.0 FMU, where the
x86_64 binary is, so it cannot load them from there. darwin64's FMI 2.0 binary is one
universal (fat) Mach-O with both slices: zig has no ``lipo``, and a fat file is only a
big-endian header in front of the page-aligned thin files (``fat_macho`` below).

Without ziglang, the host platform alone builds with the system ``cc`` ($CC); the others
are a BuildError that says so.
"""
from __future__ import annotations

import importlib.util
import os
import platform as _platform
import shlex
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from cosim.errors import BuildError

__all__ = ["Platform", "PLATFORMS", "DEFAULT_PLATFORMS", "CFLAGS", "SHARED_FLAGS", "LIBS",
           "host_platform", "parse_platforms", "check_platforms", "compile_binaries",
           "zig_available", "zig_cc", "system_cc", "fat_macho"]


@dataclass(frozen=True)
class Platform:
    name: str                  # the --platforms value
    fmi2_folder: Optional[str]  # FMI 2.0's binaries/ folder; None where FMI 2.0 names none
    fmi3_folders: Tuple[str, ...]  # FMI 3.0's binaries/ folders, one per zig target
    suffix: str                # the shared library's file suffix
    zig_targets: Tuple[str, ...]   # one per FMI 3.0 folder, in the same order


PLATFORMS: Dict[str, Platform] = {p.name: p for p in (
    Platform("linux64", "linux64", ("x86_64-linux",), ".so", ("x86_64-linux-gnu.2.17",)),
    Platform("win64", "win64", ("x86_64-windows",), ".dll", ("x86_64-windows-gnu",)),
    # macOS: the oldest each architecture's toolchains still target (10.13; arm64 began
    # at 11.0), not zig's default, the newest (a 15.0 minimum would shut out most Macs)
    Platform("darwin64", "darwin64", ("x86_64-darwin", "aarch64-darwin"), ".dylib",
             ("x86_64-macos.10.13", "aarch64-macos.11.0")),
    Platform("aarch64-linux", None, ("aarch64-linux",), ".so", ("aarch64-linux-gnu.2.17",)),
)}
DEFAULT_PLATFORMS: Tuple[str, ...] = tuple(PLATFORMS)

# The flags of every native build, one home. -ffp-contract=off: no fused multiply-add, so
# every platform rounds as the C source says (an FMA changes the records in the 13th digit,
# which the quantised encoders then grow); -fvisibility=hidden: only the fmi2 functions
# (FMI2_Export, default visibility) are exported; -D_DEFAULT_SOURCE: M_PI and friends
# under -std=c99 with glibc.
CFLAGS: Tuple[str, ...] = ("-O2", "-fPIC", "-std=c99", "-ffp-contract=off",
                           "-fvisibility=hidden", "-D_DEFAULT_SOURCE", "-Wall", "-Wextra")
SHARED_FLAGS: Tuple[str, ...] = ("-shared",)
LIBS: Tuple[str, ...] = ("-lm",)  # named explicitly: a host not linked to libm loads it too


# --------------------------------------------------------------------------- platforms
def host_platform() -> str:
    """The Platform.name of this machine (BuildError on one the FMUs have no binary for)."""
    machine = _platform.machine().lower()
    bits64 = sys.maxsize > 2 ** 32
    if sys.platform.startswith("linux"):
        if machine in ("x86_64", "amd64") and bits64:
            return "linux64"
        if machine in ("aarch64", "arm64"):
            return "aarch64-linux"
    elif sys.platform.startswith("win") and machine in ("amd64", "x86_64") and bits64:
        return "win64"
    elif sys.platform == "darwin":
        return "darwin64"
    raise BuildError(f"no native FMU platform for this machine ({sys.platform}, {machine}); "
                     f"known: {', '.join(PLATFORMS)}")


def parse_platforms(text: str) -> Tuple[str, ...]:
    """'linux64,win64' -> ('linux64', 'win64'); 'all' or '' -> every platform. BuildError
    naming the unknown one."""
    names = [n.strip() for n in str(text).split(",") if n.strip()]
    if not names or names == ["all"]:
        return DEFAULT_PLATFORMS
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown:
        raise BuildError(f"unknown platform {', '.join(map(repr, unknown))} in --platforms "
                         f"{text!r}; known: {', '.join(PLATFORMS)} (or all)")
    return tuple(dict.fromkeys(names))


def check_platforms(platforms) -> Tuple[str, ...]:
    """`platforms` (names, "linux64,win64", or None for all) as names, each known and with
    its toolchain here: a BuildError before anything is built, not after."""
    if platforms is None:
        names = DEFAULT_PLATFORMS
    elif isinstance(platforms, str):
        names = parse_platforms(platforms)
    else:
        names = parse_platforms(",".join(platforms))
    if not zig_available():
        host = host_platform()
        others = [n for n in names if n != host]
        if others:
            raise BuildError(f"{others[0]}: the cross toolchain is missing (pip install "
                             f"ziglang); without it only this machine's {host} builds, with cc")
    return names


# --------------------------------------------------------------------------- compilers
def zig_available() -> bool:
    return importlib.util.find_spec("ziglang") is not None


def zig_cc(target: str) -> List[str]:
    """`zig cc -target TARGET` from the ziglang wheel (BuildError if it is not installed)."""
    if not zig_available():
        raise BuildError(f"the cross toolchain for {target} is missing: ziglang is not "
                         f"installed in {sys.prefix} (pip install ziglang)")
    return [sys.executable, "-m", "ziglang", "cc", "-target", target]


def system_cc() -> List[str]:
    """The system C compiler: $CC, else cc."""
    return shlex.split(os.environ.get("CC") or "cc")


def compile_timeout() -> float:
    """A hang guard, not a speed limit: how long one compiler call may take (seconds,
    $COSIM_COMPILE_TIMEOUT, default an hour). A cold zig cache on a busy 2-core machine
    took more than the old 600 s for one Windows binary: an honest build is never cut."""
    text = os.environ.get("COSIM_COMPILE_TIMEOUT", "").strip()
    try:
        value = float(text) if text else 3600.0
    except ValueError:
        raise BuildError(f"COSIM_COMPILE_TIMEOUT={text!r}: expected a number of seconds") \
            from None
    if not value > 0:
        raise BuildError(f"COSIM_COMPILE_TIMEOUT={text!r}: expected a number of seconds > 0")
    return value


def _run(cmd: Sequence[str], what: str) -> None:
    limit = compile_timeout()
    try:
        r = subprocess.run(list(cmd), capture_output=True, text=True, timeout=limit)
    except OSError as e:
        raise BuildError(f"cannot run the C compiler {cmd[0]!r} for {what}: {e}") from None
    except subprocess.TimeoutExpired:
        raise BuildError(f"compiling {what} did not finish in {limit:g} s (a hang guard: "
                         f"COSIM_COMPILE_TIMEOUT)") from None
    if r.returncode != 0:
        msg = [ln for ln in (r.stderr or r.stdout).strip().splitlines() if ln.strip()]
        raise BuildError(f"compiling {what} failed: " + "\n".join(msg[:20]))


def compile_binaries(platform: str, c_files: Iterable, include_dirs: Iterable,
                     defines: Optional[Mapping[str, object]], work_dir: Path, stem: str,
                     fmi: int = 2, extra_flags: Iterable[str] = ()) -> Dict[str, Path]:
    """Compile one FMU's C sources for `platform`; return {binaries/ folder name: file}.

    fmi=2: one file per platform ({"darwin64": universal .dylib}, {"aarch64-linux": .so});
    fmi=3: one per FMI 3.0 folder ({"x86_64-darwin": thin, "aarch64-darwin": thin}).
    With ziglang, every platform is zig's; without it the host platform uses the system
    cc and any other is a BuildError with a one-line reason."""
    if platform not in PLATFORMS:
        raise BuildError(f"unknown platform {platform!r}; known: {', '.join(PLATFORMS)}")
    if fmi not in (2, 3):
        raise BuildError(f"FMI version {fmi!r}: 2 or 3")
    plat = PLATFORMS[platform]
    c_files = [str(f) for f in c_files]
    common = list(CFLAGS) + list(SHARED_FLAGS) + list(extra_flags)
    for d in include_dirs:
        common += ["-I", str(d)]
    for k, v in (defines or {}).items():
        common.append(f"-D{k}" if v is None else f"-D{k}={v}")
    work_dir = Path(work_dir)
    thin: Dict[str, Path] = {}
    check_platforms((platform,))
    use_zig = zig_available()
    for folder, target in zip(plat.fmi3_folders, plat.zig_targets):
        dest = work_dir / platform / folder / f"{stem}{plat.suffix}"
        dest.parent.mkdir(parents=True, exist_ok=True)
        cc = zig_cc(target) if use_zig else system_cc()
        # a Mach-O library's own name is recorded in it: not the build folder's path
        own = [f"-Wl,-install_name,@rpath/{dest.name}"] if "macos" in target else []
        _run(cc + common + own + ["-o", str(dest)] + c_files + list(LIBS),
             f"{stem}{plat.suffix} for {folder}")
        thin[folder] = dest
    if fmi == 3:
        return thin
    if len(thin) == 1:
        folder = plat.fmi2_folder or plat.fmi3_folders[0]
        return {folder: next(iter(thin.values()))}
    fat = work_dir / platform / f"{stem}{plat.suffix}"
    fat.write_bytes(fat_macho([p.read_bytes() for p in thin.values()]))
    return {plat.fmi2_folder: fat}


# --------------------------------------------------------------------------- universal Mach-O
_MH_MAGIC_64 = 0xFEEDFACF   # a thin 64-bit Mach-O, in the file's (little-endian) order
_FAT_MAGIC = 0xCAFEBABE     # the fat header, always big-endian
_CPU_TYPE_ARM64 = 0x0100000C


def fat_macho(slices: Sequence[bytes]) -> bytes:
    """A universal (fat) Mach-O of the thin 64-bit little-endian Mach-O files `slices`, as
    ``lipo -create`` writes it: the big-endian fat header (magic, count), one fat_arch per
    slice (cputype, cpusubtype, offset, size, log2 alignment), then each slice at its
    alignment (16 KiB for arm64, whose pages are 16 KiB; 4 KiB otherwise)."""
    archs = []
    for i, data in enumerate(slices):
        if len(data) < 28 or struct.unpack_from("<I", data)[0] != _MH_MAGIC_64:
            raise BuildError(f"slice {i} of the universal binary is not a 64-bit "
                             f"little-endian Mach-O")
        cputype, cpusubtype = struct.unpack_from("<Ii", data, 4)
        if any(a[0] == cputype for a in archs):
            raise BuildError(f"two slices of CPU type {cputype:#x} in one universal binary")
        archs.append((cputype, cpusubtype & 0x00FFFFFF, data,
                      14 if cputype == _CPU_TYPE_ARM64 else 12))
    out = bytearray(struct.pack(">II", _FAT_MAGIC, len(archs)))
    offset = len(out) + 20 * len(archs)
    placed = []
    for cputype, cpusubtype, data, align in archs:
        offset = -(-offset // (1 << align)) * (1 << align)
        out += struct.pack(">IIIII", cputype, cpusubtype, offset, len(data), align)
        placed.append((offset, data))
        offset += len(data)
    for off, data in placed:
        out += b"\0" * (off - len(out)) + data
    return bytes(out)
