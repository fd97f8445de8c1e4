"""Benchmark: the PythonFMU set's closed-loop step, instructions inside and outside the C steps.

    python benchmarks/bench_pythonfmu_step.py                  # prints the figures
    python benchmarks/bench_pythonfmu_step.py --out docs/bench # + docs/bench/bench_pythonfmu_step.json

The three slaves of rigid-30s (plant, controller, rigid environment) are driven in this
process as pythonfmu's C++ side drives them for a master every 2 ms step: get_real of every
slave's Real outputs, set_real of every connected Real input (inputs are connected to the
output of the same name), then each slave's do_step. The script runs itself under
valgrind --tool=callgrind with collection off, warms up (the get/set plans are compiled on
the first calls), switches collection on for STEPS closed-loop steps (callgrind_control) and
reads the C steps' shares from the dump: the instructions executed in the three C
libraries' own code (fmus/plant/csrc/plant_step.c, fmus/controller/csrc/hybrid_law.c,
fmus/environment/csrc/contact.c, built by fmus/common/clib.py; their maths is their own,
fpm_math, so no libm time hides outside them). What is left is the slaves' Python around
them (and the interpreter's and ctypes' own work for it).

Instruction counts, not times: the machine this runs on is shared, and wall times there are
noise; the count of the same work is the same whatever the load. ``--generic`` counts the
slaves with FAST_STEP = False (SlaveBase.do_step everywhere), the path the fast ones must
equal bit for bit; the default counts both and their ratio.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

H = 0.002
WARMUP = 200
STEPS = 500
# the C libraries of the steps: (key, the prefix of their file name in clib's cache)
C_LIBRARIES = (("plant", "plant_step-"), ("controller", "hybrid_law-"),
               ("environment", "contact-"))


def closed_loop(fast_step: bool):
    """The three slaves initialised and wired by port name; returns step() -> None."""
    from fmus.controller.fpm_controller_slave import HybridController
    from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
    from fmus.plant.fpm_plant_slave import FlexibleManipulator
    slaves = [cls(instance_name=n, resources=None) for cls, n in (
        (FlexibleManipulator, "plant"), (HybridController, "controller"),
        (RigidEnvironment, "environment"))]
    for s in slaves:
        s.FAST_STEP = fast_step
        s.enter_initialization_mode()
        s.exit_initialization_mode()

    def reals(s, causality):
        return [(v.name, vr) for vr, v in s.vars.items()
                if v.causality.name == causality and type(v).__name__ == "Real"]
    outs = [[vr for _n, vr in reals(s, "output")] for s in slaves]
    source = {}  # output name -> (slave index, position in its output list)
    for i, s in enumerate(slaves):
        for j, (name, _vr) in enumerate(reals(s, "output")):
            source.setdefault(name, (i, j))
    plan = []  # per slave: (input vrs, [(source slave, position)])
    for i, s in enumerate(slaves):
        ins = [(name, vr) for name, vr in reals(s, "input")
               if name in source and source[name][0] != i]
        plan.append(([vr for _n, vr in ins], [source[n] for n, _vr in ins]))
    t = [0.0]

    def step():
        values = [s.get_real(o) for s, o in zip(slaves, outs)]
        for s, (ivr, src) in zip(slaves, plan):
            s.set_real(ivr, [values[i][j] for i, j in src])
        for s in slaves:
            if not s.do_step(t[0], H):
                raise SystemExit(f"bench_pythonfmu_step: {s.instance_name}'s step at "
                                 f"t = {t[0]} s failed")
        t[0] += H
    return step, slaves


def _under_callgrind(kinds, steps: int) -> None:
    def ctl(*a):
        subprocess.run(["callgrind_control", *a, str(os.getpid())], capture_output=True)
    for kind in kinds:
        step, _slaves = closed_loop(kind == "fast")
        for _ in range(WARMUP):
            step()
        ctl("-z")
        ctl("-i", "on")
        for _ in range(steps):
            step()
        ctl("-i", "off")
        ctl("-d", kind)


def instructions(kinds=("generic", "fast"), steps: int = STEPS) -> dict:
    """Instructions per closed-loop step: total, in the C steps, outside them, per kind."""
    work = Path(tempfile.mkdtemp(prefix="bench_pythonfmu_step-cg-"))
    out = work / "cg.out"
    env = dict(os.environ, PYTHONHASHSEED="0")
    subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                    f"--callgrind-out-file={out}", sys.executable, __file__,
                    "--under-callgrind", ",".join(kinds), str(steps)],
                   capture_output=True, text=True, timeout=7200, env=env, check=True)
    res = {}
    for i, kind in enumerate(kinds, 1):
        # self cost per function (every function: threshold 100 %), summed per library
        r = subprocess.run(["callgrind_annotate", "--inclusive=no", "--threshold=100",
                            f"{out}.{i}"], capture_output=True, text=True, check=True)
        total, c = 0, dict.fromkeys((k for k, _ in C_LIBRARIES), 0)
        for line in r.stdout.splitlines():
            if "PROGRAM TOTALS" in line:
                total = int(line.split()[0].replace(",", ""))
                continue
            if not line.rstrip().endswith(".so]"):
                continue
            lib = os.path.basename(line.rstrip()[:-1].rsplit("[", 1)[1])
            for key, prefix in C_LIBRARIES:
                if lib.startswith(prefix):
                    c[key] += int(line.split()[0].replace(",", ""))
        inside = sum(c.values())
        res[f"{kind}_instructions_per_step"] = round(total / steps)
        for key, _ in C_LIBRARIES:
            res[f"{kind}_c_{key}_per_step"] = round(c[key] / steps)
        res[f"{kind}_outside_c_per_step"] = round((total - inside) / steps)
    if "generic" in kinds and "fast" in kinds:
        res["outside_c_fast_over_generic"] = round(
            res["fast_outside_c_per_step"] / res["generic_outside_c_per_step"], 3)
    return res


def _load():
    return [round(x, 2) for x in os.getloadavg()]


def _commit():
    r = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                       capture_output=True, text=True)
    return r.stdout.strip()


def table(d: dict) -> str:
    """docs/benchmarks.md's table of docs/bench/bench_pythonfmu_step.json."""
    rows = ["| instructions per closed-loop step | generic slaves (FAST_STEP off) | "
            "fast slaves |", "|---|---:|---:|"]
    # (the split between the three libraries is not given: callgrind_annotate merges
    # functions of the same name, such as the shared fpm_* maths, across them)
    inside = {k: sum(d[f"{k}_c_{key}_per_step"] for key, _ in C_LIBRARIES)
              for k in ("generic", "fast")}
    rows.append(f"| in the C steps (plant_step.c, hybrid_law.c, contact.c) | "
                f"{inside['generic']:,} | {inside['fast']:,} |")
    rows.append(f"| **outside the C steps (the slaves' Python)** | "
                f"**{d['generic_outside_c_per_step']:,}** | "
                f"**{d['fast_outside_c_per_step']:,}** |")
    rows.append(f"| total | {d['generic_instructions_per_step']:,} | "
                f"{d['fast_instructions_per_step']:,} |")
    return "\n".join(rows) + (
        f"\n\nOutside the C steps, fast / generic = {d['outside_c_fast_over_generic']:.3f} "
        f"(callgrind, {d['steps']} steps after {d['warmup']}; commit {d['commit']}, "
        f"load average {d['load_average_before'][0]} during the sitting: instruction counts "
        f"do not depend on it).")


def main(argv=None) -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--under-callgrind":
        _under_callgrind(sys.argv[2].split(","), int(sys.argv[3]))
        sys.stdout.flush()
        os._exit(0)  # no dlclose of the C libraries at exit
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--generic", action="store_true", help="count the generic slaves only")
    ap.add_argument("--fast", action="store_true", help="count the fast slaves only")
    a = ap.parse_args(argv)
    kinds = ("generic",) if a.generic else ("fast",) if a.fast else ("generic", "fast")
    res = {"benchmark": "benchmarks/bench_pythonfmu_step.py",
           "about": "the PythonFMU set of rigid-30s (plant, controller, rigid environment) "
                    "in-process: get_real, set_real, do_step per slave per 2 ms step; "
                    "instructions per step (callgrind), in the C steps and outside them",
           "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
           "commit": _commit(), "cores": os.cpu_count(), "load_average_before": _load(),
           "warmup": WARMUP, "steps": a.steps}
    res.update(instructions(kinds, a.steps))
    res["load_average_after"] = _load()
    for k, v in res.items():
        print(f"{k}: {v}")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "bench_pythonfmu_step.json").write_text(json.dumps(res, indent=2) + "\n")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main())
