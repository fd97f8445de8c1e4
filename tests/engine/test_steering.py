"""Real-time pacing, fed inputs and live steering (cosim/engine/steering.py), in the C
kernel and in the Python loop alike. Nothing here depends on the machine's speed: the
wall time is checked from below only (a paced run cannot be faster than its clock), and
lateness against deadlines that the test itself makes late."""
import threading
import time

import numpy as np
import pytest

from cosim import api
from cosim.engine.master import run_system
from cosim.engine.steering import Pacer, Steering
from cosim.engine.system import build_system

pytestmark = pytest.mark.fmu
LOOPS = [None, False]  # the C kernel, the Python loop


@pytest.fixture(scope="module")
def system_of():
    def make(stop=0.4, **sets):
        sc = api.vary("rigid-15s", stop=stop, native=True, set=sets or None)
        return build_system(sc)
    return make


def test_a_bad_factor_is_refused():
    for bad in (0, -1, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            Pacer(bad)
    with pytest.raises(api.ScenarioError, match="--real-time"):
        api.run("rigid-15s", real_time=0)


def test_deadlines_are_counted_from_the_start():
    p = Pacer(2.0)
    p.start(0.002)
    assert [p.deadline_ns(k) - p.t0_ns for k in (0, 1, 1000)] == [0, 1_000_000, 1_000_000_000]
    p.shift(0.5)  # a pause moves every deadline on by its length
    assert p.deadline_ns(1) - p.t0_ns == 1_000_000 and p.paused_s == 0.5


@pytest.mark.parametrize("kernel", LOOPS)
def test_a_paced_run_takes_at_least_its_simulated_time_over_the_factor(system_of, kernel):
    t0 = time.perf_counter()
    r = run_system(system_of(0.4), real_time=2.0, kernel=kernel)
    wall = time.perf_counter() - t0
    assert r.completed, r.error
    assert (r.loop == "kernel") == (kernel is None)
    assert wall >= 0.4 / 2.0 and r.wall_time_s >= 0.2
    rt = r.real_time
    assert rt["factor"] == 2.0 and rt["steps"] == 200
    assert set(rt) >= {"steps_late", "lateness_p50_s", "lateness_p99_s", "lateness_max_s",
                       "worst_overrun_s"}
    assert 0 <= rt["lateness_p50_s"] <= rt["lateness_p99_s"] <= rt["lateness_max_s"]


@pytest.mark.parametrize("kernel", LOOPS)
def test_a_late_step_is_caught_up_not_carried(system_of, kernel):
    """A hook that stalls 0.3 s at t = 0.1 s makes the next step late by about that much;
    the deadlines stay where the start put them, so the steps after it are not slept
    after until the run is back on its clock, and the lateness does not carry on."""
    stalled = []

    def stall(t, values):
        if t >= 0.1 and not stalled:
            stalled.append(t)
            time.sleep(0.3)
    steering = Steering(stride=10, on_sample=stall)
    r = run_system(system_of(1.0), observers=[steering], real_time=1.0, kernel=kernel)
    assert r.completed, r.error
    late = r.real_time and np.asarray(r.real_time["lateness_max_s"])
    assert late >= 0.29
    assert r.real_time["final_lateness_s"] < 0.29  # caught up (not 0.3 s behind for good)
    assert any("fell behind" in w for w in r.warnings)


@pytest.mark.parametrize("kernel", LOOPS)
def test_a_pause_shifts_the_clock_instead_of_racing_after_it(system_of, kernel):
    steering = Steering(stride=10)

    def pause_once(t, values):
        if t >= 0.1 and not hasattr(pause_once, "done"):
            pause_once.done = True
            steering.pause()
            threading.Timer(0.3, steering.resume).start()
    steering.on_sample = pause_once
    r = run_system(system_of(0.4), observers=[steering], real_time=1.0, kernel=kernel)
    assert r.completed, r.error
    assert r.real_time["paused_s"] >= 0.29
    assert r.real_time["lateness_max_s"] < 0.29  # no step was due during the pause


@pytest.mark.parametrize("kernel", LOOPS)
def test_stop_ends_the_run_and_keeps_its_record(system_of, kernel):
    steering = Steering(stride=25)
    steering.on_sample = lambda t, v: steering.stop() if t >= 0.2 else None
    r = run_system(system_of(1.0), observers=[steering], kernel=kernel)
    assert not r.completed and "stopped at t = 0.2" in r.error
    assert r.time[-1] == pytest.approx(0.2) and len(r.time) == 101
    assert (r.loop == "kernel") == (kernel is None)


def _force_table(system, values):
    n = system.scenario.simulation.n_steps
    return np.full(n + 1, values)


@pytest.mark.parametrize("kernel", LOOPS)
def test_an_override_of_a_fed_input_is_followed_and_logged(system_of, kernel):
    """The desired force fed as controller.force_ref (use_external_force_ref), overridden
    from 0.2 N to 0.4 N at t = 0.5 s: the controller's desired force (a recorded
    output) follows from the next step on, and the override is in the result."""
    system = system_of(1.0, **{"controller.use_external_force_ref": True})
    steering = Steering(stride=50)
    # queued at the hook of t = 0.4 s (as from another thread), applied at the next one
    steering.on_sample = lambda t, v: steering.override("controller.force_ref", 0.4) \
        if abs(t - 0.4) < 1e-9 else None
    r = run_system(system, observers=[steering], kernel=kernel,
                   feeds={"controller.force_ref": _force_table(system, 0.2)})
    assert r.completed, r.error
    assert steering.targets()[0] == "controller.force_ref"
    f = r.column("controller.force_des")
    assert np.all(f[(r.time > 0.01) & (r.time <= 0.5)] == 0.2)
    assert np.all(f[r.time > 0.51] == 0.4)
    assert r.overrides == [{"t": pytest.approx(0.5), "name": "controller.force_ref",
                            "value": 0.4}]


def test_a_feed_must_be_an_input_nothing_drives(system_of):
    system = system_of(0.1)
    with pytest.raises(api.ScenarioError, match="controller.theta1. is not a Real input that nothing drives"):
        run_system(system, feeds={"controller.theta1": np.zeros(51)})
    with pytest.raises(api.ScenarioError, match="51 communication points"):
        run_system(system, feeds={"controller.force_ref": np.zeros(7)})


def test_the_kernel_steps_in_strides_only_when_watched(system_of):
    from cosim.engine import kernel as K
    from cosim.engine.master import Master
    m = Master(system_of(0.1), observers=[Steering(stride=7)])
    m.initialize()
    try:
        assert m._kernel.batch == 7
    finally:
        m.close()
    m = Master(system_of(0.1))
    m.initialize()
    try:
        assert m._kernel.batch == K.BATCH and m._kernel.pacer is None
    finally:
        m.close()
