"""The exported rigid-30s.ssp run unchanged in other tools, against cosim (docs/ssp.md, "The
archive in each tool"), and every shipped scenario's archive run as a user runs it ("A plain
run of each scenario").

    python benchmarks/ssp_tools.py [--stop T] [--out DIR] [--fmus DIR]   # + DIR/ssp_tools.json

Exports rigid-30s with `--algorithm jacobi` (libcosim's and Ecos's fixed-step algorithms and
FMPy's SSP runner all step Jacobi), runs the archive in libcosim (libcosimpy), Ecos (ecospy,
given the parameter set's name), FMPy (simulate_ssp) and cosim, and `cosim run rigid-30s
--algorithm jacobi` from the TOML as the yardstick, each in a fresh interpreter
(cosim.interop.ssp_tools), then prints one markdown row per tool: what it read
from the archive, whether it reached the stop time, the max difference against the TOML run
(force the environment feels, true tip position, and the largest over every Real output at
the same time points), whether the run keeps the scenario's [expect] bounds (scored as cosim
scores its own runs), and the wall time.

Then the plain runs: every shipped scenario exported with no option, run to its stop in each
tool with no more than the tool needs to run at all (libcosim and cosim: nothing; Ecos: the
step; FMPy: the step and the stop) and once more with the parameter set's name (Ecos) or the
parameter set (FMPy), and the distance of the final tip position from cosim's Jacobi run of
the scenario: what a user who runs the archive gets.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim import cli  # noqa: E402
from cosim.results import metrics  # noqa: E402
from cosim.results.files import _clean  # noqa: E402
from cosim.formats.ssp import read  # noqa: E402
from cosim.interop.ssp_tools import as_result, max_difference, run_in_subprocess  # noqa: E402

READ = {
    "cosim (TOML)": "`cosim run rigid-30s --algorithm jacobi`: the yardstick",
    "cosim (SSP)": "everything: FMUs, connections, parameter set, experiment and step; "
                   "metrics, record and bounds from `extra/`",
    "libcosim": "FMUs, connections, parameter set, start and stop, the step from "
                "`osp:FixedStepAlgorithm`",
    "Ecos": "FMUs, connections and the parameter set (its name passed: `init(parameter_set="
            "\"scenario\")`); the step and the stop passed",
    "FMPy": "FMUs and connections; the parameter set and the times passed explicitly "
            "(its runner ignores both)",
}
# the plain runs: label -> (tool, what the run is given beyond the archive, parameter set?)
PLAIN = {
    "cosim (SSP)": ("cosim", "nothing: `cosim run NAME.ssp --algorithm jacobi`", True),
    "libcosim": ("libcosim", "nothing", True),
    "Ecos": ("ecos", "the step", False),
    "Ecos, named set": ("ecos", "the step, `parameter_set=\"scenario\"`", True),
    "FMPy": ("fmpy", "the step and the stop", False),
    "FMPy, parameter set": ("fmpy", "the step, the stop, `parameter_set=` read from the SSD",
                            True),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop", type=float, default=None, help="stop time [s] (default: 30)")
    ap.add_argument("--out", type=Path, default=None,
                    help="folder for the archive, the runs and ssp_tools.json")
    ap.add_argument("--fmus", type=Path, default=None, help="prebuilt project FMUs")
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="ssp_tools_"))
    import os
    load_before = os.getloadavg()[0]   # the wall times depend on what else the machine runs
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
        "Ecos": ("ecos", ssp, {}),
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
               "Ecos": f"ecospy {dist_version('ecospy')}",
               "FMPy": f"FMPy {dist_version('fmpy')}"}
    rows = []
    for label, c in cols.items():
        row = {"label": label, "version": version.get(label)}
        rows.append(row)
        if isinstance(c, Exception):
            row["did_not_run"] = str(c).split(": ", 1)[-1]   # drop "tool on PATH"
            continue
        if label == "FMPy":
            # FMPy's first step gives every input 0.0, so the environment's outputs at t = h
            # report on the tip (0, 0): scored from the second point, the first named
            whole = metrics.check_expectations(as_result(sc, c), metrics.compute(
                as_result(sc, c)))
            row["first_point"] = {"t": float(c["time"][0]),
                                  "force_normal": float(c["environment.force_normal"][0]),
                                  "failed_with_it": len(whole)}
            c = {k: v[1:] if v.ndim else v for k, v in c.items()}
            ref_ = {k: v[1:] if v.ndim else v for k, v in ref.items()}
        else:
            ref_ = ref
        res = as_result(sc, c)
        row.update(completed=res.completed, t_end=res.t_end,
                   error=None if res.completed else str(c["_error"]),
                   wall_s=float(c["_wall_time_s"]), from_t=float(c["time"][0]))
        if c is not ref:
            until = min(res.t_end, float(ref["time"][-1]))
            f = max_difference({k: c[k] for k in ("time", "environment.force_normal")},
                               ref_, until)[0]
            p = max(max_difference({k: c[k] for k in ("time", key)}, ref_, until)[0]
                    for key in ("plant.tip_x", "plant.tip_y"))
            anyd, key, t = max_difference(c, ref_, until)
            row["difference"] = {"force": f, "position": p, "any": anyd, "any_key": key,
                                 "any_t": t}
        row["failed"] = metrics.check_expectations(res, metrics.compute(res))
    import importlib.util
    oms = ("installed, not scripted here" if importlib.util.find_spec("OMSimulator") is not None
           else "not installed: `pip install OMSimulator` fails here (its build downloads the "
                "binaries from build.openmodelica.org, which is not reachable)")
    rows.append({"label": "OMSimulator", "not_run": oms})
    doc = {"stop": stop, "step": sc.simulation.step, "rows": rows,
           "plain": plain_runs(out, args.fmus, args.stop), "versions": version}
    doc["load_average"] = [load_before, os.getloadavg()[0]]
    print(f"rigid-30s, Jacobi, 0 .. {stop:g} s ({int(round(stop / sc.simulation.step))} steps "
          f"of {sc.simulation.step * 1e3:g} ms)\n")
    print(table(doc))
    print(plain_table(doc))
    print(f"archive and runs in {out}")
    if args.out is not None:
        (out / "ssp_tools.json").write_text(json.dumps(_clean(doc), indent=2) + "\n")
        print(f"wrote {out / 'ssp_tools.json'}")
    return 0


def plain_runs(out: Path, fmus, stop=None) -> list:
    """Every shipped scenario's default archive in each tool of PLAIN: the final tip's
    distance from cosim's Jacobi run of the scenario [m]."""
    import numpy as np
    from cosim.formats.scenario import shipped
    rows = []
    for name in sorted(shipped()):
        d = out / "plain" / name
        export = ["export", name, "--out", str(d)] + (["--fmus", str(fmus)] if fmus else [])
        export += ["--stop", repr(stop)] if stop is not None else []
        if cli.main(export) != 0:
            raise SystemExit(f"cosim export {name} failed")
        ssp = d / f"{name}.ssp"
        ref = run_in_subprocess("cosim", name, d / "ref.npz", stop=stop, algorithm="jacobi",
                                fmu_dir=fmus)
        row = {"scenario": name, "stop": float(ref["time"][-1]), "runs": {}}
        for label, (tool, _, pset) in PLAIN.items():
            kw = {"algorithm": "jacobi"} if tool == "cosim" else {}
            try:
                c = run_in_subprocess(tool, ssp, d / f"{tool}-{pset}.npz", stop=stop,
                                      parameter_set=pset, **kw)
            except RuntimeError as exc:
                row["runs"][label] = {"error": str(exc).split(": ", 1)[-1]}
                continue
            if not bool(c["_completed"]):
                row["runs"][label] = {"completed": False, "stopped": str(c["_error"])}
                continue
            off = float(np.hypot(c["plant.tip_x"][-1] - ref["plant.tip_x"][-1],
                                 c["plant.tip_y"][-1] - ref["plant.tip_y"][-1]))
            row["runs"][label] = {"completed": bool(c["_completed"]), "tip_off_m": off}
        rows.append(row)
    return rows


def plain_table(doc) -> str:
    """The plain runs: one row per tool, one column per scenario."""
    names = [r["scenario"] for r in doc["plain"]]
    out = ["| tool | given beyond the archive | " + " | ".join(
        f"{n} ({r['stop']:g} s)" for n, r in zip(names, doc["plain"])) + " |",
        "|---|---|" + "---|" * len(names)]
    for label, (_, given, _) in PLAIN.items():
        cells = []
        for r in doc["plain"]:
            run = r["runs"].get(label, {})
            if "error" in run:
                cells.append(f"did not run: {run['error'][:60]}")
            elif not run.get("completed"):
                cells.append(f"stopped: {run.get('stopped', '')[:120]}")
            else:
                off = run["tip_off_m"] * 1e3
                cells.append("0 (bit for bit)" if off == 0 else
                             f"{off:.3g} mm" if off >= 1e-3 else f"{off:.1e} mm")
        out.append(f"| {label} | {given} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def table(doc) -> str:
    """The README's table ("The whole system in another tool") from ssp_tools.json."""
    out = ["| tool | what it read | status | max difference against cosim: force [N], "
           "tip position [mm], any output | [expect] bounds | wall time [s] (load and run) |",
           "|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        label = r["label"]
        if "not_run" in r:
            out.append(f"| {label} | - | {r['not_run']} | - | - | - |")
            continue
        name = f"{label} ({r['version']})" if r.get("version") else label
        if "did_not_run" in r:
            out.append(f"| {name} | {READ[label]} | did not run: {r['did_not_run']} | - | - | - |")
            continue
        status = (f"completed {doc['stop']:g} s" if r["completed"] else
                  f"stopped at t = {r['t_end']:.4g} s: {(r['error'] or '')[:80]}")
        first = r.get("first_point")
        since = f"from t = {r['from_t'] * 1e3:g} ms: " if first else ""
        d = r.get("difference")
        if d is None:
            diff = "-"
        elif d["any"] == 0:
            diff = since + "0, 0, 0 (bit for bit)"
        else:
            diff = (since + f"{d['force']:.3g}, {d['position'] * 1e3:.3g}, {d['any']:.3g} "
                    f"({d['any_key']} at {d['any_t']:.4g} s)")
        failed = r["failed"]
        bounds = since + ("all kept" if not failed else f"{len(failed)} not met: {failed[0][:70]}")
        if first:
            bounds += (f"; at t = {first['t'] * 1e3:g} ms the environment reports on the tip "
                       f"(0, 0) FMPy gave it ({first['force_normal']:.3g} N): with it "
                       f"{first['failed_with_it']} not met")
        out.append(f"| {name} | {READ[label]} | {status} | {diff} | {bounds} | {r['wall_s']:.1f} |")
    if doc.get("load_average"):
        a, b = doc["load_average"]
        out.append(f"\n(1-minute load average {a:.1f} at the start, {b:.1f} at the end.)")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.exit(main())
