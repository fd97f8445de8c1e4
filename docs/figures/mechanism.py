"""Draw docs/figures/mechanism.png: the manipulator at its work point, from the model's own
geometry (fmus/common/geometry.py through cosim.kinematics), labelled with what
docs/controllers.md names: the base joints, the links and their lengths, the absolute
joint angles theta1..theta4 (zero along +x, positive counter-clockwise), the clamp P and its
angle psi, the beam, the tip, the surface and the force/torque sensor frame.

    .venv/bin/python docs/figures/mechanism.py [--out docs/figures/mechanism.png]
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def draw(out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Arc, FancyArrowPatch

    from cosim import kinematics as kin

    g, task = kin.geometry(), kin.task()
    zeta0 = task.zeta0
    theta = kin.inverse(*task.T0, zeta0)
    p = kin.points(theta)
    y_s = kin.surface_y()

    fig, ax = plt.subplots(figsize=(9.0, 6.6), dpi=110)
    ax.set_aspect("equal")
    link = dict(color="tab:blue", lw=3, solid_capstyle="round", zorder=3)

    def seg(a, b, label, off=(0.0, 0.0), **kw):
        ax.plot([a[0], b[0]], [a[1], b[1]], **{**link, **kw})
        if label:
            m = 0.5 * (np.asarray(a) + np.asarray(b))
            ax.annotate(label, m, xytext=off, textcoords="offset points", fontsize=9,
                        ha="center", va="center", color=kw.get("color", "tab:blue"))

    # base
    ax.plot([p["Ap"][0] - 0.03, p["A"][0] + 0.03], [0, 0], color="k", lw=1.2)
    for x in np.linspace(p["Ap"][0] - 0.03, p["A"][0] + 0.03, 9):
        ax.plot([x, x - 0.008], [0, -0.008], color="k", lw=0.8)
    seg(p["Ap"], p["A"], f"L0 = {g.L0 * 1e3:.1f} mm", off=(0, -26), color="k", lw=1.5)
    # the arms and the coupler
    seg(p["A"], p["B"], f"L1 = {g.L1 * 1e3:.1f} mm", off=(24, 0))
    seg(p["B"], p["N"], f"L4 = {g.L4 * 1e3:.1f} mm", off=(-48, -6))
    seg(p["Ap"], p["Bp"], f"L1", off=(-12, 0))
    seg(p["Bp"], p["M"], f"L4", off=(-12, 0))
    ax.plot(*np.array([p["M"], p["N"]]).T, **{**link, "color": "tab:purple"})
    ax.annotate(f"L9 = {g.L9 * 1e3:.0f} mm (coupler M-N)", 0.7 * p["M"] + 0.3 * p["N"],
                xytext=(0, 12), textcoords="offset points", fontsize=9, ha="center",
                color="tab:purple")
    # the beam: undeflected (dashed) and bent
    ax.plot([p["P"][0], p["T"][0]], [p["P"][1], p["T"][1]], ls="--", color="tab:green", lw=1.2)
    chain = _chain(kin, theta, [0.04] * 5)  # 0.2 rad at the tip, as under load (equal layout)
    ax.plot(chain[:, 0], chain[:, 1], color="tab:green", lw=2.2, zorder=3)
    ax.annotate(f"L10 = {g.L10 * 1e3:.0f} mm (beam; dashed: undeflected)",
                0.4 * p["P"] + 0.6 * p["T"] + np.array([0.0, -0.022]), ha="center", va="center",
                fontsize=9, color="tab:green", rotation=math.degrees(zeta0),
                rotation_mode="anchor")
    # joints
    names = {"A": "A", "Ap": "A'", "B": "B", "Bp": "B'", "N": "N", "M": "M", "P": "P: clamp, F/T sensor S\n(x_S out of the page)",
             "T": "T (tip)"}
    offs = {"A": (6, 6), "Ap": (-8, 6), "B": (10, 0), "Bp": (-14, 0), "N": (8, 8),
            "M": (-14, 8), "P": (-14, -34), "T": (6, -14)}
    for key, label in names.items():
        pt = p[key]
        ax.plot(*pt, "o", ms=6, mfc="white", mec="k", zorder=5)
        ax.annotate(label, pt, xytext=offs[key], textcoords="offset points", fontsize=9,
                    ha="right" if offs[key][0] < 0 else "left")
    ax.plot(*chain[-1], "o", ms=5, color="tab:green", zorder=5)
    ax.annotate("bent tip", chain[-1], xytext=(6, 4), textcoords="offset points", fontsize=8,
                color="tab:green")

    # joint angles: absolute, from +x, counter-clockwise positive
    def angle(at, ang, r, label):
        a0, a1 = 0.0, math.degrees(ang)
        lo, hi = min(a0, a1), max(a0, a1)
        ax.plot([at[0], at[0] + 1.25 * r], [at[1], at[1]], color="0.5", lw=0.8, ls=":")
        ax.add_patch(Arc(at, 2 * r, 2 * r, theta1=lo, theta2=hi, color="tab:red", lw=1))
        mid = math.radians(0.5 * (a0 + a1))
        ax.annotate(label, (at[0] + 1.15 * r * math.cos(mid), at[1] + 1.15 * r * math.sin(mid)),
                    fontsize=9, color="tab:red", ha="center", va="center")
        tip_ang = math.radians(a1)
        ax.add_patch(FancyArrowPatch(
            (at[0] + r * math.cos(tip_ang - 0.15 * np.sign(ang)), at[1] + r * math.sin(tip_ang - 0.15 * np.sign(ang))),
            (at[0] + r * math.cos(tip_ang), at[1] + r * math.sin(tip_ang)),
            arrowstyle="-|>", mutation_scale=8, color="tab:red"))

    angle(p["A"], theta[0], 0.035, "θ1")
    angle(p["B"], theta[1], 0.035, "θ2")
    angle(p["Ap"], theta[2], 0.075, "θ3")
    angle(p["Bp"], theta[3], 0.035, "θ4")
    # the clamp angle psi from M -> N to the beam
    phi9 = math.atan2(*(p["N"] - p["M"])[::-1])
    r = 0.06
    ax.plot([p["P"][0], p["P"][0] + 1.3 * r * math.cos(phi9)],
            [p["P"][1], p["P"][1] + 1.3 * r * math.sin(phi9)], color="0.5", lw=0.8, ls=":")
    ax.add_patch(Arc(p["P"], 2 * r, 2 * r, theta1=math.degrees(zeta0), theta2=math.degrees(phi9),
                     color="tab:orange", lw=1.2))
    ax.annotate(f"ψ = {math.degrees(g.psi):.2f}° (clamp)", (p["P"][0] + 0.02, p["P"][1] + 0.012),
                fontsize=9, color="tab:orange")

    # the sensor frame at P: z_S along the beam, y_S its clockwise normal, x_S out of the page
    c, s = math.cos(zeta0), math.sin(zeta0)
    L = 0.04
    for (dx, dy), lab in (((c, s), "z_S"), ((s, -c), "y_S")):
        ax.add_patch(FancyArrowPatch(p["P"], (p["P"][0] + L * dx, p["P"][1] + L * dy),
                                     arrowstyle="-|>", mutation_scale=10, color="tab:brown",
                                     lw=1.4, zorder=6))
        ax.annotate(lab, (p["P"][0] + 1.15 * L * dx, p["P"][1] + 1.15 * L * dy), fontsize=9,
                    color="tab:brown")
    ax.plot(*p["P"], marker="o", ms=11, mfc="none", mec="tab:brown", zorder=6)

    # the surface and its normal
    x0, x1 = p["T"][0] - 0.09, p["T"][0] + 0.08
    ax.fill_between([x0, x1], y_s - 0.02, y_s, color="0.85", zorder=1)
    ax.plot([x0, x1], [y_s, y_s], color="k", lw=1.2)
    ax.annotate(f"surface y = {y_s * 1e3:.1f} mm", (x1, y_s - 0.02), xytext=(-4, -10),
                textcoords="offset points", fontsize=9, ha="right")
    ax.add_patch(FancyArrowPatch((x1 - 0.01, y_s), (x1 - 0.01, y_s + 0.03), arrowstyle="-|>",
                                 mutation_scale=10, color="k"))
    ax.annotate("n = +y", (x1 - 0.007, y_s + 0.024), fontsize=8)

    # the base frame
    ax.add_patch(FancyArrowPatch((0, 0), (0.03, 0), arrowstyle="-|>", mutation_scale=10, color="k"))
    ax.add_patch(FancyArrowPatch((0, 0), (0, 0.03), arrowstyle="-|>", mutation_scale=10, color="k"))
    ax.annotate("x", (0.032, 0.004), fontsize=9)
    ax.annotate("y", (0.003, 0.032), fontsize=9)
    ax.annotate(f"base frame at the middle of A'A; A = (+L0/2, 0), A' = (-L0/2, 0)\n"
                f"angles absolute from +x, positive counter-clockwise; τi > 0 drives θi up\n"
                f"beam angle ζ = angle(M→N) + ψ ({math.degrees(zeta0):.0f}° at the work point); "
                f"normal force > 0 pressing on the surface (n = +y)",
                (-0.23, -0.085), fontsize=8)

    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("The manipulator at the work point (shipped geometry, cosim.kinematics)",
                 fontsize=10)
    ax.grid(alpha=0.25)
    xs = np.concatenate([[v[0] for v in p.values()], [x0, x1, -0.23]])
    ax.set_xlim(xs.min() - 0.02, xs.max() + 0.02)
    ax.set_ylim(-0.095, max(v[1] for v in p.values()) + 0.05)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _chain(kin, theta, delta):
    """The bent beam's points from P to the tip (the plant's equal sub-links)."""
    pts = [kin.points(theta, delta=delta)["P"]]
    for k in range(1, len(delta) + 2):
        sub = list(delta[:k - 1])
        # the tip of the first k sub-links: a shorter beam with the same sub-link length
        n = len(delta) + 1
        geom = kin.geometry()
        import dataclasses
        short = dataclasses.replace(geom, L10=geom.L10 * k / n)
        pts.append(kin.tip(theta, delta=sub, geom=short, layout="equal") if sub
                   else kin.tip(theta, geom=short))
    return np.array(pts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "mechanism.png"))
    args = ap.parse_args(argv)
    print(f"wrote {draw(Path(args.out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
