"""Benchmark: cost of one 2 ms plant step at the default fidelity, in contact with a 1e5 N/m
surface (the speed target: <= 150 us per FMU doStep on one core).

Scenario: the default plant (PlantParams(): n_s = 5 Hencky springs, 4 substeps) at the Task.default() work
point, its tip pressed on the flat surface y = surface_y (normal +y, stiffness 1e5 N/m,
damping 5 N.s/m, friction 0.2) by a joint-space PD with a feed-forward torque J^T F for
F = (0, -0.2 N); the environment's local law is recomputed from the tip at each step as a
rigid-environment FMU would. After 0.6 s of settling the median cost of a step is measured:

- model layer: ``Plant.step`` (fmus/plant/model.py) alone, on both paths: the C step
  (fmus/plant/csrc/plant_step.c through fmus/plant/fast.py, the default when its library is
  available) and the numpy reference (``Plant(c_step=False)``), with their ratio;
- FMU: ``fmi2DoStep`` of the built FlexibleManipulator.fmu through FMPy (set/get of the
  inputs and outputs outside the timed call), which steps with the C library built into
  the FMU.

Each figure is the median over ``--steps`` steps, repeated ``--repeat`` times; the report gives
the smallest and the largest of those medians (the machine is shared: the smallest is the
cost, the spread the noise). ``--profile`` adds a cProfile of the numpy model-layer step.

Run:  python benchmarks/bench_plant.py [--steps 1500] [--repeat 5] [--profile] [--no-fmu]
                                      [--out DIR]   # + DIR/bench_plant.json (the README's)
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from fmus.common.geometry import Task  # noqa: E402
from fmus.plant import fast  # noqa: E402
from fmus.plant.dynamics import terms  # noqa: E402
from fmus.plant.integrator import ContactLaw  # noqa: E402
from fmus.plant.model import Plant  # noqa: E402
from fmus.plant.params import PlantParams  # noqa: E402
from sitting import Sitting  # noqa: E402

H = 0.002
STIFFNESS, DAMPING, MU = 1e5, 5.0, 0.2
KP, KD = 2.0, 0.05


class Scenario:
    """Joint PD + feed-forward pressing the tip on the surface; the environment's law."""

    def __init__(self, plant: Plant):
        self.surface_y = Task.default().surface_y
        self.theta0 = plant.state.q[:4].copy()
        tm = terms(plant.model, plant.state.q, plant.state.qd)
        self.tau_ff = tm.J_tip[:, :4].T @ np.array([0.0, -0.2])
        self.theta_prev = self.theta0.copy()

    def torque(self, out: dict) -> np.ndarray:
        th = np.array([out["theta1"], out["theta2"], out["theta3"], out["theta4"]])
        w = (th - self.theta_prev) / H
        self.theta_prev = th
        return self.tau_ff - KP * (th - self.theta0) - KD * w

    def law(self, out: dict) -> ContactLaw:
        return ContactLaw(gap=out["tip_y"] - self.surface_y, normal_x=0.0, normal_y=1.0,
                          stiffness=STIFFNESS, damping=DAMPING, friction_coefficient=MU)


def bench_model(steps: int, repeat: int, profile: bool, native: bool):
    plant = Plant(PlantParams(), c_step=native)
    sc = Scenario(plant)
    for _ in range(300):
        plant.step(sc.torque(plant.outputs), sc.law(plant.outputs), H)
    assert plant.outputs["contact_force_y"] > 0.0, "the benchmark scenario must be in contact"
    medians = []
    for _ in range(repeat):
        ts = np.empty(steps)
        for i in range(steps):
            tau, law = sc.torque(plant.outputs), sc.law(plant.outputs)
            t0 = time.perf_counter()
            plant.step(tau, law, H)
            ts[i] = time.perf_counter() - t0
        medians.append(float(np.median(ts)) * 1e6)
    report = None
    if profile:
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(steps):
            plant.step(sc.torque(plant.outputs), sc.law(plant.outputs), H)
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(14)
        report = s.getvalue()
    return medians, plant.outputs["contact_force_y"], report


def bench_fmu(steps: int, repeat: int, fmu_path: Path | None):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    if fmu_path is None:
        from cosim.builders.pyfmu import build_fmu
        out = Path(tempfile.mkdtemp(prefix="bench_plant_"))
        fmu_path = build_fmu(REPO / "fmus" / "plant" / "fpm_plant_slave.py", out)
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    names_out = ["theta1", "theta2", "theta3", "theta4", "tip_y", "contact_force_y"]
    vr_out = [vr[n] for n in names_out]
    names_in = ["tau1", "tau2", "tau3", "tau4", "gap", "normal_x", "normal_y", "stiffness",
                "damping", "friction_coefficient"]
    vr_in = [vr[n] for n in names_in]
    plant = Plant(PlantParams())  # only for the scenario's reference pose and feed-forward
    sc = Scenario(plant)
    t = 0.0

    def one(timed):
        nonlocal t
        o = dict(zip(names_out, fmu.getReal(vr_out)))
        tau, law = sc.torque(o), sc.law(o)
        fmu.setReal(vr_in, list(tau) + [law.gap, 0.0, 1.0, STIFFNESS, DAMPING, MU])
        t0 = time.perf_counter()
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        dt = time.perf_counter() - t0
        t += H
        return dt

    for _ in range(300):
        one(False)
    force = fmu.getReal([vr["contact_force_y"]])[0]
    assert force > 0.0, "the FMU benchmark scenario must be in contact"
    medians = []
    for _ in range(repeat):
        ts = np.array([one(True) for _ in range(steps)])
        medians.append(float(np.median(ts)) * 1e6)
    fmu.terminate()
    fmu.freeInstance()
    return medians, force


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--no-fmu", action="store_true")
    ap.add_argument("--fmu", type=Path, default=None, help="a built FlexibleManipulator.fmu")
    ap.add_argument("--out", type=Path, help="write DIR/bench_plant.json")
    args = ap.parse_args(argv)
    sitting = Sitting("bench_plant.py", argv)
    doc = {"step_s": H, "stiffness": STIFFNESS, "n_s": PlantParams().n_s,
           "substeps": PlantParams().substeps, "steps": args.steps, "repeat": args.repeat,
           "model_us": {}, "model_medians_us": {}, "fmu_do_step_us": None}
    p = PlantParams()
    print(f"plant step benchmark: n_s = {p.n_s} ({p.layout}), {p.substeps} substeps, "
          f"H = {H * 1e3:.0f} ms, surface {STIFFNESS:.0e} N/m")
    results = {}
    for label, native in (("C", True), ("numpy", False)):
        if native and fast.library() is None:
            print(f"model layer Plant.step, C: unavailable ({fast.unavailable_reason()})")
            continue
        med, force, report = bench_model(args.steps, args.repeat, args.profile and not native,
                                         native)
        results[label] = min(med)
        doc["model_us"][label], doc["model_medians_us"][label] = min(med), med
        print(f"model layer Plant.step, {label:5s}: median {min(med):6.1f} us (medians "
              f"{min(med):.1f} .. {max(med):.1f} us over {args.repeat} x {args.steps} steps), "
              f"contact force {force:.3f} N")
    if len(results) == 2:
        print(f"model layer ratio numpy / C: {results['numpy'] / results['C']:.1f}")
    if not args.no_fmu:
        fmed, fforce = bench_fmu(args.steps, args.repeat, args.fmu)
        doc["fmu_do_step_us"], doc["fmu_medians_us"] = min(fmed), fmed
        print(f"FMU fmi2DoStep via FMPy: median {min(fmed):.1f} us (medians {min(fmed):.1f} .. "
              f"{max(fmed):.1f} us), contact force {fforce:.3f} N; target <= 150 us: "
              f"{'met' if min(fmed) <= 150.0 else 'NOT met'}")
    if report:
        print(report)
    if args.out:
        sitting.write(args.out, "bench_plant.json", doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
