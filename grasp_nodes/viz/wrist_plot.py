"""Pictures of the wrist stage: start and final configurations, and fig. 3.6 (layer: presentation)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from ..core.collision import CollisionChecker  # noqa: E402
from ..core.feasibility.stage import WristGrasp  # noqa: E402
from ..core.robot import RobotModel  # noqa: E402
from ..core.world import Scene  # noqa: E402
from . import save_figure  # noqa: E402
from .scene_plot import link_colour, robot_polygons  # noqa: E402


def _robot_view(ax, robot, scene, q, checker, target, title, centre, half):
    for o in scene.objects:
        ax.add_collection3d(Poly3DCollection([o.solid.vertices[f] for f in o.solid.faces],
                                             facecolor="#e0b040" if o.id == target else "#b8a48c",
                                             edgecolor="#5a4a3a", linewidths=0.3, alpha=0.5))
    for link, polys in robot_polygons(robot, q, scene.T_world_base).items():
        ax.add_collection3d(Poly3DCollection(polys, facecolor=link_colour(link), edgecolor="none", alpha=0.6))
    contacts = checker.contacts(q, target=target)
    if contacts:
        P = np.array([c.point for c in contacts])
        ax.scatter(P[:, 0], P[:, 1], P[:, 2], color="red", s=18, depthshade=False, label=f"{len(contacts)} collision points")
        ax.legend(fontsize=7, loc="upper left")
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-50)
    ax.set_title(title)


def draw_wrist(robot: RobotModel, scene: Scene, target: str, grasp: WristGrasp, png: str | Path) -> Path:
    """Start and final configuration with their collision points; wrist x, y, z and yaw,
    pitch, roll by iteration of the push-out (fig. 3.6)."""
    checker = CollisionChecker(robot, scene)
    fig = plt.figure(figsize=(16, 9))
    centre = scene.object(target).solid.centroid()
    half = 0.25
    _robot_view(fig.add_subplot(2, 2, 1, projection="3d"), robot, scene, grasp.q_start, checker, target,
                "starting wrist configuration (3.2)", centre, half)
    _robot_view(fig.add_subplot(2, 2, 2, projection="3d"), robot, scene, grasp.q, checker, target,
                f"feasible grasp after {grasp.iterations} iterations, {grasp.adjusted} plane adjustments", centre, half)
    hist = [h for p in grasp.pushes for h in p.history]
    it = np.arange(len(hist))
    pos = np.array([h.wrist_position for h in hist])
    ypr = np.degrees(np.array([h.wrist_ypr for h in hist]))
    ax = fig.add_subplot(2, 2, 3)
    for k, name in enumerate("xyz"):
        ax.plot(it, (pos[:, k] - pos[0, k]) * 1000, marker="o", ms=3, label=f"{name} - {pos[0, k]:.3f} m")
    ax.set_xlabel("iteration")
    ax.set_ylabel("wrist position change (mm)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("wrist position by iteration (fig. 3.6)")
    ax2 = fig.add_subplot(2, 2, 4)
    for k, name in enumerate(("yaw alpha", "pitch beta", "roll gamma")):
        ax2.plot(it, ypr[:, k] - ypr[0, k], marker="o", ms=3, label=f"{name} - {ypr[0, k]:.1f} deg")
    arm = [h.arm_contacts for h in hist]
    fingers = [sum(h.finger_contacts.values()) for h in hist]
    ax3 = ax2.twinx()
    ax3.step(it, arm, color="grey", where="post", alpha=0.5, label="arm contacts")
    ax3.step(it, fingers, color="black", where="post", alpha=0.5, label="finger contacts")
    ax3.set_ylabel("contacts")
    ax2.set_xlabel("iteration")
    ax2.set_ylabel("wrist orientation change (deg)")
    ax2.legend(fontsize=8, loc="upper left")
    ax3.legend(fontsize=8, loc="upper right")
    ax2.grid(alpha=0.3)
    ax2.set_title("wrist orientation by iteration")
    return save_figure(fig, png, dpi=80)
