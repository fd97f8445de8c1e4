"""The plant's initial pose is computed once, in C (fmus/plant/csrc/initial_pose.c), for the
PythonFMU slave through ctypes and for the native plant.c; kinematics.inverse_kinematics
stays the reference and the fallback."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from fmus.common import clib
from fmus.common.kinematics import UnreachablePose, inverse_kinematics
from fmus.plant import initial_pose
from fmus.plant.model import Plant
from fmus.plant.params import PlantParams

P = PlantParams()
MODEL = Plant(P).model


@pytest.fixture()
def c_pose():
    fn = initial_pose._c()
    if fn is None:
        pytest.skip(f"no C initial pose: {clib.reason(initial_pose.C_SOURCE)}")
    return fn


def _poses():
    for dx, dy, dz in itertools.product((-0.05, 0.0, 0.03), (-0.04, 0.0, 0.05), (-0.3, 0.0, 0.2)):
        yield P.tip_x0 + dx, P.tip_y0 + dy, P.zeta0 + dz


def test_the_plant_takes_its_initial_pose_from_the_c_code(c_pose, monkeypatch):
    calls = []
    monkeypatch.setattr(initial_pose, "_fn", [lambda *a: calls.append(a) or c_pose(*a)])
    plant = Plant(PlantParams(tip_x0=P.tip_x0 + 0.01))
    assert len(calls) == 1
    want = initial_pose.initial_theta(MODEL.geom, P.tip_x0 + 0.01, P.tip_y0, P.zeta0, MODEL.seg)
    assert np.array_equal(plant.state.q[:4], want)


def test_the_c_pose_is_the_reference_s_to_round_off_and_refuses_the_same(c_pose):
    """numpy's sin, cos, atan2 and hypot may differ from the project's own (fpm_math.h) in
    the last bit (a few ulp of the angles after the chain); the reachability and the arm
    named are the same."""
    reached = 0
    for x, y, z in _poses():
        try:
            want = inverse_kinematics(MODEL.geom, x, y, z, MODEL.seg)
        except UnreachablePose as e:
            with pytest.raises(UnreachablePose, match=str(e).split(" arm")[0]):
                initial_pose.initial_theta(MODEL.geom, x, y, z, MODEL.seg)
            continue
        got = initial_pose.initial_theta(MODEL.geom, x, y, z, MODEL.seg)
        assert np.all(np.abs(got - want) <= 1e-15), (x, y, z, got - want)
        reached += 1
    assert reached >= 10
    # the shipped default pose: the same bits (the shipped records do not change)
    assert np.array_equal(
        initial_pose.initial_theta(MODEL.geom, P.tip_x0, P.tip_y0, P.zeta0, MODEL.seg),
        inverse_kinematics(MODEL.geom, P.tip_x0, P.tip_y0, P.zeta0, MODEL.seg))


def test_without_the_library_the_reference_computes_it():
    x, y, z = P.tip_x0 + 0.01, P.tip_y0, P.zeta0
    assert np.array_equal(initial_pose.initial_theta(MODEL.geom, x, y, z, MODEL.seg, c_code=False),
                          inverse_kinematics(MODEL.geom, x, y, z, MODEL.seg))
