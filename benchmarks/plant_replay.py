"""The plant driven open loop by a closed-loop run's inputs, on two builds of its C step.

Why open loop: in the closed loop the 1024-count encoders turn a round-off difference of
the plant into a whole count now and then (0.1 mm, 0.03 N), so two correct builds of the
same scheme cannot be compared there. With the controller's torques and the environment's
law replayed, the plant's record shows what its step alone changes.

- :func:`record_inputs` runs a shipped scenario with the native FMUs and records, every
  step, the plant's inputs (controller torques, the environment's law and law point);
- :func:`baseline_library` compiles ``benchmarks/baseline/plant_step_aa46969.c`` (the step
  before its speed work, kept verbatim) into a ctypes library;
- :func:`replay` steps a default :class:`Plant` with either library through the model
  layer (``Plant.step_values``, the PythonFMU build's path) and returns its record, and
  the exact arguments of every ``fpm_step`` call (for the C-only timing loop).
"""
from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

BASELINE = REPO / "benchmarks" / "baseline" / "plant_step_aa46969.c"
INCLUDE = REPO / "fmus" / "vendor" / "musl"
#: the plant's inputs in the order of Plant.step_values (after the torques)
LAW = ("gap", "normal_x", "normal_y", "stiffness", "damping", "friction_coefficient",
       "cutting_force")
POINT = ("law_x", "law_y", "gap_slope")
TAU = ("tau1", "tau2", "tau3", "tau4")
#: the plant outputs compared (positions [m] first, then forces [N])
POSITIONS = ("tip_x", "tip_y", "closure_error")
FORCES = ("ft_fx", "ft_fy", "ft_mz", "contact_force_x", "contact_force_y")


def record_inputs(scenario: str = "rigid-30s", stop: float | None = None, fmus=None) -> dict:
    """Every step's plant inputs of a native closed-loop run: name -> array (float64);
    fmus: a folder of prebuilt native FMUs (default: built or reused as `cosim run
    --native` does)."""
    import cosim
    sc = cosim.load(scenario)
    wanted = [f"controller.{n}" for n in TAU] + [f"environment.{n}" for n in LAW + POINT]
    sc = dataclasses.replace(sc, record=tuple(wanted), record_interval=None)
    run = cosim.run(sc, stop=stop, native=fmus is None, fmus=fmus, plot=False)
    if not run.completed:
        raise RuntimeError(f"{scenario}: the recording run failed: {run.error}")
    return {v.split(".", 1)[1]: np.asarray(run.column(v), dtype=float) for v in wanted}


def compile_step(source: Path, dest_dir: Path) -> Path:
    """A shared library of a plant step source (the flags of fmus/common/clib.py)."""
    from fmus.common import clib
    key = hashlib.sha256(source.read_bytes() + " ".join(clib.flags()).encode()).hexdigest()[:12]
    lib = Path(dest_dir) / f"{source.stem}-{key}{clib.SUFFIX}"
    if not lib.is_file():
        lib.parent.mkdir(parents=True, exist_ok=True)
        tmp = lib.with_suffix(f".{os.getpid()}.tmp")
        subprocess.run([*clib._compiler(), *clib.flags(), "-I", str(INCLUDE), "-o", str(tmp),
                        str(source), "-lm"], check=True, capture_output=True, timeout=300)
        os.replace(tmp, lib)
    return lib


def baseline_library(dest_dir: Path | None = None):
    """The baseline step as a ctypes library with fast.library()'s argument types."""
    from fmus.common import clib
    from fmus.plant import fast
    path = compile_step(BASELINE, Path(dest_dir) if dest_dir else clib._cache_dir())
    return fast.typed(ctypes.CDLL(str(path)))


def replay(inputs: dict, lib=None, H: float = 0.002, capture: bool = False):
    """Step a default Plant with the recorded inputs; lib: a ctypes step library (None: the
    project's, fast.library()). Returns (record: name -> array, captured fpm_step
    arguments (steps x 12) or None, the plant's initial P and S arrays)."""
    from fmus.plant import fast
    from fmus.plant.model import Plant
    from fmus.plant.params import PlantParams
    plant = Plant(PlantParams(), c_step=True)
    if lib is not None:
        plant.c_stepper = fast.CStepper(plant, lib)
    nat = plant.c_stepper
    nat.bind(plant.state)
    P0, S0 = nat.P.copy(), nat.S.copy()
    args = []
    if capture:
        fn = nat.fn

        def spy(*a):
            args.append(a[3:])
            return fn(*a)
        nat.fn = spy
    steps = len(inputs["tau1"])
    names = POSITIONS + FORCES
    rec = {k: np.empty(steps) for k in names}
    cols = [inputs[k] for k in TAU + LAW + POINT]
    for i in range(steps):
        v = [float(c[i]) for c in cols]
        plant.step_values(*v[:11], H, *v[11:])
        o = plant.outputs
        for k in names:
            rec[k][i] = o[k]
    return rec, (np.array(args) if capture else None), P0, S0


def compare(a: dict, b: dict) -> tuple[float, float]:
    """(largest position difference [m], largest force/moment difference [N, N.m])."""
    dp = max(float(np.abs(a[k] - b[k]).max()) for k in POSITIONS)
    df = max(float(np.abs(a[k] - b[k]).max()) for k in FORCES)
    return dp, df
