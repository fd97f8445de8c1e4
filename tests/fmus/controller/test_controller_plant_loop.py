"""The controller's default gains on the real plant: the three slaves in-process (no FMU
built), connected by the port contract alone and stepped at 2 ms (Gauss-Seidel: controller,
plant, environment, as the master orders them), every parameter at its default — the rigid
30 s experiment. Errors are measured on the TRUE plant (tip_x against x_des, the
environment's force_normal against force_des) after the initial transient (the first 5 % of
the run), within twice the paper's (0.04 N, 0.6 mm)."""
import numpy as np
import pytest

from fmus.common.ports import port_names

plant_slave = pytest.importorskip("fmus.plant.fpm_plant_slave")
from fmus.controller.fpm_controller_slave import HybridController  # noqa: E402
from fmus.environment.fpm_rigid_env_slave import RigidEnvironment  # noqa: E402


def _getters(slave):
    return {v.name: v.getter for v in slave.vars.values()}


def _copy(get_src, dst, names):
    for n in names:
        setattr(dst, n, get_src[n]())


def closed_loop(duration=30.0, h=0.002, **controller_params):
    plant = plant_slave.FlexibleManipulator(instance_name="plant")
    ctrl = HybridController(instance_name="controller")
    env = RigidEnvironment(instance_name="environment")
    ctrl.duration = duration
    for k, v in controller_params.items():
        setattr(ctrl, k, v)
    c_in = port_names("controller", "input", extras=False)
    p_out = set(port_names("plant", "output"))
    to_ctrl = [n for n in c_in if n in p_out]
    to_plant = port_names("controller", "output", extras=False)
    to_plant = [n for n in port_names("plant", "input") if n in set(to_plant)]
    env_to_plant = [n for n in port_names("plant", "input") if n in set(port_names("environment", "output"))]
    plant_to_env = port_names("environment", "input")
    for s in (plant, ctrl, env):
        s.exit_initialization_mode()
        assert s._error is None, s._error
    gp, gc, ge = _getters(plant), _getters(ctrl), _getters(env)
    rows = []
    for k in range(int(round(duration / h))):
        t = k * h
        _copy(gp, env, plant_to_env)
        _copy(gp, ctrl, to_ctrl)
        assert ctrl.do_step(t, h), [m.msg for m in ctrl.log_queue]
        _copy(gc, plant, to_plant)
        _copy(ge, plant, env_to_plant)
        rows.append((t, ctrl.x_des, gp["tip_x"](), ctrl.force_des, ge["force_normal"](),
                     ctrl.deflection_est, gp["beam_deflection"]()))
        assert plant.do_step(t, h), [m.msg for m in plant.log_queue]
        assert env.do_step(t, h), [m.msg for m in env.log_queue]
    return np.array(rows)


@pytest.fixture(scope="module")
def rigid30():
    return closed_loop(30.0)


def test_rigid_30s_tracks_within_twice_the_papers_errors(rigid30):
    r = rigid30
    w = r[:, 0] >= 0.05 * 30.0
    e_x = np.abs(r[w, 1] - r[w, 2])
    e_f = np.abs(r[w, 3] - r[w, 4])
    print(f"rigid 30 s, slaves in-process: position error max {e_x.max() * 1e3:.3f} mm, rms "
          f"{np.sqrt(np.mean(e_x**2)) * 1e3:.3f} mm; force error max {e_f.max():.4f} N, rms "
          f"{np.sqrt(np.mean(e_f**2)):.4f} N")
    assert e_x.max() < 0.6e-3
    assert e_f.max() < 0.04
    assert np.all(r[w, 4] > 0.0)          # the tip never leaves the surface


def test_rigid_30s_deflection_follows_the_force(rigid30):
    # Fig. 11: (next to) no deflection at zero desired force, growing with the force; the
    # estimate delta1 = 2 v against the plant's tip rotation (1.5 v for a cantilever)
    r = rigid30
    t, d_est, d_true = r[:, 0], r[:, 5], r[:, 6]
    early = t < 0.14 * 30.0
    late = t > 0.8 * 30.0
    assert np.abs(d_est[early]).max() < 0.05 * d_est[late].mean()
    assert d_est[late].mean() > 0.25                              # 0.3 N: about 0.28 rad
    assert d_true[late].mean() / d_est[late].mean() == pytest.approx(0.75, abs=0.05)
