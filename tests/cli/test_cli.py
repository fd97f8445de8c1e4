"""The `cosim` command on stand-in FMUs: results files, one-line errors with exit status 2,
a failing run's partial results with exit status 1, check reports, list and bench."""
import json
import subprocess
import sys

import numpy as np
import pytest

from cosim import cli
from cosim.results.files import read_csv
from fixtures.master.standins import build_standins, scenario_file, scenario_text
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus():
    return build_standins()


def _cosim(*args):
    """Run the command in a fresh interpreter, as a user would (tracebacks would show)."""
    r = subprocess.run([sys.executable, "-m", "cosim.cli", *map(str, args)],
                       capture_output=True, text=True, timeout=HANG)
    return r.returncode, r.stdout, r.stderr


def test_run_writes_csv_json_png_and_prints_the_comparison(fmus, tmp_path, capsys):
    f = scenario_file(tmp_path, fmus, stop=0.4, expect="max_force_error = 0.05\nstable = true",
              record=["plant.tip_x", "controller.x_des", "controller.force_des",
                      "environment.force_normal", "plant.beam_deflection"])
    out = tmp_path / "out"
    assert cli.main(["run", str(f), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "s: completed 0.4 of 0.4 s" in text and "order plant -> controller -> environment" in text
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("max force error"))
    assert "0.02 N" in line and "<= 0.05 N" in line          # paper and bound beside the run
    names, units, t, data = read_csv(out / "s.csv")
    header = (out / "s.csv").read_text().splitlines()[0]
    assert header.startswith("time [s],plant.tip_x [m],controller.x_des [m],")
    assert names[:2] == ["plant.tip_x", "controller.x_des"] and units[0] == "m"
    # the scored penetration (a default metric variable) is recorded too
    assert names[5:] == ["environment.penetration"]
    assert data.shape == (201, 6) and t[-1] == pytest.approx(0.4)
    doc = json.loads((out / "s.json").read_text())
    assert doc["status"] == "completed" and doc["expect"] == {"passed": True, "failed": []}
    m = doc["metrics"]
    for key in ("max_force_error", "rms_force_error", "max_position_error", "rms_position_error",
                "max_deflection", "max_penetration", "wall_time_s", "real_time_factor"):
        assert isinstance(m[key], float), key
    assert m["window"] == [0.1, 0.4]
    assert (out / "s.png").stat().st_size > 10_000


def test_set_and_environment_options(fmus, tmp_path, capsys):
    f = scenario_file(tmp_path, fmus, stop=0.1, record=["environment.gap", "plant.tip_y"])
    out = tmp_path / "o"
    assert cli.main(["run", str(f), "--out", str(out), "--no-plot", "-q",
                     "--set", "environment.surface_y=0.17"]) == 0
    _, _, _, data = read_csv(out / "s.csv")
    assert data[0, 0] == pytest.approx(0.01)  # gap = 0.18 - 0.17 with the override
    assert cli.main(["run", str(f), "--out", str(out), "--no-plot", "-q",
                     "--environment", str(fmus["StandInNaNWall"]),
                     "--set", "environment.nan_at=0.05"]) == 1
    assert "non-finite output environment.gap" in capsys.readouterr().err


@pytest.mark.parametrize("case", ["misspelled", "unit", "missing", "malformed", "unknown",
                                  "parameter", "environment"])
def test_input_errors_are_one_line_with_exit_status_2(fmus, tmp_path, case):
    if case == "misspelled":
        f, expect = scenario_file(tmp_path, fmus, record=["plant.tip_xx"]), "record.variables[0]: plant.tip_xx"
    elif case == "unit":
        f = scenario_file(tmp_path, fmus, connections='"environment.tip_x" = "plant.tip_vx"')
        expect = "unit mismatch: plant.tip_vx [m/s] -> environment.tip_x [m]"
    elif case == "missing":
        f = tmp_path / "m.toml"
        f.write_text(scenario_text(fmus).replace(str(fmus["StandInWall"]), "Wall.fmu"))
        expect = "fmus.environment.fmu: FMU file"
    elif case == "malformed":
        f = tmp_path / "t.toml"
        f.write_text("[simulation\nstop = 1")
        expect = "malformed TOML"
    elif case == "unknown":
        f, expect = "rigid-300s", "rigid-300s: unknown scenario; did you mean 'rigid-30s'?"
    elif case == "parameter":
        f = scenario_file(tmp_path, fmus)
        code, out, err = _cosim("run", f, "--set", "environment.wall_stifness=1", "--out", tmp_path)
        # the value came from the command line: the message names the option, not the file
        assert code == 2 and "command line: --set environment.wall_stifness=1:" in err
        assert str(f) not in err
        assert "did you mean 'wall_stiffness'" in err and "Traceback" not in err
        return
    else:
        f, expect = scenario_file(tmp_path, fmus), "--environment granite: expected one of rigid"
        code, out, err = _cosim("run", f, "--environment", "granite", "--out", tmp_path)
        assert code == 2 and expect in err and len(err.strip().splitlines()) == 1
        return
    code, out, err = _cosim("run", f, "--out", tmp_path / "r")
    assert code == 2, (out, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert expect in err
    if case not in ("unknown",):
        assert str(f) in err  # names the file
    assert not (tmp_path / "r").exists()  # nothing ran, nothing written


def test_fmu_failing_mid_run_shows_its_message_and_writes_what_it_has(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, name="torn", stop=0.4, env_params="fail_at = 0.101",
              record=["plant.tip_y", "environment.gap"])
    code, out, err = _cosim("run", f, "--out", tmp_path / "r")
    assert code == 1 and "Traceback" not in err
    assert "surface torn at t = 0.102 s" in err and "environment: fmi2DoStep returned Error" in err
    assert "torn: FAILED 0.1 of 0.4 s" in out
    names, _, t, data = read_csv(tmp_path / "r" / "torn.csv")
    assert len(t) == 51 and t[-1] == pytest.approx(0.1) and np.all(np.isfinite(data))
    doc = json.loads((tmp_path / "r" / "torn.json").read_text())
    assert doc["status"] == "failed" and "surface torn" in doc["error"]
    assert (tmp_path / "r" / "torn.png").is_file()


def test_check_reports_each_failed_bound(fmus, tmp_path, capsys):
    good = scenario_file(tmp_path, fmus, name="good", stop=0.4,
                 expect="max_force_error = 0.05\ncontact_after = 0.3\nstable = true")
    bad = scenario_file(tmp_path, fmus, name="bad", stop=0.4,
                expect="max_force_error = 1e-6\nmax_deflection = {min = 1.0}\nstable = true")
    out = tmp_path / "c"
    assert cli.main(["check", str(good), "--out", str(out), "-q"]) == 0
    assert cli.main(["check", str(good), str(bad), "--out", str(out), "-q"]) == 1
    text = capsys.readouterr().out
    assert "PASS good" in text and "FAIL bad" in text
    assert "max_force_error = " in text and "exceeds the bound 1e-06 N" in text
    assert "max_deflection = " in text and "is below the bound 1 rad" in text
    assert json.loads((out / "bad.json").read_text())["expect"]["passed"] is False


def test_check_reports_lost_contact_and_instability(fmus, tmp_path, capsys):
    # lifting the wall 1 mm off the tip after a while: no contact at all
    lost = scenario_file(tmp_path, fmus, name="lost", stop=0.4, env_params="surface_y = 0.15",
                 expect="contact_after = 0.1")
    torn = scenario_file(tmp_path, fmus, name="torn", stop=0.4, env_params="fail_at = 0.2",
                 expect="stable = true")
    assert cli.main(["check", str(lost), str(torn), "--out", str(tmp_path / "c"), "-q"]) == 1
    text = capsys.readouterr().out
    assert "contact_after = 0.1 s: contact lost at t = 0.1 s" in text
    assert "stable: the run stopped at t = 0.2 s of 0.4 s" in text


def test_list_and_bench(fmus, tmp_path, capsys):
    assert cli.main(["list"]) == 0
    text = capsys.readouterr().out
    for name in ("rigid-30s", "rigid-15s", "deformable-15s", "nonuniform-24s"):
        assert name in text
    assert "FlexibleManipulator" in text and "RigidEnvironment" in text
    f = scenario_file(tmp_path, fmus, stop=0.2)
    assert cli.main(["bench", str(f)]) == 0
    text = capsys.readouterr().out
    assert "real-time factor" in text and "us per FMU" in text
    for name in ("plant", "controller", "environment"):
        assert any(ln.strip().startswith(name) for ln in text.splitlines())


@pytest.mark.parametrize("argv, hint", [
    (["run", "rigid-30s", "--sett", "controller.kp_f=1"], "(did you mean --set?)"),
    (["check", "--junitt", "x.xml"], "(did you mean --junit?)"),
    (["sweep", "force-elasticity", "--wokers", "2"], "(did you mean --workers?)"),
])
def test_an_unknown_option_names_the_closest_one(argv, hint, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and hint in err and len(err.strip().splitlines()) == 1, err
