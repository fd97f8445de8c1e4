"""Kinematics identities: inverse/forward round trips, Jacobians against finite differences,
and the corrected tip kinematics of docs/paper.md (Eqs. 2-4)."""
import math

import numpy as np
import pytest

from fmus.common import kinematics as kin
from fmus.common.geometry import BeamData, Geometry, Task

GEOM = Geometry()
TASK = Task()
SEG3 = np.array([0.29 / 6, 0.29 / 3, 0.29 / 3, 0.29 / 6])  # Hencky-like, n_s = 3


def work_theta(delta=None, seg=SEG3):
    x, y = TASK.T0
    return kin.inverse_kinematics(GEOM, x, y, TASK.zeta0, seg, delta)


def test_beam_data_matches_the_brief():
    b = BeamData()
    assert b.I == pytest.approx(3.11e-13, rel=2e-3)
    assert b.EI == pytest.approx(0.0622, rel=2e-3)
    assert b.tip_stiffness == pytest.approx(7.65, rel=2e-3)
    assert b.bending_frequency(1) == pytest.approx(39.7, rel=2e-3)
    assert b.bending_frequency(1) / (2 * math.pi) == pytest.approx(6.32, rel=2e-3)
    assert b.bending_frequency(2) == pytest.approx(249, rel=3e-3)


def test_inverse_then_forward_kinematics_round_trip():
    delta = np.array([0.05, -0.02, 0.03])
    theta = work_theta(delta)
    assert abs(kin.closure_error(GEOM, theta)) < 1e-12
    T = kin.tip_position(GEOM, theta, delta, SEG3)
    assert np.allclose(T, TASK.T0, atol=1e-12)
    assert kin.zeta(GEOM, theta) == pytest.approx(TASK.zeta0, abs=1e-12)


def test_undeflected_tip_is_L10_from_P_along_zeta():
    # Eqs. 2-3 as printed would give L_sl (n_s + 1) / 2; the corrected chain gives L10.
    theta = work_theta()
    xP, yP, phi9 = kin.coupler_pose(GEOM, theta)
    T = kin.tip_position(GEOM, theta, np.zeros(3), SEG3)
    assert math.hypot(T[0] - xP, T[1] - yP) == pytest.approx(GEOM.L10, rel=1e-12)
    assert math.atan2(T[1] - yP, T[0] - xP) == pytest.approx(phi9 + GEOM.psi, abs=1e-12)


def test_cumulative_spring_angles_rotate_every_outer_sublink():
    theta = work_theta()
    pts = kin.beam_points(GEOM, theta, np.array([0.0, 0.1, 0.0]), SEG3)
    last = pts[-1] - pts[-2]
    assert math.atan2(last[1], last[0]) == pytest.approx(TASK.zeta0 + 0.1, abs=1e-12)


def test_tip_jacobian_matches_finite_differences():
    delta = np.array([0.04, -0.03, 0.02])
    q = np.concatenate((work_theta(delta) + [0.01, -0.02, 0.015, 0.005], delta))
    J = kin.tip_jacobian(GEOM, q[:4], q[4:], SEG3)
    h = 1e-7
    for i in range(q.size):
        dq = np.zeros_like(q)
        dq[i] = h
        fd = (kin.tip_position(GEOM, (q + dq)[:4], (q + dq)[4:], SEG3)
              - kin.tip_position(GEOM, (q - dq)[:4], (q - dq)[4:], SEG3)) / (2 * h)
        assert np.allclose(J[:, i], fd, atol=1e-8), i


def test_closure_jacobian_matches_finite_differences():
    theta = work_theta() + np.array([0.02, 0.01, -0.01, 0.03])
    A = kin.closure_jacobian(GEOM, theta)
    h = 1e-7
    for i in range(4):
        d = np.zeros(4)
        d[i] = h
        fd = (kin.closure(GEOM, theta + d) - kin.closure(GEOM, theta - d)) / (2 * h)
        assert A[i] == pytest.approx(fd, abs=1e-9)


def test_constrained_jacobian_ignores_the_forbidden_direction():
    delta = np.zeros(3)
    theta = work_theta(delta)
    A = kin.closure_jacobian(GEOM, theta)
    Jc = kin.constrained_tip_jacobian(GEOM, theta, delta, SEG3)
    a = np.concatenate((A, np.zeros(3)))
    assert np.allclose(Jc @ a, 0.0, atol=1e-14)
    # on an admissible velocity it equals the plain Jacobian
    v = kin.closure_projector(GEOM, theta, 3) @ np.arange(1.0, 8.0)
    assert np.allclose(Jc @ v, kin.tip_jacobian(GEOM, theta, delta, SEG3) @ v)


def test_inverse_pose_jacobian_inverts_the_pose_jacobian_on_the_constraint():
    theta = work_theta()
    G = kin.inverse_pose_jacobian(GEOM, theta, SEG3)
    Jp = kin.pose_jacobian(GEOM, theta, SEG3)
    assert np.allclose(Jp @ G, np.eye(3), atol=1e-10)
    # G's columns are closure-consistent joint velocities
    assert np.allclose(kin.closure_jacobian(GEOM, theta) @ G, 0.0, atol=1e-12)


def test_functions_broadcast_over_leading_axes():
    theta = np.stack([work_theta(), work_theta() + 0.01])
    delta = np.zeros((2, 3))
    assert kin.tip_jacobian(GEOM, theta, delta, SEG3).shape == (2, 2, 7)
    assert kin.inverse_pose_jacobian(GEOM, theta, SEG3).shape == (2, 4, 3)
    single = kin.tip_jacobian(GEOM, theta[1], delta[1], SEG3)
    assert np.allclose(kin.tip_jacobian(GEOM, theta, delta, SEG3)[1], single)


def test_unreachable_pose_names_the_arm_and_the_reach():
    with pytest.raises(kin.UnreachablePose, match=r"right arm cannot reach .* reach only"):
        kin.inverse_kinematics(GEOM, 2.0, 0.2, 0.0)
    with pytest.raises(kin.UnreachablePose, match="finite"):
        kin.inverse_kinematics(GEOM, float("nan"), 0.2, 0.0)


def test_default_geometry_survives_its_file_vanishing(tmp_path, monkeypatch):
    # an FMU's extracted resources can be deleted while its modules stay imported
    import json

    from fmus.common import geometry as geo
    f = tmp_path / "default_geometry.json"
    f.write_text(json.dumps({"geometry": {"L0": 0.07, "L9": 0.11}, "task": {"stroke": 0.03}}))
    monkeypatch.setattr(geo, "DEFAULT_GEOMETRY_FILE", f)
    monkeypatch.setattr(geo, "_defaults_cache", {"mtime": None, "data": None})
    assert Geometry.default().L0 == 0.07 and Task.default().stroke == 0.03
    f.unlink()
    assert Geometry.default().L9 == 0.11 and Task.default().stroke == 0.03
