"""Contact laws of the three environments: rigid, deformable (cut by a blade), nonuniform.

One model layer, plain floats and numpy over frozen parameter dataclasses, shared by the
three environment FMUs and by the monolithic reference (docs/fidelity.md). No FMI in here. This is
the readable reference and the test oracle of csrc/contact.c, its C twin, which both FMU
builds run (the PythonFMU slaves through fast.py, with this module as their fallback; the
native FMUs by inclusion): a change here is a change there, held equal bit for bit by
tests/fmus/environment/test_environment_c_law.py.

Frame. The surface is the straight line through ``(x0, y0)`` with tangent
``t = (cos angle, sin angle)`` and outward normal ``n = (-sin angle, cos angle)`` (angle 0:
the horizontal surface y = y0 with the body below it, normal +y, the paper's task). For a
tip at ``r`` the surface coordinate is ``s = t.(r - r0)`` and its height above the
undisturbed surface ``h = n.(r - r0)``. A groove of depth ``g(s)`` lowers the surface there,
so the height above the local surface is ``h + g(s)`` and the penetration
``delta = max(0, -(h + g(s)))``.

Normal law. Every law has the form ``F_n = max(0, F_el(delta) + B(delta) * delta_dot)``,
``delta_dot = -n.v_tip``, and is zero when apart:
- rigid (Kelvin-Voigt penalty): ``F_el = k delta``, ``B = b``;
- deformable (Hunt & Crossley 1975): ``F_el = k delta^n``, ``B = (3/2) alpha F_el``, i.e.
  ``F = k delta^n (1 + (3/2) alpha delta_dot)``, continuous at first touch also in velocity;
- nonuniform: a layer on an object in series (see LayeredLaw), with Hunt-Crossley damping.

Local impedance report (the port contract, preamble "contact-law convention"): at the
current point the environment reports ``stiffness = dF_el/ddelta`` (the tangent of its
elastic law), ``damping = B = dF/ddelta_dot`` and the equivalent gap
``gap = -F_el / stiffness`` while penetrating (the geometric height when apart), so that the
plant's linear law ``max(0, -stiffness*g - damping*g_dot)`` with ``g = gap + n.(r - r_k)``
reproduces the exact force at the exchange point and its slopes in both arguments: in
``delta`` exactly at ``delta_dot = 0`` (for Hunt-Crossley the exact slope at speed is
``stiffness * (1 + 1.5 alpha delta_dot)``, a 0.15 % difference at 1 mm/s that the next
exchange corrects) and in ``delta_dot`` exactly. For the linear rigid law the equivalent
gap is the geometric gap. The tangent of ``k delta^n`` vanishes at ``delta = 0`` (n > 1),
so a Hunt-Crossley surface reports stiffness 0 while apart: its onset force over one 2 ms
step (a few micrometres of penetration) is below 1e-3 N with the defaults.

Tangential law. Friction ``mu F_n`` and the cutting resistance ``F_cut`` both oppose the
sliding velocity ``v_t = t.v_tip`` through the regularised sign ``tanh(v_t / v_reg)``:
``f_t = -(mu F_n + F_cut) tanh(v_t / v_reg)``, so ``|f_t - cutting| <= mu F_n`` and nothing
acts at rest. ``cutting_force`` is reported as the magnitude ``F_cut`` the blade meets when
it slides at the current penetration; the plant applies it with the same regularised sign.

Cutting (Blade). A blade sliding at penetration ``delta`` below the local surface opens a
slit of depth ``cut_ratio * delta`` (the rest of the indentation recovers elastically).
By the energy balance of cutting (the work per unit advance equals the fracture toughness
times the new crack area per unit advance, Atkins 2009, "The Science and Engineering of
Cutting"; the balance by which liver toughness is measured with a scalpel, see
DEFORMABLE_DEFAULTS), ``F_cut = J_c * cut_ratio * delta``: fracture toughness times the
immersed width of the cutting edge. The slit is the groove the environment remembers
(ContactState): where the blade has passed the surface is lower by the groove depth, so a
second pass meets the material only below the first cut and deepens it. The slit opens
progressively over the blade's length behind the edge (a modelling choice: the tissue
parts gradually along the blade's flank): a node at distance d from the tip shows
``min(d / blade.length, 1)`` of its slit, the most it has shown so far. So the surface
the tip sees is continuous in space and in time: where the stroke turns, the returning
blade slides down the last ``blade.length`` of its own cut, a slope of depth/length,
instead of meeting the open slit as a wall 2 mm behind the turn. A slit that opened only
once the blade was fully past (the first version of this model) made that wall a 1.2 mm
step within one grid cell, which no law reported at the start of a 2 ms step can resolve
(33 mN of coupling error).

Use from a monolithic model (docs/fidelity.md)::

    p = deformable_params()           # or rigid_params(), nonuniform_params(...)
    st = new_state(p)                 # the groove (empty for the rigid surface)
    fx, fy, fn, ft = contact_wrench(p, st, (x, y), (vx, vy))   # at every evaluation
    advance_state(p, st, r_start, r_end)   # once per step: the groove cut by the motion
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple, Optional, Tuple, Union

import numpy as np

from ..common.geometry import Task

__all__ = [
    "ContactModelError", "Surface", "Friction", "LinearLaw", "HuntCrossleyLaw",
    "StiffnessProfile", "LayeredLaw", "Blade", "GrooveGrid", "EnvironmentParams",
    "ContactState", "ContactReport", "hertz_coefficient", "rigid_params",
    "deformable_params", "nonuniform_params", "new_state", "groove_at", "evaluate",
    "contact_wrench", "advance_state", "cut_area",
    "RIGID_DEFAULTS", "DEFORMABLE_DEFAULTS", "NONUNIFORM_DEFAULTS",
]


class ContactModelError(ValueError):
    """A contact parameter out of range: the message names it, its value and the rule."""


def _check(name: str, value, unit: str, rule: str, ok) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ContactModelError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(v) or not ok(v):
        raise ContactModelError(f"{name} = {v!r} {unit}: it must be {rule}".replace("  ", " "))
    return v


def _positive(name, value, unit=""):
    return _check(name, value, unit, "a finite number > 0", lambda v: v > 0.0)


def _nonnegative(name, value, unit=""):
    return _check(name, value, unit, "a finite number >= 0", lambda v: v >= 0.0)


def _finite(name, value, unit=""):
    return _check(name, value, unit, "finite", lambda v: True)


# ---------------------------------------------------------------------------- defaults
# Rigid surface (Figs. 7-11). Penalty stiffness 1e5 N/m (1e2..1e7 accepted).
# Damping: critical damping of the contact on the beam's first-mode tip mass, about 4.7 g
# (docs/fidelity.md: 3EI/L^3 / omega1^2 = 7.65 / 39.7^2 = 4.9 g), b = 2 zeta sqrt(k m)
# = 43.4 N.s/m at zeta = 1: the pressed contact does not oscillate, and a tip pressed with
# the task's force does not leave the surface after an impact (tested up to 0.2 m/s), where
# an undamped penalty throws it off. (A free tip, with no force pressing it, leaves a
# critically damped Kelvin-Voigt contact with restitution exp(-2) = 0.135, since the
# unilateral law releases it when kx + bx' reaches 0.) Larger ratios cost the plant stiffer
# substeps (fast pole 2 zeta omega, omega = sqrt(k/m) = 4.6e3 rad/s) for little gain.
# Friction: the paper (Section 4) puts its residual 0.02 N / 0.3 mm errors down to
# tool-surface friction and gives no coefficient. mu = 0.2 lies between lubricated metal on
# metal (0.06-0.15) and dry aluminium or steel on steel (kinetic 0.47 and 0.57; Serway's
# table of friction coefficients): a steel tool tip on a smooth machined plate.
RIGID_DEFAULTS = dict(k_contact=1e5, damping_ratio=1.0, contact_mass=4.7e-3, mu=0.2,
                      v_reg=1e-3)

# Deformable body (Figs. 12-13): liver-like soft tissue cut by a surgical blade.
# - Elasticity: Hertz contact of an indenter of radius R on an incompressible half-space,
#   F = (4/3) E/(1 - nu^2) sqrt(R) delta^(3/2) (Johnson 1985, "Contact Mechanics",
#   ch. 4), i.e. Hunt-Crossley with n = 3/2 and k = (16/9) E sqrt(R) for nu = 0.5.
#   E = 10 kPa: human liver Young's modulus by transient elastography is 5.5 +- 1.6 kPa
#   when healthy (Roulot et al. 2008, J. Hepatol. 48:606-613) and above 12.5 kPa when
#   cirrhotic (the usual cut-off, from Castera et al. 2005, Gastroenterology 128:343-350,
#   not checked here); 10 kPa is a firm liver.
#   R = 10 mm: effective radius of the blade's curved belly in contact (a modelling choice;
#   a No. 10 scalpel's belly is of this order). Then k = 1778 N/m^1.5 and 0.3 N gives a
#   3.0 mm indentation (tangent 148 N/m), 0.1 N gives 1.5 mm: of the order of the paper's
#   1.1 mm maximum position error on this environment (Figs. 12-13).
# - Damping: Hunt & Crossley 1975 (ASME J. Appl. Mech. 42:440-445), damping (3/2) alpha F_el
#   with alpha ~ (1 - e)/v_impact; alpha = 1 s/m gives a damping ratio of about 0.27 on the
#   4.7 g tip mass at 0.3 N (soft tissue dissipates strongly). A modelling choice.
# - Cutting: fracture toughness of porcine liver cut by a scalpel 187-225 J/m^2, from the
#   scalpel-cutting experiments of Chanthasopeephan, Desai & Lau as tabulated in the review
#   doi:10.1186/s10033-022-00767-4 (Chin. J. Mech. Eng. 2022), Table 2 (their rig: Ann.
#   Biomed. Eng. 31:1372-1382, 2003; which of their papers gives the figure is not checked
#   here); bovine liver by needle insertion 164 +- 6 J/m^2 (Gokgol, Basdogan & Canadinc
#   2012, Med. Eng. Phys. 34:882-891, checked): J_c = 190 J/m^2. cut_ratio 0.5 (half the
#   indentation remains as a slit: a modelling choice, no data in the paper) gives
#   F_cut = 0.29 N at 0.3 N normal force.
# - Friction: wet soft tissue on polished steel is slippery; mu = 0.1 (assumption).
DEFORMABLE_DEFAULTS = dict(youngs_modulus=10e3, poisson_ratio=0.5, indenter_radius=10e-3,
                           hc_alpha=1.0, fracture_toughness=190.0, cut_ratio=0.5,
                           blade_height=5e-3, blade_length=2e-3, mu=0.1, v_reg=1e-3)

# Nonuniform body (Figs. 14-15): "a soft environment located on a more deformable object".
# A 3 mm layer of the deformable tissue (10 kPa) on a 27 mm object of 4 kPa (healthy-liver
# range, above) whose modulus varies along the surface by +-50 % over a 40 mm wavelength
# (the stroke). The layer is crushed at 50 % compression (a modelling choice).
NONUNIFORM_DEFAULTS = dict(DEFORMABLE_DEFAULTS, layer_modulus=10e3, object_modulus=4e3,
                           layer_thickness=3e-3, body_thickness=30e-3, crush_strain=0.5,
                           profile_amplitude=0.5, profile_wavelength=0.04, profile_phase=0.0)
del NONUNIFORM_DEFAULTS["youngs_modulus"]


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Surface:
    """Straight surface through (x0, y0) [m] with tangent at `angle` [rad] from +x."""

    x0: float
    y0: float
    angle: float = 0.0
    # cached unit vectors (derived, not arguments)
    nx: float = field(init=False, repr=False)
    ny: float = field(init=False, repr=False)
    tx: float = field(init=False, repr=False)
    ty: float = field(init=False, repr=False)

    def __post_init__(self):
        _finite("surface_x", self.x0, "m")
        _finite("surface_y", self.y0, "m")
        a = _finite("surface_angle", self.angle, "rad")
        object.__setattr__(self, "tx", math.cos(a))
        object.__setattr__(self, "ty", math.sin(a))
        object.__setattr__(self, "nx", 0.0 - math.sin(a))  # 0.0 - : no -0.0 outputs
        object.__setattr__(self, "ny", math.cos(a))

    @classmethod
    def default(cls, task: Optional[Task] = None) -> "Surface":
        """The paper's surface: y = surface_y through the undeflected tip T0, normal +y."""
        task = task or Task.default()
        return cls(task.T0[0], task.surface_y, 0.0)

    def frame(self, x: float, y: float) -> Tuple[float, float]:
        """(s, h): coordinate along the surface and height above it of the point (x, y)."""
        dx, dy = x - self.x0, y - self.y0
        return self.tx * dx + self.ty * dy, self.nx * dx + self.ny * dy


@dataclass(frozen=True)
class Friction:
    """Coulomb friction mu [1], regularised by tanh(v_t / v_reg) below v_reg [m/s]."""

    mu: float = 0.2
    v_reg: float = 1e-3

    def __post_init__(self):
        _nonnegative("mu", self.mu)
        _positive("v_reg", self.v_reg, "m/s")


@dataclass(frozen=True)
class LinearLaw:
    """Rigid surface as a Kelvin-Voigt penalty: F_el = stiffness * delta, B = damping."""

    stiffness: float = 1e5     # [N/m]
    damping: float = 43.4      # [N.s/m]

    def __post_init__(self):
        _positive("k_contact", self.stiffness, "N/m")
        _nonnegative("contact damping", self.damping, "N.s/m")

    @classmethod
    def critically_damped(cls, k_contact: float = 1e5, damping_ratio: float = 1.0,
                          contact_mass: float = 4.7e-3) -> "LinearLaw":
        """b = 2 zeta sqrt(k m): damping ratio `damping_ratio` of the contact on the tip
        mass `contact_mass` [kg]; >= 1 means no bounce."""
        k = _positive("k_contact", k_contact, "N/m")
        z = _nonnegative("damping_ratio", damping_ratio)
        m = _positive("contact_mass", contact_mass, "kg")
        return cls(k, 2.0 * z * math.sqrt(k * m))

    def elastic(self, delta: float, s: float, groove: float) -> Tuple[float, float]:
        """(F_el [N], dF_el/ddelta [N/m]) at penetration delta >= 0."""
        return self.stiffness * delta, self.stiffness

    def damping_of(self, f_el: float) -> float:
        return self.damping


@dataclass(frozen=True)
class HuntCrossleyLaw:
    """Uniform elastic body: F = k delta^n (1 + 1.5 alpha delta_dot), n >= 1.

    k [N/m^n], n [1], alpha [s/m]. ``hertz_coefficient`` gives k for n = 3/2.
    """

    k: float
    n: float = 1.5
    alpha: float = 1.0

    def __post_init__(self):
        _positive("Hunt-Crossley stiffness k", self.k, "N/m^n")
        _check("Hunt-Crossley exponent n", self.n, "", "in [1, 3]", lambda v: 1.0 <= v <= 3.0)
        _nonnegative("hc_alpha", self.alpha, "s/m")

    def elastic(self, delta: float, s: float, groove: float) -> Tuple[float, float]:
        if delta <= 0.0:
            return 0.0, (self.k if self.n == 1.0 else 0.0)
        p = self.k * delta ** (self.n - 1.0)
        return p * delta, self.n * p

    def damping_of(self, f_el: float) -> float:
        return 1.5 * self.alpha * f_el


@dataclass(frozen=True)
class StiffnessProfile:
    """Elasticity factor along the surface: 1 + amplitude sin(2 pi s / wavelength + phase).

    |amplitude| < 1 keeps the modulus positive; amplitude 0 is a uniform object.
    """

    amplitude: float = 0.0
    wavelength: float = 0.04
    phase: float = 0.0

    def __post_init__(self):
        _check("profile_amplitude", self.amplitude, "", "in (-1, 1)", lambda v: abs(v) < 1.0)
        _positive("profile_wavelength", self.wavelength, "m")
        _finite("profile_phase", self.phase, "rad")

    def factor(self, s: float) -> float:
        if self.amplitude == 0.0:
            return 1.0
        return 1.0 + self.amplitude * math.sin(2.0 * math.pi * s / self.wavelength + self.phase)


@dataclass(frozen=True)
class LayeredLaw:
    """A layer of thickness h on an object, total thickness H, in series until the layer
    is crushed; Hunt-Crossley damping 1.5 alpha F_el.

    Each material alone (a uniform body of it) follows F = k_i delta^n (k_layer, k_object
    [N/m^n], the latter times ``profile.factor(s)``). Through the depth the compression of
    each material is its share of the body's thickness (uniform strain through a column,
    w_i = t_i / H), so that under a force F the layer gives
    delta_1 = w_1 (F / k_1)^(1/n), the object delta_2 = w_2 (F / k_2)^(1/n) and
        F = K_s delta^n,  K_s = (w_1 k_1^(-1/n) + w_2 k_2^(-1/n))^(-n).
    With k_1 = k_2 this is exactly the uniform law, whatever the split. The layer is crushed
    when its compression reaches crush_strain * h: then it transmits the force rigidly and
        F = k_2 ((delta - crush_strain h) / w_2)^n
    (continuous at the crush point, stiffer after it). A groove of depth g removes the top
    of the body there: h -> max(0, h - g), H -> H - g (g capped at 0.9 H).
    """

    k_layer: float
    k_object: float
    layer_thickness: float = 3e-3
    body_thickness: float = 30e-3
    crush_strain: float = 0.5
    n: float = 1.5
    alpha: float = 1.0
    profile: StiffnessProfile = field(default_factory=StiffnessProfile)

    def __post_init__(self):
        _positive("layer stiffness k_layer", self.k_layer, "N/m^n")
        _positive("object stiffness k_object", self.k_object, "N/m^n")
        H = _positive("body_thickness", self.body_thickness, "m")
        h = _nonnegative("layer_thickness", self.layer_thickness, "m")
        if h >= H:
            raise ContactModelError(
                f"layer_thickness = {h!r} m is not less than body_thickness = {H!r} m: the "
                f"layer must be thinner than the body it lies on")
        _check("crush_strain", self.crush_strain, "", "in (0, 1]", lambda v: 0.0 < v <= 1.0)
        _check("Hunt-Crossley exponent n", self.n, "", "in [1, 3]", lambda v: 1.0 <= v <= 3.0)
        _nonnegative("hc_alpha", self.alpha, "s/m")
        if not isinstance(self.profile, StiffnessProfile):
            raise ContactModelError(f"profile = {self.profile!r} is not a StiffnessProfile")

    def elastic(self, delta: float, s: float, groove: float) -> Tuple[float, float]:
        n = self.n
        k2 = self.k_object * self.profile.factor(s)
        H = self.body_thickness
        g = min(max(groove, 0.0), 0.9 * H)
        H_loc = H - g
        h_loc = max(self.layer_thickness - g, 0.0)
        if delta <= 0.0:
            return 0.0, (self._ks(h_loc / H_loc, k2) if n == 1.0 else 0.0)
        w1 = h_loc / H_loc
        if w1 == 0.0:
            p = k2 * delta ** (n - 1.0)
            return p * delta, n * p
        w2 = 1.0 - w1
        eps_h = self.crush_strain * h_loc
        # crush point: layer compression w1 (F/k1)^(1/n) = eps_h  <=>  F_c = k1 (eps H_loc)^n
        c = w1 * self.k_layer ** (-1.0 / n) + w2 * k2 ** (-1.0 / n)
        delta_crush = c * self.k_layer ** (1.0 / n) * self.crush_strain * H_loc
        if delta <= delta_crush:
            ks = c ** (-n)
            p = ks * delta ** (n - 1.0)
            return p * delta, n * p
        d2 = (delta - eps_h) / w2
        p = k2 * d2 ** (n - 1.0)
        return p * d2, n * p / w2

    def _ks(self, w1, k2):
        n = self.n
        return (w1 * self.k_layer ** (-1.0 / n) + (1.0 - w1) * k2 ** (-1.0 / n)) ** (-n)

    def damping_of(self, f_el: float) -> float:
        return 1.5 * self.alpha * f_el


Law = Union[LinearLaw, HuntCrossleyLaw, LayeredLaw]


@dataclass(frozen=True)
class Blade:
    """Surgical blade: fracture toughness J_c [J/m^2] of the material it cuts, cut_ratio [1]
    (slit depth / penetration), height [m] (deepest slit it can cut below the undisturbed
    surface), length [m] (of the blade in the slit behind the tip: the slit opens over it)."""

    toughness: float = 190.0
    cut_ratio: float = 0.5
    height: float = 5e-3
    length: float = 2e-3

    def __post_init__(self):
        _nonnegative("fracture_toughness", self.toughness, "J/m2")
        _check("cut_ratio", self.cut_ratio, "", "in [0, 1]", lambda v: 0.0 <= v <= 1.0)
        _positive("blade_height", self.height, "m")
        _positive("blade_length", self.length, "m")

    def slit_depth(self, delta: float, groove: float) -> float:
        """Depth [m] of the new slit a sliding blade opens at penetration delta below a
        local surface already grooved by `groove`."""
        return min(self.cut_ratio * delta, max(self.height - groove, 0.0))

    def cutting_force(self, delta: float, groove: float) -> float:
        """F_cut = J_c * slit depth [N] (energy balance of cutting, module docstring)."""
        return self.toughness * self.slit_depth(delta, groove) if delta > 0.0 else 0.0


@dataclass(frozen=True)
class GrooveGrid:
    """Nodes s_min + i ds, i = 0..nodes-1 [m along the surface from (x0, y0)] on which the
    groove is stored; outside it the surface is never grooved."""

    s_min: float = -0.06
    s_max: float = 0.06
    nodes: int = 1201

    def __post_init__(self):
        a = _finite("groove_s_min", self.s_min, "m")
        b = _finite("groove_s_max", self.s_max, "m")
        if not b > a:
            raise ContactModelError(f"groove_s_max = {b!r} m must exceed groove_s_min = {a!r} m")
        if not (isinstance(self.nodes, (int, np.integer)) and 2 <= self.nodes <= 1_000_000):
            raise ContactModelError(f"groove_nodes = {self.nodes!r}: it must be an integer in "
                                    f"[2, 1000000]")

    @property
    def ds(self) -> float:
        return (self.s_max - self.s_min) / (self.nodes - 1)

    def positions(self) -> np.ndarray:
        return np.linspace(self.s_min, self.s_max, self.nodes)


@dataclass(frozen=True)
class EnvironmentParams:
    """Everything an environment is: its surface, normal law, friction, and blade (None: no
    cutting, no groove) with the grid its groove lives on."""

    surface: Surface
    law: Law
    friction: Friction = field(default_factory=Friction)
    blade: Optional[Blade] = None
    grid: GrooveGrid = field(default_factory=GrooveGrid)

    def __post_init__(self):
        if self.blade is not None and self.blade.length < self.grid.ds:
            raise ContactModelError(
                f"blade_length = {self.blade.length!r} m is shorter than the groove grid "
                f"spacing {self.grid.ds:.3g} m: refine the grid or lengthen the blade")

    @cached_property
    def _nodes_over_length(self) -> np.ndarray:
        """Grid node positions in blade lengths (advance_state's opening weights)."""
        return self.grid.positions() / self.blade.length


def hertz_coefficient(youngs_modulus: float, indenter_radius: float,
                      poisson_ratio: float = 0.5, *, name: str = "youngs_modulus") -> float:
    """k [N/m^1.5] of F = k delta^1.5 for a sphere of radius R [m] on an elastic half-space
    of Young's modulus E [Pa] and Poisson ratio nu: k = (4/3) E/(1 - nu^2) sqrt(R).
    `name`: the modulus's parameter name in error messages."""
    E = _positive(name, youngs_modulus, "Pa")
    R = _positive("indenter_radius", indenter_radius, "m")
    nu = _check("poisson_ratio", poisson_ratio, "", "in [0, 0.5]", lambda v: 0.0 <= v <= 0.5)
    return 4.0 / 3.0 * E / (1.0 - nu * nu) * math.sqrt(R)


def _surface(surface_x, surface_y, surface_angle):
    if surface_x is None or surface_y is None:
        d = Surface.default()
        surface_x = d.x0 if surface_x is None else surface_x
        surface_y = d.y0 if surface_y is None else surface_y
    return Surface(surface_x, surface_y, surface_angle)


def _blade_grid(fracture_toughness, cut_ratio, blade_height, blade_length,
                groove_s_min, groove_s_max, groove_nodes):
    return (Blade(fracture_toughness, cut_ratio, blade_height, blade_length),
            GrooveGrid(groove_s_min, groove_s_max, groove_nodes))


def rigid_params(*, surface_x=None, surface_y=None, surface_angle=0.0,
                 k_contact=RIGID_DEFAULTS["k_contact"],
                 damping_ratio=RIGID_DEFAULTS["damping_ratio"],
                 contact_mass=RIGID_DEFAULTS["contact_mass"],
                 mu=RIGID_DEFAULTS["mu"], v_reg=RIGID_DEFAULTS["v_reg"]) -> EnvironmentParams:
    """Rigid flat surface (defaults: RIGID_DEFAULTS, the task's surface). Keyword names are
    the FMU parameter names."""
    return EnvironmentParams(_surface(surface_x, surface_y, surface_angle),
                             LinearLaw.critically_damped(k_contact, damping_ratio, contact_mass),
                             Friction(mu, v_reg))


def deformable_params(*, surface_x=None, surface_y=None, surface_angle=0.0,
                      youngs_modulus=DEFORMABLE_DEFAULTS["youngs_modulus"],
                      poisson_ratio=DEFORMABLE_DEFAULTS["poisson_ratio"],
                      indenter_radius=DEFORMABLE_DEFAULTS["indenter_radius"],
                      hc_alpha=DEFORMABLE_DEFAULTS["hc_alpha"],
                      fracture_toughness=DEFORMABLE_DEFAULTS["fracture_toughness"],
                      cut_ratio=DEFORMABLE_DEFAULTS["cut_ratio"],
                      blade_height=DEFORMABLE_DEFAULTS["blade_height"],
                      blade_length=DEFORMABLE_DEFAULTS["blade_length"],
                      mu=DEFORMABLE_DEFAULTS["mu"], v_reg=DEFORMABLE_DEFAULTS["v_reg"],
                      groove_s_min=-0.06, groove_s_max=0.06, groove_nodes=1201,
                      ) -> EnvironmentParams:
    """Uniform tissue-like body (Hertz-Hunt-Crossley, n = 3/2) cut by a blade (defaults:
    DEFORMABLE_DEFAULTS). Keyword names are the FMU parameter names."""
    k = hertz_coefficient(youngs_modulus, indenter_radius, poisson_ratio)
    blade, grid = _blade_grid(fracture_toughness, cut_ratio, blade_height, blade_length,
                              groove_s_min, groove_s_max, groove_nodes)
    return EnvironmentParams(_surface(surface_x, surface_y, surface_angle),
                             HuntCrossleyLaw(k, 1.5, hc_alpha), Friction(mu, v_reg), blade, grid)


def nonuniform_params(*, surface_x=None, surface_y=None, surface_angle=0.0,
                      layer_modulus=NONUNIFORM_DEFAULTS["layer_modulus"],
                      object_modulus=NONUNIFORM_DEFAULTS["object_modulus"],
                      layer_thickness=NONUNIFORM_DEFAULTS["layer_thickness"],
                      body_thickness=NONUNIFORM_DEFAULTS["body_thickness"],
                      crush_strain=NONUNIFORM_DEFAULTS["crush_strain"],
                      profile_amplitude=NONUNIFORM_DEFAULTS["profile_amplitude"],
                      profile_wavelength=NONUNIFORM_DEFAULTS["profile_wavelength"],
                      profile_phase=NONUNIFORM_DEFAULTS["profile_phase"],
                      poisson_ratio=NONUNIFORM_DEFAULTS["poisson_ratio"],
                      indenter_radius=NONUNIFORM_DEFAULTS["indenter_radius"],
                      hc_alpha=NONUNIFORM_DEFAULTS["hc_alpha"],
                      fracture_toughness=NONUNIFORM_DEFAULTS["fracture_toughness"],
                      cut_ratio=NONUNIFORM_DEFAULTS["cut_ratio"],
                      blade_height=NONUNIFORM_DEFAULTS["blade_height"],
                      blade_length=NONUNIFORM_DEFAULTS["blade_length"],
                      mu=NONUNIFORM_DEFAULTS["mu"], v_reg=NONUNIFORM_DEFAULTS["v_reg"],
                      groove_s_min=-0.06, groove_s_max=0.06, groove_nodes=1201,
                      ) -> EnvironmentParams:
    """Soft layer on a more deformable object with a sinusoidal elasticity profile along
    the surface, cut by a blade (defaults: NONUNIFORM_DEFAULTS). Keyword names are the FMU
    parameter names. Hertz coefficients of both materials use the same indenter."""
    k1 = hertz_coefficient(layer_modulus, indenter_radius, poisson_ratio, name="layer_modulus")
    k2 = hertz_coefficient(object_modulus, indenter_radius, poisson_ratio, name="object_modulus")
    law = LayeredLaw(k1, k2, layer_thickness, body_thickness, crush_strain, 1.5, hc_alpha,
                     StiffnessProfile(profile_amplitude, profile_wavelength, profile_phase))
    blade, grid = _blade_grid(fracture_toughness, cut_ratio, blade_height, blade_length,
                              groove_s_min, groove_s_max, groove_nodes)
    return EnvironmentParams(_surface(surface_x, surface_y, surface_angle), law,
                             Friction(mu, v_reg), blade, grid)


# ---------------------------------------------------------------------------- state
@dataclass
class ContactState:
    """Mutable environment state: the groove.

    groove[i]: depth [m] of the surface below the undisturbed one at grid node i, as the
    tip sees it (slits the blade has left behind); cut[i] >= groove[i]: the deepest slit cut
    at node i so far, of which node i shows min(d / blade.length, 1) once the tip is d away
    (fully once the blade has left it). s_last: the tip's surface coordinate [m] at the end
    of the last advance_state (nan before the first): only nodes within blade.length of it
    can show less than their cut. area: the trapezoid integral of cut [m^2], kept by
    advance_state as the cut deepens (cut_area). Empty arrays for an environment without
    a blade.
    """

    groove: np.ndarray
    cut: np.ndarray
    s_last: float = math.nan
    area: float = 0.0

    def copy(self) -> "ContactState":
        return ContactState(self.groove.copy(), self.cut.copy(), self.s_last, self.area)


def new_state(params: EnvironmentParams) -> ContactState:
    n = params.grid.nodes if params.blade is not None else 0
    return ContactState(np.zeros(n), np.zeros(n))


def groove_at(params: EnvironmentParams, state: ContactState, s: float) -> float:
    """Groove depth [m] at surface coordinate s (linear between nodes, 0 off the grid)."""
    g = state.groove
    if g.size == 0:
        return 0.0
    grid = params.grid
    u = (s - grid.s_min) / grid.ds
    if not 0.0 <= u <= grid.nodes - 1:
        return 0.0
    i = min(int(u), grid.nodes - 2)
    f = u - i
    return float(g[i] * (1.0 - f) + g[i + 1] * f)


def cut_area(params: EnvironmentParams, state: ContactState) -> float:
    """Cross-section area [m^2] of all slits cut so far: the trapezoid integral of cut over
    s, summed by advance_state as it deepens the cut (an output read every step: a sum over
    the grid there would cost more than the cut)."""
    return state.area


# ---------------------------------------------------------------------------- evaluation
class ContactReport(NamedTuple):
    """Everything an environment reports for one tip state (port names; SI units)."""

    gap: float                   # [m] equivalent gap (geometric when apart)
    normal_x: float              # [1]
    normal_y: float              # [1]
    stiffness: float             # [N/m] dF_el/ddelta at the current penetration
    damping: float               # [N.s/m] dF/ddelta_dot
    friction_coefficient: float  # [1]
    cutting_force: float         # [N] magnitude of the cutting resistance when sliding
    force_x: float               # [N] force on the tool, base frame
    force_y: float               # [N]
    force_normal: float          # [N] >= 0
    in_contact: bool             # touching or penetrating
    penetration: float           # [m] geometric, below the local (grooved) surface
    force_tangential: float      # [N] along the tangent t (friction + cutting)
    surface_position: float      # [m] s of the tip
    groove_depth: float          # [m] at the tip
    law_x: float                 # [m] the tip position the law (gap ... cutting_force)
    law_y: float                 # [m] was evaluated at: the plant re-bases it from here
    gap_slope: float = 0.0       # [1] d gap / d s there, at a fixed height (_gap_slope)


def evaluate(params: EnvironmentParams, state: ContactState, x: float, y: float,
             vx: float, vy: float) -> ContactReport:
    """The environment's full report for the tip at (x, y) [m] moving at (vx, vy) [m/s].

    Pure function of its arguments (the state is read, not changed). Forces are those the
    environment exerts on the tool: F = n F_n + t f_t with
    F_n = max(0, F_el + B delta_dot), f_t = -(mu F_n + F_cut) tanh(v_t / v_reg).
    """
    sf, law, fr = params.surface, params.law, params.friction
    dx, dy = x - sf.x0, y - sf.y0
    s = sf.tx * dx + sf.ty * dy
    g = groove_at(params, state, s)
    h_loc = sf.nx * dx + sf.ny * dy + g
    mu = fr.mu
    if h_loc > 0.0:  # apart: report the law's tangent at first touch
        k0 = law.elastic(0.0, s, g)[1]
        b0 = law.damping_of(0.0)
        return ContactReport(h_loc, sf.nx, sf.ny, k0, b0, mu, 0.0, 0.0, 0.0, 0.0, False, 0.0,
                             0.0, s, g, x, y, _gap_slope(params, state, h_loc - g, s, 0.0))
    delta = -h_loc
    f_el, k = law.elastic(delta, s, g)
    b = law.damping_of(f_el)
    delta_dot = -(sf.nx * vx + sf.ny * vy)
    fn = f_el + b * delta_dot
    if fn <= 0.0:
        fn = 0.0
    gap = -f_el / k if k > 0.0 else h_loc
    blade = params.blade
    f_cut = blade.cutting_force(delta, g) if blade is not None else 0.0
    vt = sf.tx * vx + sf.ty * vy
    ft = 0.0 - (mu * fn + f_cut) * math.tanh(vt / fr.v_reg)
    return ContactReport(gap, sf.nx, sf.ny, k, b, mu, f_cut,
                         sf.nx * fn + sf.tx * ft, sf.ny * fn + sf.ty * ft, fn, True, delta,
                         ft, s, g, x, y, _gap_slope(params, state, h_loc - g, s, k))


#: the half-step [m] of _gap_slope's central difference: well inside a groove cell (0.1 mm),
#: so that the slope of the piecewise linear groove is exact away from its nodes
GAP_SLOPE_STEP = 1e-6


def _gap_slope(params: EnvironmentParams, state: ContactState, h: float, s: float,
               k: float) -> float:
    """d gap / d s at surface coordinate s and height h above the undisturbed surface (fixed):
    the rest of the first-order re-basing of the law after its normal part (docs/fidelity.md
    Section 3). The plant moves the gap to its own tip by n . dr + gap_slope t . dr; without
    the tangential term, a tip returning down the end of its own slit (slope 0.6) under a
    Jacobi master errs by the slope times a step's sliding (3.0 mN from the
    monolithic reference on nonuniform-24s, where the flat re-basing is exact elsewhere).

    In contact the linear law -k (gap + ...) must move as F_el does: -dF_el/ds / k, F_el
    taken along s at the fixed height, through the groove g(s) and the law's own dependence
    on s and g (the nonuniform body's stiffness profile and the layer the groove thins).
    Apart (or k = 0) the gap is the height above the local surface, h + g(s): g'(s).
    A central difference (GAP_SLOPE_STEP) takes every law as it is. Exactly 0 on a
    uniform surface without a blade (the rigid environment), so that is not computed."""
    law = params.law
    if params.blade is None and not isinstance(law, LayeredLaw):
        return 0.0
    e = GAP_SLOPE_STEP
    ga = groove_at(params, state, s - e)
    gb = groove_at(params, state, s + e)
    if not k > 0.0:
        return (gb - ga) / (2.0 * e)
    fa = law.elastic(-(h + ga), s - e, ga)[0]
    fb = law.elastic(-(h + gb), s + e, gb)[0]
    return -(fb - fa) / (2.0 * e * k)


def contact_wrench(params: EnvironmentParams, state: ContactState,
                   r_tip: Tuple[float, float], v_tip: Tuple[float, float],
                   ) -> Tuple[float, float, float, float]:
    """Exact nonlinear contact force on the tool, for a monolithic model's every evaluation.

    params: from rigid_params() / deformable_params() / nonuniform_params();
    state: new_state(params), advanced by advance_state() once per step;
    r_tip = (x, y) [m], v_tip = (vx, vy) [m/s] of the tool tip in the base frame.
    Returns (force_x, force_y, force_normal, force_tangential) [N]: the force the
    environment exerts on the tool in the base frame, its normal part (>= 0, along the
    outward normal) and its tangential part (friction plus cutting, along the surface
    tangent, opposing the sliding velocity). Zero when apart; continuous at first touch.
    """
    r = evaluate(params, state, r_tip[0], r_tip[1], v_tip[0], v_tip[1])
    return r.force_x, r.force_y, r.force_normal, r.force_tangential


def advance_state(params: EnvironmentParams, state: ContactState,
                  r_start: Tuple[float, float], r_end: Tuple[float, float]) -> None:
    """Cut the groove the blade leaves while the tip moves straight from r_start to r_end.

    Call once per step (any length) with the tip positions [m] at its start and end; the
    state is changed in place (copy it first to roll back). Every grid node the tip passes
    gets a slit of depth groove + cut_ratio * delta there (delta: penetration interpolated
    along the path), kept if deeper than before. A node d from the tip at r_end shows
    min(d / blade.length, 1) of its slit as groove (the most it has shown is kept), so the
    slit opens progressively behind the blade and the surface stays continuous. No motion
    along the surface, no cut. A no-op for an environment without a blade.
    """
    blade = params.blade
    if blade is None or state.groove.size == 0:
        return
    sf, grid = params.surface, params.grid
    s0, h0 = sf.frame(*r_start)
    s1, h1 = sf.frame(*r_end)
    groove, cut = state.groove, state.cut
    ds, N, L, phi = grid.ds, grid.nodes, blade.length, blade.cut_ratio
    lo, hi = (s0, s1) if s0 < s1 else (s1, s0)
    if s1 != s0 and phi > 0.0:
        i0 = max(math.ceil((lo - grid.s_min) / ds - 1e-9), 0)
        i1 = min(math.floor((hi - grid.s_min) / ds + 1e-9), N - 1)
        # a 2 ms step passes 0-1 nodes: plain floats then, numpy for long paths
        if i1 - i0 < 4:
            H, rate = blade.height, (h1 - h0) / (s1 - s0)
            for i in range(i0, i1 + 1):
                g = groove[i]
                delta = -(h0 + rate * (grid.s_min + i * ds - s0) + g)
                if delta > 0.0:
                    new = g + min(phi * delta, max(H - g, 0.0))
                    old = cut[i]
                    if new > old:
                        cut[i] = new
                        cell = 0.5 * ds if i == 0 or i == N - 1 else ds  # trapezoid ends
                        state.area += cell * float(new - old)
        else:
            idx = np.arange(i0, i1 + 1)
            si = grid.s_min + idx * ds
            hi_path = h0 + (h1 - h0) * (si - s0) / (s1 - s0)
            g = groove[idx]
            delta = np.maximum(-(hi_path + g), 0.0)
            new = g + np.minimum(phi * delta, np.maximum(blade.height - g, 0.0))
            old = cut[idx]
            np.maximum(old, new, out=new)
            gain = new - old
            gain[(idx == 0) | (idx == N - 1)] *= 0.5
            state.area += ds * float(gain.sum())
            cut[idx] = new
    # Open the slits near the tip in proportion to their distance from it. Only nodes
    # within L of the path (cut now, or partly open at its start) or of the last end
    # (a caller whose r_start is not the last r_end) can show less than their cut: every
    # other node is fully open already, so this touches ~2 L / ds nodes, not the grid.
    s_last = state.s_last
    if s_last == s_last:  # not nan
        lo, hi = min(lo, s_last), max(hi, s_last)
    j0 = max(math.floor((lo - L - grid.s_min) / ds), 0)
    j1 = min(math.ceil((hi + L - grid.s_min) / ds), N - 1) + 1
    if j0 < j1:
        w = params._nodes_over_length[j0:j1] - s1 / L
        np.abs(w, out=w)
        np.minimum(w, 1.0, out=w)
        w *= cut[j0:j1]
        np.maximum(groove[j0:j1], w, out=groove[j0:j1])
    state.s_last = float(s1)
