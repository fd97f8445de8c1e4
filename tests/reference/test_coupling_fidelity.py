"""Co-simulation fidelity (docs/fidelity.md): the FMUs' co-simulation against the monolithic reference.

Bounds (docs/fidelity.md): max_force_difference < 1 % of the run's peak desired force and
max_position_difference < 0.05 mm, over the scenario's error window (which leaves out the
start-up transient), exact sensors in both runs (cosim/reference/fidelity.py: with quantised encoders
two references that differ only in solver tolerance drift apart by as much).

Shortened runs, said so here and where they are cut: the reference costs 2-10 s per
simulated second, so the test suite runs
- the stiffness sweep on rigid-15s to 3 s: in contact from the start, sliding, and through
  the first force ramp (2.25 s on, 0.085 N at 3 s): stability, penetration and fidelity
  show at each stiffness as in the full run;
- each shipped scenario to 3 s (rigid-15s: the sweep's 1e5 N/m run), and the cutting runs
  through the turn of the stroke, where the returning blade slides back down the end of its
  own slit: deformable-15s to 9.5 s and nonuniform-24s to 15 s (the blade 2.6 mm and
  4.6 mm back from the turn, past the slit's 2 mm opening length). Before the slit opened
  over the blade's length it opened as a 1.2 mm wall, and this is where the force
  difference reached 33 mN (fmus/environment/contact.py, module docstring);
- the halved step on every shipped scenario, full length.
"""
import dataclasses

import numpy as np
import pytest

from cosim.reference import fidelity as F
from cosim.formats import scenario as S
from cosim.engine.master import run_system
from cosim.engine.system import build_system

pytestmark = pytest.mark.fmu

_CACHE = {}


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus.folder()


def _scenario(name, stop, **params):
    sc = S.resolve(name).with_simulation(stop=stop)
    a = sc.metrics.window[0] if sc.metrics.window else 1.0
    sc = dataclasses.replace(sc, metrics=dataclasses.replace(sc.metrics, window=(a, stop)))
    return sc.with_parameters(params) if params else sc


def _compare(fmu_dir, name, stop, **params):
    key = (name, stop, tuple(sorted(params.items())))
    if key not in _CACHE:
        _CACHE[key] = F.compare(_scenario(name, stop, **params), fmu_dir=fmu_dir)
    return _CACHE[key]


def _report(label, c):
    w = c.window
    print(f"{label}: force {w['max_force_difference'] * 1e3:.4f} mN (bound "
          f"{c.bounds['max_force_difference'] * 1e3:.3f}), position "
          f"{w['max_position_difference'] * 1e6:.3f} um, deflection "
          f"{w['max_deflection_difference'] * 1e3:.4f} mrad; reference "
          f"{c.reference.wall_time_s:.1f} s")


@pytest.mark.parametrize("k", [1e2, 1e3, 1e4, 1e5, 1e6])
def test_stiffness_sweep_is_stable_and_agrees_with_the_reference(fmu_dir, k):
    # one coupling, one step (2 ms), nothing tuned per stiffness: the environment's own
    # critically damped law at 1e2 .. 1e6 N/m
    c = _compare(fmu_dir, "rigid-15s", 3.0, **{"environment.k_contact": k})
    _report(f"k = {k:.0e} N/m", c)
    assert c.cosim.completed, c.cosim.error            # stable: no divergence stop
    assert c.reference.completed, c.reference.error
    pen = c.cosim.column("environment.penetration")
    force = c.cosim.column("environment.force_normal")
    assert force.max() > 0.08                           # loaded through the force ramp
    # bounded penetration: of the order the force needs on this stiffness over the whole
    # run (the first touch, resolved to a plant substep, overshoots the exact onset by up to
    # 0.13 um at 1e6 N/m: under 2 F_max / k), and the exact solution's in the scored window
    pen_ref = c.reference.column("environment.penetration")
    w = c.cosim.time >= c.window["window"][0]
    print(f"  max penetration {pen.max() * 1e6:.4g} um (reference {pen_ref.max() * 1e6:.4g} um, "
          f"F_max / k = {force.max() / k * 1e6:.4g} um)")
    assert pen.max() <= 2.0 * force.max() / k
    assert pen[w].max() == pytest.approx(pen_ref[w].max(), rel=0.02)
    assert c.passed, c.failures()


@pytest.mark.parametrize("name, stop", [("rigid-30s", 3.0), ("rigid-15s", 3.0),
                                        ("deformable-15s", 9.5), ("nonuniform-24s", 15.0)])
def test_each_shipped_scenario_agrees_with_the_reference(fmu_dir, name, stop):
    # rigid-15s is the sweep's 1e5 N/m run (its default stiffness): computed once
    params = {"environment.k_contact": 1e5} if name == "rigid-15s" else {}
    c = _compare(fmu_dir, name, stop, **params)
    _report(name, c)
    assert c.cosim.completed and c.reference.completed
    assert c.window["points"] >= round((stop - 1.0) / 0.002)
    assert c.passed, c.failures()
    # the comparison sees real contact, not an idle tip
    assert c.reference.column("environment.force_normal")[-1] > 5e-3
    if name.startswith(("deformable", "nonuniform")):
        # ... and, cutting, the return over the end of the slit: more than the blade's
        # 2 mm back from the turn of the stroke, in contact all the way
        x = c.reference.column("plant.tip_x")
        assert x.max() - x[-1] > 2.5e-3
        t, f = c.reference.time, c.reference.column("environment.force_normal")
        assert f[t >= t[np.argmax(x)]].min() > 0.1


@pytest.mark.parametrize("name, stop", [("rigid-30s", 30.0), ("rigid-15s", 15.0),
                                        ("deformable-15s", 15.0), ("nonuniform-24s", 24.0)])
def test_halving_the_communication_step_changes_results_less_than_the_bounds(fmu_dir, name,
                                                                              stop):
    # master step 1 ms, the controller still samples every 2 ms (its sample_period unchanged)
    sc = F.exact_sensors(_scenario(name, stop))
    a = run_system(build_system(sc, fmu_dir=fmu_dir))
    b = run_system(build_system(sc.with_simulation(step=0.001), fmu_dir=fmu_dir))
    assert a.completed and b.completed
    assert len(b.time) == 2 * (len(a.time) - 1) + 1
    tau = b.column("controller.tau1")
    assert np.all(tau[2::2] == tau[1:-1:2])            # held over two 1 ms steps
    d = F.differences(b, a, sc)
    fd = float(np.max(a.column("controller.force_des")))
    print(f"{name} to {stop:g} s, 1 ms vs 2 ms: force {d['max_force_difference'] * 1e3:.4f} mN, "
          f"position {d['max_position_difference'] * 1e6:.3f} um, deflection "
          f"{d['max_deflection_difference'] * 1e3:.4f} mrad")
    assert d["max_force_difference"] < F.FORCE_BOUND_FRACTION * fd
    assert d["max_position_difference"] < F.POSITION_BOUND


def test_the_bound_check_can_fail(fmu_dir):
    # the same comparison judged against a co-simulation of another scenario fails: the
    # bounds are not vacuous at these signal levels
    c = _compare(fmu_dir, "rigid-30s", 3.0)
    other = _compare(fmu_dir, "rigid-15s", 3.0)
    d = F.differences(other.cosim, c.reference, c.scenario)
    assert d["max_position_difference"] > F.POSITION_BOUND
