"""The PythonFMU environments' fast do_step (slave_base.EnvironmentSlave.do_step) against
SlaveBase.do_step (FAST_STEP = False): the same outputs bit for bit over a closed loop in
contact, and the same refusals with the same logged messages, the groove left as it was."""
import math

import pytest

from fmus.environment import fast
from tests.fmus.closed_loop import H, run

pytestmark = pytest.mark.skipif(fast.library() is None,
                                reason=f"no C contact law: {fast.unavailable_reason()}")
STEPS = 300


def _run(fast_step, steps=STEPS):
    return run({"RigidEnvironment": fast_step}, steps,
               lambda sl: (sl[2]._good_outputs, sl[2]._r_last, sl[2]._version))


def test_fast_do_step_equals_the_generic_one_bit_for_bit():
    a, rows_a, _ = _run(True)
    b, rows_b, _ = _run(False)
    assert a[2].report().in_contact and a[2].report().force_normal > 0.0
    for ra, rb in zip(rows_a, rows_b):
        assert ra[0] == rb[0] and list(ra[1]) == list(rb[1]) and ra[2:] == rb[2:]


def test_the_fast_path_runs():
    for fast_step, expected in ((True, 0), (False, 1)):
        sl, _rows, _ = _run(fast_step, 3)
        e, calls, step = sl[2], [], sl[2].step
        e.step = lambda t, h: calls.append(t) or step(t, h)
        assert e.do_step(3 * H, H) and len(calls) == expected


@pytest.mark.parametrize("name, value, t, h", [
    ("tip_x", math.nan, 20 * H, H), ("tip_vy", math.inf, 20 * H, H),
    ("tip_y", 2e6, 20 * H, H), ("tip_x", 0.1, 20 * H, -H), ("tip_x", 0.1, math.inf, H)])
def test_refusals_are_as_by_the_generic_step(name, value, t, h):
    runs = []
    for fast_step in (True, False):
        sl, _rows, logged = _run(fast_step, 20)
        e = sl[2]
        before, version = list(e._good_outputs), e._version
        setattr(e, name, value)
        ok = e.do_step(t, h)
        runs.append((ok, logged[-1], list(e._good_outputs), e._r_last))
        assert ok is False and e._version == version and list(e._good_outputs) == before
    assert repr(runs[0]) == repr(runs[1])
