"""Co-simulation fidelity and the coupling schemes, full length (issue 6).

    python benchmarks/bench_coupling.py                   # everything (about 25 min on one core)
    python benchmarks/bench_coupling.py --part fidelity   # one part: fidelity, sweep, halved,
                                                          # naive, iterative (repeatable)
    python benchmarks/bench_coupling.py --stop 5          # every run shortened to 5 s
    python benchmarks/bench_coupling.py --out results/coupling   # + JSON, compare figures

Parts (the test suite shows the same on shortened runs, tests/test_coupling_*.py):

- fidelity: each shipped scenario as co-simulation against the monolithic reference
  (cosim.fidelity.compare, exact sensors): max_force_difference, max_position_difference,
  max_deflection_difference over the scenario's error window, against issue 6's bounds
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
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim import fidelity as F  # noqa: E402
from cosim import scenario as S  # noqa: E402
from cosim.master import run_system  # noqa: E402
from cosim.system import build_system  # noqa: E402

PARTS = ("fidelity", "sweep", "halved", "naive", "iterative")
STIFFNESSES = (1e2, 1e3, 1e4, 1e5, 1e6)
TIP_MASS = 4.7e-3   # kg, the beam's first-mode tip mass (DESIGN.md Section 3)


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
            "force_bound": b["max_force_difference"],
            "position_bound": b["max_position_difference"],
            "window": w["window"], "passed": c.passed, "failures": c.failures(),
            "whole_run": c.whole_run, "cosim_wall_s": c.cosim.wall_time_s,
            "reference_wall_s": c.reference.wall_time_s,
            "reference_rhs_per_step": c.reference_stats.get("rhs_per_step"),
            "iterations": F._iterations(c.cosim)}


def _line(label, r):
    ok = "yes" if r["passed"] else "NO"
    return (f"| {label} | {r['max_force_difference'] * 1e3:.4f} mN | "
            f"{r['max_position_difference'] * 1e3:.5f} mm | "
            f"{r['max_deflection_difference'] * 1e3:.4f} mrad | "
            f"{r['force_bound'] * 1e3:.3g} mN, {r['position_bound'] * 1e3:.3g} mm | {ok} |")


HEADER = ("| run | max_force_difference | max_position_difference | "
          "max_deflection_difference | bounds | within |\n|---|---|---|---|---|---|")


def fidelity(args, out, cache):
    print("\n## fidelity: shipped scenarios, co-simulation vs monolithic reference\n")
    print(HEADER)
    rows = {}
    for name in S.shipped():
        c = F.compare(_scenario(name, args.stop), fmu_dir=args.fmus)
        cache[name] = c
        rows[name] = _row(c)
        print(_line(f"`{name}`", rows[name]), flush=True)
        if args.out:
            F.write(c, out)
    for name, r in rows.items():
        for f in r["failures"]:
            print(f"  {name}: {f}")
    return rows


def sweep(args, out, cache):
    """The shipped study cosim/studies/coupling-stiffness.toml on the sweep engine (cosim
    sweep: its points in parallel on worker processes; a rerun with --out keeps the points
    whose inputs did not change)."""
    import tempfile
    from cosim.sweep import study as sweep_study
    from cosim.sweep.driver import run_study
    print("\n## sweep: rigid-30s, environment.k_contact, nothing else changed "
          "(cosim sweep coupling-stiffness)\n")
    print(HEADER.replace("| within |", "| within | max penetration (F_max / k) |")
          .replace("|---|---|---|---|---|---|", "|---|---|---|---|---|---|---|"))
    st = sweep_study.resolve("coupling-stiffness")
    res = run_study(st, out or Path(tempfile.mkdtemp(prefix="bench_coupling_")),
                    stop=args.stop, fmu_dir=args.fmus, progress=False, plot=out is not None,
                    write_points=out is not None)
    rows = {}
    for point, row in zip(st.points(), res.rows):
        k = point.assignments()["environment.k_contact"]
        m = row.get("metrics") or {}
        if row["status"] == "error":
            print(f"| {k:.0e} N/m | error: {row['error']} |")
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
        print(_line(f"{k:.0e} N/m", r) + f" {r['max_penetration'] * 1e6:.4g} um "
              f"({r['static_penetration'] * 1e6:.4g} um) |", flush=True)
    return rows


def halved(args, out, cache):
    print("\n## halved: 1 ms communication step against 2 ms (controller at 2 ms)\n")
    print("| scenario | max_force_difference | max_position_difference | "
          "max_deflection_difference |\n|---|---|---|---|")
    rows = {}
    for name in S.shipped():
        sc = F.exact_sensors(_scenario(name, args.stop))
        a = run_system(build_system(sc, fmu_dir=args.fmus))
        b = run_system(build_system(sc.with_simulation(step=sc.simulation.step / 2),
                                    fmu_dir=args.fmus))
        d = F.differences(b, a, sc)
        rows[name] = dict(d, completed=a.completed and b.completed)
        print(f"| `{name}` | {d['max_force_difference'] * 1e3:.4f} mN | "
              f"{d['max_position_difference'] * 1e3:.5f} mm | "
              f"{d['max_deflection_difference'] * 1e3:.4f} mrad |", flush=True)
    return rows


def naive(args, out, cache):
    print("\n## naive: contact force held over the 2 ms step (plant.contact_coupling = "
          "force_hold)\n")
    print("| k [N/m] | k H^2 / m | outcome |\n|---|---|---|")
    rows = {}
    h = 0.002
    for k in STIFFNESSES:
        sc = _scenario("rigid-30s", args.stop, **{"environment.k_contact": k,
                                                  "plant.contact_coupling": "force_hold"})
        r = run_system(build_system(sc, fmu_dir=args.fmus))
        ratio = k * h * h / TIP_MASS
        outcome = "ran to the end" if r.completed else f"stopped at t = {r.t_end:.4g} s"
        rows[f"{k:.0e}"] = {"k_H2_over_m": ratio, "completed": r.completed, "t_end": r.t_end,
                            "error": r.error}
        print(f"| {k:.0e} | {ratio:.3g} | {outcome} |", flush=True)
    for key, v in rows.items():
        if v["error"]:
            print(f"  {key}: {v['error']}")
            break
    return rows


def iterative(args, out, cache):
    print("\n## iterative: FMU state rollback until the exchanged values converge\n")
    print("| scenario, coupling | sweeps per step (mean, max) | co-simulation wall | "
          "max_force_difference | max_position_difference |\n|---|---|---|---|---|")
    rows = {}
    for name in ("rigid-30s", "deformable-15s"):
        base = cache.get(name) or F.compare(_scenario(name, args.stop), fmu_dir=args.fmus)
        it = F.compare(_scenario(name, args.stop).with_simulation(coupling="iterative"),
                       fmu_dir=args.fmus, reference=base)
        for label, c in (("local-impedance", base), ("iterative", it)):
            r = _row(c)
            sweeps = r["iterations"] or {"mean": 1.0, "max": 1}
            rows[f"{name}/{label}"] = r
            print(f"| `{name}`, {label} | {sweeps['mean']:.2f}, {sweeps['max']} | "
                  f"{r['cosim_wall_s']:.2f} s | {r['max_force_difference'] * 1e3:.4f} mN | "
                  f"{r['max_position_difference'] * 1e3:.5f} mm |", flush=True)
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
    results = {}
    t0 = time.perf_counter()
    for part in args.part or PARTS:
        results[part] = globals()[part](args, out, cache)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "bench_coupling.json").write_text(json.dumps(F._clean(results), indent=2) + "\n")
        print(f"wrote {out / 'bench_coupling.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
