"""The coupled system at communication steps other than the project's 2 ms: every shipped
scenario (native builds, its own master and coupling) at 2, 4 and 10 ms, checked against
its ``[expect]`` bounds. Importers choose such steps themselves (the FMI Compliance
Checker stop time / 500, FMPy's SSP runner 10 ms); the controller then takes 2 or 5
samples per step with its inputs held.

Each row: scenario, step, verdict (PASS: every bound kept; FAIL: a bound broken, named;
ERROR: the run stopped, with the FMU's message), max force and position errors, wall time.

Run:  python benchmarks/step_sizes.py [--steps 0.002,0.004,0.01] [--out docs/bench/step_sizes.json]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import List, Optional

REPO = Path(__file__).resolve().parents[1]


def measure(name: str, step: float) -> dict:
    from cosim.api import check, load, vary
    sc = vary(load(name), native=True)
    sc = sc.with_simulation(step=step)
    if sc.record_interval is not None:  # keep it a whole number of steps
        n = max(1, round(sc.record_interval / step))
        sc = sc.with_record_interval(n * step)
    t0 = time.perf_counter()
    c = check(sc, plot=False)
    wall = time.perf_counter() - t0
    row = {"scenario": name, "step": step, "verdict": c.verdict, "wall_s": round(wall, 2),
           "failed": c.failed[:5], "error": c.error}
    if c.run is not None:
        m = c.run.metrics
        row.update(completed=c.run.completed, t_end=float(c.run.time[-1]),
                   run_error=c.run.error,
                   max_force_error=m.get("max_force_error"),
                   max_position_error=m.get("max_position_error"))
    return row


def table(doc: dict) -> str:
    """The docs' table of step_sizes.json: a row per scenario, a column per step, each cell
    the verdict, the max force error and the max position error."""
    steps = sorted({r["step"] for r in doc["rows"]})
    at = {(r["scenario"], r["step"]): r for r in doc["rows"]}
    names = list(dict.fromkeys(r["scenario"] for r in doc["rows"]))
    lines = ["| scenario | " + " | ".join(f"{h * 1e3:g} ms" for h in steps) + " |",
             "|---|" + "---|" * len(steps)]
    for n in names:
        cells = []
        for h in steps:
            r = at.get((n, h))
            if r is None:
                cells.append("-")
            elif r.get("max_force_error") is None:
                cells.append(r["verdict"])
            else:
                cells.append(f"{r['verdict']}, {r['max_force_error']:.4f} N, "
                             f"{r['max_position_error'] * 1e3:.3f} mm")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", default="0.002,0.004,0.01")
    ap.add_argument("--scenarios", default="rigid-30s,rigid-15s,deformable-15s,nonuniform-24s")
    ap.add_argument("--out", default=str(REPO / "docs" / "bench" / "step_sizes.json"))
    args = ap.parse_args(argv)
    rows = []
    for name in args.scenarios.split(","):
        for step in (float(s) for s in args.steps.split(",")):
            r = measure(name, step)
            rows.append(r)
            fe, pe = r.get("max_force_error"), r.get("max_position_error")
            print(f"{name:16s} {step * 1e3:4g} ms  {r['verdict']:5s}  "
                  f"force err {fe if fe is None else f'{fe:.4f} N'}  "
                  f"position err {pe if pe is None else f'{pe * 1e3:.3f} mm'}  "
                  f"{r['wall_s']:.1f} s  {(r['failed'] or [r.get('run_error') or ''])[0]}",
                  flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
