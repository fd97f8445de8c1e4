"""The system of a scenario, checked against the model descriptions before the first step
(stand-in FMUs with the port contract's names and units)."""
import pytest

from cosim.formats import scenario as S
from cosim.formats.scenario import ScenarioError
from cosim.engine.system import build_system, stepping_order
from fixtures.master.standins import build_standins, scenario_text

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus():
    return build_standins()


def _system(fmus, tmp_path, **kw):
    f = tmp_path / "s.toml"
    f.write_text(scenario_text(fmus, **kw))
    return build_system(S.load(f)), f


def _error(fmus, tmp_path, **kw):
    f = tmp_path / "bad.toml"
    f.write_text(scenario_text(fmus, **kw))
    with pytest.raises(ScenarioError) as e:
        build_system(S.load(f))
    msg = str(e.value)
    assert msg.startswith(f"{f}: ") and "\n" not in msg, msg
    return msg


def test_the_port_contract_alone_wires_the_system(fmus, tmp_path):
    system, _ = _system(fmus, tmp_path)
    wired = {(c.source.key, c.target.key) for c in system.connections}
    expected = {(f"controller.tau{i}", f"plant.tau{i}") for i in range(1, 5)}
    expected |= {(f"plant.theta{i}", f"controller.theta{i}") for i in range(1, 5)}
    expected |= {(f"plant.ft_{a}", f"controller.ft_{a}") for a in ("fx", "fy", "fz", "mx", "my", "mz")}
    expected |= {(f"plant.{n}", f"environment.{n}") for n in ("tip_x", "tip_y", "tip_vx", "tip_vy")}
    expected |= {(f"environment.{n}", f"plant.{n}") for n in (
        "gap", "normal_x", "normal_y", "stiffness", "damping", "friction_coefficient",
        "cutting_force", "law_x", "law_y", "gap_slope")}
    assert wired == expected
    assert system.unconnected == []
    assert all(not c.explicit for c in system.connections)


def test_environment_steps_after_the_plant_because_of_its_feedthrough(fmus, tmp_path):
    system, _ = _system(fmus, tmp_path)
    assert system.order == ["plant", "controller", "environment"]
    # the order comes from the model structure, not from the file: declare env first
    fm = system.fmus
    reordered = stepping_order(["environment", "controller", "plant"], fm, system.connections)
    assert reordered[0].index("plant") < reordered[0].index("environment")
    assert reordered[1] == []
    deps = {u.variable.name: u.dependencies for u in fm["environment"].md.outputs}
    assert {d.name for d in deps["gap"]} >= {"tip_y"}
    assert all(u.dependencies == [] for u in fm["plant"].md.outputs)


def test_explicit_connection_overrides_the_automatic_one(fmus, tmp_path):
    system, _ = _system(fmus, tmp_path, connections='"environment.tip_vy" = "plant.tip_vx"')
    c = {c.target.key: c for c in system.connections}["environment.tip_vy"]
    assert c.source.key == "plant.tip_vx" and c.explicit


def test_misspelled_variable_is_named_with_a_suggestion(fmus, tmp_path):
    msg = _error(fmus, tmp_path, record=["plant.tip_xx", "controller.x_des"])
    assert "record.variables[0]: plant.tip_xx: StandInPlant has no variable 'tip_xx'; " \
           "did you mean 'tip_x'?" in msg


def test_unit_mismatch_names_both_ends(fmus, tmp_path):
    msg = _error(fmus, tmp_path, connections='"environment.tip_x" = "plant.tip_vx"')
    assert "connections.environment.tip_x: unit mismatch: plant.tip_vx [m/s] -> " \
           "environment.tip_x [m]" in msg


def test_causality_and_type_are_checked(fmus, tmp_path):
    msg = _error(fmus, tmp_path, connections='"environment.gap" = "plant.tip_y"')
    assert "environment.gap is output, not input" in msg
    msg = _error(fmus, tmp_path, connections='"plant.gap" = "environment.in_contact"')
    assert "type mismatch: environment.in_contact is Boolean, plant.gap is Real" in msg


def test_parameters_are_checked_by_name_and_type(fmus, tmp_path):
    msg = _error(fmus, tmp_path, env_params="wall_stifness = 1e5")
    assert "fmus.environment.parameters.wall_stifness: StandInWall has no parameter " \
           "'wall_stifness'; did you mean 'wall_stiffness'?" in msg
    msg = _error(fmus, tmp_path, env_params="wall_stiffness = 'stiff'")
    assert "environment.wall_stiffness is Real, got 'stiff'" in msg
    msg = _error(fmus, tmp_path, env_params="gap = 0.1")
    assert "environment.gap is a continuous output, not a parameter" in msg


def test_missing_fmu_file_and_unknown_model(fmus, tmp_path):
    text = scenario_text(fmus).replace(str(fmus["StandInWall"]), "nowhere/Wall.fmu")
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=r"bad.toml: fmus.environment.fmu: FMU file .*"
                                            r"nowhere/Wall.fmu not found"):
        build_system(S.load(f))
    f.write_text(scenario_text(fmus).replace(str(fmus["StandInWall"]), "RigidEnviroment"))
    with pytest.raises(ScenarioError, match="unknown FMU 'RigidEnviroment'; did you mean "
                                            "'RigidEnvironment'"):
        build_system(S.load(f))


def test_all_problems_are_collected(fmus, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(scenario_text(fmus, record=["plant.nope", "environment.nope"],
                               env_params="nope = 1.0"))
    with pytest.raises(ScenarioError, match=r"\(and 2 more problems\)") as e:
        build_system(S.load(f))
    assert len(e.value.problems) == 3


def test_project_fmus_come_from_the_builder_or_a_folder(fmus, tmp_path):
    import shutil

    from cosim.builders.pyfmu import BuildError
    text = scenario_text(fmus).replace(f'"{fmus["StandInWall"]}"', '"RigidEnvironment"')
    f = tmp_path / "p.toml"
    f.write_text(text)
    sc = S.load(f)
    d = tmp_path / "prebuilt"
    d.mkdir()
    with pytest.raises(ScenarioError, match=r"fmus.environment.fmu: FMU 'RigidEnvironment' "
                                            r"is missing: no .*prebuilt/RigidEnvironment.fmu"):
        build_system(sc, fmu_dir=d)
    shutil.copy(fmus["StandInWall"], d / "RigidEnvironment.fmu")
    assert build_system(sc, fmu_dir=d).fmus["environment"].model_identifier == "StandInWall"

    asked = []

    def builder(names):
        asked.extend(names)
        return {n: d / f"{n}.fmu" for n in names}

    build_system(sc, builder=builder)
    assert asked == ["RigidEnvironment"]

    def broken(names):
        raise BuildError("building fpm_rigid_env_slave.py failed: SyntaxError: bad\nmore lines")

    with pytest.raises(ScenarioError, match=r"cannot build FMU 'RigidEnvironment': building "
                                            r"fpm_rigid_env_slave.py failed: SyntaxError: bad$"):
        build_system(sc, builder=broken)


def test_the_real_fmus_are_wired_by_the_contract_alone(built_fmus):
    from cosim.builders.pyfmu import SLAVES
    from fmus.common.ports import port_names
    paths = {n: built_fmus.path(n) for n in SLAVES}  # skips while a slave script is missing
    fmu_dir = paths["FlexibleManipulator"].parent
    for env in ("rigid", "deformable", "nonuniform"):
        sc = S.resolve("rigid-30s")
        from cosim.engine.system import ENVIRONMENTS
        sc = sc.with_fmu("environment", ENVIRONMENTS[env])
        system = build_system(sc, fmu_dir=fmu_dir)
        assert system.order == ["plant", "controller", "environment"]
        connected = {c.target.key for c in system.connections}
        for kind, inst in (("plant", "plant"), ("controller", "controller"),
                           ("environment", "environment")):
            for name in port_names(kind, "input", extras=False):
                assert f"{inst}.{name}" in connected, (env, inst, name)
        assert all(c.source.unit and c.source.unit == c.target.unit for c in system.connections
                   if c.source.type == "Real")
        # the controller's optional external references are the only inputs left free
        assert set(system.unconnected) <= {"controller.x_ref", "controller.force_ref"}


def test_an_input_read_only_behind_its_switch_is_open_while_the_switch_is_off(built_fmus):
    """The controller reads x_ref only with use_external_x_ref: left unconnected with the
    switch off, it is not refused; switched on with nothing to drive it, it is."""
    import dataclasses
    fmu_dir = built_fmus.path("HybridController").parent
    sc = dataclasses.replace(S.resolve("rigid-30s"), open_inputs=())   # no [open]
    assert set(build_system(sc, fmu_dir=fmu_dir).unconnected) == {"controller.x_ref",
                                                                  "controller.force_ref"}
    on = sc.with_parameters({"controller.use_external_x_ref": True})
    with pytest.raises(ScenarioError, match=r"fmus\.controller: inputs neither connected nor "
                                            r"given a value: controller\.x_ref;"):
        build_system(on, fmu_dir=fmu_dir)
    # the shipped file lists them in [open], which holds whatever the switch
    build_system(S.resolve("rigid-30s").with_parameters(
        {"controller.use_external_x_ref": True}), fmu_dir=fmu_dir)


def test_a_swapped_fmu_drops_the_recorded_variables_it_lacks(fmus, tmp_path):
    from fixtures.master.standins import OWN_PORTS_CONNECTIONS, build_own_ports
    f = tmp_path / "s.toml"
    f.write_text(scenario_text(fmus, connections=OWN_PORTS_CONNECTIONS,
                               record=["plant.tip_x", "controller.x_est"],
                               metrics='force_desired = "controller.f_ref_out"\n'
                                       'position_desired = "controller.x_ref_out"'))
    sc = S.load(f)
    with pytest.raises(ScenarioError, match="StandInController has no variable 'q1'"):
        build_system(sc)      # as written: the connections name the user's ports
    system = build_system(sc.with_fmu("controller", str(build_own_ports()), "--controller"))
    assert "controller.x_est" not in [p.key for p in system.record]
    assert "not recorded: controller.x_est (the FMU swapped in has no such variable)" in \
        system.warnings
    # written for the user's FMU, the same record is an error naming the variable
    f.write_text(f.read_text().replace(f'fmu = "{fmus["StandInController"]}"',
                                       f'fmu = "{build_own_ports()}"'))
    with pytest.raises(ScenarioError, match=r"record.variables\[1\]: controller.x_est: "
                                            r"StandInOwnPorts has no variable 'x_est'"):
        build_system(S.load(f))
