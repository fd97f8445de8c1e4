"""FlexibleManipulator.fmu specifics (the generic FMU checks are tests/builders/test_fmu_validation.py):
bad parameters end in the FMU log with an error status while the host lives on, parameters
reach the model, and a built FMU in contact reproduces the in-process model."""
import pytest

from fmus.common.geometry import Task
from fmus.plant.integrator import ContactLaw
from fmus.plant.model import Plant
from fmus.plant.params import PlantParams

pytestmark = pytest.mark.fmu
H = 0.002


@pytest.fixture
def plant_fmu(built_fmus):
    return built_fmus.path("FlexibleManipulator")


@pytest.mark.parametrize("params, words", [
    (dict(n_s=0), ["n_s", "from 1 to 200"]),
    (dict(L1=-0.1), ["L1", "a length from 1e-06 to 1000 m"]),
    (dict(link_density=0.0), ["link_density", "> 0"]),
    (dict(tip_x0=3.0), ["tip_x0", "not reachable"]),
])
def test_bad_parameters_give_an_fmu_error_and_a_message(plant_fmu, fmu_slave, params, words):
    s = fmu_slave(plant_fmu).init(**params)
    assert s.step(0.0, H) >= 2
    text = "\n".join(s.errors())
    assert all(w in text for w in words), text
    assert s.step(H, H) >= 2  # still refused, still alive


def test_a_bad_layout_string_is_refused(plant_fmu, fmu_slave):
    s = fmu_slave(plant_fmu)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.setString([s.vars["layout"].valueReference], ["spline"])
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException, match="status 3"):  # fmi2Error, not a log line
        s.fmu.exitInitializationMode()
    assert s.step(0.0, H) == 3
    assert any("layout" in m and "hencky" in m for m in s.errors()), s.errors()


def test_defaults_survive_a_deleted_unzip_folder_of_an_earlier_instance(plant_fmu, fmu_slave):
    first = fmu_slave(plant_fmu, "first").init()
    L1 = first.get("L1")
    first.close()  # frees the instance and deletes its unzip folder; the module stays imported
    first.close = lambda: None  # the fixture must not free it twice
    second = fmu_slave(plant_fmu, "second").init()
    assert second.get("L1") == L1 == PlantParams().geometry.L1


def test_parameters_reach_the_model(plant_fmu, fmu_slave):
    s = fmu_slave(plant_fmu)
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.set(encoder_ppr=0, n_s=3, tip_y0=0.17)
    s.fmu.setString([s.vars["layout"].valueReference], ["equal"])
    s.fmu.exitInitializationMode()
    assert s.step(0.0, H) == 0, s.errors()
    ref = Plant(PlantParams(encoder_ppr=0, n_s=3, layout="equal", tip_y0=0.17))
    ref.step([0, 0, 0, 0], ContactLaw(gap=1.0, normal_y=1.0), H)
    for name in ("theta1", "tip_x", "tip_y", "energy"):
        assert s.get(name) == pytest.approx(ref.outputs[name], rel=1e-12, abs=1e-15)


def test_built_fmu_in_contact_matches_the_model_layer(plant_fmu, fmu_slave):
    surface_y = Task.default().surface_y
    s = fmu_slave(plant_fmu).init()
    ref = Plant(PlantParams())
    tau = [-0.03, 0.02, -0.015, 0.005]
    t = 0.0
    for _ in range(200):
        law = ContactLaw(gap=ref.outputs["tip_y"] - surface_y, normal_x=0.0, normal_y=1.0,
                         stiffness=1e5, damping=5.0, friction_coefficient=0.2)
        s.set(tau1=tau[0], tau2=tau[1], tau3=tau[2], tau4=tau[3], gap=law.gap, normal_x=0.0,
              normal_y=1.0, stiffness=1e5, damping=5.0, friction_coefficient=0.2,
              law_x=ref.outputs["tip_x"], law_y=ref.outputs["tip_y"])  # the law at the tip
        assert s.step(t, H) == 0, s.errors()
        ref.step(tau, law, H)
        t += H
    assert ref.outputs["contact_force_y"] > 0.0
    for name in ("tip_x", "tip_y", "ft_mx", "contact_force_y", "energy", "closure_error"):
        assert s.get(name) == pytest.approx(ref.outputs[name], rel=1e-9, abs=1e-12)
