"""The plant's C step (fmus/plant/csrc/plant_step.c via fmus/plant/fast.py) against the numpy
reference (fmus/plant/integrator.py + Plant._update_outputs): same scheme, same numbers.

Two comparisons:
- step by step from the SAME state (the reference's state copied into the C plant before each
  step), along trajectories with contact onsets and separations, friction, cutting force,
  damping, gravity: every state component and output agrees to 1e-11 of its range (round-off:
  libm vs numpy's cos, BLAS vs loop summation order, LAPACK vs the C LU);
- free running side by side: the round-off then grows at the impacts (contact onset at up to
  ~0.1 m/s, where the friction force at first touch amplifies a 1e-14 state difference about
  1e5 times for one step), so the bound is 2e-8 of the range over 400 steps with 7 to 11
  onsets/separations (measured 1e-12 .. 6.6e-9, the worst the friction force at one impact;
  the state itself within 3e-10).
Plus: FMU state saved on one path restores on the other; bad inputs give the reference's
messages and leave the state untouched; the fallback without a library; noise.
"""
import numpy as np
import pytest

from fmus.common.fmi_slave import ModelError
from fmus.common.geometry import Task
from fmus.plant import fast
from fmus.plant.dynamics import terms
from fmus.plant.integrator import ContactLaw, PlantState
from fmus.plant.model import OUTPUT_NAMES, Plant
from fmus.plant.params import PlantParams
from fixtures.processes import HANG  # a hang guard, never a speed limit

H = 0.002

pytestmark = pytest.mark.skipif(fast.library() is None,
                                reason=f"no C plant step: {fast.unavailable_reason()}")


def _pair(**kw):
    p = PlantParams(encoder_ppr=0, **kw)
    return Plant(p, c_step=False), Plant(p, c_step=True)


def _scenario(plant):
    """Joint PD around the start pose plus a feed-forward J^T F with F = (0.02, -0.2) N
    modulated by sin(0.04 i): the tip presses, slides and lifts off about every 40 steps."""
    surface_y = Task.default().surface_y
    tff = terms(plant.model, plant.state.q, plant.state.qd).J_tip[:, :4].T @ [0.02, -0.2]
    th0 = plant.state.q[:4].copy()

    def inputs(pl, i, fcut=0.0, mu=0.2):
        o = pl.outputs
        th = np.array([o["theta1"], o["theta2"], o["theta3"], o["theta4"]])
        tau = tff * np.sin(0.04 * i) - 2.0 * (th - th0) - 0.05 * pl.state.qd[:4]
        law = ContactLaw(gap=o["tip_y"] - surface_y, normal_x=0.0, normal_y=1.0, stiffness=1e5,
                         damping=5.0, friction_coefficient=mu, cutting_force=fcut)
        return tau, law
    return inputs


def _record(pl):
    return np.r_[pl.state.q, pl.state.qd, [pl.outputs[k] for k in OUTPUT_NAMES]]


def _rel_diff(X, Y):
    """max |X - Y| / range per column (closure_error, pure round-off ~1e-17 m, absolutely)."""
    X, Y = np.array(X), np.array(Y)
    scale = np.abs(X).max(axis=0)
    scale[scale == 0.0] = 1.0
    ic = X.shape[1] - len(OUTPUT_NAMES) + OUTPUT_NAMES.index("closure_error")
    scale[ic] = 1e-3  # closure error compared to 1 mm: agreement to 1e-14 m
    return float((np.abs(X - Y) / scale).max())


CASES = [dict(), dict(n_s=1), dict(layout="equal"), dict(n_s=1, layout="equal"),
         dict(n_s=3, gravity_x=0.5, gravity_y=-0.5, joint_coulomb=0.01, substeps=3)]


@pytest.mark.parametrize("kw", CASES, ids=lambda kw: ",".join(f"{k}={v}" for k, v in kw.items()) or "default")
def test_c_step_equals_numpy_step_from_the_same_state(kw):
    ref, nat = _pair(**kw)
    assert nat.c_stepper is not None and ref.c_stepper is None
    inputs = _scenario(ref)
    X, Y, fn, ft = [], [], [], []
    for i in range(300):
        nat.state = PlantState.from_dict(ref.model, ref.state.to_dict())
        tau, law = inputs(ref, i, fcut=0.01 if i % 3 == 0 else 0.0)
        ref.step(tau, law, H)
        nat.step(tau, law, H)
        X.append(_record(ref))
        Y.append(_record(nat))
        fn.append(ref.state.f_n)
        ft.append(ref.state.f_t)
    fn = np.array(fn)
    switches = int(np.sum(np.diff((fn > 0).astype(int)) != 0))
    assert switches >= 4 and np.abs(ft).max() > 0.01  # onsets, separations and friction
    assert _rel_diff(X, Y) < 1e-11


@pytest.mark.parametrize("kw", CASES[:4], ids=["default", "n_s=1", "equal", "n_s=1,equal"])
def test_c_and_numpy_plants_run_side_by_side(kw):
    ref, nat = _pair(**kw)
    inputs = _scenario(ref)
    X, Y, fn = [], [], []
    for i in range(400):
        for pl, rec in ((ref, X), (nat, Y)):
            tau, law = inputs(pl, i)
            pl.step(tau, law, H)
            rec.append(_record(pl))
        fn.append(ref.state.f_n)
    assert int(np.sum(np.diff((np.array(fn) > 0).astype(int)) != 0)) >= 6
    assert _rel_diff(X, Y) < 2e-8


def test_held_arm_free_vibration_is_the_same():
    ref, nat = _pair(hold_arm=True, damping_ratio=0.0)
    for pl in (ref, nat):
        q = pl.state.q.copy()
        q[4:] = 0.02
        pl.state = PlantState(pl.model, q, np.zeros(pl.model.n))
    X, Y = [], []
    for _ in range(300):
        for pl, rec in ((ref, X), (nat, Y)):
            pl.step([0.0] * 4, ContactLaw(), H)
            rec.append(_record(pl))
    assert np.array(X)[:, 4].std() > 1e-3  # it vibrates
    assert _rel_diff(X, Y) < 1e-10


def test_fmu_state_restores_across_paths_and_repeats_bit_for_bit():
    ref, nat = _pair()
    inputs = _scenario(ref)
    for i in range(60):
        nat.step(*inputs(nat, i), H)
    saved = nat.get_state()
    assert saved["state"]["maps"] is not None and saved["state"]["f_n"] > 0.0
    ref.set_state(saved)
    runs = []
    for pl in (ref, nat, nat):
        pl.set_state(saved)
        for i in range(60, 100):
            pl.step(*inputs(pl, i), H)
        runs.append(_record(pl))
    assert np.array_equal(runs[1], runs[2])  # the C path repeats exactly
    assert _rel_diff([runs[0]], [runs[1]]) < 1e-9
    # a state object assigned by hand is taken over at the next step; the old one detaches
    old = nat.state
    nat.state = PlantState.from_dict(nat.model, saved["state"])
    q_old = old.q.copy()
    nat.step(*inputs(nat, 60), H)
    assert np.array_equal(old.q, q_old) and not np.array_equal(nat.state.q, q_old)


@pytest.mark.parametrize("tau, law, H_, words", [
    ([np.nan, 0, 0, 0], ContactLaw(), H, ["tau1..tau4", "finite"]),
    ([0, 0, 0, 0], ContactLaw(stiffness=-1.0), H, ["stiffness", "negative"]),
    ([0, 0, 0, 0], ContactLaw(stiffness=1e5, normal_x=0.1, normal_y=0.1), H, ["normal", "unit"]),
    ([0, 0, 0, 0], ContactLaw(gap=np.inf), H, ["gap", "not finite"]),
    ([0, 0, 0, 0], ContactLaw(), 0.0, ["step size", "positive"]),
    ([0, 0, 0, 0], ContactLaw(), "x", ["step size"]),
])
def test_bad_inputs_give_the_reference_messages_and_leave_the_state(tau, law, H_, words):
    ref, nat = _pair()
    nat.step([0.01, 0, 0, 0], ContactLaw(), H)
    before = nat.get_state()
    msgs = []
    for pl in (ref, nat):
        with pytest.raises(ModelError) as e:
            pl.step(tau, law, H_)
        msgs.append(str(e.value))
    assert msgs[0] == msgs[1] and all(w in msgs[1] for w in words), msgs
    after = nat.get_state()
    assert np.array_equal(after["state"]["q"], before["state"]["q"])
    assert after["state"]["t"] == before["state"]["t"] and after["outputs"] == before["outputs"]


def test_integer_and_numpy_inputs_are_accepted():
    ref, nat = _pair()
    law = ContactLaw(gap=1, normal_x=0, normal_y=1, stiffness=0)
    for pl in (ref, nat):
        pl.step(np.array([1, 0, 0, 0]) * 0.01, law, 0.002)
        pl.step_values(np.float64(0.01), 0, 0, np.int64(0), 1, 0, 1, 0, 0, 0, 0, 0.002)
    assert nat.outputs["tip_x"] == pytest.approx(ref.outputs["tip_x"], rel=1e-13)


def test_sensor_noise_is_the_same_draws():
    p = PlantParams(noise_force=0.01, noise_moment=0.001, noise_seed=7)
    ref, nat = Plant(p, c_step=False), Plant(p, c_step=True)
    for _ in range(5):
        for pl in (ref, nat):
            pl.step([0.01, 0.0, 0.0, 0.0], ContactLaw(), H)
    for k in ("ft_fx", "ft_fy", "ft_mz", "theta1"):
        assert nat.outputs[k] == pytest.approx(ref.outputs[k], rel=1e-9, abs=1e-15)
    assert nat.outputs["ft_fx"] != 0.0


def test_fallback_to_numpy_without_a_library(monkeypatch):
    monkeypatch.setattr(fast, "library", lambda: None)
    pl = Plant(PlantParams())
    assert pl.c_stepper is None
    pl.step_values(0.01, 0, 0, 0, 1.0, 0, 1, 0, 0, 0, 0, H)
    assert pl.state.t == H and np.isfinite(pl.outputs["tip_x"])
    with pytest.raises(ModelError, match="unavailable"):
        Plant(PlantParams(), c_step=True)


def test_slave_warns_once_without_the_c_step(monkeypatch):
    import fmus.plant.fpm_plant_slave as slave_mod
    monkeypatch.setattr(fast, "library", lambda: None)
    monkeypatch.setattr(fast, "unavailable_reason", lambda: "no compiler (test)")
    monkeypatch.setattr(slave_mod, "_WARNED", False)
    logged = []
    for name in ("a", "b"):
        s = slave_mod.FlexibleManipulator(instance_name=name, resources=None)
        monkeypatch.setattr(s, "log", lambda msg, status=None, *a, **k: logged.append(msg))
        s.setup()
        assert s.plant.c_stepper is None
        s.gap, s.normal_y = 1.0, 1.0
        s.step(0.0, H)
        assert np.isfinite(s.tip_x)
    assert len(logged) == 1 and "no compiler (test)" in logged[0] and "numpy" in logged[0]


def test_slave_steps_with_c_and_matches_the_model_layer():
    import fmus.plant.fpm_plant_slave as slave_mod
    s = slave_mod.FlexibleManipulator(instance_name="c", resources=None)
    s.setup()
    assert s.plant.c_stepper is not None
    ref = Plant(PlantParams(), c_step=False)
    surface_y = Task.default().surface_y
    for i in range(100):
        law = ContactLaw(gap=ref.outputs["tip_y"] - surface_y, normal_x=0.0, normal_y=1.0,
                         stiffness=1e5, damping=5.0, friction_coefficient=0.2)
        (s.tau1, s.tau2, s.tau3, s.tau4) = (-0.03, 0.02, -0.015, 0.005)
        (s.gap, s.normal_x, s.normal_y, s.stiffness, s.damping, s.friction_coefficient,
         s.cutting_force) = law
        s.law_x, s.law_y = ref.outputs["tip_x"], ref.outputs["tip_y"]  # the law at the tip
        s.step(i * H, H)
        ref.step((-0.03, 0.02, -0.015, 0.005), law, H)
    assert ref.outputs["contact_force_y"] > 0.0
    for k in ("tip_x", "tip_y", "ft_mx", "contact_force_y", "energy"):
        assert getattr(s, k) == pytest.approx(ref.outputs[k], rel=1e-9, abs=1e-13)


def test_a_parameter_the_c_step_lacks_routes_to_numpy():
    """A PlantParams field added after the C transcription (here a stand-in subclass) keeps
    the C path at its default and moves the plant to numpy at any other value."""
    from dataclasses import field, make_dataclass
    Extended = make_dataclass("Extended", [("new_option", str, field(default="same"))],
                              bases=(PlantParams,), frozen=True)
    assert Plant(Extended()).c_stepper is not None
    pl = Plant(Extended(new_option="other"))
    assert pl.c_stepper is None and "new_option" in fast.unavailable_reason()
    with pytest.raises(ModelError, match="new_option"):
        Plant(Extended(new_option="other"), c_step=True)


_FMU_PROBE = r"""
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
for i in range(10):
    fmu.doStep(currentCommunicationPoint=i * 0.002, communicationStepSize=0.002)  # raises on error
clib = sys.modules["fmus_flexiblemanipulator.common.clib"]
print("REASON", clib.reason("plant/csrc/plant_step.c"))
print("TIP", fmu.getReal([vr["tip_x"]])[0])
import os
os._exit(0)  # never unload a pythonfmu library at interpreter exit
"""


@pytest.mark.fmu
def test_built_fmu_steps_in_c_from_its_prebuilt_library_without_a_compiler(built_fmus, tmp_path):
    import os
    import subprocess
    import sys
    path = built_fmus.path("FlexibleManipulator")
    env = dict(os.environ, CC=str(tmp_path / "no-compiler"),
               FLEXPM_NATIVE_CACHE=str(tmp_path / "empty-cache"))
    env.pop("FLEXPM_NATIVE", None)
    r = subprocess.run([sys.executable, "-c", _FMU_PROBE, str(path)], capture_output=True,
                       text=True, timeout=HANG, env=env, cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    reason = next(ln for ln in r.stdout.splitlines() if ln.startswith("REASON"))
    assert "prebuilt" in reason and "plant_step-" in reason, reason
    assert not (tmp_path / "empty-cache").exists()
