"""Throughput of `cosim sweep` against one process, and its scheduling and shipping cost.

    python benchmarks/bench_sweep.py                  # 8 rigid-30s points, 2 workers, 3 repeats
    python benchmarks/bench_sweep.py --points 12 --workers 2 --repeats 5 --out results/bench
    python benchmarks/bench_sweep.py --native         # the native FMUs (cosim sweep --native)

A study of `--points` full rigid-30s runs (controller.force_max from 0.25 to 0.32 N, so
every point is its own run) is run

- in one process, one point after the other (cosim.run, the FMUs loaded once):
  the baseline;
- on a LocalCluster of N worker processes (the default of `cosim sweep`);
- on an external cluster: a `dask scheduler` and `dask worker --nworkers N` started here on
  the loopback, each in a folder of its own.

Per configuration (medians over the repeats): the wall time of the study from the first
submission to the last row (cluster start-up apart), the throughput ratio against the
baseline (target >= 0.8 N), and the cost per point of scheduling and shipping, measured
two ways: (a) the workers' time not spent inside a point, N x wall - sum of the points'
own times, per point; (b) the round trip of a task that carries the same FMU futures and
task data but runs no simulation (submit to result, one at a time). Both against the
median time of a run. Then (a) taken apart from dask's task stream (each point's start and
end on its worker): the workers' wait before their first point, the gaps between points
(scheduling and shipping), and the tail after a worker's last point (the points' spread,
and the last row's way back to the client); each row's way back; the CPU seconds of the
engine's processes and of the workers per point (robust to the machine's load), the tasks
moved by work stealing and the points per worker. The machine's load average is printed
before and after: on a shared machine the ratio is depressed by whatever else runs.

Every configuration's throughput is also printed in points per second. With ``--native`` the
points run the native builds of the FMUs (built into build/fmus-native/, whose files have
the PythonFMU builds' names, so the study takes them as ``--fmus``), and the JSON is
bench_sweep_native.json: the two files give the two sets' points per second.

The local and the external cluster live side by side in this process, each idle while the
other runs, as two clients of one process: the case that made `cosim sweep`'s rows come
back seconds late before the driver waited on its own client's loop (cosim.studies.driver).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def _study(n: int, stop=None):
    from cosim.studies import study as S
    forces = ", ".join(f"{0.25 + 0.07 * i / max(n - 1, 1):.4f}" for i in range(n))
    text = (f'name = "bench-sweep"\nscenario = "rigid-30s"\nmode = "run"\n'
            f'metrics = ["max_force_error", "max_position_error", "wall_time_s"]\n'
            + (f"stop = {stop}\n" if stop else "")
            + f'[parameters]\n"controller.force_max" = [{forces}]\n[output]\nfigure = false\n')
    return S.loads(text, name="bench-sweep")


def _noop(task, blobs):
    """What a point costs besides its run: the task and the FMU futures reach the worker."""
    return {"index": task.index, "n": sum(len(b) for b in blobs.values())}


def baseline(study, fmu_dir):
    """The points one after the other in this process."""
    import cosim
    from cosim.studies.driver import prepare
    prep = prepare(study, fmu_dir=fmu_dir)
    t0 = time.perf_counter()
    walls = []
    for task in prep.tasks:
        a = time.perf_counter()
        sc = task.scenario
        res = cosim.run(sc, plot=False, fmus=fmu_dir).result
        assert res.completed, res.error
        walls.append(time.perf_counter() - a)
    return time.perf_counter() - t0, walls


def _pool_init():
    import atexit
    atexit.register(os._exit, 0)    # leave without tearing down the PythonFMU binaries


def _bare_point(scenario, fmu_dir):
    import cosim
    a = time.perf_counter()
    res = cosim.run(scenario, plot=False, fmus=fmu_dir).result
    return res.completed, time.perf_counter() - a


def ceiling(study, fmu_dir, workers, pool):
    """The same points on N plain processes at once, no Dask (a process pool whose
    processes have loaded the FMUs already): what this machine allows, whatever the engine."""
    from cosim.studies.driver import prepare
    prep = prepare(study, fmu_dir=fmu_dir)
    t0 = time.perf_counter()
    out = list(pool.map(_bare_point, [t.scenario for t in prep.tasks],
                        [fmu_dir] * len(prep.tasks)))
    assert all(ok for ok, _ in out)
    return {"elapsed_s": time.perf_counter() - t0, "point_walls": [w for _, w in out]}


def _cpu_s(pids) -> float:
    """User + system CPU seconds so far of the processes `pids` (all their threads)."""
    import psutil
    total = 0.0
    for pid in pids:
        try:
            t = psutil.Process(pid).cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


def breakdown(stream, t0: float, arrived):
    """Where the workers' time went from the study's start `t0` to its last row `t1`
    (time.time()), from dask's task stream: per worker, the wait before its first point
    (head), the gaps between its points, and the time after its last one (tail).
    N x (t1 - t0) = runs + heads + gaps + tails."""
    by = {}
    transfers = 0
    stops = {}
    for t in stream:
        if not str(t["key"]).startswith("point-"):
            continue
        for s in t["startstops"]:
            if s["action"] == "compute":
                by.setdefault(t["worker"], []).append((s["start"], s["stop"]))
                stops[int(str(t["key"]).split("-")[-2])] = s["stop"]
            elif s["action"] == "transfer":
                transfers += 1
    t1 = max(arrived.values())
    head = gaps = tail = busy = 0.0
    for spans in by.values():
        spans.sort()
        head += spans[0][0] - t0
        gaps += sum(b[0] - a[1] for a, b in zip(spans, spans[1:]))
        tail += t1 - spans[-1][1]
        busy += sum(b - a for a, b in spans)
    spans_of = {w: [[round(a - t0, 3), round(b - t0, 3)] for a, b in v] for w, v in by.items()}
    return {"head_s": head, "gaps_s": gaps, "tail_s": tail, "busy_s": busy,
            "points_per_worker": sorted((len(v) for v in by.values()), reverse=True),
            "transfers": transfers, "spans": spans_of,
            "latency_s": {i: arrived[i] - stops[i] for i in sorted(stops)}}


def on_dask(study, client, fmu_dir, out, engine_pids):
    """The study on `client`'s cluster; `engine_pids`: the processes of the engine
    besides this one (an external scheduler and its workers' nannies)."""
    from cosim.studies.driver import prepare, run_study
    from dask.distributed import get_task_stream
    worker_pids = list(client.run(os.getpid).values())
    engine = [os.getpid(), *engine_pids]
    steals0 = client.run_on_scheduler(_steals)
    arrived = {}
    c0, w0 = _cpu_s(engine), _cpu_s(worker_pids)
    with get_task_stream(client) as ts:
        res = run_study(study, out, client=client, fmu_dir=fmu_dir, fresh=True,
                        progress=False, plot=False,
                        on_row=lambda row: arrived.__setitem__(row["index"], time.time()))
    c1, w1 = _cpu_s(engine), _cpu_s(worker_pids)
    assert res.count("completed") == len(res.rows), [r.get("error") for r in res.rows]
    walls = [r["wall_time_s"] for r in res.rows]
    n = res.workers
    k = len(walls)
    idle = (n * res.elapsed_s - sum(walls)) / k
    where = breakdown(ts.data, res.started_at, arrived)
    # (b) round trips of tasks that carry what a point carries but run nothing
    prep = prepare(study, fmu_dir=fmu_dir)
    futs = {h: client.scatter(prep.blobs[h][1], broadcast=True, hash=False)
            for h in prep.blobs}
    trips = []
    for t in prep.tasks:
        a = time.perf_counter()
        client.submit(_noop, t, {h: futs[h] for _, h, _ in t.fmus}, pure=False).result()
        trips.append(time.perf_counter() - a)
    return {"elapsed_s": res.elapsed_s, "point_walls": walls, "idle_per_point_s": idle,
            "roundtrip_s": statistics.median(trips), "workers": n,
            "prepare_s": res.prepare_s, "scatter_s": res.scatter_s,
            "head_per_point_s": where["head_s"] / k, "gaps_per_point_s": where["gaps_s"] / k,
            "tail_per_point_s": where["tail_s"] / k,
            "points_per_worker": where["points_per_worker"], "transfers": where["transfers"],
            "spans": where["spans"], "latency_s": where["latency_s"],
            "steals": client.run_on_scheduler(_steals) - steals0,
            "engine_cpu_per_point_s": (c1 - c0) / k,
            "worker_cpu_per_point_s": (w1 - w0) / k}


def _steals(dask_scheduler=None) -> int:
    """Tasks the scheduler's work stealing has moved so far."""
    ext = dask_scheduler.extensions.get("stealing")
    return ext.count if ext is not None else 0


class External:
    """`dask scheduler` and `dask worker` on the loopback, in folders of their own."""

    def __init__(self, workers: int):
        self.dir = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
        (self.dir / "scheduler").mkdir()
        (self.dir / "worker").mkdir()
        self.log = open(self.dir / "dask.log", "w")
        sf = self.dir / "scheduler" / "scheduler.json"
        self.procs = [self._start("scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--no-dashboard", "--scheduler-file", str(sf),
                                  cwd=self.dir / "scheduler")]
        for _ in range(300):
            if sf.is_file() and sf.stat().st_size:
                break
            time.sleep(0.1)
        self.address = json.loads(sf.read_text())["address"]
        self.procs.append(self._start("worker", self.address, "--nworkers", str(workers),
                                      "--nthreads", "1", "--no-dashboard",
                                      cwd=self.dir / "worker"))

    @property
    def pids(self):
        """The scheduler's process and the `dask worker` process that holds the nannies."""
        return [p.pid for p in self.procs]

    def _start(self, *args, cwd):
        # a process group of its own (to end it with its children), but this process's
        # session: Linux's autogroup scheduler shares the CPU between sessions, and a
        # session of its own gave the external workers a share of their own on a loaded
        # machine (84 % of a core per point against the local workers' 47 %)
        group = {"process_group": 0} if sys.version_info >= (3, 11) else \
            {"preexec_fn": os.setpgrp}
        return subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=cwd,
                                stdout=self.log, stderr=subprocess.STDOUT, **group)

    def close(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
        self.log.close()


def table(summary) -> str:
    """The README's throughput table from a bench_sweep.json document (medians)."""
    base, run_s, n = summary["baseline_s"], summary["run_s"], summary["workers"]
    c = summary["ceiling"]
    out = ["| configuration | study wall time | throughput vs one process | target | "
           "cost per point (a) idle | (b) task round trip | run (median) |",
           "|---|---|---|---|---|---|---|",
           f"| one process | {base:.2f} s | 1 | | | | {run_s:.3f} s |",
           f"| {n} plain processes, no Dask (the machine's ceiling) | {c['elapsed_s']:.2f} s | "
           f"{c['ratio']:.2f} | | | | {c['point_run_s']:.3f} s |"]
    for name in ("local", "external"):
        r = summary[name]
        idle, trip = r["idle_per_point_s"], r["roundtrip_s"]
        out.append(f"| {name} ({n} workers) | {r['elapsed_s']:.2f} s | {r['ratio']:.2f} | "
                   f">= {0.8 * n:.1f} | {idle * 1e3:.0f} ms ({idle / run_s:.1%}) | "
                   f"{trip * 1e3:.1f} ms ({trip / run_s:.2%}) | {r['point_run_s']:.3f} s |")
    return "\n".join(out) + "\n"


def points_per_second(summary) -> str:
    """Each configuration's throughput in points per second, naming the FMU set."""
    pts, n = summary["points"], summary["workers"]
    walls = [("one process", summary["baseline_s"]),
             (f"{n} plain processes", summary["ceiling"]["elapsed_s"]),
             (f"local ({n} workers)", summary["local"]["elapsed_s"]),
             (f"external ({n} workers)", summary["external"]["elapsed_s"])]
    return (f"points per second ({summary.get('fmus', 'pythonfmu')} FMUs): "
            + ", ".join(f"{name} {pts / wall:.2f}" for name, wall in walls))


def costs(summary) -> str:
    """The README's cost-per-point breakdown from a bench_sweep.json document (medians over
    the repeats, each against the median run in one process)."""
    run_s = summary["run_s"]
    if "head_per_point_s" not in summary["local"]:
        lb = summary["load_before"]
        return (f"The committed run ({summary['repeats']} repeats, load average before "
                f"{lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f}) predates this breakdown: "
                f"`python docs/readme_tables.py sweep-bench --rerun --write` fills it in.\n")
    cell = lambda v: f"{v * 1e3:.0f} ms ({v / run_s:.1%})"
    out = ["| configuration | head | gaps | tail | row back (median / slowest) | "
           "engine CPU | worker CPU | steals | transfers | points per worker |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for name in ("local", "external"):
        m = summary[name]
        split = ", ".join("+".join(map(str, p)) for p in m["points_per_worker"])
        out.append(f"| {name} | {cell(m['head_per_point_s'])} | {cell(m['gaps_per_point_s'])} | "
                   f"{cell(m['tail_per_point_s'])} | {m['row_back_s'] * 1e3:.0f} / "
                   f"{m['row_back_max_s'] * 1e3:.0f} ms | {cell(m['engine_cpu_per_point_s'])} | "
                   f"{m['worker_cpu_per_point_s']:.3f} s | {m['steals']:g} | "
                   f"{m['transfers']:g} | {split} |")
    sched = ", ".join(f"{name} {cell(summary[name]['scheduling_per_point_s'])}"
                      for name in ("local", "external"))
    return ("\n".join(out) + "\n\nScheduling and shipping per point (head + gaps; target: "
            f"under 5 % of a run): {sched}.\n")


def prose(summary) -> str:
    """The README's reading of a bench_sweep.json document: the ratios against the target
    and where the time goes."""
    n, target, run_s = summary["workers"], 0.8 * summary["workers"], summary["run_s"]
    lb, la = summary["load_before"], summary["load_after"]

    def spread(name):
        rs = [b["elapsed_s"] / r["elapsed_s"]
              for b, r in zip(summary["runs"]["baseline"], summary["runs"][name])]
        return f"the {len(rs)} repeats from {min(rs):.2f} to {max(rs):.2f}"

    def verdict(name, label):
        r = summary[name]
        meets = "meets the target" if r["ratio"] >= target else "does not meet the target"
        sched = (f", scheduling and shipping (head + gaps) "
                 f"{r['scheduling_per_point_s'] / run_s:.1%}" if "scheduling_per_point_s" in r
                 else "")
        return (f"{label} {meets} ({r['ratio']:.2f} times, {spread(name)}; "
                f"{r['idle_per_point_s'] / run_s:.1%} of a run idle per point{sched}, a task "
                f"round trip {r['roundtrip_s'] / run_s:.2%} of a run)")

    return (f"{summary['repeats']} repeats of {summary['points']} points on "
            f"{summary['cores']} cores, load average before {lb[0]:.2f} {lb[1]:.2f} "
            f"{lb[2]:.2f}, after {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}. The machine itself gives "
            f"{summary['ceiling']['ratio']:.2f} times one process ({n} plain processes); "
            f"against the target of {target:.1f}, the "
            + verdict("external", "external cluster") + " and the "
            + verdict("local", "local default") + ".\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--stop", type=float, help="shorten the runs (default: rigid-30s, 30 s)")
    ap.add_argument("--fmus", help="prebuilt FMUs (default: build/fmus, built on demand)")
    ap.add_argument("--native", action="store_true",
                    help="the native FMUs (build/fmus-native, built on demand)")
    ap.add_argument("--out", help="write DIR/bench_sweep.json (--native: bench_sweep_native.json)")
    args = ap.parse_args(argv)
    from cosim.builders import pyfmu as build
    from cosim.studies.driver import local_client
    from dask.distributed import Client
    if args.native:
        from cosim.builders.native import DEFAULT_OUT, NATIVE_MODELS, build_native
        fmu_dir = Path(args.fmus) if args.fmus else Path(DEFAULT_OUT)
        build_native(list(NATIVE_MODELS), fmu_dir)
    else:
        fmu_dir = Path(args.fmus) if args.fmus else Path(build.DEFAULT_OUT)
        if not args.fmus:
            build.ensure_built(out_dir=fmu_dir)
    study = _study(args.points, args.stop)
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_out_"))
    load0 = os.getloadavg()
    print(f"{args.points} points of rigid-30s{f' to {args.stop:g} s' if args.stop else ''}, "
          f"{args.workers} workers, {args.repeats} repeats, {os.cpu_count()} cores; "
          f"load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}", flush=True)
    res = {"baseline": [], "local": [], "external": [], "ceiling": []}
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    pool = ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_pool_init)
    t = time.perf_counter()
    client = local_client(args.workers)
    local_start = time.perf_counter() - t
    ext = External(args.workers)
    t = time.perf_counter()
    ext_client = Client(ext.address, timeout="30s")
    ext_client.wait_for_workers(args.workers, timeout=120)
    ext_start = time.perf_counter() - t
    try:
        on_dask(study, client, fmu_dir, tmp / "warm", [])       # workers load their FMUs once
        on_dask(study, ext_client, fmu_dir, tmp / "warm-ext", ext.pids)
        baseline(_study(1, 0.1), fmu_dir)                   # this process loads them too
        ceiling(_study(args.workers, 0.1), fmu_dir, args.workers, pool)   # and the pool's
        for r in range(args.repeats):
            wall, walls = baseline(study, fmu_dir)
            res["baseline"].append({"elapsed_s": wall, "point_walls": walls})
            res["local"].append(on_dask(study, client, fmu_dir, tmp / f"l{r}", []))
            res["external"].append(on_dask(study, ext_client, fmu_dir, tmp / f"e{r}", ext.pids))
            res["ceiling"].append(ceiling(study, fmu_dir, args.workers, pool))
            print(f"  repeat {r + 1}: one process {wall:.2f} s, local "
                  f"{res['local'][-1]['elapsed_s']:.2f} s, external "
                  f"{res['external'][-1]['elapsed_s']:.2f} s, {args.workers} plain processes "
                  f"{res['ceiling'][-1]['elapsed_s']:.2f} s", flush=True)
    finally:
        pool.shutdown(cancel_futures=True)
        client.close()
        client.cluster.close()
        ext_client.close()
        ext.close()
    load1 = os.getloadavg()
    med = statistics.median
    base = med(r["elapsed_s"] for r in res["baseline"])
    run_s = med(w for r in res["baseline"] for w in r["point_walls"])
    print(f"\nload average after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; "
          f"cluster start-up: local {local_start:.1f} s, external {ext_start:.1f} s (apart)")
    summary = {"fmus": "native" if args.native else "pythonfmu",
               "points": args.points, "workers": args.workers, "repeats": args.repeats,
               "cores": os.cpu_count(), "load_before": load0, "load_after": load1,
               "baseline_s": base, "run_s": run_s, "local_startup_s": local_start,
               "external_startup_s": ext_start, "runs": res}
    cwall = med(r["elapsed_s"] for r in res["ceiling"])
    summary["ceiling"] = {"elapsed_s": cwall, "ratio": base / cwall,
                          "point_run_s": med(w for r in res["ceiling"] for w in r["point_walls"])}
    for name in ("local", "external"):
        wall = med(r["elapsed_s"] for r in res[name])
        summary[name] = {"elapsed_s": wall, "ratio": base / wall,
                         "idle_per_point_s": med(r["idle_per_point_s"] for r in res[name]),
                         "roundtrip_s": med(r["roundtrip_s"] for r in res[name]),
                         "point_run_s": med(w for r in res[name] for w in r["point_walls"])}
        m = summary[name]
        for k in ("head_per_point_s", "gaps_per_point_s", "tail_per_point_s",
                  "engine_cpu_per_point_s", "worker_cpu_per_point_s", "steals", "transfers"):
            m[k] = med(r[k] for r in res[name])
        backs = [v for r in res[name] for v in r["latency_s"].values()]
        m["row_back_s"], m["row_back_max_s"] = med(backs), max(backs)
        m["scheduling_per_point_s"] = m["head_per_point_s"] + m["gaps_per_point_s"]
        m["points_per_worker"] = [r["points_per_worker"] for r in res[name]]
    print("\n" + table(summary))
    print(points_per_second(summary) + "\n")
    print(costs(summary))
    print(prose(summary))
    print(f"\nDask against the plain processes: local {summary['ceiling']['elapsed_s'] / summary['local']['elapsed_s']:.2f}, "
          f"external {summary['ceiling']['elapsed_s'] / summary['external']['elapsed_s']:.2f} "
          f"of their throughput")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        name = "bench_sweep_native.json" if args.native else "bench_sweep.json"
        (out / name).write_text(json.dumps(summary, indent=2) + "\n")
        print(f"wrote {out / name}")
    sys.stdout.flush()
    sys.stderr.flush()
    # this process ran PythonFMU binaries (the baseline): leave without tearing them down
    os._exit(0)


if __name__ == "__main__":
    main()
