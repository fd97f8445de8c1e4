"""`cosim export NAME --fmu`: the whole system of a scenario as one FMU (cosim/builders/
container.py), and `cosim run NAME.fmu` (cosim/formats/one_fmu.py).

The one FMU of rigid-30s and deformable-15s, native FMUs inside: FMPy's validation finds no
problem; its outputs are the scenario's record, its inputs the controller's references, its
parameters the scenario's; FMPy's `simulate_fmu` with no option but the stop time and
libcosim run it within the scenario's `[expect]`, and libcosim's records equal cosim's own
run of the scenario bit for bit (Gauss-Seidel: the container's sequential mode; Jacobi: its
parallel mode). Each tool runs in a fresh process (cosim.interop.ssp_tools).
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import cli
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu

SCENARIOS = ("rigid-30s", "deformable-15s")


@pytest.fixture(scope="module")
def native_dir(native_five):
    return native_five  # the session's shared cross build (tests/conftest.py)


@pytest.fixture(scope="module")
def exports(native_dir, tmp_path_factory):
    """NAME -> the one FMU of each scenario, and NAME-jacobi of rigid-30s under Jacobi."""
    out = tmp_path_factory.mktemp("one-fmu")
    paths = {}
    for name in SCENARIOS:
        assert cli.main(["export", name, "--fmu", "--fmus", str(native_dir), "--out",
                         str(out / name)]) == 0
        paths[name] = out / name / f"{name}.fmu"
    assert cli.main(["export", "rigid-30s", "--fmu", "--fmus", str(native_dir), "--algorithm",
                     "jacobi", "--stop", "6", "--out", str(out / "jacobi")]) == 0
    paths["rigid-30s-jacobi"] = out / "jacobi" / "rigid-30s.fmu"
    return paths


def _runs(tool, fmu, out, **kw):
    from cosim.interop.ssp_tools import run_in_subprocess
    return run_in_subprocess(tool, fmu, out, **kw)


# ---------------------------------------------------------------------------- the FMU
@pytest.mark.parametrize("name", SCENARIOS)
def test_the_one_fmu_validates_and_shows_record_references_and_parameters(exports, name,
                                                                            native_dir):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    from cosim.exporters.container import container_platforms, embedded, platforms
    from cosim.engine.system import build_system
    from cosim.formats import scenario as scenario_mod
    fmu = exports[name]
    assert fmu.name == f"{name}.fmu" and fmu.with_suffix(".ssp").is_file()
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    system = build_system(scenario_mod.resolve(name), fmu_dir=native_dir)
    by = {c: [v for v in md.modelVariables if v.causality == c]
          for c in ("input", "output", "parameter")}
    assert [v.name for v in by["output"]] == [p.key for p in system.record]
    assert [v.name for v in by["input"]] == ["controller.x_ref", "controller.force_ref"]
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["plant.tip_x"] == "m" and units["environment.force_normal"] == "N"
    assert units["controller.force_ref"] == "N"
    params = {v.name: v.start for v in by["parameter"]}
    switches = {"controller.use_external_x_ref": "false",
                "controller.use_external_force_ref": "false"}
    assert params == ({**switches, "controller.duration": "15.0"} if name == "deformable-15s"
                      else switches)
    assert list(params)[-2:] == list(switches)   # in the order of the inputs they switch
    de = md.defaultExperiment
    sim = system.scenario.simulation
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == \
        (sim.start, sim.stop, 0.002)
    assert md.coSimulation.modelIdentifier == name.replace("-", "_")
    # the platforms of the FMUs inside (every native platform) that the container runtime has
    assert platforms(fmu) == sorted(set(container_platforms())
                                    & {"linux64", "win64", "darwin64", "aarch64-linux"})
    inner = embedded(fmu)
    assert len(inner) == 3 and all(
        p == ["aarch64-linux", "darwin64", "linux64", "win64"] for _, p in inner)
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        assert "resources/cosim-scenario.toml" in names
        # native inside: C sources, no Python
        assert not any(n.endswith(".py") for n in names)
        assert sum(n.endswith("/sources/fmu2.c") for n in names) == 3


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmpy_simulate_fmu_with_only_the_stop_time_stays_within_expect(exports, name,
                                                                       tmp_path):
    import cosim
    from cosim.interop.ssp_tools import as_result
    from cosim.results import metrics
    sc = cosim.load(exports[name])
    cols = _runs("fmpy-fmu", exports[name], tmp_path / "fmpy.npz",
                 stop=sc.simulation.stop)
    assert bool(cols["_completed"]), cols["_error"]
    # FMPy's own output interval: the 2 ms step doubled until at most 1000 rows
    n = len(cols["time"])
    assert 500 < n <= 1001 and cols["time"][-1] == pytest.approx(sc.simulation.stop)
    res = as_result(sc, {(k if k.startswith("_") or k == "time" else f"system.{k}"): v
                         for k, v in cols.items()})
    m = metrics.compute(res)
    assert metrics.check_expectations(res, m) == []
    assert m["max_force_error"] > 0.005   # in contact, pressing: not a run that did nothing


@pytest.mark.parametrize("name", SCENARIOS)
def test_libcosim_runs_the_one_fmu_as_cosim_runs_the_scenario_bit_for_bit(exports, name,
                                                                          native_dir,
                                                                          tmp_path):
    from cosim.interop.ssp_tools import max_difference
    lc = _runs("libcosim-fmu", exports[name], tmp_path / "lc.npz")
    cs = _runs("cosim", name, tmp_path / "cosim.npz", fmu_dir=native_dir)
    assert bool(lc["_completed"]), lc["_error"]
    assert len(lc["time"]) == {"rigid-30s": 15000, "deformable-15s": 7500}[name]
    assert np.array_equal(lc["time"], cs["time"])
    common = [k for k in lc if not k.startswith("_") and k != "time" and k in cs]
    assert len(common) == 21
    assert max_difference(cs, lc)[0] == 0.0


def test_the_importers_step_does_not_change_the_2_ms_steps_inside(exports):
    """FMPy steps the FMU at its output interval; 1, 3 and 10 ms end at one state at 30 ms."""
    from fmpy import simulate_fmu
    ends = []
    for h in (0.001, 0.003, 0.010):
        r = simulate_fmu(str(exports["rigid-30s"]), stop_time=0.03, output_interval=h,
                         logger=lambda *a: None)
        assert r["time"][-1] == pytest.approx(0.03)
        ends.append([float(r[k][-1]) for k in ("plant.tip_x", "controller.tau1",
                                                "environment.gap")])
    assert ends[0] == ends[1] == ends[2]


def test_a_jacobi_export_steps_in_parallel_as_cosim_jacobi(exports, native_dir, tmp_path):
    from cosim.interop.ssp_tools import max_difference
    fmu = exports["rigid-30s-jacobi"]
    lc = _runs("libcosim-fmu", fmu, tmp_path / "lc.npz")
    jac = _runs("cosim", "rigid-30s", tmp_path / "j.npz", fmu_dir=native_dir, stop=6.0,
                algorithm="jacobi")
    gs = _runs("cosim", "rigid-30s", tmp_path / "gs.npz", fmu_dir=native_dir, stop=6.0)
    assert len(lc["time"]) == 3000
    assert max_difference(jac, lc)[0] == 0.0
    assert max_difference(gs, lc)[0] > 1e-3   # the scheduling shows (the force, in N)
    with zipfile.ZipFile(fmu) as z:
        txt = z.read("resources/container.txt").decode().splitlines()
    flags = txt[txt.index("# Container flags <MT> <Profiling> <Sequential>") + 1]
    assert flags.split() == ["0", "0", "0"]   # parallel (Jacobi), one thread


# ---------------------------------------------------------------------------- cosim run
def test_cosim_run_of_the_fmu_records_scores_and_checks_it(exports, native_dir, tmp_path,
                                                           capsys):
    import cosim
    out = tmp_path / "out"
    assert cli.main(["run", str(exports["rigid-30s"]), "--out", str(out), "-q",
                     "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("rigid-30s: completed 30 of 30 s")
    assert "order system" in text and "<= 0.04 N" in text
    doc = json.loads((out / "rigid-30s.json").read_text())
    assert doc["expect"] == {"passed": True, "failed": []}
    one = cosim.run(exports["rigid-30s"], plot=False)
    ref = cosim.run("rigid-30s", fmus=native_dir, plot=False)
    assert one.names == [f"system.{n}" for n in ref.names]
    assert np.array_equal(one.result.data, ref.result.data)
    assert one.metrics["max_force_error"] == ref.metrics["max_force_error"]
    # the reference model needs the scenario's instances, which are inside
    assert cli.main(["compare", str(exports["rigid-30s"]), "--out", str(out), "-q"]) == 2
    assert "which the one FMU holds inside" in capsys.readouterr().err
    # a shorter stop clips the window and drops contact_after, as for a scenario
    assert cli.main(["check", str(exports["rigid-30s"]), "--stop", "2", "--out",
                     str(out), "-q"]) in (0, 1)
    assert "rigid-30s" in capsys.readouterr().out


def test_an_fmu_without_a_carried_scenario_is_a_one_line_error_exit_2(native_dir, tmp_path,
                                                                      capsys):
    plain = native_dir / "RigidEnvironment.fmu"
    assert cli.main(["run", str(plain), "--out", str(tmp_path), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"cosim run: error: {plain}: resources/cosim-scenario.toml: missing")
    bad = tmp_path / "bad.fmu"
    bad.write_text("not a zip")
    assert cli.main(["run", str(bad), "--out", str(tmp_path), "-q"]) == 2
    assert "not an FMU (a zip file)" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--pythonfmu"], "--pythonfmu: it chooses the FMUs inside the one FMU: give --fmu too"),
    (["--fmu", "--pythonfmu", "--native"], "--pythonfmu and --native both choose"),
    (["--fmu", "--coupling", "iterative"], "coupling 'iterative' (steps repeated with "
                                           "rollback) has no FMU container equivalent"),
])
def test_bad_export_options_are_one_line_errors(args, message, native_dir, tmp_path, capsys):
    extra = [] if "--native" in args else ["--fmus", str(native_dir)]
    assert cli.main(["export", "rigid-30s", *args, *extra, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_the_native_fmus_are_embedded_by_default(native_dir, tmp_path, monkeypatch, capsys):
    from cosim.builders import native
    asked = []

    def prebuilt(names, out=None, **kw):
        asked.extend(names)
        return {n: native_dir / f"{n}.fmu" for n in names}
    monkeypatch.setattr(native, "build_native", prebuilt)
    assert cli.main(["export", "rigid-15s", "--fmu", "--out", str(tmp_path)]) == 0
    assert sorted(asked) == ["FlexibleManipulator", "HybridController", "RigidEnvironment"]
    assert "rigid-15s: wrote" in capsys.readouterr().out
    with zipfile.ZipFile(tmp_path / "rigid-15s.fmu") as z:
        assert sum(n.endswith("/sources/fmu2.c") for n in z.namelist()) == 3


def test_pythonfmu_builds_inside_need_python_in_the_host(built_fmus, tmp_path):
    """--pythonfmu: the PythonFMU builds go inside; FMPy (a Python host) runs the FMU."""
    from fmpy.validation import validate_fmu
    pydir = built_fmus.path("FlexibleManipulator").parent
    assert cli.main(["export", "rigid-30s", "--fmu", "--pythonfmu", "--fmus", str(pydir),
                     "--stop", "0.1", "--out", str(tmp_path)]) == 0
    fmu = tmp_path / "rigid-30s.fmu"
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as z:
        assert any(n.endswith("fpm_plant_slave.py") for n in z.namelist())
    cols = _runs("fmpy-fmu", fmu, tmp_path / "fmpy.npz")
    assert bool(cols["_completed"]), cols["_error"]
    assert cols["time"][-1] == pytest.approx(0.1) and np.isfinite(cols["plant.tip_x"]).all()


# ---------------------------------------------------------------------------- the docs
PAGE = Path(__file__).resolve().parents[2] / "docs" / "other-tools.md"


def _example(name):
    """(the code block before the marker `name`, the output block after it)."""
    import re
    text = PAGE.read_text()
    head, _, tail = text.partition(f"<!-- example: {name} -->")
    code = re.findall(r"```(?:sh|python)\n(.*?)```", head, re.S)[-1]
    out = re.match(r"\s*```\n(.*?)```", tail, re.S).group(1)
    return code, out


def test_the_pages_fmpy_example_prints_what_it_states(exports, tmp_path):
    """The Python part of the example, run on the one FMU of the export (the same native
    FMUs as `cosim export rigid-30s --fmu` builds), prints the lines the page states."""
    import re
    import shutil
    import subprocess
    import sys
    code, out = _example("one-fmu-fmpy")
    lines = code.strip().splitlines()
    assert lines[1] == ".venv/bin/cosim export rigid-30s --fmu --out results"
    py = re.search(r'python -c "\n(.*)"\s*$', code, re.S).group(1)
    (tmp_path / "results").mkdir()
    shutil.copyfile(exports["rigid-30s"], tmp_path / "results" / "rigid-30s.fmu")
    r = subprocess.run([sys.executable, "-c", py], cwd=tmp_path, capture_output=True,
                       text=True, timeout=HANG)
    stated = out.splitlines()
    assert stated[:2] == ["rigid-30s: wrote results/rigid-30s.ssp",
                          "rigid-30s: wrote results/rigid-30s.fmu"]
    assert r.stdout.splitlines() == stated[2:], r.stderr[-2000:]


def test_the_pages_cosim_run_example_prints_what_it_states(exports, tmp_path):
    import re
    import shutil
    import subprocess
    import sys
    code, out = _example("one-fmu-run")
    assert code.strip() == ".venv/bin/cosim run results/rigid-30s.fmu --out results -q --no-plot"
    (tmp_path / "results").mkdir()
    shutil.copyfile(exports["rigid-30s"], tmp_path / "results" / "rigid-30s.fmu")
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", "results/rigid-30s.fmu",
                        "--out", "results", "-q", "--no-plot"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stderr
    timing = re.compile(r"in [0-9.]+ s \([0-9.]+x real time\)")   # varies, as the page says
    assert [timing.sub("", ln) for ln in r.stdout.splitlines()] == \
        [timing.sub("", ln) for ln in out.splitlines()]
