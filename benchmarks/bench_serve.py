"""The workbench's cost and the real-time pacing's accuracy, measured in one sitting.

    python benchmarks/bench_serve.py --rounds 5 --out docs/bench

1. Watched against unwatched: the same free run of rigid-15s (native FMUs, the C kernel),
   in alternating rounds, once by ``cosim.api.run`` alone and once started from a
   ``cosim serve`` (its own process) with a WebSocket client reading the stream as fast as
   it comes (what an attentive page does). Each run's stepping wall time is its JSON's
   ``metrics.wall_time_s``; the figure is the ratio of the medians, unwatched over watched
   (the speed a watched run keeps; the goal is >= 0.9).
2. ``cosim run rigid-15s --stop 3 --real-time``: its stepping wall time (the goal: 3 s
   +- 0.3 s on an idle machine), the whole command's, and the lateness in its JSON.

The load average before and after is recorded: on a shared machine it says how idle it was.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = "rigid-15s"


def _post(url, body):
    req = urllib.request.Request(url, json.dumps(body).encode(), method="POST")
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.load(r)


def _get(url):
    with urllib.request.urlopen(url, timeout=120) as r:
        return json.load(r)


def start_server(out: Path):
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "serve", "--port", "0",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    for line in proc.stdout:
        if "the workbench is at" in line:
            return proc, line.split(" at ", 1)[1].strip().rstrip("/")
    raise RuntimeError("cosim serve did not start")


def watched_run(base: str) -> float:
    import websockets
    rid = _post(base + "/api/runs", {"scenario": SCENARIO})["id"]

    async def read():
        async with websockets.connect(base.replace("http", "ws") + f"/api/runs/{rid}/stream",
                                      max_size=None) as ws:
            n = 0
            while True:
                msg = json.loads(await ws.recv())
                n += msg["type"] == "data"
                if msg["type"] == "done":
                    return n
    messages = asyncio.run(read())
    doc = _get(f"{base}/runs/{rid}/{SCENARIO}.json")
    assert doc["status"] == "completed" and messages > 0
    return doc["metrics"]["wall_time_s"]


def unwatched_run(out: Path) -> float:
    from cosim import api
    r = api.run(SCENARIO, native=True, out=out, plot=True)
    assert r.completed
    return r.result.wall_time_s


def real_time_run(out: Path) -> dict:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cosim.cli", "run", SCENARIO, "--stop", "3",
                    "--real-time", "--native", "--quiet", "--no-plot", "--out", str(out)],
                   cwd=ROOT, check=False, stdout=subprocess.DEVNULL)
    command = time.perf_counter() - t0
    doc = json.loads((out / f"{SCENARIO}.json").read_text())
    return {"stepping_s": doc["metrics"]["wall_time_s"], "command_s": command,
            "real_time": doc["real_time"]}


def measure(rounds: int) -> dict:
    from cosim import api
    api.build(native=True, platforms="linux64")  # built before anything is timed
    load0 = os.getloadavg()
    tmp = Path(tempfile.mkdtemp(prefix="bench-serve-"))
    proc, base = start_server(tmp / "serve")
    watched, unwatched = [], []
    try:
        watched_run(base)             # warm-up: FMUs extracted, caches filled
        unwatched_run(tmp / "warm")
        for i in range(rounds):       # alternating, so a change of load hits both alike
            unwatched.append(unwatched_run(tmp / f"u{i}"))
            watched.append(watched_run(base))
    finally:
        proc.terminate()
        proc.wait(60)
    rt = [real_time_run(tmp / f"rt{i}") for i in range(rounds)]
    load1 = os.getloadavg()
    mu, mw = statistics.median(unwatched), statistics.median(watched)
    return {"scenario": SCENARIO, "rounds": rounds, "unwatched_s": unwatched,
            "watched_s": watched, "median_unwatched_s": mu, "median_watched_s": mw,
            "speed_kept": mu / mw, "real_time": rt,
            "median_real_time_stepping_s": statistics.median(r["stepping_s"] for r in rt),
            "median_real_time_command_s": statistics.median(r["command_s"] for r in rt),
            "load_before": load0, "load_after": load1, "cores": os.cpu_count(),
            "date": time.strftime("%Y-%m-%d")}


def table(doc: dict) -> str:
    """The markdown of docs/benchmarks.md's workbench section."""
    rt = doc["real_time"]
    p99 = statistics.median(r["real_time"]["lateness_p99_s"] for r in rt) * 1e3
    worst = max(r["real_time"]["lateness_max_s"] for r in rt) * 1e3
    late = statistics.median(r["real_time"]["steps_late"] for r in rt)
    steps = rt[0]["real_time"]["steps"]
    la = " to ".join(f"{x[0]:.1f}" for x in (doc["load_before"], doc["load_after"]))
    return "\n".join([
        f"| {doc['scenario']}, native FMUs, C kernel ({doc['rounds']} alternating rounds) "
        f"| median stepping wall time |",
        "|---|---|",
        f"| unwatched (`cosim.api.run`) | {doc['median_unwatched_s'] * 1e3:.0f} ms |",
        f"| watched (from `cosim serve`, a WebSocket client reading the stream) "
        f"| {doc['median_watched_s'] * 1e3:.0f} ms |",
        f"| **speed kept when watched** (unwatched / watched) "
        f"| **{doc['speed_kept']:.2f}** |",
        f"| `cosim run {doc['scenario']} --stop 3 --real-time`: stepping "
        f"| {doc['median_real_time_stepping_s']:.3f} s |",
        f"| the same, the whole command (start-up, FMU loading, files) "
        f"| {doc['median_real_time_command_s']:.2f} s |",
        f"| its lateness: steps late (median of runs), p99 (median), worst of all runs "
        f"| {late:g} of {steps}, {p99:.3g} ms, {worst:.3g} ms |",
        "",
        f"Measured on {doc['date']} on {doc['cores']} cores, load average {la} (a machine "
        f"shared with other jobs).",
    ])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--out", default="results/bench")
    args = ap.parse_args(argv)
    doc = measure(args.rounds)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_serve.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(table(doc))
    sys.stdout.flush()
    os._exit(0)  # FMU binaries loaded: leave without unloading them (dlclose at exit)


if __name__ == "__main__":
    sys.exit(main())
