"""The C stepping kernel: the master's stepping loop, many steps per call.

Profiled (callgrind and py-spy on rigid-30s with the native FMUs), the Python loop spends
most of a macro step outside the FMUs: per FMU and step, three ctypes calls (each about
1 us of argument conversion and dispatch), a ``take``, a dot product, the observers'
method calls and the loop's own bytecode. ``csrc/master_kernel.c`` runs the same calls on
the same buffers from C: :class:`Kernel` hands it each FMU's own fmi2 function pointers
(:meth:`cosim.engine.fmu_host.Fmu.kernel_binding`), the master's buffer ``y`` and index
arrays, the recorder's row buffer and the divergence guard's bounds, and calls it for a
batch of steps. It comes back to Python at the end of a batch (``BATCH`` steps: Ctrl-C,
the progress bar), when the recorder's buffer is full (its flush), and at once at a
non-OK status, a non-finite output or a divergence, which are then reported by the same
Python code as the Python loop's (Fmu._status, Master.non_finite, DivergenceGuard), so a
failure reads the same and the record ends at the same step.

The library is compiled on first use into the per-user cache, as the FMUs' C hot paths
are (fmus/common/clib.py: ``FLEXPM_NATIVE=0`` disables both); ``COSIM_KERNEL=0``
disables only this one. It covers Gauss-Seidel and Jacobi, explicit and iterative (with
FMU state rollback). Without it, or for what it does not cover (Integer or Boolean
connections, observers other than the recorder, the divergence guard and the progress
bar, a coupling registered elsewhere), the master steps in Python (master.py), the
reference.
"""
from __future__ import annotations

import ctypes
import os
from ctypes import POINTER, Structure, byref, c_double, c_int, c_int32, c_int64, c_void_p
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["Kernel", "available", "reason", "BATCH"]

SOURCE = "engine/csrc/master_kernel.c"  # relative to the cosim package
BATCH = 512  # steps per call at most: about 5 ms with the native FMUs, 50 ms with PythonFMU
PROFILE_BLOCK = 1 << 16  # steps whose clock marks are allocated at once (cosim bench)

OP_TAKE, OP_SET, OP_STEP, OP_GET, OP_GETSTATE, OP_SETSTATE, OP_SAVE, OP_TEST, OP_JUMP = range(9)
MARK_BEFORE, MARK_AFTER = 0x10, 0x20
R_DONE, R_STATUS, R_NONFINITE, R_DIVERGED, R_FULL, R_STATE, R_ARGS = range(7)
# the role of each call (cosim.engine.fmu_host.FUNCTIONS names it in the FMU's standard)
ROLE = {OP_SET: "set_real", OP_STEP: "do_step", OP_GET: "get_real",
        OP_GETSTATE: "get_state", OP_SETSTATE: "set_state"}


class _UnitStruct(Structure):
    """The C struct unit_t of csrc/master_kernel.c: one instance as the kernel steps it."""

    _fields_ = [("component", c_void_p), ("set_real", c_void_p), ("get_real", c_void_p),
                ("do_step", c_void_p), ("get_state", c_void_p), ("set_state", c_void_p),
                ("in_vr", c_void_p), ("n_in", c_int64), ("u", c_void_p), ("src", c_void_p),
                ("out_vr", c_void_p), ("n_out", c_int64), ("yview", c_void_p),
                ("state", c_void_p), ("log_counts", c_void_p), ("last_t", c_double),
                ("fmi", c_int64), ("step3", c_void_p)]


class _KernelStruct(Structure):
    """The C struct kernel_t of csrc/master_kernel.c."""

    _fields_ = [("y", c_void_p), ("units", POINTER(_UnitStruct)), ("ops", c_void_p),
                ("n_ops", c_int64), ("start", c_double), ("h", c_double), ("k", c_int64),
                ("pos", c_int64), ("rec_index", c_void_p), ("n_rec", c_int64),
                ("rec_buf", c_void_p), ("rec_cap", c_int64), ("rec_n", c_int64),
                ("every", c_int64), ("guard", c_int64), ("i_actual", c_int64),
                ("i_desired", c_int64), ("factor", c_double), ("limit", c_double),
                ("peak", c_double), ("marks", c_void_p), ("n_marks", c_int64),
                ("stop_op", c_int64), ("status", c_int64), ("counts_before", c_int64 * 3),
                ("it", c_int64), ("max_iter", c_int64), ("tol", c_double),
                ("exchanged", c_void_p), ("n_exch", c_int64), ("previous", c_void_p),
                ("iterations", c_void_p), ("n_iter", c_int64), ("unconverged", c_int64),
                ("rt_factor", c_double), ("rt_t0", c_int64), ("rt_late", c_void_p),
                ("rt_n", c_int64), ("rt_overrun", c_double),
                ("n_feed", c_int64), ("feed_slot", c_void_p), ("feed_table", c_void_p)]


_lib = None
_why = ""


def _load():
    global _lib, _why
    if _lib is not None or _why:
        return _lib
    if os.environ.get("COSIM_KERNEL", "1").strip().lower() in ("0", "no", "off", "false"):
        _why = "disabled by COSIM_KERNEL=0"
        return None
    from fmus.common import clib
    lib = clib.load(SOURCE, package_dir=Path(__file__).resolve().parent.parent)
    if lib is None:
        _why = clib.reason(SOURCE) or "not built"
        return None
    lib.cosim_kernel_run.argtypes = [POINTER(_KernelStruct), c_int64]
    lib.cosim_kernel_run.restype = c_int
    lib.cosim_kernel_abi.restype = c_int64
    abi = ctypes.sizeof(_KernelStruct) * 1000 + ctypes.sizeof(_UnitStruct)
    if lib.cosim_kernel_abi() != abi:
        _why = f"{SOURCE} was built with other structures (abi {lib.cosim_kernel_abi()})"
        return None
    _lib = lib
    return lib


def available() -> bool:
    """True when the kernel library is built and loaded."""
    return _load() is not None


def reason() -> str:
    """Why the kernel is unavailable ('' when it is available)."""
    _load()
    return _why


def _address(a: Optional[np.ndarray]) -> Optional[int]:
    return a.ctypes.data if a is not None and a.size else None


class Kernel:
    """The C loop over one initialised :class:`cosim.engine.master.Master` (see the module
    docstring), which chooses it (Master._stepper) and names its parts: ``jacobi`` (the
    sweep's order), ``iterative`` (the Iterative coupling, or None), ``guard`` (its
    DivergenceGuard, or None), ``progress`` (observers told after each batch)."""

    def __init__(self, master, jacobi: bool, iterative=None, guard=None, progress=(),
                 hooks=()):
        self.master = master
        self.lib = _load()
        self.iterative, self.jacobi = iterative, jacobi
        units = master.units
        self._keep = []  # every buffer the C side points into
        self.c_units = (_UnitStruct * len(units))()
        for cu, u in zip(self.c_units, units):
            b = u.fmu.kernel_binding()
            cu.component, cu.set_real, cu.get_real = b["component"], b["set_real"], b["get_real"]
            cu.do_step, cu.get_state, cu.set_state = b["do_step"], b["get_state"], b["set_state"]
            src = np.ascontiguousarray(u.src, dtype=np.int64)
            self._keep.append(src)
            cu.in_vr, cu.n_in, cu.u, cu.src = b["in_vr"], b["n_in"], _address(b["in_buf"]), \
                _address(src)
            cu.out_vr, cu.n_out, cu.yview = b["out_vr"], b["n_out"], _address(b["out_buf"])
            cu.log_counts = b["log_counts"]
            cu.last_t = float("nan")
            cu.fmi, cu.step3 = b["fmi"], b["step3"]  # FMI 3.0: the fmi3 signatures
        # the step's program, with the profiling marks where _profiled_loop takes them
        ops = []
        if self.iterative:
            ops = self._iterative_program()
        elif self.jacobi:
            ops += [OP_TAKE | i << 8 for i in range(len(units))]
            for i in range(len(units)):
                ops += [OP_SET | MARK_BEFORE | MARK_AFTER | i << 8, OP_STEP | MARK_AFTER | i << 8]
            ops += [OP_GET | MARK_BEFORE | MARK_AFTER | i << 8 for i in range(len(units))]
        else:
            for i in range(len(units)):
                ops += [OP_TAKE | i << 8, OP_SET | MARK_BEFORE | MARK_AFTER | i << 8,
                        OP_STEP | MARK_AFTER | i << 8, OP_GET | MARK_AFTER | i << 8]
        self.ops = np.array(ops, dtype=np.int32)
        self.marks_per_step = 2 + (5 if self.jacobi else 4) * len(units)
        rec = master.recorder
        self.rec_index = np.ascontiguousarray(rec.index, dtype=np.int64)
        K = self.K = _KernelStruct()
        K.y, K.units = master.y.ctypes.data, self.c_units
        K.ops, K.n_ops = self.ops.ctypes.data, len(ops)
        K.start, K.h, K.k, K.pos = master.start, master.h, master.k, 0
        K.rec_index, K.n_rec = _address(self.rec_index), len(self.rec_index)
        K.rec_buf, K.rec_cap = rec.buf.ctypes.data, rec.CHUNK
        K.every = rec.every
        self.guard = guard
        if self.guard is not None:
            g = self.guard
            K.guard, K.i_actual = 1, g.i_actual
            K.i_desired = -1 if g.i_desired is None else g.i_desired
            K.factor, K.limit, K.peak = g.factor, g.limit, g.peak
        self.progress = list(progress)
        # live hooks (cosim.engine.steering.Steering): called between calls, which are then
        # at most `stride` steps long; none: the batches stay BATCH long
        self.hooks = list(hooks)
        self.batch = min([BATCH] + [max(1, int(h.stride)) for h in self.hooks])
        self.pacer = master.pacer
        if self.pacer is not None:
            self.late = np.zeros(BATCH + 1)
            K.rt_factor, K.rt_late = self.pacer.factor, self.late.ctypes.data
        if master.feeds:
            self.feed_slot = np.array([s for s, _ in master.feeds], dtype=np.int64)
            self.feed_table = np.array([t.ctypes.data for _, t in master.feeds], dtype=np.int64)
            K.n_feed = len(master.feeds)
            K.feed_slot, K.feed_table = self.feed_slot.ctypes.data, self.feed_table.ctypes.data
        if self.iterative:
            it = self.iterative
            from fmpy.fmi2 import fmi2FMUstate
            for i, u in enumerate(it.group):  # the coupling's own slots: it frees them
                if it.states[i] is None:
                    it.states[i] = fmi2FMUstate()
                self.c_units[units.index(u)].state = ctypes.addressof(it.states[i])
            self.exchanged = np.ascontiguousarray(it.exchanged, dtype=np.int64)
            self.iterations = np.zeros(BATCH + 1, dtype=np.int32)
            K.max_iter, K.tol = it.max_iterations, it.tolerance
            K.exchanged, K.n_exch = _address(self.exchanged), len(self.exchanged)
            K.previous = it.previous.ctypes.data
            K.iterations, K.unconverged = self.iterations.ctypes.data, it.unconverged

    def _iterative_program(self):
        """Iterative.step as operations: the units before the loop, the group's states
        saved, the sweeps (save, step, test: jump past the loop or restore and jump
        back), the units after it."""
        it, units = self.iterative, self.master.units

        def explicit(u):
            i = units.index(u)
            return [OP_TAKE | i << 8, OP_SET | i << 8, OP_STEP | i << 8, OP_GET | i << 8]
        group = [units.index(u) for u in it.group]
        ops = [op for u in it.before for op in explicit(u)]
        ops += [OP_GETSTATE | i << 8 for i in group]
        loop = len(ops)
        ops.append(OP_SAVE)
        if self.jacobi:  # every input first, then each unit stepped (Iterative.step)
            ops += [OP_TAKE | i << 8 for i in group]
            ops += [op for i in group for op in (OP_SET | i << 8, OP_STEP | i << 8,
                                                 OP_GET | i << 8)]
        else:
            ops += [op for u in it.group for op in explicit(u)]
        test = len(ops)
        ops.append(OP_TEST)
        ops += [OP_SETSTATE | i << 8 for i in group]
        ops.append(OP_JUMP | loop << 8)
        ops[test] = OP_TEST | len(ops) << 8
        ops += [op for u in it.after for op in explicit(u)]
        return ops

    def run(self, n_steps: int, profile: bool = False):
        """Step the master n_steps macro steps, as its Python loop would (same records,
        same errors raised, KeyboardInterrupt after a batch once master.interrupted).
        profile: return the clock marks of the steps taken (_profile_calls reads them),
        gathered a block of PROFILE_BLOCK steps at a time, so that a long run's marks grow
        with the steps it takes, not with the steps it was asked for."""
        if not profile:
            return self._run(n_steps)
        blocks = []
        end = self.master.k + n_steps
        while self.master.k < end and not self.master.interrupted:
            blocks.append(self._run(min(PROFILE_BLOCK, end - self.master.k), profile=True))
        return np.concatenate(blocks) if blocks else np.zeros(0, dtype=np.int64)

    def _run(self, n_steps: int, profile: bool = False):
        m, K, lib = self.master, self.K, self.lib
        rec = m.recorder
        marks = None
        if profile:
            marks = np.zeros(n_steps * self.marks_per_step + 2, dtype=np.int64)
            K.marks, K.n_marks = marks.ctypes.data, 0
        K.k, K.pos, K.rec_n = m.k, 0, rec.n
        end = m.k + n_steps
        run = lib.cosim_kernel_run
        ref = byref(K)
        pacer, batch = self.pacer, self.batch
        while K.k < end or K.pos:
            k_before, pos_before = K.k, K.pos
            if pacer is not None:
                K.rt_t0, K.rt_n = pacer.t0_ns, 0  # t0 moves on by any pause
            r = run(ref, min(batch, end - K.k))
            if pacer is not None:
                pacer.add(self.late[:K.rt_n], K.rt_overrun)
            if r == R_ARGS:  # the C side refused the struct (a record stride below 1)
                raise ValueError(f"master kernel: record stride {K.every} is below 1")
            if r == R_DONE and (K.k, K.pos) == (k_before, pos_before):
                break  # no step left to take: never spin on a call that does nothing
            m.k = K.k
            m.t = m.start + m.k * m.h
            rec.n = K.rec_n
            for cu, u in zip(self.c_units, m.units):
                if cu.last_t == cu.last_t:
                    u.fmu.time = cu.last_t
            for hook in self.hooks:  # before the flush: the rows are still in the buffer
                hook.batch(m)
            if rec.n == rec.CHUNK:
                rec.flush(m)  # a failed write raises RecordError, which ends the run
                K.rec_n = rec.n
            if self.guard is not None:
                self.guard.peak = K.peak
            if self.iterative:
                self.iterative.iterations.extend(self.iterations[:K.n_iter].tolist())
                self.iterative.unconverged = K.unconverged
                K.n_iter = 0
            if r == R_STATE:  # as Fmu._checked: raises, or keeps a warning and goes on
                op = int(self.ops[K.stop_op])
                before = K.counts_before
                fmu = m.units[op >> 8].fmu
                fmu._checked_after(fmu.functions[ROLE[op & 0xf]], int(K.status),
                                   before[1], before[2], before[0])
                continue
            if r == R_STATUS:
                op = int(self.ops[K.stop_op])
                u = m.units[op >> 8]
                function = u.fmu.functions[ROLE[op & 0xf]]
                if K.status == 0:  # an FMI 3.0 step cut short (early, or terminate)
                    u.fmu.step_cut_short(m.start + K.k * m.h, m.h)
                if K.status == 1:  # a warning: kept, and the step goes on
                    u.fmu._warned(function)
                    continue
                raise u.fmu._fail(function, int(K.status))
            if r == R_NONFINITE:
                t = m.start + K.k * m.h
                m.non_finite(m.units[int(self.ops[K.stop_op]) >> 8], t + m.h)
            if r == R_DIVERGED:
                self.guard.stepped(m, m.k)  # raises, with the guard's own message
            for ob in self.progress:
                ob.stepped(m, m.k)
            if m.interrupted:
                if profile:  # the steps so far are timed: the master raises after
                    break
                raise KeyboardInterrupt
        if profile:
            return marks[:K.n_marks]
        return None
