"""The flexible link L10 as rigid sub-links joined by torsion springs (Yoshikawa & Hosoda).

Two layouts, both with the first sub-link clamped at P and the beam mass spread uniformly over
the sub-links (each sub-link is a uniform rod of mass m l_k / L: the exact kinetic energy of
the piecewise-rigid displacement field, so the rods' own m l^2 / 12 is included):

``"equal"``: n_s + 1 equal sub-links L_sl = L / (n_s + 1), springs at x_i = i L_sl, all with
    K = E I n_s (2 n_s + 1) / (2 L (n_s + 1)).
    This is Eq. 1 corrected: Eq. 1 as printed, 3 E I n_s (n_s + 1) (2 n_s + 1) / (6 L_sl
    (n_s + 1)^2) with L_sl = L / (n_s + 1), equals (n_s + 1) times this value, so the printed
    beam is (n_s + 1) times too stiff (tip deflection 1/2, 1/3, 1/6 of the beam's for
    n_s = 1, 2, 5). The corrected value matches the static tip deflection F L^3 / (3 E I)
    exactly: the springs carry the moments F (L - x_i) and the tip moves
    sum_i F (L - x_i)^2 / K. The first bending frequency converges slowly (+20.7 %, +4.8 %,
    +2.5 % for n_s = 1, 5, 10; about 25 springs for 1 %), because the equal layout lumps the
    root's curvature badly.

``"hencky"`` (default): a Hencky bar chain: n_s elements of length l_e = L / n_s, one spring
    at the middle of each (x_i = (i - 1/2) l_e), so the end sub-links are l_e / 2 long and the
    inner ones l_e. With K = E I / l_e (the element's own bending stiffness) the springs
    reproduce the tip slope and the tip rotation under a tip moment exactly, but the tip
    deflection under a tip force is short by 1/(4 n_s^2) (the midpoint rule on the quadratic
    sum_i (L - x_i)^2: 6.3 %, 1.6 %, 1.0 % too stiff for n_s = 2, 4, 5). We therefore use
        K = (E I / l_e) (1 - 1 / (4 n_s^2)),
    the one uniform scaling that makes the static tip deflection F L^3 / (3 E I) exact for
    every n_s (for n_s = 1 this is the equal layout's 3 E I / (4 L)). The first bending
    frequency then comes out +2.7 %, +1.2 %, +0.66 %, +0.42 %, +0.29 % for n_s = 2..6 with
    the consistent (uniform-rod) mass distribution, the second +36 %, +8 %, +4.4 %, +2.8 %,
    +1.9 %. n_s = 5 (the default) puts the first mode within 0.5 % of Euler-Bernoulli,
    the clamped-pinned mode (the beam with its tip on a rigid surface) within 2.2 %, and
    costs nine generalised coordinates.

The figures quoted come from :func:`clamped_modes` (tests/fmus/plant/test_plant_beam.py checks them).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..common.geometry import BeamData

LAYOUTS = ("hencky", "equal")

#: Euler-Bernoulli clamped-free and clamped-pinned eigenvalues beta L
BETA_L_CLAMPED_FREE = (1.875104068711961, 4.694091132974175, 7.854757438237613)
BETA_L_CLAMPED_PINNED = (3.926602312047919, 7.068582745628732)


@dataclass(frozen=True)
class BeamLayout:
    """Discretised beam: sub-link lengths ``seg`` (n_s + 1,) [m] from P to T, spring
    positions ``x`` (n_s,) [m] from P, spring stiffnesses ``K`` (n_s,) [N.m/rad] and the
    sub-link masses ``mass`` (n_s + 1,) [kg]."""

    layout: str
    seg: np.ndarray
    x: np.ndarray
    K: np.ndarray
    mass: np.ndarray

    @property
    def n_s(self) -> int:
        return int(self.K.shape[0])

    @property
    def inertia(self) -> np.ndarray:
        """Sub-link moments of inertia about their centres [kg m^2] (uniform rods)."""
        return self.mass * self.seg**2 / 12.0

    def static_tip_compliance(self) -> float:
        """Transverse tip deflection per unit tip force [m/N] of the clamped chain (small
        deflections): sum_i (L - x_i)^2 / K_i."""
        L = float(np.sum(self.seg))
        return float(np.sum((L - self.x) ** 2 / self.K))


def equal_spring_stiffness(EI: float, L: float, n_s: int) -> float:
    """Corrected Eq. 1 for n_s equal interior springs: E I n_s (2 n_s + 1) / (2 L (n_s + 1))."""
    return EI * n_s * (2 * n_s + 1) / (2.0 * L * (n_s + 1))


def hencky_spring_stiffness(EI: float, L: float, n_s: int) -> float:
    """Hencky chain spring scaled for an exact static tip deflection: (EI/l_e)(1 - 1/(4 n_s^2))."""
    l_e = L / n_s
    return EI / l_e * (1.0 - 1.0 / (4.0 * n_s * n_s))


def beam_layout(beam: BeamData, n_s: int, layout: str = "hencky") -> BeamLayout:
    """Sub-link lengths, spring positions and stiffnesses of the chosen layout (module doc)."""
    if layout not in LAYOUTS:
        raise ValueError(f"beam layout {layout!r} is not one of {LAYOUTS}")
    if int(n_s) != n_s or n_s < 1:
        raise ValueError(f"n_s = {n_s!r} springs: it must be an integer >= 1")
    n_s = int(n_s)
    L = beam.L
    if layout == "equal":
        seg = np.full(n_s + 1, L / (n_s + 1))
        K = np.full(n_s, equal_spring_stiffness(beam.EI, L, n_s))
    else:
        l_e = L / n_s
        seg = np.full(n_s + 1, l_e)
        seg[0] = seg[-1] = 0.5 * l_e
        K = np.full(n_s, hencky_spring_stiffness(beam.EI, L, n_s))
    x = np.cumsum(seg)[:-1]
    mass = beam.mass * seg / L
    return BeamLayout(layout, seg, x, K, mass)


def _chain_mass_matrix(lay: BeamLayout, rho: float) -> np.ndarray:
    """Linearised mass matrix of the clamped chain in the spring angles: the transverse
    displacement is y(s) = sum_j delta_j (s - x_j)_+, so M_ij = rho int (s - x_i)(s - x_j) ds
    over s > max(x_i, x_j) (exact for the uniform-rod sub-links)."""
    L = float(np.sum(lay.seg))
    xi, xj = lay.x[:, None], lay.x[None, :]
    a = np.maximum(xi, xj)

    def F(s):
        return s**3 / 3.0 - (xi + xj) * s**2 / 2.0 + xi * xj * s

    return rho * (F(L) - F(a))


def clamped_modes(lay: BeamLayout, beam: BeamData, tip: str = "free") -> np.ndarray:
    """Natural frequencies [rad/s] of the chain clamped at P, small deflections, with the tip
    free (``tip="free"``) or pinned (``tip="pinned"``, the tip on a rigid surface)."""
    from scipy.linalg import eigh

    M = _chain_mass_matrix(lay, beam.mass / beam.L)
    K = np.diag(lay.K)
    if tip == "pinned":
        if lay.n_s < 2:
            return np.array([])
        L = float(np.sum(lay.seg))
        c = (L - lay.x)[:, None]  # tip transverse displacement = c . delta
        Q, _ = np.linalg.qr(np.hstack((c, np.eye(lay.n_s)[:, 1:])))
        N = Q[:, 1:]
        M, K = N.T @ M @ N, N.T @ K @ N
    elif tip != "free":
        raise ValueError(f"tip must be 'free' or 'pinned', got {tip!r}")
    return np.sqrt(eigh(K, M, eigvals_only=True))


def euler_bernoulli(beam: BeamData, mode: int = 1, tip: str = "free") -> float:
    """Euler-Bernoulli frequency [rad/s] of the clamped beam, tip free or pinned."""
    table = BETA_L_CLAMPED_FREE if tip == "free" else BETA_L_CLAMPED_PINNED
    return table[mode - 1] ** 2 * float(np.sqrt(beam.EI / (beam.mass * beam.L**3)))
