"""Global isotropy index (GII) of the rigid closed chain over a task region.

The paper chose its link lengths "by maximizing GII over a desired region of the manipulator's
workspace" (Section 2, ref. 17: Stocco, Salcudean & Sassani 1998). For a Jacobian J(p, x) of a
geometry p at the poses x of a region R,

    GII(p) = min_{x in R} sigma_min(J(p, x)) / max_{x in R} sigma_max(J(p, x)),

the ratio of the worst gain anywhere in the region to the best gain anywhere: 1 only for a
mechanism that is isotropic and the same everywhere in R, 0 as soon as a point of R is singular.

Which Jacobians, and why (the rigid mechanism: the beam undeflected, delta = 0):

- Kinematic manipulability. The four motor angles theta are tied by the closure (Eq. 7), so
  only closure-consistent joint rates move the chain. ``kinematics.inverse_pose_jacobian`` gives
  them in closed form, thetadot = G (xdot_T, ydot_T, zetadot) with A G = 0 (A = dPhi/dtheta);
  the pose Jacobian restricted to those rates, J_r = pose_jacobian P_A (P_A the closure
  projector), satisfies J_r G = I with range(G) = the admissible joint rates, hence
  J_r = pinv(G) and sigma_i(J_r) = 1 / sigma_i(G). Units: zeta is made commensurate with the
  tip position through the characteristic length ``L_c`` = L10 (the beam length: a zeta rate
  omega moves the tool tip at L10 omega), i.e. the pose is (x_T, y_T, L_c zeta) in metres.
- Force manipulability. Four motors hold a 3-DOF chain (one degree of actuation redundancy):
  the torques that balance a wrench w = (F_x, F_y, M_z) at T are {tau : G^T tau = w} (the
  component of tau along A^T is an internal preload the closure absorbs), and the least of
  them is tau = pinv(G^T) w = G (G^T G)^-1 w. The tool touches the surface at a point, so it
  transmits a force and no moment: w = (F, 0). The force gain of the chain is then the map
  from the minimum-norm torque to F, with singular values 1 / sigma_i(H),
  H = [G (G^T G)^-1]_{:, :2} (H^T H = [(G^T G)^-1]_{xy}); it needs no characteristic length.
  (The full-wrench force map, scaled dually to the kinematic one, would give exactly the
  kinematic GII again: tau . thetadot = w . xdot makes the two maps inverse-transposes and the
  GII is invariant under inversion; ``full_wrench_force_gii`` shows it. A separate force
  criterion only carries information when it measures something else, here the point contact.)
- One objective: GII = min(GII_kinematic, GII_force). A minimax, as ref. 17: the design is as
  good as its worse criterion, and neither may buy a good value of the other (a sum or product
  would let a well-conditioned force map hide a poor velocity map).

Everything is vectorised over geometries and region points: a geometry array has shape
(..., 5) with the columns ``PARAMS`` = (L0, L1, L4, L9, psi) (symmetric arms: L1, L4 on both
sides), the beam length L10 is a fixed scalar, and region poses have shape (n, 3) =
(x_T, y_T, zeta) of the undeflected tip. Inverse kinematics takes the elbows-out branch
(``kinematics.ELBOWS_OUT``). ``evaluate`` computes one geometry through the shared kinematics
(``kinematics.inverse_pose_jacobian``); ``batch`` is the same closed form written out for many
geometries at once (tests check that the two agree).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import NamedTuple

import numpy as np

from fmus.common import kinematics as kin
from fmus.common.geometry import Geometry, Task

#: Columns of a geometry array, in this order.
PARAMS = ("L0", "L1", "L4", "L9", "psi")


class DesignError(ValueError):
    """A design problem that cannot be solved as posed (region, bounds, settings)."""


def _finite(owner: str, **values) -> None:
    for name, v in values.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise DesignError(f"{owner}.{name} must be a finite number, got {v!r}")


@dataclass(frozen=True)
class Region:
    """Box of undeflected-tip poses (x_T [m], y_T [m], zeta [rad]) sampled on a grid.

    The paper's task (``Region.from_task``): the tool slides along the surface y = surface_y
    through the work point while pressing on it. Under the normal force the beam bends, so the
    *undeflected* tip that the rigid chain positions lies below the surface by up to the beam's
    deflection (0.3 N / 7.65 N/m = 39 mm, plus margin: ``depth`` = 45 mm) and about 10 mm
    behind in x (the deflection is transverse to a beam at -15 deg); x spans the stroke in
    either direction from the work point, which covers that shift; zeta spans zeta0 +- a few
    degrees for the orientation changes of the tool. The grid includes the box's corners and
    edges, where the extremes of the singular values lie for a smooth Jacobian.
    """

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    zeta_min: float
    zeta_max: float
    n_x: int = 7
    n_y: int = 5
    n_zeta: int = 3

    def __post_init__(self) -> None:
        _finite("Region", x_min=self.x_min, x_max=self.x_max, y_min=self.y_min, y_max=self.y_max,
                zeta_min=self.zeta_min, zeta_max=self.zeta_max)
        for lo, hi in (("x_min", "x_max"), ("y_min", "y_max"), ("zeta_min", "zeta_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise DesignError(f"Region.{lo} = {getattr(self, lo)!r} is above Region.{hi} = "
                                  f"{getattr(self, hi)!r}: the lower end must not exceed the upper")
        for name in ("n_x", "n_y", "n_zeta"):
            n = getattr(self, name)
            if not (isinstance(n, int) and n >= 1):
                raise DesignError(f"Region.{name} must be an integer >= 1, got {n!r}")
        if abs(self.zeta_max - self.zeta_min) >= math.pi:
            raise DesignError(f"Region zeta range {self.zeta_min!r}..{self.zeta_max!r} rad spans "
                              "half a turn or more; give it in radians and narrower")

    @classmethod
    def from_task(cls, task: Task | None = None, x_half_width: float | None = None,
                  depth: float = 0.045, zeta_half_width: float = math.radians(5.0),
                  n_x: int = 7, n_y: int = 5, n_zeta: int = 3) -> "Region":
        """The paper's task region around ``task``'s work point (defaults: ``Task.default()``,
        x +- the stroke, y from the surface down by ``depth``, zeta0 +- 5 deg)."""
        task = Task.default() if task is None else task
        hw = task.stroke if x_half_width is None else x_half_width
        x0, y0 = task.T0
        return cls(x0 - hw, x0 + hw, y0 - depth, y0, task.zeta0 - zeta_half_width,
                   task.zeta0 + zeta_half_width, n_x, n_y, n_zeta)

    def points(self) -> np.ndarray:
        """The grid poses, shape (n_x n_y n_zeta, 3): columns x_T, y_T, zeta."""
        def axis(lo, hi, n):
            return np.array([0.5 * (lo + hi)]) if n == 1 else np.linspace(lo, hi, n)
        X, Y, Z = np.meshgrid(axis(self.x_min, self.x_max, self.n_x),
                              axis(self.y_min, self.y_max, self.n_y),
                              axis(self.zeta_min, self.zeta_max, self.n_zeta), indexing="ij")
        return np.stack((X.ravel(), Y.ravel(), Z.ravel()), axis=-1)

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Region":
        known = {f.name: f for f in fields(cls)}
        unknown = set(d) - set(known)
        if unknown:
            raise DesignError(f"unknown region keys {sorted(unknown)}; known: {sorted(known)}")
        return cls(**{k: (int(v) if k.startswith("n_") else float(v)) for k, v in d.items()})

    def with_grid(self, n_x: int, n_y: int, n_zeta: int) -> "Region":
        return Region(self.x_min, self.x_max, self.y_min, self.y_max, self.zeta_min,
                      self.zeta_max, n_x, n_y, n_zeta)


@dataclass(frozen=True)
class Limits:
    """What a geometry must satisfy at every region point, besides being reachable.

    - ``min_elbow_angle``: the interior angle beta between L1 and L4 at each elbow stays within
      [min_elbow_angle, pi - min_elbow_angle], a margin from the stretched (beta = pi, boundary
      of the reach) and folded (beta = 0) singularities of the arms, the only singularities of
      G (with four motors the chain has no direct-kinematic singularity: N and M fix the
      coupler). The same margin keeps the chain on the elbows-out branch throughout the region.
    - ``base_clearance``: both elbows stay at least this far above the base line y = 0 (links
      clear of the base plate and the motors on it; the arm ends are higher still).
    - ``workpiece_clearance``: the workpiece lies under the surface beyond the start of the
      tool's stroke (x >= x_min of the region, y <= the surface); only the beam may reach over
      it. Every joint of the arms (A, B, N and A', B', M) stays at least this far on the
      mechanism's side of that edge, x <= x_min - clearance, and so does every link, a segment
      between joints. (Without it the elbows-out right elbow of a large mechanism ends up
      inside the workpiece, under the tool.)
    - ``L_c``: the characteristic length that makes zeta commensurate with x_T, y_T.
    """

    min_elbow_angle: float = math.radians(20.0)
    base_clearance: float = 0.02  # [m]
    workpiece_clearance: float = 0.02  # [m]
    L_c: float = 0.29  # [m], the beam length L10

    def __post_init__(self) -> None:
        _finite("Limits", min_elbow_angle=self.min_elbow_angle, base_clearance=self.base_clearance,
                workpiece_clearance=self.workpiece_clearance, L_c=self.L_c)
        if not 0.0 <= self.min_elbow_angle < 0.5 * math.pi:
            raise DesignError(f"Limits.min_elbow_angle must be in [0, pi/2) rad, got {self.min_elbow_angle!r}")
        if self.L_c <= 0.0:
            raise DesignError(f"Limits.L_c must be positive, got {self.L_c!r}")


class Batch(NamedTuple):
    """Per-point results for geometries (...,) x region points (n,): arrays of shape (..., n)."""

    theta: np.ndarray  # (..., n, 4) elbows-out joint angles (garbage where unreachable)
    G: np.ndarray  # (..., n, 4, 3) inverse pose Jacobian (zeros where singular)
    cos_beta: np.ndarray  # (..., n, 2) cosine of the elbow angles, right and left (|.| > 1: unreachable)
    elbow_y: np.ndarray  # (..., n, 2) height of the elbows B, B' [m]
    joint_x: np.ndarray  # (..., n) largest x of the arm joints A, B, N, A', B', M [m]
    kin_sv: np.ndarray  # (..., n, 2) min and max singular value of the kinematic Jacobian
    force_sv: np.ndarray  # (..., n, 2) min and max singular value of the force gain [1/m]


def as_params(geom) -> np.ndarray:
    """A Geometry, a dict or an array (..., 5) -> float array (..., 5) in ``PARAMS`` order."""
    if isinstance(geom, Geometry):
        return np.array([getattr(geom, k) for k in PARAMS])
    if isinstance(geom, dict):
        return np.array([float(geom[k]) for k in PARAMS])
    p = np.asarray(geom, dtype=float)
    if p.shape[-1] != len(PARAMS):
        raise DesignError(f"a geometry array needs the last axis {PARAMS}, got shape {p.shape}")
    return p


def as_geometry(p, L10: float = 0.29) -> Geometry:
    return Geometry(**{k: float(v) for k, v in zip(PARAMS, np.asarray(p, dtype=float))}, L10=L10)


def _unit(a):
    return np.stack((np.cos(a), np.sin(a)), axis=-1)


def _perp(v):
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)


def _arm(base_x, end, L1, L4, elbow):
    """Elbows-``elbow`` inverse kinematics of one 2R arm based at (base_x, 0), vectorised."""
    r = end - np.stack((base_x, np.zeros_like(base_x)), axis=-1)
    d2 = np.sum(r * r, axis=-1)
    d = np.sqrt(d2)
    cos_beta = (L1 * L1 + L4 * L4 - d2) / (2.0 * L1 * L4)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_a = (L1 * L1 + d2 - L4 * L4) / (2.0 * L1 * d)
    t_prox = np.arctan2(r[..., 1], r[..., 0]) + elbow * np.arccos(np.clip(np.nan_to_num(cos_a), -1.0, 1.0))
    B = np.stack((base_x, np.zeros_like(base_x)), axis=-1) + L1[..., None] * _unit(t_prox)
    e = end - B
    return t_prox, np.arctan2(e[..., 1], e[..., 0]), B, cos_beta


def _singular_values(G: np.ndarray, L_c: float):
    """(kinematic (min, max), force (min, max)) singular values from G (..., 4, 3)."""
    Gs = G * np.array([1.0, 1.0, 1.0 / L_c])  # thetadot per (xdot, ydot, L_c zetadot)
    lam = np.linalg.eigvalsh(np.swapaxes(Gs, -1, -2) @ Gs)  # ascending, sigma(Gs)^2
    lam = np.maximum(lam, 0.0)
    with np.errstate(divide="ignore"):
        kin_sv = np.stack((1.0 / np.sqrt(lam[..., 2]), 1.0 / np.sqrt(lam[..., 0])), axis=-1)
    # Q = (G^T G)^-1, its xy block is H^T H for the minimum-norm torque per tip force, H.
    # (independent of the zeta column's scale, so L_c does not enter the force index)
    Q = np.linalg.inv(np.swapaxes(G, -1, -2) @ G)
    a, b, c = Q[..., 0, 0], Q[..., 0, 1], Q[..., 1, 1]
    mean, dev = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    mu_min, mu_max = np.maximum(mean - dev, 0.0), mean + dev  # sigma(H)^2
    with np.errstate(divide="ignore"):
        force_sv = np.stack((1.0 / np.sqrt(mu_max), 1.0 / np.sqrt(mu_min)), axis=-1)
    return kin_sv, force_sv


def _finish(theta, G, cos_beta, elbow_y, joint_x, L_c) -> Batch:
    """Singular values, with singular or unreachable points set to the limit (sigma_min = 0,
    sigma_max = inf) instead of inf/nan arithmetic."""
    bad = np.any(np.abs(cos_beta) >= 1.0 - 1e-12, axis=-1) | ~np.all(np.isfinite(G), axis=(-1, -2))
    G = np.where(bad[..., None, None], 0.0, G)
    G_ok = np.where(bad[..., None, None], np.eye(4, 3), G)  # keeps the linear algebra finite
    kin_sv, force_sv = _singular_values(G_ok, L_c)
    limit = np.array([0.0, np.inf])
    kin_sv = np.where(bad[..., None], limit, kin_sv)
    force_sv = np.where(bad[..., None], limit, force_sv)
    return Batch(theta, G, cos_beta, elbow_y, joint_x, kin_sv, force_sv)


def batch(params, points, L10: float = 0.29, L_c: float = 0.29) -> Batch:
    """Closed-form kinematics and singular values for geometries (..., 5) x points (n, 3).

    The same formulas as ``kinematics.inverse_kinematics`` / ``inverse_pose_jacobian``
    (elbows out), written with the geometry as an array so that whole populations of
    geometries are evaluated in one call.
    """
    p = as_params(params)[..., None, :]  # (..., 1, 5) against points (n,)
    x = np.asarray(points, dtype=float)
    L0, L1, L4, L9, psi = (p[..., i] for i in range(5))
    T = x[..., :2]
    zeta_ = x[..., 2]
    P = T - L10 * _unit(zeta_)  # (n, 2)
    e9 = _unit(zeta_ - psi)  # (..., n, 2): coupler direction M -> N
    N = P + 0.5 * L9[..., None] * e9
    M = P - 0.5 * L9[..., None] * e9
    t1, t2, B, cb_r = _arm(0.5 * L0 + 0.0 * L9, N, L1, L4, kin.ELBOWS_OUT[0])
    t3, t4, Bp, cb_l = _arm(-0.5 * L0 + 0.0 * L9, M, L1, L4, kin.ELBOWS_OUT[1])
    theta = np.stack((t1, t2, t3, t4), axis=-1)
    blocks = []
    for (ta, tb), end in (((t1, t2), N), ((t3, t4), M)):
        # D = [L1 perp(u_a), L4 perp(u_b)] maps the arm's angle rates to the end velocity;
        # the end is a point of the coupler-beam body: end_dot = Tdot + zetadot perp(end - T).
        ca = L1[..., None] * _perp(_unit(ta))
        cb = L4[..., None] * _perp(_unit(tb))
        det = ca[..., 0] * cb[..., 1] - cb[..., 0] * ca[..., 1]  # L1 L4 sin(tb - ta)
        inv = np.stack((np.stack((cb[..., 1], -cb[..., 0]), -1),
                        np.stack((-ca[..., 1], ca[..., 0]), -1)), -2)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = inv / det[..., None, None]
        E = np.zeros(end.shape[:-1] + (2, 3))
        E[..., 0, 0] = E[..., 1, 1] = 1.0
        E[..., :, 2] = _perp(end - T)
        with np.errstate(invalid="ignore", over="ignore"):
            blocks.append(inv @ E)
    G = np.concatenate(blocks, axis=-2)
    cos_beta = np.stack((cb_r, cb_l), axis=-1)
    elbow_y = np.stack((B[..., 1], Bp[..., 1]), axis=-1)
    joint_x = np.maximum(np.maximum(B[..., 0], N[..., 0]), np.maximum(0.5 * L0, Bp[..., 0]))
    joint_x = np.maximum(joint_x, M[..., 0])
    return _finish(theta, G, cos_beta, elbow_y, joint_x, L_c)


def indices(b: Batch) -> dict:
    """Region GIIs from per-point singular values: arrays of shape (...,)."""
    def gii(sv):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.nan_to_num(np.min(sv[..., 0], axis=-1) / np.max(sv[..., 1], axis=-1))
    k, f = gii(b.kin_sv), gii(b.force_sv)
    return {"kinematic": k, "force": f, "gii": np.minimum(k, f)}


#: What each column of ``constraint_values`` enforces (for messages).
CONSTRAINTS = ("right elbow angle within the margin from stretched (or the arm cannot reach)",
               "left elbow angle within the margin from stretched (or the arm cannot reach)",
               "right elbow angle within the margin from folded",
               "left elbow angle within the margin from folded",
               "elbows above the base by the base clearance",
               "arm joints clear of the workpiece edge by the workpiece clearance")


def constraint_values(b: Batch, limits: Limits, x_edge: float) -> np.ndarray:
    """Per-point constraint values, each >= 0 when satisfied: (..., n, 6), columns ``CONSTRAINTS``.

    In consistent units: cosines for the elbow angles (cos(beta_min) -+ cos(beta)), metres for
    the clearances; ``x_edge`` is the workpiece edge, the region's x_min.
    """
    cm = math.cos(limits.min_elbow_angle)
    return np.concatenate((cm - b.cos_beta, b.cos_beta + cm,
                           np.min(b.elbow_y, axis=-1, keepdims=True) - limits.base_clearance,
                           (x_edge - limits.workpiece_clearance - b.joint_x)[..., None]), axis=-1)


#: Feasibility tolerance (cosines and metres): an active constraint met to rounding is met.
FEASIBILITY_TOL = 1e-9


def violation(b: Batch, limits: Limits, x_edge: float) -> np.ndarray:
    """Largest constraint violation over the region beyond ``FEASIBILITY_TOL``, (...,); 0 when
    feasible."""
    return np.maximum(0.0, -np.min(constraint_values(b, limits, x_edge), axis=(-1, -2)) - FEASIBILITY_TOL)


def ik_region(geom: Geometry, points) -> np.ndarray:
    """Elbows-out theta (n, 4) for every region pose through ``kinematics.inverse_kinematics``;
    DesignError naming the first pose the geometry cannot reach."""
    out = []
    for x, y, z in np.asarray(points, dtype=float):
        try:
            out.append(kin.inverse_kinematics(geom, x, y, z, elbows=kin.ELBOWS_OUT))
        except kin.UnreachablePose as e:
            raise DesignError(f"region pose (x_T = {x:.4f} m, y_T = {y:.4f} m, zeta = "
                              f"{math.degrees(z):.2f} deg) is unreachable for {_fmt(as_params(geom))}: {e}") from None
    return np.array(out).reshape(-1, 4)


def _fmt(p) -> str:
    return ", ".join(f"{k} = {v:.4f}" + (" rad" if k == "psi" else " m") for k, v in zip(PARAMS, p))


class Evaluation(NamedTuple):
    """Index of one geometry over a region, with the points that set it."""

    gii: float
    kinematic: float
    force: float
    worst: dict  # name -> (pose (x_T, y_T, zeta), singular value)
    theta: np.ndarray  # (n, 4)
    kin_sv: np.ndarray  # (n, 2)
    force_sv: np.ndarray  # (n, 2)
    constraints: np.ndarray  # (n, 6), >= 0 where satisfied (columns ``CONSTRAINTS``)


def evaluate(geom: Geometry, region: Region | np.ndarray, limits: Limits = Limits()) -> Evaluation:
    """GII of one geometry through the shared kinematics (``inverse_kinematics`` and
    ``inverse_pose_jacobian``). Raises DesignError if a region pose is unreachable."""
    pts = region.points() if isinstance(region, Region) else np.asarray(region, dtype=float).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise DesignError("the region has no points")
    theta = ik_region(geom, pts)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        try:
            G = kin.inverse_pose_jacobian(geom, theta)
        except np.linalg.LinAlgError:  # an arm exactly stretched or folded
            G = np.full(theta.shape[:-1] + (4, 3), np.inf)
    x_edge = float(np.min(pts[:, 0]))
    pa = kin.arm_points(geom, theta)
    joint_x = np.max(np.stack((pa.A[..., 0], pa.B[..., 0], pa.N[..., 0], pa.Bp[..., 0], pa.M[..., 0]), -1), -1)
    # elbow angle beta from the arm's own links: cos(beta) = -u1 . u2
    u = np.stack((np.cos(theta), np.sin(theta)), axis=-1)
    cos_beta = np.stack((-np.sum(u[:, 0] * u[:, 1], -1), -np.sum(u[:, 2] * u[:, 3], -1)), axis=-1)
    b = _finish(theta, G, cos_beta, np.stack((pa.B[..., 1], pa.Bp[..., 1]), -1), joint_x, limits.L_c)
    idx = indices(b)
    worst = {}
    for name, sv in (("kinematic", b.kin_sv), ("force", b.force_sv)):
        i, j = int(np.argmin(sv[:, 0])), int(np.argmax(sv[:, 1]))
        worst[f"{name}_min"] = (tuple(pts[i]), float(sv[i, 0]))
        worst[f"{name}_max"] = (tuple(pts[j]), float(sv[j, 1]))
    return Evaluation(float(idx["gii"]), float(idx["kinematic"]), float(idx["force"]), worst, theta,
                      b.kin_sv, b.force_sv, constraint_values(b, limits, x_edge))


def local_conditioning(params, points, L10: float = 0.29, L_c: float = 0.29) -> dict:
    """Pointwise inverse condition numbers sigma_min / sigma_max (0 where unreachable)."""
    b = batch(params, points, L10, L_c)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.nan_to_num(b.kin_sv[..., 0] / b.kin_sv[..., 1])
        f = np.nan_to_num(b.force_sv[..., 0] / b.force_sv[..., 1])
    return {"kinematic": k, "force": f}


def full_wrench_force_gii(geom: Geometry, region: Region, L_c: float = 0.29) -> float:
    """GII of the full wrench map tau -> (F_x, F_y, M_z / L_c) with the minimum-norm torque.

    Shown only to document why the force index uses the point-contact force: by duality this
    equals the kinematic GII exactly (sigma of pinv(G^T) scaled dually are 1 / sigma(J_r)).
    """
    b = batch(as_params(geom), region.points(), geom.L10, L_c)
    Gs = b.G * np.array([1.0, 1.0, 1.0 / L_c])
    # wrench per torque: (Gs^T) maps tau to the scaled wrench (F, M_z / L_c)
    sv = np.linalg.svd(np.swapaxes(Gs, -1, -2), compute_uv=False)  # (n, 3)
    return float(np.min(sv[:, -1]) / np.max(sv[:, 0]))
