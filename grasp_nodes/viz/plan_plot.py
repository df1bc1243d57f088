"""A picture of a whole plan: the robot at the start and at the grasp, the contacts, the
approach and the arm path, from three views (layer: presentation)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from . import save_figure  # noqa: E402
from .scene_plot import VIEWS, robot_polygons  # noqa: E402


def draw_plan(robot, scene, result, png: str | Path) -> Path:
    fig = plt.figure(figsize=(16, 6))
    q0 = robot.full_q(scene.start_arm)
    palm = None
    if result.arm_path is not None:
        full = np.vstack([result.arm_path, result.approach])
        palm = (scene.T_world_base @ robot.fk_batch(full)[:, robot.link_index["palm"]])[:, :3, 3]
    for k, (name, elev, azim) in enumerate(VIEWS):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        for o in scene.objects:
            ax.add_collection3d(Poly3DCollection([o.solid.vertices[f] for f in o.solid.faces],
                                                 facecolor="#e0b040" if o.id == result.object_id else "#b8a48c",
                                                 edgecolor="#5a4a3a", linewidths=0.3, alpha=0.8))
        for polys in robot_polygons(robot, q0, scene.T_world_base).values():
            ax.add_collection3d(Poly3DCollection(polys, facecolor="#9aa0a8", edgecolor="none", alpha=0.25))
        if result.final_state is not None:
            for polys in robot_polygons(robot, result.final_state, scene.T_world_base).values():
                ax.add_collection3d(Poly3DCollection(polys, facecolor="#4a6fb5", edgecolor="none", alpha=0.6))
        if palm is not None:
            ax.plot(palm[:, 0], palm[:, 1], palm[:, 2], color="#2ca02c", lw=2, label="palm: arm path and approach")
        if result.candidate is not None:
            P = result.candidate.points
            ax.scatter(P[:, 0], P[:, 1], P[:, 2], color="red", s=25, depthshade=False, label="contacts")
        ax.set_xlim(-0.4, 1.2)
        ax.set_ylim(-0.8, 0.8)
        ax.set_zlim(0.0, 1.6)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(name)
        if k == 0:
            ax.legend(fontsize=7, loc="upper left")
    status = "plan found" if result.ok else f"no plan ({result.stage}: {result.message[:60]})"
    fig.suptitle(f"scene '{scene.name}', target '{result.object_id}': {status}; grey start, blue grasp")
    return save_figure(fig, png, dpi=80)
