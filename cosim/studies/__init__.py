"""Parameter studies (`cosim sweep`): many points of one scenario, on Dask workers.

- :mod:`cosim.studies.study`: the study file (TOML) and its points (grids, lists, cases,
  seeded random and Latin hypercube samples), :class:`~cosim.studies.study.StudyError`;
- :mod:`cosim.studies.point`: one point on a worker (its FMUs from worker plugins the
  scheduler keeps, written once per process; run, check or compare; one row, never an
  exception);
- :mod:`cosim.studies.driver`: the client: check the scheduler, resolve points one at a
  time, hash, ship, submit a few ahead, collect, resume;
- :mod:`cosim.studies.output`: DIR/NAME.csv, .json, .png and the per-point files.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Dict, Optional, Union

from cosim.studies.study import MAX_POINTS, Study, StudyError, load, loads, resolve, shipped

if TYPE_CHECKING:
    from cosim.studies.driver import SweepOutcome

__all__ = ["sweep", "load_study", "shipped_studies", "Study", "StudyError", "load", "loads",
           "resolve", "shipped"]


def load_study(name_or_path: Union[str, Path, Study]) -> Study:
    """A study from a shipped name (``cosim list``) or a study file (TOML). Raise StudyError."""
    return name_or_path if isinstance(name_or_path, Study) else resolve(str(name_or_path))


def shipped_studies() -> Dict[str, Path]:
    """Name -> file of the studies that ship with the package."""
    return shipped()


def sweep(study: Union[str, Path, Study], out: Union[str, Path] = "results", *,
          workers: Optional[int] = None, scheduler: Optional[str] = None, client=None,
          stop: Optional[float] = None, fmus: Union[str, Path, None] = None,
          fresh: bool = False, progress: bool = False, plot: bool = True,
          points: Optional[bool] = None, timeout: float = 20.0,
          max_points: Optional[int] = MAX_POINTS, native: bool = False,
          on_row: Optional[Callable[[Dict], None]] = None, controller: Optional[str] = None,
          replace=None) -> "SweepOutcome":
    """Run every point of a study on Dask workers and write OUT/NAME.csv (a row per point,
    as they finish), .json and .png. On a new local cluster of `workers` processes (default:
    one per core), on the cluster of the scheduler at `scheduler`, or on `client`. A rerun
    resumes: points whose inputs did not change keep their rows, unless `fresh`. `stop`:
    every point's stop time (a shortened study); `points`: also write each point's CSV and
    JSON (a kept point without them runs again); `native`: the FMUs' C builds;
    `controller`, `replace`: FMUs swapped in for every point, as cosim.run takes them (a
    point's key holds its FMUs' hashes: a rerun with another controller runs again).

    The scheduler address is checked first: an error (OSError) within `timeout` seconds
    if no Dask scheduler answers there, at once if the connection is refused. A study of
    more than `max_points` points (None: no limit) is refused with its count. A point
    whose worker dies runs again on another or a restarted worker, a bounded number of
    times, before it is an error row. Ctrl-C and SIGTERM keep every finished row
    (``outcome.interrupted``), so does a lost scheduler (``outcome.scheduler_lost``, its
    address). Raise StudyError, or OSError for the scheduler."""
    from cosim.studies import driver
    swaps = {"replace": replace, "controller": controller} if replace or controller else None
    return driver.run_study(load_study(study), Path(out), client=client, workers=workers,
                            scheduler=scheduler, stop=stop, fmu_dir=fmus, fresh=fresh,
                            progress=progress, plot=plot, write_points=points, on_row=on_row,
                            timeout=timeout, max_points=max_points, native=native,
                            replace=swaps)
