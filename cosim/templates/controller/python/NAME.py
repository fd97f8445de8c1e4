"""@NAME@: a hybrid position/force controller for the flexible parallel manipulator, as an FMU.

Written from the plant's contract (flexpm-cosim's docs/controllers.md): the encoders give
the four absolute joint angles theta1..theta4 [rad], the force/torque sensor at the clamp P
the beam's wrench on the coupler in the sensor frame (z_S along the undeflected beam, y_S
its clockwise normal); the outputs are the four joint torques tau1..tau4 [N.m], and the
references and estimates the scenario's metrics read (x_des, x_est, force_des, force_est).

The law, in the task frame of the surface (x along it, n = +y out of it), mapped to the
joints with the transpose of the pose Jacobian, tau = Jp^T (f_x, f_y, m):
- along the normal, the desired force fed forward plus a PI loop on the force error,
  with damping of the tool's normal velocity;
- along the surface, a PID loop on the tip position estimated from the encoders and the
  beam's bending (the sensor's moment: cantilever theory, docs/controllers.md);
- the beam's angle zeta held by a PD loop; a little joint damping.

Rebuild the FMU after a change: `python build.py` (README.md).
"""
from __future__ import annotations

import math

import numpy as np

# the project's slave base (error containment, units, the port contract) and its
# kinematics: the same functions as cosim.kinematics, bundled into the FMU by the build
from fmus.common import kinematics as kin
from fmus.common.fmi_slave import ModelError, SlaveBase
from fmus.common.geometry import BeamData, Geometry, Task
from fmus.controller.reference import default_force_profile, default_position_profile

# the gains and settings, with their units: each one an FMU parameter of the same name
PARAMETERS = (
    # name, default, unit, description
    ("kp_f", 0.3, "1", "force loop proportional gain on the force error"),
    ("ki_f", 5.0, "1/s", "force loop integral gain"),
    ("kd_n", 0.5, "N.s/m", "damping of the tool's velocity along the surface normal"),
    ("kp_x", 100.0, "N/m", "position loop stiffness along the surface"),
    ("ki_x", 500.0, "N/(m.s)", "position loop integral gain"),
    ("kd_x", 0.3, "N.s/m", "position loop damping along the surface"),
    ("k_zeta", 2.0, "N.m/rad", "stiffness holding the beam's angle zeta"),
    ("d_zeta", 0.1, "N.m.s/rad", "damping of the beam's angle zeta"),
    ("kd_joint", 0.02, "N.m.s/rad", "joint-space damping"),
    ("velocity_cutoff", 20.0, "rad/s", "cut-off of the filter on the encoder velocities"),
    ("force_cutoff", 40.0, "rad/s", "cut-off of the filter on the sensed normal force "
     "(the beam's vibration is in the sensor's reading)"),
    ("tau_max", 0.5, "N.m", "torque limit per joint (the four scaled together)"),
    ("duration", 30.0, "s", "duration of the position trajectory (out and back)"),
    ("stroke", 0.04, "m", "stroke of the position trajectory along the surface"),
    ("force_max", 0.3, "N", "final level of the desired normal force (three steps)"),
    ("force_min", 0.01, "N", "floor of the desired force: a preload that keeps the contact"),
)


class @NAME@(SlaveBase):
    DESCRIPTION = ("@NAME@: PI force loop along the surface normal and PID position loop "
                   "along the surface, mapped to the joints by the pose Jacobian's "
                   "transpose (flexpm-cosim controller template)")
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=2.0, step=0.002)

    def __init__(self, **kw):
        super().__init__(**kw)
        self.geom, self.task, beam = Geometry.default(), Task.default(), BeamData()
        self.ei = beam.EI
        self.k_beam = beam.tip_stiffness  # 3 E I / L^3 [N/m]
        # the inputs start at the work point, so that the FMU run alone sees a real pose
        theta0 = kin.inverse_kinematics(self.geom, *self.task.T0, self.task.zeta0)
        for i in range(4):
            setattr(self, f"theta{i + 1}", float(theta0[i]))
        self.add_ports("controller")  # theta1..4, ft_* in; tau1..4, x_des, ... out
        for name, default, unit, description in PARAMETERS:
            setattr(self, name, float(default))
            self.add(name, "parameter", unit=unit, description=description)
        self.x_start = float(self.task.T0[0])
        self.add("x_start", "parameter", unit="m",
                 description="start (and end) of the position trajectory along the surface")
        self._mem = {}

    # ------------------------------------------------------------------ FMU hooks
    def setup(self) -> None:
        for name, _, _, _ in PARAMETERS:  # (SlaveBase has checked they are finite)
            if getattr(self, name) < 0.0:
                raise ModelError(f"parameter {name} = {getattr(self, name)!r} must be >= 0")
        for name in ("duration", "velocity_cutoff", "force_cutoff", "tau_max"):
            if not getattr(self, name) > 0.0:
                raise ModelError(f"parameter {name} = {getattr(self, name)!r} must be > 0")
        self.x_profile = default_position_profile(self.x_start, self.stroke, self.duration)
        self.f_profile = default_force_profile(self.force_max, self.duration)
        theta = self._theta()
        pose = self._pose(theta)
        self._mem = dict(theta=theta, rigid=self._rigid(theta), theta_dot=np.zeros(4),
                         rigid_dot=np.zeros(3), int_f=0.0, int_x=0.0, f_n=0.0,
                         zeta_ref=float(pose[2]))
        self._outputs(0.0, np.zeros(4), pose)

    def step(self, t: float, h: float) -> None:
        m = self._mem
        theta = self._theta()
        pose = self._pose(theta)
        rigid = self._rigid(theta)
        # velocities: finite differences of the quantised encoders (the undeflected tool's
        # pose: the sensor's share would bring the beam's vibration in), low-pass filtered
        a = 1.0 - math.exp(-self.velocity_cutoff * h)
        m["theta_dot"] += a * ((theta - m["theta"]) / h - m["theta_dot"])
        m["rigid_dot"] += a * ((rigid - m["rigid"]) / h - m["rigid_dot"])
        m["theta"], m["rigid"] = theta, rigid
        vel = m["rigid_dot"]
        t1 = t + h
        x_d, xd_dot = self.x_profile(t1)
        f_d, fd_dot = self.f_profile(t1)
        f_d = max(f_d, self.force_min)
        m["f_n"] += (1.0 - math.exp(-self.force_cutoff * h)) * (
            self._normal_force(pose[2]) - m["f_n"])
        f_n = m["f_n"]
        # along the normal: feed the desired force forward, PI on its error, damping
        e_f = f_d - f_n
        m["int_f"] = min(max(m["int_f"] + e_f * h, -1.0), 1.0)  # anti-windup [N.s]
        press = f_d + self.kp_f * e_f + self.ki_f * m["int_f"]
        # the damping acts on the normal velocity beyond the one a rising force needs: the
        # beam bends by the force over its stiffness, so the clamp goes down at that rate
        k_n = self.k_beam * math.cos(pose[2]) ** 2
        f_y = -press - self.kd_n * (vel[1] + fd_dot / k_n)
        # along the surface: PID on the estimated tip position
        e_x = x_d - pose[0]
        m["int_x"] = min(max(m["int_x"] + e_x * h, -0.01), 0.01)  # anti-windup [m.s]
        f_x = (self.kp_x * e_x + self.ki_x * m["int_x"]
               + self.kd_x * (xd_dot - vel[0]))
        # the beam's angle held
        moment = self.k_zeta * (m["zeta_ref"] - pose[2]) - self.d_zeta * vel[2]
        Jp = kin.pose_jacobian(self.geom, theta)          # d(x_T, y_T, zeta)/dtheta
        tau = Jp.T @ np.array([f_x, f_y, moment]) - self.kd_joint * m["theta_dot"]
        peak = float(np.max(np.abs(tau)))
        if peak > self.tau_max:
            tau *= self.tau_max / peak
        self._outputs(t1, tau, pose, x_d, f_d, f_n)

    def get_internal_state(self) -> dict:
        return dict(self._mem)

    def set_internal_state(self, state: dict) -> None:
        self._mem = dict(state)

    # ------------------------------------------------------------------ the model
    def _theta(self) -> np.ndarray:
        return np.array([self.theta1, self.theta2, self.theta3, self.theta4])

    def _normal_force(self, zeta: float) -> float:
        """The contact force along n = +y from the sensor's in-plane channels (statics)."""
        return -math.cos(zeta) * self.ft_fy + math.sin(zeta) * self.ft_fz

    def _chord_angle(self) -> float:
        """The bent beam's chord angle v from the bending moment, v = M_x L / (3 E I)."""
        return self.ft_mx * self.geom.L10 / (3.0 * self.ei)

    def _pose(self, theta) -> np.ndarray:
        """(x_T, y_T, zeta): the tip estimated from the encoders and the beam's bending
        (a cantilever under a tip load: the tip v L off the beam's axis, pulled back by
        0.6 v^2 L along it), and the undeflected beam's angle."""
        P = kin.coupler_pose(self.geom, theta)
        zeta = P[2] + self.geom.psi
        v = self._chord_angle()
        L = self.geom.L10
        along, across = L * (1.0 - 0.6 * v * v), L * v
        c, s = math.cos(zeta), math.sin(zeta)
        return np.array([P[0] + along * c - across * s, P[1] + along * s + across * c, zeta])

    def _rigid(self, theta) -> np.ndarray:
        """(x_T, y_T, zeta) of the undeflected tool, from the encoders alone."""
        x, y = kin.tip_position(self.geom, theta, np.zeros(0), np.array([self.geom.L10]))
        return np.array([x, y, kin.zeta(self.geom, theta)])

    def _outputs(self, t, tau, pose, x_d=None, f_d=None, f_n=None) -> None:
        self.tau1, self.tau2, self.tau3, self.tau4 = (float(v) for v in tau)
        self.x_des = float(self.x_profile(t)[0] if x_d is None else x_d)
        self.force_des = float(max(self.f_profile(t)[0], self.force_min) if f_d is None else f_d)
        self.x_est = float(pose[0])
        self.force_est = float(self._normal_force(pose[2]) if f_n is None else f_n)
        self.deflection_est = 2.0 * self._chord_angle()  # the one-spring delta_1 = 2 v
