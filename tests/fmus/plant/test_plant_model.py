"""The plant as a sampled system (fmus/plant/model.py, integrator.py): conservation laws,
beam theory on the held arm, stiff contact, sensors, bad input, state save/restore."""
import math

import numpy as np
import pytest
import scipy.linalg as sl

from fmus.common.fmi_slave import ModelError
from fmus.common.geometry import BeamData, Task
from fmus.common.kinematics import closure_error
from fmus.plant import dynamics as dy
from fmus.plant.integrator import ContactLaw, PlantState
from fmus.plant.model import OUTPUT_NAMES, Plant
from fmus.plant.params import PlantParams

H = 0.002
FREE = dict(damping_ratio=0.0, joint_viscous=0.0, joint_coulomb=0.0)
NO_CONTACT = ContactLaw()
BEAM = BeamData()


def free_motion_start(plant, amp=0.02):
    """Arm coasting (joint rates of a few 0.01 rad/s) with the beam deflected in its first
    coupled mode (the chain's free-free elastic mode with the joints free)."""
    m = plant.model
    q, qd = dy.initial_state(m)
    tm = dy.terms(m, q, qd)
    N = sl.null_space(tm.a[None, :])
    _, V = sl.eigh(N.T @ np.diag(m.kvec) @ N, N.T @ tm.M @ N)
    mode = N @ V[:, 3]  # three rigid-body (zero) modes first
    q = q + amp * mode / np.abs(mode[4:]).max()
    qd[:4] = [0.03, -0.02, 0.01, 0.025]
    q, qd = dy.project(m, q, qd)
    plant.state = PlantState(m, q, qd)
    return q, qd


def test_free_motion_10s_closure_and_energy():
    plant = Plant(PlantParams(**FREE))
    q, qd = free_motion_start(plant)
    E0 = dy.energy(plant.model, q, qd)
    worst_closure = 0.0
    energies = []
    for _ in range(5000):
        plant.step(np.zeros(4), NO_CONTACT, H)
        worst_closure = max(worst_closure, abs(plant.outputs["closure_error"]),
                            abs(float(closure_error(plant.model.geom, plant.state.q[:4]))))
        energies.append(plant.outputs["energy"])
    E = np.array(energies)
    assert worst_closure < 1e-9                       # measured ~2e-16 m
    assert np.abs(E / E0 - 1).max() < 1e-4            # measured 1.3e-5 over 10 s
    # the arm really moved and the beam really vibrated
    assert np.abs(plant.state.q[:4] - q[:4]).max() > 0.05
    # the output energy is the model's energy of the state
    assert E[-1] == pytest.approx(dy.energy(plant.model, plant.state.q, plant.state.qd), rel=1e-12)


def test_energy_never_increases_with_damping_and_friction():
    plant = Plant(PlantParams())
    q, qd = free_motion_start(plant)
    E = [dy.energy(plant.model, q, qd)]
    for _ in range(1500):
        plant.step(np.zeros(4), NO_CONTACT, H)
        E.append(plant.outputs["energy"])
    dE = np.diff(E)
    assert dE.max() <= 1e-12 * E[0]
    assert E[-1] < 0.5 * E[0]


def constant_force(plant, F):
    """A constant force F [N] on the tip along the CCW normal of the undeflected beam: a
    contact law with a tiny stiffness k and a deep equivalent gap -F/k (f_n = F - k n.dr)."""
    z = plant.outputs["zeta"]
    k = 1e-9
    return ContactLaw(gap=-F / k, normal_x=-math.sin(z), normal_y=math.cos(z), stiffness=k)


@pytest.mark.parametrize("n_s", [5, 1])
def test_static_tip_force_gives_cantilever_deflection_and_the_sensor_reads_it(n_s):
    plant = Plant(PlantParams(hold_arm=True, damping_ratio=0.7, n_s=n_s))
    T0 = np.array([plant.outputs["tip_x"], plant.outputs["tip_y"]])
    F = 0.01
    law = constant_force(plant, F)
    n = np.array([law.normal_x, law.normal_y])
    for _ in range(1000):
        plant.step(np.zeros(4), law, H)
    o = plant.outputs
    T = np.array([o["tip_x"], o["tip_y"]])
    w = (T - T0) @ n
    assert w == pytest.approx(F * BEAM.L**3 / (3 * BEAM.EI), rel=0.01)   # measured -2e-5, -5e-5
    assert abs(o["tip_vx"]) + abs(o["tip_vy"]) < 1e-7                      # at rest
    # sensor (fmus/plant/sensors.py): y_S is the clockwise normal, so f_y = -F; the moment
    # about x_S = +Z is (T - P) x F = F times the chord projected on the beam axis
    assert o["ft_fy"] == pytest.approx(-F, rel=1e-6)
    assert o["ft_fz"] == pytest.approx(0.0, abs=1e-9)
    assert o["ft_mx"] == pytest.approx(F * BEAM.L, rel=1e-3)
    assert o["ft_fx"] == o["ft_my"] == o["ft_mz"] == 0.0
    # Eq. 27 from the sensor moment: the chord angle v = M_x L / (3 E I) = w / L
    assert o["ft_mx"] * BEAM.L / (3 * BEAM.EI) == pytest.approx(w / BEAM.L, rel=0.01)
    # the plant's own chord angle is that v; the tip rotation is 1.5 v by beam theory (slope
    # F L^2 / (2 EI) against chord F L^2 / (3 EI)), and 2 v with one mid-span spring (Eq. 28)
    v = F * BEAM.L**2 / (3 * BEAM.EI)
    assert o["chord_angle"] == pytest.approx(v, rel=0.01)
    if n_s == 1:
        assert o["beam_deflection"] == pytest.approx(2 * o["chord_angle"], rel=1e-6)
    else:
        assert o["beam_deflection"] == pytest.approx(1.5 * v, rel=0.02)


def test_free_vibration_with_the_arm_held_has_the_euler_bernoulli_frequency():
    plant = Plant(PlantParams(hold_arm=True, damping_ratio=0.0))
    m = plant.model
    q, qd = dy.initial_state(m)
    q[4:] = 0.01 * (BEAM.L - m.layout.x) / m.layout.K * m.layout.K[0] / BEAM.L  # static shape
    plant.state = PlantState(m, q, qd)
    plant._update_outputs()
    z = plant.outputs["zeta"]
    n = np.array([-math.sin(z), math.cos(z)])
    T0 = dy.end_state(m, q - np.concatenate((np.zeros(4), q[4:])), qd).tip
    w = []
    for _ in range(800):
        plant.step(np.zeros(4), NO_CONTACT, H)
        w.append((np.array([plant.outputs["tip_x"], plant.outputs["tip_y"]]) - T0) @ n)
    w = np.array(w)
    t = H * np.arange(1, len(w) + 1)
    up = np.where((w[:-1] < 0) & (w[1:] >= 0))[0]
    t_up = t[up] - w[up] * H / (w[up + 1] - w[up])      # interpolated upward zero crossings
    f = (len(t_up) - 1) / (t_up[-1] - t_up[0])
    f_eb = BEAM.bending_frequency(1) / (2 * math.pi)
    assert len(t_up) >= 9
    assert f == pytest.approx(f_eb, rel=0.01)          # measured +0.4 % (the chain's own)


def pressed_on_surface(stiffness, damping, steps=500, force=0.2, friction=0.2, c_step=None):
    """The tip pressed on the flat surface by a joint PD plus feed-forward J^T F, the
    environment's law recomputed from the tip at every step (as a rigid-environment FMU)."""
    plant = Plant(PlantParams(), c_step=c_step)
    surface_y = Task.default().surface_y
    th0 = plant.state.q[:4].copy()
    tau_ff = dy.terms(plant.model, plant.state.q, plant.state.qd).J_tip[:, :4].T @ [0.0, -force]
    hist = []
    for _ in range(steps):
        o = plant.outputs
        th = np.array([o[f"theta{i}"] for i in range(1, 5)])
        tau = tau_ff - 2.0 * (th - th0) - 0.05 * plant.state.qd[:4]
        law = ContactLaw(gap=o["tip_y"] - surface_y, normal_x=0.0, normal_y=1.0,
                         stiffness=stiffness, damping=damping, friction_coefficient=friction)
        plant.step(tau, law, H)
        hist.append((plant.outputs["contact_force_y"], surface_y - plant.outputs["tip_y"]))
    return plant, np.array(hist)


@pytest.mark.parametrize("k, c", [(1e5, 5.0), (1e6, 0.0), (1e6, 50.0)])
def test_stiff_contact_is_stable_and_penetration_is_force_over_stiffness(k, c):
    plant, hist = pressed_on_surface(k, c)
    f, pen = hist[-100:, 0], hist[-100:, 1]
    assert np.all(np.isfinite(hist))
    assert f.min() > 0.02                                   # pressed, in contact throughout
    assert np.ptp(f) < 0.05 * f.mean()                      # steady, no growing oscillation
    assert np.allclose(pen, f / k, rtol=0.01, atol=1e-10)   # f = k x penetration
    assert abs(plant.outputs["contact_force_x"]) <= 0.2 * f[-1] + 1e-12  # friction bounded by mu f_n


def test_contact_onset_inside_a_step_is_resolved():
    # the beam tip (arm held) swings towards a rigid surface and hits it mid-step: the plant
    # stops it within the step (no penetration growing for a whole 2 ms) and it bounces back
    plant = Plant(PlantParams(hold_arm=True, damping_ratio=0.0))
    m = plant.model
    q, qd = dy.initial_state(m)
    qd[4:] = 0.05 * np.linspace(1.0, 0.2, m.n_s)       # the tip moving transversely
    plant.state = PlantState(m, q, qd)
    plant._update_outputs()
    v = np.array([plant.outputs["tip_vx"], plant.outputs["tip_vy"]])
    nrm = -v / np.linalg.norm(v)                          # surface ahead of the tip
    T0 = np.array([plant.outputs["tip_x"], plant.outputs["tip_y"]])
    speed = float(np.linalg.norm(v))
    gap0 = 3.5 * H * speed                                 # contact 1.75 steps ahead
    pens = []
    for _ in range(6):
        T = np.array([plant.outputs["tip_x"], plant.outputs["tip_y"]])
        gap = gap0 + nrm @ (T - T0)
        plant.step(np.zeros(4), ContactLaw(gap, nrm[0], nrm[1], 1e6, 0.0), H)
        T = np.array([plant.outputs["tip_x"], plant.outputs["tip_y"]])
        pens.append(-(gap0 + nrm @ (T - T0)))
    # without resolution the tip would be ~0.25 H * speed inside after the crossing step
    assert max(pens) < 0.05 * H * speed
    assert np.array([plant.outputs["tip_vx"], plant.outputs["tip_vy"]]) @ nrm > 0  # bounced


def test_encoder_quantisation_and_exact_angles():
    p = Plant(PlantParams())
    qstep = 2 * math.pi / 4096
    for i in range(1, 5):
        th = p.outputs[f"theta{i}"]
        assert th / qstep == pytest.approx(round(th / qstep), abs=1e-9)
        assert abs(th - p.state.q[i - 1]) <= qstep / 2 + 1e-12
    exact = Plant(PlantParams(encoder_ppr=0))
    assert exact.outputs["theta1"] == exact.state.q[0]


def test_sensor_noise_is_seeded_and_off_by_default():
    assert Plant(PlantParams()).outputs["ft_fx"] == 0.0
    a = Plant(PlantParams(noise_force=0.01, noise_moment=0.001, noise_seed=3))
    b = Plant(PlantParams(noise_force=0.01, noise_moment=0.001, noise_seed=3))
    xs = []
    for _ in range(300):
        a.step(np.zeros(4), NO_CONTACT, H)
        b.step(np.zeros(4), NO_CONTACT, H)
        assert a.outputs["ft_fx"] == b.outputs["ft_fx"]
        xs.append(a.outputs["ft_fx"])
    assert np.std(xs) == pytest.approx(0.01, rel=0.2)


@pytest.mark.parametrize("kw, name", [
    (dict(n_s=0), "n_s"), (dict(link_density=-0.3), "link_density"),
    (dict(sensor_mass=0.0), "sensor_mass"), (dict(joint_mass=-1e-3), "joint_mass"),
    (dict(tau_max=float("nan")), "tau_max"), (dict(layout="spline"), "layout"),
])
def test_bad_parameters_raise_model_error_naming_them(kw, name):
    with pytest.raises(ModelError, match=name):
        PlantParams(**kw)


def test_bad_lengths_and_unreachable_pose():
    with pytest.raises(ModelError, match="L1"):
        PlantParams.from_values(L1=0.0)
    with pytest.raises(ModelError, match="beam"):
        PlantParams.from_values(beam_mass=-0.02)
    with pytest.raises(ModelError, match="tip_x0 = 2.0"):
        Plant(PlantParams(tip_x0=2.0))
    with pytest.raises(ModelError, match="unknown"):
        PlantParams.from_values(L11=0.3)


@pytest.mark.parametrize("tau, law, name", [
    ([float("nan"), 0, 0, 0], NO_CONTACT, "tau"),
    ([0, 0, float("inf"), 0], NO_CONTACT, "tau"),
    ([0, 0, 0, 0], ContactLaw(gap=float("nan"), stiffness=1e5), "gap"),
    ([0, 0, 0, 0], ContactLaw(stiffness=float("inf")), "stiffness"),
    ([0, 0, 0, 0], ContactLaw(stiffness=-1.0), "stiffness"),
    ([0, 0, 0, 0], ContactLaw(gap=0.0, normal_x=0.0, normal_y=0.0, stiffness=1e5), "normal"),
])
def test_bad_inputs_raise_model_error(tau, law, name):
    p = Plant()
    with pytest.raises(ModelError, match=name):
        p.step(tau, law, H)


def test_state_round_trip_repeats_the_run_bit_for_bit():
    plant, _ = pressed_on_surface(1e5, 5.0, steps=100)
    p2 = Plant(PlantParams(noise_force=0.01, noise_seed=5))
    for pl in (plant, p2):
        law = ContactLaw(gap=-1e-6, normal_x=0.0, normal_y=1.0, stiffness=1e5, damping=5.0,
                         friction_coefficient=0.2)
        saved = pl.get_state()
        run1 = []
        for _ in range(30):
            pl.step([0.01, -0.02, 0.0, 0.01], law, H)
            run1.append([pl.outputs[k] for k in OUTPUT_NAMES])
        pl.set_state(saved)
        run2 = []
        for _ in range(30):
            pl.step([0.01, -0.02, 0.0, 0.01], law, H)
            run2.append([pl.outputs[k] for k in OUTPUT_NAMES])
        assert run1 == run2


def test_outputs_at_an_exact_state_are_the_plants_own():
    """Plant.outputs_at, the monolithic reference's way in, gives the outputs the plant itself
    gives at that state, on either stepping path, with the encoders quantised or exact."""
    a, _ = pressed_on_surface(1e5, 40.0, steps=200, c_step=False)
    st = a.state
    assert a.outputs["contact_force_y"] > 0.05 and abs(a.outputs["ft_fy"]) > 0.05  # pressed
    for b in (Plant(PlantParams(), c_step=False), Plant(PlantParams())):
        q_array = b.state.q
        out = b.outputs_at(st.q, st.qd, st.qdd, st.f_tip, st.tm)
        assert out == pytest.approx(a.outputs, rel=1e-14, abs=1e-15)
        assert b.state.q is q_array                    # in place: where the C stepper reads
    exact = Plant(PlantParams(encoder_ppr=0), c_step=False)
    out = exact.outputs_at(st.q, st.qd, st.qdd, st.f_tip, st.tm)
    assert [out[f"theta{i}"] for i in range(1, 5)] == st.q[:4].tolist()
    assert out["tip_x"] == a.outputs["tip_x"] and out["ft_fy"] == a.outputs["ft_fy"]
