"""A picture of a whole plan: the robot at the start and at the grasp, the contacts, the
approach and the arm path, from three views, and a close-up of the hand at the grasp
(layer: presentation)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from . import save_figure  # noqa: E402
from .contacts_plot import FINGER_COLOURS  # noqa: E402
from .scene_plot import VIEWS, link_colour, orient, robot_polygons  # noqa: E402


def closeup_view(points: np.ndarray, palm_side: np.ndarray) -> tuple[float, float]:
    """(elev, azim) in degrees of a camera on the hand at the grasp, for contacts ``points``
    (3, 3; left, right, thumb) and the unit direction ``palm_side`` (3,) from them to the palm.

    It looks from the side, across the line from the thumb to the middle of the two
    fingers, so the thumb and the fingers sit apart in the picture, raised 30 degrees
    towards the palm so the fingers are not hidden behind the object; of the two sides it
    takes the one above.
    """
    a = palm_side / np.linalg.norm(palm_side)
    across = points[2] - points[:2].mean(axis=0)
    side = np.cross(a, across)
    if np.linalg.norm(side) < 1e-9:  # the thumb straight below the palm: any side will do
        side = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    if side[2] < 0 or (abs(side[2]) < 1e-9 and side @ [1.0, 1.0, 0.0] < 0):
        side = -side
    view = np.cos(np.radians(30)) * side + np.sin(np.radians(30)) * a
    view /= np.linalg.norm(view)
    return float(np.degrees(np.arcsin(np.clip(view[2], -1, 1)))), float(np.degrees(np.arctan2(view[1], view[0])))


def _closeup(ax, robot, scene, result) -> None:
    """The hand on the target at the grasp: the target, the palm and fingers, the contacts."""
    c = result.candidate
    centre = c.points.mean(axis=0)
    half = 0.08
    target = scene.object(result.object_id).solid
    ax.add_collection3d(Poly3DCollection([target.vertices[f] for f in target.faces], facecolor="#e0b040",
                                         edgecolor="#5a4a3a", linewidths=0.2, alpha=0.45))
    for link, polys in robot_polygons(robot, result.final_state, scene.T_world_base).items():
        if link.startswith(("left", "right", "thumb")) or link == "palm":
            ax.add_collection3d(Poly3DCollection(polys, facecolor=link_colour(link), edgecolor="none", alpha=0.75))
    for i, finger in enumerate(("left", "right", "thumb")):
        ax.scatter(*c.points[i], color=FINGER_COLOURS[finger], s=40, depthshade=False, label=f"{finger} contact")
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(*closeup_view(c.points, c.approach_from))
    ax.set_title("close-up: the hand on the target at the grasp")
    ax.legend(fontsize=7, loc="upper left")


def draw_plan(robot, scene, result, png: str | Path) -> Path:
    closeup = result.candidate is not None and result.final_state is not None
    fig = plt.figure(figsize=(21 if closeup else 16, 6))
    panes = 4 if closeup else 3
    q0 = robot.full_q(scene.start_arm)
    palm = None
    if result.arm_path is not None:
        full = np.vstack([result.arm_path, result.approach])
        palm = (scene.T_world_base @ robot.fk_batch(full)[:, robot.link_index["palm"]])[:, :3, 3]
    for k, (name, elev, azim) in enumerate(VIEWS):
        ax = fig.add_subplot(1, panes, k + 1, projection="3d")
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
        orient(ax, elev, azim)
        ax.set_title(name)
        if k == 0 and ax.get_legend_handles_labels()[0]:  # no plan: nothing labelled to list
            ax.legend(fontsize=7, loc="upper left")
    if closeup:
        _closeup(fig.add_subplot(1, panes, panes, projection="3d"), robot, scene, result)
    # whole words: a reason cut mid-phrase reads as another reason
    status = "plan found" if result.ok else f"no plan ({result.stage}: {textwrap.shorten(result.message, 90, placeholder=' ...')})"
    fig.suptitle(f"scene '{scene.name}', target '{result.object_id}': {status}; grey start, blue grasp")
    return save_figure(fig, png, dpi=80)
