"""In-process tests of fmus.common.fmi_slave.SlaveBase and the port table (no FMU built)."""
import math

import numpy as np
import pytest
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

from fmus.common.fmi_slave import ModelError, SlaveBase
from fmus.common.ports import MODEL_KIND, PORTS, port_names, ports_for


class Dummy(SlaveBase):
    """y = gain * x integrated: state z' = x, internal numpy history."""

    DESCRIPTION = "dummy integrator"
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=1.0, step=0.01)

    def __init__(self, **kw):
        super().__init__(**kw)
        self.gain = 2.0
        self.n = 3
        self.x = 0.0
        self.z = 0.5
        self.y = 1.0
        self.flag = False
        self.add("gain", "parameter", unit="1", description="gain")
        self.add("n", "parameter", type=int, description="history length")
        self.add("x", "input", unit="m/s", description="rate")
        self.add("z", "output", unit="m", description="integral")
        self.add("y", "output", unit="m", description="gain * integral")
        self.add("flag", "output", type=bool, description="z above 1")
        self.hist = None
        self.fail_step = False

    def setup(self):
        if self.gain <= 0:
            raise ModelError(f"parameter gain = {self.gain} must be > 0")
        self.hist = np.zeros(self.n)
        self.y = self.gain * self.z

    def step(self, t, h):
        if self.fail_step:
            raise RuntimeError("boom")
        self.z += self.x * h
        self.hist = np.roll(self.hist, 1)
        self.hist[0] = self.z
        self.y = self.gain * self.z
        self.flag = self.z > 1.0

    def get_internal_state(self):
        return {"hist": self.hist}

    def set_internal_state(self, d):
        self.hist = d["hist"]


def _slave(**kw):
    s = Dummy(instance_name="d")
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _vr(s, name):
    return next(v.value_reference for v in s.vars.values() if v.name == name)


def _errors(s):
    return [m.msg for m in s.log_queue if m.status == Fmi2Status.error]


def test_registration_defaults():
    s = _slave()
    v = {var.name: var for var in s.vars.values()}
    assert v["gain"].variability == Fmi2Variability.fixed
    assert v["n"].variability == Fmi2Variability.fixed
    assert v["x"].variability == Fmi2Variability.continuous
    assert v["flag"].variability == Fmi2Variability.discrete
    # an output is computed at exit of initialisation from the parameters: no start value
    assert v["z"].initial == Fmi2Initial.calculated and v["z"].causality == Fmi2Causality.output
    assert Dummy.UNITS == {"gain": "1", "n": None, "x": "m/s", "z": "m", "y": "m", "flag": None}
    assert Dummy.VARIABLES["x"].description == "rate"
    assert SlaveBase.UNITS == {}  # each subclass has its own map
    xml = s.to_xml()
    starts = {sv.get("name"): sv[0].get("start") for sv in xml.iter("ScalarVariable")}
    assert starts["z"] is None and starts["flag"] is None
    assert xml.get("description") == "dummy integrator"
    assert xml.find("DefaultExperiment").get("stepSize") == "0.01"


def test_tunable_and_registration_errors():
    s = _slave()
    s.k = 1.0
    s.add("k", "parameter", unit="1", description="k", variability="tunable")
    assert s.vars[_vr(s, "k")].variability == Fmi2Variability.tunable
    with pytest.raises(AttributeError, match="missing"):
        s.add("missing", "input", unit="m", description="d")
    with pytest.raises(ValueError, match="twice"):
        s.add("k", "parameter", unit="1", description="k")
    with pytest.raises(ValueError, match="continuous"):
        s.count = 0
        s.add("count", "output", type=int, description="d", variability="continuous")


def test_step_binds_attributes_and_setters():
    s = _slave()
    s.set_real([_vr(s, "gain")], [3.0])
    s.set_integer([_vr(s, "n")], [4])
    s.exit_initialization_mode()
    assert s.hist.shape == (4,)
    s.set_real([_vr(s, "x")], [1.0])
    assert s.do_step(0.0, 0.1) is True
    assert s.get_real([_vr(s, "y")]) == [pytest.approx(3 * 0.6)]
    assert not _errors(s)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_input_is_an_error_naming_it(bad):
    s = _slave()
    s.exit_initialization_mode()
    s.set_real([_vr(s, "x")], [bad])
    assert s.do_step(0.0, 0.1) is False
    (msg,) = _errors(s)
    assert "input x" in msg and "not finite" in msg
    assert s.z == 0.5  # the step did not run


def test_setup_error_is_logged_and_blocks_steps():
    s = _slave(gain=-1.0)
    s.exit_initialization_mode()  # must not raise (an exception would be fmi2Fatal)
    assert any("gain = -1.0 must be > 0" in m for m in _errors(s))
    s.log_queue.clear()
    assert s.do_step(0.0, 0.1) is False
    assert any("initialisation failed" in m and "gain" in m for m in _errors(s))


def test_nonfinite_parameter_is_refused():
    s = _slave(gain=math.nan)
    s.exit_initialization_mode()
    assert any("parameter gain" in m for m in _errors(s))


def test_any_exception_in_step_becomes_error_status():
    s = _slave()
    s.exit_initialization_mode()
    s.fail_step = True
    assert s.do_step(0.0, 0.1) is False
    (msg,) = _errors(s)
    assert "RuntimeError: boom" in msg and "t=0" in msg


def test_state_roundtrip_includes_internal_arrays():
    s = _slave()
    s.exit_initialization_mode()
    s.x = 1.0
    for k in range(3):
        s.do_step(0.1 * k, 0.1)
    saved = s._get_fmu_state()
    z0, hist0 = s.z, s.hist.copy()
    for k in range(5):
        s.do_step(0.3 + 0.1 * k, 0.1)
    s.x = 7.0
    assert s.z != z0
    s._set_fmu_state(saved)
    assert s.z == z0 and s.x == 1.0 and s.y == pytest.approx(2 * z0)
    np.testing.assert_array_equal(s.hist, hist0)
    # the saved state is a deep copy: stepping again does not alter it
    s.do_step(0.3, 0.1)
    np.testing.assert_array_equal(saved["internal"]["hist"], hist0)
    # and it survives serialisation (pickle: JSON cannot hold numpy arrays)
    again = Dummy._fmu_state_from_bytes(Dummy._fmu_state_to_bytes(saved))
    s._set_fmu_state(again)
    np.testing.assert_array_equal(s.hist, hist0)


def test_port_table_matches_design_contract():
    env_in = ["tip_x", "tip_y", "tip_vx", "tip_vy"]
    law = ["gap", "normal_x", "normal_y", "stiffness", "damping", "friction_coefficient",
           "cutting_force", "law_x", "law_y"]   # docs/fmus.md, with the law's point
    assert port_names("environment", "input") == env_in
    assert port_names("environment", "output", extras=False) == law + [
        "force_x", "force_y", "force_normal", "in_contact"]
    assert port_names("plant", "input", extras=False) == [f"tau{i}" for i in range(1, 5)] + law
    # the project's extra: the rest of the law's first-order re-basing (a groove's slope)
    assert port_names("plant", "input") == [f"tau{i}" for i in range(1, 5)] + law + ["gap_slope"]
    assert "gap_slope" in port_names("environment", "output")
    assert port_names("controller", "input") == [f"theta{i}" for i in range(1, 5)] + [
        "ft_fx", "ft_fy", "ft_fz", "ft_mx", "ft_my", "ft_mz"]
    assert set(port_names("controller", "output")) == {f"tau{i}" for i in range(1, 5)} | {
        "x_des", "x_est", "force_des", "force_est", "deflection_est"}
    # every plant input from the environment is an environment output with the same unit
    env = {p.name: p for p in ports_for("environment")}
    for p in ports_for("plant"):
        if p.causality == "input" and not p.name.startswith("tau"):
            assert env[p.name].causality == "output" and env[p.name].unit == p.unit
    for kind in PORTS:
        for p in ports_for(kind):
            assert p.description and (p.unit or p.type is not float)
    assert set(MODEL_KIND.values()) == set(PORTS)


def test_add_ports_registers_the_contract():
    class Env(SlaveBase):
        def __init__(self, **kw):
            super().__init__(**kw)
            self.gap = 1.0
            self.add_ports("environment")

        def step(self, t, h):
            pass

    e = Env(instance_name="e")
    names = [v.name for v in e.vars.values()]
    assert names == port_names("environment")
    assert e.gap == 1.0 and e.in_contact is False
    assert Env.UNITS["damping"] == "N.s/m"


class Feed(SlaveBase):
    """Direct feedthrough y = k * x through evaluate()."""

    DIRECT_FEEDTHROUGH = True

    def __init__(self, **kw):
        super().__init__(**kw)
        self.k, self.x, self.y = 3.0, 1.0, 0.0
        self.evaluations = 0
        self.add("k", "parameter", unit="1", description="k")
        self.add("x", "input", unit="m", description="x")
        self.add("y", "output", unit="m", description="k x")

    def evaluate(self):
        self.evaluations += 1
        self.y = self.k * self.x

    def step(self, t, h):
        self.evaluate()


def test_feedthrough_outputs_follow_inputs_without_a_step():
    f = Feed(instance_name="f")
    assert f.vars[_vr(f, "y")].initial == Fmi2Initial.calculated
    f.exit_initialization_mode()
    assert f.get_real([_vr(f, "y")]) == [3.0]  # valid right after initialisation
    f.set_real([_vr(f, "x")], [2.0])
    assert f.get_real([_vr(f, "y")]) == [6.0]  # no doStep in between
    n = f.evaluations
    f.get_real([_vr(f, "y")])
    assert f.evaluations == n  # evaluated only when an input changed
    f.set_real([_vr(f, "x")], [math.nan])
    f.get_real([_vr(f, "y")])
    assert any("input x" in m for m in _errors(f))
    # Dummy (no evaluate) keeps pythonfmu's plain behaviour
    d = _slave()
    d.exit_initialization_mode()
    d.set_real([_vr(d, "x")], [5.0])
    assert d.get_real([_vr(d, "z")]) == [0.5]


def test_the_documented_port_table_is_the_port_definitions():
    import re
    from pathlib import Path

    from fmus.common.ports import markdown_table
    page = (Path(__file__).resolve().parents[3] / "docs" / "fmus.md").read_text()
    m = re.search(r"<!-- port-table[^>]*-->\n(.*?)\n<!-- /port-table -->", page, re.S)
    assert m, "docs/fmus.md: no table between <!-- port-table ... --> and <!-- /port-table -->"
    assert m.group(1) == markdown_table(), \
        "docs/fmus.md port table: rerun python -m fmus.common.ports"
