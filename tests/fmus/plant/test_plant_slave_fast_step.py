"""The PythonFMU plant's fast do_step (fpm_plant_slave.FlexibleManipulator.do_step on the C
step) against SlaveBase.do_step (FAST_STEP = False): the same outputs bit for bit along a
trajectory with contact, and the same refusals with the same logged messages for bad inputs,
the state left as it was."""
import math

import pytest

from fmus.common.geometry import Task
from fmus.plant import fast

pytestmark = pytest.mark.skipif(fast.library() is None,
                                reason=f"no C plant step: {fast.unavailable_reason()}")
H = 0.002


def _slave(fast_step, logged):
    import fmus.plant.fpm_plant_slave as slave_mod
    s = slave_mod.FlexibleManipulator(instance_name="p", resources=None)
    s.FAST_STEP = fast_step
    s.log = lambda msg, status=None, *a, **k: logged.append(msg)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert s.plant.c_stepper is not None
    return s


def _drive(s, i):
    surface_y = Task.default().surface_y
    s.tau1, s.tau2, s.tau3, s.tau4 = (-0.03, 0.02, -0.015 * math.cos(0.05 * i), 0.005)
    s.gap, s.normal_x, s.normal_y = s.tip_y - surface_y, 0.0, 1.0
    s.stiffness, s.damping, s.friction_coefficient = 1e5, 5.0, 0.2
    s.law_x, s.law_y = s.tip_x - 1e-5, s.tip_y  # a law one exchange old: re-based
    return s.do_step(i * H, H)


def _outputs(s):
    return [getattr(s, n) for n, _ in s._real_outputs]


def test_fast_do_step_equals_the_generic_one_bit_for_bit():
    a, b = _slave(True, []), _slave(False, [])
    for i in range(150):
        assert _drive(a, i) and _drive(b, i)
        assert _outputs(a) == _outputs(b)
    assert a.contact_force_y > 0.0
    assert a._good_outputs is not None and list(a._good_outputs) == _outputs(a)


@pytest.mark.parametrize("name, value", [("tau2", math.nan), ("gap", math.inf),
                                         ("stiffness", -1.0), ("gap_slope", math.nan),
                                         ("law_x", math.nan), ("normal_x", 3.0)])
def test_bad_inputs_are_refused_as_by_the_generic_step(name, value):
    runs = []
    for fast_step in (True, False):
        logged = []
        s = _slave(fast_step, logged)
        assert _drive(s, 0)
        before = _outputs(s)
        state = s.plant.get_state()
        setattr(s, name, value)
        ok = s.do_step(H, H)
        runs.append((ok, logged[-1] if logged else None, _outputs(s)))
        assert _outputs(s) == before
        assert s.plant.get_state()["state"]["t"] == state["state"]["t"]
    assert runs[0] == runs[1]
    assert runs[0][0] is False and name.split("_")[0] in runs[0][1]
