"""The whole system as one SSP 1.0 archive (docs/ssp.md): `cosim export`, the archive against the
official SSP 1.0 schemas, the archive read back into the TOML's Scenario and run bit for bit
equal, bad archives as one-line errors with exit status 2, and the archive run unchanged in
libcosim and FMPy (each in a fresh interpreter, cosim.interop.ssp_tools) against cosim's master."""
from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import cli
from cosim.formats import scenario as scenario_mod
from cosim.formats.ssp import (CONNECTORS_SSD, NS, PARAMETER_SET, SCENARIO_ENTRY, SSD_NAME,
                               SspError, read)
from cosim.formats.ssp.toml_text import dumps, scenario_doc
from fixtures.processes import HANG  # a hang guard, never a speed limit

SCHEMA_DIR = Path(__import__("fmpy.ssp", fromlist=["x"]).__file__).with_name("schema")


# ---------------------------------------------------------------------------- no FMUs
@pytest.mark.parametrize("name", sorted(scenario_mod.shipped()))
def test_the_carried_scenario_toml_reads_back_to_the_same_scenario(name):
    sc = scenario_mod.resolve(name).with_parameters({"plant.n_s": 3, "controller.kp_f": 0.25,
                                                     "environment.mu": True})
    back = scenario_mod.loads(dumps(scenario_doc(sc, with_system=True)), name=sc.name)
    assert dataclasses.replace(back, source=None) == dataclasses.replace(sc, source=None)


# ---------------------------------------------------------------------------- fixtures
pytestmark = pytest.mark.usefixtures("unpack_cache")


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus.folder()


def _export(fmu_dir, out, *args):
    assert cli.main(["export", *map(str, args), "--fmus", str(fmu_dir), "--out", str(out)]) == 0


@pytest.fixture(scope="module")
def rigid(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp")
    _export(fmu_dir, out, "rigid-30s")
    return out / "rigid-30s.ssp"


def _ssd(path, entry=SSD_NAME) -> bytes:
    return zipfile.ZipFile(path).read(entry)


# ---------------------------------------------------------------------------- the archive
def _validate(path, entry=SSD_NAME):
    from lxml import etree
    ssd_schema = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureDescription.xsd"))
    ssv_schema = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureParameterValues.xsd"))
    root = etree.fromstring(_ssd(path, entry))
    assert ssd_schema.validate(root), f"{path.name}: {ssd_schema.error_log}"
    # the inline parameter sets sit in an xs:any (lax) of the SSD schema: validate them too
    sets = root.findall(".//ssd:ParameterValues/ssv:ParameterSet", namespaces=NS)
    for ps in sets:
        assert ssv_schema.validate(etree.ElementTree(ps)), f"{path.name}: {ssv_schema.error_log}"
    return root, sets


@pytest.mark.fmu
@pytest.mark.parametrize("name", sorted(scenario_mod.shipped()))
def test_every_export_validates_against_the_ssp_1_0_schemas(name, fmu_dir, tmp_path):
    args = [name]
    if name.startswith("rigid-30s"):  # parameters and a constant input in the parameter set
        args += ["--set", "plant.n_s=3", "--set", "controller.kp_f=0.25"]
    _export(fmu_dir, tmp_path, *args)
    path = tmp_path / f"{scenario_mod.resolve(name).name}.ssp"
    root, sets = _validate(path)
    _validate(path, CONNECTORS_SSD)
    # one name for every component's set: the one argument Ecos needs to apply them all
    assert {ps.get("name") for ps in sets} <= {PARAMETER_SET}
    text = _ssd(path).decode()
    # the literal prefixes libcosim's parser matches, all four namespaces declared on the root
    head = text.split(">", 2)[1]
    assert head.lstrip().startswith("<ssd:SystemStructureDescription")
    for prefix in ("ssd", "ssc", "ssv", "osp"):
        assert f'xmlns:{prefix}="{NS[prefix]}"' in head
    assert 'version="1.0"' in head
    assert re.search(r'<ssc:Annotation type="com.opensimulationplatform">\s*<osp:Algorithm>\s*'
                     r'<osp:FixedStepAlgorithm baseStepSize="0.002" />', text)
    if name.startswith("rigid-30s"):
        assert len(sets) == 2
    else:   # every shipped scenario sets a parameter (the controller's duration at least)
        assert sets


@pytest.mark.fmu
def test_the_archive_holds_the_fmus_every_connection_typed_connectors_and_units(rigid, fmu_dir):
    from cosim.engine.system import build_system
    sc = scenario_mod.resolve("rigid-30s")
    system = build_system(sc, fmu_dir=fmu_dir)
    z = zipfile.ZipFile(rigid)
    assert sorted(n for n in z.namelist() if n.startswith("resources/")) == [
        "resources/FlexibleManipulator.fmu", "resources/HybridController.fmu",
        "resources/RigidEnvironment.fmu"]
    for inst in sc.instances:
        assert z.read(f"resources/{inst.fmu}.fmu") == (fmu_dir / f"{inst.fmu}.fmu").read_bytes()
    root, _ = _validate(rigid)
    q = lambda p, t: f"{{{NS[p]}}}{t}"  # noqa: E731
    conns = {(c.get("startElement") + "." + c.get("startConnector"),
              c.get("endElement") + "." + c.get("endConnector"))
             for c in root.iter(q("ssd", "Connection"))
             if c.get("startElement") and c.get("endElement")}
    # auto-connected ones included: every input of the port contract is driven
    assert conns == {(c.source.key, c.target.key) for c in system.connections}
    assert len(conns) == len(system.connections) >= 21
    units = {u.get("name"): u.find(q("ssc", "BaseUnit")).attrib
             for u in root.iter(q("ssc", "Unit"))}
    assert units["N"] == {"kg": "1", "m": "1", "s": "-2"}
    assert units["N.s/m"] == {"kg": "1", "s": "-1"}
    assert units["1"] == {}
    seen = set()
    for comp in root.iter(q("ssd", "Component")):
        fmu = system.fmus[comp.get("name")]
        for c in comp.iter(q("ssd", "Connector")):
            v = fmu.variables[c.get("name")]
            (typ,) = list(c)
            assert typ.tag == q("ssc", v.type) and c.get("kind") == v.causality
            if v.type == "Real":
                assert typ.get("unit") == (v.unit or v.declaredType.unit)
                seen.add(typ.get("unit"))
    assert seen <= set(units)
    assert any(c.get("name") == "in_contact" and c.find(q("ssc", "Boolean")) is not None
               for c in root.iter(q("ssd", "Connector")))
    de = root.find(q("ssd", "DefaultExperiment"))
    assert (de.get("startTime"), de.get("stopTime")) == ("0.0", "30.0")
    assert SCENARIO_ENTRY in z.namelist()


@pytest.mark.fmu
def test_the_system_has_connectors_for_the_record_and_the_inputs_nothing_drives(rigid,
                                                                                  fmu_dir):
    from cosim.engine.system import build_system
    system = build_system(scenario_mod.resolve("rigid-30s"), fmu_dir=fmu_dir)
    root, _ = _validate(rigid, CONNECTORS_SSD)
    q = lambda p, t: f"{{{NS[p]}}}{t}"  # noqa: E731
    own = {c.get("name"): (c.get("kind"), c[0].tag.rpartition("}")[2], c[0].get("unit"))
           for c in root.find(f"{q('ssd', 'System')}/{q('ssd', 'Connectors')}")}
    record = [p for p in system.record if p.causality == "output"]
    assert len(record) == 21 and system.unconnected == ["controller.x_ref",
                                                        "controller.force_ref"]
    assert own == {**{k.replace(".", "_"): ("input", "Real", system.port(k).unit)
                      for k in system.unconnected},
                   **{p.key.replace(".", "_"): ("output", "Real", p.unit) for p in record}}
    assert own["plant_tip_x"] == ("output", "Real", "m")
    assert own["controller_force_ref"] == ("input", "Real", "N")
    # each connected to its component: outward from an output, inward to an input
    links = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
              c.get("endConnector")) for c in root.iter(q("ssd", "Connection"))
             if not (c.get("startElement") and c.get("endElement"))}
    assert links == {*((p.instance, p.name, None, p.key.replace(".", "_")) for p in record),
                     (None, "controller_x_ref", "controller", "x_ref"),
                     (None, "controller_force_ref", "controller", "force_ref")}
    # the controller shows the inputs it is driven through
    ctrl = next(c for c in root.iter(q("ssd", "Component")) if c.get("name") == "controller")
    kinds = {c.get("name"): c.get("kind") for c in ctrl.iter(q("ssd", "Connector"))}
    assert kinds["x_ref"] == kinds["force_ref"] == "input"


@pytest.mark.fmu
def test_the_default_ssd_has_no_connectors_of_the_system_and_the_variant_has_them(rigid):
    from lxml import etree
    z = zipfile.ZipFile(rigid)
    assert sorted(n for n in z.namelist() if n.endswith(".ssd")) == [CONNECTORS_SSD, SSD_NAME]
    plain, full = (etree.fromstring(z.read(n)) for n in (SSD_NAME, CONNECTORS_SSD))
    ns = {"ssd": NS["ssd"]}
    assert plain.find("ssd:System/ssd:Connectors", ns) is None
    assert full.find("ssd:System/ssd:Connectors", ns) is not None
    # every connection of the default between two components (libcosim and Ecos take no other)
    assert all(c.get("startElement") and c.get("endElement")
               for c in plain.iterfind(".//ssd:Connection", ns))
    assert len(plain.findall(".//ssd:Connection", ns)) == \
        len(full.findall(".//ssd:Connection", ns)) - 23
    # x_ref and force_ref: no connector where nothing connects them
    names = {c.get("name") for c in plain.iterfind(
        ".//ssd:Component[@name='controller']/ssd:Connectors/ssd:Connector", ns)}
    assert "x_ref" not in names and "tip_x" not in names and "tau1" in names


@pytest.mark.fmu
def test_a_run_takes_the_ssd_the_path_names_inside_the_archive(rigid, tmp_path, capsys):
    """NAME.ssp is its default SSD, NAME.ssp/OTHER.ssd another one of the archive; both run
    the same system (the system's own connectors drive and show nothing cosim records)."""
    from cosim.formats.ssp.reader import split
    assert split(rigid) == (rigid, SSD_NAME)
    assert split(rigid / CONNECTORS_SSD) == (rigid, CONNECTORS_SSD)
    a, b = read(rigid), read(rigid / CONNECTORS_SSD)
    assert dataclasses.replace(a, source=None) == dataclasses.replace(b, source=None)
    import cosim
    ra = cosim.run(a.with_simulation(stop=0.02), plot=False).result
    rb = cosim.run(rigid / CONNECTORS_SSD, stop=0.02, plot=False).result
    assert ra.completed and np.array_equal(ra.data, rb.data)
    assert cli.main(["run", str(rigid / CONNECTORS_SSD), "--stop", "0.01", "--out",
                     str(tmp_path), "-q", "--no-plot"]) == 0
    capsys.readouterr()
    assert cli.main(["run", str(rigid / "Other.ssd"), "--out", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert (f"{rigid}: Other.ssd: no such SSD in the archive; it has {CONNECTORS_SSD}, "
            f"{SSD_NAME}") in err


@pytest.mark.fmu
def test_fmu_manipulation_toolbox_makes_one_fmu_of_the_archive_alone(rigid, tmp_path):
    """No outputs listed by hand, no unconnected input, no description of the links."""
    import logging
    from fmpy import read_model_description
    from fmu_manipulation_toolbox.assembly import Assembly
    from cosim.exporters.ssp import promote
    # the toolbox reads only SystemStructure.ssd: the variant with the system's connectors
    # made the default of a copy
    promote(rigid, CONNECTORS_SSD, tmp_path / "rigid-30s.ssp")
    assert _ssd(tmp_path / "rigid-30s.ssp") == _ssd(rigid, CONNECTORS_SSD)
    assert _ssd(tmp_path / "rigid-30s.ssp", CONNECTORS_SSD) == _ssd(rigid)
    errors = []
    handler = logging.Handler(logging.ERROR)
    handler.emit = lambda record: errors.append(record.getMessage())
    logger = logging.getLogger("fmu_manipulation_toolbox")
    logger.addHandler(handler)
    try:
        Assembly("rigid-30s.ssp", fmu_directory=tmp_path, default_step_size=0.002).make_fmu()
    finally:
        logger.removeHandler(handler)
    assert errors == []
    md = read_model_description(str(tmp_path / "rigid-30s.fmu"))
    by = {c: [v.name for v in md.modelVariables if v.causality == c]
          for c in ("input", "output")}
    assert by["input"] == ["controller_x_ref", "controller_force_ref"]
    assert len(by["output"]) == 21 and by["output"][0] == "plant_tip_x"
    assert "environment_force_normal" in by["output"]


@pytest.mark.fmu
def test_reading_the_archive_gives_the_scenario_of_the_toml(fmu_dir, tmp_path):
    from cosim.engine.system import build_system
    sc = scenario_mod.resolve("rigid-30s").with_parameters(
        {"plant.n_s": 3, "controller.kp_f": 0.25})
    sc = dataclasses.replace(sc, instances=tuple(
        dataclasses.replace(i, inputs=(("cutting_force", 0.125),)) if i.name == "plant" else i
        for i in sc.instances))
    import cosim
    back = read(cosim.export(sc, tmp_path, fmus=fmu_dir))
    for f in ("name", "description", "simulation", "record", "metrics", "expect", "paper"):
        assert getattr(back, f) == getattr(sc, f), f
    for a, b in zip(back.instances, sc.instances):
        assert (a.name, dict(a.parameters), dict(a.inputs)) == \
            (b.name, {k: float(v) if k == "kp_f" else v for k, v in b.parameters}, dict(b.inputs))
        assert Path(a.fmu).read_bytes() == (fmu_dir / f"{b.fmu}.fmu").read_bytes()
    # the SSD holds every connection by name: read back as connection by name, as the TOML
    assert back.auto_connect and back.connections == sc.connections == ()
    got = {(c.source.key, c.target.key) for c in build_system(back).connections}
    want = build_system(sc, fmu_dir=fmu_dir).connections
    assert got == {(c.source.key, c.target.key) for c in want}


@pytest.mark.fmu
def test_an_edited_ssd_runs_as_it_is_written(rigid, tmp_path):
    from cosim.engine.system import build_system
    # one connection by name removed: the input stays unconnected, not connected again
    cut = _variant(rigid, tmp_path / "cut.ssp", ssd=lambda t: re.sub(
        r'\s*<ssd:Connection startElement="environment" startConnector="damping"[^>]*/>', "", t))
    sc = read(cut)
    assert not sc.auto_connect and len(sc.connections) >= 20
    with pytest.raises(scenario_mod.ScenarioError, match=r"neither connected.*plant\.damping"):
        build_system(sc)    # an input nothing drives is refused, not run on its start value
    import dataclasses
    system = build_system(dataclasses.replace(sc, open_inputs=sc.open_inputs + ("plant.damping",)))
    assert "plant.damping" in system.unconnected
    assert "plant.damping" not in {c.target.key for c in system.connections}
    # one connection moved to another output: an override of the connection by name
    moved = _variant(rigid, tmp_path / "moved.ssp", ssd=_sub(
        'startElement="environment" startConnector="normal_x" endElement="plant"',
        'startElement="environment" startConnector="normal_y" endElement="plant"'))
    sc = read(moved)
    assert sc.auto_connect and sc.connections == (("plant.normal_x", "environment.normal_y"),)


@pytest.mark.fmu
def test_run_of_the_archive_equals_the_toml_run_bit_for_bit(rigid, fmu_dir, tmp_path, capsys):
    import cosim
    sc = scenario_mod.resolve("rigid-30s").with_simulation(stop=0.3)
    toml = cosim.run(sc, fmus=fmu_dir, plot=False).result
    ssp = cosim.run(read(rigid).with_simulation(stop=0.3), plot=False).result
    assert toml.completed and ssp.completed and ssp.names == toml.names
    assert np.array_equal(ssp.time, toml.time) and np.array_equal(ssp.data, toml.data)
    # and through the commands that take a scenario
    out = tmp_path / "out"
    assert cli.main(["run", str(rigid), "--stop", "0.1", "--out", str(out), "-q",
                     "--no-plot"]) == 0
    assert "rigid-30s: completed 0.1 of 0.1 s" in capsys.readouterr().out
    assert cli.main(["bench", str(rigid), "--stop", "0.1"]) == 0
    assert "per macro step" in capsys.readouterr().out
    cli.main(["check", str(rigid), "--stop", "0.1", "--out", str(out), "-q"])
    assert re.search(r"^(PASS|FAIL) rigid-30s", capsys.readouterr().out, re.M)
    assert cli.main(["compare", str(rigid), "--stop", "0.02", "--out", str(out), "-q",
                     "--no-plot"]) in (0, 1)
    assert "rigid-30s: co-simulation" in capsys.readouterr().out
    assert (out / "rigid-30s.compare.json").is_file()


# ---------------------------------------------------------------------------- bad archives
def _variant(src: Path, dst: Path, ssd=None, drop=(), base=SSD_NAME):
    """A copy of archive `src` with the SSD text changed by `ssd(text)` and entries dropped;
    its default SSD taken from the archive's SSD `base`."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for info in zi.infolist():
            if info.filename in drop:
                continue
            data = zi.read(base if info.filename == SSD_NAME else info.filename)
            if info.filename == SSD_NAME and ssd is not None:
                data = ssd(data.decode()).encode()
            zo.writestr(info, data)
    return dst


def _sub(old, new, count=1):
    def f(text):
        assert old in text, old
        return text.replace(old, new, count)
    return f


_PLANT_TIP_X = ('startElement="plant" startConnector="tip_x" endElement="environment" '
                'endConnector="tip_x"')
_COMPONENT = '<ssd:Component name="environment"'

BAD = {
    "missing-fmu": (dict(drop=("resources/RigidEnvironment.fmu",)),
                    "ssd:Component 'environment' source='resources/RigidEnvironment.fmu': "
                    "the FMU is missing from the archive"),
    "unknown-connector": (dict(ssd=_sub(_PLANT_TIP_X, _PLANT_TIP_X.replace(
        'endConnector="tip_x"', 'endConnector="tip_xx"'))),
        "ssd:Connection plant.tip_x -> environment.tip_xx: component 'environment' has no "
        "connector 'tip_xx'; did you mean 'tip_x'?"),
    "unit-mismatch": (dict(ssd=_sub(_PLANT_TIP_X, _PLANT_TIP_X.replace(
        'startConnector="tip_x"', 'startConnector="tip_vx"'))),
        "ssd:Connection plant.tip_vx -> environment.tip_x: unit mismatch: plant.tip_vx [m/s] "
        "-> environment.tip_x [m]"),
    "type-mismatch": (dict(ssd=_sub(_PLANT_TIP_X, _PLANT_TIP_X.replace(
        'startElement="plant" startConnector="tip_x"',
        'startElement="environment" startConnector="in_contact"'))),
        "ssd:Connection environment.in_contact -> environment.tip_x: type mismatch: "
        "environment.in_contact is Boolean, environment.tip_x is Real"),
    "connector-unit": (dict(ssd=_sub('<ssd:Connector name="tip_x" kind="output">\n'
                                     '            <ssc:Real unit="m" />',
                                     '<ssd:Connector name="tip_x" kind="output">\n'
                                     '            <ssc:Real unit="m/s" />')),
                       "ssd:Connector plant.tip_x: unit mismatch: the connector is [m/s], "
                       "FlexibleManipulator.tip_x is [m]"),
    "connector-type": (dict(ssd=_sub('<ssd:Connector name="tip_x" kind="output">\n'
                                     '            <ssc:Real unit="m" />',
                                     '<ssd:Connector name="tip_x" kind="output">\n'
                                     '            <ssc:Integer />')),
                       "ssd:Connector plant.tip_x: type mismatch: the connector is Integer, "
                       "FlexibleManipulator.tip_x is Real"),
    "malformed-xml": (dict(ssd=lambda t: t.replace("</ssd:Elements>", "</ssd:Element>")),
                      "SystemStructure.ssd: malformed XML at line"),
    "nested-system": (dict(ssd=_sub(_COMPONENT, '<ssd:System name="inner" />' + _COMPONENT)),
                      "ssd:System 'inner': nested systems are not supported"),
    # the system's own connectors: in the variant, made an archive's default
    "own-connector-unknown": (dict(base=CONNECTORS_SSD,
                                   ssd=_sub('endConnector="plant_tip_x"',
                                            'endConnector="plant_tip_xx"')),
                              "ssd:Connection plant.tip_x -> rigid-30s.plant_tip_xx: the "
                              "system has no connector 'plant_tip_xx'; did you mean "
                              "'plant_tip_x'?"),
    "own-connector-kind": (dict(base=CONNECTORS_SSD,
                                ssd=_sub('<ssd:Connector name="plant_tip_x" kind="output">',
                                         '<ssd:Connector name="plant_tip_x" kind="input">')),
                           "ssd:Connection plant.tip_x -> rigid-30s.plant_tip_x: the system's "
                           "'plant_tip_x' is an input and plant.tip_x an output"),
    "own-connector-both": (dict(base=CONNECTORS_SSD,
                                ssd=_sub('startElement="plant" startConnector="tip_x" '
                                         'endConnector="plant_tip_x"',
                                         'startConnector="controller_x_ref" '
                                         'endConnector="plant_tip_x"')),
                           "connects two connectors of the system itself"),
    "ssp-2": (dict(ssd=_sub('version="1.0" name="rigid-30s"', 'version="2.0" name="rigid-30s"')),
              "ssd:SystemStructureDescription version='2.0': only SSP 1.0 archives are "
              "supported"),
}


@pytest.mark.fmu
@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_archive_is_a_one_line_error_naming_the_element_exit_2(case, rigid, tmp_path,
                                                                     capsys):
    kw, message = BAD[case]
    bad = _variant(rigid, tmp_path / f"{case}.ssp", **kw)
    with pytest.raises(SspError) as info:
        read(bad)
    assert isinstance(info.value, ValueError) and message in str(info.value)
    assert cli.main(["run", str(bad), "--out", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"cosim run: error: {bad}: ")
    assert message in err and "Traceback" not in err


@pytest.mark.fmu
def test_the_command_line_reports_a_bad_archive_without_a_traceback(rigid, tmp_path):
    bad = _variant(rigid, tmp_path / "bad.ssp", drop=("resources/HybridController.fmu",))
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "check", str(bad), "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "ssd:Component 'controller'" in r.stderr and "missing from the archive" in r.stderr


# ---------------------------------------------------------------------------- other tools
# parameters that act within the first 0.03 s (beam discretisation, surface stiffness,
# force gain), so that a tool that dropped the parameter set would differ
SETS = ("plant.n_s=4", "environment.k_contact=50000.0", "controller.kp_f=0.8")


@pytest.fixture(scope="module")
def short_runs(fmu_dir, tmp_path_factory):
    """rigid-30s under Jacobi to 0.03 s, with SETS: exported, then run by cosim from the
    TOML (with and without SETS) and by libcosim and FMPy from the archive, each in a fresh
    process (cosim.interop.ssp_tools)."""
    from cosim.interop.ssp_tools import run_in_subprocess
    out = tmp_path_factory.mktemp("short")
    args = ["rigid-30s", "--algorithm", "jacobi", "--stop", "0.03"]
    for a in SETS:
        args += ["--set", a]
    _export(fmu_dir, out, *args)
    ssp = out / "rigid-30s.ssp"
    runs = {"archive": ssp}
    kw = dict(stop=0.03, algorithm="jacobi", fmu_dir=fmu_dir)
    runs["cosim"] = run_in_subprocess("cosim", "rigid-30s", out / "cosim.npz", sets=SETS, **kw)
    runs["cosim-defaults"] = run_in_subprocess("cosim", "rigid-30s", out / "defaults.npz", **kw)
    runs["libcosim"] = run_in_subprocess("libcosim", ssp, out / "libcosim.npz")
    runs["fmpy"] = run_in_subprocess("fmpy", ssp, out / "fmpy.npz")
    return runs


@pytest.mark.fmu
def test_libcosim_runs_the_archive_unchanged_as_cosim_jacobi_does(short_runs):
    from cosim.interop.ssp_tools import max_difference
    lc, cs = short_runs["libcosim"], short_runs["cosim"]
    assert bool(lc["_completed"]) and bool(cs["_completed"]), (lc["_error"], cs["_error"])
    assert len(lc["time"]) == len(cs["time"]) == 15
    assert np.array_equal(lc["time"], cs["time"])
    assert len([k for k in cs if not k.startswith("_") and k != "time" and k in lc]) >= 30
    diff, key, t = max_difference(cs, lc)
    assert diff < 1e-9, (key, t)
    # the parameter set was applied: without it the runs part at once
    assert max_difference(short_runs["cosim-defaults"], lc)[0] > 1e-6


@pytest.mark.fmu
def test_fmpy_runs_the_archive_with_its_parameter_set_passed_explicitly(short_runs):
    fp = short_runs["fmpy"]
    assert bool(fp["_completed"]), fp["_error"]
    # FMPy sums its time step by step: equal but for the rounding of the sum
    assert np.allclose(fp["time"], short_runs["cosim"]["time"], rtol=0, atol=1e-12)
    # the surface stiffness of SETS, as the environment reports it (its default is 1e5 N/m)
    assert np.all(fp["environment.stiffness"] == 50000.0)
    assert np.all(short_runs["cosim-defaults"]["environment.stiffness"] == 100000.0)


# ---------------------------------------------------------------------------- full length
@pytest.fixture(scope="module")
def full_runs(fmu_dir, tmp_path_factory):
    """The exported rigid-30s under Jacobi, 30 s, in libcosim and FMPy, and cosim's
    `run rigid-30s --algorithm jacobi` from the TOML, each in a fresh process."""
    from cosim.interop.ssp_tools import run_in_subprocess
    out = tmp_path_factory.mktemp("full")
    _export(fmu_dir, out, "rigid-30s", "--algorithm", "jacobi")
    ssp = out / "rigid-30s.ssp"
    return {"archive": ssp,
            "cosim": run_in_subprocess("cosim", "rigid-30s", out / "cosim.npz",
                                       algorithm="jacobi", fmu_dir=fmu_dir),
            "libcosim": run_in_subprocess("libcosim", ssp, out / "libcosim.npz"),
            "fmpy": run_in_subprocess("fmpy", ssp, out / "fmpy.npz")}


@pytest.mark.fmu
@pytest.mark.parametrize("tool", ["libcosim", "fmpy"])
def test_the_other_tools_run_rigid_30s_within_its_bounds(full_runs, tool):
    from cosim.results import metrics
    from cosim.interop.ssp_tools import as_result, max_difference
    sc = read(full_runs["archive"])
    cols, ref = full_runs[tool], full_runs["cosim"]
    assert bool(cols["_completed"]), cols["_error"]
    assert len(cols["time"]) == len(ref["time"]) == 15000
    if tool == "fmpy":
        # FMPy's first step gives every input 0.0: the environment's outputs at t = h report
        # on the tip (0, 0) it was given (a 0.17 m penetration), nothing the plant felt.
        assert cols["environment.penetration"][0] > 0.1
        cols = {k: v[1:] if v.ndim else v for k, v in cols.items()}
    res = as_result(sc, cols)
    m = metrics.compute(res)
    assert metrics.check_expectations(res, m) == []
    if tool == "libcosim":  # the same algorithm as cosim's Jacobi
        diff, key, t = max_difference(ref, cols)
        assert diff < 1e-9, (key, t)


@pytest.mark.fmu
def test_the_controller_takes_a_first_sample_of_all_zero_angles_as_no_reading_yet(
        built_fmus, fmu_slave):
    """FMPy's SSP runner starts every connector at 0.0 and exchanges only after the first
    step; all-zero joint angles are no pose, and the first sample uses the initialisation's
    readings, as an importer with an initial exchange gives them."""
    path = built_fmus.path("HybridController")
    ref = fmu_slave(path, "a").init()
    ports = [n for n, v in ref.vars.items() if v.causality == "input" and
             re.match(r"^(theta\d|ft_[fm][xyz])$", n)]
    start = {n: ref.get(n) for n in ports}
    assert ref.step(0.0, 0.002) == 0
    zero = fmu_slave(path, "b").init()
    zero.set(**{n: 0.0 for n in ports})
    assert zero.step(0.0, 0.002) == 0
    outs = [n for n, v in ref.vars.items() if v.causality == "output" and v.type == "Real"]
    assert {n: zero.get(n) for n in outs} == {n: ref.get(n) for n in outs}
    assert any(ref.get(f"tau{i}") != 0.0 for i in range(1, 5))
    # later samples take what they are given: zero angles there are an error, as before
    zero.set(**start)
    assert zero.step(0.002, 0.002) == 0
    zero.set(**{n: 0.0 for n in ports})
    assert zero.step(0.004, 0.002) != 0
    assert start["theta1"] != 0.0


def test_promote_refuses_an_ssd_the_archive_does_not_have(tmp_path):
    from cosim.exporters.ssp import promote
    src = tmp_path / "a.ssp"
    with zipfile.ZipFile(src, "w") as z:
        z.writestr(SSD_NAME, "<x/>")
    with pytest.raises(SspError, match=f"{CONNECTORS_SSD}: no such SSD in the archive"):
        promote(src, CONNECTORS_SSD, tmp_path / "b.ssp")
    assert not (tmp_path / "b.ssp").exists() and not (tmp_path / "b.ssp.part").exists()
