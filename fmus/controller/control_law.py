"""The modified hybrid position/force control law (paper Section 3, Eqs. 21-25), sampled.

Model of the manipulator (the controller's own, as in the paper): the nominal geometry with the
flexible link as two equal sub-links seg = [L/2, L/2] joined by ONE spring (n_s = 1), so
q = [theta1, theta2, theta3, theta4, delta1]. J (Eq. 8) is the closure-consistent tip Jacobian
``kinematics.constrained_tip_jacobian`` (2 x 5), blind to the one joint direction a = dPhi/dq
that the closure (Eq. 7) forbids.

Task frame (aligned with the surface, angle ``surface_angle``): tangent t = (cos a, sin a),
outward normal n = (-sin a, cos a). The position coordinate is x = t . T (position along the
surface), the force coordinate is the normal force F_n = F . n > 0 while the tool presses.
S = diag(1, 0) selects t for position, S_perp = diag(0, 1) the normal for force. J_t = R^T J
with the force row taken INTO the surface, -n^T J, so that a positive lambda presses.

Control law at each sample (scalar gains, so Eq. 21's PID acts on the selected joint errors of
Fig. 5 and the integrals can be kept in task coordinates):
    q_es  = (S J_t)^+ S p_e + [I - J^+ J] eta_p                               (Eq. 24)
    tau_p = kp_p q_es + kd_p qdot_es + ki_p (S J_t)^+ S int p_e               (Eq. 21)
    tau_f = (S_perp J_t)^T (ff F_d + kp_f lambda_e + ki_f int lambda_e - kd_f v_n)
            + [I - J^+ J] eta_f                                              (Eqs. 21, 25)
The original scheme (Eq. 19) is selectable: q_es = J^-1 S J q_e. J is 2 x 5, so J^-1 is the
pseudo-inverse J^+, and with q_e = J^+ p_e (the minimum-norm joint error of the tip error)
S J q_e = S p_e: q_es = J_t^+ S p_e. Its force loop is the same (Eq. 20 = Eq. 25, eta_f = 0).

v_n = (S_perp J_t) qdot is the tip velocity into the surface, the force loop's damping:
behind the force sensor sits a soft beam (about 7.65 N/m) pushed by the mechanism's mass, an
undamped oscillator under PI force control alone; feeding back the velocity along the force
axis (the derivative of the force, seen through the encoders rather than the noisy sensor)
damps it. eta_p = eta_f = 0 (the paper's stable candidate); the only null-space term used is
the orientation hold of (b).

Choices the paper leaves open, made here (and why):
(a) Torque null space of the closed chain. Four motors drive a chain with one closure
    constraint: a torque along a = dPhi/dtheta only loads the constraint (an internal force
    in the coupler L9), producing neither motion nor tip force. The motor torques are the
    minimum-norm representative, orthogonal to a: tau <- P_a tau, P_a = I - a a^T / a^T a.
    (J is closure-consistent, so (J^T f) is already orthogonal to a; P_a removes what the
    damping and the null-space terms would put along a.)
(b) The uncontrolled directions. S and S_perp control x and F_n only; the third degree of
    freedom of the rigid mechanism (the orientation zeta, a rotation about the tip that moves
    neither x nor the tip's normal coordinate) would be undamped. It is held by a PD on the
    estimated zeta, applied along n_zeta, the joint direction that turns zeta with the tip
    fixed (the third column of ``inverse_pose_jacobian``): n_zeta is in the null space of J,
    so this term is an instance of Eq. 25's [I - J^+ J] eta_f and produces no tip force in
    the least-squares sense. Its reference is the orientation at the first sample (or the
    parameter zeta_ref). A small joint-space damping -kd_joint thetadot damps every motion
    (the force loop's pressing motion included, which has no other velocity feedback).
(c) The delta row. delta1 is the spring's coordinate: no motor acts on it, so the fifth row
    of every generalised force above is dropped. This is exact for the force loop in statics
    (the theta rows of J^T f are the torques that hold a tip force f carried by the beam,
    whatever delta; the delta row is balanced by the spring) and, for the position loop, it
    leaves the part of q_es along delta1 (about 5 % of it for the default geometry) to the
    spring.
(d) The tip estimate. With delta1 = 2 v (Eq. 28) the one-spring model puts the tip at the
    beam's transverse deflection w = L v (first order), but its outer half-link swings on a
    hinge: the tip comes back towards the clamp by (L/2)(1 - cos 2 v) = L v^2, where the bent
    beam (the cantilever's cubic shape under a tip force) comes back by only
    (1/2) int w'^2 dx = (3/5) L v^2. At the task's 0.3 N (v = 0.14 rad) the difference,
    0.4 L v^2 = 2.3 mm along the beam, is eight times the paper's position error. The tip
    estimate therefore moves the model's tip forward along the undeflected beam by
    ``foreshortening`` L v^2 (0.4, the exact second-order difference; 0 gives the paper's
    one-spring estimate). J stays the one-spring model's (the correction's slope is second
    order in v).

(e) Zero desired force. Explicit force control has no feedback along the normal while the
    tip is off the surface (measured force 0 = desired 0): the tip floats, drifts away under
    the joints' Coulomb friction (several mm in the first seconds of the 30 s run) and hits the
    surface when the force rises. The force loop therefore regulates max(F_d, force_min),
    with the preload force_min = 10 mN by default (a deflection of 9 mrad, 3 % of the 0.3 N
    one: Fig. 11's "no deflection at zero force" holds; 5 mN still lets the tip chatter off
    the surface), and force_des reports it.

Default gains: tuned on the plant model of fmus/plant (aluminium linkage, 1024-pulse encoders
decoded x4, Coulomb joint friction) on the rigid surface (1e5 N/m, mu = 0.2) in closed loop
at 2 ms; on the true plant the rigid 30 s run tracks to about 0.2 mm and 0.02 N after the
first 1.5 s (tests/fmus/controller/test_controller_plant_loop.py). The position-loop stiffness is
kp_p / |t^T J|^2, about 150 N/m at the work point; the derivative gains are kept low because
the encoder quantisation reaches the torques through them (observer noise gain).

The observer's bandwidth (100 rad/s; it was 150) is set for a one-sample computation delay
as well as for none. A master that steps Jacobi (libcosim, FMPy's SSP runner, OMSimulator)
hands the controller the plant's readings of the previous exchange, so its torques act one
2 ms sample later than under cosim's Gauss-Seidel order. The rate estimates differentiate
4096-count encoders, and through the rate gains (kd_f above all) their quantisation noise
drives the force loop: at 150 rad/s, with the delay, the loop held at 0.3 N at rest after
the stroke rang in a limit cycle of +-0.03 N at about 28 Hz, and rigid-30s under Jacobi
erred by 0.030-0.040 N over small changes of the desired force that move the quantisation
(0.0403 N as shipped), against its bound of twice the paper's 0.02 N (0.015-0.019 N without
the delay). At 100 rad/s the same runs err by 0.027-0.029 N with the delay and
0.015-0.020 N without it (tests/test_law_point_masters.py holds the delayed loop at rest).
Lower is not better: the observer's lag is the position loop's, and at 75 rad/s the
position loop of a plant without Coulomb friction oscillates (tests/fmus/controller/test_controller_loops.py);
at 100 rad/s a position loop stiffened by half (kp_p = 6, kd_p = 0.075) on the deformable
body's 10 s cut bounces off the surface at 1.6 s, where at 150 rad/s it held: a stiffer
position loop wants the observer back up. Lowering kd_f instead cuts the noise too
(0.018-0.022 N under Jacobi at kd_f = 0.25) but leaves the soft nonuniform contact at
0.01 N underdamped: under Jacobi it rings for seconds before the first force step, 8.8 mN
from the monolithic reference against the 3 mN bound of cosim compare.

Kinematic stability conditions (Eqs. 22-23), reported at each sample as worst-case margins
over all closure-consistent unit joint errors q_e (so they do not depend on the current
error): with Q the map q_e -> q_es (Q = (SJ)^+ S J modified, J^+ S J original) and
P_s = (SJ)^+ (SJ),
    cond22a = min eig sym(P_s Q),  cond22b = min eig sym((I - P_s) Q),  cond23 = 1 - ||Q||_2,
each >= 0 when the condition holds for every q_e. For the modified scheme Q = P_s, so all
three are 0 (satisfied, with equality in the directions the loop leaves alone).
"""
from __future__ import annotations

import ctypes
import math
import struct
from dataclasses import dataclass, field, replace
from operator import mul
from typing import Optional

import numpy as np

from ..common import kinematics as kin
from ..common import clib
from ..common.geometry import BeamData, Geometry, Task
from . import estimators as est
from .reference import Profile, default_force_profile, default_position_profile

__all__ = ["ControllerParams", "HybridControlLaw", "SCHEMES", "scheme_maps", "model_kinematics",
           "stability_margins", "model_seg"]

SCHEMES = ("modified", "original")


def model_seg(geom: Geometry) -> np.ndarray:
    """The controller's beam: two equal sub-links (one spring at mid-length, n_s = 1)."""
    return np.array([0.5 * geom.L10, 0.5 * geom.L10])


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the hybrid controller (SI units). Gains are scalar, see the module doc.

    Defaults: tuned on the plant of fmus/plant for the rigid 30 s experiment.
    """

    geom: Geometry = field(default_factory=Geometry.default)   # nominal geometry
    beam: BeamData = field(default_factory=BeamData)           # nominal beam (E I for Eq. 27)
    Ts: float = 0.002              # sample period [s]
    surface_angle: float = 0.0     # angle of the surface tangent t to the base x axis [rad]
    scheme: str = "modified"       # "modified" (Eqs. 24-25) or "original" (Eq. 19)
    # position loop, on the selected joint error q_es [rad]
    kp_p: float = 4.0             # [N.m/rad]
    kd_p: float = 0.05             # [N.m.s/rad]
    ki_p: float = 30.0            # [N.m/(rad.s)]
    # force loop, on lambda_e [N] through (S_perp J)^T
    kp_f: float = 1.0              # [1]
    ki_f: float = 10.0             # [1/s]
    kd_f: float = 0.5              # damping of the tip velocity into the surface [N.s/m]
    force_feedforward: float = 1.0  # weight of the desired force fed forward [1]
    force_min: float = 0.01        # contact-keeping preload: the force loop's floor [N]
    # uncontrolled directions (choice (b))
    k_zeta: float = 2.0            # orientation hold stiffness [N.m/rad]
    d_zeta: float = 0.1            # orientation hold damping [N.m.s/rad]
    zeta_ref: float = float("nan")  # orientation to hold [rad]; NaN: the first sample's
    kd_joint: float = 0.02         # joint-space damping [N.m.s/rad]
    # tip estimate: axial foreshortening correction, times L v^2 (choice (d)); 0: the paper's
    foreshortening: float = 0.4    # one-spring estimate alone [1]
    # estimation and limits
    observer_bandwidth: float = 100.0  # high-gain observer 1/eps [rad/s] (see the module doc)
    tau_max: float = 0.5           # torque limit per motor [N.m] (uniform scaling)
    int_x_max: float = 0.01        # anti-windup clamp of int e_x [m.s]
    int_f_max: float = 1.0         # anti-windup clamp of int lambda_e [N.s]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.force_min) and self.force_min >= 0.0):
            raise ValueError(f"controller parameter force_min = {self.force_min!r} N must be "
                             f"finite and >= 0")
        for name in ("Ts", "observer_bandwidth", "tau_max", "int_x_max", "int_f_max"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"controller parameter {name} = {v!r} must be a positive "
                                 f"finite number")
        for name in ("kp_p", "kd_p", "ki_p", "kp_f", "ki_f", "kd_f", "force_feedforward", "k_zeta",
                     "d_zeta", "kd_joint", "foreshortening"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"controller gain {name} = {v!r} must be finite and >= 0 "
                                 f"(a negative gain turns the loop's feedback positive)")
        if not math.isfinite(self.surface_angle):
            raise ValueError(f"controller parameter surface_angle = {self.surface_angle!r} "
                             f"must be finite")
        if self.scheme not in SCHEMES:
            raise ValueError(f"controller parameter scheme = {self.scheme!r} must be one of "
                             f"{SCHEMES}")

    @property
    def seg(self) -> np.ndarray:
        return model_seg(self.geom)

    @property
    def tangent(self) -> np.ndarray:
        return np.array([math.cos(self.surface_angle), math.sin(self.surface_angle)])

    @property
    def normal(self) -> np.ndarray:
        """Outward surface normal n (out of the surface, towards the tool)."""
        return np.array([-math.sin(self.surface_angle), math.cos(self.surface_angle)])

    def with_(self, **kw) -> "ControllerParams":
        return replace(self, **kw)


def _task_jacobian(p: ControllerParams, J: np.ndarray) -> np.ndarray:
    """J_t (2 x 5): rows t^T J (position) and -n^T J (force, into the surface)."""
    return np.vstack((p.tangent @ J, -p.normal @ J))


def scheme_maps(J_t: np.ndarray, scheme: str):
    """(Gp, P_s, Jp): Gp maps the task error (2,) to q_es (5,); P_s = (SJ)^+ (SJ); Jp = J^+.

    Modified (Eq. 24): Gp = (S J)^+ S. Original (Eq. 19 with J^-1 -> J^+): Gp = J^+ S.
    """
    S = np.diag([1.0, 0.0])
    SJ = S @ J_t
    SJp = np.linalg.pinv(SJ)
    Jp = np.linalg.pinv(J_t)
    Gp = SJp @ S if scheme == "modified" else Jp @ S
    return Gp, SJp @ SJ, Jp


def stability_margins(J_t: np.ndarray, scheme: str, a_full: Optional[np.ndarray] = None):
    """Worst-case margins (cond22a, cond22b, cond23) of Eqs. 22-23 (module docstring).

    q_e ranges over the unit vectors orthogonal to ``a_full`` (the closure direction in q
    space; all of R^5 if None).
    """
    Gp, P_s, _ = scheme_maps(J_t, scheme)
    Q = Gp @ J_t                     # q_e -> q_es (S J q_e = S p_e)
    n = Q.shape[0]
    if a_full is not None and np.any(a_full):
        # orthonormal basis of the admissible joint errors
        u = a_full / np.linalg.norm(a_full)
        B = np.linalg.svd(np.eye(n) - np.outer(u, u))[0][:, : n - 1]
    else:
        B = np.eye(n)
    def min_sym(Mx):
        Mr = B.T @ Mx @ B
        return float(np.linalg.eigvalsh(0.5 * (Mr + Mr.T))[0])
    c22a = min_sym(P_s @ Q)
    c22b = min_sym((np.eye(n) - P_s) @ Q)
    c23 = 1.0 - float(np.linalg.norm(Q @ B, 2))
    return c22a, c22b, c23


#: the C twin of HybridControlLaw's sample (fmus/common/clib.py builds and loads it)
C_SOURCE = "controller/csrc/hybrid_law.c"
#: sample outputs after the four torques, in the order of the C code's output block
SAMPLE_OUTPUTS = ("x_des", "x_est", "force_des", "force_est", "deflection_est",
                  "chord_angle_est", "zeta_est", "normal_position_est", "cond22a", "cond22b",
                  "cond23")
# layouts shared with csrc/hybrid_law.c (checked against hc_layout at load)
_P_FIELDS = ("L0", "L1", "L4", "L10", "psi", "EI", "Ts", "tx", "ty", "nx", "ny", "scheme",
             "kp_p", "kd_p", "ki_p", "kp_f", "ki_f", "kd_f", "force_feedforward", "force_min",
             "foreshortening", "k_zeta", "d_zeta", "kd_joint", "tau_max", "int_x_max",
             "int_f_max", "alpha", "beta_Ts", "x_profile", "f_profile")
_X_SIZE = 12    # started, theta_hat[4], omega_hat[4], int_x, int_f, zeta_ref
_IO_SIZE = 32   # inputs t, theta[4], ft[6], use_x_ref, x_ref, use_f_ref, f_ref; outputs at 16
_IO_OUT = 16
_BLEND_CODES = {"quintic": 0.0, "cosine": 1.0, "linear": 2.0}
_IN = struct.Struct("11d")       # t, theta, ft
_REFS = struct.Struct("4d")      # use_x_ref, x_ref, use_f_ref, f_ref
_OUT = struct.Struct("16d")


def _c_sample():
    """hc_sample(P, X, IO) -> int from the C library, or None (no compiler, disabled...).
    Called through a PYFUNCTYPE prototype: the GIL is kept (the call is ~1 us, releasing and
    taking the GIL back would cost a fair part of that) and ctypes arrays pass as pointers."""
    lib = clib.load(C_SOURCE)
    if lib is None:
        return None
    try:
        layout = lib.hc_layout
        layout.restype, layout.argtypes = ctypes.c_int, [ctypes.c_int]
        if (layout(0), layout(1), layout(2)) != (len(_P_FIELDS), _X_SIZE, _IO_SIZE):
            return None  # a library of another layout: never guess
        addr = ctypes.cast(lib.hc_sample, ctypes.c_void_p).value
        return ctypes.PYFUNCTYPE(ctypes.c_int)(addr)
    except (AttributeError, OSError):
        return None


class HybridControlLaw:
    """The sampled controller: observer, estimators, references and the hybrid law.

    ``sample(t, theta, ft)`` runs one sample period's computation and returns the outputs
    (dict); ``sample_values`` is the same for the FMU's hot path (a flat tuple).
    Internal state (observer, integrators, orientation reference) lives in one array of
    doubles shared with the C code; ``get_state()`` / ``set_state()`` give and take it as a
    dict of floats and lists for FMU state save and restore (the same dict with or without
    the C code).

    The C code (csrc/hybrid_law.c, through fmus.common.clib) runs the sample when it is
    available and both profiles are ``Profile`` objects; ``c_code=False`` forces the Python
    code, which is the reference (``_sample_python``; tests/fmus/controller/test_controller_c_law.py holds
    the two equal to round-off).
    """

    def __init__(self, params: ControllerParams, x_profile: Optional[Profile] = None,
                 f_profile: Optional[Profile] = None, duration: float = 30.0,
                 c_code: Optional[bool] = None):
        self.p = params
        task = Task.default()
        self.gains = est.observer_gains(params.observer_bandwidth, params.Ts)
        self._t = tuple(float(x) for x in params.tangent)
        self._n = tuple(float(x) for x in params.normal)
        self._EI = float(params.beam.EI)
        self._want_c = c_code is not False
        self._x = (ctypes.c_double * _X_SIZE)()
        self._io = (ctypes.c_double * _IO_SIZE)()
        self._P = None
        self._c_sample = None
        self._x_profile = x_profile or default_position_profile(task.T0[0], task.stroke,
                                                                duration)
        self._f_profile = f_profile or default_force_profile(task.force_max, duration)
        self._pack()
        self.reset()

    # the profiles are packed for the C code: replacing one repacks
    @property
    def x_profile(self):
        return self._x_profile

    @x_profile.setter
    def x_profile(self, prof):
        self._x_profile = prof
        self._pack()

    @property
    def f_profile(self):
        return self._f_profile

    @f_profile.setter
    def f_profile(self, prof):
        self._f_profile = prof
        self._pack()

    @property
    def in_c(self) -> bool:
        """Does sample() run the C code?"""
        return self._c_sample is not None

    def _pack(self) -> None:
        self._c_sample = None
        profs = (self._x_profile, self._f_profile)
        if not self._want_c or not all(type(q) is Profile for q in profs):
            return
        fn = _c_sample()
        if fn is None:
            return
        p, g = self.p, self.gains
        vals = dict(L0=p.geom.L0, L1=p.geom.L1, L4=p.geom.L4, L10=p.geom.L10, psi=p.geom.psi,
                    EI=self._EI, Ts=p.Ts, tx=self._t[0], ty=self._t[1], nx=self._n[0],
                    ny=self._n[1], scheme=float(p.scheme != "modified"),
                    alpha=g.alpha, beta_Ts=g.beta / g.Ts,
                    **{k: getattr(p, k) for k in _P_FIELDS[12:27]})
        data = [float(vals[k]) for k in _P_FIELDS[:-2]] + [0.0, 0.0]
        for i, q in enumerate(profs):
            data[len(_P_FIELDS) - 2 + i] = float(len(data))  # offset of the profile in P
            data += [float(len(q.times)), _BLEND_CODES[q.blend], *q.times, *q.values]
        self._P = (ctypes.c_double * len(data))(*data)
        self._c_sample = fn

    def reset(self) -> None:
        x = self._x
        x[:] = [0.0] * _X_SIZE
        x[11] = float(self.p.zeta_ref)

    def get_state(self) -> dict:
        x = self._x
        return dict(started=bool(x[0]), theta_hat=x[1:5], omega_hat=x[5:9], int_x=x[9],
                    int_f=x[10], zeta_ref=x[11])

    def set_state(self, s: dict) -> None:
        th, om = [float(v) for v in s["theta_hat"]], [float(v) for v in s["omega_hat"]]
        if len(th) != 4 or len(om) != 4:
            raise ValueError(f"controller state: theta_hat and omega_hat need 4 values, got "
                             f"{len(th)} and {len(om)}")
        self._x[:] = [float(bool(s["started"])), *th, *om, float(s["int_x"]),
                      float(s["int_f"]), float(s["zeta_ref"])]

    @property
    def state(self) -> dict:
        """A copy of the internal state (see get_state); set it with set_state."""
        return self.get_state()

    # ------------------------------------------------------------------ pieces
    def references(self, t: float, x_ref=None, f_ref=None):
        """(x_d, xdot_d, F_d) at time t; external values replace the generator's if given
        (an external position reference has no velocity feedforward)."""
        if x_ref is None:
            x_d, xd_d = self.x_profile(t)
        else:
            x_d, xd_d = float(x_ref), 0.0
        F_d = self.f_profile(t)[0] if f_ref is None else float(f_ref)
        return x_d, xd_d, max(F_d, self.p.force_min)

    def estimate(self, theta, ft) -> dict:
        """Static estimates from one reading: deflection (Eqs. 27-28), normal force (Eq. 32,
        consistent form), and the one-spring model's kinematics (``model_kinematics``)."""
        p = self.p
        v, delta1 = est.deflection_from_moment(float(ft[3]), p.geom.L10, self._EI)
        k = model_kinematics(p.geom, theta, delta1)
        # sensor force to base axes (estimators.tip_force_from_sensor, inlined), then F . n
        c, s = math.cos(k.zeta), math.sin(k.zeta)
        fy, fz = float(ft[1]), float(ft[2])
        n = self._n
        k.v, k.delta1 = v, delta1
        k.F_n = (s * fy + c * fz) * n[0] + (-c * fy + s * fz) * n[1]
        # foreshortening correction of the tip estimate (choice (d), module docstring)
        ds = p.foreshortening * p.geom.L10 * v * v
        k.T = (k.T[0] + ds * c, k.T[1] + ds * s)
        return k

    # ------------------------------------------------------------------ the sample
    def sample(self, t: float, theta_meas, ft, x_ref=None, f_ref=None) -> dict:
        """One sample: read (theta, ft) at time t, return the outputs (torques held until
        the next sample): tau (list of 4), the SAMPLE_OUTPUTS and saturated (bool)."""
        v = self.sample_values(t, (*theta_meas, *ft), x_ref, f_ref)
        out = dict(zip(SAMPLE_OUTPUTS, v[4:15]))
        out["tau"] = list(v[:4])
        out["saturated"] = bool(v[15])
        return out

    def sample_values(self, t: float, readings, x_ref=None, f_ref=None) -> tuple:
        """sample() for the FMU's hot path: ``readings`` = theta1..4, ft_fx..ft_mz (10
        values); returns the flat tuple (tau1..tau4, *SAMPLE_OUTPUTS, saturated as 0/1)."""
        fn = self._c_sample
        if fn is None:
            return self._sample_python(t, readings, x_ref, f_ref)
        io = self._io
        _IN.pack_into(io, 0, t, *readings)
        if x_ref is not None or f_ref is not None or io[11] or io[13]:
            _REFS.pack_into(io, 88, x_ref is not None, 0.0 if x_ref is None else x_ref,
                            f_ref is not None, 0.0 if f_ref is None else f_ref)
        if fn(self._P, self._x, io):
            self._raise_not_finite(readings)
        return _OUT.unpack_from(io, 8 * _IO_OUT)

    @staticmethod
    def _raise_not_finite(readings):
        th, ft = [float(x) for x in readings[:4]], [float(x) for x in readings[4:]]
        raise ValueError(f"controller inputs must be finite: theta = {th}, ft = {ft}")

    def _sample_python(self, t: float, readings, x_ref=None, f_ref=None) -> tuple:
        """The reference implementation of one sample (csrc/hybrid_law.c is its twin, and
        must follow any change here). Scalar closed forms throughout (every 2 ms)."""
        p, x = self.p, self._x
        th = [float(v) for v in readings[:4]]
        ft = [float(v) for v in readings[4:10]]
        if len(th) != 4 or len(ft) != 6:
            raise ValueError(f"controller readings: need 4 angles and 6 sensor values, got "
                             f"{len(readings)} values")
        if not all(map(math.isfinite, th + ft)):
            self._raise_not_finite(readings)
        started = bool(x[0])
        # joint velocities: discrete high-gain observer on the encoder angles
        if not started:
            th_hat, om_hat = list(th), [0.0, 0.0, 0.0, 0.0]
        else:
            g = self.gains
            al, be = g.alpha, g.beta / g.Ts
            th_hat, om_hat = [], []
            for i in range(4):
                pred = x[1 + i] + g.Ts * x[5 + i]
                innov = th[i] - pred
                th_hat.append(pred + al * innov)
                om_hat.append(x[5 + i] + be * innov)
        k = self.estimate(th, ft)
        if not started and not math.isfinite(x[11]):
            x[11] = k.zeta
        zeta_ref = x[11]
        x_d, xd_d, F_d = self.references(t, x_ref, f_ref)

        tx, ty = self._t
        nx, ny = self._n
        # task rows of the closure-consistent J (Eq. 8): position t^T J, force -n^T J
        rx = [tx * k.Jx[i] + ty * k.Jy[i] for i in range(5)]
        rf = [-(nx * k.Jx[i] + ny * k.Jy[i]) for i in range(5)]
        om5 = om_hat + [0.0]          # the deflection rate is left out (noisy, slow)
        x_est = tx * k.T[0] + ty * k.T[1]
        e_x = x_d - x_est
        ed_x = xd_d - _dot(rx, om5)
        v_f = _dot(rf, om5)           # tip velocity into the surface
        lam_e = F_d - k.F_n
        # q_es direction per unit position error: (S J)^+ e1 (Eq. 24) or J^+ e1 (Eq. 19)
        rr = _dot(rx, rx)
        if p.scheme == "modified":
            c = [r / rr for r in rx]
        else:
            ff_, xf = _dot(rf, rf), _dot(rx, rf)
            det = rr * ff_ - xf * xf
            c = [(rx[i] * ff_ - rf[i] * xf) / det for i in range(5)]
        # Eqs. 22-23, worst case over unit admissible joint errors (module docstring)
        rc = _dot(rx, c)
        w = [c[i] - rx[i] * rc / rr for i in range(5)]
        cond22a = min(0.0, rc)
        cond22b = -0.5 * math.sqrt(_dot(w, w) * rr)
        cond23 = 1.0 - math.sqrt(_dot(c, c) * rr)

        # (b) orientation hold along n_zeta (null space of J) and joint damping
        zeta_dot = _dot(k.dphi, om_hat)
        m_zeta = p.k_zeta * _wrap(zeta_ref - k.zeta) - p.d_zeta * zeta_dot
        nz = k.n_zeta
        gz = m_zeta / _dot(nz, nz)
        tau_hold = [nz[i] * gz - p.kd_joint * om_hat[i] for i in range(4)]
        a = k.a
        aa = _dot(a, a)

        def law(int_x, int_f):
            u_p = p.kp_p * e_x + p.kd_p * ed_x + p.ki_p * int_x            # Eq. 21, position
            lam = (p.force_feedforward * F_d + p.kp_f * lam_e + p.ki_f * int_f
                   - p.kd_f * v_f)                                          # Eq. 21, force
            # (c) theta rows only; eta_p = eta_f = 0
            tau = [c[i] * u_p + rf[i] * lam + tau_hold[i] for i in range(4)]
            ta = _dot(a, tau) / aa                                          # (a) remove a
            return [tau[i] - a[i] * ta for i in range(4)]

        int_x = min(max(x[9] + e_x * p.Ts, -p.int_x_max), p.int_x_max)
        int_f = min(max(x[10] + lam_e * p.Ts, -p.int_f_max), p.int_f_max)
        tau = law(int_x, int_f)
        peak = max(map(abs, tau))
        saturated = peak > p.tau_max
        if saturated:
            # anti-windup: conditional integration (keep the old integrals), then scale the
            # whole vector so that its direction, and so the decoupling, is kept
            int_x, int_f = x[9], x[10]
            tau = law(int_x, int_f)
            peak = max(map(abs, tau))
            if peak > p.tau_max:
                tau = [v * (p.tau_max / peak) for v in tau]
        x[0:11] = [1.0, *th_hat, *om_hat, int_x, int_f]
        return (*tau, x_d, x_est, F_d, k.F_n, k.delta1, k.v, k.zeta,
                nx * k.T[0] + ny * k.T[1], cond22a, cond22b, cond23, float(saturated))


class ModelKinematics:
    """The one-spring model at one configuration (plain floats; see ``model_kinematics``)."""

    __slots__ = ("T", "zeta", "Jx", "Jy", "a", "dphi", "n_zeta", "P", "v", "delta1", "F_n")


def model_kinematics(geom: Geometry, theta, delta1: float) -> ModelKinematics:
    """Closed-form kinematics of the controller's model (two sub-links L/2, one spring).

    Same definitions as fmus.common.kinematics (tested against it), in scalar form for the
    2 ms sample: tip T, zeta = phi9 + psi, the closure-consistent J = [Jx; Jy] (2 x 5, q =
    [theta, delta1]), the closure gradient a = dPhi/dtheta, dzeta/dtheta and n_zeta, the joint
    rates that turn zeta by one unit with the tip (and delta1) fixed.
    """
    t1, t2, t3, t4 = (float(x) for x in theta)
    L1, L4, h = geom.L1, geom.L4, 0.5 * geom.L10
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    c3, s3, c4, s4 = math.cos(t3), math.sin(t3), math.cos(t4), math.sin(t4)
    Nx = 0.5 * geom.L0 + L1 * c1 + L4 * c2
    Ny = L1 * s1 + L4 * s2
    Mx = -0.5 * geom.L0 + L1 * c3 + L4 * c4
    My = L1 * s3 + L4 * s4
    dx, dy = Nx - Mx, Ny - My
    d2 = dx * dx + dy * dy
    Px, Py = 0.5 * (Nx + Mx), 0.5 * (Ny + My)
    zeta = math.atan2(dy, dx) + geom.psi
    cz, sz = math.cos(zeta), math.sin(zeta)
    czd, szd = math.cos(zeta + delta1), math.sin(zeta + delta1)
    Tx = Px + h * (cz + czd)
    Ty = Py + h * (sz + szd)
    # columns of dN/dtheta (theta1, theta2) and dM/dtheta (theta3, theta4)
    cols = ((L1 * -s1, L1 * c1, 1.0), (L4 * -s2, L4 * c2, 1.0),
            (L1 * -s3, L1 * c3, -1.0), (L4 * -s4, L4 * c4, -1.0))
    a, dphi, Jx, Jy = [], [], [], []
    rx, ry = Tx - Px, Ty - Py
    for ex, ey, sg in cols:
        # closure gradient: d|N - M|^2 = 2 d . (dN - dM); coupler angle: (d x dd) / |d|^2
        a.append(2.0 * sg * (dx * ex + dy * ey))
        dp = sg * (dx * ey - dy * ex) / d2
        dphi.append(dp)
        # dT/dtheta = dP/dtheta + perp(T - P) dphi9/dtheta, dP = (dN + dM) / 2
        Jx.append(0.5 * ex - ry * dp)
        Jy.append(0.5 * ey + rx * dp)
    aa = _dot(a, a)
    ja_x = _dot(Jx, a) / aa
    ja_y = _dot(Jy, a) / aa
    Jx = [Jx[i] - ja_x * a[i] for i in range(4)] + [-h * szd]   # J P_A; dT/ddelta1
    Jy = [Jy[i] - ja_y * a[i] for i in range(4)] + [h * czd]
    # n_zeta: Ndot = zetadot perp(N - T), Mdot = zetadot perp(M - T), each arm's 2x2 solved
    nz = []
    for (e1x, e1y, _), (e2x, e2y, _), (px, py) in (
            (cols[0], cols[1], (Nx - Tx, Ny - Ty)), (cols[2], cols[3], (Mx - Tx, My - Ty))):
        bx, by = -py, px
        det = e1x * e2y - e2x * e1y
        nz += [(bx * e2y - e2x * by) / det, (e1x * by - bx * e1y) / det]
    k = ModelKinematics()
    k.T, k.zeta, k.Jx, k.Jy, k.a, k.dphi, k.n_zeta, k.P = (
        (Tx, Ty), zeta, Jx, Jy, a, dphi, nz, (Px, Py))
    return k


def _dot(u, v) -> float:
    return sum(map(mul, u, v))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
