"""Kinematics of the closed-chain manipulator with a flexible last link: the one home.

Used by the plant, the controller (with its own one-spring model), the design tool and the
monolithic reference. Frames and symbols are those of :mod:`fmus.common.geometry`.

Generalised coordinates q = [theta1, theta2, theta3, theta4, delta_1 .. delta_ns]: absolute
link angles of the two arms (Eqs. 5-6) and the deflections of the n_s virtual springs of the
beam. The four angles are tied by the closure Phi(theta) = |N - M|^2 - L9^2 = 0 (Eq. 7).

Departures from the printed equations (docs/paper.md), checked in tests/fmus/common/test_kinematics.py:
- Eqs. 2-3 as printed sum half sub-link lengths with absolute angles, which puts the
  undeflected tip at L_sl (n_s + 1) / 2 from P instead of L. Here the beam is a chain of
  sub-links of lengths ``seg`` (summing to L10) and sub-link k points along
  zeta + delta_1 + ... + delta_k (cumulative spring angles), so the undeflected tip is at L10.
- Eq. 4's alpha, beta are 2 x_P and L0 + 2 y_P, not an orientation. zeta is defined from the
  direction of L9, to which L10 is clamped at the fixed angle psi: zeta = atan2(N - M) + psi.

All functions broadcast over leading axes: theta has shape (..., 4), delta (..., n_s).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .geometry import Geometry

#: Elbow branches (sign of the elbow offset from the line base -> arm end) for the right and
#: left arms: the right elbow lies clockwise of A -> N, the left one counter-clockwise of
#: A' -> M, i.e. both elbows point outwards, away from the mechanism's centre line.
ELBOWS_OUT = (-1, 1)


class UnreachablePose(ValueError):
    """A tip pose that the closed chain cannot reach."""


class ArmPoints(NamedTuple):
    """Joint positions [m], each of shape (..., 2)."""

    A: np.ndarray  # right base joint
    B: np.ndarray  # right elbow
    N: np.ndarray  # right arm end, coupler end
    Ap: np.ndarray  # left base joint A'
    Bp: np.ndarray  # left elbow B'
    M: np.ndarray  # left arm end, coupler end


def _unit(angle: np.ndarray) -> np.ndarray:
    return np.stack((np.cos(angle), np.sin(angle)), axis=-1)


def _perp(v: np.ndarray) -> np.ndarray:
    """Rotate a planar vector by +90 deg: d/dphi of R(phi) r is perp(R(phi) r)."""
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)


def arm_points(geom: Geometry, theta) -> ArmPoints:
    """Joint positions of both arms, Eqs. 5-6."""
    theta = np.asarray(theta, dtype=float)
    u = _unit(theta)  # (..., 4, 2)
    zero = np.zeros(theta.shape[:-1])
    A = np.stack((zero + 0.5 * geom.L0, zero), axis=-1)
    Ap = np.stack((zero - 0.5 * geom.L0, zero), axis=-1)
    B = A + geom.L1 * u[..., 0, :]
    N = B + geom.L4 * u[..., 1, :]
    Bp = Ap + geom.L1 * u[..., 2, :]
    M = Bp + geom.L4 * u[..., 3, :]
    return ArmPoints(A, B, N, Ap, Bp, M)


def _arm_end_jacobians(geom: Geometry, theta: np.ndarray):
    """dN/dtheta (..., 2, 4) and dM/dtheta (..., 2, 4)."""
    du = _perp(_unit(theta))  # d(unit)/dtheta, (..., 4, 2)
    shape = theta.shape[:-1] + (2, 4)
    dN = np.zeros(shape)
    dM = np.zeros(shape)
    dN[..., :, 0] = geom.L1 * du[..., 0, :]
    dN[..., :, 1] = geom.L4 * du[..., 1, :]
    dM[..., :, 2] = geom.L1 * du[..., 2, :]
    dM[..., :, 3] = geom.L4 * du[..., 3, :]
    return dN, dM


def closure(geom: Geometry, theta) -> np.ndarray:
    """Closure residual Phi = |N - M|^2 - L9^2 [m^2] (Eq. 7); zero on the constraint."""
    p = arm_points(geom, theta)
    d = p.N - p.M
    return np.sum(d * d, axis=-1) - geom.L9**2


def closure_error(geom: Geometry, theta) -> np.ndarray:
    """Closure violation as a length, |N - M| - L9 [m]."""
    p = arm_points(geom, theta)
    return np.linalg.norm(p.N - p.M, axis=-1) - geom.L9


def closure_jacobian(geom: Geometry, theta) -> np.ndarray:
    """A = dPhi/dtheta, shape (..., 4): the constraint Jacobian of Eqs. 13-15 for theta."""
    theta = np.asarray(theta, dtype=float)
    p = arm_points(geom, theta)
    d = p.N - p.M
    dN, dM = _arm_end_jacobians(geom, theta)
    return 2.0 * np.einsum("...i,...ij->...j", d, dN - dM)


def coupler_pose(geom: Geometry, theta):
    """(x_P, y_P, phi9): the middle of L9 and the angle of M -> N [m, m, rad]."""
    p = arm_points(geom, theta)
    P = 0.5 * (p.M + p.N)
    d = p.N - p.M
    return P[..., 0], P[..., 1], np.arctan2(d[..., 1], d[..., 0])


def zeta(geom: Geometry, theta) -> np.ndarray:
    """Orientation of the undeflected beam, zeta = phi9 + psi [rad] (replaces Eq. 4)."""
    return coupler_pose(geom, theta)[2] + geom.psi


def beam_angles(zeta_, delta) -> np.ndarray:
    """Absolute angles of the n_s + 1 sub-links: zeta + cumulative spring angles, (..., n_s+1)."""
    delta = np.asarray(delta, dtype=float)
    zeta_ = np.asarray(zeta_, dtype=float)
    cum = np.concatenate((np.zeros(delta.shape[:-1] + (1,)), np.cumsum(delta, axis=-1)), axis=-1)
    return zeta_[..., None] + cum


def beam_points(geom: Geometry, theta, delta, seg) -> np.ndarray:
    """Positions of P, the n_s springs and the tip T along the beam, shape (..., n_s + 2, 2).

    ``seg`` holds the n_s + 1 sub-link lengths from P to T (they sum to L10).
    """
    seg = np.asarray(seg, dtype=float)
    xP, yP, phi9 = coupler_pose(geom, theta)
    phi = beam_angles(phi9 + geom.psi, delta)
    steps = seg[..., None] * _unit(phi)  # (..., n_s+1, 2)
    P = np.stack((xP, yP), axis=-1)[..., None, :]
    return np.concatenate((P, P + np.cumsum(steps, axis=-2)), axis=-2)


def tip_position(geom: Geometry, theta, delta, seg) -> np.ndarray:
    """Tip T [m], shape (..., 2) (replaces Eqs. 2-3, see the module docstring)."""
    return beam_points(geom, theta, delta, seg)[..., -1, :]


def coupler_jacobian(geom: Geometry, theta):
    """dP/dtheta (..., 2, 4) and dphi9/dtheta (..., 4) of the coupler."""
    theta = np.asarray(theta, dtype=float)
    p = arm_points(geom, theta)
    dN, dM = _arm_end_jacobians(geom, theta)
    d = p.N - p.M
    dd = dN - dM
    dphi = (d[..., 0, None] * dd[..., 1, :] - d[..., 1, None] * dd[..., 0, :]) / np.sum(d * d, axis=-1)[..., None]
    return 0.5 * (dN + dM), dphi


def tip_jacobian(geom: Geometry, theta, delta, seg) -> np.ndarray:
    """J = dT/dq, shape (..., 2, 4 + n_s), q = [theta, delta] (Eq. 8 without the closure).

    d T / d zeta = perp(T - P); d T / d delta_j = perp(T - spring_j), since every sub-link
    beyond spring j turns with delta_j.
    """
    pts = beam_points(geom, theta, delta, seg)
    T = pts[..., -1, :]
    dP, dphi = coupler_jacobian(geom, theta)
    J_theta = dP + _perp(T - pts[..., 0, :])[..., :, None] * dphi[..., None, :]
    J_delta = np.swapaxes(_perp(T[..., None, :] - pts[..., 1:-1, :]), -1, -2)
    return np.concatenate((J_theta, J_delta), axis=-1)


def closure_projector(geom: Geometry, theta, n_s: int) -> np.ndarray:
    """Orthogonal projector onto closure-consistent velocities, (..., 4+n_s, 4+n_s).

    qdot is admissible when A qdot = 0 with A = [dPhi/dtheta, 0]; P_A = I - a a^T / (a^T a).
    """
    a = np.asarray(closure_jacobian(geom, theta))
    a_full = np.concatenate((a, np.zeros(a.shape[:-1] + (n_s,))), axis=-1)
    eye = np.eye(4 + n_s)
    return eye - a_full[..., :, None] * a_full[..., None, :] / np.sum(a_full * a_full, axis=-1)[..., None, None]


def constrained_tip_jacobian(geom: Geometry, theta, delta, seg) -> np.ndarray:
    """Tip Jacobian restricted to closure-consistent velocities: J P_A, (..., 2, 4 + n_s).

    Equal to ``tip_jacobian`` on any admissible qdot, and blind to the one direction the
    closure forbids, so that pseudo-inverses of it (Eq. 24) produce admissible joint errors.
    """
    delta = np.asarray(delta, dtype=float)
    J = tip_jacobian(geom, theta, delta, seg)
    return J @ closure_projector(geom, theta, delta.shape[-1])


def pose_jacobian(geom: Geometry, theta, seg=None, delta=None) -> np.ndarray:
    """d(x_T, y_T, zeta)/dtheta of the (undeflected unless ``delta``) tool, (..., 3, 4)."""
    theta = np.asarray(theta, dtype=float)
    if seg is None:
        seg = np.array([geom.L10])
    seg = np.asarray(seg, dtype=float)
    if delta is None:
        delta = np.zeros(theta.shape[:-1] + (seg.shape[-1] - 1,))
    J = tip_jacobian(geom, theta, delta, seg)[..., :4]
    _, dphi = coupler_jacobian(geom, theta)
    return np.concatenate((J, dphi[..., None, :]), axis=-2)


def inverse_pose_jacobian(geom: Geometry, theta, seg=None, delta=None) -> np.ndarray:
    """G with thetadot = G (xdot_T, ydot_T, zetadot) for the rigid mechanism, (..., 4, 3).

    Closed form, one 2R arm at a time: N and M are points of the coupler-beam body, so
    Ndot = Tdot + zetadot perp(N - T), and each arm's 2x2 Jacobian is inverted (it is singular
    only where that arm is stretched or folded, L1 L4 sin(theta2 - theta1) = 0).
    """
    theta = np.asarray(theta, dtype=float)
    if seg is None:
        seg = np.array([geom.L10])
    seg = np.asarray(seg, dtype=float)
    if delta is None:
        delta = np.zeros(theta.shape[:-1] + (seg.shape[-1] - 1,))
    p = arm_points(geom, theta)
    T = tip_position(geom, theta, delta, seg)
    dN, dM = _arm_end_jacobians(geom, theta)
    G = np.zeros(theta.shape[:-1] + (4, 3))
    for end, cols, D in ((p.N, slice(0, 2), dN), (p.M, slice(2, 4), dM)):
        # end velocity as a function of (Tdot, zetadot): [I2 | perp(end - T)]
        E = np.concatenate((np.broadcast_to(np.eye(2), T.shape[:-1] + (2, 2)),
                            _perp(end - T)[..., :, None]), axis=-1)
        G[..., cols, :] = np.linalg.solve(D[..., :, cols], E)
    return G


def _two_link_ik(base, target, L1: float, L4: float, elbow: int, arm: str):
    r = target - base
    d = float(np.hypot(r[0], r[1]))
    if not (abs(L1 - L4) < d < L1 + L4):
        raise UnreachablePose(
            f"{arm} arm cannot reach ({target[0]:.4f}, {target[1]:.4f}) m: its base is "
            f"{d:.4f} m away, but L1 = {L1:.4f} m and L4 = {L4:.4f} m reach only "
            f"{abs(L1 - L4):.4f} to {L1 + L4:.4f} m")
    cos_a = (L1 * L1 + d * d - L4 * L4) / (2.0 * L1 * d)
    # math.acos (libm) rather than np.arccos: numpy dispatches arccos to its own SIMD
    # routines on some CPUs (AVX512: 1 ulp from libm here), so the initial pose, and a
    # closed loop with quantised encoders after it, would differ between machines and from
    # the native FMUs' C (fmus/plant/native/plant.c)
    a = math.acos(min(max(float(cos_a), -1.0), 1.0))
    t_prox = float(np.arctan2(r[1], r[0])) + elbow * a
    elbow_pt = base + L1 * np.array([np.cos(t_prox), np.sin(t_prox)])
    e = target - elbow_pt
    return t_prox, float(np.arctan2(e[1], e[0]))


def inverse_kinematics(geom: Geometry, x_T: float, y_T: float, zeta_: float, seg=None, delta=None,
                       elbows=ELBOWS_OUT) -> np.ndarray:
    """theta (4,) that puts the tip at (x_T, y_T) with the undeflected beam along zeta_.

    With deflections ``delta`` the tip is the deflected one. Raises UnreachablePose with the
    arm and distances when the pose cannot be reached.
    """
    for name, v in (("x_T", x_T), ("y_T", y_T), ("zeta", zeta_)):
        if not np.isfinite(v):
            raise UnreachablePose(f"tip pose {name} must be finite, got {v!r}")
    seg = np.array([geom.L10]) if seg is None else np.asarray(seg, dtype=float)
    delta = np.zeros(seg.shape[-1] - 1) if delta is None else np.asarray(delta, dtype=float)
    phi = beam_angles(np.asarray(zeta_, dtype=float), delta)
    P = np.array([x_T, y_T], dtype=float) - np.sum(seg[:, None] * _unit(phi), axis=0)
    e9 = np.array([np.cos(zeta_ - geom.psi), np.sin(zeta_ - geom.psi)])
    N = P + 0.5 * geom.L9 * e9
    M = P - 0.5 * geom.L9 * e9
    t1, t2 = _two_link_ik(np.array([0.5 * geom.L0, 0.0]), N, geom.L1, geom.L4, elbows[0], "right")
    t3, t4 = _two_link_ik(np.array([-0.5 * geom.L0, 0.0]), M, geom.L1, geom.L4, elbows[1], "left")
    return np.array([t1, t2, t3, t4])


# ---------------------------------------------------------------------------------------------
# Body-level kinematics for the dynamics (plant, monolithic reference)
#
# The Lagrangian of the chain needs every body's centre-of-mass velocity and angular velocity
# as linear maps of qdot, and the velocity-product parts of their accelerations (Jdot qdot),
# so that  sum_b [m_b J_b^T (J_b qddot + Jdot_b qdot) + I_b Jw_b^T (Jw_b qddot + Jwdot_b qdot)]
# is the left-hand side of Lagrange's equations (planar bodies have no gyroscopic term).
# These are closed forms for ONE configuration (no broadcasting): they sit on the plant's hot
# path, so the four arm angles are handled as Python floats and the beam as short vectors.
# ---------------------------------------------------------------------------------------------

class BodyKinematics(NamedTuple):
    """Positions, Jacobians and velocity-product accelerations of the chain's points and bodies.

    Points (rows of ``pos``, ``Jx``, ``Jy``, ``ax``, ``ay``), n_p = n_s + 7:
      0, 1: centres of mass of the right arm's L1 and L4; 2, 3: the left arm's L1 and L4;
      4: P (middle of L9, centre of mass of the coupler with the sensor);
      5 .. 5 + n_s: centres of mass of the beam's sub-links 0 .. n_s (sub-link 0 is clamped at P);
      n_p - 1: the tip T.
    Bodies (rows of ``Jw``, ``alpha_b``; angles in ``angle``), n_b = n_s + 6: the four arm
    links (angles theta1..theta4), the coupler (phi9) and the n_s + 1 sub-links (zeta +
    cumulative deflections).

    pos (n_p, 2) [m]; Jx, Jy (n_p, n) with n = 4 + n_s: d(pos)/dq; ax, ay (n_p,) [m/s^2]: the
    velocity-product accelerations Jdot qdot; angle (n_b,) [rad], Jw (n_b, n), alpha_b (n_b,)
    [rad/s^2] likewise for the body angles. E = [Jx; Jy; Jw] (2 n_p + n_b, n) and
    bias = [ax; ay; alpha_b] are the same numbers stacked (Jx ... are views of them), the form
    the mass matrix M = E^T diag(m, m, I) E needs. phi = |N - M|^2 - L9^2 [m^2], ``a`` (n,)
    its gradient (zero on the delta columns), ``adot_qd`` = (d/dt a) . qdot [m^2/s^2];
    zeta [rad] the undeflected beam direction.
    """

    E: np.ndarray
    bias: np.ndarray
    rel: np.ndarray  # (2, n_s + 2): beam points (sub-link centres, tip) relative to P [m]
    P: tuple  # (x_P, y_P) [m]
    arm: tuple  # centres of mass of the four arm links, (x0, y0, x1, y1, ...) [m]
    alpha: np.ndarray  # sub-link angles (n_s + 1,)
    q: np.ndarray  # the configuration these were computed at
    phi9: float
    phi: float
    a: np.ndarray
    adot_qd: float
    zeta: float

    @property
    def n_pt(self) -> int:
        return self.rel.shape[1] + 5

    @property
    def pos(self) -> np.ndarray:
        """Point positions (n_p, 2) [m] in the order of the class docstring."""
        pos = np.empty((self.n_pt, 2))
        pos[:4] = np.reshape(self.arm, (4, 2))
        pos[4] = self.P
        pos[5:] = self.rel.T
        pos[5:] += self.P
        return pos

    @property
    def tip(self) -> np.ndarray:
        return np.array((self.P[0] + self.rel[0, -1], self.P[1] + self.rel[1, -1]))

    @property
    def J_tip(self) -> np.ndarray:
        """d(tip)/dq, (2, n)."""
        return self.E[[self.n_pt - 1, 2 * self.n_pt - 1]]

    @property
    def Jx(self) -> np.ndarray:
        return self.E[:self.n_pt]

    @property
    def Jy(self) -> np.ndarray:
        return self.E[self.n_pt:2 * self.n_pt]

    @property
    def Jw(self) -> np.ndarray:
        return self.E[2 * self.n_pt:]

    @property
    def ax(self) -> np.ndarray:
        return self.bias[:self.n_pt]

    @property
    def ay(self) -> np.ndarray:
        return self.bias[self.n_pt:2 * self.n_pt]

    @property
    def alpha_b(self) -> np.ndarray:
        return self.bias[2 * self.n_pt:]

    @property
    def angle(self) -> np.ndarray:
        """Body angles: theta1..theta4, phi9, then the sub-links."""
        return np.concatenate((self.q[:4], (self.phi9,), self.alpha))


_BEAM_STRUCT: dict = {}


def _beam_structure(n_s: int):
    """Constant arrays of the chain with n_s springs (cached):
    Ct (n_s + 1, n_s + 2): sub-link vectors -> sub-link centres (1 for the sub-links before,
    1/2 for its own) and the tip (last column, all ones), transposed for row-vector products;
    Ld (n_s + 1, n_s) = d(sub-link angle)/d(delta), strictly lower triangular ones;
    C3 (1, n_s + 2, n_s + 1) = Ct.T for broadcasting; E0 the constant entries of E."""
    s = _BEAM_STRUCT.get(n_s)
    if s is None:
        nb, n, npt = n_s + 1, n_s + 4, n_s + 7
        C = np.vstack((np.tril(np.ones((nb, nb)), -1) + 0.5 * np.eye(nb), np.ones((1, nb))))
        Ld = np.tril(np.ones((nb, n_s)), -1)
        E0 = np.zeros((2 * npt + n_s + 6, n))
        Jw = E0[2 * npt:]
        Jw[0, 0] = Jw[1, 1] = Jw[2, 2] = Jw[3, 3] = 1.0
        Jw[5:, 4:] = Ld
        # flat indices in E of the arm links' entries, in the order body_kinematics fills them
        rows_cols = ((0, 0), (npt, 0), (1, 0), (npt + 1, 0), (1, 1), (npt + 1, 1),
                     (2, 2), (npt + 2, 2), (3, 2), (npt + 3, 2), (3, 3), (npt + 3, 3))
        arm_idx = np.array([r * n + c for r, c in rows_cols])
        # both trig functions in one call: cos([alpha; alpha - pi/2]) = [cos alpha; sin alpha]
        Ld2 = np.vstack((Ld, Ld))
        off = np.concatenate((np.zeros(nb), np.full(nb, -0.5 * math.pi)))
        s = _BEAM_STRUCT[n_s] = (np.ascontiguousarray(C.T), Ld, C[None, :, :], E0, arm_idx,
                                 Ld2, off)
    return s


_PERP_SIGN = np.array(((-1.0,), (1.0,)))


def body_kinematics(geom: Geometry, q, qd, seg, arm_com=(0.5, 0.5)) -> BodyKinematics:
    """Body-level kinematics of the chain at one configuration (see :class:`BodyKinematics`).

    q, qd (n,) with n = 4 + n_s; ``seg`` the n_s + 1 sub-link lengths; ``arm_com`` the centre
    of mass positions of L1 (from A, A') and L4 (from B, B') as fractions of their lengths.

    The coupler angle is phi9 = atan2(N - M) as a function of all four theta (not only on the
    constraint), so the Lagrangian is defined on the whole configuration space and the closure
    enters through its multiplier alone: dphi9/dtheta = (d x dd/dtheta) / |d|^2 with d = N - M,
    and its velocity-product part is (d x d_b) / |d|^2 - 2 phi9dot (d . ddot) / |d|^2.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    n = q.shape[0]
    n_s = n - 4
    npt = n_s + 7
    Ct, Ld, C3, E0, arm_idx, Ld2, off = _beam_structure(n_s)
    t1, t2, t3, t4 = q[:4].tolist()
    w1, w2, w3, w4 = qd[:4].tolist()
    L1, L4, h0 = geom.L1, geom.L4, 0.5 * geom.L0
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    c3, s3, c4, s4 = math.cos(t3), math.sin(t3), math.cos(t4), math.sin(t4)
    f1, f4 = arm_com
    # joints (Eqs. 5-6)
    Bx, By = h0 + L1 * c1, L1 * s1
    Nx, Ny = Bx + L4 * c2, By + L4 * s2
    Bpx, Bpy = -h0 + L1 * c3, L1 * s3
    Mx, My = Bpx + L4 * c4, Bpy + L4 * s4
    dx, dy = Nx - Mx, Ny - My
    r2 = dx * dx + dy * dy
    # d(N - M)/dtheta, columns theta1..theta4, and dphi9/dtheta
    x1, x2, x3, x4 = -L1 * s1, -L4 * s2, L1 * s3, L4 * s4
    y1, y2, y3, y4 = L1 * c1, L4 * c2, -L1 * c3, -L4 * c4
    g1, g2 = (dx * y1 - dy * x1) / r2, (dx * y2 - dy * x2) / r2
    g3, g4 = (dx * y3 - dy * x3) / r2, (dx * y4 - dy * x4) / r2
    ddot_x = x1 * w1 + x2 * w2 + x3 * w3 + x4 * w4
    ddot_y = y1 * w1 + y2 * w2 + y3 * w3 + y4 * w4
    phi9d = g1 * w1 + g2 * w2 + g3 * w3 + g4 * w4
    # velocity-product (centripetal) accelerations of N, M
    v1, v2, v3, v4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    Nbx, Nby = -L1 * c1 * v1 - L4 * c2 * v2, -L1 * s1 * v1 - L4 * s2 * v2
    Mbx, Mby = -L1 * c3 * v3 - L4 * c4 * v4, -L1 * s3 * v3 - L4 * s4 * v4
    dbx, dby = Nbx - Mbx, Nby - Mby
    phi_b = (dx * dby - dy * dbx) / r2 - 2.0 * phi9d * (dx * ddot_x + dy * ddot_y) / r2
    phi = r2 - geom.L9 * geom.L9
    adot_qd = 2.0 * (ddot_x * ddot_x + ddot_y * ddot_y) + 2.0 * (dx * dbx + dy * dby)
    Px, Py = 0.5 * (Mx + Nx), 0.5 * (My + Ny)
    Pbx, Pby = 0.5 * (Nbx + Mbx), 0.5 * (Nby + Mby)
    phi9 = math.atan2(dy, dx)
    zeta_ = phi9 + geom.psi

    # beam: sub-link angles and rates, sub-link vectors as rows (x; y)
    alpha2 = Ld2 @ q[4:]
    alpha2 += off
    alpha2 += zeta_
    alpha = alpha2[:n_s + 1]
    alphad = Ld @ qd[4:]
    alphad += phi9d
    Lxy = np.cos(alpha2).reshape(2, n_s + 1)
    Lxy *= seg
    Vxy = Lxy[::-1] * _PERP_SIGN                # perp of each sub-link vector
    rel = Lxy @ Ct                              # beam points relative to P, (2, n_s + 2)

    E = E0.copy()
    E3 = E[:2 * npt].reshape(2, npt, n)
    gv = np.array((g1, g2, g3, g4))
    # beam points: theta columns = dP/dtheta + perp(point - P) dphi9/dtheta; delta columns:
    # the sub-links beyond each spring turn with it
    dP = np.array(((0.5 * x1, 0.5 * x2, -0.5 * x3, -0.5 * x4),
                   (0.5 * y1, 0.5 * y2, -0.5 * y3, -0.5 * y4)))
    E3[:, 4:, :4] = dP[:, None, :]
    E3[:, 5:, :4] += (rel[::-1] * _PERP_SIGN)[:, :, None] * gv
    E3[:, 5:, 4:] = (C3 * Vxy[:, None, :]) @ Ld
    # arm links' centres of mass
    E.flat[arm_idx] = (f1 * x1, f1 * y1, x1, y1, f4 * x2, f4 * y2,
                       -f1 * x3, -f1 * y3, -x3, -y3, -f4 * x4, -f4 * y4)
    E[2 * npt + 4:, :4] = gv
    # velocity-product accelerations
    bias = np.empty(2 * npt + n_s + 6)
    B3 = bias[:2 * npt].reshape(2, npt)
    B3[:, 5:] = (Vxy * phi_b - Lxy * (alphad * alphad)) @ Ct
    B3[0, 5:] += Pbx
    B3[1, 5:] += Pby
    bias[:5] = (-f1 * L1 * c1 * v1, -L1 * c1 * v1 - f4 * L4 * c2 * v2,
                -f1 * L1 * c3 * v3, -L1 * c3 * v3 - f4 * L4 * c4 * v4, Pbx)
    bias[npt:npt + 5] = (-f1 * L1 * s1 * v1, -L1 * s1 * v1 - f4 * L4 * s2 * v2,
                         -f1 * L1 * s3 * v3, -L1 * s3 * v3 - f4 * L4 * s4 * v4, Pby)
    bias[2 * npt:2 * npt + 4] = 0.0
    bias[2 * npt + 4:] = phi_b
    arm = (h0 + f1 * L1 * c1, f1 * L1 * s1, Bx + f4 * L4 * c2, By + f4 * L4 * s2,
           -h0 + f1 * L1 * c3, f1 * L1 * s3, Bpx + f4 * L4 * c4, Bpy + f4 * L4 * s4)
    a = np.zeros(n)
    a[:4] = (2.0 * (dx * x1 + dy * y1), 2.0 * (dx * x2 + dy * y2),
             2.0 * (dx * x3 + dy * y3), 2.0 * (dx * x4 + dy * y4))
    return BodyKinematics(E, bias, rel, (Px, Py), arm, alpha, q, phi9, phi, a, adot_qd, zeta_)
