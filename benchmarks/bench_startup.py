"""Start-up time of the command line: `cosim --help` and `cosim list`, this checkout against
an earlier revision, timed in the same sitting.

    .venv/bin/python benchmarks/bench_startup.py [--base REV] [--rounds N] [--out FILE]

Each round runs every command once in a fresh interpreter, for the base revision (checked
out into a temporary git worktree) and for this checkout, alternating, so that a change of
the machine's load falls on both alike; the report is the median over the rounds. The base
revision runs from its worktree with this checkout's editable install taken off the import
path, so both use the same interpreter and packages. Writes docs/bench/startup.json;
:func:`table` renders it for docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "bench" / "startup.json"
#: the last commit before the library's redesign (its CLI imported numpy and FMPy at start)
BASE = "03c4f79"
COMMANDS = {"cosim --help": ["--help"], "cosim list": ["list"]}

# run `cosim.cli` from ROOT, with the editable install's finder (which maps `cosim` to this
# checkout) removed, so that a worktree of another revision is what gets imported
_RUNNER = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path "
           "if 'editable' not in type(f).__module__ + repr(f)]; "
           "sys.path.insert(0, sys.argv.pop(1)); import runpy; "
           "runpy.run_module('cosim.cli', run_name='__main__', alter_sys=True)")


def time_once(root: Path, args) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _RUNNER, str(root), *args], cwd=root,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"bench_startup: {' '.join(args)} in {root} failed: {r.stderr[-500:]}")
    return dt


def measure(base: str, rounds: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        wt = Path(tmp) / "base"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(wt),
                        base], check=True)
        try:
            times = {k: {"base": [], "head": []} for k in COMMANDS}
            for args in COMMANDS.values():  # warm-up: byte-compile both trees first
                time_once(wt, args), time_once(REPO, args)
            for _ in range(rounds):
                for name, args in COMMANDS.items():
                    times[name]["base"].append(time_once(wt, args))
                    times[name]["head"].append(time_once(REPO, args))
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(wt)],
                           check=False)
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    rows = []
    for name, t in times.items():
        b, h = statistics.median(t["base"]), statistics.median(t["head"])
        rows.append({"command": name, "base_s": b, "head_s": h, "ratio": b / h,
                     "base_runs_s": t["base"], "head_runs_s": t["head"]})
    return {"meta": {"base": base, "head": head, "rounds": rounds,
                     "python": sys.version.split()[0],
                     "load_average": list(os.getloadavg()),
                     "date": time.strftime("%Y-%m-%d")},
            "rows": rows}


def table(doc: dict) -> str:
    """The start-up table: median wall time of each command before and after."""
    m = doc["meta"]
    lines = [f"| command | before ({m['base']}) | now | faster |",
             "|---|---|---|---|"]
    for r in doc["rows"]:
        lines.append(f"| `{r['command']}` | {r['base_s']:.2f} s | {r['head_s']:.2f} s | "
                     f"{r['ratio']:.1f}x |")
    la = ", ".join(f"{x:.2f}" for x in m["load_average"])
    lines.append("")
    lines.append(f"Medians of {m['rounds']} alternating rounds in one sitting, Python "
                 f"{m['python']}, load average {la} when it started "
                 f"(`benchmarks/bench_startup.py`).")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench_startup.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default=BASE, help="revision to compare with (default %(default)s)")
    ap.add_argument("--rounds", type=int, default=7, help="alternating rounds (default %(default)s)")
    ap.add_argument("--out", type=Path, default=OUT, help="JSON file (default %(default)s)")
    args = ap.parse_args(argv)
    doc = measure(args.base, args.rounds)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(table(doc), end="")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
