"""The public API of cosim: load a scenario, run it, check it, compare it with the reference,
export it, build its FMUs. ``cosim`` re-exports every name here (and ``cosim.sweep`` from
:mod:`cosim.studies`); the command line, the pytest plugin and the sweep's workers are built
on these functions alone.

Every function takes a scenario as a shipped name (``"rigid-30s"``), a path (``.toml`` or
``.ssp``) or a loaded :class:`~cosim.formats.scenario.Scenario`, and the same variations as
the command line: ``set`` (``["controller.kp_f=0.3"]`` or ``{"controller.kp_f": 0.3}``),
``environment``, ``controller`` and ``replace`` (FMUs swapped in: ``replace={"controller":
"MyCtrl.fmu"}``), ``stop``, ``algorithm``, ``coupling``, ``record_interval``, ``fmus`` (a
folder of prebuilt FMUs) and ``native`` (the C builds). Bad input raises one of
:data:`cosim.errors.INPUT_ERRORS`, with a one-line message that names the file and the key;
a run that fails does not raise: its :class:`Run` says why and keeps what it recorded.

Nothing heavy (numpy, FMPy, scipy, matplotlib, dask) is imported until a function needs it.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import (TYPE_CHECKING, Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple,
                    Union)

from cosim import formats
from cosim.errors import INPUT_ERRORS, BuildError, FmuError, OutDirError, ScenarioError
from cosim.formats import scenario as scenario_mod
from cosim.formats.scenario import ALGORITHMS, ENVIRONMENTS, Scenario

if TYPE_CHECKING:
    import numpy as np

    from cosim.engine.result import RunResult
    from cosim.engine.system import System
    from cosim.reference.fidelity import Comparison

__all__ = ["load", "vary", "prepare", "run", "score", "check", "shortened", "compare",
           "compare_runs", "RunsComparison", "export", "build",
           "shipped_scenarios", "fmus", "write_junit",
           "Run", "Check", "Scenario", "ScenarioLike", "ALGORITHMS", "ENVIRONMENTS",
           "ScenarioError", "FmuError", "BuildError", "OutDirError", "INPUT_ERRORS",
           "one_line", "check_out_dir"]

ScenarioLike = Union[str, Path, Scenario]
Sets = Union[Sequence[str], Mapping[str, Any], None]
#: FMUs swapped in: {"controller": "MyCtrl.fmu"} or ["controller=MyCtrl.fmu"]
Replacements = Union[Mapping[str, Union[str, Path]], Sequence[str], None]



def one_line(exc: BaseException) -> str:
    """An input error's message in one line (of a build error, its first line: the build's
    log follows it)."""
    text = str(exc).strip()
    if isinstance(exc, BuildError):
        text = text.splitlines()[0] if text else "build failed"
    return " ".join(text.split()) or type(exc).__name__


# ---------------------------------------------------------------------------- scenarios
def load(name_or_path: Union[str, Path]) -> Scenario:
    """A scenario from a shipped name (``cosim list``), a ``.toml`` file or an ``.ssp``
    archive. Raise ScenarioError naming the file and the key."""
    return formats.load(name_or_path)


def shipped_scenarios() -> Dict[str, Path]:
    """Name -> file of the scenarios that ship with the package."""
    return scenario_mod.shipped()


def vary(sc: ScenarioLike, *, environment: Optional[str] = None, set: Sets = None,
         stop: Optional[float] = None, algorithm: Optional[str] = None,
         coupling: Optional[str] = None, record_interval: Optional[float] = None,
         native: bool = False, fmus: Union[str, Path, None] = None,
         controller: Optional[str] = None, replace: Replacements = None) -> Scenario:
    """The scenario with the command line's variations applied, in this order: the FMUs
    swapped in (`replace`, instance -> a .fmu path or a project model identifier, as
    ``{"controller": "MyCtrl.fmu"}`` or ``["controller=MyCtrl.fmu"]``; `controller` is
    ``replace={"controller": ...}``; `environment` also takes rigid, deformable,
    nonuniform), whose parameters go with the FMU they replace; the parameters of `set`
    (``"instance.param=value"`` strings, or a mapping of typed values), the simulation
    (a shorter stop clips the error window to it), the record interval, and the native
    builds. A relative FMU path here is relative to the current folder (in a scenario
    file, to the file's folder). Raise ScenarioError."""
    sc = sc if isinstance(sc, Scenario) else load(sc)
    for name, fmu, option in _replacements(replace, controller):
        if name not in {i.name for i in sc.instances}:
            _no_instance(sc, name, option)
        sc = sc.with_fmu(name, _swap_target(fmu, option), option)
    if environment is not None:
        env = str(environment)
        if env in ENVIRONMENTS:
            sc = sc.with_fmu("environment", ENVIRONMENTS[env], f"--environment {env}")
        elif env.endswith(".fmu") or "/" in env:
            p = Path(env).expanduser().resolve()
            from cosim.formats.archives import file_problem
            problem = file_problem(p)
            if problem:
                raise ScenarioError(f"command line: --environment {env}: FMU file {p} {problem}")
            sc = sc.with_fmu("environment", str(p), f"--environment {env}")
        else:
            raise ScenarioError(f"command line: --environment {env or repr(env)}: expected one of "
                                f"{', '.join(ENVIRONMENTS)} or the path of a .fmu file")
    if set:
        if isinstance(set, Mapping):
            sc = sc.with_parameters(dict(set))
        else:
            sc = sc.with_parameters(dict(scenario_mod.parse_assignment(s) for s in set))
    changes: Dict[str, Any] = {}
    if stop is not None:
        changes["stop"] = stop
    if algorithm:
        changes["algorithm"] = algorithm
    if coupling:
        changes["coupling"] = coupling
    if changes:
        sc = sc.with_simulation(**changes)
        if sc.metrics.window and sc.metrics.window[1] > sc.simulation.stop:
            a = min(sc.metrics.window[0], sc.simulation.stop)
            sc = dataclasses.replace(sc, metrics=dataclasses.replace(
                sc.metrics, window=(a, sc.simulation.stop) if a < sc.simulation.stop else None))
    if record_interval is not None:
        sc = sc.with_record_interval(record_interval)
    elif changes and sc.record_interval is not None:
        sc = sc.with_record_interval(sc.record_interval)  # still a whole number of steps?
    if native:
        sc = _native(sc, fmus)
    return sc


def _replacements(replace: Replacements, controller: Optional[str]):
    """(instance, fmu, the option in messages) of each FMU swapped in."""
    out = []
    if controller is not None:
        out.append(("controller", str(controller), f"--controller {controller}"))
    if isinstance(replace, Mapping):
        out += [(str(k), str(v), f"--fmu {k}={v}") for k, v in replace.items()]
    elif replace:
        if isinstance(replace, (str, bytes)):
            replace = [replace]
        for item in replace:
            name, sep, fmu = str(item).partition("=")
            if not sep or not name.strip() or not fmu.strip():
                raise ScenarioError(f"command line: --fmu {item}: expected INSTANCE=PATH.fmu "
                                    f"(or INSTANCE=ModelIdentifier)")
            out.append((name.strip(), fmu.strip(), f"--fmu {item}"))
    return out


def _swap_target(fmu: str, option: str) -> str:
    """A project model identifier as it is; a path made absolute (from the current
    folder) and checked."""
    from cosim.builders.pyfmu import SLAVES
    if fmu in SLAVES:
        return fmu
    if not (fmu.endswith(".fmu") or "/" in fmu or "\\" in fmu):
        import difflib
        close = difflib.get_close_matches(fmu, list(SLAVES), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ScenarioError(f"command line: {option}: {fmu!r} is neither a .fmu file nor a "
                            f"project FMU; {hint}project FMUs: {', '.join(SLAVES)}")
    p = Path(fmu).expanduser().resolve()
    if not p.is_file():
        raise ScenarioError(f"command line: {option}: FMU file {p} not found")
    return str(p)


def _no_instance(sc: Scenario, name: str, option: str) -> Scenario:
    import difflib
    names = [i.name for i in sc.instances]
    close = difflib.get_close_matches(name, names, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    raise ScenarioError(f"command line: {option}: {sc.name} has no instance {name!r}; "
                        f"{hint}instances: {', '.join(names)}")


def _native(sc: Scenario, fmu_dir) -> Scenario:
    """The project FMUs that have a native build swapped in; the others stay on their
    PythonFMU build (named in the scenario's notes)."""
    if fmu_dir:
        raise ScenarioError("--native and --fmus DIR both choose the FMUs: give one")
    from cosim.builders.native import use_native
    try:
        sc, python = use_native(sc)
    except BuildError as exc:
        raise ScenarioError(f"--native: {one_line(exc)}") from None
    if python:
        import sys
        print(f"note: --native: no native build yet for {', '.join(python)}; "
              f"running its PythonFMU build", file=sys.stderr)
    return sc


# ---------------------------------------------------------------------------- runs
@dataclass
class Run:
    """One run of a scenario: its record, scores, failed bounds and files.

    ``records``: name -> numpy array of each recorded variable (``"plant.tip_x"``), with
    ``time``; ``metrics``: the scores (cosim.results.metrics); ``failed``: the ``[expect]``
    bounds the run broke, in words; ``paths``: the files written (CSV, JSON, PNG).
    ``result`` is the engine's record (cosim.engine.result.RunResult)."""
    scenario: Scenario
    result: "RunResult"
    metrics: Dict[str, Any]
    failed: List[str] = field(default_factory=list)
    paths: List[Path] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        return self.result.completed

    @property
    def passed(self) -> bool:
        """Ran to the stop time and kept every bound of ``[expect]``."""
        return self.completed and not self.failed

    @property
    def status(self) -> str:
        return self.result.status

    @property
    def error(self) -> Optional[str]:
        return self.result.error

    @property
    def interrupted(self) -> bool:
        """Stopped by Ctrl-C (SIGINT) or SIGTERM (``signal`` says which)."""
        return self.result.interrupted

    @property
    def signal(self) -> Optional[int]:
        return self.result.signal

    @property
    def time(self) -> "np.ndarray":
        return self.result.time

    @property
    def names(self) -> List[str]:
        return list(self.result.names)

    @property
    def records(self) -> Dict[str, "np.ndarray"]:
        return {n: self.result.data[:, i] for i, n in enumerate(self.result.names)}

    def column(self, name: str) -> "np.ndarray":
        """The record of one variable (``"instance.variable"``)."""
        if name not in self.result.names:
            import difflib
            close = difflib.get_close_matches(name, self.result.names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise KeyError(f"{name!r} is not recorded{hint}")
        return self.result.column(name)

    @property
    def warnings(self) -> List[str]:
        return self.result.warnings

    @property
    def notes(self) -> List[str]:
        """Where results went instead of the results folder, if they had to."""
        return self.result.notes

    @property
    def wall_time_s(self) -> float:
        return self.result.wall_time_s

    @property
    def real_time_factor(self) -> float:
        return self.result.real_time_factor

    def headline(self) -> str:
        """The first line ``cosim run`` prints."""
        from cosim.results.report import run_headline
        return run_headline(self.result)

    def table(self) -> str:
        """The run's errors beside the paper's and the scenario's bounds."""
        from cosim.results.report import run_table
        return run_table(self.scenario, self.metrics)

    def report(self, *, error: bool = False, expectations: bool = True) -> str:
        """What ``cosim run`` prints to stdout: the headline, the table, the warnings, the
        bounds not met and the files (with `error`, the FMU's message after the headline,
        which ``cosim run`` prints to stderr instead)."""
        out = [self.headline()]
        rt = self.result.real_time
        if rt:  # paced: how well it kept to the clock
            out.append(f"real time x{rt['factor']:g}: {rt['steps_late']} of {rt['steps']} "
                       f"steps late; lateness p50 {rt['lateness_p50_s'] * 1e3:.3g} ms, p99 "
                       f"{rt['lateness_p99_s'] * 1e3:.3g} ms, max "
                       f"{rt['lateness_max_s'] * 1e3:.3g} ms")
        if error and not self.completed:
            out.append(f"error: {self.error}")
        out.append(self.table())
        out += [f"  warning: {w}" for w in self.warnings[:10]]
        if expectations and self.failed and self.completed:
            out.append("expectations not met:")
            out += [f"  - {f}" for f in self.failed]
        if self.paths:
            out.append("results: " + ", ".join(str(p) for p in self.paths))
        return "\n".join(out)

    def bench_report(self) -> str:
        """What ``cosim bench`` prints (a profiled run)."""
        from cosim.results.files import summary
        from cosim.results.report import bench_report
        return bench_report(summary(self.result, self.metrics))


def run(scenario: ScenarioLike, *, set: Sets = None, out: Union[str, Path, None] = None,
        fmus: Union[str, Path, None] = None, native: bool = False,
        algorithm: Optional[str] = None, environment: Optional[str] = None,
        stop: Optional[float] = None, coupling: Optional[str] = None,
        record_interval: Optional[float] = None, progress: bool = False,
        plot: bool = True, profile: bool = False, system: Optional["System"] = None,
        real_time: Optional[float] = None, observers: Sequence[Any] = (),
        feeds: Optional[Mapping[str, Any]] = None, controller: Optional[str] = None,
        replace: Replacements = None) -> Run:
    """Check, run and score one scenario; with `out`, write OUT/NAME.csv (streamed as the
    run goes, to NAME.part.csv until it is whole), .json and, if `plot`, .png, each renamed
    into place when complete. The run holds OUT's lock on NAME from before its first step
    to its last file: a second run of NAME into OUT meanwhile is an OutDirError before it
    steps. A write that fails during the run (disk full, folder deleted) ends it: the Run
    is not ``completed`` and says why; a file that cannot be written where asked goes to
    a fallback folder instead, named in ``run.notes``, and ``paths`` lists only files
    that were written. `system`: the scenario's checked system, if built already.
    `real_time`: pace the steps to the wall clock at that factor (1: real time; the JSON's
    ``real_time`` gives the lateness of the steps against their deadlines from the start).
    `observers`: more engine observers (cosim.engine.steering.Steering: watch and steer
    it live); `feeds`: ``{"instance.input": values}``, one value per communication point,
    for inputs nothing drives. Raise an input error before anything runs; a failed run is
    a Run that is not ``completed``."""
    if real_time is not None:
        try:
            real_time = float(real_time)
        except (TypeError, ValueError):
            real_time = float("nan")
        if not (0 < real_time < float("inf")):
            raise ScenarioError(f"--real-time: {real_time!r}: expected a factor > 0 "
                                f"(1: real time, 2: twice as fast)")
    sc = vary(scenario, set=set, environment=environment, stop=stop, algorithm=algorithm,
              coupling=coupling, record_interval=record_interval, native=native, fmus=fmus,
              controller=controller, replace=replace)
    from cosim.engine.master import run_system
    from cosim.engine.system import build_system
    from cosim.results.files import check_out_dir, claim, fallback_dir, write_csv, write_json

    out = Path(out) if out is not None else None
    if system is None:
        system = build_system(sc, fmu_dir=Path(fmus) if fmus else None)
    live = dict(observers=list(observers), real_time=real_time, feeds=feeds)
    if out is None:
        return _score(sc, _beside(system, run_system(system, progress=progress,
                                                     profile=profile, **live)))
    check_out_dir(out)  # after the scenario's checks (a bad scenario writes nothing)
    with claim(out, sc.name):
        csv = out / f"{sc.name}.csv"
        try:
            result = _beside(system, run_system(system, progress=progress, profile=profile,
                                                csv=csv, **live))
        except OSError as exc:  # the CSV could not be created after all
            raise OutDirError(f"--out {out}: cannot write {csv}: "
                              f"{exc.strerror or exc}") from None
        r = _score(sc, result)
        fallback: List[Path] = []

        def write(fn, name, error=None):
            """Write a file where asked, else in the fallback folder; list it in
            r.paths only if it was written somewhere (a note says why and where)."""
            if error is None and not out.is_dir():  # deleted: not made again behind one's back
                import errno
                error = FileNotFoundError(errno.ENOENT, "the results folder is gone")
            if error is None:
                try:
                    r.paths.append(fn(out / name))
                    return
                except OSError as exc:
                    error = exc
            why = error.strerror or error
            try:
                if not fallback:
                    fallback.append(fallback_dir())
                p = fn(fallback[0] / name)
            except OSError as exc:  # the temporary directory too: say so, and go on
                result.notes.append(f"could not write {out / name} ({why}), nor in a "
                                    f"fallback folder ({exc.strerror or exc})")
                return
            result.notes.append(f"could not write {out / name} ({why}); wrote {p} instead")
            r.paths.append(p)

        if result.record_error is None:
            r.paths.append(csv)
        else:
            write(lambda p: write_csv(result, p), csv.name, result.record_error)
        write(lambda p: write_json(result, r.metrics, p, r.failed), f"{sc.name}.json")
        if plot:
            from cosim.results.files import write_whole
            from cosim.results.plots import plot_run
            write(lambda p: write_whole(p, lambda q: plot_run(result, q, r.metrics)),
                  f"{sc.name}.png")
    return r


def _beside(system: "System", result: "RunResult") -> "RunResult":
    """A profiled run (cosim bench) with the same FMUs stepped by the bare C loop beside it."""
    if result.profile is not None:
        from cosim.engine.baseline import beside
        result.profile.update(beside(system, result))
    return result


def _score(sc: Scenario, result: "RunResult") -> Run:
    from cosim.results import metrics as metrics_mod
    m = metrics_mod.compute(result)
    failed = metrics_mod.check_expectations(result, m) \
        if not sc.expect.empty or not result.completed else []
    return Run(sc, result, m, failed)


def score(scenario: ScenarioLike, time: "np.ndarray", records: Mapping[str, "np.ndarray"], *,
          error: Optional[str] = None, wall_time_s: float = 0.0) -> Run:
    """A Run of a record made elsewhere (another host, platform or tool stepping the
    scenario's system): its metrics and its ``[expect]`` verdict (``failed``), as
    :func:`run` scores its own. `records`: ``"instance.variable"`` -> values at `time` [s];
    `error`: why the run stopped before the stop time (the Run is then not completed).
    Raise ScenarioError for a record whose lengths disagree."""
    import numpy as np
    from cosim.engine.result import RunResult
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    t = np.asarray(time, dtype=float)
    names = list(records)
    bad = [n for n in names if np.shape(records[n]) != t.shape]
    if bad or t.ndim != 1 or not len(t):
        raise ScenarioError(f"{sc.name}: the record of {bad[0] if bad else 'time'} does not "
                            f"match the {t.size} times given")
    data = np.column_stack([np.asarray(records[n], dtype=float) for n in names]) \
        if names else np.zeros((len(t), 0))
    sim = sc.simulation
    result = RunResult(sc, names, [None] * len(names), t, data,
                       "failed" if error else "completed", error, float(t[-1]),
                       wall_time_s, 0.0, [i.name for i in sc.instances], sim.algorithm,
                       sim.coupling)
    return _score(sc, result)


@dataclass
class Check:
    """One scenario checked against its ``[expect]`` bounds: its run, or the input error
    that stopped it before it ran (``error``, one line)."""
    source: str                         # the file (or shipped name) as given
    scenario: Optional[Scenario] = None
    run: Optional[Run] = None
    error: Optional[str] = None
    time_s: float = 0.0                 # load, build, run and write
    dropped: List[str] = field(default_factory=list)  # bounds a shortened run cannot judge

    @property
    def name(self) -> str:
        return self.scenario.name if self.scenario is not None else Path(self.source).stem

    @property
    def failed(self) -> List[str]:
        return self.run.failed if self.run is not None else []

    @property
    def passed(self) -> bool:
        return self.error is None and self.run is not None and self.run.passed

    @property
    def verdict(self) -> str:
        return "ERROR" if self.error is not None else "FAIL" if self.failed else "PASS"

    def line(self) -> str:
        """``cosim check``'s line: verdict, name, and the run's headline."""
        if self.error is not None:
            return f"ERROR {self.source}: {self.error}"
        from cosim.results.report import what_ran
        swapped = what_ran(self.scenario.swapped)
        name = f"{self.name} [{swapped}]" if swapped else self.name  # what ran, not the file
        if self.scenario.expect.empty and self.run.completed:
            head = f"PASS {name} (no expectations)"
        else:
            head = f"{self.verdict} {name}"
        return f"{head}  [{self.run.headline().split(']: ' if swapped else ': ', 1)[1]}]"

    def lines(self) -> List[str]:
        """The line and each failed bound under it, as ``cosim check`` prints them, and the
        bounds a shortened run did not judge."""
        out = [self.line()] + [f"  - {p}" for p in self.failed]
        if self.dropped and self.scenario is not None:
            out.append(f"  not judged on a run stopped at {self.scenario.simulation.stop:g} s: "
                       f"{', '.join(self.dropped)}")
        return out

    def table(self) -> str:
        """What ``cosim run`` prints of the run (the error line if it did not run)."""
        if self.run is None:
            return self.line()
        return self.run.report(error=True, expectations=False)


def check(scenario: ScenarioLike, *, set: Sets = None, out: Union[str, Path, None] = None,
          fmus: Union[str, Path, None] = None, native: bool = False,
          algorithm: Optional[str] = None, environment: Optional[str] = None,
          stop: Optional[float] = None, coupling: Optional[str] = None,
          record_interval: Optional[float] = None, progress: bool = False,
          plot: bool = False, system: Optional["System"] = None,
          source: Optional[str] = None, controller: Optional[str] = None,
          replace: Replacements = None) -> Check:
    """Run a scenario and check its ``[expect]`` bounds. Never raises for bad input: a
    scenario that cannot be loaded, a variable or unit the model descriptions lack, a
    missing or unbuildable FMU is the Check's ``error``; a failed run is a failed bound.
    A `stop` before the scenario's judges only the bounds a part of the run must keep
    (:func:`shortened`); the others are the Check's ``dropped``."""
    t0 = time.perf_counter()
    src = source or (str(scenario) if not isinstance(scenario, Scenario)
                     else str(scenario.source or scenario.name))
    c = Check(src)
    try:
        sc = vary(scenario, set=set, environment=environment, algorithm=algorithm,
                  coupling=coupling, record_interval=record_interval, native=native, fmus=fmus,
                  controller=controller, replace=replace)
        if stop is not None and stop < sc.simulation.stop:
            sc, c.dropped = shortened(sc, stop)
        elif stop is not None:
            sc = vary(sc, stop=stop)
        c.scenario = sc
        c.run = run(sc, out=out, fmus=fmus, progress=progress, plot=plot, system=system)
    except INPUT_ERRORS as exc:
        c.error = one_line(exc)
    c.time_s = time.perf_counter() - t0
    return c


# metrics that are maxima over the run (or its error window): a part of the run can only
# keep an upper bound that the whole run keeps
_MAXIMA = ("max_force_error", "max_position_error", "max_deflection", "max_penetration",
           "max_force_actual", "max_force_desired", "wall_time_s")
_WINDOWED = ("max_force_error", "max_position_error")


def shortened(sc: Scenario, stop: float) -> Tuple[Scenario, List[str]]:
    """`sc` stopped at `stop` s for a smoke pass (a scenario already as short runs as it is),
    with the bounds that a part of the run must still keep: the run reaches `stop` and is
    stable, each upper bound on a maximum holds, contact is kept from contact_after on.
    Lower bounds, rms bounds and whatever falls after `stop` cannot be judged on a part
    and are dropped. Return (scenario, the dropped bounds in words)."""
    from cosim.formats.scenario import Bound
    if stop >= sc.simulation.stop:
        return sc, []
    short = vary(sc, stop=stop)
    e = sc.expect
    window_lost = sc.metrics.window is not None and short.metrics.window is None
    keep, dropped = [], []
    for b in e.bounds:
        if b.metric not in _MAXIMA or (b.metric in _WINDOWED and window_lost):
            dropped.append(b.metric)
            continue
        if b.min is not None:
            dropped.append(f"{b.metric} >= {b.min:g}")
        if b.max is not None:
            keep.append(Bound(b.metric, None, b.max))
    contact_after = e.contact_after
    if contact_after is not None and contact_after >= stop:
        dropped.append(f"contact_after = {contact_after:g} s")
        contact_after = None
    expect = dataclasses.replace(e, bounds=tuple(keep), contact_after=contact_after)
    return dataclasses.replace(short, expect=expect), dropped


def compare(scenario: ScenarioLike, *, exact: bool = True, method: str = "LSODA",
            rtol: float = 1e-6, atol: float = 1e-9, set: Sets = None,
            fmus: Union[str, Path, None] = None, native: bool = False,
            algorithm: Optional[str] = None, environment: Optional[str] = None,
            stop: Optional[float] = None, coupling: Optional[str] = None,
            progress: bool = False, out: Union[str, Path, None] = None,
            plot: bool = True, controller: Optional[str] = None,
            replace: Replacements = None) -> "Comparison":
    """The co-simulation against the monolithic reference (cosim.reference.fidelity):
    `exact` sensors in both runs unless False; the reference solved by `method` to
    `rtol`, `atol`. With `out`, write OUT/NAME.compare.json (and .png if `plot`); the
    Comparison's ``paths`` lists them."""
    from cosim.reference import fidelity
    from cosim.reference.model import SolverOptions
    try:
        options = SolverOptions(method, rtol, atol)
    except ValueError as exc:
        raise ScenarioError(f"reference solver: {exc}") from None
    sc = vary(scenario, set=set, environment=environment, stop=stop, algorithm=algorithm,
              coupling=coupling, native=native, fmus=fmus, controller=controller,
              replace=replace)
    if sc.source is not None and sc.source.suffix == ".fmu":
        raise ScenarioError(f"{sc.source}: cosim compare sets the plant, controller and "
                            f"environment of a scenario, which the one FMU holds inside: "
                            f"compare the scenario it was exported from ({sc.name})")
    if out is not None:  # before two runs' worth of time is spent
        check_out_dir(out)
    cmp = fidelity.compare(sc, exact=exact, options=options, fmu_dir=fmus, progress=progress)
    cmp.paths = []
    if out is not None:
        try:
            cmp.paths = fidelity.write(cmp, Path(out), plot_figure=plot)
        except OSError as exc:  # the folder went bad during the runs: keep their results
            from cosim.results.files import fallback_dir
            where = fallback_dir()
            cmp.paths = fidelity.write(cmp, where, plot_figure=plot)
            cmp.notes = [f"could not write in {out} ({exc.strerror or exc}); wrote "
                         f"{', '.join(str(p) for p in cmp.paths)} instead"]
    return cmp


def compare_runs(runs: Sequence[Union[str, Path, Run]], *, out: Union[str, Path, None] = None,
                 labels: Optional[Sequence[str]] = None) -> "RunsComparison":
    """Two or more runs overlaid: each a results JSON written by :func:`run` with `out`
    (its CSV beside it) or a :class:`Run`; the first is the reference the others are read
    against (FMPy's ``plot_result(..., reference=...)``). With `out` (a .png path), write
    the figure there. `labels`: one per run (default: the scenario and the FMUs swapped
    in, with the folder where two would read the same). Raise ScenarioError for a file
    that is not a run's results, OutDirError for a figure that cannot be written."""
    from cosim.results import runs as runs_mod
    from cosim.results.files import summary
    items = [runs_mod.record_of(summary(r.result, r.metrics, r.failed), r.time, r.records)
             if isinstance(r, Run) else r for r in runs]
    if out is not None:
        out = Path(out)
        if out.suffix.lower() != ".png":
            raise ScenarioError(f"--out {out}: the figure is a .png file")
        check_out_dir(out.parent if str(out.parent) else ".")
    return runs_mod.compare(items, out=out, labels=labels)


def __getattr__(name: str):
    if name == "RunsComparison":  # with the records it compares; imported when asked
        from cosim.results.runs import RunsComparison
        return RunsComparison
    raise AttributeError(f"module 'cosim.api' has no attribute {name!r}")


def check_out_dir(out: Union[str, Path], option: str = "--out") -> Path:
    """Create the results folder `out` if needed and make sure files can be written in
    it, before any work that would write there (OutDirError naming `option`)."""
    from cosim.results.files import check_out_dir as check
    return check(out, option)


def prepare(scenario: ScenarioLike, *, fmus: Union[str, Path, None] = None) -> "System":
    """The scenario's checked system (cosim.engine.system.System): every FMU found or built,
    every name, type, unit and connection checked against the model descriptions, nothing
    run. Pass it to :func:`run` or :func:`check` as `system`. Raise an input error."""
    from cosim.engine.system import build_system
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    return build_system(sc, fmu_dir=Path(fmus) if fmus else None)


# ---------------------------------------------------------------------------- files
def write_junit(checks: Sequence[Check], path: Union[str, Path]) -> Path:
    """The checks as a JUnit XML report: a testcase per scenario, a failure per failed
    bound, an error per input error. Return its path; raise OSError."""
    from cosim.results import junit
    return junit.write(checks, path)


def export(scenario: ScenarioLike, out: Union[str, Path] = "results", *, set: Sets = None,
           fmus: Union[str, Path, None] = None, native: bool = False,
           algorithm: Optional[str] = None, environment: Optional[str] = None,
           stop: Optional[float] = None, coupling: Optional[str] = None,
           fmu: bool = False, pythonfmu: bool = False, fmi: int = 2,
           controller: Optional[str] = None, replace: Replacements = None) -> Path:
    """The whole system of a scenario as one SSP 1.0 archive, OUT/NAME.ssp (its FMUs, every
    connection, the parameters, units and default experiment, a second SSD with system
    connectors for the recorded variables and the inputs nothing drives, and the scenario's
    own TOML for what SSP has no place for). Return its path.

    With `fmu`, also OUT/NAME.fmu beside it: the same system as one FMI 2.0 co-simulation
    FMU (cosim.exporters.container), and return that path. It embeds the native FMUs
    (``native``, the default with `fmu`), or the PythonFMU builds with `pythonfmu` (the host
    then needs Python with pythonfmu's runtime), or those of the folder `fmus`.

    With `fmi` = 3 the SSP's components are the FMI 3.0 native builds (those of `fmus`, or
    built or reused in build/fmus-native-fmi3/); the one FMU (`fmu`) is FMI 2.0 only.
    Raise an input error."""
    from cosim.engine.system import build_system
    from cosim.exporters.ssp import export as write_ssp
    if pythonfmu and not fmu:
        raise ScenarioError("--pythonfmu: it chooses the FMUs inside the one FMU: give --fmu too")
    if pythonfmu and native:
        raise ScenarioError("--pythonfmu and --native both choose the FMUs inside: give one")
    if fmi not in (2, 3):
        raise ScenarioError(f"--fmi {fmi!r}: the FMUs are FMI 2 or 3")
    if fmi == 3:
        if fmu or pythonfmu:
            raise ScenarioError("--fmi 3 exports the FMI 3.0 native builds; the one FMU "
                                "(--fmu, --pythonfmu) is FMI 2.0 only")
        if not fmus:  # else a folder of FMI 3.0 builds
            fmus = next(iter(build(native=True, fmi=3).values())).parent
        native = False
    native = native or (fmu and not pythonfmu and not fmus)
    sc = vary(scenario, set=set, environment=environment, stop=stop, algorithm=algorithm,
              coupling=coupling, native=native, fmus=fmus, controller=controller,
              replace=replace)
    system = build_system(sc, fmu_dir=Path(fmus) if fmus else None)
    out = check_out_dir(out)
    try:
        ssp = write_ssp(sc, out, system)
    except OSError as exc:
        raise OutDirError(f"--out {out}: cannot write {sc.name}.ssp: "
                          f"{exc.strerror or exc}") from None
    if not fmu:
        return ssp
    from cosim.exporters.container import build_container
    try:
        return build_container(system, out)
    except OSError as exc:
        raise OutDirError(f"--out {out}: cannot write {sc.name}.fmu: "
                          f"{exc.strerror or exc}") from None


def build(names: Optional[Sequence[str]] = None, *, native: bool = False,
          out: Union[str, Path, None] = None, force: bool = False,
          fmi: int = 2,
          platforms: Union[str, Sequence[str], None] = None,
          report: Optional[Callable[[str], None]] = None) -> Dict[str, Path]:
    """Build the project's FMUs (default: all; `native`: the C builds, which need no Python
    at run time) into `out` (default build/fmus/, build/fmus-native/, or with `fmi`=3
    build/fmus-native-fmi3/: FMI 3.0 co-simulation FMUs, native only), reusing those that
    are up to date unless `force`. `platforms` (native only; names or "linux64,win64",
    default all: linux64, win64, darwin64, aarch64-linux): the binaries/ folders. Return
    identifier -> FMU path. `report` (native only): called with a line for each FMU and
    platform as it is compiled (minutes with a cold compiler cache). Raise BuildError."""
    if fmi != 2 and not native:
        raise BuildError(f"fmi={fmi!r}: the PythonFMU builds are FMI 2.0 only; FMI 3.0 "
                         f"FMUs are native builds (native=True, cosim build --native --fmi 3)")
    if native:
        from cosim.builders import native as nb
        said, nb.report = nb.report, report or nb.report
        try:
            return nb.build_native(names or None, out or None, force=force, fmi=fmi,
                                   platforms=platforms)
        finally:  # this call only: a later export or run in the process says nothing
            nb.report = said
    if platforms is not None:
        raise BuildError("platforms= is for the native builds (native=True); the PythonFMU "
                         "builds carry this machine's binaries only")
    from cosim.builders import pyfmu
    return pyfmu.build_fmus(names or None, out or pyfmu.DEFAULT_OUT, force=force)


def new_controller(name: str, *, language: str = "python", out: Union[str, Path] = ".",
                   force: bool = False) -> Path:
    """Write `out`/`name`/, a controller of your own for the paper's plant, and build its
    FMU: the source (`language` "python", a PythonFMU slave, or "c", a model file on the
    project's FMI glue), `name`.fmu, a scenario of rigid-30s's task and bounds with it, a
    pytest set-up, a GitHub Actions workflow and a README (docs/controllers.md). An
    existing folder is refused unless `force`. Return the folder. Raise BuildError."""
    from cosim.builders import controller
    return controller.new_controller(name, language, out, force=force)


def build_controller(folder: Union[str, Path]) -> Path:
    """Rebuild `folder`/NAME.fmu from the source of a folder that new_controller wrote
    (its controller.toml names it). Return the FMU. Raise BuildError."""
    from cosim.builders import controller
    return controller.build_controller(folder)


def fmus() -> List[Tuple[str, str, str]]:
    """The project's FMUs: (model identifier, description, state), state one of "built",
    "not built" or "no source"."""
    from cosim.builders import pyfmu
    have = pyfmu.available()
    out = Path(pyfmu.DEFAULT_OUT)
    rows = []
    for ident, rel in pyfmu.SLAVES.items():
        if ident not in have:
            rows.append((ident, f"fmus/{rel}", "no source"))
            continue
        fmu = out / f"{ident}.fmu"
        state = "built" if fmu.is_file() and not pyfmu.is_stale(fmu) else "not built"
        rows.append((ident, pyfmu.slave_description(pyfmu.FMUS_DIR / rel), state))
    return rows

