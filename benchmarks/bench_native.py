"""Benchmark of the native (C, no Python) FMUs against their PythonFMU builds.

    python benchmarks/bench_native.py                  # both parts, 3 repetitions
    python benchmarks/bench_native.py --repeat 5 --scenarios rigid-30s deformable-15s

1. Each native FMU alone through FMPy, as a master drives it every 2 ms step: fmi2SetReal
   of its Real inputs, fmi2DoStep, fmi2GetReal of its Real outputs. Median time per step
   over blocks of steps, PythonFMU against native, and their ratio.
2. Whole shipped scenarios in the project's master (`cosim bench` figures): the PythonFMU
   set against the native set (`--native`), in one process, alternating, median over
   repetitions: real-time factor, the time per step in each FMU, the master's own time per
   FMU, and the largest relative difference between the two runs' records.
3. The same scenario in libcosim (cosim.interop.libcosim) with both sets, timed side by side.

The README's "Native FMUs" figures come from this script.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim import build as pybuild  # noqa: E402
from cosim import scenario as S  # noqa: E402
from cosim.master import run_system  # noqa: E402
from cosim.native_build import NATIVE_MODELS, build_native, use_native  # noqa: E402
from cosim.system import build_system  # noqa: E402

H = 0.002


def fmi_loop(path: Path, name: str, steps: int, blocks: int) -> float:
    """Median wall time [us] of set + doStep + get per step, over `blocks` blocks."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]
    d = extract(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=name, instanceName="bench")
    f.instantiate(loggingOn=False)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    ins = [v.valueReference for v in md.modelVariables
           if v.causality == "input" and v.type == "Real"]
    u0 = f.getReal(ins)
    if "surface_x" in vr:  # an environment: a tip pressed 1 mm in, sliding to and fro
        x0, y0 = f.getReal([vr["surface_x"], vr["surface_y"]])
        u0[:4] = [x0, y0 - 1e-3, 0.0, 0.0]
    per_step, t = [], 0.0
    for _ in range(blocks):
        t0 = time.perf_counter()
        for k in range(steps):
            u = list(u0)
            u[0] += 0.02 * math.sin(3 * t)
            u[2] += 0.06 * math.cos(3 * t)
            f.setReal(ins, u)
            f.doStep(t, H)
            f.getReal(outs)
            t += H
        per_step.append((time.perf_counter() - t0) / steps * 1e6)
    f.terminate()
    # PythonFMU binaries are never unloaded in this process (dlclose at exit; see
    # tests/conftest.py), so freeInstance only
    f.freeInstance()
    shutil.rmtree(d, ignore_errors=True)
    return statistics.median(per_step)


def _largest(a, b) -> float:
    import numpy as np
    with np.errstate(all="ignore"):
        rel = np.abs(a - b) / np.maximum(np.abs(a), np.abs(b))
    rel[a == b] = 0.0
    return float(np.nanmax(rel)) if rel.size else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=2000, help="steps per block in part 1")
    ap.add_argument("--scenarios", nargs="*", default=["rigid-30s", "deformable-15s"])
    ap.add_argument("--libcosim", default="rigid-30s", help="scenario of part 3 ('' skips it)")
    args = ap.parse_args(argv)
    import fmpy.fmi1
    fmpy.fmi1._FMU.freeLibrary = lambda self: None  # never dlclose a PythonFMU binary

    py = pybuild.ensure_built()
    nat = build_native(list(NATIVE_MODELS))
    print(f"machine: {os.cpu_count()} cores, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("\n1. one FMU through FMPy: set inputs + doStep + get outputs, per step "
          f"(median of {args.repeat * 3} blocks of {args.steps} steps)")
    print(f"  {'FMU':24s} {'PythonFMU':>12s} {'native':>12s} {'ratio':>8s}")
    for name in NATIVE_MODELS:
        a = fmi_loop(py[name], name, args.steps, args.repeat * 3)
        b = fmi_loop(nat[name], name, args.steps, args.repeat * 3)
        print(f"  {name:24s} {a:9.1f} us {b:9.2f} us {a / b:7.1f}x")

    print(f"\n2. whole scenarios in the project's master (median of {args.repeat} runs each)")
    for sc_name in args.scenarios:
        sc = S.resolve(sc_name)
        sc_nat, python = use_native(sc)
        runs = {"PythonFMU": [], "--native": []}
        for _ in range(args.repeat):
            for label, s in (("PythonFMU", sc), ("--native", sc_nat)):
                r = run_system(build_system(s), profile=True)
                assert r.completed, r.error
                runs[label].append(r)
        print(f"  {sc_name} ({', '.join(python) or 'nothing'} still PythonFMU under --native)")
        for label, rs in runs.items():
            rtf = statistics.median(r.real_time_factor for r in rs)
            per = {n: statistics.median(r.profile["fmus"][n]["total_us"] for r in rs)
                   for n in rs[0].profile["fmus"]}
            master = statistics.median(r.profile["master_per_fmu_us"] for r in rs)
            fmus = ", ".join(f"{n} {v:.1f} us" for n, v in per.items())
            print(f"    {label:10s} {rtf:6.1f}x real time; per step: {fmus}; master "
                  f"{master:.2f} us per FMU")
        print(f"    largest relative difference of the records: "
              f"{_largest(runs['PythonFMU'][0].data, runs['--native'][0].data):.3g}")

    if args.libcosim:
        from cosim.interop.libcosim import available, run_libcosim
        why = available()
        if why:
            print(f"\n3. libcosim: skipped ({why})")
        else:
            sc = S.resolve(args.libcosim)
            sc_nat, _ = use_native(sc)
            print(f"\n3. {args.libcosim} in libcosim (median of {args.repeat} runs each)")
            res = {}
            for label, s_ in (("PythonFMU", sc), ("native", sc_nat)):
                rs = [run_libcosim(build_system(s_)) for _ in range(args.repeat)]
                res[label] = rs
                wall = statistics.median(r.wall_time_s for r in rs)
                print(f"    {label:10s} {wall:7.3f} s wall = "
                      f"{rs[0].simulated_s / wall:6.1f}x real time ({rs[0].status})")
            print(f"    largest relative difference of the records: "
                  f"{_largest(res['PythonFMU'][0].data, res['native'][0].data):.3g}")
    sys.stdout.flush()
    os._exit(0)  # no interpreter teardown with PythonFMU binaries loaded


if __name__ == "__main__":
    sys.exit(main())
