"""Scores of a run and the check of a scenario's [expect] bounds (plain functions on the record).

Metrics (SI units), with the error window [t_a, t_b] of ``[metrics] window`` (default: the
whole run):

- ``max_force_error``, ``rms_force_error`` [N]: |force_desired - force_actual| over the window;
- ``max_position_error``, ``rms_position_error`` [m]: |position_desired - position_actual|
  over the window;
- ``max_deflection`` [rad]: max |deflection| over the whole run;
- ``max_penetration`` [m]: max penetration over the whole run (the environment's
  ``penetration`` output);
- ``max_force_actual``, ``max_force_desired`` [N]: peaks over the whole run (stability);
- ``wall_time_s`` [s]: wall-clock time of the stepping; ``real_time_factor`` [1]: simulated
  seconds per wall-clock second (> 1: faster than real time);
- ``window`` [s]: the error window actually used (clipped to the time reached; None, with
  ``window_planned``, when the run ended before the window opened);
- ``contact_lost_at`` [s]: the first recorded time after ``[expect] contact_after`` at
  which the contact signal is at or below the threshold (None: contact kept);
- ``contact_fraction`` [1]: of the loaded points, the fraction in contact (contact signal
  above the threshold): 1 when the contact holds wherever a force is asked for, lower when
  it chatters. Loaded: desired force above the contact threshold, from ``[expect]
  contact_after`` (the scenario's loaded phase) or else from the window's start, to the end.
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional

import numpy as np

from cosim.formats.scenario import Expect, MetricsSpec

__all__ = ["compute", "check_expectations", "UNITS"]

UNITS = {
    "max_force_error": "N", "rms_force_error": "N", "max_position_error": "m",
    "rms_position_error": "m", "max_deflection": "rad", "max_penetration": "m",
    "max_force_actual": "N", "max_force_desired": "N", "wall_time_s": "s",
    "real_time_factor": "1", "contact_fraction": "1",
}


def _num(x) -> Optional[float]:
    return None if x is None else float(x)


def compute(result, spec: Optional[MetricsSpec] = None, contact_after: Optional[float] = None) -> Dict:
    """The metrics of a RunResult (cosim.engine.result) under `spec` (default: the scenario's)."""
    sc = result.scenario
    spec = spec or sc.metrics
    t = result.time
    cols = {}
    for role, key in spec.variables().items():
        if key in result.names:
            cols[role] = result.column(key)
    a, b = spec.window or (sc.simulation.start, sc.simulation.stop)
    b_used = min(b, float(t[-1])) if len(t) else a
    eps = 1e-9 * max(1.0, abs(b))
    win = (t >= a - eps) & (t <= b_used + eps)
    # a run that ended before the window opened has no error window: say so, not
    # "errors over t = 1 .. 0.502 s"
    out: Dict = {"window": [a, b_used] if b_used >= a else None}
    if b_used < a:
        out["window_planned"] = [a, b]

    def err(des, act, name):
        if des in cols and act in cols and win.any():
            e = np.abs(cols[des][win] - cols[act][win])
            out[f"max_{name}_error"] = float(np.max(e))
            out[f"rms_{name}_error"] = float(np.sqrt(np.mean(e ** 2)))
        else:
            out[f"max_{name}_error"] = out[f"rms_{name}_error"] = None

    err("force_desired", "force_actual", "force")
    err("position_desired", "position_actual", "position")
    n = len(t)
    out["max_deflection"] = float(np.max(np.abs(cols["deflection"]))) if "deflection" in cols and n else None
    out["max_penetration"] = float(max(0.0, np.max(cols["penetration"]))) if "penetration" in cols and n else None
    out["max_force_actual"] = float(np.max(np.abs(cols["force_actual"]))) if "force_actual" in cols and n else None
    out["max_force_desired"] = float(np.max(np.abs(cols["force_desired"]))) if "force_desired" in cols and n else None
    out["wall_time_s"] = float(result.wall_time_s)
    rtf = result.real_time_factor
    out["real_time_factor"] = float(rtf) if math.isfinite(rtf) else None
    ca = contact_after if contact_after is not None else sc.expect.contact_after
    out["contact_fraction"] = None
    if "contact" in cols and "force_desired" in cols:
        thr = spec.contact_threshold
        loaded = (t >= (a if ca is None else ca) - eps) & (np.abs(cols["force_desired"]) > thr)
        if loaded.any():
            out["contact_fraction"] = float(np.mean(cols["contact"][loaded] > thr))
    out["contact_lost_at"] = None
    if ca is not None and "contact" in cols:
        after = t >= ca - 1e-9
        lost = after & ~(cols["contact"] > spec.contact_threshold)
        if lost.any():
            out["contact_lost_at"] = float(t[np.argmax(lost)])
    return out


def _fmt(v: float, unit: Optional[str]) -> str:
    if unit == "m" and abs(v) < 0.1:
        return f"{v * 1e3:.3g} mm"
    return f"{v:.4g} {unit}" if unit and unit != "1" else f"{v:.4g}"


def check_expectations(result, metrics: Dict, expect: Optional[Expect] = None) -> List[str]:
    """Each bound of [expect] that fails, as a readable line (empty list: all hold)."""
    sc = result.scenario
    expect = expect or sc.expect
    problems = []
    stop = sc.simulation.stop
    if expect.stable:
        if not result.completed:
            problems.append(f"stable: the run stopped at t = {result.t_end:.4g} s of "
                            f"{stop:g} s: {result.error}")
        else:
            fa, fd = metrics.get("max_force_actual"), metrics.get("max_force_desired")
            if fa is not None and fd is not None:
                limit = expect.stable_force_factor * max(fd, 1e-3)
                if fa > limit:
                    problems.append(f"stable: the actual force reached {fa:.4g} N, more than "
                                    f"{expect.stable_force_factor:g} x the peak desired force "
                                    f"({fd:.4g} N)")
                elif fa > expect.stable_force_limit:
                    problems.append(f"stable: the actual force reached {fa:.4g} N, more than "
                                    f"the absolute limit stable_force_limit = "
                                    f"{expect.stable_force_limit:g} N")
    elif not result.completed:
        problems.append(f"the run stopped at t = {result.t_end:.4g} s of {stop:g} s: "
                        f"{result.error}")
    for b in expect.bounds:
        v = metrics.get(b.metric)
        unit = UNITS.get(b.metric)
        if v is None:
            problems.append(f"{b.metric}: not available (its variables are not recorded or "
                            f"the run ended before the window)")
            continue
        if b.max is not None and not v <= b.max:
            problems.append(f"{b.metric} = {_fmt(v, unit)} exceeds the bound {_fmt(b.max, unit)}")
        if b.min is not None and not v >= b.min:
            problems.append(f"{b.metric} = {_fmt(v, unit)} is below the bound {_fmt(b.min, unit)}")
    if expect.contact_after is not None:
        if "contact" not in sc.metrics.variables() or sc.metrics.variables()["contact"] not in result.names:
            problems.append("contact_after: no contact signal recorded ([metrics] contact)")
        elif metrics.get("contact_lost_at") is not None:
            problems.append(f"contact_after = {expect.contact_after:g} s: contact lost at "
                            f"t = {metrics['contact_lost_at']:.4g} s")
    return problems
