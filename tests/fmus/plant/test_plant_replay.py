"""The plant's C step against its baseline (benchmarks/baseline/plant_step_aa46969.c, the step
before its speed work): rigid-30s's plant inputs (the controller's torques, the environment's
law) replayed open loop into the default plant on either step give the same record to 1e-9 m
and 1e-6 N over the 30 s. Open loop because in the closed loop the 1024-count encoders turn
a round-off difference into a whole count now and then (0.1 mm, 0.03 N): that would compare
the encoders, not the step (benchmarks/plant_replay.py)."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from fmus.plant import fast

REPO = Path(__file__).resolve().parents[3]
_spec = importlib.util.spec_from_file_location("plant_replay", REPO / "benchmarks" / "plant_replay.py")
R = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(R)

pytestmark = pytest.mark.skipif(fast.library() is None,
                                reason=f"no C plant step: {fast.unavailable_reason()}")


@pytest.mark.fmu
def test_rigid_30s_replayed_equals_the_baseline_step(tmp_path):
    inputs = R.record_inputs("rigid-30s")  # the native set, built for this machine (reused)
    assert len(inputs["tau1"]) == 15001
    base, _, _, _ = R.replay(inputs, R.baseline_library(tmp_path))
    new, _, _, _ = R.replay(inputs)
    # the replay is in contact most of the run, so the contact solve is exercised
    assert np.mean(np.abs(base["contact_force_y"]) > 0.05) > 0.5
    dp, df = R.compare(base, new)
    assert dp < 1e-9, f"positions differ by {dp:.3g} m"
    assert df < 1e-6, f"forces differ by {df:.3g} N"


def test_the_replay_tells_a_different_step_apart(tmp_path):
    """The comparison can fail: the baseline with 3 substeps instead of 4 is far off."""
    inputs = {k: np.zeros(200) for k in R.TAU + R.LAW + R.POINT}
    inputs["tau1"][:] = 0.02
    inputs["normal_y"][:] = 1.0
    lib = R.baseline_library(tmp_path)
    a, _, _, _ = R.replay(inputs, lib)
    from fmus.plant.model import Plant
    from fmus.plant.params import PlantParams
    plant = Plant(PlantParams(substeps=3), c_step=True)
    b = {k: [] for k in a}
    for i in range(200):
        plant.step_values(0.02, 0, 0, 0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.002, 0.0, 0.0, 0.0)
        for k in b:
            b[k].append(plant.outputs[k])
    dp, _ = R.compare(a, {k: np.array(v) for k, v in b.items()})
    assert dp > 1e-9
