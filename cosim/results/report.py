"""What the command line prints of a run, from its record or its JSON document: the
headline, the errors beside the paper's and the bounds, and the benchmark's lines. One home
for these words, so that ``cosim run``, ``cosim check``, the pytest plugin, the benchmarks and
the docs say the same thing."""
from __future__ import annotations

import math

from cosim.results.metrics import UNITS

__all__ = ["headline", "run_headline", "run_table", "bench_report", "what_ran"]


def _fmt(v, unit):
    if v is None:
        return "-"
    if unit == "m":
        return f"{v * 1e3:.3g} mm"
    if unit == "1":
        return f"{v:.3g}"
    return f"{v:.3g} {unit}"


def what_ran(swapped) -> str:
    """The FMUs swapped in (instance -> FMU as given), in words: "controller MyCtrl.fmu,
    environment NonuniformEnvironment" ("" if none)."""
    from pathlib import PurePath
    return ", ".join(f"{inst} {PurePath(fmu).name}" for inst, fmu in (swapped or {}).items())


def run_table(sc, m) -> str:
    """The run's errors beside the paper's and the scenario's bounds (`m`: its metrics).
    The paper's column only for the experiment as written: a swapped FMU or a changed
    parameter is not the paper's run."""
    paper = sc.paper_dict if sc.as_written else {}
    bounds = {b.metric: b for b in sc.expect.bounds}
    rows = [("", "this run", "paper", "expected")]
    for key in ("max_force_error", "rms_force_error", "max_position_error",
                "rms_position_error", "max_deflection", "max_penetration"):
        if m.get(key) is None and key not in paper and key not in bounds:
            continue
        unit = UNITS[key]
        b = bounds.get(key)
        exp = "-"
        if b is not None:
            parts = []
            if b.min is not None:
                parts.append(f">= {_fmt(b.min, unit)}")
            if b.max is not None:
                parts.append(f"<= {_fmt(b.max, unit)}")
            exp = ", ".join(parts)
        rows.append((key.replace("_", " "), _fmt(m.get(key), unit),
                     _fmt(paper.get(key), unit), exp))
    if sc.paper and not sc.as_written:  # no column of the paper's for another experiment
        rows = [(r[0], r[1], r[3]) for r in rows]
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  " + "  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    win = m.get("window")
    source = f"; paper: {paper['source']}" if "source" in paper else ""
    if win:
        lines.append(f"  errors over t = {win[0]:g} .. {win[1]:g} s" + source)
    elif m.get("window_planned"):
        a, b = m["window_planned"]
        lines.append(f"  no error window reached: the run ended before t = {a:g} s (window "
                     f"t = {a:g} .. {b:g} s)" + source)
    if sc.paper and not sc.as_written:
        lines.append(f"  not the paper's experiment as written (swapped or changed: "
                     f"{', '.join(dict.fromkeys(o for _, o in sc.origins))}): its figures "
                     f"are left out")
    return "\n".join(lines)


def run_headline(result) -> str:
    """The first line `cosim run` prints, from the engine's RunResult."""
    sim = result.scenario.simulation
    rtf = result.real_time_factor
    return headline({"scenario": result.scenario.name, "swapped": result.scenario.swapped,
                     "status": result.status,
                     "t_end": result.t_end, "order": result.order,
                     "simulation": {"start": sim.start, "stop": sim.stop,
                                    "algorithm": sim.algorithm},
                     "metrics": {"wall_time_s": result.wall_time_s,
                                 "real_time_factor": rtf if math.isfinite(rtf) else None}})


def headline(doc) -> str:
    """The first line `cosim run` prints, from the run's JSON document."""
    sim, m = doc["simulation"], doc["metrics"]
    rtf = m.get("real_time_factor")
    speed = f"{rtf:.1f}x real time" if rtf is not None else "instant"
    state = "completed" if doc["status"] == "completed" else "FAILED"
    swapped = what_ran(doc.get("swapped"))
    name = f"{doc['scenario']} [{swapped}]" if swapped else doc["scenario"]
    return (f"{name}: {state} {doc['t_end'] - sim['start']:.4g} of "
            f"{sim['stop'] - sim['start']:.4g} s in {m['wall_time_s']:.2f} s ({speed}); "
            f"{sim['algorithm']}, order {' -> '.join(doc['order'])}")


def bench_report(doc) -> str:
    """What `cosim bench` prints, from the run's JSON document (cosim.results.files.summary of a
    profiled run): benchmarks/bench_master.py and the docs use the same lines."""
    sim, m, p = doc["simulation"], doc["metrics"], doc["profile"]
    rtf = m.get("real_time_factor")
    n = len(doc["order"])
    lines = [
        headline(doc),
        f"  wall time {m['wall_time_s']:.3f} s for {p['steps']} macro steps of "
        f"{sim['step'] * 1e3:g} ms; real-time factor {rtf or math.inf:.1f}",
        f"  per macro step (median): total {p['step_us']:.1f} us; master "
        f"{p['master_us']:.1f} us = {p['master_per_fmu_us']:.2f} us per FMU "
        f"({n} FMUs; 90th percentile {p['master_p90_us']:.1f} us)",
        f"  {'FMU':14s} {'do_step':>10s} {'get+set':>10s} {'total':>10s}"]
    for name, d in p["fmus"].items():
        lines.append(f"  {name:14s} {d['do_step_us']:8.1f} us {d['get_set_us']:7.1f} us "
                     f"{d['total_us']:7.1f} us")
    lines += _bare_loop_lines(p.get("bare_loop"), p, rtf)
    return "\n".join(lines) + "\n"


def _bare_loop_lines(b, p, rtf) -> list:
    """cosim bench's comparison with the bare C loop on the same FMUs (engine/baseline)."""
    if not b:
        return []
    lines = [f"  stepped by: {b['loop']}"]
    if "master_share" in b:
        lines.append(f"  the master's share of the step: {p['master_us']:.2f} of "
                     f"{p['step_us']:.1f} us ({100 * b['master_share']:.1f} %); the FMUs' "
                     f"calls {b['fmus_us']:.1f} us: at most "
                     f"{b.get('limit_real_time_factor', math.inf):.0f}x real time")
    if "skipped" in b:
        lines.append(f"  bare C loop: skipped ({b['skipped']})")
    else:
        lines.append(f"  bare C loop, same FMUs, same sitting: real-time factor "
                     f"{b['real_time_factor']:.1f} (median step {b['median_step_us']:.1f} us)"
                     + (f"; this run {b['ratio']:.2f} of it (median step "
                        f"{b['median_step_ratio']:.2f})" if b.get("ratio") else ""))
    return lines
