"""Benchmark of the co-simulation master: its own overhead per FMU per macro step.

    python benchmarks/bench_master.py                 # stand-ins, then rigid-30s if the real FMUs exist
    python benchmarks/bench_master.py --stop 10       # shorter real run
    python benchmarks/bench_master.py --standins-only
    python benchmarks/bench_master.py --repeat 3 --out docs/bench   # + bench_master.json

The README's "Benchmark" block is `cosim bench`'s report (cosim.results.report.bench_report) of the
fastest of the --repeat runs, and its table of medians is `speed_table` below, of this
script's JSON beside bench_plant.py's and bench_controller.py's (docs/readme_tables.py).

Target: the master's own time under 15 us per FMU per step, and rigid-30s at least
20 times faster than real time on one core. The master's time is the macro step's wall time
minus the time spent inside the FMI calls (fmi2SetReal, fmi2DoStep, fmi2GetReal) of every
FMU: input gathering, finite checks, recording, observers and the loop itself (median over
steps; the timing calls themselves are counted as master time).

The stand-ins (tests/fixtures/master) have the port contract's names, so the master moves
as many values per step as with the real FMUs; only their physics is cheaper.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
sys.path.insert(0, str(REPO / "tests"))

from cosim.formats import scenario as S  # noqa: E402
from cosim.builders.pyfmu import SLAVES, available  # noqa: E402
from cosim.engine.master import run_system  # noqa: E402
from cosim.engine.system import build_system  # noqa: E402
from sitting import Sitting  # noqa: E402


def report(label: str, result) -> dict:
    p = result.profile
    n = len(result.order)
    print(f"{label}: {result.status}, {result.simulated_s:g} s simulated in "
          f"{result.wall_time_s:.3f} s wall = {result.real_time_factor:.1f}x real time "
          f"({p['steps']} steps, {n} FMUs)")
    print(f"  per macro step (median): total {p['step_us']:.1f} us, master {p['master_us']:.1f} us "
          f"= {p['master_per_fmu_us']:.2f} us per FMU (p90 {p['master_p90_us']:.1f} us)")
    for name, d in p["fmus"].items():
        print(f"  {name:12s} do_step {d['do_step_us']:7.1f} us   get+set {d['get_set_us']:6.1f} us")
    ok = p["master_per_fmu_us"] < 15.0
    print(f"  master overhead < 15 us per FMU per step: {'yes' if ok else 'NO'}")
    return p


def standins(stop: float) -> None:
    from fixtures.master.standins import build_standins, scenario_text
    fmus = build_standins()
    with tempfile.TemporaryDirectory() as td:
        f = Path(td) / "bench-standins.toml"
        # record every output (the default), as many values as a full real run records
        f.write_text(scenario_text(fmus, name="bench-standins", stop=stop).replace(
            "[record]\n", ""))
        result = run_system(build_system(S.load(f)), profile=True)
    report("stand-ins (all outputs recorded)", result)


def real(name: str, stop: float | None, fmu_dir: str | None):
    """One profiled run of `name`: its JSON document (cosim.results.files.summary), or None."""
    from cosim.results import metrics
    from cosim.results.files import summary
    missing = [n for n in SLAVES if n not in available()]
    if missing and not fmu_dir:
        print(f"{name}: skipped, no slave script yet for {', '.join(missing)}")
        return None
    sc = S.resolve(name)
    if stop is not None:
        sc = sc.with_simulation(stop=stop)
    result = run_system(build_system(sc, fmu_dir=Path(fmu_dir) if fmu_dir else None),
                        profile=True)
    report(name, result)
    rtf = result.real_time_factor
    print(f"  at least 20x faster than real time: {'yes' if rtf >= 20 else 'NO'} ({rtf:.1f}x)")
    doc = summary(result, metrics.compute(result))
    return {k: doc[k] for k in ("scenario", "status", "error", "t_end", "simulation", "order",
                                "profile")} | {"metrics": {k: doc["metrics"][k] for k in
                                                           ("wall_time_s", "real_time_factor")}}


# ---------------------------------------------------------------- the README's figures
def fastest(master) -> dict:
    return max(master["runs"], key=lambda d: d["metrics"]["real_time_factor"] or 0.0)


def bench_block(plant, controller, master) -> str:
    """The README's `cosim bench` paragraph and block: the fastest of the runs."""
    from cosim.results.report import bench_report
    runs = master["runs"]
    best = fastest(master)
    rtfs = sorted(d["metrics"]["real_time_factor"] for d in runs)
    sim = best["simulation"]
    return (f"One of {len(runs)} runs of `python benchmarks/bench_master.py --repeat "
            f"{len(runs)}` (the fastest; real-time factors "
            + ", ".join(f"{r:.1f}" for r in rtfs[:-1]) + f" and {rtfs[-1]:.1f}; target: at "
            f"least 20), pinned to one core, over the {best['profile']['steps']:,} macro steps "
            f"of {sim['step'] * 1e3:g} ms:\n\n```\n" + bench_report(best) + "```\n")


def _span(values, fmt="{:.1f}"):
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def speed_table(plant, controller, master) -> str:
    """The README's table of medians from bench_plant.json, bench_controller.json and
    bench_master.json."""
    law = controller["lines"]["control law, one sample (Python -> C)"]
    runs = master["runs"]
    per_fmu = [d["profile"]["master_per_fmu_us"] for d in runs]
    rtfs = [d["metrics"]["real_time_factor"] for d in runs]
    m = plant["model_us"]
    k = f"{plant['stiffness']:.0e}".replace("e+0", "e")
    return "\n".join([
        "| what (medians) | figure | target |", "|---|---|---|",
        f"| plant, one {plant['step_s'] * 1e3:g} ms `fmi2DoStep` in contact with a {k} N/m "
        f"surface (`benchmarks/bench_plant.py`) | {plant['fmu_do_step_us']:.1f} us | <= 150 us |",
        f"| plant model-layer step, C path / numpy reference path | {m['C']:.1f} us / "
        f"{m['numpy']:.1f} us (ratio {m['numpy'] / m['C']:.0f}) | |",
        f"| controller sample, C path / Python reference path "
        f"(`benchmarks/bench_controller.py`) | {law['after_us']:.1f} us / "
        f"{law['before_us']:.1f} us | |",
        f"| master's own overhead per FMU per step (`benchmarks/bench_master.py`, "
        f"{len(runs)} runs) | {_span(per_fmu)} us | < 15 us |",
        f"| whole `{runs[0]['scenario']}` run | {_span(rtfs, '{:.0f}')}x real time | >= 20x |",
    ]) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="rigid-30s")
    ap.add_argument("--stop", type=float, help="stop time of the real run (default: the scenario's)")
    ap.add_argument("--standin-stop", type=float, default=4.0)
    ap.add_argument("--standins-only", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="real runs (default 1)")
    ap.add_argument("--fmus", help="prebuilt FMU folder")
    ap.add_argument("--out", type=Path, help="write DIR/bench_master.json")
    args = ap.parse_args(argv)
    try:  # one core, as the target says
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    sitting = Sitting("bench_master.py", argv)
    standins(args.standin_stop)
    runs = []
    if not args.standins_only:
        for _ in range(args.repeat):
            doc = real(args.scenario, args.stop, args.fmus)
            if doc is not None:
                runs.append(doc)
    if args.out and runs:
        sitting.write(args.out, "bench_master.json", {"runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
