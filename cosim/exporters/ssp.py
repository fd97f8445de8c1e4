"""Write a scenario's system as one SSP 1.0 archive (the format: cosim.formats.ssp).

The system is built and checked first (cosim.engine.system.build_system), so the archive holds
exactly what ``cosim run`` would run: the resolved FMU files, every connection (automatic
ones included) and the parameters and constant inputs after ``--set``.

Which connectors are written: every output, and every input that is connected. A constant
input has no connector: FMPy's SSP runner drives every input connector from a connection (an
input connector without one breaks it, and FMPy would overwrite a constant input with its own
initial 0.0 at every step); constant inputs travel in the parameter set instead, which
libcosim applies to inputs too.

Two SSDs, as SSP 1.0 allows variants beside the default:

- ``SystemStructure.ssd`` (SSD_NAME), the default: the components and the connections
  between them, no connectors of the system itself. libcosim (its parser requires
  ``startElement`` and ``endElement`` on every ``ssd:Connection``), Ecos (it looks every
  connection's elements up among the components: "No element named: ") and FMPy load it as
  it is, and all three read only this name from an archive.
- ``SystemStructure-system-connectors.ssd`` (CONNECTORS_SSD): the same system with
  connectors of its own, an output per recorded variable and an input per input that
  nothing drives (the controller's external references ``x_ref``, ``force_ref``), named
  ``plant_tip_x``, ``controller_x_ref`` (FMPy's SSP runner names a component's connectors
  ``plant.tip_x`` in the same table as the system's, so these must differ) and connected
  to their components, so that a tool that treats the archive as one block (or builds one
  FMU from it, as fmu-manipulation-toolbox's ``fmucontainer``) has the scenario's signals
  as its outputs and the references as its inputs. ``cosim run NAME.ssp/NAME-OF-SSD`` runs it.

Every component's parameter set has the one name PARAMETER_SET: libcosim applies each
component's first set by default, cosim applies every set, and Ecos applies a set only when
its name is passed to ``init`` and gathers the components' sets by name, so that one
argument gives it the whole scenario.
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Dict, List, Optional
from xml.etree import ElementTree as ET

from cosim.formats.scenario import Scenario
from cosim.formats.ssp import (BASE_UNITS, CONNECTORS_SSD, NS, OSP_ANNOTATION, PARAMETER_SET,
                               SCENARIO_ENTRY, SSD_NAME, SspError)
from cosim.formats.ssp.toml_text import dumps, scenario_doc

if TYPE_CHECKING:  # the system is built by the caller (cosim.api.export)
    from cosim.engine.system import System

__all__ = ["export", "system_structure", "promote"]

for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

_TYPE_TAG = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _unit(variable) -> Optional[str]:
    u = getattr(variable, "unit", None)
    if u is None and getattr(variable, "declaredType", None) is not None:
        u = getattr(variable.declaredType, "unit", None)
    return u


def _number(x: float) -> str:
    return repr(float(x))


def _base_unit(name: str, fmus) -> Dict[str, str]:
    """SI base-unit exponents (and factor, offset) of `name`: from the first model
    description that defines it, else parsed (cosim.builders.pyfmu.unit_base)."""
    for fmu in fmus:
        for u in fmu.md.unitDefinitions:
            if u.name == name and u.baseUnit is not None:
                b = u.baseUnit
                out = {k: str(int(getattr(b, k) or 0)) for k in BASE_UNITS
                       if getattr(b, k, 0)}
                if getattr(b, "factor", 1.0) not in (None, 1.0):
                    out["factor"] = _number(b.factor)
                if getattr(b, "offset", 0.0) not in (None, 0.0):
                    out["offset"] = _number(b.offset)
                return out
    from cosim.errors import BuildError
    from cosim.formats.units import unit_base
    try:
        factor, exps = unit_base(name)
    except BuildError as exc:
        raise SspError(f"ssd:Units: unit {name!r} is defined by no model description and "
                       f"cannot be parsed: {exc}") from None
    out = {k: str(v) for k, v in exps.items() if v}
    if factor != 1.0:
        out["factor"] = _number(factor)
    return out


def _value_element(parent, variable, value):
    t = variable.type
    if t == "Real":
        attrs = {"value": _number(value)}
        if _unit(variable):
            attrs["unit"] = _unit(variable)
    elif t in ("Integer", "Enumeration"):
        t, attrs = "Integer", {"value": str(int(value))}
    elif t == "Boolean":
        attrs = {"value": "true" if value else "false"}
    else:
        attrs = {"value": str(value)}
    ET.SubElement(parent, _q("ssv", t), attrs)


def _recorded_outputs(system: System) -> list:
    """The recorded variables that are outputs of their components: the system's outputs
    (a recorded input or parameter has no component connector to connect one to)."""
    return [p for p in system.record if p.causality == "output"]


def system_connector(key: str) -> str:
    """The name of the system's own connector for the variable `key` (``plant.tip_x`` ->
    ``plant_tip_x``)."""
    return key.replace(".", "_", 1)


def system_structure(system: System, sources: Dict[str, str],
                     own_connectors: bool = False) -> bytes:
    """The SSD of `system`; `sources`: instance -> archive path of its FMU; with
    `own_connectors`, the variant with the system's own connectors (CONNECTORS_SSD)."""
    sc = system.scenario
    root = ET.Element(_q("ssd", "SystemStructureDescription"),
                      {"version": "1.0", "name": sc.name})
    sysel = ET.SubElement(root, _q("ssd", "System"), {"name": sc.name, **(
        {"description": sc.description} if sc.description else {})})
    # the system's connectors come first (the schema's order: Connectors, then Elements)
    sys_conns = ET.SubElement(sysel, _q("ssd", "Connectors"))
    elements = ET.SubElement(sysel, _q("ssd", "Elements"))
    connected = {c.target.key for c in system.connections}
    external = list(system.unconnected)          # inputs nothing drives: the system's inputs
    units: List[str] = []

    def use(unit):
        if unit and unit not in units:
            units.append(unit)

    for inst in sc.instances:
        fmu = system.fmus[inst.name]
        comp = ET.SubElement(elements, _q("ssd", "Component"), {
            "name": inst.name, "type": "application/x-fmu-sharedlibrary",
            "source": sources[inst.name]})
        conns = ET.SubElement(comp, _q("ssd", "Connectors"))
        for v in fmu.md.modelVariables:
            key = f"{inst.name}.{v.name}"
            if v.causality == "output" or (v.causality == "input"
                                           and (key in connected
                                                or own_connectors and key in external)):
                if v.type not in _TYPE_TAG:
                    raise SspError(f"{sc.where}: ssd:Connector {inst.name}.{v.name}: "
                                   f"{v.type} connectors are not supported")
                c = ET.SubElement(conns, _q("ssd", "Connector"),
                                  {"name": v.name, "kind": v.causality})
                attrs = {}
                if v.type == "Real" and _unit(v):
                    attrs["unit"] = _unit(v)
                    use(_unit(v))
                ET.SubElement(c, _q("ssc", _TYPE_TAG[v.type]), attrs)
        values = list(system.parameters.get(inst.name, ())) + \
            list(system.constants.get(inst.name, ()))
        if values:
            binds = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            bind = ET.SubElement(binds, _q("ssd", "ParameterBinding"))
            pv = ET.SubElement(bind, _q("ssd", "ParameterValues"))
            ps = ET.SubElement(pv, _q("ssv", "ParameterSet"),
                               {"version": "1.0", "name": PARAMETER_SET})
            params = ET.SubElement(ps, _q("ssv", "Parameters"))
            for port, value in values:
                p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": port.name})
                _value_element(p, port.variable, value)
                if port.type == "Real":
                    use(_unit(port.variable))
    own_names: Dict[str, str] = {}
    for kind, ports in (("input", [system.port(k) for k in external]),
                        ("output", _recorded_outputs(system))):
        for port in ports:
            if port.type not in _TYPE_TAG:
                raise SspError(f"{sc.where}: ssd:Connector {port.key}: {port.type} "
                               "connectors are not supported")
            name = system_connector(port.key)
            if name in own_names:
                raise SspError(f"{sc.where}: ssd:Connector {name!r}: the system connector of "
                               f"both {own_names[name]} and {port.key}")
            own_names[name] = port.key
            c = ET.SubElement(sys_conns, _q("ssd", "Connector"), {"name": name,
                                                                   "kind": kind})
            attrs = {}
            if port.type == "Real" and port.unit:
                attrs["unit"] = port.unit
                use(port.unit)
            ET.SubElement(c, _q("ssc", _TYPE_TAG[port.type]), attrs)
    if not len(sys_conns) or not own_connectors:
        sysel.remove(sys_conns)
    cons = ET.SubElement(sysel, _q("ssd", "Connections"))
    for c in system.connections:
        ET.SubElement(cons, _q("ssd", "Connection"), {
            "startElement": c.source.instance, "startConnector": c.source.name,
            "endElement": c.target.instance, "endConnector": c.target.name})
    # the system's connectors to and from their components (no element: the system's own)
    own = _q("ssd", "Connection")
    for key in (external if own_connectors else ()):
        inst, _, var = key.partition(".")
        ET.SubElement(cons, own, {"startConnector": system_connector(key),
                                  "endElement": inst, "endConnector": var})
    for port in (_recorded_outputs(system) if own_connectors else ()):
        ET.SubElement(cons, own, {"startElement": port.instance, "startConnector": port.name,
                                  "endConnector": system_connector(port.key)})
    if units:
        ue = ET.SubElement(root, _q("ssd", "Units"))
        fmus = list(system.fmus.values())
        for name in units:
            u = ET.SubElement(ue, _q("ssc", "Unit"), {"name": name})
            ET.SubElement(u, _q("ssc", "BaseUnit"), _base_unit(name, fmus))
    s = sc.simulation
    de = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                       {"startTime": _number(s.start), "stopTime": _number(s.stop)})
    an = ET.SubElement(ET.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                       {"type": OSP_ANNOTATION})
    ET.SubElement(ET.SubElement(an, _q("osp", "Algorithm")), _q("osp", "FixedStepAlgorithm"),
                  {"baseStepSize": _number(s.step)})
    # every SSP 1.0 prefix declared, used or not (ElementTree declares only those it uses)
    used = {el.tag[1:].partition("}")[0] for el in root.iter()}
    for prefix in ("ssc", "ssv"):
        if NS[prefix] not in used:
            root.set(f"xmlns:{prefix}", NS[prefix])
    ET.indent(root)
    buf = io.BytesIO()
    ET.ElementTree(root).write(buf, encoding="UTF-8", xml_declaration=True)
    return buf.getvalue()


def scenario_text(scenario: Scenario) -> str:
    """extra/cosim-scenario.toml: the scenario without what the SSD holds. An expectation
    of contact after a time the run does not reach (a --stop shorter than the scenario's)
    is left out, as the scenario file would be rejected with it."""
    doc = scenario_doc(scenario)
    s = scenario.simulation
    e = doc.get("expect", {})
    note = ""
    if "contact_after" in e and not (s.start <= e["contact_after"] < s.stop):
        note = (f"# expect.contact_after = {e.pop('contact_after')!r} left out: the run "
                f"stops at {s.stop!r} s\n")
    return ("# written by cosim export: what SSP 1.0 has no place for (FMUs, connections, "
            f"parameters and the experiment are in {SSD_NAME})\n" + note + dumps(doc))


def export(scenario: Scenario, out_dir: Path, system: "System") -> Path:
    """Write OUT_DIR/NAME.ssp for `scenario`, whose checked system (cosim.engine.system) is
    `system`, and return its path."""
    sources: Dict[str, str] = {}
    files: Dict[str, Path] = {}   # archive path -> FMU file (one per distinct file)
    for inst in scenario.instances:
        path = system.fmus[inst.name].path.resolve()
        entry = next((a for a, p in files.items() if p == path), None)
        if entry is None:
            entry = f"resources/{path.stem}.fmu"
            n = 2
            while entry in files:
                entry, n = f"resources/{path.stem}-{n}.fmu", n + 1
            files[entry] = path
        sources[inst.name] = entry
    ssd = system_structure(system, sources)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{scenario.name}.ssp"
    tmp = target.with_name(target.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_NAME, ssd)
        z.writestr(CONNECTORS_SSD, system_structure(system, sources, own_connectors=True))
        for entry, path in files.items():
            # an FMU is already compressed: store it as it is
            z.write(path, entry, compress_type=zipfile.ZIP_STORED)
        z.writestr(SCENARIO_ENTRY, scenario_text(scenario))
    tmp.replace(target)
    return target


def promote(ssp: Path, ssd_name: str, out: Path) -> Path:
    """Write OUT, a copy of the archive `ssp` whose default SystemStructure.ssd is its SSD
    `ssd_name` (the old default kept under `ssd_name`), for a tool that reads only the
    default, such as fmu-manipulation-toolbox with the system's own connectors
    (CONNECTORS_SSD). Return `out`."""
    ssp, out = Path(ssp), Path(out)
    with zipfile.ZipFile(ssp) as zi:
        if ssd_name not in zi.namelist():
            raise SspError(f"{ssp}: {ssd_name}: no such SSD in the archive")
        tmp = out.with_name(out.name + ".part")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zo:
            for info in zi.infolist():
                name = {ssd_name: SSD_NAME, SSD_NAME: ssd_name}.get(info.filename,
                                                                   info.filename)
                zo.writestr(_renamed(info, name), zi.read(info.filename))
    tmp.replace(out)
    return out


def _renamed(info: zipfile.ZipInfo, name: str) -> zipfile.ZipInfo:
    new = zipfile.ZipInfo(name, info.date_time)
    new.compress_type = info.compress_type
    return new
