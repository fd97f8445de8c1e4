"""Link lengths that maximise the GII over the task region: a constrained global minimax.

    maximise  min(GII_kinematic(p), GII_force(p))    over p = (L0, L1, L4, L9, psi) in bounds
    subject to, at every region pose: reachable on the elbows-out branch, elbow angles within
               [beta_min, pi - beta_min] (a margin from the arms' singularities), elbows at
               least ``base_clearance`` above the base.

Two stages, both deterministic:
1. global: ``scipy.optimize.differential_evolution`` (seeded, vectorised over the population)
   on -GII with a feasibility-first penalty (an infeasible geometry scores 1 + its largest
   constraint violation, worse than any feasible one, whose score lies in [-1, 0]);
2. local: the minimax as a smooth constrained problem in epigraph form, as ref. 17 does
   (Stocco, Salcudean & Sassani 1998), solved by SLSQP from the best DE point:
       maximise w  s.t.  ln s_min,i - u_c >= 0,  v_c - ln s_max,i >= 0,  u_c - v_c - w >= 0
   for every region point i and criterion c in (kinematic, force), plus the per-point
   constraints; then GII = exp(w). The result is kept only if it is feasible and no worse.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from fmus.common.geometry import Geometry, Task
from cosim.design.gii import (CONSTRAINTS, PARAMS, DesignError, Evaluation, Limits, Region, as_geometry, batch,
                  constraint_values, evaluate, indices, violation)


#: Largest tilt of the coupler L9 from level at the work point that the psi bounds allow.
MAX_COUPLER_TILT = math.radians(45.0)


@dataclass(frozen=True)
class Bounds:
    """Box bounds of the design variables (lengths [m], psi [rad]).

    Why these: L0 >= 0.05 m leaves room for the two base motors side by side; no link is
    longer than the beam's 0.29 m plus a little (a desktop mechanism as in Fig. 3); the coupler
    L9, which carries the F/T sensor in its middle, is 0.04 to 0.20 m. psi keeps the coupler
    within +-45 deg of level at the work point (``Settings.default``: zeta0 -+ 45 deg, here
    -60..30 deg): beyond that the arms end up crossed (a psi near 180 deg swaps N and M, the
    best unconstrained GII, 0.155, has crossed arms). The GII rewards a long coupler (a
    rotation about the tip differs from a translation only through the coupler's width) and
    a narrow base, so the optimum sits on L9's upper and L0's lower bound: those two bounds
    are design decisions, reported with the result.
    """

    L0: tuple[float, float] = (0.05, 0.30)
    L1: tuple[float, float] = (0.08, 0.30)
    L4: tuple[float, float] = (0.08, 0.30)
    L9: tuple[float, float] = (0.04, 0.20)
    psi: tuple[float, float] = (math.radians(-60.0), math.radians(30.0))

    def __post_init__(self) -> None:
        for name in PARAMS:
            lo, hi = getattr(self, name)
            unit = "rad" if name == "psi" else "m"
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise DesignError(f"bounds of {name} must be finite, got ({lo!r}, {hi!r}) {unit}")
            if lo > hi:
                raise DesignError(f"bounds of {name} are inverted: lower {lo!r} {unit} > upper {hi!r} {unit}")
            if name != "psi" and lo <= 0.0:
                raise DesignError(f"lower bound of {name} must be a positive length, got {lo!r} m")

    def array(self) -> np.ndarray:
        """(5, 2) lower and upper bounds in ``PARAMS`` order."""
        return np.array([getattr(self, k) for k in PARAMS], dtype=float)

    def as_dict(self) -> dict:
        return {k: list(getattr(self, k)) for k in PARAMS}

    @classmethod
    def from_dict(cls, d: dict) -> "Bounds":
        unknown = set(d) - set(PARAMS)
        if unknown:
            raise DesignError(f"unknown bounds {sorted(unknown)}; known: {list(PARAMS)}")
        return cls(**{k: (float(v[0]), float(v[1])) for k, v in d.items()})


@dataclass(frozen=True)
class Settings:
    """Everything that determines the optimum (recorded in the parameter file's provenance)."""

    region: Region
    bounds: Bounds = field(default_factory=Bounds)
    limits: Limits = field(default_factory=Limits)
    L10: float = 0.29
    seed: int = 7
    popsize: int = 24  # DE members per design variable
    maxiter: int = 300
    tol: float = 1e-8
    local: bool = True  # SLSQP minimax refinement
    n_starts: int = 6  # local starts from the Sobol sample, besides the DE optimum
    sample_log2: int = 11  # Sobol sample of 2^11 geometries

    @classmethod
    def default(cls, task: Task | None = None) -> "Settings":
        task = Task.default() if task is None else task
        psi = (task.zeta0 - MAX_COUPLER_TILT, task.zeta0 + MAX_COUPLER_TILT)
        return cls(region=Region.from_task(task), bounds=Bounds(psi=psi), L10=task.L10,
                   limits=Limits(L_c=task.L10))

    def as_dict(self) -> dict:
        return {"region": self.region.as_dict(), "bounds": self.bounds.as_dict(),
                "limits": asdict(self.limits), "L10": self.L10, "seed": self.seed,
                "popsize": self.popsize, "maxiter": self.maxiter, "tol": self.tol, "local": self.local,
                "n_starts": self.n_starts, "sample_log2": self.sample_log2}

    @classmethod
    def from_dict(cls, d: dict) -> "Settings":
        known = {"region", "bounds", "limits", "L10", "seed", "popsize", "maxiter", "tol", "local",
                 "n_starts", "sample_log2"}
        unknown = set(d) - known
        if unknown:
            raise DesignError(f"unknown design settings {sorted(unknown)}; known: {sorted(known)}")
        kw = {k: v for k, v in d.items() if k not in ("region", "bounds", "limits")}
        return cls(region=Region.from_dict(d["region"]),
                   bounds=Bounds.from_dict(d.get("bounds", {})),
                   limits=Limits(**{k: float(v) for k, v in d.get("limits", {}).items()}), **kw)


class Result(NamedTuple):
    geometry: Geometry
    evaluation: Evaluation  # index, its two parts, worst points, at the optimum
    settings: Settings
    stages: dict  # what each stage found (for the report)


def _score(params: np.ndarray, pts: np.ndarray, s: Settings) -> np.ndarray:
    """DE objective for geometries (..., 5): -GII if feasible, else 1 + violation."""
    b = batch(params, pts, s.L10, s.limits.L_c)
    v = violation(b, s.limits, float(pts[:, 0].min()))
    return np.where(v > 0.0, 1.0 + v, -indices(b)["gii"])


def _epigraph(s: Settings, pts: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """SLSQP functions on z = (scaled p (5), u_k, v_k, u_f, v_f, w); p = lo + z (hi - lo)."""
    span = hi - lo
    x_edge = float(pts[:, 0].min())

    def parts(zs: np.ndarray) -> np.ndarray:
        """Constraint vectors for a stack of z (m, 10) -> (m, n_con)."""
        b = batch(lo + zs[:, :5] * span, pts, s.L10, s.limits.L_c)
        u_k, v_k, u_f, v_f, w = (zs[:, 5 + i, None] for i in range(5))
        with np.errstate(divide="ignore"):
            lk, lf = np.log(b.kin_sv), np.log(b.force_sv)
        con = [lk[..., 0] - u_k, v_k - lk[..., 1], lf[..., 0] - u_f, v_f - lf[..., 1],
               u_k - v_k - w, u_f - v_f - w,
               constraint_values(b, s.limits, x_edge).reshape(len(zs), -1) * 10.0]
        return np.nan_to_num(np.concatenate(con, axis=-1), nan=-1e3, posinf=1e3, neginf=-1e3)

    def fun(z):
        return -z[9]

    def jac_fun(z):
        g = np.zeros_like(z)
        g[9] = -1.0
        return g

    def con(z):
        return parts(z[None])[0]

    def jac_con(z):
        # forward differences in one vectorised call over the 10 perturbed points
        h = 1e-7
        zs = np.vstack((z, z + h * np.eye(z.size)))
        c = parts(zs)
        return ((c[1:] - c[0]) / h).T

    return fun, jac_fun, con, jac_con


def _local(s: Settings, pts, lo, hi, fixed, span, z_start) -> tuple[np.ndarray, float, dict]:
    """SLSQP on the epigraph minimax from one start (scaled p in [0, 1]^5) -> (p, score, info)."""
    p0 = lo + z_start * span * ~fixed
    b = batch(p0, pts, s.L10, s.limits.L_c)
    with np.errstate(divide="ignore"):
        lk, lf = np.log(b.kin_sv), np.log(b.force_sv)
    u_k, v_k, u_f, v_f = lk[:, 0].min(), lk[:, 1].max(), lf[:, 0].min(), lf[:, 1].max()
    z0 = np.nan_to_num(np.concatenate((z_start, [u_k, v_k, u_f, v_f, min(u_k - v_k, u_f - v_f)])),
                       nan=-30.0, posinf=30.0, neginf=-30.0)
    fun, jfun, con, jcon = _epigraph(s, pts, lo, lo + span)
    zb = [(0.0, 0.0) if f else (0.0, 1.0) for f in fixed] + [(None, None)] * 5
    loc = minimize(fun, z0, jac=jfun, bounds=zb, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": con, "jac": jcon}],
                   options={"maxiter": 200, "ftol": 1e-12})
    p = lo + np.clip(loc.x[:5], 0.0, 1.0) * span * ~fixed
    sc = float(_score(p, pts, s))
    return p, sc, {"gii": -sc if sc <= 0 else None, "success": bool(loc.success), "nit": int(loc.nit),
                   "start": p0.tolist(), "params": p.tolist()}


def _distinct_starts(scores: np.ndarray, z: np.ndarray, k: int, min_dist: float) -> list[int]:
    """Indices of the k best feasible samples, pairwise at least min_dist apart (scaled)."""
    chosen: list[int] = []
    for i in np.argsort(scores, kind="stable"):
        if scores[i] >= 0.0 or len(chosen) == k:  # infeasible from here on, or enough
            break
        if all(np.linalg.norm(z[i] - z[j]) >= min_dist for j in chosen):
            chosen.append(int(i))
    return chosen


def optimise(settings: Settings | None = None) -> Result:
    """Maximise the GII; DesignError if no geometry in the bounds reaches the region.

    Global stage: differential evolution; local stage: the SLSQP minimax from the DE optimum
    and from the ``n_starts`` best mutually distant points of a seeded Sobol sample of the
    bounds (the GII has several basins of nearly equal height, e.g. a level coupler on a
    narrow base and a steep coupler on a wide one, and one DE run can settle in either).
    """
    s = Settings.default() if settings is None else settings
    pts = s.region.points()
    bnds = s.bounds.array()
    lo, hi = bnds[:, 0], bnds[:, 1]
    fixed = hi <= lo  # equal bounds pin a variable
    span = np.where(fixed, 1.0, hi - lo)

    def de_obj(zT):  # DE passes (5, S) when vectorized
        z = np.atleast_2d(zT.T)
        return _score(lo + z * span * ~fixed, pts, s)

    de = differential_evolution(de_obj, [(0.0, 1.0)] * 5, seed=s.seed, popsize=s.popsize,
                                maxiter=s.maxiter, tol=s.tol, polish=False, vectorized=True,
                                updating="deferred", init="sobol")
    best_z = np.clip(de.x, 0.0, 1.0)
    best_p = lo + best_z * span * ~fixed
    best_score = float(de.fun)
    stages = {"differential_evolution": {"gii": -best_score if best_score <= 0 else None,
                                         "nfev": int(de.nfev), "nit": int(de.nit),
                                         "params": best_p.tolist()}}
    # Sobol sample: more starts for the local stage, and a second chance to find a feasible point
    z_sob = qmc.Sobol(d=5, scramble=True, seed=s.seed).random_base2(s.sample_log2)
    sc_sob = _score(lo + z_sob * span * ~fixed, pts, s)
    if best_score > 0.0 and sc_sob.min() < best_score:
        best_score, best_z = float(sc_sob.min()), z_sob[int(np.argmin(sc_sob))]
        best_p = lo + best_z * span * ~fixed
    if best_score > 0.0:
        b = batch(best_p, pts, s.L10, s.limits.L_c)
        cv = constraint_values(b, s.limits, float(pts[:, 0].min()))
        i, j = np.unravel_index(np.argmin(cv), cv.shape)
        x = pts[i]
        raise DesignError(
            f"no geometry inside the bounds reaches the whole region on the elbows-out branch with "
            f"the required margins: the best one found still violates a constraint by {best_score - 1:.4g} "
            f"({CONSTRAINTS[j]}) at the region pose (x_T = {x[0]:.4f} m, y_T = {x[1]:.4f} m, zeta = "
            f"{math.degrees(x[2]):.2f} deg). Shrink or move the region, relax the limits "
            f"(min elbow angle {math.degrees(s.limits.min_elbow_angle):.1f} deg, base clearance "
            f"{s.limits.base_clearance:.3f} m, workpiece clearance {s.limits.workpiece_clearance:.3f} m) "
            f"or widen the bounds {s.bounds.as_dict()}")

    if s.local:
        starts = [best_z] + [z_sob[i] for i in _distinct_starts(sc_sob, z_sob, s.n_starts, 0.15)]
        stages["slsqp_minimax"] = []
        for z0 in starts:
            p, sc, info = _local(s, pts, lo, hi, fixed, span, z0)
            stages["slsqp_minimax"].append(info)
            if sc < best_score - 1e-12:
                best_p, best_score = p, sc
    geom = as_geometry(best_p, s.L10)
    return Result(geom, evaluate(geom, s.region, s.limits), s, stages)


def random_geometries(bounds: Bounds, n: int, seed: int = 0) -> np.ndarray:
    """n uniform random geometries inside the bounds, (n, 5)."""
    b = bounds.array()
    return b[:, 0] + np.random.default_rng(seed).random((n, 5)) * (b[:, 1] - b[:, 0])


def scores(params: np.ndarray, settings: Settings) -> tuple[np.ndarray, np.ndarray]:
    """(GII, feasible) for geometries (m, 5) over the settings' region."""
    b = batch(params, settings.region.points(), settings.L10, settings.limits.L_c)
    return indices(b)["gii"], violation(b, settings.limits, float(settings.region.points()[:, 0].min())) == 0.0
