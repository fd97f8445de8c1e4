"""GII link-length design: the index, its Jacobians, the optimiser, the shipped file.

Numbers measured when written (shipped settings: 7x5x3 region, DE seed 7 + SLSQP minimax):
GII 0.12771 (kinematic; tip force 0.200); best of 1,000 random geometries inside the bounds
0.0895 (79 of them feasible); one optimisation ~10 s on one core.
"""
import json
import math

import numpy as np
import pytest

from cosim.cli import design as design_cli
from fmus.common import kinematics as kin
from fmus.common.geometry import DEFAULT_GEOMETRY_FILE, Geometry, Task
from cosim.design import parameter_file
from cosim.design.gii import (DesignError, Limits, Region, as_params, batch, evaluate,
                             full_wrench_force_gii, indices)
from cosim.design.optimise import Bounds, Settings, optimise, random_geometries, scores

SHIPPED = Geometry.default()
SETTINGS = Settings.default()
REGION = SETTINGS.region


def test_shipped_file_records_settings_and_reproducing_command():
    data = json.loads(DEFAULT_GEOMETRY_FILE.read_text())
    assert data["provenance"]["command"].startswith("cosim design")
    # the shipped file was made with the default settings, so plain `cosim design` reproduces it
    assert parameter_file.settings_from_file() == SETTINGS
    assert data["index"]["gii"] == pytest.approx(evaluate(SHIPPED, REGION).gii, rel=1e-9)


def test_index_is_invariant_to_the_order_of_region_points():
    pts = REGION.points()
    perm = np.random.default_rng(3).permutation(len(pts))
    a, b = evaluate(SHIPPED, pts), evaluate(SHIPPED, pts[perm])
    assert (a.gii, a.kinematic, a.force) == (b.gii, b.kinematic, b.force)
    # and for a population of geometries through the vectorised path
    P = random_geometries(SETTINGS.bounds, 50, seed=4)
    ia, ib = indices(batch(P, pts)), indices(batch(P, pts[perm]))
    assert np.array_equal(ia["gii"], ib["gii"])


def test_index_falls_to_zero_at_a_singular_configuration():
    # shorten L4 (both arms) until one arm is exactly stretched at one region pose (the arm
    # ends N, M of a pose do not depend on L1, L4; everything else stays reachable)
    pts = REGION.points()
    p = as_params(SHIPPED)
    P = pts[:, :2] - SHIPPED.L10 * np.stack((np.cos(pts[:, 2]), np.sin(pts[:, 2])), -1)
    e9 = np.stack((np.cos(pts[:, 2] - SHIPPED.psi), np.sin(pts[:, 2] - SHIPPED.psi)), -1)
    dN = np.linalg.norm(P + 0.5 * SHIPPED.L9 * e9 - [SHIPPED.L0 / 2, 0], axis=-1)
    dM = np.linalg.norm(P - 0.5 * SHIPPED.L9 * e9 + [SHIPPED.L0 / 2, 0], axis=-1)
    L4_star = max(dN.max(), dM.max()) - SHIPPED.L1
    values = []
    eps_list = (1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 0.0)
    for eps in eps_list:
        q = p.copy()
        q[2] = L4_star + eps
        values.append(float(indices(batch(q, pts))["gii"]))
        if eps > 0:  # the shared-kinematics path agrees
            g = Geometry(*q, L10=SHIPPED.L10)
            assert evaluate(g, pts).gii == pytest.approx(values[-1], rel=1e-6)
    assert all(v1 < v0 for v0, v1 in zip(values, values[1:-1]))  # falls monotonically
    # near the singularity sigma_max of the stretched arm's inverse grows as 1 / sqrt(eps)
    for eps, v in zip(eps_list[2:-1], values[2:-1]):
        assert v / values[2] == pytest.approx(math.sqrt(eps / eps_list[2]), rel=0.1)
    assert values[-1] == 0.0  # exactly singular
    assert values[0] > 0.02


def test_vectorised_path_equals_the_shared_kinematics():
    pts = REGION.points()
    e = evaluate(SHIPPED, pts)  # kinematics.inverse_kinematics + inverse_pose_jacobian
    b = batch(as_params(SHIPPED), pts)
    assert np.allclose(b.theta, e.theta, atol=1e-12)
    assert np.allclose(b.G, kin.inverse_pose_jacobian(SHIPPED, e.theta), atol=1e-10)
    assert np.allclose(b.kin_sv, e.kin_sv, rtol=1e-10)
    assert np.allclose(b.force_sv, e.force_sv, rtol=1e-10)


def test_kinematic_singular_values_are_those_of_the_closure_restricted_pose_jacobian():
    # sigma(J_r) with J_r = pose_jacobian P_A, zeta scaled by L_c, the pose per joint rate
    L_c = Limits().L_c
    e = evaluate(SHIPPED, REGION)
    for i in (0, 17, 52, len(e.theta) - 1):
        th = e.theta[i]
        J_r = kin.pose_jacobian(SHIPPED, th) @ kin.closure_projector(SHIPPED, th, 0)
        sv = np.linalg.svd(np.diag([1.0, 1.0, L_c]) @ J_r, compute_uv=False)
        assert sv[0] == pytest.approx(e.kin_sv[i, 1], rel=1e-10)
        assert sv[2] == pytest.approx(e.kin_sv[i, 0], rel=1e-10)
        a = kin.closure_jacobian(SHIPPED, th)
        assert np.allclose(J_r @ a, 0.0, atol=1e-12)  # the forbidden direction moves nothing


def test_force_index_is_the_minimum_norm_torque_for_a_point_contact_force():
    e = evaluate(SHIPPED, REGION)
    G = kin.inverse_pose_jacobian(SHIPPED, e.theta[10])
    rng = np.random.default_rng(0)
    gains = []
    for ang in np.linspace(0.0, np.pi, 721):
        F = np.array([np.cos(ang), np.sin(ang), 0.0])  # unit tip force, no moment
        tau = np.linalg.lstsq(G.T, F, rcond=None)[0]  # least torque with G^T tau = (F, 0)
        assert np.allclose(G.T @ tau, F, atol=1e-12)
        # any other balancing torque (plus a closure preload, or other null-space part) is larger
        other = tau + rng.normal() * np.linalg.svd(G.T)[2][-1]
        assert np.linalg.norm(other) >= np.linalg.norm(tau) - 1e-12
        gains.append(1.0 / np.linalg.norm(tau))  # force per unit torque in that direction
    assert min(gains) == pytest.approx(e.force_sv[10, 0], rel=1e-5)
    assert max(gains) == pytest.approx(e.force_sv[10, 1], rel=1e-5)


def test_full_wrench_force_index_would_repeat_the_kinematic_one():
    # duality: why the force index is taken for the point-contact force (see cosim.design.gii)
    e = evaluate(SHIPPED, REGION)
    assert full_wrench_force_gii(SHIPPED, REGION) == pytest.approx(e.kinematic, rel=1e-10)
    assert abs(e.force - e.kinematic) > 0.05


def test_every_region_point_is_reachable_by_the_optimum_with_margins():
    for region in (REGION, REGION.with_grid(15, 11, 5)):  # the grid, and the box between it
        pts = region.points()
        e = evaluate(SHIPPED, pts)  # raises DesignError if a pose is unreachable
        assert np.all(e.constraints >= -1e-9)
        T = kin.tip_position(SHIPPED, e.theta, np.zeros((len(pts), 0)), np.array([SHIPPED.L10]))
        assert np.allclose(T, pts[:, :2], atol=1e-12)
        assert np.allclose(kin.zeta(SHIPPED, e.theta), pts[:, 2], atol=1e-12)
        assert np.allclose(kin.closure_error(SHIPPED, e.theta), 0.0, atol=1e-12)
        # elbows out and at least the margin away from stretched or folded
        u = np.stack((np.cos(e.theta), np.sin(e.theta)), -1)
        beta = np.arccos(-np.sum(u[:, [0, 2]] * u[:, [1, 3]], -1))
        m = Limits().min_elbow_angle
        assert np.all((beta >= m - 1e-9) & (beta <= math.pi - m + 1e-9))
        assert e.gii > 0.12


def test_optimum_beats_every_one_of_1000_random_geometries_inside_the_bounds():
    P = random_geometries(SETTINGS.bounds, 1000, seed=2026)
    gii, feasible = scores(P, SETTINGS)
    opt = evaluate(SHIPPED, REGION).gii
    assert feasible.sum() >= 30  # the comparison is not against infeasible geometries only
    assert np.max(gii[feasible]) < opt
    # infeasible ones are no design at all: the optimiser ranks them below every feasible one
    lo, hi = SETTINGS.bounds.array().T
    assert np.all((SHIPPED_P >= lo - 1e-12) & (SHIPPED_P <= hi + 1e-12))


SHIPPED_P = as_params(SHIPPED)


def test_unreachable_region_gives_a_clear_error():
    far = Region(1.2, 1.3, 0.10, 0.12, -0.3, -0.2, 3, 2, 2)
    with pytest.raises(DesignError, match=r"no geometry inside the bounds reaches the whole region"):
        optimise(Settings(region=far, popsize=6, maxiter=20, sample_log2=8, local=False))
    with pytest.raises(DesignError, match=r"region pose \(x_T = 1\.2000 m.*unreachable.*right arm"):
        evaluate(SHIPPED, far)


def test_inverted_bounds_and_region_give_clear_errors():
    with pytest.raises(DesignError, match=r"bounds of L1 are inverted: lower 0.3 m > upper 0.1 m"):
        Bounds(L1=(0.3, 0.1))
    with pytest.raises(DesignError, match="lower bound of L0 must be a positive length"):
        Bounds(L0=(0.0, 0.2))
    with pytest.raises(DesignError, match=r"Region.y_min = 0.2 is above Region.y_max = 0.1"):
        Region(0.2, 0.3, 0.2, 0.1, -0.3, -0.2)
    with pytest.raises(DesignError, match="Region.n_x must be an integer >= 1"):
        Region(0.2, 0.3, 0.1, 0.2, -0.3, -0.2, n_x=0)
    with pytest.raises(DesignError, match="unknown bounds"):
        Bounds.from_dict({"L5": (0.1, 0.2)})
    assert issubclass(DesignError, ValueError)


def test_shipped_defaults_reproduce_with_the_shipped_settings():
    r = optimise(parameter_file.settings_from_file())
    shipped = json.loads(DEFAULT_GEOMETRY_FILE.read_text())
    p, q = as_params(r.geometry), as_params(shipped["geometry"])
    # optimiser tolerance: the SLSQP minimax converges to ~1e-9; allow 1e-5 m / 1e-4 rad
    assert np.allclose(p[:4], q[:4], atol=1e-5), (p, q)
    assert p[4] == pytest.approx(q[4], abs=1e-4)
    assert r.evaluation.gii == pytest.approx(shipped["index"]["gii"], rel=1e-6)
    assert r.geometry.L10 == shipped["geometry"]["L10"] == Task.default().L10


def test_cli_quick_run_writes_parameter_file_and_figure(tmp_path, capsys):
    assert design_cli.main(["--quick", "--out", str(tmp_path), "--region", "zeta=-18:-12"]) == 0
    out = capsys.readouterr().out
    assert "GII = " in out and "L9" in out
    data = json.loads((tmp_path / "geometry.json").read_text())
    g = Geometry(**data["geometry"])  # readable as the plant's and controller's defaults
    assert data["provenance"]["command"] == "cosim design --quick --out " + str(tmp_path) + " --region zeta=-18:-12"
    s = Settings.from_dict(data["provenance"]["settings"])
    assert s.region.zeta_min == pytest.approx(math.radians(-18.0))
    assert evaluate(g, s.region, s.limits).gii == pytest.approx(data["index"]["gii"], rel=1e-9)
    assert (tmp_path / "conditioning.png").stat().st_size > 10_000


def test_cli_refuses_bad_input_without_a_traceback(tmp_path, capsys):
    assert design_cli.main(["--quick"]) == 2  # would overwrite the shipped file with a quick result
    assert "--out" in capsys.readouterr().err
    assert design_cli.main(["--quick", "--out", str(tmp_path), "--region", "x=0.3"]) == 2
    assert "LO:HI" in capsys.readouterr().err
    assert design_cli.main(["--quick", "--out", str(tmp_path), "--region", "x=1.5:1.6", "--no-figure"]) == 2
    assert "no geometry inside the bounds" in capsys.readouterr().err
    assert not (tmp_path / "geometry.json").exists()
