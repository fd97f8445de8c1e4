"""Parameters of the plant model: one frozen dataclass, SI units, validated on construction.

The paper gives the beam (Section 4) but no masses for the rigid linkage; the defaults below
describe a plausible aluminium linkage of the paper's kind (Figs. 2-3) and are documented
field by field. Link lengths come from :class:`fmus.common.geometry.Geometry` (the GII design);
the link masses follow the lengths through a linear density, so a new design keeps
consistent inertias.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..common.fmi_slave import ModelError
from ..common.geometry import BeamData, Geometry, Task
from .beam import LAYOUTS

#: how the plant applies the reported contact law (PlantParams.contact_coupling)
CONTACT_COUPLINGS = ("impedance", "force_hold")
# The most virtual springs the beam takes, as the native build (fmus/plant/native/plant.c): the
# state and the matrices grow as n_s and n_s^2, and n_s = 20000 asked for 10 GB
N_S_MAX = 200

#: aluminium 6061, 2700 kg/m^3, as a 20 mm x 6 mm bar: 0.324 kg/m
ALUMINIUM_BAR_DENSITY = 2700.0 * 0.020 * 0.006


def _task_default(attr: str) -> float:
    task = Task.default()
    if attr == "zeta0":
        return task.zeta0
    return task.T0[0 if attr == "x" else 1]


@dataclass(frozen=True)
class PlantParams:
    """Every parameter of the flexible manipulator model (units in the field comments).

    Geometry and beam
      geometry        link lengths L0, L1, L4, L9 [m], clamp angle psi [rad], L10 [m]
      beam            the flexible link's data (L, E, thickness, width, mass)
      n_s             number of virtual torsion springs in the beam (1 to N_S_MAX = 200)
      layout          "hencky" (default) or "equal": see fmus/plant/beam.py
      damping_ratio   structural damping ratio of the first bending mode [1]; the damping
                      matrix is stiffness-proportional, D = (2 damping_ratio / omega_1) K,
                      omega_1 the Euler-Bernoulli first frequency (higher modes more damped,
                      as in real structures). 0.5 % is typical of a clamped steel strip.
    Linkage masses (aluminium defaults)
      link_density    mass per length of the rigid links L1, L4, L9 [kg/m]: a 20 x 6 mm
                      aluminium bar, 0.324 kg/m (L1 = 0.18 m: 58 g)
      link_width      in-plane width of those bars [m] (their inertia m (L^2 + w^2) / 12)
      joint_mass      bearing, shaft and screws of each passive joint [kg], carried at the
                      distal end of the link it sits on (elbows B, B' on L1; M, N on L4): 15 g
      sensor_mass     six-axis F/T sensor with the beam's clamp jaw at P [kg] (Fig. 6): 50 g
      sensor_inertia  its moment of inertia about P, normal to the plane [kg m^2]
                      (a 40 mm disc of 50 g: 1e-5)
      rotor_inertia   motor rotor inertia at each base joint [kg m^2]: direct-drive DC servo
                      with its encoder and hub, 2e-5
    Joint friction and actuation
      joint_viscous   viscous friction at each base joint [N.m.s/rad]: 2e-4
      joint_coulomb   Coulomb friction torque at each base joint [N.m]: 2e-3
      joint_friction_velocity  regularisation of the Coulomb sign, tanh(w / w_reg) [rad/s]
      tau_max         torque saturation of each motor [N.m]: 0.5 (a small DC servo's peak)
    Gravity
      gravity_x, gravity_y, gravity_z  gravity vector in the base frame [m/s^2]; the default
                      (0, 0, -9.81) is normal to the plane of motion, so it does no work on
                      the planar model (the bearings carry it)
    Contact (the port contract's local law)
      friction_velocity  tangential regularisation velocity v_reg of tanh(v_t / v_reg) [m/s]
      contact_coupling   "impedance" (default): the reported law integrated inside the
                      substeps, the port contract's local impedance coupling; "force_hold":
                      the naive scheme kept for contrast (docs/fidelity.md): the law evaluated once at
                      the exchange point and that force held over the whole step, which
                      diverges on a stiff surface (docs/fidelity.md)
    Sensors (fmus/plant/sensors.py)
      encoder_ppr     encoder pulses per revolution (1024; 0 gives exact angles)
      counts_per_pulse  decoding multiplier (4: quadrature x4)
      noise_force, noise_moment  F/T noise standard deviations [N], [N.m] (0: off)
      noise_seed      seed of the noise generator
    Initial state
      tip_x0, tip_y0  undeflected tip position at t = 0 [m] (Task.default() work point)
      zeta0           undeflected beam direction at t = 0 [rad]
    Numerics
      substeps        plant substeps per step (contact and beam resolved inside them)
      max_step        longest step taken with frozen terms [s] (0.002): a longer communication
                      step is taken as ceil(H / max_step) equal steps of `substeps` substeps,
                      so the substep length is at most max_step / substeps whatever H is
      hold_arm        hold the four joints fixed (a clamped beam on a held arm; tests)
    """

    geometry: Geometry = field(default_factory=Geometry.default)
    beam: BeamData = field(default_factory=lambda: BeamData(L=Geometry.default().L10))
    n_s: int = 5
    layout: str = "hencky"
    damping_ratio: float = 0.005
    link_density: float = ALUMINIUM_BAR_DENSITY
    link_width: float = 0.020
    joint_mass: float = 0.015
    sensor_mass: float = 0.050
    sensor_inertia: float = 1.0e-5
    rotor_inertia: float = 2.0e-5
    joint_viscous: float = 2.0e-4
    joint_coulomb: float = 2.0e-3
    joint_friction_velocity: float = 0.01
    tau_max: float = 0.5
    gravity_x: float = 0.0
    gravity_y: float = 0.0
    gravity_z: float = -9.81
    friction_velocity: float = 1.0e-3
    encoder_ppr: int = 1024
    counts_per_pulse: int = 4
    noise_force: float = 0.0
    noise_moment: float = 0.0
    noise_seed: int = 0
    tip_x0: float = field(default_factory=lambda: _task_default("x"))
    tip_y0: float = field(default_factory=lambda: _task_default("y"))
    zeta0: float = field(default_factory=lambda: _task_default("zeta0"))
    substeps: int = 4
    max_step: float = 0.002
    hold_arm: bool = False
    contact_coupling: str = "impedance"

    def __post_init__(self) -> None:
        problems = []

        def need(name, ok, rule):
            if not ok:
                problems.append(f"{name} = {getattr(self, name)!r}: {rule}")

        for name in ("link_density", "link_width", "sensor_mass", "rotor_inertia", "tau_max",
                     "friction_velocity", "joint_friction_velocity"):
            v = getattr(self, name)
            need(name, isinstance(v, (int, float)) and math.isfinite(v) and v > 0,
                 "must be a positive finite number")
        for name in ("damping_ratio", "joint_mass", "sensor_inertia", "joint_viscous",
                     "joint_coulomb", "noise_force", "noise_moment"):
            v = getattr(self, name)
            need(name, isinstance(v, (int, float)) and math.isfinite(v) and v >= 0,
                 "must be a finite number >= 0")
        for name in ("gravity_x", "gravity_y", "gravity_z", "tip_x0", "tip_y0", "zeta0"):
            v = getattr(self, name)
            need(name, isinstance(v, (int, float)) and math.isfinite(v), "must be finite")
        need("n_s", isinstance(self.n_s, int) and self.n_s >= 1, "must be an integer >= 1")
        if isinstance(self.n_s, int) and self.n_s > N_S_MAX:  # before any array is sized by it
            problems.append(f"n_s = {self.n_s}: the plant takes 1 to {N_S_MAX}")
        need("layout", self.layout in LAYOUTS, f"must be one of {LAYOUTS}")
        need("contact_coupling", self.contact_coupling in CONTACT_COUPLINGS,
             f"must be one of {CONTACT_COUPLINGS}")
        need("encoder_ppr", isinstance(self.encoder_ppr, int) and self.encoder_ppr >= 0,
             "must be an integer >= 0 (0: exact angles)")
        need("counts_per_pulse", isinstance(self.counts_per_pulse, int) and self.counts_per_pulse >= 1,
             "must be an integer >= 1")
        need("substeps", isinstance(self.substeps, int) and 1 <= self.substeps <= 1000,
             "must be an integer from 1 to 1000")
        need("max_step", isinstance(self.max_step, (int, float)) and math.isfinite(self.max_step)
             and 1e-6 <= self.max_step <= 1.0, "must be a number of seconds from 1e-6 to 1")
        if not isinstance(self.geometry, Geometry):
            problems.append(f"geometry must be a Geometry, got {type(self.geometry).__name__}")
        if not isinstance(self.beam, BeamData):
            problems.append(f"beam must be a BeamData, got {type(self.beam).__name__}")
        elif isinstance(self.geometry, Geometry) and abs(self.beam.L - self.geometry.L10) > 1e-12:
            problems.append(f"beam length {self.beam.L!r} m differs from geometry L10 = "
                            f"{self.geometry.L10!r} m: they are the same link")
        if problems:
            raise ModelError("plant parameters: " + "; ".join(problems))

    @classmethod
    def from_values(cls, **values) -> "PlantParams":
        """Build from flat values (the FMU's parameters): geometry fields L0, L1, L4, L9, psi,
        L10 and beam fields beam_E, beam_thickness, beam_width, beam_mass mixed with the
        plant's own fields. Bad values raise ModelError naming the parameter."""
        geo_names = {f.name for f in fields(Geometry)}
        beam_map = {"beam_E": "E", "beam_thickness": "thickness", "beam_width": "width",
                    "beam_mass": "mass"}
        geo = {k: values.pop(k) for k in list(values) if k in geo_names}
        bm = {beam_map[k]: values.pop(k) for k in list(values) if k in beam_map}
        try:
            geometry = replace(Geometry.default(), **geo)
        except (ValueError, TypeError) as e:
            raise ModelError(f"plant geometry: {e}") from None
        bm.setdefault("L", geometry.L10)
        try:
            beam = BeamData(**bm)
        except (ValueError, TypeError) as e:
            raise ModelError(f"plant beam: {e}") from None
        unknown = set(values) - {f.name for f in fields(cls)}
        if unknown:
            raise ModelError(f"unknown plant parameter(s) {sorted(unknown)}")
        return cls(geometry=geometry, beam=beam, **values)
