"""The master against the bare C loop and libcosim, on the same FMUs in the same sitting.

    python benchmarks/bench_master_kernel.py                      # 5 rounds, rigid-30s
    python benchmarks/bench_master_kernel.py --rounds 7 --out docs/bench
    python benchmarks/bench_master_kernel.py --stop 10 --no-pythonfmu

Each round runs, one after the other (alternating, so a change of the machine's load
falls on all of them alike), the scenario's whole stop time:

- ``bare``: the native FMUs in the bare C loop (cosim/engine/baseline.py): no Python, no
  recording, the master's exchange; a master's ceiling on these FMUs;
- ``kernel``: ``cosim run``'s master with its C stepping kernel (the default);
- ``python``: the same master stepping in Python (``Master(kernel=False)``), as before;
- ``libcosim``: the same system in libcosim (libcosimpy);
- with the PythonFMU set: ``kernel``, ``python`` and ``libcosim`` again, and a profiled
  run that splits the step into the master's own time, pythonfmu's call path and the
  slaves' Python code (each slave's do_step, get_real and set_real, timed in this
  process);
- a profiled kernel run of the native set (``cosim bench``'s figures: the median step,
  the master's share, each FMU's own call time).

Figures are medians over the rounds; real-time factors are simulated over stepping wall
time. The first round checks that the bare loop's final exchange buffer equals the
kernel's and the Python loop's bit for bit (the same steps were taken). The machine's
load average is printed and stored before and after: on a shared machine read the ratios.
``--out DIR`` writes DIR/bench_master_kernel.json; :func:`table` renders it (docs).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from cosim.builders import pyfmu as pybuild  # noqa: E402
from cosim.builders.native import NATIVE_MODELS, build_native, use_native  # noqa: E402
from cosim.engine.baseline import run_bare_loop  # noqa: E402
from cosim.engine.master import Master  # noqa: E402
from cosim.engine.system import build_system  # noqa: E402
from cosim.formats import scenario as S  # noqa: E402

sys.path.insert(0, str(REPO / "benchmarks"))
from bench_native import _commit, _load  # noqa: E402  (the load average, the commit)

GOAL_BARE, GOAL_LIBCOSIM = 0.8, 2.0


def master_run(sc, kernel, profile=False, before_step=None):
    m = Master(build_system(sc), profile=profile, kernel=kernel)
    if before_step is not None:  # after initialisation, before the first step
        init = m.initialize

        def initialize():
            init()
            before_step(m)
        m.initialize = initialize
    r = m.run()
    if not r.completed:
        raise SystemExit(f"bench_master_kernel: {sc.name} failed ({r.loop}): {r.error}")
    return m, r


class SlaveTimer:
    """Times the PythonFMU slaves' own Python code in this process: each instance's
    do_step, get_real and set_real, wrapped (pythonfmu calls them by attribute). Each
    call's time is kept; :meth:`per_step` gives the median call times the calls per step
    (medians, as the profile's figures: the plant's first steps, which load its C
    library, would dominate a mean)."""

    def __init__(self):
        self.calls: dict = {}

    def wrap(self, master):
        import gc

        from pythonfmu import Fmi2Slave
        clock = time.perf_counter_ns
        names = {u.name for u in master.units}
        for obj in gc.get_objects():
            if isinstance(obj, Fmi2Slave) and getattr(obj, "instance_name", None) in names:
                for method in ("do_step", "get_real", "set_real"):
                    record = self.calls.setdefault((obj.instance_name, method), []).append
                    f = getattr(obj, method)

                    def timed(*a, _f=f, _record=record):
                        t0 = clock()
                        try:
                            return _f(*a)
                        finally:
                            _record(clock() - t0)
                    setattr(obj, method, timed)

    def per_step(self, steps: int) -> dict:
        """'instance.method' -> us per macro step."""
        return {f"{n}.{m}": statistics.median(v) / 1e3 * len(v) / steps
                for (n, m), v in self.calls.items() if v}


def rounds(sc_name: str, stop, n_rounds: int, pythonfmu: bool, libcosim: bool) -> dict:
    sc = S.resolve(sc_name)
    if stop is not None:
        sc = sc.with_simulation(stop=stop)
    sc_nat, still_python = use_native(sc)
    if still_python:
        raise SystemExit(f"bench_master_kernel: no native build of {', '.join(still_python)}")
    lc_why = None
    if libcosim:
        from cosim.interop.libcosim import available, run_libcosim
        lc_why = available()
    runs: dict = {k: [] for k in ("bare", "kernel", "python", "libcosim", "py_kernel",
                                  "py_python", "py_libcosim")}
    prof: dict = {"native": [], "pythonfmu": []}
    split = []
    checks = {}
    for i in range(n_rounds):
        b = run_bare_loop(Master(build_system(sc_nat)))
        runs["bare"].append({"rtf": b.real_time_factor, "median_step_us": b.median_step_us})
        mk, rk = master_run(sc_nat, None)
        runs["kernel"].append({"rtf": rk.real_time_factor})
        mp, rp = master_run(sc_nat, False)
        runs["python"].append({"rtf": rp.real_time_factor})
        if i == 0:
            checks = {"kernel_loop": rk.loop, "python_loop": rp.loop,
                      "bare_y_equals_kernel_y": bool(np.array_equal(b.y, mk.y)),
                      "kernel_record_equals_python_record": bool(
                          np.array_equal(rk.data, rp.data) and np.array_equal(rk.time, rp.time))}
        if libcosim and not lc_why:
            lr = run_libcosim(build_system(sc_nat))
            runs["libcosim"].append({"rtf": lr.simulated_s / lr.wall_time_s})
        _, rprof = master_run(sc_nat, None, profile=True)
        prof["native"].append(rprof.profile)
        if pythonfmu:
            _, r = master_run(sc, None)
            runs["py_kernel"].append({"rtf": r.real_time_factor})
            _, r = master_run(sc, False)
            runs["py_python"].append({"rtf": r.real_time_factor})
            if libcosim and not lc_why:
                lr = run_libcosim(build_system(sc))
                runs["py_libcosim"].append({"rtf": lr.simulated_s / lr.wall_time_s})
            timer = SlaveTimer()
            _, r = master_run(sc, None, profile=True, before_step=timer.wrap)
            prof["pythonfmu"].append(r.profile)
            steps = r.profile["steps"]
            split.append(timer.per_step(steps))
        print(f"  round {i + 1}: bare {b.real_time_factor:.0f}x, kernel "
              f"{rk.real_time_factor:.0f}x, python {rp.real_time_factor:.0f}x"
              + (f", libcosim {runs['libcosim'][-1]['rtf']:.0f}x" if runs["libcosim"] else "")
              + (f"; PythonFMU kernel {runs['py_kernel'][-1]['rtf']:.1f}x, python "
                 f"{runs['py_python'][-1]['rtf']:.1f}x" if pythonfmu else "")
              + f" (load {os.getloadavg()[0]:.2f})", flush=True)
    med = statistics.median
    out: dict = {"scenario": sc_name, "simulated_s": rk.simulated_s, "rounds": n_rounds,
                 "checks": checks, "libcosim_skipped": lc_why}
    for k, rs in runs.items():
        if rs:
            out[f"{k}_real_time_factor"] = round(med(r["rtf"] for r in rs), 2)
            out[f"{k}_real_time_factor_rounds"] = [round(r["rtf"], 2) for r in rs]
    out["bare_median_step_us"] = round(med(r["median_step_us"] for r in runs["bare"]), 3)
    for key, ps in prof.items():
        if not ps:
            continue
        p = {"step_us": round(med(x["step_us"] for x in ps), 3),
             "master_us": round(med(x["master_us"] for x in ps), 3),
             "fmus": {n: {f: round(med(x["fmus"][n][f] for x in ps), 3)
                          for f in ("do_step_us", "get_set_us", "total_us")}
                      for n in ps[0]["fmus"]}}
        p["fmus_us"] = round(sum(d["total_us"] for d in p["fmus"].values()), 3)
        out[f"{key}_profile"] = p
    if split:
        slaves = {k: round(med(s[k] for s in split), 3) for k in split[0]}
        p = out["pythonfmu_profile"]
        python_code = sum(slaves.values())
        out["pythonfmu_split_us"] = {
            "step": p["step_us"], "master": p["master_us"],
            "slaves_python_code": round(python_code, 3),
            "pythonfmu_call_path": round(p["fmus_us"] - python_code, 3),
            "per_slave_method": slaves}
    a = out["kernel_real_time_factor"]
    out["kernel_over_bare"] = round(a / out["bare_real_time_factor"], 3)
    # the same ratio within each round (both runs a second apart): robust to a load change
    out["kernel_over_bare_rounds"] = [round(k["rtf"] / b["rtf"], 3)
                                      for k, b in zip(runs["kernel"], runs["bare"])]
    if runs["libcosim"]:
        out["kernel_over_libcosim_rounds"] = [round(k["rtf"] / c["rtf"], 3)
                                              for k, c in zip(runs["kernel"], runs["libcosim"])]
    out["python_over_bare"] = round(out["python_real_time_factor"]
                                    / out["bare_real_time_factor"], 3)
    out["kernel_over_python"] = round(a / out["python_real_time_factor"], 3)
    if "libcosim_real_time_factor" in out:
        out["kernel_over_libcosim"] = round(a / out["libcosim_real_time_factor"], 3)
    if "py_libcosim_real_time_factor" in out:
        out["py_kernel_over_py_libcosim"] = round(out["py_kernel_real_time_factor"]
                                                  / out["py_libcosim_real_time_factor"], 3)
    pp = out["native_profile"]
    # the median macro step, bare loop over kernel (profiled): less sensitive to the load
    # than the wall time, which a preemption of a fraction of a second moves
    out["kernel_over_bare_median_step"] = round(out["bare_median_step_us"] / pp["step_us"], 3)
    plant = pp["fmus"].get("plant", {}).get("do_step_us")
    out["native_plant_do_step_us"] = plant
    # the limit: a run that spent nothing outside the FMUs' own calls
    out["native_limit_real_time_factor"] = round(
        sc.simulation.step * 1e6 / pp["fmus_us"], 1)
    return out


def table(doc: dict) -> str:
    """The docs' table of one bench_master_kernel.json."""
    r = doc["results"]
    meta = doc["meta"]
    rows = [
        ("the bare C loop (no Python, no recording)", "native", r["bare_real_time_factor"],
         f"1 (median step {r['bare_median_step_us']:.1f} us)"),
        ("`cosim run` (C kernel)", "native", r["kernel_real_time_factor"],
         f"{r['kernel_over_bare']:.2f}"),
        ("`cosim run` stepping in Python (before)", "native", r["python_real_time_factor"],
         f"{r['python_over_bare']:.2f}"),
    ]
    if "libcosim_real_time_factor" in r:
        rows.append(("libcosim (libcosimpy)", "native", r["libcosim_real_time_factor"],
                     f"{r['libcosim_real_time_factor'] / r['bare_real_time_factor']:.2f}"))
    if "py_kernel_real_time_factor" in r:
        rows.append(("`cosim run` (C kernel)", "PythonFMU", r["py_kernel_real_time_factor"], ""))
        rows.append(("`cosim run` stepping in Python (before)", "PythonFMU",
                     r["py_python_real_time_factor"], ""))
    if "py_libcosim_real_time_factor" in r:
        rows.append(("libcosim (libcosimpy)", "PythonFMU", r["py_libcosim_real_time_factor"],
                     ""))
    lines = [f"`{r['scenario']}` ({r['simulated_s']:g} s simulated), medians of "
             f"{r['rounds']} alternating rounds on {meta['cores']} cores, load average "
             f"{meta['load_average_before'][0]:.2f} before and "
             f"{meta['load_average_after'][0]:.2f} after "
             f"(`python benchmarks/bench_master_kernel.py`, {meta['date_utc']} UTC):", "",
             "| runner | FMUs | real-time factor | of the bare C loop |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c:.1f}x | {d} |" for a, b, c, d in rows]
    p = r["native_profile"]
    lines += ["", f"The kernel is {r['kernel_over_bare']:.2f} of the bare C loop (goal "
              f"{GOAL_BARE:g}; within each round "
              + ", ".join(f"{x:.2f}" for x in r.get("kernel_over_bare_rounds", []))
              + f"; by the median macro step {r['kernel_over_bare_median_step']:.2f})"
              + (f" and {r['kernel_over_libcosim']:.2f} times libcosim (goal "
                 f"{GOAL_LIBCOSIM:g})" if "kernel_over_libcosim" in r else "")
              + f". Per native macro step (profiled): {p['step_us']:.1f} us, of which "
              f"{p['fmus_us']:.1f} us in the FMUs' calls (the plant's fmi2DoStep "
              f"{r['native_plant_do_step_us']:.1f} us) and {p['master_us']:.2f} us the "
              f"master's own; a run that spent nothing outside the FMUs' calls would reach "
              f"{r['native_limit_real_time_factor']:.0f}x."]
    s = r.get("pythonfmu_split_us")
    if s:
        lines += ["", f"PythonFMU set, per macro step (profiled, {s['step']:.1f} us): the "
                  f"slaves' Python code (do_step, get_real, set_real) "
                  f"{s['slaves_python_code']:.1f} us, pythonfmu's call path around it "
                  f"{s['pythonfmu_call_path']:.1f} us, the master {s['master']:.2f} us."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="rigid-30s")
    ap.add_argument("--stop", type=float, help="stop time (default: the scenario's)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--no-pythonfmu", action="store_true", help="the native set only")
    ap.add_argument("--no-libcosim", action="store_true")
    ap.add_argument("--out", help="write DIR/bench_master_kernel.json")
    args = ap.parse_args(argv)
    pybuild.ensure_built()
    build_native(list(NATIVE_MODELS))
    meta = {"benchmark": "benchmarks/bench_master_kernel.py",
            "command": "python benchmarks/bench_master_kernel.py "
                       + " ".join(argv if argv is not None else sys.argv[1:]),
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime(
                "%Y-%m-%d %H:%M"),
            "commit": _commit(), "cores": os.cpu_count(), "load_average_before": _load()}
    print(f"machine: {os.cpu_count()} cores, load average {meta['load_average_before']}")
    results = rounds(args.scenario, args.stop, args.rounds, not args.no_pythonfmu,
                     not args.no_libcosim)
    meta["load_average_after"] = _load()
    doc = {"meta": meta, "results": results}
    print()
    print(table(doc))
    if args.out:
        path = Path(args.out) / "bench_master_kernel.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {path}")
    sys.stdout.flush()
    os._exit(0)  # no interpreter teardown with PythonFMU binaries loaded


if __name__ == "__main__":
    sys.exit(main())
