"""The plant's substeps against its accuracy: rigid-30s, closed loop, exact encoders.

    python benchmarks/plant_substeps.py                          # prints the table
    python benchmarks/plant_substeps.py --out docs/bench         # + docs/bench/plant_substeps.json

Each run is rigid-30s with the native FMUs, the encoders exact (``plant.encoder_ppr = 0``,
so that a count flipping by round-off does not hide the scheme's error) and the plant at
``substeps`` = 1, 2, 4 (the default) or 256, the reference. The errors are the largest
differences over the 30 s from the 256-substep run: of the tip position (plant.tip_x,
plant.tip_y; the distance) and of the normal contact force the environment feels
(environment.force_normal). The four substeps of a 2 ms step are there for accuracy, not
stability: the scheme is stable with one (docs/fidelity.md).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

SUBSTEPS = (4, 2, 1)
REFERENCE = 256
SCENARIO = "rigid-30s"


def run(substeps: int):
    import cosim
    r = cosim.run(SCENARIO, native=True, plot=False,
                  set={"plant.substeps": substeps, "plant.encoder_ppr": 0})
    if not r.completed:
        raise SystemExit(f"plant_substeps: {SCENARIO} with {substeps} substeps failed: {r.error}")
    return (r.column("plant.tip_x"), r.column("plant.tip_y"),
            r.column("environment.force_normal"))


def measure() -> dict:
    ref = run(REFERENCE)
    rows = []
    for n in SUBSTEPS:
        x, y, f = run(n)
        rows.append({"substeps": n,
                     "tip_error_m": float(np.hypot(x - ref[0], y - ref[1]).max()),
                     "force_error_N": float(np.abs(f - ref[2]).max())})
    return {"benchmark": "benchmarks/plant_substeps.py",
            "about": f"{SCENARIO}, native FMUs, exact encoders: the largest tip-position and "
                     f"normal-force differences over the run from {REFERENCE} substeps",
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
            "scenario": SCENARIO, "reference_substeps": REFERENCE, "rows": rows}


def table(data: dict) -> str:
    lines = ["| substeps per 2 ms | tip error | force error |", "|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['substeps']} | {r['tip_error_m'] * 1e6:.2f} um "
                     f"| {r['force_error_N'] * 1e3:.2f} mN |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write OUT/plant_substeps.json")
    a = ap.parse_args(argv)
    data = measure()
    print(table(data))
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "plant_substeps.json").write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {a.out / 'plant_substeps.json'}")
    sys.stdout.flush()
    os._exit(0)  # native FMUs were loaded in this process


if __name__ == "__main__":
    sys.exit(main())
