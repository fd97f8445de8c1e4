"""Watching and steering a run while it goes: real-time pacing, fed inputs, live hooks.

:class:`Pacer` paces the steps to the wall clock (``cosim run --real-time FACTOR``): step k
ends no earlier than its deadline t0 + k h / FACTOR, measured from the start, so a late step
is followed by steps that catch up instead of a lateness that accumulates. The C kernel
sleeps to the deadlines itself (csrc/master_kernel.c); the Python loop does the same here.

:class:`Steering` is the observer a live client (``cosim serve``) attaches: every
``stride`` steps (the kernel then steps in calls of at most ``stride`` steps, and nothing
else changes on its hot path) it applies the overrides queued from other threads, hands the
newest values to ``on_sample``, waits while paused and stops the run when asked. Every
override is kept with its time (``log``), which the run's JSON records.

An override is of a fed input (an input nothing drives, given a table of one value per step
by the master: ``Master(feeds=...)``, the rest of which the override writes) or of a
tunable parameter (set between steps, as FMI 2.0 allows for tunable parameters).
"""
from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from cosim.engine.observers import Observer

if TYPE_CHECKING:
    from cosim.engine.master import Master

__all__ = ["Pacer", "Steering", "StopRun"]


class StopRun(Exception):
    """Raised out of a step by a Steering asked to stop: the run ends there, its record
    kept (the master reports it as stopped, not as failed by an FMU)."""


class Pacer:
    """Real-time pacing at `factor` simulated seconds per wall-clock second, and the
    lateness of each step (s, 0 when on time) against its absolute deadline."""

    def __init__(self, factor: float):
        if not (factor > 0) or factor != factor or factor == float("inf"):
            raise ValueError(f"real-time factor {factor!r}: expected a number > 0")
        self.factor = float(factor)
        self.t0_ns = 0
        self.h = 0.0
        self._late: List[np.ndarray] = []
        self.overrun = 0.0   # the longest step's work beyond its budget (s), if any
        self.paused_s = 0.0

    def start(self, h: float) -> None:
        self.h = h
        self.t0_ns = time.monotonic_ns()

    def shift(self, seconds: float) -> None:
        """Move the deadlines on by a pause, so that the run does not race to catch up."""
        self.t0_ns += int(round(seconds * 1e9))
        self.paused_s += seconds

    def add(self, late: np.ndarray, overrun: float) -> None:
        if len(late):
            self._late.append(np.array(late, dtype=float))
        self.overrun = max(self.overrun, overrun)

    def deadline_ns(self, k: int) -> int:
        return self.t0_ns + int(round(k * self.h / self.factor * 1e9))

    def step_done(self, k: int, t_work_ns: int) -> None:
        """The Python loop's pacing after step k (the kernel does this in C)."""
        deadline = self.deadline_ns(k)
        now = time.monotonic_ns()
        self.overrun = max(self.overrun, (now - t_work_ns) * 1e-9 - self.h / self.factor)
        if now < deadline:
            while True:  # time.sleep may wake early on some systems: to the deadline
                left = deadline - time.monotonic_ns()
                if left <= 0:
                    break
                time.sleep(left * 1e-9)
            self._late.append(np.zeros(1))
        else:
            self._late.append(np.array([(now - deadline) * 1e-9]))

    @property
    def lateness(self) -> np.ndarray:
        """The lateness of every step taken (s), in order."""
        return np.concatenate(self._late) if self._late else np.zeros(0)

    def summary(self) -> Dict[str, float]:
        """The run JSON's ``real_time`` object."""
        late = self.lateness
        n_late = int(np.count_nonzero(late > 0))
        doc = {"factor": self.factor, "steps": int(late.size), "steps_late": n_late,
               "lateness_p50_s": float(np.percentile(late, 50)) if late.size else 0.0,
               "lateness_p99_s": float(np.percentile(late, 99)) if late.size else 0.0,
               "lateness_max_s": float(late.max()) if late.size else 0.0,
               "worst_overrun_s": float(self.overrun) if late.size else 0.0,
               "paused_s": self.paused_s,
               "final_lateness_s": float(late[-1]) if late.size else 0.0}
        return doc

    def warning(self) -> Optional[str]:
        """A sentence when the run fell behind its deadlines, else None."""
        s = self.summary()
        if not s["steps_late"]:
            return None
        return (f"real time x{self.factor:g}: {s['steps_late']} of {s['steps']} steps ended "
                f"after their deadline (worst by {s['lateness_max_s'] * 1e3:.3g} ms, p99 "
                f"{s['lateness_p99_s'] * 1e3:.3g} ms); the machine fell behind the clock")


class Steering(Observer):
    """Live control of a run from another thread (see the module docstring).

    `stride`: steps between hooks; `on_sample(t, values)`: called at each hook with the
    simulation time and the values of the recorded ports (a copy, in ``names`` order);
    `feeds`: name -> the master's table of a fed input (set by the master)."""

    def __init__(self, stride: int = 25, on_sample: Optional[Callable] = None,
                 watch: Sequence[str] = ()):
        self.stride = max(1, int(stride))
        self.watch = list(watch)           # more ports to sample, where the master has them
        self.on_sample = on_sample
        self.names: List[str] = []
        self.log: List[Dict] = []          # every override applied: t, name, value
        self._lock = threading.Lock()
        self._pending: List[Tuple[str, float]] = []
        self._run = threading.Event()
        self._run.set()
        self._stop = False
        self._index = None
        self._tables: Dict[str, np.ndarray] = {}
        self._params: Dict[str, Tuple[object, object]] = {}
        self.t = 0.0

    # -- from any thread
    def pause(self) -> None:
        self._run.clear()

    def resume(self) -> None:
        self._run.set()

    def stop(self) -> None:
        self._stop = True
        self._run.set()

    @property
    def paused(self) -> bool:
        return not self._run.is_set()

    def override(self, name: str, value: float) -> None:
        """Queue an override of `name` (a fed input or a tunable parameter, checked by
        :meth:`targets`), applied at the next hook."""
        with self._lock:
            self._pending.append((name, float(value)))

    def targets(self) -> List[str]:
        """What can be overridden: the fed inputs, then the tunable Real parameters."""
        return list(self._tables) + list(self._params)

    # -- from the run
    def started(self, master: "Master") -> None:
        rec = master.recorder
        extra = [k for k in self.watch if k in master.index and k not in rec.names]
        self._index = np.concatenate([rec.index, np.array([master.index[k] for k in extra],
                                                          dtype=np.intp)])
        self.names = list(rec.names) + extra
        self._tables = {key: table for key, (_slot, table) in master.feed_tables.items()}
        self._params = {}
        for u in master.units:
            for v in u.fmu.md.modelVariables:
                if v.causality == "parameter" and v.variability == "tunable" and v.type == "Real":
                    self._params[f"{u.name}.{v.name}"] = (u.fmu, v)
        self.t = master.t
        if self.on_sample is not None:  # the initial point; a stop asked is heeded at the
            self.on_sample(master.t, master.y[self._index].copy())  # first step's hook

    def stepped(self, master: "Master", k: int) -> None:  # the Python loop only
        if k % self.stride == 0:
            self.batch(master)

    def batch(self, master: "Master") -> None:
        self.t = master.t
        if self._pending:
            with self._lock:
                pending, self._pending = self._pending, []
            for name, value in pending:
                self._apply(master, name, value)
        if self.on_sample is not None:
            self.on_sample(master.t, master.y[self._index].copy())
        if not self._run.is_set():
            t0 = time.monotonic()
            self._run.wait()
            if master.pacer is not None:
                master.pacer.shift(time.monotonic() - t0)
        if self._stop:
            raise StopRun(f"stopped at t = {master.t:.6g} s (by request)")

    def _apply(self, master: "Master", name: str, value: float) -> None:
        if name in self._tables:
            self._tables[name][master.k:] = value  # from the next step on
        elif name in self._params:
            fmu, v = self._params[name]
            fmu.set_value(v, value)
        else:
            return
        self.log.append({"t": master.t, "name": name, "value": value})
