"""Parameter studies (`cosim sweep`): many points of one scenario, on Dask workers.

- :mod:`cosim.studies.study`: the study file (TOML) and its points (grids, lists, cases,
  seeded random and Latin hypercube samples), :class:`~cosim.studies.study.StudyError`;
- :mod:`cosim.studies.point`: one point on a worker (its FMUs from bytes, cached per process;
  run, check or compare; one row, never an exception);
- :mod:`cosim.studies.driver`: the client: resolve, hash, ship, submit, collect, resume;
- :mod:`cosim.studies.output`: DIR/NAME.csv, .json, .png and the per-point files.
"""
from cosim.studies.study import Study, StudyError, load, loads, resolve  # noqa: F401
