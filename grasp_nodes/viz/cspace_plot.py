"""The six panes of fig. 5.4 for the two-link example (layer: presentation)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from ..core.cspace.planar_demo import DemoResult  # noqa: E402
from . import save_figure  # noqa: E402


def _arm(ax, world, q, **kw):
    P = world.link_points(np.asarray(q, float), per_link=2)[0]
    ax.plot(P[[0, 1, 3], 0], P[[0, 1, 3], 1], **kw)


def _world(ax, r: DemoResult):
    for x0, y0, x1, y1 in r.world.obstacles:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="#8c6d46"))
    e = r.world.extent
    ax.set_xlim(-e, e)
    ax.set_ylim(-e, e)
    ax.set_aspect("equal")


def _cspace(ax, r: DemoResult, image, cmap="gray"):
    ax.imshow(image.T, origin="lower", cmap=cmap, extent=(-np.pi, np.pi, -np.pi, np.pi), interpolation="nearest",
              vmin=0, vmax=max(1.0, float(image.max())))
    ax.set_xlabel("theta 1 (rad)")
    ax.set_ylabel("theta 2 (rad)")


def draw_demo(r: DemoResult, png: str | Path) -> Path:
    w = r.world
    to_q = w.joint_centre
    fig, axes = plt.subplots(3, 2, figsize=(11, 15))
    (tl, tr), (cl, cr), (ll, lr) = axes
    _world(tl, r)
    _arm(tl, w, to_q(r.start), color="#1f77b4", lw=3, label="start")
    _arm(tl, w, to_q(r.goal), color="#d62728", lw=3, label="goal")
    tl.legend()
    tl.set_title("(TL) start (nearly vertical) and goal (low, bent)")
    _cspace(tr, r, r.free.astype(float))
    for cell, col in ((r.start, "#1f77b4"), (r.goal, "#d62728")):
        q = to_q(cell)
        tr.plot(q[0], q[1], "o", color=col, ms=8)
    tr.set_title("(TR) configuration space (white free)")
    labels = np.where(r.free, r.seeded.labels % 17 + 3, 0).astype(float)
    _cspace(cl, r, labels, cmap="tab20")
    seeds = np.array([to_q(s) for s in r.seeded.seeds])
    cl.plot(seeds[:, 0], seeds[:, 1], "w.", ms=4)
    cl.set_title("(CL) free space grown from seeds every 10 cells, radius 8")
    _cspace(cr, r, r.free.astype(float))
    sp = np.array([to_q(r.seeded.seeds[k]) for k in r.seeded.seed_path])
    cr.plot(sp[:, 0], sp[:, 1], "o-", color="#ff7f0e", lw=2)
    cr.set_title(f"(CR) path through {len(sp)} seeds")
    _world(ll, r)
    cells = r.executed[:: max(1, len(r.executed) // 25)] + [r.executed[-1]]
    for k, c in enumerate(cells):
        _arm(ll, w, to_q(c), color=plt.cm.viridis(k / max(1, len(cells) - 1)), lw=1.5)
    ll.set_title("(LL) the motion in Cartesian space")
    _cspace(lr, r, r.free.astype(float))
    ex = np.array([to_q(c) for c in r.executed])
    lr.plot(ex[:, 0], ex[:, 1], "-", color="#2ca02c", lw=2)
    lr.set_title(f"(LR) the motion in C-space ({r.seeded.steps} vs {r.wavefront_steps} steps)")
    return save_figure(fig, png, dpi=70)
