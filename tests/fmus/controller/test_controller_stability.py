"""Kinematic stability of the hybrid schemes (Eqs. 22-23) over the default geometry's
workspace, and the original scheme's (Eq. 19) linearised instability (An & Hollerbach)."""
import itertools
import math

import numpy as np
import pytest

from fmus.common import kinematics as kin
from fmus.common.geometry import Geometry, Task
from fmus.controller import control_law as cl
from fmus.controller.control_law import (ControllerParams, HybridControlLaw, model_kinematics,
                                         scheme_maps, stability_margins)

P = ControllerParams()
GEOM = P.geom
TASK = Task.default()


def workspace():
    """The task region: x over the stroke (+-5 mm), the clamp pressed up to 45 mm towards the
    surface, zeta0 +- 10 deg, and beam deflections from 0 to 0.3 rad (0.35 N)."""
    x0, y0 = TASK.T0
    for x, dy, dz, d in itertools.product(np.linspace(x0 - 0.005, x0 + TASK.stroke + 0.005, 6),
                                          np.linspace(-0.045, 0.0, 4),
                                          np.radians([-10.0, 0.0, 10.0]),
                                          (0.0, 0.15, 0.3)):
        try:
            theta = kin.inverse_kinematics(GEOM, x, y0 + dy, TASK.zeta0 + dz, P.seg,
                                           np.array([d]))
        except kin.UnreachablePose:
            continue
        yield theta, d


def task_jacobian(theta, d):
    J = kin.constrained_tip_jacobian(GEOM, theta, np.array([d]), P.seg)
    a = np.concatenate((kin.closure_jacobian(GEOM, theta), [0.0]))
    return cl._task_jacobian(P, J), a


def test_workspace_region_is_reachable():
    assert sum(1 for _ in workspace()) >= 150


def test_modified_scheme_satisfies_eqs_22_23_over_the_workspace():
    rng = np.random.default_rng(1)
    worst = [np.inf, np.inf, np.inf]
    for theta, d in workspace():
        J_t, a = task_jacobian(theta, d)
        margins = stability_margins(J_t, "modified", a)
        worst = [min(w, m) for w, m in zip(worst, margins)]
        # and directly from the definitions, on random admissible joint errors
        Gp, P_s, _ = scheme_maps(J_t, "modified")
        u = a / np.linalg.norm(a)
        for _ in range(20):
            q_e = rng.normal(size=5)
            q_e -= u * (u @ q_e)
            q_es = Gp @ (J_t @ q_e)                            # Eq. 24 with p_e = J q_e
            assert q_e @ P_s @ q_es >= -1e-12                  # Eq. 22, first
            assert q_e @ (np.eye(5) - P_s) @ q_es >= -1e-12    # Eq. 22, second
            assert np.linalg.norm(q_es) <= np.linalg.norm(q_e) * (1 + 1e-12)  # Eq. 23
    print(f"modified: worst margins over the workspace {worst}")
    assert min(worst) > -1e-9


def test_original_scheme_violates_eq_22_in_the_workspace():
    worst22b, worst23 = 0.0, 0.0
    for theta, d in workspace():
        J_t, a = task_jacobian(theta, d)
        _, c22b, c23 = stability_margins(J_t, "original", a)
        worst22b, worst23 = min(worst22b, c22b), min(worst23, c23)
    print(f"original: worst cond22b {worst22b:.3f}, cond23 {worst23:.3f}")
    assert worst22b < -0.1 and worst23 < -0.05


def test_sampled_margins_equal_the_eigenvalue_definition():
    # the controller's closed forms (rank-one selection) against stability_margins
    ft = np.array([0.0, -0.1, 0.02, 0.0, 0.0, 0.0])
    for i, (theta, d) in enumerate(workspace()):
        if i % 17:
            continue
        ft[3] = d * 3.0 * P.beam.EI / (2.0 * GEOM.L10)   # the moment that gives delta1 = d
        for scheme in ("modified", "original"):
            out = HybridControlLaw(P.with_(scheme=scheme)).sample(0.0, theta, ft)
            J_t, a = task_jacobian(theta, d)
            ref = stability_margins(J_t, scheme, a)
            got = (out["cond22a"], out["cond22b"], out["cond23"])
            assert np.allclose(got, ref, atol=1e-9), (scheme, got, ref)


def body_jacobian(theta):
    """G = dtheta / d(x_P, y_P, phi9) of the rigid mechanism."""
    G = kin.inverse_pose_jacobian(GEOM, theta)
    z = kin.zeta(GEOM, theta)
    r = GEOM.L10 * np.array([math.cos(z), math.sin(z)])
    return G @ np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]], [0.0, 0.0, 1.0]])


def linearised_position_loop(theta, scheme, joint_inertia, body=(0.15, 5e-4), kp=4.0, kd=0.15):
    """Eigenvalues of the position loop alone (free motion, beam undeflected), linearised:
    M bdd + kd G^T Q G bd + kp G^T Q G b = 0, with M = M_body + G^T M_theta G and Q the
    scheme's joint-error map (delta row and column dropped: choice (c))."""
    M, K = _loop_matrices(theta, scheme, joint_inertia, body)
    A = np.block([[np.zeros((3, 3)), np.eye(3)],
                  [-kp * np.linalg.solve(M, K), -kd * np.linalg.solve(M, K)]])
    return np.linalg.eigvals(A)


def _loop_matrices(theta, scheme, joint_inertia, body):
    J_t, _ = task_jacobian(theta, 0.0)
    Gp, _, _ = scheme_maps(J_t, scheme)
    Q = (Gp @ J_t)[:4, :4]
    G = body_jacobian(theta)
    M = np.diag([body[0], body[0], body[1]]) + G.T @ np.diag(joint_inertia) @ G
    return M, G.T @ Q @ G


def loop_gain(theta, scheme, joint_inertia, body):
    """The one non-zero eigenvalue mu of M^-1 K (K = G^T Q G has rank one: one selected
    direction). The loop's characteristic polynomial on that mode is s^2 + kd mu s + kp mu,
    so the linearised loop is unstable exactly when mu < 0 (for any kp, kd > 0)."""
    M, K = _loop_matrices(theta, scheme, joint_inertia, body)
    return float(np.trace(np.linalg.solve(M, K)))


# a light coupler (50 g, 1e-5 kg m^2) on arms whose distal-link joints carry heavy rotors
# (3e-3 kg m^2 reflected, e.g. geared motors) or light ones
BODY = (0.05, 1e-5)
INERTIAS = list(itertools.product((1e-5, 3e-3), repeat=4))


def find_unstable_original():
    for theta, d in workspace():
        if d:
            continue
        for inertia in INERTIAS:
            if loop_gain(theta, "original", inertia, BODY) < 0:
                return theta, inertia
    return None


def test_original_scheme_linearised_position_loop_is_unstable_somewhere():
    """Search the workspace and the joint-inertia family for a configuration where Eq. 19's
    loop has a right-half-plane eigenvalue; the modified scheme's loop has none at any
    configuration of the search."""
    found = find_unstable_original()
    assert found is not None, "no unstable configuration found for the original scheme"
    theta, inertia = found
    ev_o = linearised_position_loop(theta, "original", inertia, BODY)
    ev_m = linearised_position_loop(theta, "modified", inertia, BODY)
    T = kin.tip_position(GEOM, theta, np.zeros(1), P.seg)
    print(f"original scheme unstable at tip ({T[0]:.4f}, {T[1]:.4f}) m, zeta "
          f"{math.degrees(kin.zeta(GEOM, theta)):.1f} deg, joint inertias {inertia}: "
          f"max Re(eig) {ev_o.real.max():.2f} 1/s (modified {ev_m.real.max():.2e} 1/s)")
    assert ev_o.real.max() > 1.0
    # the modified loop: its controlled pair is in the left half plane; the other four
    # eigenvalues are the double zeros of the two directions the position loop leaves to the
    # force loop and the orientation hold (defective, so numerically ~ sqrt(eps))
    assert ev_m.real.max() < 1e-4
    assert sorted(ev_m.real)[1] < -1.0
    worst_mu = min(loop_gain(th, "modified", i, b) for th, d in workspace() if not d
                   for i in INERTIAS[::3] for b in (BODY, (0.15, 5e-4)))
    assert worst_mu > 0.0


def test_unstable_configuration_also_diverges_in_simulation():
    """The linear prediction holds in a nonlinear simulation of the rigid mechanism under
    the sampled position loop: the original scheme diverges, the modified one converges."""
    theta0, inertia = find_unstable_original()
    T0 = kin.tip_position(GEOM, theta0, np.zeros(1), P.seg)
    results = {}
    for scheme in ("modified", "original"):
        p = P.with_(scheme=scheme, ki_p=0.0, kp_f=0.0, ki_f=0.0, kd_f=0.0,
                    force_feedforward=0.0, k_zeta=0.0, d_zeta=0.0, kd_joint=0.0)
        law = HybridControlLaw(p, x_profile=cl.Profile((0.0,), (T0[0] + 1e-3,)),
                               f_profile=cl.Profile((0.0,), (0.0,)))
        theta = theta0.copy()
        b_dot = np.zeros(3)
        dev = []
        for k in range(1000):
            out = law.sample(k * p.Ts, theta, np.zeros(6))
            G = body_jacobian(theta)
            M = np.diag([BODY[0], BODY[0], BODY[1]]) + G.T @ np.diag(inertia) @ G
            b_dot = b_dot + p.Ts * np.linalg.solve(M, G.T @ np.asarray(out["tau"]))
            theta = theta + G @ (b_dot * p.Ts)
            a = kin.closure_jacobian(GEOM, theta)   # keep the chain closed (Newton along a)
            theta = theta - a * kin.closure(GEOM, theta) / (a @ a)
            dev.append(abs(out["x_des"] - out["x_est"]))
            if dev[-1] > 0.02:
                break
        results[scheme] = (dev[-1], len(dev) * p.Ts)
    print(f"simulated |x error| at the end (and time reached): {results}")
    assert results["modified"][0] < 1e-4
    assert results["original"][0] > 1e-2
