"""One point of a study, as a worker runs it: its FMUs from bytes, the run, one row.

:class:`PointTask` is what travels to a worker: the point's resolved scenario (variations
applied, FMUs named as in the scenario), the content hash of each instance's FMU and the
mode. The FMU files travel apart, as bytes in worker plugins (:class:`FmuFile`) that the
scheduler keeps and hands to every worker that joins, a restarted one too; each writes its
FMU to a temporary folder of the worker process (:func:`local_fmu`, once per content hash),
so each worker process unpacks and loads each FMU once (cosim.engine.fmu_host extracts a file
once per process, pythonfmu imports its modules once), however many points it runs. No
shared filesystem and no build folder are needed on the worker. The folder goes when the
worker closes (the plugin's teardown) or its process exits; one left by a killed process is
removed by the next that starts on the host.

:func:`run_point` never raises: a point that cannot be set up, whose run fails or diverges,
or that breaks its bounds is a row with its status and error, like any other.
"""
from __future__ import annotations

import atexit
import dataclasses
import hashlib
import os
import shutil
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

__all__ = ["PointTask", "run_point", "local_fmu", "point_key", "FmuFile", "plugin_name",
           "STATUSES", "FINISHED"]

#: completed: ran to the stop time (check: within [expect]; compare: within the bounds);
#: failed: the run stopped early (an FMU error, a non-finite output, divergence);
#: outside-bounds: ran, but broke [expect] (check) or the fidelity bounds (compare);
#: error: the point could not be set up (or its worker died)
STATUSES = ("completed", "failed", "outside-bounds", "error")
#: statuses a rerun keeps (an error may be passing, e.g. a worker lost: it is run again)
FINISHED = ("completed", "failed", "outside-bounds")


@dataclass(frozen=True)
class PointTask:
    index: int
    key: str                               # hash of the point's inputs (point_key)
    scenario: Any                          # cosim.formats.scenario.Scenario, variations applied
    fmus: Tuple[Tuple[str, str, str], ...]  # (instance, FMU content hash, file name)
    mode: str = "run"                      # run, check, compare
    compare: Tuple[Tuple[str, Any], ...] = ()
    keep_record: bool = False              # return the run itself (per-point files)
    signal_metrics: Tuple[str, ...] = ()   # "max:X", "min:X", "final:X" (cosim.studies.study)


def signal_statistics(result, names) -> Dict[str, Optional[float]]:
    """max, min or final value of a recorded variable over the run (its finite values;
    None if it is not recorded or never finite)."""
    import numpy as np
    out: Dict[str, Optional[float]] = {}
    for name in names:
        stat, _, var = name.partition(":")
        v = None
        if var in result.names and len(result.time):
            col = result.column(var)
            col = col[np.isfinite(col)]
            if col.size:
                v = float({"max": np.max, "min": np.min, "final": lambda c: c[-1]}[stat](col))
        out[name] = v
    return out


def point_key(scenario, mode: str, compare: Mapping, fmu_hashes: Mapping[str, str]) -> str:
    """Hash of everything a point's result depends on: the resolved scenario's content (not
    its file's path), the mode and its options, and the content of each FMU."""
    sc = dataclasses.replace(scenario, source=None)
    text = repr((sc, mode, sorted(compare.items()), sorted(fmu_hashes.items())))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def file_hash(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# ---------------------------------------------------------------------------- worker cache
_CACHE: Dict[str, Path] = {}     # FMU content hash -> its file in this process's folder
_ROOT: Optional[Path] = None
_PREFIX = "cosim-sweep-fmus-"


def _root(worker: Optional[bool] = None) -> Path:
    """This process's folder; `worker`: whether this process is a Dask worker (default:
    whether it is running a task now; a plugin's setup is not)."""
    global _ROOT
    if _ROOT is None or not _ROOT.is_dir():
        _remove_stale()
        _ROOT = Path(tempfile.mkdtemp(prefix=f"{_PREFIX}{os.getpid()}-"))
        atexit.register(_leave, _in_worker() if worker is None else worker)
    return _ROOT


def _remove_stale() -> None:
    """Remove the folders of processes of this host that are gone (a worker killed with
    SIGKILL leaves its folder behind: nothing of it runs to remove it)."""
    for d in Path(tempfile.gettempdir()).glob(f"{_PREFIX}*-*"):
        pid = d.name[len(_PREFIX):].split("-", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except OSError:               # alive, another user's
            pass


def _in_worker() -> bool:
    try:
        from distributed import get_worker
        get_worker()
        return True
    except (ImportError, ValueError):
        return False


def _remove_folders() -> None:
    """This process's FMU files and their unpacked folders."""
    global _ROOT
    from cosim.engine import fmu_host
    if _ROOT is not None:
        shutil.rmtree(_ROOT, ignore_errors=True)
        _ROOT = None
    _CACHE.clear()
    fmu_host._remove_unzipped()


def _leave(worker: bool) -> None:
    """At exit: remove the unpacked FMUs; a worker process then leaves at once. Its
    interpreter would otherwise tear down the PythonFMU binaries it loaded, which can abort
    the process ('free(): corrupted unsorted chunks'; docs/other-tools.md) after all
    its work is done."""
    _remove_folders()
    if worker:
        import sys
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001 - leaving anyway
                pass
        os._exit(0)


def local_fmu(digest: str, name: str, data, worker: Optional[bool] = None) -> Path:
    """This process's copy of the FMU whose content hash is `digest` (written from `data`,
    its bytes, the first time). The file keeps its name, as the model's file name."""
    p = _CACHE.get(digest)
    if p is not None and p.is_file():
        return p
    d = _root(worker) / digest[:16]
    d.mkdir(parents=True, exist_ok=True)
    p = d / name
    tmp = d / f".{name}.part"
    tmp.write_bytes(bytes(data))
    if hashlib.sha256(tmp.read_bytes()).hexdigest() != digest:
        raise RuntimeError(f"{name}: the FMU's bytes do not match their hash {digest[:12]}")
    tmp.replace(p)
    _CACHE[digest] = p
    return p


def plugin_name(digest: str) -> str:
    return f"cosim-fmu-{digest[:20]}"


try:
    from distributed import WorkerPlugin as _WorkerPlugin
except ImportError:  # pragma: no cover - the sweep needs distributed; this module's
    _WorkerPlugin = object   # point_key and run_point do not


class FmuFile(_WorkerPlugin):
    """One FMU of a study on every worker of the cluster, whenever it joins: a worker
    plugin, which the scheduler keeps and hands to each worker that registers (a
    restarted one too), so the FMU does not live only on the workers of the moment.
    setup writes the file to the worker process's folder (once per process, by content
    hash); teardown, when the worker closes (SIGTERM and Ctrl-C too), removes the folder.
    Registered once per cluster (idempotent: a second study with the same FMU adds
    nothing), so each worker process loads each FMU once, however many studies it runs."""

    idempotent = True

    def __init__(self, digest: str, file_name: str, data: bytes):
        self.digest, self.file_name, self.data = digest, file_name, data
        self.name = plugin_name(digest)

    def setup(self, worker=None):
        local_fmu(self.digest, self.file_name, self.data, worker=True)

    def teardown(self, worker=None):
        _remove_folders()


def cached_fmus() -> Dict[str, str]:
    """Hash -> file of the FMUs this process has unpacked (for tests and the benchmark)."""
    return {k: str(v) for k, v in _CACHE.items()}


# ---------------------------------------------------------------------------- one point
def _one_line(text) -> str:
    return " ".join(str(text).split())


def _fmu_path(digest: str, name: str) -> Path:
    p = _CACHE.get(digest)
    if p is None or not p.is_file():
        raise RuntimeError(f"{name}: the FMU (hash {digest[:12]}) is not on this worker: "
                           f"its plugin {plugin_name(digest)} is not registered")
    return p


def _localised(sc, task: PointTask):
    """The scenario with each instance's FMU the worker's own copy (parameters kept)."""
    paths = {inst: str(_fmu_path(h, name)) for inst, h, name in task.fmus}
    insts = tuple(dataclasses.replace(i, fmu=paths.get(i.name, i.fmu)) for i in sc.instances)
    return dataclasses.replace(sc, instances=insts)


def _run(task: PointTask, sc) -> Tuple[str, Optional[str], Dict, Any]:
    from cosim import api
    r = api.run(sc, plot=False)
    result, m, failed = r.result, r.metrics, r.failed
    result.scenario = task.scenario           # the study's names, not the worker's paths
    m = dict(m, t_end=result.t_end, **signal_statistics(result, task.signal_metrics))
    if not result.completed:
        return "failed", _one_line(result.error), m, (result, m, failed)
    if task.mode == "check" and failed:
        return "outside-bounds", "; ".join(_one_line(f) for f in failed), m, (result, m, failed)
    return "completed", None, m, (result, m, failed if task.mode == "check" else None)


def _compare(task: PointTask, sc) -> Tuple[str, Optional[str], Dict, Any]:
    from cosim import api
    from cosim.reference import fidelity
    from cosim.results import metrics as metrics_mod
    opts = dict(task.compare)
    cmp = api.compare(sc, exact=not opts.get("quantised", False),
                      method=opts.get("method", "LSODA"), rtol=opts.get("rtol", 1e-6),
                      atol=opts.get("atol", 1e-9))
    run_sc = fidelity.exact_sensors(task.scenario) if not opts.get("quantised", False) \
        else task.scenario
    cmp.scenario = cmp.cosim.scenario = cmp.reference.scenario = run_sc
    m = dict(metrics_mod.compute(cmp.cosim), t_end=cmp.cosim.t_end,
             **signal_statistics(cmp.cosim, task.signal_metrics))
    for k in ("max_force_difference", "max_position_difference", "max_deflection_difference"):
        m[k] = cmp.window.get(k)
        m[f"whole_run_{k}"] = cmp.whole_run.get(k)
    m["force_bound"] = cmp.bounds["max_force_difference"]
    m["position_bound"] = cmp.bounds["max_position_difference"]
    m["reference_wall_time_s"] = cmp.reference.wall_time_s
    m["reference_rhs_per_step"] = cmp.reference_stats.get("rhs_per_step")
    failures = cmp.failures()
    if not cmp.cosim.completed or not cmp.reference.completed:
        return "failed", "; ".join(_one_line(f) for f in failures), m, cmp
    if failures:
        return "outside-bounds", "; ".join(_one_line(f) for f in failures), m, cmp
    return "completed", None, m, cmp


def run_point(task: PointTask) -> Dict:
    """Run one point; return its row: index, key, status, error, metrics, wall_time_s,
    worker, and `record` (the RunResult, or the Comparison, when task.keep_record)."""
    t0 = time.perf_counter()
    row: Dict[str, Any] = {"index": task.index, "key": task.key,
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    record = None
    try:
        sc = _localised(task.scenario, task)
        if task.mode == "compare":
            status, error, m, record = _compare(task, sc)
        else:
            status, error, m, record = _run(task, sc)
    except Exception as exc:  # noqa: BLE001 - a point's failure is its row, never the study's
        from cosim.errors import BuildError, FmuError, ScenarioError
        status, m = "error", {}
        if isinstance(exc, (ScenarioError, FmuError, BuildError, ValueError)):
            error = _one_line(exc)
        else:
            error = f"{type(exc).__name__}: {_one_line(exc)}"
    row.update(status=status, error=error, metrics=m,
               wall_time_s=time.perf_counter() - t0)
    if task.keep_record and record is not None:
        row["record"] = record
    return row
