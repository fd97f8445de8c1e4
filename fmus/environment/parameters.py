"""The environments' parameters, declared once (fmus/common/parameters.py says what is
generated from this): name, FMI type, unit, default, description, the rule and its message,
for the three environments (what they share first). The defaults are contact.py's
(RIGID_DEFAULTS, DEFORMABLE_DEFAULTS, NONUNIFORM_DEFAULTS: the cited material data) and the
task's surface.

To add a parameter: one ``Param`` here, then pass it on in the slave's ``build_params()``
(contact.py's builders) and read it in fmus/environment/native/environment.c.
"""
from __future__ import annotations

from ..common.geometry import Task
from ..common.parameters import (Cross, Param, between, finite, integer, nonnegative, position,
                                 positive)
from .contact import DEFORMABLE_DEFAULTS, NONUNIFORM_DEFAULTS, RIGID_DEFAULTS

_TASK = Task.default()
_HERTZ = "the Hertz stiffness 4/3 E/(1 - nu^2) sqrt(R) must be finite and > 0"
_DAMPING = "the contact damping 2 damping_ratio sqrt(k_contact contact_mass) must be finite"
_GRID = "the blade must be at least as long as the groove grid's spacing"
# most nodes of the groove grid (two arrays of them per instance)
GROOVE_NODES_MAX = 1000000


def _real(name, default, unit, description, rule, **kw):
    return Param(name, float, unit, float(default), description, rule, **kw)


COMMON = (
    _real("surface_x", _TASK.T0[0], "m", "x of the surface reference point (default: the "
          "undeflected tip at the work point)", position()),
    _real("surface_y", _TASK.surface_y, "m", "y of the surface reference point (default: the "
          "task's surface height)", position()),
    _real("surface_angle", 0.0, "rad", "angle of the surface tangent from +x; the outward "
          "normal is (-sin, cos), +y at 0", finite()),
)


def _friction(d):
    return (
        _real("mu", d["mu"], "1", "Coulomb friction coefficient between blade and body",
              nonnegative()),
        _real("v_reg", d["v_reg"], "m/s", "sliding speed below which friction and cutting are "
              "regularised (tanh(v_t/v_reg))", positive()),
    )


def _blade(d):
    return (
        _real("fracture_toughness", d["fracture_toughness"], "J/m2", "fracture toughness of "
              "the material the blade cuts (cutting force = toughness * new slit depth)",
              nonnegative()),
        _real("cut_ratio", d["cut_ratio"], "1", "depth of the slit a sliding blade leaves, as "
              "a fraction of its penetration (0: no cutting)", between(0.0, 1.0)),
        _real("blade_height", d["blade_height"], "m", "deepest slit the blade can cut below "
              "the undisturbed surface", positive()),
        _real("blade_length", d["blade_length"], "m", "length of blade in the slit behind the "
              "tip: the slit opens over it, fully once the tip is this far away", positive(),
              model_rule=_GRID),
        _real("groove_s_min", -0.06, "m", "start of the groove grid along the surface (from "
              "the reference point)", finite(), model_rule=_GRID),
        _real("groove_s_max", 0.06, "m", "end of the groove grid along the surface", finite(),
              model_rule=_GRID),
        Param("groove_nodes", int, None, 1201, "number of groove grid nodes",
              integer(2, GROOVE_NODES_MAX), model_rule=_GRID),
    )


_GROOVE = (Cross("groove_s_min", "<", "groove_s_max"),)

R = RIGID_DEFAULTS
RIGID = COMMON + (
    _real("k_contact", R["k_contact"], "N/m", "penalty stiffness of the surface (1e2..1e7)",
          positive(), model_rule=_DAMPING),
    _real("damping_ratio", R["damping_ratio"], "1", "contact damping ratio on contact_mass "
          "(>= 1: no bounce); damping = 2 damping_ratio sqrt(k_contact contact_mass)",
          nonnegative(), model_rule=_DAMPING),
    _real("contact_mass", R["contact_mass"], "kg", "tip mass the damping is tuned on (beam "
          "first-mode tip mass)", positive(), model_rule=_DAMPING),
    _real("mu", R["mu"], "1", "Coulomb friction coefficient between tool and surface",
          nonnegative()),
    _real("v_reg", R["v_reg"], "m/s", "sliding speed below which friction is regularised "
          "(tanh(v_t/v_reg))", positive()),
)

D = DEFORMABLE_DEFAULTS
DEFORMABLE = COMMON + (
    _real("youngs_modulus", D["youngs_modulus"], "Pa", "Young's modulus of the body",
          positive(), model_rule=_HERTZ),
    _real("poisson_ratio", D["poisson_ratio"], "1", "Poisson ratio of the body (0.5: "
          "incompressible tissue)", between(0.0, 0.5), model_rule=_HERTZ),
    _real("indenter_radius", D["indenter_radius"], "m", "effective radius of the blade in "
          "contact (Hertz: k = 4/3 E/(1-nu^2) sqrt(R), F = k delta^1.5)", positive(),
          model_rule=_HERTZ),
    _real("hc_alpha", D["hc_alpha"], "s/m", "Hunt-Crossley damping: F = k delta^1.5 "
          "(1 + 1.5 hc_alpha delta_dot)", nonnegative()),
) + _friction(D) + _blade(D)

N = NONUNIFORM_DEFAULTS
NONUNIFORM = COMMON + (
    _real("layer_modulus", N["layer_modulus"], "Pa", "Young's modulus of the top layer",
          positive(), model_rule=_HERTZ),
    _real("object_modulus", N["object_modulus"], "Pa", "mean Young's modulus of the object "
          "under the layer", positive(), model_rule=_HERTZ),
    _real("layer_thickness", N["layer_thickness"], "m", "thickness of the top layer (< "
          "body_thickness)", nonnegative()),
    _real("body_thickness", N["body_thickness"], "m", "total thickness, layer plus object",
          positive()),
    _real("crush_strain", N["crush_strain"], "1", "compression of the layer (fraction of its "
          "thickness) at which it is crushed and stops yielding",
          between(0.0, 1.0, "in (0, 1]", lo_open=True)),
    _real("profile_amplitude", N["profile_amplitude"], "1", "relative amplitude of the object "
          "modulus variation along the surface (|.| < 1)",
          between(-1.0, 1.0, "in (-1, 1)", lo_open=True, hi_open=True)),
    _real("profile_wavelength", N["profile_wavelength"], "m", "wavelength of the object "
          "modulus variation along the surface", positive()),
    _real("profile_phase", N["profile_phase"], "rad", "phase of the modulus variation at the "
          "surface reference point", finite()),
    _real("poisson_ratio", N["poisson_ratio"], "1", "Poisson ratio of both materials",
          between(0.0, 0.5), model_rule=_HERTZ),
    _real("indenter_radius", N["indenter_radius"], "m", "effective radius of the blade in "
          "contact (Hertz coefficient of each material)", positive(), model_rule=_HERTZ),
    _real("hc_alpha", N["hc_alpha"], "s/m", "Hunt-Crossley damping: B = 1.5 hc_alpha F_el",
          nonnegative()),
) + _friction(N) + _blade(N)

#: model identifier -> (parameters, cross rules)
DECLARATIONS = {
    "RigidEnvironment": (RIGID, ()),
    "DeformableEnvironment": (DEFORMABLE, _GROOVE),
    "NonuniformEnvironment": (NONUNIFORM, (Cross("layer_thickness", "<", "body_thickness",
                                                 "; the layer must be thinner than the body "
                                                 "it lies on"),) + _GROOVE),
}
