"""Co-simulation fidelity (docs/fidelity.md): the co-simulation against the monolithic reference.

:func:`compare` runs one scenario twice, as the co-simulation of the FMUs (cosim.engine.master) and
as the monolithic reference (cosim.reference.model), and measures how far apart they are:

- ``max_force_difference`` [N]: the normal contact force the environment feels,
  ``[metrics] force_actual`` (``environment.force_normal``: the environment's exact law at the
  co-simulated tip, against the same law at the reference's tip);
- ``max_position_difference`` [m]: the TRUE tip position along the surface,
  ``[metrics] position_actual`` (``plant.tip_x``), not the controller's estimate;
- ``max_deflection_difference`` [rad]: ``[metrics] deflection`` (``plant.beam_deflection``,
  the beam's tip rotation);

each the largest absolute difference at the communication points of the scenario's error
window (``[metrics] window``: the window its errors are scored over, which leaves out the
start-up transient; the whole run without one). The same three over the whole run are kept
beside them (``whole_run``). The bounds are 1 % of the run's peak desired force
and 0.05 mm.

Exact sensors. By default both runs read the plant's encoders exactly (``encoder_ppr = 0``)
and without F/T noise. With the shipped 1024-pulse encoders the closed loop is not
reproducible below the encoder count: a difference of 1e-10 m decides whether a count flips
at one sample or the next, the torque jumps by a count's worth of PID action, and two
REFERENCES that differ only in solver tolerance (rtol 1e-6 against 1e-8, each accurate to
1e-5 um) end 53 um and 10 mN apart after 4 s of rigid-30s (measured; the same as the
co-simulation against the reference). That is the controller's sensitivity to its
quantised input, not coupling error, so the coupling is judged with the quantiser off in
both runs; ``exact_sensors=False`` (``cosim compare --quantised``) compares the scenario as
shipped.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from cosim.results.files import _clean  # JSON-safe copy: non-finite floats to null, numpy scalars to Python
from cosim.formats.scenario import Scenario

__all__ = ["POSITION_BOUND", "FORCE_BOUND_FRACTION", "SIGNALS", "Comparison", "exact_sensors",
           "differences", "compare", "write", "plot"]

#: max_position_difference < 0.05 mm
POSITION_BOUND = 5e-5
#: max_force_difference < 1 % of the peak desired force
FORCE_BOUND_FRACTION = 0.01
#: (name in the results, [metrics] role, unit)
SIGNALS = (("force", "force_actual", "N"), ("position", "position_actual", "m"),
           ("deflection", "deflection", "rad"))
_EXACT = {"encoder_ppr": 0, "noise_force": 0.0, "noise_moment": 0.0}


def exact_sensors(sc: Scenario) -> Scenario:
    """`sc` with the plant's encoders exact and its F/T noise off (module docstring)."""
    from cosim.reference.model import ROLE_OF_MODEL
    plant = next((i.name for i in sc.instances if ROLE_OF_MODEL.get(i.fmu) == "plant"), "plant")
    return sc.with_parameters({f"{plant}.{k}": v for k, v in _EXACT.items()})


def _keys(sc: Scenario) -> Dict[str, str]:
    roles = sc.metrics.variables()
    out = {}
    for name, role, _ in SIGNALS:
        if role not in roles:
            raise sc.error(f"metrics.{role}", "not set: the comparison needs it")
        out[name] = roles[role]
    out["force_desired"] = roles.get("force_desired")
    return out


def _common(a, b) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, rows of a, rows of b) at the communication points both runs reached."""
    ka = np.round(a.time * 1e9).astype(np.int64)
    kb = np.round(b.time * 1e9).astype(np.int64)
    common, ia, ib = np.intersect1d(ka, kb, assume_unique=True, return_indices=True)
    return common * 1e-9, ia, ib


def differences(a, b, sc: Scenario, window: Optional[Tuple[float, float]] = "scenario") -> Dict:
    """max |a - b| of the compared signals (module docstring) at the communication points
    both RunResults reached, inside `window` ("scenario": the scenario's error window; None:
    the whole run). Keys max_force_difference, max_position_difference,
    max_deflection_difference, the time of each largest difference (t_max_force_difference,
    ...), plus 'window' (the span used) and 'points'."""
    keys = _keys(sc)
    t, ia, ib = _common(a, b)
    if window == "scenario":
        window = sc.metrics.window
    if window is not None and len(t):
        lo, hi = window[0], min(window[1], float(t[-1]))
        eps = 1e-9 * max(1.0, abs(hi))
        sel = (t >= lo - eps) & (t <= hi + eps)
    else:
        sel = np.ones(len(t), dtype=bool)
        lo, hi = (float(t[0]), float(t[-1])) if len(t) else (None, None)
    out: Dict = {"window": [lo, hi] if len(t) else None, "points": int(sel.sum())}
    for name, _, _ in SIGNALS:
        key = keys[name]
        if key not in a.names or key not in b.names or not sel.any():
            out[f"max_{name}_difference"] = out[f"t_max_{name}_difference"] = None
            continue
        d = np.abs(a.column(key)[ia][sel] - b.column(key)[ib][sel])
        out[f"max_{name}_difference"] = float(np.max(d)) if np.all(np.isfinite(d)) else math.inf
        out[f"t_max_{name}_difference"] = float(t[sel][int(np.argmax(d))])  # nan counts as max
    return out


@dataclass
class Comparison:
    """The outcome of :func:`compare` (RunResults of both runs and the measured figures)."""

    scenario: Scenario
    cosim: object                  # cosim.engine.result.RunResult
    reference: object              # cosim.engine.result.RunResult (coupling "monolithic")
    sensors: str                   # "exact" or "as shipped"
    window: Dict = field(default_factory=dict)
    whole_run: Dict = field(default_factory=dict)
    peak_desired_force: Optional[float] = None
    reference_stats: Dict = field(default_factory=dict)
    paths: List[Path] = field(default_factory=list)   # the files written (cosim.api.compare)
    notes: List[str] = field(default_factory=list)    # where they went instead, if they had to

    @property
    def bounds(self) -> Dict[str, Optional[float]]:
        fd = self.peak_desired_force
        return {"max_force_difference": None if fd is None else FORCE_BOUND_FRACTION * fd,
                "max_position_difference": POSITION_BOUND}

    def failures(self) -> list:
        """The bounds that do not hold (and failed runs), as readable lines."""
        out = []
        for label, r in (("co-simulation", self.cosim), ("reference", self.reference)):
            if not r.completed:
                out.append(f"the {label} stopped at t = {r.t_end:.6g} s: {r.error}")
        for key, bound in self.bounds.items():
            v = self.window.get(key)
            if v is None or bound is None:
                out.append(f"{key}: not available")
            elif not v < bound:
                unit = "mm" if "position" in key else "N"
                scale = 1e3 if unit == "mm" else 1.0
                where = self.over_bound().get(key)
                span = "" if not where else (f" (at {where['points']} points from t = "
                                             f"{where['first']:.4g} to {where['last']:.4g} s)")
                out.append(f"{key} = {v * scale:.4g} {unit} is not below {bound * scale:.4g} "
                           f"{unit}{span}")
        return out

    @property
    def passed(self) -> bool:
        return not self.failures()

    def over_bound(self) -> Dict[str, Optional[Dict]]:
        """Where the differences exceed their bounds inside the window: number of
        communication points and the first and last time (None: never)."""
        keys = _keys(self.scenario)
        t, ia, ib = _common(self.cosim, self.reference)
        win = self.window.get("window")
        sel = np.ones(len(t), dtype=bool)
        if win:
            sel = (t >= win[0] - 1e-9) & (t <= win[1] + 1e-9)
        out: Dict[str, Optional[Dict]] = {}
        for name, bkey in (("force", "max_force_difference"),
                           ("position", "max_position_difference")):
            bound, key = self.bounds[bkey], keys[name]
            if bound is None or key not in self.cosim.names or key not in self.reference.names:
                out[bkey] = None
                continue
            d = np.abs(self.cosim.column(key)[ia] - self.reference.column(key)[ib])
            hit = sel & ~(d < bound)
            out[bkey] = None if not hit.any() else {
                "points": int(hit.sum()), "first": float(t[hit][0]), "last": float(t[hit][-1])}
        return out

    def to_dict(self) -> Dict:
        keys = _keys(self.scenario)
        sc, c, r = self.scenario, self.cosim, self.reference
        doc = {
            "scenario": sc.name,
            "source": str(sc.source) if sc.source else None,
            "sensors": self.sensors,
            "signals": {f"max_{n}_difference": keys[n] for n, _, _ in SIGNALS},
            **{k: self.window.get(k) for k in ("max_force_difference", "max_position_difference",
                                               "max_deflection_difference",
                                               "t_max_force_difference",
                                               "t_max_position_difference",
                                               "t_max_deflection_difference")},
            "window": self.window.get("window"),
            "whole_run": {k: v for k, v in self.whole_run.items() if k != "points"},
            "peak_desired_force": self.peak_desired_force,
            "bounds": self.bounds,
            "passed": self.passed,
            "failures": self.failures(),
            "over_bound": self.over_bound(),
            "simulation": {"start": sc.simulation.start, "stop": sc.simulation.stop,
                           "step": sc.simulation.step, "algorithm": sc.simulation.algorithm,
                           "coupling": sc.simulation.coupling},
            "cosimulation": {"status": c.status, "error": c.error, "t_end": c.t_end,
                             "wall_time_s": c.wall_time_s, "order": c.order,
                             "coupling": c.coupling, "iterations": _iterations(c)},
            "reference": {"status": r.status, "error": r.error, "t_end": r.t_end,
                          "wall_time_s": r.wall_time_s, **self.reference_stats},
            "parameters": {i.name: dict(i.parameters) for i in sc.instances},
        }
        return _clean(doc)


def _iterations(result):
    it = getattr(result, "iterations", None)
    if not it:
        return None
    a = np.asarray(it)
    return {"mean": float(a.mean()), "max": int(a.max())}


def compare(sc: Scenario, *, exact: bool = True, options=None, fmu_dir=None,
            progress: bool = False, cosim_result=None, reference=None) -> Comparison:
    """Run `sc` as co-simulation and as reference and compare them (module docstring).

    exact: switch the plant's encoder quantisation and F/T noise off in both runs;
    options: cosim.reference.model.SolverOptions; fmu_dir: prebuilt FMUs (else built on demand);
    cosim_result: a co-simulation already run for this scenario (it is not run again);
    reference: a Comparison whose reference run is reused (same scenario and sensors; e.g.
    another coupling of the same scenario against the same yardstick).
    Raises ScenarioError for a scenario either run cannot set up."""
    from cosim.engine.master import run_system
    from cosim.reference.model import Reference
    from cosim.engine.system import build_system
    run_sc = exact_sensors(sc) if exact else sc
    if cosim_result is None:
        system = build_system(run_sc, fmu_dir=Path(fmu_dir) if fmu_dir else None)
        cosim_result = run_system(system, progress=progress)
    if reference is not None:
        ref_result, stats = reference.reference, dict(reference.reference_stats)
    else:
        ref = Reference(run_sc, options, order=cosim_result.order)
        ref_result = ref.run(progress=progress)
        stats = dict(ref.stats)
    keys = _keys(run_sc)
    fd = None
    for res in (cosim_result, ref_result):
        if keys["force_desired"] in res.names and len(res.time):
            col = res.column(keys["force_desired"])
            col = col[np.isfinite(col)]
            if col.size:
                fd = max(fd or 0.0, float(np.max(np.abs(col))))
    return Comparison(run_sc, cosim_result, ref_result, "exact" if exact else "as shipped",
                      differences(cosim_result, ref_result, run_sc),
                      differences(cosim_result, ref_result, run_sc, window=None), fd, stats)


def write(cmp: Comparison, out_dir, plot_figure: bool = True):
    """DIR/NAME.compare.json (and DIR/NAME.compare.png); returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = cmp.scenario.name
    paths = [out / f"{name}.compare.json"]
    paths[0].write_text(json.dumps(cmp.to_dict(), indent=2) + "\n")
    if plot_figure:
        paths.append(plot(cmp, out / f"{name}.compare.png"))
    return paths


def plot(cmp: Comparison, path) -> Path:
    """Both runs, signal by signal, and their differences against the bounds."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sc = cmp.scenario
    keys = _keys(sc)
    c, r = cmp.cosim, cmp.reference
    t, ic, ir = _common(c, r)
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    panels = (("force", "normal force [N]", 1.0), ("position", "tip x [mm]", 1e3),
              ("deflection", "beam deflection [rad]", 1.0))
    for ax, (name, label, scale) in zip(axes, panels):
        key = keys[name]
        if key in c.names:
            ax.plot(c.time, c.column(key) * scale, lw=1.2, label=f"co-simulation ({key})")
        if key in r.names:
            ax.plot(r.time, r.column(key) * scale, lw=1.0, ls="--", label="monolithic reference")
        if name == "force" and keys["force_desired"] in c.names:
            ax.plot(c.time, c.column(keys["force_desired"]), lw=0.8, color="0.5", label="desired")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    ax = axes[3]
    bounds = cmp.bounds
    for name, unit, bkey in (("force", "N", "max_force_difference"),
                             ("position", "m", "max_position_difference")):
        key = keys[name]
        if key in c.names and key in r.names and len(t):
            d = np.abs(c.column(key)[ic] - r.column(key)[ir])
            b = bounds[bkey]
            if b:
                ax.semilogy(t, np.maximum(d / b, 1e-12), lw=0.9,
                            label=f"|difference| / bound, {name}")
    ax.axhline(1.0, color="r", lw=0.8, ls=":", label="bound")
    if sc.metrics.window:
        ax.axvspan(*sc.metrics.window, color="0.93", zorder=0, label="compared window")
    ax.set_ylabel("difference / bound")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=8)
    w = cmp.window
    title = (f"{sc.name}: co-simulation vs monolithic reference ({cmp.sensors} sensors)\n"
             f"max differences: force {_fmt(w.get('max_force_difference'), 1e3)} mN, position "
             f"{_fmt(w.get('max_position_difference'), 1e6)} um, deflection "
             f"{_fmt(w.get('max_deflection_difference'), 1e3)} mrad")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _fmt(v, scale):
    return "-" if v is None else f"{v * scale:.3g}"
