"""The same physics in any master (docs/fidelity.md): Gauss-Seidel, Jacobi and libcosim.

- an environment without the law point ports still runs under Gauss-Seidel, as before;
- the naive law (not re-based) under Jacobi is caught by the divergence check;
- Jacobi runs every shipped scenario within its [expect] bounds, contact kept;
- libcosim, a master we did not write, connected by the port contract alone with every
  parameter at its default, equals `cosim run rigid-30s --algorithm jacobi` at every
  communication point and stays within rigid-30s's bounds; so does the example of
  docs/other-tools.md.
"""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import cli
from cosim.engine.master import run_system
from cosim.results.files import read_csv
from cosim.formats.scenario import load, resolve, shipped
from cosim.engine.system import build_system
from fixtures.master.standins import build_standins, scenario_text
from fixtures.processes import HANG  # a hang guard, never a speed limit

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus.folder()


# ---------------------------------------------------------------------------- stand-ins
def test_an_environment_without_the_law_point_runs_as_before_under_gauss_seidel(tmp_path):
    fmus = build_standins()
    runs = {}
    for env in ("StandInWall", "StandInLegacyWall"):
        f = tmp_path / f"{env}.toml"
        f.write_text(scenario_text(fmus, environment=env, stop=0.3))
        system = build_system(load(f))
        runs[env] = (system, run_system(system))
    legacy, result = runs["StandInLegacyWall"]
    by_target = {c.target.key: c.source.key for c in legacy.connections}
    assert by_target["plant.law_x"] == "plant.tip_x" and by_target["plant.law_y"] == "plant.tip_y"
    assert any("reports no law point" in w and "Jacobi" in w for w in legacy.warnings), \
        legacy.warnings
    assert result.completed
    new = runs["StandInWall"][1]
    assert runs["StandInWall"][0].warnings == []
    for key in ("plant.tip_x", "plant.tip_y", "environment.force_normal"):
        assert np.array_equal(result.column(key), new.column(key)), key


def test_a_connected_law_point_is_not_replaced(tmp_path):
    fmus = build_standins()
    f = tmp_path / "own.toml"
    f.write_text(scenario_text(fmus, environment="StandInLegacyWall", stop=0.1,
                               connections='"plant.law_x" = "plant.tip_y"',
                               extra='[open]\ninputs = ["plant.law_y"]   # left so on purpose'))
    system = build_system(load(f))
    by_target = {c.target.key: c.source.key for c in system.connections}
    assert by_target["plant.law_x"] == "plant.tip_y"   # as written (wrong, but the user's)
    assert "plant.law_y" not in by_target               # only a full pair is supplied


# ---------------------------------------------------------------------------- real FMUs
def test_the_naive_law_under_jacobi_is_caught(fmu_dir, tmp_path):
    """The law point taken from the plant's own tip (what an environment without the ports
    gets) is one exchange stale under Jacobi: the run diverges and the master stops it."""
    sc = resolve("rigid-30s")
    text = sc.source.read_text().replace("[record]", '''[connections]
"plant.law_x" = "plant.tip_x"
"plant.law_y" = "plant.tip_y"

[record]''')
    f = tmp_path / "rigid-naive-jacobi.toml"
    f.write_text(text.replace('algorithm = "gauss-seidel"', 'algorithm = "jacobi"'))
    result = run_system(build_system(load(f), fmu_dir=fmu_dir))
    assert result.status == "failed"
    assert "divergence check" in result.error, result.error
    assert result.t_end < 0.2, result.t_end
    assert np.all(np.isfinite(result.data))


@pytest.fixture(scope="module")
def jacobi_checks(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("jacobi")
    status = cli.main(["check", "--fmus", str(fmu_dir), "--out", str(out), "--quiet",
                       "--algorithm", "jacobi"])
    return status, {n: json.loads((out / f"{n}.json").read_text()) for n in shipped()}, out


@pytest.mark.parametrize("name", shipped())
def test_jacobi_runs_every_shipped_scenario_stably_in_contact_within_its_bounds(jacobi_checks,
                                                                                name):
    d = jacobi_checks[1][name]
    assert d["status"] == "completed", d["error"]
    assert d["metrics"]["contact_lost_at"] is None
    # contact at every loaded point of the loaded phase (from [expect] contact_after)
    assert d["metrics"]["contact_fraction"] == 1.0, d["metrics"]
    assert d["expect"]["passed"], d["expect"]["failed"]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_force_loop_held_at_rest_does_not_ring_with_or_without_the_delay(fmu_dir, algorithm):
    """Under Jacobi the controller's torques act one sample later. With the observer at
    its earlier 150 rad/s that delay turned the force loop, held at 0.3 N at rest after the
    stroke, into a limit cycle of +-0.03 N at about 28 Hz from the quantisation noise of the
    rate estimates: 0.042 N off over 30 to 34 s, past the scenario's bound (twice the
    paper's 0.02 N). At the present 100 rad/s (control_law module doc) the hold errs by
    0.017 N without the delay and 0.028 N with it, bounded ringing of the quantisation and
    the joints' Coulomb friction."""
    sc = resolve("rigid-30s").with_simulation(algorithm=algorithm, stop=34.0)
    res = run_system(build_system(sc, fmu_dir=fmu_dir))
    assert res.completed, res.error
    t, e = res.time, res.column("environment.force_normal") - res.column("controller.force_des")
    rest = t >= 30.0
    assert np.all(res.column("controller.force_des")[rest] == pytest.approx(0.3))
    bound = next(b.max for b in sc.expect.bounds if b.metric == "max_force_error")
    assert np.max(np.abs(e[rest])) < bound, (np.max(np.abs(e[rest])), bound)


# ---------------------------------------------------------------------------- libcosim
def _subprocess(args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=HANG)


def test_libcosim_equals_cosim_jacobi_on_rigid_30s_bound_for_bound(fmu_dir, jacobi_checks,
                                                                         tmp_path):
    pytest.importorskip("libcosimpy")
    run = _subprocess(["-m", "cosim.interop.libcosim", "rigid-30s", "--fmus", str(fmu_dir),
                       "--out", str(tmp_path)], cwd=tmp_path)
    assert run.returncode in (0, 1), run.stdout + run.stderr
    doc = json.loads((tmp_path / "rigid-30s.json").read_text())
    assert doc["status"] == "completed"
    assert doc["metrics"]["contact_fraction"] == 1.0 and doc["metrics"]["contact_lost_at"] is None
    # [expect]: what cosim's Jacobi run of the same FMUs gives, bound for bound
    assert doc["expect"] == jacobi_checks[1]["rigid-30s"]["expect"]
    lc_names, _, t_lc, lc = read_csv(tmp_path / "rigid-30s.csv")
    co_names, _, t_co, co = read_csv(jacobi_checks[2] / "rigid-30s.csv")
    assert len(t_lc) == 15000 and np.allclose(t_lc, t_co[1:], atol=1e-12)  # libcosim: no t=0 row
    names = [n for n in lc_names if n in co_names]
    assert "environment.force_normal" in names and "plant.tip_x" in names
    for n in names:
        a, b = lc[:, lc_names.index(n)], co[1:, co_names.index(n)]
        assert np.max(np.abs(a - b)) <= 1e-9, n


def test_the_readme_libcosim_example_reproduces_rigid_30s(fmu_dir, jacobi_checks, tmp_path):
    pytest.importorskip("libcosimpy")
    readme = (ROOT / "docs" / "other-tools.md").read_text()
    m = re.search(r"<!-- libcosim-example[^>]*-->\s*```python\n(.*?)```", readme, re.S)
    assert m, "docs/other-tools.md: no libcosim example after '<!-- libcosim-example -->'"
    code = m.group(1)
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "fmus").symlink_to(fmu_dir)
    dump = "\nimport json, os\njson.dump(force, open('force.json', 'w'))\nos._exit(0)\n"
    (tmp_path / "example.py").write_text(code + dump)
    run = _subprocess(["example.py"], cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    force = np.array(json.loads((tmp_path / "force.json").read_text()))
    co_names, _, _, co = read_csv(jacobi_checks[2] / "rigid-30s.csv")
    ref = co[1:, co_names.index("environment.force_normal")]
    assert len(force) == len(ref) == 15000
    assert np.max(np.abs(force - ref)) <= 1e-9
    printed = re.search(r"t = 8 s: ([0-9.]+) N", run.stdout)
    assert printed and printed.group(1) == f"{ref[3999]:.4f}", run.stdout
    claimed = re.search(r"It prints ([0-9.]+) N", readme)
    assert claimed and claimed.group(1) == printed.group(1), "docs/other-tools.md: the force"


# ---------------------------------------------------------------------------- fidelity
@pytest.mark.parametrize("k", [1e2, 1e3, 1e4, 1e5, 1e6])
def test_jacobi_is_stable_on_rigid_30s_at_every_stiffness_nothing_tuned(fmu_dir, k):
    from cosim.results import metrics as M
    sc = resolve("rigid-30s").with_simulation(algorithm="jacobi").with_parameters(
        {"environment.k_contact": k})
    result = run_system(build_system(sc, fmu_dir=fmu_dir))
    m = M.compute(result)
    assert result.completed, result.error               # no divergence stop
    assert m["contact_lost_at"] is None and m["contact_fraction"] == 1.0, m
    # the penetration the peak force needs on this stiffness, not more (first touch aside)
    assert m["max_penetration"] < 2.0 * m["max_force_desired"] / k + 1e-7, m
    assert m["max_force_actual"] < 2.0 * m["max_force_desired"], m


@pytest.mark.parametrize("name, stop", [("rigid-15s", 3.0), ("deformable-15s", 9.5)])
def test_jacobi_agrees_with_the_reference_sampled_as_jacobi(fmu_dir, name, stop):
    """The fidelity bounds (1 % of the peak desired force, 0.05 mm) under Jacobi, against the
    reference whose controller and environment see the plant at t_k as Jacobi does; the
    deformable body through the return over the end of its slit."""
    import dataclasses

    from cosim.reference import fidelity as F
    sc = resolve(name).with_simulation(stop=stop, algorithm="jacobi")
    sc = dataclasses.replace(sc, metrics=dataclasses.replace(sc.metrics, window=(1.0, stop)))
    c = F.compare(sc, fmu_dir=fmu_dir)
    assert "jacobi sampling" in c.reference.algorithm
    assert c.passed, c.failures()
    assert c.window["max_force_difference"] < 0.5 * c.bounds["max_force_difference"], c.window
