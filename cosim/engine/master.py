"""The co-simulation master: initialise, exchange, step at a fixed communication step.

Roles as in libcosim: the :class:`Master` connects and steps (setup, initialise, step, in
that order); a :class:`Coupling` decides how one macro step exchanges values (Gauss-Seidel,
Jacobi, or iterative with FMU state rollback); :class:`Observer` objects receive each
completed step (the :class:`Recorder` records, :class:`Progress` draws a bar) and scoring is
done on the record afterwards (``cosim.results.metrics``).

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

import array
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from cosim.engine.fmi import Fmu, FmuError
from cosim.errors import Terminated
from cosim.formats.scenario import ScenarioError
from cosim.engine.system import Port, System

__all__ = ["Master", "RunResult", "Observer", "Recorder", "RecordError", "Progress", "DivergenceGuard",
           "Coupling", "GaussSeidel", "Jacobi", "Iterative", "COUPLINGS", "register_coupling",
           "run_system"]


# ---------------------------------------------------------------------------- observers
class Observer:
    """Receives the run's events; override what you need."""

    def started(self, master: "Master") -> None:
        """After initialisation: master.t is the start time, master.y the initial values."""

    def stepped(self, master: "Master", k: int) -> None:
        """After macro step k (1-based count of completed steps; master.t reached)."""

    def finished(self, master: "Master", error: Optional[BaseException]) -> None:
        """After the last step, or after a failure (error set)."""


class RecordError(Exception):
    """Writing the record failed (disk full, results folder gone, any OSError): raised by
    the Recorder out of the step that filled its buffer, which ends the run there; the
    rows reached so far are kept (in memory if the spill file failed too)."""

    def __init__(self, path, exc: OSError, t: Optional[float] = None):
        self.path, self.os_error, self.time = path, exc, t
        where = f"; the run stopped at t = {t:.6g} s" if t is not None else \
            " at the end of the run"
        super().__init__(f"could not write the record {path}: {exc.strerror or exc}{where} "
                         f"(the rows reached are kept)")


class Recorder(Observer):
    """Records the system's recorded ports at every `every`-th communication point (row 0:
    the initial exchange; the last point reached is always recorded) and streams them to
    disk as the run goes, so memory does not grow with the number of steps.

    Rows gather in a buffer of CHUNK rows; each full buffer is appended to an unlinked
    binary spill file (float64, for the run's result: :meth:`arrays` maps it) and, when
    `csv` is given, to that CSV's part file (NAME.part.csv, cosim.results.files' format),
    flushed to the OS in one write: a process killed at any point leaves a valid CSV up to
    the last flushed chunk there. At the end the part file is renamed to `csv`. A failed
    write (disk full, folder or file deleted: the file's link count drops to 0) keeps the
    error in ``csv_error``, removes the part file and raises RecordError out of the step,
    so the run ends there; a spill write that fails keeps its rows in memory instead, so
    :meth:`arrays` still returns every row and the caller writes them elsewhere.
    All of this is per flush, never per step. The rows of a buffer are the steps k0,
    k0 + every, ...: a row's time is computed at the flush (start + k h, as the master's
    t), nothing but the values is stored per step."""

    CHUNK = 512

    def __init__(self, master: "Master", csv: Optional[Path] = None, every: int = 1):
        self.index = np.array([master.index[p.key] for p in master.system.record], dtype=np.intp)
        self.names = [p.key for p in master.system.record]
        self.units = [p.unit for p in master.system.record]
        self.every = max(1, int(every))
        if self.every == 1:
            self.stepped = self._stepped_each  # no stride test on the hot path
        self.start, self.h = master.start, master.h
        self.buf = np.empty((self.CHUNK, len(self.index)))
        self._rows = list(self.buf)           # one view per row: no slicing per step
        self.n = 0                            # rows in the buffer
        self.k0 = 0                           # step count of the buffer's first row
        self.flushed = 0                      # rows written out
        self.last_k = -1                      # step count of the last row written out
        self.csv_path = Path(csv) if csv is not None else None
        self.csv_error: Optional[OSError] = None
        self._csv = None
        self._spill = None
        self._spilled = 0                     # rows in the spill file
        self._spill_error: Optional[OSError] = None
        self._held: List[np.ndarray] = []     # rows the spill file could not take
        self._raised = False
        if self.csv_path is not None:  # opened now: an unwritable folder fails before stepping
            from cosim.results.files import csv_header, part_path
            self._part = part_path(self.csv_path)
            self._csv = self._part.open("w", encoding="utf-8", newline="\n")
            self._csv.write(csv_header(self.names, self.units) + "\n")
            self._csv.flush()

    @property
    def rows(self) -> int:
        """Rows recorded so far."""
        return self.flushed + self.n

    @property
    def error(self) -> Optional[OSError]:
        """The first write that failed, of the CSV or of the spill file."""
        return self.csv_error or self._spill_error

    def started(self, master):
        import tempfile
        self._spill = tempfile.TemporaryFile(  # unbuffered: a failed write leaves nothing
            prefix="cosim-record-", buffering=0,  # pending, and the rows are counted exactly
            dir=self.csv_path.parent if self.csv_path else None)
        self.k0 = 0
        self.stepped(master, 0)

    def stepped(self, master, k):
        if k % self.every:
            return
        n = self.n
        master.y.take(self.index, out=self._rows[n], mode="clip")
        self.n = n + 1
        if n + 1 == self.CHUNK:
            self.flush(master)

    def _stepped_each(self, master, k):  # stepped() for every = 1: this runs every step
        n = self.n
        master.y.take(self.index, out=self._rows[n], mode="clip")
        self.n = n + 1
        if n + 1 == self.CHUNK:
            self.flush(master)

    def finished(self, master, error):
        self.flush()
        if error is None and self.last_k != master.k:  # the last point, off the stride
            self.k0 = master.k
            master.y.take(self.index, out=self._rows[0], mode="clip")
            self.n = 1
            self.flush(stride=0)
        if self._csv is not None:
            try:
                self._csv.close()
                if self.csv_error is None:
                    import os
                    os.replace(self._part, self.csv_path)  # whole: now under its name
            except OSError as exc:
                self._csv_failed(exc)
            self._csv = None

    def _csv_failed(self, exc: OSError) -> None:
        self.csv_error = self.csv_error or exc
        try:
            self._csv.close()
        except OSError:
            pass
        try:  # a cut file must not pass for the results: they go to a fallback folder
            self._part.unlink()
        except OSError:
            pass

    def _keep(self, table: np.ndarray) -> None:
        """Append rows to the spill file, or hold them in memory if it cannot take them."""
        if self._spill_error is None:
            data = memoryview(np.ascontiguousarray(table)).cast("B")
            try:
                while data:
                    data = data[self._spill.write(data):]
                self._spilled += len(table)
                return
            except OSError as exc:
                self._spill_error = exc
                try:  # drop the cut row: the file holds whole rows only
                    self._spill.truncate(self._spilled * table.shape[1] * 8)
                except OSError:
                    pass
        self._held.append(table)

    def flush(self, master: Optional["Master"] = None, stride=None):
        """Write out the buffer; from a step (`master` given), raise RecordError on the
        first failed write, which ends the run."""
        n = self.n
        if not n or self._spill is None:
            return
        k = self.k0 + (self.every if stride is None else stride) * np.arange(n)
        table = np.column_stack([self.start + k * self.h, self.buf[:n]])
        self._keep(table)
        self.last_k = int(k[-1])
        self.k0 = self.last_k + self.every
        self.flushed += n
        self.n = 0
        if self._csv is not None and self.csv_error is None:
            import io
            import os
            text = io.StringIO()
            np.savetxt(text, table, delimiter=",", fmt="%.10g")
            try:  # one write of whole rows, then to the OS: a kill leaves whole lines
                self._csv.write(text.getvalue())
                self._csv.flush()
                if os.fstat(self._csv.fileno()).st_nlink == 0:
                    import errno
                    raise FileNotFoundError(errno.ENOENT, "deleted during the run (its "
                                            "folder removed?)")
            except OSError as exc:
                self._csv_failed(exc)
        if master is not None and self.error is not None and not self._raised:
            self._raised = True
            raise RecordError(self.csv_path if self.csv_error else "spill file", self.error,
                              self.start + self.last_k * self.h)

    def arrays(self):
        """(time, data) of every row recorded, mapped from the spill file (copy on write:
        pages are read from disk as they are used, not held in memory), with the rows it
        could not take after them."""
        width = 1 + len(self.index)
        if self._spill is None or not self.rows:
            return np.zeros(0), np.zeros((0, len(self.index)))
        table = np.memmap(self._spill, dtype=float, mode="c", shape=(self._spilled, width)) \
            if self._spilled else np.zeros((0, width))
        if self._held:
            table = np.concatenate([table, *self._held])
        return table[:, 0], table[:, 1:]


class DivergenceGuard(Observer):
    """Stops a run the moment it diverges, by the scenario's own definition of unstable
    ([expect] stable = true: the actual force exceeds ``stable_force_factor`` times the peak
    desired force), so that a diverging coupling (issue 6: the naive force-hold scheme on a
    rigid surface) ends with a message naming the signal, its value and the bound, and the
    record keeps every step up to it (finite values), instead of running on or overflowing.
    The peak desired force is the running maximum (at least 1 mN, as the post-run check).
    Whatever the desired force, an actual force above ``stable_force_limit`` (10 N: twenty
    times what the beam carries) is divergence too: an absurd desired force (1e9 N) must not
    make the check blind."""

    def __init__(self, master: "Master"):
        sc = master.system.scenario
        ports = master.system.metric_ports
        self.factor = sc.expect.stable_force_factor
        self.limit = sc.expect.stable_force_limit
        self.actual = ports["force_actual"]
        self.i_actual = master.index[self.actual.key]
        desired = ports.get("force_desired")
        self.i_desired = master.index[desired.key] if desired is not None else None
        self.peak = 1e-3

    def stepped(self, master, k):
        y = master.y
        if self.i_desired is not None:
            d = abs(float(y[self.i_desired]))
            if d > self.peak:
                self.peak = d
        f = abs(float(y[self.i_actual]))
        if f > self.limit:
            raise FmuError(self.actual.instance, "divergence check", None, time=master.t,
                           detail=f"the run diverged: {self.actual.key} = {f:.4g} N exceeds "
                                  f"the absolute limit of {self.limit:g} N ([expect] "
                                  f"stable_force_limit); the record ends here")
        if f > self.factor * self.peak:
            raise FmuError(self.actual.instance, "divergence check", None, time=master.t,
                           detail=f"the run diverged: {self.actual.key} = {f:.4g} N exceeds "
                                  f"{self.factor:g} x the peak desired force so far "
                                  f"({self.peak:.4g} N) ([expect] stable): the signature of "
                                  f"an unstable coupling (a contact force held over the "
                                  f"step needs k H^2 / m < 4, docs/fidelity.md); the "
                                  f"record ends here")


class Progress(Observer):
    """A tqdm bar in simulated seconds; it appears only when the run takes longer than
    `delay` seconds of wall time (tqdm's delay), and is updated every `stride` steps."""

    def __init__(self, master: "Master", delay: float = 1.0, stride: int = 250, desc=None,
                 file=None, **tqdm_options):
        self.file = file  # default: stderr
        # disable=None: no bar when the stream is not a terminal (logs, CI)
        self.options = {"leave": False, "dynamic_ncols": True, "disable": None, **tqdm_options}
        self.stride = stride
        self.delay = delay
        self.desc = desc or master.system.scenario.name
        self.bar = None
        self.last = 0

    def started(self, master):
        import sys

        from tqdm import tqdm
        # tqdm's block characters raise UnicodeEncodeError on a non-UTF-8 stream
        fp = self.file or sys.stderr
        enc = (getattr(fp, "encoding", None) or "").lower().replace("-", "")
        self.bar = tqdm(total=round(master.stop - master.start, 9), unit="s", delay=self.delay,
                        ascii=not enc.startswith("utf"), file=fp,
                        desc=self.desc, **self.options,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s "
                                   "[{elapsed}<{remaining}]")

    def stepped(self, master, k):
        if k - self.last >= self.stride:
            self.bar.update(round((k - self.last) * master.h, 9))
            self.last = k

    def finished(self, master, error):
        if self.bar is not None:
            self.bar.update(round((master.k - self.last) * master.h, 9))
            self.bar.close()


# ---------------------------------------------------------------------------- couplings
class Coupling:
    """How one macro step from t over h is taken. The hook for the coupling options of
    issue 6: subclass, implement :meth:`step`, and register it with
    :func:`register_coupling` so that ``[simulation] coupling = "name"`` selects it."""

    name = "coupling"

    def prepare(self, master: "Master") -> None:
        """Once, after initialisation."""

    def step(self, master: "Master", t: float, h: float) -> None:
        raise NotImplementedError


class GaussSeidel(Coupling):
    """Each instance, in stepping order, gets the newest values of its sources."""

    name = "gauss-seidel"

    def step(self, master, t, h):
        y = master.y
        take = y.take
        for u in master.units:
            if u.n_in:
                take(u.src, out=u.u, mode="clip")
                u.fmu.set_inputs()
            if u.slow_in:
                u.set_slow_inputs(y)
            u.fmu.do_step(t, h)
            u.fmu.get_outputs()
            if u.slow_out:
                u.get_slow_outputs(y)
            s = u.yview.dot(u.ones)
            if s - s != 0.0:
                master.non_finite(u, t + h)


class Jacobi(Coupling):
    """Every instance gets its sources' values at t: all inputs first, then all steps."""

    name = "jacobi"

    def step(self, master, t, h):
        y = master.y
        take = y.take
        for u in master.units:
            if u.n_in:
                take(u.src, out=u.u, mode="clip")
        for u in master.units:
            if u.n_in:
                u.fmu.set_inputs()
            if u.slow_in:
                u.set_slow_inputs(y)
            u.fmu.do_step(t, h)
        for u in master.units:
            u.fmu.get_outputs()
            if u.slow_out:
                u.get_slow_outputs(y)
            s = u.yview.dot(u.ones)
            if s - s != 0.0:
                master.non_finite(u, t + h)


class Iterative(Coupling):
    """Repeat each macro step with FMU state rollback until the exchanged values converge
    (relative change <= tolerance, at most max_iterations sweeps): the inputs of each
    repetition are the previous sweep's values at t + h, so the fixed point is the
    implicit (end-of-step) coupling. Each sweep is Gauss-Seidel or Jacobi.

    Which instances are repeated (issue 6): those that exchange values in both directions
    with an instance whose outputs depend directly on its inputs (an algebraic loop at the
    communication points: here plant <-> environment), or every instance when there is no
    such loop. The others are stepped once per macro step, in their place in the stepping
    order: before the loop if they come before all its instances, after it has converged
    otherwise. That keeps a sampled controller a sampled controller: its inputs are the
    samples at the communication point and its held outputs act over the step to come;
    repeating it with values from the end of the step would make it act on measurements it
    has not taken yet (a non-causal controller, not the one the scenario describes).

    A repeated step hands the plant the law the environment reported at the previous sweep's
    END tip, with that tip as its law point (law_x, law_y): the plant re-bases it to its own
    start tip (port contract), so the fixed point is the law linearised at the end of the
    step (a linear surface reports the same law: converged at the second sweep).
    """

    name = "iterative"

    def __init__(self, sweep: Coupling, max_iterations: int = 10, tolerance: float = 1e-9):
        self.sweep = sweep
        self.jacobi = isinstance(sweep, Jacobi)
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self.iterations: List[int] = []
        self.unconverged = 0

    @staticmethod
    def loop_instances(system: System) -> List[str]:
        """Instance names in a direct-feedthrough exchange loop (class docstring), in
        stepping order; all instances if there is none."""
        from cosim.engine.system import _dependencies
        feeds: Dict[str, set] = {n: set() for n in system.order}     # target -> sources
        for c in system.connections:
            feeds[c.target.instance].add(c.source.instance)
        loop = set()
        for n in system.order:
            deps = _dependencies(system.fmus[n])
            through = set()
            for d in deps.values():
                through |= set(system.fmus[n].variables) if d is None else d
            if not through:
                continue
            senders = {c.source.instance for c in system.connections
                       if c.target.instance == n and c.target.name in through}
            receivers = {m for m in system.order if n in feeds[m]}
            both = (senders & receivers) - {n}
            if both:
                loop |= both | {n}
        return [n for n in system.order if n in loop] or list(system.order)

    def prepare(self, master):
        names = self.loop_instances(master.system)
        units = master.units
        self.group = [u for u in units if u.name in names]
        first = units.index(self.group[0])
        self.before = [u for u in units[:first] if u.name not in names]
        self.after = [u for u in units[first:] if u.name not in names]
        for u in self.group:
            if not u.fmu.can_get_set_state:
                raise FmuError(u.name, "fmi2GetFMUstate", None,
                               detail=f"{u.fmu.model_identifier} cannot get and set its FMU "
                                      "state (canGetAndSetFMUstate is false), which iterative "
                                      "coupling needs")
        self.states = [None] * len(self.group)
        group_keys = {n for n in names}
        src = [master.index[c.source.key] for c in master.system.connections
               if c.target.instance in group_keys and c.target.type == "Real"
               and c.source.instance in group_keys]
        self.exchanged = np.unique(np.array(src, dtype=np.intp))
        self.previous = np.empty(len(self.exchanged))

    def step(self, master, t, h):
        y = master.y
        for u in self.before:
            _step_unit(master, u, t, h)
        for i, u in enumerate(self.group):
            self.states[i] = u.fmu.get_state(self.states[i])
        for it in range(1, self.max_iterations + 1):
            y.take(self.exchanged, out=self.previous, mode="clip")
            if self.jacobi:
                for u in self.group:
                    if u.n_in:
                        y.take(u.src, out=u.u, mode="clip")
                for u in self.group:
                    _step_unit(master, u, t, h, take=False)
            else:
                for u in self.group:
                    _step_unit(master, u, t, h)
            now = y[self.exchanged]
            if it > 1 and np.all(np.abs(now - self.previous)
                                 <= self.tolerance * np.maximum(1.0, np.abs(now))):
                break
            if it == self.max_iterations:
                self.unconverged += 1
                break
            for i, u in enumerate(self.group):
                u.fmu.set_state(self.states[i])
        self.iterations.append(it)
        for u in self.after:
            _step_unit(master, u, t, h)

    def finish(self, master):
        for i, u in enumerate(getattr(self, "group", ())):
            if self.states[i] is not None:
                try:
                    u.fmu.free_state(self.states[i])
                except FmuError:
                    pass


def _step_unit(master, u, t, h, take=True):
    """One instance's share of a Gauss-Seidel macro step: inputs (from master.y unless
    already taken), fmi2DoStep, outputs, the finite check."""
    y = master.y
    if u.n_in:
        if take:
            y.take(u.src, out=u.u, mode="clip")
        u.fmu.set_inputs()
    if u.slow_in:
        u.set_slow_inputs(y)
    u.fmu.do_step(t, h)
    u.fmu.get_outputs()
    if u.slow_out:
        u.get_slow_outputs(y)
    s = u.yview.dot(u.ones)
    if s - s != 0.0:
        master.non_finite(u, t + h)


COUPLINGS: Dict[str, Callable] = {}


def register_coupling(name: str, factory: Callable) -> None:
    """factory(master) -> Coupling; selected by [simulation] coupling = name."""
    COUPLINGS[name] = factory


def _explicit(master):
    return Jacobi() if master.algorithm == "jacobi" else GaussSeidel()


def _iterative(master):
    sim = master.system.scenario.simulation
    return Iterative(_explicit(master), sim.max_iterations, sim.tolerance)


# the port contract's local impedance law is exchanged explicitly: nothing more to do here
register_coupling("local-impedance", _explicit)
register_coupling("iterative", _iterative)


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


# ---------------------------------------------------------------------------- results
@dataclass
class RunResult:
    scenario: object                   # cosim.formats.scenario.Scenario
    names: List[str]                   # recorded 'instance.variable'
    units: List[Optional[str]]
    time: np.ndarray                   # [s], rows recorded
    data: np.ndarray                   # (rows, len(names))
    status: str                        # "completed" or "failed"
    error: Optional[str]
    t_end: float                       # last communication point reached [s]
    wall_time_s: float                 # stepping only (initialisation excluded)
    setup_time_s: float
    order: List[str]
    algorithm: str
    coupling: str
    warnings: List[str] = field(default_factory=list)
    unconnected: List[str] = field(default_factory=list)
    profile: Optional[dict] = None
    iterations: Optional[List[int]] = None
    interrupted: bool = False          # stopped by Ctrl-C (SIGINT) or SIGTERM
    signal: Optional[int] = None       # which one (signal.SIGINT or signal.SIGTERM)
    csv: Optional[Path] = None         # the file the record was streamed to
    record_error: Optional[OSError] = None   # writing the CSV failed (the record is whole)
    notes: List[str] = field(default_factory=list)   # where results went instead
    loop: str = "python"               # what stepped: "kernel" (C) or "python (why)"

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    @property
    def simulated_s(self) -> float:
        return self.t_end - self.scenario.simulation.start

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def column(self, key: str) -> np.ndarray:
        return self.data[:, self.names.index(key)]


# ---------------------------------------------------------------------------- master
class Master:
    """Steps the system of a scenario. Use :meth:`run`, or initialize/step/close."""

    def __init__(self, system: System, observers: Sequence[Observer] = (),
                 profile: bool = False, csv: Optional[Path] = None,
                 kernel: Optional[bool] = None):
        self.system = system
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
        self.y = np.zeros(len(self.ports))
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
            u.src = np.array([index[c.source.key] for c in real_in], dtype=np.intp)
            u.u = np.zeros(len(real_in))
            u.n_in = len(real_in)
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
            u._real_in_vrs = [c.target.variable.valueReference for c in real_in]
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
        self.coupling.step(self, self.t, self.h)
        self.k += 1
        self.t = self.start + self.k * self.h
        for ob in self.observers:
            ob.stepped(self, self.k)

    def close(self):
        for u in self.units:
            u.fmu.close()

    # -- profiled stepping (cosim bench)
    def _profiled_loop(self, n: int):
        """Gauss-Seidel/Jacobi loop instrumented per FMU call. Returns (calls, total):
        (steps, units, 2) ns in [exchange calls (set+get), do_step], and (steps,) total.
        The clock readings are appended to one flat array as the run goes (an append costs
        a fraction of a numpy element store) and differenced once at the end."""
        nu = len(self.units)
        marks = array.array("q")
        mark = marks.append
        clock = time.perf_counter_ns
        y, units, h = self.y, self.units, self.h
        take = y.take
        jacobi = self.algorithm == "jacobi"
        observers = self.observers
        k0 = self.k
        for _ in range(n):
            t = self.t
            mark(clock())
            if jacobi:  # per step: start, (a, b, c) per unit, (a, d) per unit, end
                for u in units:
                    if u.n_in:
                        take(u.src, out=u.u, mode="clip")
                for u in units:
                    a = clock()
                    if u.n_in:
                        u.fmu.set_inputs()
                    b = clock()
                    u.fmu.do_step(t, h)
                    c = clock()
                    mark(a)
                    mark(b)
                    mark(c)
                for u in units:
                    a = clock()
                    u.fmu.get_outputs()
                    d = clock()
                    mark(a)
                    mark(d)
                    s = u.yview.dot(u.ones)
                    if s - s != 0.0:
                        self.non_finite(u, t + h)
            else:  # per step: start, (a, b, c, d) per unit, end
                for u in units:
                    if u.n_in:
                        take(u.src, out=u.u, mode="clip")
                    a = clock()
                    if u.n_in:
                        u.fmu.set_inputs()
                    b = clock()
                    u.fmu.do_step(t, h)
                    c = clock()
                    u.fmu.get_outputs()
                    d = clock()
                    mark(a)
                    mark(b)
                    mark(c)
                    mark(d)
                    s = u.yview.dot(u.ones)
                    if s - s != 0.0:
                        self.non_finite(u, t + h)
            self.k += 1
            self.t = self.start + self.k * h
            for ob in observers:
                ob.stepped(self, self.k)
            mark(clock())
            if self.interrupted:  # the steps so far are timed: run() raises after
                break
        return _profile_calls(np.frombuffer(marks, dtype=np.int64), self.k - k0, nu, jacobi)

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
                                    for ob in self.observers):
            why = "an observer that must see every step"
        elif not kernel.available():
            why = kernel.reason()
        if why:
            self.loop = f"python ({why})"
            return None
        self.loop = "kernel"
        return kernel.Kernel(self, jacobi=type(sweep) is Jacobi, iterative=iterative,
                             guard=guards[0] if guards else None,
                             progress=[ob for ob in self.observers if isinstance(ob, Progress)])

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
            try:
                if self.interrupted:  # during initialisation: the initial point is recorded
                    raise KeyboardInterrupt
                if self.profile:
                    if self.coupling_name != "local-impedance" or any(
                            u.slow_in or u.slow_out for u in self.units):
                        raise ScenarioError("profiling (cosim bench) supports the explicit "
                                            "coupling of Real variables only")
                    if self._kernel is not None:  # the same clock marks, taken in C
                        timing = _profile_calls(self._kernel.run(self.n_steps, profile=True),
                                                self.k, len(self.units), self._kernel.jacobi)
                    else:
                        timing = self._profiled_loop(self.n_steps)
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
            except (KeyboardInterrupt, RecordError) as exc:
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
        profile = None
        if timing is not None:
            profile = _profile_summary(self, *timing)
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
            record_error=rec.csv_error, loop=self.loop)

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


def _profile_calls(marks: np.ndarray, n: int, nu: int, jacobi: bool):
    """(calls, total) of n profiled steps from their clock marks (ns; per step: start,
    (a, b, c) per unit at set/step and (a, d) per unit at get under Jacobi, (a, b, c, d)
    per unit under Gauss-Seidel, end): calls (steps, units, 2) ns in [exchange calls
    (set+get), do_step], total (steps,) ns."""
    m = marks.reshape(n, -1)
    calls = np.zeros((n, nu, 2), dtype=np.int64)
    if jacobi:
        a, b, c = m[:, 1:1 + 3 * nu:3], m[:, 2:2 + 3 * nu:3], m[:, 3:3 + 3 * nu:3]
        ga, gd = m[:, 1 + 3 * nu:-1:2], m[:, 2 + 3 * nu:-1:2]
        calls[:, :, 0] = (b - a) + (gd - ga)
    else:
        a, b, c, d = (m[:, i:i + 4 * nu:4] for i in (1, 2, 3, 4))
        calls[:, :, 0] = (b - a) + (d - c)
    calls[:, :, 1] = c - b
    return calls, m[:, -1] - m[:, 0]


def _profile_summary(master: Master, calls: np.ndarray, total: np.ndarray) -> dict:
    """Medians over the completed steps, in microseconds."""
    n = master.k
    calls, total = calls[:n], total[:n]
    fmu_ns = calls.sum(axis=2)                    # (steps, units)
    master_ns = total - fmu_ns.sum(axis=1)
    per = {}
    for j, u in enumerate(master.units):
        per[u.name] = {
            "do_step_us": float(np.median(calls[:, j, 1]) / 1e3),
            "get_set_us": float(np.median(calls[:, j, 0]) / 1e3),
            "total_us": float(np.median(fmu_ns[:, j]) / 1e3),
        }
    m = float(np.median(master_ns) / 1e3) if n else math.nan
    return {
        "steps": int(n),
        "step_us": float(np.median(total) / 1e3) if n else math.nan,
        "master_us": m,
        "master_per_fmu_us": m / len(master.units),
        "master_p90_us": float(np.percentile(master_ns, 90) / 1e3) if n else math.nan,
        "fmus": per,
    }


def run_system(system: System, observers: Sequence[Observer] = (), progress: bool = False,
               profile: bool = False, csv: Optional[Path] = None,
               kernel: Optional[bool] = None) -> RunResult:
    """Run a checked system to its stop time (or first failure); `csv`: the file the
    record is streamed to as the run goes (see Recorder); `kernel`: see Master."""
    master = Master(system, profile=profile, csv=csv, kernel=kernel)
    if progress:
        master.observers.append(Progress(master))
    master.observers.extend(observers)
    return master.run()
