"""`cosim sweep --native`: a study on the native builds of the project FMUs."""
from __future__ import annotations

import csv

import pytest

from cosim import api, cli
from cosim.builders.native import NATIVE_MODELS
from cosim.studies import study as S
from cosim.studies.driver import prepare

pytestmark = pytest.mark.fmu
STUDY = '''name = "native-sweep"
scenario = "rigid-30s"
stop = 0.3
metrics = ["max_force_error", "t_end"]
[parameters]
"controller.force_max" = [0.2, 0.3]
'''


def test_a_native_study_ships_the_native_fmus(tmp_path):
    f = tmp_path / "native-sweep.toml"
    f.write_text(STUDY)
    prep = prepare(S.load(f), native=True)
    names = {name for name, _ in prep.blobs.values()}
    assert names == {f"{n}.fmu" for n in ("FlexibleManipulator", "HybridController",
                                            "RigidEnvironment")} and names <= {
        f"{n}.fmu" for n in NATIVE_MODELS}
    for task in prep.tasks:
        assert all("fmus-native" in i.fmu for i in task.scenario.instances)


def test_cosim_sweep_native_runs_the_points_as_cosim_run_native(tmp_path, capsys):
    f = tmp_path / "native-sweep.toml"
    f.write_text(STUDY)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(f), "--native", "--workers", "1", "--out", str(out),
                     "--quiet", "--no-plot"]) == 0
    with open(out / "native-sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["completed", "completed"]
    for r, force in zip(rows, (0.2, 0.3)):
        run = api.run("rigid-30s", stop=0.3, native=True, plot=False,
                      set={"controller.force_max": force})
        assert float(r["max_force_error"]) == pytest.approx(run.metrics["max_force_error"],
                                                            rel=1e-9)


def test_native_and_fmus_together_is_a_usage_error(tmp_path, capsys):
    f = tmp_path / "native-sweep.toml"
    f.write_text(STUDY)
    assert cli.main(["sweep", str(f), "--native", "--fmus", str(tmp_path), "--out",
                     str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--native and --fmus DIR both choose the FMUs" in err and "Traceback" not in err
