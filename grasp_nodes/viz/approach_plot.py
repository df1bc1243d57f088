"""Pictures of an approach: frames of the hand (figs. 4.4, 4.7), the clear-distance map over
(theta, phi), and wrist and fingertip coordinates against distance remaining (figs. 4.5, 4.6)
(layer: presentation)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from ..core.approach.straight_line import Approach  # noqa: E402
from ..core.robot import RobotModel  # noqa: E402
from ..core.world import Scene  # noqa: E402
from . import save_figure  # noqa: E402
from .scene_plot import robot_polygons  # noqa: E402

HAND_FROM = "palm"


def draw_approach(robot: RobotModel, scene: Scene, target: str, ap: Approach, clear_map, png: str | Path) -> Path:
    fig = plt.figure(figsize=(18, 10))
    centre = scene.object(target).solid.centroid()
    first = robot.link_names.index(HAND_FROM)
    frames = np.linspace(0, len(ap.q) - 1, 4).round().astype(int)
    for j, k in enumerate(frames):
        ax = fig.add_subplot(2, 4, j + 1, projection="3d")
        for o in scene.objects:
            ax.add_collection3d(Poly3DCollection([o.solid.vertices[f] for f in o.solid.faces],
                                                 facecolor="#e0b040" if o.id == target else "#b8a48c",
                                                 edgecolor="#5a4a3a", linewidths=0.3, alpha=0.7))
        for link, polys in robot_polygons(robot, ap.q[k], scene.T_world_base).items():
            if robot.link_names.index(link) >= first:  # the hand only, as in the report's frames
                ax.add_collection3d(Poly3DCollection(polys, facecolor="#555b66", edgecolor="none", alpha=0.7))
        ax.set_xlim(centre[0] - 0.15, centre[0] + 0.15)
        ax.set_ylim(centre[1] - 0.15, centre[1] + 0.15)
        ax.set_zlim(centre[2] - 0.1, centre[2] + 0.2)
        ax.set_box_aspect((1, 1, 1))
        ax.set_title(f"frame {j + 1}: point {k} of {len(ap.q) - 1}")
    thetas, phis, grown, exact = clear_map
    ax = fig.add_subplot(2, 4, 5)
    im = ax.imshow(np.minimum(grown, 0.5), origin="lower", aspect="auto", cmap="viridis",
                   extent=(0, 360, 0, np.degrees(phis[-1])))
    ax.plot(np.degrees(ap.theta), np.degrees(ap.phi), "r*", ms=12)
    fig.colorbar(im, ax=ax, label="clear distance (m), grown objects")
    ax.set_xlabel("theta (deg)")
    ax.set_ylabel("phi (deg)")
    ax.set_title("clear distance, the report's grown objects")
    if exact is not None:
        ax = fig.add_subplot(2, 4, 6)
        over = (grown < 0.14) & (exact >= 0.14)
        ax.imshow(over.astype(float) + 2 * ((grown < 0.14) & (exact < 0.14)), origin="lower", aspect="auto",
                  cmap="magma", vmin=0, vmax=2, extent=(0, 360, 0, np.degrees(phis[-1])))
        ax.set_title(f"refused by growing but clear: {int(over.sum())} of {over.size}")
        ax.set_xlabel("theta (deg)")
    ax = fig.add_subplot(2, 4, 7)
    P = ap.T_world_palm[:, :3, 3]
    for i, name in enumerate("xyz"):
        ax.plot(ap.remaining * 1000, (P[:, i] - P[-1, i]) * 1000, label=f"wrist {name}")
    ax.invert_xaxis()
    ax.set_xlabel("distance remaining (mm)")
    ax.set_ylabel("wrist position - final (mm)")
    ax.legend()
    ax.set_title("wrist against distance remaining (fig. 4.5)")
    ax = fig.add_subplot(2, 4, 8)
    for f, name in enumerate(("left", "right", "thumb")):
        ax.plot(ap.remaining * 1000, ap.opening[:, f] * 1000, label=f"{name} opening")
    ax.invert_xaxis()
    ax.set_xlabel("distance remaining (mm)")
    ax.set_ylabel("opening around the envelope (mm)")
    ax.legend()
    ax.set_title("fingers opening (fig. 4.6)")
    return save_figure(fig, png, dpi=70)
