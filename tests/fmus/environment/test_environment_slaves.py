"""In-process tests of the three environment slaves (no FMU built): the port set, direct
feedthrough, the groove advanced by do_step, FMU state round trip, refused parameters and
non-finite inputs (logged, error status, never an exception out of a pythonfmu call)."""
import math

import numpy as np
import pytest
from pythonfmu.enums import Fmi2Causality, Fmi2Status

from fmus.common.ports import port_names
from fmus.environment.contact import evaluate, new_state
from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
from fmus.environment.fpm_nonuniform_env_slave import NonuniformEnvironment
from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
from fmus.environment.slave_base import EXTRA_OUTPUTS

CLASSES = [RigidEnvironment, DeformableEnvironment, NonuniformEnvironment]
H = 0.002


def _make(cls, **params):
    s = cls(instance_name="env", resources=None)
    for k, v in params.items():
        s.set_real([_vr(s, k)], [v]) if isinstance(v, float) else s.set_integer([_vr(s, k)], [v])
    return s


def _vr(s, name):
    return next(v.value_reference for v in s.vars.values() if v.name == name)


def _get(s, *names):
    out = []
    for n in names:
        var = s.vars[_vr(s, n)]
        get = s.get_boolean if n == "in_contact" else s.get_real
        out.append(get([var.value_reference])[0])
    return out if len(out) > 1 else out[0]


def _set(s, **values):
    names = list(values)
    s.set_real([_vr(s, n) for n in names], [float(values[n]) for n in names])


def _errors(s):
    return [m.msg for m in s.log_queue if m.status == Fmi2Status.error]


def _outputs(s):
    return {v.name: (s.get_boolean if v.name == "in_contact" else s.get_real)([v.value_reference])[0]
            for v in s.vars.values() if v.causality == Fmi2Causality.output}


def test_same_port_set_for_the_three_environments():
    sets = []
    for cls in CLASSES:
        s = _make(cls)
        io = [(v.name, v.causality.name, cls.UNITS[v.name]) for v in s.vars.values()
              if v.causality in (Fmi2Causality.input, Fmi2Causality.output)]
        sets.append(io)
        names = [n for n, _, _ in io]
        assert names == port_names("environment") + [e[0] for e in EXTRA_OUTPUTS]
    assert sets[0] == sets[1] == sets[2]
    assert all(c.direct_feedthrough() for c in CLASSES)


@pytest.mark.parametrize("cls", CLASSES)
def test_defaults_start_on_the_surface_at_rest(cls):
    s = _make(cls)
    s.exit_initialization_mode()
    o = _outputs(s)
    assert o["force_normal"] == 0.0 and o["force_x"] == 0.0 and o["cutting_force"] == 0.0
    assert o["normal_x"] == 0.0 and o["normal_y"] == 1.0 and o["gap"] == 0.0
    assert o["in_contact"] is True  # the undeflected tip just touches the surface at t = 0
    assert o["friction_coefficient"] == s.mu
    assert s.do_step(0.0, H) is True and not _errors(s)


@pytest.mark.parametrize("cls", CLASSES)
def test_outputs_follow_the_inputs_without_a_step(cls):
    """Direct feedthrough: set inputs, read outputs, no do_step in between, in
    initialisation mode as well as between steps."""
    s = _make(cls)
    y0, x0 = s.surface_y, s.surface_x
    d = 1e-5 if cls is RigidEnvironment else 1e-3
    _set(s, tip_y=y0 - d)                    # initialisation mode, before setup
    f_init = _get(s, "force_normal")
    assert f_init > 0.0
    s.exit_initialization_mode()
    assert _get(s, "force_normal") == f_init
    for k, dd in enumerate((2 * d, 0.5 * d, -d)):
        _set(s, tip_x=x0 + 1e-3 * k, tip_y=y0 - dd, tip_vx=0.01, tip_vy=-0.001)
        ref = evaluate(s._params, s._state, x0 + 1e-3 * k, y0 - dd, 0.01, -0.001)
        got = _get(s, "force_normal", "stiffness", "gap", "force_x", "force_y", "penetration")
        assert got == pytest.approx([ref.force_normal, ref.stiffness, ref.gap, ref.force_x,
                                     ref.force_y, ref.penetration], rel=1e-15, abs=0)
        assert s.do_step(k * H, H)
    assert _get(s, "force_normal") == 0.0 and _get(s, "in_contact") is False


def _cut(s, n_steps, v=0.01, d=1e-3, t0=0.0):
    """Slide the tip along the surface at depth d, as a master would: set, read, step."""
    x, y = s.tip_x, s.surface_y - d
    for k in range(n_steps):
        x += v * H
        _set(s, tip_x=x, tip_y=y, tip_vx=v, tip_vy=0.0)
        _get(s, "force_normal")
        assert s.do_step(t0 + k * H, H)
    return x


@pytest.mark.parametrize("cls", [DeformableEnvironment, NonuniformEnvironment])
def test_do_step_cuts_the_groove_which_persists(cls):
    s = _make(cls)
    s.exit_initialization_mode()
    x_start = s.tip_x
    _cut(s, 500)  # 10 mm at 10 mm/s, 1 mm deep
    area = _get(s, "cut_area")
    assert area == pytest.approx(0.01 * s.cut_ratio * 1e-3, rel=0.02)
    # at the blade's edge the slit has not opened (it opens over the blade's length behind
    # it: at most cut * ds / blade_length shows at the tip, by interpolation)
    assert _get(s, "groove_depth") <= 0.5e-3 * 1e-4 / s.blade_length
    # lift off and come back over the middle of the cut: the surface there is lower
    _set(s, tip_x=x_start + 0.005, tip_y=s.surface_y + 0.01, tip_vx=0.0)
    assert s.do_step(1.0, H)
    _set(s, tip_y=s.surface_y - 1e-3)
    assert _get(s, "groove_depth") == pytest.approx(0.5e-3)
    assert _get(s, "penetration") == pytest.approx(0.5e-3)
    assert _get(s, "cut_area") == area


def test_rigid_surface_is_not_cut():
    s = _make(RigidEnvironment)
    s.exit_initialization_mode()
    _cut(s, 100, d=1e-5)
    assert _get(s, "cut_area") == 0.0 and _get(s, "groove_depth") == 0.0
    assert _get(s, "cutting_force") == 0.0


@pytest.mark.parametrize("cls", [DeformableEnvironment, NonuniformEnvironment])
def test_fmu_state_round_trip_restores_the_groove(cls):
    s = _make(cls)
    s.exit_initialization_mode()
    _cut(s, 200)
    saved = s._get_fmu_state()
    o_saved, groove, area = _outputs(s), s._state.groove.copy(), _get(s, "cut_area")
    _cut(s, 300, t0=0.4)
    _set(s, tip_x=s.surface_x - 0.01)
    assert _get(s, "cut_area") > area
    s._set_fmu_state(cls._fmu_state_from_bytes(cls._fmu_state_to_bytes(saved)))
    np.testing.assert_array_equal(s._state.groove, groove)
    assert _get(s, "cut_area") == area
    assert _outputs(s) == o_saved  # inputs restored too: the same report
    # stepping on from the restored state repeats the same cut
    _cut(s, 300, t0=0.4)
    again = _get(s, "cut_area")
    s._set_fmu_state(saved)
    _cut(s, 300, t0=0.4)
    assert _get(s, "cut_area") == again
    assert not _errors(s)


@pytest.mark.parametrize("cls, params, words", [
    (RigidEnvironment, dict(k_contact=0.0), ["k_contact = 0.0"]),
    (RigidEnvironment, dict(k_contact=-1e5), ["k_contact = -100000.0"]),
    (DeformableEnvironment, dict(youngs_modulus=-1.0), ["youngs_modulus = -1.0"]),
    (DeformableEnvironment, dict(groove_nodes=1), ["groove_nodes = 1"]),
    (NonuniformEnvironment, dict(layer_thickness=0.04), ["layer_thickness = 0.04",
                                                        "body_thickness = 0.03"]),
    (NonuniformEnvironment, dict(object_modulus=0.0), ["object_modulus = 0.0"]),
    (NonuniformEnvironment, dict(mu=math.inf), ["parameter mu", "not finite"]),
])
def test_bad_parameters_are_logged_and_block_steps(cls, params, words):
    s = _make(cls, **params)
    _set(s, tip_y=s.surface_y - 1e-3)
    o = _outputs(s)                   # must not raise, before or after setup
    assert all(math.isfinite(v) for v in o.values())
    s.exit_initialization_mode()      # must not raise (pythonfmu: fmi2Fatal)
    errs = _errors(s)
    assert errs and all(w in errs[-1] for w in words), errs
    _outputs(s)
    s.log_queue.clear()
    assert s.do_step(0.0, H) is False
    assert any("initialisation failed" in m and words[0] in m for m in _errors(s))


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_inputs_are_logged_and_refused(cls, bad):
    s = _make(cls)
    s.exit_initialization_mode()
    _set(s, tip_y=s.surface_y - 1e-6)
    good = _outputs(s)
    _set(s, tip_vy=bad)
    held = _outputs(s)                # getters never raise; they hold the last valid report
    assert held == good
    (msg,) = _errors(s)
    assert "tip_vy" in msg and "not finite" in msg
    _outputs(s)                       # logged once per bad input set
    assert len(_errors(s)) == 1
    s.log_queue.clear()
    assert s.do_step(0.0, H) is False
    (msg,) = _errors(s)
    assert "input tip_vy" in msg and "not finite" in msg
    # a valid input afterwards is served again
    _set(s, tip_vy=0.0)
    assert s.do_step(H, H) is True
    assert _outputs(s) == good
