"""Benchmark of the native (C, no Python) FMUs against their PythonFMU builds.

    python benchmarks/bench_native.py                  # all parts, 3 repetitions
    python benchmarks/bench_native.py --repeat 5 --out docs/studies/bench
    python benchmarks/bench_native.py --scenarios rigid-30s --libcosim '' --fmu-steps 0

1. Each FMU alone, driven as the master drives it every 2 ms step, through the master's
   own hot path (cosim.engine.fmu_host.Fmu: fmi2SetReal of its Real inputs, fmi2DoStep, fmi2GetReal of
   its Real outputs): median time per step over blocks of steps, PythonFMU against native.
2. Whole shipped scenarios in the project's master, as `cosim bench NAME` and `cosim bench
   NAME --native` time them: the PythonFMU set against the native set, in one process,
   alternating, median over repetitions of each run's figures: real-time factor, median
   time per macro step, time per step in each FMU's calls (and their sum), the master's own
   time per FMU, and the largest relative difference between the two sets' records.
3. The same scenario in libcosim (cosim.interop.libcosim) with both sets, timed side by side.

Target: `cosim bench rigid-30s --native` at least 100x real time, with the
master's own time per FMU per step no worse than before (3.27 us on the idle machine).

The machine's load average is printed (and stored) before and after: on a shared machine
compare the ratios, and rerun on an idle one for the figures. `--out DIR` writes
DIR/bench_native.json: one flat object of named figures (units in the names: _us, _s),
which docs/readme_tables.py renders. The README's "Native FMUs" figures come from it.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim.builders import pyfmu as pybuild  # noqa: E402
from cosim.formats import scenario as S  # noqa: E402
from cosim.engine.master import run_system  # noqa: E402
from cosim.builders.native import NATIVE_MODELS, build_native, use_native  # noqa: E402
from cosim.engine.system import build_system  # noqa: E402

H = 0.002
TARGET_RTF = 100.0
DRIVE_S = 36.0  # part 1: simulated seconds each FMU is driven alone
SETS = (("pythonfmu", "PythonFMU"), ("native", "--native"))


def fmu_loop(path: Path, name: str, steps: int, blocks: int) -> float:
    """Median wall time [us] of set + doStep + get per step, over `blocks` blocks, through
    cosim.engine.fmu_host.Fmu's bound hot path (the master's calls)."""
    import numpy as np

    from cosim.engine.fmu_host import Fmu
    f = Fmu(path, "bench")
    md = f.md
    ins = [v.valueReference for v in md.modelVariables
           if v.causality == "input" and v.type == "Real"]
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]
    f.instantiate()
    u, y = np.zeros(len(ins)), np.zeros(len(outs))
    f.bind_real_inputs(ins, u)
    f.bind_real_outputs(outs, y)
    f.setup_experiment(0.0)
    f.enter_initialization_mode()
    f.exit_initialization_mode()
    u0 = np.array(f.get_real(ins))
    if "surface_x" in f.variables:  # an environment: a tip pressed 1 mm in, sliding to and fro
        x0, y0 = f.get_real([f.variables[n].valueReference for n in ("surface_x", "surface_y")])
        u0[:4] = [x0, y0 - 1e-3, 0.0, 0.0]
    per_step, t = [], 0.0
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(steps):
            u[:] = u0
            u[0] += 0.02 * math.sin(3 * t)
            u[2] += 0.06 * math.cos(3 * t)
            f.set_inputs()
            f.do_step(t, H)
            f.get_outputs()
            t += H
        per_step.append((time.perf_counter() - t0) / steps * 1e6)
    # PythonFMU binaries are never unloaded in this process (Fmu.free keeps the library)
    f.close()
    return statistics.median(per_step)


def _largest(a, b) -> float:
    import numpy as np
    with np.errstate(all="ignore"):
        rel = np.abs(a - b) / np.maximum(np.abs(a), np.abs(b))
    rel[a == b] = 0.0
    return float(np.nanmax(rel)) if rel.size else 0.0


def _load() -> list:
    return [round(x, 2) for x in os.getloadavg()]


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def master_runs(sc_name: str, repeat: int, out: dict, prefix: str) -> None:
    """Part 2 for one scenario; figures into `out` under `prefix`."""
    sc = S.resolve(sc_name)
    sc_nat, python = use_native(sc)
    runs = {key: [] for key, _ in SETS}
    for _ in range(repeat):
        for key, s in (("pythonfmu", sc), ("native", sc_nat)):
            r = run_system(build_system(s), profile=True)
            if not r.completed:
                raise SystemExit(f"bench_native: {sc_name} ({key}) failed: {r.error}")
            runs[key].append(r)
    print(f"  {sc_name} ({', '.join(python) or 'nothing'} still PythonFMU under --native)")
    for key, label in SETS:
        rs = runs[key]
        rtf = statistics.median(r.real_time_factor for r in rs)
        step = statistics.median(r.profile["step_us"] for r in rs)
        per = {n: statistics.median(r.profile["fmus"][n]["total_us"] for r in rs)
               for n in rs[0].profile["fmus"]}
        fmus = statistics.median(sum(d["total_us"] for d in r.profile["fmus"].values())
                                 for r in rs)
        master = statistics.median(r.profile["master_per_fmu_us"] for r in rs)
        out[f"{prefix}{key}_real_time_factor"] = round(rtf, 2)
        out[f"{prefix}{key}_real_time_factor_runs"] = [round(r.real_time_factor, 2) for r in rs]
        out[f"{prefix}{key}_step_us"] = round(step, 3)
        # the median step's real-time factor: what a run gives when nothing preempts it
        # (on a loaded machine the wall time's tail, not the median, moves)
        out[f"{prefix}{key}_median_step_real_time_factor"] = round(
            rs[0].scenario.simulation.step * 1e6 / step, 2)
        # what the real-time factor counts: the whole stepping wall time over the steps
        out[f"{prefix}{key}_wall_us_per_step"] = round(statistics.median(
            r.wall_time_s / r.profile["steps"] * 1e6 for r in rs), 3)
        out[f"{prefix}{key}_fmus_us_per_step"] = round(fmus, 3)
        for n, v in per.items():
            out[f"{prefix}{key}_{n}_us_per_step"] = round(v, 3)
        out[f"{prefix}{key}_master_us_per_fmu"] = round(master, 3)
        print(f"    {label:10s} {rtf:6.1f}x real time; median step {step:.1f} us "
              f"({out[f'{prefix}{key}_median_step_real_time_factor']:.0f}x); FMUs "
              f"{fmus:.1f} us ({', '.join(f'{n} {v:.1f}' for n, v in per.items())}); "
              f"master {master:.2f} us per FMU")
    a, b = out[f"{prefix}native_real_time_factor"], out[f"{prefix}pythonfmu_real_time_factor"]
    out[f"{prefix}native_over_pythonfmu_real_time_factor"] = round(a / b, 3)
    out[f"{prefix}native_over_pythonfmu_fmus_time"] = round(
        out[f"{prefix}native_fmus_us_per_step"] / out[f"{prefix}pythonfmu_fmus_us_per_step"], 3)
    diff = _largest(runs["pythonfmu"][0].data, runs["native"][0].data)
    out[f"{prefix}records_largest_relative_difference"] = diff
    print(f"    native / PythonFMU: real-time factor x{a / b:.2f}; largest relative "
          f"difference of the records: {diff:.3g}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmu-steps", type=int, default=2000,
                    help="steps per block in part 1 (0 skips part 1)")
    ap.add_argument("--scenarios", nargs="*", default=["rigid-30s", "deformable-15s"],
                    help="part 2; the first is the target's (its figures unprefixed in the JSON)")
    ap.add_argument("--libcosim", default="rigid-30s", help="scenario of part 3 ('' skips it)")
    ap.add_argument("--out", help="write DIR/bench_native.json")
    args = ap.parse_args(argv)

    py = pybuild.ensure_built()
    nat = build_native(list(NATIVE_MODELS))
    load0 = _load()
    out: dict = {
        "benchmark": "benchmarks/bench_native.py",
        "about": "cosim bench with the native FMUs against the PythonFMU FMUs, in one process "
                 "on one machine; every figure a median over `repeats` runs (part 2: of each "
                 "run's median over its macro steps); _us per 2 ms macro step; step_us: the "
                 "median macro step; wall_us_per_step: the stepping wall time per step, "
                 "which the real-time factor counts (100x: 20 us); median_step_real_time_factor: "
                 "the step over the median step, less sensitive to the machine's load; "
                 "master_us_per_fmu: the master's own time per FMU per step (the step minus "
                 "the FMI calls); fmus_us_per_step: the time in all FMUs' FMI calls; "
                 "libcosim_*: the same scenario in libcosim",
        "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
        "commit": _commit(),
        "cores": os.cpu_count(),
        "load_average_before": load0,
        "repeats": args.repeat,
        "target_real_time_factor": TARGET_RTF,
    }
    print(f"machine: {os.cpu_count()} cores, load average {' '.join(map(str, load0))}")

    if args.fmu_steps > 0:
        # 36 s of driving in all: the plant, held by constant torques near its initial
        # pose, drifts out of its workspace (fmi2Discard) at about 50 s
        blocks = max(1, int(DRIVE_S / (H * args.fmu_steps)))
        print(f"\n1. one FMU through cosim.engine.fmu_host.Fmu: set inputs + doStep + get outputs, per "
              f"step (median of {blocks} blocks of {args.fmu_steps} steps)")
        print(f"  {'FMU':24s} {'PythonFMU':>12s} {'native':>12s} {'ratio':>8s}")
        for name in NATIVE_MODELS:
            a = fmu_loop(py[name], name, args.fmu_steps, blocks)
            b = fmu_loop(nat[name], name, args.fmu_steps, blocks)
            out[f"alone_{name}_pythonfmu_us_per_step"] = round(a, 3)
            out[f"alone_{name}_native_us_per_step"] = round(b, 3)
            out[f"alone_{name}_pythonfmu_over_native"] = round(a / b, 2)
            print(f"  {name:24s} {a:9.1f} us {b:9.2f} us {a / b:7.1f}x")

    print(f"\n2. whole scenarios in the project's master, `cosim bench` (median of "
          f"{args.repeat} runs each)")
    for i, sc_name in enumerate(args.scenarios):
        if i == 0:
            out["scenario"] = sc_name
        master_runs(sc_name, args.repeat, out, "" if i == 0 else f"{sc_name}_")
    if args.scenarios:
        rtf = out["native_real_time_factor"]
        out["native_meets_target"] = rtf >= TARGET_RTF
        print(f"  target: {args.scenarios[0]} --native at least {TARGET_RTF:g}x real time: "
              f"{'yes' if rtf >= TARGET_RTF else 'NO'} ({rtf:.1f}x)")

    if args.libcosim:
        from cosim.interop.libcosim import available, run_libcosim
        why = available()
        out["libcosim_scenario"] = args.libcosim
        if why:
            out["libcosim_skipped"] = why
            print(f"\n3. libcosim: skipped ({why})")
        else:
            sc = S.resolve(args.libcosim)
            sc_nat, _ = use_native(sc)
            print(f"\n3. {args.libcosim} in libcosim (median of {args.repeat} runs each)")
            res = {}
            for key, s_ in (("pythonfmu", sc), ("native", sc_nat)):
                rs = [run_libcosim(build_system(s_)) for _ in range(args.repeat)]
                res[key] = rs
                wall = statistics.median(r.wall_time_s for r in rs)
                out[f"libcosim_{key}_wall_s"] = round(wall, 4)
                out[f"libcosim_{key}_real_time_factor"] = round(rs[0].simulated_s / wall, 2)
                out[f"libcosim_{key}_status"] = rs[0].status
                print(f"    {key:10s} {wall:7.3f} s wall = "
                      f"{rs[0].simulated_s / wall:6.1f}x real time ({rs[0].status})")
            ratio = out["libcosim_pythonfmu_wall_s"] / out["libcosim_native_wall_s"]
            out["libcosim_pythonfmu_over_native_wall"] = round(ratio, 3)
            diff = _largest(res["pythonfmu"][0].data, res["native"][0].data)
            out["libcosim_records_largest_relative_difference"] = diff
            print(f"    native {ratio:.2f}x faster; largest relative difference of the "
                  f"records: {diff:.3g}")

    out["load_average_after"] = _load()
    print(f"\nload average after {' '.join(map(str, out['load_average_after']))}")
    if args.out:
        d = Path(args.out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "bench_native.json").write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {d / 'bench_native.json'}")
    sys.stdout.flush()
    os._exit(0)  # no interpreter teardown with PythonFMU binaries loaded


if __name__ == "__main__":
    sys.exit(main())
