"""Closed-loop tests of the hybrid controller's model layer on a simple plant written here
(no FMI): the position loop tracks a ramp, the force loop settles on a spring contact, and
the two loops are decoupled.

The simple plant: the coupler (with the clamp at P) is a rigid body with pose
b = (x_P, y_P, phi9), mass and inertia, driven by the four joint torques through the
mechanism's statics (w = G^T tau, G = dtheta/db, from the closed-form inverse kinematics of
fmus.common.kinematics), plus the arms' joint inertia and viscous friction reflected the same
way. The beam is massless: two sub-links L/2 and one spring K = 3 E I / (4 L) (docs/paper.md's
K for n_s = 1), in static equilibrium with a penalty contact on the surface y = surface_y
(stiffness k_env), solved by Newton at every substep. Sensor readings follow the plant's
frame convention (fmus/plant/sensors.py): f = F, m = (T - P) x F in sensor axes.
"""
import math

import numpy as np
import pytest

from fmus.common import kinematics as kin
from fmus.common.geometry import BeamData, Geometry, Task
from fmus.controller.control_law import ControllerParams, HybridControlLaw
from fmus.controller.reference import Profile

GEOM = Geometry.default()
TASK = Task.default()
BEAM = BeamData()
# The simple plant's beam IS the controller's one-spring model (a hinge at mid-length), so the
# controller's foreshortening correction for a continuous beam (choice (d)) is switched off.
P0 = ControllerParams(foreshortening=0.0)


class SimplePlant:
    def __init__(self, k_env=1e5, surface_y=None, body_mass=0.15, body_inertia=5e-4,
                 joint_inertia=(6e-4, 3e-4, 6e-4, 3e-4), joint_viscous=2e-4, geom=GEOM,
                 tip=None, zeta=None, tip_load_x=0.0):
        self.tip_load_x = tip_load_x  # constant x force on the tip while in contact [N]
        self.g = geom
        self.h = 0.5 * geom.L10
        self.K = 3.0 * BEAM.EI / (4.0 * geom.L10)
        self.k_env = k_env
        self.surface_y = TASK.surface_y if surface_y is None else surface_y
        self.Mb = np.diag([body_mass, body_mass, body_inertia])
        self.Mth = np.diag(joint_inertia)
        self.Dth = joint_viscous * np.eye(4)
        tip = TASK.T0 if tip is None else tip
        zeta = TASK.zeta0 if zeta is None else zeta
        theta = kin.inverse_kinematics(geom, tip[0], tip[1], zeta)
        xP, yP, phi = kin.coupler_pose(geom, theta)
        self.b = np.array([xP, yP, phi])
        self.bd = np.zeros(3)
        self.delta = 0.0
        self.F = 0.0
        self._update_map()

    # kinematics of the body ------------------------------------------------
    def theta(self):
        xP, yP, phi = self.b
        z = phi + self.g.psi
        T0 = (xP + self.g.L10 * math.cos(z), yP + self.g.L10 * math.sin(z))
        return kin.inverse_kinematics(self.g, T0[0], T0[1], z)

    def _update_map(self):
        th = self.theta()
        G = kin.inverse_pose_jacobian(self.g, th)             # thetadot per (T0dot, zetadot)
        z = self.b[2] + self.g.psi
        r = self.g.L10 * np.array([math.cos(z), math.sin(z)])
        Jm = np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]], [0.0, 0.0, 1.0]])
        self.G = G @ Jm                                       # thetadot per bdot
        self.M = self.Mb + self.G.T @ self.Mth @ self.G
        self.Minv = np.linalg.inv(self.M)
        self.Db = self.G.T @ self.Dth @ self.G

    def tip(self, delta=None):
        xP, yP, phi = self.b
        z = phi + self.g.psi
        d = self.delta if delta is None else delta
        return np.array([xP + self.h * (math.cos(z) + math.cos(z + d)),
                         yP + self.h * (math.sin(z) + math.sin(z + d))])

    def _beam_statics(self):
        """K delta = ((T - S) x F)_z with F = k_env max(0, -gap) n (+ the tangential load):
        g(delta) is increasing, so a Newton iteration safeguarded by bisection finds it."""
        z = self.b[2] + self.g.psi

        def g_dg(d):
            T = self.tip(d)
            pen = self.surface_y - T[1]
            cd, sd = math.cos(z + d), math.sin(z + d)
            if pen <= 0:
                return self.K * d, self.K
            F = self.k_env * pen
            fx = self.tip_load_x
            return (self.K * d - self.h * (cd * F - sd * fx),
                    self.K + self.h * (sd * F + cd * fx) + self.k_env * (self.h * cd) ** 2)

        lo, hi = -1.0, 1.0
        d = min(max(self.delta, lo), hi)
        for _ in range(100):
            g, dg = g_dg(d)
            if g > 0:
                hi = d
            else:
                lo = d
            d_new = d - g / dg
            if not lo < d_new < hi:
                d_new = 0.5 * (lo + hi)
            if abs(d_new - d) < 1e-14:
                d = d_new
                break
            d = d_new
        self.delta = d
        T = self.tip(d)
        self.F = self.k_env * max(0.0, self.surface_y - T[1])
        return T

    # sensors and dynamics --------------------------------------------------
    def sensors(self):
        T = self._beam_statics()
        z = self.b[2] + self.g.psi
        c, s = math.cos(z), math.sin(z)
        Fx, Fy = (self.tip_load_x if self.F > 0 else 0.0), self.F
        mz = (T[0] - self.b[0]) * Fy - (T[1] - self.b[1]) * Fx
        ft = np.array([0.0, s * Fx - c * Fy, c * Fx + s * Fy, mz, 0.0, 0.0])
        return self.theta(), ft

    def step(self, tau, dt, n):
        self._update_map()
        w_tau = self.G.T @ np.asarray(tau)
        for _ in range(n):
            T = self._beam_statics()
            fx = self.tip_load_x if self.F > 0 else 0.0
            w_beam = np.array([fx, self.F, (T[0] - self.b[0]) * self.F
                               - (T[1] - self.b[1]) * fx])
            bdd = self.Minv @ (w_tau + w_beam - self.Db @ self.bd)
            self.bd = self.bd + dt * bdd
            self.b = self.b + dt * self.bd


def run(law, plant, t_end, x_ref=None, f_ref=None, Ts=0.002, sub=4, record_every=5):
    rows = []
    t = 0.0
    nsteps = int(round(t_end / Ts))
    for k in range(nsteps):
        theta, ft = plant.sensors()
        out = law.sample(t, theta, ft, x_ref=None if x_ref is None else x_ref(t),
                         f_ref=None if f_ref is None else f_ref(t))
        if k % record_every == 0:
            T = plant.tip()
            rows.append((t, out["x_des"], T[0], out["x_est"], out["force_des"], plant.F,
                         out["force_est"], T[1], plant.b[2]))
        plant.step(out["tau"], Ts / sub, sub)
        t += Ts
    return np.array(rows)


def test_position_loop_tracks_a_ramp_while_pressing():
    # x ramps 20 mm in 2 s (10 mm/s) along a rigid surface while the force is held at 0.1 N
    x0 = TASK.T0[0]
    prof = Profile((0.5, 2.5), (x0, x0 + 0.02), "linear")
    law = HybridControlLaw(P0, x_profile=prof,
                           f_profile=Profile((0.0, 0.3), (0.0, 0.1), "linear"))
    r = run(law, SimplePlant(k_env=1e5), 4.0)
    t, x_des, x_true, F = r[:, 0], r[:, 1], r[:, 2], r[:, 5]
    err = x_des - x_true
    ramp = (t > 1.0) & (t < 2.5)
    settled = t > 3.5
    print(f"ramp: max |e_x| = {np.abs(err[ramp]).max() * 1e3:.3f} mm, settled "
          f"{np.abs(err[settled]).max() * 1e3:.3f} mm, force {F[settled].mean():.4f} N")
    assert np.abs(err[ramp]).max() < 1.0e-3       # a type-1 loop lags a ramp; bounded
    assert np.abs(err[settled]).max() < 0.1e-3
    assert np.abs(F[settled] - 0.1).max() < 0.01  # the force held while moving


def test_force_loop_settles_on_a_spring_contact():
    # a 500 N/m surface: 0.2 N desired from t = 0.2 s (a 0.3 s ramp), position held
    law = HybridControlLaw(P0, x_profile=Profile((0.0,), (TASK.T0[0],)),
                           f_profile=Profile((0.2, 0.5), (0.0, 0.2), "linear"))
    r = run(law, SimplePlant(k_env=500.0), 4.0)
    t, F, x_err = r[:, 0], r[:, 5], r[:, 1] - r[:, 2]
    settled = t > 3.0
    over = F.max() - 0.2
    print(f"force: overshoot {over * 1e3:.2f} mN, settled error "
          f"{np.abs(F[settled] - 0.2).max() * 1e3:.3f} mN, x error "
          f"{np.abs(x_err[settled]).max() * 1e3:.3f} mm")
    assert np.abs(F[settled] - 0.2).max() < 2e-3   # 1 % of the desired force
    assert over < 0.05                             # < 25 % overshoot
    assert np.abs(x_err[settled]).max() < 0.1e-3


def _steady(law, plant, t_end=3.0, sub=4):
    """Run to t_end; return the mean tip x, normal force and tip y over the last 0.5 s."""
    r = run(law, plant, t_end, sub=sub, record_every=1)
    last = r[:, 0] > t_end - 0.5
    return r[last, 2].mean(), r[last, 5].mean(), r


def test_decoupling_force_error_alone_moves_the_tip_not_along_the_position_direction():
    # P + D position loop only (ki_p = 0): any tangential load the force loop put on the tip
    # would show as a steady position offset f_t / k_x. Step the desired force 0.10 -> 0.15 N.
    p = P0.with_(ki_p=0.0)
    x0 = TASK.T0[0]
    k_x = p.kp_p / _rx2(p)                      # the position loop's tangential stiffness
    xs, x_est, Fs = [], [], []
    for F_d in (0.10, 0.15):
        law = HybridControlLaw(p, x_profile=Profile((0.0,), (x0,)),
                               f_profile=Profile((0.0, 0.3), (0.0, F_d), "linear"))
        x, F, r = _steady(law, SimplePlant(k_env=1e5), 4.0)
        xs.append(x)
        x_est.append(r[r[:, 0] > 3.5, 3].mean())
        Fs.append(F)
    dx, dx_est = xs[1] - xs[0], x_est[1] - x_est[0]
    scale = 0.05 / k_x                          # offset if the 0.05 N went tangential
    print(f"force step 0.05 N: estimated tip x moves {dx_est * 1e6:.4f} um, true tip "
          f"{dx * 1e6:.3f} um (a tangential 0.05 N would move it {scale * 1e6:.1f} um); "
          f"forces {Fs[0]:.4f} -> {Fs[1]:.4f} N")
    assert abs(Fs[1] - Fs[0] - 0.05) < 1e-3
    # the controlled coordinate does not move: no tangential load from the force loop
    assert abs(dx_est) < 0.001 * scale
    # the true tip moves by the second-order error of Eq. 27 (the static estimate of the
    # deflection from the clamp moment is exact only to first order in the deflection)
    assert abs(dx) < 0.05 * scale


def _rx2(p):
    from fmus.controller.control_law import model_kinematics
    theta = kin.inverse_kinematics(GEOM, TASK.T0[0], TASK.T0[1], TASK.zeta0, p.seg,
                                   np.zeros(1))
    k = model_kinematics(p.geom, theta, 0.0)
    return sum(x * x for x in k.Jx)             # |t^T J|^2 with t = x


@pytest.mark.parametrize("scheme", ["modified", "original"])
def test_decoupling_position_effort_alone_does_not_change_the_normal_force(scheme):
    # A tangential load of 0.05 N on the tip makes the position loop push along the surface
    # in steady state (its integral carries the load). P-only force loop (ki_f = 0): any
    # normal force that the position loop's torque added would show as a force offset.
    p = P0.with_(ki_f=0.0, scheme=scheme)
    x0 = TASK.T0[0]
    Fs, xs = [], []
    for load in (0.0, 0.05):
        law = HybridControlLaw(p, x_profile=Profile((0.0,), (x0,)),
                               f_profile=Profile((0.0, 0.3), (0.0, 0.1), "linear"))
        x, F, _ = _steady(law, SimplePlant(k_env=1e5, tip_load_x=-load), 5.0)
        Fs.append(F)
        xs.append(x)
    dF = Fs[1] - Fs[0]
    print(f"{scheme}: 0.05 N tangential effort changes the normal force by "
          f"{dF * 1e3:.3f} mN (x {abs(xs[1] - xs[0]) * 1e6:.2f} um)")
    if scheme == "modified":
        assert abs(dF) < 0.01 * 0.05            # < 1 % of the tangential effort
    else:
        assert abs(dF) > 0.05 * 0.05            # Eq. 19's J^+ puts a normal force in it
