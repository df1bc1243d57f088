"""Draw a scene and the robot in it from several views (layer: presentation).

Objects are drawn from their polygonal faces; robot links from their collision
primitives (which is what the planner reasons about).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from ..core.robot import Primitive, RobotModel  # noqa: E402
from ..core.world import Scene  # noqa: E402
from . import save_figure  # noqa: E402

VIEWS = (("perspective", 25, -60), ("top (x right, y up)", 90, -90), ("side (x right, z up)", 0, -90))
FACING = {90: "z", 0: "y"}  # the axis a straight-on view (by its elevation) looks along


def orient(ax, elev: float, azim: float) -> None:
    """Turn a 3-D axes to a view of VIEWS; a straight-on view (top, side) is drawn orthographic,
    without the ticks of the axis it looks along (they would all fall on one point)."""
    ax.view_init(elev=elev, azim=azim)
    facing = FACING.get(int(elev))
    if facing is not None:
        ax.set_proj_type("ortho")
        getattr(ax, f"set_{facing}ticks")([])
        getattr(ax, f"set_{facing}label")("")


def primitive_polygons(prim: Primitive, T_world_shape: np.ndarray, segments: int = 16) -> list[np.ndarray]:
    """Polygons (each (K, 3), world frame) approximating one primitive's surface."""
    if prim.kind == "box":
        hx, hy, hz = (0.5 * d for d in prim.dims)
        V = np.array([[x, y, z] for z in (-hz, hz) for y in (-hy, hy) for x in (-hx, hx)])
        faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    elif prim.kind == "cylinder":
        r, length = prim.dims
        t = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        ring = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
        V = np.vstack([np.c_[ring, np.full(segments, -length / 2)], np.c_[ring, np.full(segments, length / 2)]])
        faces = [list(range(segments)), list(range(segments, 2 * segments))]
        faces += [[k, (k + 1) % segments, segments + (k + 1) % segments, segments + k] for k in range(segments)]
    else:
        r = prim.dims[0]
        lat = np.linspace(-np.pi / 2, np.pi / 2, segments // 2 + 1)
        lon = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        V = np.array([[r * np.cos(a) * np.cos(b), r * np.cos(a) * np.sin(b), r * np.sin(a)] for a in lat for b in lon])
        n = len(lon)
        faces = [[i * n + j, i * n + (j + 1) % n, (i + 1) * n + (j + 1) % n, (i + 1) * n + j]
                 for i in range(len(lat) - 1) for j in range(n)]
    W = V @ T_world_shape[:3, :3].T + T_world_shape[:3, 3]
    return [W[f] for f in faces]


def robot_polygons(robot: RobotModel, q: np.ndarray, T_world_base: np.ndarray) -> dict[str, list[np.ndarray]]:
    """Polygons of every link at q, by link name."""
    T = robot.fk(q)
    out: dict[str, list[np.ndarray]] = {}
    for link in robot.link_names:
        T_world_link = T_world_base @ T[robot.link_index[link]]
        for prim in robot.collision[link]:
            out.setdefault(link, []).extend(primitive_polygons(prim, T_world_link @ prim.T_link_shape))
    return out


def link_colour(link: str) -> str:
    if link.endswith("fingertip"):
        return "#d9822b"
    if link.startswith(("left", "right", "thumb")) or link == "palm":
        return "#555b66"
    return "#4a6fb5" if link in ("link_1", "link_2", "link_3") else "#9aa0a8"


def draw_scene(robot: RobotModel, scene: Scene, q: np.ndarray, png: str | Path, target: str | None = None,
               title: str | None = None) -> Path:
    """Write a PNG of the scene and the robot at q (15,) from three views; returns the path."""
    fig = plt.figure(figsize=(15, 5.4))
    robot_polys = robot_polygons(robot, q, scene.T_world_base)
    pts = [o.solid.vertices for o in scene.objects] + [p for polys in robot_polys.values() for p in polys]
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05
    for k, (name, elev, azim) in enumerate(VIEWS):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        for o in scene.objects:
            colour = "#e0b040" if o.id == target else "#b8a48c"
            ax.add_collection3d(Poly3DCollection([o.solid.vertices[f] for f in o.solid.faces], facecolor=colour,
                                                 edgecolor="#5a4a3a", linewidths=0.4, alpha=0.9))
        for link, polys in robot_polys.items():
            ax.add_collection3d(Poly3DCollection(polys, facecolor=link_colour(link), edgecolor="none", alpha=0.85))
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        orient(ax, elev, azim)
        ax.set_title(name)
    fig.suptitle(title or f"scene '{scene.name}'" + (f", target {target}" if target else ""))
    return save_figure(fig, png, dpi=90)
