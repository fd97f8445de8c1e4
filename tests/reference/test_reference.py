"""The monolithic reference (cosim/reference/model.py), without built FMUs.

Its right-hand side is the plant's continuous model with the environment's exact law; its
Jacobian captures the stiff parts; its outputs are the plant FMU's output code applied to the
exact state; it converges with its tolerance; the controller is sampled and held as in the
co-simulation; scenarios it cannot run are refused with a message naming the instance.
Runs are short (0.05-0.3 s): each property shows in the first milliseconds of contact.
"""
import dataclasses

import numpy as np
import pytest

from cosim.formats import scenario as S
from cosim.reference.model import Reference, ReferenceError, SolverOptions, run_reference
from fmus.environment import contact as ct
from fmus.plant import dynamics as dyn
from fmus.plant.fpm_plant_slave import FlexibleManipulator


def _short(name="rigid-30s", stop=0.1, **params):
    sc = S.resolve(name).with_simulation(stop=stop)
    sc = dataclasses.replace(sc, metrics=dataclasses.replace(sc.metrics, window=None))
    return sc.with_parameters(params) if params else sc


@pytest.fixture(scope="module")
def built():
    ref = Reference(_short())
    ref._build()
    return ref


def _pressed_state(ref, depth=2e-6, seed=4):
    """A closure-consistent state with the tip `depth` below the rigid surface, sliding."""
    m = ref.model
    rng = np.random.default_rng(seed)
    q, _ = dyn.initial_state(m)
    q = q.copy()
    q[4:] += rng.normal(scale=1e-3, size=m.n_s)
    qd = rng.normal(scale=0.05, size=m.n)
    q, qd = dyn.project(m, q, qd)
    # lower the tip onto the surface with the arm: move along the tip's y Jacobian
    for _ in range(20):
        es = dyn.end_state(m, q, qd)
        rep = ct.evaluate(ref.env_params, ref.env_state, *es.tip, *es.v_tip)
        err = (rep.gap if not rep.in_contact else -rep.penetration) + depth
        J = dyn.terms(m, q, qd).J_tip[1]
        q = q - J * err / float(J @ J)
        q, qd = dyn.project(m, q, qd)
    for _ in range(5):  # sliding along the surface, not leaving it
        Jy = dyn.terms(m, q, qd).J_tip[1]
        q, qd = dyn.project(m, q, qd - Jy * float(Jy @ qd) / float(Jy @ Jy))
    es = dyn.end_state(m, q, qd)
    assert ct.evaluate(ref.env_params, ref.env_state, *es.tip, *es.v_tip).penetration == \
        pytest.approx(depth, rel=1e-3)
    return q, qd


def test_right_hand_side_is_the_plants_state_derivative_with_the_exact_law(built):
    ref = built
    q, qd = _pressed_state(ref)
    d = ref.dynamics
    d.tau = np.array([0.02, -0.01, 0.015, 0.005])

    def tip_force(t, r, v):
        fx, fy, _, _ = ct.contact_wrench(ref.env_params, ref.env_state, r, v)
        return np.array((fx, fy))

    x = np.concatenate((q, qd))
    expected = dyn.state_derivative(ref.model, 0.0, x, d.tau, tip_force)
    got = d.rhs(0.0, x)
    assert np.abs(got - expected).max() <= 1e-10 * np.abs(expected).max()
    # the contact is really on: the force is a large part of the tip's acceleration
    f_tip = d.accelerations(q, qd)[1]
    assert f_tip[1] > 0.1


def test_structured_jacobian_has_the_stiff_eigenvalues_of_the_full_one(built):
    # the implicit solvers need the fast modes right (contact, beam), not the slow terms
    ref = built
    q, qd = _pressed_state(ref)
    d = ref.dynamics
    x = np.concatenate((q, qd))
    J = d.jacobian(0.0, x)
    eps = np.maximum(1e-7 * np.abs(x), 1e-9)
    J_fd = np.column_stack([(d.rhs(0, x + e) - d.rhs(0, x - e)) / (2 * h)
                            for e, h in zip(np.diag(eps), eps)])
    lam = np.sort_complex(np.linalg.eigvals(J))
    lam_fd = np.sort_complex(np.linalg.eigvals(J_fd))
    fast, fast_fd = lam[np.abs(lam) > 1e3], lam_fd[np.abs(lam_fd) > 1e3]
    assert fast.size == fast_fd.size >= 3
    assert np.abs(np.abs(fast) / np.abs(fast_fd) - 1.0).max() < 0.02
    # the contact pole of a critically damped 1e5 N/m surface on the tip's effective mass
    assert np.abs(fast_fd).max() > 1e4


def test_outputs_at_the_start_are_the_plant_fmus():
    ref = Reference(_short())
    ref._build()
    slave = FlexibleManipulator(instance_name="plant")
    slave.exit_initialization_mode()
    out = ref._plant_outputs()
    for name, value in slave.plant.outputs.items():
        assert out[name] == pytest.approx(value, abs=1e-9), name


def test_reference_converges_with_its_tolerance():
    # the default tolerance against a 100 times tighter one, over the first contact
    sc = _short(stop=0.1, **{"plant.encoder_ppr": 0})
    a = run_reference(sc)
    b = run_reference(sc, SolverOptions("LSODA", 1e-8, 1e-11))
    assert a.completed and b.completed
    f = "environment.force_normal"
    assert np.max(b.column(f)) > 1e-3                    # in contact
    assert np.abs(a.column("plant.tip_x") - b.column("plant.tip_x")).max() < 1e-9
    assert np.abs(a.column(f) - b.column(f)).max() < 1e-6
    assert np.abs(a.column("plant.closure_error")).max() < 1e-12   # projected every step


def test_controller_is_sampled_and_held():
    # master step 1 ms, controller period 2 ms: the torques change every other step only
    sc = _short(stop=0.03).with_simulation(step=0.001)
    r = run_reference(sc)
    assert r.completed, r.error
    tau = r.column("controller.tau1")
    changes = np.flatnonzero(np.diff(tau) != 0.0) + 1
    assert changes.size > 5
    assert np.all(changes % 2 == changes[0] % 2)


def test_stepping_order_decides_what_the_controller_reads():
    # the master's Gauss-Seidel order plant -> controller -> environment: the controller's
    # sample labelled t_k reads the plant at t_k+1 and acts from t_k+1 on; with the
    # controller first it acts from t_k. From rest the first is the second one step later.
    sc = _short(stop=0.01)
    a = Reference(sc)
    assert a.order == ["plant", "controller", "environment"]
    ra = a.run()
    rb = Reference(sc, order=["controller", "plant", "environment"]).run()
    assert ra.completed and rb.completed
    xa, xb = ra.column("plant.tip_x"), rb.column("plant.tip_x")
    assert abs(xa[1] - xa[0]) < 1e-15                      # no torque over the first step
    assert np.abs(xa[1:] - xb[:-1]).max() < 1e-9           # the same run, one step later
    assert np.abs(xa - xb).max() > 1e-7


def test_foreign_and_rewired_scenarios_are_refused(tmp_path):
    sc = _short()
    foreign = sc.with_fmu("environment", str(tmp_path / "Other.fmu"))
    with pytest.raises(S.ScenarioError, match="environment"):
        Reference(foreign)
    rewired = dataclasses.replace(sc, instances=tuple(
        dataclasses.replace(i, inputs=(("cutting_force", 0.0),)) if i.name == "plant" else i
        for i in sc.instances))
    with pytest.raises(ReferenceError, match="plant.inputs"):
        Reference(rewired)
    bad = sc.with_parameters({"plant.n_ss": 3})
    with pytest.raises(S.ScenarioError, match="n_ss"):
        Reference(bad).run()
