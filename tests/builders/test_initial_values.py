"""Start values and initial unknowns of every FMU, for every parameter, in both builds.

An output whose value after initialisation depends on a parameter (the plant's pose on
tip_y0, the controller's x_des on x_start) must be initial="calculated", without a start
value, and listed in <InitialUnknowns> with that parameter among its dependencies; every
start value the model description declares must be what the FMU then reports. Checked by
changing each parameter alone and reading everything back after
fmi2ExitInitializationMode: through FMPy on the native build, and on the slave classes
the PythonFMU build runs (in-process: a built PythonFMU cannot be reloaded in one process)."""
import math
import zipfile
from xml.etree import ElementTree as ET

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from tests.builders.test_native_fmus import _slave_class

FMUS = ("FlexibleManipulator", "HybridController", "RigidEnvironment",
        "DeformableEnvironment", "NonuniformEnvironment")
# another valid value of each String parameter (the waypoint lists stay empty: the
# built-in profiles are what x_start ... change)
STRING_ALTERNATIVES = {"scheme": "original"}


def other_value(v):
    """A different valid value of parameter v, or None."""
    if v.type == "Real":
        x = float(v.start)
        return x * 1.03 if x != 0.0 else 1e-3
    if v.type == "Integer":
        return int(v.start) + 1
    if v.type == "Boolean":
        return v.start not in ("true", "1", True)
    return STRING_ALTERNATIVES.get(v.name)


def start_of(v):
    if v.type == "Real":
        return float(v.start)
    if v.type == "Integer":
        return int(v.start)
    if v.type == "Boolean":
        return v.start in ("true", "1", True)
    return v.start


class NativeRun:
    def __init__(self, path, md):
        self.md = md
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=_extract(path),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="init")

    def values(self, changes):
        """Every variable after initialisation with `changes` {name: value}, or None if
        the FMU refuses them."""
        from fmpy.fmi1 import FMICallException
        f = self.fmu
        f.instantiate()
        try:
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()
            for name, value in changes.items():
                _set(f, self.md, name, value)
            try:
                f.exitInitializationMode()
            except FMICallException:
                return None
            return {v.name: _get(f, v) for v in self.md.modelVariables}
        finally:
            try:
                f.terminate()
            except FMICallException:
                pass
            f.freeInstance()


_EXTRACTED = {}


def _extract(path):
    from fmpy import extract
    if path not in _EXTRACTED:
        _EXTRACTED[path] = extract(path)
    return _EXTRACTED[path]


def _set(f, md, name, value):
    v = next(x for x in md.modelVariables if x.name == name)
    {"Real": f.setReal, "Integer": f.setInteger, "Boolean": f.setBoolean,
     "String": f.setString}[v.type]([v.valueReference], [value])


def _get(f, v):
    x = {"Real": f.getReal, "Integer": f.getInteger, "Boolean": f.getBoolean,
         "String": f.getString}[v.type]([v.valueReference])[0]
    return x.decode() if isinstance(x, bytes) else x


class PythonRun:
    def __init__(self, name, md):
        self.cls, self.md = _slave_class(name), md

    def values(self, changes):
        s = self.cls(instance_name="init", resources=None)
        for name, value in changes.items():
            setattr(s, name, value)
        if not s.exit_initialization_mode():
            return None
        by_name = {v.name: v for v in s.vars.values()}
        out = {}
        for v in self.md.modelVariables:
            x = by_name[v.name].getter()
            out[v.name] = (x + 0.0 if v.type == "Real" else
                           x.decode() if isinstance(x, bytes) else x)
        return out


def initial_unknowns(path):
    """output name -> names of its initial dependencies, from the model description."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    names = [sv.get("name") for sv in root.iter("ScalarVariable")]
    deps = {}
    for u in root.find("ModelStructure/InitialUnknowns"):
        d = u.get("dependencies")
        deps[names[int(u.get("index")) - 1]] = (
            set(names) if d is None else {names[int(i) - 1] for i in d.split()})
    return deps


def same(a, b):
    if isinstance(a, float) or isinstance(b, float):
        return a == pytest.approx(b, rel=1e-14, abs=0.0) or (math.isnan(a) and math.isnan(b))
    return a == b


@pytest.mark.fmu
@pytest.mark.parametrize("build", ["native", "pythonfmu"])
@pytest.mark.parametrize("name", FMUS)
def test_every_parameter_moves_only_calculated_outputs_and_starts_are_reported(
        name, build, native_five):
    path = str(native_five / f"{name}.fmu")
    md = read_model_description(path)
    iu = initial_unknowns(path)
    run = NativeRun(path, md) if build == "native" else PythonRun(name, md)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    for v in outputs:
        assert v.initial == "calculated" and v.start is None, v.name
        assert v.name in iu, f"{v.name} is not an initial unknown"
    base = run.values({})
    assert base is not None
    declared = [v for v in md.modelVariables if v.start is not None]
    for v in declared:
        assert same(base[v.name], start_of(v)), (v.name, base[v.name], v.start)
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    tried = 0
    for p in params:
        value = other_value(p)
        if value is None:
            continue
        got = run.values({p.name: value})
        if got is None:
            continue  # a value the FMU refuses (checked elsewhere)
        tried += 1
        assert same(got[p.name], value), p.name
        for v in declared:
            if v.name != p.name:
                assert same(got[v.name], base[v.name]), (p.name, v.name)
        for o in outputs:
            if not same(got[o.name], base[o.name]):
                assert p.name in iu[o.name], (f"{o.name} depends on {p.name} at "
                                              f"initialisation, which is not declared")
    assert tried >= 0.8 * len(params), f"only {tried} of {len(params)} parameters tried"
