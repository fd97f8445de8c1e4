"""The native (C, no Python) FMUs of `cosim build --native` (docs/fmus.md): all five.

Each native FMU is held to its PythonFMU build: the same model description but for what a
C implementation changes, the same outputs as the Python slave for the same inputs (to
1e-9 relative; they agree bit for bit today), the same messages for bad parameters and
inputs, and the same records in every shipped scenario (the native set against the
PythonFMU set). Then it is used where Python is not: an empty environment
(`env -i`) in the project's C host, libcosim, FMPy's validation, a binary compiled by FMPy
from the FMU's own sources, and a driver built with AddressSanitizer,
UndefinedBehaviorSanitizer and LeakSanitizer that replays every shipped scenario's tip
trajectory (environments) and 200 instantiate/free cycles.
"""
from __future__ import annotations

import json
import math
import re
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from cosim.builders.native import NATIVE_MODELS, binary_names, build_native, fmi_headers
from cosim.builders.toolchain import DEFAULT_PLATFORMS
from fixtures.processes import HANG  # a hang guard, never a speed limit

pytestmark = pytest.mark.fmu

REPO = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
NATIVE = list(NATIVE_MODELS)
ENVS = [n for n in NATIVE if n.endswith("Environment")]
RTOL = 1e-9
H = 0.002


@pytest.fixture(scope="module")
def native_fmus(native_five):
    """The session's shared cross build (tests/conftest.py), built once for every module."""
    return {n: (native_five / f"{n}.fmu").resolve() for n in NATIVE}


def _slave_class(name):
    from fmus.plant.fpm_plant_slave import FlexibleManipulator
    from fmus.controller.fpm_controller_slave import HybridController
    from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
    from fmus.environment.fpm_nonuniform_env_slave import NonuniformEnvironment
    from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
    return {c.__name__: c for c in (RigidEnvironment, DeformableEnvironment,
                                    NonuniformEnvironment, HybridController,
                                    FlexibleManipulator)}[name]


def _trajectory(x0, y0, n=2500):
    """Tip inputs that touch, press, slide both ways (turning over the groove) and jump
    4 mm along the surface now and then (advance_state's long path)."""
    rows = []
    for k in range(n):
        ph = k * H
        x = x0 + 0.02 * math.sin(3 * ph) + (0.004 if k % 500 == 7 else 0.0)
        y = y0 + 0.0005 - 0.002 * (1 + math.sin(5 * ph))
        rows.append((x, y, 0.06 * math.cos(3 * ph), -0.01 * math.cos(5 * ph)))
    return rows


def _close(a, b):
    return a == b or abs(a - b) <= RTOL * max(abs(a), abs(b))


# ---------------------------------------------------------------------------- build
@pytest.mark.parametrize("name", NATIVE)
def test_model_description_is_the_pythonfmu_one(name, native_fmus, built_fmus):
    with zipfile.ZipFile(built_fmus.path(name)) as z:
        py = ET.fromstring(z.read("modelDescription.xml"))
    with zipfile.ZipFile(native_fmus[name]) as z:
        files = set(z.namelist())
        nat = ET.fromstring(z.read("modelDescription.xml"))
    cs = nat.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    sources = [f.get("name") for f in cs.findall("SourceFiles/File")]
    model_c, included, _ = NATIVE_MODELS[name]
    model_c = Path(model_c).name
    assert sources == [model_c]  # one translation unit: it includes fmu_core.c and fmu2.c
    assert ({f"sources/{s}" for s in sources} | {f"sources/{Path(f).name}" for f in included}
            | {"sources/fmu2.c", "sources/fmu_core.c", "sources/fmu2.h",
               "sources/fmu_model.h", "sources/fmu_log.h", "sources/model_config.h",
               "sources/params_check.h",  # the declared parameters' checks (generated)
               *binary_names(name, DEFAULT_PLATFORMS),    # one binary per platform
               "modelDescription.xml"}) == files
    assert not any(f.endswith(".py") or f.startswith("resources/") for f in files)
    # the FMI headers come from FMPy, not from a copy in the FMU or the repository
    assert not any(Path(f).name.startswith("fmi2") for f in files)
    assert not list((REPO / "fmus").rglob("fmi2*.h"))
    assert (fmi_headers() / "fmi2Functions.h").is_file()
    # everything else is the PythonFMU build's
    for root in (py, nat):
        root.attrib.pop("generationTool")
        c = root.find("CoSimulation")
        c.attrib.pop("needsExecutionTool")
        for sf in c.findall("SourceFiles"):
            c.remove(sf)
        for el in root.iter():  # layout whitespace only
            el.text = el.tail = None
    assert ET.tostring(nat) == ET.tostring(py)


@pytest.mark.parametrize("name", NATIVE)
def test_fmpy_validate_finds_no_problem(name, native_fmus):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(native_fmus[name])) == []


def test_cli_names_an_unknown_fmu(tmp_path):
    from cosim.builders import native as native_build
    assert native_build.main(["--out", str(tmp_path), "NoSuchFMU"]) == 2
    assert set(native_build.NATIVE_MODELS) == set(native_build.pybuild.SLAVES)


def test_native_option_swaps_in_the_native_builds(built_fmus, tmp_path, monkeypatch):
    """`cosim run/check/compare/bench --native`: every project FMU with a native build is
    replaced by it (its scenario parameters kept), the others stay PythonFMU and are named."""
    import argparse

    import cosim
    from cosim.builders import pyfmu as pybuild
    from cosim import cli
    from cosim.formats.scenario import ScenarioError
    # from an empty folder: the native set goes beside the PythonFMU set's folder (the
    # checkout's build/, or the user's cache), not into ./build/ of the current folder
    share = tmp_path / "share"
    here = tmp_path / "empty"
    here.mkdir()
    monkeypatch.chdir(here)
    monkeypatch.setattr(pybuild, "DEFAULT_OUT", share / "fmus")
    monkeypatch.setattr(pybuild, "ensure_built",
                        lambda names: {n: built_fmus.path(n) for n in names})
    args = argparse.Namespace(environment="nonuniform", set=["environment.mu=0.3"],
                              stop=0.1, native=True, fmu_dir=None)
    sc = cli._load(args, "rigid-15s")
    env = sc.instance("environment")
    assert Path(env.fmu) == share / "fmus-native/NonuniformEnvironment.fmu"
    assert env.parameter_dict == {"mu": 0.3}
    assert Path(sc.instance("plant").fmu) == share / "fmus-native/FlexibleManipulator.fmu"
    assert list(here.iterdir()) == []
    result = cosim.run(sc, plot=False).result
    assert result.completed and len(result.time) == 51
    with pytest.raises(ScenarioError, match="--native and --fmus"):
        cli._load(argparse.Namespace(native=True, fmu_dir="x"), "rigid-15s")


# ---------------------------------------------------------------------------- same model
class _Native:
    """One native instance through FMPy (no pythonfmu involved)."""

    def __init__(self, path, name):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy.fmi2 import defaultCallbacks

        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.messages = []
        self.dir = extract(str(path))

        def log(_env, _name, status, _category, message):
            self.messages.append((status, message.decode()))

        self._log = fmi2CallbackLoggerTYPE(log)
        cb = fmi2CallbackFunctions()
        cb.logger = self._log
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        from ctypes import byref

        from fmpy.logging import addLoggerProxy  # formats the printf-style messages
        addLoggerProxy(byref(cb))
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=name, instanceName="env")
        self.fmu.instantiate(callbacks=cb, loggingOn=True)

    def call(self, fn, *args):
        """The FMI status of a call (FMPy raises on non-OK ones)."""
        from fmpy.fmi1 import FMICallException
        try:
            fn(*args)
        except FMICallException as e:
            return e.status
        return 0

    def values(self):
        out = []
        for v in self.outputs:
            get = self.fmu.getBoolean if v.type == "Boolean" else self.fmu.getReal
            out.append(get([v.valueReference])[0])
        return out

    def errors(self):
        msgs = [m for s, m in self.messages if s >= 3]
        self.messages.clear()
        return msgs

    def close(self):
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def _python_values(slave, outputs):
    out = []
    for v in outputs:
        get = slave.get_boolean if v.type == "Boolean" else slave.get_real
        out.append(get([v.valueReference])[0])
    return out


def _python_errors(slave):
    from pythonfmu.enums import Fmi2Status
    msgs = [m.msg for m in slave.log_queue if m.status == Fmi2Status.error]
    slave.log_queue.clear()
    return msgs


@pytest.mark.parametrize("name", ENVS)
def test_native_equals_the_python_slave_step_by_step(name, native_fmus):
    """The same inputs through the Python slave in this process and through the native FMU:
    every output at every step, and after an FMU state save, serialise, restore."""
    cls = _slave_class(name)
    py = cls(instance_name="env", resources=None)
    py.exit_initialization_mode()
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    ins = [nat.vr[n] for n in ("tip_x", "tip_y", "tip_vx", "tip_vy")]
    rows = _trajectory(py.surface_x, py.surface_y)
    worst, saved, py_saved, t = 0.0, None, None, 0.0
    trace_nat, trace_py = [], []
    assert _python_values(py, nat.outputs) == nat.values()  # initial outputs
    for k, u in enumerate(rows):
        if k == len(rows) // 2:
            saved = f.deSerializeFMUstate(f.serializeFMUstate(f.getFMUstate()))
            py_saved = py._get_fmu_state()
        f.setReal(ins, list(u))
        py.set_real(ins, list(u))
        f.doStep(t, H)
        assert py.do_step(t, H)
        t += H
        a, b = nat.values(), _python_values(py, nat.outputs)
        trace_nat.append(a)
        trace_py.append(b)
        for x, y in zip(a, b):
            if x != y:
                worst = max(worst, abs(x - y) / max(abs(x), abs(y)))
    assert worst <= RTOL, worst
    cut = nat.vr["cut_area"]
    if name != "RigidEnvironment":
        assert f.getReal([cut])[0] > 1e-5  # the blade did cut: the groove was exercised
    # replay the second half from the restored state: the same outputs again
    f.setFMUstate(saved)
    py._set_fmu_state(py_saved)
    t = H * (len(rows) // 2)
    for k in range(len(rows) // 2, len(rows)):
        f.setReal(ins, list(rows[k]))
        f.doStep(t, H)
        t += H
        assert nat.values() == trace_nat[k]
    assert not nat.errors() and not _python_errors(py)
    nat.close()


_BAD_PARAMETERS = {
    "RigidEnvironment": [dict(k_contact=-1.0), dict(damping_ratio=-0.5), dict(mu=-0.1),
                         dict(v_reg=0.0), dict(contact_mass=math.nan),
                         dict(surface_angle=math.inf), dict(k_contact=1e300, contact_mass=1e300)],
    "DeformableEnvironment": [dict(poisson_ratio=0.7), dict(cut_ratio=2.0),
                              dict(groove_s_max=-1.0), dict(groove_nodes=1),
                              dict(blade_length=1e-5), dict(youngs_modulus=0.0),
                              dict(hc_alpha=-1.0), dict(blade_height=0.0)],
    "NonuniformEnvironment": [dict(layer_thickness=0.05), dict(profile_amplitude=1.0),
                              dict(crush_strain=0.0), dict(object_modulus=-4e3),
                              dict(profile_wavelength=0.0), dict(layer_thickness=-1e-3),
                              dict(groove_nodes=2000000)],
}


@pytest.mark.parametrize("name", ENVS)
def test_bad_parameters_give_the_python_messages(name, native_fmus):
    cls = _slave_class(name)
    for bad in _BAD_PARAMETERS[name]:
        py = cls(instance_name="env", resources=None)
        nat = _Native(native_fmus[name], name)
        f = nat.fmu
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        for k, v in bad.items():
            if isinstance(v, int):
                py.set_integer([nat.vr[k]], [v])
                f.setInteger([nat.vr[k]], [v])
            else:
                py.set_real([nat.vr[k]], [v])
                f.setReal([nat.vr[k]], [v])
        # the outputs read in initialisation mode say it too
        nat.values()
        _python_values(py, nat.outputs)
        assert nat.errors() == _python_errors(py), bad
        py.exit_initialization_mode()
        status = nat.call(f.exitInitializationMode)
        expected = _python_errors(py)
        assert expected and expected[0].startswith("env: parameter "), (bad, expected)
        assert nat.errors() == expected, bad
        # pythonfmu returns OK from a failed exit of initialisation (its C++ ignores the
        # slave's result); the native FMU says fmi2Error at once
        assert status == 3
        assert not py.do_step(0.0, H)
        assert nat.call(f.doStep, 0.0, H) == 3
        assert nat.errors() == _python_errors(py)
        nat.close()


@pytest.mark.parametrize("name", ENVS)
def test_nonfinite_inputs_give_the_python_messages_and_keep_outputs(name, native_fmus):
    cls = _slave_class(name)
    py = cls(instance_name="env", resources=None)
    py.exit_initialization_mode()
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    ins = [nat.vr[n] for n in ("tip_x", "tip_y", "tip_vx", "tip_vy")]
    good = [py.surface_x + 1e-3, py.surface_y - 1e-3, 0.01, -0.001]
    for s in (f, py):
        s.setReal(ins, good) if s is f else s.set_real(ins, good)
    assert nat.call(f.doStep, 0.0, H) == 0 and py.do_step(0.0, H)
    last = nat.values()
    assert last == _python_values(py, nat.outputs)
    for bad in ([math.nan, good[1], good[2], good[3]],
                [good[0], math.inf, good[2], -math.inf],
                [good[0], good[1], math.nan, math.nan]):
        f.setReal(ins, bad)
        py.set_real(ins, bad)
        assert nat.values() == last == _python_values(py, nat.outputs)
        assert nat.errors() == _python_errors(py)
        assert nat.call(f.doStep, H, H) == 3  # fmi2Error: retrying cannot mend it
        assert not py.do_step(H, H)
        assert nat.errors() == _python_errors(py)
        assert nat.values() == last
    f.setReal(ins, good)
    assert nat.call(f.doStep, H, H) == 0
    nat.close()


@pytest.mark.parametrize("name", ENVS)
def test_call_sequence_and_steps_are_checked(name, native_fmus):
    """FMI 2.0 call sequences (docs/fmus.md): a call in the wrong state and a
    non-positive step are fmi2Error with a message, and change nothing."""
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert nat.call(f.doStep, 0.0, H) == 3
    assert nat.errors() == ["env: fmi2DoStep is not allowed in the instantiated state "
                            "(before fmi2EnterInitializationMode)"]
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    before = nat.values()
    for h in (0.0, -0.002, -0.1, math.nan, math.inf):
        assert nat.call(f.doStep, 0.0, h) == 3
        [msg] = nat.errors()
        assert "communication step size" in msg and "is not a finite number > 0" in msg
    assert nat.values() == before
    assert nat.call(f.setReal, [nat.vr["gap"]], [1.0]) == 3
    assert nat.errors() == ["env: fmi2SetReal: gap is an output; it cannot be set"]
    assert nat.call(f.setReal, [nat.vr["surface_y"]], [1.0]) == 3
    assert "parameter surface_y is fixed" in nat.errors()[0]
    assert nat.call(f.getReal, [10_000], ) == 3
    nat.errors()
    assert nat.call(f.doStep, 0.0, H) == 0
    f.terminate()
    assert nat.call(f.doStep, H, H) == 3
    assert nat.errors() == ["env: fmi2DoStep is not allowed in the terminated state"]
    nat.close()


_CTRL_INPUTS = ("theta1", "theta2", "theta3", "theta4", "ft_fx", "ft_fy", "ft_fz", "ft_mx",
                "ft_my", "ft_mz")


def _controller_inputs(theta0, k, h):
    """Joint angles swinging about the work point and a sensor that presses and bends."""
    t = k * h
    return ([theta0[i] + 0.01 * math.sin(0.3 * t * (i + 1)) for i in range(4)]
            + [0.0, -0.1 * math.sin(t), 0.02, 0.03 * (1 + math.sin(t)), 0.0, 0.0])


def _started(nat, py, **params):
    f = nat.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in params.items():
        vr = nat.vr[k]
        if isinstance(v, str):
            f.setString([vr], [v])
            py.set_string([vr], [v])
        elif isinstance(v, bool):
            f.setBoolean([vr], [v])
            py.set_boolean([vr], [v])
        elif isinstance(v, int):
            f.setInteger([vr], [v])
            py.set_integer([vr], [v])
        else:
            f.setReal([vr], [v])
            py.set_real([vr], [v])
    py.exit_initialization_mode()
    return nat.call(f.exitInitializationMode)


@pytest.mark.parametrize("h, params", [
    (0.002, {}),
    (0.001, dict(scheme="original", hold_initial_zeta=False, tau_max=0.05)),
    (0.002, dict(x_waypoints="0:0.28, 1.5:0.3; 3:0.29", force_waypoints=" 0:0, 1:0.2, 2:0.1 ",
                 use_external_force_ref=False, force_levels=2)),
    (0.0005, dict(use_external_x_ref=True, use_external_force_ref=True, surface_angle=0.1)),
    # a 2 ms step as libcosim hands it over (integer nanoseconds): snapped to 2 ms by both
    (0.0019999999999999983, {}),
])
def test_native_controller_equals_the_python_slave(h, params, native_fmus):
    """The controller through every sample and between samples (h < sample_period), both
    schemes, saturation, custom and external references; FMU state save and restore."""
    name = "HybridController"
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert _started(nat, py, **params) == 0
    assert _python_values(py, nat.outputs) == nat.values()  # initial outputs
    ins = [nat.vr[n] for n in _CTRL_INPUTS]
    refs = [nat.vr["x_ref"], nat.vr["force_ref"]]
    theta0 = [py.theta1, py.theta2, py.theta3, py.theta4]
    n = int(round(6.0 / h))
    trace, times, saved, py_saved, t, saturated = [], [], None, None, 0.0, False
    for k in range(n):
        times.append(t)
        if k == n // 2:
            saved = f.deSerializeFMUstate(f.serializeFMUstate(f.getFMUstate()))
            py_saved = py._get_fmu_state()
        u = _controller_inputs(theta0, k, h)
        r = [0.28 + 0.01 * math.sin(k * h), 0.2 * (1 - math.cos(k * h))]
        for s_ in (f, py):
            (s_.setReal if s_ is f else s_.set_real)(ins + refs, u + r)
        f.doStep(t, h)
        assert py.do_step(t, h)
        t += h
        a, b = nat.values(), _python_values(py, nat.outputs)
        assert all(_close(x, y) for x, y in zip(a, b)), (k, a, b)
        saturated |= bool(a[-1])
        trace.append(a)
    if params.get("tau_max"):
        assert saturated
    f.setFMUstate(saved)
    py._set_fmu_state(py_saved)
    for k in range(n // 2, n):
        u = _controller_inputs(theta0, k, h)
        r = [0.28 + 0.01 * math.sin(k * h), 0.2 * (1 - math.cos(k * h))]
        f.setReal(ins + refs, u + r)
        f.doStep(times[k], h)
        assert nat.values() == trace[k]
    assert not nat.errors() and not _python_errors(py)
    nat.close()


def test_a_first_sample_of_zero_angles_takes_the_initial_readings_in_both_builds(native_fmus):
    """FMPy's SSP runner starts every connector at 0.0 and exchanges only after the first
    step: the first sample's four joint angles are exactly 0.0, no pose of the manipulator.
    Both builds take the readings of the initialisation for it (then the inputs as given)."""
    name = "HybridController"
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert _started(nat, py) == 0
    ins = [nat.vr[n] for n in _CTRL_INPUTS]
    theta0 = [py.theta1, py.theta2, py.theta3, py.theta4]
    h, t = 0.002, 0.0
    for k in range(50):
        u = [0.0] * 10 if k == 0 else _controller_inputs(theta0, k, h)
        for s_ in (f, py):
            (s_.setReal if s_ is f else s_.set_real)(ins, u)
        f.doStep(t, h)
        assert py.do_step(t, h)
        t += h
        a, b = nat.values(), _python_values(py, nat.outputs)
        assert all(math.isfinite(x) for x in a), (k, a)
        assert all(_close(x, y) for x, y in zip(a, b)), (k, a, b)
    assert not nat.errors() and not _python_errors(py)
    nat.close()


_BAD_CONTROLLER = [
    dict(sample_period=0.0), dict(model_L1=-0.1), dict(model_psi=math.inf), dict(model_EI=0.0),
    dict(kp_p=-1.0), dict(force_min=-0.01), dict(observer_bandwidth=-5.0), dict(scheme="bogus"),
    dict(scheme="it's"), dict(x_waypoints="0:0.28, 2"), dict(x_waypoints=" ;, "),
    dict(force_waypoints="0:0, 1:nan"), dict(force_waypoints="1:0, 0:0.1"),
    dict(force_waypoints="0:0:1"), dict(duration=0.0), dict(force_levels=0),
    dict(force_start_fraction=0.9), dict(force_ramp_time=-1.0), dict(zeta_ref=math.nan),
]


def test_controller_step_size_and_inputs_give_the_python_messages(native_fmus):
    name = "HybridController"
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert _started(nat, py) == 0
    for h in (0.003, 0.0015, 0.0025):  # neither a multiple nor a divisor of 2 ms
        assert nat.call(f.doStep, 0.0, h) == 3  # fmi2Error: retrying cannot mend it
        assert not py.do_step(0.0, h)
        assert nat.errors() == _python_errors(py) != []
    before = nat.values()
    f.setReal([nat.vr["theta2"]], [math.nan])
    py.set_real([nat.vr["theta2"]], [math.nan])
    assert nat.call(f.doStep, 0.0, H) == 3
    assert not py.do_step(0.0, H)
    assert nat.errors() == _python_errors(py) != []
    assert nat.values() == before
    nat.close()


def _plant_inputs(k, h, tip, y0):
    """Torques that swing the arm and a rigid surface 0.5 mm under the start tip, its law
    reported at a point off the tip, on a slope (the plant re-bases it)."""
    tip_x, tip_y = tip
    return dict(tau1=0.01 * math.sin(k * h), tau2=-0.01, tau3=0.005, tau4=0.0,
                gap=tip_y - (y0 - 0.0005), normal_x=0.0, normal_y=1.0,
                stiffness=1e4 if tip_y < y0 - 0.0005 + 1e-4 else 0.0, damping=10.0,
                friction_coefficient=0.1, cutting_force=0.01, law_x=tip_x - 1e-4,
                law_y=tip_y + 1e-5, gap_slope=0.2)


@pytest.mark.parametrize("params", [
    {}, dict(layout="equal", n_s=3, substeps=2, encoder_ppr=0),
    dict(hold_arm=True, gravity_y=-9.81, tau_max=0.004),
])
def test_native_plant_equals_the_python_slave(params, native_fmus):
    """The plant stepped through contact, friction and cutting with the law re-based,
    both beam layouts, exact and quantised encoders, a held arm with in-plane gravity,
    torque saturation; FMU state save, serialise, restore."""
    name = "FlexibleManipulator"
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert _started(nat, py, **params) == 0
    assert _python_values(py, nat.outputs) == nat.values()  # initial pose and outputs
    vr_tip = [nat.vr["tip_x"], nat.vr["tip_y"]]
    y0 = f.getReal(vr_tip)[1]
    trace, saved, py_saved, t, h, n = [], None, None, 0.0, 0.002, 1500
    for k in range(n):
        if k == n // 2:
            saved = f.deSerializeFMUstate(f.serializeFMUstate(f.getFMUstate()))
            py_saved = py._get_fmu_state()
        u = _plant_inputs(k, h, f.getReal(vr_tip), y0)
        vrs = [nat.vr[x] for x in u]
        f.setReal(vrs, list(u.values()))
        py.set_real(vrs, list(u.values()))
        f.doStep(k * h, h)
        assert py.do_step(k * h, h)
        a, b = nat.values(), _python_values(py, nat.outputs)
        assert all(_close(x, y) for x, y in zip(a, b)), (k, a, b)
        trace.append((a, u))
    assert any(u["stiffness"] > 0 for _, u in trace)  # it touched
    f.setFMUstate(saved)
    for k in range(n // 2, n):
        u = trace[k][1]
        f.setReal([nat.vr[x] for x in u], list(u.values()))
        f.doStep(k * h, h)
        assert nat.values() == trace[k][0]
    assert not nat.errors() and not _python_errors(py)
    nat.close()


_BAD_PLANT = [
    dict(L1=-0.1), dict(psi=math.inf), dict(beam_E=0.0), dict(link_density=-1.0),
    dict(link_width=0.0, damping_ratio=-0.1, gravity_x=math.nan), dict(n_s=0),
    dict(layout="cubic"), dict(contact_coupling="magic"), dict(encoder_ppr=-1),
    dict(counts_per_pulse=0), dict(substeps=0), dict(substeps=1001), dict(max_step=0.0),
    dict(max_step=2.0, substeps=0), dict(tip_x0=0.9), dict(tip_y0=-0.3, zeta0=1.0),
    dict(n_s=201), dict(n_s=20000),
]


@pytest.mark.parametrize("name, bad", [("HybridController", b) for b in _BAD_CONTROLLER]
                         + [("FlexibleManipulator", b) for b in _BAD_PLANT],
                         ids=lambda v: ",".join(v) if isinstance(v, dict) else v)
def test_bad_controller_and_plant_parameters_give_the_python_messages(name, bad, native_fmus):
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    status = _started(nat, py, **bad)
    expected = _python_errors(py)
    assert expected and expected[0].startswith("env: "), (bad, expected)
    assert nat.errors() == expected, bad
    assert status == 3  # pythonfmu: fmi2OK, the error only in the log (see above)
    assert not py.do_step(0.0, H)
    assert nat.call(nat.fmu.doStep, 0.0, H) == 3
    assert nat.errors() == _python_errors(py)
    nat.close()


@pytest.mark.parametrize("h", [0.05, 1.0, 1e-10, 500.0])
def test_native_plant_takes_long_and_refuses_unresolvable_steps_as_the_python_slave(h,
                                                                                      native_fmus):
    """A step longer than max_step is taken as equal steps of at most max_step,
    the law re-based to the tip at each one's start; shorter than 1 ns or longer than
    100000 max_step is refused, with the same message in both builds."""
    name = "FlexibleManipulator"
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert _started(nat, py) == 0
    vr_tip = [nat.vr["tip_x"], nat.vr["tip_y"]]
    y0 = f.getReal(vr_tip)[1]
    t = 0.0
    for k in range(3):
        u = _plant_inputs(k, 0.002, f.getReal(vr_tip), y0)
        u["stiffness"] = 1e4  # in contact: the law is re-based inside the long step
        vrs = [nat.vr[x] for x in u]
        f.setReal(vrs, list(u.values()))
        py.set_real(vrs, list(u.values()))
        status = nat.call(f.doStep, t, h)
        ok = py.do_step(t, h)
        assert (status == 0) == ok, (h, status, _python_errors(py))
        if not ok:
            errors = nat.errors()
            assert errors and errors == _python_errors(py), (h, errors)
            break
        t += h
        a, b = nat.values(), _python_values(py, nat.outputs)
        assert all(_close(x, y) for x, y in zip(a, b)), (k, a, b)
    nat.close()


def test_plant_refuses_what_the_native_build_lacks(native_fmus):
    """The F/T noise (numpy's generator) and the naive force_hold coupling stay PythonFMU
    only: refused at initialisation, by name."""
    name = "FlexibleManipulator"
    for bad, word in ((dict(noise_force=0.01), "noise"),
                      (dict(contact_coupling="force_hold"), "force_hold")):
        py = _slave_class(name)(instance_name="env", resources=None)
        nat = _Native(native_fmus[name], name)
        assert _started(nat, py, **bad) == 3
        [msg] = nat.errors()
        assert word in msg and "not in the native build" in msg
        nat.close()


@pytest.mark.parametrize("k", [2, 5])
def test_controller_steps_of_k_samples_equal_the_python_slave_bit_for_bit(native_fmus, k):
    name = "HybridController"
    py = _slave_class(name)(instance_name="env", resources=None)
    nat = _Native(native_fmus[name], name)
    f = nat.fmu
    assert _started(nat, py) == 0
    h = k * H
    vr = [nat.vr["ft_fy"], nat.vr["ft_mx"]]
    for i in range(10):  # inputs changed once per step, held over its k samples
        u = [-0.02 - 0.002 * i, 0.005 + 0.0005 * i]
        f.setReal(vr, u)
        py.set_real(vr, u)
        assert nat.call(f.doStep, i * h, h) == 0 and py.do_step(i * h, h)
        assert nat.values() == _python_values(py, nat.outputs)
    assert py._k == 10 * k
    nat.close()


def test_plant_bad_contact_inputs_give_the_python_messages(native_fmus):
    name = "FlexibleManipulator"
    for bad in (dict(stiffness=-1.0), dict(damping=-2.0), dict(stiffness=10.0, normal_y=3.0),
                dict(law_x=math.nan), dict(tau3=math.inf)):
        py = _slave_class(name)(instance_name="env", resources=None)
        nat = _Native(native_fmus[name], name)
        assert _started(nat, py) == 0
        vrs = [nat.vr[x] for x in bad]
        nat.fmu.setReal(vrs, list(bad.values()))
        py.set_real(vrs, list(bad.values()))
        before = nat.values()
        assert nat.call(nat.fmu.doStep, 0.0, H) == 3  # fmi2Error
        assert not py.do_step(0.0, H)
        assert nat.errors() == _python_errors(py) != [], bad
        assert nat.values() == before
        nat.close()


# ---------------------------------------------------------------------------- elsewhere
def _cc():
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("needs a C compiler on Linux")
    return cc


def test_runs_in_the_c_host_with_an_empty_environment(native_fmus, tmp_path):
    host = tmp_path / "fmi2_host"
    subprocess.run([_cc(), "-O1", "-o", str(host), str(FIXTURES / "fmi2_host.c"), "-ldl"],
                   check=True, capture_output=True)
    for name in ("FlexibleManipulator", "HybridController", "DeformableEnvironment"):
        path = native_fmus[name]
        unz = tmp_path / name
        with zipfile.ZipFile(path) as z:
            z.extractall(unz)
            root = ET.fromstring(z.read("modelDescription.xml"))
        out = ("normal_y" if name in ENVS else "tau1" if name == "HybridController"
               else "tip_y")
        vr = next(sv.get("valueReference") for sv in root.iter("ScalarVariable")
                  if sv.get("name") == out)
        r = subprocess.run(["env", "-i", str(host), str(unz), name, root.get("guid"), "0.1",
                            "0.002", vr], capture_output=True, text=True, timeout=HANG)
        assert r.returncode == 0, r.stderr
        # the Python slave through the same 50 steps from its defaults
        py = _slave_class(name)(instance_name="host", resources=None)
        py.exit_initialization_mode()
        for k in range(50):
            assert py.do_step(k * 0.002, 0.002)
        want = py.get_real([int(vr)])[0]
        words = r.stdout.split()
        assert words[0] == "t=0.1" and _close(float(words[1].split("=")[1]), want), words


_LIBCOSIM = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
ex = CosimExecution.from_step_size(step_size=2_000_000)  # 2 ms in ns
idx = ex.add_local_slave(CosimLocalSlave(fmu_path=sys.argv[1], instance_name="environment"))
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
v = {x.name.decode(): x.reference for x in ex.slave_variables(idx)}
inputs = json.loads(sys.argv[2])
for name, value in inputs.items():
    ex.real_initial_value(idx, v[name], value)
ok = ex.simulate_until(target_time=100_000_000)
names = json.loads(sys.argv[3])
print("RESULT", json.dumps(dict(ok=bool(ok),
                               values=obs.last_real_values(idx, [v[n] for n in names]))))
"""


def test_runs_in_libcosim_without_python_variables(native_fmus):
    """libcosim (libcosimpy) loads and steps each native FMU with no LD_PRELOAD,
    PYTHONHOME or PYTHONPATH: the environments give the Python model's contact law, the
    controller and the plant the Python slaves' outputs."""
    pytest.importorskip("libcosimpy")
    from fmus.environment import contact
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    builders = {"RigidEnvironment": contact.rigid_params,
                "DeformableEnvironment": contact.deformable_params,
                "NonuniformEnvironment": contact.nonuniform_params}
    names = ["gap", "stiffness", "damping", "force_x", "force_y", "force_normal",
             "penetration"]
    for name in ENVS:
        path = native_fmus[name]
        p = builders[name]()
        u = dict(tip_x=p.surface.x0 + 1e-3, tip_y=p.surface.y0 - 1e-3, tip_vx=0.01,
                 tip_vy=-0.002)
        r = subprocess.run([sys.executable, "-c", _LIBCOSIM, str(path), json.dumps(u),
                            json.dumps(names)], capture_output=True, text=True, timeout=HANG,
                           env=env)
        assert r.returncode == 0, r.stderr[-2000:]
        line = next(ln for ln in r.stdout.splitlines() if ln.startswith("RESULT "))
        out = json.loads(line[len("RESULT "):])
        assert out["ok"]
        # the tip stays put: no cut, the report is the Python law's at this point
        ref = contact.evaluate(p, contact.new_state(p), u["tip_x"], u["tip_y"], u["tip_vx"],
                               u["tip_vy"])
        assert ref.force_normal > 0.01
        for n, got in zip(names, out["values"]):
            assert _close(got, getattr(ref, n)), (name, n, got, getattr(ref, n))
    # the controller and the plant from their defaults over 50 steps, as the Python slaves
    for name, outs in (("HybridController", ["tau1", "tau2", "tau3", "tau4", "x_des", "x_est",
                                             "zeta_est"]),
                       ("FlexibleManipulator", ["theta1", "tip_x", "tip_y", "tip_vy", "zeta",
                                                "energy"])):
        r = subprocess.run([sys.executable, "-c", _LIBCOSIM, str(native_fmus[name]), "{}",
                            json.dumps(outs)], capture_output=True, text=True, timeout=HANG,
                           env=env)
        assert r.returncode == 0, r.stderr[-2000:]
        line = next(ln for ln in r.stdout.splitlines() if ln.startswith("RESULT "))
        got = json.loads(line[len("RESULT "):])["values"]
        py = _slave_class(name)(instance_name="env", resources=None)
        py.exit_initialization_mode()
        for k in range(50):
            assert py.do_step(k * 0.002, 0.002)
        vr = {v.name: v.value_reference for v in py.vars.values()}
        want = [py.get_real([vr[n]])[0] for n in outs]
        assert any(abs(x) > 1e-6 for x in want[:4])
        assert all(_close(a, b) for a, b in zip(got, want)), (name, got, want)


def test_fmpy_compiles_the_sources_to_the_same_model(native_fmus, tmp_path):
    """FMPy's source-FMU support (CMake over <SourceFiles>) builds each FMU's binary from its
    own sources; the recompiled plant, controller and deformable environment run
    deformable-15s (contact, cutting) to the same records as the shipped binaries."""
    from fmpy.build import build_platform_binary

    from cosim.formats import scenario
    from cosim.engine.master import run_system
    from cosim.engine.system import build_system
    rebuilt = tmp_path / "rebuilt"
    rebuilt.mkdir()
    for name in ("FlexibleManipulator", "HybridController", "DeformableEnvironment"):
        path = native_fmus[name]
        unz = tmp_path / name
        with zipfile.ZipFile(path) as z:
            z.extractall(unz)
        (unz / "binaries" / "linux64" / f"{name}.so").unlink()
        (tmp_path / f"cmake-{name}").mkdir()
        build_platform_binary(unz, build_dir=tmp_path / f"cmake-{name}")
        assert (unz / "binaries" / "linux64" / f"{name}.so").is_file()
        with zipfile.ZipFile(rebuilt / f"{name}.fmu", "w") as z:
            for f in unz.rglob("*"):
                if f.is_file():
                    z.write(f, f.relative_to(unz).as_posix())
    sc = scenario.resolve("deformable-15s").with_simulation(stop=6.0)
    runs = [run_system(build_system(sc, fmu_dir=d), progress=False)
            for d in (Path(next(iter(native_fmus.values()))).parent, rebuilt)]
    assert all(r.completed for r in runs)
    assert runs[0].column("environment.force_normal").max() > 0.05
    np.testing.assert_allclose(runs[1].data, runs[0].data, rtol=RTOL, atol=0)


# ---------------------------------------------------------------------------- scenarios
_RUN_SCENARIOS = r"""
import json, os, sys
import numpy as np
from cosim.formats import scenario
from cosim.engine.master import run_system
from cosim.engine.system import build_system
out = {}
for name in sys.argv[3].split(","):
    for label, d in (("pythonfmu", sys.argv[1]), ("native", sys.argv[2])):
        sc = scenario.resolve(name)
        system = build_system(sc, fmu_dir=__import__("pathlib").Path(d))
        r = run_system(system, progress=False)
        np.save(os.path.join(sys.argv[4], f"{name}.{label}.npy"), r.data)
        out[f"{name}.{label}"] = dict(status=r.status, names=r.names, rows=len(r.time))
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)  # PythonFMU binaries: no teardown in dlclose
"""


@pytest.fixture(scope="module")
def scenario_runs(native_fmus, built_fmus, tmp_path_factory):
    """Every shipped scenario at full length, with the PythonFMU set and with the native
    set (one process for all runs).
    Returns (scenario names, run info, folder of the records)."""
    from cosim.formats import scenario
    out = tmp_path_factory.mktemp("scenario_runs")
    mixed = out / "mixed"
    mixed.mkdir()
    for n, p in native_fmus.items():
        os.symlink(p, mixed / f"{n}.fmu")
    names = list(scenario.shipped())
    py_dir = built_fmus.path("FlexibleManipulator").parent
    r = subprocess.run([sys.executable, "-c", _RUN_SCENARIOS, str(py_dir), str(mixed),
                        ",".join(names), str(out)], capture_output=True, text=True,
                       timeout=HANG, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    return names, json.loads(r.stdout.strip().splitlines()[-1]), out


def test_every_shipped_scenario_gives_the_same_records(scenario_runs):
    """Equal records to 1e-9 relative at every communication point."""
    names, info, out = scenario_runs
    for name in names:
        a, b = info[f"{name}.pythonfmu"], info[f"{name}.native"]
        assert a["status"] == b["status"] == "completed", (name, a, b)
        da = np.load(out / f"{name}.pythonfmu.npy")
        db = np.load(out / f"{name}.native.npy")
        assert da.shape == db.shape and da.shape[0] == a["rows"] > 1000
        np.testing.assert_allclose(db, da, rtol=RTOL, atol=0, err_msg=name)


@pytest.mark.parametrize("name", NATIVE)
def test_sanitizers_find_nothing_across_scenarios_and_200_cycles(name, native_fmus,
                                                                 scenario_runs, tmp_path):
    """ASan + UBSan + LeakSanitizer over the FMU's own sources: for an environment every
    shipped scenario's tip trajectory (recorded in scenario_runs) and a synthetic one that
    cuts deep, for the controller a synthetic sensor trajectory; then bad inputs, refused
    steps, wrong calls, state round trips, and 200 instantiate/free cycles in one process,
    with no leak."""
    cc = _cc()
    with zipfile.ZipFile(native_fmus[name]) as z:
        for f in z.namelist():
            if f.startswith("sources/"):
                z.extract(f, tmp_path)
    src = tmp_path / "sources"
    exe = tmp_path / "driver"
    r = subprocess.run([cc, "-g", "-O1", "-fsanitize=address,undefined",
                        "-fno-sanitize-recover=undefined", "-ffp-contract=off", "-std=c99",
                        "-D_DEFAULT_SOURCE", "-I", str(src), "-I", str(fmi_headers()),
                        "-o", str(exe), str(FIXTURES / "native_fmu_driver.c"),
                        str(src / Path(NATIVE_MODELS[name][0]).name), "-lm"],
                       capture_output=True, text=True)
    if r.returncode != 0 and "sanitize" in r.stderr:
        pytest.skip(f"the compiler has no sanitizers: {r.stderr.strip()[:200]}")
    assert r.returncode == 0, r.stderr
    names, info, out = scenario_runs
    files = [tmp_path / "synthetic.txt"]
    if name == "FlexibleManipulator":  # tau1..4, the law, law_x, law_y: touching, sliding
        y0 = 0.17494247692026899
        rows = []
        for k in range(1500):
            u = _plant_inputs(k, H, (0.2801184896238298, y0 - 0.0006 * math.sin(k * H)), y0)
            rows.append(list(u.values()))
        np.savetxt(files[0], np.array(rows), fmt="%.17g")
        names = []
    elif name not in ENVS:  # the controller: theta1..4, ft_*, x_ref, force_ref
        py = _slave_class(name)(instance_name="x", resources=None)
        theta0 = [py.theta1, py.theta2, py.theta3, py.theta4]
        rows = [_controller_inputs(theta0, k, H) + [0.28, 0.1] for k in range(3000)]
        np.savetxt(files[0], np.array(rows), fmt="%.17g")
        names = []
    else:
        x0, y0 = 0.2801184896238298, 0.17494247692026899
        np.savetxt(files[0], np.array(_trajectory(x0, y0)), fmt="%.17g")
    for sc in names:
        cols = [info[f"{sc}.native"]["names"].index(f"plant.{c}")
                for c in ("tip_x", "tip_y", "tip_vx", "tip_vy")]
        files.append(tmp_path / f"{sc}.txt")
        np.savetxt(files[-1], np.load(out / f"{sc}.native.npy")[:, cols], fmt="%.17g")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    for i, f in enumerate(files):
        cycles = "200" if i == 0 else "2"
        r = subprocess.run([str(exe), str(f), cycles], capture_output=True, text=True,
                           timeout=HANG, env=env)
        assert r.returncode == 0, (f.name, r.stderr[-3000:])
        assert r.stdout.startswith("ok "), r.stdout
        assert "runtime error" not in r.stderr and "Sanitizer" not in r.stderr, r.stderr


def test_cosim_build_native_says_what_it_compiles_on_stderr(built_fmus, tmp_path):
    """A cold zig cache makes the first build take minutes: a line per FMU and platform
    before and after each compile, on stderr (stdout keeps its one line per FMU)."""
    py = built_fmus.path("RigidEnvironment").parent
    script = ("import sys\nfrom cosim.builders import native, pyfmu\n"
              f"pyfmu.ensure_built = lambda names: {{n: pyfmu.Path({str(py)!r}) / (n + '.fmu') "
              "for n in names}\n"
              "from cosim import cli\n"
              "code = cli.main(sys.argv[1:])\nimport os; sys.stdout.flush(); "
              "sys.stderr.flush(); os._exit(code)\n")
    r = subprocess.run([sys.executable, "-c", script, "build", "--native", "--force",
                        "--platforms", "linux64", "--out", str(tmp_path), "RigidEnvironment"],
                       capture_output=True, text=True, timeout=HANG)  # a hang guard only
    assert r.returncode == 0, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines[0] == "compiling RigidEnvironment (FMI 2.0) for linux64 ..."
    assert re.fullmatch(r"compiled RigidEnvironment \(FMI 2\.0\) for linux64 in \d+\.\d s",
                        lines[1]), r.stderr
    assert len(lines) == 2 and "RigidEnvironment" in r.stdout and "compil" not in r.stdout


def test_the_compile_lines_are_for_cosim_build_only(monkeypatch):
    """cosim build --native sets the report for itself: a later command in the same
    process (an export with --native) prints no compile lines."""
    from cosim import api, cli
    from cosim.builders import native as nb
    monkeypatch.setattr(api, "build", lambda *a, **k: {})
    assert nb.report is None
    cli.main(["build", "--native", "--platforms", "linux64"])
    assert nb.report is None
