"""Geometry, beam data and the paper's task, shared by plant, controller, design tool and reference.

The paper (Madani & Moallem 2011, Section 2) gives the beam data but no link lengths: those
come from a global-isotropy-index optimisation (ref. 17). The link lengths used as defaults are
the result of that optimisation, recorded in ``default_geometry.json`` beside this file by
``cosim design``; nothing else in the project hard-codes them.

Frames and symbols (paper's numbering, SI units):
- base frame: x along L0 (from A' to A), y up; the mechanism works above the base (y > 0);
- right arm: joint A at (+L0/2, 0), link L1 at absolute angle theta1, link L4 at absolute
  angle theta2, ending at N (Eq. 6); left arm: A' at (-L0/2, 0), theta3, theta4, ending at M
  (Eq. 5); the coupler L9 joins M to N (closure, Eq. 7); P is its middle;
- the flexible link L10 is clamped at P at the fixed angle ``psi`` to the direction M -> N, so
  the undeflected beam points along zeta = phi9 + psi (phi9 the angle of M -> N).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

DEFAULT_GEOMETRY_FILE = Path(__file__).with_name("default_geometry.json")

# The parameter file as last read, with its modification time. Kept because an FMU's resources
# folder can vanish while its modules stay imported (FMPy extracts each instance to a temporary
# folder and deletes it when the instance is freed; a later instance in the same process reuses
# the imported module): the defaults must not silently change to the class defaults then.
_defaults_cache: dict = {"mtime": None, "data": None}


def _default_file_data() -> dict:
    """Contents of ``default_geometry.json`` (re-read when the file changes), or {} before the
    design tool has ever written it."""
    try:
        mtime = DEFAULT_GEOMETRY_FILE.stat().st_mtime_ns
    except OSError:
        return _defaults_cache["data"] or {}
    if mtime != _defaults_cache["mtime"]:
        _defaults_cache["data"] = json.loads(DEFAULT_GEOMETRY_FILE.read_text())
        _defaults_cache["mtime"] = mtime
    return _defaults_cache["data"]


def _require_positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"{owner}.{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class Geometry:
    """Link lengths [m] and clamp angle [rad] of the symmetric closed chain.

    L0: distance between the base joints A' and A; L1: proximal links (A-B, A'-B');
    L4: distal links (B-N, B'-M); L9: coupler M-N; psi: angle of the undeflected L10 relative
    to the direction M -> N; L10: length of the flexible link (the beam).
    """

    L0: float = 0.15
    L1: float = 0.18
    L4: float = 0.18
    L9: float = 0.10
    psi: float = math.radians(-15.0)
    L10: float = 0.29

    def __post_init__(self) -> None:
        _require_positive("Geometry", L0=self.L0, L1=self.L1, L4=self.L4, L9=self.L9, L10=self.L10)
        if not math.isfinite(self.psi):
            raise ValueError(f"Geometry.psi must be finite, got {self.psi!r}")

    @classmethod
    def default(cls) -> "Geometry":
        """The shipped geometry: the GII optimum written by ``cosim design`` (falls back to the
        class defaults only while that file does not exist)."""
        data = _default_file_data().get("geometry", {})
        known = {f.name for f in fields(cls)}
        return cls(**{k: float(v) for k, v in data.items() if k in known})

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class BeamData:
    """The paper's flexible link (Section 4): spring steel, 0.29 m, 0.72 mm x 10 mm, 20 g.

    It bends in the plane of motion about its thin axis, so the second moment of area is
    I = b h^3 / 12 with h the 0.72 mm thickness in the plane and b the 10 mm width out of it
    (the paper's I_z = H W^3 / 12 with W the in-plane dimension).
    """

    L: float = 0.29  # [m]
    E: float = 200e9  # [Pa]
    thickness: float = 0.72e-3  # h, in the plane of bending [m]
    width: float = 10e-3  # b, out of the plane [m]
    mass: float = 0.020  # [kg]

    def __post_init__(self) -> None:
        _require_positive("BeamData", L=self.L, E=self.E, thickness=self.thickness,
                          width=self.width, mass=self.mass)

    @property
    def I(self) -> float:  # noqa: E743 - the textbook symbol
        """Second moment of area about the bending axis [m^4] (3.11e-13 for the paper's beam)."""
        return self.width * self.thickness**3 / 12.0

    @property
    def EI(self) -> float:
        """Bending stiffness [N m^2] (0.0622 for the paper's beam)."""
        return self.E * self.I

    @property
    def tip_stiffness(self) -> float:
        """Cantilever transverse tip stiffness 3 E I / L^3 [N/m] (7.65 for the paper's beam)."""
        return 3.0 * self.EI / self.L**3

    def bending_frequency(self, mode: int = 1) -> float:
        """Euler-Bernoulli clamped-free bending frequency [rad/s] (39.7 and 249 for modes 1, 2)."""
        beta_L = (1.875104068711961, 4.694091132974175, 7.854757438237613, 10.99554073487547)
        if not 1 <= mode <= len(beta_L):
            raise ValueError(f"mode must be 1..{len(beta_L)}, got {mode}")
        return beta_L[mode - 1] ** 2 * math.sqrt(self.EI / (self.mass * self.L**3))


@dataclass(frozen=True)
class Task:
    """The paper's task: slide the tip along a straight surface while pressing on it.

    The surface is the line y = surface_y with the outward normal +y (the environment lies
    below the tool). At the work point the middle P of the coupler is at P0 and the
    undeflected beam points along zeta0 (the coupler's angle then follows from the clamp angle
    psi of the geometry: zeta0 - psi; use the inverse kinematics, not psi = zeta0), nearly along the surface, so that the normal
    contact force bends it transversely (Fig. 6, Eq. 26). The undeflected tip just touches the
    surface there. The position reference runs along x from the work point over ``stroke`` and
    back; the desired normal force stays below ``force_max`` (beam deflection under 20 % of its
    length, Section 4).
    """

    P0_x: float = 0.0
    P0_y: float = 0.25
    zeta0: float = math.radians(-15.0)
    L10: float = 0.29
    stroke: float = 0.04  # [m]
    force_max: float = 0.3  # [N]

    @classmethod
    def default(cls) -> "Task":
        data = _default_file_data().get("task", {})
        known = {f.name for f in fields(cls)}
        return cls(**{k: float(v) for k, v in data.items() if k in known})

    @property
    def T0(self) -> tuple[float, float]:
        """Undeflected tip at the work point [m]."""
        return (self.P0_x + self.L10 * math.cos(self.zeta0), self.P0_y + self.L10 * math.sin(self.zeta0))

    @property
    def surface_y(self) -> float:
        """Height of the surface [m]: the undeflected tip touches it at the work point."""
        return self.T0[1]
