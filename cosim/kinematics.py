"""The plant's kinematics for controller authors: the tip and the Jacobian from the joints.

A thin front over the one home of the kinematics, :mod:`fmus.common.kinematics` (which the
plant, the shipped controller and the design tool run), at the shipped geometry
(:meth:`fmus.common.geometry.Geometry.default`), so that a controller written against
docs/controllers.md computes what the plant computes::

    from cosim import kinematics as kin
    theta = kin.inverse(0.28, 0.175, -0.26)      # joints for a tip pose
    x, y = kin.tip(theta)                        # the undeflected tip [m]
    J = kin.jacobian(theta)                      # dT/dtheta, (2, 4) [m/rad]

Angles are the four absolute link angles theta1..theta4 [rad] of the encoders, in the
order of the ports; every function broadcasts over leading axes (theta of shape (..., 4)).
``delta`` is the beam's deflection as the plant models it: the angles [rad] of its n torsion
springs, by default at the middles of n equal elements (the plant's "hencky" layout:
sub-links L10/(2n), L10/n, ..., L10/(2n)); ``layout="equal"`` puts them between n + 1
equal sub-links. One spring at mid-length with delta = (2 v,), v the chord angle, is the
paper's one-spring model (Eq. 28) in either layout.
"""
from __future__ import annotations

from typing import Dict, Optional, Sequence

import numpy as np

from fmus.common import kinematics as _kin
from fmus.common.geometry import BeamData, Geometry, Task

__all__ = ["geometry", "task", "beam", "points", "tip", "zeta", "jacobian", "pose_jacobian",
           "inverse", "closure_error", "surface_y", "UnreachablePose"]

UnreachablePose = _kin.UnreachablePose


def geometry() -> Geometry:
    """The shipped link lengths [m] and clamp angle psi [rad] (default_geometry.json)."""
    return Geometry.default()


def task() -> Task:
    """The paper's task at the shipped work point: P0, zeta0, stroke, force_max."""
    return Task.default()


def beam() -> BeamData:
    """The paper's beam: length, E, cross-section, mass; tip stiffness 3 E I / L^3."""
    return BeamData()


def surface_y() -> float:
    """Height [m] of the shipped environments' surface y = surface_y (normal +y)."""
    return Task.default().surface_y


def _seg(geom: Geometry, delta, layout: str = "hencky") -> tuple:
    """(delta as an array, the sub-link lengths of the plant's layout for its springs)."""
    delta = np.zeros(0) if delta is None else np.asarray(delta, dtype=float)
    if delta.ndim == 0:
        delta = delta[None]
    n = delta.shape[-1]
    if n == 0:
        return delta, np.array([geom.L10])
    from fmus.plant.beam import beam_layout  # the plant's own layouts
    return delta, beam_layout(BeamData(L=geom.L10), n, layout).seg


def points(theta, delta: Optional[Sequence[float]] = None,
           geom: Optional[Geometry] = None, layout: str = "hencky") -> Dict[str, np.ndarray]:
    """Every joint of the mechanism [m], each of shape (..., 2): the base joints A (right)
    and Ap (A', left), the elbows B and Bp, the coupler ends N and M, the clamp P (middle of
    M-N, where the force/torque sensor sits) and the tip T."""
    geom = geom or Geometry.default()
    theta = np.asarray(theta, dtype=float)
    p = _kin.arm_points(geom, theta)
    delta, seg = _seg(geom, delta, layout)
    delta = np.broadcast_to(delta, theta.shape[:-1] + delta.shape[-1:])
    beam_pts = _kin.beam_points(geom, theta, delta, seg)
    return {"A": p.A, "B": p.B, "N": p.N, "Ap": p.Ap, "Bp": p.Bp, "M": p.M,
            "P": beam_pts[..., 0, :], "T": beam_pts[..., -1, :]}


def tip(theta, delta: Optional[Sequence[float]] = None,
        geom: Optional[Geometry] = None, layout: str = "hencky") -> np.ndarray:
    """The tip T = (x, y) [m], shape (..., 2): P + L10 (cos zeta, sin zeta) for the
    undeflected beam; with ``delta``, the tip of the beam bent by those spring angles."""
    geom = geom or Geometry.default()
    theta = np.asarray(theta, dtype=float)
    delta, seg = _seg(geom, delta, layout)
    delta = np.broadcast_to(delta, theta.shape[:-1] + delta.shape[-1:])
    return _kin.tip_position(geom, theta, delta, seg)


def zeta(theta, geom: Optional[Geometry] = None) -> np.ndarray:
    """The undeflected beam's angle zeta = atan2(N - M) + psi [rad] (the sensor frame's)."""
    return _kin.zeta(geom or Geometry.default(), np.asarray(theta, dtype=float))


def jacobian(theta, delta: Optional[Sequence[float]] = None,
             geom: Optional[Geometry] = None, layout: str = "hencky") -> np.ndarray:
    """J = dT/dtheta [m/rad], shape (..., 2, 4), of the tip of ``tip(theta, delta)`` with
    the spring angles held. A tip force F [N] is held in statics by the joint torques
    tau = J^T F [N.m] (plus any torque along the closure's direction, which only loads
    the coupler)."""
    geom = geom or Geometry.default()
    theta = np.asarray(theta, dtype=float)
    delta, seg = _seg(geom, delta, layout)
    delta = np.broadcast_to(delta, theta.shape[:-1] + delta.shape[-1:])
    return _kin.tip_jacobian(geom, theta, delta, seg)[..., :4]


def pose_jacobian(theta, geom: Optional[Geometry] = None) -> np.ndarray:
    """d(x_T, y_T, zeta)/dtheta, shape (..., 3, 4), of the undeflected tool: with it
    tau = Jp^T (F_x, F_y, M) also holds the tool's orientation (M [N.m] about +z)."""
    return _kin.pose_jacobian(geom or Geometry.default(), np.asarray(theta, dtype=float))


def inverse(x: float, y: float, zeta_: float, geom: Optional[Geometry] = None) -> np.ndarray:
    """theta (4,) [rad] that puts the undeflected tip at (x, y) [m] with the beam along
    ``zeta_`` [rad], both elbows outwards (the plant's branch); UnreachablePose if none."""
    return _kin.inverse_kinematics(geom or Geometry.default(), x, y, zeta_)


def closure_error(theta, geom: Optional[Geometry] = None) -> np.ndarray:
    """|N - M| - L9 [m]: zero when the four angles close the chain (Eq. 7)."""
    return _kin.closure_error(geom or Geometry.default(), np.asarray(theta, dtype=float))
