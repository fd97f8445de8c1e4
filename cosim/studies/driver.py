"""Runs a study's points on Dask (dask.distributed): a LocalCluster of worker processes by
default, or an existing cluster given by its scheduler address.

The client side does what needs the project's files: it resolves each point's scenario
(cosim.api.vary), builds or finds the FMUs once, hashes them and the point's inputs
(cosim.studies.point.point_key), and checks the first point's system against the model
descriptions (a misspelled parameter is a usage error, not N failed rows). The FMUs are
scattered to every worker once, as bytes; each point is one task (cosim.studies.point).
Rows are written to DIR/NAME.csv as they come back, so an interrupted study keeps what it
finished; a rerun keeps the rows whose inputs hash the same and runs the rest.

Workers are processes with one thread each: the FMUs embed Python (pythonfmu), whose
interpreter state and imported model modules are per process.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

from cosim.formats.scenario import ScenarioError
from cosim.studies import output
from cosim.studies.point import FINISHED, Task, file_hash, point_key, run_point
from cosim.studies.study import SIGNAL_METRIC, Point, Study, StudyError

__all__ = ["Prepared", "prepare", "run_study", "SweepOutcome", "local_client"]


@dataclass
class Prepared:
    """A study ready to submit: one Task per point (None where the point could not be set
    up on the client, with its error row), and the FMU bytes by content hash."""
    study: Study
    points: List[Point]
    tasks: List[Optional[Task]]
    errors: Dict[int, str]
    blobs: Dict[str, Tuple[str, bytes]]       # hash -> (file name, bytes)
    seconds: float = 0.0                      # time spent preparing


def _assignments(study: Study, point: Point, stop: Optional[float]):
    a = point.assignments()
    opts = {k: a.pop(k) for k in ("environment", "algorithm", "coupling", "stop") if k in a}
    if stop is not None:
        opts["stop"] = stop
    elif "stop" not in opts and study.stop is not None:
        opts["stop"] = study.stop
    return opts, a


def prepare(study: Study, *, stop: Optional[float] = None, fmu_dir=None,
            keep_records: Optional[bool] = None, native: bool = False) -> Prepared:
    """Resolve every point of `study` (see the module docstring). `stop` overrides every
    point's stop time (a shortened study); `native`: the native builds of the project FMUs
    (as ``cosim run --native``). Raises StudyError when the first point cannot be set
    up."""
    from cosim.api import load, vary
    from cosim.engine.system import build_system, resolve_fmu
    t0 = time.perf_counter()
    base = load(study.scenario)
    points = study.points()
    keep = study.write_points if keep_records is None else keep_records
    files: Dict[str, Path] = {}              # the scenario's fmu value -> file (built once)
    hashes: Dict[Path, str] = {}
    blobs: Dict[str, Tuple[str, bytes]] = {}
    tasks: List[Optional[Task]] = []
    errors: Dict[int, str] = {}
    checked = False
    for p in points:
        opts, params = _assignments(study, p, stop)
        try:
            sc = vary(base, set=params, native=native,
                      fmus=fmu_dir if native else None, **opts)
            missing = [v for v in study.signals if sc.record is not None and v not in sc.record]
            if missing:
                sc = dataclasses.replace(sc, record=sc.record + tuple(missing))
            fmus = []
            for inst in sc.instances:
                f = files.get(inst.fmu)
                if f is None:
                    f = files[inst.fmu] = resolve_fmu(sc, inst.name,
                                                      fmu_dir=Path(fmu_dir) if fmu_dir else None)
                if f not in hashes:
                    hashes[f] = file_hash(f)
                    blobs[hashes[f]] = (f.name, f.read_bytes())
                fmus.append((inst.name, hashes[f], f.name))
            if not checked:
                local = dataclasses.replace(sc, instances=tuple(
                    dataclasses.replace(i, fmu=str(files[i.fmu])) for i in sc.instances))
                build_system(local)          # names, types, units: no binary loaded
                checked = True
        except ScenarioError as exc:
            msg = " ".join(str(exc).split())
            if not checked:
                where = ", ".join(f"{k} = {v!r}" for k, v in p.values)
                raise StudyError(f"{study.where}: parameters: the first point ({where}) "
                                 f"cannot be set up: {msg}") from None
            errors[p.index] = msg
            tasks.append(None)
            continue
        key = point_key(sc, study.mode, dict(study.compare), {i: h for i, h, _ in fmus})
        sc = dataclasses.replace(sc, name=f"{study.name}-{p.index:04d}")
        tasks.append(Task(p.index, key, sc, tuple(fmus), study.mode, study.compare, keep,
                          tuple(m for m in study.metrics if SIGNAL_METRIC.match(m))))
    return Prepared(study, points, tasks, errors, blobs, time.perf_counter() - t0)


#: The local cluster's housekeeping, which runs on the cores the points need. At dask's
#: defaults each worker's statistical profiler samples its threads every 10 ms, every
#: server checks its event loop every 20 ms and the nannies poll memory every 100 ms: an
#: idle 2-worker cluster then takes 0.11 of a core (over 10 s: 0.46 s of CPU in this
#: process, the scheduler's and the nannies', 0.63 s in the workers), against 0.02 with
#: these (0.12 s and 0.11 s). Neither the profile nor the loop checks are read by the sweep;
#: memory is still watched, once a second.
QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.worker.memory.monitor-interval": "1s",
}


def local_client(workers: Optional[int] = None):
    """A Client of a new LocalCluster: `workers` processes (default: one per core), one
    thread each, no dashboard, quiet logs, little housekeeping (QUIET_CLUSTER)."""
    import signal
    import threading
    import warnings
    import dask
    from dask.distributed import Client, LocalCluster
    n = workers or os.cpu_count() or 1
    # The worker processes start with Ctrl-C ignored (a disposition they inherit): it is
    # for this process, which stops the study and closes them; each would otherwise print
    # its own traceback.
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    try:
        with warnings.catch_warnings(), dask.config.set(QUIET_CLUSTER):
            # its HTTP routes move off a taken port 8787: fine
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            # the nannies keep this configuration for the workers they start, restarts too
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster)


@dataclass
class SweepOutcome:
    rows: List[Dict]                     # every point's row, in point order
    reused: int                          # rows kept from an earlier run
    ran: int                             # rows run now
    interrupted: bool
    elapsed_s: float
    workers: int
    total: int = 0                       # points in the study
    paths: List[Path] = field(default_factory=list)
    prepare_s: float = 0.0
    scatter_s: float = 0.0
    started_at: float = 0.0              # time.time() when the run began (after prepare)

    def count(self, status: str) -> int:
        return sum(1 for r in self.rows if r.get("status") == status)


def run_study(study: Study, out_dir, *, client=None, workers: Optional[int] = None,
              scheduler: Optional[str] = None, stop: Optional[float] = None, fmu_dir=None,
              fresh: bool = False, progress: bool = True, plot: bool = True,
              write_points: Optional[bool] = None,
              on_row: Optional[Callable[[Dict], None]] = None,
              native: bool = False) -> SweepOutcome:
    """Run `study`, writing DIR/NAME.csv row by row, then DIR/NAME.json and DIR/NAME.png.

    client: an existing dask Client (kept open); else one on `scheduler` (an address) or on
    a new LocalCluster of `workers` processes (closed at the end). fresh: ignore the rows
    of an earlier run. A KeyboardInterrupt stops the study with every finished row kept
    (outcome.interrupted)."""
    from dask.distributed import Client, as_completed
    out = Path(out_dir)
    prep = prepare(study, stop=stop, fmu_dir=fmu_dir, keep_records=write_points,
                   native=native)
    table = output.Table(study, out)
    old = {} if fresh else table.read_previous()
    rows: Dict[int, Dict] = {}
    todo: List[Task] = []
    for p, task in zip(prep.points, prep.tasks):
        if task is None:
            rows[p.index] = output.error_row(p, prep.errors[p.index])
            continue
        prev = old.get(task.key)
        if prev is not None and prev.get("status") in FINISHED:
            rows[p.index] = dict(prev, index=p.index, key=task.key, reused=True)
        else:
            todo.append(task)
    table.start([rows[i] for i in sorted(rows)], prep.points)
    reused = sum(1 for r in rows.values() if r.get("reused"))

    own = client is None
    started_at = time.time()
    t0 = time.perf_counter()
    scatter_s = 0.0
    n_workers = 0
    interrupted = False
    ran = 0
    bar = None
    try:
        if todo:
            if own:
                client = Client(scheduler, timeout="20s") if scheduler else local_client(workers)
            n_workers = len(client.scheduler_info().get("workers", {})) or 1
            ts = time.perf_counter()
            needed = {h for t in todo for _, h, _ in t.fmus}
            futures_of = {h: client.scatter(prep.blobs[h][1], broadcast=True, hash=False)
                          for h in needed}
            scatter_s = time.perf_counter() - ts
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=len(prep.points), initial=len(rows), unit="pt",
                           desc=study.name, dynamic_ncols=True)
                bar.set_postfix_str(output.tally(rows.values()))
            # a key of its own per submission: a point submitted again (a rerun with
            # --fresh on the same cluster) runs again instead of taking a held result
            run = uuid.uuid4().hex[:8]
            futs = [client.submit(run_point, t, {h: futures_of[h] for _, h, _ in t.fmus},
                                  key=f"point-{study.name}-{t.index}-{run}", pure=False)
                    for t in todo]
            task_of = {f.key: t for f, t in zip(futs, todo)}
            # on this client's loop: as_completed otherwise waits on the loop of the
            # process's default client, the last one made; when that is another client
            # (a second cluster in the same process), a finished point is only seen when
            # that loop next wakes for its own timers, up to seconds later (dask/distributed
            # issue 4357): the local cluster's rows came 0.1-3.8 s late, its last row
            # ending the study that much after its last point
            for fut in as_completed(futs, loop=client.loop):
                t = task_of[fut.key]
                try:
                    row = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the point's row
                    row = {"index": t.index, "key": t.key, "status": "error",
                           "error": f"{type(exc).__name__}: {' '.join(str(exc).split())}",
                           "metrics": {}, "wall_time_s": None}
                record = row.pop("record", None)
                rows[t.index] = row
                ran += 1
                table.append(row, prep.points[t.index])
                if record is not None:
                    output.write_point(study, out, t.index, record)
                if bar is not None:
                    bar.set_postfix_str(output.tally(rows.values()), refresh=False)
                    bar.update(1)
                if on_row is not None:
                    on_row(row)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if own and client is not None:
            cluster = getattr(client, "cluster", None)
            try:
                client.close()
                if cluster is not None and not scheduler:
                    cluster.close()
            except BaseException:  # noqa: BLE001 - closing after Ctrl-C may be interrupted
                pass
    elapsed = time.perf_counter() - t0
    ordered = [rows[i] for i in sorted(rows)]
    outcome = SweepOutcome(ordered, reused, ran, interrupted, elapsed, n_workers,
                           total=len(prep.points), prepare_s=prep.seconds, scatter_s=scatter_s,
                           started_at=started_at)
    outcome.paths = table.finish(ordered, prep.points, outcome,
                                 plot=plot and study.figure and not interrupted)
    return outcome
