"""Swapping an instance (--controller, --fmu, the API's controller= and replace=), the
refusal of inputs nothing drives, [open] inputs, and bounds whose signal does not exist;
on the stand-ins, one of them a user's controller with ports of its own names."""
import json
import shutil

import pytest

import cosim
from cosim import cli
from fixtures.master.standins import (OWN_PORTS_CONNECTIONS, build_own_ports, build_standins,
                                      scenario_file)

pytestmark = pytest.mark.fmu

# the user's controller scored on its own references
OWN_METRICS = '''window = [0.1, 0.4]
force_desired = "controller.f_ref_out"
position_desired = "controller.x_ref_out"'''


@pytest.fixture(scope="module")
def fmus():
    return build_standins()


@pytest.fixture(scope="module")
def own():
    return build_own_ports()


def test_a_controller_of_its_own_names_is_refused_naming_its_inputs(fmus, own, tmp_path, cosim):
    f = scenario_file(tmp_path, fmus, stop=0.2)
    code, out, err = cosim("run", f, "--controller", own, "--out", tmp_path / "o", "-q")
    assert code == 2 and out == "" and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert "inputs neither connected nor given a value" in err
    for name in ("controller.q1", "controller.q2", "controller.f_meas", "plant.tau1"):
        assert name in err, (name, err)
    assert not (tmp_path / "o" / "s.csv").exists()      # refused before it stepped


def test_the_same_controller_runs_through_connections(fmus, own, tmp_path, cosim):
    """The documented route: the scenario names the FMU (a path relative to the scenario
    file) and maps its ports in [connections] and its references in [metrics]."""
    folder = tmp_path / "mine"
    folder.mkdir()
    shutil.copy(own, folder / "MyCtrl.fmu")
    f = scenario_file(folder, fmus, stop=0.4, connections=OWN_PORTS_CONNECTIONS,
                      metrics=OWN_METRICS, expect="stable = true\nmax_force_error = 0.1")
    text = f.read_text().replace(f'fmu = "{fmus["StandInController"]}"', 'fmu = "MyCtrl.fmu"')
    f.write_text(text.replace("duration = 0.4", "duration = 0.4\nkp = 400.0"))
    code, out, err = cosim("check", f, "--out", tmp_path / "o", "-q")
    assert code == 0, out + err
    doc = json.loads((tmp_path / "o" / "s.json").read_text())
    assert doc["unconnected_inputs"] == [] and doc["expect"]["passed"]
    assert doc["metrics"]["max_force_error"] < 0.1 and doc["metrics"]["max_force_desired"] > 0.2


def test_a_contract_named_controller_connects_by_itself(fmus, tmp_path, cosim, monkeypatch):
    """--controller and --fmu take a path relative to the current folder."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(fmus["StandInController"], tmp_path / "Other.fmu")
    f = scenario_file(tmp_path, fmus, stop=0.2, expect="stable = true")
    code, out, err = cosim("run", f.name, "--controller", "Other.fmu", "--out", "o", "-q",
                           "--no-plot")
    assert code == 0, err
    assert out.startswith("s [controller Other.fmu]: completed 0.2 of 0.2 s"), out
    doc = json.loads((tmp_path / "o" / "s.json").read_text())
    assert doc["fmus"]["controller"]["fmu"] == str(tmp_path / "Other.fmu")
    assert doc["swapped"] == {"controller": str(tmp_path / "Other.fmu")}
    code, out, err = cosim("check", f.name, "--controller", "Other.fmu", "--out", "o2", "-q")
    assert code == 0 and out.startswith("PASS s [controller Other.fmu]  [completed 0.2 of"), out
    code, out, err = cosim("run", f.name, "--fmu", "environment=missing.fmu", "--out", "o")
    assert code == 2 and f"--fmu environment=missing.fmu: FMU file {tmp_path / 'missing.fmu'} " \
        "not found" in err


def test_the_api_swaps_by_replace_and_controller(fmus, own, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=0.1)
    sc = cosim.vary(f, replace={"controller": str(own)})
    assert sc.instance("controller").fmu == str(own) and sc.swapped == {"controller": str(own)}
    assert sc.instance("controller").parameters == ()    # they belonged to the old FMU
    assert cosim.vary(f, controller=str(own)).swapped == sc.swapped
    with pytest.raises(cosim.ScenarioError, match="no instance 'controler'; did you mean"):
        cosim.vary(f, replace=["controler=" + str(own)])
    with pytest.raises(cosim.ScenarioError, match="expected INSTANCE=PATH"):
        cosim.vary(f, replace=["controller"])
    with pytest.raises(cosim.ScenarioError, match=r"neither connected.*controller\.q1"):
        cosim.run(f, replace={"controller": own})


def test_open_inputs_are_declared_or_named(fmus, own, tmp_path, cosim):
    # the stand-in user controller on the contract's plant, mapped but for one reading
    conns = OWN_PORTS_CONNECTIONS.replace('"controller.q2" = "plant.theta2"\n', "")

    def run(extra=""):
        f = scenario_file(tmp_path, fmus, name="a", stop=0.4, connections=conns,
                          metrics=OWN_METRICS, extra=extra)
        f.write_text(f.read_text().replace(f'fmu = "{fmus["StandInController"]}"',
                                           f'fmu = "{own}"'))
        return cosim("run", f, "--out", tmp_path / "o", "--no-plot", "-q")

    code, _, err = run()
    assert code == 2 and "controller.q2" in err and "controller.q1" not in err, err
    code, _, err = run('[open]\ninputs = ["controller.q2"]')
    assert code == 0, err
    code, _, err = run('[open]\ninputs = ["controller.*2"]')     # a pattern
    assert code == 0, err
    code, _, err = run('[open]\ninputs = ["controller.q3", "controller.q2"]')
    assert code == 2, err
    assert "open.inputs[0]: controller.q3: StandInOwnPorts has no input 'q3'; its inputs: " \
        "q1, q2, f_meas" in err, err


def test_a_bound_whose_signal_does_not_exist_is_named(fmus, own, tmp_path, cosim):
    """Left to the default metrics, the user's controller has no controller.force_des: a
    bound that needs it is refused before the run, naming the missing desired force; the
    divergence check of `stable` names it too, instead of blaming an unstable coupling."""
    f = scenario_file(tmp_path, fmus, stop=0.4, connections=OWN_PORTS_CONNECTIONS,
                      metrics="", expect="stable = true\nmax_force_error = 0.1")
    f.write_text(f.read_text().replace(f'fmu = "{fmus["StandInController"]}"', f'fmu = "{own}"')
                 .replace("duration = 0.4", ""))
    code, _, err = cosim("run", f, "--out", tmp_path / "o", "--no-plot", "-q")
    assert code == 2, err
    assert "expect.max_force_error: max_force_error needs the signal [metrics] force_desired " \
        "(controller.force_des, which does not exist): no output is connected as the " \
        "desired force" in err, err
    f.write_text(f.read_text().replace("max_force_error = 0.1", ""))
    code, out, err = cosim("run", f, "--out", tmp_path / "o", "--no-plot", "-q")
    assert code == 1 and "FAILED" in out, out + err
    assert "no output is connected as the desired force ([metrics] force_desired = " \
        "controller.force_des does not exist)" in err, err
    assert "unstable coupling" not in err


def test_export_swaps_by_replace(fmus, tmp_path, cosim):
    """cosim export's --fmu writes one FMU, so its swap is --replace: the archive carries
    the FMU swapped in."""
    import zipfile
    shutil.copy(fmus["StandInController"], tmp_path / "Other.fmu")
    f = scenario_file(tmp_path, fmus, stop=0.1)
    code, out, err = cosim("export", f, "--replace", f"controller={tmp_path / 'Other.fmu'}",
                           "--out", tmp_path / "o")
    assert code == 0, err
    names = zipfile.ZipFile(tmp_path / "o" / "s.ssp").namelist()
    assert "resources/Other.fmu" in names and "resources/StandInController.fmu" not in names
