"""The URDF against the issue's contract and an independent standard-DH computation."""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import REPO

URDF = REPO / "urdf" / "puma560_salisbury.urdf"

# Corke's Puma560, standard DH, as written in the issue (not read from our code).
D = [0.67183, 0, 0.15005, 0.4318, 0, 0]
A = [0, 0.4318, 0.0203, 0, 0, 0]
ALPHA = [math.pi / 2, 0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0]
LIMITS_DEG = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]


def dh_flange(q):
    """Standard DH: T = prod Rz(theta) Tz(d) Tx(a) Rx(alpha), written out longhand."""
    T = np.eye(4)
    for k in range(6):
        ct, st = math.cos(q[k]), math.sin(q[k])
        ca, sa = math.cos(ALPHA[k]), math.sin(ALPHA[k])
        T = T @ np.array([[ct, -st * ca, st * sa, A[k] * ct],
                          [st, ct * ca, -ct * sa, A[k] * st],
                          [0, sa, ca, D[k]],
                          [0, 0, 0, 1]])
    return T


def test_committed_urdf_is_the_generators_output(tmp_path):
    out = tmp_path / "gen.urdf"
    subprocess.run([sys.executable, str(REPO / "tools" / "make_urdf.py"), str(out)], check=True, capture_output=True)
    assert out.read_text() == URDF.read_text(), "urdf/ is stale: run tools/make_urdf.py"


def test_names_and_structure():
    root = ET.parse(URDF).getroot()
    links = {link.get("name"): link for link in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    children = {j.find("child").get("link") for j in joints.values()}
    assert [name for name in links if name not in children] == ["base_link"]
    assert "flange" in links
    for k in range(1, 7):
        assert joints[f"joint_{k}"].get("type") == "revolute"
    for f in ("left", "right", "thumb"):
        for k in (1, 2, 3):
            assert joints[f"{f}_joint_{k}"].get("type") == "revolute"
        tip = links[f"{f}_fingertip"]
        spheres = tip.findall("collision/geometry/sphere")
        assert len(spheres) == 1 and float(spheres[0].get("radius")) > 0
        ax = [np.array([float(v) for v in joints[f"{f}_joint_{k}"].find("axis").get("xyz").split()]) for k in (1, 2, 3)]
        assert abs(ax[0] @ ax[1]) < 1e-12 and abs(ax[0] @ ax[2]) < 1e-12  # joint 1 perpendicular to 2 and 3
        assert np.allclose(np.cross(ax[1], ax[2]), 0)  # 2 and 3 parallel
    for k, (lo, hi) in enumerate(LIMITS_DEG):
        lim = joints[f"joint_{k + 1}"].find("limit")
        assert math.isclose(float(lim.get("lower")), math.radians(lo), abs_tol=1e-9)
        assert math.isclose(float(lim.get("upper")), math.radians(hi), abs_tol=1e-9)
    for name, link in links.items():
        if name == "flange":
            continue  # a frame, not a body
        assert link.findall("collision"), f"{name} has no collision geometry"
        assert link.find("inertial") is not None, f"{name} has no inertial"
        for g in link.findall("collision/geometry") + link.findall("visual/geometry"):
            assert [c.tag for c in g] and g[0].tag in ("box", "cylinder", "sphere"), f"{name}: not a primitive"
    for j in joints.values():
        if j.get("type") == "revolute":
            assert j.find("limit") is not None


def test_flange_matches_independent_standard_dh(robot, rng):
    lo = np.radians([l for l, _ in LIMITS_DEG])
    hi = np.radians([h for _, h in LIMITS_DEG])
    for _ in range(300):
        q_arm = rng.uniform(lo, hi)
        q = robot.full_q(q_arm, rng.uniform(robot.lower[6:], robot.upper[6:]))
        assert np.abs(robot.link_pose(q, "flange") - dh_flange(q_arm)).max() < 1e-6


def test_flange_matches_roboticstoolbox_puma560(robot, rng):
    rtb = pytest.importorskip("roboticstoolbox")
    puma = rtb.models.DH.Puma560()
    for _ in range(50):
        q_arm = rng.uniform(puma.qlim[0], puma.qlim[1])
        assert np.abs(robot.link_pose(robot.full_q(q_arm), "flange") - puma.fkine(q_arm).A).max() < 1e-6
    for name in ("qz", "qr", "qs", "qn"):
        assert np.allclose(robot.arm_poses[name], getattr(puma, name)), name


def _inside(kind, dims, p, tol=1e-9):
    """Whether points p (N, 3) in a primitive's own frame lie inside it (closed)."""
    if kind == "box":
        return np.all(np.abs(p) <= np.array(dims) / 2 + tol, axis=1)
    if kind == "cylinder":
        r, length = dims
        return (np.hypot(p[:, 0], p[:, 1]) <= r + tol) & (np.abs(p[:, 2]) <= length / 2 + tol)
    return np.linalg.norm(p, axis=1) <= dims[0] + tol


def _surface_samples(kind, dims, rng, n=400):
    if kind == "box":
        p = rng.uniform(-0.5, 0.5, (n, 3)) * dims
        axis = rng.integers(0, 3, n)
        p[np.arange(n), axis] = np.sign(rng.uniform(-1, 1, n)) * np.array(dims)[axis] / 2
        return p
    if kind == "cylinder":
        r, length = dims
        t = rng.uniform(0, 2 * np.pi, n)
        z = rng.uniform(-length / 2, length / 2, n)
        rad = np.where(rng.uniform(size=n) < 0.5, r, rng.uniform(0, r, n))
        z = np.where(rad < r, np.sign(z) * length / 2, z)
        return np.stack([rad * np.cos(t), rad * np.sin(t), z], axis=1)
    v = rng.normal(size=(n, 3))
    return dims[0] * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_collision_geometry_encloses_visual_geometry(robot, rng):
    for link in robot.link_names:
        for vis in robot.visual[link]:
            pts = _surface_samples(vis.kind, vis.dims, rng)
            world = pts @ vis.T_link_shape[:3, :3].T + vis.T_link_shape[:3, 3]
            covered = np.zeros(len(pts), dtype=bool)
            for col in robot.collision[link]:
                local = (world - col.T_link_shape[:3, 3]) @ col.T_link_shape[:3, :3]
                covered |= _inside(col.kind, col.dims, local)
            assert covered.all(), f"{link}: visual geometry pokes out of the collision geometry"


def test_unresolvable_mesh_is_an_error(tmp_path):
    from grasp_nodes.core.errors import URDFError
    from grasp_nodes.core.robot import RobotModel

    text = URDF.read_text().replace('<sphere radius="0.008"/>', '<mesh filename="missing.stl"/>', 1)
    assert text != URDF.read_text()
    bad = tmp_path / "bad.urdf"
    bad.write_text(text)
    with pytest.raises(URDFError, match="missing.stl"):
        RobotModel(bad)
