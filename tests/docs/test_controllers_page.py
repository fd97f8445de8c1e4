"""docs/controllers.md held to the plant: its forward kinematics (cosim.kinematics) against
the plant model's reported tip and zeta, its Jacobian against finite differences and the
plant's tip velocity, its sensor formulas against the contact force at rest on the
surface; and the page's lists and figure against their sources."""
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim import kinematics as kin
from fmus.common import kinematics as home
from fmus.common.geometry import BeamData
from fmus.common.ports import ports_for
from fmus.plant.integrator import ContactLaw
from fmus.plant.model import Plant
from fmus.plant.params import PlantParams

REPO = Path(__file__).resolve().parents[2]
PAGE = REPO / "docs" / "controllers.md"
H = 0.002


def _driven_plant(encoder_ppr: int, steps: int = 150):
    """The plant moved off the work point, out of contact, by torques that bend the beam
    as they accelerate it; its outputs at every step and its exact angles and springs."""
    plant = Plant(PlantParams(encoder_ppr=encoder_ppr))
    away = ContactLaw(gap=1.0)  # no surface: the tip moves freely
    rows = []
    for k in range(steps):
        t = k * H
        tau = 0.02 * np.array([math.sin(3 * t), -math.cos(2 * t), 0.5, math.sin(5 * t)])
        plant.step(tau, away, H)
        q = plant.state.q
        rows.append((dict(plant.outputs), q[:4].copy(), q[4:].copy(), plant.state.qd.copy()))
    return rows


def test_the_page_s_tip_and_zeta_are_the_plant_s():
    rows = _driven_plant(encoder_ppr=0)  # exact angles
    bent = 0.0
    for out, theta, delta, _ in rows:
        enc = np.array([out[f"theta{i}"] for i in range(1, 5)])
        assert np.array_equal(enc, theta)
        # the plant's tip is the page's bent-beam formula of its angles and spring angles
        assert np.allclose(kin.tip(enc, delta), (out["tip_x"], out["tip_y"]), atol=1e-12)
        assert kin.zeta(enc) == pytest.approx(out["zeta"], abs=1e-12)
        assert abs(kin.closure_error(enc)) < 1e-9
        assert float(np.sum(delta)) == pytest.approx(out["beam_deflection"], abs=1e-12)
        bent = max(bent, float(np.hypot(*(kin.tip(enc) - (out["tip_x"], out["tip_y"])))))
    assert bent > 1e-4  # the beam did bend: the undeflected tip alone would not do


def test_the_tip_from_the_quantised_encoders_is_within_half_a_count():
    count = 2 * math.pi / (1024 * 4)
    worst = 0.0
    for out, theta, delta, _ in _driven_plant(encoder_ppr=1024, steps=60):
        enc = np.array([out[f"theta{i}"] for i in range(1, 5)])
        assert np.all(np.abs(enc - theta) <= 0.5 * count + 1e-15)
        assert np.allclose(np.round(enc / count) * count, enc, atol=1e-15)
        # the tip error is the Jacobian times the rounding, to first order
        err = kin.tip(enc, delta) - kin.tip(theta, delta)
        bound = np.abs(kin.jacobian(theta, delta)).sum(axis=-1) * 0.5 * count
        assert np.all(np.abs(err) <= 1.01 * bound + 1e-9)
        worst = max(worst, float(np.abs(enc - theta).max()))
    assert worst > 0.1 * count  # the rounding was seen


@pytest.mark.parametrize("pose", [(0.28, 0.175, -0.26), (0.30, 0.16, -0.2), (0.25, 0.17, -0.3)])
def test_the_jacobian_is_the_derivative_of_the_tip(pose):
    theta = kin.inverse(*pose)
    assert np.allclose(kin.tip(theta), pose[:2], atol=1e-12)
    assert kin.zeta(theta) == pytest.approx(pose[2], abs=1e-12)
    eps = 1e-6
    J, Jp = kin.jacobian(theta), kin.pose_jacobian(theta)
    for j in range(4):
        d = np.zeros(4)
        d[j] = eps
        fd = (kin.tip(theta + d) - kin.tip(theta - d)) / (2 * eps)
        assert np.allclose(J[:, j], fd, atol=1e-8)
        assert np.allclose(Jp[:2, j], fd, atol=1e-8)
        assert Jp[2, j] == pytest.approx(
            (kin.zeta(theta + d) - kin.zeta(theta - d)) / (2 * eps), abs=1e-8)
    delta = [0.05, 0.04, 0.03]
    Jb = kin.jacobian(theta, delta)
    for j in range(4):
        d = np.zeros(4)
        d[j] = eps
        fd = (kin.tip(theta + d, delta) - kin.tip(theta - d, delta)) / (2 * eps)
        assert np.allclose(Jb[:, j], fd, atol=1e-8)


def test_the_jacobian_gives_the_plant_s_tip_velocity_with_the_springs_held():
    """tip velocity = J(theta, delta) thetadot + the springs' part: with the springs'
    rates taken from the plant's state, the page's J gives the reported tip_vx, tip_vy."""
    for out, theta, delta, qd in _driven_plant(encoder_ppr=0, steps=40)[5:]:
        v = kin.jacobian(theta, delta) @ qd[:4]
        eps = 1e-7  # the springs' part by finite differences of the page's tip
        v += (kin.tip(theta, delta + eps * qd[4:]) - kin.tip(theta, delta - eps * qd[4:])) / (2 * eps)
        assert np.allclose(v, (out["tip_vx"], out["tip_vy"]), atol=1e-7)


def test_the_sensor_formulas_give_the_contact_force_at_rest():
    """Pressed on a stiff surface by tau = Jp^T (0, -F, 0) until at rest: the page's
    F_x, F_y from ft_fy, ft_fz are the contact force, and ft_mx L / (3 E I) the chord
    angle, to the beam theory's accuracy."""
    plant = Plant(PlantParams())
    y_s = kin.surface_y()
    press = 0.15
    for _ in range(3000):  # 6 s: the arm settles on the surface
        out = plant.outputs
        law = ContactLaw(gap=out["tip_y"] - y_s, normal_x=0.0, normal_y=1.0, stiffness=2e4,
                         damping=40.0, friction_coefficient=0.0)
        theta = plant.state.q[:4]
        qd = plant.state.qd[:4]
        tau = kin.pose_jacobian(theta).T @ np.array(
            [0.0, -press, 2.0 * (kin.task().zeta0 - out["zeta"])]) - 0.05 * qd
        plant.step(tau, law, H)
    out = plant.outputs
    z = out["zeta"]
    Fx = math.sin(z) * out["ft_fy"] + math.cos(z) * out["ft_fz"]
    Fy = -math.cos(z) * out["ft_fy"] + math.sin(z) * out["ft_fz"]
    assert Fy == pytest.approx(out["contact_force_y"], abs=2e-3)
    assert Fx == pytest.approx(out["contact_force_x"], abs=2e-3)
    assert out["contact_force_y"] > 0.1  # pressing, the normal force positive
    beam = BeamData()
    v = out["ft_mx"] * beam.L / (3 * beam.EI)
    assert v > 0 and out["beam_deflection"] > 0  # bent up, counter-clockwise
    assert v == pytest.approx(out["chord_angle"], rel=0.1)
    assert out["beam_deflection"] == pytest.approx(1.5 * v, rel=0.15)
    # the cantilever estimate of the tip (v L across, 0.6 v^2 L short) is the tip
    P = kin.points(plant.state.q[:4])["P"]
    L = beam.L
    est = P + L * (1 - 0.6 * v * v) * np.array([math.cos(z), math.sin(z)]) \
        + L * v * np.array([-math.sin(z), math.cos(z)])
    assert np.hypot(*(est - (out["tip_x"], out["tip_y"]))) < 1e-3


def test_cosim_kinematics_is_the_plant_s_one_home():
    assert cosim.kinematics is kin
    assert kin.UnreachablePose is home.UnreachablePose
    with pytest.raises(kin.UnreachablePose, match="cannot reach"):
        kin.inverse(1.0, 1.0, 0.0)
    theta = kin.inverse(0.28, 0.175, -0.26)
    g = kin.geometry()
    seg = np.array([g.L10])
    assert np.array_equal(kin.tip(theta), home.tip_position(g, theta, np.zeros(0), seg))
    pts = kin.points(np.stack([theta, theta]))
    assert pts["T"].shape == (2, 2) and np.allclose(pts["A"], [g.L0 / 2, 0])
    assert np.allclose(pts["Ap"], [-g.L0 / 2, 0])


def test_the_page_lists_every_environment_port_and_the_controller_ports():
    text = PAGE.read_text()
    section = text.split("## The environments' ports", 1)[1].split("\n## ", 1)[0]
    for p in ports_for("environment"):
        assert f"`{p.name}`" in section, p.name
    for p in ports_for("controller"):
        assert p.name.rstrip("1234") in text, p.name
    assert "(controllers.md)" in (REPO / "docs" / "fmus.md").read_text()


def test_the_mechanism_figure_is_drawn_from_the_geometry(tmp_path):
    out = tmp_path / "m.png"
    r = subprocess.run([sys.executable, str(REPO / "docs" / "figures" / "mechanism.py"),
                        "--out", str(out)], capture_output=True, text=True, cwd=tmp_path,
                       env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20000
    assert "figures/mechanism.png" in PAGE.read_text()
    # the page's shipped values are the rendered table of the committed geometry
    sys.path.insert(0, str(REPO / "docs"))
    import readme_tables
    assert readme_tables.rendered("controller-contract") in PAGE.read_text()
    assert re.search(r"surface y = 174\.94 mm", PAGE.read_text())


def test_the_page_s_toml_blocks_parse_and_map_every_controller_input():
    import tomllib
    blocks = re.findall(r"```toml\n(.*?)```", PAGE.read_text(), re.S)
    assert blocks
    for b in blocks:
        doc = tomllib.loads(b)
        conns = doc.get("connections", {})
        # every plant input the contract's controller would feed is mapped from it
        fed = {k for k in conns if k.startswith("plant.")}
        assert fed == {f"plant.tau{i}" for i in range(1, 5)}
        assert all(v.startswith("controller.") for k, v in conns.items() if k in fed)
        assert all(v.startswith("plant.") for k, v in conns.items() if k not in fed)
