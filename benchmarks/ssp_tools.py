"""The exported rigid-30s.ssp run unchanged in other tools, against cosim (the README table in
"The whole system in another tool").

    python benchmarks/ssp_tools.py [--stop T] [--out DIR] [--fmus DIR]

Exports rigid-30s with `--algorithm jacobi` (libcosim's fixed-step algorithm and FMPy's SSP
runner both step Jacobi), runs the archive in libcosim (libcosimpy), FMPy (simulate_ssp) and
cosim, and `cosim run rigid-30s --algorithm jacobi` from the TOML as the yardstick, each in a
fresh interpreter (cosim.ssp.foreign), then prints one markdown row per tool: what it read
from the archive, whether it reached the stop time, the max difference against the TOML run
(force the environment feels, true tip position, and the largest over every Real output at
the same time points), whether the run keeps the scenario's [expect] bounds (scored as cosim
scores its own runs), and the wall time.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim import cli, metrics  # noqa: E402
from cosim.ssp import read  # noqa: E402
from cosim.ssp.foreign import as_result, max_difference, run_in_subprocess  # noqa: E402

READ = {
    "cosim (TOML)": "`cosim run rigid-30s --algorithm jacobi`: the yardstick",
    "cosim (SSP)": "everything: FMUs, connections, parameter set, experiment and step; "
                   "metrics, record and bounds from `extra/`",
    "libcosim": "FMUs, connections, parameter set, start and stop, the step from "
                "`osp:FixedStepAlgorithm`",
    "FMPy": "FMUs and connections; the parameter set and the times passed explicitly "
            "(its runner ignores both)",
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop", type=float, default=None, help="stop time [s] (default: 30)")
    ap.add_argument("--out", type=Path, default=None, help="folder for the archive and runs")
    ap.add_argument("--fmus", type=Path, default=None, help="prebuilt project FMUs")
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="ssp_tools_"))
    export = ["export", "rigid-30s", "--algorithm", "jacobi", "--out", str(out)]
    if args.stop is not None:
        export += ["--stop", repr(args.stop)]
    if args.fmus is not None:
        export += ["--fmus", str(args.fmus)]
    if cli.main(export) != 0:
        return 1
    ssp = out / "rigid-30s.ssp"
    sc = read(ssp)
    stop = sc.simulation.stop
    runs = {
        "cosim (TOML)": ("cosim", "rigid-30s", dict(algorithm="jacobi", fmu_dir=args.fmus)),
        "cosim (SSP)": ("cosim", ssp, {}),
        "libcosim": ("libcosim", ssp, {}),
        "FMPy": ("fmpy", ssp, {}),
    }
    cols = {}
    for label, (tool, src, kw) in runs.items():
        try:
            cols[label] = run_in_subprocess(tool, src, out / f"run{len(cols)}-{tool}.npz",
                                            stop=stop, **kw)
        except RuntimeError as exc:
            cols[label] = exc
    ref = cols["cosim (TOML)"]
    from importlib.metadata import version as dist_version
    version = {"libcosim": f"libcosimpy {dist_version('libcosimpy')}",
               "FMPy": f"FMPy {dist_version('fmpy')}"}
    print(f"rigid-30s, Jacobi, 0 .. {stop:g} s ({int(round(stop / sc.simulation.step))} steps "
          f"of {sc.simulation.step * 1e3:g} ms)\n")
    print("| tool | what it read | status | max difference against cosim: force [N], "
          "tip position [mm], any output | [expect] bounds | wall time [s] (load and run) |")
    print("|---|---|---|---|---|---|")
    for label, c in cols.items():
        name = f"{label} ({version[label]})" if label in version else label
        if isinstance(c, Exception):
            why = str(c).split(": ", 1)[-1]   # drop "tool on PATH"
            print(f"| {name} | {READ[label]} | did not run: {why} | - | - | - |")
            continue
        first = ""
        if label == "FMPy":
            # FMPy's first step gives every input 0.0, so the environment's outputs at t = h
            # report on the tip (0, 0): scored from the second point, the first named
            whole = metrics.check_expectations(as_result(sc, c), metrics.compute(
                as_result(sc, c)))
            first = (f"; at t = {c['time'][0] * 1e3:g} ms the environment reports on the tip "
                     f"(0, 0) FMPy gave it ({c['environment.force_normal'][0]:.3g} N): "
                     f"with it {len(whole)} not met")
            c = {k: v[1:] if v.ndim else v for k, v in c.items()}
            ref_ = {k: v[1:] if v.ndim else v for k, v in ref.items()}
        else:
            ref_ = ref
        res = as_result(sc, c)
        status = (f"completed {stop:g} s" if res.completed else
                  f"stopped at t = {res.t_end:.4g} s: {str(c['_error'])[:80]}")
        if c is ref:
            diff = "-"
        else:
            until = min(res.t_end, float(ref["time"][-1]))
            f = max_difference({k: c[k] for k in ("time", "environment.force_normal")},
                               ref_, until)[0]
            p = max(max_difference({k: c[k] for k in ("time", key)}, ref_, until)[0]
                    for key in ("plant.tip_x", "plant.tip_y"))
            anyd, key, t = max_difference(c, ref_, until)
            diff = "0, 0, 0 (bit for bit)" if anyd == 0 else \
                f"{f:.3g}, {p * 1e3:.3g}, {anyd:.3g} ({key} at {t:.4g} s)"
            if first:
                diff = f"from t = {c['time'][0] * 1e3:g} ms: {diff}"
        m = metrics.compute(res)
        failed = metrics.check_expectations(res, m)
        bounds = "all kept" if not failed else f"{len(failed)} not met: {failed[0][:70]}"
        if first:
            bounds = f"from t = {c['time'][0] * 1e3:g} ms: {bounds}{first}"
        print(f"| {name} | {READ[label]} | {status} | {diff} | {bounds} | "
              f"{float(c['_wall_time_s']):.1f} |")
    import importlib.util
    if importlib.util.find_spec("OMSimulator") is not None:
        oms = "installed, not scripted here"
    else:
        oms = ("not installed: `pip install OMSimulator` fails here (its build downloads "
               "the binaries from build.openmodelica.org, which is not reachable)")
    print(f"| OMSimulator | - | {oms} | - | - | - |")
    print(f"\narchive and runs in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
