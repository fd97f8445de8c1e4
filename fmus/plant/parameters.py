"""The FlexibleManipulator's parameters, declared once (fmus/common/parameters.py says what
is generated from this): name, FMI type, unit, default, description, the rule and its
message. The defaults are PlantParams' (fmus/plant/params.py: the design's geometry, the
paper's beam, the documented aluminium linkage), taken once at import while the FMU's
resources certainly exist.

To add a parameter: one ``Param`` here, then use it in ``PlantParams`` / the C model.
"""
from __future__ import annotations

from ..common.parameters import (Param, between, flag, finite, integer, length, nonnegative,
                                 one_of, position, positive)
from .beam import LAYOUTS
from .params import CONTACT_COUPLINGS, N_S_MAX, PlantParams

_D = PlantParams()
_G, _B = _D.geometry, _D.beam
_POSE = "the initial pose must be one the arm can reach"


def _real(name, unit, description, rule, default=None, **kw):
    return Param(name, float, unit, float(getattr(_D, name) if default is None else default),
                 description, rule, **kw)


def _int(name, description, rule, **kw):
    return Param(name, int, None, int(getattr(_D, name)), description, rule, **kw)


PARAMETERS = (
    # geometry (Geometry): the lengths fix the initial pose through the inverse kinematics
    _real("L0", "m", "distance between the base joints A' and A", length(), _G.L0,
          model_rule=_POSE),
    _real("L1", "m", "length of the proximal links L1 (A-B, A'-B')", length(), _G.L1,
          model_rule=_POSE),
    _real("L4", "m", "length of the distal links L4 (B-N, B'-M)", length(), _G.L4,
          model_rule=_POSE),
    _real("L9", "m", "length of the coupler L9 (M-N)", length(), _G.L9, model_rule=_POSE),
    _real("psi", "rad", "angle of the undeflected beam L10 relative to the direction M -> N",
          finite(), _G.psi, model_rule=_POSE),
    _real("L10", "m", "length of the flexible link L10 (the beam)", length(), _G.L10,
          model_rule=_POSE),
    # the beam (BeamData)
    _real("beam_E", "Pa", "Young's modulus of the beam", positive(), _B.E),
    _real("beam_thickness", "m", "beam thickness in the plane of bending", length(),
          _B.thickness),
    _real("beam_width", "m", "beam width out of the plane", length(), _B.width),
    _real("beam_mass", "kg", "beam mass", positive(), _B.mass),
    # the plant's own (PlantParams)
    _real("damping_ratio", "1", "structural damping ratio of the first bending mode "
          "(stiffness-proportional damping)", nonnegative()),
    _real("link_density", "kg/m", "mass per length of the rigid links L1, L4, L9 (aluminium "
          "bar)", positive()),
    _real("link_width", "m", "in-plane width of the rigid links (for their inertia)",
          length()),
    _real("joint_mass", "kg", "hardware mass of each passive joint, at the distal end of its "
          "link", nonnegative()),
    _real("sensor_mass", "kg", "mass of the F/T sensor and beam clamp at P", positive()),
    _real("sensor_inertia", "kg.m2", "moment of inertia of the sensor and clamp about P",
          nonnegative()),
    _real("rotor_inertia", "kg.m2", "motor rotor inertia at each base joint", positive()),
    _real("joint_viscous", "N.m.s/rad", "viscous friction at each base joint", nonnegative()),
    _real("joint_coulomb", "N.m", "Coulomb friction torque at each base joint", nonnegative()),
    _real("joint_friction_velocity", "rad/s", "regularisation velocity of the joint Coulomb "
          "friction (tanh)", positive()),
    _real("tau_max", "N.m", "torque saturation of each motor", positive()),
    _real("gravity_x", "m/s2", "gravity along the base x axis (in the plane)", finite()),
    _real("gravity_y", "m/s2", "gravity along the base y axis (in the plane)", finite()),
    _real("gravity_z", "m/s2", "gravity normal to the plane (no effect on the planar motion)",
          finite()),
    _real("friction_velocity", "m/s", "regularisation velocity v_reg of the tip friction, "
          "tanh(v_t/v_reg)", positive()),
    # the F/T noise draws on numpy's generator: the native build refuses it by name
    _real("noise_force", "N", "standard deviation of the F/T force noise (0: off)",
          nonnegative(), native_default_only=True),
    _real("noise_moment", "N.m", "standard deviation of the F/T moment noise (0: off)",
          nonnegative(), native_default_only=True),
    _real("tip_x0", "m", "initial undeflected tip position x", position(), model_rule=_POSE),
    _real("tip_y0", "m", "initial undeflected tip position y", position(), model_rule=_POSE),
    _real("zeta0", "rad", "initial undeflected beam direction", finite(), model_rule=_POSE),
    _real("max_step", "s", "longest step taken with frozen terms: a longer communication step "
          "is taken as several equal steps of at most this length (each of `substeps` "
          "substeps)", between(1e-6, 1.0, "a number of seconds from 1e-6 to 1")),
    # integers: each bounds what is sized by it, checked before anything is allocated
    _int("n_s", "number of virtual torsion springs of the beam (1 to 200)",
         integer(1, N_S_MAX)),
    _int("encoder_ppr", "encoder pulses per revolution (0: exact angles)",
         integer(0, text="an integer >= 0 (0: exact angles)")),
    _int("counts_per_pulse", "encoder counts per pulse (4: quadrature decoding)", integer(1)),
    # numpy's generator takes seeds >= 0 only
    _int("noise_seed", "seed of the F/T sensor noise", integer(0)),
    _int("substeps", "plant substeps per step of at most max_step (a longer communication "
         "step is several such steps)", integer(1, 1000)),
    Param("layout", str, None, _D.layout, "beam discretisation: 'hencky' (default) or "
          "'equal' (corrected Eq. 1)", one_of(*LAYOUTS)),
    Param("hold_arm", bool, None, False, "hold the four joints fixed (a clamped beam on a "
          "held arm, for tests)", flag()),
    Param("contact_coupling", str, None, _D.contact_coupling, "'impedance' (default): the "
          "reported contact law integrated inside the substeps (port contract); 'force_hold': "
          "the naive scheme, the law's force at the exchange point held over the step "
          "(diverges on a stiff surface; for contrast)", one_of(*CONTACT_COUPLINGS),
          native_default_only=True),
)
CROSS = ()
