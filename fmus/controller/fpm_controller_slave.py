"""HybridController FMU: the modified hybrid position/force controller at its own sample period.

Thin slave: registers the port contract's variables, the documented extras and the
parameters, and calls fmus.controller.control_law.HybridControlLaw once per sample.

Sampling: the controller samples its inputs and updates its outputs every ``sample_period``
(2 ms). A master step h may be a whole multiple of the sample period (h = k sample_period:
the step takes its k samples with the inputs held, which is what a zero-order-hold master
gives the controller, and reports the last one's outputs) or a divisor of it
(h = sample_period / k: the outputs are held between samples). Importers pick such steps on
their own (the FMI Compliance Checker stop time / 500 = 4 ms, FMPy's SSP runner 10 ms). Any
other step size is refused with a ModelError naming the steps that work (FMU log + error
status): retrying it cannot help.
"""
from __future__ import annotations

import math
import operator

import numpy as np
from pythonfmu.enums import Fmi2Status

from fmus.common import kinematics as kin
from fmus.common.fmi_slave import ModelError, SlaveBase
from fmus.common.geometry import BeamData, Geometry, Task
from fmus.controller.control_law import (SAMPLE_OUTPUTS, SCHEMES, ControllerParams,
                                         HybridControlLaw)
from fmus.controller.parameters import CROSS, PARAMETERS
from fmus.controller.reference import (Profile, default_force_profile,
                                       default_position_profile, parse_waypoints)

# the sample's readings and outputs, by attribute name (in HybridControlLaw.sample_values' order)
_READINGS = operator.attrgetter("theta1", "theta2", "theta3", "theta4", "ft_fx", "ft_fy",
                                "ft_fz", "ft_mx", "ft_my", "ft_mz")
_SAMPLE_NAMES = ("tau1", "tau2", "tau3", "tau4") + SAMPLE_OUTPUTS
# the Real outputs in their registered order (ports, then the extras), and the sample's
# values in that order
_OUTPUTS = ("tau1", "tau2", "tau3", "tau4", "x_des", "x_est", "force_des", "force_est",
            "deflection_est", "cond22a", "cond22b", "cond23", "zeta_est", "chord_angle_est",
            "normal_position_est")
_IN_OUTPUT_ORDER = operator.itemgetter(*[_SAMPLE_NAMES.index(n) for n in _OUTPUTS])


# samples one communication step may take (2000 s at 2 ms): beyond, a typing error
MAX_SAMPLES_PER_STEP = 1000000

def step_size_message(h: float, Ts: float) -> str:
    """Why the communication step h [s] is refused, with the steps that work (the native
    build's controller.c says the same)."""
    return (f"communication step size h = {h!r} s is neither a whole multiple of the "
            f"controller's sample_period = {Ts!r} s nor a whole fraction of it "
            f"(h / sample_period = {h / Ts:.6g}); steps that work: k x {Ts!r} s "
            f"(e.g. {Ts:g}, {2 * Ts:g}, {5 * Ts:g} s) or {Ts!r} s / k, for an integer k, "
            f"or change sample_period")


class HybridController(SlaveBase):
    #: do_step's fast path (False: SlaveBase.do_step always; for benchmarks/
    #: bench_pythonfmu_step.py and the tests that hold the two paths equal)
    FAST_STEP = True
    DESCRIPTION = ("Modified hybrid position/force controller (Fisher & Mujtaba, Eqs. 24-25) "
                   "of the flexible parallel manipulator, sampled at 2 ms, with high-gain "
                   "velocity observer, sensor-based deflection/force estimation and a "
                   "built-in reference generator")
    # A short stand-alone run at the sample period (importers such as fmpy.simulate_fmu
    # coarsen the step to keep <= 1000 steps: any multiple of the sample period works). The paper's 30 s experiment is the reference generator's `duration`
    # (30 s default), run by the master (scenario rigid-30s) with a 30 s stop time.
    DEFAULT_EXPERIMENT = dict(start=0.0, stop=2.0, step=0.002)
    # the outputs as one list, self._y: a sample's values become it whole
    LISTED_OUTPUTS = _OUTPUTS

    def __init__(self, **kw):
        super().__init__(**kw)
        geom, task = Geometry.default(), Task.default()
        # inputs start at the work point (undeflected tip on the surface), so that the FMU
        # run alone sees a sensible pose rather than all-zero joint angles
        seg = np.array([0.5 * geom.L10, 0.5 * geom.L10])
        theta0 = kin.inverse_kinematics(geom, task.T0[0], task.T0[1], task.zeta0, seg, np.zeros(1))
        for i in range(4):
            setattr(self, f"theta{i + 1}", float(theta0[i]))
        self.add_ports("controller")
        self.x_ref = float(task.T0[0])
        self.force_ref = 0.0
        self.add("x_ref", "input", unit="m", description="external desired position along the "
                 "surface (used when use_external_x_ref)")
        self.add("force_ref", "input", unit="N", description="external desired normal force "
                 "(used when use_external_force_ref)")

        # ---- extras (outputs)
        for name, unit, desc in (
                ("cond22a", "1", "Eq. 22 first condition, worst-case margin over unit joint "
                 "errors: min eig sym(P_s Q) (>= 0: satisfied)"),
                ("cond22b", "1", "Eq. 22 second condition, worst-case margin: "
                 "min eig sym((I - P_s) Q) (>= 0: satisfied)"),
                ("cond23", "1", "Eq. 23 margin 1 - ||Q||_2 (>= 0: ||q_es|| <= ||q_e|| for "
                 "every joint error)"),
                ("zeta_est", "rad", "estimated orientation of the undeflected beam (encoders)"),
                ("chord_angle_est", "rad", "estimated chord angle v = M_x L_f / (3 E I) "
                 "(Eq. 27); the tip's rotation is about 1.5 v"),
                ("normal_position_est", "m", "estimated tip coordinate along the surface "
                 "normal (n . T)")):
            setattr(self, name, 0.0)
            self.add(name, "output", unit=unit, description=desc)
        self.saturated = False
        self.add("saturated", "output", type=bool, description="true while the torque "
                 "limit scales the torques down (integrators frozen)")

        self.add_parameters(PARAMETERS, CROSS)  # fmus/controller/parameters.py

        if [n for n, _ in self._real_outputs] != list(_OUTPUTS):
            raise RuntimeError("the controller's Real outputs are registered in another order "
                               "than _OUTPUTS: make them agree")
        self.law = None
        self._t_first = None   # time of the first sample
        self._k = 0            # samples taken
        self._h_ok = None      # the last step size found to be a multiple or divisor of Ts
        self._h_fast = None    # the importer's step size (unsnapped) that snaps to _h_ok

    # ------------------------------------------------------------------ setup
    def _params(self) -> ControllerParams:
        try:
            geom = Geometry(L0=self.model_L0, L1=self.model_L1, L4=self.model_L4,
                            L9=self.model_L9, psi=self.model_psi, L10=self.model_L10)
        except ValueError as e:
            raise ModelError(f"controller model geometry: {e}") from None
        # (each parameter's own rule: fmus/controller/parameters.py, checked before setup)
        # BeamData with the given E I: scale E, keep the section
        b = BeamData()
        beam = BeamData(L=self.model_L10, E=self.model_EI / b.I, thickness=b.thickness,
                        width=b.width, mass=b.mass)
        kw = {name: float(getattr(self, name)) for name in (
            "surface_angle", "kp_p", "kd_p", "ki_p", "kp_f", "ki_f", "kd_f", "force_feedforward",
            "force_min", "foreshortening",
            "k_zeta", "d_zeta", "kd_joint", "observer_bandwidth", "tau_max", "int_x_max",
            "int_f_max")}
        try:
            return ControllerParams(geom=geom, beam=beam, Ts=float(self.sample_period),
                                    scheme=str(self.scheme), zeta_ref=(
                                        float("nan") if self.hold_initial_zeta
                                        else float(self.zeta_ref)), **kw)
        except ValueError as e:
            raise ModelError(str(e)) from None

    def _profiles(self):
        try:
            if self.x_waypoints.strip():
                t, v = parse_waypoints(self.x_waypoints, "parameter x_waypoints")
                xp = Profile(t, v, "quintic")
            else:
                xp = default_position_profile(self.x_start, self.stroke, self.duration)
            if self.force_waypoints.strip():
                t, v = parse_waypoints(self.force_waypoints, "parameter force_waypoints")
                fp = Profile(t, v, "linear")
            else:
                fp = default_force_profile(self.force_max, self.duration,
                                           self.force_start_fraction, int(self.force_levels),
                                           self.force_ramp_time)
        except ValueError as e:
            raise ModelError(str(e)) from None
        return xp, fp

    # the tip deflection the desired force may cause, as a fraction of the beam's length
    # (Task: "beam deflection under 20 % of its length", Section 4); far past it (this many
    # times) the force is refused, not warned about
    DEFLECTION_LIMIT = 0.2
    REFUSE_FACTOR = 10.0

    def _check_force_profile(self, fp, params) -> None:
        """A desired force the beam cannot carry, or a negative one, is physically meaningless:
        a warning naming the limit, or a ModelError when far past it or negative."""
        source = ("force_waypoints" if self.force_waypoints.strip() else "force_max")
        low, peak = min(fp.values), max(max(fp.values), params.force_min)
        if low < 0.0:
            raise ModelError(f"parameter {source}: a desired normal force of {low!r} N is "
                             f"negative; the tool presses on the surface (>= 0 N)")
        L, EI = params.beam.L, params.beam.E * params.beam.I
        limit = self.DEFLECTION_LIMIT * L * 3.0 * EI / L ** 3
        # (no percent sign: importers format FMU log messages as printf formats)
        what = (f"the beam's deflection limit: {limit:.3g} N bends the tip by "
                f"{self.DEFLECTION_LIMIT:g} x its {L:g} m length (tip stiffness 3 EI / L^3 "
                f"with the controller's model_EI = {EI:.4g} N.m2)")
        if peak > self.REFUSE_FACTOR * limit:
            raise ModelError(f"parameter {source}: the desired normal force of {peak:.4g} N is "
                             f"far past {what}")
        if peak > limit:
            self.log(f"{self.instance_name}: parameter {source}: the desired normal force of "
                     f"{peak:.4g} N exceeds {what}", Fmi2Status.warning)

    def setup(self):
        params = self._params()
        xp, fp = self._profiles()
        if not self.use_external_force_ref:
            self._check_force_profile(fp, params)
        self.law = HybridControlLaw(params, xp, fp)
        self._t_first = None
        self._k = 0
        self._h_ok = None
        self._h_fast = None
        self._inputs_of = self._values_getter([n for n, _ in self._real_inputs],
                                              [g for _, g in self._real_inputs])
        self._readings_first = [n for n, _ in self._real_inputs][:10] == [
            "theta1", "theta2", "theta3", "theta4", "ft_fx", "ft_fy", "ft_fz", "ft_mx",
            "ft_my", "ft_mz"]
        self._readings0 = _READINGS(self)   # start values or the importer's initial exchange
        # a sample's outputs are fmi2GetReal's answer (SlaveBase._outvec) if they have no -0:
        # the C law's (numpy's may)
        self._vec_ok = self.law._c_sample is not None
        # outputs valid at the initial exchange: references at t = 0, estimates from the
        # current inputs, zero torque (the first sample computes the first torques)
        x_d, _, F_d = self.law.references(0.0, self._x_ref_in(), self._f_ref_in())
        self.x_des, self.force_des = x_d, F_d
        try:
            k = self.law.estimate(self._theta_in(), self._ft_in())
        except Exception:  # noqa: BLE001 - start values may be any pose; estimates stay 0
            k = None
        if k is not None and all(map(math.isfinite, k.T)):
            (tx, ty), (nx, ny) = self.law.p.tangent, self.law.p.normal
            self.x_est = float(tx * k.T[0] + ty * k.T[1])
            self.normal_position_est = float(nx * k.T[0] + ny * k.T[1])
            self.force_est = float(k.F_n)
            self.deflection_est = float(k.delta1)
            self.chord_angle_est = float(k.v)
            self.zeta_est = float(k.zeta)
        for i in range(4):
            setattr(self, f"tau{i + 1}", 0.0)

    # ------------------------------------------------------------------ inputs
    def _theta_in(self):
        return (self.theta1, self.theta2, self.theta3, self.theta4)

    def _ft_in(self):
        return (self.ft_fx, self.ft_fy, self.ft_fz, self.ft_mx, self.ft_my, self.ft_mz)

    def _x_ref_in(self):
        return self.x_ref if self.use_external_x_ref else None

    def _f_ref_in(self):
        return self.force_ref if self.use_external_force_ref else None

    # ------------------------------------------------------------------ step
    # a step is a whole multiple of the sample period to this relative tolerance (the
    # picosecond snapping of snapped_step leaves 1e-12 s at most); a divisor to 1e-6
    # (sample_period / 3 snapped to a picosecond is 1.5e-7 relative off)
    MULTIPLE_RTOL = 1e-9
    DIVISOR_RTOL = 1e-6

    def _check_step_size(self, h):
        Ts = self.law.p.Ts
        if not (h > 0.0):
            raise ModelError(f"communication step size h = {h!r} s must be > 0")
        multiple, divisor = h / Ts, Ts / h
        if multiple > 0.75:  # (h = Ts / 2 is a divisor)
            k = round(multiple)
            ok = k >= 1 and abs(multiple - k) <= self.MULTIPLE_RTOL * multiple
        else:
            k = round(divisor) if math.isfinite(divisor) else 0
            ok = k >= 2 and abs(divisor - k) <= self.DIVISOR_RTOL * divisor
        if not ok:
            raise ModelError(step_size_message(h, Ts))
        if multiple > MAX_SAMPLES_PER_STEP:  # a step of 1e300 s would sample for ever
            raise ModelError(f"communication step size h = {h!r} s is more than "
                             f"{MAX_SAMPLES_PER_STEP} sample periods")
        self._h_ok = h

    def do_step(self, current_time, step_size):
        # The hot path: SlaveBase.do_step and step() inlined for a step size already checked
        # (the same unsnapped value as the last good step), after the first step, with
        # finite inputs. Anything else (the first step, a new step size, a non-finite input,
        # a call out of sequence) is taken by SlaveBase.do_step, which names what was wrong.
        # The samples, their errors and the outputs written are step()'s and _sample()'s.
        if not (self.FAST_STEP and self._stepping and step_size == self._h_fast
                and current_time + step_size < math.inf and self._t_first is not None):
            ok = super().do_step(current_time, step_size)
            if ok and self._stepping and self._readings_first:
                self._h_fast = step_size  # snapped to _h_ok, which step() found good
            return ok
        vals = self._inputs_of(self)
        if not math.isfinite(sum(vals)):  # (a number that is not a float too)
            return super().do_step(current_time, step_size)
        h, law = self._h_ok, self.law
        Ts = law.p.Ts
        vec = self._outvec  # held between samples
        y = None
        end = current_time + h - 0.5 * min(h, Ts)
        t_first, k = self._t_first, self._k
        t_sample = t_first + k * Ts
        if t_sample <= end:
            readings = vals[:10]
            x_ref = vals[10] if self.use_external_x_ref else None
            f_ref = vals[11] if self.use_external_force_ref else None
            sample = law.sample_values
            try:
                while t_sample <= end:
                    try:
                        out = sample(t_sample, readings, x_ref, f_ref)
                    except ValueError as e:
                        raise ModelError(f"sample at t = {t_sample:.6g} s: {e}") from None
                    k += 1
                    self._k = k
                    self._y = y = list(_IN_OUTPUT_ORDER(out))
                    self.saturated = out[15] != 0.0
                    t_sample = t_first + k * Ts
            except Exception as exc:  # noqa: BLE001 - nothing may reach pythonfmu
                self._fail(f"step at t={current_time:.6g} s", exc)
                self._restore_outputs()
                return False
            vec = y if self._vec_ok else None
        return self._fast_step_done(current_time, self._y, vec)

    def step(self, t, h):
        if h != self._h_ok:
            self._check_step_size(h)
        readings = _READINGS(self)  # held over the step's samples
        if self._t_first is None:
            self._t_first = t
            if not any(readings[:4]):
                # All four joint angles exactly 0.0 are no pose of the manipulator but an
                # importer without an initial exchange (FMPy's SSP runner starts every
                # connector at 0.0 and exchanges only after the first step): the first
                # step's samples take the readings of the initialisation instead.
                readings = self._readings0
        Ts = self.law.p.Ts
        # the samples that fall in [t, t + h), to half the shorter of h and Ts: one for
        # h = Ts, k for h = k Ts (inputs held), one in k steps for h = Ts / k
        end = t + h - 0.5 * min(h, Ts)
        while True:
            t_sample = self._t_first + self._k * Ts
            if t_sample > end:
                return  # between samples: outputs held
            self._sample(t_sample, readings)

    def _sample(self, t_sample, readings):
        try:
            # the sample's time from the controller's own clock, not the importer's t: masters
            # count time differently (libcosim in integer nanoseconds, cosim as start + k h),
            # and the trajectories must not differ by their rounding between importers
            out = self.law.sample_values(
                t_sample, readings, self.x_ref if self.use_external_x_ref else None,
                self.force_ref if self.use_external_force_ref else None)
        except ValueError as e:
            raise ModelError(f"sample at t = {t_sample:.6g} s: {e}") from None
        self._k += 1
        self._y = list(_IN_OUTPUT_ORDER(out))  # tau1..tau4 and the estimates
        self.saturated = out[15] != 0.0

    # ------------------------------------------------------------------ FMU state
    def get_internal_state(self):
        return {"law": self.law.get_state() if self.law is not None else None,
                "t_first": self._t_first, "k": self._k, "readings0": self._readings0}

    def set_internal_state(self, d):
        if d["law"] is not None and self.law is not None:
            self.law.set_state(d["law"])
        self._t_first = d["t_first"]
        self._k = d["k"]
        self._readings0 = d.get("readings0", self._readings0)
