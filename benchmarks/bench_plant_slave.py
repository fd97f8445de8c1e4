"""Benchmark: the PythonFMU plant's Python around its C step, generic do_step against the fast one.

    python benchmarks/bench_plant_slave.py                  # prints the figures
    python benchmarks/bench_plant_slave.py --out docs/bench # + docs/bench/bench_plant_slave.json

The plant slave (fmus/plant/fpm_plant_slave.py) is driven in this process as pythonfmu's
C++ side drives it every 2 ms step: set_real of its 14 Real inputs (rigid-30s's recorded
plant inputs, benchmarks/plant_replay.py), do_step, get_real of its 21 Real outputs. Blocks
of steps alternate between ``FAST_STEP = False`` (SlaveBase.do_step, as before) and True
(the fast do_step); each figure is the median over blocks of the time per step. The C step
alone (benchmarks/csrc/plant_step_loop.c on the same inputs, no Python) is timed in the same
sitting; what the slave adds around it is the difference. Trust the ratio on a busy machine.

``--instructions`` instead counts instructions per step with callgrind (robust to the load):
the script runs itself under valgrind with collection off, switches it on for one block of
each kind (callgrind_control) and reads the C step's share (step_once, inclusive) from the
dumps: total, inside the C step, and outside it, per step.
"""
from __future__ import annotations

import argparse
import ctypes
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import plant_replay as R  # noqa: E402
from bench_native import _commit, _load  # noqa: E402
from bench_plant_step import NEW, loop_exe, loop_input  # noqa: E402

H = 0.002
BLOCK = 1000


def slave_loop(inputs, rounds: int) -> dict:
    from fmus.plant.fpm_plant_slave import FlexibleManipulator
    names = R.TAU + R.LAW + R.POINT
    s = FlexibleManipulator(instance_name="bench", resources=None)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    by_name = {v.name: v for v in s.vars.values()}
    ivr = [by_name[n].value_reference for n in names]
    ovr = [vr for vr, v in s.vars.items() if v.causality.name == "output"
           and type(v).__name__ == "Real"]
    rows = [[float(inputs[n][i]) for n in names] for i in range(len(inputs["tau1"]))]
    times = {False: [], True: []}
    t, i = 0.0, 0
    set_real, do_step, get_real = s.set_real, s.do_step, s.get_real
    for _ in range(rounds):
        for fast_step in (False, True):
            s.FAST_STEP = fast_step
            t0 = time.perf_counter()
            for _k in range(BLOCK):
                set_real(ivr, rows[i])
                if not do_step(t, H):
                    raise SystemExit(f"bench_plant_slave: the step at t = {t} s failed")
                get_real(ovr)
                t += H
                i = (i + 1) % len(rows)
            times[fast_step].append((time.perf_counter() - t0) / BLOCK * 1e6)
    return {k: statistics.median(v) for k, v in times.items()}


def _under_callgrind(inputs_file: Path, steps: int) -> None:
    """(In the process valgrind runs) the slave stepped `steps` times per kind, twice: the
    first pass compiles the get/set plans, the second is counted (collection on only there)."""
    import numpy as np
    inputs = dict(np.load(inputs_file))
    from fmus.plant.fpm_plant_slave import FlexibleManipulator

    def ctl(*a):
        subprocess.run(["callgrind_control", *a, str(os.getpid())], capture_output=True)
    names = R.TAU + R.LAW + R.POINT
    rows = [[float(inputs[n][i]) for n in names] for i in range(steps)]
    for fast_step in (False, True):
        s = FlexibleManipulator(instance_name="bench", resources=None)
        s.FAST_STEP = fast_step
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        by_name = {v.name: v for v in s.vars.values()}
        ivr = [by_name[n].value_reference for n in names]
        ovr = [vr for vr, v in s.vars.items() if v.causality.name == "output"
               and type(v).__name__ == "Real"]
        t = 0.0
        for k in range(2):
            if k == 1:
                ctl("-z")
                ctl("-i", "on")
            for row in rows:
                s.set_real(ivr, row)
                s.do_step(t, H)
                s.get_real(ovr)
                t += H
        ctl("-i", "off")
        ctl("-d", f"fast={fast_step}")


def instructions(steps: int = 1000) -> dict:
    """Instructions per slave step (set_real + do_step + get_real), generic and fast."""
    import numpy as np
    work = Path(tempfile.mkdtemp(prefix="bench_plant_slave-cg-"))
    inputs = R.record_inputs("rigid-30s")
    np.savez(work / "inputs.npz", **inputs)
    out = work / "cg.out"
    env = dict(os.environ, PYTHONHASHSEED="0")
    subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                    f"--callgrind-out-file={out}", sys.executable, __file__,
                    "--under-callgrind", str(work / "inputs.npz"), str(steps)],
                   capture_output=True, text=True, timeout=3600, env=env, check=True)
    res = {}
    for i, kind in ((1, "generic"), (2, "fast")):
        r = subprocess.run(["callgrind_annotate", "--inclusive=yes", f"{out}.{i}"],
                           capture_output=True, text=True, check=True)
        total = c = 0
        for line in r.stdout.splitlines():
            if "PROGRAM TOTALS" in line:
                total = int(line.split()[0].replace(",", ""))
            elif ":step_once " in line and c == 0:
                c = int(line.split()[0].replace(",", ""))
        res[f"{kind}_instructions_per_step"] = round(total / steps)
        res[f"{kind}_c_step_instructions_per_step"] = round(c / steps)
        res[f"{kind}_outside_c_instructions_per_step"] = round((total - c) / steps)
    return res


def main(argv=None) -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--under-callgrind":
        _under_callgrind(Path(sys.argv[2]), int(sys.argv[3]))
        sys.stdout.flush()
        os._exit(0)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--instructions", action="store_true",
                    help="count instructions with callgrind instead of timing")
    a = ap.parse_args(argv)
    if a.instructions:
        for k, v in instructions().items():
            print(f"{k}: {v}")
        sys.stdout.flush()
        os._exit(0)
    res = {"benchmark": "benchmarks/bench_plant_slave.py",
           "about": "the PythonFMU plant slave in-process: set_real + do_step + get_real per "
                    "2 ms step, generic (SlaveBase.do_step) against fast do_step, blocks "
                    f"of {BLOCK} steps alternating, medians; the C step alone in the same "
                    "sitting; _us per step",
           "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
           "commit": _commit(), "cores": os.cpu_count(), "load_average_before": _load(),
           "rounds": a.rounds}
    inputs = R.record_inputs("rigid-30s")
    work = Path(tempfile.mkdtemp(prefix="bench_plant_slave-"))
    lib = R.typed(ctypes.CDLL(str(R.compile_step(NEW, work))))
    _rec, args, P0, S0 = R.replay(inputs, lib, capture=True)
    lay = (ctypes.c_long * 24)()
    lib.fpm_layout(int(P0[0]), lay)
    loop_input(work / "in.bin", P0, S0, lay[2], args)
    exe = loop_exe(NEW, work)
    c = []
    for _ in range(3):
        r = subprocess.run([str(exe), str(work / "in.bin"), str(work / "o.bin"), "1"],
                           capture_output=True, text=True, check=True, timeout=600)
        c.append(float(r.stdout.split()[0]) / 1000.0)
    m = slave_loop(inputs, a.rounds)
    res["c_step_alone_us"] = round(statistics.median(c), 3)
    res["generic_us_per_step"] = round(m[False], 3)
    res["fast_us_per_step"] = round(m[True], 3)
    res["generic_outside_c_us"] = round(m[False] - res["c_step_alone_us"], 3)
    res["fast_outside_c_us"] = round(m[True] - res["c_step_alone_us"], 3)
    res["outside_c_ratio"] = round(res["generic_outside_c_us"] / res["fast_outside_c_us"], 2)
    res["load_average_after"] = _load()
    for k, v in res.items():
        print(f"{k}: {v}")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "bench_plant_slave.json").write_text(json.dumps(res, indent=2) + "\n")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main())
