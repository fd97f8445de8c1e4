"""cosim/builders/pyfmu.py: vendoring under unique names, the model-description post-pass, and what
pythonfmu's C side makes of SlaveBase's error handling and state hooks (fixture FMUs)."""
import math
import os
from pathlib import Path
import shutil
import time
import zipfile
from xml.etree import ElementTree as ET

import pytest
from fmpy.validation import validate_fmu

from cosim.builders.pyfmu import (FMUS_DIR, BuildError, build_fmu, complete_model_description,
                         is_stale, stage, unit_base)
from fmus.common.fmi_slave import SlaveBase
from fixtures.processes import HANG  # a hang guard, never a speed limit

FIXTURES = str(Path(__file__).resolve().parents[1] / "fixtures")
ALPHA = Path(FIXTURES) / "dummy_alpha_slave.py"


@pytest.fixture(scope="module")
def fixture_fmus(tmp_path_factory):
    """DummyAlpha and DummyBeta (one source), each built from its own copy of the fmus package; the
    copies differ only in fmus/common/fixture_tag.py (TAG = 1 and 2)."""
    root = tmp_path_factory.mktemp("fixture_fmus")
    out = {}
    for tag, name in ((1, "alpha"), (2, "beta")):
        pkg = root / name / "fmus"
        shutil.copytree(FMUS_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
        (pkg / "common" / "fixture_tag.py").write_text(f"TAG = {tag}\n")
        # one source for both: Beta is Alpha renamed (a script name of its own, as pythonfmu
        # imports scripts by bare name)
        script = root / name / f"dummy_{name}_slave.py"
        script.write_text(ALPHA.read_text().replace("class DummyAlpha(", f"class Dummy{name.title()}("))
        out[name] = build_fmu(str(script), root / "out", pkg)
    return out


@pytest.mark.fmu
def test_two_fmus_in_one_process_run_their_own_vendored_code(fixture_fmus, fmu_slave):
    a = fmu_slave(fixture_fmus["alpha"], "a").init()
    b = fmu_slave(fixture_fmus["beta"], "b").init()
    assert a.step(0.0, 0.01) == 0 and b.step(0.0, 0.01) == 0
    # without the renaming both would import the same `fmus` and report the same tag
    assert a.get("tag") == 1.0 and b.get("tag") == 2.0
    with zipfile.ZipFile(fixture_fmus["alpha"]) as z:
        names = z.namelist()
        script = z.read("resources/dummy_alpha_slave.py").decode()
    assert "resources/fmus_dummyalpha/common/fmi_slave.py" in names
    assert not any(n.startswith("resources/fmus/") for n in names)
    assert "from fmus_dummyalpha.common.fmi_slave import" in script and "from fmus." not in script


@pytest.mark.fmu
def test_fixture_fmus_validate_and_carry_units(fixture_fmus):
    for path in fixture_fmus.values():
        assert validate_fmu(str(path)) == []
    root = ET.fromstring(zipfile.ZipFile(fixture_fmus["alpha"]).read("modelDescription.xml"))
    units = {u.get("name"): u.find("BaseUnit").attrib for u in root.iter("Unit")}
    assert units["1/s"] == {"s": "-1"} and units["m.s"] == {"m": "1", "s": "1"}
    real = {sv.get("name"): sv.find("Real") for sv in root.iter("ScalarVariable")}
    assert real["z"].get("unit") == "m.s"
    outs = root.find("ModelStructure/Outputs")
    assert [u.get("dependencies") for u in outs] == ["", "", ""]  # no feedthrough declared
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == "true" and cs.get("needsExecutionTool") == "true"
    assert root.find("DefaultExperiment").get("stepSize") == "0.01"


@pytest.mark.fmu
def test_setup_error_is_logged_and_first_step_is_refused(fixture_fmus, fmu_slave):
    # pythonfmu ignores exit_initialization_mode's return value (an exception would be
    # fmi2Fatal and kill the instance); the FMI front (fmus/glue/pyshim.c) sees the
    # logged error: fmi2ExitInitializationMode and the first doStep are fmi2Error.
    s = fmu_slave(fixture_fmus["alpha"])
    s.init(gain=-1.0)
    assert s.init_status == 3 and any("gain = -1.0 must be > 0" in m for m in s.errors())
    assert s.step(0.0, 0.01) == 3  # fmi2Error: retrying cannot mend it
    assert any("initialisation failed" in m for m in s.errors())


@pytest.mark.fmu
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nonfinite_input_gives_non_ok_status_and_names_the_input(fixture_fmus, fmu_slave, bad):
    s = fmu_slave(fixture_fmus["alpha"]).init()
    s.set(u=bad)
    assert s.step(0.0, 0.01) == 3  # fmi2Error
    assert any("input u" in m and "not finite" in m for m in s.errors())
    s.set(u=1.0)  # the instance is still alive and usable
    assert s.step(0.0, 0.01) == 0 and s.get("z") == pytest.approx(0.02)


@pytest.mark.fmu
def test_fmu_state_restores_variables_and_internal_arrays(fixture_fmus, fmu_slave):
    s = fmu_slave(fixture_fmus["alpha"]).init()
    for k in range(3):
        s.step(0.01 * k, 0.01)
    state = s.fmu.getFMUstate()
    after = []
    for k in range(3, 6):
        s.step(0.01 * k, 0.01)
        after.append((s.get("z"), s.get("steps")))
    s.fmu.setFMUstate(state)
    assert s.get("z") == pytest.approx(0.06) and s.get("steps") == 3
    again = []
    for k in range(3, 6):
        s.step(0.01 * k, 0.01)
        again.append((s.get("z"), s.get("steps")))
    assert again == after
    blob = s.fmu.serializeFMUstate(state)  # pickle, since JSON cannot hold numpy arrays
    s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
    assert s.get("steps") == 3
    s.fmu.freeFMUstate(state)
    assert not s.errors()


@pytest.mark.fmu
def test_build_error_names_the_variable(tmp_path):
    script = tmp_path / "dummy_nounit_slave.py"
    script.write_text(
        "from fmus.common.fmi_slave import SlaveBase\n"
        "class DummyNoUnit(SlaveBase):\n"
        "    DESCRIPTION = 'x'\n"
        "    DEFAULT_EXPERIMENT = dict(start=0.0, stop=1.0, step=0.1)\n"
        "    def __init__(self, **kw):\n"
        "        super().__init__(**kw)\n"
        "        self.speed = 0.0\n"
        "        self.add('speed', 'output', description='a speed without unit')\n"
        "    def step(self, t, h):\n"
        "        pass\n")
    with pytest.raises(BuildError, match="Real variable 'speed' has no unit"):
        build_fmu(script, tmp_path / "out")


def test_staging_rewrites_imports_and_rejects_absolute_imports_inside_the_package(tmp_path):
    pkg = tmp_path / "src" / "fmus"
    (pkg / "common").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "common" / "__init__.py").write_text("")
    (pkg / "common" / "a.py").write_text("from .b import X\n")
    script = tmp_path / "src" / "thing_slave.py"
    script.write_text("import fmus.common.a as a\nfrom fmus.common.a import X\n"
                      "from fmus.common.fmi_slave import SlaveBase\nclass Thing(SlaveBase):\n    pass\n")
    (tmp_path / "s1").mkdir()
    ident, name, staged = stage(script, pkg, tmp_path / "s1")
    assert (ident, name) == ("Thing", "fmus_thing")
    text = staged.read_text()
    assert "import fmus_thing.common.a as a" in text and "from fmus_thing.common.a import X" in text
    assert (tmp_path / "s1" / "fmus_thing" / "common" / "a.py").is_file()
    (pkg / "common" / "a.py").write_text("from fmus.common.b import X\n")
    (tmp_path / "s2").mkdir()
    with pytest.raises(BuildError, match="relatively"):
        stage(script, pkg, tmp_path / "s2")


def test_unit_parser():
    assert unit_base("N.s/m") == (1.0, {"kg": 1, "s": -1})
    assert unit_base("N.m") == (1.0, {"kg": 1, "m": 2, "s": -2})
    assert unit_base("m/s2") == (1.0, {"m": 1, "s": -2})
    assert unit_base("1") == (1.0, {})
    assert unit_base("N.m/(rad.s)") == (1.0, {"kg": 1, "m": 2, "s": -3, "rad": -1})
    f, e = unit_base("deg")
    assert e == {"rad": 1} and f == pytest.approx(math.pi / 180)
    with pytest.raises(BuildError, match="unknown symbol 'furlong'"):
        unit_base("furlong/s")
    with pytest.raises(BuildError, match="missing"):
        unit_base("N.m/(rad.s")


def test_model_structure_declares_feedthrough():
    class Feed(SlaveBase):
        DESCRIPTION = "feedthrough fixture"
        DEFAULT_EXPERIMENT = dict(start=0.0, stop=1.0, step=0.1)
        DIRECT_FEEDTHROUGH = True
        OUTPUT_DEPENDENCIES = {"c": []}

        def __init__(self, **kw):
            super().__init__(**kw)
            self.k, self.x, self.y, self.c = 1.0, 0.0, 0.0, 1.0
            self.add("k", "parameter", unit="N/m", description="k")
            self.add("x", "input", unit="m", description="x")
            self.add("y", "output", unit="N", description="y = k x")
            self.add("c", "output", unit="1", description="constant in the inputs")

        def step(self, t, h):
            self.y = self.k * self.x

    xml = ET.tostring(Feed(instance_name="f").to_xml())
    root = ET.fromstring(complete_model_description(xml, Feed))
    sv = {v.get("name"): v for v in root.iter("ScalarVariable")}
    assert sv["y"].get("initial") == "calculated" and sv["y"].find("Real").get("start") is None
    outs = {u.get("index"): u.get("dependencies") for u in root.find("ModelStructure/Outputs")}
    assert outs == {"3": "2", "4": ""}
    iu = {u.get("index"): u.get("dependencies")
          for u in root.find("ModelStructure/InitialUnknowns")}
    assert iu == {"3": "1 2", "4": "1"}


def test_stale_detection(tmp_path):
    pkg = tmp_path / "fmus"
    pkg.mkdir()
    src = pkg / "m.py"
    src.write_text("")
    fmu = tmp_path / "X.fmu"
    assert is_stale(fmu, pkg)  # missing
    fmu.write_text("")
    future = time.time() + 100
    os.utime(fmu, (future, future))
    assert not is_stale(fmu, pkg)
    os.utime(src, (future + 10, future + 10))
    assert is_stale(fmu, pkg)


def python_host_env():
    """The recipe of docs/other-tools.md for a non-Python importer: preload libpython, point the
    embedded interpreter at this installation and at the packages of this environment."""
    import site
    import sys
    import sysconfig

    lib = os.path.join(sysconfig.get_config_var("LIBDIR") or "",
                       sysconfig.get_config_var("INSTSONAME") or "")
    if not os.path.isfile(lib):
        pytest.skip(f"no shared libpython ({lib}): a static Python cannot host pythonfmu FMUs")
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LD_PRELOAD": lib,
            "PYTHONHOME": sys.base_prefix, "PYTHONPATH": os.pathsep.join(site.getsitepackages())}


@pytest.mark.fmu
def test_fmu_runs_in_a_host_without_python(fixture_fmus, tmp_path):
    """A C importer (tests/fixtures/fmi2_host.c) runs the FMU with that recipe."""
    import subprocess
    import sys

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("needs a C compiler on Linux")
    host = tmp_path / "fmi2_host"
    subprocess.run([cc, "-O1", "-o", str(host), os.path.join(FIXTURES, "fmi2_host.c"), "-ldl"],
                   check=True, capture_output=True)
    unz = tmp_path / "unz"
    with zipfile.ZipFile(fixture_fmus["alpha"]) as z:
        z.extractall(unz)
        root = ET.fromstring(z.read("modelDescription.xml"))
    vr = next(sv.get("valueReference") for sv in root.iter("ScalarVariable")
              if sv.get("name") == "z")
    r = subprocess.run([str(host), str(unz), "DummyAlpha", root.get("guid"), "0.1", "0.01", vr],
                       env=python_host_env(), capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["t=0.1", "value=0.19999999999999998"]  # z = gain*u*t = 0.2
    # and without the recipe the same host cannot even load it
    bare = subprocess.run([str(host), str(unz), "DummyAlpha", root.get("guid"), "0.1", "0.01", vr],
                          env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=HANG)
    assert bare.returncode != 0 and "undefined symbol" in bare.stderr
