"""The bare C loop: a system's FMUs stepped by a host with no Python, as the yardstick.

``csrc/bare_loop.c`` dlopens the native FMUs, initialises them as :class:`Master` does and
steps them Gauss-Seidel or Jacobi with the master's exchange (one buffer of the needed
outputs, inputs gathered by index, one fmi2SetReal, fmi2DoStep, fmi2GetReal per FMU and
step), with nothing else: no recording, no finite check, no observers. A master cannot
be faster than that loop on the same FMUs, so its speed is stated as a ratio to it,
measured in the same sitting (:func:`run_bare_loop`), not as a figure from another machine.

The executable is compiled on first use into the per-user cache of fmus/common/clib.py
(``$CC``, default ``cc``; the FMI headers are FMPy's, as for the native FMUs), under a name
that hashes its source.
"""
from __future__ import annotations

import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["BareLoopResult", "bare_loop_executable", "write_spec", "run_bare_loop"]

SOURCE = Path(__file__).resolve().parent / "csrc" / "bare_loop.c"
CFLAGS = ("-O2", "-std=c99", "-ffp-contract=off")


@dataclass
class BareLoopResult:
    steps: int
    wall_time_s: float          # the stepping loop only
    median_step_us: float
    min_step_us: float
    y: np.ndarray               # the final exchange buffer (the master's y layout)
    simulated_s: float

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


def bare_loop_executable() -> Path:
    """The compiled bare loop (built into the cache on first use); RuntimeError if the C
    compiler fails."""
    from fmus.common import clib
    key = clib.library_key(SOURCE)
    exe = clib._cache_dir() / f"bare_loop-{key}"
    if exe.is_file():
        return exe
    exe.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".bare_loop-", dir=str(exe.parent))
    os.close(fd)
    try:
        from cosim.builders.native import fmi_headers
        cmd = [*clib._compiler(), *CFLAGS, "-I", str(SOURCE.parent), "-I", str(fmi_headers()),
               "-o", tmp, str(SOURCE), "-ldl", "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if r.returncode:
            raise RuntimeError(f"{cmd[0]} failed on {SOURCE.name}: "
                               + "; ".join((r.stderr or r.stdout).strip().splitlines()[:5]))
        os.chmod(tmp, 0o755)
        os.replace(tmp, exe)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return exe


def _value(variable, value) -> str:
    """'R|B|I vr value' for the spec (a Real as its shortest exact repr)."""
    t, vr = variable.type, variable.valueReference
    if t == "Real":
        return f"R {vr} {float(value)!r}"
    if t == "Boolean":
        return f"B {vr} {int(bool(value))}"
    if t in ("Integer", "Enumeration"):
        return f"I {vr} {int(value)}"
    raise ValueError(f"the bare loop sets Real, Integer and Boolean values only, not "
                     f"{t} ({variable.name})")


def write_spec(master, path: Path) -> Path:
    """The bare loop's input for `master` (a Master, not yet initialised): per FMU its
    library, identity, parameters and constant inputs, and its exchange by index into y."""
    from cosim.engine.fmu_host import _unzip_dir
    from cosim.engine.master import Jacobi
    import platform
    import sys
    if any(u.slow_in or u.slow_out for u in master.units):
        raise ValueError("the bare loop exchanges Real values only")
    plat = {"linux": "linux64", "darwin": "darwin64", "win32": "win64"}[sys.platform]
    if platform.machine() not in ("x86_64", "AMD64", "arm64", "aarch64"):
        raise ValueError(f"no FMI platform folder for {platform.machine()}")
    jacobi = isinstance(getattr(master.coupling, "sweep", master.coupling), Jacobi)
    lines = [f"{len(master.units)} {int(jacobi)} {master.start!r} {master.stop!r} "
             f"{master.h!r} {master.n_steps} {len(master.y)}"]
    y0 = master.y.ctypes.data
    for u in master.units:
        fmu = u.fmu
        d = Path(_unzip_dir(fmu.path))
        lib = d / "binaries" / plat / (fmu.model_identifier + (".so" if plat == "linux64"
                                                                 else ".dylib"))
        values = [*master.system.parameters[u.name], *master.system.constants.get(u.name, ())]
        lines.append(f"{lib} {fmu.model_identifier} {fmu.md.guid} "
                     f"{(d / 'resources').as_uri()} {u.name}")
        lines.append(f"{len(values)} " + " ".join(_value(p.variable, v) for p, v in values))
        lines.append(f"{u.n_in} " + " ".join(f"{vr} {int(i)}" for vr, i in
                                             zip(u._real_in_vrs, u.src)))
        lo = (u.yview.ctypes.data - y0) // 8 if len(u.yview) else 0
        lines.append(f"{len(u._real_out_vrs)} {lo} " + " ".join(map(str, u._real_out_vrs)))
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def run_bare_loop(master, timeout: Optional[float] = 600.0) -> BareLoopResult:
    """Step `master`'s system (its FMUs, parameters, exchange and stop time) in the bare
    C loop, in a process of its own; RuntimeError with the loop's message if it fails."""
    exe = bare_loop_executable()
    with tempfile.TemporaryDirectory(prefix="cosim-bare-") as td:
        spec = write_spec(master, Path(td) / "spec.txt")
        r = subprocess.run([str(exe), str(spec)], capture_output=True, text=True,
                           timeout=timeout)
    if r.returncode:
        raise RuntimeError(f"the bare C loop failed (exit {r.returncode}): "
                           + "; ".join(r.stderr.strip().splitlines()[-3:]))
    head, ys = r.stdout.strip().splitlines()[:2]
    f = head.split()
    fig = dict(zip(f[::2], f[1::2]))
    return BareLoopResult(steps=int(fig["steps"]), wall_time_s=float(fig["wall_s"]),
                          median_step_us=float(fig["median_step_us"]),
                          min_step_us=float(fig["min_step_us"]),
                          y=np.array([float(v) for v in ys.split()[1:]]),
                          simulated_s=int(fig["steps"]) * master.h)


def beside(system, result) -> dict:
    """The bare C loop on `system`'s FMUs, right after `result` (a profiled run of it):
    {"bare_loop": {...}} with its real-time factor and median step, this run's ratio to
    it, the master's share of the step, and the limit: the real-time factor of a run that
    spent nothing outside the FMUs' own calls. With a PythonFMU in the system the loop is
    skipped (it loads no Python), and the reason given."""
    from cosim.engine.master import Master
    p = result.profile or {}
    fmus_us = sum(d["total_us"] for d in p.get("fmus", {}).values())
    out: dict = {"loop": result.loop}
    if p.get("step_us"):
        out["master_share"] = p["master_us"] / p["step_us"]
        out["fmus_us"] = fmus_us
        if fmus_us > 0:
            out["limit_real_time_factor"] = result.scenario.simulation.step * 1e6 / fmus_us
    python = [n for n, f in system.fmus.items()
              if f.md.coSimulation.needsExecutionTool is True]
    if python:
        out["skipped"] = (f"{', '.join(python)} run Python (PythonFMU): the bare C loop "
                          f"steps native FMUs only (--native)")
        return {"bare_loop": out}
    try:
        b = run_bare_loop(Master(system))
    except (RuntimeError, ValueError, OSError, subprocess.SubprocessError) as exc:
        out["skipped"] = str(exc)
        return {"bare_loop": out}
    out.update(real_time_factor=b.real_time_factor, median_step_us=b.median_step_us,
               wall_time_s=b.wall_time_s)
    if result.completed and result.wall_time_s > 0:
        out["ratio"] = result.real_time_factor / b.real_time_factor
        out["median_step_ratio"] = b.median_step_us / p["step_us"] if p.get("step_us") else None
    return {"bare_loop": out}
