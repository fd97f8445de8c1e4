"""The rebuilt environment FMUs in coupled runs: the contact law in C (the PythonFMU
environments' default, fmus/environment/fast.py) gives the same records as the numpy
reference (contact.py), bit for bit, on a short run of every shipped environment scenario.

Each set runs in a fresh process (a PythonFMU module once imported stays imported); for
the numpy run the environments' vendored fast.py is imported first from the FMUs and told
it has no library, so the plant and controller keep their C paths in both runs and only the
law differs. (Against the FMUs built from the sources before the move, the same driver gave
equal records too, to 8 s; the native FMUs are held to the PythonFMU ones at full length in
test_native_fmus.py.)

Both runs take the C code on the platform's libm (FLEXPM_NATIVE_LIBM=system, compiled into
the user cache): numpy calls that libm, and the C's own functions (fpm_math.h) round some
results the other way, which the quantised encoders grow (deformable-15s parted in the
last bit within 2 s). The own functions are held to numpy to round-off in
tests/fmus/environment/test_environment_c_law.py.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = ("deformable-15s", "nonuniform-24s", "rigid-30s")
STOP = 2.0  # [s]: onset, pressing, and the start of the stroke in each

DRIVER = r'''
import dataclasses, json, os, sys
from pathlib import Path
import numpy as np
from cosim.formats import scenario
from cosim.engine.master import run_system
from cosim.engine.system import build_system
fmu_dir, names, out, stop, law = Path(sys.argv[1]), sys.argv[2].split(","), Path(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
if law == "numpy":  # the environments' contact law on contact.py's numpy path
    from fmpy import extract
    for ident in ("RigidEnvironment", "DeformableEnvironment", "NonuniformEnvironment"):
        sys.path.insert(0, str(Path(extract(str(fmu_dir / f"{ident}.fmu"))) / "resources"))
        fast = __import__(f"fmus_{ident.lower()}.environment.fast", fromlist=["x"])
        fast.library = lambda: None
info = {}
for name in names:
    sc = scenario.resolve(name)
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, stop=stop))
    r = run_system(build_system(sc, fmu_dir=fmu_dir), progress=False)
    np.save(out / f"{name}.npy", r.data)
    env = [m for m in sys.modules if m.endswith("environment.fast")]
    info[name] = dict(status=r.status, rows=len(r.time), names=list(r.names),
                      native=[sys.modules[m].library() is not None for m in env])
print(json.dumps(info))
sys.stdout.flush()
os._exit(0)
'''


def _run(fmu_dir: Path, out: Path, law: str) -> dict:
    out.mkdir()
    r = subprocess.run([sys.executable, "-c", DRIVER, str(fmu_dir), ",".join(SCENARIOS),
                        str(out), str(STOP), law], capture_output=True, text=True,
                       timeout=HANG, cwd=REPO,
                       env=dict(os.environ, FLEXPM_NATIVE_LIBM="system"))
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_c_and_numpy_laws_give_the_same_records_in_every_environment_scenario(
        built_fmus, tmp_path):
    fmu_dir = built_fmus.path("FlexibleManipulator").parent
    c = _run(fmu_dir, tmp_path / "c", "c")
    py = _run(fmu_dir, tmp_path / "numpy", "numpy")
    for name in SCENARIOS:
        assert c[name]["status"] == py[name]["status"] == "completed", (c[name], py[name])
        assert all(c[name]["native"]) and not any(py[name]["native"]), (c[name], py[name])
        a, b = np.load(tmp_path / "c" / f"{name}.npy"), np.load(tmp_path / "numpy" / f"{name}.npy")
        assert a.shape == b.shape and a.shape[0] == round(STOP / 0.002) + 1
        force = a[:, c[name]["names"].index("environment.force_normal")]
        assert force.max() > 0.005, name  # in contact
        assert a.tobytes() == b.tobytes(), name
