"""Scenario files: the schema, its defaults and its one-line errors (no FMU needed)."""
import pytest

from cosim.formats import scenario as S
from cosim.formats.scenario import ScenarioError

MINIMAL = """
[fmus.plant]
fmu = "FlexibleManipulator"
[fmus.environment]
fmu = "RigidEnvironment"
"""


def test_minimal_scenario_has_documented_defaults():
    sc = S.loads(MINIMAL, name="m")
    assert sc.name == "m"
    assert sc.simulation.step == 0.002 and sc.simulation.algorithm == "gauss-seidel"
    assert sc.simulation.coupling == "local-impedance"
    assert [i.name for i in sc.instances] == ["plant", "environment"]
    assert sc.auto_connect and sc.connections == () and sc.record is None
    assert sc.metrics.force_actual == "environment.force_normal" and sc.metrics.explicit == ()
    assert sc.expect.empty


def test_full_schema_round_trip(tmp_path):
    f = tmp_path / "x.toml"
    f.write_text(MINIMAL + """
[fmus.plant.parameters]
n_s = 4
[simulation]
stop = 1.5
algorithm = "jacobi"
[connections]
environment.tip_x = "plant.tip_x"          # unquoted: nested table, flattened
"environment.tip_y" = "plant.tip_y"
[record]
variables = ["plant.tip_x"]
[metrics]
window = [0.5, 1.5]
position_actual = "plant.tip_y"
[expect]
max_force_error = 0.04
max_deflection = {min = 0.01, max = 0.3}
contact_after = 1.0
stable = true
[paper]
max_force_error = 0.02
source = "Fig. 7"
""")
    sc = S.load(f)
    assert sc.name == "x" and sc.source == f
    assert sc.instance("plant").parameter_dict == {"n_s": 4}
    assert sc.simulation.n_steps == 750 and sc.simulation.algorithm == "jacobi"
    assert set(sc.connections) == {("environment.tip_x", "plant.tip_x"),
                                   ("environment.tip_y", "plant.tip_y")}
    assert sc.record == ("plant.tip_x",)
    assert sc.metrics.window == (0.5, 1.5) and sc.metrics.explicit == ("position_actual",)
    b = {x.metric: x for x in sc.expect.bounds}
    assert b["max_force_error"].max == 0.04 and b["max_deflection"].min == 0.01
    assert sc.expect.contact_after == 1.0 and sc.expect.stable is True
    assert sc.paper_dict == {"max_force_error": 0.02, "source": "Fig. 7"}


@pytest.mark.parametrize("text, key, what", [
    ("[fmus.plant\nfmu = 1", None, "malformed TOML"),
    (MINIMAL + "[simulation]\nsteps = 0.002", "simulation.steps", "did you mean 'step'"),
    (MINIMAL + "[simulation]\nstep = -1.0", "simulation.step", "must be > 0"),
    (MINIMAL + "[simulation]\nstop = 1.001\nstep = 0.002", "simulation.stop", "whole number of steps"),
    (MINIMAL + "[simulation]\nalgorithm = 'newton'", "simulation.algorithm", "gauss-seidel, jacobi"),
    ("name = 'x'", "fmus", "missing table"),
    ("[fmus.plant]\nfmu = ''", "fmus.plant.fmu", "missing"),
    ("[fmus.plant]\nmodel = 'X'", "fmus.plant.model", "unknown key"),
    (MINIMAL + "[record]\nvariables = 'plant.tip_x'", "record.variables", "expected an array"),
    (MINIMAL + "[record]\nvariables = ['plant']", "record.variables[0]", "instance.variable"),
    (MINIMAL + "[record]\nvariables = ['plnat.tip_x']", "record.variables[0]", "no instance 'plnat'"),
    (MINIMAL + "[metrics]\nwindow = [2.0, 1.0]", "metrics.window", "t_start < t_stop"),
    (MINIMAL + "[metrics]\nwindow = [0.0, 5.0]", "metrics.window", "outside the simulated time"),
    (MINIMAL + "[expect]\nmax_force_eror = 0.1", "expect.max_force_eror", "did you mean 'max_force_error'"),
    (MINIMAL + "[expect]\nmax_force_error = 'small'", "expect.max_force_error", "finite number"),
    (MINIMAL + "[expect]\ncontact_after = 9.0", "expect.contact_after", "outside the run"),
    (MINIMAL + "[connections]\n'environment.tip_x' = 'tip_x'", "connections.environment.tip_x",
     "instance.variable"),
    (MINIMAL + "[fmus.plant.parameters]\nn_s = [1, 2]", "fmus.plant.parameters.n_s", "expected a number"),
])
def test_errors_name_the_file_and_the_key(tmp_path, text, key, what):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as e:
        S.load(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: "), msg
    if key:
        assert f": {key}: " in msg, msg
    assert what in msg, msg
    assert "\n" not in msg


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match=r"rigid-03s: unknown scenario; did you mean "
                                            r"'rigid-30s'\?.*rigid-15s"):
        S.resolve("rigid-03s")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        S.resolve("does/not/exist.toml")


def test_shipped_scenarios_parse_and_match_the_paper():
    files = S.shipped()
    assert set(files) == {"rigid-30s", "rigid-15s", "deformable-15s", "nonuniform-24s"}
    scs = {n: S.load(p) for n, p in files.items()}
    for n, sc in scs.items():
        assert sc.name == n
        assert sc.simulation.step == 0.002
        assert [i.name for i in sc.instances] == ["plant", "controller", "environment"]
        assert sc.expect.stable is True and sc.auto_connect and not sc.connections
    # rigid-30s is the default experiment: no parameter set anywhere, the contract alone
    r30 = scs["rigid-30s"]
    assert all(not i.parameters for i in r30.instances)
    assert r30.simulation.stop == 30.0
    assert {b.metric: b.max for b in r30.expect.bounds}["max_force_error"] == 0.04
    assert {b.metric: b.max for b in r30.expect.bounds}["max_position_error"] == 6e-4
    assert r30.paper_dict["max_force_error"] == 0.02
    assert r30.paper_dict["max_position_error"] == 3e-4
    # swapping the environment is one line: the scenarios differ from rigid-15s only there
    r15, d15 = scs["rigid-15s"], scs["deformable-15s"]
    assert r15.instance("controller").parameters == d15.instance("controller").parameters
    assert r15.instance("environment").fmu == "RigidEnvironment"
    assert d15.instance("environment").fmu == "DeformableEnvironment"
    assert scs["nonuniform-24s"].instance("environment").fmu == "NonuniformEnvironment"
    assert scs["deformable-15s"].paper_dict["max_position_error"] == 1.1e-3


def test_variations_swap_environment_and_override_parameters():
    sc = S.loads(MINIMAL + "[fmus.environment.parameters]\nstiffness = 1e5\n", name="m")
    swapped = sc.with_fmu("environment", "DeformableEnvironment")
    assert swapped.instance("environment").fmu == "DeformableEnvironment"
    assert swapped.instance("environment").parameters == ()  # they belonged to the old model
    assert sc.instance("environment").fmu == "RigidEnvironment"  # frozen original
    over = sc.with_parameters(dict([S.parse_assignment("plant.n_s=6"),
                                    S.parse_assignment("environment.stiffness = 2e5"),
                                    S.parse_assignment("plant.scheme=original")]))
    assert over.instance("plant").parameter_dict == {"n_s": 6, "scheme": "original"}
    assert over.instance("environment").parameter_dict == {"stiffness": 2e5}
    with pytest.raises(ScenarioError, match="INSTANCE.PARAMETER"):
        sc.with_parameters({"ctrl.kp": 1.0})
    with pytest.raises(ScenarioError, match="INSTANCE.PARAMETER=VALUE"):
        S.parse_assignment("kp")
    with pytest.raises(ScenarioError, match="whole number of steps"):
        sc.with_simulation(stop=0.0031)
