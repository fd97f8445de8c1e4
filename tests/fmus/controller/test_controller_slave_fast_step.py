"""The PythonFMU controller's fast do_step (fpm_controller_slave.HybridController.do_step)
against SlaveBase.do_step (FAST_STEP = False): the same outputs bit for bit over a closed
loop in contact, and the same refusals with the same logged messages."""
import math

import pytest

from fmus.controller.control_law import _c_sample
from tests.fmus.closed_loop import H, run

pytestmark = pytest.mark.skipif(_c_sample() is None, reason="no C controller sample")
STEPS = 300


def _run(fast_step, steps=STEPS):
    return run({"HybridController": fast_step}, steps,
               lambda sl: (sl[1].saturated, sl[1]._k, sl[1]._good_outputs))


def test_fast_do_step_equals_the_generic_one_bit_for_bit():
    a, rows_a, _ = _run(True)
    b, rows_b, _ = _run(False)
    assert a[2].report().in_contact and a[2].report().force_normal > 0.0
    for ra, rb in zip(rows_a, rows_b):
        assert ra[0] == rb[0] and ra[1:3] == rb[1:3]
        assert list(ra[3]) == list(rb[3])
    assert repr(a[1].get_internal_state()) == repr(b[1].get_internal_state())


def test_the_fast_path_runs():
    # after the first step, FAST_STEP on never goes through step() (SlaveBase.do_step does)
    for fast_step, expected in ((True, 0), (False, 1)):
        sl, _rows, _ = _run(fast_step, 3)
        c, calls, step = sl[1], [], sl[1].step
        c.step = lambda t, h: calls.append(t) or step(t, h)
        assert c.do_step(3 * H, H) and len(calls) == expected


@pytest.mark.parametrize("name, value, h", [("theta2", math.nan, H), ("ft_fy", math.inf, H),
                                            ("x_ref", math.nan, H), ("theta1", 0.3, 0.0013),
                                            ("theta1", 0.3, 4 * H)])
def test_refusals_and_new_steps_are_as_by_the_generic_step(name, value, h):
    runs = []
    for fast_step in (True, False):
        sl, _rows, logged = _run(fast_step, 20)
        c = sl[1]
        before = [getattr(c, n) for n, _ in c._real_outputs]
        setattr(c, name, value)
        ok = c.do_step(20 * H, h)
        runs.append((ok, logged[-1] if ok is False else None,
                     [getattr(c, n) for n, _ in c._real_outputs], c._k))
        if ok is False:
            assert runs[-1][2] == before
    assert repr(runs[0]) == repr(runs[1])
