"""The public API (cosim.api, re-exported by cosim): what each function takes and returns,
on the stand-in FMUs (the master's own tests cover the stepping)."""
import dataclasses
import math

import numpy as np
import pytest

import cosim
from fixtures.master.standins import build_standins, scenario_file

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus():
    return build_standins()


def test_the_front_door_exports_the_api():
    from cosim import api, errors, studies
    for name in cosim.__all__:
        assert hasattr(cosim, name), name
    assert cosim.run is api.run and cosim.sweep is studies.sweep
    assert cosim.ScenarioError is errors.ScenarioError
    assert set(cosim.INPUT_ERRORS) == {errors.ScenarioError, errors.FmuError,
                                       errors.BuildError, errors.OutDirError}


def test_load_takes_a_shipped_name_a_toml_file_and_an_ssp_archive(fmus, tmp_path):
    sc = cosim.load("rigid-30s")
    assert sc.name == "rigid-30s" and sc.simulation.stop == 30.0
    f = scenario_file(tmp_path, fmus, stop=0.2)
    assert cosim.load(f).name == "s" and cosim.load(str(f)).simulation.stop == 0.2
    ssp = cosim.export(f, tmp_path / "ssp")
    assert ssp == tmp_path / "ssp" / "s.ssp" and ssp.is_file()
    back = cosim.load(ssp)
    assert back.simulation == cosim.load(f).simulation
    with pytest.raises(cosim.ScenarioError, match="did you mean 'rigid-30s'"):
        cosim.load("rigid-31s")


def test_vary_applies_the_command_lines_variations_in_order(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=0.4)
    a = cosim.vary(f, set=["controller.kp_f=0.5"], stop=0.2, algorithm="jacobi")
    b = cosim.vary(f, set={"controller.kp_f": 0.5}, stop=0.2, algorithm="jacobi")
    assert a == b
    assert a.instance("controller").parameter_dict["kp_f"] == 0.5
    assert a.simulation.stop == 0.2 and a.simulation.algorithm == "jacobi"
    assert a.metrics.window == (0.1, 0.2)  # clipped to the shorter stop
    with pytest.raises(cosim.ScenarioError, match="--environment granite"):
        cosim.vary(f, environment="granite")
    with pytest.raises(cosim.ScenarioError, match="--environment ''"):
        cosim.vary(f, environment="")


def test_run_returns_records_metrics_and_paths(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=0.2, expect="max_force_error = 1e-9",
                      record=["plant.tip_x", "environment.force_normal"])
    r = cosim.run(f, out=tmp_path / "out", plot=False)
    assert isinstance(r, cosim.Run) and r.completed and not r.passed
    assert r.failed and "max_force_error" in r.failed[0]
    assert set(r.records) >= {"plant.tip_x", "environment.force_normal"}
    assert r.time[0] == 0.0 and math.isclose(r.time[-1], 0.2)
    assert np.array_equal(r.column("plant.tip_x"), r.records["plant.tip_x"])
    with pytest.raises(KeyError, match="did you mean 'plant.tip_x'"):
        r.column("plant.tip_xx")
    assert [p.name for p in r.paths] == ["s.csv", "s.json"]
    assert r.metrics["max_force_error"] > 1e-9
    text = r.report()
    assert text.startswith("s: completed 0.2 of 0.2 s") and "expectations not met" in text
    # no out: nothing written
    assert cosim.run(f, plot=False).paths == []


def test_check_never_raises_for_bad_input(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=0.2, record=["plant.tip_xx"])
    c = cosim.check(f)
    assert isinstance(c, cosim.Check) and c.run is None and not c.passed
    assert c.verdict == "ERROR" and "plant.tip_xx" in c.error and c.line().startswith("ERROR")
    ok = cosim.check(scenario_file(tmp_path, fmus, name="ok", stop=0.2,
                                   expect="max_force_error = 1.0"))
    assert ok.passed and ok.verdict == "PASS" and ok.line().startswith("PASS ok")


def test_a_prepared_system_is_run_as_it_is(fmus, tmp_path):
    sc = cosim.load(scenario_file(tmp_path, fmus, stop=0.2))
    system = cosim.prepare(sc)
    r = cosim.run(sc, system=system, plot=False)
    assert r.completed and r.scenario is sc
    again = cosim.run(dataclasses.replace(sc), plot=False)
    assert np.array_equal(r.result.data, again.result.data)


def test_build_returns_the_fmus_it_built_or_found(tmp_path):
    built = cosim.build(["RigidEnvironment"], out=tmp_path)
    assert list(built) == ["RigidEnvironment"] and built["RigidEnvironment"].is_file()
    with pytest.raises(cosim.BuildError, match="unknown FMU"):
        cosim.build(["NoSuchModel"], out=tmp_path)
    rows = {ident: state for ident, _, state in cosim.fmus()}
    assert set(rows) >= {"FlexibleManipulator", "HybridController", "RigidEnvironment"}
