"""A controller of the user's own: the folder `cosim new controller NAME` writes, and its build.

The folder (files from cosim/templates/controller/, ``@NAME@`` replaced by the name):

    NAME/
      NAME.py or NAME.c        the controller: a PythonFMU slave on the project's slave
                               base, or a C model file on the project's FMI glue
      controller.toml          what the build needs: the name, the language (C: the
                               parameters, the only variables beyond the port contract)
      build.py                 rebuilds NAME.fmu (build_controller)
      NAME.fmu                 built here
      scenarios/NAME-rigid-30s.toml   rigid-30s's experiment and bounds with this controller
      pytest.ini               the cosim pytest plugin runs scenarios/ as tests
      .github/workflows/ci.yml the same in GitHub Actions
      README.md                the two commands: rebuild, test

The Python build is the project FMUs' (cosim/builders/pyfmu.py: the `fmus` package bundled
under a name of the FMU's own, the model description completed, the FMI front pyshim.c);
the C build compiles the model file with fmus/glue/ for this machine through
cosim/builders/toolchain.py, as `cosim build --native` does for the project's FMUs, its
model description written here from the port contract and controller.toml.
"""
from __future__ import annotations

import re
import shutil
import tempfile
import tomllib
import uuid
from pathlib import Path
from typing import Dict, List, Optional

from cosim.builders import pyfmu as pybuild
from cosim.errors import BuildError

TEMPLATES = Path(__file__).resolve().parents[1] / "templates" / "controller"
LANGUAGES = ("python", "c")
MANIFEST = "controller.toml"
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,63}")


def check_name(name: str) -> str:
    """`name` if it can be the FMU's model identifier, a Python class and module and a C
    identifier; else BuildError saying why."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise BuildError(f"controller name {name!r}: use a letter then letters, digits or "
                         f"underscores (it names the FMU, its model identifier and source)")
    import importlib.util
    import sys
    taken = name in sys.builtin_module_names or name.lower() in ("fmus", "cosim", "test")
    if not taken:
        try:  # (a folder of that name, the template's own among them, is no module)
            spec = importlib.util.find_spec(name)
            taken = spec is not None and spec.origin not in (None, "namespace")
        except (ImportError, ValueError):
            taken = False
    if taken or name.startswith("fmus_") or name in pybuild.SLAVES:
        raise BuildError(f"controller name {name!r} is already a module or FMU here: an FMU "
                         f"imports its source by its name, so choose a name of its own")
    return name


def _tokens(name: str) -> Dict[str, str]:
    """What the templates' @TOKEN@s become: the name, and the shipped geometry and beam
    (the C controller's parameters)."""
    from fmus.common.geometry import BeamData, Geometry, Task
    g, beam = Geometry.default(), BeamData()
    return {"NAME": name, "L0": repr(g.L0), "L1": repr(g.L1), "L4": repr(g.L4),
            "L9": repr(g.L9), "psi": repr(g.psi), "L10": repr(g.L10), "EI": repr(beam.EI),
            "k_beam": repr(beam.tip_stiffness), "x_start": repr(float(Task.default().T0[0]))}


def _render(text: str, name: str) -> str:
    for key, value in _tokens(name).items():
        text = text.replace(f"@{key}@", value)
    return text


def new_controller(name: str, language: str = "python", out: Path | str = ".",
                   force: bool = False, build: bool = True) -> Path:
    """Write the folder `out`/`name`/ (module docstring) and build its FMU. An existing
    folder is refused unless `force` (then its template files are written again and the
    FMU rebuilt; other files in it are left alone). Returns the folder."""
    check_name(name)
    if language not in LANGUAGES:
        raise BuildError(f"--language {language!r}: choose one of {', '.join(LANGUAGES)}")
    folder = Path(out) / name
    if folder.exists() and not force:
        raise BuildError(f"{folder} exists already; pass --force to write the template "
                         f"over it (files of the template are replaced)")
    if folder.exists() and not folder.is_dir():
        raise BuildError(f"{folder} exists and is not a folder")
    files: Dict[str, str] = {}
    for src in sorted((TEMPLATES / "common").rglob("*")):
        if src.is_file():
            files[str(src.relative_to(TEMPLATES / "common"))] = src.read_text()
    for src in sorted((TEMPLATES / language).iterdir()):
        if src.is_file():
            files[src.name] = src.read_text()
    renamed = {}
    for rel, text in files.items():
        rel = "/".join("." + part[4:] if part.startswith("dot-") else part
                       for part in rel.replace("NAME", name).split("/"))
        if rel == "scenario.toml":
            rel = f"scenarios/{name}-rigid-30s.toml"
        renamed[rel] = _render(text, name)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for rel, text in renamed.items():
            dest = folder / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(text)
    except OSError as exc:
        raise BuildError(f"cannot write {folder}: {exc.strerror or exc}") from None
    if build:
        build_controller(folder)
    return folder


def read_manifest(folder: Path | str) -> dict:
    """controller.toml of `folder`, checked: name, language, source."""
    folder = Path(folder)
    path = folder / MANIFEST
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise BuildError(f"{path}: no such file; is {folder} a folder written by "
                         f"`cosim new controller`?") from None
    except tomllib.TOMLDecodeError as exc:
        raise BuildError(f"{path}: {exc}") from None
    name = data.get("name")
    try:
        check_name_syntax(name)
    except BuildError as exc:
        raise BuildError(f"{path}: name: {exc}") from None
    language = data.get("language")
    if language not in LANGUAGES:
        raise BuildError(f"{path}: language = {language!r} must be one of "
                         f"{', '.join(LANGUAGES)}")
    source = folder / (f"{name}.py" if language == "python" else f"{name}.c")
    if not source.is_file():
        raise BuildError(f"{path}: its source {source.name} is not in {folder}")
    return dict(data, folder=folder, source=source)


def check_name_syntax(name) -> None:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise BuildError(f"{name!r} is not a letter followed by letters, digits or underscores")


def build_controller(folder: Path | str) -> Path:
    """Build `folder`/NAME.fmu from its source (controller.toml says which). Returns the FMU."""
    m = read_manifest(folder)
    folder = Path(folder).resolve()
    if m["language"] == "python":
        return pybuild.build_fmu(m["source"], out_dir=folder)
    return _build_c(m, folder)


# ---------------------------------------------------------------------------- C
def _c_variables(m: dict) -> List[dict]:
    """The C controller's variables in value-reference order: the controller's ports of
    the contract (inputs starting at the work point), then controller.toml's parameters."""
    import math

    from fmus.common import kinematics as kin
    from fmus.common.geometry import Geometry, Task
    from fmus.common.ports import ports_for
    geom, task = Geometry.default(), Task.default()
    theta0 = kin.inverse_kinematics(geom, *task.T0, task.zeta0)
    out = []
    for p in ports_for("controller"):
        start = float(theta0[int(p.name[-1]) - 1]) if p.name.startswith("theta") else 0.0
        out.append(dict(name=p.name, causality=p.causality, unit=p.unit,
                        description=p.description, start=start))
    params = m.get("parameters", {})
    where = f"{m['folder'] / MANIFEST}: parameters"
    if not isinstance(params, dict):
        raise BuildError(f"{where} must be a table")
    taken = {v["name"] for v in out}
    for name, spec in params.items():
        if not isinstance(spec, dict) or "start" not in spec:
            raise BuildError(f"{where}.{name} must be a table with start, unit, description")
        start = spec["start"]
        if isinstance(start, bool) or not isinstance(start, (int, float)) \
                or not math.isfinite(start):
            raise BuildError(f"{where}.{name}.start = {start!r} must be a finite number")
        if not name.isidentifier() or name in taken:
            raise BuildError(f"{where}.{name}: not a C identifier, or a port's name")
        unit = spec.get("unit", "1")
        try:
            pybuild.unit_base(unit)
        except BuildError as exc:
            raise BuildError(f"{where}.{name}.unit: {exc}") from None
        out.append(dict(name=name, causality="parameter", unit=unit,
                        description=str(spec.get("description") or name), start=float(start)))
        taken.add(name)
    return out


def c_model_description(name: str, variables: List[dict], guid: str) -> bytes:
    """The FMI 2.0 model description of the C controller (the project's FMUs' layout:
    units, outputs calculated with no direct feedthrough, initial unknowns on every
    parameter and input)."""
    from xml.etree import ElementTree as ET
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=name, guid=guid,
                      description=f"{name}: a controller for the flexible parallel "
                                  f"manipulator (flexpm-cosim controller template, C)",
                      generationTool="flexpm-cosim cosim new controller --language c",
                      variableNamingConvention="flat", numberOfEventIndicators="0")
    ET.SubElement(root, "CoSimulation", modelIdentifier=name, needsExecutionTool="false",
                  canHandleVariableCommunicationStepSize="true",
                  canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUstate="true",
                  canSerializeFMUstate="true", canInterpolateInputs="false")
    units = sorted({v["unit"] for v in variables if v["unit"]})
    ud = ET.SubElement(root, "UnitDefinitions")
    ud.extend(pybuild._unit_element(u) for u in units)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="2.0", stepSize="0.002")
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attrs = dict(name=v["name"], valueReference=str(vr), causality=v["causality"],
                     description=v["description"])
        if v["causality"] == "parameter":
            attrs.update(variability="fixed", initial="exact")
        elif v["causality"] == "output":
            attrs.update(variability="continuous", initial="calculated")
        else:
            attrs.update(variability="continuous")
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {"unit": v["unit"]} if v["unit"] else {}
        if v["causality"] != "output":
            real["start"] = repr(v["start"])
        ET.SubElement(sv, "Real", real)
    index = {v["name"]: i + 1 for i, v in enumerate(variables)}
    knowns = " ".join(str(index[v["name"]]) for v in variables
                      if v["causality"] in ("input", "parameter"))
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    iu = ET.SubElement(ms, "InitialUnknowns")
    for v in variables:
        if v["causality"] == "output":
            ET.SubElement(outs, "Unknown", index=str(index[v["name"]]), dependencies="")
            ET.SubElement(iu, "Unknown", index=str(index[v["name"]]), dependencies=knowns)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _c_params_check(name: str, variables: List[dict]) -> str:
    """params_check.h of the C controller (fmus/common/parameters.py's c_header): each of
    controller.toml's parameters declared a Real with the rule finite, which fmu_core.c
    checks before params_check(), so a non-finite value is refused by the project's
    message and any finite value is passed on to the model's own setup."""
    from fmus.common.parameters import Param, c_header, finite
    params = [Param(v["name"], float, v["unit"], v["start"], v["description"], finite())
              for v in variables if v["causality"] == "parameter"]
    return c_header(name, params, (), origin=f"cosim new controller from {name}'s "
                                             f"{MANIFEST} parameters")


def _build_c(m: dict, folder: Path) -> Path:
    """NAME.c with fmus/glue/ for this machine (cosim/builders/toolchain.py), the model
    description and model_config.h written from the contract and controller.toml, the
    sources shipped in sources/ as the project's native FMUs do."""
    import json

    from cosim.builders import native, toolchain
    name = m["name"]
    variables = _c_variables(m)
    # the GUID follows the interface: the same variables give the same GUID
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "flexpm-cosim-controller:" + json.dumps(
        [name, variables], sort_keys=True))) + "}"
    xml = c_model_description(name, variables, guid)
    values = {vr: (v["name"], v["start"]) for vr, v in enumerate(variables)}
    with tempfile.TemporaryDirectory(prefix="controller_c_") as td:
        src = Path(td) / "sources"
        src.mkdir()
        for f in native.SHARED_SOURCES:
            shutil.copyfile(native.GLUE_DIR / f, src / f)
        shutil.copyfile(m["source"], src / m["source"].name)
        (src / "model_config.h").write_text(native.model_config(
            xml, values, {"FMU_LAYER": '"fmu2.c"'}))
        # fmu_core.c runs params_check() before model_setup(), as in the project's FMUs
        (src / "params_check.h").write_text(_c_params_check(name, variables))
        libs = toolchain.compile_binaries(toolchain.host_platform(), [src / m["source"].name],
                                          [src, native.fmi_headers()], {}, Path(td) / "work",
                                          name, fmi=2)
        xml = native.native_model_description(xml, [m["source"].name])
        return native._write_fmu(folder / f"{name}.fmu", xml, libs, src)
