"""Figure of the conditioning over the workspace with the task region marked (``cosim design``).

Two panels, the kinematic and the force local isotropy (sigma_min / sigma_max at each tip
position, zeta = the region's middle orientation, 0 where the elbows-out chain cannot reach or
violates the design limits), the region's box, the surface, the worst points of the region
and the mechanism drawn at the work point. matplotlib is imported here only, never by the
model layer, so that the FMUs that bundle ``fmus`` do not need it.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fmus.common import kinematics as kin
from cosim.design.gii import as_params, batch, constraint_values, local_conditioning
from cosim.design.optimise import Result


def conditioning_map(result: Result, n: int = 181):
    """Tip-position grid around the region (wide enough to show the mechanism) and both local
    indices on it."""
    reg, lim = result.settings.region, result.settings.limits
    xs = np.linspace(reg.x_min - 0.30, reg.x_max + 0.15, n)
    ys = np.linspace(reg.y_min - 0.20, reg.y_max + 0.20, n)
    X, Y = np.meshgrid(xs, ys)
    z_mid = 0.5 * (reg.zeta_min + reg.zeta_max)
    pts = np.stack((X.ravel(), Y.ravel(), np.full(X.size, z_mid)), axis=-1)
    p = as_params(result.geometry)
    loc = local_conditioning(p, pts, result.geometry.L10, lim.L_c)
    b = batch(p, pts, result.geometry.L10, lim.L_c)
    ok = np.all(constraint_values(b, lim, reg.x_min)[..., :5] >= 0.0, axis=-1)  # reach, margins, base
    return X, Y, {k: np.where(ok, v, np.nan).reshape(X.shape) for k, v in loc.items()}


def plot(result: Result, path: Path | str, task=None) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    reg = result.settings.region
    g, ev = result.geometry, result.evaluation
    X, Y, maps = conditioning_map(result)
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.0))
    fig.subplots_adjust(left=0.06, right=0.97, top=0.88, bottom=0.25, wspace=0.18)
    titles = {"kinematic": f"kinematic, GII = {ev.kinematic:.3f}", "force": f"tip force, GII = {ev.force:.3f}"}
    z_mid = 0.5 * (reg.zeta_min + reg.zeta_max)
    for ax, name in zip(axes, ("kinematic", "force")):
        ax.set_facecolor("0.85")  # unreachable or outside the design limits
        im = ax.pcolormesh(X, Y, maps[name], shading="auto", cmap="viridis", vmin=0.0,
                           vmax=np.nanmax(maps[name]) if np.any(np.isfinite(maps[name])) else 1.0)
        fig.colorbar(im, ax=ax, label=r"local $\sigma_{min}/\sigma_{max}$", shrink=0.8)
        edge = reg.x_min - result.settings.limits.workpiece_clearance
        ax.add_patch(Rectangle((reg.x_min, Y.min()), X.max() - reg.x_min,
                               reg.y_max - Y.min(), fill=False, hatch="//", ec="0.5", lw=0, zorder=3,
                               label="workpiece (below the surface)"))
        ax.axvline(edge, color="0.4", ls=":", lw=1, label="joints stay left of this line")
        ax.add_patch(Rectangle((reg.x_min, reg.y_min), reg.x_max - reg.x_min, reg.y_max - reg.y_min,
                               fill=False, ec="red", lw=2, label="task region (undeflected tip)"))
        ax.axhline(reg.y_max, color="k", ls="--", lw=1, label="surface")
        for key, marker in ((f"{name}_min", "v"), (f"{name}_max", "^")):
            (x, y, z), v = ev.worst[key]
            ax.plot(x, y, marker, color="orange", ms=9, mec="k",
                    label=f"{key.replace('_', ' sigma ')} = {v:.3g} at zeta = {math.degrees(z):.1f} deg")
        # the mechanism at the region's middle pose
        x0, y0 = 0.5 * (reg.x_min + reg.x_max), reg.y_max
        try:
            th = kin.inverse_kinematics(g, x0, y0, z_mid)
            pa = kin.arm_points(g, th)
            xP, yP, _ = kin.coupler_pose(g, th)
            for a, b in ((pa.A, pa.B), (pa.B, pa.N), (pa.Ap, pa.Bp), (pa.Bp, pa.M), (pa.M, pa.N)):
                ax.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=2.5)
            ax.plot([xP, x0], [yP, y0], color="0.3", lw=1.5, ls="-.", label="mechanism at the region's middle")
            ax.plot([pa.A[0], pa.Ap[0]], [0, 0], "k-", lw=4)
        except kin.UnreachablePose:
            pass
        ax.set_title(titles[name])
        ax.set_xlabel(r"tip $x_T$ [m]")
        ax.set_ylabel(r"tip $y_T$ [m]")
        ax.set_aspect("equal")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7.5, ncol=2, frameon=False)
    fig.suptitle(f"GII design: L0 = {g.L0:.4f}, L1 = {g.L1:.4f}, L4 = {g.L4:.4f}, L9 = {g.L9:.4f} m, "
                 f"psi = {math.degrees(g.psi):.2f} deg; map at zeta = {math.degrees(z_mid):.1f} deg; "
                 f"GII = {ev.gii:.4f}", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
