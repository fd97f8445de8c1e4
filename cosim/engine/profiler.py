"""The profiler of ``cosim bench``: a Gauss-Seidel or Jacobi run timed per FMU call, in
Python (:func:`profiled_loop`) or by the C kernel's clock marks, both read by
:func:`profile_calls`; :func:`profile_summary` gives the medians the bench reports."""
from __future__ import annotations

import array
import math
import time
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cosim.engine.master import Master

__all__ = ["profiled_loop", "profile_calls", "profile_summary"]


def profiled_loop(master: "Master", n: int):
    """Gauss-Seidel/Jacobi loop instrumented per FMU call. Returns (calls, total):
    (steps, units, 2) ns in [exchange calls (set+get), do_step], and (steps,) total.
    The clock readings are appended to one flat array as the run goes (an append costs
    a fraction of a numpy element store) and differenced once at the end."""
    nu = len(master.units)
    marks = array.array("q")
    mark = marks.append
    clock = time.perf_counter_ns
    y, units, h = master.y, master.units, master.h
    take = y.take
    jacobi = master.algorithm == "jacobi"
    observers = master.observers
    k0 = master.k
    for _ in range(n):
        t = master.t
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
                    master.non_finite(u, t + h)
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
                    master.non_finite(u, t + h)
        master.k += 1
        master.t = master.start + master.k * h
        for ob in observers:
            ob.stepped(master, master.k)
        mark(clock())
        if master.interrupted:  # the steps so far are timed: run() raises after
            break
    return profile_calls(np.frombuffer(marks, dtype=np.int64), master.k - k0, nu, jacobi)


def profile_calls(marks: np.ndarray, n: int, nu: int, jacobi: bool):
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


def profile_summary(master: "Master", calls: np.ndarray, total: np.ndarray) -> dict:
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
