"""Build the native FMUs: plain C FMI 2.0 (or 3.0) co-simulation FMUs that need no Python at
run time.

Each native FMU is the same model as its PythonFMU build, and its model description is
that build's (after cosim/builders/pyfmu.py's post-pass: units, model structure, default
experiment), rewritten only where an implementation in C must differ:
``needsExecutionTool="false"``, ``generationTool``, and ``<SourceFiles>`` (the C sources
are shipped in ``sources/``, so that another platform can compile them, e.g. with FMPy's
source-FMU support). Variables, value references, units, descriptions, model structure,
default experiment and GUID stay as they are.

The C code: a model file in each FMU's own folder (``fmus/environment/native/environment.c``,
which includes the contact laws ``fmus/environment/csrc/contact.c``;
``fmus/controller/native/controller.c``, which includes the controller's sample
``fmus/controller/csrc/hybrid_law.c``; ``fmus/plant/native/plant.c``, which includes the
plant's step ``fmus/plant/csrc/plant_step.c``), which also includes the shared FMI glue
``fmus/glue/fmu_core.c``
(what both standards share, behind ``fmu_model.h``) and its standard's layer, ``fmu2.c``
(every fmi2 function) or ``fmu3.c`` (every fmi3 function), named by ``FMU_LAYER``: one
translation unit per FMU, everything but the fmiN functions static (fmu_model.h says why);
``model_config.h``, generated here, gives them the layer, the
variable table by value reference and the start values. The start values come from the
slave class itself (instantiated in a fresh interpreter), not from the XML, which rounds
them to 15 digits: the native FMU starts from exactly the PythonFMU's defaults. The FMI
headers are FMPy's (``fmpy/c-code/``), a dependency the project already has.

FMI 3.0 (``--fmi 3``, ``fmi=3``): the same model files over ``fmu3.c``; the model
description is the FMI 2.0 one in FMI 3.0's schema (cosim/builders/fmi3.py), the sources
are described by ``sources/buildDescription.xml``. In both, every member of the archive is
mode 0644.

The binaries: one folder per platform in ``binaries/`` (``--platforms``, default all:
linux64, win64, darwin64, aarch64-linux), compiled by cosim/builders/toolchain.py, which
holds the compilers and flags and names every platform's folders (FMI 3.0: ``x86_64-linux``,
``x86_64-windows``, ``x86_64-darwin`` and ``aarch64-darwin``, ``aarch64-linux``). The model
description and ``sources/`` are the same for every platform.

Use: ``cosim build --native [--fmi 3] [--out DIR] [--force] [--platforms LIST] [NAME ...]``
(default ``fmus-native/``, ``fmus-native-fmi3/`` for FMI 3.0, beside the PythonFMU set:
``build/`` of the checkout, whatever the current folder), or
``build_native()`` from Python.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional
from xml.etree import ElementTree as ET

from cosim.builders import fmi3 as fmi3_md
from cosim.builders import pyfmu as pybuild
from cosim.builders import toolchain
from cosim.builders.pyfmu import BuildError
from fmus.common.parameters import c_header as params_c_header
from fmus.common.parameters import declaration

#: None, or a function given one line per FMU and platform as it is compiled (cosim build
#: --native sets it: a cold zig cache takes minutes, which must not pass in silence)
report: Optional[Callable[[str], None]] = None

#: the FMI glue every native FMU shares (no model in it)
GLUE_DIR = pybuild.FMUS_DIR / "glue"
# beside the PythonFMU set (build/fmus-native/ of the checkout, or the user's cache folder),
# never the current folder: every run from anywhere shares one native set too
DEFAULT_OUT = pybuild.DEFAULT_OUT.parent / "fmus-native"
DEFAULT_OUT_FMI3 = pybuild.DEFAULT_OUT.parent / "fmus-native-fmi3"
FMI_VERSIONS = (2, 3)

# the models' own math functions (sin, cos, atan2, acos, hypot, exp, pow, tanh), which
# every model source includes: the platform's libm cannot change the records
FPM_MATH = "vendor/musl/fpm_math.h"
# model identifier -> (its model file, sources it #includes, both relative to fmus/ and
# shipped flat in sources/; preprocessor definitions for model_config.h)
_ENV = ("environment/native/environment.c", ("environment/csrc/contact.c", FPM_MATH))
NATIVE_MODELS: Dict[str, tuple] = {
    # the contact laws are the C twin the PythonFMU build runs through ctypes
    "RigidEnvironment": _ENV + ({"ENV_LAW": 0},),
    "DeformableEnvironment": _ENV + ({"ENV_LAW": 1},),
    "NonuniformEnvironment": _ENV + ({"ENV_LAW": 2},),
    # the sample itself is the C twin the PythonFMU build runs through ctypes
    "HybridController": ("controller/native/controller.c",
                         ("controller/csrc/hybrid_law.c", FPM_MATH), {}),
    # the step is the C transcription the PythonFMU build runs through ctypes
    "FlexibleManipulator": ("plant/native/plant.c", ("plant/csrc/plant_step.c",
                                                     "plant/csrc/initial_pose.c", FPM_MATH), {}),
}
# what is still PythonFMU only, and why (cosim build --native says so)
NOT_NATIVE_YET: Dict[str, str] = {}
# the FMI layer of each standard (its .c first), then what both share
LAYER_SOURCES = {2: ("fmu2.c", "fmu2.h"), 3: ("fmu3.c",)}
CORE_SOURCES = ("fmu_core.c", "fmu_model.h", "fmu_log.h")
SHARED_SOURCES = LAYER_SOURCES[2] + CORE_SOURCES  # the FMI 2.0 build's
# strict IEEE arithmetic, as fmus/common/clib.py: the C must agree with Python to round-off
# (the flags' one home is cosim/builders/toolchain.py; the sources fix their own floating
# point and visibility too: fmu2.h)
CFLAGS = toolchain.CFLAGS + toolchain.SHARED_FLAGS


fmi_headers = pybuild.fmi_headers  # FMPy's copy of the FMI 2.0 headers
compiler = pybuild.compiler


# ---------------------------------------------------------------------------- description
_DEFAULTS_SCRIPT = r"""
import importlib.util, json, sys, tempfile
spec = importlib.util.spec_from_file_location("_native_defaults", sys.argv[1])
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
cls = getattr(mod, sys.argv[2])
with tempfile.TemporaryDirectory() as td:
    slave = cls(instance_name="native-build", resources=td)
    out = {}
    for vr, var in slave.vars.items():
        try:
            value = var.getter()
        except Exception:
            value = None
        out[str(vr)] = [var.name, value if isinstance(value, (int, float, bool, str)) else None]
print(json.dumps(out))
"""


def slave_values(ident: str) -> Dict[int, tuple]:
    """value reference -> (name, start value) of the PythonFMU slave `ident`, read from a
    fresh instance in a fresh interpreter (full precision)."""
    script = pybuild.available().get(ident)
    if script is None:
        raise BuildError(f"no slave script for {ident}")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(pybuild.REPO) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-c", _DEFAULTS_SCRIPT, str(script), ident],
                       capture_output=True, text=True, timeout=120, env=env,
                       cwd=tempfile.gettempdir())
    if r.returncode != 0:
        lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
        raise BuildError(f"{ident}: reading the slave's start values failed: "
                         f"{lines[-1] if lines else r.returncode}")
    return {int(k): (v[0], v[1]) for k, v in json.loads(r.stdout.strip().splitlines()[-1]).items()}


def native_model_description(xml: bytes, sources: Iterable[str]) -> bytes:
    """The PythonFMU model description with what the native build changes."""
    root = ET.fromstring(xml)
    root.set("generationTool", "flexpm-cosim native build (cosim/builders/native.py)")
    cs = root.find("CoSimulation")
    if cs is None:
        raise BuildError("the model description has no CoSimulation element")
    cs.set("needsExecutionTool", "false")
    for old in cs.findall("SourceFiles"):
        cs.remove(old)
    sf = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        ET.SubElement(sf, "File", name=name)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _c_string(s: str) -> str:
    return json.dumps(s)  # a JSON string of ASCII text is a valid C string literal


def _c_text(s: str) -> str:
    """A C string literal of any text (UTF-8 bytes, octal escapes where needed)."""
    out = []
    for b in s.encode("utf-8"):
        c = chr(b)
        if c in '"\\':
            out.append("\\" + c)
        elif 32 <= b < 127 and c != "?":
            out.append(c)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def _c_double(x: float) -> str:
    r = repr(float(x))
    if r in ("nan", "inf", "-inf"):
        raise BuildError(f"start value {r} cannot be a C constant")
    return r


def model_config(xml: bytes, values: Dict[int, tuple], defines: Dict[str, int]) -> str:
    """model_config.h: identifier, GUID, the variable table by value reference."""
    root = ET.fromstring(xml)
    ident = root.find("CoSimulation").get("modelIdentifier")
    svs = list(root.find("ModelVariables"))
    vrs = [int(sv.get("valueReference")) for sv in svs]
    if sorted(vrs) != list(range(len(svs))):
        raise BuildError(f"{ident}: value references are not 0..{len(svs) - 1}; the native "
                         f"variable table is indexed by them")
    rows = [None] * len(svs)
    lines = [
        "/* Generated by cosim/builders/native.py from the PythonFMU model description and the",
        " * slave's start values: do not edit. */",
        "#ifndef FLEXPM_MODEL_CONFIG_H", "#define FLEXPM_MODEL_CONFIG_H",
        f"#define MODEL_IDENTIFIER {_c_string(ident)}",
        f"#define MODEL_GUID {_c_string(root.get('guid'))}",
        f"#define N_VARS {len(svs)}",
    ]
    lines += [f"#define {k} {v}" for k, v in defines.items()]
    types = {"Real": "T_REAL", "Integer": "T_INTEGER", "Boolean": "T_BOOLEAN",
             "String": "T_STRING"}
    causalities = {"parameter": "C_PARAMETER", "input": "C_INPUT", "output": "C_OUTPUT"}
    for sv, vr in zip(svs, vrs):
        name, tag, caus = sv.get("name"), sv[0].tag, sv.get("causality", "local")
        if tag not in types or caus not in causalities:
            raise BuildError(f"{ident}: variable {name!r} ({tag}, {caus}) has no native "
                             f"counterpart (Real/Integer/Boolean parameters, inputs, outputs)")
        if not name.isidentifier():
            raise BuildError(f"{ident}: variable name {name!r} is not a C identifier")
        vname, start = values.get(vr, (None, None))
        if vname != name:
            raise BuildError(f"{ident}: value reference {vr} is {name!r} in the model "
                             f"description but {vname!r} in the slave")
        if tag == "String":
            text, start = _c_text(str(start if start is not None else "")), 0.0
        else:
            text = "NULL"
            start = 0.0 if start is None else start
        lines.append(f"#define VR_{name} {vr}")
        rows[vr] = (f"    {{{_c_string(name)}, {types[tag]}, {causalities[caus]}, "
                    f"{_c_double(float(start))}, {text}}},")
    lines.append("static const VarInfo VARS[N_VARS] = {")
    lines += rows
    lines += ["};", "#endif", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- compile
def default_out(fmi: int = 2) -> Path:
    """Where `cosim build --native` and `--native` runs write the FMI `fmi` build by
    default: beside the PythonFMU set's folder (read now, so a test can move it)."""
    return Path(pybuild.DEFAULT_OUT).parent / ("fmus-native-fmi3" if fmi == 3 else "fmus-native")


def _check_fmi(fmi) -> int:
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r} is not built here; use one of "
                         f"{', '.join(map(str, FMI_VERSIONS))}")
    return fmi


def stage_sources(ident: str, xml: bytes, values: Dict[int, tuple], dest: Path,
                  fmi: int = 2) -> List[str]:
    """Write the FMU's sources/ into `dest` (FMI `fmi`'s layer); return the C files to
    compile: the model file alone, one translation unit that includes fmu_core.c, the
    layer (model_config.h's FMU_LAYER) and its model's sources (fmu_model.h says why)."""
    model_c, included, defines = NATIVE_MODELS[ident]
    glue = LAYER_SOURCES[_check_fmi(fmi)] + CORE_SOURCES
    defines = dict(defines, FMU_LAYER=_c_string(LAYER_SOURCES[fmi][0]))
    dest.mkdir(parents=True, exist_ok=True)
    for f in glue:
        shutil.copyfile(GLUE_DIR / f, dest / f)
    for f in (model_c,) + included:
        shutil.copyfile(pybuild.FMUS_DIR / f, dest / Path(f).name)
    (dest / "model_config.h").write_text(model_config(xml, values, defines))
    # the declared parameters' checks (fmus/common/parameters.py), run by fmu_core.c
    params, cross = declaration(ident)
    (dest / "params_check.h").write_text(params_c_header(ident, params, cross))
    return [Path(model_c).name]


def binary_names(ident: str, platforms: Iterable[str], fmi: int = 2) -> List[str]:
    """The binaries/ entries of the FMI `fmi` native FMU `ident` built for `platforms`."""
    out = []
    for name in platforms:
        plat = toolchain.PLATFORMS[name]
        folders = (plat.fmi3_folders if fmi == 3
                   else (plat.fmi2_folder or plat.fmi3_folders[0],))
        out += [f"binaries/{folder}/{ident}{plat.suffix}" for folder in folders]
    return out


def _member(name: str) -> zipfile.ZipInfo:
    """A zip member of mode 0644, whatever the umask of the build."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o100644 << 16
    return info


def build_native_fmu(ident: str, pythonfmu: Path, out_dir: Path,
                     extra_flags: Iterable[str] = (), fmi: int = 2,
                     platforms: Iterable[str] = toolchain.DEFAULT_PLATFORMS) -> Path:
    """The native FMU `ident` from the PythonFMU build `pythonfmu` (its model description),
    as an FMI `fmi` (2 or 3) co-simulation FMU with a binary for each of `platforms`
    (cosim.builders.toolchain.PLATFORMS), in the standard's folders (FMI 3.0: darwin64 as
    x86_64-darwin and aarch64-darwin; FMI 2.0: one universal darwin64). FMI 3.0:
    cosim/builders/fmi3.py's descriptions."""
    _check_fmi(fmi)
    if ident not in NATIVE_MODELS:
        why = NOT_NATIVE_YET.get(ident, "unknown FMU")
        raise BuildError(f"{ident}: no native build ({why})")
    platforms = toolchain.check_platforms(platforms)
    with zipfile.ZipFile(pythonfmu) as z:
        py_xml = z.read("modelDescription.xml")
    values = slave_values(ident)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="nativefmu_") as td:
        td = Path(td)
        src = td / "sources"
        c_files = stage_sources(ident, py_xml, values, src, fmi=fmi)

        def one(name: str) -> Dict[str, Path]:
            say = report
            if say is not None:
                say(f"compiling {ident} (FMI {fmi}.0) for {name} ...")
            t0 = time.monotonic()
            got = toolchain.compile_binaries(
                name, [src / f for f in c_files], [src, fmi_headers()], {}, td / "work",
                ident, fmi=fmi, extra_flags=extra_flags)
            if say is not None:
                say(f"compiled {ident} (FMI {fmi}.0) for {name} in "
                    f"{time.monotonic() - t0:.1f} s")
            return got

        # the compilers are separate processes: one thread per platform, up to the cores
        workers = max(1, min(len(platforms), os.cpu_count() or 1))
        with ThreadPoolExecutor(max_workers=workers) as ex:
            libs: Dict[str, Path] = {}  # binaries/ folder -> library
            for got in ex.map(one, platforms):
                libs.update(got)
        # the FMI 2.0 description of the native build (FMI 3.0: then in its schema)
        xml = native_model_description(py_xml, c_files)
        if fmi == 3:
            (src / "buildDescription.xml").write_bytes(
                fmi3_md.build_description(ident, c_files))
            xml = fmi3_md.model_description(xml)
        return _write_fmu(out_dir / f"{ident}.fmu", xml, libs, src)


def _write_fmu(dest: Path, xml: bytes, libs: Dict[str, Path], sources: Path) -> Path:
    """Write the FMU `dest` at once (a temporary file, then renamed): the model description,
    binaries/FOLDER/<library> for each of `libs`, sources/ from the folder `sources`; every
    member mode 0644, the file itself 0666 less the umask, as any file the user writes."""
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}-", suffix=".fmu.tmp", dir=str(dest.parent))
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(_member("modelDescription.xml"), xml)
            for folder, lib in sorted(libs.items()):
                z.writestr(_member(f"binaries/{folder}/{lib.name}"), lib.read_bytes())
            for f in sorted(sources.iterdir()):
                z.writestr(_member(f"sources/{f.name}"), f.read_bytes())
        os.chmod(tmp, pybuild.user_file_mode())  # mkstemp's 0600: as any file written
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return dest.resolve()


def _has_binaries(fmu: Path, ident: str, platforms: Iterable[str], fmi: int = 2) -> bool:
    try:
        with zipfile.ZipFile(fmu) as z:
            have = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return all(n in have for n in binary_names(ident, platforms, fmi))


def _newest_source() -> float:
    files = [Path(__file__), Path(pybuild.__file__), Path(fmi3_md.__file__),
             Path(toolchain.__file__)]
    files += list(GLUE_DIR.glob("*"))
    files += [pybuild.FMUS_DIR / "common" / "parameters.py"]
    files += [pybuild.FMUS_DIR / k / "parameters.py" for k in ("plant", "controller", "environment")]
    files += [pybuild.FMUS_DIR / f for m in NATIVE_MODELS.values() for f in (m[0],) + m[1]]
    return max(f.stat().st_mtime for f in files if f.is_file())


def build_native(names: Optional[Iterable[str]] = None, out_dir: Path | str | None = None,
                 force: bool = False, pythonfmu_dir: Path | str | None = None,
                 fmi: int = 2, platforms: Iterable[str] | str | None = None) -> Dict[str, Path]:
    """Build the named native FMUs (default: every one with a native implementation) as
    FMI `fmi` (2 or 3) FMUs into `out_dir` (default: default_out(fmi)), with binaries for
    `platforms` (names or "linux64,win64"; default all of cosim.builders.toolchain.PLATFORMS);
    their model descriptions from the PythonFMU builds in `pythonfmu_dir` (default: built
    or reused in cosim/builders/pyfmu.py's default folder). An FMU is reused when it is
    newer than its sources and has those platforms' binaries. Return identifier -> path."""
    _check_fmi(fmi)
    platforms = toolchain.check_platforms(platforms)
    if out_dir is None:
        out_dir = default_out(fmi)
    names = list(names) if names else list(NATIVE_MODELS)
    unknown = [n for n in names if n not in pybuild.SLAVES]
    if unknown:
        raise BuildError(f"unknown FMU {', '.join(unknown)}; known: {', '.join(pybuild.SLAVES)}")
    missing = [n for n in names if n not in NATIVE_MODELS]
    if missing:
        raise BuildError("no native build yet for " + "; ".join(
            f"{n} ({NOT_NATIVE_YET.get(n, '')})" for n in missing))
    if pythonfmu_dir is None:
        py = pybuild.ensure_built(names)
    else:
        py = {n: Path(pythonfmu_dir) / f"{n}.fmu" for n in names}
    out_dir = Path(out_dir)
    result = {}
    for n in names:
        dest = out_dir / f"{n}.fmu"
        newest = max(_newest_source(), py[n].stat().st_mtime)
        if (not force and dest.is_file() and dest.stat().st_mtime >= newest
                and _has_binaries(dest, n, platforms, fmi)):
            result[n] = dest.resolve()
        else:
            result[n] = build_native_fmu(n, py[n], out_dir, fmi=fmi, platforms=platforms)
    return result


def use_native(sc, out_dir: Path | str | None = None):
    """`sc` with every project FMU that has a native build replaced by it (built or reused
    in `out_dir`), parameters kept: the native FMU is the same model. Returns (scenario,
    instances still on their PythonFMU build)."""
    import dataclasses
    names = sorted({i.fmu for i in sc.instances if not i.is_path and i.fmu in NATIVE_MODELS})
    # run here: this machine's binary is the one needed (a fuller build is reused)
    built = (build_native(names, out_dir or default_out(2), platforms=(toolchain.host_platform(),))
             if names else {})
    insts, python = [], []
    for i in sc.instances:
        if not i.is_path and i.fmu in built:
            insts.append(dataclasses.replace(i, fmu=str(built[i.fmu])))
        else:
            insts.append(i)
            if not i.is_path:
                python.append(f"{i.name} ({i.fmu})")
    return dataclasses.replace(sc, instances=tuple(insts)), python


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="cosim build --native",
                                 description="build the native (C, no Python) FMUs")
    ap.add_argument("names", nargs="*", help=f"FMUs (default all with a native build: "
                    f"{', '.join(NATIVE_MODELS)})")
    ap.add_argument("--out", default=None, help=f"output folder (default {DEFAULT_OUT}, "
                    f"{DEFAULT_OUT_FMI3} with --fmi 3)")
    ap.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2,
                    help="the FMI version of the FMUs (default %(default)s)")
    ap.add_argument("--force", action="store_true", help="rebuild even if up to date")
    ap.add_argument("--platforms", default="all", help=f"comma-separated binaries/ platforms "
                    f"(default all: {','.join(toolchain.DEFAULT_PLATFORMS)})")
    args = ap.parse_args(argv)
    global report
    said = report
    report = report or (lambda line: print(line, file=sys.stderr, flush=True))
    try:
        built = build_native(args.names or None, args.out, force=args.force, fmi=args.fmi,
                             platforms=args.platforms)
    except BuildError as e:
        print(f"cosim build --native: {e}", file=sys.stderr)
        return 2
    finally:
        report = said
    for n, p in built.items():
        print(f"{n:24s} {p}")
    if not args.names:
        for n, why in NOT_NATIVE_YET.items():
            print(f"{n:24s} (no native build yet: {why})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
