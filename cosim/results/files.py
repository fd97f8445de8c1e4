"""Writing a run's results: NAME.csv (the record), NAME.json (metrics and run facts).

CSV: one header line ``time [s],plant.tip_x [m],...`` (instance.variable [unit]; Boolean
values are 0/1, variables without a unit have no brackets), then one row per
communication point, starting with the initial exchange at the start time. A failed run
has the rows up to its last completed step.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Dict, Optional

import numpy as np

from cosim.errors import OutDirError  # noqa: F401 - re-exported

__all__ = ["write_csv", "write_json", "read_csv", "summary", "csv_header", "check_out_dir",
           "fallback_dir", "part_path", "write_whole", "claim"]


def _header(name: str, unit: Optional[str]) -> str:
    return f"{name} [{unit}]" if unit else name


def csv_header(names, units) -> str:
    return ",".join([_header("time", "s")] + [_header(n, u) for n, u in zip(names, units)])


def part_path(path) -> Path:
    """Where `path` is written until it is whole: NAME.part.SUFFIX beside it (the suffix
    kept, so that a reader, or matplotlib choosing a format, still knows what it is)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.part{path.suffix}")


def write_whole(path, write) -> Path:
    """Call ``write(part)`` on :func:`part_path` of `path`, then rename it to `path`: a
    reader never sees half a file, and a failed write (OSError, raised) leaves no file
    of that name behind."""
    import os
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = part_path(path)
    try:
        write(part)
        os.replace(part, path)
    except BaseException:
        try:
            part.unlink()
        except OSError:
            pass
        raise
    return path


def write_csv(result, path) -> Path:
    """The whole record of `result` at once (a run streams its own: cosim.engine.observers.Recorder)."""
    header = csv_header(result.names, result.units)
    table = np.column_stack([result.time, result.data]) if len(result.time) else \
        np.zeros((0, 1 + len(result.names)))
    return write_whole(path, lambda p: np.savetxt(p, table, delimiter=",", header=header,
                                                  comments="", fmt="%.10g"))


def read_csv(path):
    """(names, units, time, data) of a results CSV written by write_csv."""
    path = Path(path)
    with path.open() as f:
        header = f.readline().strip().split(",")
    names, units = [], []
    for h in header:
        name, _, unit = h.partition(" [")
        names.append(name)
        units.append(unit[:-1] if unit else None)
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if table.size == 0:
        table = np.zeros((0, len(names)))
    return names[1:], units[1:], table[:, 0], table[:, 1:]


def check_out_dir(out, option: str = "--out") -> Path:
    """Create the results folder `out` if needed and make sure files can be written in it,
    BEFORE a run starts, so that a bad folder costs no simulated time (OutDirError)."""
    import os
    import tempfile
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutDirError(f"{option} {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutDirError(f"{option} {out}: cannot create the results folder: "
                          f"{exc.strerror or exc}") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".cosim-write-test-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutDirError(f"{option} {out}: cannot write in the results folder: "
                          f"{exc.strerror or exc}") from None
    return out


class claim:
    """The results folder `out`'s lock on the scenario `name` (a hidden ``.NAME.lock``,
    flock'ed), held until :meth:`release` or the end of the ``with`` block; the kernel drops
    it when the process dies, however it dies. A second run of that name into that folder
    gets an OutDirError at once (the bad-input exit status), before it steps.

    The lock file is removed on release, while still locked; so a claimant that opened it
    just before checks, once it holds the lock, that the file it locked is still the one
    of that name (else it was released meanwhile, and it tries again on the new one)."""

    def __init__(self, out, name: str, option: str = "--out"):
        import fcntl
        import os
        self.path = Path(out) / f".{name}.lock"
        self.fd = None
        for _ in range(100):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutDirError(f"{option} {out}: cannot create {self.path.name}: "
                                  f"{exc.strerror or exc}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
                os.close(fd)
                raise OutDirError(f"{option} {out}: another run (process {holder or '?'}) "
                                  f"is writing {name}'s results there; wait for it to end or "
                                  f"give another {option}") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                break
            os.close(fd)  # released and removed between our open and our lock: again
        else:
            raise OutDirError(f"{option} {out}: cannot take the lock {self.path.name}")
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        import os
        if self.fd is not None:
            try:
                os.unlink(self.path)  # still locked: see the class docstring
            except OSError:
                pass  # the folder is gone: nothing to tidy
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def fallback_dir() -> Path:
    """A fresh folder for results that could not be written where asked."""
    import tempfile
    return Path(tempfile.mkdtemp(prefix="cosim-results-"))


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        return _clean(x.item())
    return x


def summary(result, metrics: Dict, failed_bounds=None) -> Dict:
    sc = result.scenario
    sim = sc.simulation
    doc = {
        "scenario": sc.name,
        "source": str(sc.source) if sc.source else None,
        "description": sc.description,
        "status": result.status,
        "error": result.error,
        "t_end": result.t_end,
        "metrics": metrics,
        # the paper's figures only for its experiment as written (no FMU swapped in, no
        # parameter changed); "swapped": instance -> the FMU put in its place
        "paper": {k: v for k, v in sc.paper} if sc.as_written else {},
        "swapped": sc.swapped,
        # the [metrics] roles this run was scored on (cosim compare-runs draws them)
        "signals": {r: k for r, k in sc.metrics.variables().items() if k in result.names},
        "simulation": {"start": sim.start, "stop": sim.stop, "step": sim.step,
                       "algorithm": sim.algorithm, "coupling": sim.coupling},
        "order": result.order,
        "fmus": {i.name: {"fmu": i.fmu, "parameters": dict(i.parameters)} for i in sc.instances},
        "warnings": result.warnings,
        "unconnected_inputs": result.unconnected,
    }
    if failed_bounds is not None:
        doc["expect"] = {"passed": not failed_bounds, "failed": list(failed_bounds)}
    if result.profile is not None:
        doc["profile"] = result.profile
    if getattr(result, "real_time", None) is not None:
        doc["real_time"] = result.real_time
    if getattr(result, "overrides", None):
        doc["overrides"] = result.overrides
    if result.iterations:
        it = np.asarray(result.iterations)
        doc["iterations"] = {"mean": float(it.mean()), "max": int(it.max())}
    return _clean(doc)


def write_json(result, metrics: Dict, path, failed_bounds=None) -> Path:
    text = json.dumps(summary(result, metrics, failed_bounds), indent=2) + "\n"
    return write_whole(path, lambda p: p.write_text(text))
