"""The controller's estimators (observer, Eqs. 26-28, Eq. 32), its one-spring model
kinematics and its reference generator."""
import math

import numpy as np
import pytest

from fmus.common import kinematics as kin
from fmus.common.geometry import BeamData, Geometry, Task
from fmus.controller import estimators as est
from fmus.controller.control_law import ControllerParams, HybridControlLaw, model_kinematics
from fmus.controller.reference import (Profile, default_force_profile,
                                       default_position_profile, parse_waypoints)
from fmus.plant.sensors import quantise, wrench_in_sensor_frame

GEOM = Geometry.default()
TASK = Task.default()
BEAM = BeamData()
P = ControllerParams()


# ---------------------------------------------------------------------------- observer
def _observe(theta_fn, omega_fn, bandwidth=150.0, Ts=0.002, t_end=2.0, counts=0):
    g = est.observer_gains(bandwidth, Ts)
    n = int(round(t_end / Ts))
    th_hat, om_hat = theta_fn(0.0), np.zeros(4)     # started at rest, the arm moving
    err = []
    for k in range(1, n):
        t = k * Ts
        meas = quantise(theta_fn(t), counts) if counts else theta_fn(t)
        th_hat, om_hat = est.observer_update(g, th_hat, om_hat, meas)
        err.append((t, np.abs(om_hat - omega_fn(t)).max(), np.abs(th_hat - theta_fn(t)).max()))
    return np.array(err)


A = np.array([0.05, -0.08, 0.06, 0.04])
W = np.array([2.0, 3.0, 1.5, 2.5])
TH0 = kin.inverse_kinematics(GEOM, *TASK.T0, TASK.zeta0)


def theta_traj(t):
    return TH0 + A * np.sin(W * t)


def omega_traj(t):
    return A * W * np.cos(W * t)


def test_observer_is_exact_at_constant_velocity():
    v = np.array([0.3, -0.2, 0.1, 0.25])
    e = _observe(lambda t: TH0 + v * t, lambda t: v, t_end=0.5)
    assert e[-1, 1] < 1e-9 and e[-1, 2] < 1e-12


def test_observer_converges_on_a_known_joint_trajectory():
    bw = 150.0
    e = _observe(theta_traj, omega_traj, bandwidth=bw)
    t, e_om = e[:, 0], e[:, 1]
    acc_max = np.max(np.abs(A) * W**2)
    # initial velocity error |A W| decays with the double pole: below 1 % in 8 / bandwidth
    assert e_om[0] > 0.09
    settled = t > 8.0 / bw
    # steady lag of a double-pole observer behind an acceleration a: 2 a / bandwidth
    bound = 2.0 * acc_max / bw
    print(f"observer: max velocity error after {8 / bw * 1e3:.0f} ms "
          f"{e_om[settled].max():.2e} rad/s (bound {bound:.2e})")
    assert e_om[settled].max() < bound


def test_observer_on_encoder_counts():
    # 1024 pulses/rev, x4 decoding: quantisation noise of variance q^2 / 12 reaches the
    # velocity estimate with the alpha-beta filter's noise gain
    # 2 beta^2 / (Ts^2 alpha (4 - 2 alpha - beta))
    bw, Ts, counts = 150.0, 0.002, 4096
    g = est.observer_gains(bw, Ts)
    th_hat, om_hat = theta_traj(0.0), omega_traj(0.0)
    errs = []
    for k in range(1, 2000):
        t = k * Ts
        th_hat, om_hat = est.observer_update(g, th_hat, om_hat, quantise(theta_traj(t), counts))
        errs.append(om_hat - omega_traj(t))
    errs = np.array(errs[50:])
    rms = np.sqrt(np.mean(errs**2, axis=0))
    q = 2 * math.pi / counts
    gain = 2 * g.beta**2 / (Ts**2 * g.alpha * (4 - 2 * g.alpha - g.beta))
    predicted = q / math.sqrt(12) * math.sqrt(gain)
    print(f"observer on {counts} counts/rev: rms velocity error per joint {np.round(rms, 4)} "
          f"rad/s, white-noise prediction {predicted:.4f}")
    assert np.all(rms < 1.5 * predicted) and np.all(rms > 0.3 * predicted)


def test_observer_gains_are_validated():
    with pytest.raises(ValueError, match="bandwidth"):
        est.observer_gains(-1.0, 0.002)
    with pytest.raises(ValueError, match="Ts"):
        est.observer_gains(100.0, 0.0)


# ---------------------------------------------------------------------------- Eqs. 26-28
@pytest.mark.parametrize("F_n", [0.0, 0.05, 0.3, -0.1])
def test_deflection_estimator_is_exact_on_the_papers_equations(F_n):
    L_f, EI = GEOM.L10, BEAM.EI
    M_x = F_n * L_f                          # Eq. 26: F_n(T) = M_x(S) / L_f
    v_paper = M_x * L_f / (3 * EI)           # Eq. 27
    v, delta1 = est.deflection_from_moment(M_x, L_f, EI)
    assert v == pytest.approx(v_paper, rel=1e-15, abs=1e-18)
    assert delta1 == pytest.approx(2 * v_paper, rel=1e-15, abs=1e-18)   # Eq. 28
    # the one-spring model's statics agree: a spring K = 3 E I / (4 L) at mid-length under
    # the same tip force turns by F (L/2) / K = 2 v, and puts the tip where the cantilever's
    # is, F L^3 / (3 E I) (to first order)
    K = 3 * EI / (4 * L_f)
    assert F_n * 0.5 * L_f / K == pytest.approx(delta1, rel=1e-12, abs=1e-18)
    assert 0.5 * L_f * delta1 == pytest.approx(F_n * L_f**3 / (3 * EI), rel=1e-12, abs=1e-18)


# ---------------------------------------------------------------------------- Eq. 32
@pytest.mark.parametrize("zeta", [-0.6, TASK.zeta0, 0.0, 0.4])
@pytest.mark.parametrize("angle", [0.0, 0.3])
def test_normal_force_estimator_is_exact_on_the_sensor_convention(zeta, angle):
    # synthetic readings from the plant's sensor frame (the contract, fmus/plant/sensors.py)
    n = np.array([-math.sin(angle), math.cos(angle)])
    t = np.array([math.cos(angle), math.sin(angle)])
    for F_n, F_t in ((0.3, 0.0), (0.1, -0.03), (0.0, 0.02)):
        F = F_n * n + F_t * t
        r = GEOM.L10 * np.array([math.cos(zeta), math.sin(zeta)])
        ft = wrench_in_sensor_frame(F, r[0] * F[1] - r[1] * F[0], zeta)
        got = est.normal_force_from_sensor(ft[1], ft[2], zeta, n)
        assert got == pytest.approx(F_n, abs=1e-15)
        assert np.allclose(est.tip_force_from_sensor(ft[1], ft[2], zeta), F, atol=1e-15)


def test_eq32_as_printed_is_the_consistent_form_without_deflection():
    # Eq. 32 with the paper's axes (f_y = -ft_fy, f_z = ft_fz) at delta1 = 0 equals F . y;
    # with a deflection it rotates into the tip frame and no longer gives the surface normal
    zeta = TASK.zeta0
    F = np.array([-0.02, 0.25])
    ft = wrench_in_sensor_frame(F, 0.0, zeta)
    printed0 = est.eq32_as_printed(0.0, -ft[1], ft[2], zeta, 0.0)
    assert printed0 == pytest.approx(F[1], abs=1e-15)
    printed = est.eq32_as_printed(0.0, -ft[1], ft[2], zeta, 0.2)
    assert abs(printed - F[1]) > 1e-3


# ---------------------------------------------------------------------------- model kinematics
@pytest.mark.parametrize("seed", range(4))
def test_model_kinematics_closed_forms_match_the_shared_kinematics(seed):
    rng = np.random.default_rng(seed)
    x0, y0 = TASK.T0
    theta = kin.inverse_kinematics(GEOM, x0 + rng.uniform(-0.01, 0.04), y0 - rng.uniform(0, 0.04),
                                   TASK.zeta0 + rng.uniform(-0.1, 0.1), P.seg, np.zeros(1))
    theta = theta + rng.normal(scale=1e-3, size=4)   # quantisation breaks the closure a bit
    d = rng.uniform(-0.3, 0.3)
    k = model_kinematics(GEOM, theta, d)
    delta = np.array([d])
    assert np.allclose(k.T, kin.tip_position(GEOM, theta, delta, P.seg), atol=1e-15)
    assert k.zeta == pytest.approx(float(kin.zeta(GEOM, theta)), abs=1e-15)
    assert np.allclose([k.Jx, k.Jy], kin.constrained_tip_jacobian(GEOM, theta, delta, P.seg),
                       atol=1e-14)
    assert np.allclose(k.a, kin.closure_jacobian(GEOM, theta), atol=1e-15)
    assert np.allclose(k.dphi, kin.coupler_jacobian(GEOM, theta)[1], atol=1e-13)
    G = kin.inverse_pose_jacobian(GEOM, theta, P.seg, delta)
    assert np.allclose(k.n_zeta, G[:, 2], atol=1e-12)
    # n_zeta turns zeta by one unit and leaves the tip in place: in the null space of J
    assert abs(np.dot(k.Jx[:4], k.n_zeta)) < 1e-12 and abs(np.dot(k.Jy[:4], k.n_zeta)) < 1e-12
    assert np.dot(k.dphi, k.n_zeta) == pytest.approx(1.0, abs=1e-12)


def test_estimate_tip_from_angles_and_moment():
    # a one-spring beam bent by delta1: the estimate from its clamp moment puts the tip back
    delta1 = 0.12
    theta = kin.inverse_kinematics(GEOM, *TASK.T0, TASK.zeta0, P.seg, np.array([delta1]))
    m_x = delta1 * 3 * BEAM.EI / (2 * GEOM.L10)
    reading = (0.0, 0.0, 0.0, m_x, 0.0, 0.0)
    k = HybridControlLaw(P.with_(foreshortening=0.0)).estimate(theta, reading)
    assert k.delta1 == pytest.approx(delta1, rel=1e-12)
    assert np.allclose(k.T, TASK.T0, atol=1e-12)
    # with the correction (choice (d)) the tip moves 0.4 L v^2 forward along zeta
    k2 = HybridControlLaw(P).estimate(theta, reading)
    shift = 0.4 * GEOM.L10 * (delta1 / 2) ** 2
    assert np.allclose(np.subtract(k2.T, k.T), shift * np.array([math.cos(k.zeta),
                                                                  math.sin(k.zeta)]), atol=1e-12)


def test_foreshortening_corrected_tip_matches_a_bent_cantilever():
    # the cubic cantilever shape under a tip force normal to the beam, in the clamp frame:
    # transverse w = F L^3 / (3 E I), axial shortening (3/5) w^2 / L; the corrected one-spring
    # estimate from the clamp moment M = F L gets both to second order in v (the paper's
    # uncorrected one is off by 0.4 L v^2 axially)
    L, EI = GEOM.L10, BEAM.EI
    theta = kin.inverse_kinematics(GEOM, *TASK.T0, TASK.zeta0, P.seg, np.zeros(1))
    for F in (0.1, 0.2, 0.3):
        w = F * L**3 / (3 * EI)
        true_axial, true_transverse = L - 0.6 * w * w / L, w
        for fs, tol in ((0.4, 1.0e-4), (0.0, None)):
            k = HybridControlLaw(P.with_(foreshortening=fs)).estimate(
                theta, (0.0, 0.0, 0.0, F * L, 0.0, 0.0))
            rel = np.subtract(k.T, k.P)
            u = np.array([math.cos(k.zeta), math.sin(k.zeta)])
            axial, transverse = rel @ u, rel @ np.array([-u[1], u[0]])
            if tol is not None:
                assert abs(axial - true_axial) < tol * (F / 0.3) ** 2 + 2e-5
                assert abs(transverse - true_transverse) < 0.02 * w
            else:
                assert axial - true_axial == pytest.approx(-0.4 * w * w / L, rel=0.1)


# ---------------------------------------------------------------------------- references
def test_default_position_profile_is_the_papers_30s_stroke():
    x0 = TASK.T0[0]
    prof = default_position_profile(x0, TASK.stroke, 30.0)
    assert prof(0.0) == (pytest.approx(x0), 0.0)
    assert prof(15.0)[0] == pytest.approx(x0 + TASK.stroke)
    assert prof(30.0)[0] == pytest.approx(x0) and prof(40.0)[0] == pytest.approx(x0)
    # smooth: velocity continuous (zero at the waypoints), numerically the derivative
    ts = np.linspace(0.0, 30.0, 3001)
    x = np.array([prof(t)[0] for t in ts])
    v = np.array([prof(t)[1] for t in ts])
    assert np.allclose(np.gradient(x, ts), v, atol=2e-5)
    assert abs(prof(15.0)[1]) < 1e-12 and abs(prof(1e-6)[1]) < 1e-9


def test_default_force_profile_zero_then_up_to_force_max():
    prof = default_force_profile(TASK.force_max, 30.0)
    ts = np.linspace(0.0, 30.0, 3001)
    F = np.array([prof(t)[0] for t in ts])
    assert np.all(F[ts < 0.15 * 30.0] == 0.0)      # Fig. 11: no force, no deflection
    assert F.max() == pytest.approx(TASK.force_max)
    assert np.all(np.diff(F) >= -1e-15)            # climbs in steps
    assert F[-1] == pytest.approx(TASK.force_max)
    assert len(set(np.round(F, 9))) > 3            # several levels


def test_waypoint_text_and_errors():
    assert parse_waypoints("0:0.28, 15:0.32; 30:0.28", "x") == ((0.0, 15.0, 30.0),
                                                               (0.28, 0.32, 0.28))
    with pytest.raises(ValueError, match="force_waypoints: waypoint 'a:1'"):
        parse_waypoints("0:0, a:1", "force_waypoints")
    with pytest.raises(ValueError, match="non-decreasing"):
        Profile((0.0, 2.0, 1.0), (0.0, 1.0, 2.0))
    with pytest.raises(ValueError, match="blend"):
        Profile((0.0,), (0.0,), "cubic")
