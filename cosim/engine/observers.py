"""The observers of a run (libcosim's observer role): each receives the run's events from
the :class:`cosim.engine.master.Master` (started, every completed step, finished).

:class:`Recorder` records the recorded ports and streams them to disk, :class:`DivergenceGuard`
stops a diverging run, :class:`Progress` draws a bar; scoring is done on the record
afterwards (``cosim.results.metrics``).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, List, Optional

import numpy as np

from cosim.engine.fmu_host import FmuError

if TYPE_CHECKING:
    from cosim.engine.master import Master

__all__ = ["Observer", "Recorder", "RecordError", "DivergenceGuard", "Progress"]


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
        if not 1 <= every <= 2 ** 62:  # the C kernel's int64 stride (k % every): no wrap to 0
            raise ValueError(f"record stride of {every!r} steps is outside 1 .. 2**62")
        self.every = int(every)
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
    desired force), so that a diverging coupling (the naive force-hold scheme on a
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
        named = sc.metrics.force_desired
        self.missing = f" = {named} does not exist" if named and desired is None else ""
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
        if f > self.factor * self.peak and self.i_desired is None:
            # not an unstable coupling: nothing says what force is asked for
            raise FmuError(self.actual.instance, "divergence check", None, time=master.t,
                           detail=f"{self.actual.key} = {f:.4g} N exceeds {self.factor:g} x "
                                  f"the 1 mN floor of the peak desired force ([expect] "
                                  f"stable), but no output is connected as the desired "
                                  f"force ([metrics] force_desired{self.missing}): name it "
                                  f"there; the record ends here")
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
