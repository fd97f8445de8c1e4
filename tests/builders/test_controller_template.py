"""`cosim new controller`: the folder it writes, in both languages, works as its README
says: the README's two commands (rebuild, test) run and pass in a fresh folder, the
scenario keeps rigid-30s's bounds, a rebuilt FMU runs in a fresh process, and bad input
is one line with exit status 2."""
import json
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
import yaml  # (PyYAML: a dependency of dask, which cosim needs)
from fixtures.processes import HANG  # a hang guard, never a speed limit

REPO = Path(__file__).resolve().parents[2]
COSIM = [sys.executable, "-m", "cosim.cli"]

pytestmark = pytest.mark.fmu


def _run(argv, cwd, timeout=HANG):
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _readme_commands(folder: Path):
    """The commands of the README's first sh block, `python` as this interpreter."""
    text = (folder / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", text, re.S).group(1)
    cmds = [ln.split()[1:] for ln in block.strip().splitlines()]
    assert [ln.split()[0] for ln in block.strip().splitlines()] == ["python", "python"]
    return [[sys.executable] + c for c in cmds]


def _starts(fmu: Path) -> dict:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return {sv.get("name"): sv[0].get("start") for sv in root.iter("ScalarVariable")}


@pytest.mark.parametrize("language", ["python", "c"])
def test_a_new_controller_s_readme_commands_rebuild_and_pass(tmp_path, language):
    name = {"python": "MyCtrlPy", "c": "MyCtrlC"}[language]
    r = _run(COSIM + ["new", "controller", name, "--language", language], tmp_path)
    assert r.returncode == 0, r.stderr
    folder = tmp_path / name
    assert r.stdout.startswith(f"wrote {name}/ and built {name}/{name}.fmu")
    source = folder / (f"{name}.py" if language == "python" else f"{name}.c")
    for rel in (source.name, f"{name}.fmu", f"scenarios/{name}-rigid-30s.toml", "pytest.ini",
                ".github/workflows/ci.yml", "README.md", "build.py", "controller.toml",
                ".gitignore"):
        assert (folder / rel).is_file(), rel
    assert "@NAME@" not in "".join(p.read_text() for p in folder.rglob("*")
                                   if p.is_file() and p.suffix != ".fmu")
    # the workflow runs the README's two commands
    ci = yaml.safe_load((folder / ".github" / "workflows" / "ci.yml").read_text())
    runs = [st.get("run", "") for st in ci["jobs"]["scenarios"]["steps"]]
    assert "python build.py" in runs
    assert any(r.startswith("python -m pytest") for r in runs)

    # the README's commands, as a user runs them in the folder
    build, test = _readme_commands(folder)
    before = (folder / f"{name}.fmu").stat().st_mtime_ns
    r = _run(build, folder)
    assert r.returncode == 0, r.stderr
    assert (folder / f"{name}.fmu").stat().st_mtime_ns != before
    r = _run(test + ["-p", "no:cacheprovider", "--cosim-out=results"], folder)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert re.search(r"\b1 passed\b", r.stdout), r.stdout[-2000:]
    # ... and the scenario that passed is rigid-30s's task and bounds, run to its end
    doc = json.loads((folder / "results" / f"{name}-rigid-30s.json").read_text())
    assert doc["status"] == "completed" and doc["t_end"] == pytest.approx(30.0)
    assert doc["expect"]["passed"] is True
    assert doc["metrics"]["max_force_error"] <= 0.04
    assert doc["metrics"]["max_position_error"] <= 6e-4
    shipped = tomllib.loads((REPO / "cosim" / "scenarios" / "rigid-30s.toml").read_text())
    mine = tomllib.loads((folder / "scenarios" / f"{name}-rigid-30s.toml").read_text())
    assert mine["expect"] == shipped["expect"] and mine["metrics"] == shipped["metrics"]
    assert mine["simulation"] == shipped["simulation"]
    assert mine["fmus"]["controller"]["fmu"] == f"../{name}.fmu"

    # a changed source, rebuilt, runs in a fresh process with the change
    if language == "python":
        text = source.read_text().replace('("kp_x", 100.0,', '("kp_x", 123.0,')
    else:
        source = folder / "controller.toml"
        text = source.read_text().replace("kp_x = { start = 100.0,", "kp_x = { start = 123.0,")
    assert text != source.read_text()
    source.write_text(text)
    r = _run(build, folder)
    assert r.returncode == 0, r.stderr
    assert float(_starts(folder / f"{name}.fmu")["kp_x"]) == 123.0
    r = _run(COSIM + ["run", f"scenarios/{name}-rigid-30s.toml", "--stop", "0.5", "--quiet",
                      "--no-plot", "--out", "results/short"], folder)
    assert r.returncode == 0, r.stderr
    assert "completed 0.5 of 0.5 s" in r.stdout
    # a bad gain is refused at initialisation, naming it
    r = _run(COSIM + ["run", f"scenarios/{name}-rigid-30s.toml", "--stop", "0.1", "--quiet",
                      "--no-plot", "--set", "controller.kd_x=-1", "--out", "results/bad"],
             folder)
    assert r.returncode == 2 and "parameter kd_x = -1.0 must be" in r.stderr.splitlines()[-1], \
        r.stdout + r.stderr


def test_a_new_controller_keeps_rigid_30s_s_bounds_through_controller(tmp_path):
    """As the controller authors' page says: `cosim new controller X`, then the shipped
    rigid-30s with X swapped in by --controller, to its end, within its [expect] bounds."""
    r = _run(COSIM + ["new", "controller", "X"], tmp_path)
    assert r.returncode == 0, r.stderr
    r = _run(COSIM + ["check", "rigid-30s", "--controller", "X/X.fmu", "--quiet", "--out",
                      "res"], tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert r.stdout.startswith("PASS rigid-30s"), r.stdout
    doc = json.loads((tmp_path / "res" / "rigid-30s.json").read_text())
    assert doc["status"] == "completed" and doc["t_end"] == pytest.approx(30.0)
    assert doc["expect"]["passed"] is True
    assert doc["metrics"]["max_force_error"] <= 0.04


def test_an_existing_folder_is_refused_unless_force(tmp_path):
    import cosim
    folder = cosim.new_controller("Twice", out=tmp_path)
    (folder / "notes.txt").write_text("mine")
    (folder / "Twice.py").write_text("# edited\n")
    r = _run(COSIM + ["new", "controller", "Twice", "--out", str(tmp_path)], tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "exists already" in r.stderr and "--force" in r.stderr
    assert "Traceback" not in r.stderr
    assert (folder / "Twice.py").read_text() == "# edited\n"
    r = _run(COSIM + ["new", "controller", "Twice", "--out", str(tmp_path), "--force"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "class Twice(SlaveBase)" in (folder / "Twice.py").read_text()
    assert (folder / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("args, words", [
    (["9lives"], "use a letter"),
    (["numpy"], "already a module"),
    (["FlexibleManipulator"], "already a module or FMU"),
    (["Ok", "--language", "rust"], "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    r = _run(COSIM + ["new", "controller"] + args, tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and words in r.stderr, r.stderr
    assert not any(tmp_path.iterdir())


def test_a_broken_source_or_manifest_fails_the_build_in_one_line(tmp_path):
    import cosim
    folder = cosim.new_controller("Broken", language="c", out=tmp_path)
    build = [sys.executable, "build.py"]
    good = (folder / "controller.toml").read_text()
    (folder / "controller.toml").write_text(good.replace("start = 0.3,", "start = 'x',", 1))
    r = _run(build, folder)
    assert r.returncode == 2
    assert r.stderr.startswith("build.py: error: ") and "kp_f.start = 'x'" in r.stderr
    assert r.stderr.count("\n") == 1 and "controller.toml" in r.stderr
    (folder / "controller.toml").write_text(good)
    (folder / "Broken.c").write_text((folder / "Broken.c").read_text().replace(
        "V(kp_x)", "V(no_such_parameter)", 1))
    r = _run(build, folder)  # the compiler's own lines follow the first
    assert r.returncode == 2 and "compiling Broken" in r.stderr and "no_such_parameter" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("language", ["python", "c"])
def test_the_fmu_is_valid_has_the_contract_s_ports_and_restores_its_state(tmp_path, language):
    import cosim
    from fmpy.validation import validate_fmu

    from fmus.common.ports import ports_for
    name = f"Valid{language.capitalize()}"
    folder = cosim.new_controller(name, language=language, out=tmp_path)
    fmu = folder / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("modelDescription.xml"))
    assert f"binaries/linux64/{name}.so" in names
    if language == "c":
        assert f"sources/{name}.c" in names and "sources/fmu_core.c" in names
        assert root.find("CoSimulation").get("needsExecutionTool") == "false"
    by_name = {sv.get("name"): sv for sv in root.iter("ScalarVariable")}
    for p in ports_for("controller"):
        sv = by_name[p.name]
        assert sv.get("causality") == p.causality and sv[0].get("unit") == p.unit
    # fmi2GetFMUstate / fmi2SetFMUstate: the filters and integrators come back, so the same
    # steps after a restore give the same torques (in a process of its own: PythonFMU)
    r = _run([sys.executable, "-c", STATE_SCRIPT, str(fmu)], tmp_path, timeout=HANG)
    assert r.returncode == 0, r.stdout + r.stderr
    first, again, other = json.loads(r.stdout.strip().splitlines()[-1])
    assert first == again and first != other


STATE_SCRIPT = r"""
import json, math, os, sys
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
s.instantiate(loggingOn=True)
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
th0 = s.getReal([vr[f"theta{i}"] for i in range(1, 5)])
t = 0.0
def steps(n, wobble):
    global t
    out = []
    for k in range(n):
        s.setReal([vr["theta1"], vr["ft_mx"], vr["ft_fy"]],
                  [th0[0] + wobble * math.sin(7 * t), 0.01 * t, -0.05 * t])
        s.doStep(t, 0.002)
        t += 0.002
        out.append(s.getReal([vr["tau1"], vr["tau2"], vr["force_est"], vr["x_est"]]))
    return out
steps(300, 1e-3)
state, t_saved = s.getFMUstate(), t
first = steps(100, 1e-3)
s.setFMUstate(state)
t = t_saved
again = steps(100, 1e-3)
s.setFMUstate(state)
t = t_saved
other = steps(100, 2e-3)
s.freeFMUstate(state)
s.terminate()
s.freeInstance()
print(json.dumps([first[-1], again[-1], other[-1]]))
sys.stdout.flush()
os._exit(0)
"""


# the template's slave with FMI names of its own, bound to the same attributes: the
# inputs q1..q4 (encoders), fy, fz, moment (sensor), the outputs u1..u4, f_ref, s_ref
OWN_PORTS = '''
        for i in range(1, 5):
            self.add(f"q{i}", "input", unit="rad", description=f"encoder {i}",
                     getter=lambda i=i: getattr(self, f"theta{i}"),
                     setter=lambda v, i=i: setattr(self, f"theta{i}", v))
        for own, attr, unit in (("fy", "ft_fy", "N"), ("fz", "ft_fz", "N"),
                                ("moment", "ft_mx", "N.m")):
            setattr(self, attr, 0.0)
            self.add(own, "input", unit=unit, description=attr,
                     getter=lambda a=attr: getattr(self, a),
                     setter=lambda v, a=attr: setattr(self, a, v))
        for own, attr, unit in (("u1", "tau1", "N.m"), ("u2", "tau2", "N.m"),
                                ("u3", "tau3", "N.m"), ("u4", "tau4", "N.m"),
                                ("f_ref", "force_des", "N"), ("s_ref", "x_des", "m")):
            setattr(self, attr, 0.0)
            self.add(own, "output", unit=unit, description=attr,
                     getter=lambda a=attr: getattr(self, a))
'''


def test_a_controller_with_port_names_of_its_own_runs_through_the_page_s_connections(tmp_path):
    """docs/controllers.md's [connections] block, as it stands, connects a controller whose
    ports have names of their own, and the run keeps rigid-30s's bounds."""
    import cosim
    folder = cosim.new_controller("OwnPorts", out=tmp_path)
    src = folder / "OwnPorts.py"
    line = '        self.add_ports("controller")  # theta1..4, ft_* in; tau1..4, x_des, ... out\n'
    assert line in src.read_text()
    src.write_text(src.read_text().replace(line, OWN_PORTS))
    cosim.build_controller(folder)
    page = (REPO / "docs" / "controllers.md").read_text()
    block = re.search(r"```toml\n(.*?)```", page, re.S).group(1)
    assert block.rstrip().splitlines()[-3] == "[metrics]"  # the rest of [metrics] follows
    block = block.replace('fmu = "MyController.fmu"', 'fmu = "OwnPorts/OwnPorts.fmu"')
    shipped = tomllib.loads((REPO / "cosim" / "scenarios" / "rigid-30s.toml").read_text())
    rest = {k: v for k, v in shipped["metrics"].items()
            if k not in ("force_desired", "position_desired")}
    scenario = tmp_path / "own-ports.toml"
    scenario.write_text(
        'name = "own-ports"\n[simulation]\nstop = 30.0\nstep = 0.002\n'
        '[fmus.plant]\nfmu = "FlexibleManipulator"\n'
        '[fmus.environment]\nfmu = "RigidEnvironment"\n'
        '[record]\nvariables = ["plant.tip_x", "controller.s_ref", "controller.f_ref", '
        '"environment.force_normal", "plant.beam_deflection", "environment.penetration"]\n'
        '[expect]\nstable = true\nmax_force_error = 0.04\nmax_position_error = 6e-4\n'
        'contact_after = 6.0\nmax_penetration = 1e-4\n'
        'max_deflection = { min = 0.05, max = 0.3 }\n'
        + block + "".join(f"{k} = {json.dumps(v)}\n" for k, v in rest.items()))
    r = _run(COSIM + ["check", str(scenario), "--quiet", "--out", str(tmp_path / "out")],
             tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("PASS own-ports"), r.stdout
    doc = json.loads((tmp_path / "out" / "own-ports.json").read_text())
    assert not doc["unconnected_inputs"], doc["unconnected_inputs"]
