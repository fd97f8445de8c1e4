"""Optional native (C) hot paths, loaded through ctypes, with the numpy code as the fallback.

A model module keeps its C source in a ``csrc/`` folder of its package, e.g.
``fmus/plant/csrc/plant_step.c``, and asks for it with ``load("plant/csrc/plant_step.c")``
(the path relative to the ``fmus`` package, which is bundled in FMUs under another name:
this module imports nothing absolute from it). The library is found, in this order:

1. a prebuilt library beside the source, ``<stem>-<key>.so`` (``.dylib``, ``.dll``), where
   ``key`` hashes the source, the compile flags and the platform: cosim/builders/pyfmu.py puts one
   in every FMU (:func:`precompile`), so an FMU needs no compiler at run time, and a
   library built from an older source is never picked up;
2. the per-user cache ``$FLEXPM_NATIVE_CACHE`` or ``~/.cache/flexpm-native/`` (XDG_CACHE_HOME
   respected; a temp folder if that is not writable), compiled there on first use with
   ``$CC`` (default ``cc``) ``-O2 -shared -fPIC``;
3. otherwise ``None``: the caller uses its numpy path (and says so once, see :func:`reason`).

``FLEXPM_NATIVE=0`` in the environment disables native code (numpy paths everywhere), for
comparisons and tests. ``FLEXPM_NATIVE_LIBM=system`` compiles the sources with
``-DFPM_SYSTEM_LIBM`` (fpm_math.h's names then call the platform's libm, as the numpy
reference does): for the tests that hold a C transcription to numpy bit for bit, and for the
benchmark; the default is the own functions.

The compile flags leave floating point strict (no -ffast-math, no FMA contraction) so that
the C paths reproduce the numpy reference to round-off. Every source may include the
project's own math functions, ``vendor/musl/fpm_math.h`` (on the include path; part of
every library's key), so that the platform's libm cannot change the results. Writes are safe under concurrency
(threads and processes): compile to a unique temporary file, then an atomic rename.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Dict, List, Optional, Tuple

__all__ = ["load", "enabled", "reason", "precompile", "library_key", "PACKAGE_DIR", "SUFFIX"]

#: the package these sources live in (``fmus`` or its vendored copy in an FMU)
PACKAGE_DIR = Path(__file__).resolve().parent.parent
SUFFIX = {"darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")
# strict IEEE arithmetic: the C paths must agree with numpy to round-off
FLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off")
COMPILE_TIMEOUT = 120.0
#: the headers every source may include (fpm_math.h), relative to the package
SHARED_INCLUDE = Path("vendor") / "musl"

_lock = threading.Lock()
_loaded: Dict[str, Optional[ctypes.CDLL]] = {}
_reasons: Dict[str, str] = {}


def libm() -> str:
    """"own" (fpm_math.h's functions, the default) or "system" (FLEXPM_NATIVE_LIBM=system)."""
    return "system" if os.environ.get("FLEXPM_NATIVE_LIBM", "").strip().lower() == "system" \
        else "own"


def flags() -> Tuple[str, ...]:
    """The compile flags: FLAGS, and -DFPM_SYSTEM_LIBM under FLEXPM_NATIVE_LIBM=system."""
    return FLAGS + (("-DFPM_SYSTEM_LIBM",) if libm() == "system" else ())


def _compiler() -> List[str]:
    return shlex.split(os.environ.get("CC") or "cc")


def library_key(source: Path) -> str:
    """Hash of the source (and the headers beside it), the compile flags and the platform:
    a library with this key in its name was built from exactly this source. The compiler is
    not part of it, so a prebuilt library is found whatever $CC the host sets."""
    source = Path(source)
    h = hashlib.sha256()
    h.update(source.read_bytes())
    for hdr in sorted(source.parent.glob("*.h")):
        h.update(hdr.name.encode())
        h.update(hdr.read_bytes())
    for hdr in sorted(_shared_include(source).glob("*.h")):
        h.update(hdr.name.encode())
        h.update(hdr.read_bytes())
    h.update(" ".join(flags()).encode())
    h.update(f"{sys.platform}-{platform.machine()}-{ctypes.sizeof(ctypes.c_void_p)}".encode())
    return h.hexdigest()[:16]


def _shared_include(source: Path) -> Path:
    """<package>/vendor/musl for the source <package>/<model>/csrc/<name>.c"""
    return Path(source).resolve().parents[2] / SHARED_INCLUDE


def _cache_dir() -> Path:
    d = os.environ.get("FLEXPM_NATIVE_CACHE")
    if d:
        return Path(d)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexpm-native"


def _compile(source: Path, dest: Path, compiler: List[str]) -> None:
    """Compile ``source`` into ``dest`` atomically; raise OSError/RuntimeError on failure."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}-", suffix=SUFFIX, dir=str(dest.parent))
    os.close(fd)
    try:
        cmd = (compiler + list(flags()) + ["-I", str(_shared_include(source)), "-o", tmp,
                                         str(source), "-lm"])
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        except OSError as e:  # no such compiler: not a problem of the cache folder
            raise RuntimeError(f"cannot run the C compiler {cmd[0]!r}: {e}") from None
        if r.returncode != 0:
            msg = (r.stderr or r.stdout).strip().splitlines()
            raise RuntimeError(f"{' '.join(cmd[:1])} failed on {source.name}: "
                               + ("; ".join(msg[:5]) if msg else f"exit {r.returncode}"))
        os.chmod(tmp, 0o755)
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _find_or_build(source: Path) -> Tuple[Optional[ctypes.CDLL], str]:
    compiler = _compiler()
    name = f"{source.stem}-{library_key(source)}{SUFFIX}"
    problems = []
    prebuilt = source.parent / name
    if prebuilt.is_file():
        try:
            return ctypes.CDLL(str(prebuilt)), f"prebuilt {prebuilt}"
        except OSError as e:
            problems.append(f"prebuilt {prebuilt.name} does not load ({e})")
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    # the temp folder only if the cache folder is not writable (OSError), not after a failed
    # compile (RuntimeError), which would fail there too
    for cache in (_cache_dir(), Path(tempfile.gettempdir()) / f"flexpm-native-{uid}"):
        lib = cache / name
        try:
            if not lib.is_file():
                _compile(source, lib, compiler)
            return ctypes.CDLL(str(lib)), f"compiled {lib}"
        except OSError as e:
            problems.append(f"{cache}: {e}")
        except (RuntimeError, subprocess.SubprocessError) as e:
            problems.append(str(e))
            break
    return None, "; ".join(problems)


def enabled() -> bool:
    """False when FLEXPM_NATIVE=0 (or no/off/false) disables native code."""
    return os.environ.get("FLEXPM_NATIVE", "1").strip().lower() not in ("0", "no", "off", "false")


def load(name: str, package_dir: Optional[Path] = None) -> Optional[ctypes.CDLL]:
    """The ctypes library for the C source ``name`` (relative to the fmus package, e.g.
    ``"plant/csrc/plant_step.c"``; ``package_dir`` another root, for tests), or None if
    native code is disabled or cannot be built (then :func:`reason` says why). Loaded once
    per process and source; thread safe."""
    source = Path(package_dir or PACKAGE_DIR) / name
    key = f"{source} ({libm()} libm)"
    with _lock:
        if not enabled():
            _reasons[name] = "disabled by FLEXPM_NATIVE=0"
            return None
        if key in _loaded:
            _reasons[name] = _reasons.get(key, "")
            return _loaded[key]
        lib = None
        if not source.is_file():
            why = f"no C source {source}"
        else:
            try:
                lib, why = _find_or_build(source)
            except Exception as e:  # never let an optional speed-up break a model
                lib, why = None, f"{type(e).__name__}: {e}"
        _loaded[key] = lib
        _reasons[key] = _reasons[name] = why
        return lib


def reason(name: str) -> str:
    """Where the library for ``name`` came from, or why it is unavailable ('' before load)."""
    return _reasons.get(name, "")


def precompile(package_dir: Path = PACKAGE_DIR) -> Tuple[List[Path], List[str]]:
    """Compile every ``csrc/*.c`` under ``package_dir`` into its prebuilt library beside the
    source (the FMU build calls this on the staged copy of the package). Libraries of other
    keys beside a source are removed. Returns (libraries, problems); never raises for a
    missing compiler or a failed compile (the FMU then compiles or falls back at run time)."""
    built, problems = [], []
    compiler = _compiler()
    for source in sorted(Path(package_dir).rglob("csrc/*.c")):
        lib = source.parent / f"{source.stem}-{library_key(source)}{SUFFIX}"
        for old in source.parent.glob(f"{source.stem}-*{SUFFIX}"):
            if old != lib:
                old.unlink()
        try:
            if not lib.is_file():
                _compile(source, lib, compiler)
            built.append(lib)
        except (OSError, RuntimeError, subprocess.SubprocessError) as e:
            problems.append(f"{source}: {e}")
    return built, problems
