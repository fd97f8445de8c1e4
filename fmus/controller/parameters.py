"""The HybridController's parameters, declared once (fmus/common/parameters.py says what is
generated from this): name, FMI type, unit, default, description, the rule and its message.
The defaults are ControllerParams' (fmus/controller/control_law.py) and the design's
(Geometry, Task, BeamData: the controller's own one-spring model starts as the plant).

To add a parameter: one ``Param`` here, then use it in the slave's ``_params()`` and in
fmus/controller/native/controller.c's ``build()``.
"""
from __future__ import annotations

from ..common.geometry import BeamData, Geometry, Task
from ..common.parameters import (Param, between, finite, flag, integer, length, nonnegative,
                                 one_of, positive, text)
from .control_law import SCHEMES, ControllerParams

_P = ControllerParams.__dataclass_fields__  # defaults live in one place: the dataclass
_GEOM, _TASK, _BEAM = Geometry.default(), Task.default(), BeamData()
_FORCE = "the desired force must be one the beam can carry"
# the built-in force profile: levels ramps and holds, 2 + 2 levels waypoints (the native
# build's profile buffer takes 4096): refused beyond, before anything is allocated
FORCE_LEVELS_MAX = 2047
# the built-in force profile ends its last ramp at this fraction of the duration
FORCE_END_FRACTION = 0.75


def _d(name):
    return float(_P[name].default)


def _real(name, unit, description, rule, default=None, **kw):
    return Param(name, float, unit, _d(name) if default is None else float(default),
                 description, rule, **kw)


_GAIN = " (a negative gain turns the loop's feedback positive)"

PARAMETERS = (
    _real("sample_period", "s", "controller sample period; the communication step must be a "
          "whole multiple of it (k samples per step, inputs held) or a whole fraction",
          positive(), _d("Ts")),
    _real("surface_angle", "rad", "angle of the surface tangent (task-frame position axis) to "
          "the base x axis", finite()),
    Param("scheme", str, None, _P["scheme"].default, "'modified' (Eqs. 24-25, Fisher & "
          "Mujtaba) or 'original' (Eq. 19, J^-1 -> J^+; kinematically unstable)",
          one_of(*SCHEMES)),
    _real("kp_p", "N.m/rad", "position loop proportional gain on q_es (Eq. 21)",
          nonnegative(), why=_GAIN),
    _real("kd_p", "N.m.s/rad", "position loop derivative gain on qdot_es (Eq. 21)",
          nonnegative(), why=_GAIN),
    _real("ki_p", "N.m/(rad.s)", "position loop integral gain (Eq. 21)", nonnegative(),
          why=_GAIN),
    _real("kp_f", "1", "force loop proportional gain on lambda_e (Eq. 21)", nonnegative(),
          why=_GAIN),
    _real("ki_f", "1/s", "force loop integral gain (Eq. 21)", nonnegative(), why=_GAIN),
    _real("kd_f", "N.s/m", "force loop damping of the tip velocity into the surface",
          nonnegative(), why=_GAIN),
    _real("force_feedforward", "1", "weight of the desired-force feedforward (S_perp J)^T F_d "
          "(0: none, 1: full)", nonnegative(), why=_GAIN),
    _real("force_min", "N", "contact-keeping preload: the force loop regulates "
          "max(F_d, force_min), reported as force_des", nonnegative(), model_rule=_FORCE),
    _real("foreshortening", "1", "tip estimate's axial correction, times L v^2 (0.4: bent "
          "cantilever; 0: the paper's one-spring estimate alone)", nonnegative(), why=_GAIN),
    _real("k_zeta", "N.m/rad", "orientation hold stiffness (null space of J)", nonnegative(),
          why=_GAIN),
    _real("d_zeta", "N.m.s/rad", "orientation hold damping (null space of J)", nonnegative(),
          why=_GAIN),
    _real("kd_joint", "N.m.s/rad", "joint-space damping on the observed velocities",
          nonnegative(), why=_GAIN),
    _real("observer_bandwidth", "rad/s", "high-gain observer bandwidth 1/eps", positive()),
    _real("tau_max", "N.m", "motor torque limit (the torque vector is scaled down)",
          positive()),
    _real("int_x_max", "m.s", "anti-windup clamp of the position error integral", positive()),
    _real("int_f_max", "N.s", "anti-windup clamp of the force error integral", positive()),
    Param("hold_initial_zeta", bool, None, True, "hold the orientation measured at the first "
          "sample (else zeta_ref)", flag()),
    _real("zeta_ref", "rad", "orientation to hold when hold_initial_zeta is false", finite(),
          _TASK.zeta0),
    # the controller's nominal model (its own, one spring)
    *(_real(f"model_{n}", "m", f"controller's nominal {n} (its own one-spring model)",
            length(), getattr(_GEOM, n))
      for n in ("L0", "L1", "L4", "L9")),
    _real("model_psi", "rad", "controller's nominal psi (its own one-spring model)", finite(),
          _GEOM.psi),
    _real("model_L10", "m", "controller's nominal L10 (its own one-spring model)", length(),
          _GEOM.L10, model_rule=_FORCE),
    _real("model_EI", "N.m2", "controller's nominal bending stiffness E I of the beam "
          "(Eq. 27)", positive(), _BEAM.EI, model_rule=_FORCE),
    # references
    Param("use_external_x_ref", bool, None, False, "take the position reference from the "
          "x_ref input", flag()),
    Param("use_external_force_ref", bool, None, False, "take the force reference from the "
          "force_ref input", flag()),
    _real("duration", "s", "duration of the built-in position trajectory (out over the stroke "
          "and back)", positive(), 30.0),
    _real("x_start", "m", "start (and end) of the built-in position trajectory along the "
          "surface", finite(), _TASK.T0[0]),
    _real("stroke", "m", "stroke of the built-in position trajectory", finite(), _TASK.stroke),
    # a normal force the tool presses with: never negative, whichever profile it feeds
    _real("force_max", "N", "final level of the built-in force profile", nonnegative(),
          _TASK.force_max, why="; the tool presses on the surface", model_rule=_FORCE),
    _real("force_start_fraction", "1", "fraction of duration with zero desired force at the "
          "start (Fig. 11)", between(0.0, FORCE_END_FRACTION, hi_open=True,
                                     text=f"in [0, {FORCE_END_FRACTION:g}): the ramps end "
                                     f"at {FORCE_END_FRACTION:g} x duration"), 0.15),
    Param("force_levels", int, None, 3, "number of equal ramps-and-holds of the built-in force "
          "profile", integer(1, FORCE_LEVELS_MAX)),
    _real("force_ramp_time", "s", "duration of each force ramp", positive(), 1.0),
    Param("x_waypoints", str, None, "", "custom position waypoints 't:x, t:x, ...' (quintic "
          "blends); empty: the built-in trajectory", text(),
          model_rule="the waypoints must parse"),
    Param("force_waypoints", str, None, "", "custom force waypoints 't:F, t:F, ...' (linear "
          "ramps); empty: the built-in profile", text(),
          model_rule="the waypoints must parse and the force be one the beam can carry"),
)
CROSS = ()
