"""The FMI 3.0 builds of the native FMUs (`cosim build --native --fmi 3`): all five.

Each FMI 3.0 FMU is its FMI 2.0 native build in FMI 3.0's clothes: the same variables
(names, value references, units, descriptions, causalities) typed Float64, Int32, Boolean
and String, the same model structure by value reference, FMPy's validation without a
problem, FMPy's own simulate_fmu over its default experiment, the same records as the
FMI 2.0 set in every shipped scenario (bit for bit), alone or mixed with FMI 2.0 FMUs in
one system, and the FMI 2.0 build's rules for call sequences, bad input and the FMU state,
with FMI 3.0's statuses and names.
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from cosim.builders import fmi3 as fmi3_md
from cosim.builders import toolchain
from cosim.builders.native import NATIVE_MODELS, build_native
from fixtures.native_sets import pythonfmu_dir_of
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu

REPO = Path(__file__).resolve().parents[2]
NATIVE = list(NATIVE_MODELS)
ENVS = [n for n in NATIVE if n.endswith("Environment")]
H = 0.002


@pytest.fixture(scope="module")
def fmi3_fmus(native_five, tmp_path_factory):
    out = tmp_path_factory.mktemp("native_fmi3")
    # this machine's binaries only: the tests below run them; the platforms' builds are
    # test_one_fmu_for_every_platform_parsed (a full cross build of five is minutes).
    # From the PythonFMU builds the shared FMI 2.0 set (fmi2_fmus) came from: another
    # worker's builds have other GUIDs
    return build_native(NATIVE, out, force=True, pythonfmu_dir=pythonfmu_dir_of(native_five),
                        fmi=3, platforms=(toolchain.host_platform(),))


@pytest.fixture(scope="module")
def fmi2_fmus(native_five):
    return {n: native_five / f"{n}.fmu" for n in NATIVE}


def _xml(path, member="modelDescription.xml"):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read(member))


# ---------------------------------------------------------------------------- build
@pytest.mark.parametrize("name", NATIVE)
def test_model_description_is_the_fmi2_one_in_fmi3_schema(name, fmi3_fmus, fmi2_fmus):
    old, new = _xml(fmi2_fmus[name]), _xml(fmi3_fmus[name])
    assert new.get("fmiVersion") == "3.0"
    assert new.get("instantiationToken") == old.get("guid")
    cs = new.find("CoSimulation")
    assert cs.get("canGetAndSetFMUState") == cs.get("canSerializeFMUState") == "true"
    assert cs.get("needsExecutionTool") == "false" and cs.get("hasEventMode") == "false"
    assert cs.find("SourceFiles") is None  # FMI 3.0: sources/buildDescription.xml
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    olds = list(old.find("ModelVariables"))
    news = list(new.find("ModelVariables"))
    assert len(news) == len(olds) + 1
    for sv, v in zip(olds, news):
        assert v.tag == types[sv[0].tag]
        for key in ("name", "valueReference", "description", "causality"):
            assert v.get(key) == sv.get(key), (name, key)
        assert v.get("unit") == sv[0].get("unit")
        start = v.find("Start").get("value") if v.tag == "String" else v.get("start")
        assert start == sv[0].get("start")
    time = news[-1]
    assert (time.get("name"), time.get("causality"), time.get("unit")) == \
        ("time", "independent", "s")
    vr_of_index = {str(i + 1): sv.get("valueReference") for i, sv in enumerate(olds)}
    for tag2, tag3 in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        a = [(vr_of_index[u.get("index")],
              " ".join(vr_of_index[i] for i in u.get("dependencies").split()))
             for u in old.find("ModelStructure").findall(f"{tag2}/Unknown")]
        b = [(u.get("valueReference"), u.get("dependencies"))
             for u in new.find("ModelStructure").findall(tag3)]
        assert a == b and a, (name, tag3)
    assert ET.tostring(new.find("UnitDefinitions/Unit[@name='s']")) is not None


@pytest.mark.parametrize("name", NATIVE)
def test_archive_sources_binaries_and_modes(name, fmi3_fmus):
    model_c, included, _ = NATIVE_MODELS[name]
    model_c = Path(model_c).name
    with zipfile.ZipFile(fmi3_fmus[name]) as z:
        infos = {i.filename: i for i in z.infolist()}
        build = z.read("sources/buildDescription.xml")
    # one translation unit: the model file includes fmu_core.c and fmu3.c (FMU_LAYER)
    assert fmi3_md.source_files(build) == [model_c]
    assert set(infos) == ({"modelDescription.xml", f"binaries/x86_64-linux/{name}.so",
                           "sources/buildDescription.xml", "sources/model_config.h",
                           "sources/params_check.h", "sources/fmu3.c", "sources/fmu_core.c", "sources/fmu_model.h",
                           "sources/fmu_log.h", f"sources/{model_c}"}
                          | {f"sources/{Path(f).name}" for f in included})
    for i in infos.values():  # 0644 whatever the umask
        assert stat.S_IMODE(i.external_attr >> 16) == 0o644, i.filename
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(os.stat(fmi3_fmus[name]).st_mode) == 0o666 & ~umask


@pytest.mark.skipif(not shutil.which("nm"), reason="no nm")
def test_only_fmi3_functions_are_visible(fmi3_fmus, tmp_path):
    with zipfile.ZipFile(fmi3_fmus["HybridController"]) as z:
        lib = tmp_path / "lib.so"
        lib.write_bytes(z.read("binaries/x86_64-linux/HybridController.so"))
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True,
                         text=True, check=True).stdout
    names = [ln.split()[-1] for ln in out.splitlines() if ln.strip()]
    assert names and all(n.startswith("fmi3") for n in names), names
    assert {"fmi3DoStep", "fmi3InstantiateCoSimulation", "fmi3GetFloat64"} <= set(names)


def test_cli_builds_fmi3_and_refuses_fmi3_pythonfmu(fmi3_fmus, tmp_path):
    from cosim.cli import main
    assert main(["build", "--fmi", "3"]) == 2  # PythonFMU builds are FMI 2.0 only
    out = tmp_path / "one"
    assert main(["build", "--native", "--fmi", "3", "--out", str(out),
                 "RigidEnvironment"]) == 0
    assert _xml(out / "RigidEnvironment.fmu").get("fmiVersion") == "3.0"


@pytest.mark.parametrize("name", NATIVE)
def test_fmpy_validates_and_simulates_the_default_experiment(name, fmi3_fmus):
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmi3_fmus[name])) == []
    r = simulate_fmu(str(fmi3_fmus[name]))
    de = _xml(fmi3_fmus[name]).find("DefaultExperiment")
    assert r["time"][-1] == pytest.approx(float(de.get("stopTime")))
    for field in r.dtype.names:
        assert np.all(np.isfinite(r[field].astype(float))), field


# ---------------------------------------------------------------------------- FMPy driver
class _Native3:
    """One FMI 3.0 instance through FMPy's FMU3Slave, its log captured."""

    def __init__(self, path, name, **instantiate):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.messages = []
        self.dir = extract(str(path))
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=name, instanceName="env")
        self.fmu.instantiate(loggingOn=True, logMessage=self._log, **instantiate)

    def _log(self, _env, status, _category, message):
        self.messages.append((status, message.decode()))

    def call(self, fn, *args):
        from fmpy.fmi1 import FMICallException
        try:
            fn(*args)
        except FMICallException as e:
            return e.status
        return 0

    def values(self):
        return [(self.fmu.getBoolean if v.type == "Boolean" else self.fmu.getFloat64)(
            [v.valueReference])[0] for v in self.outputs]

    def errors(self):
        msgs = [m for s, m in self.messages if s >= 3]
        self.messages.clear()
        return msgs

    def start(self):
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def close(self):
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.mark.parametrize("name", ENVS)
def test_call_sequence_and_steps_are_checked(name, fmi3_fmus):
    """The FMI 2.0 build's rules, FMI 3.0's names: a call in the wrong state, a step that
    is not finite or not positive or would end at an infinite time, a set of an output or
    a fixed parameter, a count of values that does not match: fmi3Error with a message,
    nothing changed."""
    nat = _Native3(fmi3_fmus[name], name)
    f = nat.fmu
    assert nat.call(f.doStep, 0.0, H) == 3
    assert nat.errors() == ["env: fmi3DoStep is not allowed in the instantiated state "
                            "(before fmi3EnterInitializationMode)"]
    nat.start()
    before = nat.values()
    for h in (0.0, -0.002, math.nan, math.inf):
        assert nat.call(f.doStep, 0.0, h) == 3
        [msg] = nat.errors()
        assert "communication step size" in msg and "is not a finite number > 0" in msg
    assert nat.call(f.doStep, 1.7e308, 1.7e308) == 3  # t + h overflows
    assert "overflows the time (t + h is not finite)" in nat.errors()[0]
    assert nat.values() == before
    assert nat.call(f.setFloat64, [nat.vr["gap"]], [1.0]) == 3
    assert nat.errors() == ["env: fmi3SetFloat64: gap is an output; it cannot be set"]
    assert nat.call(f.setFloat64, [nat.vr["surface_y"]], [1.0]) == 3
    assert "parameter surface_y is fixed" in nat.errors()[0]
    assert nat.call(f.getFloat64, [10_000]) == 3
    assert "value reference 10000 is not a Float64 variable" in nat.errors()[0]
    vr = (ctypes.c_uint32 * 1)(nat.vr["tip_x"])
    vals = (ctypes.c_double * 2)()
    assert nat.call(f.fmi3GetFloat64, f.component, vr, 1, vals, 2) == 3
    assert nat.errors() == ["env: fmi3GetFloat64: 2 values for 1 value references of "
                            "scalar variables"]
    assert nat.call(f.getInt8, [0]) == 3
    assert "is not an Int8 variable" in nat.errors()[0]
    assert nat.call(f.fmi3EnterEventMode, f.component) == 3
    assert "not provided (hasEventMode is false)" in nat.errors()[0]
    t_vr = nat.vr["time"]
    assert f.getFloat64([t_vr]) == [0.0]
    event, terminate, early, last = f.doStep(0.0, H)
    assert (event, terminate, early, last) == (False, False, False, H)
    assert f.getFloat64([t_vr]) == [H]
    assert nat.call(f.setFloat64, [t_vr], [1.0]) == 3
    assert "time is the independent variable" in nat.errors()[0]
    f.terminate()
    assert nat.call(f.doStep, H, H) == 3
    assert nat.errors() == ["env: fmi3DoStep is not allowed in the terminated state"]
    nat.close()


def _bad_cases():
    from tests.builders.test_native_fmus import _BAD_CONTROLLER, _BAD_PARAMETERS, _BAD_PLANT
    cases = [(n, b) for n in ENVS for b in _BAD_PARAMETERS[n]]
    return (cases + [("HybridController", b) for b in _BAD_CONTROLLER]
            + [("FlexibleManipulator", b) for b in _BAD_PLANT])


@pytest.mark.parametrize("name, bad", _bad_cases(),
                         ids=lambda v: ",".join(v) if isinstance(v, dict) else v)
def test_bad_parameters_give_the_fmi2_builds_messages(name, bad, fmi3_fmus):
    """The FMI 2.0 build's cases (test_native_fmus.py), the Python slave's messages: at
    fmi3ExitInitializationMode (fmi3Error), again at the step."""
    from tests.builders.test_native_fmus import _python_errors, _slave_class
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native3(fmi3_fmus[name], name)
    f = nat.fmu
    f.enterInitializationMode(startTime=0.0)
    for k, v in bad.items():
        vr = nat.vr[k]
        if isinstance(v, str):
            f.setString([vr], [v]), py.set_string([vr], [v])
        elif isinstance(v, bool):
            f.setBoolean([vr], [v]), py.set_boolean([vr], [v])
        elif isinstance(v, int):
            f.setInt32([vr], [v]), py.set_integer([vr], [v])
        else:
            f.setFloat64([vr], [v]), py.set_real([vr], [v])
    nat.errors()
    _python_errors(py)
    py.exit_initialization_mode()
    assert nat.call(f.exitInitializationMode) == 3
    expected = _python_errors(py)
    assert expected and nat.errors() == expected, bad
    assert not py.do_step(0.0, H)
    assert nat.call(f.doStep, 0.0, H) == 3
    assert nat.errors() == _python_errors(py)
    nat.close()


@pytest.mark.parametrize("name", ENVS)
def test_nonfinite_inputs_are_errors_and_keep_the_outputs(name, fmi3_fmus):
    from tests.builders.test_native_fmus import _python_errors, _python_values, _slave_class
    py = _slave_class(name)(instance_name="env", resources=None)
    py.exit_initialization_mode()
    nat = _Native3(fmi3_fmus[name], name)
    f = nat.fmu
    nat.start()
    ins = [nat.vr[n] for n in ("tip_x", "tip_y", "tip_vx", "tip_vy")]
    good = [py.surface_x + 1e-3, py.surface_y - 1e-3, 0.01, -0.001]
    f.setFloat64(ins, good)
    py.set_real(ins, good)
    assert nat.call(f.doStep, 0.0, H) == 0 and py.do_step(0.0, H)
    last = nat.values()
    for bad in ([math.nan, good[1], good[2], good[3]], [good[0], math.inf, good[2], -math.inf]):
        f.setFloat64(ins, bad)
        py.set_real(ins, bad)
        assert nat.values() == last == _python_values(py, nat.outputs)
        assert nat.errors() == _python_errors(py)
        assert nat.call(f.doStep, H, H) == 3  # fmi3Error: retrying cannot mend it
        assert not py.do_step(H, H)
        assert nat.errors() == _python_errors(py)
        assert nat.values() == last
    f.setFloat64(ins, good)
    assert nat.call(f.doStep, H, H) == 0
    nat.close()


def test_infinite_and_overflowing_steps_give_the_fmi2_builds_statuses(fmi2_fmus, fmi3_fmus):
    """A step of inf, -inf or NaN is an error; a finite one too long for the plant or the
    controller (1e300 s, 1.7e308 s: no picosecond count) is too, an environment takes it;
    the instance steps on after. The FMI 3.0 build gives the FMI 2.0 build's statuses."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    steps = (1e300, 1.7e308, math.inf, -math.inf, math.nan)
    for name in NATIVE:
        got = {}
        for fmi, path in ((2, fmi2_fmus[name]), (3, fmi3_fmus[name])):
            md = read_model_description(str(path))
            d = extract(str(path))
            got[fmi] = []
            for h in steps:
                s = (FMU2Slave if fmi == 2 else FMU3Slave)(
                    guid=md.guid, unzipDirectory=d, modelIdentifier=name, instanceName="p")
                s.instantiate(loggingOn=False)
                if fmi == 2:
                    s.setupExperiment(startTime=0.0)
                    s.enterInitializationMode()
                    step = lambda h: s.dll.fmi2DoStep(s.component, ctypes.c_double(0.0),  # noqa: E731,B023
                                                      ctypes.c_double(h), 1)
                else:
                    s.enterInitializationMode(startTime=0.0)
                    flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
                    step = lambda h: s.dll.fmi3DoStep(  # noqa: E731,B023
                        s.component, ctypes.c_double(0.0), ctypes.c_double(h),
                        ctypes.c_bool(True), *map(ctypes.byref, flags))
                s.exitInitializationMode()
                got[fmi].append((step(h), step(H)))
                s.terminate()
                s.freeInstance()
            shutil.rmtree(d, ignore_errors=True)
        assert got[3] == got[2], name
        for h, (status, after) in zip(steps, got[3]):
            env_ok = name in ENVS and math.isfinite(h)
            assert (status, after) == ((0 if env_ok else 3), 0), (name, h)


def test_instantiation_refuses_what_it_does_not_provide(fmi3_fmus):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave
    path = fmi3_fmus["RigidEnvironment"]
    md = read_model_description(str(path))
    d = extract(str(path))
    seen = []
    log = lambda _e, s, _c, m: seen.append((s, m.decode()))  # noqa: E731
    for kw, guid, expect in (
            (dict(eventModeUsed=True), md.guid, "has no event mode"),
            ({}, "not-the-token", "instantiation token 'not-the-token' does not match")):
        fmu = FMU3Slave(guid=guid, unzipDirectory=d, modelIdentifier="RigidEnvironment",
                        instanceName="x")
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(loggingOn=True, logMessage=log, **kw)
        assert seen and seen[-1][0] == 3 and expect in seen[-1][1], seen
    shutil.rmtree(d, ignore_errors=True)


@pytest.mark.parametrize("name", NATIVE)
def test_state_round_trips_and_refuses_corrupted_blobs(name, fmi3_fmus):
    """get/set and serialize/deserialize give back the same trajectory; a blob with one
    byte changed, or cut short, is refused at deserialisation with a reason."""
    nat = _Native3(fmi3_fmus[name], name)
    f = nat.fmu
    nat.start()
    for k in range(20):
        f.doStep(k * H, H)
    state = f.getFMUState()
    blob = f.serializeFMUState(state)
    ref = []
    for k in range(20, 40):
        f.doStep(k * H, H)
        ref.append(nat.values())
    for restore in ("set", "deserialize"):
        if restore == "set":
            f.setFMUState(state)
        else:
            s2 = f.deserializeFMUState(blob)
            f.setFMUState(s2)
            f.freeFMUState(s2)
        again = []
        for k in range(20, 40):
            f.doStep(k * H, H)
            again.append(nat.values())
        assert again == ref, restore
    nat.errors()
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 0x40
    assert nat.call(f.deserializeFMUState, bytes(bad)) == 3
    assert "checksum does not match" in nat.errors()[0]
    assert nat.call(f.deserializeFMUState, bytes(blob[:-8])) == 3
    assert "not saved by a" in nat.errors()[0]
    # a state with a true checksum that no instance makes: initialised, yet in the
    # instantiated phase (the header: phase at 48, then the variables, the checksum last)
    n_vars = len(nat.md.modelVariables) - 1  # not time
    at = 576 + 8 * n_vars
    forged = bytearray(blob)
    forged[48:52] = (0).to_bytes(4, "little")
    forged[at:at + 8] = bytes(8)
    h = 1469598103934665603
    for byte in forged:
        h = ((h ^ byte) * 1099511628211) % (1 << 64)
    forged[at:at + 8] = h.to_bytes(8, "little")
    assert nat.call(f.deserializeFMUState, bytes(forged)) == 3
    assert "the state is inconsistent" in nat.errors()[0]
    f.freeFMUState(state)
    f.terminate()
    nat.close()


# ---------------------------------------------------------------------------- the master
_RUN = r"""
import json, os, sys
from pathlib import Path
import numpy as np
from cosim.formats import scenario
from cosim.engine.master import run_system
from cosim.engine.system import build_system
out = {}
for spec in sys.argv[2].split(","):
    name, _, stop = spec.partition("@")
    for label in sys.argv[3].split(","):
        sc = scenario.resolve(name)
        if stop:
            sc = sc.with_simulation(stop=float(stop))
        r = run_system(build_system(sc, fmu_dir=Path(sys.argv[1]) / label), progress=False)
        np.save(os.path.join(sys.argv[1], f"{name}.{label}.npy"), r.data)
        out[f"{name}.{label}"] = dict(status=r.status, rows=len(r.time), loop=r.loop)
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)
"""


def _runs(folders, specs, tmp_path, env=None):
    """Run each scenario spec ("name" or "name@stop") with each FMU folder (label ->
    {identifier: path}) in one fresh process; return (info, folder of the records)."""
    for label, fmus in folders.items():
        (tmp_path / label).mkdir(parents=True)
        for n, p in fmus.items():
            os.symlink(p, tmp_path / label / f"{n}.fmu")
    r = subprocess.run([sys.executable, "-c", _RUN, str(tmp_path), ",".join(specs),
                        ",".join(folders)], capture_output=True, text=True, timeout=HANG,
                       cwd=REPO, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_every_shipped_scenario_gives_the_fmi2_records_bit_for_bit(fmi2_fmus, fmi3_fmus,
                                                                   tmp_path):
    from cosim.formats import scenario
    names = list(scenario.shipped())
    info = _runs({"fmi2": fmi2_fmus, "fmi3": fmi3_fmus}, names, tmp_path)
    for name in names:
        a, b = info[f"{name}.fmi2"], info[f"{name}.fmi3"]
        assert a["status"] == b["status"] == "completed", (name, a, b)
        assert b["loop"] == "kernel"  # the C kernel calls the fmi3 functions too
        da = np.load(tmp_path / f"{name}.fmi2.npy")
        db = np.load(tmp_path / f"{name}.fmi3.npy")
        assert da.shape == db.shape and da.shape[0] == a["rows"] > 1000
        assert da.tobytes() == db.tobytes(), name


def test_fmi2_and_fmi3_fmus_mix_in_one_system_with_either_loop(fmi2_fmus, fmi3_fmus,
                                                                tmp_path):
    mixed = dict(fmi2_fmus, HybridController=fmi3_fmus["HybridController"],
                 DeformableEnvironment=fmi3_fmus["DeformableEnvironment"])
    folders = {"fmi2": fmi2_fmus, "mixed": mixed}
    info = _runs(folders, ["deformable-15s@1.0"], tmp_path / "k")
    for label in folders:
        assert info[f"deformable-15s.{label}"]["loop"] == "kernel"
    py = _runs(folders, ["deformable-15s@1.0"], tmp_path / "p",
               env=dict(os.environ, COSIM_KERNEL="0"))
    assert py["deformable-15s.mixed"]["loop"].startswith("python")
    ref = np.load(tmp_path / "k" / "deformable-15s.fmi2.npy")
    assert ref.shape[0] == 501
    for d in ("k", "p"):
        got = np.load(tmp_path / d / "deformable-15s.mixed.npy")
        assert got.tobytes() == ref.tobytes(), d


def test_master_reports_fmi3_errors_with_the_fmus_message(fmi3_fmus, tmp_path):
    """A bad parameter: the FmuError names the fmi3 call and carries the FMU's message."""
    from cosim.errors import FmuError
    from cosim.engine.fmu_host import Fmu
    f = Fmu(fmi3_fmus["RigidEnvironment"], "env")
    assert f.fmi == 3 and f.variables["gap"].type == "Real"
    f.instantiate()
    f.setup_experiment(0.0, 1.0)
    f.enter_initialization_mode()
    f.set_value(f.variables["k_contact"], -1.0)
    with pytest.raises(FmuError) as e:
        f.exit_initialization_mode()
    assert "fmi3ExitInitializationMode" in str(e.value) and "k_contact" in str(e.value)
    f.close()


def test_a_step_cut_short_is_an_error_naming_the_time_reached(fmi3_fmus):
    """Early return is not allowed at instantiation; a step that still reports one (or a
    request to terminate) is an FmuError with lastSuccessfulTime, not a silent short
    step. The native FMUs never do it, so the call's outputs are forged here."""
    from cosim.errors import FmuError
    from cosim.engine.fmu_host import Fmu
    f = Fmu(fmi3_fmus["RigidEnvironment"], "env")
    f.instantiate()
    f.setup_experiment(0.0, 1.0)
    f.enter_initialization_mode()
    f.exit_initialization_mode()
    f.do_step(0.0, H)  # the real call: whole step, no flag
    assert not f._step3.early and f._step3.last == H
    real = f._raw_do_step

    def early(t, h, *refs):
        status = real(t, h, *refs)
        f._step3.early, f._step3.last = True, 0.003
        return status

    f._raw_do_step = early
    with pytest.raises(FmuError, match=r"returned early at lastSuccessfulTime = 0.003 s"):
        f.do_step(H, H)
    f.close()


# ---------------------------------------------------------------------------- SSP
def test_an_fmi3_ssp_runs_in_cosim_as_the_fmi2_one(fmi2_fmus, fmi3_fmus, tmp_path):
    """cosim export --fmi 3: the SSP's components are the FMI 3.0 FMUs, and cosim runs it
    to the records of the FMI 2.0 SSP. FMPy's simulate_ssp (0.3) loads every component as
    an FMI 2.0 FMU (FMU2Slave), so it cannot run this one: shown here, so that an FMPy that
    can is noticed."""
    from cosim import api
    paths = {}
    for label, fmus in (("fmi2", fmi2_fmus), ("fmi3", fmi3_fmus)):
        d = tmp_path / label
        d.mkdir()
        for n, p in fmus.items():
            os.symlink(p, d / f"{n}.fmu")
        paths[label] = api.export("rigid-15s", tmp_path / f"out-{label}", fmus=d,
                                  stop=0.5, fmi=3 if label == "fmi3" else 2)
    with zipfile.ZipFile(paths["fmi3"]) as z:
        members = [m for m in z.namelist() if m.endswith(".fmu")]
        assert members
        for m in members:
            with z.open(m) as f, zipfile.ZipFile(f) as inner:
                md = ET.fromstring(inner.read("modelDescription.xml"))
                assert md.get("fmiVersion") == "3.0", m
    runs = {k: api.run(str(p), out=tmp_path / f"run-{k}", plot=False, progress=False)
            for k, p in paths.items()}
    assert runs["fmi3"].completed and runs["fmi2"].completed
    for key, col in runs["fmi2"].records.items():
        assert np.asarray(runs["fmi3"].records[key]).tobytes() == \
            np.asarray(col).tobytes(), key
    from fmpy.ssp.simulation import simulate_ssp
    with pytest.raises(Exception, match="binaries/linux64/"):  # FMI 2.0's folder
        simulate_ssp(str(paths["fmi3"]), stop_time=0.01, step_size=H)


def test_every_platform_gets_its_fmi3_folders(built_fmus, tmp_path, monkeypatch):
    """The FMU holds what toolchain.compile_binaries(..., fmi=3) returns for each platform,
    in FMI 3.0's folders (darwin64: one thin library per architecture). The compiler is
    stubbed: the cross compiles themselves are toolchain.py's (tests/builders/
    test_toolchain.py), a minute or more per platform for these sources."""
    from cosim.builders import toolchain
    from cosim.builders.native import build_native_fmu
    from cosim.errors import BuildError
    asked = []

    def fake(platform, c_files, include_dirs, defines, work_dir, stem, fmi=2, extra_flags=()):
        asked.append((platform, fmi))
        p = toolchain.PLATFORMS[platform]
        out = {}
        for folder in p.fmi3_folders:
            f = Path(work_dir) / folder / f"{stem}{p.suffix}"
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_bytes(folder.encode())
            out[folder] = f
        return out

    monkeypatch.setattr(toolchain, "compile_binaries", fake)
    path = build_native_fmu("RigidEnvironment", built_fmus.path("RigidEnvironment"), tmp_path,
                            fmi=3, platforms=toolchain.DEFAULT_PLATFORMS)
    assert sorted(asked) == sorted((p, 3) for p in toolchain.DEFAULT_PLATFORMS)  # threads
    with zipfile.ZipFile(path) as z:
        libs = {n: z.read(n) for n in z.namelist() if n.startswith("binaries/")}
    assert libs == {f"binaries/{folder}/RigidEnvironment{p.suffix}": folder.encode()
                    for p in toolchain.PLATFORMS.values() for folder in p.fmi3_folders}
    with pytest.raises(BuildError, match="unknown platform 'win32'"):
        build_native_fmu("RigidEnvironment", built_fmus.path("RigidEnvironment"), tmp_path,
                         fmi=3, platforms=("win32",))


@pytest.mark.skipif(not shutil.which("cmake"), reason="no cmake")
@pytest.mark.parametrize("name", ["HybridController", "DeformableEnvironment"])
def test_fmpy_compiles_the_build_description_to_the_same_model(name, fmi3_fmus, tmp_path):
    """FMPy's source build reads sources/buildDescription.xml (FMI 3.0's way); the binary it
    makes gives the shipped binary's results over the default experiment."""
    from fmpy import simulate_fmu
    from fmpy.build import build_platform_binary
    unz = tmp_path / "unz"
    with zipfile.ZipFile(fmi3_fmus[name]) as z:
        z.extractall(unz)
    shutil.rmtree(unz / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unz, build_dir=tmp_path / "cmake")
    assert (unz / "binaries" / "x86_64-linux" / f"{name}.so").is_file()
    rebuilt = tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for f in unz.rglob("*"):
            if f.is_file():
                z.write(f, f.relative_to(unz).as_posix())
    a, b = simulate_fmu(str(rebuilt)), simulate_fmu(str(fmi3_fmus[name]))
    for field in b.dtype.names:
        assert np.array_equal(a[field], b[field]), field


# the fmi3 functions FMI 3.0's header declares: every one is defined (the ones not provided
# refuse the call with fmi3Error), and nothing else is exported
FMI3_FUNCTIONS = frozenset(
    ln.split()[1] for ln in (Path(__import__("fmpy").__file__).parent / "c-code"
                             / "fmi3Functions.h").read_text().splitlines()
    if ln.startswith("#define fmi3") and "fmi3FullName(" in ln)


@pytest.mark.skipif(not toolchain.zig_available(), reason="ziglang: no cross compiler")
def test_one_fmu_for_every_platform_parsed(built_fmus, tmp_path):
    """The FMI 3.0 build by default: a binary for every platform of
    toolchain.DEFAULT_PLATFORMS, in FMI 3.0's folders (darwin64: one thin library per
    architecture), each parsed with lief: its format and architecture, and its exports,
    exactly the fmi3 functions (everything else is static: fmu_model.h)."""
    lief = pytest.importorskip("lief")
    lief.logging.disable()
    assert len(FMI3_FUNCTIONS) == 75
    name = "RigidEnvironment"
    path = build_native([name], tmp_path, force=True, fmi=3,
                        pythonfmu_dir=built_fmus.path(name).parent)[name]
    with zipfile.ZipFile(path) as z:
        bins = sorted(m for m in z.namelist() if m.startswith("binaries/"))
        z.extractall(tmp_path / "unz")
    assert bins == sorted(f"binaries/{folder}/{name}{p.suffix}"
                          for p in map(toolchain.PLATFORMS.get, toolchain.DEFAULT_PLATFORMS)
                          for folder in p.fmi3_folders)
    assert bins == sorted([f"binaries/x86_64-linux/{name}.so",
                           f"binaries/aarch64-linux/{name}.so",
                           f"binaries/x86_64-windows/{name}.dll",
                           f"binaries/x86_64-darwin/{name}.dylib",
                           f"binaries/aarch64-darwin/{name}.dylib"])
    b = tmp_path / "unz" / "binaries"
    for folder, arch in (("x86_64-linux", "X86_64"), ("aarch64-linux", "AARCH64")):
        elf = lief.ELF.parse(str(b / folder / f"{name}.so"))
        assert elf.header.machine_type == getattr(lief.ELF.ARCH, arch)
        assert {s.name for s in elf.dynamic_symbols if s.exported} == FMI3_FUNCTIONS, folder
        assert set(elf.libraries) == {"libc.so.6", "libm.so.6"}
    pe = lief.PE.parse(str(b / "x86_64-windows" / f"{name}.dll"))
    assert pe.header.machine == lief.PE.Header.MACHINE_TYPES.AMD64
    assert pe.header.has_characteristic(lief.PE.Header.CHARACTERISTICS.DLL)
    assert {e.name for e in pe.get_export().entries} == FMI3_FUNCTIONS
    for folder, cpu in (("x86_64-darwin", "X86_64"), ("aarch64-darwin", "ARM64")):
        data = (b / folder / f"{name}.dylib").read_bytes()
        assert data[:4] == b"\xcf\xfa\xed\xfe"        # a thin 64-bit Mach-O, not a fat one
        macho = lief.MachO.parse(str(b / folder / f"{name}.dylib")).at(0)
        assert str(macho.header.cpu_type).rsplit(".", 1)[-1] == cpu
        assert macho.header.file_type == lief.MachO.Header.FILE_TYPE.DYLIB
        trie = macho.dyld_exports_trie if macho.has_dyld_exports_trie else macho.dyld_info
        exports = {e.symbol.name for e in trie.exports}
        assert exports - {"__mh_dylib_header", "___dso_handle"} == \
            {"_" + f for f in FMI3_FUNCTIONS}, folder
