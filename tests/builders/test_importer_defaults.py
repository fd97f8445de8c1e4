"""Every FMU, in both builds, as a new user's importer meets it: FMPy's simulate_fmu with no
options runs to the default experiment's stop time; a wrong GUID, a second
fmi2EnterInitializationMode / fmi2ExitInitializationMode / fmi2Terminate and a step out of
turn are fmi2Error (the PythonFMU build through its FMI front, fmus/glue/pyshim.c); a bad
String parameter comes back from fmi2ExitInitializationMode as fmi2Error with its message;
and no output is -0. The FMUs are driven in a fresh interpreter
(tests/fixtures/importer_defaults_driver.py): PythonFMU binaries loaded through FMPy can
abort a process at exit."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from fixtures.processes import HANG  # a hang guard, never a speed limit

DRIVER = Path(__file__).resolve().parents[1] / "fixtures" / "importer_defaults_driver.py"
FMUS = ("FlexibleManipulator", "HybridController", "RigidEnvironment",
        "DeformableEnvironment", "NonuniformEnvironment")
ERROR = 3


@pytest.fixture(scope="module", params=["native", "pythonfmu"])
def driven(request, built_fmus, native_five):
    if request.param == "native":
        paths = [str(native_five / f"{n}.fmu") for n in FMUS]
    else:
        paths = [str(built_fmus.path(n)) for n in FMUS]
    r = subprocess.run([sys.executable, str(DRIVER), *paths], capture_output=True, text=True,
                       timeout=HANG)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    return {Path(p).stem: doc[p] for p in paths}


@pytest.mark.fmu
@pytest.mark.parametrize("name", FMUS)
def test_simulate_fmu_with_no_options_runs_to_the_stop_time(driven, name):
    sim = driven[name]["simulate_fmu"]
    assert sim["ok"], sim.get("error")
    assert sim["t_end"] == pytest.approx(float(sim["stop"]))


@pytest.mark.fmu
@pytest.mark.parametrize("name", FMUS)
def test_call_sequence_and_guid_rules_are_the_native_ones(driven, name):
    d = driven[name]
    assert d["wrong_guid"].startswith("refused")
    assert any("GUID '{00000000-0000-0000-0000-000000000000}' does not match" in m
               for m in d["wrong_guid_errors"])
    assert d["step_before_init"] == ERROR
    assert (d["enter"], d["enter_again"]) == (0, ERROR)
    assert (d["exit"], d["exit_again"]) == (0, ERROR)
    assert d["steps"] == [0, 0, 0]
    assert (d["terminate"], d["terminate_again"], d["step_after_terminate"]) == (0, ERROR,
                                                                                ERROR)


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["FlexibleManipulator", "HybridController"])
def test_a_bad_string_parameter_is_an_error_at_exit_of_initialisation(driven, name):
    bad = driven[name]["bad_string"]
    assert bad["exit"] == ERROR and bad["step"] == ERROR
    assert any(bad["name"] in m and "'no-such-choice'" in m for m in bad["errors"]), bad


@pytest.mark.fmu
@pytest.mark.parametrize("name", FMUS)
def test_no_output_is_negative_zero(driven, name):
    assert driven[name]["negative_zero_outputs"] == []


@pytest.mark.fmu
@pytest.mark.parametrize("build", ["native", "pythonfmu"])
def test_the_exported_system_runs_under_simulate_ssp_with_no_options(build, built_fmus,
                                                                     native_five, tmp_path):
    # FMPy's SSP runner: 1 s at 10 ms (5 controller samples a step), Jacobi, every
    # connector 0.0 until the first exchange
    from cosim.api import export
    fmus = native_five if build == "native" else built_fmus.path("HybridController").parent
    ssp = export("rigid-15s", tmp_path, fmus=fmus)
    r = subprocess.run([sys.executable, str(DRIVER), "--ssp", str(ssp)], capture_output=True,
                       text=True, timeout=HANG)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])[str(ssp)]
    assert got["ok"], got.get("error")
    assert got["t_end"] == pytest.approx(0.99) and got["finite"]
    # the contact is kept at the preload (0.01 N desired), not lost or bouncing
    assert 0.0 < got["max_force_normal_after_exchange"] < 0.05
