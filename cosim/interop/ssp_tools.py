"""Run an SSP archive in another tool, unchanged: libcosim (libcosimpy), Ecos (ecospy) or
FMPy's SSP runner; or the one-FMU export (``cosim export --fmu``) in libcosim or FMPy's
``simulate_fmu``.

    python -m cosim.interop.ssp_tools libcosim|ecos|fmpy FILE.ssp OUT.npz [--stop T]
                                [--no-parameter-set]
    python -m cosim.interop.ssp_tools libcosim-fmu|fmpy-fmu FILE.fmu OUT.npz [--stop T]
    python -m cosim.interop.ssp_tools cosim NAME|FILE.toml|FILE.ssp OUT.npz [--stop T]
                                [--algorithm A] [--fmus DIR] [--set INSTANCE.PARAM=VALUE ...]

Writes OUT.npz with `time` and one array per recorded `instance.variable` (every Real
output), the values at the end of each step, t = h, 2h, ... (neither tool exposes the
initial exchange the way cosim's row 0 does), and `_completed`, `_error`, `_wall_time_s`.
The `cosim` tool writes the same from this project's master (every Real output recorded),
at full precision, as the yardstick for the other two.
The one FMU's columns are its outputs under their own names (``plant.tip_x``): libcosim's
at every step of the FMU's default experiment (t = h, 2h, ...), FMPy's as ``simulate_fmu``
gives them with no option but the stop time (its output interval, which FMPy coarsens to at
most about 1000 rows, from t = 0).
The process then leaves with os._exit: a process that loaded PythonFMU binaries can abort
in dlclose at exit, and the results file is what the caller reads.

libcosim reads everything from the archive's default SSD (FMUs, connections, parameter set,
start and stop, the step from the osp:FixedStepAlgorithm annotation). Ecos (``ecospy``)
reads the FMUs, the connections and the parameter sets, and is given what it does not read
as a user gives it: the step (its constructor's ``step_size``), the stop (``step``), and
the name of the parameter set (``init(parameter_set=PARAMETER_SET)``: Ecos applies a set
only when named; ``--no-parameter-set`` runs it without, as a plain run does). It records
``instance::variable`` through ``get_real`` after every step. FMPy's ``simulate_ssp``
ignores the parameter bindings and the default experiment (a limitation of FMPy 0.3): the
parameter set is read from the archive here and passed, with the times, explicitly
(:func:`fmpy_parameter_set`). FMPy's runner also starts every connector at 0.0 and labels
each row with the time at the start of its step; the row is shifted by one step here.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import traceback
import zipfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple
from xml.etree import ElementTree as ET

import numpy as np

from cosim.formats.ssp import NS, OSP_ANNOTATION, PARAMETER_SET, SSD_NAME

__all__ = ["run_libcosim", "run_ecos", "run_fmpy", "run_cosim", "run_fmu_libcosim", "run_fmu_fmpy",
           "fmu_experiment", "max_difference", "as_result",
           "fmpy_parameter_set", "experiment", "run_in_subprocess"]


def experiment(ssp: Path) -> Tuple[float, float, float]:
    """(start, stop, step) of the archive's DefaultExperiment and osp annotation."""
    root = ET.fromstring(zipfile.ZipFile(ssp).read(SSD_NAME))
    de = root.find(f"{{{NS['ssd']}}}DefaultExperiment")
    start, stop, step = 0.0, 1.0, None
    if de is not None:
        start = float(de.get("startTime", 0.0))
        stop = float(de.get("stopTime", 1.0))
        for an in de.iter(f"{{{NS['ssc']}}}Annotation"):
            if an.get("type") == OSP_ANNOTATION:
                fs = an.find(f"{{{NS['osp']}}}Algorithm/{{{NS['osp']}}}FixedStepAlgorithm")
                if fs is not None:
                    step = float(fs.get("baseStepSize"))
    return start, stop, step if step is not None else 0.002


def run_libcosim(ssp: Path, stop: Optional[float] = None) -> Dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    start, stop_ssd, step = experiment(ssp)
    stop = stop_ssd if stop is None else stop
    n = int(round((stop - start) / step))
    ex = CosimExecution.from_ssp_file(str(ssp))   # the step from the archive's annotation
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    real = CosimVariableType.REAL.value
    out_c = CosimVariableCausality.OUTPUT.value
    slaves = []   # (index, [vr], [key])
    for info in ex.slave_infos():
        vrs, keys = [], []
        for v in ex.slave_variables(info.index):
            if v.type == real and v.causality == out_c:
                vrs.append(v.reference)
                keys.append(f"{info.name.decode()}.{v.name.decode()}")
        slaves.append((info.index, vrs, keys))
    return _step_libcosim(ex, obs, slaves, start, step, n)


def real_outputs(ssp: Path) -> List[str]:
    """``instance.variable`` of every Real output of the archive's components, read from
    the model descriptions of the FMUs it holds."""
    import tempfile
    from fmpy import read_model_description
    root = ET.fromstring(zipfile.ZipFile(ssp).read(SSD_NAME))
    keys = []
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-") as tmp, zipfile.ZipFile(ssp) as z:
        for comp in root.iter(f"{{{NS['ssd']}}}Component"):
            md = read_model_description(z.extract(comp.get("source"), tmp), validate=False)
            keys += [f"{comp.get('name')}.{v.name}" for v in md.modelVariables
                     if v.causality == "output" and v.type in ("Real", "Float64")]
    return keys


def run_ecos(ssp: Path, stop: Optional[float] = None,
             parameter_set: Optional[str] = PARAMETER_SET) -> Dict[str, np.ndarray]:
    """The archive in Ecos (ecospy), given the step and `parameter_set` (None: none, as a
    plain ``init()``)."""
    from ecospy import EcosSimulation
    start, stop_ssd, step = experiment(ssp)
    stop = stop_ssd if stop is None else stop
    n = int(round((stop - start) / step))
    keys = real_outputs(ssp)
    cols = {k: np.full(n, np.nan) for k in keys}
    ids = [k.replace(".", "::", 1) for k in keys]   # Ecos names a variable instance::name
    done, error = 0, ""
    sim = EcosSimulation(ssp_path=str(ssp), step_size=step)
    try:
        sim.init(start_time=start, parameter_set=parameter_set)
        get = sim.get_real
        for k in range(n):
            sim.step(1)
            for key, ident in zip(keys, ids):
                cols[key][k] = get(ident)
            done = k + 1
        sim.terminate()
    except Exception as exc:  # noqa: BLE001 - ecospy raises plain exceptions
        error = f"step {done + 1}: {exc}"
    finally:
        sim.free()   # every instance freed before the process exits (PythonFMU's dlclose)
    cols["time"] = start + step * np.arange(1, n + 1)
    cols["_completed"] = np.array(done == n and not error)
    cols["_error"] = np.array(error)
    return cols


def _step_libcosim(ex, obs, slaves, start: float, step: float, n: int) -> Dict[str, np.ndarray]:
    """Step libcosim's execution `ex` n times, recording `slaves` ((index, [vr], [key]))
    through its last-value observer `obs` after each step."""
    cols = {k: np.full(n, np.nan) for _, _, ks in slaves for k in ks}
    done, error = 0, ""
    for k in range(n):
        if not ex.step(1):
            from libcosimpy._internal import get_last_error_message
            error = f"step {k + 1} failed: {get_last_error_message()}"
            break
        for index, vrs, keys in slaves:
            for key, value in zip(keys, obs.last_real_values(index, vrs)):
                cols[key][k] = value
        done = k + 1
    cols["time"] = start + step * np.arange(1, n + 1)
    cols["_completed"] = np.array(done == n)
    cols["_error"] = np.array(error)
    return cols


def fmu_experiment(fmu: Path) -> Tuple[float, float, float]:
    """(start, stop, step) of the FMU's DefaultExperiment."""
    from fmpy import read_model_description
    de = read_model_description(str(fmu)).defaultExperiment
    return (float(de.startTime or 0.0), float(de.stopTime or 1.0),
            float(de.stepSize or 0.002))


def run_fmu_libcosim(fmu: Path, stop: Optional[float] = None) -> Dict[str, np.ndarray]:
    """The one FMU alone in libcosim, stepped at its default experiment's step."""
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    start, stop_md, step = fmu_experiment(fmu)
    stop = stop_md if stop is None else stop
    n = int(round((stop - start) / step))
    ex = CosimExecution.from_step_size(int(round(step * 1e9)))
    index = ex.add_local_slave(CosimLocalSlave(str(Path(fmu).resolve()), "system"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    real, out_c = CosimVariableType.REAL.value, CosimVariableCausality.OUTPUT.value
    vrs, keys = [], []
    for v in ex.slave_variables(index):
        if v.type == real and v.causality == out_c:
            vrs.append(v.reference)
            keys.append(v.name.decode())
    return _step_libcosim(ex, obs, [(index, vrs, keys)], start, step, n)


def run_fmu_fmpy(fmu: Path, stop: Optional[float] = None) -> Dict[str, np.ndarray]:
    """The one FMU in FMPy's simulate_fmu with no option but the stop time."""
    from fmpy import simulate_fmu
    stop = fmu_experiment(fmu)[1] if stop is None else stop
    res = simulate_fmu(str(fmu), stop_time=stop)
    cols = {name: np.asarray(res[name], dtype=float) for name in res.dtype.names
            if name != "time"}
    cols["time"] = np.asarray(res["time"], dtype=float)
    done = len(res) > 0 and abs(res["time"][-1] - stop) < 1e-9 * max(1.0, abs(stop))
    cols["_completed"] = np.array(bool(done))
    cols["_error"] = np.array("" if done else f"stopped at {res['time'][-1] if len(res) else 0}")
    return cols


def run_cosim(scenario: str, stop: Optional[float] = None, algorithm: Optional[str] = None,
              fmu_dir: Optional[Path] = None, sets: Sequence[str] = ()) -> Dict[str, np.ndarray]:
    import dataclasses

    from cosim.engine.master import run_system
    from cosim.api import load
    from cosim.formats.scenario import parse_assignment
    from cosim.engine.system import build_system, default_record
    sc = load(scenario)
    if sets:
        sc = sc.with_parameters(dict(parse_assignment(a) for a in sets))
    changes = {k: v for k, v in (("stop", stop), ("algorithm", algorithm)) if v is not None}
    if changes:
        sc = sc.with_simulation(**changes)
    # every Real output, not only the scenario's record (the other tools record them all)
    system = build_system(sc, fmu_dir=fmu_dir)
    sc = dataclasses.replace(sc, record=tuple(default_record(sc, system.fmus)),
                             metrics=dataclasses.replace(sc.metrics, explicit=()))
    result = run_system(build_system(sc, fmu_dir=fmu_dir))
    cols = {k: result.data[1:, i] for i, k in enumerate(result.names)}
    cols["time"] = result.time[1:]
    cols["_completed"] = np.array(result.completed)
    cols["_error"] = np.array(result.error or "")
    return cols


def fmpy_parameter_set(ssp: Path):
    """The archive's parameter sets as the one FMPy's simulate_ssp takes: names prefixed
    with the component, values typed (FMPy's reader keeps them as strings)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
    convert = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1"),
               "String": str}
    params = []
    for c in read_ssd(str(ssp)).system.elements:
        for binding in c.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    params.append(Parameter(name=f"{c.name}.{p.name}", type=p.type,
                                            value=convert[p.type](p.value)))
    return ParameterSet(name="parameters", parameters=params)


def run_fmpy(ssp: Path, stop: Optional[float] = None,
             parameter_set: bool = True) -> Dict[str, np.ndarray]:
    """The archive in FMPy's simulate_ssp, given the step, the stop and (unless not
    `parameter_set`) the archive's parameter sets (:func:`fmpy_parameter_set`)."""
    import fmpy.fmi1
    import fmpy.ssp.simulation as runner
    from fmpy.ssp.simulation import simulate_ssp
    # never unload a PythonFMU binary (see tests/conftest.py); the process ends with _exit
    fmpy.fmi1._FMU.freeLibrary = lambda self: None
    start, stop_ssd, step = experiment(ssp)
    stop = stop_ssd if stop is None else stop
    n = int(round((stop - start) / step))
    # simulate_ssp keeps no rows of a run that fails: note where each step is, to say so
    where = {"t": start, "component": ""}
    do_step = runner.do_step

    def noted(component, t, h):
        where.update(t=t, component=component.name)
        do_step(component, t, h)

    runner.do_step = noted
    try:
        # FMPy steps while t < stop with t summed: stop half a step early to get n steps
        res = simulate_ssp(str(ssp), start_time=start, stop_time=start + (n - 0.5) * step,
                           step_size=step,
                           parameter_set=fmpy_parameter_set(ssp) if parameter_set else None)
    except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions
        return {"time": np.empty(0), "_completed": np.array(False),
                "_error": np.array(f"the step from t = {where['t']:.4g} s: "
                                   f"{where['component']}: {exc}")}
    finally:
        runner.do_step = do_step
    cols = {name: np.asarray(res[name], dtype=float) for name in res.dtype.names
            if name != "time"}
    cols["time"] = np.asarray(res["time"]) + step   # values at the end of each row's step
    cols["_completed"] = np.array(len(res) == n)
    cols["_error"] = np.array("" if len(res) == n else f"{len(res)} of {n} steps")
    return cols


def run_in_subprocess(tool: str, ssp, out: Path, stop: Optional[float] = None,
                      timeout: float = 900, algorithm: Optional[str] = None,
                      fmu_dir: Optional[Path] = None, sets: Sequence[str] = (),
                      parameter_set: bool = True) -> Dict[str, np.ndarray]:
    """Run `tool` on `ssp` in a fresh interpreter (this module as a script) and load its
    results; raise RuntimeError with the driver's last output line if it wrote none."""
    import subprocess
    cmd = [sys.executable, "-m", "cosim.interop.ssp_tools", tool, str(ssp), str(out)]
    if stop is not None:
        cmd += ["--stop", repr(stop)]
    if algorithm is not None:
        cmd += ["--algorithm", algorithm]
    if fmu_dir is not None:
        cmd += ["--fmus", str(fmu_dir)]
    for a in sets:
        cmd += ["--set", a]
    if not parameter_set:
        cmd += ["--no-parameter-set"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if not Path(out).is_file():
        tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or [f"exit status {p.returncode}"]
        raise RuntimeError(f"{tool} on {ssp}: {tail[0]}")
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def max_difference(a: Dict[str, np.ndarray], b: Dict[str, np.ndarray],
                   until: Optional[float] = None) -> Tuple[float, str, float]:
    """(max |a - b|, the variable, the time) over the variables and rows both have, up to
    `until` [s]; rows are matched by time."""
    n = min(len(a["time"]), len(b["time"]))
    if not np.allclose(a["time"][:n], b["time"][:n], rtol=0, atol=1e-9):
        raise ValueError("the two runs' time points differ")
    rows = np.arange(n) if until is None else np.flatnonzero(a["time"][:n] <= until + 1e-12)
    worst = (0.0, "", float("nan"))
    for key in a:
        if key.startswith("_") or key == "time" or key not in b or not len(rows):
            continue
        d = np.abs(a[key][rows] - b[key][rows])
        i = int(np.nanargmax(d)) if np.isfinite(d).any() else 0
        if not np.isfinite(d).all():
            return (float("inf"), key, float(a["time"][rows][np.flatnonzero(~np.isfinite(d))[0]]))
        if d[i] > worst[0]:
            worst = (float(d[i]), key, float(a["time"][rows][i]))
    return worst


def as_result(sc, cols: Dict[str, np.ndarray]):
    """A tool's columns as a cosim.engine.result.RunResult of scenario `sc` (up to its last finite
    row), so that cosim.results.metrics scores it as cosim scores its own runs."""
    from cosim.engine.result import RunResult
    names = [k for k in cols if not k.startswith("_") and k != "time"]
    t = cols["time"]
    data = np.column_stack([cols[k] for k in names]) if names else np.empty((len(t), 0))
    finite = np.isfinite(data).all(axis=1)
    last = int(np.flatnonzero(finite)[-1]) if finite.any() else -1
    return RunResult(scenario=sc, names=names, units=[None] * len(names), time=t[:last + 1],
                     data=data[:last + 1],
                     status="completed" if bool(cols["_completed"]) else "failed",
                     error=str(cols["_error"]) or None,
                     t_end=float(t[last]) if last >= 0 else sc.simulation.start,
                     wall_time_s=float(cols.get("_wall_time_s", np.nan)), setup_time_s=0.0,
                     order=[], algorithm="jacobi", coupling="local-impedance")


def main(argv: Optional[List[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m cosim.interop.ssp_tools")
    ap.add_argument("tool", choices=("libcosim", "ecos", "fmpy", "cosim", "libcosim-fmu",
                                     "fmpy-fmu"))
    ap.add_argument("ssp", help="the .ssp (for cosim: also a scenario name or .toml; for "
                                "*-fmu: the one-FMU export)")
    ap.add_argument("out", type=Path)
    ap.add_argument("--stop", type=float)
    ap.add_argument("--algorithm", help="cosim only: the master algorithm")
    ap.add_argument("--fmus", type=Path, help="cosim only: prebuilt project FMUs")
    ap.add_argument("--set", action="append", default=[], metavar="INSTANCE.PARAM=VALUE",
                    help="cosim only: a parameter, as cosim run --set")
    ap.add_argument("--no-parameter-set", action="store_true",
                    help=f"ecos: init() without parameter_set={PARAMETER_SET!r}; fmpy: "
                         "simulate_ssp without parameter_set: as a plain run")
    args = ap.parse_args(argv)
    status = 0
    try:
        t0 = time.perf_counter()
        if args.tool == "cosim":
            cols = run_cosim(args.ssp, args.stop, args.algorithm, args.fmus, args.set)
        elif args.tool == "ecos":
            cols = run_ecos(Path(args.ssp), args.stop,
                            None if args.no_parameter_set else PARAMETER_SET)
        elif args.tool.endswith("-fmu"):
            run = run_fmu_libcosim if args.tool == "libcosim-fmu" else run_fmu_fmpy
            cols = run(Path(args.ssp), args.stop)
        elif args.tool == "fmpy":
            cols = run_fmpy(Path(args.ssp), args.stop, not args.no_parameter_set)
        else:
            cols = run_libcosim(Path(args.ssp), args.stop)
        cols["_wall_time_s"] = np.array(time.perf_counter() - t0)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(args.out.name + ".part.npz")
        np.savez(tmp, **cols)
        tmp.replace(args.out)
    except BaseException:  # noqa: BLE001 - report, then leave without running exit handlers
        traceback.print_exc()
        status = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    main()
