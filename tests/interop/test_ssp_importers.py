"""The default archive of every shipped scenario in the SSP masters we did not write, loaded
unchanged: libcosim (libcosimpy) and Ecos (ecospy). Each runs in a fresh interpreter
(cosim.interop.ssp_tools: both run the FMUs in-process, and every instance is freed before
the process leaves) and is held to cosim's own Jacobi run of the same scenario (both step
Jacobi). Ecos applies a parameter set only when its name is passed: it is given the one name
every component's set has (docs/ssp.md), and a run without it shows that the name matters."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from cosim import cli
from cosim.formats import scenario as scenario_mod
from cosim.formats.ssp import read
from cosim.interop.ssp_tools import as_result, max_difference, run_in_subprocess
from fixtures.processes import HANG  # a hang guard, never a speed limit

SHIPPED = sorted(scenario_mod.shipped())
SHORT = 2.0   # [s] of simulated time for every scenario; one full-length run per tool below
FULL = "deformable-15s"   # its controller.duration (15 s, the default 30 s) moves the tip


def _ecos_reason():
    """Why Ecos cannot run here (None if it can): its binary needs oneTBB (libtbb12)."""
    try:
        p = subprocess.run([sys.executable, "-c", "import ecospy"], capture_output=True,
                           text=True, timeout=HANG)
    except subprocess.TimeoutExpired:
        return "importing ecospy hung"
    if p.returncode:
        tail = (p.stderr.strip().splitlines() or ["exit status %d" % p.returncode])[-1]
        return f"ecospy does not load ({tail}); .ci/run installs libtbb12"
    return None


@pytest.fixture(scope="module")
def ecos():
    reason = _ecos_reason()
    if reason:
        pytest.skip(reason)


pytestmark = pytest.mark.usefixtures("unpack_cache")


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus.folder()


@pytest.fixture(scope="module")
def archives(fmu_dir, tmp_path_factory):
    """name -> the archive `cosim export NAME` writes, with no option but the FMUs."""
    out = tmp_path_factory.mktemp("ssp")
    for name in SHIPPED:
        assert cli.main(["export", name, "--fmus", str(fmu_dir), "--out", str(out)]) == 0
    return {name: out / f"{scenario_mod.resolve(name).name}.ssp" for name in SHIPPED}


@pytest.fixture(scope="module")
def cosim_runs(fmu_dir, tmp_path_factory):
    """name -> cosim's Jacobi run of the scenario from its TOML, to SHORT (and FULL whole)."""
    out = tmp_path_factory.mktemp("cosim")
    runs = {name: run_in_subprocess("cosim", name, out / f"{name}.npz", stop=SHORT,
                                    algorithm="jacobi", fmu_dir=fmu_dir) for name in SHIPPED}
    runs["full"] = run_in_subprocess("cosim", FULL, out / "full.npz", algorithm="jacobi",
                                     fmu_dir=fmu_dir)
    return runs


def _part(cols, prefixes):
    return {k: v for k, v in cols.items()
            if k == "time" or k.startswith("_") or k.startswith(prefixes)}


def _held_to_cosim(tool, cols, ref):
    assert bool(cols["_completed"]), cols["_error"]
    assert len(cols["time"]) == len(ref["time"])
    assert np.allclose(cols["time"], ref["time"], rtol=0, atol=1e-9)
    shared = [k for k in ref if not k.startswith("_") and k != "time" and k in cols]
    assert len(shared) >= 30
    if tool == "libcosim":   # the same algorithm to the bit, every output
        diff, key, t = max_difference(ref, cols)
        assert diff == 0.0, (key, t)
    else:
        # the plant and the controller to the bit, as in cosim's Jacobi run; Ecos reads every
        # output after setting the next step's inputs, so what the environment computes
        # from its inputs when read shows the tip one communication point later: held to
        # the force it reports
        diff, key, t = max_difference(_part(ref, ("plant.", "controller.")), cols)
        assert diff == 0.0, (key, t)
        force = max_difference({k: cols[k] for k in ("time", "environment.force_normal")},
                               ref)[0]
        assert force < 0.02   # [N]; the scenarios' bound on the force error is 0.08 N


@pytest.mark.fmu
@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
@pytest.mark.parametrize("name", SHIPPED)
def test_the_default_archive_runs_unchanged_as_cosim_runs_it(name, tool, archives,
                                                               cosim_runs, tmp_path, request):
    if tool == "ecos":
        request.getfixturevalue("ecos")
    cols = run_in_subprocess(tool, archives[name], tmp_path / f"{tool}.npz", stop=SHORT)
    _held_to_cosim(tool, cols, cosim_runs[name])


@pytest.mark.fmu
@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_a_full_run_of_the_archive_applies_the_scenarios_parameters(tool, archives,
                                                                      cosim_runs, tmp_path,
                                                                      request):
    """deformable-15s to its stop: the tip ends where cosim's does, which it does only with
    the scenario's controller.duration; libcosim with no argument at all, Ecos with the one
    name of the parameter set, and without it 40 mm off (the reason docs/ssp.md names it)."""
    from cosim.results import metrics
    if tool == "ecos":
        request.getfixturevalue("ecos")
    ref, ssp = cosim_runs["full"], archives[FULL]
    cols = run_in_subprocess(tool, ssp, tmp_path / f"{tool}.npz")   # the SSD's stop
    assert len(cols["time"]) == 7500
    _held_to_cosim(tool, cols, ref)
    for key in ("plant.tip_x", "plant.tip_y"):
        assert cols[key][-1] == ref[key][-1]
    res = as_result(read(ssp), cols)
    assert metrics.check_expectations(res, metrics.compute(res)) == []
    if tool == "ecos":
        plain = run_in_subprocess("ecos", ssp, tmp_path / "plain.npz", parameter_set=False)
        assert bool(plain["_completed"]), plain["_error"]
        off = np.hypot(plain["plant.tip_x"][-1] - ref["plant.tip_x"][-1],
                       plain["plant.tip_y"][-1] - ref["plant.tip_y"][-1])
        assert off > 0.01   # [m]: the controller's default duration, 30 s


@pytest.mark.fmu
def test_an_fmpy_run_that_fails_says_from_which_time_and_component(archives, tmp_path):
    """FMPy's simulate_ssp keeps no rows of a failed run; the driver names the step: here
    a 3 ms step, which the controller refuses (its sample time is 2 ms)."""
    import zipfile
    from cosim.formats.ssp import SSD_NAME
    src, bad = archives["rigid-15s"], tmp_path / "step-3ms.ssp"
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(bad, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info.filename)
            if info.filename == SSD_NAME:
                data = data.replace(b'baseStepSize="0.002"', b'baseStepSize="0.003"')
            zo.writestr(info, data)
    cols = run_in_subprocess("fmpy", bad, tmp_path / "fmpy.npz", stop=0.03)
    assert not bool(cols["_completed"]) and len(cols["time"]) == 0
    assert str(cols["_error"]).startswith("the step from t = 0 s: controller: fmi2DoStep")
