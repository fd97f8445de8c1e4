"""Long communication steps keep their accuracy (docs/fmus.md, communication steps): a step longer than the
plant's max_step is taken as equal steps of at most max_step, the law re-based to the tip at
each one's start, on the numpy path and the C path alike."""
import numpy as np
import pytest

from fmus.common.geometry import Task
from fmus.plant import fast
from fmus.plant.dynamics import terms
from fmus.plant.integrator import ContactLaw, inner_steps
from fmus.plant.model import OUTPUT_NAMES, Plant
from fmus.plant.params import PlantParams

PATHS = [False] + ([True] if fast.library() is not None else [])
FREE = ContactLaw(1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
SURFACE_Y = Task.default().surface_y


def _tip_after(H, native, T=1.0):
    p = Plant(PlantParams(), c_step=native)
    for _ in range(round(T / H)):
        p.step([0.01, -0.01, 0.0, 0.0], FREE, H)
    return np.array([p.outputs["tip_x"], p.outputs["tip_y"]])


@pytest.mark.parametrize("native", PATHS, ids=["numpy", "C"][:len(PATHS)])
def test_a_one_second_step_agrees_with_2ms_steps_as_well_as_1ms_steps_do(native):
    # the case: tip_y was 0.3638 m with 2 ms steps and 0.1966 m with one 1 s step
    two_ms = _tip_after(0.002, native)
    one_ms = _tip_after(0.001, native)
    tol = np.abs(one_ms - two_ms).max()
    assert 1e-6 < tol < 1e-3  # the 1 ms / 2 ms difference: about 0.03 mm
    for H in (1.0, 0.05, 0.01):
        assert np.abs(_tip_after(H, native) - two_ms).max() <= tol, H


def test_the_substep_count_follows_the_step_length():
    assert inner_steps(0.002, 0.002) == 1 and inner_steps(0.001, 0.002) == 1
    assert inner_steps(0.0021, 0.002) == 2 and inner_steps(1.0, 0.002) == 500
    assert inner_steps(0.05, 0.002) == 25


def _pressing(native):
    """A plant whose motors push the tip down onto a flat rigid surface just below it."""
    p = Plant(PlantParams(encoder_ppr=0), c_step=native)
    tff = terms(p.model, p.state.q, p.state.qd).J_tip[:, :4].T @ [0.01, -0.2]
    return p, tff


def _law(p):
    return ContactLaw(gap=p.outputs["tip_y"] - SURFACE_Y - 1e-5, normal_x=0.0, normal_y=1.0,
                      stiffness=1e5, damping=5.0, friction_coefficient=0.2, cutting_force=0.01)


@pytest.mark.parametrize("native", PATHS, ids=["numpy", "C"][:len(PATHS)])
def test_a_long_step_in_contact_is_the_short_steps_with_the_law_rebased(native):
    # a flat surface's law, re-based to the tip, is the law the surface would report there:
    # one 20 ms step then equals ten 2 ms steps that exchange the law every step
    a, tff = _pressing(native)
    b, _ = _pressing(native)
    for pl in (a, b):  # into contact, identically
        for _ in range(25):
            pl.step(tff, _law(pl), 0.002)
    for _ in range(10):
        b.step(tff, _law(b), 0.002)
    a.step(tff, _law(a), 0.02)
    assert b.state.f_n > 0.01 and a.state.t == pytest.approx(0.07, abs=1e-15)
    for k in ("tip_x", "tip_y", "ft_fy", "ft_fz", "beam_deflection", "contact_force_y"):
        assert a.outputs[k] == pytest.approx(b.outputs[k], rel=1e-9, abs=1e-12), k


@pytest.mark.skipif(len(PATHS) < 2, reason=f"no C plant step: {fast.unavailable_reason()}")
def test_numpy_and_c_agree_on_long_steps_in_contact():
    (a, tff), (b, _) = _pressing(False), _pressing(True)
    for _ in range(25):
        a.step(tff, _law(a), 0.002)
        b.step(tff, _law(b), 0.002)
    for _ in range(3):
        a.step(tff, _law(a), 0.05)
        b.step(tff, _law(b), 0.05)
    assert a.state.f_n > 0.01
    for k in OUTPUT_NAMES:
        assert a.outputs[k] == pytest.approx(b.outputs[k], rel=1e-8, abs=1e-11), k
