"""The naive coupling, for contrast (docs/fidelity.md): the contact force of the environment's law at
the exchange point, held over the 2 ms step (plant.contact_coupling = "force_hold").

Model level (a clamped beam on a held arm, tip pressed 20 um into a surface, the law
re-evaluated by the environment at each exchange as the master does): a held spring force is
stable only while k H^2 / m < 4 (docs/fidelity.md; k < 4,700 N/m on the 4.7 g first-mode
tip mass), so it stays bounded at 1e3 N/m and diverges at 1e4 and 1e5 N/m, where the
port contract's local impedance coupling is stable at every stiffness up to 1e6 N/m.
System level: the rigid scenario with the naive coupling (cosim/scenarios/contrast/
rigid-naive.toml) is stopped by the master at the divergence with a message naming the
force and its bound; the record ends there with finite values.
"""
import json
import math

import numpy as np
import pytest

from cosim import cli
from cosim.formats.scenario import SCENARIO_DIR, shipped
from fmus.common.fmi_slave import ModelError
from fmus.environment import contact as ct
from fmus.plant.integrator import ContactLaw
from fmus.plant.model import Plant
from fmus.plant.params import PlantParams

NAIVE = SCENARIO_DIR / "contrast" / "rigid-naive.toml"


def _pressed_beam(coupling, k, steps=250, depth=2e-5):
    """Energy [J] and normal force [N] per exchange of the clamped beam released 20 um deep
    in a surface of stiffness k; None where the plant refused a non-finite state."""
    plant = Plant(PlantParams(hold_arm=True, contact_coupling=coupling, encoder_ppr=0))
    out = plant.outputs
    env = ct.rigid_params(k_contact=k, surface_y=out["tip_y"] + depth, mu=0.0)
    state = ct.new_state(env)
    energy, force = [], []
    with np.errstate(all="ignore"):  # a diverging run overflows on its way to the refusal
        return _run(plant, env, state, steps, energy, force)


def _run(plant, env, state, steps, energy, force):
    for _ in range(steps):
        out = plant.outputs
        r = ct.evaluate(env, state, out["tip_x"], out["tip_y"], out["tip_vx"], out["tip_vy"])
        energy.append(out["energy"])
        force.append(r.force_normal)
        try:
            plant.step((0.0, 0.0, 0.0, 0.0), ContactLaw(r.gap, r.normal_x, r.normal_y,
                       r.stiffness, r.damping, r.friction_coefficient, r.cutting_force), 0.002)
        except ModelError as exc:
            assert "non-finite" in str(exc)
            return np.array(energy), np.array(force), True
    return np.array(energy), np.array(force), False


def _elastic_energy(k, depth=2e-5):
    return 0.5 * k * depth ** 2


@pytest.mark.parametrize("k", [1e2, 1e3, 1e4, 1e5, 1e6])
def test_local_impedance_coupling_is_stable_at_every_stiffness(k):
    energy, force, blew_up = _pressed_beam("impedance", k)
    assert not blew_up
    # the beam starts at rest, the surface pushes it out: no more energy than the surface
    # stored (plus round-off), and it decays
    assert energy.max() <= 1.05 * _elastic_energy(k) + 1e-12
    assert energy[-1] < energy.max()
    assert force.max() <= 1.05 * k * 2e-5


def test_force_hold_is_bounded_below_the_zero_order_hold_limit():
    # k H^2 / m = 1e3 * 4e-6 / 4.7e-3 = 0.85 < 4
    energy, force, blew_up = _pressed_beam("force_hold", 1e3)
    assert not blew_up
    assert energy.max() < 50 * _elastic_energy(1e3)
    assert force.max() < 0.1


@pytest.mark.parametrize("k", [1e4, 1e5])
def test_force_hold_diverges_above_it(k):
    # k H^2 / m = 8.5 and 85: the held force pumps energy in at every bounce
    energy, force, blew_up = _pressed_beam("force_hold", k)
    finite = energy[np.isfinite(energy)]
    assert blew_up or finite.max() > 1e4 * _elastic_energy(k)


def test_the_naive_scenario_is_not_shipped():
    assert NAIVE.is_file()
    assert "rigid-naive" not in shipped()          # cosim check does not run it


@pytest.mark.fmu
def test_master_stops_the_naive_rigid_run_with_a_clear_message(built_fmus, tmp_path, capsys):
    fmu_dir = built_fmus.path("FlexibleManipulator").parent
    status = cli.main(["run", str(NAIVE), "--fmus", str(fmu_dir), "--out", str(tmp_path),
                       "--quiet", "--no-plot"])
    err = capsys.readouterr().err
    assert status == cli.EXIT_FAILED
    assert "the run diverged: environment.force_normal" in err
    assert "exceeds 5 x the peak desired force" in err
    doc = json.loads((tmp_path / "rigid-naive.json").read_text())
    assert doc["status"] == "failed"
    assert doc["t_end"] < 0.5                     # stopped at once, not run for 30 s
    table = np.loadtxt(tmp_path / "rigid-naive.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(table) == round(doc["t_end"] / 0.002) + 1   # every step up to the divergence
    assert np.all(np.isfinite(table))              # no NaN rows
    header = (tmp_path / "rigid-naive.csv").read_text().splitlines()[0].split(",")
    f = table[:, next(i for i, h in enumerate(header) if h.startswith("environment.force_normal"))]
    assert f[-1] > 1.0                             # the last row is the exploding force
    assert math.isclose(table[-1, 0], doc["t_end"], abs_tol=1e-9)
