"""The master algorithm on stand-in FMUs: initialisation, exchange order, failures, couplings."""
import math

import numpy as np
import pytest

from cosim.formats import scenario as S
from cosim.engine.fmu_host import FmuError
from cosim.engine.master import Master, Observer, run_system
from cosim.results.metrics import check_expectations, compute
from cosim.engine.system import build_system
from fixtures.master.standins import build_standins, scenario_file, scenario_text

pytestmark = pytest.mark.fmu
SURFACE_Y = 0.18  # the stand-in wall's default surface height (and the plant's start y)
REC = ["plant.tip_x", "plant.tip_y", "controller.x_est", "controller.x_des",
       "controller.force_des", "environment.gap", "environment.force_normal",
       "environment.penetration", "plant.beam_deflection"]


@pytest.fixture(scope="module")
def fmus():
    return build_standins()


def _run(fmus, tmp_path, name="s", **kw):
    f = scenario_file(tmp_path, fmus, name, record=kw.pop("record", REC), **kw)
    return run_system(build_system(S.load(f)))


def test_gauss_seidel_exchanges_at_the_communication_point(fmus, tmp_path):
    r = _run(fmus, tmp_path, stop=0.2)
    assert r.completed and r.t_end == pytest.approx(0.2)
    assert r.data.shape == (101, len(REC)) and r.time[0] == 0.0 and r.time[-1] == pytest.approx(0.2)
    tip_y, gap = r.column("plant.tip_y"), r.column("environment.gap")
    # initialisation: the wall's first contact law is at the plant's initial tip (on the
    # surface), not at the tip inputs' start values (0, 0), which would be 0.18 m away
    assert gap[0] == pytest.approx(0.0, abs=1e-15)
    # the environment (direct feedthrough, stepped after the plant) reports the law at the
    # tip position of the same communication point, every step
    np.testing.assert_allclose(gap, tip_y - SURFACE_Y, rtol=0, atol=1e-15)
    # the controller, stepped after the plant, sampled the plant's newest tip
    np.testing.assert_allclose(r.column("controller.x_est")[1:], r.column("plant.tip_x")[1:],
                               rtol=0, atol=1e-15)
    assert np.all(np.isfinite(r.data))


def test_jacobi_exchanges_the_previous_values(fmus, tmp_path):
    r = _run(fmus, tmp_path, stop=0.2, algorithm="jacobi")
    assert r.completed and r.algorithm == "jacobi"
    tip_y, gap = r.column("plant.tip_y"), r.column("environment.gap")
    # with Jacobi every FMU steps on its sources' values at the start of the step: the
    # wall's gap lags the tip by exactly one communication step
    np.testing.assert_allclose(gap[1:], tip_y[:-1] - SURFACE_Y, rtol=0, atol=1e-15)
    assert np.max(np.abs(gap[1:] - (tip_y[1:] - SURFACE_Y))) > 1e-7
    np.testing.assert_allclose(r.column("controller.x_est")[2:], r.column("plant.tip_x")[1:-1],
                               rtol=0, atol=1e-15)


def test_a_run_is_scored_over_its_window(fmus, tmp_path):
    r = _run(fmus, tmp_path, stop=0.4, metrics="window = [0.1, 0.4]")
    m = compute(r)
    t = r.time
    w = (t >= 0.1 - 1e-12) & (t <= 0.4 + 1e-12)
    fe = np.abs(r.column("controller.force_des") - r.column("environment.force_normal"))[w]
    pe = np.abs(r.column("controller.x_des") - r.column("plant.tip_x"))[w]
    assert m["window"] == [0.1, 0.4]
    assert m["max_force_error"] == pytest.approx(fe.max())
    assert m["rms_force_error"] == pytest.approx(math.sqrt(np.mean(fe ** 2)))
    assert m["max_position_error"] == pytest.approx(pe.max())
    assert m["max_penetration"] == pytest.approx(np.max(r.column("environment.penetration")))
    assert m["max_deflection"] == pytest.approx(np.max(np.abs(r.column("plant.beam_deflection"))))
    assert m["real_time_factor"] == pytest.approx(0.4 / r.wall_time_s)
    # the stand-ins do press: the force is tracked (a lost contact would show here)
    assert 0.25 < m["max_force_actual"] < 0.35 and m["max_force_error"] < 0.05


def test_fmu_error_mid_run_stops_with_its_message_and_keeps_the_record(fmus, tmp_path):
    r = _run(fmus, tmp_path, stop=0.4, env_params="fail_at = 0.101")
    assert r.status == "failed"
    assert "environment: fmi2DoStep returned Error at t = 0.1 s" in r.error
    assert "surface torn at t = 0.102 s (fail_at = 0.101 s)" in r.error
    # steps 1..50 completed (t = 0.1 reached), the failing step is not recorded
    assert r.t_end == pytest.approx(0.1) and len(r.time) == 51
    assert np.all(np.isfinite(r.data))
    problems = check_expectations(r, compute(r))
    assert any("stopped at t = 0.1 s" in p for p in problems)


def test_non_finite_output_is_caught_by_the_master(fmus, tmp_path):
    r = _run(fmus, tmp_path, stop=0.4, environment="StandInNaNWall", env_params="nan_at = 0.05",
             record=["plant.tip_y", "environment.gap"])
    assert r.status == "failed"
    assert "environment: output check at t = 0.052 s: non-finite output environment.gap = nan" \
        in r.error
    assert np.all(np.isfinite(r.data)) and r.t_end == pytest.approx(0.05)


def test_bad_parameter_fails_at_initialisation_with_the_fmus_message(fmus, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(scenario_text(fmus, env_params="wall_stiffness = -1.0"))
    with pytest.raises(FmuError, match=r"environment: fmi2ExitInitializationMode returned "
                                       r"Error: "
                                       r".*wall_stiffness = -1.0 must be > 0 N/m"):
        run_system(build_system(S.load(f)))


def test_observers_see_every_step(fmus, tmp_path):
    f = tmp_path / "o.toml"
    f.write_text(scenario_text(fmus, stop=0.1, record=["plant.tip_x"]))

    class Count(Observer):
        def __init__(self):
            self.started_at, self.steps, self.done = None, [], None

        def started(self, master):
            self.started_at = master.t

        def stepped(self, master, k):
            self.steps.append((k, master.t))

        def finished(self, master, error):
            self.done = error

    ob = Count()
    r = run_system(build_system(S.load(f)), observers=[ob])
    assert r.completed and ob.started_at == 0.0 and ob.done is None
    assert [k for k, _ in ob.steps] == list(range(1, 51))
    assert ob.steps[-1][1] == pytest.approx(0.1)


def test_iterative_coupling_rolls_back_and_converges(fmus, tmp_path):
    base = _run(fmus, tmp_path, name="gs", stop=0.2)
    f = tmp_path / "it.toml"
    f.write_text(scenario_text(fmus, name="it", stop=0.2, record=REC).replace(
        'algorithm = "gauss-seidel"',
        'algorithm = "gauss-seidel"\ncoupling = "iterative"\nmax_iterations = 8\ntolerance = 1e-10'))
    r = run_system(build_system(S.load(f)))
    assert r.completed and r.coupling == "iterative"
    its = np.array(r.iterations)
    assert len(its) == 100 and its.min() >= 2 and its.max() <= 8
    # the converged (end-of-step) coupling stays close to the explicit one here
    m_it, m_gs = compute(r), compute(base)
    assert m_it["max_force_error"] == pytest.approx(m_gs["max_force_error"], abs=0.01)
    np.testing.assert_allclose(r.column("plant.tip_x"), base.column("plant.tip_x"), atol=2e-4)


def test_master_can_be_stepped_by_hand(fmus, tmp_path):
    f = tmp_path / "h.toml"
    f.write_text(scenario_text(fmus, stop=0.1, record=["plant.tip_x", "environment.gap"]))
    m = Master(build_system(S.load(f)))
    m.initialize()
    try:
        for _ in range(10):
            m.step()
        assert m.k == 10 and m.t == pytest.approx(0.02)
        assert m.recorder.rows == 11
        assert m.y[m.index["environment.gap"]] == pytest.approx(
            m.y[m.index["plant.tip_y"]] - SURFACE_Y, abs=1e-15)
    finally:
        m.close()


def test_constant_inputs_replace_their_connection(fmus, tmp_path):
    # the naive scheme (docs/fidelity.md) needs this kind of rewiring: with the plant's contact
    # stiffness and damping held at 0 the wall's law never acts and the tip sinks in
    text = scenario_text(fmus, stop=0.2, record=REC).replace(
        "[fmus.controller]", "[fmus.plant.inputs]\nstiffness = 0.0\ndamping = 0.0\n[fmus.controller]")
    f = tmp_path / "c.toml"
    f.write_text(text)
    system = build_system(S.load(f))
    targets = {c.target.key for c in system.connections}
    assert "plant.stiffness" not in targets and "plant.damping" not in targets
    assert "plant.gap" in targets and system.unconnected == []
    r = run_system(system)
    assert r.completed and compute(r)["max_penetration"] > 1e-3
    bad = tmp_path / "b.toml"
    bad.write_text(text.replace("[connections]\n", '[connections]\n"plant.stiffness" = "environment.stiffness"\n'))
    with pytest.raises(S.ScenarioError, match="plant.stiffness is a constant input"):
        build_system(S.load(bad))


def test_progress_bar_counts_simulated_seconds(fmus, tmp_path):
    import io

    from cosim.engine.master import Progress
    f = tmp_path / "p.toml"
    f.write_text(scenario_text(fmus, stop=0.2, record=["plant.tip_x"]))
    m = Master(build_system(S.load(f)))
    out = io.StringIO()
    m.observers.append(Progress(m, delay=0.0, stride=10, file=out, mininterval=0.0, leave=True,
                               disable=False))
    assert m.run().completed
    text = out.getvalue()
    assert "0.2/0.2 s" in text and "100%" in text


def test_each_fmus_log_reaches_that_fmu(fmus, tmp_path):
    # FMPy's C logger proxy keeps one Python logger per process; the controller (not the
    # last instance created) must still get its own message, at initialisation
    f = tmp_path / "c.toml"
    f.write_text(scenario_text(fmus).replace("duration = 0.4", "duration = -1.0"))
    with pytest.raises(FmuError, match=r"^controller: fmi2ExitInitializationMode returned "
                                       r"Error: .*"
                                       r"duration = -1.0 must be > 0 s"):
        run_system(build_system(S.load(f)))


def test_later_instances_of_an_fmu_see_its_files(fmus, tmp_path):
    # pythonfmu imports an FMU's modules once per process, from the first instance's folder:
    # that folder must outlive the instance, for modules that read their data files later
    from pathlib import Path
    f = tmp_path / "u.toml"
    f.write_text(scenario_text(fmus, stop=0.02, record=["plant.tip_x"]))
    m1 = Master(build_system(S.load(f)))
    m1.run()
    first = m1.units[0].fmu._unzip_dir
    m2 = Master(build_system(S.load(f)))
    r2 = m2.run()
    assert r2.completed and Path(first).is_dir() and m2.units[0].fmu._unzip_dir == first
