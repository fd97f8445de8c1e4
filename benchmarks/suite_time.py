"""How long the README's test command takes: `.ci/run` on a fresh clone of HEAD, timed.

Records what the README says of it (docs/bench/suite_time.json, rendered into README.md
by docs/readme_tables.py suite-time): the commit, the wall time .ci/run reports, pytest's
closing line, the cores and the load average before and after (the machines are shared:
read the load beside the time).

Run:  python benchmarks/suite_time.py [--out docs/bench]           (runs .ci/run: minutes)
      python benchmarks/suite_time.py --log LOG [--out docs/bench]  (reads a .ci/run log)

With --log the load average of that sitting is unknown (null): it was not recorded.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from sitting import Sitting  # noqa: E402

FINISHED = re.compile(r"^\.ci/run: finished in (\d+) s with status (\d+)$", re.M)
HEAD = re.compile(r"^\.ci/run: in \S+ \(([0-9a-f]+)\):$", re.M)
SUMMARY = re.compile(r"^=+ (.*\b(?:passed|failed)\b.*) in [\d.]+s.*=+$", re.M)


def parse(log: str) -> dict:
    """The figures of a .ci/run log; ValueError naming what is missing."""
    fin, head, summ = FINISHED.search(log), HEAD.search(log), SUMMARY.findall(log)
    if not fin or not summ:
        raise ValueError("not a finished .ci/run log (no 'finished in' line or no pytest "
                         "summary)")
    counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|failed|skipped|errors?|"
                                               r"xfailed|xpassed)", summ[-1])}
    return {"commit": head.group(1) if head else None, "wall_s": int(fin.group(1)),
            "status": int(fin.group(2)), "summary": summ[-1], "counts": counts}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--log", type=Path, help="read this .ci/run log instead of running it")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "bench")
    args = ap.parse_args(argv)
    sitting = Sitting("suite_time.py", argv)
    if args.log:
        text = args.log.read_text(errors="replace")
    else:
        r = subprocess.run(["bash", str(REPO / ".ci" / "run")], capture_output=True,
                           text=True, env=dict(os.environ, CI="true"))
        text = r.stdout + r.stderr
    try:
        doc = parse(text)
    except ValueError as e:
        print(f"suite_time.py: {e}", file=sys.stderr)
        return 2
    doc["test_command"] = next((ln.strip() for ln in text.splitlines()
                                if "pytest" in ln and ln.startswith("  ")), None)
    if args.log:  # that sitting's load average was not recorded with its log; its date is
        doc["load_unknown"] = True  # the log's
        import time
        sitting.date = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(args.log.stat().st_mtime))
    sitting.write(args.out, "suite_time.json", doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
