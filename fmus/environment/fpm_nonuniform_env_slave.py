"""NonuniformEnvironment.fmu: a soft layer on a more deformable object whose elasticity
varies along the surface (the paper's Figs. 14-15), cut by the blade.

Layer and object in series until the layer is crushed, object modulus times
1 + profile_amplitude sin(2 pi s / profile_wavelength + profile_phase) along the surface;
with equal moduli and no profile it is exactly the DeformableEnvironment.
Model and defaults: fmus/environment/contact.py.
"""
from fmus.common.fmi_slave import SlaveBase
from fmus.environment.contact import nonuniform_params
from fmus.environment.slave_base import EnvironmentSlave


class NonuniformEnvironment(EnvironmentSlave, SlaveBase):
    DESCRIPTION = ("Soft layer on a more deformable object, elasticity varying along the "
                   "surface, cut by a blade; reports its local contact law (port contract)")
    # parameters: fmus/environment/parameters.py

    def build_params(self):
        return nonuniform_params(**self.parameter_values())
