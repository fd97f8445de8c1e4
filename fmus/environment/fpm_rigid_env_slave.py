"""RigidEnvironment.fmu: a flat rigid surface (the paper's Figs. 7-11).

Kelvin-Voigt penalty contact, critically damped on the beam's first-mode tip mass (no
bounce), regularised Coulomb friction; no cutting. Model: fmus/environment/contact.py.
"""
from fmus.common.fmi_slave import SlaveBase
from fmus.environment.contact import RIGID_DEFAULTS as D, rigid_params
from fmus.environment.slave_base import EnvironmentSlave


class RigidEnvironment(EnvironmentSlave, SlaveBase):
    DESCRIPTION = ("Rigid flat surface: penalty contact with critical damping, regularised "
                   "Coulomb friction; reports its local contact law (port contract)")
    PARAMETERS = (
        ("k_contact", D["k_contact"], "N/m", "penalty stiffness of the surface (1e2..1e7)"),
        ("damping_ratio", D["damping_ratio"], "1", "contact damping ratio on contact_mass "
         "(>= 1: no bounce); damping = 2 damping_ratio sqrt(k_contact contact_mass)"),
        ("contact_mass", D["contact_mass"], "kg", "tip mass the damping is tuned on (beam "
         "first-mode tip mass)"),
        ("mu", D["mu"], "1", "Coulomb friction coefficient between tool and surface"),
        ("v_reg", D["v_reg"], "m/s", "sliding speed below which friction is regularised "
         "(tanh(v_t/v_reg))"),
    )

    def build_params(self):
        return rigid_params(**self.parameter_values())
