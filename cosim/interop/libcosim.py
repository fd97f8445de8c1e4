"""Run a scenario's system in libcosim, a master this project did not write.

The FMUs are the product; ``cosim`` is one importer of many. libcosim (the Open Simulation
Platform's co-simulation library, through its Python binding ``libcosimpy``) steps with its
fixed-step algorithm: every FMU steps, then the outputs are carried to the inputs (Jacobi),
in whatever order its thread pool runs them. :func:`run_libcosim` hands libcosim exactly
what a scenario's checked :class:`cosim.engine.system.System` holds (the FMU files, the parameters
and constant inputs as initial values, every connection) and records the same variables at
every communication point, so its :class:`cosim.engine.result.RunResult` is scored, written and
compared like a ``cosim`` run. Nothing here reaches into an FMU: libcosim loads them itself.

Use it from the command line (results as ``cosim run`` writes them)::

    python -m cosim.interop.libcosim rigid-30s --out results/libcosim/

The process leaves with ``os._exit`` once its files are written: a process that loaded
PythonFMU binaries can abort while the interpreter tears down, after all the work is done.
"""
from __future__ import annotations

import math
import time
from typing import Dict, List, Optional, Tuple

import numpy as np

__all__ = ["LibcosimError", "run_libcosim", "available"]

NS = 1_000_000_000  # libcosim counts time in integer nanoseconds


class LibcosimError(RuntimeError):
    """libcosim refused the system (loading an FMU, a connection, an initial value)."""


def available() -> Optional[str]:
    """None if libcosimpy can be imported, else why not (one line)."""
    try:
        import libcosimpy.CosimExecution  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - an ImportError or a missing shared library
        return f"libcosimpy is not usable: {exc}"
    return None


def _last_error() -> str:
    from libcosimpy._internal import get_last_error_message
    try:
        return get_last_error_message() or "no message"
    except Exception:  # noqa: BLE001
        return "no message"


def _ns(seconds: float) -> int:
    return int(round(seconds * NS))


def run_libcosim(system, progress: bool = False):
    """Run `system` (cosim.engine.system.System) to its stop time in libcosim; a RunResult.

    A step libcosim reports as failed ends the run with status "failed", libcosim's last
    error message and the rows up to the last completed step (as a failed ``cosim`` run)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from cosim.engine.result import RunResult

    sc = system.scenario
    sim = sc.simulation
    t_setup = time.perf_counter()
    if abs(sim.start) > 0.0:
        raise LibcosimError(f"{sc.where}: simulation.start = {sim.start:g} s: this runner "
                            "starts libcosim at t = 0")
    log_output_level(CosimLogLevel.WARNING)  # its default prints every XML element it parses
    ex = CosimExecution.from_step_size(_ns(sim.step))
    index: Dict[str, int] = {}
    for name in system.order:
        fmu = system.fmus[name]
        i = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu.path), instance_name=name))
        if i is None or i < 0:
            raise LibcosimError(f"libcosim cannot load {fmu.path} as {name}: {_last_error()}")
        index[name] = i

    setters = {"Real": (ex.real_initial_value, float), "Integer": (ex.integer_initial_value, int),
               "Enumeration": (ex.integer_initial_value, int),
               "Boolean": (ex.boolean_initial_value, bool),
               "String": (ex.string_initial_value, str)}
    values = [pv for ps in system.parameters.values() for pv in ps]
    values += [pv for ps in system.constants.values() for pv in ps]
    for port, value in values:
        setter, cast = setters[port.type]
        if not setter(index[port.instance], port.variable.valueReference, cast(value)):
            raise LibcosimError(f"libcosim refused {port.key} = {value!r}: {_last_error()}")

    connect = {"Real": ex.connect_real_variables, "Integer": ex.connect_integer_variables,
               "Boolean": ex.connect_boolean_variables}
    for c in system.connections:
        rc = connect[c.source.type](index[c.source.instance], c.source.variable.valueReference,
                                    index[c.target.instance], c.target.variable.valueReference)
        if rc != 0:  # libcosimpy's connect_* return the C status: 0 is success
            raise LibcosimError(f"libcosim refused the connection {c}: {_last_error()}")

    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    # the recorded variables, grouped per instance and type for one read each per step
    groups: List[Tuple[int, str, List[int], List[int]]] = []
    by: Dict[Tuple[str, str], Tuple[List[int], List[int]]] = {}
    for col, p in enumerate(system.record):
        t = "Integer" if p.type == "Enumeration" else p.type
        vr, cols = by.setdefault((p.instance, t), ([], []))
        vr.append(p.variable.valueReference)
        cols.append(col)
    readers = {"Real": observer.last_real_values, "Integer": observer.last_integer_values,
               "Boolean": observer.last_boolean_values}
    for (inst, t), (vr, cols) in by.items():
        groups.append((index[inst], t, vr, cols))

    n_steps = sim.n_steps
    data = np.full((n_steps + 1, len(system.record)), np.nan)

    def record(row):
        for i, t, vr, cols in groups:
            data[row, cols] = np.asarray(readers[t](i, vr), dtype=float)

    # libcosim initialises the FMUs inside its first step call and offers no way to read
    # the initial exchange before it: the record starts at the first communication point
    # after the start (row 0, the start, stays out of the result)
    error: Optional[str] = None
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_steps, unit="step", leave=False, disable=None,
                   desc=f"{sc.name} (libcosim)")
    setup_s = time.perf_counter() - t_setup
    k_done = 0
    t0 = time.perf_counter()
    try:
        for k in range(n_steps):
            if not ex.step(1):
                error = (f"libcosim: step {k + 1} (t = {sim.start + k * sim.step:.6g} s) "
                         f"failed: {_last_error()}")
                break
            record(k + 1)
            k_done = k + 1
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt:
        error = f"interrupted at t = {sim.start + k_done * sim.step:.6g} s"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    del observer, ex  # free the instances before the caller goes on
    times = sim.start + sim.step * np.arange(n_steps + 1, dtype=float)
    rows = slice(1, k_done + 1)
    status = "completed" if error is None and k_done == n_steps else "failed"
    return RunResult(
        scenario=sc, names=[p.key for p in system.record], units=[p.unit for p in system.record],
        time=times[rows].copy(), data=data[rows].copy(), status=status, error=error,
        t_end=sim.start + k_done * sim.step, wall_time_s=wall, setup_time_s=setup_s,
        order=list(system.order), algorithm="libcosim fixed-step (Jacobi)",
        coupling=sc.simulation.coupling, warnings=list(system.warnings),
        unconnected=list(system.unconnected))


def main(argv=None) -> int:
    """``python -m cosim.interop.libcosim SCENARIO [--out DIR] [--stop T] [--set ...]
    [--environment ...] [--fmus DIR]``: run in libcosim, write DIR/NAME.csv and .json."""
    import argparse
    import sys
    from pathlib import Path

    from cosim import api
    from cosim.results import metrics as metrics_mod
    from cosim.results.files import write_csv, write_json

    class _Parser(argparse.ArgumentParser):
        def error(self, message):  # one line, exit 2, as the cosim command
            self.exit(2, f"{self.prog}: error: {message}\n")

    p = _Parser(prog="python -m cosim.interop.libcosim",
                description="run a scenario in libcosim and write its results")
    p.add_argument("scenario")
    p.add_argument("--out", default="results/libcosim")
    p.add_argument("--stop", type=float)
    p.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAM=VALUE")
    p.add_argument("--environment")
    p.add_argument("--fmus", type=Path)
    args = p.parse_args(argv)
    why = available()
    if why:
        print(f"{p.prog}: error: {why}", file=sys.stderr)
        return 2
    try:
        sc = api.vary(args.scenario, set=args.set, stop=args.stop,
                      environment=args.environment)
        system = api.prepare(sc, fmus=args.fmus)
        result = run_libcosim(system)
    except api.INPUT_ERRORS + (LibcosimError,) as exc:
        print(f"{p.prog}: error: {api.one_line(exc)}", file=sys.stderr)
        return 2
    m = metrics_mod.compute(result)
    failed = metrics_mod.check_expectations(result, m)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(result, out / f"{sc.name}.csv")
    write_json(result, m, out / f"{sc.name}.json", failed_bounds=failed)
    verdict = "PASS" if not failed else "FAIL"
    print(f"{verdict} {sc.name}: {result.status} {result.t_end:g} of {sc.simulation.stop:g} s "
          f"in libcosim ({result.wall_time_s:.2f} s); results in {out}")
    for line in failed:
        print(f"  {line}")
    if result.error:
        print(f"error: {result.error}", file=sys.stderr)
    return 0 if result.completed and not failed else 1


if __name__ == "__main__":
    import os
    import sys
    sys.stdout.flush()
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
