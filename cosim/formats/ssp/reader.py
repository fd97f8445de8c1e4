"""Read an SSP 1.0 archive into the Scenario its TOML gives (see cosim.formats.ssp).

FMUs, connections, parameters and the experiment come from ``SystemStructure.ssd``, or
from another SSD of the archive named after it (``NAME.ssp/SystemStructure-system-connectors.ssd``,
see :func:`split`); the
FMUs are unpacked from the archive into a cache folder keyed by their content, so a
scenario read twice runs the same files. Metrics, record, expectations, the paper's
figures, the master algorithm and the coupling come from ``extra/cosim-scenario.toml``
when the archive carries one (``cosim export`` writes it), else from the defaults.

Supported: one flat system of FMI 2.0 co-simulation components with typed connectors
(ssc:Real, ssc:Integer, ssc:Boolean, ssc:String) connected output to input, parameter
sets inline or as .ssv files in the archive, and the system's own connectors (``cosim
export`` writes them in its second SSD, CONNECTORS_SSD): an output connected from a component's output is what the system
shows (cosim records what the scenario says), an input connected to a component's input
drives it from outside (cosim leaves it at its start value, as an unconnected input).
Everything else (a nested system, signal dictionaries, a system connector that feeds
another, transformations on a connection, parameter mappings, SSP 2.0) is an SspError
that names the element.
"""
from __future__ import annotations

import hashlib
import math
import os
import posixpath
import re
import sys
import zipfile
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union
from xml.etree import ElementTree as ET

from cosim.formats import archives
from cosim.formats.scenario import Scenario, ScenarioError, loads
from cosim.formats.ssp import BASE_UNITS, NS, OSP_ANNOTATION, SCENARIO_ENTRY, SSD_NAME, SspError
from cosim.formats.ssp.toml_text import dumps

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["read", "split", "cache_dir"]

_TYPES = ("Real", "Integer", "Boolean", "String")
_VERSION = re.compile(r"^1[.][0-9]+(-.*)?\Z")   # the SSP 1.0 schema's version pattern


def _t(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _local(tag: str) -> str:
    """'{uri}Name' -> 'prefix:Name' for messages."""
    if tag.startswith("{"):
        uri, _, name = tag[1:].partition("}")
        prefix = next((p for p, u in NS.items() if u == uri), uri)
        return f"{prefix}:{name}"
    return tag


def cache_dir() -> Path:
    """Where unpacked FMUs are kept: $XDG_CACHE_HOME/flexpm-cosim/ssp (~/.cache/...)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexpm-cosim" / "ssp"


class _Archive:
    def __init__(self, path: Path):
        self.path = path
        self.where = str(path)
        problem = archives.file_problem(path)
        if problem and problem != "not found":  # /dev/zero, a FIFO: never opened as a zip
            raise SspError(f"{path}: {problem}")
        try:
            self.zip = zipfile.ZipFile(path)
        except FileNotFoundError:
            raise SspError(f"{path}: no such SSP file") from None
        except (zipfile.BadZipFile, OSError) as exc:
            raise SspError(f"{path}: not an SSP archive (a zip file): {exc}") from None
        # untrusted: every member's size, and the whole, before anything is read
        archives.check(self.zip, self.fail)
        for info in self.zip.infolist():  # refused, not skipped: docs/scenarios.md says so
            problem = archives.member_name_problem(info.filename)
            if problem:
                raise self.fail(info.filename, f"the member name {problem}")
        self.names = set(self.zip.namelist())

    def fail(self, element: str, message: str) -> SspError:
        return SspError(f"{self.where}: {element}: {message}")

    def xml(self, entry: str) -> ET.Element:
        if entry not in self.names:
            raise self.fail(entry, "missing from the archive")
        try:
            with self.zip.open(entry) as f:  # parsed as it is read, not read whole first
                return ET.parse(f).getroot()
        except ET.ParseError as exc:
            line, col = exc.position
            raise self.fail(entry, f"malformed XML at line {line}, column {col + 1}: "
                            f"{str(exc).split(':')[0]}") from None
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise self.fail(entry, f"cannot read it: {exc}") from None

    def extract(self, entry: str, into: Path) -> Path:
        """The member `entry` in the cache folder `into`, under its content's digest,
        streamed (a partly written file never takes the final name)."""
        info = self.zip.getinfo(entry)
        into.mkdir(parents=True, exist_ok=True)
        tmp = into / f".{posixpath.basename(entry)}.{os.getpid()}.{id(self)}.part"
        digest = hashlib.sha256()
        try:
            archives.stream(self.zip, info, tmp, digest)
            target = into / digest.hexdigest()[:20] / posixpath.basename(entry)
            if target.is_file() and target.stat().st_size == info.file_size:
                tmp.unlink()
            else:
                target.parent.mkdir(parents=True, exist_ok=True)
                tmp.replace(target)
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            try:
                tmp.unlink()
            except OSError:
                pass
            text = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise self.fail(entry, f"cannot extract it into {into}: {text}") from None
        return target


def _ssp_type(variable) -> str:
    """SSP 1.0's type of an FMI 2.0 or 3.0 variable (Float64 is Real, Int32 Integer)."""
    return {"Enumeration": "Integer", "Float64": "Real",
            "Int32": "Integer"}.get(variable.type, variable.type)


def _unit_of(variable) -> Optional[str]:
    u = getattr(variable, "unit", None)
    if u is None and getattr(variable, "declaredType", None) is not None:
        u = getattr(variable.declaredType, "unit", None)
    return u


def _type_of(el: ET.Element, a: _Archive, what: str) -> Tuple[str, Optional[str]]:
    """(type, unit) of a connector or parameter from its type child."""
    for child in el:
        tag = _local(child.tag)
        prefix, _, name = tag.partition(":")
        if prefix in ("ssc", "ssv") and name in _TYPES:
            return name, child.get("unit") if name == "Real" else None
        if prefix in ("ssc", "ssv") and name in ("Enumeration", "Binary"):
            raise a.fail(what, f"{tag} is not supported (only Real, Integer, Boolean, String)")
    return "", None


def _value(text: Optional[str], typ: str, a: _Archive, what: str) -> Any:
    if text is None:
        raise a.fail(what, "no value attribute")
    try:
        if typ == "Real":
            v = float(text)
            if v != v or v in (float("inf"), float("-inf")):
                raise ValueError
            return v
        if typ == "Integer":
            return int(text)
        if typ == "Boolean":
            if text.strip() in ("true", "1"):
                return True
            if text.strip() in ("false", "0"):
                return False
            raise ValueError
        return text
    except ValueError:
        raise a.fail(what, f"{text!r} is not a valid {typ} value") from None


def _units(root: ET.Element, a: "_Archive") -> Dict[str, Tuple]:
    out = {}
    units = root.find(_t("ssd", "Units"))
    for u in ([] if units is None else units.findall(_t("ssc", "Unit"))):
        b = u.find(_t("ssc", "BaseUnit"))
        b = {} if b is None else b.attrib
        try:
            exps = tuple(int(b.get(k, 0)) for k in BASE_UNITS)
            scale = (float(b.get("factor", 1.0)), float(b.get("offset", 0.0)))
        except ValueError:
            bad = next(f"{k}={b[k]!r}" for k in (*BASE_UNITS, "factor", "offset")
                       if k in b and not _number(b[k], k in BASE_UNITS))
            raise a.fail(f"ssc:Unit name={u.get('name')!r}: ssc:BaseUnit {bad}",
                         f"expected an integer exponent ({', '.join(BASE_UNITS)}) or a "
                         f"finite number (factor, offset)") from None
        if not all(math.isfinite(x) for x in scale) or scale[0] == 0.0:
            raise a.fail(f"ssc:Unit name={u.get('name')!r}: ssc:BaseUnit",
                         f"factor={scale[0]!r}, offset={scale[1]!r}: expected finite numbers, "
                         f"a factor other than 0")
        out[u.get("name")] = exps + scale
    return out


def _number(text: str, integer: bool) -> bool:
    try:
        int(text) if integer else float(text)
        return True
    except ValueError:
        return False


def split(path: Union[str, Path]) -> Tuple[Path, str]:
    """(archive, SSD entry) of `path`: ``NAME.ssp`` is the archive's default SSD,
    ``NAME.ssp/OTHER.ssd`` the SSD OTHER.ssd inside the archive NAME.ssp."""
    path = Path(path)
    if path.suffix == ".ssd" and path.parent.suffix == ".ssp" and not path.parent.is_dir():
        return path.parent, path.name
    return path, SSD_NAME


def read(path: Union[str, Path], cache: Optional[Path] = None,
         ssd: Optional[str] = None) -> Scenario:
    """The Scenario of the SSP archive at `path` (raise SspError), from its SSD `ssd` (by
    default the one `path` names: see :func:`split`)."""
    archive, entry = split(path)
    try:
        return _read(archive, cache, ssd or entry)
    except RecursionError:  # the carried TOML or the SSD nested a thousand deep
        raise SspError(f"{path}: nested too deeply (its XML or its {SCENARIO_ENTRY})") from None


def _read(path: Union[str, Path], cache: Optional[Path], ssd_name: str) -> Scenario:
    from fmpy import read_model_description

    path = Path(path)
    a = _Archive(path)
    if ssd_name not in a.names:
        others = sorted(n for n in a.names if n.endswith(".ssd"))
        raise a.fail(ssd_name, "no such SSD in the archive; it has "
                     + (", ".join(others) or "none"))
    root = a.xml(ssd_name)
    if root.tag != _t("ssd", "SystemStructureDescription"):
        raise a.fail(f"{ssd_name}: {_local(root.tag)}", "expected ssd:SystemStructureDescription "
                     f"in the namespace {NS['ssd']} (SSP 1.0)")
    version = root.get("version", "")
    if not _VERSION.match(version):
        raise a.fail(f"ssd:SystemStructureDescription version={version!r}",
                     "only SSP 1.0 archives are supported")
    system = root.find(_t("ssd", "System"))
    if system is None:
        raise a.fail("ssd:System", "missing")
    sysname = system.get("name", "")
    ssd_dir = posixpath.dirname(ssd_name)
    units = _units(root, a)
    where_cache = Path(cache) if cache is not None else cache_dir()

    # the system's own connectors: name -> (kind, type, unit)
    own: Dict[str, Tuple[str, str, Optional[str]]] = {}
    se_ = system.find(_t("ssd", "Connectors"))
    for c in ([] if se_ is None else se_.findall(_t("ssd", "Connector"))):
        cname, ckind = c.get("name", ""), c.get("kind", "")
        cwhat = f"ssd:System {sysname!r}: ssd:Connector {cname!r}"
        if ckind not in ("input", "output"):
            raise a.fail(cwhat, f"kind {ckind!r}: the system's own connectors are inputs or "
                         "outputs")
        if cname in own:
            raise a.fail(cwhat, "a second connector of that name")
        typ, unit = _type_of(c, a, cwhat)
        own[cname] = (ckind, typ, unit)
    elements = system.find(_t("ssd", "Elements"))
    if elements is None or not len(elements):
        raise a.fail(f"ssd:System {sysname!r}", "no ssd:Elements")

    # instance -> (variables by name, connectors: name -> (kind, type, unit))
    models: Dict[str, Dict[str, Any]] = {}
    connectors: Dict[str, Dict[str, Tuple[str, str, Optional[str]]]] = {}
    fmus: Dict[str, Dict[str, Any]] = {}
    for el in elements:
        kind = _local(el.tag)
        name = el.get("name", "")
        what = f"{kind} {name!r}"
        if kind == "ssd:System":
            raise a.fail(what, "nested systems are not supported (a flat system of "
                         "components only)")
        if kind != "ssd:Component":
            raise a.fail(what, "not supported (ssd:Component only)")
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*\Z", name):
            raise a.fail(what, "component names must be letters, digits and _")
        if name in fmus:
            raise a.fail(what, "a second component of that name")
        ctype = el.get("type", "application/x-fmu-sharedlibrary")
        if ctype != "application/x-fmu-sharedlibrary":
            raise a.fail(what, f"type {ctype!r} is not supported (FMUs only)")
        source = el.get("source")
        if not source:
            raise a.fail(what, "no source attribute")
        if "://" in source or source.startswith(("/", "file:")):
            raise a.fail(f"{what} source={source!r}", "only FMUs inside the archive are "
                         "supported (a relative path such as resources/Model.fmu)")
        entry = posixpath.normpath(posixpath.join(ssd_dir, source))
        if entry not in a.names:
            raise a.fail(f"{what} source={source!r}", "the FMU is missing from the archive")
        fmu_path = a.extract(entry, where_cache)
        try:  # the FMU is an archive of its own, as untrusted as the SSP
            with zipfile.ZipFile(fmu_path) as fz:
                archives.check(fz, lambda member, message: a.fail(
                    f"{what} source={source!r}", f"{member}: {message}"))
        except SspError:
            import shutil
            shutil.rmtree(fmu_path.parent, ignore_errors=True)  # nothing refused is kept
            raise
        except (zipfile.BadZipFile, OSError):
            pass  # read_model_description says what is wrong with it, below
        try:
            md = read_model_description(str(fmu_path), validate=False)
        except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions on bad files
            raise a.fail(f"{what} source={source!r}",
                         f"cannot read the FMU's model description: {exc}") from None
        if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
            raise a.fail(f"{what} source={source!r}",
                         "not an FMI 2.0 or 3.0 co-simulation FMU")
        variables = {v.name: v for v in md.modelVariables}
        models[name] = variables
        ident = md.coSimulation.modelIdentifier
        # connectors: checked against the model description
        cons: Dict[str, Tuple[str, str, Optional[str]]] = {}
        ce = el.find(_t("ssd", "Connectors"))
        for c in ([] if ce is None else ce.findall(_t("ssd", "Connector"))):
            cname, ckind = c.get("name", ""), c.get("kind", "")
            cwhat = f"ssd:Connector {name}.{cname}"
            typ, unit = _type_of(c, a, cwhat)
            v = variables.get(cname)
            if v is None:
                import difflib
                close = difflib.get_close_matches(cname, list(variables), n=1)
                raise a.fail(cwhat, f"{ident} has no variable {cname!r}"
                             + (f"; did you mean {close[0]!r}?" if close else ""))
            if ckind != v.causality and not (ckind == "parameter"
                                             and v.causality == "parameter"):
                raise a.fail(cwhat, f"kind {ckind!r}, but {ident}.{cname} is {v.causality}")
            vtype = _ssp_type(v)
            if typ and typ != vtype:
                raise a.fail(cwhat, f"type mismatch: the connector is {typ}, "
                             f"{ident}.{cname} is {v.type}")
            if typ == "Real" and unit and _unit_of(v) and not _same(unit, _unit_of(v), units):
                raise a.fail(cwhat, f"unit mismatch: the connector is [{unit}], "
                             f"{ident}.{cname} is [{_unit_of(v)}]")
            cons[cname] = (ckind, typ or vtype, unit or _unit_of(v))
        connectors[name] = cons
        # parameter bindings
        params: Dict[str, Any] = {}
        inputs: Dict[str, Any] = {}
        be = el.find(_t("ssd", "ParameterBindings"))
        for bi, b in enumerate([] if be is None else be.findall(_t("ssd", "ParameterBinding"))):
            bwhat = f"{what}: ssd:ParameterBinding[{bi}]"
            if b.find(_t("ssd", "ParameterMapping")) is not None:
                raise a.fail(f"{bwhat}: ssd:ParameterMapping", "parameter mappings are not "
                             "supported")
            prefix = b.get("prefix", "")
            sets = []
            if b.get("source"):
                if b.get("sourceBase", "SSD") != "SSD":
                    raise a.fail(bwhat, "sourceBase other than SSD is not supported")
                sv = posixpath.normpath(posixpath.join(ssd_dir, b.get("source")))
                sroot = a.xml(sv)
                if sroot.tag != _t("ssv", "ParameterSet"):
                    raise a.fail(sv, f"{_local(sroot.tag)}: expected ssv:ParameterSet")
                sets.append(sroot)
            else:
                pv = b.find(_t("ssd", "ParameterValues"))
                if pv is not None:
                    sets.extend(pv.findall(_t("ssv", "ParameterSet")))
            for ps in sets:
                pe = ps.find(_t("ssv", "Parameters"))
                for p in ([] if pe is None else pe.findall(_t("ssv", "Parameter"))):
                    pname = p.get("name", "")
                    if prefix and pname.startswith(prefix):
                        pname = pname[len(prefix):]
                    pwhat = f"ssv:Parameter {name}.{pname}"
                    typ, unit = _type_of(p, a, pwhat)
                    if not typ:
                        raise a.fail(pwhat, "no ssv:Real, ssv:Integer, ssv:Boolean or "
                                     "ssv:String value")
                    v = variables.get(pname)
                    if v is None:
                        import difflib
                        close = difflib.get_close_matches(pname, list(variables), n=1)
                        raise a.fail(pwhat, f"{ident} has no variable {pname!r}"
                                     + (f"; did you mean {close[0]!r}?" if close else ""))
                    vtype = _ssp_type(v)
                    if typ != vtype:
                        raise a.fail(pwhat, f"type mismatch: the value is {typ}, "
                                     f"{ident}.{pname} is {v.type}")
                    if unit and _unit_of(v) and not _same(unit, _unit_of(v), units):
                        raise a.fail(pwhat, f"unit mismatch: the value is in [{unit}], "
                                     f"{ident}.{pname} is [{_unit_of(v)}]")
                    child = next(ch for ch in p if _local(ch.tag).endswith(":" + typ))
                    value = _value(child.get("value"), typ, a, pwhat)
                    if v.causality == "input":
                        inputs[pname] = value
                    elif v.causality == "parameter":
                        params[pname] = value
                    else:
                        raise a.fail(pwhat, f"{ident}.{pname} is {v.causality}, not a "
                                     "parameter or input")
        spec: Dict[str, Any] = {"fmu": str(fmu_path)}
        if params:
            spec["parameters"] = params
        if inputs:
            spec["inputs"] = inputs
        fmus[name] = spec

    # connections
    conns: Dict[str, str] = {}
    driven: List[str] = []     # component inputs fed by a system input
    ce = system.find(_t("ssd", "Connections"))
    for c in ([] if ce is None else ce.findall(_t("ssd", "Connection"))):
        se, sc_, ee, ec = (c.get("startElement"), c.get("startConnector"),
                           c.get("endElement"), c.get("endConnector"))
        cwhat = f"ssd:Connection {se or sysname}.{sc_} -> {ee or sysname}.{ec}"
        if not se and not ee:
            raise a.fail(cwhat, "connects two connectors of the system itself")
        if not se or not ee:   # to or from a connector of the system itself
            _own_connection(a, c, cwhat, own, connectors, units)
            if ee:  # an input driven from outside: left open on purpose, not forgotten
                driven.append(f"{ee}.{ec}")
            continue
        for child in c:
            if _local(child.tag) != "ssd:Annotations" and \
                    not _local(child.tag).endswith("ConnectionGeometry"):
                raise a.fail(f"{cwhat}: {_local(child.tag)}", "transformations on a "
                             "connection are not supported")
        for elem, con in ((se, sc_), (ee, ec)):
            if elem not in connectors:
                raise a.fail(cwhat, f"no component {elem!r}; components: "
                             + ", ".join(connectors))
            if con not in connectors[elem]:
                import difflib
                close = difflib.get_close_matches(con or "", list(connectors[elem]), n=1)
                raise a.fail(cwhat, f"component {elem!r} has no connector {con!r}"
                             + (f"; did you mean {close[0]!r}?" if close else ""))
        (sk, st, su), (ek, et, eu) = connectors[se][sc_], connectors[ee][ec]
        if sk != "output" or ek != "input":
            raise a.fail(cwhat, f"connects a {sk} to a {ek}; cosim connects outputs to inputs")
        if st != et:
            raise a.fail(cwhat, f"type mismatch: {se}.{sc_} is {st}, {ee}.{ec} is {et}")
        if su and eu and not _same(su, eu, units):
            raise a.fail(cwhat, f"unit mismatch: {se}.{sc_} [{su}] -> {ee}.{ec} [{eu}]")
        key = f"{ee}.{ec}"
        if key in conns:
            raise a.fail(cwhat, f"{key} is already connected to {conns[key]}")
        conns[key] = f"{se}.{sc_}"

    # the experiment: the SSD's, then the carried scenario, then the defaults
    doc: Dict[str, Any] = {}
    if SCENARIO_ENTRY in a.names:
        try:
            doc = tomllib.loads(a.zip.read(SCENARIO_ENTRY).decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise a.fail(SCENARIO_ENTRY, f"malformed TOML: {exc}") from None
        except RecursionError:
            raise a.fail(SCENARIO_ENTRY, "malformed TOML: nested too deeply") from None
    for key in ("fmus", "connections", "auto_connect"):
        doc.pop(key, None)
    if "name" not in doc:
        from cosim.formats.scenario import file_name_safe
        doc["name"] = root.get("name") if file_name_safe(root.get("name")) else path.stem
    sim = dict(doc.get("simulation") or {})
    de = root.find(_t("ssd", "DefaultExperiment"))
    if de is not None:
        for attr, key in (("startTime", "start"), ("stopTime", "stop")):
            if de.get(attr) is not None:
                sim[key] = _value(de.get(attr), "Real", a, f"ssd:DefaultExperiment {attr}")
        for an in de.iter(_t("ssc", "Annotation")):
            if an.get("type") == OSP_ANNOTATION:
                fs = an.find(f"{_t('osp', 'Algorithm')}/{_t('osp', 'FixedStepAlgorithm')}")
                if fs is not None:
                    sim["step"] = _value(fs.get("baseStepSize"), "Real", a,
                                         "osp:FixedStepAlgorithm baseStepSize")
    doc["simulation"] = sim
    auto, explicit = _by_name(models, fmus, conns)
    doc["auto_connect"] = auto
    doc["fmus"] = fmus
    if explicit:
        doc["connections"] = explicit
    if driven:
        carried = list((doc.get("open") or {}).get("inputs") or [])
        doc["open"] = {"inputs": carried + [k for k in driven if k not in carried]}
    try:
        return loads(dumps(_order(doc)), source=path)
    except SspError:
        raise
    except ScenarioError as exc:  # the carried scenario's own keys: same message, typed
        raise SspError(str(exc)) from None


def _own_connection(a: "_Archive", c: ET.Element, cwhat: str, own, connectors, units) -> None:
    """Check a connection between a component and a connector of the system itself: a
    system input to a component input, or a component output to a system output."""
    se, sc_, ee, ec = (c.get("startElement"), c.get("startConnector"),
                       c.get("endElement"), c.get("endConnector"))
    outward = bool(se)   # component -> system
    name, (elem, con) = (ec, (se, sc_)) if outward else (sc_, (ee, ec))
    if name not in own:
        import difflib
        close = difflib.get_close_matches(name or "", list(own), n=1)
        raise a.fail(cwhat, f"the system has no connector {name!r}"
                     + (f"; did you mean {close[0]!r}?" if close else ""))
    if elem not in connectors:
        raise a.fail(cwhat, f"no component {elem!r}; components: " + ", ".join(connectors))
    if con not in connectors[elem]:
        import difflib
        close = difflib.get_close_matches(con or "", list(connectors[elem]), n=1)
        raise a.fail(cwhat, f"component {elem!r} has no connector {con!r}"
                     + (f"; did you mean {close[0]!r}?" if close else ""))
    (ok, ot, ou), (ck, ct, cu) = own[name], connectors[elem][con]
    want = ("output", "output") if outward else ("input", "input")
    if (ok, ck) != want:
        raise a.fail(cwhat, f"the system's {name!r} is an {ok} and {elem}.{con} an {ck}: a "
                     f"system output takes a component's output, a system input feeds a "
                     f"component's input")
    if ot and ot != ct:
        raise a.fail(cwhat, f"type mismatch: the system's {name!r} is {ot}, {elem}.{con} is {ct}")
    if ou and cu and not _same(ou, cu, units):
        raise a.fail(cwhat, f"unit mismatch: the system's {name!r} [{ou}], {elem}.{con} [{cu}]")


def _by_name(models, fmus, conns: Dict[str, str]) -> Tuple[bool, Dict[str, str]]:
    """(auto_connect, the explicit connections) that give exactly the SSD's connections:
    connection by name (cosim.engine.system) with the connections it would not make as overrides,
    when the SSD holds every connection by name; else every connection explicit. So an
    export of a scenario reads back as the scenario, and an edited SSD as it is."""
    outputs: Dict[str, List[str]] = {}
    for inst, variables in models.items():
        for v in variables.values():
            if v.causality == "output":
                outputs.setdefault(v.name, []).append(inst)
    by_name = {}
    for inst, variables in models.items():
        constants = fmus[inst].get("inputs", {})
        for v in variables.values():
            if v.causality == "input" and v.name not in constants:
                srcs = [i for i in outputs.get(v.name, []) if i != inst]
                if len(srcs) == 1:
                    by_name[f"{inst}.{v.name}"] = f"{srcs[0]}.{v.name}"
    if not all(k in conns for k in by_name):
        return False, dict(conns)
    return True, {k: src for k, src in conns.items() if by_name.get(k) != src}


def _order(doc: Dict[str, Any]) -> Dict[str, Any]:
    first = ("name", "description", "auto_connect")
    return {**{k: doc[k] for k in first if k in doc},
            **{k: v for k, v in doc.items() if k not in first}}


def _same(u1: str, u2: str, units: Dict[str, Tuple]) -> bool:
    if u1 == u2:
        return True
    return u1 in units and u2 in units and units[u1] == units[u2]
