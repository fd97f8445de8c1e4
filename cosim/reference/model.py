"""The monolithic reference (docs/fidelity.md): the scenario as ONE simulation, with no coupling error.

A co-simulation exchanges values between its FMUs at communication points; what it gets
wrong because of that is its coupling error. The yardstick is the same model code run in one
process with nothing exchanged (docs/fidelity.md):

- the **plant**'s continuous model, ``fmus.plant.dynamics`` (Lagrange's equations of the
  closed chain with the corrected Eq. 17), integrated by ``scipy.integrate.solve_ivp`` at a
  tight tolerance between controller samples, with the **environment's exact nonlinear
  contact law** (``fmus.environment.contact.contact_wrench``) evaluated at every evaluation
  of the right-hand side: no local linearisation, no frozen terms, no substeps;
- the **controller**, the HybridController slave itself run in this process: it samples
  every ``sample_period`` (2 ms) and its torques are held in between (zero-order hold), as
  on the real digital controller. It reads the plant's sensors at the sample instants,
  computed by the plant's own output code (``fmus.plant.model.Plant``: encoder counts, the
  F/T wrench of the beam on the coupler with the beam's inertia) from the exact state, the
  exact acceleration and the exact contact force;
- the closed chain is projected back onto its closure (``dynamics.project``) at every
  communication point, as the plant FMU does;
- the **environment**'s state (the groove a blade cuts) is advanced once per communication
  step over the tip's motion (``contact.advance_state``), as the environment FMU does.

Parameters come from the same scenario (the same TOML, overrides and ``--environment``
swaps): every instance is instantiated as its project slave class in this process, its
parameters are set through its FMI variables and its ``setup()`` builds the model, so the
reference cannot read a parameter differently from the FMU. The communication grid and
the stepping order (which instance sees whose newest outputs) are the master's: with the
default Gauss-Seidel order plant -> controller -> environment, the controller's sample at
t_k reads the plant at t_{k+1} and its torques act from t_{k+1} on, exactly as in the
co-simulation. The reference is therefore the co-simulation with its coupling (and the
plant's own integrator) replaced by exact integration, and nothing else.

Cost. The right-hand side reuses the plant's terms (``dynamics.terms``: mass matrix,
velocity products, closure and tip Jacobians in closed form) and solves the constrained
equations with one LAPACK call: about 60 us. The problem is stiff: the critically damped
contact on the beam tip's small effective mass has a pole near -c/m_eff (-6e4 1/s at
1e5 N/m, -2e5 1/s at 1e6 N/m), so explicit methods (RK45, DOP853) are held to steps of
tens of microseconds (RK45: 260 evaluations per 2 ms step in contact at 1e5 N/m). LSODA
(Adams/BDF switching) restarts at every controller sample, where the torques jump: ~170
evaluations per step when it differences the Jacobian itself, ~80 with the structured
Jacobian below (stiff parts exact: springs, damping, contact law by finite differences of
the law alone), 40-170 over the sweep 1e2 .. 1e6 N/m. BDF costs as much; scipy's Radau stalls
on the kink of the unilateral law (seconds per step at the first touch). Events at contact
onset were not needed: the default tolerance rtol = 1e-6, atol = 1e-9 (rad, rad/s) puts the
reference's own error over the first touch at 1e-5 um and 2e-5 mN against DOP853 at
rtol = 1e-11, three orders below the bounds it judges (0.05 mm, 1 % of the peak
desired force). A 30 s run is about 1.2 million evaluations, 110 s.

Use::

    from cosim.reference.model import run_reference
    result = run_reference(scenario)       # a cosim.engine.result.RunResult, names 'plant.tip_x', ...
"""
from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg.lapack import dposv

from cosim.formats.scenario import Scenario, ScenarioError

__all__ = ["ReferenceError", "SolverOptions", "Reference", "run_reference", "ROLE_OF_MODEL",
           "METHODS"]

#: model identifier -> role in the reference
ROLE_OF_MODEL = {
    "FlexibleManipulator": "plant",
    "HybridController": "controller",
    "RigidEnvironment": "environment",
    "DeformableEnvironment": "environment",
    "NonuniformEnvironment": "environment",
}
METHODS = ("LSODA", "BDF", "Radau", "RK45", "DOP853")
_FT = ("ft_fx", "ft_fy", "ft_fz", "ft_mx", "ft_my", "ft_mz")
_THETA = ("theta1", "theta2", "theta3", "theta4")
_TAU = ("tau1", "tau2", "tau3", "tau4")
# environment outputs recorded (ContactReport fields, port names)
_ENV_OUT = ("gap", "normal_x", "normal_y", "stiffness", "damping", "friction_coefficient",
            "cutting_force", "force_x", "force_y", "force_normal", "in_contact", "penetration",
            "force_tangential", "surface_position", "groove_depth")


class ReferenceError(ScenarioError):
    """A scenario the reference cannot run (a foreign FMU, a rewired coupling, ...)."""


@dataclass(frozen=True)
class SolverOptions:
    """solve_ivp settings of the reference. method: one of METHODS; rtol [1]; atol on the
    state [rad, rad/s]; jacobian: give the implicit methods the structured Jacobian
    (:meth:`_Dynamics.jacobian`) instead of letting them difference the whole system."""

    method: str = "LSODA"
    rtol: float = 1e-6
    atol: float = 1e-9
    jacobian: bool = True

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"reference solver method {self.method!r} is not one of {METHODS}")
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"reference solver {name} = {v!r} must be a positive number")


# ---------------------------------------------------------------------------- the slaves
def _slave_class(model_identifier: str):
    """The project's slave class of a model identifier (imported from fmus/, in process)."""
    from cosim.builders.pyfmu import SLAVES
    module = "fmus." + SLAVES[model_identifier][:-3].replace("/", ".")
    return getattr(importlib.import_module(module), model_identifier)


def _model_identifier(sc: Scenario, inst) -> str:
    """The model identifier of an instance: its project name, or read from a .fmu file."""
    if not inst.is_path:
        return inst.fmu
    from pathlib import Path

    from fmpy import read_model_description
    p = Path(inst.fmu).expanduser()
    if not p.is_absolute() and sc.source is not None:
        p = sc.source.parent / p
    try:
        md = read_model_description(str(p))
    except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions on bad files
        raise sc.error(f"fmus.{inst.name}.fmu", f"cannot read {p}: {exc}") from None
    return md.coSimulation.modelIdentifier if md.coSimulation else ""


def _instantiate(sc: Scenario, inst, ident: str):
    """The slave of `inst` in this process with the scenario's parameters set through its
    FMI variables (the FMU's own type conversion and checks)."""
    slave = _slave_class(ident)(instance_name=inst.name)
    by_name = {v.name: v for v in slave.vars.values()}
    for pname, value in inst.parameters:
        where = f"fmus.{inst.name}.parameters.{pname}"
        var = by_name.get(pname)
        if var is None or var.causality.name != "parameter":
            raise sc.error(where, f"{ident} has no parameter {pname!r}")
        try:
            var.setter(value)
        except (TypeError, ValueError) as exc:
            raise sc.error(where, f"{inst.name}.{pname} = {value!r}: {exc}") from None
    return slave


def _exit_init(sc: Scenario, name: str, slave) -> None:
    slave.exit_initialization_mode()
    if slave._error is not None:
        raise sc.error(f"fmus.{name}.parameters", slave._error)


def _slave_failure(name: str, slave, t: float) -> str:
    msgs = [getattr(m, "msg", str(m)) for m in getattr(slave, "log_queue", [])][-3:]
    return f"{name}: do_step at t = {t:.6g} s failed: " + ("; ".join(msgs) or "no message")


# ---------------------------------------------------------------------------- dynamics
class _Dynamics:
    """The plant's equations with the environment's exact law: right-hand side, structured
    Jacobian and the accelerations the sensors need. ``tau`` (4,) is held by the caller."""

    def __init__(self, model, env_params, env_state):
        from fmus.environment.contact import contact_wrench, evaluate
        from fmus.plant import dynamics as dyn
        self.dyn = dyn
        self.model = model
        self.env_params = env_params
        self.env_state = env_state
        self.wrench = contact_wrench
        self.evaluate = evaluate
        self.n = n = model.n
        self.nfev = 0
        self.njev = 0
        p = model.params
        self.hold = p.hold_arm
        self._jf = (p.joint_viscous, p.joint_coulomb, p.joint_friction_velocity)
        self._tau_max = p.tau_max
        self._Kb, self._Db = model.K, model.D
        # the linear stiff parts, for the Jacobian: springs, structural damping
        self._K = np.zeros(n)
        self._K[4:] = model.K
        self._D = np.zeros(n)
        self._D[4:] = model.D
        self._B = np.empty((n, 2), order="F")  # [Q a], overwritten by the solve
        self.tau = np.zeros(4)

    @property
    def tau(self):
        return self._tau

    @tau.setter
    def tau(self, value):
        """Motor torques held over the interval [N.m] (saturated once here, as the plant's
        generalised forces do at every evaluation)."""
        self._tau = np.asarray(value, dtype=float)
        self._tau_sat = np.clip(self._tau, -self._tau_max, self._tau_max)

    def contact(self, tip, v_tip) -> np.ndarray:
        fx, fy, _, _ = self.wrench(self.env_params, self.env_state, (float(tip[0]), float(tip[1])),
                                   (float(v_tip[0]), float(v_tip[1])))
        return np.array((fx, fy))

    def accelerations(self, q, qd):
        """(qdd, f_tip, terms) at (q, qd) with the held torques: dynamics.accelerations with
        the environment's exact contact force, one evaluation of the plant's terms.

        The generalised forces are dynamics.generalised_forces written out on preallocated
        arrays (saturated torques minus joint friction, beam springs and damping, J^T f);
        tests/reference/test_reference.py holds the whole right-hand side to
        dynamics.state_derivative."""
        tm = self.dyn.terms(self.model, q, qd)
        J = tm.J_tip
        tip_x, tip_y = tm.tip.tolist()
        vx, vy = (J @ qd).tolist()
        r = self.evaluate(self.env_params, self.env_state, tip_x, tip_y, vx, vy)
        fx, fy = r.force_x, r.force_y
        B = self._B
        Q = B[:, 0]
        np.multiply(J[0], fx, out=Q)
        Q += J[1] * fy
        Q -= tm.h
        bv, tc, wr = self._jf
        w = qd[:4]
        Q[:4] += self._tau_sat - bv * w - tc * np.tanh(w / wr)
        Q[4:] -= self._Kb * q[4:] + self._Db * qd[4:]
        f_tip = np.array((fx, fy))
        if self.hold:
            qdd = np.zeros(self.n)
            qdd[4:] = np.linalg.solve(tm.M[4:, 4:], Q[4:])
            return qdd, f_tip, tm
        # M [x1 x2] = [Q a] in one Cholesky call (tm.M is overwritten by its factor);
        # lambda_ = Eq. 17 corrected (dynamics.py)
        a = tm.a
        B[:, 1] = a
        _, X, info = dposv(tm.M, B, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise FloatingPointError(f"mass matrix not positive definite (LAPACK info {info})")
        x0, x1 = X[:, 0], X[:, 1]
        lambda_ = (float(a @ x0) + tm.adot_qd) / float(a @ x1)
        return x0 - lambda_ * x1, f_tip, tm

    def rhs(self, t, x):
        self.nfev += 1
        n = self.n
        qdd, _, _ = self.accelerations(x[:n], x[n:])
        return np.concatenate((x[n:], qdd))

    def jacobian(self, t, x):
        """d rhs / dx with the stiff parts exact and the slow ones left out.

        [[0, I], [W (-K + J^T F_r J), W (-D - B_f + J^T F_v J)]]: W the closure-constrained
        inverse mass M^-1 - M^-1 a (a^T M^-1 a)^-1 a^T M^-1, K, D the beam's springs and
        structural damping, B_f the slope of the joint friction, F_r, F_v (2 x 2) the
        derivatives of the environment's contact force with respect to tip position and
        velocity (central differences of the law alone: any environment). Velocity products
        and the configuration dependence of M are slow and omitted; Newton converges on
        them."""
        self.njev += 1
        n = self.n
        q, qd = x[:n], x[n:]
        tm = self.dyn.terms(self.model, q, qd)
        J = tm.J_tip
        tip, v = tm.tip, J @ qd
        Fr = np.empty((2, 2))
        Fv = np.empty((2, 2))
        for i in range(2):
            e = np.zeros(2)
            dr = 1e-9
            e[i] = dr
            Fr[:, i] = (self.contact(tip + e, v) - self.contact(tip - e, v)) / (2 * dr)
            dv = 1e-7
            e[i] = dv
            Fv[:, i] = (self.contact(tip, v + e) - self.contact(tip, v - e)) / (2 * dv)
        bv, tc, wr = self._jf
        w = qd[:4] / wr
        Bf = np.zeros(n)
        Bf[:4] = bv + tc * (1.0 - np.tanh(w) ** 2) / wr
        Aq = J.T @ Fr @ J
        Aq[np.diag_indices(n)] -= self._K
        Av = J.T @ Fv @ J
        Av[np.diag_indices(n)] -= self._D + Bf
        Minv = np.linalg.inv(tm.M)
        if self.hold:
            W = np.zeros((n, n))
            W[4:, 4:] = np.linalg.inv(tm.M[4:, 4:])
        else:
            Ma = Minv @ tm.a
            W = Minv - np.outer(Ma, Ma) / float(tm.a @ Ma)
        out = np.zeros((2 * n, 2 * n))
        out[:n, n:] = np.eye(n)
        out[n:, :n] = W @ Aq
        out[n:, n:] = W @ Av
        return out


# ---------------------------------------------------------------------------- the reference
class Reference:
    """The scenario's model code in one process (module docstring). :meth:`run` -> RunResult.

    order: the stepping order of the instances (default: the master's rule, declaration order
    with each direct-feedthrough instance after the instances feeding it).
    algorithm: the master's exchange, which sets what each instance sees (default: the
    scenario's). "gauss-seidel": each instance sees the newest outputs of those stepped
    before it (the controller samples the plant at t_k+1). "jacobi": every instance sees the
    outputs of the communication point t_k only: the controller samples the plant at t_k
    and its torques act one step later, and the environment's groove and outputs follow the
    tip at t_k, as in any Jacobi importer. That delay belongs to the system the master
    runs, not to its coupling error, so the reference has it too.
    """

    def __init__(self, scenario: Scenario, options: Optional[SolverOptions] = None,
                 order: Optional[Sequence[str]] = None, algorithm: Optional[str] = None):
        self.scenario = sc = scenario
        self.options = options or SolverOptions()
        self.algorithm = algorithm or sc.simulation.algorithm
        if self.algorithm not in ("gauss-seidel", "jacobi"):
            raise ReferenceError(f"{sc.where}: simulation.algorithm: the reference knows "
                                 f"'gauss-seidel' and 'jacobi', not {self.algorithm!r}")
        roles: Dict[str, str] = {}
        idents: Dict[str, str] = {}
        for inst in sc.instances:
            ident = _model_identifier(sc, inst)
            role = ROLE_OF_MODEL.get(ident)
            if role is None:
                raise ReferenceError(
                    f"{sc.where}: fmus.{inst.name}.fmu: the reference runs the project's model "
                    f"code in one process; {inst.fmu!r} (model {ident or 'unknown'}) is not a "
                    f"project FMU ({', '.join(ROLE_OF_MODEL)})")
            if role in roles.values():
                other = next(k for k, v in roles.items() if v == role)
                raise ReferenceError(f"{sc.where}: fmus.{inst.name}: the reference needs exactly "
                                     f"one {role}; {other} is one already")
            roles[inst.name] = role
            idents[inst.name] = ident
        missing = {"plant", "controller", "environment"} - set(roles.values())
        if missing:
            raise ReferenceError(f"{sc.where}: fmus: the reference needs a plant, a controller "
                                 f"and an environment; no {', '.join(sorted(missing))}")
        self.name_of = {r: n for n, r in roles.items()}
        for inst in sc.instances:
            if inst.inputs:
                raise ReferenceError(f"{sc.where}: fmus.{inst.name}.inputs: constant inputs "
                                     "rewire the port contract; the reference couples the "
                                     "instances by the contract alone")
        for target, source in sc.connections:
            t_inst, _, t_var = target.partition(".")
            s_inst, _, s_var = source.partition(".")
            if t_var != s_var or not auto_source_ok(roles.get(t_inst), roles.get(s_inst)):
                raise ReferenceError(f"{sc.where}: connections.{target}: the reference couples "
                                     "the instances by the port contract alone (same-name "
                                     f"outputs), not {source} -> {target}")
        if not sc.auto_connect:
            raise ReferenceError(f"{sc.where}: auto_connect: the reference couples the "
                                 "instances by the port contract (auto_connect = true)")
        self.idents = idents
        self.order = list(order) if order is not None else self._default_order(roles)
        if sorted(self.order) != sorted(roles):
            raise ReferenceError(f"{sc.where}: stepping order {self.order} does not name the "
                                 f"instances {sorted(roles)}")

    def _default_order(self, roles: Dict[str, str]) -> List[str]:
        # the master's rule (cosim.engine.system.stepping_order) on the contract's topology: the
        # environments' outputs depend directly on their inputs (the plant's tip)
        names = [i.name for i in self.scenario.instances]
        feeds = {"plant": set(), "controller": set(), "environment": {"plant"}}
        order, remaining = [], list(names)
        while remaining:
            ready = [n for n in remaining
                     if not any(self.name_of[r] in remaining for r in feeds[roles[n]])]
            order.append(ready[0])
            remaining.remove(ready[0])
        return order

    # ------------------------------------------------------------------ set-up
    def _build(self):
        from fmus.plant.model import Plant
        sc = self.scenario
        insts = {i.name: i for i in sc.instances}
        pn, cn, en = (self.name_of[r] for r in ("plant", "controller", "environment"))
        sim = sc.simulation
        slaves = {}
        for n in self.order:
            slaves[n] = _instantiate(sc, insts[n], self.idents[n])
            slaves[n].setup_experiment(sim.start, sim.stop, None)
        # initialisation in stepping order, each slave seeing the outputs known so far (the
        # master's sequence): the plant's initial pose, then the controller and environment
        plant_slave = slaves[pn]
        _exit_init(sc, pn, plant_slave)
        params = plant_slave.plant.params
        # the reference's own plant object: its output code (encoders, F/T sensor, energy)
        # is applied to the exact state at every communication point (numpy path: the
        # outputs are computed from the state this module sets)
        self.plant = Plant(params, c_step=False)
        self.model = self.plant.model
        out = self.plant.outputs
        ctrl = slaves[cn]
        env = slaves[en]
        for name in _THETA + _FT:
            setattr(ctrl, name, float(out[name]))
        for name in ("tip_x", "tip_y", "tip_vx", "tip_vy"):
            setattr(env, name, float(out[name]))
        for n in self.order:
            if n != pn:
                _exit_init(sc, n, slaves[n])
        self.controller, self.environment, self.plant_slave = ctrl, env, plant_slave
        self.env_params, self.env_state = env._params, env._state
        self.dynamics = _Dynamics(self.model, self.env_params, self.env_state)
        st = self.plant.state
        self.q, self.qd = st.q.copy(), st.qd.copy()

    # ------------------------------------------------------------------ outputs
    def _plant_outputs(self):
        """The plant's outputs at the current exact state (Plant.outputs_at: the same
        encoders and sensor code as the FMU), the contact force and the report."""
        qdd, f_tip, tm = self.dynamics.accelerations(self.q, self.qd)
        return self.plant.outputs_at(self.q, self.qd, qdd, f_tip, tm)

    def _env_report(self, out):
        from fmus.environment.contact import evaluate
        return evaluate(self.env_params, self.env_state, out["tip_x"], out["tip_y"],
                        out["tip_vx"], out["tip_vy"])

    # ------------------------------------------------------------------ run
    def run(self, progress: bool = False):
        """Run to the scenario's stop time; a RunResult (cosim.engine.result) with coupling
        "monolithic". A failure (solver, model error) ends the run with status "failed" and
        the rows up to the last completed step."""
        from fmus.environment.contact import advance_state
        from fmus.plant import dynamics as dyn

        from cosim.engine.result import RunResult
        t_setup = time.perf_counter()
        self._build()
        sc = self.scenario
        sim = sc.simulation
        h, n_steps = sim.step, sim.n_steps
        pn, cn, en = (self.name_of[r] for r in ("plant", "controller", "environment"))
        ctrl_real_out = [v.name for v in self.controller.vars.values()
                         if v.causality.name == "output" and type(v).__name__ == "Real"]
        from fmus.plant.model import OUTPUT_NAMES
        names = ([f"{pn}.{k}" for k in OUTPUT_NAMES] + [f"{cn}.{k}" for k in ctrl_real_out]
                 + [f"{en}.{k}" for k in _ENV_OUT])
        units = ([_unit(self.plant_slave, k) for k in OUTPUT_NAMES]
                 + [_unit(self.controller, k) for k in ctrl_real_out]
                 + [_unit(self.environment, k) for k in _ENV_OUT])
        data = np.full((n_steps + 1, len(names)), np.nan)
        times = sim.start + h * np.arange(n_steps + 1, dtype=float)
        d = self.dynamics
        ctrl = self.controller
        opts = self.options
        jac = d.jacobian if opts.jacobian and opts.method in ("LSODA", "BDF", "Radau") else None
        n = self.model.n

        jacobi = self.algorithm == "jacobi"

        def record(row, env_in):
            out = self.plant.outputs
            rep = self._env_report(env_in)
            data[row, :len(OUTPUT_NAMES)] = [out[k] for k in OUTPUT_NAMES]
            j = len(OUTPUT_NAMES)
            data[row, j:j + len(ctrl_real_out)] = [getattr(ctrl, k) for k in ctrl_real_out]
            j += len(ctrl_real_out)
            data[row, j:] = [float(getattr(rep, k)) for k in _ENV_OUT]

        self._plant_outputs()
        record(0, self.plant.outputs)
        setup_s = time.perf_counter() - t_setup
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_steps, unit="step", leave=False, disable=None,
                       desc=f"{sc.name} (reference)")
        error: Optional[str] = None
        r_last = (self.plant.outputs["tip_x"], self.plant.outputs["tip_y"])
        k_done = 0
        t0 = time.perf_counter()
        try:
            for k in range(n_steps):
                t = sim.start + k * h
                # what the controller and the environment read: the plant's outputs at t_k
                # (Jacobi) or its newest (Gauss-Seidel, the plant stepped before them)
                seen = dict(self.plant.outputs) if jacobi else self.plant.outputs
                tau = np.array([getattr(ctrl, x) for x in _TAU], dtype=float)
                for name in self.order:
                    if name == pn:
                        d.tau = tau if jacobi else \
                            np.array([getattr(ctrl, x) for x in _TAU], dtype=float)
                        x0 = np.concatenate((self.q, self.qd))
                        sol = solve_ivp(d.rhs, (t, t + h), x0, method=opts.method,
                                        rtol=opts.rtol, atol=opts.atol,
                                        **({"jac": jac} if jac is not None else {}))
                        if not sol.success:
                            raise _Failed(f"{pn}: the reference solver ({opts.method}) failed "
                                          f"on [{t:.6g}, {t + h:.6g}] s: {sol.message}")
                        x = sol.y[:, -1]
                        if not np.all(np.isfinite(x)):
                            raise _Failed(f"{pn}: the reference state became non-finite at "
                                          f"t = {t + h:.6g} s")
                        self.q, self.qd = dyn.project(self.model, x[:n], x[n:])
                        self._plant_outputs()
                    elif name == cn:
                        for x_ in _THETA + _FT:
                            setattr(ctrl, x_, float(seen[x_]))
                        ctrl.log_queue.clear()  # its messages of this sample only
                        if not ctrl.do_step(t, h):
                            raise _Failed(_slave_failure(cn, ctrl, t))
                    else:  # the environment: the groove cut by the tip's motion over the step
                        r_now = (seen["tip_x"], seen["tip_y"])
                        advance_state(self.env_params, self.env_state, r_last, r_now)
                        r_last = r_now
                record(k + 1, seen)
                k_done = k + 1
                if bar is not None:
                    bar.update(1)
        except _Failed as exc:
            error = str(exc)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            error = f"{pn}: reference failed at t = {sim.start + k_done * h:.6g} s: {exc}"
        except KeyboardInterrupt:
            error = f"interrupted at t = {sim.start + k_done * h:.6g} s"
        finally:
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - t0
        self.stats = {"rhs_evaluations": d.nfev, "jacobians": d.njev, "steps": k_done,
                      "rhs_per_step": d.nfev / max(k_done, 1), "wall_time_s": wall,
                      "method": opts.method, "rtol": opts.rtol, "atol": opts.atol}
        return RunResult(
            scenario=sc, names=names, units=units, time=times[:k_done + 1].copy(),
            data=data[:k_done + 1].copy(), status="completed" if error is None else "failed",
            error=error, t_end=sim.start + k_done * h, wall_time_s=wall, setup_time_s=setup_s,
            order=list(self.order),
            algorithm=f"solve_ivp {opts.method} rtol {opts.rtol:g}, {self.algorithm} sampling",
            coupling="monolithic")


class _Failed(Exception):
    pass


def auto_source_ok(target_role: Optional[str], source_role: Optional[str]) -> bool:
    """Is source -> target one of the port contract's automatic connections?"""
    return (target_role, source_role) in {("plant", "controller"), ("plant", "environment"),
                                          ("controller", "plant"), ("environment", "plant")}


def _unit(slave, name: str) -> Optional[str]:
    return type(slave).UNITS.get(name)


def run_reference(scenario: Scenario, options: Optional[SolverOptions] = None,
                  order: Optional[Sequence[str]] = None, progress: bool = False,
                  algorithm: Optional[str] = None):
    """Run the monolithic reference of `scenario` (module docstring); a RunResult."""
    return Reference(scenario, options, order, algorithm).run(progress=progress)
