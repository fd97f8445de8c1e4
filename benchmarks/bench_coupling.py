"""Co-simulation fidelity and the coupling schemes, full length (docs/fidelity.md).

    python benchmarks/bench_coupling.py                   # everything (about 25 min on one core)
    python benchmarks/bench_coupling.py --part fidelity   # one part: fidelity, sweep, halved,
                                                          # naive, iterative (repeatable)
    python benchmarks/bench_coupling.py --stop 5          # every run shortened to 5 s
    python benchmarks/bench_coupling.py --out results/coupling   # + JSON, compare figures

The tables it prints are the README's ("Co-simulation fidelity"): `table_*` and `prose_*`
below make them from DIR/bench_coupling.json, and docs/readme_tables.py renders the README's
from the committed docs/coupling/bench_coupling.json with the same functions.

Parts (the test suite shows the same on shortened runs, tests/test_coupling_*.py):

- fidelity: each shipped scenario as co-simulation against the monolithic reference
  (cosim.reference.fidelity.compare, exact sensors): max_force_difference, max_position_difference,
  max_deflection_difference over the scenario's error window, against the bounds
  (1 % of the peak desired force, 0.05 mm), and the reference's cost;
- sweep: rigid-30s at environment.k_contact = 1e2 .. 1e6 N/m, the same coupling and step,
  nothing tuned: run to the end (stable), largest penetration against F_max / k, and the
  differences against the reference; the shipped study coupling-stiffness on the sweep
  engine (`cosim sweep coupling-stiffness`), its points in parallel;
- halved: each shipped scenario at a 1 ms communication step (controller still sampling
  at 2 ms) against the 2 ms co-simulation: how much the results move;
- naive: the contact force held over the step (plant.contact_coupling = "force_hold") on
  the rigid scenario at each stiffness: when the master stops it and why, against
  k H^2 / m = 4 (m = the beam tip's first-mode mass, 4.7 g);
- iterative: the iterative coupling (FMU state rollback) beside the default on rigid-30s
  and deformable-15s: sweeps per step, wall time and the differences against the reference.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim.reference import fidelity as F  # noqa: E402
from cosim.formats import scenario as S  # noqa: E402
from cosim.engine.master import run_system  # noqa: E402
from cosim.engine.system import build_system  # noqa: E402

PARTS = ("fidelity", "sweep", "halved", "naive", "iterative")
STIFFNESSES = (1e2, 1e3, 1e4, 1e5, 1e6)
TIP_MASS = 4.7e-3   # kg, the beam's first-mode tip mass (docs/fidelity.md)


def _scenario(name: str, stop=None, **params):
    sc = S.resolve(name)
    if stop is not None and stop < sc.simulation.stop:
        sc = sc.with_simulation(stop=stop)
        if sc.metrics.window and sc.metrics.window[1] > stop:
            w = (min(sc.metrics.window[0], stop / 2), stop)
            sc = dataclasses.replace(sc, metrics=dataclasses.replace(sc.metrics, window=w))
    return sc.with_parameters(params) if params else sc


def _row(c: F.Comparison) -> dict:
    w, b = c.window, c.bounds
    return {"max_force_difference": w["max_force_difference"],
            "max_position_difference": w["max_position_difference"],
            "max_deflection_difference": w["max_deflection_difference"],
            "t_max_force_difference": w.get("t_max_force_difference"),
            "t_max_position_difference": w.get("t_max_position_difference"),
            "force_bound": b["max_force_difference"],
            "position_bound": b["max_position_difference"],
            "window": w["window"], "passed": c.passed, "failures": c.failures(),
            "whole_run": c.whole_run, "cosim_wall_s": c.cosim.wall_time_s,
            "reference_wall_s": c.reference.wall_time_s,
            "reference_rhs_per_step": c.reference_stats.get("rhs_per_step"),
            "iterations": F._iterations(c.cosim)}


# ---------------------------------------------------------------- the README's tables
# Each takes the whole bench_coupling.json document (a part missing: ValueError).
ORDER = ("rigid-30s", "rigid-15s", "deformable-15s", "nonuniform-24s")   # the paper's


def _part(doc, part):
    """A part's rows, the shipped scenarios in the paper's order."""
    if not doc.get(part):
        raise ValueError(f"bench_coupling.json has no '{part}' part: run "
                         f"`python benchmarks/bench_coupling.py --part {part} --out DIR`")
    rows = doc[part]
    if part in ("fidelity", "halved"):
        rows = dict(sorted(rows.items(), key=lambda kv: (ORDER.index(kv[0]) if kv[0] in ORDER
                                                         else len(ORDER), kv[0])))
    return rows


def _sig(v, digits):
    """v to `digits` significant digits, never in exponent notation (0.000041, not 4.1e-05)."""
    return np.format_float_positional(v, precision=digits, unique=False, fractional=False,
                                      trim="-")


def _mN(v):
    return "-" if v is None else f"{_sig(v * 1e3, 3)} mN"


def _mm(v):
    return "-" if v is None else f"{_sig(v * 1e3, 2)} mm"


def _mrad(v):
    return "-" if v is None else f"{_sig(v * 1e3, 2)} mrad"


def _k(key):
    """A stiffness as the README writes it: 1e2, 1e+06 -> 1e6."""
    return f"{float(key):.0e}".replace("e+0", "e").replace("e+", "e")


def _bounds(r):
    return f"{r['force_bound'] * 1e3:.3g} mN, {r['position_bound'] * 1e3:.3g} mm"


def _ratio(bound, value):
    return math.inf if not value else bound / value


def table_fidelity(doc) -> str:
    rows = _part(doc, "fidelity")
    out = ["| scenario | max_force_difference | max_position_difference | "
           "max_deflection_difference | bounds (force, position) | within | reference |",
           "|---|---|---|---|---|---|---|"]
    for i, (name, r) in enumerate(rows.items()):
        per = r.get("reference_rhs_per_step")
        per = "" if per is None else (f", {per:.0f} evaluations per step" if i == 0
                                      else f", {per:.0f} per step")
        out.append(f"| `{name}` | {_mN(r['max_force_difference'])} | "
                   f"{_mm(r['max_position_difference'])} | "
                   f"{_mrad(r['max_deflection_difference'])} | {_bounds(r)} | "
                   f"{'yes' if r['passed'] else 'no'} | {r['reference_wall_s']:.0f} s{per} |")
    return "\n".join(out) + "\n"


def prose_fidelity(doc) -> str:
    """How far inside the bounds each scenario is, and where the cutting runs' largest
    force difference lies."""
    rows = _part(doc, "fidelity")

    def inside(names):
        rs = [rows[n] for n in names if n in rows]
        f = min(_ratio(r["force_bound"], r["max_force_difference"]) for r in rs)
        p = min(_ratio(r["position_bound"], r["max_position_difference"]) for r in rs)
        return tuple(f"{x:.0f}" if x >= 10 else f"{x:.2g}" for x in (f, p))

    rf, rp = inside(("rigid-30s", "rigid-15s"))
    df, dp = inside(("deformable-15s",))
    nf, np_ = inside(("nonuniform-24s",))
    text = (f"On the rigid surface the co-simulation is {rf} times inside the force bound and "
            f"{rp} times inside the position bound over the error window (from 1 s, the loaded "
            f"run); on the cutting runs {df} and {dp} times (deformable), {nf} and {np_} times "
            f"(nonuniform).")
    at = [(n, rows[n].get("t_max_force_difference")) for n in ("deformable-15s", "nonuniform-24s")
          if n in rows]
    if all(t is not None for _, t in at):
        text += (f" The largest force difference is at t = {at[0][1]:.3g} s on the deformable "
                 f"body and at t = {at[1][1]:.4g} s on the nonuniform one.")
    return text + "\n"


def table_sweep(doc) -> str:
    rows = _part(doc, "sweep")
    out = ["| `environment.k_contact` | run | max penetration (F_max / k) | "
           "max_force_difference | max_position_difference | max_deflection_difference | "
           "reference |", "|---|---|---|---|---|---|---|"]
    for k, r in rows.items():
        if "error" in r:
            out.append(f"| {_k(k)} N/m | error: {r['error']} | | | | | |")
            continue
        run = "to the end" if r["completed"] else "stopped"
        out.append(f"| {_k(k)} N/m | {run} | {r['max_penetration'] * 1e6:.4g} um "
                   f"({r['static_penetration'] * 1e6:.4g} um) | "
                   f"{_mN(r['max_force_difference'])} | {_mm(r['max_position_difference'])} | "
                   f"{_mrad(r['max_deflection_difference'])} | {r['reference_wall_s']:.0f} s |")
    return "\n".join(out) + "\n"


def prose_sweep(doc) -> str:
    rows = [r for r in _part(doc, "sweep").values() if "error" not in r]
    worst = min(min(_ratio(r["force_bound"], r["max_force_difference"]),
                    _ratio(r["position_bound"], r["max_position_difference"])) for r in rows)
    ran = all(r["completed"] for r in rows)
    return (("Every stiffness runs to the end" if ran else "Not every stiffness runs to the end")
            + f"; every difference is under 1/{math.floor(worst)} of its bound.\n")


def table_halved(doc) -> str:
    rows = _part(doc, "halved")
    out = ["| scenario | max_force_difference | max_position_difference | "
           "max_deflection_difference |", "|---|---|---|---|"]
    for name, r in rows.items():
        out.append(f"| `{name}` | {_mN(r['max_force_difference'])} | "
                   f"{_mm(r['max_position_difference'])} | "
                   f"{_mrad(r['max_deflection_difference'])} |")
    rs = rows.values()
    within = [n for n, r in rows.items()
              if r["completed"] and r["max_force_difference"] < r["force_bound"]
              and r["max_position_difference"] < r["position_bound"]]
    out.append("")
    out.append("Within the bounds on every scenario: the coupling error has converged at 2 ms."
               if len(within) == len(rs) else
               "Within the bounds on " + (", ".join(f"`{n}`" for n in within) or "no scenario")
               + " only.")
    return "\n".join(out) + "\n"


def prose_naive(doc) -> str:
    rows = _part(doc, "naive")
    ran = [k for k, r in rows.items() if r["completed"]]
    stopped = [(k, r) for k, r in rows.items() if not r["completed"]]
    parts = []
    if ran:
        parts.append("at " + ", ".join(f"{_k(k)} N/m (k H^2 / m = "
                                       f"{rows[k]['k_H2_over_m']:.2g})" for k in ran)
                     + f" on the {TIP_MASS * 1e3:g} g first-mode tip mass it runs to the end")
    if stopped:
        parts.append("at " + ", ".join(_k(k) for k, _ in stopped)
                     + " N/m it is stopped at " + ", ".join(f"{r['t_end']:.2g}" for _, r in stopped)
                     + " s")
    return "Over the stiffness sweep: " + "; ".join(parts) + ".\n"


def table_iterative(doc) -> str:
    rows = _part(doc, "iterative")
    out = ["| scenario, coupling | sweeps per step (mean, max) | co-simulation wall time | "
           "max_force_difference | max_position_difference |", "|---|---|---|---|---|"]
    for key, r in rows.items():
        name, label = key.split("/")
        label = "local impedance (default)" if label == "local-impedance" else label
        it = r.get("iterations")
        sweeps = "1, 1" if not it else f"{it['mean']:.2f}, {it['max']}"
        out.append(f"| `{name}`, {label} | {sweeps} | {r['cosim_wall_s']:.2g} s | "
                   f"{_mN(r['max_force_difference'])} | {_mm(r['max_position_difference'])} |")
    return "\n".join(out) + "\n"


def prose_iterative(doc) -> str:
    rows = _part(doc, "iterative")
    out = []
    for name, body in (("rigid-30s", "the rigid surface"),
                       ("deformable-15s", "the Hunt-Crossley body")):
        a, b = rows.get(f"{name}/local-impedance"), rows.get(f"{name}/iterative")
        if not (a and b):
            continue
        it = b.get("iterations") or {"mean": 1.0}
        out.append(f"on {body} {it['mean']:.2g} sweeps per step, "
                   f"{b['cosim_wall_s'] / a['cosim_wall_s']:.2g} times the wall time, for a "
                   f"position difference of {b['max_position_difference'] * 1e6:.2g} against "
                   f"{a['max_position_difference'] * 1e6:.2g} um and a force difference of "
                   f"{b['max_force_difference'] * 1e3:.2g} against "
                   f"{a['max_force_difference'] * 1e3:.2g} mN")
    return ("Iterating costs, " + "; ".join(out) + ".\n") if out else ""


def prose_cost(doc) -> str:
    """What the reference costs (fidelity and sweep parts) and what the benchmark took."""
    fid = _part(doc, "fidelity")
    per = [r["reference_rhs_per_step"] for r in fid.values() if r.get("reference_rhs_per_step")]
    stop = doc.get("meta", {}).get("stop")
    rates = []
    for part in ("fidelity", "sweep"):
        for key, r in (doc.get(part) or {}).items():
            length = stop or (S.resolve(key).simulation.stop if part == "fidelity" else
                              S.resolve("rigid-30s").simulation.stop)
            if r.get("reference_wall_s"):
                rates.append(r["reference_wall_s"] / length)
    text = []
    if per and "rigid-30s" in fid and fid["rigid-30s"].get("reference_rhs_per_step"):
        steps = (stop or S.resolve("rigid-30s").simulation.stop) / 0.002
        text.append(f"{min(per):.0f} to {max(per):.0f} evaluations of its right-hand side per "
                    f"2 ms step on average over the shipped scenarios (about "
                    f"{fid['rigid-30s']['reference_rhs_per_step'] * steps / 1e6:.2g} million "
                    f"for `rigid-30s`)")
    if rates:
        text.append(f"{min(rates):.2g} to {max(rates):.2g} s of wall time per simulated second "
                    f"over those and the stiffness sweep")
    total = doc.get("meta", {}).get("total_s")
    out = "The reference took " + ", and ".join(text) + "." if text else ""
    if total:
        out += (f" The benchmark's run of every part took {total / 60:.0f} minutes"
                + (f" (every run shortened to {stop:g} s)." if stop else "."))
    return out + "\n"


TABLES = {"fidelity": (table_fidelity, prose_fidelity), "sweep": (table_sweep, prose_sweep),
          "halved": (table_halved,), "naive": (prose_naive,),
          "iterative": (table_iterative, prose_iterative)}


def _print(fn, doc):
    try:
        print(fn(doc))
    except (ValueError, KeyError) as exc:   # a reading that needs a part not run
        print(f"({fn.__name__}: {exc})\n")


def _done(label, t0):
    print(f"  {label}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


def fidelity(args, out, cache):
    rows = {}
    for name in S.shipped():
        t0 = time.perf_counter()
        c = F.compare(_scenario(name, args.stop), fmu_dir=args.fmus)
        cache[name] = c
        rows[name] = _row(c)
        _done(f"fidelity {name}", t0)
        if args.out:
            F.write(c, out)
    for name, r in rows.items():
        for f in r["failures"]:
            print(f"  {name}: {f}")
    return rows


def sweep(args, out, cache):
    """The shipped study cosim/studies/shipped/coupling-stiffness.toml on the sweep engine (cosim
    sweep: its points in parallel on worker processes; a rerun with --out keeps the points
    whose inputs did not change)."""
    import tempfile
    from cosim.studies import study as sweep_study
    from cosim.studies.driver import run_study
    st = sweep_study.resolve("coupling-stiffness")
    t0 = time.perf_counter()
    res = run_study(st, out or Path(tempfile.mkdtemp(prefix="bench_coupling_")),
                    stop=args.stop, fmu_dir=args.fmus, progress=False, plot=out is not None,
                    write_points=False)
    _done("sweep (cosim sweep coupling-stiffness)", t0)
    rows = {}
    for point, row in zip(st.points(), res.rows):
        k = point.assignments()["environment.k_contact"]
        m = row.get("metrics") or {}
        if row["status"] == "error":
            rows[f"{k:.0e}"] = {"error": row["error"]}
            continue
        r = {key: m.get(key) for key in ("max_force_difference", "max_position_difference",
                                         "max_deflection_difference", "force_bound")}
        r.update(position_bound=F.POSITION_BOUND, passed=row["status"] == "completed",
                 failures=[row["error"]] if row.get("error") else [],
                 completed=row["status"] != "failed", max_penetration=m.get("max_penetration"),
                 max_force=m.get("max_force_actual"),
                 static_penetration=m.get("max_force_actual") / k,
                 reference_wall_s=m.get("reference_wall_time_s"))
        rows[f"{k:.0e}"] = r
    return dict(sorted(rows.items(), key=lambda kv: float(kv[0])))


def halved(args, out, cache):
    rows = {}
    for name in S.shipped():
        t0 = time.perf_counter()
        sc = F.exact_sensors(_scenario(name, args.stop))
        a = run_system(build_system(sc, fmu_dir=args.fmus))
        b = run_system(build_system(sc.with_simulation(step=sc.simulation.step / 2),
                                    fmu_dir=args.fmus))
        d = F.differences(b, a, sc)
        fd = np.abs(a.column(F._keys(sc)["force_desired"]))
        rows[name] = dict(d, completed=a.completed and b.completed,  # bounds as compare's
                          force_bound=F.FORCE_BOUND_FRACTION * float(fd[np.isfinite(fd)].max()),
                          position_bound=F.POSITION_BOUND)
        _done(f"halved {name}", t0)
    return rows


def naive(args, out, cache):
    rows = {}
    h = 0.002
    for k in STIFFNESSES:
        sc = _scenario("rigid-30s", args.stop, **{"environment.k_contact": k,
                                                  "plant.contact_coupling": "force_hold"})
        r = run_system(build_system(sc, fmu_dir=args.fmus))
        rows[f"{k:.0e}"] = {"k_H2_over_m": k * h * h / TIP_MASS, "completed": r.completed,
                            "t_end": r.t_end, "error": r.error}
    for key, v in rows.items():
        if v["error"]:
            print(f"  {key}: {v['error']}")
            break
    return rows


def iterative(args, out, cache):
    rows = {}
    for name in ("rigid-30s", "deformable-15s"):
        t0 = time.perf_counter()
        base = cache.get(name) or F.compare(_scenario(name, args.stop), fmu_dir=args.fmus)
        it = F.compare(_scenario(name, args.stop).with_simulation(coupling="iterative"),
                       fmu_dir=args.fmus, reference=base)
        for label, c in (("local-impedance", base), ("iterative", it)):
            rows[f"{name}/{label}"] = _row(c)
        _done(f"iterative {name}", t0)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--part", action="append", choices=PARTS, help="run only these parts")
    ap.add_argument("--stop", type=float, help="shorten every run to this stop time [s]")
    ap.add_argument("--out", help="write DIR/bench_coupling.json and the compare files")
    ap.add_argument("--fmus", help="prebuilt FMUs folder (default: build on demand)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else None
    cache: dict = {}
    results = {"meta": {"command": "python benchmarks/bench_coupling.py "
                                   + " ".join(argv if argv is not None else sys.argv[1:]),
                        "stop": args.stop, "cores": os.cpu_count(),
                        "load_before": list(os.getloadavg()),
                        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}}
    t0 = time.perf_counter()
    for part in args.part or PARTS:
        results[part] = globals()[part](args, out, cache)
        print(f"\n## {part}\n")
        for fn in TABLES[part]:
            _print(fn, results)
    results["meta"]["total_s"] = time.perf_counter() - t0
    results["meta"]["load_after"] = list(os.getloadavg())
    _print(prose_cost, results)
    print(f"total {results['meta']['total_s']:.0f} s")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "bench_coupling.json").write_text(json.dumps(F._clean(results), indent=2) + "\n")
        print(f"wrote {out / 'bench_coupling.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
