"""Benchmark: cost of one 2 ms step of the PythonFMU environments, with the contact law in C
(fmus/environment/csrc/contact.c through fmus/environment/fast.py, the default) and on the
numpy reference (fmus/environment/contact.py, what the slaves ran before the law moved to C).

A step here is what a master does per communication step: set the four tip inputs, do the
step (advance the groove over the motion), read the environment's outputs (the report for
the new inputs). The tip follows the same synthetic trajectory for every environment: it
presses up to 2 mm into the surface and slides +-20 mm at up to 60 mm/s (turning over its own
slit), with a 4 mm jump along the surface every 200 steps (advance_state's long path).

- slave: the slave class in this process (``step`` + ``report``), on both paths;
- FMU: the built FMU through FMPy (fmi2SetReal, fmi2DoStep, fmi2GetReal of every output, all
  three timed), in a fresh process per path (for numpy the FMU's vendored fast.py is told
  it has no library before the FMU is instantiated).

Each figure is the median over ``--steps`` steps after 200 warm-up steps, repeated
``--repeat`` times; the JSON keeps every median, the report the smallest (the machine is
shared: the smallest is the cost, the spread the noise) and the numpy / C ratio.

Run:  .venv/bin/python benchmarks/bench_environment.py [--steps 2000] [--repeat 5]
                                                      [--no-fmu] [--out DIR]
      (writes DIR/bench_environment.json, default docs/bench/)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

H = 0.002
NAMES = ("RigidEnvironment", "DeformableEnvironment", "NonuniformEnvironment")


def trajectory(x0: float, y0: float, n: int):
    """(tip_x, tip_y, tip_vx, tip_vy) per step (see the module docstring)."""
    rows = []
    for k in range(n):
        ph = k * H
        x = x0 + 0.02 * math.sin(3 * ph) + (0.004 if k % 200 == 7 else 0.0)
        y = y0 - 0.001 - 0.001 * math.sin(5 * ph)
        rows.append((x, y, 0.06 * math.cos(3 * ph), -0.005 * math.cos(5 * ph)))
    return rows


def _slave(name: str):
    from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
    from fmus.environment.fpm_nonuniform_env_slave import NonuniformEnvironment
    from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
    cls = {c.__name__: c for c in (RigidEnvironment, DeformableEnvironment,
                                   NonuniformEnvironment)}[name]
    s = cls(instance_name="bench", resources=None)
    s.log = lambda *a, **k: None
    return s


def bench_slave(name: str, native: bool, steps: int, repeat: int):
    from fmus.environment import fast
    import fmus.environment.slave_base as base
    lib = fast.library
    if not native:
        fast.library = lambda: None
    try:
        s = _slave(name)
        s.setup()
        assert s._law.in_c is native
    finally:
        fast.library = lib
    base._WARNED = False
    medians = []
    traj = trajectory(s.surface_x, s.surface_y, 200 + steps * repeat)
    for k, u in enumerate(traj[:200]):
        s.tip_x, s.tip_y, s.tip_vx, s.tip_vy = u
        s.step(k * H, H)
        s.report()
    k = 200
    for _ in range(repeat):
        times = []
        for u in traj[k:k + steps]:
            t0 = time.perf_counter()
            s.tip_x, s.tip_y, s.tip_vx, s.tip_vy = u
            s.step(k * H, H)
            s.report()
            times.append(time.perf_counter() - t0)
            k += 1
        times.sort()
        medians.append(times[len(times) // 2] * 1e6)
    return medians, s._cut_area()


_FMU_BENCH = r"""
import json, os, sys, time
from pathlib import Path
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
sys.path.insert(0, sys.argv[5])
from bench_environment import trajectory
path, law, steps, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
md = read_model_description(path)
ident = md.coSimulation.modelIdentifier
d = extract(path)
if law == "numpy":
    sys.path.insert(0, str(Path(d) / "resources"))
    fast = __import__(f"fmus_{ident.lower()}.environment.fast", fromlist=["x"])
    fast.library = lambda: None
vr = {v.name: v.valueReference for v in md.modelVariables}
ins = [vr[n] for n in ("tip_x", "tip_y", "tip_vx", "tip_vy")]
outs = [v.valueReference for v in md.modelVariables
        if v.causality == "output" and v.type == "Real"]
fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=ident, instanceName="bench")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
x0, y0 = fmu.getReal([vr["surface_x"], vr["surface_y"]])
traj = trajectory(x0, y0, 200 + steps * repeat)
k, medians = 0, []
for u in traj[:200]:
    fmu.setReal(ins, list(u)); fmu.doStep(k * 0.002, 0.002); fmu.getReal(outs); k += 1
for _ in range(repeat):
    times = []
    for u in traj[k:k + steps]:
        t0 = time.perf_counter()
        fmu.setReal(ins, list(u))
        fmu.doStep(k * 0.002, 0.002)
        fmu.getReal(outs)
        times.append(time.perf_counter() - t0)
        k += 1
    times.sort()
    medians.append(times[len(times) // 2] * 1e6)
fast = sys.modules[f"fmus_{ident.lower()}.environment.fast"]
print(json.dumps(dict(medians=medians, native=fast.library() is not None)))
fmu.terminate()
fmu.freeInstance()
sys.stdout.flush()
os._exit(0)  # never unload a pythonfmu library at interpreter exit
"""


def bench_fmu(path: Path, law: str, steps: int, repeat: int):
    r = subprocess.run([sys.executable, "-c", _FMU_BENCH, str(path), law, str(steps),
                        str(repeat), str(Path(__file__).resolve().parent)],
                       capture_output=True, text=True, timeout=900, cwd=tempfile.gettempdir())
    if r.returncode != 0:
        raise SystemExit(f"FMU benchmark of {path.name} ({law}) failed: {r.stderr[-1500:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    if out["native"] is not (law == "c"):
        raise SystemExit(f"{path.name}: the FMU did not run the {law} law")
    return out["medians"]


LABELS = {"RigidEnvironment": "rigid (Kelvin-Voigt)",
          "DeformableEnvironment": "deformable (Hunt-Crossley)",
          "NonuniformEnvironment": "non-uniform (layered)"}


def table(doc: dict) -> str:
    """The docs' table of one bench_environment.json: per environment, the step with the C
    law and with the numpy law (the smallest of the repeats' medians) and their ratio."""
    lines = [f"One {doc['step_s'] * 1e3:g} ms step, the smallest of {doc['repeat']} medians over "
             f"{doc['steps']} steps each (`python benchmarks/bench_environment.py`):", "",
             "| environment | slave step: C law | numpy law | ratio | FMU step through FMPy: "
             "C law | numpy law | ratio |", "|---|---|---|---|---|---|---|"]
    for name in NAMES:
        s, f = doc["slave_us"][name], doc["fmu_us"].get(name)
        fmu = (f"{f['C']:.1f} us | {f['numpy']:.1f} us | {doc['fmu_ratio'][name]:.2f}x"
               if f else "- | - | -")
        lines.append(f"| `{name}`, {LABELS[name]} | {s['C']:.2f} us | {s['numpy']:.2f} us | "
                     f"{doc['slave_ratio'][name]:.2f}x | {fmu} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-fmu", action="store_true", help="only the in-process slaves")
    ap.add_argument("--out", default=str(REPO / "docs" / "bench"))
    args = ap.parse_args(argv)
    from fmus.environment import fast
    if fast.library() is None:
        raise SystemExit(f"no C contact law to compare: {fast.unavailable_reason()}")
    result = dict(step_s=H, steps=args.steps, repeat=args.repeat, slave_medians_us={},
                  fmu_medians_us={}, slave_us={}, fmu_us={}, slave_ratio={}, fmu_ratio={},
                  cut_area_m2={})
    fmus = {}
    if not args.no_fmu:
        from cosim.builders.pyfmu import ensure_built
        fmus = ensure_built(NAMES)
    for name in NAMES:
        med = {}
        for label, native in (("C", True), ("numpy", False)):
            med[label], area = bench_slave(name, native, args.steps, args.repeat)
            result["cut_area_m2"].setdefault(name, area)
        result["slave_medians_us"][name] = med
        result["slave_us"][name] = {k: min(v) for k, v in med.items()}
        result["slave_ratio"][name] = min(med["numpy"]) / min(med["C"])
        line = (f"{name:22s} slave: C {min(med['C']):6.2f} us, numpy {min(med['numpy']):6.2f} us"
                f" ({result['slave_ratio'][name]:.2f}x)")
        if fmus:
            fm = {"C": bench_fmu(fmus[name], "c", args.steps, args.repeat),
                  "numpy": bench_fmu(fmus[name], "numpy", args.steps, args.repeat)}
            result["fmu_medians_us"][name] = fm
            result["fmu_us"][name] = {k: min(v) for k, v in fm.items()}
            result["fmu_ratio"][name] = min(fm["numpy"]) / min(fm["C"])
            line += (f"; FMU step: C {min(fm['C']):6.1f} us, numpy {min(fm['numpy']):6.1f} us"
                     f" ({result['fmu_ratio'][name]:.2f}x)")
        print(line)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_environment.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out / 'bench_environment.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
