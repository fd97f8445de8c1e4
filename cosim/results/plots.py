"""The paper's figures for one run (Figs. 7-15): desired and actual normal force, desired
and actual tip position along the surface, and the beam deflection (Fig. 11)."""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional

import numpy as np

__all__ = ["plot_run", "figure"]


def _limit_to(ax, t, ys, window, scale=1.0) -> None:
    """Scale `ax`'s y axis to the values inside the error window: a transient outside it (a
    zero output at t = 0, the tip 280 mm from its start) must not flatten what is scored."""
    if window is None:
        return
    inside = (t >= window[0]) & (t <= window[1])
    vals = [np.asarray(y)[inside] * scale for y in ys if y is not None]
    vals = [v[np.isfinite(v)] for v in vals]
    vals = [v for v in vals if v.size]
    if not vals:
        return
    lo, hi = min(float(v.min()) for v in vals), max(float(v.max()) for v in vals)
    pad = 0.08 * (hi - lo) or 0.05 * max(abs(hi), 1e-12)
    ax.set_ylim(lo - pad, hi + pad)


def plot_run(result, path, metrics: Optional[Dict] = None) -> Path:
    """The run's figure written to `path` (PNG)."""
    fig = figure(result, metrics)   # selects the Agg backend first
    import matplotlib.pyplot as plt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure(result, metrics: Optional[Dict] = None):
    """The run's figure (a matplotlib Figure; close it with plt.close)."""
    import matplotlib
    matplotlib.use("Agg")  # files only, no display needed
    import matplotlib.pyplot as plt
    from cosim.results.report import what_ran

    sc = result.scenario
    spec = sc.metrics
    roles = spec.variables()
    t = result.time

    def col(role):
        key = roles.get(role)
        return result.column(key) if key in result.names else None

    panels = [
        ("force", "normal force [N]", [("force_desired", "desired"), ("force_actual", "actual")], 1.0),
        ("position", "tip position along the surface [mm]",
         [("position_desired", "desired"), ("position_actual", "actual")], 1e3),
        ("errors", "tracking error", [], 1.0),
        ("deflection", "beam deflection [rad]", [("deflection", "plant tip rotation")], 1.0),
    ]
    est = "controller.deflection_est"
    # The controller's estimate is the one-spring deflection delta_1 = 2 v (Eq. 28), v the
    # beam's chord angle; the plant's beam_deflection is its tip rotation (1.5 v under a tip
    # load). Like is compared with like: the plant's own 2 v beside the estimate.
    chord = "plant.chord_angle"
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 10.5), sharex=True)
    for ax, (what, ylabel, lines, scale) in zip(axes, panels):
        drawn = False
        for role, label in sorted(lines, key=lambda x: x[1] == "desired"):  # desired on top
            y = col(role)
            if y is not None:
                desired = label == "desired"
                ax.plot(t, y * scale, label=f"{label} ({roles[role]})",
                        color="k" if desired else "tab:orange", ls="--" if desired else "-",
                        lw=1.0 if desired else 1.2, zorder=3 if desired else 2)
                drawn = True
        if what == "errors":
            fd, fa = col("force_desired"), col("force_actual")
            pd, pa = col("position_desired"), col("position_actual")
            # the window the errors were scored over (clipped to the time reached)
            scored = metrics.get("window") if metrics else spec.window
            if pd is not None and pa is not None:
                ax.plot(t, (pa - pd) * 1e3, color="tab:blue", lw=1.0,
                        label="position error, actual - desired [mm]")
                ax.set_ylabel("position error [mm]", color="tab:blue")
                _limit_to(ax, t, [pa - pd], scored, 1e3)
                drawn = True
            if fd is not None and fa is not None:
                ax2 = ax.twinx()
                ax2.plot(t, fa - fd, color="tab:red", lw=0.8, alpha=0.8)
                ax2.set_ylabel("force error [N]", color="tab:red")
                _limit_to(ax2, t, [fa - fd], scored)
                ax.plot([], [], color="tab:red", label="force error, actual - desired [N]")
                drawn = True
            if spec.window:
                ax.axvspan(*spec.window, color="0.92", zorder=0)
            ax.grid(True, alpha=0.3)
            if drawn:
                ax.legend(loc="upper left", fontsize=8)
            continue
        if what == "deflection" and chord in result.names:
            ax.plot(t, 2.0 * result.column(chord), color="tab:green", lw=1.2,
                    label=f"plant, one-spring equivalent delta_1 = 2 v (2 x {chord})")
            drawn = True
        if what == "deflection" and est in result.names:
            ax.plot(t, result.column(est), color="tab:blue", label=f"estimated delta_1 ({est})",
                    lw=1.0, alpha=0.8)
            drawn = True
        if spec.window and what in ("force", "position"):
            ax.axvspan(*spec.window, color="0.92", zorder=0, label="error window")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if drawn:
            ax.legend(loc="best", fontsize=8)
        else:
            ax.text(0.5, 0.5, "not recorded", transform=ax.transAxes, ha="center")
    axes[-1].set_xlabel("time [s]")
    swapped = what_ran(sc.swapped)
    if swapped:  # the description was written for the FMUs replaced: say what ran
        title = f"{sc.name}, run with {swapped}"
        if sc.description:
            title += f"\n(the scenario as written: {sc.description})"
    else:
        title = f"{sc.name}: {sc.description}" if sc.description else sc.name
    if metrics:
        fe, pe = metrics.get("max_force_error"), metrics.get("max_position_error")
        bits = []
        if fe is not None:
            bits.append(f"max force error {fe:.3g} N")
        if pe is not None:
            bits.append(f"max position error {pe * 1e3:.3g} mm")
        if bits:
            title += "\n" + ", ".join(bits)
    if not result.completed:
        title += f"\nFAILED at t = {result.t_end:.4g} s"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
