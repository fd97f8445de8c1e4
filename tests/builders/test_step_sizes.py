"""The coupled system (native builds) at communication steps other than 2 ms: it keeps the
scenario's [expect] bounds at 4 and 10 ms (the controller takes 2 or 5 samples a step, its
inputs held), and at a step that is no multiple of the sample period it stops at once with
the controller's message naming the step (benchmarks/step_sizes.py measures the table)."""
import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("step_sizes", REPO / "benchmarks" / "step_sizes.py")
step_sizes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(step_sizes)


@pytest.mark.fmu
@pytest.mark.parametrize("step", [0.004, 0.01])
def test_rigid_15s_keeps_its_bounds_at_larger_steps(step):
    row = step_sizes.measure("rigid-15s", step)
    assert row["verdict"] == "PASS", row
    assert row["t_end"] == pytest.approx(15.0)


@pytest.mark.fmu
def test_a_step_that_is_no_multiple_stops_at_once_naming_it():
    row = step_sizes.measure("rigid-15s", 0.003)
    assert row["verdict"] == "FAIL" and not row["completed"]
    msg = row["run_error"]
    assert "h = 0.003 s" in msg and "sample_period = 0.002 s" in msg and "k x 0.002 s" in msg
    assert row["t_end"] == 0.0
