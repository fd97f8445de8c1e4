"""FMI 2.0 call sequences and statuses of every slave, in-process (no FMU built): a call in
the wrong state, a non-positive step, and the outputs after a refused step (docs/fmus.md)."""
import math

import pytest
from pythonfmu.enums import Fmi2Status

from fmus.controller.fpm_controller_slave import HybridController
from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
from fmus.environment.fpm_nonuniform_env_slave import NonuniformEnvironment
from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
from fmus.plant.fpm_plant_slave import FlexibleManipulator

CLASSES = [FlexibleManipulator, HybridController, RigidEnvironment, DeformableEnvironment,
           NonuniformEnvironment]
H = 0.002


def _new(cls):
    return cls(instance_name="s", resources=None)


def _errors(s):
    msgs = [m.msg for m in s.log_queue if m.status == Fmi2Status.error]
    s.log_queue.clear()
    return msgs


def _reals(s, causality):
    return [v for v in s.vars.values()
            if v.causality.name == causality and type(v).__name__ == "Real"]


def _outputs(s):
    return s.get_real([v.value_reference for v in _reals(s, "output")])


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_do_step_before_exit_of_initialisation_is_an_error(cls):
    s = _new(cls)
    s.enter_initialization_mode()
    assert s.do_step(0.0, H) is False
    (msg,) = _errors(s)
    assert "fmi2DoStep before fmi2ExitInitializationMode" in msg
    s.exit_initialization_mode()  # the instance is still usable
    assert s.do_step(0.0, H) is True, _errors(s)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_do_step_after_terminate_is_an_error(cls):
    s = _new(cls)
    s.exit_initialization_mode()
    assert s.do_step(0.0, H) is True
    s.terminate()
    assert s.do_step(H, H) is False
    (msg,) = _errors(s)
    assert "fmi2DoStep after fmi2Terminate" in msg


@pytest.mark.parametrize("h", [0.0, -0.002, -0.1, math.nan, -math.inf, math.inf])
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_a_non_positive_or_infinite_step_is_refused_and_changes_nothing(cls, h):
    s = _new(cls)
    s.exit_initialization_mode()
    assert s.do_step(0.0, H) is True
    before = _outputs(s)
    assert s.do_step(H, h) is False
    (msg,) = _errors(s)
    assert f"h = {h!r} s" in msg and "must be a finite number > 0" in msg
    assert _outputs(s) == before
    assert s.do_step(H, H) is True, _errors(s)  # and it goes on


# inputs with a finite but absurd value that the models refuse (found by probing each input)
REFUSED = [(HybridController, "ft_mx", 1e300), (DeformableEnvironment, "tip_y", -1e300),
           (FlexibleManipulator, "stiffness", -1e300), (RigidEnvironment, "tip_x", math.nan),
           (NonuniformEnvironment, "tip_vy", math.inf), (FlexibleManipulator, "tau1", math.nan)]


@pytest.mark.parametrize("cls,name,value", REFUSED, ids=lambda x: getattr(x, "__name__", str(x)))
def test_after_a_refused_step_the_outputs_are_the_last_valid_ones(cls, name, value):
    s = _new(cls)
    s.exit_initialization_mode()
    assert s.do_step(0.0, H) is True
    state = s._get_fmu_state()
    good = _outputs(s)
    vr = next(v.value_reference for v in _reals(s, "input") if v.name == name)
    s.set_real([vr], [value])
    assert s.do_step(H, H) is False
    assert _errors(s)
    after = _outputs(s)
    assert all(math.isfinite(v) for v in after)
    assert after == good
    # and a restored state steps again
    s._set_fmu_state(state)
    assert s.do_step(H, H) is True, _errors(s)
    assert all(math.isfinite(v) for v in _outputs(s))


# ---------------------------------------------------------------- meaningless parameters
def _controller(**params):
    s = HybridController(instance_name="ctrl")
    for k, v in params.items():
        setattr(s, k, v)
    s.exit_initialization_mode()
    return s


@pytest.mark.parametrize("params,expect", [
    (dict(force_max=-1.0), "parameter force_max = -1.0 N: it must be a finite number >= 0; "
                           "the tool presses on the surface"),
    (dict(force_waypoints="0:0, 1:-0.1"), "force_waypoints: a desired normal force of -0.1 N"),
    (dict(force_max=1e9), "force_max: the desired normal force of 1e+09 N is far past the "
                          "beam's deflection limit: 0.444 N"),
])
def test_a_physically_meaningless_desired_force_is_refused_at_initialisation(params, expect):
    s = _controller(**params)
    assert s._error is not None
    assert any(expect in m for m in _errors(s)), _errors(s)
    assert s.do_step(0.0, H) is False


def test_a_desired_force_past_what_the_beam_carries_is_a_warning_naming_the_limit():
    s = _controller(force_max=0.6)
    assert s._error is None
    (warning,) = [m.msg for m in s.log_queue if m.status == Fmi2Status.warning]
    assert "0.6 N exceeds the beam's deflection limit: 0.444 N" in warning
    assert "%" not in warning  # importers format log messages as printf formats
    assert s.do_step(0.0, H) is True
    assert not [m.msg for m in _controller(force_max=0.3).log_queue
                if m.status == Fmi2Status.warning]  # the paper's 0.3 N is fine
