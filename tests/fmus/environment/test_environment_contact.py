"""Model-layer tests of the environment contact laws (fmus/environment/contact.py), no FMI.

Each test can fail if the contact physics is wrong: force against penetration, the
reported local law (tangent stiffness, damping, equivalent gap) against finite
differences, friction direction and bound, cutting and the groove, the layered body's
reduction to the uniform one and its profile along the surface, and the rejected
parameters.
"""
import math

import numpy as np
import pytest

from fmus.environment.contact import (
    DEFORMABLE_DEFAULTS, ContactModelError, HuntCrossleyLaw, LayeredLaw, StiffnessProfile,
    advance_state, contact_wrench, cut_area, deformable_params, evaluate, groove_at,
    hertz_coefficient, new_state, nonuniform_params, rigid_params)

ENVS = {
    "rigid": rigid_params,
    "deformable": deformable_params,
    "nonuniform": nonuniform_params,
}
# penetrations that span each law's working range at forces up to a few tenths of a newton
DELTAS = {
    "rigid": [1e-7, 1e-6, 3e-6, 1e-5],
    "deformable": [1e-5, 3e-4, 1e-3, 3e-3],
    "nonuniform": [1e-5, 3e-4, 1e-3, 4e-3],
}


def _point(p, s, delta):
    """(x, y) [m] of the tip at surface coordinate s, delta below the undisturbed surface."""
    sf = p.surface
    return sf.x0 + s * sf.tx - delta * sf.nx, sf.y0 + s * sf.ty - delta * sf.ny


def _at(p, st, delta, vx=0.0, vy=0.0, s=0.0):
    """Report with the tip at surface coordinate s, penetration delta (< 0: apart)."""
    return evaluate(p, st, *_point(p, s, delta), vx, vy)


def _fn(p, st, delta, delta_dot=0.0, s=0.0):
    """Normal force at penetration delta and penetration rate delta_dot."""
    sf = p.surface
    return _at(p, st, delta, -delta_dot * sf.nx, -delta_dot * sf.ny, s).force_normal


# ---------------------------------------------------------------------------- normal law
@pytest.mark.parametrize("kind", ENVS)
def test_force_zero_apart_and_continuous_at_first_touch(kind):
    p = ENVS[kind]()
    st = new_state(p)
    for d in (-1e-2, -1e-4, -1e-9):
        r = _at(p, st, d, vx=0.01, vy=-0.01)
        assert r.force_normal == 0.0 and r.force_x == 0.0 and r.force_y == 0.0
        assert r.force_tangential == 0.0 and r.cutting_force == 0.0
        assert not r.in_contact and r.penetration == 0.0
        assert r.gap == pytest.approx(-d, abs=1e-15)  # geometric gap when apart
    # at rest the force rises from zero continuously; the gap passes through 0
    f_small = _fn(p, st, 1e-10)
    assert f_small < 1e-4 * _fn(p, st, DELTAS[kind][-1])
    assert abs(_at(p, st, 1e-10).gap) < 1e-9
    # monotone in penetration
    f = [_fn(p, st, d) for d in DELTAS[kind]]
    assert all(b > a > 0 for a, b in zip(f, f[1:]))


def test_hunt_crossley_is_continuous_in_velocity_at_first_touch():
    """Unlike Kelvin-Voigt, F = k x^n (1 + 1.5 alpha xdot) has no jump on impact."""
    p = deformable_params()
    st = new_state(p)
    assert _fn(p, st, 1e-12, delta_dot=0.5) < 1e-12
    pr = rigid_params()
    # the rigid (Kelvin-Voigt) law does jump by b*xdot: documented, and why its damping
    # is critical rather than large
    assert _fn(pr, new_state(pr), 1e-12, delta_dot=0.01) == pytest.approx(
        pr.law.damping * 0.01, rel=1e-6)


@pytest.mark.parametrize("kind", ENVS)
def test_reported_law_matches_finite_differences(kind):
    """stiffness = dF/ddelta, damping = dF/ddelta_dot, -stiffness*gap = F_el: the plant's
    linear law reproduces the exact force and its slopes at the exchange point."""
    p = ENVS[kind]()
    st = new_state(p)
    for s in (0.0, 0.007, -0.013):
        for d in DELTAS[kind]:
            r = _at(p, st, d, s=s)
            h = max(1e-4 * d, 1e-9)  # above the rounding of y0 - delta
            k_fd = (_fn(p, st, d + h, s=s) - _fn(p, st, d - h, s=s)) / (2 * h)
            assert r.stiffness == pytest.approx(k_fd, rel=1e-6)
            # damping: the force is affine in delta_dot (away from the max(0, .) clamp)
            for frac in (0.05, 0.5):
                dd = frac * r.force_normal / r.damping
                b_fd = (_fn(p, st, d, dd, s) - _fn(p, st, d, -dd, s)) / (2 * dd)
                assert r.damping == pytest.approx(b_fd, rel=1e-6)
            # equivalent gap reproduces the elastic force
            assert -r.stiffness * r.gap == pytest.approx(r.force_normal, rel=1e-12)
            # the plant's law with the reported values gives the exact force, also moving
            for dd in (-2e-3, 5e-3):
                g_dot = -dd
                f_plant = max(0.0, -r.stiffness * r.gap - r.damping * g_dot)
                assert f_plant == pytest.approx(_fn(p, st, d, dd, s), rel=1e-12)


def test_rigid_law_is_the_linear_penalty_with_geometric_gap():
    p = rigid_params(k_contact=1e7)
    st = new_state(p)
    r = _at(p, st, 2e-8)
    assert r.stiffness == 1e7 and r.force_normal == pytest.approx(0.2)
    assert r.gap == pytest.approx(-2e-8) and r.penetration == pytest.approx(2e-8)
    for k in (1e2, 1e5, 1e7):  # the accepted range, critically damped on 4.7 g
        q = rigid_params(k_contact=k)
        assert q.law.damping == pytest.approx(2 * math.sqrt(k * 4.7e-3))


def test_rigid_contact_does_not_bounce():
    """The 4.7 g tip pressed with the task's 0.3 N hits the default (critically damped)
    surface at 0.01-0.2 m/s: it never leaves it and settles on F/k without oscillating.
    An undamped penalty throws it off the surface."""
    def impact(p, v0, t_end=5e-3, dt=2e-7, preload=0.3):
        st = new_state(p)
        sf = p.surface
        m, y, v = 4.7e-3, sf.y0, -v0  # on the surface, moving into it
        ys = np.empty(int(t_end / dt))
        for i in range(ys.size):
            fy = contact_wrench(p, st, (sf.x0, y), (0.0, v))[1]
            v += (fy - preload) / m * dt  # semi-implicit Euler
            y += v * dt
            ys[i] = y
        return sf.y0 - ys  # penetration history

    for v0 in (0.01, 0.2):
        pen = impact(rigid_params(), v0)
        eq = 0.3 / 1e5
        assert pen.min() > 0.0                                  # never lifted off
        after = pen[pen.argmax():]
        assert after.min() > eq * (1 - 1e-3)                    # no undershoot: no oscillation
        assert pen[-1] == pytest.approx(eq, rel=1e-3)
        assert impact(rigid_params(damping_ratio=0.0), v0).min() < 0.0   # undamped: bounces


def test_hertz_coefficient_and_deformable_defaults():
    E, R = DEFORMABLE_DEFAULTS["youngs_modulus"], DEFORMABLE_DEFAULTS["indenter_radius"]
    assert hertz_coefficient(E, R) == pytest.approx(16 / 9 * E * math.sqrt(R))
    p = deformable_params()
    st = new_state(p)
    # default tissue: 0.3 N (the task's largest force) indents about 3 mm, tangent 148 N/m
    d03 = (0.3 / p.law.k) ** (2 / 3)
    assert d03 == pytest.approx(3.05e-3, rel=0.01)
    assert _at(p, st, d03).stiffness == pytest.approx(148, rel=0.01)


@pytest.mark.parametrize("n", [1.0, 1.2, 2.0])
def test_hunt_crossley_tangent_for_other_exponents(n):
    law = HuntCrossleyLaw(k=500.0, n=n, alpha=0.7)
    for d in (1e-4, 2e-3):
        f, k = law.elastic(d, 0.0, 0.0)
        h = 1e-7 * d
        assert k == pytest.approx((law.elastic(d + h, 0, 0)[0] - law.elastic(d - h, 0, 0)[0])
                                  / (2 * h), rel=1e-6)
        assert f == pytest.approx(500.0 * d**n)


# ---------------------------------------------------------------------------- friction
@pytest.mark.parametrize("kind", ["rigid", "deformable"])
def test_friction_opposes_sliding_and_is_bounded(kind):
    p = ENVS[kind](cut_ratio=0.0) if kind != "rigid" else rigid_params()
    st = new_state(p)
    mu, vreg = p.friction.mu, p.friction.v_reg
    rng = np.random.default_rng(3)
    d = DELTAS[kind][2]
    for vt, vn in zip(rng.uniform(-0.05, 0.05, 40), rng.uniform(-0.002, 0.002, 40)):
        r = _at(p, st, d, vx=vt, vy=vn)
        assert r.force_tangential * vt <= 0.0                       # opposes sliding
        assert abs(r.force_tangential) <= mu * r.force_normal * (1 + 1e-12)
        # Coulomb once sliding is well above the regularisation speed
        if abs(vt) > 5 * vreg:
            assert abs(r.force_tangential) == pytest.approx(mu * r.force_normal, rel=1e-3)
        # the force on the tool is the sum of its normal and tangential parts
        assert math.hypot(r.force_x, r.force_y) == pytest.approx(
            math.hypot(r.force_normal, r.force_tangential), rel=1e-12)
    assert _at(p, st, d, vx=0.0).force_tangential == 0.0             # no stiction force at rest
    assert _at(p, st, d).friction_coefficient == mu


def test_friction_on_an_inclined_surface():
    p = rigid_params(surface_x=0.1, surface_y=0.2, surface_angle=math.radians(30))
    st = new_state(p)
    t = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    n = np.array([-t[1], t[0]])
    r0 = np.array([0.1, 0.2]) + 0.01 * t - 2e-6 * n
    v = 0.02 * t
    fx, fy, fn, ft = contact_wrench(p, st, tuple(r0), tuple(v))
    assert fn == pytest.approx(0.2)
    assert np.dot([fx, fy], n) == pytest.approx(fn) and np.dot([fx, fy], t) == pytest.approx(ft)
    assert ft == pytest.approx(-0.2 * fn, rel=1e-6)
    assert evaluate(p, st, *r0, *v).surface_position == pytest.approx(0.01)


# ---------------------------------------------------------------------------- cutting, groove
def _pass(p, st, s_from, s_to, delta, step=2e-5):
    """Slide the tip at constant penetration below the undisturbed surface."""
    pts = np.arange(s_from, s_to + 0.5 * step * np.sign(s_to - s_from), step * np.sign(s_to - s_from))
    r = [_point(p, s, delta) for s in pts]
    for a, b in zip(r, r[1:]):
        advance_state(p, st, a, b)


@pytest.mark.parametrize("kind", ["deformable", "nonuniform"])
def test_cutting_only_while_penetrating_and_moving(kind):
    p = ENVS[kind]()
    st = new_state(p)
    mu, J, phi = p.friction.mu, p.blade.toughness, p.blade.cut_ratio
    d = 1e-3
    # penetrating, at rest: resistance available but no tangential force, no cut
    r = _at(p, st, d)
    assert r.force_tangential == 0.0
    sf = p.surface
    r_tip = (sf.x0, sf.y0 - d)
    for _ in range(50):
        advance_state(p, st, r_tip, r_tip)
    assert not st.cut.any() and not st.groove.any()
    # apart, moving: nothing
    assert _at(p, st, -1e-4, vx=0.01).cutting_force == 0.0
    _pass(p, st, 0.0, 0.01, -1e-4)
    assert not st.cut.any()
    # penetrating and moving: friction plus J * slit depth, against the motion
    r = _at(p, st, d, vx=0.01)
    assert r.cutting_force == pytest.approx(J * phi * d)
    assert r.force_tangential == pytest.approx(-(mu * r.force_normal + J * phi * d), rel=1e-6)
    assert _at(p, st, d, vx=-0.01).force_tangential == pytest.approx(-r.force_tangential)
    _pass(p, st, 0.0, 0.01, d)
    ds = p.grid.ds  # the trapezoid rule adds half a cell at each end of the slit
    assert cut_area(p, st) == pytest.approx((0.01 + ds) * phi * d, rel=1e-9)
    # the rigid surface is never cut
    q = rigid_params()
    assert _at(q, new_state(q), 1e-5, vx=0.01).cutting_force == 0.0


def test_groove_persists_lowers_the_surface_and_deepens():
    p = deformable_params()
    st = new_state(p)
    phi, L = p.blade.cut_ratio, p.blade.length
    d = 2e-3
    _pass(p, st, 0.0, 0.02, d)
    g_mid = groove_at(p, st, 0.01)
    assert g_mid == pytest.approx(phi * d, rel=1e-9)               # slit behind the blade
    # over the blade's length behind the tip the slit opens in proportion to the distance
    for f in (0.0, 0.25, 0.5, 0.75, 1.0):
        assert groove_at(p, st, 0.02 - f * L) == pytest.approx(f * phi * d, rel=1e-9, abs=1e-15)
    assert groove_at(p, st, 0.03) == 0.0 and groove_at(p, st, -0.01) == 0.0
    # lift off and wait: the groove stays, and opens fully once the blade has left
    _pass(p, st, 0.02, 0.03, -5e-3)
    saved = st.copy()
    assert groove_at(p, st, 0.01) == g_mid
    assert groove_at(p, st, 0.02 - 0.5 * L) == pytest.approx(g_mid, rel=1e-9)
    # over the groove the surface is lower: same tip height, less penetration and force
    r_over, r_fresh = _at(p, st, d, s=0.01), _at(p, st, d, s=0.04)
    assert r_over.penetration == pytest.approx(d - g_mid)
    assert r_over.groove_depth == pytest.approx(g_mid)
    assert r_over.force_normal < 0.5 * r_fresh.force_normal
    # a second pass at the same depth below the undisturbed surface deepens the slit by
    # phi * (d - g): the material is met only below the first cut
    _pass(p, st, 0.03, -0.005, d)
    assert groove_at(p, st, 0.01) == pytest.approx(g_mid + phi * (d - g_mid), rel=1e-9)
    # state copies are independent (rollback)
    assert groove_at(p, saved, 0.01) == g_mid


def _turn_of_stroke(p, step_s):
    """Cut forward to s = 10 mm at 2 mm penetration, then return to 0 at 2.5 mm, in steps of
    step_s [m] (2.4 mm/s at 2 ms: 4.8 um); the groove under the tip at every step."""
    st = new_state(p)
    _pass(p, st, -0.005, 0.01, 2e-3)
    seen = []
    path = np.arange(0.01, 0.0, -step_s)
    for a, b in zip(path, path[1:]):
        advance_state(p, st, _point(p, a, 2.5e-3), _point(p, b, 2.5e-3))
        seen.append(groove_at(p, st, b))
    return st, path[1:], np.array(seen)


def test_the_returning_blade_slides_down_its_own_slit():
    """Where the stroke turns, the surface under the tip must not step. The slit the
    blade leaves opens over its length behind it, so the tip returning over the end of its
    cut descends a slope of (slit depth / blade length), about 0.5, and the groove under it
    changes per 2 ms step by that slope times the step's travel, not by the slit's depth."""
    p = deformable_params()
    phi, L = p.blade.cut_ratio, p.blade.length
    step_s = 4.8e-6
    st, s, seen = _turn_of_stroke(p, step_s)
    slit = phi * 2e-3
    jumps = np.abs(np.diff(seen))
    # the slope is slit / L; within the cell the tip leaves, the opening of the node it has
    # just re-cut (deeper, at 2.5 mm) and that node's interpolation weight change together,
    # which at most doubles it. A slit that opened only behind the blade stepped by `slit`.
    assert jumps.max() <= 2.0 * (st.cut.max() / L) * step_s
    assert jumps.max() < 0.01 * slit
    assert seen[-1] == pytest.approx(slit, rel=1e-9)            # in the open slit at the end
    # the descent starts at the turn and is done one blade length later
    assert seen[0] < 0.05 * slit and np.interp(-(0.01 - L), -s, seen) > 0.95 * slit
    # every node farther than L from the tip shows all of its slit
    x = p.grid.positions()
    far = np.abs(x - s[-1]) > L + 1e-12
    np.testing.assert_array_equal(st.groove[far], st.cut[far])


def test_slit_opening_does_not_depend_on_where_the_steps_fall():
    """The windowed update (only nodes within L of the tip's path and of its last end)
    equals the whole-grid rule groove = max over the steps' ends of cut * min(d / L, 1),
    also for a caller whose r_start is not the last r_end."""
    p = deformable_params()
    L, x = p.blade.length, p.grid.positions()
    st = new_state(p)
    ref = np.zeros_like(x)
    rng = np.random.default_rng(3)
    s_prev = 0.0
    for k in range(300):
        jump = k % 50 == 49                           # now and then, a start elsewhere
        s_a = rng.uniform(-0.02, 0.02) if jump else s_prev
        s_b = s_a + rng.normal(0.0, 2e-4)
        advance_state(p, st, _point(p, s_a, 2e-3), _point(p, s_b, 2e-3))
        ref = np.maximum(ref, st.cut * np.minimum(np.abs(x - s_b) / L, 1.0))
        s_prev = s_b
    far = np.abs(x - s_prev) > L
    np.testing.assert_allclose(st.groove[far], st.cut[far], rtol=0, atol=1e-15)
    np.testing.assert_allclose(st.groove, ref, rtol=0, atol=1e-15)


def test_the_cut_does_not_depend_on_how_the_path_is_split_into_steps():
    """advance_state cuts a short step (0-3 nodes, the 2 ms case) with plain floats and a
    long one with numpy: one 20 mm step and the same path in 2.4 um steps cut the same
    slit, on fresh material and on a second, deeper pass over a sloped first cut."""
    p = deformable_params()
    states = []
    for n in (1, 8334):
        st = new_state(p)
        for (a, da), (b, db) in (((-0.01, 1e-3), (0.01, 3e-3)), ((0.01, 3.5e-3), (-0.01, 2e-3))):
            s = np.linspace(a, b, n + 1)
            d = np.linspace(da, db, n + 1)
            for k in range(n):
                advance_state(p, st, _point(p, s[k], d[k]), _point(p, s[k + 1], d[k + 1]))
            # lift off, far away: all open
            advance_state(p, st, _point(p, b, -0.01), _point(p, 0.05, -0.01))
        states.append(st)
    assert states[0].cut.max() > 1.5e-3
    np.testing.assert_allclose(states[0].cut, states[1].cut, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(states[0].groove, states[1].groove, rtol=1e-12, atol=1e-18)


def test_cut_area_is_the_integral_of_the_cut():
    """cut_area, summed as advance_state deepens the cut, is the trapezoid integral of the
    cut over the grid, through short steps, long steps, deepening passes and the grid's
    end nodes (half weight)."""
    p = deformable_params(groove_s_min=-0.01, groove_s_max=0.01, groove_nodes=201)
    ds = p.grid.ds
    st = new_state(p)
    rng = np.random.default_rng(7)
    s_prev = -0.012                                      # off the grid
    for k in range(400):
        s_next = float(np.clip(s_prev + rng.normal(0.0, 1e-3 if k % 7 else 8e-3), -0.012, 0.012))
        advance_state(p, st, _point(p, s_prev, rng.uniform(0, 3e-3)),
                      _point(p, s_next, rng.uniform(0, 3e-3)))
        s_prev = s_next
    c = st.cut
    assert c[0] > 0.0 and c[-1] > 0.0                    # the ends are cut too
    assert cut_area(p, st) == pytest.approx(ds * (c.sum() - 0.5 * (c[0] + c[-1])), rel=1e-12)
    assert st.copy().area == st.area


def test_groove_is_capped_by_the_blade_height():
    p = deformable_params(blade_height=1e-3, cut_ratio=1.0)
    st = new_state(p)
    _pass(p, st, 0.0, 0.01, 4e-3)
    assert st.cut.max() == pytest.approx(1e-3)
    assert _at(p, st, 4e-3, vx=0.01, s=0.005).cutting_force == 0.0  # nothing left to cut


# ---------------------------------------------------------------------------- nonuniform
def test_nonuniform_reduces_to_uniform_with_equal_layers():
    E = 7e3
    pu = deformable_params(youngs_modulus=E)
    pn = nonuniform_params(layer_modulus=E, object_modulus=E, profile_amplitude=0.0)
    su, sn = new_state(pu), new_state(pn)
    # below the crush point (crush_strain * body thickness = 15 mm of the whole body)
    for d in (1e-5, 1e-4, 1e-3, 3e-3, 8e-3):
        for vx, vy in ((0.0, 0.0), (0.01, -0.003), (-0.02, 0.004)):
            for s in (-0.02, 0.0, 0.013):
                ru, rn = _at(pu, su, d, vx, vy, s), _at(pn, sn, d, vx, vy, s)
                for a, b in zip(ru, rn):
                    assert a == pytest.approx(b, rel=1e-12, abs=1e-15)
    # also once both are grooved the same way
    for st, p in ((su, pu), (sn, pn)):
        _pass(p, st, 0.0, 0.015, 2e-3)
    np.testing.assert_allclose(sn.groove, su.groove, rtol=1e-12)
    for a, b in zip(_at(pu, su, 2e-3, 0.01, 0, 0.007), _at(pn, sn, 2e-3, 0.01, 0, 0.007)):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15)
    # any split of one material is the same body
    pn2 = nonuniform_params(layer_modulus=E, object_modulus=E, profile_amplitude=0.0,
                            layer_thickness=12e-3)
    assert _fn(pn2, new_state(pn2), 2e-3) == pytest.approx(_fn(pu, su, 2e-3, s=0.04), rel=1e-12)


def test_nonuniform_stiffness_follows_the_profile_along_the_surface():
    a, lam = 0.5, 0.04
    # without a layer the stiffness at a given penetration is the object's, times the profile
    p0 = nonuniform_params(layer_thickness=0.0, profile_amplitude=a, profile_wavelength=lam)
    st0 = new_state(p0)
    s = np.linspace(-0.04, 0.04, 81)
    k = np.array([_at(p0, st0, 2e-3, s=si).stiffness for si in s])
    factor = 1 + a * np.sin(2 * np.pi * s / lam)
    np.testing.assert_allclose(k / k[40], factor, rtol=1e-12)
    # with the default layer: the series law, computed independently here
    p = nonuniform_params(profile_amplitude=a, profile_wavelength=lam)
    st = new_state(p)
    law = p.law
    w1 = law.layer_thickness / law.body_thickness
    d = 2e-3
    for si, fi in zip(s, factor):
        ks = (w1 * law.k_layer ** (-2 / 3) + (1 - w1) * (law.k_object * fi) ** (-2 / 3)) ** -1.5
        r = _at(p, st, d, s=si)
        assert r.force_normal == pytest.approx(ks * d**1.5, rel=1e-12)
        assert r.stiffness == pytest.approx(1.5 * ks * d**0.5, rel=1e-12)
    ks_all = np.array([_at(p, st, d, s=si).stiffness for si in s])
    assert np.argmax(ks_all) == np.argmax(factor) and np.argmin(ks_all) == np.argmin(factor)
    assert ks_all.max() / ks_all.min() > 2.0  # the profile shows through the layer


def test_layer_crush_is_continuous_and_stiffens():
    # a layer softer than the object is crushed within the working range
    p = nonuniform_params(layer_modulus=1e3, object_modulus=20e3, layer_thickness=6e-3,
                          body_thickness=20e-3, crush_strain=0.5, profile_amplitude=0.0)
    law = p.law
    st = new_state(p)
    w1, eps, h = 0.3, 0.5, 6e-3
    f_crush = law.k_layer * (eps * 20e-3) ** 1.5
    c = w1 * law.k_layer ** (-2 / 3) + (1 - w1) * law.k_object ** (-2 / 3)
    d_crush = c * f_crush ** (2 / 3)
    lo, hi = _at(p, st, d_crush * (1 - 1e-9)), _at(p, st, d_crush * (1 + 1e-9))
    assert lo.force_normal == pytest.approx(f_crush, rel=1e-6)
    assert hi.force_normal == pytest.approx(lo.force_normal, rel=1e-6)    # continuous
    assert hi.stiffness > 2 * lo.stiffness                                # crushed: stiffer
    # after crushing only the object yields: F = k2 ((delta - eps h) / w2)^n
    d = 1.5 * d_crush
    r = _at(p, st, d)
    assert r.force_normal == pytest.approx(law.k_object * ((d - eps * h) / (1 - w1)) ** 1.5)
    hh = 1e-7 * d
    assert r.stiffness == pytest.approx((_fn(p, st, d + hh) - _fn(p, st, d - hh)) / (2 * hh),
                                        rel=1e-6)
    assert -r.stiffness * r.gap == pytest.approx(r.force_normal)


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("make, kw, words", [
    (rigid_params, dict(k_contact=0.0), ["k_contact = 0.0", "> 0"]),
    (rigid_params, dict(k_contact=-1e5), ["k_contact = -100000.0"]),
    (rigid_params, dict(contact_mass=-1.0), ["contact_mass"]),
    (rigid_params, dict(mu=-0.1), ["mu = -0.1"]),
    (rigid_params, dict(surface_y=math.nan), ["surface_y = nan"]),
    (deformable_params, dict(youngs_modulus=0.0), ["youngs_modulus = 0.0"]),
    (deformable_params, dict(youngs_modulus=-5e3), ["youngs_modulus = -5000.0"]),
    (deformable_params, dict(poisson_ratio=0.7), ["poisson_ratio = 0.7"]),
    (deformable_params, dict(blade_length=1e-6), ["blade_length", "grid spacing"]),
    (deformable_params, dict(groove_nodes=1), ["groove_nodes = 1"]),
    (nonuniform_params, dict(layer_thickness=0.05, body_thickness=0.03),
     ["layer_thickness = 0.05", "body_thickness = 0.03", "thinner"]),
    (nonuniform_params, dict(layer_thickness=0.03, body_thickness=0.03), ["layer_thickness"]),
    (nonuniform_params, dict(object_modulus=-1.0), ["object_modulus = -1.0"]),
    (nonuniform_params, dict(profile_amplitude=1.0), ["profile_amplitude = 1.0"]),
    (nonuniform_params, dict(crush_strain=0.0), ["crush_strain"]),
])
def test_bad_parameters_are_refused_with_their_name_and_value(make, kw, words):
    with pytest.raises(ContactModelError) as e:
        make(**kw)
    for w in words:
        assert w in str(e.value)


def test_layered_law_checks_its_profile():
    with pytest.raises(ContactModelError, match="profile_wavelength"):
        StiffnessProfile(0.2, 0.0)
    with pytest.raises(ContactModelError, match="thinner"):
        LayeredLaw(1.0, 1.0, layer_thickness=2.0, body_thickness=1.0)
