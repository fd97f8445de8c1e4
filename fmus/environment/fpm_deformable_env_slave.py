"""DeformableEnvironment.fmu: a uniformly elastic, tissue-like body cut by a surgical blade
(the paper's Figs. 12-13).

Hertz-Hunt-Crossley contact (n = 3/2, liver-like modulus), regularised friction, cutting
resistance = fracture toughness * slit depth, and the groove the blade leaves (FMU state).
Model and the cited defaults: fmus/environment/contact.py.
"""
from fmus.common.fmi_slave import SlaveBase
from fmus.environment.contact import deformable_params
from fmus.environment.slave_base import EnvironmentSlave


class DeformableEnvironment(EnvironmentSlave, SlaveBase):
    DESCRIPTION = ("Uniformly elastic tissue-like body (Hunt-Crossley) with friction, cut by "
                   "a blade that leaves a groove; reports its local contact law (port contract)")
    # parameters: fmus/environment/parameters.py

    def build_params(self):
        return deformable_params(**self.parameter_values())
