"""The co-simulation master: initialise, exchange, step at a fixed communication step.

Roles as in libcosim, one module each: the :class:`Master` (here) connects and steps
(setup, initialise, step, in that order); a coupling (:mod:`cosim.engine.algorithms`, the
extension point) decides how one macro step exchanges values (Gauss-Seidel, Jacobi, or
iterative with FMU state rollback); observers (:mod:`cosim.engine.observers`) receive each
completed step (the Recorder records, Progress draws a bar) and scoring is done on the
record afterwards (``cosim.results.metrics``). The run's result is
:mod:`cosim.engine.result`, the bench's timing :mod:`cosim.engine.profiler`. Their public
names are importable from here too.

Data layout, for speed (the master's own cost must stay a few microseconds per FMU per
step): every value the master needs from an FMU lives in ONE float64 buffer ``y``; each
instance's Real outputs are a contiguous slice of it that fmi2GetReal writes in place. Each
connection is resolved once to an index into ``y``, so gathering an instance's inputs is
one ``take`` into its preallocated input buffer, read in place by fmi2SetReal. One
macro step per instance is therefore: take, fmi2SetReal, fmi2DoStep, fmi2GetReal, a finite
check (a dot product with ones: NaN or inf in, NaN or inf out), and the recorder's ``take``
into a preallocated row. Each ``take`` is the array's method with mode="clip": the indices
are resolved once and valid, and numpy.take's default mode="raise" with ``out`` goes
through a temporary copy (with its dispatch, about 1 us a call against 0.2 us); the dot
product costs half a ``sum()``. Same values either way.

Initialisation (FMI 2.0 Section 3.2.3 / 4.2.4): instantiate, setup experiment, set
parameters, enter initialisation mode for all; then, in stepping order, each instance gets
its inputs from the outputs known so far and exits initialisation (SlaveBase computes its
outputs there, ``setup()``), so an environment's initial contact law is evaluated at the
plant's initial tip; finally every input is set once more from the initial outputs
(the initial exchange) before the first step.
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cosim.engine.algorithms import (COUPLINGS, Coupling, GaussSeidel, Iterative, Jacobi,
                                     register_coupling, sweep)
from cosim.engine.fmu_host import Fmu, FmuError
from cosim.engine.observers import (DivergenceGuard, Observer, Progress, Recorder,
                                    RecordError)
from cosim.engine.profiler import profile_calls, profile_summary, profiled_loop
from cosim.engine.result import RunResult
from cosim.engine.steering import Pacer, Steering, StopRun
from cosim.engine.system import Port, System
from cosim.errors import Terminated
from cosim.formats.scenario import ScenarioError

__all__ = ["Master", "RunResult", "Observer", "Recorder", "RecordError", "Progress", "DivergenceGuard",
           "Coupling", "GaussSeidel", "Jacobi", "Iterative", "COUPLINGS", "register_coupling",
           "run_system", "sweep"]


# ---------------------------------------------------------------------------- units
class _Unit:
    """One instance in the master's loop: its Fmu and its resolved index arrays."""

    __slots__ = ("name", "fmu", "src", "u", "n_in", "yview", "ones", "slow_in", "slow_out",
                 "real_keys", "_slow_in", "_slow_out", "_real_in_vrs", "_real_out_vrs")

    def __init__(self, name: str, fmu: Fmu):
        self.name = name
        self.fmu = fmu
        self.slow_in = self.slow_out = False
        self._slow_in = []   # (Port, index into y) for Integer/Boolean inputs
        self._slow_out = []  # (type, [vr], [index into y]) for Integer/Boolean values

    def set_slow_inputs(self, y):
        for p, i in self._slow_in:
            self.fmu.set_value(p.variable, bool(y[i]) if p.type == "Boolean" else int(y[i]))

    def get_slow_outputs(self, y):
        for type_, vrs, idx in self._slow_out:
            vals = self.fmu.get_boolean(vrs) if type_ == "Boolean" else self.fmu.get_integer(vrs)
            y[idx] = vals


class Master:
    """Steps the system of a scenario. Use :meth:`run`, or initialize/step/close."""

    def __init__(self, system: System, observers: Sequence[Observer] = (),
                 profile: bool = False, csv: Optional[Path] = None,
                 kernel: Optional[bool] = None, real_time: Optional[float] = None,
                 feeds: Optional[Dict[str, np.ndarray]] = None):
        self.system = system
        # real_time: pace the steps to the wall clock at that factor (steering.Pacer);
        # feeds: unconnected Real inputs given a value per step (index k: before step k+1)
        self.pacer = Pacer(real_time) if real_time else None
        self._feed_keys = dict(feeds or {})
        # kernel: None steps in C where the kernel covers the run (cosim/engine/kernel.py),
        # False always in Python (the reference); self.loop says which ran and why
        self.use_kernel = kernel
        self.loop = "python"
        self._kernel = None
        sim = system.scenario.simulation
        self.start, self.stop, self.h = sim.start, sim.stop, sim.step
        self.n_steps = sim.n_steps
        self.algorithm = sim.algorithm
        self.coupling_name = sim.coupling
        if sim.coupling not in COUPLINGS:
            raise system.scenario.error("simulation.coupling", f"{sim.coupling!r} is not one "
                                        f"of {', '.join(COUPLINGS)}")
        self.profile = profile
        self.interrupted = False
        self.t = self.start
        self.k = 0
        self._layout()
        interval = system.scenario.record_interval
        self.recorder = Recorder(self, csv=csv,
                                 every=round(interval / self.h) if interval else 1)
        self.observers: List[Observer] = [self.recorder, *observers]
        ex = system.scenario.expect
        if ex.stable and "force_actual" in system.metric_ports:
            self.observers.append(DivergenceGuard(self))
        self.coupling: Coupling = COUPLINGS[sim.coupling](self)
        self.setup_time_s = 0.0
        self.wall_time_s = 0.0

    # -- layout: one buffer y, index arrays
    def _layout(self):
        sys_ = self.system
        needed: Dict[str, List[Port]] = {n: [] for n in sys_.order}
        seen = set()

        def need(p: Port):
            if p.key not in seen:
                seen.add(p.key)
                needed[p.instance].append(p)

        for c in sys_.connections:
            need(c.source)
        for p in sys_.record:
            need(p)
        for p in sys_.metric_ports.values():
            need(p)
        index: Dict[str, int] = {}
        self.ports: List[Port] = []
        for n in sys_.order:  # Real values of each instance contiguous, in stepping order
            for p in needed[n]:
                if p.type == "Real":
                    index[p.key] = len(self.ports)
                    self.ports.append(p)
        n_real = len(self.ports)
        for n in sys_.order:
            for p in needed[n]:
                if p.type != "Real":
                    index[p.key] = len(self.ports)
                    self.ports.append(p)
        self.index = index
        # fed inputs: one slot each after every port, which only the feed writes
        unconnected = {p.key: p for p in sys_.unconnected_inputs()}
        fed: Dict[str, List] = {n: [] for n in sys_.order}
        self.feed_tables: Dict[str, tuple] = {}
        for key, table in self._feed_keys.items():
            p = unconnected.get(key)
            if p is None or p.type != "Real":
                raise sys_.scenario.error("feeds", f"{key!r} is not a Real input that "
                                          f"nothing drives")
            table = np.ascontiguousarray(table, dtype=float)
            if table.shape != (self.n_steps + 1,):
                raise sys_.scenario.error("feeds", f"{key}: {table.size} values for "
                                          f"{self.n_steps + 1} communication points")
            slot = len(self.ports) + len(self.feed_tables)
            self.feed_tables[key] = (slot, table)
            fed[p.instance].append((p, slot))
        self.feeds = list(self.feed_tables.values())
        self.y = np.zeros(len(self.ports) + len(self.feeds))
        for slot, table in self.feeds:
            self.y[slot] = table[0]
        self.units: List[_Unit] = []
        for n in sys_.order:
            u = _Unit(n, sys_.fmus[n])
            reals = [p for p in needed[n] if p.type == "Real"]
            lo = index[reals[0].key] if reals else n_real
            u.yview = self.y[lo:lo + len(reals)]
            u.ones = np.ones(len(reals))  # the finite check: yview . ones
            u.real_keys = [p.key for p in reals]
            ins = [c for c in sys_.connections if c.target.instance == n]
            real_in = [c for c in ins if c.target.type == "Real"]
            u.src = np.array([index[c.source.key] for c in real_in] +
                             [slot for _p, slot in fed[n]], dtype=np.intp)
            u.u = np.zeros(len(u.src))
            u.n_in = len(u.src)
            u._slow_in = [(c.target, index[c.source.key]) for c in ins if c.target.type != "Real"]
            u.slow_in = bool(u._slow_in)
            for t_ in ("Boolean", "Integer", "Enumeration"):
                ps = [p for p in needed[n] if p.type == t_]
                if ps:
                    u._slow_out.append(("Boolean" if t_ == "Boolean" else "Integer",
                                        [p.variable.valueReference for p in ps],
                                        np.array([index[p.key] for p in ps], dtype=np.intp)))
            u.slow_out = bool(u._slow_out)
            u._real_out_vrs = [p.variable.valueReference for p in reals]
            u._real_in_vrs = [c.target.variable.valueReference for c in real_in] + \
                [p.variable.valueReference for p, _slot in fed[n]]
            self.units.append(u)

    # -- faults detected by the master
    def non_finite(self, u: _Unit, t: float):
        bad = [f"{k} = {float(v)!r}" for k, v in zip(u.real_keys, u.yview) if not math.isfinite(v)]
        log = [m for (_s, _c, m) in u.fmu.log][-3:]
        detail = "non-finite output " + ", ".join(bad[:4]) + (
            f" (and {len(bad) - 4} more)" if len(bad) > 4 else "")
        if log:
            detail += "; the FMU logged: " + "; ".join(log)
        raise FmuError(u.name, "output check", None, time=t, detail=detail)

    # -- life cycle
    def initialize(self):
        t0 = time.perf_counter()
        sim = self.system.scenario.simulation
        for u in self.units:
            u.fmu.instantiate()
            # the hot-path buffers are bound once, right after instantiation
            u.fmu.bind_real_inputs(u._real_in_vrs, u.u)
            u.fmu.bind_real_outputs(u._real_out_vrs, u.yview)
            u.fmu.setup_experiment(sim.start, sim.stop)
            for p, value in self.system.parameters[u.name]:
                u.fmu.set_value(p.variable, value)
            for p, value in self.system.constants.get(u.name, ()):
                u.fmu.set_value(p.variable, value)
        for u in self.units:
            u.fmu.enter_initialization_mode()
        for u in self.units:  # start values of everything (outputs valid or not)
            self._read(u)
        for u in self.units:  # in stepping order: inputs, then exit, then outputs
            self._write(u)
            u.fmu.exit_initialization_mode()
            self._read(u)
            s = u.yview.dot(u.ones)
            if s - s != 0.0:
                self.non_finite(u, self.start)
        for u in self.units:  # the initial exchange
            self._write(u)
        self.coupling.prepare(self)
        self.t, self.k = self.start, 0
        self._kernel = self._stepper()  # run()'s C loop, or None (compiled on first use)
        self.setup_time_s = time.perf_counter() - t0
        for ob in self.observers:
            ob.started(self)

    def _read(self, u: _Unit):
        u.fmu.get_outputs()
        if u.slow_out:
            u.get_slow_outputs(self.y)

    def _write(self, u: _Unit):
        if u.n_in:
            self.y.take(u.src, out=u.u, mode="clip")
            u.fmu.set_inputs()
        if u.slow_in:
            u.set_slow_inputs(self.y)

    def step(self):
        """One macro step (k -> k+1)."""
        for slot, table in self.feeds:
            self.y[slot] = table[self.k]
        if self.pacer is not None:
            t_work = time.monotonic_ns()
        self.coupling.step(self, self.t, self.h)
        self.k += 1
        if self.pacer is not None:
            self.pacer.step_done(self.k, t_work)
        self.t = self.start + self.k * self.h
        for ob in self.observers:
            ob.stepped(self, self.k)

    def close(self):
        for u in self.units:
            u.fmu.close()

    # -- profiled stepping (cosim bench)

    def _stepper(self):
        """The C kernel for this run (cosim/engine/kernel.py), or None: then the Python
        loop steps, and ``self.loop`` says why."""
        if self.use_kernel is False:
            self.loop = "python (kernel not asked for)"
            return None
        from cosim.engine import kernel
        c = self.coupling
        iterative = c if type(c) is Iterative else None
        sweep = iterative.sweep if iterative else c
        guards = [ob for ob in self.observers if isinstance(ob, DivergenceGuard)]
        why = None
        if type(sweep) not in (GaussSeidel, Jacobi):
            why = f"the {self.coupling_name} coupling steps in Python"
        elif any(u.slow_in or u.slow_out for u in self.units):
            why = "Integer or Boolean connections step in Python"
        elif self.recorder not in self.observers:
            why = "no recorder"
        elif len(guards) > 1 or any(type(ob) not in (Recorder, DivergenceGuard, Progress)
                                    and not isinstance(ob, Steering) for ob in self.observers):
            why = "an observer that must see every step"
        elif not kernel.available():
            why = kernel.reason()
        if why:
            self.loop = f"python ({why})"
            return None
        self.loop = "kernel"
        return kernel.Kernel(self, jacobi=type(sweep) is Jacobi, iterative=iterative,
                             guard=guards[0] if guards else None,
                             progress=[ob for ob in self.observers if isinstance(ob, Progress)],
                             hooks=[ob for ob in self.observers if isinstance(ob, Steering)])

    def run(self) -> RunResult:
        """Initialise, step to the stop time (or the first failure), close; never raises
        an FmuError from stepping: a failure is the result's status and error (the record
        holds every completed step), and so is a record that could not be written
        (RecordError) and an interruption (SIGINT or SIGTERM). Failures at initialisation
        raise."""
        error: Optional[BaseException] = None
        timing = None
        # Ctrl-C and SIGTERM land wherever Python happens to be, often inside an FMU's own
        # Python code (pythonfmu: instantiation imports the slave, which then reports
        # fmi2Fatal "[ctor] findClass KeyboardInterrupt"): from instantiation on, the
        # signal is only noted, and the run stops after the step in progress is recorded
        old_handlers = self._catch_interrupt()
        try:
            try:
                self.initialize()
            except BaseException as exc:
                self.recorder.finished(self, exc)  # closes the CSV (its header only)
                self.close()
                raise
            t0 = time.perf_counter()
            if self.pacer is not None:
                self.pacer.start(self.h)
            try:
                if self.interrupted:  # during initialisation: the initial point is recorded
                    raise KeyboardInterrupt
                if self.profile and (self.pacer is not None or self.feeds):
                    raise ScenarioError("profiling (cosim bench) times a free run: no "
                                        "real-time pacing, no fed inputs")
                if self.profile:
                    if self.coupling_name != "local-impedance" or any(
                            u.slow_in or u.slow_out for u in self.units):
                        raise ScenarioError("profiling (cosim bench) supports the explicit "
                                            "coupling of Real variables only")
                    if self._kernel is not None:  # the same clock marks, taken in C
                        timing = profile_calls(self._kernel.run(self.n_steps, profile=True),
                                                self.k, len(self.units), self._kernel.jacobi)
                    else:
                        timing = profiled_loop(self, self.n_steps)
                    if self.interrupted:  # the steps so far are timed
                        raise KeyboardInterrupt
                elif self._kernel is not None:
                    self._kernel.run(self.n_steps)
                else:
                    step = self.step
                    for _ in range(self.n_steps):
                        step()
                        if self.interrupted:
                            raise KeyboardInterrupt
            except FmuError as exc:
                error = KeyboardInterrupt() if self.interrupted else exc
            except (KeyboardInterrupt, RecordError, StopRun) as exc:
                error = exc
            finally:
                self.wall_time_s = time.perf_counter() - t0
                if hasattr(self.coupling, "finish"):
                    self.coupling.finish(self)
                for ob in self.observers:
                    try:
                        ob.finished(self, error)
                    except Exception:  # noqa: BLE001 - an observer must not hide the result
                        pass
                self.close()
        finally:
            self._restore_interrupt(old_handlers)
        rec = self.recorder
        if error is None and rec.error is not None:  # the CSV's close or rename failed
            error = RecordError(rec.csv_path, rec.error)
        r_time, r_data = rec.arrays()
        warnings = list(self.system.warnings)
        for u in self.units:
            warnings.extend(u.fmu.warnings[:20])
        msg = None
        signum = None
        if isinstance(error, KeyboardInterrupt):
            import signal
            signum = signal.SIGTERM if self.interrupted == signal.SIGTERM or \
                isinstance(error, Terminated) else signal.SIGINT
            msg = (f"terminated (SIGTERM) at t = {self.t:.6g} s" if signum == signal.SIGTERM
                   else f"interrupted at t = {self.t:.6g} s")
        elif error is not None:
            msg = str(error)
        real_time = None
        if self.pacer is not None:
            real_time = self.pacer.summary()
            behind = self.pacer.warning()
            if behind:
                warnings.append(behind)
        overrides = [entry for ob in self.observers if isinstance(ob, Steering)
                     for entry in ob.log]
        profile = None
        if timing is not None:
            profile = profile_summary(self, *timing)
        return RunResult(
            scenario=self.system.scenario, names=rec.names, units=rec.units,
            time=r_time, data=r_data,
            status="completed" if error is None else "failed", error=msg, t_end=self.t,
            wall_time_s=self.wall_time_s, setup_time_s=self.setup_time_s,
            order=[u.name for u in self.units], algorithm=self.algorithm,
            coupling=self.coupling_name, warnings=warnings,
            unconnected=list(self.system.unconnected), profile=profile,
            iterations=getattr(self.coupling, "iterations", None),
            interrupted=isinstance(error, KeyboardInterrupt), signal=signum,
            csv=rec.csv_path if rec.csv_error is None else None,
            record_error=rec.csv_error, loop=self.loop, real_time=real_time,
            overrides=overrides)

    def _catch_interrupt(self):
        """Install handlers for SIGINT and SIGTERM that note the signal (self.interrupted =
        its number), on which the loop stops after the step in progress; a second one
        raises at once (KeyboardInterrupt, or errors.Terminated for SIGTERM). Return the
        previous handlers (empty when not in the main thread, where signals cannot be
        handled)."""
        import signal
        import threading
        self.interrupted = 0
        if threading.current_thread() is not threading.main_thread():
            return {}

        def on_signal(signum, frame):
            if self.interrupted:  # a second signal: now, wherever the run is
                raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt
            # the first: noted, and the run stops after the step in progress, once that
            # step is recorded (raising here could land inside an FMU's own Python code,
            # which reports fmi2Fatal, or between a step and its record)
            self.interrupted = signum

        old = {}
        for signum in (signal.SIGINT, signal.SIGTERM):
            try:
                old[signum] = signal.signal(signum, on_signal)
            except (ValueError, TypeError):  # not in a Python-managed main thread
                pass
        return old

    @staticmethod
    def _restore_interrupt(old) -> None:
        import signal
        for signum, handler in old.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def run_system(system: System, observers: Sequence[Observer] = (), progress: bool = False,
               profile: bool = False, csv: Optional[Path] = None,
               kernel: Optional[bool] = None, real_time: Optional[float] = None,
               feeds: Optional[Dict[str, np.ndarray]] = None) -> RunResult:
    """Run a checked system to its stop time (or first failure); `csv`: the file the
    record is streamed to as the run goes (see Recorder); `kernel`, `real_time`, `feeds`:
    see Master."""
    master = Master(system, profile=profile, csv=csv, kernel=kernel, real_time=real_time,
                    feeds=feeds)
    if progress:
        master.observers.append(Progress(master))
    master.observers.extend(observers)
    return master.run()
