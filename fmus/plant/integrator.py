"""The plant's integrator: one communication step H of the model in fmus/plant/dynamics.py.

Why this scheme. The step is the hot path of every co-simulation (target <= 150 us per 2 ms
step in Python), the beam's highest discretised mode is ~2500 rad/s, a rigid surface adds a
contact mode of ~3e4 rad/s at 1e6 N/m, and the contact law switches on and off. A generic ODE
solver per step is far too slow and an explicit scheme would need ~100 substeps. So:

1. Configuration-dependent terms frozen over the step at its midpoint. M, h (velocity products
   and gravity), the closure gradient a, Adot qd and the tip Jacobian J are evaluated once per
   step at ((q_k + q_k+1*) / 2, (qd_k + qd_k+1*) / 2), the mean of the step's start and a
   predicted end. The predictor is the previous step's substep map (no kinematics) with this
   step's inputs; the corrector is the step itself. Taking the terms at the mean of the two
   ends makes the step time-symmetric, which is what keeps the energy from drifting: with
   terms extrapolated from earlier steps, or at the predicted half-time state, or averaged
   between the ends, the free-motion energy drifted 20 to 40 times more in tests (an
   explicit choice of the frozen terms is not symmetric; the mean of the ends also low-passes
   the beam modes near the step's Nyquist frequency, which the frozen terms cannot resolve).
2. A communication step H longer than max_step is taken as ceil(H / max_step) equal steps
   (Integrator.step): the terms above are frozen over at most max_step. Each substep
   h = H / substeps of such a step solves the KKT system of the frozen equations with the
   closure at velocity level,
       (M + C) qd1 + a mu = M qd0 + h F,      a . qd1 = a . qd0 - h Adot qd,
   which is Eqs. 16-17 (corrected) integrated over the substep. C = h D + h^2/4 K collects
   - the beam springs by the trapezoidal rule (-K at the mean configuration of the substep:
     unconditionally stable, and it conserves the frozen system's quadratic energy exactly);
   - structural damping, viscous joint friction and the linearised Coulomb joint friction
     (its slope at the step's start velocity) by backward Euler (dissipative, any slope).
   One inverse of M + C per step gives W_C, the constrained inverse of the effective mass.
3. The contact law of the port contract by backward Euler with its complementarity solved
   exactly in each substep: f_n = max(0, -k g - c gdot) at the substep's end, with
   g = gap + n . (r_T - r_T,exchange) linearised as gap + u . (q - q_k), u = J^T n. Onset and
   separation are thus resolved to a substep, and backward Euler is L-stable on the contact
   mode: any stiffness (1e5, 1e6, 1e8 N/m) is stable without tuning, and the unresolved
   contact ringing decays (trapezoidal would keep it ringing undamped). Tangential friction
   mu f_n and the cutting force use the regularised sign tanh(v_t / v_reg) linearised
   implicitly about the substep's start velocity, with the magnitude from the previous
   substep's f_n. The two contact forces enter as two extra columns of one affine map, so a
   substep is one (2n+2) x (2n+2) matrix-vector product plus a 2 x 2 solve in scalars.
4. Projection onto the closure at the end of every step, before outputs (docs/paper.md):
   q <- q - Mi A^T (A Mi A^T)^-1 Phi iterated, then the same on qd, with Mi = (M + C)^-1 of
   the step (a positive definite metric close to the mass-weighted one).

The continuous-time model stays in dynamics.py (the monolithic reference integrates it); this
module only decides how to advance it.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np
from scipy.linalg.lapack import dgetrf, dgetri

from ..common.fmi_slave import ModelError
from .dynamics import PlantModel, Terms, closure_and_gradient, end_state, terms


def _inv(A: np.ndarray) -> np.ndarray:
    """Inverse of a small well-conditioned matrix through LAPACK directly (np.linalg.inv's
    Python overhead is twice the work at n = 9)."""
    lu, piv, info = dgetrf(A)
    if info == 0:
        inv, info = dgetri(lu, piv)
    if info != 0:
        raise ModelError("the plant's effective mass matrix is singular (a degenerate "
                         "configuration or non-positive inertia parameters)")
    return inv


#: the most steps of max_step one communication step may take (200 s at 2 ms: a longer one
#: is refused rather than left to run for minutes inside one fmi2DoStep)
MAX_INNER_STEPS = 100_000
#: the shortest communication step [s] (a subnormal one divided into substeps is 0)
MIN_STEP = 1e-9


def inner_steps(H: float, max_step: float) -> int:
    """How many steps of at most max_step a communication step H is taken as (the same
    floating-point expressions as csrc/plant_step.c); ModelError past MAX_INNER_STEPS or
    below MIN_STEP."""
    if not H > max_step:
        if not H >= MIN_STEP:
            raise ModelError(f"communication step size {H!r} s is shorter than the plant "
                             f"resolves (at least {MIN_STEP:g} s)")
        return 1
    if H / max_step > MAX_INNER_STEPS:
        raise ModelError(f"communication step size {H!r} s is longer than the plant takes "
                         f"in one step: at most {MAX_INNER_STEPS} steps of max_step = "
                         f"{max_step!r} s ({MAX_INNER_STEPS * max_step:g} s)")
    return math.ceil(H / max_step * (1.0 - 1e-12))


class ContactLaw(NamedTuple):
    """The environment's local contact law at the exchange point (port contract): gap [m],
    unit normal (out of the surface), stiffness [N/m], damping [N.s/m], friction coefficient
    [1], cutting force [N]. stiffness = 0 means no contact."""

    gap: float = 1.0
    normal_x: float = 0.0
    normal_y: float = 1.0
    stiffness: float = 0.0
    damping: float = 0.0
    friction_coefficient: float = 0.0
    cutting_force: float = 0.0

    def checked(self) -> "ContactLaw":
        """Validated copy with a unit normal; ModelError naming the bad input otherwise."""
        if not math.isfinite(sum(self)):
            for name, v in zip(self._fields, self):
                if not math.isfinite(v):
                    raise ModelError(f"contact input {name} = {v!r} is not finite")
        if min(self.stiffness, self.damping, self.friction_coefficient, self.cutting_force) < 0.0:
            for name in ("stiffness", "damping", "friction_coefficient", "cutting_force"):
                v = getattr(self, name)
                if v < 0.0:
                    raise ModelError(f"contact input {name} = {v!r} is negative; it must be >= 0")
        if self.stiffness > 0.0:
            norm = math.hypot(self.normal_x, self.normal_y)
            if not 0.5 < norm < 2.0:
                raise ModelError(f"contact normal ({self.normal_x!r}, {self.normal_y!r}) has "
                                 f"length {norm:.3g}; it must be a unit vector")
            if norm != 1.0:
                return self._replace(normal_x=self.normal_x / norm, normal_y=self.normal_y / norm)
        return self


def rebased_gap(gap: float, normal_x: float, normal_y: float, stiffness: float,
                law_x: float, law_y: float, tip_x: float, tip_y: float,
                gap_slope: float = 0.0) -> float:
    """The law's gap moved from the point it was evaluated at, (law_x, law_y) [m], to the tip
    at the step's start, (tip_x, tip_y) [m]: gap + n . dr + gap_slope t . dr, dr = tip - law
    point, n the unit normal, t = (n_y, -n_x) the surface tangent, gap_slope [1] the law's
    d gap / d s (a groove's slope; 0 on a flat uniform surface).

    Why (docs/fidelity.md): the environment linearises its law about the tip it was given.
    Under Gauss-Seidel (environment after plant) that is this step's start tip and the
    correction is exactly zero; under Jacobi it is the tip one exchange earlier, and without
    the correction the plant would integrate a gap stale by the tip's motion over a step
    (tens of mN at 1e5 N/m: the contact chatters). With it, a law one exchange old errs at
    second order in that motion only (the law's curvature: a nonlinear stiffness, a curved
    groove). The law's force is -k (gap + n . dr + gap_slope t . dr), so re-basing the gap
    alone re-bases it to first order; the tangent terms (k, c, mu, cutting force) are kept as
    reported. Raises ModelError for a non-finite law point or slope."""
    if not (math.isfinite(law_x) and math.isfinite(law_y)):
        name, v = ("law_x", law_x) if not math.isfinite(law_x) else ("law_y", law_y)
        raise ModelError(f"contact input {name} = {v!r} is not finite")
    if not stiffness > 0.0:
        return gap  # no contact law: nothing to move (and the normal may be unset)
    dx, dy = tip_x - law_x, tip_y - law_y
    if dx == 0.0 and dy == 0.0:
        return gap  # Gauss-Seidel: the law is at this tip already (bit for bit as reported)
    norm = math.hypot(normal_x, normal_y)
    if not norm > 0.0:
        return gap  # ContactLaw.checked() refuses this normal, naming it
    if not math.isfinite(gap_slope):
        raise ModelError(f"contact input gap_slope = {gap_slope!r} is not finite")
    return gap + ((normal_x * dx + normal_y * dy)
                  + gap_slope * (normal_y * dx - normal_x * dy)) / norm


def force_on_tool(law: ContactLaw, g: float, gdot: float, v_t: float, v_reg: float):
    """The port contract's law in closed form: (f_n, f_t) [N] along the normal n and the
    tangent t = (-n_y, n_x) for the gap g [m], gap rate gdot [m/s] and sliding velocity
    v_t = t . v_tip [m/s]; f_n = max(0, -k g - c gdot), f_t = -(mu f_n + f_cut [g < 0])
    tanh(v_t / v_reg). The plant integrates this law; the reference can use it too."""
    if law.stiffness <= 0.0:
        return 0.0, 0.0
    f_n = max(0.0, -law.stiffness * g - law.damping * gdot)
    mag = law.friction_coefficient * f_n + (law.cutting_force if g < 0.0 else 0.0)
    return f_n, -mag * math.tanh(v_t / v_reg)


class StepMaps:
    """The frozen substep map of one step (module docstring, items 2-3), kept for the next
    step's predictor. Arrays and floats only, so that FMU state save/restore can copy them.

    Phi ((2n+2) x (2n+2)) maps [dq; qd; f_n; f_t] of one substep to the next (the contact
    forces enter deferred, as two extra columns); Raug ((2n+2) x (n+1)) maps the applied
    forces [f_e; 1] to its constant part; UW (2, n) the rows J^T n, J^T t; Yt (2n, 2) the
    response of [dq; qd] to unit f_n, f_t; A2 = UW Yt[n:] as a tuple; hb the frozen h terms;
    fr0 (4,) the constant part of the linearised joint friction; Mi = (M + C)^-1; PN, SN the
    substep map of the predictor (P; SN unused); pred_contact its contact constants (or None).
    """

    __slots__ = ("h", "Phi", "Raug", "UW", "Yt", "A2", "hb", "fr0", "Mi", "normal",
                 "PN", "SN", "pred_contact")

    def as_dict(self):
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k in self.__slots__
                for v in (getattr(self, k),)}

    @classmethod
    def from_dict(cls, d):
        s = cls()
        for k in cls.__slots__:
            v = d[k]
            setattr(s, k, v.copy() if isinstance(v, np.ndarray) else v)
        return s


class PlantState:
    """Everything that evolves: time, q, qd, the last acceleration estimate and contact
    forces, the last step's maps (the next predictor) and its midpoint terms (the sensor)."""

    __slots__ = ("t", "q", "qd", "qdd", "maps", "tm", "qd_mid", "f_n", "f_t", "f_tip")

    def __init__(self, model: PlantModel, q, qd, t: float = 0.0):
        self.t = float(t)
        self.q = np.array(q, dtype=float)
        self.qd = np.array(qd, dtype=float)
        self.qdd = np.zeros(model.n)
        self.maps: Optional[StepMaps] = None
        self.tm: Optional[Terms] = None  # terms at the last step's midpoint (sensor inertia)
        self.qd_mid = None
        self.f_n = 0.0
        self.f_t = 0.0
        self.f_tip = (0.0, 0.0)

    def to_dict(self) -> dict:
        """Plain copies for the FMU state (the midpoint terms are recomputed on restore,
        deterministically, so a restored run repeats bit for bit)."""
        return dict(t=self.t, q=self.q.copy(), qd=self.qd.copy(), qdd=self.qdd.copy(),
                    maps=None if self.maps is None else self.maps.as_dict(),
                    tm_at=None if self.tm is None else (self.tm.bk.q.copy(), self.qd_mid.copy()),
                    f_n=self.f_n, f_t=self.f_t, f_tip=tuple(self.f_tip))

    @classmethod
    def from_dict(cls, model: PlantModel, d: dict) -> "PlantState":
        s = cls(model, d["q"], d["qd"], d["t"])
        s.qdd = np.array(d["qdd"], dtype=float)
        s.maps = None if d["maps"] is None else StepMaps.from_dict(d["maps"])
        if d.get("tm_at") is not None:
            qm, qdm = d["tm_at"]
            s.tm = terms(model, np.array(qm), np.array(qdm))
            s.qd_mid = np.array(qdm)
        s.f_n, s.f_t = float(d["f_n"]), float(d["f_t"])
        s.f_tip = tuple(d["f_tip"])
        return s


class Integrator:
    """Advances a PlantState by one communication step (module docstring)."""

    def __init__(self, model: PlantModel):
        self.model = model
        n = model.n
        self.n = n
        self.n2 = 2 * n
        p = model.params
        self.v_reg = p.friction_velocity
        self.hold = p.hold_arm
        self.kvec = model.kvec
        self.negK = -model.K
        self.diag = np.arange(n) * (n + 1)
        self.eye = np.eye(n)
        self.eye2 = np.eye(2 * n)
        self.B = np.zeros((n, 2 * n))
        self.diagK = np.arange(n) * (2 * n + 1)          # B[i, i]
        self.diagB = self.diagK + n                       # B[i, n + i]
        self.I_dq = np.hstack((np.eye(n), 0.0 * np.eye(n)))  # [I, h/2 I]
        self.c_diag = np.empty(n)
        self._h = None
        self.iw = 1.0 / p.joint_friction_velocity
        self.b_visc = p.joint_viscous
        self.tc = p.joint_coulomb
        self.fe = np.empty(n + 1)   # applied forces [f_e; 1]
        self.fe[n] = 1.0
        self.base = np.empty(n)     # the step's [tau; -K delta_k]
        self._nt = {}
        self.g = model.geom
        self.L9sq = model.geom.L9 ** 2

    def _set_h(self, h: float) -> None:
        """Caches that depend on the substep length only."""
        n = self.n
        self._h = h
        self.I_dq[:, n:] = 0.5 * h * self.eye
        self.B.flat[self.diagK] = -h * self.kvec
        self.kq = (0.25 * h * h) * self.kvec
        self.c_diag[4:] = h * self.model.D + self.kq[4:]

    def _normal_tangent(self, normal):
        nt = self._nt.get(normal)
        if nt is None:
            nx, ny = normal
            nt = self._nt[normal] = np.array(((nx, ny), (-ny, nx)))
        return nt

    # ---------------------------------------------------------------- the frozen maps
    def _maps(self, tm: Terms, qd0, h: float, normal) -> StepMaps:
        """Substep maps from terms ``tm`` (module docstring items 2-3)."""
        n, n2 = self.n, self.n2
        if self._h != h:
            self._set_h(h)
        # linearised Coulomb joint friction about the step's start velocity (Python floats):
        # tau_c tanh(w/w_r) ~ tau_c [t0 + s0 (w - w0)/w_r], slope into C, the rest into fr0
        iw, tc, bv = self.iw, self.tc, self.b_visc
        c4, fr = [], []
        for w in qd0[:4].tolist():
            t = math.tanh(w * iw)
            s = 1.0 - t * t
            c4.append(h * (bv + tc * s * iw))
            fr.append(-tc * (t - s * w * iw))
        c_diag = self.c_diag
        c_diag[:4] = c4
        M = tm.M
        Meff = M.copy()
        Meff.flat[self.diag] += c_diag
        # B = [-h K | M - h^2/4 K]: G = [Gq | Gv] = W_C B (+ ga a^T on the theta columns of Gv)
        B = self.B
        B[:, n:] = M
        B.flat[self.diagB] -= self.kq
        m = StepMaps()
        m.h = h
        Phi = np.empty((n2 + 2, n2 + 2))
        if self.hold:
            Mi = np.zeros((n, n))
            Mi[4:, 4:] = _inv(Meff[4:, 4:])
            WC = Mi
            G = WC @ B
            v = np.zeros(n)
        else:
            Mi = _inv(Meff)
            a4 = tm.a[:4]
            Ma = Mi[:, :4] @ a4
            ga = Ma * (1.0 / float(a4 @ Ma[:4]))
            WC = Mi - ga[:, None] * Ma
            G = WC @ B
            G[:, n:n + 4] += ga[:, None] * a4
            v = ga * (-h * tm.adot_qd)
        # z = [q - q_k, qd]: qd1 = Gq dq0 + Gv qd0 + gc (+ contact), dq1 = dq0 + h/2 (qd0 + qd1)
        Phi[n:n2, :n2] = G
        np.multiply(G, 0.5 * h, out=Phi[:n, :n2])
        Phi[:n, :n2] += self.I_dq
        # constant part: gc = h W_C f_e - ga h Adot qd, i.e. [h W_C | v] @ [f_e; 1]
        Raug = np.empty((n2 + 2, n + 1))
        Rv = Raug[n:n2]
        np.multiply(WC, h, out=Rv[:, :n])
        Rv[:, n] = v
        np.multiply(Rv, 0.5 * h, out=Raug[:n])
        m.normal = normal
        if normal is not None:
            UW = self._normal_tangent(normal) @ tm.J_tip     # rows u = J^T n, w = J^T t
            Y = Rv[:, :n] @ UW.T                             # qd response to f_n, f_t
            m.A2 = tuple((UW @ Y).ravel().tolist())
            Yt = np.empty((n2, 2))
            Yt[n:] = Y
            np.multiply(Y, 0.5 * h, out=Yt[:n])
            Phi[n2:, :n2] = UW @ G
            Phi[:, n2:] = Phi[:, :n2] @ Yt                  # deferred contact columns
            Raug[n2:] = UW @ Rv
            m.UW, m.Yt = UW, Yt
        else:
            Phi[n2:] = 0.0
            Phi[:n2, n2:] = 0.0
            Raug[n2:] = 0.0
            m.UW = m.Yt = m.A2 = None
        m.Phi, m.Raug = Phi, Raug
        m.hb = tm.h
        m.fr0 = fr
        m.Mi = Mi
        return m

    def _powers(self, m: StepMaps, law: Optional[ContactLaw], N: int) -> None:
        """The substep map of m as a plain affine map z <- P z + c for the next step's
        predictor, with the contact, if ``law`` is given, held active and linear
        (f_n = max(...) without the max) and friction as a constant force (PN holds P; the
        predictor applies it N times: for a few substeps that is cheaper than powers)."""
        n, n2 = self.n, self.n2
        P = m.Phi[:n2, :n2]
        if law is not None:
            h = m.h
            k, c = law.stiffness, law.damping
            gam = c + 0.5 * k * h
            a11 = 1.0 + gam * m.A2[0]
            u = m.UW[0]
            r = m.Phi[n2, :n2] * (-gam / a11)
            r[:n] -= (k / a11) * u
            r[n:] -= (0.5 * h * k / a11) * u
            P = P + m.Yt[:, 0:1] * r
            m.pred_contact = (k, gam, a11)
        else:
            m.pred_contact = None
        m.PN, m.SN = P, None

    def _forces(self, m: StepMaps) -> np.ndarray:
        """phi = Raug [f_e; 1] with f_e = [tau + fr0; -K delta_k] - h of the maps m."""
        fe = self.fe
        f_e = fe[:self.n]
        np.subtract(self.base, m.hb, out=f_e)
        f_e[:4] += m.fr0
        return m.Raug @ fe

    def _predict(self, m: StepMaps, qd0, law: Optional[ContactLaw], f_t_prev: float, N: int):
        """End of the step predicted with the previous step's map (no kinematics)."""
        n2 = self.n2
        phi = self._forces(m)
        c = phi[:n2]
        if m.pred_contact is not None and law is not None:
            k, gam, a11 = m.pred_contact
            r0 = (-k * law.gap - gam * float(phi[n2])) / a11
            c = c + m.Yt @ (r0, f_t_prev)
        P = m.PN
        z = np.zeros(n2)
        z[self.n:] = qd0
        for _ in range(N):
            z = P @ z
            z += c
        return z

    # ---------------------------------------------------------------- one pass
    def _run(self, m: StepMaps, qd0, law: Optional[ContactLaw], f_n_prev: float, N: int):
        """N substeps of the maps m from (q_k, qd0); returns (z, qd before the last substep,
        f_n, f_t)."""
        n, n2 = self.n, self.n2
        phi = self._forces(m)
        za = np.zeros(n2 + 2)
        za[n:n2] = qd0
        Phi = m.Phi
        f_n = f_t = 0.0
        za_prev = za
        if law is None:
            for _ in range(N):
                za_prev = za
                za = Phi @ za
                za += phi
            return za[:n2], za_prev[n:n2], 0.0, 0.0
        h = m.h
        a_uu, a_uw, a_wu, a_ww = m.A2
        k, c = law.stiffness, law.damping
        mu, fcut = law.friction_coefficient, law.cutting_force
        gam = c + 0.5 * k * h
        v_reg = self.v_reg
        g_s = law.gap                       # gap at the substep start
        u_qd, v_t = (m.UW @ qd0).tolist()   # normal and tangential tip velocity
        a11 = 1.0 + gam * a_uu
        a12 = gam * a_uw
        hh = 0.5 * h
        for _ in range(N):
            za_prev = za
            za = Phi @ za
            za += phi
            pn, pt = za[n2:].tolist()
            # tangential: -F_t tanh(v / v_reg) linearised about v_t, F_t from the last f_n
            Ft = mu * f_n_prev + (fcut if g_s < 0.0 else 0.0)
            if Ft > 0.0:
                th = math.tanh(v_t / v_reg)
                sl = (1.0 - th * th) / v_reg
                beta = Ft * sl
                phi0 = -Ft * (th - sl * v_t)
                a21 = beta * a_wu
                a22 = 1.0 + beta * a_ww
                b2 = phi0 - beta * pt
            else:
                a21 = b2 = 0.0
                a22 = 1.0
            # normal: backward Euler f_n = max(0, -k g1 - c gdot1), solved exactly
            b1 = -k * (g_s + hh * u_qd) - gam * pn
            det = a11 * a22 - a12 * a21
            f_n = (b1 * a22 - a12 * b2) / det
            if f_n > 0.0:
                f_t = (a11 * b2 - a21 * b1) / det
            else:
                f_n = 0.0
                f_t = b2 / a22
            za[n2] = f_n
            za[n2 + 1] = f_t
            u_new = pn + a_uu * f_n + a_uw * f_t
            g_s += hh * (u_qd + u_new)
            u_qd = u_new
            v_t = pt + a_wu * f_n + a_ww * f_t
            f_n_prev = f_n
        Yt = m.Yt
        z = za[:n2] + Yt @ za[n2:]
        qd_prev = za_prev[n:n2] + Yt[n:] @ za_prev[n2:]
        return z, qd_prev, f_n, f_t

    # ---------------------------------------------------------------- the step
    def step(self, st: PlantState, tau, law: ContactLaw, H: float) -> None:
        """Advance st in place from st.t to st.t + H with torques tau (4,) [N.m] held over the
        step and the contact law ``law`` (checked) reported at st.t.

        The terms are frozen over a step, so a step longer than ``max_step`` would be
        inaccurate however many substeps it had (a 1 s step put the tip 167 mm off): it is
        taken as ceil(H / max_step) equal steps of ``substeps`` substeps each, the law
        re-based to the tip at each one's start (gap + n . (tip - tip at st.t), the port
        contract's law). csrc/plant_step.c fpm_step does the same."""
        k = inner_steps(H, self.model.params.max_step)
        if k == 1:
            self._step(st, tau, law, H)
            return
        t0 = st.t
        saved = (st.q, st.qd, st.qdd, st.maps, st.tm, st.qd_mid, st.f_n, st.f_t, st.f_tip)
        tip0 = end_state(self.model, st.q, st.qd).tip
        nx, ny = law.normal_x, law.normal_y
        h = H / k
        try:
            for i in range(k):
                if i:
                    tip = end_state(self.model, st.q, st.qd).tip
                    law_i = law._replace(gap=law.gap + nx * (tip[0] - tip0[0])
                                         + ny * (tip[1] - tip0[1]))
                else:
                    law_i = law
                self._step(st, tau, law_i, h)
        except BaseException:  # the state is left as it was, as a single step does
            (st.q, st.qd, st.qdd, st.maps, st.tm, st.qd_mid, st.f_n, st.f_t,
             st.f_tip) = saved
            st.t = t0
            raise
        st.t = t0 + H

    def _step(self, st: PlantState, tau, law: ContactLaw, H: float) -> None:
        """One step of at most max_step: terms frozen at its midpoint, `substeps` substeps."""
        model, n = self.model, self.n
        p = model.params
        N = p.substeps
        h = H / N
        contact = law if law.stiffness > 0.0 else None
        normal = (law.normal_x, law.normal_y) if contact is not None else None
        q0, qd0 = st.q, st.qd
        tm_ = p.tau_max
        base = self.base
        base[:4] = [min(max(t, -tm_), tm_) for t in tau]
        np.multiply(self.negK, q0[4:], out=base[4:])
        held = None
        if p.contact_coupling == "force_hold" and contact is not None:
            # the naive coupling (for contrast, docs/fidelity.md): the law evaluated once, at the
            # exchange point, and that force held over the whole step (docs/fidelity.md:
            # unstable once k H^2 / m > 4, i.e. on any rigid surface)
            held = self._held_force(q0, qd0, contact)
            contact = normal = None

        # predictor: the previous step's maps with this step's inputs
        mp = st.maps
        if mp is None or mp.h != h:  # (a new contact normal only makes the predictor coarser)
            mp = self._maps(terms(model, q0, qd0), qd0, h, normal)
            self._powers(mp, contact if st.f_n > 0.0 else None, N)
        z = self._predict(mp, qd0, contact, st.f_t, N)
        # corrector: terms at the mean of the start and the predicted end
        q_mid = z[:n] * 0.5
        q_mid += q0
        qd_mid = z[n:] + qd0
        qd_mid *= 0.5
        tm = terms(model, q_mid, qd_mid)
        m = self._maps(tm, qd0, h, normal)
        z, qd_prev, f_n, f_t = self._run(m, qd0, contact, st.f_n, N)
        self._powers(m, contact if f_n > 0.0 else None, N)

        q1 = z[:n] + q0
        qd1 = z[n:]
        qdd = qd1 - qd_prev
        qdd *= 1.0 / h
        if not self.hold:
            q1, qd1 = self._project(q1, qd1, m.Mi)
        if not math.isfinite(float(q1.sum() + qd1.sum())):
            raise ModelError(f"the plant state became non-finite at t = {st.t + H:.6g} s "
                             f"(inputs tau = {list(tau)}, {law})")
        st.q, st.qd, st.qdd = q1, qd1, qdd
        st.maps = m
        st.tm, st.qd_mid = tm, qd_mid
        st.t += H
        st.f_n, st.f_t = f_n, f_t
        if contact is not None:
            nx, ny = normal
            st.f_tip = (f_n * nx - f_t * ny, f_n * ny + f_t * nx)
        elif held is not None:
            st.f_n, st.f_t, st.f_tip = held
        else:
            st.f_tip = (0.0, 0.0)

    def _held_force(self, q0, qd0, law: ContactLaw):
        """contact_coupling = "force_hold": (f_n, f_t, f_tip) of the law at the step's start
        state, its generalised force J_T^T f_tip added to the step's constant forces."""
        tm0 = terms(self.model, q0, qd0)
        vx, vy = (tm0.J_tip @ qd0).tolist()
        nx, ny = law.normal_x, law.normal_y
        f_n, f_t = force_on_tool(law, law.gap, nx * vx + ny * vy, nx * vy - ny * vx, self.v_reg)
        f_tip = (f_n * nx - f_t * ny, f_n * ny + f_t * nx)
        self.base += tm0.J_tip.T @ np.array(f_tip)
        return f_n, f_t, f_tip

    def _project(self, q, qd, Mi):
        """Closure projection (dynamics.project) with the step's metric Mi: one Newton step
        (the step leaves |Phi| ~ 1e-10 m^2, so one step reaches round-off), more if needed."""
        phi, a = closure_and_gradient(self.g, q)
        Mi4 = Mi[:, :4]
        Ma = Mi4 @ a
        s = float(a @ Ma[:4])
        tol = 1e-14 * self.L9sq  # |N - M| within ~1e-16 m of L9: round-off
        if abs(phi) > tol:
            q = q - Ma * (phi / s)
            if abs(phi) > 1e-8 * self.L9sq:  # a large violation: iterate to convergence
                for _ in range(20):
                    phi, a = closure_and_gradient(self.g, q)
                    if abs(phi) <= tol:
                        break
                    Ma = Mi4 @ a
                    s = float(a @ Ma[:4])
                    q = q - Ma * (phi / s)
                else:
                    raise ModelError(f"closure projection did not converge (|N-M|^2 - L9^2 = "
                                     f"{phi:.3g} m^2): the chain is at or near a singular "
                                     "configuration")
        qd = qd - Ma * (float(a @ qd[:4]) / s)
        return q, qd
