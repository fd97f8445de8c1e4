"""Continuous-time dynamics of the flexible manipulator (Eqs. 9-17, corrected): plain functions.

Generalised coordinates q = [theta1..theta4, delta_1..delta_ns] (n = 4 + n_s), see
fmus/common/kinematics.py. The equations of motion are Lagrange's for all bodies — the four
arm links, the coupler L9 with the F/T sensor and clamp, the n_s + 1 beam sub-links — plus the
motor rotors, with the closure Phi(theta) = |N - M|^2 - L9^2 = 0 (Eq. 7) through a Lagrange
multiplier (Eq. 16):

    M(q) qdd + h(q, qd) + A^T lambda_ = Q(q, qd, tau, f_tip),      A qdd + Adot qd = 0,

    h   = sum_b m_b J_b^T (Jdot_b qd - g) + I_b Jw_b^T Jwdot_b qd   (velocity products and
          in-plane gravity; the paper's C qd),
    Q   = [sat(tau) - tau_friction(thetad); -K delta - D deltad] + J_T^T f_tip,
    lambda_ = (A M^-1 A^T)^-1 (A M^-1 (Q - h) + Adot qd).

That lambda_ is Eq. 17 with the inverse the printed equation lacks (docs/paper.md):
solving Eq. 14 for lambda_ after substituting qdd from Eq. 16 gives (A M^-1 A^T) lambda_ = ...,
and the printed form multiplies by A M^-1 A^T instead of dividing by it (wrong by a factor
(A M^-1 A^T)^2, and dimensionally inconsistent). tests/fmus/plant/test_plant_dynamics.py checks
A qdd + Adot qd = 0 with it.

Joint friction: viscous plus regularised Coulomb, tau_friction = b w + tau_c tanh(w / w_reg).
Torque saturation: sat(tau) = clip(tau, -tau_max, tau_max). Structural damping of the beam:
D = beta K (stiffness-proportional, beta = 2 zeta_1 / omega_1).

These functions serve the plant's own integrator (fmus/plant/integrator.py), the monolithic
reference (integrate :func:`state_derivative` with scipy's solve_ivp and the
environment's exact contact law as ``tip_force``) and the tests.
"""
from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional

import numpy as np

from ..common.fmi_slave import ModelError
from ..common.kinematics import (BodyKinematics, UnreachablePose, _beam_structure, _PERP_SIGN,
                                 body_kinematics, inverse_kinematics)
from .beam import BeamLayout, beam_layout, euler_bernoulli
from .initial_pose import initial_theta
from .params import PlantParams
from .sensors import wrench_in_sensor_frame

__all__ = ["PlantModel", "Terms", "build_model", "terms", "accelerations", "state_derivative",
           "energy", "project", "initial_state", "beam_wrench_on_coupler", "sensor_reading",
           "generalised_forces", "EndState", "end_state"]


class PlantModel:
    """Constants of the model derived once from PlantParams (masses, springs, index sets).

    Attributes (SI): params, geom, layout (BeamLayout), n_s, n = 4 + n_s, seg (n_s + 1,),
    K, D (n_s,) spring stiffness and damping, kvec (n,) = [0, 0, 0, 0, K], point masses
    ``m_pt`` (n_s + 7,) in the point order of fmus.common.kinematics.BodyKinematics (the tip
    carries none), body inertias ``I_body`` (n_s + 6,) about the centres of mass, ``rotor``
    (4,), ``arm_com`` (fractions of L1, L4), ``weights`` = [m_pt, m_pt, I_body] matching the
    stacked Jacobian E, ``gvec`` the matching stacked gravity, ``beta`` the damping factor.
    """

    def __init__(self, params: PlantParams):
        p = params
        self.params = p
        self.geom = g = p.geometry
        self.layout: BeamLayout = beam_layout(p.beam, p.n_s, p.layout)
        self.n_s = n_s = p.n_s
        self.n = n = 4 + n_s
        self.seg = self.layout.seg
        self.K = self.layout.K.copy()
        self.omega1 = euler_bernoulli(p.beam)
        self.beta = 2.0 * p.damping_ratio / self.omega1
        self.D = self.beta * self.K
        self.kvec = np.concatenate((np.zeros(4), self.K))
        # rigid links: uniform bar of linear density rho plus the joint hardware at the distal
        # end; centre of mass fraction f from the proximal joint and inertia about it
        rho, w, mj = p.link_density, p.link_width, p.joint_mass

        def link(L):
            mb = rho * L
            m = mb + mj
            c = (mb * 0.5 * L + mj * L) / m
            I = mb * (L * L + w * w) / 12.0 + mb * (0.5 * L - c) ** 2 + mj * (L - c) ** 2
            return m, c / L, I

        m1, f1, I1 = link(g.L1)
        m4, f4, I4 = link(g.L4)
        m9 = rho * g.L9 + p.sensor_mass
        I9 = rho * g.L9 * (g.L9**2 + w * w) / 12.0 + p.sensor_inertia
        self.arm_com = (f1, f4)
        self.m_pt = np.concatenate(([m1, m4, m1, m4, m9], self.layout.mass, [0.0]))
        self.I_body = np.concatenate(([I1, I4, I1, I4, I9], self.layout.inertia))
        self.rotor = np.full(4, p.rotor_inertia)
        self.weights = np.concatenate((self.m_pt, self.m_pt, self.I_body))
        npt = n_s + 7
        self.gvec = np.concatenate((np.full(npt, p.gravity_x), np.full(npt, p.gravity_y),
                                    np.zeros(n_s + 6)))
        self.g_xy = np.array([p.gravity_x, p.gravity_y])
        self.has_gravity = bool(p.gravity_x or p.gravity_y)
        self.rotor_idx = np.arange(4) * (n + 1)  # flat indices of M's theta diagonal
        self.beam_pts = slice(5, 5 + n_s + 1)    # sub-link centres among the points
        self.beam_bodies = slice(5, 5 + n_s + 1)  # sub-links among the bodies
        self.total_mass = float(np.sum(self.m_pt))
        self.tip_rows = np.array((npt - 1, 2 * npt - 1))  # rows of the tip in the stacked E


def build_model(params: Optional[PlantParams] = None) -> PlantModel:
    """PlantModel from parameters (defaults if None); bad values raise ModelError."""
    params = PlantParams() if params is None else params
    try:
        return PlantModel(params)
    except ModelError:
        raise
    except ValueError as e:
        raise ModelError(f"plant model: {e}") from None


class Terms(NamedTuple):
    """Configuration-dependent terms at (q, qd): M (n, n), h (n,) (velocity products and
    in-plane gravity, left-hand side), a (n,) closure gradient, adot_qd, J_tip (2, n), tip (2,)
    and the body kinematics ``bk`` they came from."""

    M: np.ndarray
    h: np.ndarray
    a: np.ndarray
    adot_qd: float
    J_tip: np.ndarray
    tip: np.ndarray
    bk: BodyKinematics


def terms(model: PlantModel, q, qd) -> Terms:
    """Mass matrix, velocity-product/gravity terms, closure and tip Jacobians at (q, qd)."""
    bk = body_kinematics(model.geom, q, qd, model.seg, model.arm_com)
    E = bk.E
    WE = E * model.weights[:, None]
    M = E.T @ WE
    M.flat[model.rotor_idx] += model.rotor
    acc = bk.bias - model.gvec if model.has_gravity else bk.bias
    h = WE.T @ acc
    return Terms(M, h, bk.a, bk.adot_qd, E[model.tip_rows], bk.tip, bk)


def joint_friction(model: PlantModel, thetad) -> np.ndarray:
    """Friction torque at the base joints [N.m] (acts against thetad): b w + tau_c tanh(w/w_reg)."""
    p = model.params
    return p.joint_viscous * thetad + p.joint_coulomb * np.tanh(thetad / p.joint_friction_velocity)


def generalised_forces(model: PlantModel, q, qd, tau, f_tip, J_tip) -> np.ndarray:
    """Q of the module docstring: saturated motor torques minus joint friction, beam spring
    and damping moments, and the tip force f_tip (2,) [N] through J_T^T."""
    p = model.params
    Q = np.empty(model.n)
    Q[:4] = np.clip(tau, -p.tau_max, p.tau_max) - joint_friction(model, qd[:4])
    Q[4:] = -model.K * q[4:] - model.D * qd[4:]
    if f_tip is not None:
        Q += J_tip.T @ np.asarray(f_tip, dtype=float)
    return Q


def accelerations(model: PlantModel, q, qd, tau, f_tip=None, baumgarte=(0.0, 0.0)):
    """qdd (n,) [rad/s^2] and the closure multiplier lambda_ [N/m] at (q, qd).

    model: PlantModel (``build_model(PlantParams(...))``); q, qd (n,) with n = 4 + n_s;
    tau (4,) motor torques [N.m] (saturated here at tau_max); f_tip (2,) [N]: the force ON the
    tool tip in base axes (contact, friction, cutting), or None. Joint friction, beam springs
    and structural damping are included. baumgarte = (alpha, beta) [1/s] optionally replaces
    the constraint A qdd + Adot qd = 0 by A qdd + Adot qd = -2 alpha Phidot - beta^2 Phi
    (for a long solve_ivp run without projection; the default (0, 0) is the exact index-1
    form). With ``hold_arm`` the joints stay fixed and lambda_ is 0.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    tm = terms(model, q, qd)
    Q = generalised_forces(model, q, qd, tau, f_tip, tm.J_tip) - tm.h
    if model.params.hold_arm:
        qdd = np.zeros(model.n)
        qdd[4:] = np.linalg.solve(tm.M[4:, 4:], Q[4:])
        return qdd, 0.0
    a = tm.a
    rhs_c = tm.adot_qd
    alpha, beta = baumgarte
    if alpha or beta:
        rhs_c += 2.0 * alpha * float(a @ qd) + beta * beta * tm.bk.phi
    X = np.linalg.solve(tm.M, np.column_stack((Q, a)))  # M^-1 Q, M^-1 A^T
    Minv_Q, Minv_a = X[:, 0], X[:, 1]
    lambda_ = (float(a @ Minv_Q) + rhs_c) / float(a @ Minv_a)  # Eq. 17, corrected
    return Minv_Q - Minv_a * lambda_, lambda_


def state_derivative(model: PlantModel, t: float, x, tau, tip_force: Optional[Callable] = None,
                     baumgarte=(0.0, 0.0)) -> np.ndarray:
    """d/dt [q, qd] for an ODE solver, e.g. ``solve_ivp(lambda t, x: state_derivative(model, t,
    x, tau, contact), ...)``.

    x = [q, qd] (2n,). tau: (4,) torques [N.m] or a callable tau(t, x) -> (4,).
    tip_force: None or a callable tip_force(t, r_tip, v_tip) -> (2,) giving the force [N] ON
    the tool in base axes from the tip position r_tip (2,) [m] and velocity v_tip (2,) [m/s]
    (the environment's exact contact law). Project the state now and then with :func:`project`
    or use ``baumgarte`` (see :func:`accelerations`) against closure drift.
    """
    x = np.asarray(x, dtype=float)
    n = model.n
    q, qd = x[:n], x[n:]
    tau_v = tau(t, x) if callable(tau) else tau
    f_tip = None
    if tip_force is not None:
        es = end_state(model, q, qd)
        f_tip = tip_force(t, np.array(es.tip), np.array(es.v_tip))
    qdd, _ = accelerations(model, q, qd, tau_v, f_tip, baumgarte)
    return np.concatenate((qd, qdd))


def energy(model: PlantModel, q, qd, tm: Optional[Terms] = None) -> float:
    """Kinetic plus elastic energy [J] (plus the potential of in-plane gravity when the
    gravity vector has an in-plane part, so that the sum is what free motion conserves)."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if tm is None:
        tm = terms(model, q, qd)
    e = 0.5 * float(qd @ tm.M @ qd) + 0.5 * float(model.K @ (q[4:] * q[4:]))
    if model.has_gravity:
        e -= float(model.m_pt @ (tm.bk.pos @ model.g_xy))
    return e


def project(model: PlantModel, q, qd, Minv=None, tol: float = 1e-13, max_iter: int = 8):
    """Project (q, qd) onto the closure (docs/paper.md): q <- q - M^-1 A^T (A M^-1 A^T)^-1
    Phi, iterated, then qd <- qd - M^-1 A^T (A M^-1 A^T)^-1 A qd (mass-weighted: the smallest
    change in kinetic metric). ``Minv`` (n, n) optional, else from M(q). Returns new arrays.
    Raises ModelError if the closure cannot be restored (a singular configuration)."""
    q = np.array(q, dtype=float)
    qd = np.array(qd, dtype=float)
    if model.params.hold_arm:
        return q, qd
    if Minv is None:
        Minv = np.linalg.inv(terms(model, q, qd).M)
    g = model.geom
    for _ in range(max_iter):
        phi, a = closure_and_gradient(g, q)
        if abs(phi) <= tol * g.L9 * g.L9:
            break
        Ma = Minv[:, :4] @ a
        q -= Ma * (phi / float(a @ Ma[:4]))
    else:
        phi, a = closure_and_gradient(g, q)
        if not abs(phi) <= 1e-9 * g.L9:
            raise ModelError(f"closure projection did not converge (|N-M|^2 - L9^2 = {phi:.3g} m^2):"
                             " the chain is at or near a singular configuration")
    Ma = Minv[:, :4] @ a
    qd -= Ma * (float(a @ qd[:4]) / float(a @ Ma[:4]))
    return q, qd


def closure_and_gradient(geom, q):
    """Phi = |N - M|^2 - L9^2 [m^2] and dPhi/dtheta (4,) with Python floats (hot path)."""
    t1, t2, t3, t4 = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    L1, L4 = geom.L1, geom.L4
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    c3, s3, c4, s4 = math.cos(t3), math.sin(t3), math.cos(t4), math.sin(t4)
    dx = geom.L0 + L1 * (c1 - c3) + L4 * (c2 - c4)
    dy = L1 * (s1 - s3) + L4 * (s2 - s4)
    phi = dx * dx + dy * dy - geom.L9 * geom.L9
    a = np.array((2.0 * L1 * (dy * c1 - dx * s1), 2.0 * L4 * (dy * c2 - dx * s2),
                  2.0 * L1 * (dx * s3 - dy * c3), 2.0 * L4 * (dx * s4 - dy * c4)))
    return phi, a


def initial_state(model: PlantModel):
    """(q, qd) at rest with the undeflected tip at (tip_x0, tip_y0) and the beam along zeta0,
    by inverse kinematics; an unreachable pose raises ModelError naming the parameters."""
    p = model.params
    try:
        # computed in C (csrc/initial_pose.c, the native build's), numpy without a library
        theta = initial_theta(model.geom, p.tip_x0, p.tip_y0, p.zeta0, model.seg)
    except UnreachablePose as e:
        raise ModelError(f"initial tip pose tip_x0 = {p.tip_x0!r} m, tip_y0 = {p.tip_y0!r} m, "
                         f"zeta0 = {p.zeta0!r} rad is not reachable: {e}") from None
    q = np.concatenate((theta, np.zeros(model.n_s)))
    return q, np.zeros(model.n)


def beam_wrench_on_coupler(model: PlantModel, bk: BodyKinematics, qdd, f_tip):
    """In-plane wrench (Fx, Fy [N], Mz [N.m] about P) that the beam exerts on the coupler.

    Newton-Euler of the beam's sub-links k with absolute accelerations a_k = J_k qdd + Jdot_k qd:
    F = f_tip + sum_k m_k (g - a_k),
    M = (T - P) x f_tip + sum_k [(r_k - P) x m_k (g - a_k) - I_k alpha_k].
    In statics it is the tip force carried to P.
    """
    sl, bs = model.beam_pts, model.beam_bodies
    ax = bk.Jx[sl] @ qdd + bk.ax[sl]
    ay = bk.Jy[sl] @ qdd + bk.ay[sl]
    al = bk.Jw[bs] @ qdd + bk.alpha_b[bs]
    m = model.m_pt[sl]
    gx, gy = model.g_xy
    fx = m * (gx - ax)
    fy = m * (gy - ay)
    P = bk.pos[4]
    rx = bk.pos[sl, 0] - P[0]
    ry = bk.pos[sl, 1] - P[1]
    ftx, fty = float(f_tip[0]), float(f_tip[1])
    T = bk.pos[-1]
    Fx = ftx + float(np.sum(fx))
    Fy = fty + float(np.sum(fy))
    Mz = ((T[0] - P[0]) * fty - (T[1] - P[1]) * ftx + float(rx @ fy - ry @ fx)
          - float(model.I_body[bs] @ al))
    return Fx, Fy, Mz


def sensor_reading(model: PlantModel, bk: BodyKinematics, qdd, f_tip):
    """(fx, fy, fz, mx, my, mz) of the F/T sensor (convention: fmus/plant/sensors.py), noise-free."""
    Fx, Fy, Mz = beam_wrench_on_coupler(model, bk, qdd, f_tip)
    return wrench_in_sensor_frame((Fx, Fy), Mz, bk.zeta)


class EndState(NamedTuple):
    """Exact outputs at one state, computed without the Jacobians (hot path): tip (x, y) [m],
    v_tip (vx, vy) [m/s] as floats, kinetic energy [J], gravity potential [J] (0 unless
    in-plane gravity), P (x, y) [m], ``rel`` (2, n_s + 2) beam sub-link centres and tip relative to P [m], zeta [rad],
    closure residual phi [m^2]."""

    tip: np.ndarray
    v_tip: np.ndarray
    kinetic: float
    potential: float
    P: np.ndarray
    rel: np.ndarray
    zeta: float
    phi: float


def end_state(model: PlantModel, q, qd) -> EndState:
    """Tip position and velocity, kinetic energy and beam geometry at (q, qd), in closed form
    (about a third of body_kinematics: no Jacobians). Agrees with terms()/energy() exactly."""
    g = model.geom
    n_s = model.n_s
    Ct, Ld, _, _, _, Ld2, off = _beam_structure(n_s)
    t1, t2, t3, t4 = q[:4].tolist()
    w1, w2, w3, w4 = qd[:4].tolist()
    L1, L4, h0 = g.L1, g.L4, 0.5 * g.L0
    c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    c3, s3, c4, s4 = math.cos(t3), math.sin(t3), math.cos(t4), math.sin(t4)
    f1, f4 = model.arm_com
    Nx, Ny = h0 + L1 * c1 + L4 * c2, L1 * s1 + L4 * s2
    Mx, My = -h0 + L1 * c3 + L4 * c4, L1 * s3 + L4 * s4
    dx, dy = Nx - Mx, Ny - My
    r2 = dx * dx + dy * dy
    # velocities of N and M, and phi9dot = (d x ddot) / |d|^2
    vNx, vNy = -L1 * s1 * w1 - L4 * s2 * w2, L1 * c1 * w1 + L4 * c2 * w2
    vMx, vMy = -L1 * s3 * w3 - L4 * s4 * w4, L1 * c3 * w3 + L4 * c4 * w4
    phi9d = (dx * (vNy - vMy) - dy * (vNx - vMx)) / r2
    zeta_ = math.atan2(dy, dx) + g.psi
    Px, Py = 0.5 * (Mx + Nx), 0.5 * (My + Ny)
    vPx, vPy = 0.5 * (vNx + vMx), 0.5 * (vNy + vMy)
    m, I = model.m_pt, model.I_body
    # arm links: centre-of-mass speeds squared
    v1 = (f1 * L1 * w1) ** 2
    v2 = (L1 * w1) ** 2 + (f4 * L4 * w2) ** 2 + 2.0 * L1 * f4 * L4 * w1 * w2 * (c1 * c2 + s1 * s2)
    v3 = (f1 * L1 * w3) ** 2
    v4 = (L1 * w3) ** 2 + (f4 * L4 * w4) ** 2 + 2.0 * L1 * f4 * L4 * w3 * w4 * (c3 * c4 + s3 * s4)
    kin = 0.5 * (m[0] * (v1 + v3) + m[1] * (v2 + v4) + I[0] * (w1 * w1 + w3 * w3)
                 + I[1] * (w2 * w2 + w4 * w4) + model.params.rotor_inertia
                 * (w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4)
                 + m[4] * (vPx * vPx + vPy * vPy) + I[4] * phi9d * phi9d)
    # beam
    alpha2 = Ld2 @ q[4:]
    alpha2 += off
    alpha2 += zeta_
    alphad = Ld @ qd[4:]
    alphad += phi9d
    Lxy = np.cos(alpha2).reshape(2, n_s + 1)
    Lxy *= model.seg
    rel = Lxy @ Ct
    Vxy = Lxy[::-1] * _PERP_SIGN
    Vxy *= alphad
    V = Vxy @ Ct                       # velocities of the sub-link centres and the tip
    V[0] += vPx
    V[1] += vPy
    v_tip = (float(V[0, -1]), float(V[1, -1]))
    V *= V
    kin += 0.5 * (float(m[5:] @ (V[0] + V[1])) + float(I[5:] @ (alphad * alphad)))
    tip = (Px + float(rel[0, -1]), Py + float(rel[1, -1]))
    pot = 0.0
    if model.has_gravity:
        gx, gy = model.g_xy
        arm_x = (h0 + f1 * L1 * c1, h0 + L1 * c1 + f4 * L4 * c2, -h0 + f1 * L1 * c3, -h0 + L1 * c3 + f4 * L4 * c4)
        arm_y = (f1 * L1 * s1, L1 * s1 + f4 * L4 * s2, f1 * L1 * s3, L1 * s3 + f4 * L4 * s4)
        pot = -(gx * (m[0] * (arm_x[0] + arm_x[2]) + m[1] * (arm_x[1] + arm_x[3]) + m[4] * Px)
                + gy * (m[0] * (arm_y[0] + arm_y[2]) + m[1] * (arm_y[1] + arm_y[3]) + m[4] * Py))
        pot -= float(m[5:] @ (gx * (Px + rel[0]) + gy * (Py + rel[1])))
    return EndState(tip, v_tip, kin, pot, (Px, Py), rel, zeta_, r2 - g.L9 * g.L9)
