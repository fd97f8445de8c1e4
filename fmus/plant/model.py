"""The plant's model layer: parameters -> state -> one communication step -> outputs.

``Plant`` ties together the continuous model (dynamics.py), its integrator (integrator.py)
and the sensors (sensors.py). It knows nothing of FMI: the slave script fpm_plant_slave.py
only copies FMI variables in and out of it, and tests drive it directly.
"""
from __future__ import annotations

import copy
import ctypes
import math
from typing import Dict

import numpy as np

from ..common.fmi_slave import ModelError
from . import fast
from .dynamics import PlantModel, build_model, end_state, initial_state
from .integrator import ContactLaw, Integrator, PlantState, rebased_gap
from .params import PlantParams

#: the plant's outputs, in the port contract's order (plus energy)
OUTPUT_NAMES = ("theta1", "theta2", "theta3", "theta4", "tip_x", "tip_y", "tip_vx", "tip_vy",
                "ft_fx", "ft_fy", "ft_fz", "ft_mx", "ft_my", "ft_mz", "beam_deflection", "zeta",
                "contact_force_x", "contact_force_y", "closure_error", "energy", "chord_angle")

_NOT_NUMBERS = ("contact inputs gap, normal_x, normal_y, stiffness, law_x, law_y, gap_slope = "
                "{!r}, {!r}, {!r}, {!r}, {!r}, {!r}, {!r} must be numbers")


class Plant:
    """The flexible manipulator as a sampled system: ``step(tau, law, H)`` then ``outputs``.

    params: PlantParams (validated). The initial state is at rest at the tip pose
    (tip_x0, tip_y0, zeta0), undeflected; unreachable poses raise ModelError.
    c_step: None (default) steps with the C transcription of the integrator (fmus/plant/fast.py)
    when its library is available, else with the numpy reference; False forces numpy; True
    requires C (ModelError if unavailable). ``self.c_stepper`` is the C stepper or None.
    """

    def __init__(self, params: PlantParams | None = None, c_step: bool | None = None):
        self.params = params = PlantParams() if params is None else params
        self.model: PlantModel = build_model(params)
        q, qd = initial_state(self.model)
        self.state = PlantState(self.model, q, qd)
        self.integrator = Integrator(self.model)
        self.rng = np.random.default_rng(params.noise_seed)
        self.counts_per_rev = params.encoder_ppr * params.counts_per_pulse
        # one count [rad]; rounding to the nearest count as sensors.quantise does
        self._count = 2.0 * math.pi / self.counts_per_rev if self.counts_per_rev else 0.0
        m = self.model
        npt = m.n_s + 7
        bp = np.arange(5, 5 + m.n_s + 1)
        # rows of the stacked Jacobian E for the beam sub-links: x, y of the centres, angles
        self._beam_rows = np.concatenate((bp, npt + bp, 2 * npt + bp))
        self._nb = m.n_s + 1
        mb = m.m_pt[5:5 + m.n_s + 1]
        self._w_rows = np.concatenate((mb, mb, m.I_body[5:]))
        self._g_rows = np.concatenate((np.full(self._nb, m.g_xy[0]), np.full(self._nb, m.g_xy[1]),
                                       np.zeros(self._nb)))
        self._vals = None  # the outputs of the last C step, not yet in the dict (outputs)
        self.outputs = {}
        self._update_outputs()
        self._noise = params.noise_force > 0.0 or params.noise_moment > 0.0
        self.c_stepper = None if c_step is False else fast.stepper(self)
        if c_step and self.c_stepper is None:
            raise ModelError(f"the C plant step is unavailable: {fast.unavailable_reason()}")

    # ---------------------------------------------------------------- stepping
    def step(self, tau, law: ContactLaw, H: float, law_point=None, gap_slope=0.0) -> None:
        """Advance by H [s] with motor torques tau (4,) [N.m] and the contact law reported by
        the environment. law_point = (law_x, law_y) [m]: the tip position the law was
        evaluated at (port contract), from which it is re-based to this step's start tip
        (integrator.rebased_gap, with the law's gap_slope [1] along the surface); None: the
        law is taken as evaluated at that tip already. Raises ModelError on bad inputs."""
        if self.c_stepper is not None:
            try:
                t1, t2, t3, t4 = tau
            except (TypeError, ValueError):
                self._checked(tau, law, H)  # raises, naming the input
                raise
            lx, ly = (None, None) if law_point is None else law_point
            self.step_values(t1, t2, t3, t4, *law, H, lx, ly, gap_slope)
            return
        if law_point is not None:
            law = self._rebased(law, *law_point, gap_slope)
        tau, law, H = self._checked(tau, law, H)
        self.integrator.step(self.state, tau, law, H)
        self._update_outputs()

    def step_values(self, tau1, tau2, tau3, tau4, gap, normal_x, normal_y, stiffness, damping,
                    friction_coefficient, cutting_force, H, law_x=None, law_y=None,
                    gap_slope=0.0):
        """``step`` with the inputs as plain floats; law_x, law_y as ``step``'s law_point.
        Returns the outputs as a list in OUTPUT_NAMES' order on the C path (None on numpy's)."""
        if self.c_stepper is None:
            self.step((tau1, tau2, tau3, tau4), ContactLaw(gap, normal_x, normal_y, stiffness,
                      damping, friction_coefficient, cutting_force), H,
                      None if law_x is None else (law_x, law_y), gap_slope)
            return None
        if law_x is None:  # the law is at the step's start tip
            out = self.outputs
            law_x, law_y = out["tip_x"], out["tip_y"]
        return self.step_io((tau1, tau2, tau3, tau4, gap, normal_x, normal_y, stiffness, damping,
                             friction_coefficient, cutting_force, law_x, law_y, gap_slope), H)

    def step_io(self, inputs, H):
        """The slave's hot path on the C step: one ctypes call. inputs = the values of
        fast.IO_INPUTS (torques, contact law, law point and slope), H [s]. Returns the
        outputs as a list in OUTPUT_NAMES' order (no -0 among them); ModelError names a bad
        input (the state is untouched then)."""
        nat = self.c_stepper
        st = self.state
        if st is not nat.bound:
            nat.bind(st, [self.outputs[n] for n in OUTPUT_NAMES])
        if nat.fn_io is None:  # a library without the one-array entry (the baseline)
            return self._step_args(nat, st, *inputs, H)
        io = nat.iobuf
        try:
            io[0:14] = inputs
            io[14] = H
        except TypeError:  # not numbers: the checked path names them
            return self._step_args(nat, st, *inputs, H)
        rc = nat.fn_io(*nat.ptrs)
        if rc:
            return self._step_args(nat, st, *inputs, H)  # raises, naming the bad input
        return self._stepped(nat, st)

    def _step_args(self, nat, st, tau1, tau2, tau3, tau4, gap, normal_x, normal_y, stiffness,
                   damping, friction_coefficient, cutting_force, law_x, law_y, gap_slope, H):
        """step_io by fpm_step's 15 arguments, the law re-based in Python: the path of the
        checks that name a bad input, and of a library without fpm_step_io."""
        out = self.outputs
        if law_x != out["tip_x"] or law_y != out["tip_y"]:
            # (Gauss-Seidel: the law is at the tip already, nothing to move)
            gap = self._rebased_gap(gap, normal_x, normal_y, stiffness, law_x, law_y,
                                    gap_slope)
        P, S, W = nat.addr
        try:
            rc = nat.fn(P, S, W, tau1, tau2, tau3, tau4, gap, normal_x, normal_y,
                        stiffness, damping, friction_coefficient, cutting_force, H)
        except (ctypes.ArgumentError, TypeError):  # not floats: check, then pass floats
            tau, law, H = self._checked((tau1, tau2, tau3, tau4), ContactLaw(
                gap, normal_x, normal_y, stiffness, damping, friction_coefficient,
                cutting_force), H)
            rc = nat.fn(P, S, W, *tau, *[float(v) for v in law], H)
        if rc:
            tau = (tau1, tau2, tau3, tau4)
            law = ContactLaw(gap, normal_x, normal_y, stiffness, damping, friction_coefficient,
                             cutting_force)
            tau, law, H = self._checked(tau, law, H)  # raises for bad inputs
            raise nat.error(rc, st.t, tau, law, H)
        return self._stepped(nat, st)

    def _stepped(self, nat, st):
        """After a C step: the state's scalars and the outputs from S."""
        st.t, st.f_n, st.f_t, fx, fy = nat.head.tolist()
        st.f_tip = (fx, fy)
        vals = nat.out.tolist()
        if self._noise:
            p = self.params
            nz = self.rng.standard_normal(6)
            for i in range(3):
                vals[8 + i] += p.noise_force * float(nz[i])
                vals[11 + i] += p.noise_moment * float(nz[3 + i])
        self._vals = vals  # self.outputs from them when asked (the hot path never asks)
        return vals

    @property
    def outputs(self) -> Dict[str, float]:
        """The outputs by name (OUTPUT_NAMES) at the current state."""
        vals = self._vals
        if vals is not None:
            self._vals = None
            self._outputs.update(zip(OUTPUT_NAMES, vals))
        return self._outputs

    @outputs.setter
    def outputs(self, values: Dict[str, float]) -> None:
        self._outputs, self._vals = values, None

    def _rebased(self, law: ContactLaw, law_x, law_y, gap_slope=0.0) -> ContactLaw:
        return law._replace(gap=self._rebased_gap(law.gap, law.normal_x, law.normal_y,
                                                  law.stiffness, law_x, law_y, gap_slope))

    def _rebased_gap(self, gap, normal_x, normal_y, stiffness, law_x, law_y, gap_slope):
        """integrator.rebased_gap to this step's start tip; inputs that are not numbers give
        a ModelError naming them all."""
        out = self.outputs
        try:
            return rebased_gap(gap, normal_x, normal_y, stiffness, law_x, law_y,
                               out["tip_x"], out["tip_y"], gap_slope)
        except TypeError:
            raise ModelError(_NOT_NUMBERS.format(gap, normal_x, normal_y, stiffness, law_x,
                                                 law_y, gap_slope)) from None

    def _checked(self, tau, law: ContactLaw, H):
        """(tau as four floats, the checked law, H) or ModelError naming the bad input."""
        if not (isinstance(H, float) or isinstance(H, int)) or not H > 0.0 or not math.isfinite(H):
            raise ModelError(f"communication step size {H!r} s must be positive and finite")
        try:
            tau = [float(t) for t in tau]
        except (TypeError, ValueError):
            raise ModelError(f"motor torques tau1..tau4 = {tau!r} must be four numbers") from None
        if len(tau) != 4 or not math.isfinite(sum(tau)):
            raise ModelError(f"motor torques tau1..tau4 = {tau} must be four finite numbers")
        return tau, law.checked(), float(H)

    # ---------------------------------------------------------------- outputs
    def outputs_at(self, q, qd, qdd, f_tip, terms) -> Dict[str, float]:
        """The outputs (encoders, tip, F/T sensor, ...) at an exact state given from outside,
        by the same code as after a step: a monolithic model's (cosim/reference/model.py).

        q, qd, qdd: coordinates, rates and accelerations (n,); f_tip = (fx, fy) [N], the
        environment's force on the tip; terms: dynamics.Terms at (q, qd), for the sensor's
        inertia part. q, qd, qdd are written into the state's arrays in place; the step's
        memory (time, predictor maps, f_n and f_t) is left as it was, so stepping on
        from here is not the step the plant would have taken.
        """
        st = self.state
        st.q[:], st.qd[:], st.qdd[:] = q, qd, qdd
        st.f_tip = (float(f_tip[0]), float(f_tip[1]))
        st.tm, st.qd_mid = terms, st.qd.copy()
        self._update_outputs()
        return self.outputs

    def _update_outputs(self) -> None:
        m, st = self.model, self.state
        q, qd = st.q, st.qd
        es = end_state(m, q, qd)
        out = self.outputs
        th = q[:4].tolist()
        if self.counts_per_rev > 0:
            qs = self._count
            th = [round(t / qs) * qs for t in th]
        out["theta1"], out["theta2"], out["theta3"], out["theta4"] = th
        out["tip_x"], out["tip_y"] = es.tip
        out["tip_vx"], out["tip_vy"] = es.v_tip
        fx_t, fy_t = st.f_tip
        # wrench of the beam on the coupler at P (sensors.py): tip force carried to P plus the
        # beam's inertia and in-plane weight (the sub-links' accelerations from the step's
        # midpoint Jacobians and the last substep's qdd)
        rel = es.rel
        Fx, Fy = fx_t, fy_t
        Mz = rel[0, -1] * fy_t - rel[1, -1] * fx_t
        if st.tm is not None:
            bk = st.tm.bk
            acc = bk.E[self._beam_rows] @ st.qdd
            acc += bk.bias[self._beam_rows]
            acc -= self._g_rows                      # a - g for the centres, alpha for angles
            acc *= self._w_rows                      # -m (g - a), I alpha
            nb = self._nb
            Fx -= float(acc[:nb].sum())
            Fy -= float(acc[nb:2 * nb].sum())
            Mz += float(rel[1, :-1] @ acc[:nb] - rel[0, :-1] @ acc[nb:2 * nb]) - float(acc[2 * nb:].sum())
        c, s = math.cos(es.zeta), math.sin(es.zeta)
        ft = [0.0, s * Fx - c * Fy, c * Fx + s * Fy, float(Mz), 0.0, 0.0]
        p = self.params
        if p.noise_force > 0.0 or p.noise_moment > 0.0:
            nz = self.rng.standard_normal(6)
            for i in range(3):
                ft[i] += p.noise_force * float(nz[i])
                ft[3 + i] += p.noise_moment * float(nz[3 + i])
        (out["ft_fx"], out["ft_fy"], out["ft_fz"], out["ft_mx"], out["ft_my"],
         out["ft_mz"]) = ft
        out["beam_deflection"] = float(q[4:].sum())
        out["zeta"] = es.zeta
        out["contact_force_x"], out["contact_force_y"] = fx_t, fy_t
        L9 = m.geom.L9
        out["closure_error"] = math.sqrt(max(es.phi + L9 * L9, 0.0)) - L9
        out["energy"] = float(es.kinetic + es.potential + 0.5 * float(m.K @ (q[4:] * q[4:])))
        # chord angle v (Eqs. 26-27: the quantity the sensor-based estimate gives): direction of
        # P -> T in the undeflected beam's frame. Twice it is the paper's one-spring deflection
        # delta_1 (Eq. 28), comparable with the controller's estimate; beam_deflection (the
        # tip rotation) is 1.5 v under a tip load, by beam theory.
        rx, ry = float(rel[0, -1]), float(rel[1, -1])
        out["chord_angle"] = math.atan2(c * ry - s * rx, c * rx + s * ry)

    # ---------------------------------------------------------------- FMU state
    def get_state(self) -> dict:
        """Everything that evolves (arrays copied), for fmi2GetFMUstate."""
        return {"state": self.state.to_dict(), "rng": copy.deepcopy(self.rng.bit_generator.state),
                "outputs": dict(self.outputs)}

    def set_state(self, d: dict) -> None:
        self.state = PlantState.from_dict(self.model, d["state"])
        self.rng.bit_generator.state = copy.deepcopy(d["rng"])
        self.outputs = dict(d["outputs"])
