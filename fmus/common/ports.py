"""The port contract (docs/fmus.md): FMI names, causality, SI units, descriptions.

One table for the three FMU kinds. Slaves register their ports from it
(``SlaveBase.add_ports(kind)``) and the contract tests compare built model descriptions
against it, so a name or a unit lives in exactly one place.

``contract=True`` ports are the table of docs/fmus.md; ``contract=False`` ones are the project's
documented extras (``energy`` of the plant, ``penetration`` of the environments), which
default to values that leave the contract working.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

__all__ = ["Port", "PORTS", "KINDS", "MODEL_KIND", "ports_for", "port_names", "units_of"]


@dataclass(frozen=True)
class Port:
    name: str
    causality: str          # "input" or "output"
    unit: str | None        # None only for non-Real ports
    description: str
    type: type = float
    contract: bool = True   # False: project extra beyond docs/fmus.md

    @property
    def default(self):
        return self.type()  # 0.0, 0, False


def _p(name, causality, unit, description, type_=float, contract=True):
    return Port(name, causality, unit, description, type_, contract)


_THETA = [_p(f"theta{i}", None, "rad", d) for i, d in (
    (1, "base joint angle theta1 of the right arm's first link L1 (absolute, encoder)"),
    (2, "base joint angle theta2 of the right arm's link L4 (absolute, encoder)"),
    (3, "base joint angle theta3 of the left arm's first link (absolute, encoder)"),
    (4, "base joint angle theta4 of the left arm's second link (absolute, encoder)"))]
_TAU = [_p(f"tau{i}", None, "N.m", f"motor torque at base joint {i} (acts on theta{i})")
        for i in range(1, 5)]
_FT = [
    _p("ft_fx", None, "N", "force/torque sensor force along the sensor frame's x axis"),
    _p("ft_fy", None, "N", "force/torque sensor force along the sensor frame's y axis"),
    _p("ft_fz", None, "N", "force/torque sensor force along the sensor frame's z axis"),
    _p("ft_mx", None, "N.m", "force/torque sensor moment about the sensor x axis"),
    _p("ft_my", None, "N.m", "force/torque sensor moment about the sensor y axis"),
    _p("ft_mz", None, "N.m", "force/torque sensor moment about the sensor z axis"),
]
# the environment's report of its local contact law (environment outputs = plant inputs)
_CONTACT_LAW = [
    _p("gap", None, "m", "signed gap from the tool tip to the surface along the normal "
       "(> 0 apart, < 0 penetrating; equivalent gap -F_el/stiffness for a nonlinear law)"),
    _p("normal_x", None, "1", "x component of the unit surface normal (out of the surface)"),
    _p("normal_y", None, "1", "y component of the unit surface normal (out of the surface)"),
    _p("stiffness", None, "N/m", "local tangent contact stiffness dF/dx at the current penetration"),
    _p("damping", None, "N.s/m", "local contact damping dF/dxdot at the current penetration"),
    _p("friction_coefficient", None, "1", "Coulomb friction coefficient between tool and surface"),
    _p("cutting_force", None, "N", "magnitude F_cut of the cutting resistance the tool meets "
       "if it slides at the current penetration (> 0 whenever it penetrates a cuttable "
       "surface, sliding or not); the plant applies -F_cut tanh(v_t / v_reg) along the "
       "tangent, so it acts only while sliding"),
    # the point the law refers to (docs/fidelity.md): the plant re-bases the law from it to
    # its own tip, so that a law one exchange old (any Jacobi master) costs second order only
    _p("law_x", None, "m", "x of the tip position at which the reported contact law was "
       "evaluated (the law's linearisation point)"),
    _p("law_y", None, "m", "y of the tip position at which the reported contact law was "
       "evaluated (the law's linearisation point)"),
    # ... and the law's slope along the surface there, the rest of its first-order re-basing
    _p("gap_slope", None, "1", "change of the reported gap per metre of tip motion along the "
       "surface tangent (normal_y, -normal_x) at the law point (a groove's slope, a stiffness "
       "that varies along the surface); 0 on a uniform flat surface", contract=False),
]
_TIP = [
    _p("tip_x", None, "m", "tool tip position x in the base frame"),
    _p("tip_y", None, "m", "tool tip position y in the base frame"),
    _p("tip_vx", None, "m/s", "tool tip velocity x in the base frame"),
    _p("tip_vy", None, "m/s", "tool tip velocity y in the base frame"),
]


def _as(ports, causality):
    return [Port(p.name, causality, p.unit, p.description, p.type, p.contract) for p in ports]


PORTS: Dict[str, Tuple[Port, ...]] = {
    "plant": tuple(
        _as(_TAU, "input") + _as(_CONTACT_LAW, "input") + _as(_THETA, "output") + _as(_TIP, "output")
        + _as(_FT, "output") + [
            _p("beam_deflection", "output", "rad", "beam deflection angle (rotation of the "
               "tip relative to the undeflected beam direction zeta)"),
            _p("zeta", "output", "rad", "undeflected beam direction zeta = phi9 + psi in the base frame"),
            _p("contact_force_x", "output", "N", "contact force on the tool tip, x (base frame)"),
            _p("contact_force_y", "output", "N", "contact force on the tool tip, y (base frame)"),
            _p("closure_error", "output", "m", "closed-chain constraint violation |N - M| - L9"),
            _p("energy", "output", "J", "kinetic plus elastic energy of the manipulator", contract=False),
            _p("chord_angle", "output", "rad", "chord angle v of the bent beam: direction of P -> T "
               "relative to zeta (Eq. 27's v; 2 v is the paper's one-spring deflection delta_1, "
               "Eq. 28)", contract=False),
        ]),
    "controller": tuple(
        _as(_THETA, "input") + _as(_FT, "input") + _as(_TAU, "output") + [
            _p("x_des", "output", "m", "desired tip position along the surface"),
            _p("x_est", "output", "m", "estimated tip position along the surface"),
            _p("force_des", "output", "N", "desired normal contact force"),
            _p("force_est", "output", "N", "estimated normal contact force at the tip (Eq. 32)"),
            _p("deflection_est", "output", "rad", "estimated beam deflection from the sensor "
               "bending moment (Eqs. 26-28)"),
        ]),
    "environment": tuple(
        _as(_TIP, "input") + _as(_CONTACT_LAW, "output") + [
            _p("force_x", "output", "N", "contact force on the tool, x (base frame), as a "
               "sensor under the environment reads it"),
            _p("force_y", "output", "N", "contact force on the tool, y (base frame), as a "
               "sensor under the environment reads it"),
            _p("force_normal", "output", "N", "normal contact force magnitude (>= 0)"),
            _p("in_contact", "output", None, "true while the tool touches or penetrates the surface", bool),
            _p("penetration", "output", "m", "geometric penetration depth (>= 0; 0 when apart)",
               contract=False),
        ]),
}
KINDS = tuple(PORTS)

# model identifier -> kind
MODEL_KIND = {
    "FlexibleManipulator": "plant",
    "HybridController": "controller",
    "RigidEnvironment": "environment",
    "DeformableEnvironment": "environment",
    "NonuniformEnvironment": "environment",
}


def ports_for(kind: str, *, extras: bool = True) -> Tuple[Port, ...]:
    """The ports of `kind` ("plant", "controller", "environment"); extras=False gives
    the port contract (docs/fmus.md) alone."""
    try:
        ports = PORTS[kind]
    except KeyError:
        raise ValueError(f"unknown FMU kind {kind!r}; expected one of {KINDS}") from None
    return ports if extras else tuple(p for p in ports if p.contract)


def port_names(kind: str, causality: str | None = None, *, extras: bool = True):
    return [p.name for p in ports_for(kind, extras=extras)
            if causality is None or p.causality == causality]


def units_of(kind: str) -> Dict[str, str | None]:
    return {p.name: p.unit for p in ports_for(kind)}


def markdown_table() -> str:
    """The port contract as docs/fmus.md's table (``python -m fmus.common.ports``): one row
    per FMU kind, its inputs and outputs with units; project extras marked with a star."""
    kinds = {"plant": "`FlexibleManipulator`", "controller": "`HybridController`",
             "environment": "`RigidEnvironment`, `DeformableEnvironment`, "
                            "`NonuniformEnvironment`"}

    def cell(kind, causality):
        parts = []
        for p in ports_for(kind):
            if p.causality == causality:
                unit = f" [{p.unit}]" if p.unit and p.unit != "1" else ""
                parts.append(f"`{p.name}`{unit}{'' if p.contract else ' *'}")
        return ", ".join(parts)

    lines = ["| FMU (model identifier) | inputs | outputs |", "|---|---|---|"]
    lines += [f"| {kinds[k]} | {cell(k, 'input')} | {cell(k, 'output')} |" for k in KINDS]
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown_table())
