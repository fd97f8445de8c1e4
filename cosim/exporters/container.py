"""The whole system of a scenario as one FMI 2.0 co-simulation FMU: an FMU container.

``cosim export NAME --fmu`` (cosim.api.export) builds the scenario's checked system and
calls :func:`build_container`, which hands it to the container of fmu-manipulation-toolbox
(``fmu_manipulation_toolbox.container.FMUContainer``): the FMUs go inside, each input that
a connection drives is linked to its output, and the container's own C runtime (a binary
per platform, shipped with the toolbox) steps them at the scenario's step.

What the one FMU shows an importer:
- outputs: the scenario's recorded variables (scored ones included), under their
  instance-qualified names (``plant.tip_x``);
- inputs: the inputs of the system that nothing drives (the controller's external
  references ``x_ref``, ``force_ref``), named ``controller.x_ref``; left unconnected, an
  importer leaves them at their start values, as ``cosim run`` does;
- parameters: the scenario's parameters with its values as start values, and the switch
  ``use_external_<input>`` of each exposed input that has one; constant inputs are start
  values of the inner FMUs;
- the default experiment: the scenario's start, stop and step.

Scheduling: Gauss-Seidel (the scenario's default) is the container's ``sequential`` mode,
its FMUs in cosim's stepping order, each stepped with the outputs just computed by those
before it; Jacobi is its parallel mode, every FMU stepped from the values of the previous
communication point. Both are cosim's own algorithms step for step; the ``iterative``
coupling (rollback) has no container equivalent and is refused.

The scenario itself travels in ``resources/cosim-scenario.toml`` (cosim.formats.one_fmu),
so that ``cosim run NAME.fmu`` scores the FMU against the scenario's ``[expect]``.

The container runtime checks no value reference (an unknown one, or fmi2GetBoolean on a
Real, crashes the host), so each platform's binary is a small checking front
(fmus/glue/container_front.c) that refuses those with fmi2Error and forwards the rest to
the runtime, renamed ``<model identifier>_container<suffix>`` beside it; the front reads the
variables from ``resources/cosim-refs.txt``. The front is the same for every container:
compiled once per platform and source (cached beside the FMU builds).
"""
from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import tempfile
import zipfile
from xml.etree import ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING, Dict, List, Tuple

from cosim.errors import BuildError
from cosim.formats.one_fmu import INSTANCE, SCENARIO_ENTRY
from cosim.formats.ssp.toml_text import dumps, scenario_doc

if TYPE_CHECKING:  # the system is built by the caller (cosim.api.export)
    from cosim.engine.system import System

__all__ = ["build_container", "carried_scenario", "container_platforms", "SCENARIO_ENTRY"]

# the container runtime's binary per FMI 2.0 platform folder (fmu_manipulation_toolbox/resources)
_RUNTIME = {"linux64": "container.so", "win64": "container.dll", "darwin64": "container.dylib"}


def container_platforms() -> List[str]:
    """The FMI 2.0 platform folders the installed container runtime has a binary for."""
    import fmu_manipulation_toolbox
    res = Path(fmu_manipulation_toolbox.__file__).resolve().parent / "resources"
    return [p for p, lib in _RUNTIME.items() if (res / p / lib).is_file()]


def _embedded_names(system: "System") -> Dict[str, str]:
    """instance -> the name of its FMU inside the container. The container names the
    variable of each link ``<name without .fmu, lower case>.<port>``: the model identifier
    keeps those apart from the outputs ``<instance>.<port>``."""
    names: Dict[str, str] = {}
    taken = {i.lower() for i in system.fmus}
    for inst, fmu in system.fmus.items():
        base = fmu.model_identifier
        if base.lower() in taken or base in names.values():
            base = f"{base}_{inst}"
        taken.add(base.lower())
        names[inst] = f"{base}.fmu"
    return names


def _outputs(system: "System") -> list:
    """The container's outputs: the recorded variables that are outputs (or locals) of
    their FMUs (a recorded input is recorded through the output that drives it)."""
    return [p for p in system.record if p.causality in ("output", "local")]


def _start(variable, value) -> str:
    if variable.type == "Boolean":
        return "true" if value else "false"
    if variable.type in ("Integer", "Enumeration"):
        return str(int(value))
    if variable.type == "Real":
        return repr(float(value))
    return str(value)


def carried_scenario(system: "System") -> str:
    """resources/cosim-scenario.toml: the scenario without its FMUs and connections (inside
    the container), its record and scored variables renamed to the container's outputs
    (``system.plant.tip_x``); see cosim.formats.one_fmu."""
    sc = system.scenario
    doc = scenario_doc(sc)
    doc.pop("auto_connect", None)
    doc.pop("open", None)   # names inner instances; the reader opens the FMU's own inputs
    record = {"variables": [f"{INSTANCE}.{p.key}" for p in _outputs(system)]}
    if sc.record_interval is not None:
        record["interval"] = sc.record_interval
    doc["record"] = record
    metrics = doc.get("metrics", {})
    for role in sc.metrics.variables():
        port = system.metric_ports.get(role)
        ok = port is not None and port.key in {p.key for p in _outputs(system)}
        metrics[role] = f"{INSTANCE}.{port.key}" if ok else ""
    doc["metrics"] = metrics
    # one instance: the order is the container's, the algorithm of its steps is inside
    doc["simulation"]["algorithm"] = "gauss-seidel"
    e = doc.get("expect", {})
    s = sc.simulation
    note = ""
    if "contact_after" in e and not (s.start <= e["contact_after"] < s.stop):
        note = (f"# expect.contact_after = {e.pop('contact_after')!r} left out: the run "
                f"stops at {s.stop!r} s\n")
    return (f"# written by cosim export --fmu: scenario {sc.name}, its system inside this "
            f"FMU ({sc.simulation.algorithm})\n" + note + dumps(doc))


def model_description(xml: bytes, system: "System", names: Dict[str, str]) -> bytes:
    """The container's modelDescription.xml with what the toolbox leaves out (FMI 2.0):
    the unit of every variable that has one in its FMU, with the unit definitions, and
    ModelStructure/InitialUnknowns holding only the outputs that are computed at
    initialisation (``initial`` approx or calculated; an exact one is no unknown)."""
    from xml.etree import ElementTree as ET
    root = ET.fromstring(xml)
    sc = system.scenario
    root.set("modelName", sc.name)
    root.set("description", f"{sc.name}" + (f": {sc.description}" if sc.description else "")
             + f"; the whole system ({', '.join(system.fmus)}) as one FMU, written by cosim "
             f"export --fmu")
    for attr in ("author", "license"):   # the toolbox's: the builder's login, "Proprietary"
        root.attrib.pop(attr, None)
    by_name = {}   # container variable -> the port of an inner FMU
    link_prefix = {Path(n).stem.lower(): inst for inst, n in names.items()}
    for v in root.iter("ScalarVariable"):
        head, _, var = v.get("name", "").partition(".")
        inst = head if head in system.fmus else link_prefix.get(head)
        if inst is not None and var in system.fmus[inst].variables:
            by_name[v.get("name")] = system.port(f"{inst}.{var}")
    used: List[str] = []
    for v in root.iter("ScalarVariable"):
        port = by_name.get(v.get("name"))
        real = v.find("Real")
        if port is None or real is None or not port.unit:
            continue
        real.set("unit", port.unit)
        if port.unit not in used:
            used.append(port.unit)
    if used:
        defs = ET.Element("UnitDefinitions")
        for unit in used:
            for fmu in system.fmus.values():
                inner = ET.fromstring(_inner_xml(fmu.path))
                el = inner.find(f"UnitDefinitions/Unit[@name='{unit}']")
                if el is not None:
                    defs.append(el)
                    break
            else:
                defs.append(ET.Element("Unit", {"name": unit}))
        at = list(root).index(root.find("CoSimulation")) + 1
        root.insert(at, defs)
    variables = list(root.find("ModelVariables"))
    unknowns = root.find("ModelStructure/InitialUnknowns")
    if unknowns is not None:
        for u in list(unknowns):
            v = variables[int(u.get("index")) - 1]
            if v.get("initial", "calculated") not in ("approx", "calculated"):
                unknowns.remove(u)
        if not len(unknowns):
            root.find("ModelStructure").remove(unknowns)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


# ---------------------------------------------------------------------------- the front
FRONT_SOURCE = Path(__file__).resolve().parents[2] / "fmus" / "glue" / "container_front.c"
REFS_ENTRY = "resources/cosim-refs.txt"
_TYPES = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}
_CAUSALITIES = {"parameter": "p", "calculatedParameter": "c", "input": "i", "output": "o",
                "local": "l"}


def refs_table(xml: bytes) -> str:
    """resources/cosim-refs.txt of a container's model description: a line per variable,
    "<value reference> <type> <causality>", in increasing value reference order (what
    container_front.c reads)."""
    rows = {}
    for sv in ET.fromstring(xml).iter("ScalarVariable"):
        t = next((_TYPES[el.tag] for el in sv if el.tag in _TYPES), None)
        vr = int(sv.get("valueReference"))
        if t is None or vr in rows:
            raise BuildError(f"--fmu: the container's variable {sv.get('name')!r} (value "
                             f"reference {vr}) is not one its front can check")
        rows[vr] = f"{vr} {t} {_CAUSALITIES.get(sv.get('causality', 'local'), 'x')}\n"
    return "".join(rows[vr] for vr in sorted(rows))


def _front_cache() -> Path:
    from cosim.builders.pyfmu import DEFAULT_OUT
    return DEFAULT_OUT.parent / "container-front"


def front_binary(platform: str) -> Path:
    """container_front.c compiled for `platform` (linux64, win64, darwin64), cached by
    the source's digest: one compilation per platform, whatever the scenario."""
    from cosim.builders import toolchain
    from cosim.builders.pyfmu import fmi_headers
    digest = hashlib.sha256(FRONT_SOURCE.read_bytes()).hexdigest()[:16]
    suffix = toolchain.PLATFORMS[platform].suffix
    cached = _front_cache() / digest / f"front-{platform}{suffix}"
    if cached.is_file():
        return cached
    cached.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cosim-front-") as td:
        flags = ("-ldl",) if platform in ("linux64", "aarch64-linux") else ()
        built = toolchain.compile_binaries(platform, [FRONT_SOURCE], [fmi_headers()], None,
                                           Path(td), "front", extra_flags=flags)
        src = next(iter(built.values()))
        # a name of its own, then one rename: two exports at once never see half a file
        tmp = cached.with_name(f".{cached.name}.{os.getpid()}.tmp")
        shutil.copyfile(src, tmp)
        os.replace(tmp, cached)
    return cached


def _fronted(name: str, ident: str) -> str | None:
    """The platform of `name` if it is the container runtime binaries/<platform>/<ident>.*"""
    parts = name.split("/")
    if len(parts) == 3 and parts[0] == "binaries" and parts[2].startswith(ident + "."):
        return parts[1]
    return None


def _inner_xml(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml")


class _Log(logging.Handler):
    """The toolbox's log records of one build (it logs, and raises only for bad rules)."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records: List[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


def build_container(system: "System", out_dir: Path) -> Path:
    """Write OUT_DIR/NAME.fmu, the whole system of `system` as one FMU container, and
    return its path. Raise BuildError naming what the container refused."""
    from fmu_manipulation_toolbox.container import FMUContainer, FMUContainerError

    sc = system.scenario
    s = sc.simulation
    if s.coupling != "local-impedance":
        raise BuildError(f"--fmu: coupling {s.coupling!r} (steps repeated with rollback) has "
                         f"no FMU container equivalent; export with --coupling local-impedance")
    names = _embedded_names(system)
    # the model identifier names the container's binary: a C identifier
    ident = re.sub(r"\W", "_", sc.name)
    if not re.match(r"^[A-Za-z_]", ident):
        ident = f"_{ident}"
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{sc.name}.fmu"
    logger = logging.getLogger("fmu_manipulation_toolbox")
    log, level, propagate = _Log(), logger.level, logger.propagate
    logger.addHandler(log)
    logger.setLevel(logging.INFO)
    logger.propagate = False   # its build chatter is not ours to print
    try:
        with tempfile.TemporaryDirectory(prefix="cosim-container-") as td:
            td = Path(td)
            for inst, name in names.items():
                shutil.copyfile(system.fmus[inst].path, td / name)
            c = FMUContainer(ident, td, fmi_version=2)
            c.start_time, c.stop_time = s.start, s.stop
            # Gauss-Seidel: the container's sequential mode steps them in this order
            for inst in system.order:
                c.get_fmu(names[inst])
            for conn in system.connections:
                c.add_link(names[conn.source.instance], conn.source.name,
                           names[conn.target.instance], conn.target.name)
            exposed: Dict[str, None] = {}   # in order: the inputs, then the parameters
            for key in system.unconnected:
                inst, _, var = key.partition(".")
                c.add_input(key, names[inst], var)
                exposed[key] = None
            for inst, values in system.parameters.items():
                for port, value in values:
                    c.add_input(port.key, names[inst], port.name)
                    c.add_start_value(names[inst], port.name, _start(port.variable, value))
                    exposed[port.key] = None
            for key in system.unconnected:   # the switch that makes an exposed input count
                inst, _, var = key.partition(".")
                switch = system.fmus[inst].variables.get(f"use_external_{var}")
                if switch is not None and switch.causality == "parameter" \
                        and f"{inst}.{switch.name}" not in exposed:
                    c.add_input(f"{inst}.{switch.name}", names[inst], switch.name)
                    exposed[f"{inst}.{switch.name}"] = None
            for inst, values in system.constants.items():
                for port, value in values:
                    c.add_start_value(names[inst], port.name, _start(port.variable, value))
            for port in _outputs(system):
                c.add_output(names[port.instance], port.name, port.key)
            c.make_fmu(f"{ident}.fmu", s.step, sequential=s.algorithm == "gauss-seidel")
            built = td / f"{ident}.fmu"
            # a constant input is an inner start value: not the unconnected input it reports
            constant = {(names[i], p.name) for i, ps in system.constants.items() for p, _ in ps}
            errors = [r.getMessage() for r in log.records if r.levelno >= logging.ERROR
                      and not any(f"'Port {n}/{v}' is not connected" in r.getMessage()
                                  for n, v in constant)]
            if errors or not built.is_file():
                raise BuildError(f"--fmu: the FMU container of {sc.name} was not built: "
                                 + ("; ".join(errors) or "no file written"))
            tmp = target.with_name(f".{target.name}.{os.getpid()}.part")
            try:
                with zipfile.ZipFile(built) as zin, \
                        zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
                    for info in zin.infolist():
                        data = zin.read(info.filename)
                        if info.filename == "modelDescription.xml":
                            data = model_description(data, system, names)
                            zout.writestr(REFS_ENTRY, refs_table(data))
                        platform = _fronted(info.filename, ident)
                        if platform is not None:  # the runtime, behind the checking front
                            stem, dot, ext = info.filename.rpartition(".")
                            zout.writestr(f"{stem}_container{dot}{ext}", data)
                            data = front_binary(platform).read_bytes()
                        zout.writestr(info, data)
                    zout.writestr(SCENARIO_ENTRY, carried_scenario(system))
                tmp.replace(target)
            finally:
                if tmp.exists():
                    tmp.unlink()
    except FMUContainerError as exc:
        raise BuildError(f"--fmu: the FMU container of {sc.name} refused: "
                         f"{getattr(exc, 'reason', exc)}") from None
    finally:
        logger.removeHandler(log)
        logger.setLevel(level)
        logger.propagate = propagate
    return target


def platforms(fmu: Path) -> List[str]:
    """The platform folders under binaries/ of `fmu`."""
    with zipfile.ZipFile(fmu) as z:
        return sorted({n.split("/")[1] for n in z.namelist()
                       if n.startswith("binaries/") and n.count("/") >= 2})


def embedded(fmu: Path) -> List[Tuple[str, List[str]]]:
    """(embedded FMU folder, its platform folders) of the container `fmu`."""
    with zipfile.ZipFile(fmu) as z:
        found: Dict[str, set] = {}
        for n in z.namelist():
            parts = n.split("/")
            if len(parts) >= 4 and parts[0] == "resources" and parts[2] == "binaries":
                found.setdefault(parts[1], set()).add(parts[3])
        return [(k, sorted(v)) for k, v in sorted(found.items())]
