"""Pictures of contact candidates, after figs. 2.10 and 2.19-2.23 (layer: presentation)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from ..core.polyhedron import Polyhedron  # noqa: E402
from ..core.stability.synthesizer import FINGER_ORDER  # noqa: E402
from ..core.types import ContactCandidate  # noqa: E402
from . import save_figure  # noqa: E402

FINGER_COLOURS = {"left": "#1f77b4", "right": "#2ca02c", "thumb": "#d62728"}


def cross_section(poly: Polyhedron, a: np.ndarray, offset: float) -> list[np.ndarray]:
    """Segments (2, 3) where the plane a.x = offset cuts the faces of ``poly``."""
    out = []
    for f in poly.faces:
        P = poly.vertices[f]
        h = P @ a - offset
        pts = []
        for k in range(len(f)):
            p, q, hp, hq = P[k], P[(k + 1) % len(f)], h[k], h[(k + 1) % len(f)]
            if (hp >= 0) != (hq >= 0):
                pts.append(p + hp / (hp - hq) * (q - p))
        pts.sort(key=lambda x: tuple(x))
        for k in range(0, len(pts) - 1, 2):
            out.append(np.array([pts[k], pts[k + 1]]))
    return out


def _plane_patch(c: ContactCandidate, centre: np.ndarray, half: float) -> np.ndarray:
    a = c.plane_normal
    e1 = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    o = centre + (c.plane_offset - a @ centre) * a
    return np.array([o + half * (s * e1 + t * e2) for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))]), (o, e1, e2)


def _patch_colours(poly: Polyhedron, exposures, used: set[int]) -> list:
    """A colour per face of ``poly``: faces of one contact patch share a colour (muted,
    cycling through a qualitative map), the patches of the candidate in full colour."""
    cmap = plt.get_cmap("tab20")
    colours = ["#d8d2c4"] * len(poly.faces)
    for e in exposures:
        if e.rim:
            continue  # a rim patch is a strip along its faces' edge: the faces keep their own colour
        base = np.array(cmap(e.index % 20))
        rgba = base if e.index in used else 0.45 * base + 0.55 * np.array([0.85, 0.82, 0.77, 1.0])
        for f in e.faces:
            colours[int(f)] = tuple(rgba)
    return colours


def _reachable_polygons(exposures, lift: float, patches=None) -> list[np.ndarray]:
    """The reachable part of every patch (where a fingertip sphere touching it is clear), or
    of ``patches`` only, as 3-D polygons on the patch's plane, lifted by ``lift`` m so they
    show above the faces."""
    out = []
    for e in exposures:
        if not e.worked_out or (patches is not None and e.index not in patches):
            continue  # never computed (the ranking did not need this patch), or not asked for
        for g in getattr(e.exposed, "geoms", [e.exposed]):
            if g.geom_type == "Polygon" and not g.is_empty:
                out.append(e.to_3d(np.asarray(g.exterior.coords)[:-1]) + lift * e.normal)
    return out


def draw_candidate(poly: Polyhedron, c: ContactCandidate, mu: float, png: str | Path, title: str = "",
                   others: list[Polyhedron] | None = None, exposures=None, sealed=()) -> Path:
    """Three panes: the object with its contact patches (coloured, the candidate's in full
    colour), the reachable regions (green; those of ``sealed`` patches, in a pocket closed all
    round, dark grey), the grasp plane, contact regions and focus (3-D);
    the grasp plane seen face-on with the friction cones projected from the focus; the leeway plot.
    ``exposures`` are the synthesizer's patches (without them every face is its own patch)."""
    fig = plt.figure(figsize=(16, 5.4))
    centre = poly.centroid()
    size = float(np.ptp(poly.vertices, axis=0).max())
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    faces_used = set(c.faces)
    for other in others or []:
        ax.add_collection3d(Poly3DCollection([other.vertices[f] for f in other.faces], facecolor="#cccccc",
                                             edgecolor="#999999", linewidths=0.3, alpha=0.25))
    if exposures is not None:
        colours = _patch_colours(poly, exposures, faces_used)
        edge = 0.2 if len(poly.faces) > 60 else 0.6
    else:
        colours = ["#f2c14e" if k in faces_used else "#d8d2c4" for k in range(len(poly.faces))]
        edge = 0.6
    ax.add_collection3d(Poly3DCollection([poly.vertices[f] for f in poly.faces], facecolor=colours,
                                         edgecolor="#6b5b45", linewidths=edge, alpha=0.55))
    reach_legend = sealed_legend = False
    if exposures is not None:
        shut = set(sealed)
        reach = _reachable_polygons(exposures, 0.002 * size, {e.index for e in exposures} - shut)
        if reach:
            ax.add_collection3d(Poly3DCollection(reach, facecolor="#3cb44b", edgecolor="none", alpha=0.35))
            reach_legend = True
        closed = _reachable_polygons(exposures, 0.002 * size, shut) if shut else []
        if closed:
            ax.add_collection3d(Poly3DCollection(closed, facecolor="#404040", edgecolor="none", alpha=0.45))
            sealed_legend = True
    patch, (o, e1, e2) = _plane_patch(c, centre, 0.8 * size)
    ax.add_collection3d(Poly3DCollection([patch], facecolor="#7fb3d5", alpha=0.25, edgecolor="#2e86c1"))
    for i, finger in enumerate(FINGER_ORDER):
        col = FINGER_COLOURS[finger]
        ax.add_collection3d(Line3DCollection([c.regions[i]], colors=col, linewidths=4))
        ax.scatter(*c.points[i], color=col, s=30, depthshade=False, label=f"{finger} (patch {c.faces[i]})")
        ax.plot(*np.array([c.points[i], c.points[i] + 0.4 * size * c.normals[i]]).T, color=col, lw=1)
    if c.focus is not None:
        ax.scatter(*c.focus, color="k", marker="x", s=60, depthshade=False, label="focus")
        for i in range(3):
            ax.plot(*np.array([c.centres[i], c.focus]).T, color="k", lw=0.6, ls="--")
    lo, hi = centre - 0.9 * size, centre + 0.9 * size
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect((1, 1, 1))
    ax.set_title("patches, reachable parts, grasp plane, contact regions")
    handles, labels = ax.get_legend_handles_labels()
    if reach_legend:
        from matplotlib.patches import Patch

        handles.append(Patch(facecolor="#3cb44b", alpha=0.5))
        labels.append("reachable (patches examined)")
    if sealed_legend:
        from matplotlib.patches import Patch

        handles.append(Patch(facecolor="#404040", alpha=0.6))
        labels.append("sealed off: no way in")
    ax.legend(handles, labels, loc="upper left", fontsize=7)

    # Face-on view of the grasp plane.
    ax2 = fig.add_subplot(1, 3, 2)

    def to2(x):
        d = np.asarray(x) - o
        return np.array([d @ e1, d @ e2]) * 1000

    for seg in cross_section(poly, c.plane_normal, c.plane_offset):
        p, q = to2(seg[0]), to2(seg[1])
        ax2.plot([p[0], q[0]], [p[1], q[1]], color="#6b5b45", lw=1.5)
    for i, finger in enumerate(FINGER_ORDER):
        col = FINGER_COLOURS[finger]
        r0, r1 = to2(c.regions[i][0]), to2(c.regions[i][1])
        ax2.plot([r0[0], r1[0]], [r0[1], r1[1]], color=col, lw=5, solid_capstyle="butt", label=f"{finger} region")
        ctr = to2(c.centres[i])
        ax2.plot(*ctr, "o", color=col)
        # friction cone of the contact edge, drawn from the fingertip centre
        n2 = to2(o + c.normals[i]) - to2(o)
        n2 /= np.linalg.norm(n2) + 1e-12
        half = math.atan(max(c.effective_friction[i], 1e-9))
        length = 0.6 * size * 1000
        for s in (-1, 1):
            rot = np.array([[math.cos(s * half), -math.sin(s * half)], [math.sin(s * half), math.cos(s * half)]])
            tip = ctr + length * (rot @ n2)
            ax2.plot([ctr[0], tip[0]], [ctr[1], tip[1]], color=col, lw=0.8, alpha=0.8)
        if c.focus is not None:
            f2 = to2(c.focus)
            ax2.plot([ctr[0], f2[0]], [ctr[1], f2[1]], color="k", lw=0.6, ls="--")
    if c.focus is not None:
        f2 = to2(c.focus)
        ax2.plot(*f2, "kx", ms=9, label="focus")
    elif c.force_direction is not None:
        g = to2(o + c.force_direction) - to2(o)
        ax2.annotate("", xy=(0.5 * size * 1000 * g[0] / np.linalg.norm(g), 0.5 * size * 1000 * g[1] / np.linalg.norm(g)),
                     xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "k"})
        ax2.text(0, 0, "  forces (focus at infinity)", fontsize=8)
    ax2.set_aspect("equal")
    ax2.set_xlabel("mm in the grasp plane")
    ax2.set_title(f"grasp plane: {c.grasp_class}, smallest region {c.smallest_region * 1000:.1f} mm")
    ax2.legend(fontsize=7, loc="best")

    ax3 = fig.add_subplot(1, 3, 3)
    if c.leeway_curve is not None:
        ax3.plot(np.degrees(c.leeway_curve.alphas), np.degrees(c.leeway_curve.values), color="#2e86c1")
    ax3.set_xlabel("axis angle alpha in the grasp plane (deg)")
    ax3.set_ylabel("leeway (deg)")
    ax3.set_ylim(0, 95)
    ax3.set_title(f"leeway (fig. 2.10), mu = {mu:g}")
    ax3.grid(alpha=0.3)
    fig.suptitle(title)
    return save_figure(fig, png, dpi=90)
