"""SlaveBase's compiled fmi2Get/SetXXX paths give exactly what pythonfmu's own loop gives:
values, types, the input-dirty flag of feedthrough slaves, custom getters/setters, and the
same exceptions for bad value references and types."""
import pytest
from pythonfmu import Fmi2Slave

from fmus.common.fmi_slave import SlaveBase


class Mixed(SlaveBase):
    """Every kind of variable the fast paths must either serve or hand back to pythonfmu."""

    DESCRIPTION = "fast-path test slave"
    DIRECT_FEEDTHROUGH = True

    def __init__(self, **kw):
        super().__init__(**kw)
        self.a, self.b, self.k = 1.0, 2.0, 3.0
        self.n, self.on = 4, False
        self.y, self.flag, self.count = 0.0, False, 0
        self._hidden = 7.0
        self.evaluations = 0
        self.add("a", "input", unit="1", description="input a")
        self.add("b", "input", unit="1", description="input b")
        self.add("k", "parameter", unit="1", description="tunable gain", variability="tunable")
        self.add("n", "parameter", type=int, description="integer parameter")
        self.add("on", "parameter", type=bool, description="boolean parameter")
        self.add("y", "output", unit="1", description="k * (a + b)")
        self.add("flag", "output", type=bool, description="y > 10")
        self.add("count", "output", type=int, description="evaluations")
        self.add("hidden", "input", unit="1", description="custom getter and setter",
                 getter=lambda: self._hidden, setter=self._set_hidden)

    def _set_hidden(self, v):
        self._hidden = 2.0 * v

    def evaluate(self):
        self.evaluations += 1
        self.y = self.k * (self.a + self.b)
        self.flag = self.y > 10.0
        self.count = self.evaluations

    def step(self, t, h):
        self.evaluate()


def _vr(s, name):
    return next(v.value_reference for v in s.vars.values() if v.name == name)


def _pair():
    fast, slow = Mixed(instance_name="f"), Mixed(instance_name="s")
    for s in (fast, slow):
        s.exit_initialization_mode()
    return fast, slow


def test_get_and_set_match_pythonfmu_values_and_types():
    fast, slow = _pair()
    real = [_vr(fast, n) for n in ("a", "b", "k", "hidden")]
    fast.set_real(real, [1, 2.5, 3, 4.0])             # ints are converted as before
    Fmi2Slave.set_real(slow, real, [1, 2.5, 3, 4.0])
    for s in (fast, slow):
        assert type(s.a) is float and s.k == 3.0 and s._hidden == 8.0
    outs = [_vr(fast, n) for n in ("y", "a", "hidden", "y")]  # repeats are fine
    got = fast.get_real(outs)
    assert got == slow.get_real(outs) == [10.5, 1.0, 8.0, 10.5]
    assert type(got) is list and all(type(x) is float for x in got)
    assert fast.get_real([_vr(fast, "y")]) == [10.5] and fast.get_real([]) == []
    fast.set_integer([_vr(fast, "n")], [5.0])
    fast.set_boolean([_vr(fast, "on")], [1])
    assert fast.n == 5 and type(fast.n) is int and fast.on is True
    ints, bools = [_vr(fast, "n"), _vr(fast, "count")], [_vr(fast, "on"), _vr(fast, "flag")]
    assert fast.get_integer(ints) == [5, 2] and fast.get_boolean(bools) == [True, True]


def test_setting_an_input_refreshes_feedthrough_outputs_setting_a_parameter_does_not():
    s, _ = _pair()
    n0 = s.evaluations
    s.set_real([_vr(s, "k")], [2.0])
    assert s.get_real([_vr(s, "y")]) == [9.0] and s.evaluations == n0   # no input changed
    s.set_real([_vr(s, "a"), _vr(s, "b")], [2.0, 2.0])
    assert s.get_real([_vr(s, "y")]) == [8.0] and s.evaluations == n0 + 1
    assert s.get_real([_vr(s, "y")]) == [8.0] and s.evaluations == n0 + 1  # once


def test_outputs_set_from_outside_and_bad_references_take_pythonfmu_s_path():
    fast, slow = _pair()
    for s, set_real in ((fast, fast.set_real), (slow, lambda v, x: Fmi2Slave.set_real(slow, v, x))):
        set_real([_vr(s, "y")], [42.0])    # pythonfmu allows it: no conversion, no refresh
        assert s.y == 42.0
    with pytest.raises(TypeError, match="not of type Real"):
        fast.get_real([_vr(fast, "n")])
    with pytest.raises(TypeError, match="not of type Real"):
        fast.set_real([_vr(fast, "a"), _vr(fast, "on")], [1.0, 2.0])
    with pytest.raises(KeyError):
        fast.get_real([999])
    with pytest.raises(TypeError, match="not of type Integer"):
        fast.get_integer([_vr(fast, "a")])


def test_variables_registered_after_a_get_are_served():
    s, _ = _pair()
    assert s.get_real([_vr(s, "a")]) == [1.0]
    s.late = 5.0
    s.add("late", "output", unit="1", description="registered late")
    assert s.get_real([_vr(s, "a"), _vr(s, "late")]) == [1.0, 5.0]


@pytest.mark.parametrize("module, cls", [
    ("fmus.environment.fpm_rigid_env_slave", "RigidEnvironment"),
    ("fmus.environment.fpm_deformable_env_slave", "DeformableEnvironment"),
])
def test_environment_outputs_through_its_fast_getter_equal_their_getters(module, cls):
    """The environments read many outputs from one cached report (fast_getter hook): any
    order of outputs, report fields mixed with cut_area, gives what the getters give."""
    import importlib
    import random
    s = getattr(importlib.import_module(module), cls)(instance_name="env")
    s.exit_initialization_mode()
    outs = [v for v in s.vars.values()
            if v.causality.name == "output" and type(v).__name__ == "Real"]
    rng = random.Random(1)
    vin = [_vr(s, n) for n in ("tip_x", "tip_y", "tip_vx", "tip_vy")]
    for k in range(5):
        s.set_real(vin, [s.surface_x + 1e-3 * k, s.surface_y - 2e-4 * k, 1e-3, -1e-3 * k])
        s.do_step(k * 0.002, 0.002)
        order = outs if k == 0 else rng.sample(outs, len(outs))
        expected = [float(v.getter()) for v in order]
        assert s.get_real([v.value_reference for v in order]) == expected
        assert [s.get_real([v.value_reference])[0] for v in order] == expected
