"""Build the project's FMUs: pythonfmu, a vendored copy of `fmus`, a completed model description.

pythonfmu imports an FMU's slave script and every bundled module by bare name into the
importing interpreter, so two FMUs that both bundled a package called `fmus` would share
whichever copy was imported first. Each FMU therefore bundles the whole `fmus` package
under its own name (`fmus_<model identifier in lower case>`), and the slave script's
`fmus.` imports are rewritten to it. Modules inside `fmus` use relative imports only, so
the renamed copy works unchanged (checked here).

pythonfmu writes a bare model description (no units, no dependencies in the model
structure); the post-pass here adds UnitDefinitions and unit attributes, the model
structure (Outputs with their direct dependencies on inputs, InitialUnknowns) and checks
descriptions and the default experiment, so that `fmpy.validation.validate_fmu` is clean.

pythonfmu's own binary cannot return fmi2Error (a failed do_step is fmi2Discard, an
exception fmi2Fatal) and checks neither the GUID nor the order of calls. The linux64 binary
of each FMU is therefore a small C front (fmus/glue/pyshim.c, compiled here with $CC or
cc) with the native builds' rules, and pythonfmu's binary sits beside it as
``<model>_pythonfmu.so``. The win64 binary stays pythonfmu's own.

Each FMU is built in a fresh interpreter (this file run as a script, `--worker`): a build
imports the slave module, and a module imported once stays imported.

Use: `build_fmus()` / `ensure_built()` from Python, `python -m cosim.builders.pyfmu [--force]
[--out DIR] [NAME ...]` from a shell (the `cosim build` command delegates to `main`).
"""
from __future__ import annotations

import argparse
import ast
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Dict, Iterable, List, Optional
from xml.etree import ElementTree as ET

from cosim.errors import BuildError  # noqa: F401 - re-exported
from cosim.formats.units import _BASE, unit_base  # noqa: F401 - re-exported

REPO = Path(__file__).resolve().parents[2]
FMUS_DIR = REPO / "fmus"


def _default_out() -> Path:
    """Where FMUs are built unless told otherwise: build/fmus/ of the project checkout
    (an editable install), whatever the current folder, so that every run from anywhere
    shares one set; for an installed package, the user's cache folder."""
    if (REPO / "pyproject.toml").is_file() and os.access(REPO, os.W_OK):
        return REPO / "build" / "fmus"
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "flexpm-cosim" / "fmus"


DEFAULT_OUT = _default_out()

# model identifier -> slave script, relative to the fmus package
SLAVES: Dict[str, str] = {
    "FlexibleManipulator": "plant/fpm_plant_slave.py",
    "HybridController": "controller/fpm_controller_slave.py",
    "RigidEnvironment": "environment/fpm_rigid_env_slave.py",
    "DeformableEnvironment": "environment/fpm_deformable_env_slave.py",
    "NonuniformEnvironment": "environment/fpm_nonuniform_env_slave.py",
}

# pythonfmu model options (FMI2 CoSimulation capability flags)
FMU_OPTIONS = dict(
    needsExecutionTool=True,            # the FMU runs in a Python interpreter it loads
    canHandleVariableCommunicationStepSize=True,
    canBeInstantiatedOnlyOncePerProcess=False,
    canGetAndSetFMUstate=True,          # SlaveBase saves registered + internal state
    canSerializeFMUstate=True,          # SlaveBase pickles the state
    canInterpolateInputs=False,
)


# ---------------------------------------------------------------------------- units
def _unit_element(unit: str) -> ET.Element:
    factor, exps = unit_base(unit)
    u = ET.Element("Unit", name=unit)
    attrib = {b: str(exps[b]) for b in _BASE if b in exps}
    if factor != 1.0:
        attrib["factor"] = repr(factor)
    ET.SubElement(u, "BaseUnit", attrib)
    return u


# ---------------------------------------------------------------------------- staging
_IMPORT_RE = re.compile(r"^(\s*)(from|import)\s+fmus(?=[.\s])", re.M)


def model_identifier(script: Path) -> str:
    """The class in `script` that subclasses SlaveBase (read with ast, not imported)."""
    tree = ast.parse(Path(script).read_text(), filename=str(script))
    names = []
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            for b in node.bases:
                base = b.attr if isinstance(b, ast.Attribute) else getattr(b, "id", None)
                if base == "SlaveBase":
                    names.append(node.name)
    if len(names) != 1:
        raise BuildError(f"{script}: expected exactly one class deriving from SlaveBase, "
                         f"found {names or 'none'}")
    return names[0]


def _check_relative_imports(package_dir: Path, package_name: str) -> None:
    bad = []
    for f in sorted(package_dir.rglob("*.py")):
        if "__pycache__" in f.parts or f.name.endswith("_slave.py"):
            continue  # slave scripts import absolutely (rewritten), modules relatively
        for n, line in enumerate(f.read_text().splitlines(), 1):
            if re.match(rf"\s*(from|import)\s+({package_name}|cosim)(\.|\s|$)", line):
                bad.append(f"{f}:{n}: {line.strip()}")
    if bad:
        raise BuildError("modules inside the fmus package must import each other relatively "
                         "(from ..common import x) and never import cosim; the vendored copy "
                         "would break otherwise:\n  " + "\n  ".join(bad))


def stage(script: Path, package_dir: Path, dest: Path) -> tuple[str, str, Path]:
    """Copy `package_dir` as `fmus_<id>` and the rewritten script into `dest`.
    Return (model identifier, vendored package name, staged script)."""
    ident = model_identifier(script)
    pkg = f"fmus_{ident.lower()}"
    _check_relative_imports(package_dir, "fmus")
    # the native builds' FMI glue and model files are no part of a PythonFMU
    shutil.copytree(package_dir, dest / pkg,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.fmu", "glue", "native"))
    precompile_clibs(dest / pkg)
    src = Path(script).read_text()
    staged = dest / Path(script).name
    staged.write_text(_IMPORT_RE.sub(lambda m: f"{m.group(1)}{m.group(2)} {pkg}", src))
    return ident, pkg, staged


def precompile_clibs(pkg_dir: Path) -> List[Path]:
    """Prebuilt libraries of the package's C hot paths (every csrc/*.c, see
    fmus/common/clib.py) beside their sources in the staged copy, so the FMU needs no
    compiler at run time. The staged copy's own clib.py does it (it imports nothing from
    the package). A missing compiler is not an error: the FMU then compiles on first use or
    runs its numpy paths."""
    clib_py = Path(pkg_dir) / "common" / "clib.py"
    if not clib_py.is_file():
        return []
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"_clib_{Path(pkg_dir).name}", clib_py)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    built, _problems = mod.precompile(Path(pkg_dir))
    return built


# ---------------------------------------------------------------------------- post-pass
def complete_model_description(xml: bytes, cls) -> bytes:
    """Add units, descriptions check, model structure with dependencies and initial
    unknowns to pythonfmu's model description. `cls` is the SlaveBase subclass, already
    instantiated once so that its VARIABLES map is filled."""
    root = ET.fromstring(xml)
    ident = cls.__name__
    infos = cls.VARIABLES
    problems = []

    if root.find("DefaultExperiment") is None:
        problems.append("no default experiment: set DEFAULT_EXPERIMENT = dict(start=..., "
                        "stop=..., step=...) on the class")
    if not root.get("description"):
        problems.append("no model description: set DESCRIPTION on the class")

    variables = root.find("ModelVariables")
    svs = list(variables)
    units = []
    index = {}  # name -> 1-based index
    for i, sv in enumerate(svs, 1):
        name = sv.get("name")
        index[name] = i
        info = infos.get(name)
        if info is None:
            problems.append(f"variable {name!r} was not registered with SlaveBase.add")
            continue
        if not sv.get("description"):
            problems.append(f"variable {name!r} has no description")
        type_el = sv[0]
        if type_el.tag == "Real":
            if not info.unit:
                problems.append(f"Real variable {name!r} has no unit (use unit=\"1\" for "
                                f"dimensionless)")
            else:
                type_el.set("unit", info.unit)
                if info.unit not in units:
                    units.append(info.unit)
        elif info.unit:
            problems.append(f"{type_el.tag} variable {name!r} cannot carry unit {info.unit!r}")

    try:
        unit_elements = [_unit_element(u) for u in sorted(units)]
    except BuildError as e:
        problems.append(str(e))
        unit_elements = []
    if problems:
        raise BuildError(f"{ident}: " + "; ".join(problems))

    # element order of fmi2ModelDescription: CoSimulation, UnitDefinitions, TypeDefinitions,
    # LogCategories, DefaultExperiment, VendorAnnotations, ModelVariables, ModelStructure
    old = root.find("UnitDefinitions")
    if old is not None:
        root.remove(old)
    if unit_elements:
        ud = ET.Element("UnitDefinitions")
        ud.extend(unit_elements)
        children = list(root)
        pos = children.index(root.find("CoSimulation")) + 1
        root.insert(pos, ud)

    # model structure
    causality = {sv.get("name"): sv.get("causality", "local") for sv in svs}
    initial = {sv.get("name"): sv.get("initial") for sv in svs}
    inputs = [n for n in index if causality[n] == "input"]
    params = [n for n in index if causality[n] == "parameter"]
    outputs = [n for n in index if causality[n] == "output"]
    feed = cls.direct_feedthrough()
    declared = cls.OUTPUT_DEPENDENCIES or {}
    for n, deps in declared.items():
        bad = [d for d in deps if causality.get(d) != "input"] + ([n] if n not in outputs else [])
        if bad:
            raise BuildError(f"{ident}: OUTPUT_DEPENDENCIES names {bad}, which are not "
                             f"outputs/inputs of the model")

    def deps_of(out):
        if out in declared:
            return declared[out]
        return inputs if feed else []

    for old in root.findall("ModelStructure"):
        root.remove(old)
    ms = ET.SubElement(root, "ModelStructure")
    if outputs:
        o = ET.SubElement(ms, "Outputs")
        for n in outputs:
            ET.SubElement(o, "Unknown", index=str(index[n]),
                          dependencies=" ".join(str(index[d]) for d in deps_of(n)))
    initial_unknowns = [n for n in index
                        if (causality[n] == "output" and initial[n] in ("approx", "calculated", None))
                        or causality[n] == "calculatedParameter"]
    if initial_unknowns:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for n in initial_unknowns:
            # at initialisation an unknown may depend on every parameter (exact initial
            # values are the knowns there) and on the inputs: those it feeds through, or
            # for a model without feedthrough every input, since its setup reads the
            # inputs set in initialisation mode (the controller's first estimates)
            ins = (deps_of(n) if feed or n in declared else inputs) if causality[n] == "output" else []
            knowns = ins + params
            knowns = sorted(set(knowns), key=index.get)
            ET.SubElement(iu, "Unknown", index=str(index[n]),
                          dependencies=" ".join(str(index[d]) for d in knowns))

    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# ---------------------------------------------------------------------------- front
SHIM_SOURCE = FMUS_DIR / "glue" / "pyshim.c"
# pythonfmu's own binary, renamed beside the front that loads it (fmus/glue/pyshim.c)
INNER_SUFFIX = "_pythonfmu"
SHIM_CFLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-fvisibility=hidden",
               "-Wl,-Bsymbolic", "-Wall", "-Wextra", "-Wno-unused-parameter")


def compiler() -> List[str]:
    """The C compiler: $CC, else cc."""
    return shlex.split(os.environ.get("CC") or "cc")


def fmi_headers() -> Path:
    """FMPy's copy of the FMI 2.0 headers (fmi2Functions.h ...)."""
    import fmpy
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise BuildError(f"FMPy at {d.parent} has no c-code/fmi2Functions.h; the native "
                         f"build takes the FMI headers from there")
    return d


def _c_string(s: str) -> str:
    return json.dumps(s)  # a JSON string of ASCII text is a valid C string literal


_TYPE_CODES = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}
_CAUSALITY_CODES = {"parameter": "p", "calculatedParameter": "c", "input": "i",
                    "output": "o", "local": "l"}


def var_table(xml: bytes) -> str:
    """The variable table of a model description for fmus/glue/pyshim.c (VAR_TABLE): per
    value reference from 0, its type and causality letters, "--" where there is none."""
    codes: Dict[int, str] = {}
    for sv in ET.fromstring(xml).iter("ScalarVariable"):
        type_el = next((el for el in sv if el.tag in _TYPE_CODES), None)
        vr = int(sv.get("valueReference"))
        if type_el is None or not 0 <= vr < 1 << 20 or vr in codes:
            raise BuildError(f"modelDescription.xml: variable {sv.get('name')!r} (value "
                             f"reference {vr}) is not one the FMI front can check")
        codes[vr] = _TYPE_CODES[type_el.tag] + _CAUSALITY_CODES.get(
            sv.get("causality", "local"), "x")
    return "".join(codes.get(vr, "--") for vr in range(max(codes, default=-1) + 1))


def compile_shim(ident: str, guid: str, dest: Path, table: str) -> None:
    """cc fmus/glue/pyshim.c into `dest`: the linux64 binary of the PythonFMU build, in
    front of pythonfmu's (renamed `<ident>_pythonfmu.so` beside it), checking references
    against `table` (var_table). Why: see pyshim.c."""
    cmd = (compiler() + list(SHIM_CFLAGS)
           + [f"-DMODEL_IDENTIFIER={_c_string(ident)}", f"-DMODEL_GUID={_c_string(guid)}",
              f"-DINNER_LIBRARY={_c_string(ident + INNER_SUFFIX + '.so')}",
              f"-DVAR_TABLE={_c_string(table)}",
              "-I", str(SHIM_SOURCE.parent), "-I", str(fmi_headers()), "-o", str(dest),
              str(SHIM_SOURCE), "-ldl"])
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except OSError as e:
        raise BuildError(f"cannot run the C compiler {cmd[0]!r} for {ident}'s FMI front "
                         f"(fmus/glue/pyshim.c): {e}") from None
    if r.returncode != 0:
        msg = (r.stderr or r.stdout).strip().splitlines()
        raise BuildError(f"compiling {ident}'s FMI front failed: " + "\n".join(msg[:20]))


def user_file_mode() -> int:
    """The mode open() gives a new file, 0o666 & ~umask (0o644 under umask 022), for the
    FMUs written through tempfile.mkstemp (0o600) and renamed into place."""
    try:  # Linux: the umask without changing it (os.umask would, for every thread)
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _rewrite_zip(fmu: Path, dest: Path, cls) -> None:
    # a name of its own: two builds at once (two `cosim run` in a fresh folder) must not
    # write into, or rename away, each other's temporary file; the last rename wins whole
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    ident = getattr(cls, "__name__", None)
    linux = f"binaries/linux64/{ident}.so" if ident else None
    try:
        with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            md = (zin.read("modelDescription.xml")
                  if "modelDescription.xml" in zin.namelist() else None)
            guid = ET.fromstring(md).get("guid") if md is not None else None
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = complete_model_description(data, cls)
                if item.filename == linux:  # pythonfmu's binary, behind the front
                    zout.writestr(f"binaries/linux64/{ident}{INNER_SUFFIX}.so", data)
                    with tempfile.TemporaryDirectory(prefix="pyshim_") as td:
                        shim = Path(td) / f"{ident}.so"
                        compile_shim(ident, guid, shim, var_table(md))
                        data = shim.read_bytes()
                zout.writestr(item, data)
        os.chmod(tmp, user_file_mode())
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _worker(script: Path, out_dir: Path, package_dir: Path) -> Path:
    """Runs in a fresh interpreter: stage, build with pythonfmu, post-pass."""
    import importlib
    import logging

    from pythonfmu import FmuBuilder

    logging.getLogger("pythonfmu").setLevel(logging.WARNING)
    with tempfile.TemporaryDirectory(prefix="fmubuild_") as td:
        td = Path(td)
        stage_dir = td / "stage"
        stage_dir.mkdir()
        ident, pkg, staged = stage(script, package_dir, stage_dir)
        sys.path.insert(0, str(stage_dir))
        raw = FmuBuilder.build_FMU(staged, dest=td / f"{ident}.fmu",
                                   project_files=[stage_dir / pkg], **FMU_OPTIONS)
        module = importlib.import_module(staged.stem)
        cls = getattr(module, ident)
        cls(instance_name="build", resources=str(stage_dir))  # fills cls.VARIABLES
        out_dir.mkdir(parents=True, exist_ok=True)
        dest = out_dir / f"{ident}.fmu"
        _rewrite_zip(Path(raw), dest, cls)
    return dest


# ---------------------------------------------------------------------------- driver
def build_fmu(script: Path, out_dir: Path = DEFAULT_OUT, package_dir: Path = FMUS_DIR,
              timeout: float = 300.0) -> Path:
    """Build one FMU from `script` (a slave script importing `fmus.`) in a fresh
    interpreter; `package_dir` is the `fmus` package to vendor. Return the FMU path."""
    script, out_dir, package_dir = Path(script).resolve(), Path(out_dir).resolve(), Path(package_dir).resolve()
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)  # the worker must not see the checkout's `fmus`
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(script),
           str(out_dir), str(package_dir)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                           cwd=tempfile.gettempdir())
    except subprocess.TimeoutExpired:
        raise BuildError(f"building {script.name} took longer than {timeout:.0f} s") from None
    if r.returncode != 0:
        lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
        last = lines[-1] if lines else f"exit status {r.returncode}"
        raise BuildError(f"building {script.name} failed: {last}\n" + "\n".join(lines[-25:]))
    return Path(r.stdout.strip().splitlines()[-1])


def available(package_dir: Path = FMUS_DIR) -> Dict[str, Path]:
    """Model identifier -> slave script, for the slave scripts that exist."""
    return {n: package_dir / s for n, s in SLAVES.items() if (package_dir / s).is_file()}


def slave_description(script: Path) -> str:
    """The DESCRIPTION of a slave script, read without importing it ("" if it has none)."""
    try:
        tree = ast.parse(Path(script).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "DESCRIPTION"
                                                    for t in node.targets):
                return ast.literal_eval(node.value)
    except Exception:  # noqa: BLE001 - a listing must not fail on one bad file
        pass
    return ""


def _newest_source(package_dir: Path) -> float:
    newest = Path(__file__).stat().st_mtime  # a new post-pass invalidates every FMU
    for f in package_dir.rglob("*"):
        if f.is_file() and "__pycache__" not in f.parts and f.suffix != ".pyc":
            newest = max(newest, f.stat().st_mtime)
    return newest


def is_stale(fmu: Path, package_dir: Path = FMUS_DIR) -> bool:
    return not fmu.is_file() or fmu.stat().st_mtime < _newest_source(package_dir)


def build_fmus(names: Optional[Iterable[str]] = None, out_dir: Path | str = DEFAULT_OUT,
               force: bool = False, jobs: int = 2) -> Dict[str, Path]:
    """Build the named FMUs (default: every slave script that exists) into `out_dir`.
    Without `force`, an FMU newer than every source under fmus/ is kept as it is.
    Return model identifier -> FMU path. Raise BuildError (all failures, one message)."""
    scripts = available()
    if names is None:
        names = list(scripts)
    names = list(names)
    unknown = [n for n in names if n not in SLAVES]
    if unknown:
        raise BuildError(f"unknown FMU {', '.join(unknown)}; known: {', '.join(SLAVES)}")
    missing = [n for n in names if n not in scripts]
    if missing:
        raise BuildError("no slave script for " + ", ".join(
            f"{n} (fmus/{SLAVES[n]})" for n in missing))
    out_dir = Path(out_dir)
    newest = _newest_source(FMUS_DIR)
    result, todo = {}, []
    for n in names:
        fmu = (out_dir / f"{n}.fmu").resolve()
        if not force and fmu.is_file() and fmu.stat().st_mtime >= newest:
            result[n] = fmu
        else:
            todo.append(n)
    errors = []
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {n: pool.submit(build_fmu, scripts[n], out_dir) for n in todo}
        for n, fut in futures.items():
            try:
                result[n] = fut.result()
            except BuildError as e:
                errors.append(str(e))
    if errors:
        raise BuildError("\n".join(errors))
    return {n: result[n] for n in names}


def ensure_built(names: Optional[Iterable[str]] = None,
                 out_dir: Path | str = DEFAULT_OUT) -> Dict[str, Path]:
    """Build only the FMUs whose sources under fmus/ are newer than the FMU."""
    return build_fmus(names, out_dir, force=False)


def main(argv: Optional[List[str]] = None) -> int:
    if argv and argv[0] == "--worker":
        # run as a script, sys.path[0] is cosim/: its modules must not shadow a slave's
        here = str(Path(__file__).resolve().parent)
        sys.path[:] = [p for p in sys.path if p and str(Path(p).resolve()) != here]
        print(_worker(Path(argv[1]), Path(argv[2]), Path(argv[3])))
        return 0
    ap = argparse.ArgumentParser(prog="cosim build", description="build the FMUs")
    ap.add_argument("names", nargs="*", help=f"FMUs to build (default all): {', '.join(SLAVES)}")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default %(default)s)")
    ap.add_argument("--force", action="store_true", help="rebuild even if up to date")
    args = ap.parse_args(argv)
    before = {f.resolve(): f.stat().st_mtime for f in Path(args.out).glob("*.fmu")}
    try:
        built = build_fmus(args.names or None, args.out, force=args.force)
    except BuildError as e:
        print(f"cosim build: {e}", file=sys.stderr)
        return 2
    if not built:
        print("cosim build: no slave scripts found under fmus/", file=sys.stderr)
        return 2
    for n, p in built.items():
        fresh = before.get(p) is None or p.stat().st_mtime != before.get(p)
        print(f"{n:24s} {p}  ({'built' if fresh else 'up to date'})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
