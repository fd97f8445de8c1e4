"""Benchmark: the PythonFMU set's closed-loop step, instructions inside and outside the C steps.

    python benchmarks/bench_pythonfmu_step.py                  # prints the figures
    python benchmarks/bench_pythonfmu_step.py --out docs/bench # + docs/bench/bench_pythonfmu_step.json

The three slaves of rigid-30s (plant, controller, rigid environment) are driven in this
process as pythonfmu's C++ side drives them for a master every 2 ms step: get_real of every
slave's Real outputs, set_real of every connected Real input (inputs are connected to the
output of the same name), then each slave's do_step. Each set of slaves is counted in its
own run of this script under valgrind --tool=callgrind with collection off: it warms up
(the get/set plans are compiled on the first calls), switches collection on for STEPS
closed-loop steps (callgrind_control) and reads the C steps' shares from the dump: the
instructions executed in the three C libraries' own code (the plant's, controller's and
environment's csrc/, built by fmus/common/clib.py; their maths is their own, fpm_math, so
no libm time hides outside them).

The sets, counted in one sitting:
- ``baseline``: the slaves of BASELINE (the commit before the plant's speed work), its
  ``fmus/`` taken from git (``git archive``) into a temporary folder;
- ``generic``: today's slaves with FAST_STEP = False (SlaveBase.do_step everywhere), the path
  the fast ones must equal bit for bit;
- ``fast``: today's slaves as shipped;
- ``floor``: the same driver around stand-ins that answer at once (a stored list for
  get_real, nothing for set_real and do_step): the driver's own cost, which stands for
  pythonfmu's C++ side and is no slave's.
The slaves' Python is a set's instructions outside the C steps less the floor's.

Instruction counts, not times: the machine this runs on is shared, and wall times there are
noise; the count of the same work is the same whatever the load.
"""
from __future__ import annotations

import argparse
import datetime
import functools
import json
import os
import subprocess
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
if os.environ.get("BENCH_PYTHONFMU_TREE"):  # the baseline's run: its fmus/, not today's
    sys.path.insert(0, os.environ["BENCH_PYTHONFMU_TREE"])

H = 0.002
#: the commit whose slaves are the baseline (benchmarks/baseline/ keeps its plant step)
BASELINE = "aa46969"
KINDS = ("baseline", "generic", "fast", "floor")
WARMUP = 200
ROUNDS = 7          # wall-time rounds, the sets alternating
WALL_STEPS = 5000   # closed-loop steps a round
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
    return _wired(slaves)


class _StandIn:
    """A slave that answers at once: the driver's floor (see the module docstring)."""

    def __init__(self, slave):
        self.vars, self.instance_name = slave.vars, slave.instance_name
        self._out = [0.0] * len(slave.vars)

    def get_real(self, vrs):
        return self._out

    def set_real(self, vrs, values):
        pass

    def do_step(self, t, h):
        return True


def _wired(slaves):
    """The driver's step() over `slaves`, inputs wired to the outputs of the same name."""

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


def _warm_driver(kind):
    """The driver's step() over the set `kind`, after WARMUP steps (the get/set plans are
    compiled on the first calls)."""
    step, slaves = closed_loop(kind != "generic")
    if kind == "floor":
        step, _ = _wired([_StandIn(s) for s in slaves])
    for _ in range(WARMUP):
        step()
    return step


def _under_callgrind(kind, steps: int) -> None:
    def ctl(*a):
        subprocess.run(["callgrind_control", *a, str(os.getpid())], capture_output=True)
    step = _warm_driver(kind)
    ctl("-z")
    ctl("-i", "on")
    for _ in range(steps):
        step()
    ctl("-i", "off")
    ctl("-d", kind)


def _under_wall(kind, steps: int) -> None:
    """Print the wall time per step [us] of `steps` closed-loop steps after the warm-up."""
    step = _warm_driver(kind)
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    print(json.dumps((time.perf_counter() - t0) / steps * 1e6))


def wall_times(kinds=KINDS, rounds: int = ROUNDS, steps: int = WALL_STEPS) -> dict:
    """Median wall time per closed-loop step [us] of each set, each timed in a process of
    its own, the sets alternating round by round (a load that comes and goes falls on
    all of them alike)."""
    times = {k: [] for k in kinds}
    for _ in range(rounds):
        for kind in kinds:
            r = subprocess.run([sys.executable, __file__, "--under-wall", kind, str(steps)],
                               capture_output=True, text=True, timeout=7200,
                               env=_env(kind), check=True)
            times[kind].append(json.loads(r.stdout.strip().splitlines()[-1]))
    res = {f"{k}_wall_us_per_step": round(statistics.median(v), 2) for k, v in times.items()}
    res.update({f"{k}_wall_us_rounds": [round(x, 2) for x in v] for k, v in times.items()})
    if {"baseline", "fast"} <= set(kinds):
        res["wall_fast_over_baseline"] = round(res["fast_wall_us_per_step"]
                                               / res["baseline_wall_us_per_step"], 3)
    return res


@functools.lru_cache(maxsize=None)
def _baseline_tree() -> Path:
    """BASELINE's fmus/ (its slaves, models and C sources), unpacked once a run."""
    tree = Path(tempfile.mkdtemp(prefix="bench_pythonfmu_step-")) / f"baseline-{BASELINE}"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", BASELINE, "fmus"],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def _env(kind) -> dict:
    """The environment of the set `kind`'s process: the baseline's has BASELINE's fmus/
    first on its path (the script's own stays second)."""
    env = dict(os.environ, PYTHONHASHSEED="0")
    if kind == "baseline":
        env["BENCH_PYTHONFMU_TREE"] = str(_baseline_tree())
    return env


def instructions(kinds=KINDS, steps: int = STEPS) -> dict:
    """Instructions per closed-loop step: total, in the C steps, outside them, per kind;
    the slaves' Python (outside the C steps less the floor) and its ratios."""
    work = Path(tempfile.mkdtemp(prefix="bench_pythonfmu_step-cg-"))
    res = {}
    for kind in kinds:
        out = work / f"cg.{kind}"
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                        f"--callgrind-out-file={out}", sys.executable, __file__,
                        "--under-callgrind", kind, str(steps)],
                       capture_output=True, text=True, timeout=7200, env=_env(kind),
                       check=True)
        # self cost per function (every function: threshold 100 %), summed per library
        r = subprocess.run(["callgrind_annotate", "--inclusive=no", "--threshold=100",
                            f"{out}.1"], capture_output=True, text=True, check=True)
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
    if "floor" in kinds:
        floor = res["floor_outside_c_per_step"]
        for kind in kinds:
            if kind != "floor":
                res[f"{kind}_slaves_python_per_step"] = res[f"{kind}_outside_c_per_step"] - floor
    for kind in ("generic", "fast"):
        if {kind, "baseline", "floor"} <= set(kinds):
            res[f"slaves_python_{kind}_over_baseline"] = round(
                res[f"{kind}_slaves_python_per_step"] / res["baseline_slaves_python_per_step"], 3)
    return res


def _load():
    return [round(x, 2) for x in os.getloadavg()]


def _commit():
    r = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                       capture_output=True, text=True)
    return r.stdout.strip()


def table(d: dict) -> str:
    """docs/benchmarks.md's table of docs/bench/bench_pythonfmu_step.json."""
    kinds = ("baseline", "generic", "fast")
    rows = [f"| instructions per closed-loop step | baseline slaves ({d['baseline_commit']}) | "
            "today's, FAST_STEP off | today's, as shipped |", "|---|---:|---:|---:|"]
    # (the split between the three libraries is not given: callgrind_annotate merges
    # functions of the same name, such as the shared fpm_* maths, across them)
    inside = {k: sum(d[f"{k}_c_{key}_per_step"] for key, _ in C_LIBRARIES) for k in kinds}
    rows.append("| in the C steps (the three csrc/ libraries) | "
                + " | ".join(f"{inside[k]:,}" for k in kinds) + " |")
    rows.append("| outside them: the driver (pythonfmu's side, stand-in slaves) | "
                + " | ".join(f"{d['floor_outside_c_per_step']:,}" for _ in kinds) + " |")
    rows.append("| **outside them: the slaves' Python** | "
                + " | ".join(f"**{d[f'{k}_slaves_python_per_step']:,}**" for k in kinds) + " |")
    rows.append("| total | " + " | ".join(f"{d[f'{k}_instructions_per_step']:,}" for k in kinds)
                + " |")
    if "fast_wall_us_per_step" in d:
        rows.append("| wall time per step, the driver's included (median) | "
                    + " | ".join(f"{d[f'{k}_wall_us_per_step']:.2f} us" for k in kinds) + " |")
    return "\n".join(rows) + (
        f"\n\nThe slaves' Python, as shipped / baseline = "
        f"{d['slaves_python_fast_over_baseline']:.3f}; FAST_STEP off / baseline = "
        f"{d['slaves_python_generic_over_baseline']:.3f} (callgrind, {d['steps']} steps after "
        f"{d['warmup']}; commit {d['commit']}, load average {d['load_average_before'][0]} "
        f"during the sitting: instruction counts do not depend on it)."
        + (f" Wall time, as shipped / baseline = {d['wall_fast_over_baseline']:.3f}: medians "
           f"of {d['wall_rounds']} alternating rounds of {d['wall_steps']:,} steps, each set "
           f"in a process of its own; the driver alone takes "
           f"{d['floor_wall_us_per_step']:.2f} us a step." if "wall_fast_over_baseline" in d
           else ""))


def main(argv=None) -> int:
    if len(sys.argv) > 1 and sys.argv[1] in ("--under-callgrind", "--under-wall"):
        (_under_callgrind if sys.argv[1] == "--under-callgrind" else _under_wall)(
            sys.argv[2], int(sys.argv[3]))
        sys.stdout.flush()
        os._exit(0)  # no dlclose of the C libraries at exit
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--rounds", type=int, default=ROUNDS,
                    help="wall-time rounds (0: instruction counts only)")
    ap.add_argument("--kinds", default=",".join(KINDS),
                    help=f"the sets to count, of {','.join(KINDS)} (default: all)")
    a = ap.parse_args(argv)
    kinds = tuple(k for k in a.kinds.split(",") if k)
    if not kinds or set(kinds) - set(KINDS):
        ap.error(f"--kinds {a.kinds!r}: give some of {','.join(KINDS)}")
    res = {"benchmark": "benchmarks/bench_pythonfmu_step.py",
           "about": "the PythonFMU set of rigid-30s (plant, controller, rigid environment) "
                    "in-process: get_real, set_real, do_step per slave per 2 ms step; "
                    "instructions per step (callgrind), in the C steps and outside them; "
                    "median wall time per step over alternating rounds",
           "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
           "commit": _commit(), "cores": os.cpu_count(), "load_average_before": _load(),
           "warmup": WARMUP, "steps": a.steps, "baseline_commit": BASELINE}
    res.update(instructions(kinds, a.steps))
    if a.rounds > 0:
        res["wall_rounds"], res["wall_steps"] = a.rounds, WALL_STEPS
        res.update(wall_times(kinds, a.rounds))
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
