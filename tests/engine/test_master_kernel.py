"""The C stepping kernel against the Python loop: the same records bit for bit, the same
failures, interruptions and divergence stops (cosim/engine/kernel.py)."""
import ctypes
import os
import signal
import threading

import numpy as np
import pytest

from cosim.builders.native import NATIVE_MODELS, build_native, use_native
from cosim.builders.pyfmu import SLAVES
from cosim.engine import kernel as K
from cosim.engine.master import Master, run_system
from cosim.engine.system import build_system
from cosim.formats import scenario as S
from fixtures.master.standins import build_standins, scenario_file

pytestmark = pytest.mark.fmu
SCENARIOS = sorted(S.shipped())
CASES = [("gauss-seidel", "local-impedance"), ("jacobi", "local-impedance"),
         ("gauss-seidel", "iterative"), ("jacobi", "iterative")]


@pytest.fixture(scope="module")
def native_dir(tmp_path_factory):
    # this machine's binary only: the tests run them here (tests/builders/test_platforms.py
    # builds and checks the others)
    from cosim.builders.toolchain import host_platform
    built = build_native(list(NATIVE_MODELS), tmp_path_factory.mktemp("native"),
                         platforms=(host_platform(),))
    return next(iter(built.values())).parent


@pytest.fixture(scope="module")
def python_dir(built_fmus):
    return next(iter(built_fmus.path(n) for n in SLAVES)).parent


def _both(sc, **kw):
    """(kernel run, Python loop run) of scenario sc."""
    a = run_system(build_system(sc, **kw))
    b = run_system(build_system(sc, **kw), kernel=False)
    return a, b


def _same(a, b):
    assert a.status == b.status and a.error == b.error and a.t_end == b.t_end
    assert a.names == b.names
    assert np.array_equal(a.time, b.time) and np.array_equal(a.data, b.data)
    assert a.warnings == b.warnings and a.iterations == b.iterations


def test_the_kernel_is_built_and_loaded():
    assert K.available(), K.reason()


@pytest.mark.parametrize("algorithm,coupling", CASES)
@pytest.mark.parametrize("name", SCENARIOS)
def test_native_set_records_are_the_python_loops_bit_for_bit(name, algorithm, coupling,
                                                             native_dir):
    sc, python = use_native(S.resolve(name).with_simulation(
        stop=S.resolve(name).simulation.start + 0.6, algorithm=algorithm, coupling=coupling),
        native_dir)
    assert not python
    a, b = _both(sc)
    assert a.loop == "kernel" and b.loop.startswith("python")
    _same(a, b)
    assert len(a.time) > 1


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_full_length_native_run_is_the_python_loops_bit_for_bit(algorithm, native_dir):
    sc, _ = use_native(S.resolve("rigid-30s").with_simulation(algorithm=algorithm), native_dir)
    a, b = _both(sc)
    assert a.loop == "kernel" and a.completed
    _same(a, b)
    assert len(a.time) == sc.simulation.n_steps + 1


@pytest.mark.slow
@pytest.mark.parametrize("algorithm,coupling", CASES)
@pytest.mark.parametrize("name", SCENARIOS)
def test_pythonfmu_set_records_are_the_python_loops_bit_for_bit(name, algorithm, coupling,
                                                                python_dir):
    sc = S.resolve(name)
    sc = sc.with_simulation(stop=sc.simulation.start + 0.3, algorithm=algorithm,
                            coupling=coupling)
    a, b = _both(sc, fmu_dir=python_dir)
    assert a.loop == "kernel"
    _same(a, b)


def test_the_divergence_guard_stops_at_the_same_step(python_dir):
    from pathlib import Path

    import cosim.scenarios
    sc = S.load(Path(cosim.scenarios.__file__).parent / "contrast" / "rigid-naive.toml")
    assert sc.expect.stable  # the naive scheme (PythonFMU only) diverges on the rigid wall
    a, b = _both(sc, fmu_dir=python_dir)
    assert a.loop == "kernel" and a.status == "failed" and "the run diverged" in a.error
    _same(a, b)


def test_a_recording_interval_keeps_the_same_rows(native_dir):
    sc = S.resolve("rigid-15s").with_simulation(stop=2.0).with_record_interval(0.006)
    sc, _ = use_native(sc, native_dir)
    a, b = _both(sc)
    assert a.loop == "kernel"
    _same(a, b)
    assert len(a.time) == 1 + 1000 // 3 + 1  # every third step, and the last one


def test_profiled_kernel_run_reports_the_fmus_and_the_master(native_dir):
    sc, _ = use_native(S.resolve("rigid-15s").with_simulation(stop=1.0), native_dir)
    r = run_system(build_system(sc), profile=True)
    p = r.profile
    assert r.loop == "kernel" and p["steps"] == 500
    fmus = sum(d["total_us"] for d in p["fmus"].values())
    assert 0 < p["master_us"] < p["step_us"] and fmus < p["step_us"]
    assert p["fmus"]["plant"]["do_step_us"] > 0


# ------------------------------------------------------------- failures inside a batch
def _hook_do_step(master, name, status_at):
    """Make `name`'s fmi2DoStep return status_at[t] (after doing the step) at those
    communication points, for the kernel and the Python loop alike."""
    u = next(u for u in master.units if u.name == name)
    fmu = u.fmu
    stepper = master._stepper  # called once initialised, before the kernel is made
    proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_int)

    def hooked_stepper():
        real = proto(fmu.kernel_binding()["do_step"])

        def do_step(c, t, h, flag):
            s = real(c, t, h, flag)
            return status_at.get(round(t, 9), s)
        hook = proto(do_step)
        master._hooks = (real, hook)  # kept alive for the run
        binding = fmu.kernel_binding
        fmu.kernel_binding = lambda: {**binding(), "do_step": ctypes.cast(hook, ctypes.c_void_p)
                                      .value}
        import functools
        fmu._raw_do_step = functools.partial(hook, fmu._comp)
        return stepper()
    master._stepper = hooked_stepper


@pytest.mark.parametrize("status,completed", [(1, True), (3, False), (2, False)])
def test_a_status_inside_a_batch_is_reported_as_the_python_loop_does(status, completed,
                                                                     native_dir):
    sc, _ = use_native(S.resolve("rigid-15s").with_simulation(stop=2.0), native_dir)
    results = []
    for kernel in (None, False):
        m = Master(build_system(sc), kernel=kernel)
        _hook_do_step(m, "environment", {0.7: status})
        results.append(m.run())
    a, b = results
    assert a.loop == "kernel"
    _same(a, b)
    assert a.completed == completed
    if completed:  # a warning is kept and the run goes on
        assert any("environment: fmi2DoStep warning at t = 0.7 s" in w for w in a.warnings)
    else:
        assert "environment: fmi2DoStep returned" in a.error and "at t = 0.7 s" in a.error
        assert a.t_end == pytest.approx(0.7) and len(a.time) == 351


@pytest.fixture(scope="module")
def standins():
    return build_standins()


def test_an_fmu_failing_inside_a_batch_keeps_the_rows_and_its_message(standins, tmp_path):
    f = scenario_file(tmp_path, standins, "s", stop=0.4, env_params="fail_at = 0.101")
    a, b = _both(S.load(f))
    assert a.loop == "kernel"
    _same(a, b)
    assert "surface torn at t = 0.102 s (fail_at = 0.101 s)" in a.error and len(a.time) == 51


def test_a_non_finite_output_inside_a_batch_is_caught(standins, tmp_path):
    f = scenario_file(tmp_path, standins, "s", stop=0.4, environment="StandInNaNWall",
                      env_params="nan_at = 0.05")
    a, b = _both(S.load(f))
    assert a.loop == "kernel"
    _same(a, b)
    assert "non-finite output environment.gap = nan" in a.error


def test_ctrl_c_inside_a_batch_stops_after_it_with_the_rows_kept(native_dir):
    sc, _ = use_native(S.resolve("rigid-30s").with_simulation(stop=3000.0), native_dir)
    m = Master(build_system(sc))
    init = m.initialize

    def initialize():
        init()
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
    m.initialize = initialize
    r = m.run()
    assert r.loop == "kernel" and r.interrupted and r.status == "failed"
    assert r.error.startswith("interrupted at t =")
    assert 0 < m.k < sc.simulation.n_steps and len(r.time) == m.k + 1
    assert r.time[-1] == pytest.approx(r.t_end) and np.all(np.isfinite(r.data))


def test_an_observer_that_needs_every_step_gets_the_python_loop(standins, tmp_path):
    from cosim.engine.master import Observer

    class Count(Observer):
        n = 0

        def stepped(self, master, k):
            self.n += 1
    f = scenario_file(tmp_path, standins, "s", stop=0.1)
    c = Count()
    r = run_system(build_system(S.load(f)), observers=[c])
    assert r.loop.startswith("python (an observer") and c.n == 50


def test_cosim_kernel_0_disables_the_kernel(monkeypatch):
    monkeypatch.setattr(K, "_lib", None)
    monkeypatch.setattr(K, "_why", "")
    monkeypatch.setenv("COSIM_KERNEL", "0")
    assert not K.available() and K.reason() == "disabled by COSIM_KERNEL=0"


def test_a_failing_state_call_in_an_iterative_batch_reads_as_the_python_loops(native_dir):
    """fmi2SetFMUstate fails at its 40th call, in the kernel (the function pointer) and in
    the Python loop (FMPy's call) alike."""
    from fmpy.fmi1 import FMICallException
    sc, _ = use_native(S.resolve("rigid-15s").with_simulation(stop=1.0, coupling="iterative"),
                       native_dir)
    proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
    results = []
    for kernel in (None, False):
        m = Master(build_system(sc), kernel=kernel)
        stepper = m._stepper  # called once initialised, before the kernel is made
        calls = [0]

        def hooked_stepper(m=m, stepper=stepper, calls=calls):
            fmu = m.coupling.group[0].fmu
            real = proto(fmu.kernel_binding()["set_state"])

            def set_state(c, state):
                calls[0] += 1
                return 3 if calls[0] == 40 else real(c, state)
            hook = proto(set_state)
            m._hooks = (real, hook)
            binding = fmu.kernel_binding
            fmu.kernel_binding = lambda: {**binding(),
                                          "set_state": ctypes.cast(hook, ctypes.c_void_p).value}
            slave_set = fmu._slave.fmi2SetFMUstate

            def python_set_state(c, state):
                calls[0] += 1
                if calls[0] == 40:
                    raise FMICallException(function="fmi2SetFMUstate", status=3)
                return slave_set(c, state)
            fmu._slave.fmi2SetFMUstate = python_set_state
            return stepper()
        m._stepper = hooked_stepper
        results.append(m.run())
    a, b = results
    assert a.loop == "kernel" and not a.completed
    _same(a, b)
    assert "fmi2SetFMUstate returned Error" in a.error
