"""Benchmark: per-step cost of the controller and the environment, and of their FMI get/set
(the speed target: rigid-30s >= 20x real time, i.e. <= 100 us per 2 ms macro step for
all FMUs and the master; this file's share: controller doStep <= ~12 us, environment doStep
<= ~8 us, get+set <= ~4 us per FMU).

Each line compares the code the FMUs run (after) with the code it replaced, which stays in
the package as the reference (before), and gives the ratio before/after:

- control law, one sample: ``HybridControlLaw._sample_python`` (the Python reference, the
  FLEXPM_NATIVE=0 path) vs the C sample (fmus/controller/csrc/hybrid_law.c);
- controller and rigid environment slaves in-process: ``do_step``, and ``set_real`` of the
  master's inputs + ``get_real`` of its outputs, through pythonfmu's own loop
  (``Fmi2Slave.get_real``/``set_real``, per-variable getters) vs SlaveBase's compiled paths;
- the built FMUs through FMPy with the master's bound buffers (cosim.engine.fmu_host.Fmu.set_inputs,
  do_step, get_outputs): the figures ``cosim bench`` reports, plus the floor of an empty
  fmi2SetReal + fmi2GetReal (FMPy, ctypes, pythonfmu's C++ side), which no slave code can
  lower. The FMUs are built into a temporary folder (``--fmus DIR`` to use built ones).

Scenario: the controller at the work point with a pressing sensor reading that varies, on
the default 30 s references; the rigid environment with the tip sliding along the surface
1 um inside it. Each figure is the median over ``--steps`` calls, the smallest of
``--repeat`` medians (the machine is shared: the smallest is the cost).

Run:  python benchmarks/bench_controller.py [--steps 3000] [--repeat 5] [--no-fmu] [--fmus DIR]
                                           [--out DIR]   # + DIR/bench_controller.json
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from pythonfmu import Fmi2Slave  # noqa: E402

from fmus.common import clib  # noqa: E402
from fmus.controller.control_law import C_SOURCE, HybridControlLaw  # noqa: E402
from fmus.controller.fpm_controller_slave import HybridController  # noqa: E402
from fmus.environment.fpm_rigid_env_slave import RigidEnvironment  # noqa: E402
from sitting import Sitting  # noqa: E402

clock = time.perf_counter_ns

CTRL_IN = ("theta1", "theta2", "theta3", "theta4", "ft_fx", "ft_fy", "ft_fz", "ft_mx", "ft_my",
           "ft_mz")
CTRL_OUT = ("tau1", "tau2", "tau3", "tau4", "x_des", "x_est", "force_des", "force_est",
            "deflection_est")
ENV_IN = ("tip_x", "tip_y", "tip_vx", "tip_vy")
ENV_OUT = ("gap", "normal_x", "normal_y", "stiffness", "damping", "friction_coefficient",
           "cutting_force", "force_normal", "penetration")


def best_median(run, steps: int, repeat: int) -> float:
    """Smallest of `repeat` medians [us] of `run(k)` (which returns ns) over `steps` calls."""
    out = []
    for _ in range(repeat):
        out.append(statistics.median(run(k) for k in range(steps)) / 1e3)
    return min(out)


def reading(k: int, zeta: float = -0.26):
    f = 0.1 + 0.05 * math.sin(0.01 * k)
    return (0.0, -math.cos(zeta) * f, math.sin(zeta) * f, 0.28 * f, 0.0, 1e-6 * math.cos(k))


RESULTS = {"lines": {}, "fmus": {}}   # what --out writes: every printed figure


def line(label: str, before: float, after: float) -> None:
    RESULTS["lines"][label] = {"before_us": before, "after_us": after}
    print(f"  {label:62s} {before:6.2f} us -> {after:6.2f} us  ({before / after:4.1f}x)")


def bench_law(steps, repeat):
    c = HybridControlLaw(HybridController(instance_name="c")._params())
    if not c.in_c:
        print(f"  (no C controller: {clib.reason(C_SOURCE)})")
        return
    py = HybridControlLaw(c.p, c_code=False)
    s = HybridController(instance_name="c")
    theta = (s.theta1, s.theta2, s.theta3, s.theta4)

    def run(law):
        def one(k):
            r = theta + reading(k)
            a = clock()
            law.sample_values(2.0 + k * 0.002, r)
            return clock() - a
        return one
    line("control law, one sample (Python -> C)", best_median(run(py), steps, repeat),
         best_median(run(c), steps, repeat))


def _slave_pair(make, names_in, names_out, drive):
    s = make()
    s.exit_initialization_mode()
    vr = {v.name: v.value_reference for v in s.vars.values()}
    vin, vout = [vr[n] for n in names_in], [vr[n] for n in names_out]
    t = [0.0]

    def step(k):
        t[0] += 0.002
        s.set_real(vin, drive(s, k))
        a = clock()
        s.do_step(t[0], 0.002)
        return clock() - a

    def getset(set_real, get_real):
        def one(k):
            vals = drive(s, k)
            a = clock()
            set_real(s, vin, vals)
            get_real(s, vout)
            return clock() - a
        return one
    return s, step, getset


def bench_slaves(steps, repeat):
    def ctrl_drive(s, k):
        return [s.theta1, s.theta2, s.theta3, s.theta4, *reading(k)]

    def env_drive(s, k):
        return [s.surface_x + 0.02 * math.sin(k * 4e-4), s.surface_y - 1e-6,
                8e-3 * math.cos(k * 4e-4), 0.0]

    for label, make, names_in, names_out, drive in (
            ("controller", lambda: HybridController(instance_name="c"), CTRL_IN, CTRL_OUT,
             ctrl_drive),
            ("rigid environment", lambda: RigidEnvironment(instance_name="e"), ENV_IN, ENV_OUT,
             env_drive)):
        s, step, getset = _slave_pair(make, names_in, names_out, drive)
        # (the environment's get after a set evaluates its contact law for the new inputs)
        gs = (best_median(getset(Fmi2Slave.set_real, Fmi2Slave.get_real), steps, repeat),
              best_median(getset(type(s).set_real, type(s).get_real), steps, repeat))
        after = best_median(step, steps, repeat)
        if label == "controller":
            if s.law.in_c:
                s.law._c_sample = None  # the Python reference (what FLEXPM_NATIVE=0 runs)
                line(f"{label} do_step in-process (Python -> C)",
                     best_median(step, steps, repeat), after)
        else:
            # outputs read one getter (one report cache check) at a time, as before the
            # environments' fast_getter hook
            s.fast_getter = lambda names: None
            s._fast_get.clear()
            s._plans.clear()
            line(f"{label} do_step in-process (getters -> one report)",
                 best_median(step, steps, repeat), after)
        line(f"{label} set+get in-process (pythonfmu loop -> fast)", *gs)


def bench_fmus(fmu_dir: Path, steps, repeat):
    import ctypes

    import numpy as np

    from cosim.engine.fmu_host import Fmu
    for ident, names_in, names_out in (("HybridController", CTRL_IN, CTRL_OUT),
                                       ("RigidEnvironment", ENV_IN, ENV_OUT)):
        f = Fmu(fmu_dir / f"{ident}.fmu", ident)
        f.instantiate()
        f.setup_experiment(0.0)
        f.enter_initialization_mode()
        f.exit_initialization_mode()
        vin = [f.variables[n].valueReference for n in names_in]
        vout = [f.variables[n].valueReference for n in names_out]
        u, y = np.array(f.get_real(vin)), np.zeros(len(vout))
        f.bind_real_inputs(vin, u)
        f.bind_real_outputs(vout, y)
        u0 = u.copy()
        raw_set, raw_get = (f._slave._functions[n] for n in ("fmi2SetReal", "fmi2GetReal"))
        vr0 = (ctypes.c_uint * 1)()
        # FMPy's own wrappers, as the floor of a call from Python (the master's raw calls are
        # cheaper, see cosim.engine.fmu_host)
        in_ptr = u.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        out_ptr = y.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        t = [0.0]
        times = {"do_step": [], "get+set": [], "floor": []}

        def one(k):
            if ident == "HybridController":
                u[4:] = reading(k)
            else:
                u[:] = u0 + (0.02 * math.sin(k * 4e-4), -1e-6, 8e-3 * math.cos(k * 4e-4), 0.0)
            a = clock()
            f.set_inputs()
            b = clock()
            f.do_step(t[0], 0.002)
            c = clock()
            f.get_outputs()
            d = clock()
            raw_set(f._c, vr0, 0, in_ptr)
            raw_get(f._c, vr0, 0, out_ptr)
            e = clock()
            t[0] += 0.002
            times["do_step"].append(c - b)
            times["get+set"].append((b - a) + (d - c))
            times["floor"].append(e - d)
            return 0
        best = {key: math.inf for key in times}
        for _ in range(repeat):
            for key in times:
                times[key].clear()
            for k in range(steps):
                one(k)
            for key, v in times.items():
                best[key] = min(best[key], statistics.median(v) / 1e3)
        RESULTS["fmus"][ident] = {"do_step_us": best["do_step"], "get_set_us": best["get+set"],
                                  "floor_us": best["floor"]}
        print(f"  {ident + ' FMU':20s} do_step {best['do_step']:5.2f} us, get+set "
              f"{best['get+set']:5.2f} us (floor: empty set+get {best['floor']:4.2f} us)")
        f.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-fmu", action="store_true", help="in-process figures only")
    ap.add_argument("--fmus", type=Path, help="folder of built FMUs (default: build them)")
    ap.add_argument("--out", type=Path, help="write DIR/bench_controller.json")
    a = ap.parse_args(argv)
    sitting = Sitting("bench_controller.py", argv)
    print("median per call, smallest of the repeats (before -> after, ratio):")
    bench_law(a.steps, a.repeat)
    bench_slaves(a.steps, a.repeat)
    if not a.no_fmu:
        if a.fmus is not None:
            bench_fmus(a.fmus, a.steps, a.repeat)
        else:
            from cosim.builders.pyfmu import build_fmus
            with tempfile.TemporaryDirectory() as td:
                build_fmus(["HybridController", "RigidEnvironment"], out_dir=Path(td))
                bench_fmus(Path(td), a.steps, a.repeat)
    if a.out:
        sitting.write(a.out, "bench_controller.json", RESULTS, steps=a.steps, repeat=a.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
