"""RigidEnvironment.fmu: a flat rigid surface (the paper's Figs. 7-11).

Kelvin-Voigt penalty contact, critically damped on the beam's first-mode tip mass (no
bounce), regularised Coulomb friction; no cutting. Model: fmus/environment/contact.py.
"""
from fmus.common.fmi_slave import SlaveBase
from fmus.environment.contact import rigid_params
from fmus.environment.slave_base import EnvironmentSlave


class RigidEnvironment(EnvironmentSlave, SlaveBase):
    DESCRIPTION = ("Rigid flat surface: penalty contact with critical damping, regularised "
                   "Coulomb friction; reports its local contact law (port contract)")
    # parameters: fmus/environment/parameters.py

    def build_params(self):
        return rigid_params(**self.parameter_values())
