"""Pictures of an arm path: free C-space slices with the path, and the arm along it (layer: presentation)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from ..core.cspace.planner import ArmPath  # noqa: E402
from ..core.cspace.puma_map import CSpaceMap  # noqa: E402
from ..core.robot import RobotModel  # noqa: E402
from ..core.world import Scene  # noqa: E402
from . import save_figure  # noqa: E402
from .scene_plot import robot_polygons  # noqa: E402


def draw_path(robot: RobotModel, scene: Scene, cmap: CSpaceMap, free: np.ndarray, path: ArmPath, png: str | Path) -> Path:
    """Four slices of free C-space (joints 2-3 at the joint-1 cells the path crosses) and the arm."""
    fig = plt.figure(figsize=(16, 8))
    cells = np.array(path.cells)
    slices = np.unique(np.linspace(cells[0, 0], cells[-1, 0], 4).round().astype(int))
    for k, i1 in enumerate(slices):
        ax = fig.add_subplot(2, 4, (1, 2, 5, 6)[k])
        ext = (cmap.lo[1], cmap.hi[1], cmap.lo[2], cmap.hi[2])
        ax.imshow(free[i1].T, origin="lower", cmap="gray", vmin=0, vmax=1, extent=ext, aspect="auto",
                  interpolation="nearest")
        near = np.abs(path.q[:, 0] - cmap.centre_of((i1, 0, 0))[0]) <= cmap.cell_size[0] * 4
        ax.plot(path.q[:, 1], path.q[:, 2], color="#ff7f0e", lw=0.8, alpha=0.4)
        ax.plot(path.q[near, 1], path.q[near, 2], color="#d62728", lw=2)
        ax.set_title(f"joint 1 = {np.degrees(cmap.centre_of((i1, 0, 0))[0]):.0f} deg")
        ax.set_xlabel("joint 2 (rad)")
        ax.set_ylabel("joint 3 (rad)")
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    for o in scene.objects:
        ax.add_collection3d(Poly3DCollection([o.solid.vertices[f] for f in o.solid.faces], facecolor="#b8a48c",
                                             edgecolor="#5a4a3a", linewidths=0.3, alpha=0.6))
    picks = np.linspace(0, len(path.q) - 1, 7).round().astype(int)
    for j, k in enumerate(picks):
        colour = plt.cm.viridis(j / (len(picks) - 1))
        for polys in robot_polygons(robot, path.q[k], scene.T_world_base).values():
            ax.add_collection3d(Poly3DCollection(polys, facecolor=colour, edgecolor="none", alpha=0.25))
    tips = np.array([(scene.T_world_base @ robot.link_pose(q, "palm"))[:3, 3] for q in path.q])
    ax.plot(tips[:, 0], tips[:, 1], tips[:, 2], color="#d62728", lw=2, label="palm")
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_zlim(0, 2)
    ax.set_box_aspect((1, 1, 1))
    ax.legend()
    ax.set_title(f"arm along the path ({len(path.q)} points, checked every 1 cm)")
    fig.suptitle(f"scene '{scene.name}': {path.free_fraction:.0%} of C-space free, seeded search {path.seeded_steps} steps")
    return save_figure(fig, png, dpi=70)
