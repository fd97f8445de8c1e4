"""Iterative coupling (docs/fidelity.md): each communication step repeated with FMU state rollback
(fmi2GetFMUstate / fmi2SetFMUstate) until the exchanged values converge, cosim.engine.algorithms.Iterative.

It repeats the plant <-> environment loop only (the environment's outputs depend directly on
the plant's tip); the sampled controller is stepped once per step, so it stays causal; the
law re-reported at the end of a sweep is re-based to the plant's start tip. On a rigid
(linear) surface the re-reported law is the same law: converged at the second sweep, the
same run as the default coupling. On the Hunt-Crossley body the end-of-step tangent differs:
a few sweeps, and the run stays within the fidelity bounds. Runs are 2-2.5 s (contact and
sliding from the start; the cost and accuracy over full runs are in
benchmarks/bench_coupling.py).
"""
import dataclasses

import numpy as np
import pytest

from cosim.reference import fidelity as F
from cosim.formats import scenario as S
from cosim.engine.algorithms import Iterative
from cosim.engine.master import run_system
from cosim.engine.system import build_system

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    for name in ("FlexibleManipulator", "HybridController", "RigidEnvironment",
                 "DeformableEnvironment"):
        path = built_fmus.path(name)
    return path.parent


def _scenario(name, stop, coupling="local-impedance"):
    sc = S.resolve(name).with_simulation(stop=stop, coupling=coupling)
    sc = dataclasses.replace(sc, metrics=dataclasses.replace(sc.metrics, window=(1.0, stop)))
    return F.exact_sensors(sc)


def test_iteration_repeats_the_contact_loop_only(fmu_dir):
    system = build_system(_scenario("rigid-30s", 1.0, "iterative"), fmu_dir=fmu_dir)
    assert system.order == ["plant", "controller", "environment"]
    assert Iterative.loop_instances(system) == ["plant", "environment"]


def test_on_a_rigid_surface_it_converges_at_the_second_sweep_and_is_the_default_run(fmu_dir):
    default = run_system(build_system(_scenario("rigid-30s", 2.0), fmu_dir=fmu_dir))
    it = run_system(build_system(_scenario("rigid-30s", 2.0, "iterative"), fmu_dir=fmu_dir))
    assert default.completed and it.completed
    assert set(it.iterations) == {2}
    for key, tol in (("plant.tip_x", 1e-12), ("environment.force_normal", 1e-9),
                     ("plant.beam_deflection", 1e-10), ("controller.tau1", 1e-10)):
        assert np.abs(it.column(key) - default.column(key)).max() < tol, key
    print(f"rigid-30s 2 s: default {default.wall_time_s:.2f} s, iterative {it.wall_time_s:.2f} s "
          f"(2 sweeps per step)")


def test_on_the_hunt_crossley_body_it_converges_within_the_bounds(fmu_dir):
    base = F.compare(_scenario("deformable-15s", 2.5), fmu_dir=fmu_dir)
    it = F.compare(_scenario("deformable-15s", 2.5, "iterative"), fmu_dir=fmu_dir,
                   reference=base)
    sweeps = np.asarray(it.cosim.iterations)
    print(f"deformable-15s 2.5 s: sweeps mean {sweeps.mean():.2f}, max {sweeps.max()}; "
          f"wall {it.cosim.wall_time_s:.2f} s vs {base.cosim.wall_time_s:.2f} s; force "
          f"difference {it.window['max_force_difference'] * 1e3:.4f} mN (default "
          f"{base.window['max_force_difference'] * 1e3:.4f} mN), position "
          f"{it.window['max_position_difference'] * 1e6:.3f} um (default "
          f"{base.window['max_position_difference'] * 1e6:.3f} um)")
    assert it.cosim.completed
    assert sweeps.min() >= 2 and 2.0 <= sweeps.mean() < 6.0
    assert np.mean(sweeps == 10) < 0.05          # converged at almost every step
    assert it.passed, it.failures()
    # the same physics as the default: the two couplings differ less than the bounds
    d = F.differences(it.cosim, base.cosim, it.scenario)
    assert d["max_force_difference"] < it.bounds["max_force_difference"]
    assert d["max_position_difference"] < F.POSITION_BOUND
