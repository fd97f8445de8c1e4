"""In-process tests of the HybridController slave (no FMU built): sampling and hold, errors
with clear messages and an error status, and FMU state round trips."""
import math

import numpy as np
import pytest
from pythonfmu.enums import Fmi2Status

from fmus.common import kinematics as kin
from fmus.common.geometry import Task
from fmus.common.ports import port_names
from fmus.controller.fpm_controller_slave import HybridController

TASK = Task.default()


def make(**params):
    s = HybridController(instance_name="ctrl")
    for k, v in params.items():
        setattr(s, k, v)
    s.exit_initialization_mode()
    return s


def errors(s):
    return [m.msg for m in s.log_queue if m.status == Fmi2Status.error]


def press(s, F=0.1):
    """A sensor reading of a tip pressing with F on the surface below, at the work point."""
    zeta = s.zeta_est
    s.ft_fy, s.ft_fz = -math.cos(zeta) * F, math.sin(zeta) * F
    s.ft_mx = F * TASK.T0[0]


def test_registers_the_port_contract():
    s = HybridController(instance_name="ctrl")
    registered = {v.name: v.causality.name for v in s.vars.values()}
    for causality in ("input", "output"):
        for name in port_names("controller", causality):
            assert registered.get(name) == causality, name


def test_outputs_valid_after_setup_at_the_work_point():
    s = make()
    assert s._error is None
    assert s.x_des == pytest.approx(TASK.T0[0]) and s.x_est == pytest.approx(TASK.T0[0])
    assert s.force_des == 0.01 and s.tau1 == 0.0   # the contact-keeping preload
    assert s.zeta_est == pytest.approx(TASK.zeta0)


def test_samples_every_period_and_holds_between():
    s = make()
    press(s, 0.05)
    h = s.sample_period / 4
    taus, t = [], 0.0
    for _ in range(12):
        assert s.do_step(t, h), errors(s)
        taus.append(s.tau2)
        t += h
    taus = np.array(taus)
    # a new value only at the first step of every group of four
    assert np.all(taus[1:4] == taus[0]) and np.all(taus[5:8] == taus[4])
    assert taus[4] != taus[0] and taus[8] != taus[4]
    assert s._k == 3


@pytest.mark.parametrize("h", [0.0015, 0.003, 0.0025, 0.0021, 0.0007])
def test_a_step_neither_a_multiple_nor_a_divisor_is_refused_naming_what_works(h):
    s = make()
    assert not s.do_step(0.0, h)
    msg = " ".join(errors(s))
    assert f"h = {h!r} s" in msg and "sample_period = 0.002 s" in msg
    assert "steps that work: k x 0.002 s (e.g. 0.002, 0.004, 0.01 s)" in msg
    assert "does not divide" not in msg      # 0.004 s was once called a non-divisor
    assert s.do_step(0.0, 0.002), errors(s)  # the instance is still alive


def run_at(h, n_samples, press_from=0):
    """tau2 and the sample count of a controller stepped at h over n_samples samples, the
    inputs changed once per step (a zero-order-hold master)."""
    s = make()
    k = round(h / s.sample_period)
    t, taus = 0.0, []
    for i in range(n_samples // k):
        press(s, 0.02 + 0.001 * i)
        assert s.do_step(t, h), errors(s)
        taus.append(s.tau2)
        t = (i + 1) * h
    return s, taus


@pytest.mark.parametrize("k", [2, 5])
def test_a_step_of_k_samples_takes_k_samples_with_the_inputs_held(k):
    s, taus = run_at(k * 0.002, 20)
    assert s._k == 20                        # every sample taken, none skipped
    # the same as stepping at the sample period with the inputs held for k samples
    ref = make()
    t = 0.0
    for i in range(20 // k):
        press(ref, 0.02 + 0.001 * i)
        for _ in range(k):
            assert ref.do_step(t, 0.002)
            t += 0.002
        assert ref.tau2 == taus[i]           # bit for bit


@pytest.mark.parametrize("name", ["theta2", "ft_mx", "ft_fy"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nonfinite_sensor_inputs_give_an_error_status(name, bad):
    s = make()
    setattr(s, name, bad)
    assert not s.do_step(0.0, 0.002)
    assert any(name in m for m in errors(s))
    setattr(s, name, 0.0 if name.startswith("ft") else float(getattr(make(), name)))
    assert s.do_step(0.002, 0.002), errors(s)


@pytest.mark.parametrize("gain", ["kp_p", "kd_p", "ki_p", "kp_f", "ki_f", "kd_f", "k_zeta",
                                  "kd_joint"])
def test_negative_gains_are_refused(gain):
    s = make(**{gain: -1.0})
    msg = " ".join(errors(s))
    assert gain in msg and "-1.0" in msg and ">= 0" in msg
    assert not s.do_step(0.0, 0.002)       # setup failed: every step returns an error


@pytest.mark.parametrize("params, word", [
    (dict(scheme="inverse"), "scheme"),
    (dict(sample_period=0.0), "sample_period"),  # the FMU's name, not the model's Ts
    (dict(observer_bandwidth=-5.0), "observer_bandwidth"),
    (dict(x_waypoints="0:0.28, oops"), "x_waypoints"),
    (dict(force_waypoints="5:0.1, 1:0.2"), "non-decreasing"),
    (dict(model_L1=0.0), "L1"),
    (dict(duration=0.0), "duration"),
])
def test_bad_parameters_are_refused_with_a_clear_message(params, word):
    s = make(**params)
    assert any(word in m for m in errors(s)), errors(s)
    assert not s.do_step(0.0, 0.002)


def test_external_references_when_selected():
    s = make(use_external_x_ref=True, use_external_force_ref=True)
    s.x_ref, s.force_ref = 0.3, 0.2
    assert s.do_step(0.0, 0.002)
    assert s.x_des == 0.3 and s.force_des == 0.2
    s2 = make()
    s2.x_ref, s2.force_ref = 0.3, 0.2
    assert s2.do_step(0.0, 0.002)
    assert s2.x_des == pytest.approx(TASK.T0[0], abs=1e-9) and s2.force_des == 0.01


def test_custom_waypoints():
    s = make(force_waypoints="0:0.1, 1:0.1", x_waypoints="0:0.27, 10:0.29")
    assert s.do_step(0.0, 0.002)
    assert s.force_des == pytest.approx(0.1) and s.x_des == pytest.approx(0.27)


def _outputs(s):
    names = [v.name for v in s.vars.values() if v.causality.name == "output"]
    return {n: getattr(s, n) for n in names}


def test_fmu_state_round_trip_restores_integrators_observer_and_clock():
    s = make()
    h = s.sample_period / 2
    t = 0.0
    for k in range(41):                      # an odd count: mid-sample when saved
        press(s, 0.05 + 1e-3 * k)
        s.theta1 += 1e-4
        assert s.do_step(t, h), errors(s)
        t += h
    state = s._get_fmu_state()
    blob = HybridController._fmu_state_to_bytes(state)

    def run_on(slave):
        rows, tt = [], t
        for k in range(30):
            press(slave, 0.06 + 2e-3 * k)
            slave.theta1 += 2e-4
            assert slave.do_step(tt, h)
            tt += h
            rows.append(_outputs(slave))
        return rows

    first = run_on(s)
    s._set_fmu_state(state)
    second = run_on(s)
    assert second == first
    # and through the serialised form, into a fresh instance
    other = make()
    other._set_fmu_state(HybridController._fmu_state_from_bytes(blob))
    third = run_on(other)
    assert third == first
