"""Benchmark: the plant's C step against its baseline (the step before its speed work), in one sitting.

    python benchmarks/bench_plant_step.py                     # 5 rounds, prints the figures
    python benchmarks/bench_plant_step.py --out docs/bench    # + docs/bench/bench_plant_step.json

The baseline is ``benchmarks/baseline/plant_step_aa46969.c``, today's main's step kept
verbatim, so both are compiled and timed side by side on the same inputs:

1. inputs: rigid-30s with the native FMUs, every step's plant inputs recorded (the
   controller's torques, the environment's law; benchmarks/plant_replay.py);
2. accuracy: the default plant replayed open loop with those inputs through the model layer
   (``Plant.step_values``, the PythonFMU build's path) on either step; the largest
   differences of the positions [m] and of the forces and moment [N, N.m] over the 30 s;
3. plant alone: ``benchmarks/csrc/plant_step_loop.c`` runs the exact ``fpm_step`` arguments
   of that replay with no Python and no FMI: median wall time per step over rounds that
   alternate the two builds, their ratio, and (with valgrind) the instructions per step,
   which the machine's load does not change;
4. closed loop: rigid-30s in the bare C loop (cosim.engine.baseline) with the native FMUs,
   the plant FMU built once from each step source: median step time and ratio, rounds
   alternating.

The load average is stored before and after; on a busy machine trust the instruction
counts and the ratios (each round times both builds within seconds), not the absolute
times. No test times anything: the figures are this script's.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import plant_replay as R  # noqa: E402
from bench_native import _commit, _load  # noqa: E402

NEW = REPO / "fmus" / "plant" / "csrc" / "plant_step.c"
LOOP = REPO / "benchmarks" / "csrc" / "plant_step_loop.c"
BUILDS = (("baseline", R.BASELINE), ("new", NEW))


def loop_exe(source: Path, work: Path) -> Path:
    from fmus.common import clib
    exe = work / f"loop-{source.stem}"
    subprocess.run([*clib._compiler(), "-O2", "-ffp-contract=off", "-I", str(R.INCLUDE),
                    f'-DPLANT_STEP="{source}"', "-o", str(exe), str(LOOP), "-lm"],
                   check=True, capture_output=True, timeout=300)
    return exe


def loop_input(path: Path, P0, S0, wsize: int, args) -> None:
    with open(path, "wb") as f:
        np.array([len(P0), len(S0), wsize, len(args)], dtype=np.int64).tofile(f)
        P0.tofile(f)
        S0.tofile(f)
        np.ascontiguousarray(args, dtype=float).tofile(f)


def instructions(exe: Path, inp: Path, work: Path):
    """Instructions per fpm_step under callgrind, or None without valgrind."""
    if shutil.which("valgrind") is None:
        return None
    out = work / f"cg-{exe.name}"
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        "--toggle-collect=fpm_step", str(exe), str(inp), str(work / "o.bin"), "1"],
                       capture_output=True, text=True, timeout=1800)
    for line in r.stderr.splitlines():
        if "refs:" in line:
            return int(line.split()[-1].replace(",", ""))
    return None


def native_plants(work: Path) -> dict:
    """The native plant FMU built from each step source: name -> path."""
    from cosim.builders import native, toolchain
    from cosim.builders import pyfmu as pybuild
    py = pybuild.ensure_built(["FlexibleManipulator"])["FlexibleManipulator"]
    out = {}
    stage = native.stage_sources
    for name, src in BUILDS:
        def staged(ident, xml, values, dest, fmi=2, _src=src):
            files = stage(ident, xml, values, dest, fmi=fmi)
            shutil.copyfile(_src, Path(dest) / "plant_step.c")
            return files
        native.stage_sources = staged
        try:
            out[name] = native.build_native_fmu("FlexibleManipulator", py, work / name,
                                                platforms=(toolchain.host_platform(),))
        finally:
            native.stage_sources = stage
    return out


def table(d: dict) -> str:
    """The docs/benchmarks.md table of a bench_plant_step.json."""
    la = lambda v: " ".join(f"{x:.2f}" for x in v)  # noqa: E731
    lines = [f"Machine: {d['cores']} cores, load average before {la(d['load_average_before'])}, "
             f"after {la(d['load_average_after'])}; {d['rounds']} alternating rounds, "
             f"{d['steps']} steps of rigid-30s's recorded plant inputs, commit {d['commit']}.",
             "",
             "| the plant's step, 2 ms | baseline (aa46969) | now | ratio |", "|---|---|---|---|"]
    lines.append(f"| alone, no Python, no FMI: median wall time | {d['alone_baseline_us_per_step']:.2f} us "
                 f"| {d['alone_new_us_per_step']:.2f} us | {d['alone_speedup']:.2f}x |")
    if d.get("alone_new_instructions_per_step"):
        lines.append(f"| alone: instructions (callgrind) | {d['alone_baseline_instructions_per_step']:,} "
                     f"| {d['alone_new_instructions_per_step']:,} | {d['alone_instruction_ratio']:.2f}x |")
    if "closed_loop_speedup" in d:
        lines.append(f"| `rigid-30s`, native set in the bare C loop: median step | "
                     f"{d['closed_loop_baseline_us_per_step']:.2f} us | "
                     f"{d['closed_loop_new_us_per_step']:.2f} us | {d['closed_loop_speedup']:.2f}x |")
    lines += ["", f"With the controller's torques and the environment's law replayed open loop, the "
              f"record of the step now differs from the baseline's by at most "
              f"{d['replay_max_position_difference_m']:.1e} m and "
              f"{d['replay_max_force_difference_N']:.1e} N over the 30 s."]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    ap.add_argument("--out", type=Path, help="write OUT/bench_plant_step.json")
    ap.add_argument("--no-closed-loop", action="store_true")
    a = ap.parse_args(argv)
    import ctypes

    import cosim
    from cosim.builders.native import use_native
    from cosim.engine.baseline import run_bare_loop
    from cosim.engine.master import Master
    from cosim.engine.system import build_system
    from fmus.plant import fast
    res = {"benchmark": "benchmarks/bench_plant_step.py",
           "about": "the plant's C step (fmus/plant/csrc/plant_step.c) against its baseline "
                    "(benchmarks/baseline/plant_step_aa46969.c) on rigid-30s's recorded plant "
                    "inputs; medians over alternating rounds in one sitting; _us per 2 ms step",
           "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
           "commit": _commit(), "cores": os.cpu_count(), "load_average_before": _load(),
           "rounds": a.rounds}
    work = Path(tempfile.mkdtemp(prefix="bench_plant_step-"))
    inputs = R.record_inputs("rigid-30s")
    res["steps"] = len(inputs["tau1"])
    libs = {"baseline": R.baseline_library(work),
            "new": fast.typed(ctypes.CDLL(str(R.compile_step(NEW, work))))}
    recs, exes, inps = {}, {}, {}
    args = None
    for name, src in BUILDS:
        rec, got, P0, S0 = R.replay(inputs, libs[name], capture=True)
        recs[name] = rec
        args = got if args is None else args  # the baseline's arguments drive both loops
        lay = (ctypes.c_long * 24)()
        libs[name].fpm_layout(int(P0[0]), lay)
        inps[name] = work / f"in-{name}.bin"
        loop_input(inps[name], P0, S0, lay[2], args)
        exes[name] = loop_exe(src, work)
    dp, df = R.compare(recs["baseline"], recs["new"])
    res["replay_max_position_difference_m"] = dp
    res["replay_max_force_difference_N"] = df
    # plant alone, alternating
    t = {name: [] for name, _ in BUILDS}
    for _ in range(a.rounds):
        for name, _src in BUILDS:
            r = subprocess.run([str(exes[name]), str(inps[name]), str(work / f"out-{name}.bin"), "3"],
                               capture_output=True, text=True, check=True, timeout=600)
            t[name].append(float(r.stdout.split()[0]) / 1000.0)
    outs = {name: np.fromfile(work / f"out-{name}.bin") for name, _ in BUILDS}
    res["alone_max_output_difference"] = float(np.abs(outs["baseline"] - outs["new"]).max())
    for name, _ in BUILDS:
        res[f"alone_{name}_us_per_step"] = round(statistics.median(t[name]), 3)
        res[f"alone_{name}_us_runs"] = [round(x, 3) for x in t[name]]
    res["alone_speedup"] = round(res["alone_baseline_us_per_step"] / res["alone_new_us_per_step"], 2)
    for name, _ in BUILDS:
        n = instructions(exes[name], inps[name], work)
        res[f"alone_{name}_instructions_per_step"] = None if n is None else round(n / res["steps"])
    if res["alone_new_instructions_per_step"]:
        res["alone_instruction_ratio"] = round(res["alone_baseline_instructions_per_step"]
                                               / res["alone_new_instructions_per_step"], 2)
    # closed loop: the bare C loop with the native set, the plant from either source
    if not a.no_closed_loop:
        import dataclasses
        sc, _py = use_native(cosim.load("rigid-30s"))
        plants = native_plants(work)
        systems = {}
        for name, _ in BUILDS:
            insts = tuple(dataclasses.replace(i, fmu=str(plants[name])) if i.name == "plant" else i
                          for i in sc.instances)
            systems[name] = dataclasses.replace(sc, instances=insts)
        c = {name: [] for name, _ in BUILDS}
        for _ in range(a.rounds):
            for name, _ in BUILDS:
                b = run_bare_loop(Master(build_system(systems[name])))
                c[name].append(b.median_step_us)
        for name, _ in BUILDS:
            res[f"closed_loop_{name}_us_per_step"] = round(statistics.median(c[name]), 3)
            res[f"closed_loop_{name}_us_runs"] = [round(x, 3) for x in c[name]]
        res["closed_loop_speedup"] = round(res["closed_loop_baseline_us_per_step"]
                                           / res["closed_loop_new_us_per_step"], 2)
    res["load_average_after"] = _load()
    shutil.rmtree(work, ignore_errors=True)
    for k, v in res.items():
        if not k.endswith("_runs"):
            print(f"{k}: {v}")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "bench_plant_step.json").write_text(json.dumps(res, indent=2) + "\n")
        print(f"wrote {a.out / 'bench_plant_step.json'}")
    sys.stdout.flush()
    os._exit(0)  # FMUs were loaded in this process (their dlclose at exit may abort)


if __name__ == "__main__":
    sys.exit(main())
