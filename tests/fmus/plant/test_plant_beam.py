"""The beam discretisation (fmus/plant/beam.py) against beam theory: the corrected Eq. 1, the
statics-scaled Hencky chain, and the frequencies that decide the default layout."""
import math

import numpy as np
import pytest

from fmus.common.geometry import BeamData
from fmus.plant import beam as bm

BEAM = BeamData()


def printed_eq1(EI, L, n_s):
    """Eq. 1 exactly as printed, with L_sl = L / (n_s + 1)."""
    L_sl = L / (n_s + 1)
    return 3 * EI * n_s * (n_s + 1) * (2 * n_s + 1) / (L_sl * 6 * (n_s + 1) ** 2)


@pytest.mark.parametrize("n_s", [1, 2, 3, 5, 8])
def test_printed_eq1_is_ns_plus_1_times_too_stiff_and_the_corrected_one_is_exact(n_s):
    K = bm.equal_spring_stiffness(BEAM.EI, BEAM.L, n_s)
    assert printed_eq1(BEAM.EI, BEAM.L, n_s) == pytest.approx((n_s + 1) * K, rel=1e-12)
    lay = bm.beam_layout(BEAM, n_s, "equal")
    # tip deflection per unit tip force = L^3 / (3 E I)
    assert lay.static_tip_compliance() * BEAM.tip_stiffness == pytest.approx(1.0, rel=1e-12)
    printed = bm.BeamLayout("equal", lay.seg, lay.x, lay.K * (n_s + 1), lay.mass)
    assert printed.static_tip_compliance() * BEAM.tip_stiffness == pytest.approx(1 / (n_s + 1))


@pytest.mark.parametrize("n_s", [1, 2, 4, 5, 7])
def test_hencky_chain_static_tip_deflection_is_exact(n_s):
    lay = bm.beam_layout(BEAM, n_s, "hencky")
    assert lay.static_tip_compliance() * BEAM.tip_stiffness == pytest.approx(1.0, rel=1e-12)
    # the plain Hencky springs K = EI / l_e are 1/(4 n_s^2) too stiff: why we scale them
    plain = bm.BeamLayout("hencky", lay.seg, lay.x, np.full(n_s, BEAM.EI * n_s / BEAM.L), lay.mass)
    assert plain.static_tip_compliance() * BEAM.tip_stiffness == pytest.approx(1 - 1 / (4 * n_s**2))


@pytest.mark.parametrize("layout", bm.LAYOUTS)
def test_sub_links_cover_the_beam_and_carry_its_mass(layout):
    lay = bm.beam_layout(BEAM, 5, layout)
    assert np.sum(lay.seg) == pytest.approx(BEAM.L)
    assert np.sum(lay.mass) == pytest.approx(BEAM.mass)
    assert np.all(np.diff(lay.x) > 0) and 0 < lay.x[0] and lay.x[-1] < BEAM.L
    if layout == "hencky":
        assert lay.seg[0] == pytest.approx(0.5 * lay.seg[1]) == pytest.approx(lay.seg[-1])


def test_default_hencky_n5_first_frequency_within_1_percent_equal_layout_is_not():
    w1 = bm.euler_bernoulli(BEAM)
    assert w1 / (2 * math.pi) == pytest.approx(6.32, abs=0.01)
    hencky = bm.clamped_modes(bm.beam_layout(BEAM, 5, "hencky"), BEAM)
    equal = bm.clamped_modes(bm.beam_layout(BEAM, 5, "equal"), BEAM)
    assert abs(hencky[0] / w1 - 1) < 0.005          # +0.42 %
    assert abs(equal[0] / w1 - 1) > 0.04            # +4.8 %: equal sub-links need ~25 springs
    assert abs(hencky[1] / bm.euler_bernoulli(BEAM, 2) - 1) < 0.03
    pinned = bm.clamped_modes(bm.beam_layout(BEAM, 5, "hencky"), BEAM, tip="pinned")
    assert abs(pinned[0] / bm.euler_bernoulli(BEAM, 1, "pinned") - 1) < 0.025


def test_first_frequency_converges_with_n_s():
    w1 = bm.euler_bernoulli(BEAM)
    errs = [bm.clamped_modes(bm.beam_layout(BEAM, n, "hencky"), BEAM)[0] / w1 - 1 for n in (2, 4, 8)]
    assert errs[0] > errs[1] > errs[2] > 0


def test_bad_layouts_are_rejected():
    with pytest.raises(ValueError, match="n_s"):
        bm.beam_layout(BEAM, 0)
    with pytest.raises(ValueError, match="layout"):
        bm.beam_layout(BEAM, 3, "uniform")
