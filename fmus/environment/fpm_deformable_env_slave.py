"""DeformableEnvironment.fmu: a uniformly elastic, tissue-like body cut by a surgical blade
(the paper's Figs. 12-13).

Hertz-Hunt-Crossley contact (n = 3/2, liver-like modulus), regularised friction, cutting
resistance = fracture toughness * slit depth, and the groove the blade leaves (FMU state).
Model and the cited defaults: fmus/environment/contact.py.
"""
from fmus.common.fmi_slave import SlaveBase
from fmus.environment.contact import DEFORMABLE_DEFAULTS as D, deformable_params
from fmus.environment.slave_base import EnvironmentSlave, blade_parameters


class DeformableEnvironment(EnvironmentSlave, SlaveBase):
    DESCRIPTION = ("Uniformly elastic tissue-like body (Hunt-Crossley) with friction, cut by "
                   "a blade that leaves a groove; reports its local contact law (port contract)")
    PARAMETERS = (
        ("youngs_modulus", D["youngs_modulus"], "Pa", "Young's modulus of the body"),
        ("poisson_ratio", D["poisson_ratio"], "1", "Poisson ratio of the body (0.5: "
         "incompressible tissue)"),
        ("indenter_radius", D["indenter_radius"], "m", "effective radius of the blade in "
         "contact (Hertz: k = 4/3 E/(1-nu^2) sqrt(R), F = k delta^1.5)"),
        ("hc_alpha", D["hc_alpha"], "s/m", "Hunt-Crossley damping: F = k delta^1.5 "
         "(1 + 1.5 hc_alpha delta_dot)"),
        ("mu", D["mu"], "1", "Coulomb friction coefficient between blade and body"),
        ("v_reg", D["v_reg"], "m/s", "sliding speed below which friction and cutting are "
         "regularised (tanh(v_t/v_reg))"),
    ) + blade_parameters(D)

    def build_params(self):
        return deformable_params(**self.parameter_values())
