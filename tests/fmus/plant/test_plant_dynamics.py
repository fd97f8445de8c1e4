"""Body-level kinematics and the continuous-time dynamics (fmus/plant/dynamics.py): Jacobians
against finite differences, the corrected Eq. 17, and energy conservation of the model itself
under a tight-tolerance ODE solver."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmus.common import kinematics as kin
from fmus.plant import dynamics as dy
from fmus.plant.params import PlantParams

FREE = dict(damping_ratio=0.0, joint_viscous=0.0, joint_coulomb=0.0)


@pytest.fixture(scope="module")
def model():
    return dy.build_model(PlantParams(**FREE))


def perturbed_state(model, seed=1):
    rng = np.random.default_rng(seed)
    q, qd = dy.initial_state(model)
    q = q + np.concatenate((rng.normal(scale=0.01, size=4), rng.normal(scale=0.03, size=model.n_s)))
    qd = rng.normal(scale=0.5, size=model.n)
    return dy.project(model, q, qd)


def test_body_kinematics_agrees_with_the_shared_kinematics(model):
    q, qd = perturbed_state(model)
    bk = kin.body_kinematics(model.geom, q, qd, model.seg, model.arm_com)
    assert np.allclose(bk.tip, kin.tip_position(model.geom, q[:4], q[4:], model.seg), atol=1e-15)
    assert np.allclose(bk.J_tip, kin.tip_jacobian(model.geom, q[:4], q[4:], model.seg), atol=1e-15)
    assert np.allclose(bk.a[:4], kin.closure_jacobian(model.geom, q[:4]), atol=1e-15)
    assert bk.zeta == pytest.approx(float(kin.zeta(model.geom, q[:4])), abs=1e-15)
    assert bk.phi == pytest.approx(float(kin.closure(model.geom, q[:4])), abs=1e-15)


def test_tip_and_body_jacobians_match_finite_differences(model):
    q, qd = perturbed_state(model, seed=2)
    bk = kin.body_kinematics(model.geom, q, qd, model.seg, model.arm_com)

    def pos(qq):
        b = kin.body_kinematics(model.geom, qq, qd, model.seg, model.arm_com)
        return np.concatenate((b.pos.ravel(), b.angle))

    eps = 1e-7
    J_fd = np.column_stack([(pos(q + eps * e) - pos(q - eps * e)) / (2 * eps) for e in np.eye(model.n)])
    J = np.vstack([np.column_stack((bk.Jx[i], bk.Jy[i])).T for i in range(bk.n_pt)] + [bk.Jw])
    assert np.abs(J - J_fd).max() < 1e-8
    # the tip rows alone (the Jacobian of Eq. 8, with respect to theta and delta)
    assert np.abs(bk.J_tip - J_fd[[2 * bk.n_pt - 2, 2 * bk.n_pt - 1]]).max() < 1e-8
    # closure-consistent velocities: the constrained tip Jacobian gives the same tip velocity
    Jc = kin.constrained_tip_jacobian(model.geom, q[:4], q[4:], model.seg)
    assert np.allclose(Jc @ qd, bk.J_tip @ qd, atol=1e-12)


def test_velocity_product_terms_match_second_differences(model):
    q, qd = perturbed_state(model, seed=3)
    bk = kin.body_kinematics(model.geom, q, qd, model.seg, model.arm_com)

    def pos(qq):
        b = kin.body_kinematics(model.geom, qq, qd, model.seg, model.arm_com)
        return np.concatenate((b.pos[:, 0], b.pos[:, 1], b.angle, [b.phi]))

    e = 1e-4  # d^2/ds^2 of x(q + s qd) at s = 0 is Jdot qd
    d2 = (pos(q + e * qd) - 2 * pos(q) + pos(q - e * qd)) / e**2
    assert np.abs(d2[:-1] - bk.bias).max() < 1e-5 * max(1.0, np.abs(bk.bias).max())
    assert d2[-1] == pytest.approx(bk.adot_qd, rel=1e-6)


def test_mass_matrix_is_symmetric_positive_definite_and_gives_the_kinetic_energy(model):
    q, qd = perturbed_state(model, seed=4)
    tm = dy.terms(model, q, qd)
    assert np.allclose(tm.M, tm.M.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(tm.M) > 0)
    es = dy.end_state(model, q, qd)
    assert es.kinetic == pytest.approx(0.5 * qd @ tm.M @ qd, rel=1e-12)
    assert np.allclose(es.v_tip, tm.J_tip @ qd, atol=1e-14)


def test_corrected_eq17_satisfies_the_constraint_and_the_printed_one_does_not(model):
    q, qd = perturbed_state(model, seed=5)
    tau = np.array([0.02, -0.01, 0.015, 0.005])
    qdd, lam = dy.accelerations(model, q, qd, tau, f_tip=np.array([0.1, 0.2]))
    tm = dy.terms(model, q, qd)
    assert abs(tm.a @ qdd + tm.adot_qd) < 1e-12 * (abs(tm.adot_qd) + 1.0)
    # the printed Eq. 17 multiplies by (A M^-1 A^T) instead of dividing by it
    Q = dy.generalised_forces(model, q, qd, tau, np.array([0.1, 0.2]), tm.J_tip) - tm.h
    Mi = np.linalg.inv(tm.M)
    s = tm.a @ Mi @ tm.a
    lam_printed = s * (tm.a @ Mi @ Q + tm.adot_qd)
    qdd_printed = Mi @ (Q - tm.a * lam_printed)
    assert lam == pytest.approx((tm.a @ Mi @ Q + tm.adot_qd) / s, rel=1e-10)
    assert abs(tm.a @ qdd_printed + tm.adot_qd) > 1e3 * abs(tm.a @ qdd + tm.adot_qd) + 1e-6


def test_continuous_model_conserves_energy_and_closure_under_solve_ivp(model):
    q, qd = perturbed_state(model, seed=6)
    qd *= 0.2
    E0 = dy.energy(model, q, qd)
    sol = solve_ivp(lambda t, x: dy.state_derivative(model, t, x, np.zeros(4)), (0.0, 0.05),
                    np.concatenate((q, qd)), method="DOP853", rtol=1e-10, atol=1e-12)
    x = sol.y[:, -1]
    assert abs(dy.energy(model, x[:model.n], x[model.n:]) / E0 - 1) < 1e-8
    assert abs(kin.closure_error(model.geom, x[:4])) < 1e-10


def test_tip_force_callback_and_baumgarte_in_state_derivative(model):
    q, qd = perturbed_state(model, seed=7)
    calls = []

    def tip_force(t, r, v):
        calls.append((r.copy(), v.copy()))
        return np.array([0.0, 0.3])

    x = np.concatenate((q, qd))
    xd = dy.state_derivative(model, 0.0, x, lambda t, x: np.zeros(4), tip_force, baumgarte=(5.0, 5.0))
    qdd, _ = dy.accelerations(model, q, qd, np.zeros(4), np.array([0.0, 0.3]), baumgarte=(5.0, 5.0))
    assert np.allclose(xd[model.n:], qdd)
    r, v = calls[0]
    assert np.allclose(r, kin.tip_position(model.geom, q[:4], q[4:], model.seg))


def test_in_plane_gravity_is_conservative_with_its_potential():
    model = dy.build_model(PlantParams(gravity_x=1.5, gravity_y=-9.81, **FREE))
    q, qd = perturbed_state(model, seed=8)
    qd *= 0.2
    E0 = dy.energy(model, q, qd)
    sol = solve_ivp(lambda t, x: dy.state_derivative(model, t, x, np.zeros(4)), (0.0, 0.05),
                    np.concatenate((q, qd)), method="DOP853", rtol=1e-10, atol=1e-12)
    x = sol.y[:, -1]
    E1 = dy.energy(model, x[:model.n], x[model.n:])
    moved = abs(dy.end_state(model, x[:model.n], x[model.n:]).potential
                - dy.end_state(model, q, qd).potential)
    assert moved > 1e-5                      # gravity did work ...
    assert abs(E1 - E0) < 1e-8 * abs(E0) + 1e-10 * moved   # ... and the sum is conserved
