"""NonuniformEnvironment.fmu: a soft layer on a more deformable object whose elasticity
varies along the surface (the paper's Figs. 14-15), cut by the blade.

Layer and object in series until the layer is crushed, object modulus times
1 + profile_amplitude sin(2 pi s / profile_wavelength + profile_phase) along the surface;
with equal moduli and no profile it is exactly the DeformableEnvironment.
Model and defaults: fmus/environment/contact.py.
"""
from fmus.common.fmi_slave import SlaveBase
from fmus.environment.contact import NONUNIFORM_DEFAULTS as D, nonuniform_params
from fmus.environment.slave_base import EnvironmentSlave, blade_parameters


class NonuniformEnvironment(EnvironmentSlave, SlaveBase):
    DESCRIPTION = ("Soft layer on a more deformable object, elasticity varying along the "
                   "surface, cut by a blade; reports its local contact law (port contract)")
    PARAMETERS = (
        ("layer_modulus", D["layer_modulus"], "Pa", "Young's modulus of the top layer"),
        ("object_modulus", D["object_modulus"], "Pa", "mean Young's modulus of the object "
         "under the layer"),
        ("layer_thickness", D["layer_thickness"], "m", "thickness of the top layer (< "
         "body_thickness)"),
        ("body_thickness", D["body_thickness"], "m", "total thickness, layer plus object"),
        ("crush_strain", D["crush_strain"], "1", "compression of the layer (fraction of its "
         "thickness) at which it is crushed and stops yielding"),
        ("profile_amplitude", D["profile_amplitude"], "1", "relative amplitude of the object "
         "modulus variation along the surface (|.| < 1)"),
        ("profile_wavelength", D["profile_wavelength"], "m", "wavelength of the object "
         "modulus variation along the surface"),
        ("profile_phase", D["profile_phase"], "rad", "phase of the modulus variation at the "
         "surface reference point"),
        ("poisson_ratio", D["poisson_ratio"], "1", "Poisson ratio of both materials"),
        ("indenter_radius", D["indenter_radius"], "m", "effective radius of the blade in "
         "contact (Hertz coefficient of each material)"),
        ("hc_alpha", D["hc_alpha"], "s/m", "Hunt-Crossley damping: B = 1.5 hc_alpha F_el"),
        ("mu", D["mu"], "1", "Coulomb friction coefficient between blade and body"),
        ("v_reg", D["v_reg"], "m/s", "sliding speed below which friction and cutting are "
         "regularised (tanh(v_t/v_reg))"),
    ) + blade_parameters(D)

    def build_params(self):
        return nonuniform_params(**self.parameter_values())
