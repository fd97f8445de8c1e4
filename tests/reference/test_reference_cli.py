"""`cosim compare` (cosim/cli/compare.py): the files it writes, its table and exit status.

A 1.2 s run of rigid-30s (the reference's cost is seconds per simulated second): the point
is the command, the physics is in tests/reference/test_coupling_fidelity.py.
"""
import json

import pytest

from cosim import cli

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    for name in ("FlexibleManipulator", "HybridController", "RigidEnvironment"):
        path = built_fmus.path(name)
    return path.parent


def test_compare_writes_the_differences_and_a_figure(fmu_dir, tmp_path, capsys):
    status = cli.main(["compare", "rigid-30s", "--stop", "1.2", "--fmus", str(fmu_dir),
                       "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert status == cli.EXIT_OK, out
    doc = json.loads((tmp_path / "rigid-30s.compare.json").read_text())
    assert (tmp_path / "rigid-30s.compare.png").stat().st_size > 10_000
    for key in ("max_force_difference", "max_position_difference", "max_deflection_difference"):
        assert 0.0 <= doc[key] < 1e-3, key
        assert doc["whole_run"][key] >= doc[key]
    assert doc["signals"] == {"max_force_difference": "environment.force_normal",
                              "max_position_difference": "plant.tip_x",
                              "max_deflection_difference": "plant.beam_deflection"}
    assert doc["sensors"] == "exact"
    assert doc["parameters"]["plant"]["encoder_ppr"] == 0
    assert doc["window"] == [1.0, 1.2]
    assert doc["passed"] and doc["failures"] == []
    assert doc["bounds"]["max_position_difference"] == 5e-5
    assert doc["bounds"]["max_force_difference"] == pytest.approx(0.01 * doc["peak_desired_force"])
    assert doc["cosimulation"]["order"] == ["plant", "controller", "environment"]
    assert doc["reference"]["method"] == "LSODA" and doc["reference"]["rhs_evaluations"] > 0
    assert "max force difference" in out and "bound" in out


def test_compare_fails_when_a_bound_does_not_hold(fmu_dir, tmp_path, capsys):
    # stopped at 0.2 s, before the scenario's error window starts, so the whole run is
    # compared, the first touch included (a 4.7 mN jump at a slightly different instant):
    # the bound is not met, and the command says so (exit 1); sensors as shipped
    status = cli.main(["compare", "rigid-30s", "--stop", "0.2", "--quantised",
                       "--fmus", str(fmu_dir), "--out", str(tmp_path), "--quiet", "--no-plot"])
    out = capsys.readouterr().out
    doc = json.loads((tmp_path / "rigid-30s.compare.json").read_text())
    assert doc["sensors"] == "as shipped"
    assert status == cli.EXIT_FAILED
    assert not doc["passed"] and any("is not below" in f for f in doc["failures"])
    assert "is not below" in out
    assert not (tmp_path / "rigid-30s.compare.png").exists()


def test_compare_refuses_what_it_cannot_run(fmu_dir, tmp_path, capsys):
    assert cli.main(["compare", "no-such-scenario", "--out", str(tmp_path)]) == cli.EXIT_USAGE
    assert cli.main(["compare", "rigid-30s", "--method", "Euler", "--fmus", str(fmu_dir),
                     "--out", str(tmp_path)]) == cli.EXIT_USAGE
    assert "Euler" in capsys.readouterr().err
