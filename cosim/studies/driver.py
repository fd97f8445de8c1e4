"""Runs a study's points on Dask (dask.distributed): a LocalCluster of worker processes by
default, or an existing cluster given by its scheduler address.

The client side does what needs the project's files: it resolves each point's scenario
(cosim.api.vary), builds or finds the FMUs once, hashes them and the point's inputs
(cosim.studies.point.point_key), and checks the first point's system against the model
descriptions (a misspelled parameter is a usage error, not N failed rows). It does so one
point at a time, submitting a few points per worker ahead, so its memory does not grow
with the study; the study's size is known, and checked, before any point is made. The
FMUs go to the cluster once, as worker plugins the scheduler keeps and hands to every
worker that joins (cosim.studies.point.FmuFile): a worker that dies and is restarted gets
them again, and its points are run again (the scheduler's allowed-failures bounds how
often) before they are error rows. Each point is one task (cosim.studies.point). Rows are
written to DIR/NAME.csv as they come back, so an interrupted study keeps what it
finished; a rerun keeps the rows whose inputs hash the same and runs the rest. A scheduler
address is checked before anything is touched (probe_scheduler), and a scheduler lost
mid-study ends the study at once, its rows kept (SweepOutcome.scheduler_lost).

Workers are processes with one thread each: the FMUs embed Python (pythonfmu), whose
interpreter state and imported model modules are per process.
"""
from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import logging
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from cosim.errors import Terminated  # SIGTERM as Ctrl-C: the study stops the same way
from cosim.formats.scenario import ScenarioError
from cosim.studies import output
from cosim.studies.point import (FINISHED, STATUSES, FmuFile, PointTask, file_hash, point_key,
                                 run_point)
from cosim.studies.study import MAX_POINTS, SIGNAL_METRIC, Point, Study, StudyError

__all__ = ["Prepared", "Preparer", "prepare", "run_study", "SweepOutcome", "local_client",
           "check_address", "probe_scheduler", "SchedulerError", "Terminated"]


@dataclass
class Prepared:
    """A study ready to submit (:func:`prepare`, for a study small enough to hold): one
    PointTask per point (None where the point could not be set up on the client, with its error
    row), and the FMU bytes by content hash."""
    study: Study
    points: Sequence[Point]
    tasks: List[Optional[PointTask]]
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


class Preparer:
    """Resolves a study's points one at a time (see the module docstring), so a study's
    memory does not grow with its points: `tasks()` yields (point, PointTask or None, error),
    and `blobs` gathers the bytes of each FMU file the first time a point names it."""

    def __init__(self, study: Study, *, stop: Optional[float] = None, fmu_dir=None,
                 keep_records: Optional[bool] = None, native: bool = False,
                 replace=None):
        from cosim.api import load, vary
        self.study, self.stop = study, stop
        self.fmu_dir = Path(fmu_dir) if fmu_dir else None
        self.keep = study.write_points if keep_records is None else keep_records
        try:
            base = load(study.scenario)
        except ScenarioError as exc:
            raise StudyError(f"{study.where}: scenario: {' '.join(str(exc).split())}") from None
        try:
            if replace:  # the FMUs swapped in for every point (cosim sweep --controller):
                base = vary(base, **replace)   # {"replace": ..., "controller": ...}
            # the native builds once, for the base (an environment axis still swaps in
            # the PythonFMU environment it names)
            self.base = vary(base, native=True, fmus=self.fmu_dir) if native else base
        except ScenarioError as exc:
            raise StudyError(f"{study.where}: scenario: {' '.join(str(exc).split())}") from None
        self.points = study.points()
        self.files: Dict[str, Path] = {}     # the scenario's fmu value -> file (built once)
        self.hashes: Dict[Path, str] = {}
        self.blobs: Dict[str, Tuple[str, bytes]] = {}
        self.seconds = 0.0
        self._checked = False

    def tasks(self) -> Iterator[Tuple[Point, Optional[PointTask], Optional[str]]]:
        for p in self.points:
            t0 = time.perf_counter()
            out = self._one(p)
            self.seconds += time.perf_counter() - t0
            yield out

    def _one(self, p: Point) -> Tuple[Point, Optional[PointTask], Optional[str]]:
        from cosim.api import vary
        from cosim.engine.system import build_system, resolve_fmu
        study = self.study
        opts, params = _assignments(study, p, self.stop)
        try:
            sc = vary(self.base, set=params, **opts)
            missing = [v for v in study.signals if sc.record is not None and v not in sc.record]
            if missing:
                sc = dataclasses.replace(sc, record=sc.record + tuple(missing))
            fmus = []
            for inst in sc.instances:
                f = self.files.get(inst.fmu)
                if f is None:
                    f = self.files[inst.fmu] = resolve_fmu(sc, inst.name, fmu_dir=self.fmu_dir)
                if f not in self.hashes:
                    self.hashes[f] = file_hash(f)
                    self.blobs[self.hashes[f]] = (f.name, f.read_bytes())
                fmus.append((inst.name, self.hashes[f], f.name))
            if not self._checked:
                local = dataclasses.replace(sc, instances=tuple(
                    dataclasses.replace(i, fmu=str(self.files[i.fmu])) for i in sc.instances))
                build_system(local)          # names, types, units: no binary loaded
                self._checked = True
        except ScenarioError as exc:
            msg = " ".join(str(exc).split())
            if not self._checked:
                where = ", ".join(f"{k} = {v!r}" for k, v in p.values)
                raise StudyError(f"{study.where}: parameters: the first point ({where}) "
                                 f"cannot be set up: {msg}") from None
            return p, None, msg
        key = point_key(sc, study.mode, dict(study.compare), {i: h for i, h, _ in fmus})
        sc = dataclasses.replace(sc, name=f"{study.name}-{p.index:04d}")
        return p, PointTask(p.index, key, sc, tuple(fmus), study.mode, study.compare, self.keep,
                       tuple(m for m in study.metrics if SIGNAL_METRIC.match(m))), None


def prepare(study: Study, *, stop: Optional[float] = None, fmu_dir=None,
            keep_records: Optional[bool] = None, native: bool = False,
            max_points: Optional[int] = MAX_POINTS, replace=None) -> Prepared:
    """Every point of `study` resolved and held (see Preparer, which streams them). `stop`
    overrides every point's stop time (a shortened study). Raises StudyError when the
    first point cannot be set up, or the study has more than `max_points` points."""
    study.check_size(max_points)
    prep = Preparer(study, stop=stop, fmu_dir=fmu_dir, keep_records=keep_records,
                    native=native, replace=replace)
    tasks: List[Optional[PointTask]] = []
    errors: Dict[int, str] = {}
    for p, task, error in prep.tasks():
        tasks.append(task)
        if task is None:
            errors[p.index] = error
    return Prepared(study, prep.points, tasks, errors, prep.blobs, prep.seconds)


# ---------------------------------------------------------------------------- the cluster
class SchedulerError(OSError):
    """The scheduler address is not one, or what answers there is not a Dask scheduler."""


def check_address(address: str) -> Tuple[str, str, int]:
    """(address as Dask writes it, host, port) of a scheduler address (tcp://HOST:PORT,
    HOST:PORT, tls://...); SchedulerError, at once, if it is not one or its host has no
    address."""
    import socket
    from distributed.comm.addressing import parse_address, parse_host_port
    text = str(address).strip()
    try:
        scheme, loc = parse_address(text if "://" in text else f"tcp://{text}")
        host, port = parse_host_port(loc)
        port = int(port)
        if scheme not in ("tcp", "tls") or not host or not 0 < port < 65536:
            raise ValueError
    except (ValueError, TypeError):
        raise SchedulerError(f"scheduler {address!r}: not an address; expected "
                             f"tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786") from None
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise SchedulerError(f"scheduler {address!r}: unknown host {host!r} "
                             f"({exc.strerror})") from None
    return f"{scheme}://{loc}", host, port


def probe_scheduler(address: str, timeout: float = 20.0) -> str:
    """Check that a Dask scheduler answers at `address` within `timeout` seconds: a TCP
    connection (refused: an error at once), Dask's handshake and its identity call, each
    bounded, in a thread of its own (a peer that never answers cannot hold this one).
    Return the normalised address; raise SchedulerError saying what answered instead."""
    import asyncio
    import socket
    import threading
    addr, host, port = check_address(address)
    t0 = time.monotonic()
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except ConnectionRefusedError:
        raise SchedulerError(f"scheduler {addr}: connection refused (nothing listens "
                             f"there)") from None
    except socket.timeout:
        raise SchedulerError(f"scheduler {addr}: no connection within {timeout:g} s") from None
    except OSError as exc:
        raise SchedulerError(f"scheduler {addr}: {exc.strerror or exc}") from None
    left = max(0.5, timeout - (time.monotonic() - t0))
    found: Dict[str, Any] = {}

    async def identity():
        from distributed.comm import connect
        comm = await connect(addr, timeout=left)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    def ask():
        try:
            found["reply"] = asyncio.run(asyncio.wait_for(identity(), left))
        except BaseException as exc:  # noqa: BLE001 - any failure is 'not a scheduler'
            found["error"] = exc

    th = threading.Thread(target=ask, name="cosim-probe-scheduler", daemon=True)
    th.start()
    th.join(left + 1.0)
    reply, exc = found.get("reply"), found.get("error")
    if isinstance(reply, dict) and reply.get("type") == "Scheduler":
        return addr
    if th.is_alive() or isinstance(exc, (asyncio.TimeoutError, TimeoutError)):
        what = f"no Dask answer within {timeout:g} s (is it a Dask scheduler's port?)"
    elif isinstance(reply, dict) and reply.get("type"):
        what = f"a Dask {reply['type']}, not a scheduler"
    elif exc is not None:
        what = (f"not a Dask scheduler: it does not speak Dask's protocol "
                f"({type(exc).__name__})")
    else:
        what = f"not a Dask scheduler (it answered {str(reply)[:60]!r})"
    raise SchedulerError(f"scheduler {addr}: {what}")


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

#: A client's and a scheduler's batched streams keep their last messages for dask's
#: developers (distributed.admin.low-level-log-length, 1000 a stream), payloads included:
#: every point's task, its scenario inside, sent to the scheduler and from there to a
#: worker, so a study's client process (and a local cluster's scheduler, which runs in it)
#: held its last few thousand points. Its system monitor keeps an hour of samples (7200 at
#: 0.5 s) and its servers 10,000 log records, which grow with the study's duration. The
#: sweep reads none of these.
SHORT_LOGS = {"distributed.admin.low-level-log-length": 16,
              "distributed.admin.system-monitor.log-length": 120,
              "distributed.admin.log-length": 100}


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
        with warnings.catch_warnings(), dask.config.set({**QUIET_CLUSTER, **SHORT_LOGS}):
            # its HTTP routes move off a taken port 8787: fine
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            # the nannies keep this configuration for the workers they start, restarts too
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    with dask.config.set(SHORT_LOGS):
        return Client(cluster)


@dataclass
class SweepOutcome:
    """What a study's run did. Its rows are in its CSV (``paths[0]``), not in memory:
    ``rows`` reads them from there when asked, ``iter_rows()`` one at a time."""
    counts: Dict[str, int]               # rows by status
    n_rows: int                          # rows in the CSV (kept and run)
    reused: int                          # rows kept from an earlier run
    ran: int                             # rows run now
    interrupted: bool
    elapsed_s: float
    workers: int
    total: int = 0                       # points in the study
    paths: List[Path] = field(default_factory=list)
    prepare_s: float = 0.0
    scatter_s: float = 0.0               # time spent handing the FMUs to the cluster
    started_at: float = 0.0              # time.time() when the run began
    interrupted_by: Optional[str] = None  # "SIGINT" (Ctrl-C) or "SIGTERM"
    scheduler_lost: Optional[str] = None  # the address of a scheduler lost mid-study

    metrics: Sequence[str] = ()

    def count(self, status: str) -> int:
        return self.counts.get(status, 0)

    def iter_rows(self) -> Iterator[Dict]:
        """Every row, in point order, read from the CSV one at a time."""
        if self.paths:
            yield from output.iter_rows(self.paths[0], self.metrics)

    @property
    def rows(self) -> List[Dict]:
        """Every row, in point order (read from the CSV: a list as long as the study)."""
        return list(self.iter_rows())


@contextlib.contextmanager
def _sigterm_as_interrupt():
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def raise_terminated(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def _quiet_dask(quiet: bool):
    """Dask's own logging off while this process's client runs the study: a lost
    scheduler or worker is said once, by the study, not in tracebacks of the client's."""
    if not quiet:
        yield
        return
    names = ["distributed"] + [n for n in logging.root.manager.loggerDict
                               if n.startswith("distributed.")]
    levels = {n: logging.getLogger(n).level for n in names}
    for n in names:                  # each has its level of its own (dask's logging config)
        logging.getLogger(n).setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for n, level in levels.items():
            logging.getLogger(n).setLevel(level)


def _connect(address: str, timeout: float):
    import dask
    from dask.distributed import Client
    try:
        with dask.config.set(SHORT_LOGS):
            return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"scheduler {address}: {' '.join(str(exc).split())}") from None


def _worker_count(client) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1).get("workers", {}))
    except Exception:  # noqa: BLE001 - a count for the window only
        return 0


def _error_of(exc: BaseException) -> str:
    from distributed.scheduler import KilledWorker
    if isinstance(exc, KilledWorker):
        return (f"worker lost: the point's worker died while running it, "
                f"{exc.allowed_failures + 1} times (the scheduler's allowed-failures, "
                f"{exc.allowed_failures}, retries on other or restarted workers)")
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _number(v) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def checked_row(row: Any, t: PointTask, metrics: Sequence[str]) -> Dict:
    """The row a worker returned for task `t`, or the point's error row saying what was
    wrong with it: a worker (a user's run_point, a plugin, a version mismatch) can hand
    back anything, and the study must go on without a non-number recorded as finished."""
    def bad(why: str) -> Dict:
        return {"index": t.index, "key": t.key, "status": "error",
                "error": f"the worker returned a malformed row: {why}", "metrics": {},
                "wall_time_s": None, "worker": worker}
    worker = ""
    if not isinstance(row, dict):
        return bad(f"{type(row).__name__} {_short(row)} instead of a table of results")
    worker = row.get("worker") if isinstance(row.get("worker"), str) else ""
    status = row.get("status")
    if status not in STATUSES:
        return bad(f"unknown status {_short(status)} (expected one of {', '.join(STATUSES)})")
    m = row.get("metrics")
    if m is None:
        m = {}
    if not isinstance(m, dict):
        return bad(f"metrics is {type(m).__name__} {_short(m)}, not a table")
    for k in metrics:
        if not _number(m.get(k)):
            return bad(f"metric {k} = {_short(m.get(k))} is not a number")
    error = row.get("error")
    wall = row.get("wall_time_s")
    out = dict(row, index=t.index, key=t.key, metrics=m, worker=worker,
               error=None if error is None else str(error).replace("\n", " "),
               wall_time_s=wall if _number(wall) else None)
    return out


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def run_study(study: Study, out_dir, *, client=None, workers: Optional[int] = None,
              scheduler: Optional[str] = None, stop: Optional[float] = None, fmu_dir=None,
              fresh: bool = False, progress: bool = True, plot: bool = True,
              write_points: Optional[bool] = None,
              on_row: Optional[Callable[[Dict], None]] = None, timeout: float = 20.0,
              max_points: Optional[int] = MAX_POINTS, native: bool = False,
              replace=None) -> SweepOutcome:
    """Run `study`, writing DIR/NAME.csv row by row, then DIR/NAME.json and DIR/NAME.png.

    client: an existing dask Client (kept open); else one on `scheduler` (an address,
    checked first: SchedulerError within `timeout` seconds if no Dask scheduler answers)
    or on a new LocalCluster of `workers` processes (closed at the end). fresh: ignore the
    rows of an earlier run (cleared once the cluster is reached). A study of more than
    `max_points` points is refused (StudyError) before anything is made. The points are
    prepared one at a time and at most a few per worker are submitted ahead, so memory
    does not grow with the study. Ctrl-C or SIGTERM stops the study with every finished
    row kept (outcome.interrupted); a lost scheduler too (outcome.scheduler_lost)."""
    from dask.distributed import wait
    from distributed.client import FuturesCancelledError
    total = study.check_size(max_points)
    own = client is None
    address = probe_scheduler(scheduler, timeout) if own and scheduler else None
    out = Path(out_dir)
    keep = study.write_points if write_points is None else write_points
    prep = Preparer(study, stop=stop, fmu_dir=fmu_dir, keep_records=keep, native=native,
                    replace=replace)
    todo = prep.tasks()
    first = next(todo)                        # StudyError: nothing touched yet
    table = output.Table(study, out)
    old = {} if fresh else table.read_previous()   # key -> its CSV line
    reused = ran = 0
    interrupted_by = lost = None
    started_at = time.time()
    t0 = time.perf_counter()
    ship_s = 0.0
    n_workers = 0
    bar = None
    started = False
    pending: Dict[str, PointTask] = {}             # future key -> its task
    futures: Dict[str, Any] = {}
    plugins: set = set()

    def record(row: Dict, point: Point, rec=None) -> None:
        row["metrics"] = {k: (row.get("metrics") or {}).get(k) for k in study.metrics}
        table.append(row, point)
        if rec is not None:
            output.write_point(study, out, point.index, rec)
        if bar is not None:
            bar.set_postfix_str(output.tally(table.counts), refresh=False)
            bar.update(1)
        if on_row is not None:
            on_row(row)

    def collect(fut) -> None:
        nonlocal ran
        t = pending.pop(fut.key)
        futures.pop(fut.key)
        try:
            row = fut.result()
        except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the point's row
            row = {"index": t.index, "key": t.key, "status": "error",
                   "error": _error_of(exc), "metrics": {}, "wall_time_s": None}
        row = checked_row(row, t, study.metrics)
        rec = row.pop("record", None)
        ran += 1
        record(row, prep.points[t.index], rec)

    def lost_scheduler() -> bool:
        return own and address is not None and client.status != "running"

    def wait_some() -> None:
        """Collect the points that finish within half a second; note a lost scheduler."""
        nonlocal lost
        try:
            # on this study's client: dask's wait runs on the default client's loop, which
            # is another client's in a process with two (a notebook's, a benchmark's), where
            # a finished point was then only seen at the timeout (rows 0.25 s late)
            with client.as_current():
                done, _ = wait(list(futures.values()), timeout=0.5,
                               return_when="FIRST_COMPLETED")
        except (TimeoutError, asyncio.TimeoutError):
            done = []
        except FuturesCancelledError:         # a lost scheduler cancels them all
            done = [f for f in futures.values() if f.done()]
        if lost_scheduler():
            lost = address
            return
        for fut in done:
            collect(fut)

    run = uuid.uuid4().hex[:8]
    recount = time.monotonic() + 10.0
    with _quiet_dask(own), _sigterm_as_interrupt():
        try:
            if address is not None:
                client = _connect(address, timeout)
            elif own and fresh:
                client = local_client(workers)
            table.start(prep.points)          # the cluster is reached: the CSV starts
            started = True
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=total, unit="pt", desc=study.name, dynamic_ncols=True)
            for p, task, error in itertools.chain([first], todo):
                if task is None:
                    record(output.error_row(p, error), p)
                    continue
                line = old.get(task.key)
                prev = None if line is None else table.parse_line(line)
                if prev is not None and prev.get("status") in FINISHED and all(
                        _number(v) for v in (prev.get("metrics") or {}).values()) and (
                        not keep or output.has_point_files(study, out, p.index)):
                    reused += 1
                    record(dict(prev, index=p.index, key=task.key, reused=True), p)
                    continue
                if client is None:
                    client = local_client(workers)
                if not n_workers:
                    n_workers = _worker_count(client) or 1
                ts = time.perf_counter()
                for _, h, name in task.fmus:
                    if h not in plugins:
                        client.register_plugin(FmuFile(h, name, prep.blobs[h][1]))
                        plugins.add(h)
                ship_s += time.perf_counter() - ts
                # a key of its own per submission: a point submitted again (a rerun with
                # --fresh on the same cluster) runs again instead of taking a held result
                fut = client.submit(run_point, task, key=f"point-{study.name}-{p.index}-{run}",
                                    pure=False)
                pending[fut.key], futures[fut.key] = task, fut
                # a few points per worker ahead of the workers, no more: the rest are not
                # made yet
                while len(futures) >= max(8, 3 * n_workers) and lost is None:
                    wait_some()
                    if time.monotonic() > recount and lost is None and \
                            client.status == "running":
                        # workers that joined since (an RPC: not at every row)
                        n_workers = max(n_workers, _worker_count(client))
                        recount = time.monotonic() + 10.0
                if lost is not None:
                    break
            while futures and lost is None:
                wait_some()
        except KeyboardInterrupt as exc:
            interrupted_by = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
        finally:
            if bar is not None:
                bar.close()
            if futures and client is not None and lost is None and not own:
                with contextlib.suppress(Exception):
                    client.cancel(list(futures.values()))
            if own and client is not None:
                _close(client, own_cluster=address is None, lost=lost is not None)
    if not started:           # Ctrl-C before the CSV started: nothing written, the caller's
        raise KeyboardInterrupt
    elapsed = time.perf_counter() - t0
    outcome = SweepOutcome(dict(table.counts), table.rows, reused, ran, interrupted_by is not None, elapsed,
                           n_workers, total=total, prepare_s=prep.seconds, scatter_s=ship_s,
                           started_at=started_at, interrupted_by=interrupted_by,
                           scheduler_lost=lost, metrics=tuple(study.metrics))
    outcome.paths = table.finish(prep.points, outcome, plot=plot and study.figure
                                 and interrupted_by is None and lost is None)
    return outcome


def _close(client, own_cluster: bool, lost: bool) -> None:
    cluster = getattr(client, "cluster", None)
    try:
        client.close(timeout=2 if lost else 10)
        if own_cluster and cluster is not None:
            cluster.close()
    except BaseException:  # noqa: BLE001 - closing after Ctrl-C or a lost scheduler
        pass
