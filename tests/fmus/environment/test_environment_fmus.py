"""Built environment FMUs: interchangeable port sets, validation, default experiment, a
pressed-and-sliding run through fmpy.simulate_fmu against the model layer (direct
feedthrough, groove), the groove restored through fmi2Get/SetFMUstate, and refused
parameters reaching the FMU log with a non-OK status."""
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus.environment.contact import (ContactReport, advance_state, cut_area, deformable_params, evaluate,
                                      new_state, nonuniform_params, rigid_params)

pytestmark = pytest.mark.fmu
ENVS = ["RigidEnvironment", "DeformableEnvironment", "NonuniformEnvironment"]
MODELS = dict(RigidEnvironment=rigid_params, DeformableEnvironment=deformable_params,
              NonuniformEnvironment=nonuniform_params)


def _io(path):
    md = read_model_description(str(path))
    return md, [(v.name, v.causality, v.type, v.unit, v.variability) for v in md.modelVariables
                if v.causality in ("input", "output")]


def test_the_three_model_descriptions_have_identical_inputs_and_outputs(built_fmus):
    sets = {n: _io(built_fmus.path(n))[1] for n in ENVS}
    ref = sets["RigidEnvironment"]
    assert [n for n, c, *_ in ref if c == "input"] == ["tip_x", "tip_y", "tip_vx", "tip_vy"]
    for name, io in sets.items():
        assert io == ref, f"{name} differs from RigidEnvironment"
    # every output declares its direct dependence on all four tip inputs
    for n in ENVS:
        md = read_model_description(str(built_fmus.path(n)))
        for out in md.outputs:
            assert [d.name for d in out.dependencies] == ["tip_x", "tip_y", "tip_vx", "tip_vy"]


@pytest.mark.parametrize("name", ENVS)
def test_validates_and_runs_alone_with_its_default_experiment(built_fmus, name):
    path = str(built_fmus.path(name))
    assert validate_fmu(path) == []
    md = read_model_description(path)
    res = simulate_fmu(path)
    assert res["time"][-1] == pytest.approx(float(md.defaultExperiment.stopTime))
    for f in res.dtype.names:
        assert np.all(np.isfinite(np.asarray(res[f], dtype=float))), f
    assert np.all(res["force_normal"] == 0.0) and np.all(res["in_contact"])  # tip at rest on it


@pytest.mark.parametrize("name", ENVS)
def test_pressed_sliding_run_matches_the_model(built_fmus, name):
    """fmpy.simulate_fmu sets the inputs at t_j, steps, and records at t_(j+1): each
    recorded output must be the model's output for the inputs at t_j, and the groove the
    FMU cuts the one the model layer cuts along the same path."""
    path = str(built_fmus.path(name))
    p = MODELS[name]()
    sf = p.surface
    T, v = 1.0, 0.01
    depth = 2e-5 if name == "RigidEnvironment" else 1.5e-3
    t = np.linspace(0.0, T, 501)
    x = sf.x0 + v * t
    y = sf.y0 - depth * np.minimum(t / 0.2, 1.0)      # press in over 0.2 s, then slide
    vy = np.where(t < 0.2, -depth / 0.2, 0.0)
    sig = np.zeros(t.size, dtype=[("time", float), ("tip_x", float), ("tip_y", float),
                                  ("tip_vx", float), ("tip_vy", float)])
    sig["time"], sig["tip_x"], sig["tip_y"], sig["tip_vx"], sig["tip_vy"] = t, x, y, v, vy
    res = simulate_fmu(path, input=sig, step_size=0.002, stop_time=T,
                       output=["force_normal", "force_tangential", "gap", "stiffness",
                               "cut_area", "groove_depth"])
    # the same run through the model layer. Recorded at t_j: the outputs for the inputs
    # of t_(j-1) (those at t_0 for j = 0), after do_step(t_(j-1)) has advanced the groove
    # over the path from t_(j-2) to t_(j-1)
    st = new_state(p)
    ref = []
    for ti in res["time"]:
        j = int(round(ti / 0.002))
        if j >= 2:
            advance_state(p, st, (x[j - 2], y[j - 2]), (x[j - 1], y[j - 1]))
        i = max(j - 1, 0)
        ref.append(evaluate(p, st, x[i], y[i], v, vy[i]) + (cut_area(p, st),))
    ref = np.array(ref, dtype=float).T
    fields = ContactReport._fields + ("cut_area",)
    cols = {n: fields.index(n) for n in ("force_normal", "force_tangential", "gap", "stiffness",
                                         "groove_depth", "cut_area")}
    for name_, c in cols.items():
        np.testing.assert_allclose(res[name_], ref[c], rtol=1e-9, atol=1e-13, err_msg=name_)
    assert res["force_normal"][-1] > 0.0
    if name == "RigidEnvironment":
        assert res["cut_area"][-1] == 0.0
    else:
        # 0.8 s sliding at full depth plus the 0.2 s ramp (a triangle)
        assert res["cut_area"][-1] == pytest.approx(
            (0.8 + 0.5 * 0.2) * v * p.blade.cut_ratio * depth, rel=0.02)
        # cutting shows in the tangential force while sliding in the material
        assert np.all(np.abs(res["force_tangential"][-100:])
                      > p.friction.mu * res["force_normal"][-100:])


@pytest.mark.parametrize("name", ENVS)
def test_outputs_follow_inputs_without_a_step_through_fmi(built_fmus, fmu_slave, name):
    """Direct feedthrough at the FMI level: fmi2SetReal on the tip, fmi2GetReal on the
    outputs, no fmi2DoStep in between, equals the model layer for those inputs."""
    p = MODELS[name]()
    sf = p.surface
    st = new_state(p)
    s = fmu_slave(built_fmus.path(name)).init()
    d = 1e-5 if name == "RigidEnvironment" else 1e-3
    for k, (dd, vx, vy) in enumerate([(d, 0.0, 0.0), (2 * d, 0.01, -1e-3), (-d, 0.0, 0.0),
                                      (0.5 * d, -0.02, 2e-3)]):
        x, y = sf.x0 + 1e-3 * k, sf.y0 - dd
        s.set(tip_x=x, tip_y=y, tip_vx=vx, tip_vy=vy)
        r = evaluate(p, st, x, y, vx, vy)
        got = s.outputs()
        for f in ("gap", "stiffness", "damping", "force_x", "force_y", "force_normal",
                  "cutting_force", "penetration", "force_tangential"):
            assert got[f] == pytest.approx(getattr(r, f), rel=1e-12, abs=1e-15), f
        assert bool(got["in_contact"]) == r.in_contact
    assert not s.errors()


@pytest.mark.parametrize("name", ["DeformableEnvironment", "NonuniformEnvironment"])
def test_groove_is_restored_through_fmi_state(built_fmus, fmu_slave, name):
    s = fmu_slave(built_fmus.path(name)).init()
    y_in = s.get("surface_y") - 1e-3
    x = s.get("surface_x")
    t, h = 0.0, 0.002

    def slide(n):
        nonlocal x, t
        for _ in range(n):
            x += 0.01 * h
            s.set(tip_x=x, tip_y=y_in, tip_vx=0.01, tip_vy=0.0)
            assert s.step(t, h) == 0, s.errors()
            t += h

    slide(200)
    state = s.fmu.getFMUstate()
    area, x_saved, t_saved = s.get("cut_area"), x, t
    slide(300)
    assert s.get("cut_area") > 1.5 * area
    s.fmu.setFMUstate(state)
    assert s.get("cut_area") == area
    x, t = x_saved, t_saved
    slide(300)
    again = s.get("cut_area")
    s.fmu.setFMUstate(state)
    x, t = x_saved, t_saved
    slide(300)
    assert s.get("cut_area") == again
    s.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name, params, words", [
    ("RigidEnvironment", dict(k_contact=-1e5), ["k_contact = -100000.0"]),
    ("RigidEnvironment", dict(k_contact=0.0), ["k_contact = 0.0"]),
    ("DeformableEnvironment", dict(youngs_modulus=0.0), ["youngs_modulus = 0.0"]),
    ("NonuniformEnvironment", dict(layer_thickness=0.05), ["layer_thickness = 0.05",
                                                          "body_thickness"]),
])
def test_bad_parameter_reaches_the_log_with_a_non_ok_status(built_fmus, fmu_slave, name,
                                                            params, words):
    s = fmu_slave(built_fmus.path(name)).init(**params)
    assert any(all(w in m for w in words) for m in s.errors()), s.messages
    assert s.step(0.0, 0.002) >= 2
    s.outputs()  # the instance is alive and its getters still answer
