"""The shipped scenarios, run through `cosim check` on the real FMUs (slow).

Skipped, with the reason, only while a slave script of the five real FMUs does not exist;
once they all exist these tests run (and an FMU that does not build fails them).
"""
import json

import pytest

from cosim import cli
from cosim.builders.pyfmu import SLAVES, available
from cosim.formats.scenario import shipped

_missing = [f"fmus/{SLAVES[n]}" for n in SLAVES if n not in available()]
pytestmark = [pytest.mark.slow, pytest.mark.fmu, pytest.mark.skipif(
    bool(_missing), reason="the real FMUs are not all written yet: missing " + ", ".join(_missing))]


@pytest.fixture(scope="module")
def checked(built_fmus, tmp_path_factory):
    paths = {n: built_fmus.path(n) for n in SLAVES}  # fails with the build error
    fmu_dir = next(iter(paths.values())).parent
    out = tmp_path_factory.mktemp("check")
    status = cli.main(["check", "--fmus", str(fmu_dir), "--out", str(out), "--quiet"])
    docs = {n: json.loads((out / f"{n}.json").read_text()) for n in shipped()
            if (out / f"{n}.json").is_file()}
    return status, docs


def test_every_shipped_scenario_runs_to_the_end_within_its_bounds(checked):
    status, docs = checked
    assert set(docs) == set(shipped())
    report = {n: (d["status"], d["error"], d["expect"]["failed"]) for n, d in docs.items()}
    assert all(d["status"] == "completed" for d in docs.values()), report
    assert all(d["expect"]["passed"] for d in docs.values()), report
    assert status == 0


def test_rigid_30s_tracks_within_twice_the_papers_errors(checked):
    m = checked[1]["rigid-30s"]["metrics"]
    assert m["max_force_error"] <= 0.04, m
    assert m["max_position_error"] <= 0.6e-3, m


def test_the_fast_trajectory_errs_more_than_the_slow_one(built_fmus, tmp_path):
    """Figs. 9-10: the two times faster run errs more. With the shipped encoders (4096
    counts per turn, about 0.3 mm at the tip) the errors on the rigid surface are set by the
    quantisation, and which run errs more is decided by it: a one-ulp change of the initial
    pose (numpy's arccos against libm's acos) swapped the max position errors, 0.20 and
    0.22 mm then, 0.198 and 0.194 mm now. So the trend is judged with the quantiser off,
    where the speed shows: rms position error 0.036 against 0.022 mm, rms force error
    1.46 against 1.04 mN."""
    fmu_dir = built_fmus.path("FlexibleManipulator").parent
    out = tmp_path / "exact"
    cli.main(["check", "rigid-30s", "rigid-15s", "--set", "plant.encoder_ppr=0", "--fmus",
              str(fmu_dir), "--out", str(out), "--quiet"])
    m30, m15 = (json.loads((out / f"{n}.json").read_text())["metrics"]
                for n in ("rigid-30s", "rigid-15s"))
    assert m15["rms_position_error"] > 1.3 * m30["rms_position_error"], (m15, m30)
    assert m15["rms_force_error"] > 1.2 * m30["rms_force_error"], (m15, m30)
    assert m15["max_position_error"] > m30["max_position_error"], (m15, m30)
