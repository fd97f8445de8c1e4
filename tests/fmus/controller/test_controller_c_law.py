"""The controller's C sample (fmus/controller/csrc/hybrid_law.c) against its Python reference
(HybridControlLaw._sample_python): same outputs and same state to round-off (1e-12) on both
schemes, every profile blend, external references, saturation and anti-windup, state save and
restore across the two, and the same error for non-finite readings."""
import math

import numpy as np
import pytest

from fmus.common import clib
from fmus.common import kinematics as kin
from fmus.common.geometry import Task
from fmus.controller.control_law import C_SOURCE, SAMPLE_OUTPUTS, ControllerParams, \
    HybridControlLaw
from fmus.controller.reference import Profile

TASK = Task.default()
P = ControllerParams()
TOL = 1e-12


def _theta0(p=P):
    return kin.inverse_kinematics(p.geom, TASK.T0[0], TASK.T0[1], TASK.zeta0, p.seg,
                                  np.zeros(1))


def _pair(params=P, **kw):
    c = HybridControlLaw(params, **kw)
    py = HybridControlLaw(params, c_code=False, **kw)
    if not c.in_c:
        pytest.skip(f"no native controller: {clib.reason(C_SOURCE)}")
    assert not py.in_c
    return c, py


def _readings(n, seed, F=0.2, jitter=2e-3, moment_scale=1.0):
    """A wandering pose near the work point and a pressing sensor reading (with noise)."""
    rng = np.random.default_rng(seed)
    th0 = _theta0()
    th = th0 + np.cumsum(rng.normal(0.0, jitter, (n, 4)), axis=0) * 0.1
    out = []
    for k in range(n):
        f = F * (1.0 + 0.5 * math.sin(0.01 * k)) + rng.normal(0.0, 0.01)
        z = TASK.zeta0
        ft = [rng.normal(0.0, 1e-3), -math.cos(z) * f, math.sin(z) * f,
              moment_scale * f * 0.28 + rng.normal(0.0, 1e-4), 0.0, rng.normal(0.0, 1e-5)]
        out.append((list(th[k]), ft))
    return out


def _close(a, b):
    return abs(a - b) <= TOL * max(1.0, abs(a), abs(b))


def _assert_same(c, py, t, theta, ft, **refs):
    oc = c.sample(t, theta, ft, **refs)
    op = py.sample(t, theta, ft, **refs)
    assert oc["saturated"] == op["saturated"], t
    for i in range(4):
        assert _close(oc["tau"][i], op["tau"][i]), (t, i, oc["tau"], op["tau"])
    for name in SAMPLE_OUTPUTS:
        assert _close(oc[name], op[name]), (t, name, oc[name], op[name])
    sc, sp = c.get_state(), py.get_state()
    assert sc["started"] == sp["started"]
    for key in ("theta_hat", "omega_hat"):
        assert all(_close(a, b) for a, b in zip(sc[key], sp[key])), (t, key)
    for key in ("int_x", "int_f", "zeta_ref"):
        assert _close(sc[key], sp[key]), (t, key)
    return oc


@pytest.mark.parametrize("scheme", ["modified", "original"])
def test_native_equals_python_over_the_default_run(scheme):
    """Default profiles (quintic position, cosine force): samples spread over the 30 s run,
    through the force ramps and the turn of the stroke."""
    c, py = _pair(P.with_(scheme=scheme))
    for k, (theta, ft) in enumerate(_readings(600, seed=1)):
        _assert_same(c, py, k * 0.05, theta, ft)


def test_native_equals_python_with_saturation_and_anti_windup():
    """Large force errors drive the torques into the limit: conditional integration and the
    scaled vector must match, and so must the integrator clamps."""
    c, py = _pair(P.with_(tau_max=0.6, int_f_max=0.05, int_x_max=1e-4))
    sat = 0
    for k, (theta, ft) in enumerate(_readings(400, seed=2, F=2.0)):
        sat += _assert_same(c, py, 4.5 + k * P.Ts, theta, ft)["saturated"]
    assert 0 < sat < 400


def test_native_equals_python_with_external_references_linear_profile_and_zeta_ref():
    prof = Profile((0.0, 0.1, 0.1, 0.5), (TASK.T0[0], TASK.T0[0] + 1e-3, TASK.T0[0], 0.3),
                   "linear")
    c, py = _pair(P.with_(zeta_ref=TASK.zeta0 + 0.01), x_profile=prof,
                  f_profile=Profile((0.0, 1.0), (0.0, 0.5), "quintic"))
    for k, (theta, ft) in enumerate(_readings(300, seed=3)):
        refs = {}
        if k % 3 == 1:
            refs["x_ref"] = TASK.T0[0] + 1e-3 * math.sin(k)
        if k % 4 == 2:
            refs["f_ref"] = 0.1 + 0.001 * k
        _assert_same(c, py, k * P.Ts, theta, ft, **refs)


def test_state_saved_from_one_restores_into_the_other():
    c, py = _pair()
    data = _readings(200, seed=4)
    for k, (theta, ft) in enumerate(data[:100]):
        _assert_same(c, py, k * P.Ts, theta, ft)
    saved_c, saved_py = c.get_state(), py.get_state()
    assert saved_c.keys() == saved_py.keys()
    c.set_state(saved_py)
    py.set_state(saved_c)
    for k, (theta, ft) in enumerate(data[100:], start=100):
        _assert_same(c, py, k * P.Ts, theta, ft)
    # a restored state replays the same samples
    c.set_state(saved_c)
    replay = [c.sample(k * P.Ts, *data[k]) for k in range(100, 110)]
    c.set_state(saved_c)
    again = [c.sample(k * P.Ts, *data[k]) for k in range(100, 110)]
    assert replay == again


def test_replacing_a_profile_repacks_it_for_the_c_code():
    c, py = _pair()
    theta, ft = _readings(1, seed=5)[0]
    for law in (c, py):
        law.x_profile = Profile((0.0,), (TASK.T0[0] + 5e-3,))
    assert c.in_c
    out = _assert_same(c, py, 1.0, theta, ft)
    assert out["x_des"] == TASK.T0[0] + 5e-3
    c.f_profile = lambda t: (0.1, 0.0)   # not a Profile: the Python code takes over
    assert not c.in_c and c.sample(1.0, theta, ft)["force_des"] == 0.1


def test_non_finite_readings_raise_the_same_error_and_change_nothing():
    c, py = _pair()
    theta, ft = _readings(1, seed=6)[0]
    c.sample(0.0, theta, ft)
    py.sample(0.0, theta, ft)
    before = c.get_state()
    bad = list(ft)
    bad[3] = math.nan
    msgs = []
    for law in (c, py):
        with pytest.raises(ValueError, match="controller inputs must be finite") as e:
            law.sample(P.Ts, theta, bad)
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1]
    assert c.get_state() == before


# ---------------------------------------------------------------- the built-in force profile
@pytest.mark.parametrize("args", [
    (0.3, 30.0), (0.3, 30.0, 0.15, 3, 1.0), (1.7, 12.3, 0.1, 7, 0.3), (0.0, 2.0, 0.0, 1, 5.0),
    (2.0, 1e-300, 0.0, 2047, 1e300), (0.3, 30.0, 0.15, 1, 1e-300), (0.1, 7.0, 0.7, 2, 0.01, 0.9),
])
def test_the_force_profile_is_computed_in_c_with_the_python_loop_s_doubles(args, monkeypatch):
    """The PythonFMU slave and the native controller.c take the built-in force profile from
    one C function (hybrid_law.c's hc_force_profile); the Python loop, the fallback without
    a library, gives the same doubles."""
    from fmus.controller import reference
    fn = reference._c_force_profile()
    if fn is None:
        pytest.skip(f"no native controller: {clib.reason(C_SOURCE)}")
    calls = []
    monkeypatch.setattr(reference, "_c_profile", [lambda *a: calls.append(a) or fn(*a)])
    c = reference.default_force_profile(*args)
    assert len(calls) == 1  # the C function made it
    py = reference.default_force_profile(*args, c_code=False)
    assert c == py and len(c.times) == 2 * (args[3] if len(args) > 3 else 3) + 1


def test_the_c_force_profile_refuses_as_the_python_loop():
    from fmus.controller import reference
    if reference._c_force_profile() is None:
        pytest.skip(f"no native controller: {clib.reason(C_SOURCE)}")
    for c_code in (True, False):
        with pytest.raises(ValueError, match="force profile ramp_time = 0.0 s must be > 0"):
            reference.default_force_profile(0.3, 30.0, ramp_time=0.0, c_code=c_code)
    f = reference._c_force_profile()
    t = (reference.ctypes.c_double * 3)()
    assert f(0.3, 30.0, 0.15, 3, 1.0, 0.75, t, t, 3) == -3  # too many for the buffer: none
    assert list(t) == [0.0, 0.0, 0.0]
    assert f(0.3, -1.0, 0.15, 3, 1.0, 0.75, t, t, 3) == -1
