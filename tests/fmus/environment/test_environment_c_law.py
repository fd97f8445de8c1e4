"""The contact laws in C (fmus/environment/csrc/contact.c via fmus/environment/fast.py)
against the numpy oracle (fmus/environment/contact.py): bit for bit.

Over many states drawn by hypothesis: the three shipped laws and variants of them (a tilted
surface, exponent n = 1, a uniform object, a layer crushed or cut through, no friction, no
cutting), on grooves cut by random strokes, both ways, with long jumps (advance_state's
vectorised branch) and turns at the slit ends; every field of every report, and the groove,
cut, area and s_last after every advance, compared by their bits (signed zeros included).
Then the slaves: C by default, the numpy fallback with one warning, and the same outputs.

Bit for bit holds where both call the same pow, sin and tanh: here the C is compiled with
FLEXPM_NATIVE_LIBM=system (fpm_math.h's names are the platform's libm, which numpy calls
too). The C as shipped, on the project's own functions, is held to the oracle to round-off
(test_the_own_math_functions_keep_the_c_law_within_round_off_of_the_oracle).
"""
from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from fixtures.processes import HANG  # a hang guard, never a speed limit
from hypothesis import example, given, settings, strategies as st

from fmus.common.fmi_slave import ModelError
from fmus.environment import contact, fast
from fmus.environment.contact import (EnvironmentParams, Friction, HuntCrossleyLaw,
                                      LayeredLaw, StiffnessProfile, Surface)

pytestmark = [pytest.mark.skipif(fast.library() is None,
                                 reason=f"no C contact law: {fast.unavailable_reason()}"),
              pytest.mark.usefixtures("system_libm")]


_LIBRARY = fast.library  # tests replace fast.library; the cache is this one's


def _rebind():
    from fmus.common import clib
    with clib._lock:
        clib._loaded.clear()
    _LIBRARY.cache_clear()


@pytest.fixture
def system_libm(monkeypatch):
    """The C law on the platform's libm, as the numpy oracle; the own functions after."""
    monkeypatch.setenv("FLEXPM_NATIVE_LIBM", "system")
    _rebind()
    assert fast.library() is not None, fast.unavailable_reason()
    yield
    monkeypatch.delenv("FLEXPM_NATIVE_LIBM")
    _rebind()


def _bits(values) -> bytes:
    return struct.pack(f"{len(values)}d", *(float(v) for v in values))


def _variants():
    """name -> EnvironmentParams: the shipped three and the corners of their laws."""
    d = contact.deformable_params()
    nu = contact.nonuniform_params()
    lay = nu.law
    return {
        "rigid": contact.rigid_params(),
        "rigid-tilted": contact.rigid_params(surface_angle=0.3, mu=0.0),
        "deformable": d,
        "deformable-tilted": contact.deformable_params(surface_angle=-0.2, cut_ratio=1.0),
        "deformable-no-cut": contact.deformable_params(cut_ratio=0.0, fracture_toughness=0.0),
        "hunt-crossley-n1": EnvironmentParams(d.surface, HuntCrossleyLaw(300.0, 1.0, 0.5),
                                              d.friction, d.blade, d.grid),
        "nonuniform": nu,
        "nonuniform-uniform-object": contact.nonuniform_params(profile_amplitude=0.0),
        # a layer that is crushed early and cut through by a 1 mm slit (w1 = 0 there)
        "nonuniform-thin-layer": contact.nonuniform_params(layer_thickness=0.6e-3,
                                                           crush_strain=0.2, cut_ratio=1.0,
                                                           profile_phase=1.0),
        "layered-n1": EnvironmentParams(
            nu.surface, LayeredLaw(lay.k_layer, lay.k_object, 3e-3, 30e-3, 0.5, 1.0, 1.0,
                                   StiffnessProfile(0.3, 0.02, 0.5)),
            Friction(0.3, 2e-3), nu.blade, nu.grid),
    }


VARIANTS = _variants()


def _strokes(params, seed, n):
    """n tip paths (r0, r1) over the surface: pressed up to 4 mm, sliding both ways over a
    few millimetres and turning, now and then a jump of up to 5 mm (several grid nodes)."""
    rng = np.random.default_rng(seed)
    sf = params.surface
    s, h = 0.0, 0.0
    out = []
    for _ in range(n):
        ds = rng.normal(0.0, 1.2e-4) if rng.random() > 0.1 else rng.uniform(-5e-3, 5e-3)
        s1 = float(np.clip(s + ds, -0.07, 0.07))   # beyond the grid's ends too
        h1 = float(np.clip(h + rng.normal(0.0, 2e-4), -4e-3, 1e-3))
        r0 = (sf.x0 + sf.tx * s + sf.nx * h, sf.y0 + sf.ty * s + sf.ny * h)
        r1 = (sf.x0 + sf.tx * s1 + sf.nx * h1, sf.y0 + sf.ty * s1 + sf.ny * h1)
        out.append((r0, r1))
        s, h = s1, h1
    return out


def _assert_same_state(a, b, where):
    assert a.groove.tobytes() == b.groove.tobytes(), where
    assert a.cut.tobytes() == b.cut.tobytes(), where
    assert _bits([a.area, a.s_last]) == _bits([b.area, b.s_last]), where


@settings(max_examples=100, deadline=None)
# the stiffness while apart, n = 1: the compiler folded pow(x, -1) into 1 / x (one bit off)
@example(name="layered-n1", seed=88, probes=[(0.0, 0.0, 0.0, 0.0)])
@given(name=st.sampled_from(sorted(VARIANTS)), seed=st.integers(0, 2**32 - 1),
       probes=st.lists(st.tuples(st.floats(-0.075, 0.075), st.floats(-5e-3, 1.5e-3),
                                 st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
                       min_size=1, max_size=8))
def test_c_law_equals_the_numpy_oracle_bit_for_bit(name, seed, probes):
    params = VARIANTS[name]
    c, ref = fast.law(params), fast.law(params, c_code=False)
    assert c.in_c and not ref.in_c
    sc, sr = contact.new_state(params), contact.new_state(params)
    sf = params.surface
    for k, (r0, r1) in enumerate(_strokes(params, seed, 120)):
        c.advance_state(sc, r0, r1)
        ref.advance_state(sr, r0, r1)
        _assert_same_state(sc, sr, (name, seed, k))
        # the tip where the stroke ended, moving along it, and the probes around it
        v = ((r1[0] - r0[0]) / 0.002, (r1[1] - r0[1]) / 0.002)
        points = [(r1[0], r1[1], v[0], v[1])]
        if k % 20 == 0:
            points += [(sf.x0 + sf.tx * s + sf.nx * h, sf.y0 + sf.ty * s + sf.ny * h, vx, vy)
                       for s, h, vx, vy in probes]
        for u in points:
            a, b = c.evaluate(sc, *u), ref.evaluate(sr, *u)
            assert type(a) is type(b) and type(a.in_contact) is bool
            assert _bits(a) == _bits(b), (name, seed, k, u, a, b)


def test_the_oracle_comparison_reaches_every_part_of_the_laws():
    """The states above do reach the groove, the slit ends, the profile, friction, the
    cutting force, the crushed layer and a layer cut through, on both paths alike."""
    seen = dict(groove=0, cutting=0, friction=0, slope=0, crushed=0, cut_through=0)
    for name in ("deformable", "nonuniform-thin-layer"):
        params = VARIANTS[name]
        c, ref = fast.law(params), fast.law(params, c_code=False)
        sc, sr = contact.new_state(params), contact.new_state(params)
        law = params.law
        for r0, r1 in _strokes(params, 7, 2000):
            c.advance_state(sc, r0, r1)
            ref.advance_state(sr, r0, r1)
            u = (r1[0], r1[1], (r1[0] - r0[0]) / 0.002, (r1[1] - r0[1]) / 0.002)
            a, b = c.evaluate(sc, *u), ref.evaluate(sr, *u)
            assert _bits(a) == _bits(b)
            seen["groove"] += a.groove_depth > 0.0
            seen["cutting"] += a.cutting_force > 0.0
            seen["friction"] += a.in_contact and abs(a.force_tangential) > a.cutting_force
            seen["slope"] += abs(a.gap_slope) > 0.05   # the tip on a slit's sloping end
            if isinstance(law, LayeredLaw) and a.in_contact:
                h_loc = max(law.layer_thickness - a.groove_depth, 0.0)
                seen["cut_through"] += h_loc == 0.0
                seen["crushed"] += (h_loc > 0.0 and a.penetration > law.crush_strain * h_loc
                                    * 3.0)
        _assert_same_state(sc, sr, name)
    assert all(n > 10 for n in seen.values()), seen


def test_nonuniform_stiffness_varies_along_the_surface_in_both():
    params = VARIANTS["nonuniform"]
    c, ref = fast.law(params), fast.law(params, c_code=False)
    st_ = contact.new_state(params)
    sf = params.surface
    ks = []
    for s in np.linspace(-0.03, 0.03, 61):
        u = (sf.x0 + s, sf.y0 - 2e-3, 0.0, 0.0)
        a, b = c.evaluate(st_, *u), ref.evaluate(st_, *u)
        assert _bits(a) == _bits(b)
        ks.append(a.stiffness)
    assert max(ks) > 1.5 * min(ks) > 0.0   # +-50 % of the object's modulus


def test_a_law_contact_c_lacks_routes_to_numpy_and_native_true_names_it():
    class Softer(HuntCrossleyLaw):  # a subclass may change elastic(): never guess
        pass
    d = VARIANTS["deformable"]
    params = EnvironmentParams(d.surface, Softer(100.0), d.friction, d.blade, d.grid)
    assert not fast.law(params).in_c
    assert "Softer" in fast.unavailable_reason()
    with pytest.raises(ModelError, match="Softer"):
        fast.law(params, c_code=True)
    assert fast.law(d).in_c and fast.unsupported(d) == ""


def test_a_groove_of_the_wrong_size_is_refused_not_read_past_its_end():
    params = VARIANTS["deformable"]
    c = fast.law(params)
    bad = contact.ContactState(np.zeros(10), np.zeros(10))
    with pytest.raises(ModelError, match="groove has shape \\(10,\\), its parameters 1201"):
        c.evaluate(bad, 0.28, 0.17, 0.0, 0.0)


def test_a_restored_groove_of_another_dtype_is_copied_and_followed():
    """set_internal_state may hand a list or a float32 array: the C code gets a float64
    copy, and a state swapped in is followed (its arrays, not the old ones)."""
    params = VARIANTS["deformable"]
    c, ref = fast.law(params), fast.law(params, c_code=False)
    sr = contact.new_state(params)
    for r0, r1 in _strokes(params, 3, 300):
        ref.advance_state(sr, r0, r1)
    sc = contact.ContactState(sr.groove.tolist(), sr.cut.astype(np.float32), sr.s_last, sr.area)
    sr.cut = sr.cut.astype(np.float32).astype(np.float64)
    tip = (params.surface.x0 + sr.s_last, params.surface.y0 - 2e-3, 0.01, 0.0)
    assert _bits(c.evaluate(sc, *tip)) == _bits(ref.evaluate(sr, *tip))
    assert sc.groove.dtype == np.float64 and sc.cut.dtype == np.float64
    for r0, r1 in _strokes(params, 4, 50):
        c.advance_state(sc, r0, r1)
        ref.advance_state(sr, r0, r1)
    _assert_same_state(sc, sr, "restored")


# ---------------------------------------------------------------------------- slaves
def _slave(cls_name):
    from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
    from fmus.environment.fpm_nonuniform_env_slave import NonuniformEnvironment
    from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
    cls = {c.__name__: c for c in (RigidEnvironment, DeformableEnvironment,
                                   NonuniformEnvironment)}[cls_name]
    s = cls(instance_name=cls_name, resources=None)
    s.setup()
    return s


def _run(s, n=600):
    rows = []
    x0, y0 = s.surface_x, s.surface_y
    for k in range(n):
        ph = k * 0.002
        s.tip_x = x0 + 0.02 * math.sin(3 * ph) + (0.004 if k % 200 == 7 else 0.0)
        s.tip_y = y0 + 0.0005 - 0.002 * (1 + math.sin(5 * ph))
        s.tip_vx, s.tip_vy = 0.06 * math.cos(3 * ph), -0.01 * math.cos(5 * ph)
        s.step(ph, 0.002)
        rows.append(tuple(s.report()) + (s._cut_area(),))
    return rows


@pytest.mark.parametrize("name", ["RigidEnvironment", "DeformableEnvironment",
                                  "NonuniformEnvironment"])
def test_slaves_evaluate_in_c_and_give_the_numpy_outputs(name, monkeypatch):
    import fmus.environment.slave_base as base
    s = _slave(name)
    assert s._law.in_c
    rows_c = _run(s)
    monkeypatch.setattr(fast, "library", lambda: None)
    monkeypatch.setattr(base, "_WARNED", True)
    r = _slave(name)
    assert not r._law.in_c
    rows_py = _run(r)
    assert [_bits(a) for a in rows_c] == [_bits(b) for b in rows_py]
    if name != "RigidEnvironment":
        assert max(row[-1] for row in rows_c) > 0.0  # it did cut


def test_slave_warns_once_without_the_c_law(monkeypatch):
    import fmus.environment.slave_base as base
    from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
    monkeypatch.setattr(fast, "library", lambda: None)
    monkeypatch.setattr(fast, "unavailable_reason", lambda: "no compiler (test)")
    monkeypatch.setattr(base, "_WARNED", False)
    logged = []
    for name in ("a", "b"):
        s = DeformableEnvironment(instance_name=name, resources=None)
        monkeypatch.setattr(s, "log", lambda msg, status=None, *a, **k: logged.append(msg))
        s.setup()
        assert not s._law.in_c
        s.tip_y = s.surface_y - 1e-3
        s.step(0.0, 0.002)
        assert s.report().force_normal > 0.0
    assert len(logged) == 1 and "no compiler (test)" in logged[0] and "numpy" in logged[0]


def test_the_own_math_functions_keep_the_c_law_within_round_off_of_the_oracle(monkeypatch):
    import fmus.environment.slave_base as base
    monkeypatch.delenv("FLEXPM_NATIVE_LIBM")
    _rebind()
    for name in ("DeformableEnvironment", "NonuniformEnvironment"):
        s = _slave(name)
        assert s._law.in_c
        rows_c = _run(s)
        with monkeypatch.context() as m:
            m.setattr(fast, "library", lambda: None)
            m.setattr(base, "_WARNED", True)
            rows_py = _run(_slave(name))
        a, b = np.array(rows_c, dtype=float), np.array(rows_py, dtype=float)
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=name)
    monkeypatch.setenv("FLEXPM_NATIVE_LIBM", "system")


def test_fmu_state_saved_on_one_path_restores_on_the_other(monkeypatch):
    import fmus.environment.slave_base as base
    s = _slave("NonuniformEnvironment")
    _run(s, 300)
    saved = s.get_internal_state()
    saved = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in saved.items()}
    after_c = _run(s, 200)
    monkeypatch.setattr(fast, "library", lambda: None)
    monkeypatch.setattr(base, "_WARNED", True)
    r = _slave("NonuniformEnvironment")
    r.set_internal_state(saved)
    after_py = _run(r, 200)
    assert [_bits(a) for a in after_c] == [_bits(b) for b in after_py]


_FMU_PROBE = r"""
import os, sys
sys.path.insert(0, sys.argv[2])
from conftest import Slave  # the tests' FMPy driver
s = Slave(sys.argv[1], "probe").init()
s.set(tip_y=s.get("tip_y") - 1e-3, tip_vx=0.01)
for i in range(10):
    assert s.step(i * 0.002, 0.002) == 0, s.messages
ident = s.md.coSimulation.modelIdentifier.lower()
print("REASON", sys.modules[f"fmus_{ident}.common.clib"].reason("environment/csrc/contact.c"))
print("FORCE", s.get("force_normal"))
s.close()
sys.stdout.flush()
os._exit(0)  # never unload a pythonfmu library at interpreter exit
"""


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["RigidEnvironment", "NonuniformEnvironment"])
def test_built_fmu_evaluates_in_c_from_its_prebuilt_library_without_a_compiler(
        name, built_fmus, tmp_path):
    import os
    import subprocess
    import sys
    env = dict(os.environ, CC=str(tmp_path / "no-compiler"),
               FLEXPM_NATIVE_CACHE=str(tmp_path / "empty-cache"))
    env.pop("FLEXPM_NATIVE", None)
    env.pop("FLEXPM_NATIVE_LIBM", None)  # the FMU's prebuilt library is the own functions'
    tests = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-c", _FMU_PROBE, str(built_fmus.path(name)),
                        str(tests)], capture_output=True, text=True, timeout=HANG, env=env,
                       cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    reason = next(ln for ln in r.stdout.splitlines() if ln.startswith("REASON"))
    assert "prebuilt" in reason and "contact-" in reason, reason
    force = float(next(ln for ln in r.stdout.splitlines() if ln.startswith("FORCE")).split()[1])
    assert force > 0.0
    assert not (tmp_path / "empty-cache").exists()
