"""The native FMUs run on the platforms this machine can run, beside x86_64 Linux.

A small C host (tests/fixtures/platform_host.c) is compiled by the FMUs' own toolchain
(cosim/builders/toolchain.py, zig cc) for each platform and steps a scenario's system, as
the cosim master does, on that platform's binaries from the FMUs' ``binaries/``:

- ``linux64``: x86_64 Linux, natively (the reference; its record must equal cosim's run);
- ``win64``: the Windows DLLs under Wine (``wine``, its prefix under the user's cache);
- ``aarch64-linux``: the aarch64 ``.so`` files under QEMU (``qemu-aarch64-static -L
  /usr/aarch64-linux-gnu``);
- ``x86-linux-musl``: a 32-bit static program with the FMUs' ``sources/`` linked in (SSE2
  arithmetic, ``-msse2 -mfpmath=sse``: x87's 80-bit registers would round differently),
  to catch a ``long`` or pointer-size assumption that Windows' LLP64 would hit too.

The spec the host reads is the bare C loop's (cosim/engine/baseline.py ``write_spec``: each
FMU's library, parameters and exchange by index, from the scenario via the cosim API), and
its record is the master's buffer after the initial exchange and after every step. Each
record is compared cell by cell with x86_64 Linux's and scored against the scenario's
``[expect]`` bounds (``cosim.score``). darwin64 is not run: nothing here runs macOS
binaries (tests/builders/test_platforms.py parses them instead).

Run:  python benchmarks/platforms.py [--scenarios rigid-30s,...] [--out docs/bench/platforms.json]
"""
from __future__ import annotations

import argparse
import fcntl
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Dict, List, Optional, Tuple
from xml.etree import ElementTree as ET

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from cosim.builders import toolchain  # noqa: E402
from cosim.builders.native import fmi_headers  # noqa: E402

HOST = REPO / "tests" / "fixtures" / "platform_host.c"
# the spec host it shares with the bare C loop (spec_host.h)
HOST_INCLUDE = REPO / "cosim" / "engine" / "csrc"
# platform -> (zig target, extra link libraries); the FMUs' folder is the toolchain's
TARGETS: Dict[str, Tuple[str, Tuple[str, ...]]] = {
    "linux64": ("x86_64-linux-gnu.2.17", ("-ldl",)),
    "win64": ("x86_64-windows-gnu", ()),
    "aarch64-linux": ("aarch64-linux-gnu.2.17", ("-ldl",)),
}
X86_32 = "x86-linux-musl"
# 32-bit x86 without x87: the same IEEE double rounding as every 64-bit target
SSE2 = ("-msse2", "-mfpmath=sse")
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")
# the functions the host calls (in the 32-bit static build, <ident>_fmi2...)
HOST_FUNCTIONS = ("Instantiate", "SetupExperiment", "SetReal", "GetReal", "DoStep",
                  "SetInteger", "SetBoolean", "EnterInitializationMode",
                  "ExitInitializationMode", "Terminate", "FreeInstance")


# --------------------------------------------------------------------------- runners
def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexpm-cosim"


def wine_env() -> Dict[str, str]:
    """The environment for Wine: its own prefix (made on first start) under the user's
    cache unless $WINEPREFIX is set, no debug output."""
    env = dict(os.environ)
    env.setdefault("WINEPREFIX", str(cache_dir() / "wine"))
    env.setdefault("WINEDEBUG", "-all")
    return env


def missing(platform: str) -> Optional[str]:
    """Why `platform`'s binaries cannot be run here, or None if they can."""
    if not toolchain.zig_available():
        return "ziglang is not installed (pip install ziglang): no cross compiler for the host"
    if platform == "win64" and not shutil.which("wine"):
        return "wine is not installed (apt-get install wine wine64)"
    if platform == "aarch64-linux":
        if not shutil.which("qemu-aarch64-static"):
            return "qemu-aarch64-static is not installed (apt-get install qemu-user-static)"
        if not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists():
            return (f"no aarch64 glibc at {AARCH64_SYSROOT} "
                    f"(apt-get install libc6-arm64-cross)")
    if platform == X86_32 and not (shutil.which("objcopy") and shutil.which("nm")):
        return "objcopy (binutils) is not installed: the 32-bit build renames the FMUs' symbols"
    return None


def start_wine(timeout: float = 300.0) -> None:
    """Make the Wine prefix once, under a lock: parallel first starts would race on it."""
    env = wine_env()
    prefix = Path(env["WINEPREFIX"])
    prefix.parent.mkdir(parents=True, exist_ok=True)
    with open(str(prefix) + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (prefix / "system.reg").is_file():
            subprocess.run(["wine", "cmd", "/c", "exit"], env=env, capture_output=True,
                           timeout=timeout)


def _windows_path(p: Path) -> str:
    return "Z:" + str(Path(p).resolve()).replace("/", "\\")


def runner(platform: str) -> Tuple[List[str], Dict[str, str]]:
    """The command prefix and environment that run `platform`'s programs here."""
    if platform == "win64":
        start_wine()
        return ["wine"], wine_env()
    if platform == "aarch64-linux":
        return ["qemu-aarch64-static", "-L", str(AARCH64_SYSROOT)], dict(os.environ)
    return [], dict(os.environ)


# --------------------------------------------------------------------------- the host
def host_flags() -> List[str]:
    """The FMUs' compile flags for a program (not a shared library)."""
    return [f for f in toolchain.CFLAGS if f != "-fPIC"]


def build_host(platform: str, work: Path) -> Path:
    """platform_host.c compiled for `platform` by the FMUs' toolchain."""
    target, libs = TARGETS[platform]
    exe = Path(work) / (f"platform_host-{platform}" + (".exe" if platform == "win64" else ""))
    exe.parent.mkdir(parents=True, exist_ok=True)
    _cc(toolchain.zig_cc(target) + host_flags()
        + ["-I", str(HOST_INCLUDE), "-I", str(fmi_headers()), "-o", str(exe), str(HOST), *libs,
           "-lm"])
    return exe


def _cc(cmd: List[str]) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if r.returncode:
        raise RuntimeError(f"{' '.join(cmd[:6])} ...: " + r.stderr.strip()[-2000:])


def _source_files(fmu: Path) -> List[str]:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return [f.get("name") for f in root.findall("CoSimulation/SourceFiles/File")]


def build_static_host32(fmus: Dict[str, Path], work: Path) -> Path:
    """platform_host.c for 32-bit x86 Linux (musl, static) with the FMUs' own sources/
    linked in: each FMU compiled to one relocatable object, its hidden symbols made local
    and its exported (fmi2) functions renamed <ident>_fmi2..., so that several FMUs (three
    environments share one model file) sit in one program; the host finds them by name."""
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    cc = toolchain.zig_cc(X86_32) + host_flags() + list(SSE2)
    objects, decls, rows = [], [], []
    for ident, fmu in fmus.items():
        src = work / ident
        src.mkdir(exist_ok=True)
        with zipfile.ZipFile(fmu) as z:
            for n in z.namelist():
                if n.startswith("sources/") and not n.endswith("/"):
                    (src / Path(n).name).write_bytes(z.read(n))
        obj = work / f"{ident}.o"
        _cc(cc + ["-I", str(src), "-I", str(fmi_headers()), "-r", "-o", str(obj)]
            + [str(src / f) for f in _source_files(fmu)])
        _cc(["objcopy", "--localize-hidden", str(obj)])
        exported = subprocess.run(["nm", "-g", "--defined-only", "--format=posix", str(obj)],
                                  capture_output=True, text=True, check=True).stdout.split("\n")
        _cc(["objcopy"] + [f"--redefine-sym={n}={ident}_{n}"
                           for n in (ln.split()[0] for ln in exported if ln.strip())] + [str(obj)])
        objects.append(str(obj))
        for f in HOST_FUNCTIONS:
            decls.append(f"extern fmi2{f}TYPE {ident}_fmi2{f};")
            rows.append(f'    {{"{ident}", "fmi2{f}", (void *)&{ident}_fmi2{f}}},')
    (work / "static_fmus.h").write_text("\n".join([
        "/* Written by benchmarks/platforms.py: the FMUs linked into the static host. */",
        "#include <string.h>", *decls,
        "static const struct { const char *ident, *name; void *fn; } STATIC_FNS[] = {",
        *rows, "};",
        "static void *static_lookup(const char *ident, const char *name) {",
        "    size_t i;",
        "    for (i = 0; i < sizeof STATIC_FNS / sizeof STATIC_FNS[0]; i++)",
        "        if (!strcmp(STATIC_FNS[i].ident, ident) && !strcmp(STATIC_FNS[i].name, name))",
        "            return STATIC_FNS[i].fn;",
        "    return NULL;",
        "}", ""]))
    exe = work / "platform_host-x86"
    _cc(cc + ["-static", "-DSTATIC_FMUS", "-I", str(work), "-I", str(HOST_INCLUDE),
              "-I", str(fmi_headers()),
              "-o", str(exe), str(HOST), *objects, "-lm"])
    return exe


# --------------------------------------------------------------------------- one run
class Stepping:
    """A scenario's system as the host steps it: the spec (from cosim's Master over the
    system, via cosim.prepare), the record's columns in the master's buffer, the times."""

    def __init__(self, scenario, fmu_dir: Path, work: Path):
        import cosim
        from cosim.engine.baseline import write_spec
        from cosim.engine.master import Master
        self.scenario = cosim.load(scenario) if isinstance(scenario, str) else scenario
        self.system = cosim.prepare(self.scenario, fmus=fmu_dir)
        master = Master(self.system)
        self.work = Path(work)
        self.work.mkdir(parents=True, exist_ok=True)
        self.spec = write_spec(master, self.work / f"{self.scenario.name}.spec").read_text()
        self.ny = len(master.y)
        self.names = [p.key for p in self.system.record]
        self.columns = np.array([master.index[k] for k in self.names], dtype=np.intp)
        sim = self.scenario.simulation
        self.time = sim.start + np.arange(master.n_steps + 1) * sim.step
        self.fmus = {u.fmu.model_identifier: Path(u.fmu.path) for u in master.units}

    def spec_for(self, platform: str) -> str:
        """The spec with each library path on `platform`'s binary."""
        if platform in ("linux64", X86_32):
            return self.spec
        plat = toolchain.PLATFORMS[platform]
        folder = plat.fmi2_folder or plat.fmi3_folders[0]

        def lib(m):
            path = f"{m.group(1)}/binaries/{folder}/{m.group(2)}{plat.suffix}"
            return _windows_path(Path(path)) if platform == "win64" else path
        return re.sub(r"(\S+)/binaries/linux64/(\w+)\.so", lib, self.spec)

    def run(self, platform: str, exe: Path, timeout: float = 900.0) -> dict:
        """Step the system with the host `exe` on `platform`: {"record": rows x names,
        "error": None or the host's message, "seconds": wall time}."""
        tag = platform
        spec = self.work / f"{self.scenario.name}.{tag}.spec"
        rec = self.work / f"{self.scenario.name}.{tag}.bin"
        spec.write_text(self.spec_for(platform))
        if rec.exists():
            rec.unlink()
        prefix, env = runner(platform if platform in TARGETS else "linux64")
        args = ([_windows_path(spec), _windows_path(rec)] if platform == "win64"
                else [str(spec), str(rec)])
        t0 = time.perf_counter()
        r = subprocess.run([*prefix, str(exe), *args], capture_output=True, text=True,
                           timeout=timeout, env=env)
        seconds = time.perf_counter() - t0
        rows = np.fromfile(rec, dtype="<f8") if rec.exists() else np.zeros(0)
        rows = rows[:rows.size - rows.size % self.ny].reshape(-1, self.ny)
        error = None
        if r.returncode != 0 or not r.stdout.startswith("ok "):
            lines = [ln for ln in (r.stderr or r.stdout).strip().splitlines() if ln.strip()]
            error = f"exit {r.returncode}: " + "; ".join(lines[-3:])
        return {"record": rows[:, self.columns], "error": error, "seconds": seconds}

    def score(self, record: np.ndarray, error: Optional[str] = None):
        """cosim's verdict on a host's record (the scenario's [expect] bounds)."""
        import cosim
        n = len(record)
        return cosim.score(self.scenario, self.time[:n],
                           {k: record[:, i] for i, k in enumerate(self.names)}, error=error)


def differences(a: np.ndarray, ref: np.ndarray, time_s: np.ndarray,
                names: Optional[List[str]] = None) -> dict:
    """How `a` differs from `ref` (same shape): cells, their largest absolute and relative
    difference (and, with `names`, the column of the largest absolute one), and the first
    time one differs."""
    if a.shape != ref.shape:
        return {"cells": int(ref.size), "differ": None,
                "note": f"{a.shape[0]} rows against {ref.shape[0]}"}
    diff = a != ref
    absd = np.abs(a - ref)
    scale = np.abs(ref)
    rel = np.where(scale > 0, absd / np.where(scale > 0, scale, 1.0), absd)
    rows = np.nonzero(diff.any(axis=1))[0]
    where = {}
    if names is not None and a.size:
        where["max_abs_in"] = names[int(np.argmax(absd.max(axis=0)))]
    return {**where, "cells": int(a.size), "differ": int(diff.sum()),
            "max_abs": float(absd.max()) if a.size else 0.0,
            "max_rel": float(rel.max()) if a.size else 0.0,
            "first_t": float(time_s[rows[0]]) if len(rows) else None}


# --------------------------------------------------------------------------- the study
def measure(scenarios: List[str], fmu_dir: Path, work: Path) -> dict:
    """Every scenario on every platform that runs here (x86 32-bit: rigid-30s only)."""
    import cosim
    zig = subprocess.run([sys.executable, "-m", "ziglang", "version"], capture_output=True,
                         text=True).stdout.strip()
    doc: dict = {"runs": [], "skipped": {}, "zig": zig}
    hosts: Dict[str, Path] = {}
    for p in [*TARGETS, X86_32]:
        why = missing(p)
        if why:
            doc["skipped"][p] = why
        elif p in TARGETS:
            hosts[p] = build_host(p, work)
    for name in scenarios:
        st = Stepping(name, fmu_dir, work / name)
        ref = st.run("linux64", hosts["linux64"])
        own = cosim.run(st.scenario, system=st.system)
        same = (np.array_equal(ref["record"], own.result.data) and ref["error"] is None)
        runs = [("linux64", ref)]
        for p in ("win64", "aarch64-linux"):
            if p in hosts:
                runs.append((p, st.run(p, hosts[p])))
        if X86_32 not in doc["skipped"] and name == "rigid-30s":
            exe = build_static_host32(st.fmus, work / name / "x86")
            runs.append((X86_32, st.run(X86_32, exe)))
        for p, r in runs:
            sc = st.score(r["record"], r["error"]) if len(r["record"]) else None
            m = sc.metrics if sc is not None else {}
            row = {"scenario": name, "platform": p, "error": r["error"],
                   "seconds": round(r["seconds"], 3), "passed": bool(sc and sc.passed),
                   "failed": sc.failed if sc is not None else [f"no record: {r['error']}"],
                   "max_force_error": m.get("max_force_error"),
                   "max_position_error": m.get("max_position_error"),
                   **differences(r["record"], ref["record"], st.time, st.names)}
            roles = st.scenario.metrics.variables()
            for role in ("position_actual", "force_actual"):   # the tip, the force felt
                k = roles.get(role)
                if k in st.names and r["record"].shape == ref["record"].shape:
                    i = st.names.index(k)
                    row[f"{role}_max_abs"] = float(np.abs(r["record"][:, i]
                                                          - ref["record"][:, i]).max())
            if p == "linux64":
                row["equals_cosim_run"] = bool(same)
            doc["runs"].append(row)
    return doc


def inspect_binaries(fmu_dir: Path) -> List[dict]:
    """What each platform's binaries are, as parsed (lief): format, architectures,
    exports, libraries, the newest glibc symbol version, the macOS deployment target.
    One row per platform, over every FMU in `fmu_dir`."""
    import lief
    lief.logging.disable()
    rows = []
    fmus = sorted(Path(fmu_dir).glob("*.fmu"))
    for name, plat in toolchain.PLATFORMS.items():
        folder = plat.fmi2_folder or plat.fmi3_folders[0]
        row = {"platform": name, "folder": folder, "fmus": 0, "format": None, "archs": [],
               "exports": set(), "libraries": set(), "glibc_max": None, "macos_min": {}}
        for fmu in fmus:
            member = f"binaries/{folder}/{fmu.stem}{plat.suffix}"
            with zipfile.ZipFile(fmu) as z:
                if member not in z.namelist():
                    continue
                data = z.read(member)
            row["fmus"] += 1
            with tempfile.NamedTemporaryFile(suffix=plat.suffix) as f:
                f.write(data)
                f.flush()
                if plat.suffix == ".dylib":
                    row["format"] = "Mach-O universal" if data[:4] == b"\xca\xfe\xba\xbe" \
                        else "Mach-O"
                    fat = lief.MachO.parse(f.name)   # kept: its slices live in it
                    for s in fat:
                        cpu = str(s.header.cpu_type).rsplit(".", 1)[-1].lower()
                        trie = s.dyld_exports_trie if s.has_dyld_exports_trie else s.dyld_info
                        row["exports"].add(len([e for e in trie.exports
                                                if e.symbol.name.startswith("_fmi2")]))
                        row["libraries"] |= {lib.name for lib in s.libraries
                                             if not str(lib.command).endswith("ID_DYLIB")}
                        v = (s.build_version.minos if s.has_build_version
                             else s.version_min.version)
                        row["macos_min"][cpu] = ".".join(map(str, v[:2]))
                        if cpu not in row["archs"]:
                            row["archs"].append(cpu)
                elif plat.suffix == ".dll":
                    b = lief.PE.parse(f.name)
                    row["format"] = "PE32+ DLL"
                    row["archs"] = [str(b.header.machine).rsplit(".", 1)[-1].lower()]
                    row["exports"].add(len(b.get_export().entries))
                    row["libraries"] |= {i.name for i in b.imports}
                else:
                    b = lief.ELF.parse(f.name)
                    row["format"] = "ELF64 shared object"
                    row["archs"] = [str(b.header.machine_type).rsplit(".", 1)[-1].lower()]
                    row["exports"].add(len({s.name for s in b.dynamic_symbols if s.exported}))
                    row["libraries"] |= set(b.libraries)
                    for req in b.symbols_version_requirement:
                        for aux in req.get_auxiliary_symbols():
                            if aux.name.startswith("GLIBC_"):
                                v = tuple(int(x) for x in aux.name[6:].split("."))
                                if row["glibc_max"] is None or v > tuple(row["glibc_max"]):
                                    row["glibc_max"] = list(v)
        row["exports"] = sorted(row["exports"])
        row["libraries"] = sorted(row["libraries"], key=str.lower)
        rows.append(row)
    return rows


def binaries_table(doc: dict) -> str:
    """The parsed binaries as a markdown table (docs/other-tools.md, "Platforms")."""
    out = ["| platform | binaries/ | format | architectures | fmi2 exports | needs | newest glibc "
           "symbol | macOS at least |", "|---|---|---|---|---|---|---|---|"]
    for r in doc["binaries"]:
        libs = r["libraries"]
        crt = [x for x in libs if x.lower().startswith("api-ms-win-crt-")]
        shown = [x for x in libs if x not in crt] + ([f"{len(crt)} api-ms-win-crt-* (UCRT)"]
                                                     if crt else [])
        glibc = "GLIBC_" + ".".join(map(str, r["glibc_max"])) if r["glibc_max"] else "–"
        macos = ", ".join(f"{k} {v}" for k, v in r["macos_min"].items()) or "–"
        out.append(f"| {r['platform']} | `{r['folder']}` | {r['format']} | "
                   f"{', '.join(r['archs'])} | {'/'.join(map(str, r['exports']))} | "
                   f"{', '.join(shown)} | {glibc} | {macos} |")
    return "\n".join(out) + "\n"


def _g(x, fmt="{:.3g}") -> str:
    return "–" if x is None else fmt.format(x)


def table(doc: dict) -> str:
    """The runs as a markdown table (docs/other-tools.md, "Platforms")."""
    names = {"linux64": "x86_64 Linux (native)", "win64": "win64 under Wine",
             "aarch64-linux": "aarch64 Linux under QEMU",
             X86_32: "32-bit x86 Linux (musl, static, SSE2)"}
    out = ["| scenario | platform | bounds | cells differing from x86_64 Linux | first at [s] "
           "| largest difference | tip x [m] | force [N] | wall [s] |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in doc["runs"]:
        verdict = "kept" if r["passed"] else "broken: " + "; ".join(r["failed"])[:80]
        if r.get("equals_cosim_run") is not None:
            verdict += ", = cosim's run" if r["equals_cosim_run"] else ", ≠ cosim's run"
        differ = "–" if r.get("differ") is None else f"{r['differ']:,} of {r['cells']:,}"
        largest = ("0" if not r.get("max_abs") else
                   f"{r['max_abs']:.3g} in `{r.get('max_abs_in', '?')}`")
        out.append(f"| {r['scenario']} | {names.get(r['platform'], r['platform'])} | "
                   f"{verdict} | {differ} | {_g(r.get('first_t'), '{:g}')} | {largest} | "
                   f"{_g(r.get('position_actual_max_abs'))} | "
                   f"{_g(r.get('force_actual_max_abs'))} | {r['seconds']:.1f} |")
    for p, why in doc.get("skipped", {}).items():
        out.append(f"\n{p}: not run ({why}).")
    return "\n".join(out) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default=None,
                    help="comma-separated shipped scenarios (default: all)")
    ap.add_argument("--out", default=str(REPO / "docs" / "bench" / "platforms.json"))
    args = ap.parse_args(argv)
    import cosim
    from cosim.builders.native import NATIVE_MODELS, build_native
    names = args.scenarios.split(",") if args.scenarios else sorted(cosim.shipped_scenarios())
    with tempfile.TemporaryDirectory(prefix="platforms-") as td:
        fmu_dir = Path(td) / "fmus"
        build_native(list(NATIVE_MODELS), fmu_dir, force=True)  # every platform
        doc = measure(names, fmu_dir, Path(td) / "work")
        doc["binaries"] = inspect_binaries(fmu_dir)
    print(binaries_table(doc))
    print(table(doc))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0 if all(r["passed"] for r in doc["runs"]) else 1


if __name__ == "__main__":
    sys.exit(main())
