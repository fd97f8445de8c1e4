"""What every benchmark records of the sitting it was timed in, in one place.

The machines these run on are shared and noisy, so a benchmark's JSON carries the command
that made it, the cores and the load average before and after: docs/benchmarks.md quotes
them beside the figures. Use::

    sitting = Sitting("bench_plant.py", argv)   # the load average now, before the work
    ...
    sitting.write(out_dir, "bench_plant.json", doc, steps=...)   # doc["meta"], then the file
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Optional, Sequence


class Sitting:
    def __init__(self, script: str, argv: Optional[Sequence[str]] = None):
        self.command = "python benchmarks/" + script + "".join(
            " " + a for a in (argv if argv is not None else sys.argv[1:]))
        self.load_before = list(os.getloadavg())
        self.date = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())

    def meta(self, **extra) -> dict:
        """The sitting's record, with the load average at this call as load_after."""
        return {"command": self.command, **extra, "cores": os.cpu_count(),
                "load_before": self.load_before, "load_after": list(os.getloadavg()),
                "date": self.date}

    def write(self, out_dir: Path, name: str, doc: dict, **extra) -> Path:
        """`doc` with its "meta" (extra keys in it too) as out_dir/name; say where."""
        doc["meta"] = self.meta(**extra)
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / name
        path.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {path}")
        return path
