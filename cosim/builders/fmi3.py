"""FMI 3.0's model description and build description of a native FMU, from its FMI 2.0 one.

The FMI 3.0 build of a native FMU is the same model as its FMI 2.0 build (the same C model
files over ``fmus/glue/fmu3.c`` instead of ``fmu2.c``), so its ``modelDescription.xml``
is the FMI 2.0 one rewritten in FMI 3.0's schema, nothing added and nothing lost: the same
variable names, value references, descriptions, causalities, variabilities, units and start
values, typed Float64 (Real), Int32 (Integer), Boolean and String; the same unit
definitions, log categories and default experiment; the model structure's outputs and
initial unknowns with their dependencies, by value reference instead of FMI 2.0's index;
``instantiationToken`` is the FMI 2.0 GUID. FMI 3.0 asks for one independent variable:
``time`` (unit s), at the value reference after the last one. The C sources move from ``<SourceFiles>`` to
``sources/buildDescription.xml``, FMI 3.0's own description of a source build.
"""
from __future__ import annotations

from typing import Dict, Iterable, List
from xml.etree import ElementTree as ET

from cosim.errors import BuildError

# FMI 2.0 type element -> FMI 3.0 variable element
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
# FMI 2.0 <CoSimulation> attributes FMI 3.0 keeps (with FMI 3.0's capitalisation)
CO_SIMULATION = {
    "modelIdentifier": "modelIdentifier",
    "needsExecutionTool": "needsExecutionTool",
    "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
    "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
    "canGetAndSetFMUstate": "canGetAndSetFMUState",
    "canSerializeFMUstate": "canSerializeFMUState",
    "providesDirectionalDerivative": "providesDirectionalDerivatives",
}
# the compile options the build description names: strict IEEE arithmetic (the records
# equal the FMI 2.0 build's bit for bit) and only the fmi3 functions visible
COMPILER_OPTIONS = "-std=c99 -ffp-contract=off -fvisibility=hidden"


def model_description(xml2: bytes) -> bytes:
    """The FMI 3.0 co-simulation model description of the FMI 2.0 one `xml2`."""
    old = ET.fromstring(xml2)
    if old.get("fmiVersion") != "2.0":
        raise BuildError(f"expected an FMI 2.0 model description, got fmiVersion "
                         f"{old.get('fmiVersion')!r}")
    cs2 = old.find("CoSimulation")
    if cs2 is None:
        raise BuildError("the model description has no CoSimulation element")
    root = ET.Element("fmiModelDescription", fmiVersion="3.0")
    for key in ("modelName", "description", "author", "version", "copyright", "license",
                "generationTool", "generationDateAndTime", "variableNamingConvention"):
        if old.get(key) is not None:
            root.set(key, old.get(key))
    root.set("instantiationToken", old.get("guid"))
    cs = ET.SubElement(root, "CoSimulation")
    for k2, k3 in CO_SIMULATION.items():
        if cs2.get(k2) is not None:
            cs.set(k3, cs2.get(k2))
    # what the FMI 3.0 layer (fmu3.c) provides: no event mode, no early return
    cs.set("hasEventMode", "false")
    cs.set("providesIntermediateUpdate", "false")
    cs.set("canReturnEarlyAfterIntermediateUpdate", "false")

    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        el = old.find(tag)
        if el is not None:
            root.append(_copy(el))
    if old.find("TypeDefinitions") is not None:
        raise BuildError("type definitions have no FMI 3.0 counterpart in this build")

    svs = list(old.find("ModelVariables"))
    vrs = [sv.get("valueReference") for sv in svs]
    variables = ET.SubElement(root, "ModelVariables")
    for sv in svs:
        variables.append(_variable(sv))
    # FMI 3.0 wants exactly one independent variable: time, after the others (fmu3.c
    # reports the instance's time at this value reference, TIME_VR there)
    if any(sv.get("name") == "time" for sv in svs):
        raise BuildError("a variable is named 'time', FMI 3.0's independent variable here")
    ET.SubElement(variables, "Float64", name="time", valueReference=str(len(svs)),
                  causality="independent", variability="continuous", unit="s",
                  description="simulation time")
    units = root.find("UnitDefinitions")
    if units is None:
        units = ET.Element("UnitDefinitions")
        root.insert(1, units)
    if not any(u.get("name") == "s" for u in units):
        unit = ET.Element("Unit", name="s")
        ET.SubElement(unit, "BaseUnit", s="1")
        names = [u.get("name") for u in units]
        units.insert(sum(n < "s" for n in names), unit)

    ms2 = old.find("ModelStructure")
    ms = ET.SubElement(root, "ModelStructure")
    for tag2, tag3 in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for u in ms2.findall(f"{tag2}/Unknown") if ms2 is not None else ():
            el = ET.SubElement(ms, tag3, valueReference=vrs[int(u.get("index")) - 1])
            deps = u.get("dependencies")
            if deps is not None:  # absent: depends on all; "" depends on none
                el.set("dependencies", " ".join(vrs[int(i) - 1] for i in deps.split()))
                kinds = u.get("dependenciesKind")
                if kinds is not None:
                    el.set("dependenciesKind", kinds)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _copy(el: ET.Element) -> ET.Element:
    new = ET.Element(el.tag, dict(el.attrib))
    for child in el:
        new.append(_copy(child))
    if el.tag == "Category" and new.get("description"):  # "...with fmi2Error status."
        new.set("description", new.get("description").replace("fmi2", "fmi3"))
    return new


def _variable(sv: ET.Element) -> ET.Element:
    name = sv.get("name")
    typ = sv[0]
    if typ.tag not in TYPES:
        raise BuildError(f"variable {name!r}: type {typ.tag} has no FMI 3.0 counterpart here")
    el = ET.Element(TYPES[typ.tag], name=name, valueReference=sv.get("valueReference"))
    for key in ("description", "causality", "variability", "initial"):
        if sv.get(key) is not None:
            el.set(key, sv.get(key))
    if typ.tag == "Integer" and el.get("variability") == "continuous":
        el.set("variability", "discrete")  # FMI 3.0: only Float variables are continuous
    for key in ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity",
                "min", "max", "nominal", "unbounded"):
        if typ.get(key) is not None:
            el.set(key, typ.get(key))
    start = typ.get("start")
    if start is not None:
        if typ.tag == "String":  # FMI 3.0: <String><Start value="..."/></String>
            ET.SubElement(el, "Start", value=start)
        else:
            el.set("start", start)
    return el


def build_description(ident: str, c_files: Iterable[str],
                      defines: Dict[str, object] | None = None) -> bytes:
    """sources/buildDescription.xml: the C files of `ident` and how to compile them."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    cfg = ET.SubElement(root, "BuildConfiguration", modelIdentifier=ident,
                        description="the model file, which includes the FMI 3.0 layer fmu3.c and "
                                    "the shared core: one translation unit")
    files = ET.SubElement(cfg, "SourceFileSet", language="C99",
                          compilerOptions=COMPILER_OPTIONS)
    for f in c_files:
        ET.SubElement(files, "SourceFile", name=f)
    # POSIX names (nearbyint, M_PI under glibc) that -std=c99 hides otherwise
    ET.SubElement(files, "PreprocessorDefinition", name="_DEFAULT_SOURCE", value="1")
    for k, v in (defines or {}).items():
        ET.SubElement(files, "PreprocessorDefinition", name=k, value=str(v))
    ET.SubElement(files, "IncludeDirectory", name=".")
    ET.SubElement(cfg, "Library", name="m", description="the C math library (Unix)")
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def source_files(build_xml: bytes) -> List[str]:
    """The C files a build description names (for tests and checks)."""
    root = ET.fromstring(build_xml)
    return [f.get("name") for f in root.iter("SourceFile")]
