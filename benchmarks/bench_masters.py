"""The same physics in any master (docs/fidelity.md): the README's table, per master and scenario.

    python benchmarks/bench_masters.py                  # every shipped scenario, full length
    python benchmarks/bench_masters.py --stop 3 rigid-30s
    python benchmarks/bench_masters.py --out results/masters   # + masters.json

For each shipped scenario and each master:

- ``gauss-seidel`` and ``jacobi``: cosim's own master (``cosim run --algorithm ...``);
- ``libcosim``: the FMUs in libcosim's fixed-step algorithm (Jacobi), connected by the port
  contract alone (``python -m cosim.interop.libcosim``, in a process of its own);

it measures, on the scenario as shipped (quantised encoders), the max force and position
error against the desired values over the error window (the paper's figures in the
scenario's ``[paper]``), the fraction of loaded points in contact (``contact_fraction``), and
``cosim check``'s verdict; and, with exact sensors as ``cosim compare`` does, the largest
force and position difference against the monolithic reference sampled with that master's
timing (the Jacobi reference for libcosim). It also gives the largest difference between
libcosim and cosim's Jacobi run over every recorded signal (same algorithm, same FMUs).
A full run needs two references per scenario: about 15 minutes on one free core.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from cosim.reference import fidelity as F  # noqa: E402
from cosim.results import metrics as M  # noqa: E402
from cosim.formats import scenario as S  # noqa: E402
from cosim.builders.pyfmu import ensure_built  # noqa: E402
from cosim.engine.master import RunResult, run_system  # noqa: E402
from cosim.results.files import _clean, read_csv  # noqa: E402
from cosim.engine.system import build_system  # noqa: E402

MASTERS = ("gauss-seidel", "jacobi", "libcosim")


def _scenario(name, stop, algorithm):
    sc = S.resolve(name).with_simulation(algorithm=algorithm)
    if stop is not None and stop < sc.simulation.stop:
        import dataclasses
        sc = sc.with_simulation(stop=stop)
        w = sc.metrics.window
        if w and w[1] > stop:
            sc = dataclasses.replace(sc, metrics=dataclasses.replace(
                sc.metrics, window=(min(w[0], stop / 2), stop)))
    return sc


def _libcosim(sc, fmu_dir, exact: bool) -> RunResult:
    """Run `sc` in libcosim in a fresh process; its RunResult read back from the CSV."""
    sets = []
    if exact:
        sets = [f"--set=plant.{k}={v}" for k, v in F._EXACT.items()]
    with tempfile.TemporaryDirectory() as d:
        src = sc.source
        args = [sys.executable, "-m", "cosim.interop.libcosim", str(src), "--out", d,
                "--fmus", str(fmu_dir), f"--stop={sc.simulation.stop}", *sets]
        env = dict(os.environ, PYTHONPATH=str(REPO))
        run = subprocess.run(args, capture_output=True, text=True, env=env)
        csv = Path(d) / f"{sc.name}.csv"
        if not csv.is_file():
            raise RuntimeError(f"libcosim run of {sc.name} failed: {run.stdout}{run.stderr}")
        names, units, t, data = read_csv(csv)
        doc = json.loads((Path(d) / f"{sc.name}.json").read_text())
    return RunResult(scenario=sc, names=names, units=units, time=t, data=data,
                     status=doc["status"], error=doc["error"], t_end=doc["t_end"],
                     wall_time_s=doc["metrics"]["wall_time_s"], setup_time_s=0.0,
                     order=[], algorithm="libcosim", coupling="local-impedance")


def measure(name: str, stop, fmu_dir) -> dict:
    rows = {}
    refs = {}
    runs = {}
    for master in MASTERS:
        algorithm = "gauss-seidel" if master == "gauss-seidel" else "jacobi"
        sc = _scenario(name, stop, algorithm)
        if master == "libcosim":
            shipped = _libcosim(sc, fmu_dir, exact=False)
            exact_run = _libcosim(sc, fmu_dir, exact=True)
            ref = refs["jacobi"]
            diff = F.differences(exact_run, ref.reference, F.exact_sensors(sc))
            bounds = ref.bounds
        else:
            shipped = run_system(build_system(sc, fmu_dir=fmu_dir))
            cmp = F.compare(sc, fmu_dir=fmu_dir)
            refs[master] = cmp
            diff, bounds = cmp.window, cmp.bounds
        runs[master] = shipped
        m = M.compute(shipped)
        failed = M.check_expectations(shipped, m)
        rows[master] = {
            "status": shipped.status, "error": shipped.error,
            "max_force_error": m["max_force_error"], "max_position_error": m["max_position_error"],
            "contact_fraction": m["contact_fraction"], "contact_lost_at": m["contact_lost_at"],
            "check_passed": not failed, "check_failed": failed,
            "max_force_difference": diff["max_force_difference"],
            "max_position_difference": diff["max_position_difference"],
            "force_difference_bound": bounds["max_force_difference"],
            "position_difference_bound": bounds["max_position_difference"],
            "wall_time_s": shipped.wall_time_s,
        }
    # libcosim against cosim's Jacobi run: every signal both recorded, at every common point,
    # both as the results CSV holds them (libcosim's run comes back through its CSV)
    a, b = runs["libcosim"], runs["jacobi"]
    t, ia, ib = F._common(a, b)
    as_csv = np.vectorize(lambda v: float(f"{v:.10g}"))  # cosim.results.files.write_csv's format
    worst = 0.0
    for n in a.names:
        if n in b.names:
            d = np.abs(a.column(n)[ia] - as_csv(b.column(n)[ib]))
            worst = max(worst, float(np.max(d)))
    sc = S.resolve(name)
    return {"scenario": name, "paper": dict(sc.paper), "masters": rows,
            "libcosim_vs_jacobi": {"max_difference": worst, "points": int(len(t))}}


def _mm(v):
    return "-" if v is None else f"{v * 1e3:.3g} mm"


def _mn(v):
    return "-" if v is None else f"{v * 1e3:.4f} mN"


def _n(v):
    return "-" if v is None else f"{v:.3g} N"


def _same(r):
    d = r["libcosim_vs_jacobi"]
    return f"{d['max_difference']:.3g} ({d['points']} points)"


def _of(row, key, fmt):
    return f" (< {fmt(row[key])})" if row.get(key) is not None else ""


def table(results) -> str:
    lines = ["| scenario | master | max force error (paper) | max position error (paper) | "
             "loaded points in contact | `cosim check` | max force difference from the "
             "reference | max position difference from the reference | largest difference "
             "from cosim's Jacobi run, any signal |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        paper = r["paper"]
        pf = paper.get("max_force_error")
        pp = paper.get("max_position_error")
        for master, row in r["masters"].items():
            frac = row["contact_fraction"]
            lines.append(
                f"| `{r['scenario']}` | {master} | {_n(row['max_force_error'])} "
                f"({_n(pf) if pf else '-'}) | {_mm(row['max_position_error'])} "
                f"({_mm(pp) if pp else '-'}) | "
                f"{'-' if frac is None else f'{100 * frac:.2f} %'} | "
                f"{'pass' if row['check_passed'] else 'FAIL'} | "
                f"{_mn(row['max_force_difference'])}{_of(row, 'force_difference_bound', _mn)} | "
                f"{_mm(row['max_position_difference'])}"
                f"{_of(row, 'position_difference_bound', _mm)} | "
                f"{_same(r) if master == 'libcosim' else '-'} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", help="default: every shipped scenario")
    ap.add_argument("--stop", type=float, help="shorten every run to T s")
    ap.add_argument("--out", type=Path, help="also write masters.json here")
    args = ap.parse_args(argv)
    names = args.scenarios or list(S.shipped())
    paths = ensure_built(["FlexibleManipulator", "HybridController", "RigidEnvironment",
                          "DeformableEnvironment", "NonuniformEnvironment"])
    fmu_dir = Path(next(iter(paths.values()))).parent
    results = []
    for name in names:
        r = measure(name, args.stop, fmu_dir)
        results.append(r)
        print(f"{name}: libcosim vs cosim jacobi, largest difference "
              f"{r['libcosim_vs_jacobi']['max_difference']:.3g} over "
              f"{r['libcosim_vs_jacobi']['points']} points", flush=True)
    print()
    print(table(results))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "masters.json").write_text(json.dumps(_clean(results), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # PythonFMU binaries loaded in this process: skip the interpreter teardown
