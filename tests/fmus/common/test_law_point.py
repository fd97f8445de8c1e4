"""The law point (docs/fidelity.md): the contact law carries the tip position it was evaluated at, and
the plant re-bases it to its own tip, so that the result does not depend on the master.

Model tier: a stale law re-based equals a fresh one to second order in the step (flat rigid
surface: exactly; the deformable body's groove, the slope at a slit's end and a stiffness
varying along the surface: second order), where the stale law alone, or re-based along the
normal only, errs at first order; the plant's step is unchanged, bit for bit, when the law is at its tip.
Master tier: an environment without the law ports is still run under Gauss-Seidel (its law
point taken from the plant's tip), and the naive, non-re-based law under Jacobi is caught.
"""
import math

import numpy as np
import pytest

from fmus.environment.contact import (advance_state, deformable_params, evaluate, groove_at,
                                      new_state, nonuniform_params, rigid_params)
from fmus.plant.integrator import ContactLaw, rebased_gap

H = 0.002
# a tip sliding along the surface at about the 15 s trajectory's speed and sinking into it
V_T, V_N = 4.8e-3, -1.0e-3   # [m/s] along the tangent, along the outward normal


def _tip(p, s, delta):
    sf = p.surface
    return sf.x0 + s * sf.tx - delta * sf.nx, sf.y0 + s * sf.ty - delta * sf.ny


def _moved(p, x, y, dt):
    sf = p.surface
    return x + dt * (V_T * sf.tx + V_N * sf.nx), y + dt * (V_T * sf.ty + V_N * sf.ny)


def _law_force(r, x, y, slope=True):
    """The elastic force [N] the reported law r predicts at the tip (x, y); slope=False:
    re-based along the normal only (an environment without gap_slope)."""
    g = rebased_gap(r.gap, r.normal_x, r.normal_y, r.stiffness, r.law_x, r.law_y, x, y,
                    r.gap_slope if slope else 0.0)
    return max(0.0, -r.stiffness * g)


def _errors(p, st, x0, y0, dt, flat=False):
    """(re-based, stale) error [N] of the law reported at (x0, y0) when the tip is dt later;
    flat=True: (re-based, re-based along the normal only)."""
    stale = evaluate(p, st, x0, y0, 0.0, 0.0)
    x1, y1 = _moved(p, x0, y0, dt)
    fresh = evaluate(p, st, x1, y1, 0.0, 0.0).force_normal
    assert (stale.law_x, stale.law_y) == (x0, y0)
    other = (_law_force(stale, x1, y1, slope=False) if flat
             else max(0.0, -stale.stiffness * stale.gap))
    return abs(_law_force(stale, x1, y1) - fresh), abs(other - fresh)


def test_the_law_point_is_the_tip_the_law_was_evaluated_at():
    for p in (rigid_params(), deformable_params()):
        st = new_state(p)
        for delta in (-1e-3, 0.0, 2e-3):  # apart, touching, penetrating
            x, y = _tip(p, 1e-3, delta)
            r = evaluate(p, st, x, y, 1e-3, -1e-3)
            assert (r.law_x, r.law_y) == (x, y)
            assert rebased_gap(r.gap, r.normal_x, r.normal_y, r.stiffness, x, y, x, y) == r.gap


def test_a_stale_law_rebased_on_a_flat_rigid_surface_is_the_fresh_law():
    p = rigid_params()
    st = new_state(p)
    x0, y0 = _tip(p, 0.0, 1e-6)   # 0.1 N on 1e5 N/m
    rebased, stale = _errors(p, st, x0, y0, H)
    assert rebased < 1e-12
    # without the re-basing the gap is stale by the normal motion over the step: 0.2 N
    assert stale == pytest.approx(1e5 * abs(V_N) * H, rel=1e-6)


def _grooved():
    """The deformable body with a slit cut at 2 mm penetration from s = -5 mm to +5 mm: its
    bottom is flat from -5 mm to 3 mm (the slit opens over the 2 mm blade behind the tip)."""
    p = deformable_params()
    st = new_state(p)
    r0, r1 = _tip(p, -5e-3, 2e-3), _tip(p, 5e-3, 2e-3)
    for a in np.linspace(0.0, 1.0, 51)[:-1]:
        b = a + 0.02
        advance_state(p, st, (r0[0] + a * (r1[0] - r0[0]), r0[1] + a * (r1[1] - r0[1])),
                      (r0[0] + b * (r1[0] - r0[0]), r0[1] + b * (r1[1] - r0[1])))
    return p, st


def test_a_stale_law_rebased_in_the_deformable_groove_errs_at_second_order():
    p, st = _grooved()
    x0, y0 = _tip(p, -1e-3, 2.5e-3)   # in the slit, 2.5 mm below the undisturbed surface
    r = evaluate(p, st, x0, y0, 0.0, 0.0)
    assert r.groove_depth > 0.5e-3 and r.in_contact and 0.05 < r.force_normal < 1.0, r
    steps = [H, H / 2, H / 4, H / 8]
    rebased, stale = zip(*(_errors(p, st, x0, y0, dt) for dt in steps))
    # second order: halving the step quarters the error; the stale law's only halves it
    for e1, e2 in zip(rebased, rebased[1:]):
        assert 3.6 < e1 / e2 < 4.4, rebased
    for e1, e2 in zip(stale, stale[1:]):
        assert 1.8 < e1 / e2 < 2.2, stale
    # at the 2 ms step (0.1 N in the slit): 0.07 uN re-based, against 0.2 mN stale
    assert rebased[0] < 1e-3 * stale[0], (rebased, stale)
    assert rebased[0] < 1e-6


def _second_order(p, st, x0, y0):
    """Halving the step quarters the re-based error, and only halves the flat re-basing's."""
    steps = [H, H / 2, H / 4, H / 8]
    rebased, flat = zip(*(_errors(p, st, x0, y0, dt, flat=True) for dt in steps))
    for e1, e2 in zip(rebased, rebased[1:]):
        assert 3.6 < e1 / e2 < 4.4, rebased
    for e1, e2 in zip(flat, flat[1:]):
        assert 1.8 < e1 / e2 < 2.2, flat
    return rebased, flat


def test_a_stale_law_rebased_down_the_end_of_a_slit_errs_at_second_order():
    """Where the slit ends the bottom rises over the blade's length (3 to 5 mm here, 1 mm in
    2 mm): along the normal alone the re-basing misses the slope times the sliding, first
    order; with the law's gap_slope it errs at second order (the nonuniform body
    under Jacobi was 3.0 mN from the reference there)."""
    p, st = _grooved()
    x0, y0 = _tip(p, 4e-3, 2.0e-3)
    r = evaluate(p, st, x0, y0, 0.0, 0.0)
    assert r.in_contact and 0.05 < r.force_normal < 1.0, r
    # Hunt-Crossley: gap_slope is the groove's slope
    e = 1e-4
    g_prime = (groove_at(p, st, r.surface_position + e)
               - groove_at(p, st, r.surface_position - e)) / (2 * e)
    assert g_prime == pytest.approx(-0.5, rel=0.02)
    assert r.gap_slope == pytest.approx(g_prime, rel=1e-6)
    rebased, flat = _second_order(p, st, x0, y0)
    # at the 2 ms step: 0.8 uN with the slope, against 0.5 mN along the normal alone
    assert rebased[0] < 1e-2 * flat[0], (rebased, flat)


def test_a_stale_law_rebased_on_a_stiffness_varying_along_the_surface_errs_at_second_order():
    """The nonuniform body, uncut: its object's stiffness varies along s (+-50 % over 40 mm),
    so the law at a fixed height changes along the surface; gap_slope carries that too."""
    p = nonuniform_params()
    st = new_state(p)
    x0, y0 = _tip(p, 0.0, 1.2e-3)   # where the profile's slope is steepest (phase 0)
    r = evaluate(p, st, x0, y0, 0.0, 0.0)
    assert r.in_contact and r.groove_depth == 0.0 and r.gap_slope != 0.0, r
    rebased, flat = _second_order(p, st, x0, y0)
    # at the 2 ms step: 0.09 uN against 23 uN
    assert rebased[0] < 1e-2 * flat[0], (rebased, flat)


def test_the_rigid_surface_reports_no_slope():
    p = rigid_params()
    r = evaluate(p, new_state(p), *_tip(p, 1e-3, 1e-6), 1e-3, -1e-3)
    assert r.gap_slope == 0.0


def test_rebased_gap_refuses_a_non_finite_law_point_and_ignores_no_contact():
    from fmus.common.fmi_slave import ModelError
    with pytest.raises(ModelError, match="law_x = nan is not finite"):
        rebased_gap(0.0, 0.0, 1.0, 1e5, math.nan, 0.0, 0.0, 0.0)
    with pytest.raises(ModelError, match="law_y = inf is not finite"):
        rebased_gap(0.0, 0.0, 1.0, 1e5, 0.0, math.inf, 0.0, 0.0)
    with pytest.raises(ModelError, match="gap_slope = nan is not finite"):
        rebased_gap(0.0, 0.0, 1.0, 1e5, 0.0, 0.0, 1e-3, 0.0, math.nan)
    # the slope acts along the tangent (n_y, -n_x) only
    assert rebased_gap(0.0, 0.0, 1.0, 1e5, 0.0, 0.0, 1e-3, 0.0, 0.5) == pytest.approx(0.5e-3)
    assert rebased_gap(0.0, 0.0, 1.0, 1e5, 0.0, 0.0, 0.0, 1e-3, 0.5) == pytest.approx(1e-3)
    # no law (stiffness 0): nothing to move, whatever the normal
    assert rebased_gap(1.0, 0.0, 0.0, 0.0, 5.0, 5.0, 0.0, 0.0) == 1.0
    # a non-unit normal is taken as its direction (ContactLaw.checked normalises it too)
    assert rebased_gap(0.0, 0.0, 2.0, 1e5, 0.0, 0.0, 0.0, 1e-3) == pytest.approx(1e-3)


# ---------------------------------------------------------------------------- the plant
@pytest.mark.parametrize("native", [False, None])
def test_the_plant_step_is_unchanged_when_the_law_is_at_its_tip(native):
    from fmus.plant.model import Plant
    a, b = Plant(c_step=native), Plant(c_step=native)
    tip = (a.outputs["tip_x"], a.outputs["tip_y"])
    law = ContactLaw(gap=-1e-6, normal_x=0.0, normal_y=1.0, stiffness=1e5, damping=20.0,
                     friction_coefficient=0.1)
    for _ in range(20):
        a.step((0.01, -0.01, 0.0, 0.0), law, H)
        b.step((0.01, -0.01, 0.0, 0.0), law, H, law_point=tip)
        tip = (b.outputs["tip_x"], b.outputs["tip_y"])
        law = law._replace(gap=law.gap + 1e-7)
        assert a.outputs == b.outputs


@pytest.mark.parametrize("native", [False, None])
def test_the_plant_rebases_a_stale_flat_law_to_the_fresh_one(native):
    """A rigid flat surface's law at the tip one step old, with its point, steps the plant
    exactly as the law at its current tip does (the Jacobi case, on a linear surface)."""
    from fmus.plant.model import Plant
    fresh, stale = Plant(c_step=native), Plant(c_step=native)
    # the surface 1 um above the tip: the law bites within the first steps
    p = rigid_params(surface_x=fresh.outputs["tip_x"], surface_y=fresh.outputs["tip_y"] + 1e-6)
    st = new_state(p)
    prev = (fresh.outputs["tip_x"], fresh.outputs["tip_y"])
    tau = (-0.01, 0.01, 0.0, 0.0)  # pushes the tip down (-y), onto the surface
    for k in range(50):
        o = fresh.outputs
        r = evaluate(p, st, o["tip_x"], o["tip_y"], o["tip_vx"], o["tip_vy"])
        fresh.step(tau, ContactLaw(*r[:7]), H)
        r_old = evaluate(p, st, *prev, 0.0, 0.0)  # the law of the previous exchange
        prev = (stale.outputs["tip_x"], stale.outputs["tip_y"])
        stale.step(tau, ContactLaw(*r_old[:7]), H, law_point=(r_old.law_x, r_old.law_y))
        for key in ("tip_x", "tip_y", "contact_force_y"):
            assert stale.outputs[key] == pytest.approx(fresh.outputs[key], rel=1e-9, abs=1e-12)
    assert fresh.outputs["contact_force_y"] > 0.01  # it did press on the surface


def test_the_plant_names_a_bad_law_point():
    from fmus.common.fmi_slave import ModelError
    from fmus.plant.model import Plant
    pl = Plant()
    law = ContactLaw(gap=0.0, stiffness=1e5)
    with pytest.raises(ModelError, match="law_x = nan"):
        pl.step((0.0,) * 4, law, H, law_point=(math.nan, 0.0))
    with pytest.raises(ModelError, match="must be numbers"):
        pl.step_values(0, 0, 0, 0, 0.0, 0.0, 1.0, 1e5, 0, 0, 0, H, "x", 0.0)
